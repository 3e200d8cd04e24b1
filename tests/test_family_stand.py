"""The stand family beyond the contract of tests/test_family_contract.py: both feet stay put, a weight shift
moves the body over each foot, the arms hang, the captions state the posture, the detector rejects a standing
clip with something done."""

import numpy as np
import pytest
from family_samples import generated

from t2lm_jax.corpus.body import L_ANKLE, PELVIS, R_ANKLE
from t2lm_jax.corpus.captions import captions_for
from t2lm_jax.eval.detectors import stand as detector
from t2lm_jax.eval.kinematics import Kinematics

FAMILY = "stand"


def lateral_offset(joints):
    """[T] pelvis sideways from the middle of the ankles (m, + left; the clips face +z)."""
    return joints[:, PELVIS, 0] - 0.5 * (joints[:, L_ANKLE, 0] + joints[:, R_ANKLE, 0])


def test_both_postures_turn_up_and_the_seconds_are_the_length():
    for seed in range(30):
        sample, joints = generated(FAMILY, seed)
        assert sample.params["_seconds"] == round(len(joints) / 20, 2)
    postures = {generated(FAMILY, seed)[0].params["posture"] for seed in range(30)}
    assert postures == {"relaxed", "weight_shift"}


def test_both_feet_are_planted_the_whole_clip():
    assert all(generated(FAMILY, seed)[0].track.planted.min() == 1.0 for seed in range(20))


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


def test_captions_state_the_posture_and_no_side():
    for seed in range(20):
        sample, _ = generated(FAMILY, seed)
        for caption in captions_for(sample, np.random.default_rng(seed)):
            lemmas = {token.split("/")[0] for token in caption.tokens}
            assert ("weight" in lemmas) == (sample.params["posture"] == "weight_shift"), caption.caption
            assert "left" not in lemmas and "right" not in lemmas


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
