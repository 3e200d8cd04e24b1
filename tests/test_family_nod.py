"""The nod family (nodding yes, shaking the head no): generator, captions and detector (fixed seeds; the numbers
measured are in the docstrings)."""

import functools

import numpy as np
import pytest

from t2lm_jax.corpus.actions import nod, registry
from t2lm_jax.corpus.body import ActionSample, Body, realize
from t2lm_jax.corpus.captions import captions_for
from t2lm_jax.corpus.compose import compose
from t2lm_jax.corpus.phrasing import CaptionError, render, tag
from t2lm_jax.eval.detectors import detector
from t2lm_jax.eval.kinematics import Kinematics, count_peaks
from t2lm_jax.families import spec

FAMILY = "nod"
FEET = {"left": (7, 10), "right": (8, 11)}  # ankle, toe joints
NECK, HEAD = 12, 15
FPS = 20
COUNT_WORDS = {2: ("twice", "two", "2", "couple"), 3: ("three", "3", "few"), 4: ("four", "4", "several")}
WRONG_WORDS = {2: ("three", "four", "few", "several"), 3: ("two", "twice", "four", "couple", "several"),
               4: ("two", "twice", "three", "couple", "few")}


def body_for(seed):
    return Body.sample(np.random.default_rng([1000, seed]))


@functools.lru_cache(maxsize=None)
def sample(seed):
    body = body_for(seed)
    action = nod.generate(np.random.default_rng([7, seed]), body)
    return action, realize(action.track, body)


def samples_where(number, **wanted):
    found, seed = [], 0
    while len(found) < number:
        action, joints = sample(seed)
        if all(action.params[key] == value for key, value in wanted.items()):
            found.append((action, joints))
        seed += 1
    return found


@functools.lru_cache(maxsize=None)
def other_samples(per_family=3):
    """A few motions of every other family."""
    out = {}
    for name, module in registry().items():
        if name == FAMILY:
            continue
        items = []
        for k in range(per_family):
            body = Body.sample(np.random.default_rng([77, k]))
            action = module.generate(np.random.default_rng([5, k]), body)
            items.append((action, realize(action.track, body)))
        out[name] = items
    return out


def head_offset(joints):
    """[T, 3] the head joint from the neck joint (the clip faces +z throughout: x left, z forward)."""
    return joints[:, HEAD] - joints[:, NECK]


def test_deterministic_for_a_seed():
    body = body_for(3)
    a = nod.generate(np.random.default_rng(11), body)
    b = nod.generate(np.random.default_rng(11), body)
    assert a.params == b.params
    np.testing.assert_array_equal(a.track.angles, b.track.angles)
    np.testing.assert_array_equal(realize(a.track, body), realize(b.track, body))


def test_lengths_and_params_follow_the_spec():
    attributes = spec(FAMILY).attributes
    seen = set()
    for seed in range(30):
        action, joints = sample(seed)
        assert action.family == FAMILY
        assert 41 <= joints.shape[0] <= 196 and np.isfinite(joints).all()
        assert set(attributes) <= set(action.params)
        assert all(key in attributes or key.startswith("_") for key in action.params)
        assert action.params["kind"] in attributes["kind"]
        assert isinstance(action.params["count"], int) and 2 <= action.params["count"] <= 4
        assert (action.params["_first"] in ("left", "right")) == (action.params["kind"] == "shake")
        assert all(value is None or isinstance(value, (str, int, float, bool)) for value in action.params.values())
        seen.add((action.params["kind"], action.params["count"]))
    assert {kind for kind, _ in seen} == {"nod", "shake"} and {count for _, count in seen} == {2, 3, 4}


def test_feet_stay_planted_and_the_body_in_place():
    for seed in range(10):
        action, joints = sample(seed)
        assert joints[..., 1].min() >= -1e-6  # no ground penetration
        assert action.track.planted.min() == 1.0
        for side in ("left", "right"):
            moved = np.linalg.norm(np.diff(joints[:, FEET[side]][:, :, [0, 2]], axis=0), axis=-1)
            assert moved.max() < 1e-3, (seed, side)  # no sliding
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


