"""The push family (pushing something heavy away with both hands, or pulling it in) beyond the contract of
tests/test_family_contract.py: the legs stay at rest, both hands go out in a push and in in a pull at chest
height, the trunk leans into it, the count is the number of effort strokes, the captions state kind and count,
the detector does not take arms raised forward for a push and the action detector finds pushes during other
actions (fixed seeds; the numbers measured are in the docstrings)."""

import functools

import family_samples
import numpy as np
import pytest
from family_samples import FPS, elbow_flexion, found_in_compositions, seeded

from t2lm_jax.corpus.actions import push, registry
from t2lm_jax.corpus.body import ActionSample, Body, realize
from t2lm_jax.corpus.captions import captions_for
from t2lm_jax.corpus.phrasing import CaptionError
from t2lm_jax.eval.detectors import detector
from t2lm_jax.eval.kinematics import Kinematics

FAMILY = "push"
LEG_JOINTS = [1, 2, 4, 5, 7, 8, 10, 11]
PELVIS, NECK = 0, 12
SHOULDER = {"left": 16, "right": 17}
WRIST = {"left": 20, "right": 21}
COUNT_WORDS = {1: set(), 2: {"twice", "two", "2", "couple"}, 3: {"three", "3", "few"}}
PUSH_LEMMAS = {"push", "shove", "press"}
PULL_LEMMAS = {"pull", "drag", "haul", "heave"}

sample = functools.partial(seeded, FAMILY)  # (sample, joints) of a seed
samples_where = functools.partial(family_samples.samples_where, FAMILY)  # the first samples with these params


def reach(joints, side):
    """[T] how far the wrist is ahead of its shoulder (m; the clip faces +z)."""
    return joints[:, WRIST[side], 2] - joints[:, SHOULDER[side], 2]


def height(joints, side):
    return joints[:, WRIST[side], 1] - joints[:, SHOULDER[side], 1]


def test_one_to_three_strokes_and_every_combination_turns_up():
    seen = set()
    for seed in range(40):
        action, _ = sample(seed)
        assert 1 <= action.params["count"] <= 3
        assert len(action.params["_strokes"]) == action.params["count"]
        seen.add((action.params["kind"], action.params["count"]))
    assert len(seen) == 6


def test_feet_planted_legs_at_rest_calm_ends():
    for seed in range(10):
        action, joints = sample(seed)
        assert action.track.planted.min() == 1.0
        assert np.abs(action.track.angles[:, LEG_JOINTS]).max() == 0.0
        speed = np.linalg.norm(np.diff(joints, axis=0), axis=-1) * FPS
        assert speed[:2].max() < 0.1 and speed[-2:].max() < 0.1, seed
        assert speed[:, [WRIST["left"], WRIST["right"]]].max() < 2.0  # effort strokes are slow


def test_both_hands_go_out_in_a_push_and_come_in_in_a_pull_at_chest_height():
    """Measured on 15 seeds each: in each effort stroke both wrists travel 0.27-0.41 m (out for a push, in for
    a pull), stay 0.04-0.26 m below the shoulders, and both elbows open (push) or close (pull) by 73-108 deg."""
    for kind, sign in (("push", 1.0), ("pull", -1.0)):
        for action, joints in samples_where(10, kind=kind):
            for start, end in action.params["_strokes"]:
                for side in ("left", "right"):
                    travel = sign * (reach(joints, side)[end] - reach(joints, side)[start])
                    assert 0.2 < travel < 0.45, (action.params, side, travel)
                    assert -0.35 < height(joints, side)[start: end + 1].min()
                    assert height(joints, side)[start: end + 1].max() < 0.05
                    opened = sign * (elbow_flexion(joints, side)[start] - elbow_flexion(joints, side)[end])
                    assert opened > 50, (action.params, side, opened)


def test_the_trunk_leans_into_a_push_and_back_from_a_pull():
    """The neck moves 0.04-0.08 m forward (relative to the pelvis) by the end of a push, back by the end of a
    pull (measured on 15 seeds each)."""
    for kind, sign in (("push", 1.0), ("pull", -1.0)):
        for action, joints in samples_where(6, kind=kind):
            lean = joints[:, NECK, 2] - joints[:, PELVIS, 2]
            start, end = action.params["_strokes"][0]
            assert sign * (lean[end] - lean[0]) > 0.03, (action.params, lean[end] - lean[0])


def test_count_is_the_number_of_effort_strokes():
    """While both hands are at chest height, their mean reach crosses halfway between the chest and arms' length
    outward once per push (inward once per pull), with a hysteresis of 0.05 m."""
    for count in (1, 2, 3):
        for action, joints in samples_where(4, count=count):
            sign = 1.0 if action.params["kind"] == "push" else -1.0
            at_chest = (height(joints, "left") > -0.35) & (height(joints, "right") > -0.35)
            signal = sign * 0.5 * (reach(joints, "left") + reach(joints, "right"))[at_chest]
            middle = 0.5 * (signal.min() + signal.max())
            strokes, high = 0, signal[0] > middle
            for value in signal:
                if not high and value > middle + 0.05:
                    strokes, high = strokes + 1, True
                elif high and value < middle - 0.05:
                    high = False
            assert strokes == count, (action.params, strokes)


def test_captions_state_kind_and_count():
    for seed in range(20):
        action, _ = sample(seed)
        kind, count = action.params["kind"], action.params["count"]
        for caption in captions_for(action, np.random.default_rng(seed)):
            lemmas = {token.split("/")[0] for token in caption.tokens}
            words = set(caption.caption.rstrip(".").replace(",", "").split())
            assert lemmas & (PUSH_LEMMAS if kind == "push" else PULL_LEMMAS), caption.caption
            assert not lemmas & (PULL_LEMMAS if kind == "push" else PUSH_LEMMAS), caption.caption
            for other, spoken in COUNT_WORDS.items():
                if other != count:
                    assert not words & spoken, caption.caption
            assert count == 1 or words & COUNT_WORDS[count], caption.caption
            assert not words & {"left", "right"}, caption.caption


def test_bad_params_are_rejected_by_the_phrasings():
    for params in ({"kind": "lift", "count": 1}, {"kind": "push", "count": 0}, {"kind": "pull", "count": 4},
                   {"count": 1}):
        with pytest.raises(CaptionError):
            captions_for(ActionSample(FAMILY, params, None), np.random.default_rng(0))


def test_parts_are_both_arms():
    assert push.parts(sample(0)[0].params) == frozenset({"left_arm", "right_arm"})


def test_the_detector_does_not_fire_on_arms_raised_forward():
    """Both arms raised straight forward and held (raise_arms): measured 0 of 30."""
    module, raise_module = detector(FAMILY), registry()["raise_arms"]
    tried = 0
    for k in range(80):
        body = Body.sample(np.random.default_rng([31, k]))
        action = raise_module.generate(np.random.default_rng([32, k]), body)
        if action.params["direction"] != "forward":
            continue
        tried += 1
        assert not module.detect_action(Kinematics.of(realize(action.track, body))).present, action.params
        if tried == 12:
            break
    assert tried == 12


@pytest.mark.parametrize("lower", ["walk", "squat", "stand"])
def test_the_action_detector_finds_pushes_during_other_actions(lower):
    """Composed with the lower-body action: measured 20/20 each with walk, squat, stand, run and sit; the plain
    lower action is a push in none of those."""
    hits, plain, total = found_in_compositions(FAMILY, lower)
    assert total >= 5 and hits >= total - 1 and plain == 0, (hits, plain, total)
