"""The pick_up family beyond the contract of tests/test_family_contract.py: the named hands reach the floor in
front of the feet and carry the object up, left and right pick with that hand, the feet never move, the captions
and gerunds state the hand, the detector tells a pick-up from a toe touch, a squat, a bow, a kneel and a sit
and needs the reach, the bent legs and the carry."""

import importlib

import numpy as np
from family_samples import elbow_flexion, generated, gerund_lemmas, lemmas_of

from t2lm_jax.corpus.body import L_ELBOW, L_FOOT, L_WRIST, PELVIS, R_ELBOW, R_FOOT, R_WRIST, SIDES, Body, realize
from t2lm_jax.corpus.captions import captions_for
from t2lm_jax.eval.detectors import pick_up as detector
from t2lm_jax.eval.kinematics import Kinematics

FAMILY = "pick_up"
WRIST = {"left": L_WRIST, "right": R_WRIST}
ELBOW = {"left": L_ELBOW, "right": R_ELBOW}
SHOULDER = {"left": 16, "right": 17}
OTHER = {"left": "right", "right": "left"}


def hands_of(sample):
    return SIDES if sample.params["hand"] == "both" else (sample.params["hand"],)


def test_every_hand_turns_up():
    assert {generated(FAMILY, seed)[0].params["hand"] for seed in range(30)} == {"left", "right", "both"}


def test_the_named_hands_reach_the_floor_in_front_of_the_feet_and_carry_the_object_up():
    for seed in range(30):
        sample, joints = generated(FAMILY, seed)
        picking = hands_of(sample)
        scale = np.linalg.norm(joints[0, 4] - joints[0, 1]) / 0.39
        for side in SIDES:
            height = joints[:, WRIST[side], 1]
            low = int(np.argmin(height))
            if side in picking:
                assert height[low] < 0.23  # at the object on the floor
                toes = joints[low, [L_FOOT, R_FOOT], 2].max()
                assert 0.03 < joints[low, WRIST[side], 2] - toes < 0.25  # in front of the feet
                # then up with the object: held in front at the waist to chest, the elbow bent, at the end
                end = joints[-1, WRIST[side]] - joints[-1, PELVIS]
                assert 0.08 * scale < end[1] < 0.4 * scale and end[2] > 0.2 * scale
                assert elbow_flexion(joints, side)[-1] > 50
            else:
                assert height.min() > 0.35  # the other hand braces on its knee, never near the floor
        if len(picking) == 2:
            lows = [int(np.argmin(joints[:, WRIST[s], 1])) for s in SIDES]
            assert abs(lows[0] - lows[1]) <= 3
            width = np.linalg.norm(joints[lows[0], L_WRIST] - joints[lows[0], R_WRIST])
            assert 0.25 < width < 0.5  # at the sides of a box
        # legs and trunk: knees bent deep, trunk pitched 45-78 deg at the bottom; upright at both ends
        kin = Kinematics.of(joints)
        low = int(np.argmin(joints[:, WRIST[picking[0]], 1]))
        pitch, _ = kin.trunk()
        assert kin.knee_flexion("left")[low] > 90 and kin.knee_flexion("right")[low] > 90
        assert 45 < pitch[low] < 78
        assert pitch[:3].max() < 10 and pitch[-3:].max() < 10


def test_left_and_right_pick_with_the_left_and_the_right_hand():
    lower = {"left": [], "right": []}
    for seed in range(30):
        sample, joints = generated(FAMILY, seed)
        if sample.params["hand"] != "both":
            lower[sample.params["hand"]].append(joints[:, L_WRIST, 1].min() - joints[:, R_WRIST, 1].min())
    assert lower["left"] and lower["right"]
    assert max(lower["left"]) < -0.15 and min(lower["right"]) > 0.15


def test_both_feet_are_planted_nothing_is_fast_and_the_ends_are_calm():
    for seed in range(20):
        sample, joints = generated(FAMILY, seed)
        assert sample.track.planted.min() == 1.0  # (a foot planted the whole clip never moves: the contract)
        speed = np.linalg.norm(np.diff(joints, axis=0), axis=-1) * 20
        assert speed.max() < 3.0
        for end in (joints[:3], joints[-3:]):  # calm ends
            assert np.abs(np.diff(end, axis=0)).max() < 2e-3


def test_captions_and_gerunds_state_the_hand():
    for seed in range(20):
        sample, _ = generated(FAMILY, seed)
        hand = sample.params["hand"]
        for caption in captions_for(sample, np.random.default_rng(seed)):
            lemmas = lemmas_of(caption)
            assert {"floor", "ground"} & set(lemmas) or "down" in lemmas, caption.caption
            if hand == "both":
                assert "both" in lemmas and "left" not in lemmas and "right" not in lemmas, caption.caption
            else:
                assert hand in lemmas and OTHER[hand] not in lemmas, caption.caption
        for lemmas in gerund_lemmas(FAMILY, sample.params, seed):
            assert ("both" if hand == "both" else hand) in lemmas


def test_detector_tells_a_pick_up_from_a_toe_touch_a_squat_and_a_bow():
    """The confusable families, more of each: a toe touch reaches as low with straight knees and a
    folded trunk, a squat and a bow bend without the hands reaching the floor, none carries anything up."""
    stretch = importlib.import_module("t2lm_jax.corpus.actions.stretch")
    checked = 0
    for seed in range(40):
        body = Body.sample(np.random.default_rng([5, seed]))
        sample = stretch.generate(np.random.default_rng([6, seed]), body)
        if sample.params["kind"] == "toe_touch":
            assert not detector.detect(Kinematics.of(realize(sample.track, body))).present
            checked += 1
    assert checked >= 5
    for name in ("squat", "bow", "kneel", "sit"):
        for seed in range(8):
            assert not detector.detect(Kinematics.of(generated(name, seed)[1])).present, (name, seed)


def test_detector_needs_the_reach_the_bent_legs_and_the_carry():
    sample, joints = generated(FAMILY, 2)
    picking = hands_of(sample)
    assert detector.detect(Kinematics.of(joints)).present
    high = joints.copy()  # the hands stop short of the floor
    for side in picking:
        high[:, [ELBOW[side], WRIST[side]], 1] = np.maximum(high[:, [ELBOW[side], WRIST[side]], 1], 0.35)
    assert not detector.detect(Kinematics.of(high)).present
    dropped = joints.copy()  # nothing brought up: the arms hang at the end
    last = int(np.argmin(joints[:, WRIST[picking[0]], 1])) + 25
    for side in picking:
        dropped[last:, ELBOW[side]] = dropped[last:, SHOULDER[side]] - np.array([0.0, 0.26, 0.0])
        dropped[last:, WRIST[side]] = dropped[last:, SHOULDER[side]] - np.array([0.0, 0.52, 0.0])
    assert not detector.detect(Kinematics.of(dropped)).present
