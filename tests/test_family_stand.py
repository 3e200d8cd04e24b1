"""The stand family: its generator, captions and detector (t2lm_jax/corpus/FAMILIES.md)."""

import functools
import importlib

import numpy as np
import pytest

from t2lm_jax.corpus.actions import stand as action
from t2lm_jax.corpus.body import FOOT_POINTS, L_ANKLE, PELVIS, R_ANKLE, SIDES, Body, realize
from t2lm_jax.corpus.captions import captions_for
from t2lm_jax.corpus.phrasing import render, tag
from t2lm_jax.eval.detectors import stand as detector
from t2lm_jax.eval.kinematics import Kinematics
from t2lm_jax.families import family_names, spec

FAMILY = "stand"
SEEDS = range(60)
OTHER_SEEDS = 4  # samples of each other family


@functools.lru_cache(maxsize=None)
def generated(family, seed):
    """(sample, joints) of one seed of a family (its body from its own stream)."""
    module = importlib.import_module(f"t2lm_jax.corpus.actions.{family}")
    body = Body.sample(np.random.default_rng([31, seed]))
    sample = module.generate(np.random.default_rng([17, seed]), body)
    return sample, realize(sample.track, body)


def other_families():
    """Every other family whose corpus module is there (others may be in progress)."""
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


def lateral_offset(joints):
    """[T] pelvis sideways from the middle of the ankles (m, + left; the clips face +z)."""
    return joints[:, PELVIS, 0] - 0.5 * (joints[:, L_ANKLE, 0] + joints[:, R_ANKLE, 0])


def test_deterministic_lengths_and_params():
    attributes = spec(FAMILY).attributes
    for seed in range(30):
        sample, joints = generated(FAMILY, seed)
        if seed < 5:
            again = action.generate(np.random.default_rng([17, seed]), Body.sample(np.random.default_rng([31, seed])))
            np.testing.assert_array_equal(sample.track.angles, again.track.angles)
            assert sample.params == again.params
        assert 41 <= len(joints) <= 196
        assert {k for k in sample.params if not k.startswith("_")} == set(attributes)
        assert sample.params["posture"] in attributes["posture"]
        assert sample.params["_seconds"] == round(len(joints) / 20, 2)
    postures = {generated(FAMILY, seed)[0].params["posture"] for seed in range(30)}
    assert postures == {"relaxed", "weight_shift"}


def test_feet_stay_planted_and_on_the_floor():
    for seed in range(20):
        sample, joints = generated(FAMILY, seed)
        assert sample.track.planted.min() == 1.0
        for side in SIDES:
            points = joints[:, list(FOOT_POINTS[side])]
            assert np.abs(points - points[:1]).max() < 1e-6  # no sliding, no lifting
        assert joints[:, :, 1].min() > -1e-6


def test_the_body_moves_a_little_and_a_weight_shift_moves_it_over_each_foot():
    for seed in range(20):
        sample, joints = generated(FAMILY, seed)
        offset = lateral_offset(joints)
        knees = joints[:, [4, 5]]  # knee joints: a bent free knee comes forward
        if sample.params["posture"] == "relaxed":
            assert np.abs(offset).max() < 0.01
            assert np.ptp(joints[:, PELVIS, 2]) < 0.03
        else:
            assert offset.max() > 0.035 and offset.min() < -0.035  # over the left foot, then the right
            assert np.ptp(knees[:, :, 2]) > 0.02
        assert np.ptp(joints[:, PELVIS, 1]) < 0.02
        # calm ends: the neutral stance, nothing moving
        for end in (joints[:3], joints[-3:]):
            assert np.abs(np.diff(end, axis=0)).max() < 2e-3


def test_arms_hang_and_move_slowly():
    for seed in range(20):
        _, joints = generated(FAMILY, seed)
        for wrist, shoulder in ((20, 16), (21, 17)):
            arm = joints[:, wrist] - joints[:, shoulder]
            elevation = np.degrees(np.arccos(-arm[:, 1] / np.linalg.norm(arm, axis=-1)))
            assert elevation.max() < 25
            assert np.linalg.norm(np.diff(joints[:, wrist], axis=0), axis=-1).max() * 20 < 0.3


def test_captions_are_tagged_contain_a_keyword_and_state_the_posture():
    for seed in range(20):
        sample, _ = generated(FAMILY, seed)
        captions = captions_for(sample, np.random.default_rng(seed))
        assert len({c.caption for c in captions}) == 6
        for caption in captions:
            lemmas = {token.split("/")[0] for token in caption.tokens}
            assert lemmas & action.KEYWORDS, caption.caption
            assert ("weight" in lemmas) == (sample.params["posture"] == "weight_shift"), caption.caption
            assert "left" not in lemmas and "right" not in lemmas
            assert caption.mirrored() == caption
        for gerund in action.gerunds(sample.params, np.random.default_rng(seed)):
            tokens = tag(render(gerund, "phrase", np.random.default_rng(0))).tokens
            assert {token.split("/")[0] for token in tokens} & action.KEYWORDS


def test_detector_finds_the_family_and_its_posture():
    found = 0
    for seed in SEEDS:
        sample, joints = generated(FAMILY, seed)
        detection = detector.detect(Kinematics.of(joints))
        found += detection.present and detection.attributes == {"posture": sample.params["posture"]}
    assert found >= 0.95 * len(SEEDS)


def test_detector_does_not_fire_on_other_families():
    others = other_families()
    assert len(others) >= 10
    fired = {}
    for name in others:
        hits = sum(detector.detect(Kinematics.of(generated(name, seed)[1])).present for seed in range(OTHER_SEEDS))
        if hits:
            fired[name] = hits
    assert sum(fired.values()) <= 0.03 * OTHER_SEEDS * len(others), fired


def test_other_detectors_do_not_fire_on_standing():
    fired = {}
    for seed in range(20):
        kin = Kinematics.of(generated(FAMILY, seed)[1])
        for name in other_families():
            if importlib.import_module(f"t2lm_jax.eval.detectors.{name}").detect(kin).present:
                fired[name] = fired.get(name, 0) + 1
    assert not fired, fired


@pytest.mark.parametrize("change", ["step", "squat", "arm", "tiptoe"])
def test_detector_rejects_a_standing_clip_with_something_done(change):
    sample, joints = generated(FAMILY, 1)
    joints = joints.copy()
    frames = np.arange(len(joints))
    bump = np.clip(1 - np.abs(frames - len(joints) / 2) / 10, 0, 1)[:, None]
    if change == "step":  # the left foot steps 20 cm forward
        joints[:, [7, 10], 2] += 0.2 * np.clip((frames - len(joints) / 2) / 8, 0, 1)[:, None]
    elif change == "squat":
        joints[:, :7, 1] -= 0.12 * bump
        joints[:, 9:, 1] -= 0.12 * bump
    elif change == "arm":  # the right wrist and elbow swing out fast
        joints[:, [19, 21], 0] -= 0.35 * bump
    else:  # both ankles rise 5 cm: heels up
        joints[:, [7, 8], 1] += 0.05 * bump
    assert not detector.detect(Kinematics.of(joints)).present
