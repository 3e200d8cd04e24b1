"""IK, FK, the smoothing filter and skeleton retargeting against the numpy re-statement."""

import jax
import numpy as np
import pytest
from scipy.ndimage import gaussian_filter1d

import reference_humanml3d as ref
from motion_fixtures import synthetic_clip
from t2lm_jax.motion import T2M_SKELETON, forward_kinematics, inverse_kinematics, kinematics, uniform_skeleton

SK = T2M_SKELETON


@pytest.mark.parametrize("num_frames", [7, 300])
def test_gaussian_smooth_time_equals_scipy(num_frames):
    values = np.random.default_rng(num_frames).normal(size=(num_frames, 3))
    expected = gaussian_filter1d(values, 20, axis=0, mode="nearest")
    with jax.enable_x64():
        np.testing.assert_allclose(kinematics.gaussian_smooth_time(values), expected, atol=1e-12)
    np.testing.assert_allclose(kinematics.gaussian_smooth_time(values.astype(np.float32)), expected, atol=1e-5)


@pytest.mark.parametrize("smooth", [False, True])
def test_inverse_kinematics_matches_reference(smooth):
    joints = synthetic_clip(0, num_frames=50)
    expected = ref.ik(joints, SK.raw_offsets, SK.kinematic_chains, SK.face_joints, smooth)
    with jax.enable_x64():
        got = np.asarray(inverse_kinematics(joints, SK, smooth_forward=smooth))
    np.testing.assert_allclose(got, expected, atol=1e-10)
    np.testing.assert_allclose(got[0, 0], [1, 0, 0, 0], atol=0)  # HumanML3D's frame-0 identity


def test_ik_then_fk_reproduces_positions():
    joints = synthetic_clip(1, num_frames=40)
    # The clip's own (constant) bone vectors in the rest directions.
    lengths = SK.bone_lengths(joints[0])
    offsets = SK.raw_offsets * lengths[:, None]
    with jax.enable_x64():
        local = inverse_kinematics(joints, SK)
        again = np.asarray(forward_kinematics(local, joints[:, 0], offsets, SK))
    np.testing.assert_allclose(again, joints, atol=1e-9)
    # float32: sub-micrometre.
    local32 = inverse_kinematics(joints.astype(np.float32), SK)
    again32 = np.asarray(forward_kinematics(local32, joints[:, 0], offsets, SK))
    np.testing.assert_allclose(again32, joints, atol=5e-6)


def test_fk_matches_reference_and_batches():
    rng = np.random.default_rng(3)
    quats = rng.normal(size=(2, 10, 22, 4))
    quats /= np.linalg.norm(quats, axis=-1, keepdims=True)
    root = rng.normal(size=(2, 10, 3))
    offsets = SK.target_offsets()
    with jax.enable_x64():
        got = np.asarray(forward_kinematics(quats, root, offsets, SK))
        vmapped = np.asarray(jax.vmap(lambda q, r: forward_kinematics(q, r, offsets, SK))(quats, root))
    for b in range(2):
        np.testing.assert_allclose(got[b], ref.fk(quats[b], root[b], offsets, SK.kinematic_chains), atol=1e-10)
    np.testing.assert_allclose(vmapped, got, atol=1e-12)


def test_uniform_skeleton_gives_target_bone_lengths():
    joints = synthetic_clip(2, num_frames=30, bone_scale=1.3)
    with jax.enable_x64():
        uniform = np.asarray(uniform_skeleton(joints, SK))
    lengths = SK.bone_lengths(uniform)
    np.testing.assert_allclose(lengths, np.broadcast_to(SK.target_bone_lengths, lengths.shape), atol=1e-9)
    # Root path is scaled by the lower-leg ratio of the first frame.
    first = SK.bone_lengths(joints[0])
    ratio = (SK.target_bone_lengths[5] + SK.target_bone_lengths[8]) / (first[5] + first[8])
    np.testing.assert_allclose(uniform[:, 0], joints[:, 0] * ratio, atol=1e-9)
