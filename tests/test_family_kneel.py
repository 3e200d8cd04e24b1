"""The kneel family: its generator, captions and detector (t2lm_jax/corpus/FAMILIES.md)."""

import functools
import importlib

import numpy as np
import reference_humanml3d

from t2lm_jax.corpus.actions import kneel as action
from t2lm_jax.corpus.body import FOOT_POINTS, L_KNEE, PELVIS, R_KNEE, SIDES, ActionSample, Body, realize
from t2lm_jax.corpus.captions import captions_for
from t2lm_jax.corpus.phrasing import render, tag
from t2lm_jax.eval.detectors import kneel as detector
from t2lm_jax.eval.kinematics import Kinematics, runs
from t2lm_jax.families import family_names, spec
from t2lm_jax.motion import T2M_SKELETON

FAMILY = "kneel"
SEEDS = range(60)
OTHER_SEEDS = range(4)
KNEE = {"left": L_KNEE, "right": R_KNEE}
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


def foot_points(joints, side):
    return joints[:, list(FOOT_POINTS[side])]


def lowest_foot(joints):
    """[T] the lowest foot point above the floor (m)."""
    return joints[:, [p for side in SIDES for p in FOOT_POINTS[side]], 1].min(axis=1)


def knee_down(joints, side, height=0.09):
    """[T] that knee joint on the floor."""
    return joints[:, KNEE[side], 1] < height


def test_deterministic_lengths_and_params():
    attributes = spec(FAMILY).attributes
    seen = set()
    for seed in range(30):
        sample, joints = generated(FAMILY, seed)
        if seed < 6:
            again = action.generate(np.random.default_rng([17, seed]), Body.sample(np.random.default_rng([31, seed])))
            np.testing.assert_array_equal(sample.track.angles, again.track.angles)
            assert sample.params == again.params
        assert 41 <= len(joints) <= 196
        assert {k for k in sample.params if not k.startswith("_")} == set(attributes)
        knees, leg = sample.params["knees"], sample.params["leg"]
        assert knees in attributes["knees"]
        assert (leg in attributes["leg"]) if knees == "one" else leg is None
        seen.add((knees, leg))
    assert seen == {("one", "left"), ("one", "right"), ("both", None)}


def test_the_named_knee_goes_down_and_the_body_gets_back_up():
    for seed in range(30):
        sample, joints = generated(FAMILY, seed)
        knees, first = sample.params["knees"], sample.params["_first"]
        scale = np.linalg.norm(joints[0, 4] - joints[0, 1]) / 0.39  # thigh length / the standard one
        down = {side: knee_down(joints, side) for side in SIDES}
        hold = max(b - a for a, b in runs(down[first]))
        assert hold >= 20  # at least 1 s on the floor
        pelvis = joints[:, PELVIS, 1]
        if knees == "one":
            assert sample.params["leg"] == first
            assert not down[OTHER[first]].any()
            assert joints[:, KNEE[OTHER[first]], 1].min() > 0.35 * scale  # the front knee stays up, bent
            front = foot_points(joints, OTHER[first])
            assert np.abs(front - front[:1]).max() < 1e-6  # the front foot never moves
            assert 0.42 * scale < pelvis.min() < 0.62 * scale
        else:
            both = down["left"] & down["right"]
            assert max(b - a for a, b in runs(both)) >= 20
            one_knee = down[first] & ~down[OTHER[first]]
            assert pelvis.min() < np.median(pelvis[one_knee]) - 0.015  # lower on both knees
            assert 0.36 * scale < pelvis.min() < 0.58 * scale
        # the kneeling knee rests at the height of the toes' contact plus its radius, never in the floor
        assert 0.04 < joints[:, [L_KNEE, R_KNEE], 1].min() < 0.075
        # standing at both ends: the pelvis high and both feet flat, still
        for end in (joints[:3], joints[-3:]):
            assert end[:, PELVIS, 1].min() > 0.85 * scale
            assert np.abs(np.diff(end, axis=0)).max() < 2e-3


def test_left_and_right_kneel_the_left_and_the_right_knee():
    lows = {"left": [], "right": []}
    for seed in range(30):
        sample, joints = generated(FAMILY, seed)
        if sample.params["knees"] == "one":
            leg = sample.params["leg"]
            lows[leg].append(joints[:, L_KNEE, 1].min() - joints[:, R_KNEE, 1].min())
    assert lows["left"] and lows["right"]
    assert max(lows["left"]) < -0.3 and min(lows["right"]) > 0.3


def test_feet_do_not_slide_while_planted_and_stay_above_the_floor():
    for seed in range(20):
        sample, joints = generated(FAMILY, seed)
        for index, side in enumerate(SIDES):
            planted = sample.track.planted[:, index] > 0.5
            both = planted[1:] & planted[:-1]
            step = np.linalg.norm(np.diff(foot_points(joints, side), axis=0), axis=-1).max(axis=1)
            assert step[both].max() < 1e-6
        low = lowest_foot(joints)
        assert low.min() > -1e-6 and low.max() < 1e-6  # some foot point (sole or toes) is always on the floor
        assert sample.track.planted.max(axis=1).min() == 1.0  # and some foot always holds still
        speed = np.linalg.norm(np.diff(joints, axis=0), axis=-1) * 20
        assert speed.max() < 3.2  # no jumps (a stepping foot peaks near 3 m/s)


def mirrored(sample):
    params = dict(sample.params)
    if params["leg"] is not None:
        params["leg"] = OTHER[params["leg"]]
    return ActionSample(sample.family, params, sample.track)


def test_captions_are_tagged_contain_a_keyword_and_state_the_knee():
    for seed in range(20):
        sample, _ = generated(FAMILY, seed)
        captions = captions_for(sample, np.random.default_rng(seed))
        assert len({c.caption for c in captions}) == 6
        leg = sample.params["leg"]
        for caption in captions:
            lemmas = [token.split("/")[0] for token in caption.tokens]
            assert set(lemmas) & action.KEYWORDS, caption.caption
            if leg is None:
                assert "left" not in lemmas and "right" not in lemmas
                assert {"both", "other"} & set(lemmas) or "knees" in caption.caption, caption.caption
            else:
                assert leg in lemmas and OTHER[leg] not in lemmas, caption.caption
        twin = captions_for(mirrored(sample), np.random.default_rng(seed))
        assert [c.mirrored() for c in captions] == twin
        for gerund in action.gerunds(sample.params, np.random.default_rng(seed)):
            lemmas = [t.split("/")[0] for t in tag(render(gerund, "phrase", np.random.default_rng(0))).tokens]
            assert set(lemmas) & action.KEYWORDS
            assert (leg in lemmas) if leg else "both" in lemmas


def test_detector_finds_the_family_and_the_knees():
    found = 0
    for seed in SEEDS:
        sample, joints = generated(FAMILY, seed)
        detection = detector.detect(Kinematics.of(joints))
        want = {k: v for k, v in sample.params.items() if not k.startswith("_") and v is not None}
        found += detection.present and detection.attributes == want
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


def test_detector_rejects_knees_off_the_floor():
    sample, joints = generated(FAMILY, 1)
    lifted = joints.copy()
    lifted[:, [L_KNEE, R_KNEE], 1] = np.maximum(lifted[:, [L_KNEE, R_KNEE], 1], 0.2)  # a low lunge or squat
    assert not detector.detect(Kinematics.of(lifted)).present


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
        want = {k: v for k, v in sample.params.items() if not k.startswith("_") and v is not None}
        assert detection.present and detection.attributes == want
