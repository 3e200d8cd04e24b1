"""The balance family: its generator, captions and detector (t2lm_jax/corpus/FAMILIES.md)."""

import functools
import importlib

import numpy as np

from t2lm_jax.corpus.actions import balance as action
from t2lm_jax.corpus.body import FOOT_POINTS, L_ANKLE, PELVIS, R_ANKLE, SIDES, ActionSample, Body, realize
from t2lm_jax.corpus.captions import captions_for
from t2lm_jax.eval.detectors import balance as detector
from t2lm_jax.eval.kinematics import Kinematics
from t2lm_jax.families import family_names, spec

FAMILY = "balance"
SEEDS = range(60)
OTHER_SEEDS = 4  # samples of each other family
ANKLE = {"left": L_ANKLE, "right": R_ANKLE}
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


def held(joints, side, height=0.15):
    """[T] the ankle on `side` at least `height` above where it stands."""
    return joints[:, ANKLE[side], 1] - joints[0, ANKLE[side], 1] >= height


def elevation(joints, side):
    wrist, shoulder = (20, 16) if side == "left" else (21, 17)
    arm = joints[:, wrist] - joints[:, shoulder]
    return np.degrees(np.arccos(-arm[:, 1] / np.linalg.norm(arm, axis=-1)))


def test_deterministic_lengths_and_params():
    attributes = spec(FAMILY).attributes
    seen = set()
    for seed in range(30):
        sample, joints = generated(FAMILY, seed)
        if seed < 5:
            again = action.generate(np.random.default_rng([17, seed]), Body.sample(np.random.default_rng([31, seed])))
            np.testing.assert_array_equal(sample.track.angles, again.track.angles)
            assert sample.params == again.params
        assert 41 <= len(joints) <= 196
        assert {k for k in sample.params if not k.startswith("_")} == set(attributes)
        assert sample.params["foot"] in attributes["foot"] and sample.params["arms"] in attributes["arms"]
        seen.add((sample.params["foot"], sample.params["arms"], sample.params["_lift"]))
    assert len(seen) == 8


def test_the_other_foot_is_held_up_while_the_named_foot_stays_planted():
    for seed in range(20):
        sample, joints = generated(FAMILY, seed)
        foot = sample.params["foot"]
        free = OTHER[foot]
        stance_points = joints[:, list(FOOT_POINTS[foot])]
        assert np.abs(stance_points - stance_points[:1]).max() < 1e-6  # never slides, never lifts
        assert sample.track.planted[:, SIDES.index(foot)].min() == 1.0
        up = held(joints, free)
        assert up.sum() >= 2.0 * 20 and not held(joints, foot, 0.01).any()
        assert not up[:5].any() and not up[-5:].any()
        # the free foot slides nowhere while planted and comes down where it left
        planted = sample.track.planted[:, SIDES.index(free)] > 0.5
        both = planted[1:] & planted[:-1]
        free_points = joints[:, list(FOOT_POINTS[free])]
        assert np.abs(np.diff(free_points, axis=0)[both]).max() < 1e-6
        assert np.linalg.norm(free_points[-1] - free_points[0], axis=-1).max() < 0.02
        assert joints[:, :, 1].min() > -1e-6


def test_the_body_balances_over_the_stance_foot_without_bouncing():
    for seed in range(20):
        sample, joints = generated(FAMILY, seed)
        foot = sample.params["foot"]
        up = held(joints, OTHER[foot], 0.1)
        offset = joints[up, PELVIS, 0] - joints[up, ANKLE[foot], 0]
        assert np.abs(offset).max() < 0.03  # the pelvis is over the stance foot ...
        top = joints[:, ANKLE[OTHER[foot]], 1]
        middle = np.flatnonzero(top >= top.max() - 0.01)  # the hold, not the lift and the lowering
        assert len(middle) >= 30 and np.ptp(joints[middle, PELVIS, 1]) < 0.015  # ... and does not bounce (no hop)
        free_ankle = joints[middle, ANKLE[OTHER[foot]]] - joints[middle, PELVIS]
        assert np.linalg.norm(np.diff(free_ankle, axis=0), axis=-1).max() * 20 < 0.4  # held, not kicked


