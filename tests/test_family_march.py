"""The march family (marching in place, high knees) beyond the contract of tests/test_family_contract.py: it
stays in place, the style changes the motion, both knees come up in front, the captions state the style, related
detectors do not fire on it (fixed seeds; the numbers measured are in the comments)."""

import numpy as np
import pytest
from family_samples import FPS, foot_height, seeded

from t2lm_jax.corpus.body import ActionSample
from t2lm_jax.corpus.captions import captions_for
from t2lm_jax.corpus.phrasing import CaptionError
from t2lm_jax.eval.detectors import detector
from t2lm_jax.eval.kinematics import Kinematics

FAMILY = "march"


def sample(seed, style=None):
    return seeded(FAMILY, seed) if style is None else seeded(FAMILY, seed, "march_with", style)


def test_both_styles_turn_up():
    assert {sample(seed)[0].params["style"] for seed in range(20)} == {"march", "high_knees"}


def test_in_place():
    for seed in range(10):
        _, joints = sample(seed)
        assert np.linalg.norm(joints[-1, 0, [0, 2]] - joints[0, 0, [0, 2]]) < 0.05  # no travel
        assert np.abs(joints[:, 0, [0, 2]] - joints[0, 0, [0, 2]]).max() < 0.08  # sway only


def _lift_stats(joints):
    """(highest foot lift in m, lifts per second, frames with both feet off the floor)."""
    heights = np.stack([foot_height(joints, side) for side in ("left", "right")], -1)
    up = heights > 0.05
    lifts = sum(int(np.sum(np.diff(up[:, i].astype(int)) == 1)) for i in range(2))
    active = np.flatnonzero(up.any(axis=1))
    seconds = (active[-1] - active[0]) / FPS
    return float(heights.max()), lifts / seconds, int(np.sum(heights.min(axis=1) > 0.02))


def test_the_style_changes_the_motion():
    """High knees lift the feet higher, faster and with flights; marching keeps a foot down.
    Measured (6 seeds): march lifts the feet 0.24-0.36 m at 1.8-2.3 lifts/s without flight frames; high knees
    0.42-0.51 m at 2.5-3.0 lifts/s with 6-20 flight frames."""
    for seed in range(6):
        walk_height, walk_rate, walk_flight = _lift_stats(sample(seed, "march")[1])
        run_height, run_rate, run_flight = _lift_stats(sample(seed, "high_knees")[1])
        assert 0.15 < walk_height < run_height, seed
        assert walk_rate * 1.15 < run_rate, seed
        assert walk_flight == 0 and run_flight > 0, seed


def test_both_legs_lift_in_turn():
    for seed in range(6):
        action, joints = sample(seed)
        for side in ("left", "right"):
            assert foot_height(joints, side).max() > 0.15
        # the knee comes up in front: the knee well ahead of the hip at the highest lift
        for hip, knee in ((1, 4), (2, 5)):
            ahead = joints[:, knee, 2] - joints[:, hip, 2]
            assert ahead.max() > 0.25, seed


def test_captions_state_the_style():
    for seed in range(20):
        action, _ = sample(seed)
        for caption in captions_for(action, np.random.default_rng(seed)):
            text = caption.caption
            if action.params["style"] == "march":
                assert "march" in text or "knee" in text, text
                assert not any(word in text for word in ("jog", "run", "high knees")), text
            else:
                assert "high knees" in text or ("knees" in text and ("jog" in text or "run" in text)), text
                assert "march" not in text, text


@pytest.mark.parametrize("other", ["walk", "run", "hop", "jump", "kick", "turn", "side_step"])
def test_related_detectors_do_not_fire_on_marching(other):
    """Marching in place is not a walk or a run (they travel), not a hop (both feet lift), not a jump (the feet
    leave in turn), not a kick (the foot stays under the knee) and not a turn or a side step."""
    module = detector(other)
    fired = [seed for seed in range(20) if module.detect(Kinematics.of(sample(seed)[1])).present]
    assert not fired, (other, fired)


def test_a_march_sample_without_style_is_rejected_by_the_phrasings():
    with pytest.raises(CaptionError):
        captions_for(ActionSample(FAMILY, {"style": "shuffle"}, None), np.random.default_rng(0))
