"""The nod family (nodding yes, shaking the head no) beyond the contract of tests/test_family_contract.py: only
the head moves, a nod pitches it count times and a shake turns it, about two a second, the captions state kind
and count, the detector counts them, the action detector ignores bowing, jumping, throwing and walking and finds
nodding during other actions (fixed seeds; the numbers measured are in the docstrings)."""

import functools

import family_samples
import numpy as np
import pytest
from family_samples import FPS, found_in_compositions, generated, seeded

from t2lm_jax.corpus.actions import nod
from t2lm_jax.corpus.body import ActionSample
from t2lm_jax.corpus.captions import captions_for
from t2lm_jax.corpus.phrasing import CaptionError
from t2lm_jax.eval.detectors import detector
from t2lm_jax.eval.kinematics import Kinematics, count_peaks

FAMILY = "nod"
NECK, HEAD = 12, 15
COUNT_WORDS = {2: ("twice", "two", "2", "couple"), 3: ("three", "3", "few"), 4: ("four", "4", "several")}
WRONG_WORDS = {2: ("three", "four", "few", "several"), 3: ("two", "twice", "four", "couple", "several"),
               4: ("two", "twice", "three", "couple", "few")}

sample = functools.partial(seeded, FAMILY)  # (sample, joints) of a seed
samples_where = functools.partial(family_samples.samples_where, FAMILY)  # the first samples with these params


def head_offset(joints):
    """[T, 3] the head joint from the neck joint (the clip faces +z throughout: x left, z forward)."""
    return joints[:, HEAD] - joints[:, NECK]


def test_two_to_four_a_first_side_for_a_shake_and_every_kind_and_count_turns_up():
    seen = set()
    for seed in range(30):
        action, _ = sample(seed)
        assert 2 <= action.params["count"] <= 4
        assert (action.params["_first"] in ("left", "right")) == (action.params["kind"] == "shake")
        seen.add((action.params["kind"], action.params["count"]))
    assert {kind for kind, _ in seen} == {"nod", "shake"} and {count for _, count in seen} == {2, 3, 4}


def test_feet_stay_planted_and_the_body_in_place():
    for seed in range(10):
        action, joints = sample(seed)
        assert action.track.planted.min() == 1.0
        assert np.abs(joints[:, :HEAD] - joints[0, :HEAD]).max() < 1e-9  # only the head moves
        speed = np.linalg.norm(np.diff(joints, axis=0), axis=-1) * FPS
        assert speed[:2].max() < 0.05 and speed[-2:].max() < 0.05, seed  # calm start and end


def test_a_nod_pitches_the_head_count_times_and_a_shake_turns_it():
    """A nod moves the head joint 3-4.5 cm forward and back (15-25 deg at the neck), count times, and not
    sideways; a shake moves it 1-1.5 cm to either side (20-35 deg), count times each, and barely forward."""
    for count in (2, 3, 4):
        for action, joints in samples_where(3, kind="nod", count=count):
            forward = head_offset(joints)[:, 2]
            assert 0.025 < np.ptp(forward) < 0.05 and np.abs(head_offset(joints)[:, 0]).max() < 1e-6
            assert count_peaks(forward, 0.01, 3) == count, action.params
        for action, joints in samples_where(3, kind="shake", count=count):
            sideways = head_offset(joints)[:, 0]
            assert 0.008 < sideways.max() < 0.016 and 0.008 < -sideways.min() < 0.016, action.params
            assert np.ptp(head_offset(joints)[:, 2]) < 0.005
            peaks = (count_peaks(sideways, 0.006, 3), count_peaks(-sideways, 0.006, 3))
            assert peaks == (count, count), (action.params, peaks)
            first = np.flatnonzero(np.abs(sideways) > 0.004)[0]
            assert (sideways[first] > 0) == (action.params["_first"] == "left")


def test_the_rate_is_about_two_per_second():
    for action, joints in samples_where(10):
        signal = head_offset(joints)[:, 2 if action.params["kind"] == "nod" else 0]
        active = np.flatnonzero(np.abs(signal - signal[0]) > 0.002)
        seconds = (active[-1] - active[0] + 1) / FPS
        assert 1.5 <= action.params["count"] / seconds <= 2.8, (action.params, seconds)


def test_captions_state_the_kind_and_count():
    for seed in range(20):
        action, _ = sample(seed)
        kind, count = action.params["kind"], action.params["count"]
        for caption in captions_for(action, np.random.default_rng(seed)):
            lemmas = {token.split("/")[0] for token in caption.tokens}
            assert ("nod" in lemmas) == (kind == "nod") and ("shake" in lemmas) == (kind == "shake"), caption.caption
            words = set(caption.caption.rstrip(".").replace(",", "").split())
            assert words & set(COUNT_WORDS[count]), caption.caption
            assert not words & set(WRONG_WORDS[count]), caption.caption
            assert not words & {"left", "right"}, caption.caption


def test_bad_params_are_rejected_by_the_phrasings():
    for params in ({"kind": "bob", "count": 2}, {"kind": "nod", "count": 0}, {"kind": "shake"}):
        with pytest.raises(CaptionError):
            captions_for(ActionSample(FAMILY, params, None), np.random.default_rng(0))


def test_parts_are_the_head():
    assert nod.parts(sample(0)[0].params) == frozenset({"head"})


@functools.lru_cache(maxsize=None)
def detections(count=60):
    module = detector(FAMILY)
    return [(sample(seed)[0].params, module.detect(Kinematics.of(sample(seed)[1]))) for seed in range(count)]


def test_the_detector_counts_exactly():
    """Measured on 60 seeds: 60/60 with the right kind and count (exact count in all 60); also 60/60 after the
    HumanML3D feature round trip (pitch within 0.07 deg, turn within 0.7 deg of the raw joints')."""
    exact = [d.attributes.get("count") == params["count"] for params, d in detections()]
    assert np.mean(exact) >= 0.9


def test_the_action_detector_ignores_bowing_jumping_throwing_and_walking():
    """A bow or a squat dips the head once and slowly, a jump's crouch bends the neck back (the head stays
    level), a throw turns the neck against the trunk once each way, a punch or a walk twists the trunk with the
    head riding on it: none is a nod or a shake."""
    module = detector(FAMILY)
    for name in ("bow", "squat", "jump", "throw", "punch", "walk", "run", "turn", "look_around"):
        for seed in range(3):
            assert not module.detect_action(Kinematics.of(generated(name, seed)[1])).present, (name, seed)


@pytest.mark.parametrize("lower", ["walk", "run", "squat"])
def test_the_action_detector_finds_nodding_during_other_actions(lower):
    """Composed with the lower-body action: measured 30/30 with walk, run, walk_sideways, side_step, turn,
    squat, sit and stand."""
    hits, _, total = found_in_compositions(FAMILY, lower)
    assert total >= 5 and hits >= total - 1, (hits, total)