def test_arms_out_or_down():
    for seed in range(20):
        sample, joints = generated(FAMILY, seed)
        up = held(joints, OTHER[sample.params["foot"]])
        for side in SIDES:
            lifted = np.median(elevation(joints, side)[up])
            if sample.params["arms"] == "out":
                assert lifted > 55
            else:
                assert lifted < 30
            assert elevation(joints, side)[:3].max() < 25


def test_captions_are_tagged_name_the_foot_and_mirror():
    swap = {"left": "right", "right": "left"}
    for seed in range(20):
        sample, _ = generated(FAMILY, seed)
        captions = captions_for(sample, np.random.default_rng(seed))
        assert len({c.caption for c in captions}) == 6
        for caption in captions:
            lemmas = [token.split("/")[0] for token in caption.tokens]
            assert set(lemmas) & action.KEYWORDS, caption.caption
            assert sample.params["foot"] in lemmas, caption.caption
        mirrored = dict(sample.params, foot=swap[sample.params["foot"]])
        again = captions_for(ActionSample(FAMILY, mirrored, None), np.random.default_rng(seed))
        assert again == [c.mirrored() for c in captions]
        gerunds = action.gerunds(sample.params, np.random.default_rng(seed))
        assert action.gerunds(mirrored, np.random.default_rng(seed)) != gerunds


def test_captions_say_out_for_arms_out():
    for seed in range(20):
        sample, _ = generated(FAMILY, seed)
        for caption in captions_for(sample, np.random.default_rng(seed)):
            words = caption.caption.split()
            if "arms" in words and sample.params["arms"] == "down":
                assert "out" not in words, caption.caption


def test_detector_finds_the_family_with_its_foot_and_arms():
    found = 0
    for seed in SEEDS:
        sample, joints = generated(FAMILY, seed)
        detection = detector.detect(Kinematics.of(joints))
        found += detection.present and detection.attributes == {"foot": sample.params["foot"],
                                                                 "arms": sample.params["arms"]}
    assert found >= 0.95 * len(SEEDS)


def test_detector_reads_a_mirrored_balance_as_the_other_foot():
    sample, joints = generated(FAMILY, 3)
    mirrored = joints[:, [0, 2, 1, 3, 5, 4, 6, 8, 7, 9, 11, 10, 12, 14, 13, 15, 17, 16, 19, 18, 21, 20]] * [-1, 1, 1]
    detection = detector.detect(Kinematics.of(mirrored))
    assert detection.present and detection.attributes["foot"] == OTHER[sample.params["foot"]]


def test_detector_does_not_fire_on_other_families():
    others = other_families()
    assert len(others) >= 10
    fired = {}
    for name in others:
        hits = sum(detector.detect(Kinematics.of(generated(name, seed)[1])).present for seed in range(OTHER_SEEDS))
        if hits:
            fired[name] = hits
    assert sum(fired.values()) <= 0.03 * OTHER_SEEDS * len(others), fired


def test_other_detectors_do_not_fire_on_a_balance():
    fired = {}
    for seed in range(20):
        kin = Kinematics.of(generated(FAMILY, seed)[1])
        for name in other_families():
            if importlib.import_module(f"t2lm_jax.eval.detectors.{name}").detect(kin).present:
                fired[name] = fired.get(name, 0) + 1
    assert not fired, fired


def test_detector_rejects_bounces_and_a_short_hold():
    sample, joints = generated(FAMILY, 0)
    up = np.flatnonzero(held(joints, OTHER[sample.params["foot"]], 0.07))
    bouncing = joints.copy()
    frames = np.arange(len(joints))
    bounce = 0.04 * np.maximum(np.sin(2 * np.pi * frames / 11), 0.0) * ((frames > up[0]) & (frames < up[-1]))
    bouncing[:, :, 1] += bounce[:, None]  # the whole body leaves the floor every 0.55 s: hops
    assert not detector.detect(Kinematics.of(bouncing)).present
    short = joints.copy()
    keep = up[0] + 20  # the foot back on the floor after 1 s
    short[keep:up[-1] + 1] = joints[up[-1] + 1]
    assert not detector.detect(Kinematics.of(short)).present