def test_captions_are_valid_and_state_the_kind_and_count():
    for seed in range(20):
        action, _ = sample(seed)
        captions = captions_for(action, np.random.default_rng(seed))
        assert len(captions) == 6 and len({c.caption for c in captions}) == 6
        kind, count = action.params["kind"], action.params["count"]
        for caption in captions:
            lemmas = {token.split("/")[0] for token in caption.tokens}
            assert lemmas & nod.KEYWORDS, caption.caption
            assert ("nod" in lemmas) == (kind == "nod") and ("shake" in lemmas) == (kind == "shake"), caption.caption
            words = set(caption.caption.rstrip(".").replace(",", "").split())
            assert words & set(COUNT_WORDS[count]), caption.caption
            assert not words & set(WRONG_WORDS[count]), caption.caption
            assert not words & {"left", "right"}, caption.caption


def test_every_template_and_gerund_tags_in_every_form():
    for kind in ("nod", "shake"):
        for count in (2, 3, 4):
            for seed in range(4):
                rng = np.random.default_rng(seed)
                templates = nod.phrasings({"kind": kind, "count": count}, rng)
                assert len(templates.sentences) >= 6
                for template in templates.sentences:
                    for form in ("subject", "pronoun", "imperative"):
                        tag(render(template, form, rng))
                for template in templates.phrases:
                    tag(render(template, "phrase", rng))
                for gerund in nod.gerunds({"kind": kind, "count": count}, rng):
                    assert "{subj}" not in gerund
                    tag(render(f"walks forward while {gerund}", "subject", rng))
                    tag(render(f"walking forward while {gerund}", "phrase", rng))


def test_bad_params_are_rejected_by_the_phrasings():
    for params in ({"kind": "bob", "count": 2}, {"kind": "nod", "count": 0}, {"kind": "shake"}):
        with pytest.raises(CaptionError):
            captions_for(ActionSample(FAMILY, params, None), np.random.default_rng(0))


def test_parts_are_the_head():
    assert nod.parts(sample(0)[0].params) == frozenset({"head"})


def _judged(detection, params):
    return (detection.present and detection.attributes.get("kind") == params["kind"]
            and abs(detection.attributes.get("count", -9) - params["count"]) <= 1)


@functools.lru_cache(maxsize=None)
def detections(count=60):
    module = detector(FAMILY)
    return [(sample(seed)[0].params, module.detect(Kinematics.of(sample(seed)[1]))) for seed in range(count)]


def test_the_detector_finds_the_family_with_its_kind_and_count():
    """Measured on 60 seeds: 60/60 with the right kind and count (exact count in all 60); also 60/60 after the
    HumanML3D feature round trip (pitch within 0.07 deg, turn within 0.7 deg of the raw joints')."""
    hits = [_judged(d, params) for params, d in detections()]
    assert np.mean(hits) >= 0.95, [(p, d.summary) for (p, d), hit in zip(detections(), hits) if not hit]
    exact = [d.attributes.get("count") == params["count"] for params, d in detections()]
    assert np.mean(exact) >= 0.9


def test_the_detector_does_not_fire_on_other_families():
    """Measured: fires on none of 3 motions of each other family (none of 12 either)."""
    module = detector(FAMILY)
    fired = {name: sum(module.detect(Kinematics.of(joints)).present for _, joints in items)
             for name, items in other_samples().items()}
    assert max(fired.values()) <= 1, fired
    assert sum(fired.values()) <= 0.03 * sum(len(items) for items in other_samples().values()), fired


def test_the_action_detector_ignores_bowing_jumping_throwing_and_walking():
    """A bow or a squat dips the head once and slowly, a jump's crouch bends the neck back (the head stays
    level), a throw turns the neck against the trunk once each way, a punch or a walk twists the trunk with the
    head riding on it: none is a nod or a shake."""
    module = detector(FAMILY)
    for name in ("bow", "squat", "jump", "throw", "punch", "walk", "run", "turn", "look_around"):
        if name in other_samples():
            for _, joints in other_samples()[name]:
                assert not module.detect_action(Kinematics.of(joints)).present, name


@pytest.mark.parametrize("lower", ["walk", "run", "squat"])
def test_the_action_detector_finds_nodding_during_other_actions(lower):
    """Composed with the lower-body action: measured 30/30 with walk, run, walk_sideways, side_step, turn,
    squat, sit and stand."""
    lower_module = registry()[lower]
    module = detector(FAMILY)
    hits = total = 0
    for k in range(8):
        rng = np.random.default_rng([9, k])
        body = Body.sample(rng)
        base, upper = lower_module.generate(rng, body), nod.generate(rng, body)
        composed = compose(base, upper, nod.parts(upper.params), rng)
        if composed is None:
            continue
        hits += _judged(module.detect_action(Kinematics.of(realize(composed.track, body))), upper.params)
        total += 1
    assert total >= 5 and hits >= total - 1, (hits, total)
