"""The skip family (skipping forward, slow or fast) beyond the contract of tests/test_family_contract.py: each foot
steps then hops, it travels forward straight, the speed changes the motion, the captions state the speed, related
detectors do not fire on it (fixed seeds; the numbers measured are in the comments)."""

import numpy as np
import pytest
from family_samples import FPS, body_for, foot_height, seeded

from t2lm_jax.corpus.captions import captions_for
from t2lm_jax.eval.detectors import detector
from t2lm_jax.eval.kinematics import Kinematics

FAMILY = "skip"


def sample(seed, speed=None):
    return seeded(FAMILY, seed) if speed is None else seeded(FAMILY, seed, "skip_with", speed)


def contact_order(track):
    """The feet of the planted runs of the track, in the order they start (the standing feet at the start:
    the one that leaves first comes first)."""
    events = []
    for index, side in enumerate(("left", "right")):
        edges = np.flatnonzero(np.diff(np.concatenate([[0], (track.planted[:, index] > 0.5).astype(int), [0]])))
        events += [(int(a), int(b), side) for a, b in zip(edges[::2], edges[1::2])]
    return [side for _, _, side in sorted(events)]


def test_both_speeds_turn_up():
    assert {sample(seed)[0].params["speed"] for seed in range(20)} == {"slow", "fast"}


def test_each_foot_steps_then_hops():
    """Contacts come in pairs per foot (step, hop): L L R R ... after the leading step, never three in a row,
    with flights (both feet up) between a step and its hop."""
    for seed in range(10):
        action, joints = sample(seed)
        order = contact_order(action.track)
        pairs = sum(a == b for a, b in zip(order[:-1], order[1:]))
        triples = sum(a == b == c for a, b, c in zip(order[:-2], order[1:-1], order[2:]))
        assert pairs >= action.params["_skips"] and triples == 0, (seed, order)
        airborne = np.minimum(foot_height(joints, "left"), foot_height(joints, "right")) > 0.02
        flights = np.sum(np.diff(airborne.astype(int)) == 1)
        assert flights >= action.params["_skips"], seed


def test_travels_forward_straight():
    for seed in range(10):
        _, joints = sample(seed)
        displacement = joints[-1, 0, [0, 2]] - joints[0, 0, [0, 2]]
        assert displacement[1] > 1.5 and abs(displacement[0]) < 0.1, seed  # forward (+z), no drift


def middle_speed(joints):
    speed = np.linalg.norm(np.diff(joints[:, 0, [0, 2]], axis=0), axis=-1) * FPS
    quarter = len(speed) // 4
    return float(speed[quarter: len(speed) - quarter].mean())


def test_the_speed_changes_the_motion():
    """Measured (6 seeds, middle half of the clip): slow 0.96-1.18 m/s, fast 1.46-1.72 m/s (and 1.5-1.7
    against 1.8-2.0 step-hops per second)."""
    for seed in range(6):
        slow, fast = sample(seed, "slow")[1], sample(seed, "fast")[1]
        assert middle_speed(slow) * 1.15 < middle_speed(fast), seed
        assert middle_speed(fast) < 1.95 * body_for(seed).leg_length / 0.821  # below a run's speed


def test_captions_state_the_speed():
    words = {"slow": ("slow", "easy", "leisurely", "gently"), "fast": ("quick", "fast", "brisk")}
    for seed in range(20):
        action, _ = sample(seed)
        speed = action.params["speed"]
        other = "fast" if speed == "slow" else "slow"
        for caption in captions_for(action, np.random.default_rng(seed)):
            assert any(word in caption.caption for word in words[speed]), caption.caption
            assert not any(word in caption.caption for word in words[other]), caption.caption


@pytest.mark.parametrize("other", ["walk", "run", "hop", "jump"])
def test_related_detectors_do_not_fire_on_skipping(other):
    """A skip is not a walk (it has flights), not a run (slower, and each foot lands twice), not a hop (both
    feet take turns) and not a jump (the feet leave one at a time)."""
    module = detector(other)
    fired = [seed for seed in range(20) if module.detect(Kinematics.of(sample(seed)[1])).present]
    assert not fired, (other, fired)
