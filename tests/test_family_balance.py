"""The balance family beyond the contract of tests/test_family_contract.py: the other foot is held up while the
named one stays planted, the body balances over it without bouncing, the arms are out or down, the captions
name the foot, the detector reads a mirrored balance as the other foot and rejects bounces and short holds."""

import numpy as np
from family_samples import generated

from t2lm_jax.corpus.actions import balance as action
from t2lm_jax.corpus.body import FOOT_POINTS, L_ANKLE, PELVIS, R_ANKLE, SIDES
from t2lm_jax.corpus.captions import captions_for
from t2lm_jax.eval.detectors import balance as detector
from t2lm_jax.eval.kinematics import Kinematics

FAMILY = "balance"
ANKLE = {"left": L_ANKLE, "right": R_ANKLE}
OTHER = {"left": "right", "right": "left"}


def held(joints, side, height=0.15):
    """[T] the ankle on `side` at least `height` above where it stands."""
    return joints[:, ANKLE[side], 1] - joints[0, ANKLE[side], 1] >= height


def elevation(joints, side):
    wrist, shoulder = (20, 16) if side == "left" else (21, 17)
    arm = joints[:, wrist] - joints[:, shoulder]
    return np.degrees(np.arccos(-arm[:, 1] / np.linalg.norm(arm, axis=-1)))


def test_every_foot_arms_and_lift_turn_up():
    seen = {tuple(generated(FAMILY, seed)[0].params[key] for key in ("foot", "arms", "_lift")) for seed in range(30)}
    assert len(seen) == 8


def test_the_other_foot_is_held_up_while_the_named_foot_stays_planted():
    for seed in range(20):
        sample, joints = generated(FAMILY, seed)
        foot = sample.params["foot"]
        free = OTHER[foot]
        assert sample.track.planted[:, SIDES.index(foot)].min() == 1.0  # so it never moves (the contract)
        up = held(joints, free)
        assert up.sum() >= 2.0 * 20 and not held(joints, foot, 0.01).any()
        assert not up[:5].any() and not up[-5:].any()
        # the free foot comes down where it left
        free_points = joints[:, list(FOOT_POINTS[free])]
        assert np.linalg.norm(free_points[-1] - free_points[0], axis=-1).max() < 0.02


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


def test_captions_and_gerunds_name_the_foot():
    for seed in range(20):
        sample, _ = generated(FAMILY, seed)
        for caption in captions_for(sample, np.random.default_rng(seed)):
            assert sample.params["foot"] in [token.split("/")[0] for token in caption.tokens], caption.caption
        mirrored = dict(sample.params, foot=OTHER[sample.params["foot"]])
        gerunds = action.gerunds(sample.params, np.random.default_rng(seed))
        assert action.gerunds(mirrored, np.random.default_rng(seed)) != gerunds


def test_captions_say_out_for_arms_out():
    for seed in range(20):
        sample, _ = generated(FAMILY, seed)
        for caption in captions_for(sample, np.random.default_rng(seed)):
            words = caption.caption.split()
            if "arms" in words and sample.params["arms"] == "down":
                assert "out" not in words, caption.caption


def test_detector_reads_a_mirrored_balance_as_the_other_foot():
    sample, joints = generated(FAMILY, 3)
    mirrored = joints[:, [0, 2, 1, 3, 5, 4, 6, 8, 7, 9, 11, 10, 12, 14, 13, 15, 17, 16, 19, 18, 21, 20]] * [-1, 1, 1]
    detection = detector.detect(Kinematics.of(mirrored))
    assert detection.present and detection.attributes["foot"] == OTHER[sample.params["foot"]]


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
