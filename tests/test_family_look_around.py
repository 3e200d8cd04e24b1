"""The look_around family (looking to one side, or around both ways) beyond the contract of
tests/test_family_contract.py: only the head and the trunk turn, that way, "around" looks both ways count times
in order, the look is held at a human speed, the captions state direction and count, the head turn survives
HumanML3D's skeleton, the action detector ignores walking and running and finds a look during locomotion (fixed
seeds; the numbers measured are in the docstrings)."""

import functools

import family_samples
import numpy as np
import pytest
from family_samples import FPS, action_found, found_in_compositions, generated, seeded

from t2lm_jax.corpus.actions import look_around
from t2lm_jax.corpus.captions import captions_for
from t2lm_jax.corpus.phrasing import CaptionError
from t2lm_jax.eval.detectors import detector
from t2lm_jax.eval.detectors.look_around import head_angles
from t2lm_jax.eval.kinematics import Kinematics

FAMILY = "look_around"
NECK, HEAD, L_COLLAR, R_COLLAR, L_HIP, R_HIP = 12, 15, 13, 14, 1, 2
SWAP = {"left": "right", "right": "left"}
COUNT_WORDS = {2: ("twice", "two", "2", "couple")}

sample = functools.partial(seeded, FAMILY)  # (sample, joints) of a seed
samples_where = functools.partial(family_samples.samples_where, FAMILY)  # the first samples with these params


def head_sideways(joints):
    """[T] metres the head joint is to the body's left of the neck joint (the clip faces +z throughout)."""
    return joints[:, HEAD, 0] - joints[:, NECK, 0]


def shoulder_turn_deg(joints):
    """[T] degrees the collar line is turned to the left against the hip line."""
    collars, hips = joints[:, L_COLLAR] - joints[:, R_COLLAR], joints[:, L_HIP] - joints[:, R_HIP]
    return np.degrees(np.arctan2(-collars[:, 2], collars[:, 0]) - np.arctan2(-hips[:, 2], hips[:, 0]))


def test_counts_first_sides_and_yaws_follow_the_direction():
    directions = set()
    for seed in range(30):
        action, _ = sample(seed)
        count = action.params["count"]
        assert isinstance(count, int) and (1 <= count <= 2 if action.params["direction"] == "around" else count == 1)
        assert action.params["_first"] in ("left", "right")
        if action.params["direction"] != "around":
            assert action.params["_first"] == action.params["direction"]
        assert 50 <= action.params["_yaw_deg"] <= 80
        directions.add(action.params["direction"])
    assert directions == {"left", "right", "around"}


def test_feet_stay_planted_and_the_body_in_place():
    for seed in range(10):
        action, joints = sample(seed)
        assert action.track.planted.min() == 1.0
        assert np.abs(joints[:, 0] - joints[0, 0]).max() < 0.01  # the pelvis stays put: only the head turns
        speed = np.linalg.norm(np.diff(joints, axis=0), axis=-1) * FPS
        assert speed[:2].max() < 0.05 and speed[-2:].max() < 0.05, seed  # calm start and end


def test_the_side_turns_the_head_and_the_trunk_that_way():
    """The head joint moves 2-2.6 cm to the side looked at (a 50-80 deg turn of the head, the joint sitting
    0.25 of the head bone ahead of the neck) and the shoulders turn 10-20 deg after it; never the other way."""
    for side, sign in (("left", 1.0), ("right", -1.0)):
        for action, joints in samples_where(5, direction=side):
            sideways = sign * head_sideways(joints)
            assert 0.015 < sideways.max() < 0.03 and sideways.min() > -0.002, (side, sideways.max())
            turn = sign * shoulder_turn_deg(joints)
            assert 8 < turn.max() < 22 and turn.min() > -1, (side, turn.max())


def _excursions(signal, threshold):
    """How often a signal goes beyond +threshold and beyond -threshold (separate runs)."""
    counts = []
    for values in (signal, -signal):
        above = values > threshold
        counts.append(int(np.sum(np.diff(above.astype(int)) == 1) + above[0]))
    return counts


def test_around_looks_both_ways_count_times_each_in_order():
    for count in (1, 2):
        for action, joints in samples_where(4, direction="around", count=count):
            left, right = _excursions(head_sideways(joints), 0.01)
            assert left == right == count, (action.params, left, right)
            first = np.flatnonzero(np.abs(head_sideways(joints)) > 0.01)[0]
            assert (head_sideways(joints)[first] > 0) == (action.params["_first"] == "left")
    for direction in ("left", "right"):
        for action, joints in samples_where(4, direction=direction):
            assert sorted(_excursions(head_sideways(joints), 0.01)) == [0, 1]


