"""The limp family (walking with a limp on the left or right leg) beyond the contract of
tests/test_family_contract.py: a slow forward walk, the hurt leg changes the motion, the captions and gerunds
name the hurt leg, the detector tells the leg and never takes a walk for a limp, a limp is a walk, related
detectors do not fire on it (fixed seeds; the numbers measured are in the comments)."""

import numpy as np
import pytest
from family_samples import FEET, FPS, generated, seeded

from t2lm_jax.corpus.actions import limp
from t2lm_jax.corpus.captions import captions_for
from t2lm_jax.corpus.phrasing import render, tag
from t2lm_jax.eval.detectors import detector
from t2lm_jax.eval.kinematics import Kinematics
from t2lm_jax.families import spec

FAMILY = "limp"
OTHER = {"left": "right", "right": "left"}
WALKS = 12  # walks the limp detector must not take for a limp


def sample(seed, leg=None):
    return seeded(FAMILY, seed) if leg is None else seeded(FAMILY, seed, "limp_with", leg)


def inner_stances(track, side):
    """Frames of each planted run of one foot that starts and ends inside the clip."""
    planted = (track.planted[:, ("left", "right").index(side)] > 0.5).astype(int)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], planted, [0]])))
    return [b - a for a, b in zip(edges[::2], edges[1::2]) if a > 0 and b < track.num_frames]


def test_the_leg_is_the_side_and_both_turn_up():
    assert spec(FAMILY).side_attribute == "leg"
    assert {sample(seed)[0].params["leg"] for seed in range(20)} == {"left", "right"}


def test_a_slow_forward_walk():
    """Measured (10 seeds): 0.49-0.72 m/s over the middle half of the clip."""
    for seed in range(10):
        _, joints = sample(seed)
        displacement = joints[-1, 0, [0, 2]] - joints[0, 0, [0, 2]]
        assert displacement[1] > 1.0 and abs(displacement[0]) < 0.15, seed
        speed = np.linalg.norm(np.diff(joints[:, 0, [0, 2]], axis=0), axis=-1) * FPS
        quarter = len(speed) // 4
        assert 0.3 < speed[quarter: len(speed) - quarter].mean() < 0.9, seed


def planted_starts(track, side):
    """First frames of the planted runs of one foot."""
    planted = (track.planted[:, ("left", "right").index(side)] > 0.5).astype(int)
    return [int(t) for t in np.flatnonzero(np.diff(np.concatenate([[0], planted])) == 1)]


def trunk_lean_left(joints):
    """[T] sideways lean of the pelvis->neck line toward the person's left (degrees)."""
    across = joints[:, 1] - joints[:, 2]
    left = across / np.linalg.norm(across, axis=-1, keepdims=True)
    up = joints[:, 12] - joints[:, 0]
    return np.degrees(np.arctan2(np.sum(up * left, axis=-1), up[:, 1]))


def test_the_hurt_leg_changes_the_motion():
    """The hurt leg's stance is shorter than the sound one's (measured over 12 seeds: its planted frames
    0.36-0.5 of the sound leg's), the sound leg's step is shorter (by 5-23 cm, 0.6-0.9 of the hurt leg's) and
    the trunk leans toward the hurt leg while it stands alone (5.7-8.5 deg more than over the sound leg);
    swapping the leg swaps all three."""
    for seed in range(6):
        for leg in ("left", "right"):
            action, joints = sample(seed, leg)
            hurt = np.median(inner_stances(action.track, leg))
            sound = np.median(inner_stances(action.track, OTHER[leg]))
            assert hurt < 0.8 * sound, (seed, leg, hurt, sound)
            lean = trunk_lean_left(joints) * (1 if leg == "left" else -1)
            index = ("left", "right").index(leg)
            middle = np.zeros(len(joints), bool)  # away from the first and last steps
            middle[len(joints) // 4: 3 * len(joints) // 4] = True
            alone = (action.track.planted[:, index] > 0.5) & (action.track.planted[:, 1 - index] < 0.5) & middle
            other_alone = (action.track.planted[:, 1 - index] > 0.5) & (action.track.planted[:, index] < 0.5) & middle
            assert lean[alone].mean() > lean[other_alone].mean() + 3.0, (seed, leg)
            # step lengths: how far each foot lands ahead of the other (cruising: not the standing contacts,
            # the first step or the last two, which slow down to the stop)
            contacts = sorted((a, side, joints[a, FEET[side][0], 2]) for side in ("left", "right")
                              for a in planted_starts(action.track, side))[2:-2]
            ahead = {"left": [], "right": []}
            for (_, s0, z0), (_, s1, z1) in zip(contacts[:-1], contacts[1:]):
                if s0 != s1:
                    ahead[s1].append(z1 - z0)
            assert np.median(ahead[OTHER[leg]]) < np.median(ahead[leg]) - 0.03, (seed, leg, ahead)


def test_captions_and_gerunds_name_the_hurt_leg():
    for seed in range(20):
        action, _ = sample(seed)
        leg = action.params["leg"]
        for caption in captions_for(action, np.random.default_rng(seed)):
            assert f"{leg} leg" in caption.caption and OTHER[leg] not in caption.caption, caption.caption
        for gerund in limp.gerunds(dict(action.params), np.random.default_rng(seed)):
            assert f"{leg} leg" in tag(render(gerund, "phrase", np.random.default_rng(seed))).caption, gerund


def test_the_detector_tells_the_leg_on_either_side():
    """Measured on 60 seeds: 60/60 found with the right leg (also 60/60 after the HumanML3D feature round
    trip); here 10 of each leg."""
    module = detector(FAMILY)
    for leg in ("left", "right"):
        for seed in range(10):
            detection = module.detect(Kinematics.of(sample(seed, leg)[1]))
            assert detection.present and detection.attributes["leg"] == leg, (seed, leg, detection.summary)


def test_the_detector_does_not_take_a_walk_for_a_limp():
    """A walk's stances are even: the detector fires on none of them."""
    module = detector(FAMILY)
    fired = [seed for seed in range(WALKS) if module.detect(Kinematics.of(generated("walk", seed)[1])).present]
    assert not fired, fired


def test_a_limp_is_a_walk():
    """The walk detector also finds a limp (a limp is a walk; measured 40/40), slow (below 1 m/s)."""
    module = detector("walk")
    found = [module.detect(Kinematics.of(sample(seed)[1])) for seed in range(10)]
    assert all(d.present and d.attributes["direction"] == "forward" for d in found), [d.summary for d in found]


@pytest.mark.parametrize("other", ["run", "hop", "skip", "march"])
def test_related_detectors_do_not_fire_on_limping(other):
    module = detector(other)
    fired = [seed for seed in range(20) if module.detect(Kinematics.of(sample(seed)[1])).present]
    assert not fired, (other, fired)
