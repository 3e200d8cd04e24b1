"""The pick_up family: its generator, captions and detector (t2lm_jax/corpus/FAMILIES.md)."""

import functools
import importlib

import numpy as np
import reference_humanml3d

from t2lm_jax.corpus.actions import pick_up as action
from t2lm_jax.corpus.body import (
    FOOT_POINTS, L_ELBOW, L_FOOT, L_WRIST, PELVIS, R_ELBOW, R_FOOT, R_WRIST, SIDES, ActionSample, Body, realize,
)
from t2lm_jax.corpus.captions import captions_for
from t2lm_jax.corpus.phrasing import render, tag
from t2lm_jax.eval.detectors import pick_up as detector
from t2lm_jax.eval.kinematics import Kinematics
from t2lm_jax.families import family_names, spec
from t2lm_jax.motion import T2M_SKELETON

FAMILY = "pick_up"
SEEDS = range(60)
OTHER_SEEDS = range(4)
WRIST = {"left": L_WRIST, "right": R_WRIST}
ELBOW = {"left": L_ELBOW, "right": R_ELBOW}
SHOULDER = {"left": 16, "right": 17}
OTHER = {"left": "right", "right": "left"}


@functools.lru_cache(maxsize=None)
def generated(family, seed):
    """(sample, joints) of one seed of a family (its body from its own stream)."""
    module = importlib.import_module(f"t2lm_jax.corpus.actions.{family}")
    body = Body.sample(np.random.default_rng([31, seed]))
    sample = module.generate(np.random.default_rng([17, seed]), body)
    return sample, realize(sample.track, body)


def other_families():
    """Every other family whose corpus and detector modules are there (others may be in progress)."""
    names = []
    for name in family_names():
        try:
            importlib.import_module(f"t2lm_jax.corpus.actions.{name}")
            importlib.import_module(f"t2lm_jax.eval.detectors.{name}")
        except ModuleNotFoundError:
            continue
        if name != FAMILY:
            names.append(name)
    return names


def hands_of(sample):
    return SIDES if sample.params["hand"] == "both" else (sample.params["hand"],)


def elbow_flexion(joints, side):
    upper = joints[:, SHOULDER[side]] - joints[:, ELBOW[side]]
    fore = joints[:, WRIST[side]] - joints[:, ELBOW[side]]
    cos = np.sum(upper * fore, -1) / np.linalg.norm(upper, axis=-1) / np.linalg.norm(fore, axis=-1)
    return 180 - np.degrees(np.arccos(np.clip(cos, -1, 1)))


def test_deterministic_lengths_and_params():
    attributes = spec(FAMILY).attributes
    hands = set()
    for seed in range(30):
        sample, joints = generated(FAMILY, seed)
        if seed < 6:
            again = action.generate(np.random.default_rng([17, seed]), Body.sample(np.random.default_rng([31, seed])))
            np.testing.assert_array_equal(sample.track.angles, again.track.angles)
            assert sample.params == again.params
        assert 41 <= len(joints) <= 196
        assert {k for k in sample.params if not k.startswith("_")} == set(attributes)
        assert sample.params["hand"] in attributes["hand"]
        hands.add(sample.params["hand"])
    assert hands == {"left", "right", "both"}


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


def test_feet_stay_planted_and_nothing_goes_through_the_floor():
    for seed in range(20):
        sample, joints = generated(FAMILY, seed)
        assert sample.track.planted.min() == 1.0
        for side in SIDES:
            points = joints[:, list(FOOT_POINTS[side])]
            assert np.abs(points - points[:1]).max() < 1e-6  # no sliding, no lifting
        assert joints[:, :, 1].min() > -1e-6  # no joint below the floor (hands included)
        speed = np.linalg.norm(np.diff(joints, axis=0), axis=-1) * 20
        assert speed.max() < 3.0
        for end in (joints[:3], joints[-3:]):  # calm ends
            assert np.abs(np.diff(end, axis=0)).max() < 2e-3


def mirrored(sample):
    params = dict(sample.params)
    if params["hand"] != "both":
        params["hand"] = OTHER[params["hand"]]
    return ActionSample(sample.family, params, sample.track)


def test_captions_are_tagged_contain_a_keyword_and_state_the_hand():
    for seed in range(20):
        sample, _ = generated(FAMILY, seed)
        captions = captions_for(sample, np.random.default_rng(seed))
        assert len({c.caption for c in captions}) == 6
        hand = sample.params["hand"]
        for caption in captions:
            lemmas = [token.split("/")[0] for token in caption.tokens]
            assert set(lemmas) & action.KEYWORDS, caption.caption
            assert {"floor", "ground"} & set(lemmas) or "down" in lemmas, caption.caption
            if hand == "both":
                assert "both" in lemmas and "left" not in lemmas and "right" not in lemmas, caption.caption
            else:
                assert hand in lemmas and OTHER[hand] not in lemmas, caption.caption
        twin = captions_for(mirrored(sample), np.random.default_rng(seed))
        assert [c.mirrored() for c in captions] == twin
        for gerund in action.gerunds(sample.params, np.random.default_rng(seed)):
            lemmas = [t.split("/")[0] for t in tag(render(gerund, "phrase", np.random.default_rng(0))).tokens]
            assert set(lemmas) & action.KEYWORDS
            assert ("both" if hand == "both" else hand) in lemmas


def test_detector_finds_the_family_and_the_hand():
    found = 0
    for seed in SEEDS:
        sample, joints = generated(FAMILY, seed)
        detection = detector.detect(Kinematics.of(joints))
        found += detection.present and detection.attributes == {"hand": sample.params["hand"]}
    assert found >= 0.95 * len(SEEDS)


def test_detector_does_not_fire_on_other_families():
    others = other_families()
    assert len(others) >= 10
    fired = {}
    for name in others:
        hits = sum(detector.detect(Kinematics.of(generated(name, seed)[1])).present for seed in OTHER_SEEDS)
        if hits:
            fired[name] = hits
    assert sum(fired.values()) <= 0.03 * len(OTHER_SEEDS) * len(others), fired
    assert all(hits <= 1 for hits in fired.values()), fired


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
        if name in other_families():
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


def round_trip(joints):
    """Joints after HumanML3D's features and back (the numpy reference of `features_and_joints`, which
    agrees with it to 1e-6 m here and needs no compilation)."""
    skeleton = T2M_SKELETON
    features, _ = reference_humanml3d.process_file(
        joints, skeleton.raw_offsets, skeleton.kinematic_chains, skeleton.face_joints, skeleton.foot_left,
        skeleton.foot_right, skeleton.lower_legs, skeleton.target_offsets(), skeleton.contact_threshold)
    return reference_humanml3d.recover_from_ric(features, 22)


def test_detector_after_the_feature_round_trip():
    for seed in range(12):
        sample, joints = generated(FAMILY, seed)
        detection = detector.detect(Kinematics.of(round_trip(joints)))
        assert detection.present and detection.attributes == {"hand": sample.params["hand"]}