def test_the_look_is_held_and_turns_at_a_human_speed():
    """Each look holds the head still for 0.4 s or more; the head turns at most ~350 deg/s (side to side)."""
    for seed in range(12):
        action, joints = sample(seed)
        yaw = head_angles(Kinematics.of(joints))["yaw"]
        assert np.abs(np.diff(yaw)).max() * FPS < 380, seed
        held = np.abs(yaw) > 0.9 * np.abs(yaw).max()
        assert held.sum() >= 8, seed


def _says_the_direction(action, caption):
    words = caption.caption.rstrip(".").replace(",", "").split()
    direction = action.params["direction"]
    if direction != "around":
        return direction in words and SWAP[direction] not in words
    return ("around" in words or "both" in words or "each" in words or "other" in words
            or {"left", "right"} <= set(words) or "side" in words)


def test_captions_state_the_direction_and_count():
    for seed in range(20):
        action, _ = sample(seed)
        for caption in captions_for(action, np.random.default_rng(seed)):
            assert _says_the_direction(action, caption), (action.params, caption.caption)
            words = set(caption.caption.rstrip(".").replace(",", "").split())
            if action.params["direction"] == "around" and action.params["count"] == 2:
                assert words & set(COUNT_WORDS[2]), caption.caption
            if action.params["direction"] == "around" and action.params["count"] == 1:
                assert not words & {"twice", "two", "couple", "times"}, caption.caption
            if action.params["_yaw_deg"] < look_around.OVER_SHOULDER_DEG:
                assert "shoulder" not in words or action.params["direction"] == "around", caption.caption


def test_bad_params_are_rejected_by_the_phrasings():
    for params in ({"direction": "up", "count": 1, "_first": "left"},
                   {"direction": "left", "count": 2, "_first": "left"},
                   {"direction": "left", "count": 1, "_first": "right"},
                   {"direction": "around", "count": 3, "_first": "left"}):
        with pytest.raises(CaptionError):
            look_around.phrasings(params, np.random.default_rng(0))


def test_parts_are_the_head():
    assert look_around.parts(sample(0)[0].params) == frozenset({"head"})


def test_one_side_judges_no_count():
    """A look to one side is once: its count is not judged (measured on 60 seeds: 60/60 found with the right
    direction, and count for "around"; also 60/60 after the HumanML3D feature round trip)."""
    assert detector(FAMILY).expected_from_params({"direction": "left", "count": 1}) == {"direction": "left"}


def on_target_bones(joints):
    """The joints with HumanML3D's target bone lengths and every bone's direction kept: what the feature
    round trip does to a clip (its uniform skeleton step), without the JAX compile."""
    from t2lm_jax.motion import T2M_SKELETON

    lengths = np.asarray(T2M_SKELETON.target_bone_lengths, np.float64)
    out = np.array(joints, np.float64)
    for joint, parent in enumerate(T2M_SKELETON.parents):
        if parent >= 0:
            bone = joints[:, joint] - joints[:, parent]
            out[:, joint] = out[:, parent] + bone / np.linalg.norm(bone, axis=-1, keepdims=True) * lengths[joint]
    return out


def test_the_head_turn_survives_the_feature_round_trip():
    """The head's turn reads the same (to under 1 deg) on the target skeleton of HumanML3D's features, although
    its unequal collars roll the raw collar line by ~2 deg there (~8 deg of fake head turn if not taken out).
    Measured through the full round trip (`features_and_joints`) on 60 seeds: neck yaw within 0.7 deg, pitch
    within 0.07 deg, 60/60 detected right."""
    for seed in range(12):
        action, joints = sample(seed)
        retargeted = on_target_bones(joints)
        before, after = head_angles(Kinematics.of(joints)), head_angles(Kinematics.of(retargeted))
        assert np.abs(before["neck_yaw"] - after["neck_yaw"]).max() < 1.0
        assert np.abs(before["yaw"] - after["yaw"]).max() < 3.0
        assert action_found(FAMILY, detector(FAMILY).detect(Kinematics.of(retargeted)), action.params), action.params


def test_the_action_detector_ignores_walking_and_running():
    module = detector(FAMILY)
    for name in ("walk", "run", "walk_sideways", "turn", "stand"):
        for seed in range(3):
            assert not module.detect_action(Kinematics.of(generated(name, seed)[1])).present, (name, seed)


@pytest.mark.parametrize("lower", ["walk", "run", "turn"])
def test_the_action_detector_finds_a_look_during_locomotion(lower):
    """Composed with the lower-body action (its legs, path and trunk counter-rotation): measured 28/28 walk,
    29/29 run, 19/19 turn, 26/26 sideways walks, 21/21 side steps, 28/28 squats, 27/27 sits."""
    hits, _, total = found_in_compositions(FAMILY, lower)
    assert total >= 5 and hits >= total - 1, (hits, total)
