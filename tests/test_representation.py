"""joints_to_features / features_to_joints / mirroring against the numpy HumanML3D re-statement."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.test_util import check_grads

import reference_humanml3d as ref
from motion_fixtures import synthetic_clip
from t2lm_jax import T2LMError
from t2lm_jax.motion import (
    T2M_SKELETON,
    FeatureLayout,
    canonical_joints,
    features_to_joints,
    joints_to_features,
    mirror_features,
    mirror_joints,
)

SK = T2M_SKELETON
LAYOUT = FeatureLayout(22)
jit_features = joints_to_features  # jitted itself (static skeleton)


def reference(joints, skeleton=SK):
    return ref.process_file(
        joints, skeleton.raw_offsets, skeleton.kinematic_chains, skeleton.face_joints, skeleton.foot_left,
        skeleton.foot_right, skeleton.lower_legs, skeleton.target_offsets(), skeleton.contact_threshold,
    )


def test_layout():
    assert LAYOUT.dim == 263 and FeatureLayout(21).dim == 251
    assert FeatureLayout.from_dim(263).joints_num == 22
    assert FeatureLayout.from_dim(251).joints_num == 21
    assert (LAYOUT.ric, LAYOUT.rotations, LAYOUT.local_velocity, LAYOUT.foot_contacts) == (
        slice(4, 67), slice(67, 193), slice(193, 259), slice(259, 263))
    with pytest.raises(T2LMError, match="264"):
        FeatureLayout.from_dim(264)


@pytest.mark.parametrize("seed,turn", [(0, 1.0), (1, -2.0), (2, 0.3)])
def test_joints_to_features_matches_reference_float64(seed, turn):
    joints = synthetic_clip(seed, num_frames=80, turn=turn)
    expected, _ = reference(joints)
    with jax.enable_x64():
        got = np.asarray(jit_features(joints, skeleton=SK))
    assert got.shape == (79, 263) and got.dtype == np.float64
    not_rot = np.ones(263, bool)
    not_rot[LAYOUT.rotations] = False
    np.testing.assert_allclose(got[:, not_rot], expected[:, not_rot], atol=1e-9)
    # The 6-D block is float32 in HumanML3D: one float32 rounding step apart at most.
    np.testing.assert_allclose(got[:, LAYOUT.rotations], expected[:, LAYOUT.rotations], atol=3e-7)
    assert 0 < expected[:, LAYOUT.foot_contacts].sum() < expected[:, LAYOUT.foot_contacts].size


def test_joints_to_features_float32():
    joints = synthetic_clip(3, num_frames=80)
    expected, _ = reference(joints)
    got = np.asarray(jit_features(joints.astype(np.float32), skeleton=SK))
    assert got.dtype == np.float32
    body = slice(0, LAYOUT.foot_contacts.start)
    np.testing.assert_allclose(got[:, body], expected[:, body], atol=5e-5)
    # Contacts are thresholded; float32 rounding may flip a value sitting on the threshold.
    assert np.mean(got[:, LAYOUT.foot_contacts] == expected[:, LAYOUT.foot_contacts]) > 0.98


def test_features_to_joints_matches_reference_and_round_trips():
    joints = synthetic_clip(4, num_frames=90, turn=2.5)
    expected_features, global_positions = reference(joints)
    recovered_ref = ref.recover_from_ric(expected_features, 22)
    recovered = np.asarray(features_to_joints(expected_features.astype(np.float32)))
    np.testing.assert_allclose(recovered, recovered_ref, atol=2e-5)
    # Round trip: the processed positions (floor, origin, facing) come back, frame 0..T-2.
    round_trip = np.asarray(features_to_joints(jit_features(joints.astype(np.float32), skeleton=SK)))
    error_mm = 1000 * np.linalg.norm(round_trip - global_positions[:-1], axis=-1)
    assert error_mm.max() < 0.05, error_mm.max()


def test_heading_wrap_quirk_is_kept():
    """Turning through 'facing backward' (relative to frame 0) hits HumanML3D's arcsin wrap.

    The features equal HumanML3D's; recovery then rotates the rest of the clip wrongly, as it
    does for the dataset's own files.
    """
    joints = synthetic_clip(5, num_frames=120, turn=5.0)
    expected, global_positions = reference(joints)
    with jax.enable_x64():
        got = np.asarray(jit_features(joints, skeleton=SK))
        fixed = np.asarray(jit_features(joints, skeleton=SK, fix_heading_wrap=True))
        canonical = np.asarray(canonical_joints(joints, SK))
    np.testing.assert_allclose(got[:, :4], expected[:, :4], atol=1e-9)
    np.testing.assert_allclose(canonical, global_positions, atol=1e-9)
    error = np.linalg.norm(np.asarray(features_to_joints(got)) - global_positions[:-1], axis=-1)
    assert error.max() > 0.05  # the wrap frame breaks the recovered heading from there on
    # The opt-in fix changes the rotation velocity on the wrap frame only, and round-trips.
    changed = np.flatnonzero(np.abs(fixed - got).max(axis=0) > 1e-9)
    np.testing.assert_array_equal(changed, [0])
    assert np.sum(np.abs(fixed[:, 0] - got[:, 0]) > 1e-9) == 1
    error = np.linalg.norm(np.asarray(features_to_joints(fixed)) - global_positions[:-1], axis=-1)
    assert error.max() < 1e-6


def test_length_buckets_are_exact():
    joints = synthetic_clip(7, num_frames=70, turn=1.0)
    with jax.enable_x64():
        exact = np.asarray(joints_to_features(joints, SK, length_bucket=None))
        bucketed = np.asarray(joints_to_features(joints, SK, length_bucket=64))  # padded to 128 frames
    assert bucketed.shape == exact.shape == (69, 263)
    np.testing.assert_allclose(bucketed, exact, atol=1e-12)


def test_batched_jit_vmap_and_gradients():
    clips = np.stack([synthetic_clip(s, num_frames=40) for s in range(3)]).astype(np.float32)
    batched = np.asarray(jit_features(clips, skeleton=SK))
    mapped = np.asarray(jax.jit(jax.vmap(lambda j: joints_to_features(j, SK)))(clips))
    for b in range(3):
        single = np.asarray(jit_features(clips[b], skeleton=SK))
        # float32, differently fused programs: a few ulps of unit-scale values.
        np.testing.assert_allclose(batched[b], single, atol=2e-5)
        np.testing.assert_allclose(mapped[b], single, atol=2e-5)
    joints = jax.jit(features_to_joints, static_argnames="joints_num")(batched)
    assert joints.shape == (3, 39, 22, 3)
    with jax.enable_x64():
        features = jnp.asarray(batched[0, :12], jnp.float64)
        check_grads(lambda f: features_to_joints(f).sum(axis=(-1, -2)) @ jnp.arange(12.0), (features,),
                    order=1, modes=["rev"], atol=1e-6, rtol=1e-6)
        grad = jax.grad(lambda f: jnp.sum(features_to_joints(f) ** 2))(features)
    assert np.all(np.isfinite(grad)) and np.abs(grad[:, 0]).sum() > 0


def symmetric(skeleton):
    lengths = skeleton.target_bone_lengths.copy()
    mapping = np.array(skeleton.mirror_map)
    return dataclasses.replace(skeleton, target_bone_lengths=(lengths + lengths[mapping]) / 2)


def test_mirroring():
    # A left-right symmetric body: HumanML3D's scale ratio uses the right leg (joints 5 and 8) only.
    joints = synthetic_clip(6, num_frames=60, turn=1.5, symmetric=True)
    np.testing.assert_allclose(mirror_joints(mirror_joints(joints)), joints, atol=0)
    features = np.asarray(jit_features(joints.astype(np.float32), skeleton=SK))
    np.testing.assert_allclose(mirror_features(mirror_features(features)), features, atol=0)
    # Mirroring commutes with the features on a left-right symmetric target skeleton.
    sym = symmetric(SK)
    with jax.enable_x64():
        direct = np.asarray(joints_to_features(np.asarray(mirror_joints(joints)), sym))
        via_features = np.asarray(mirror_features(joints_to_features(joints, sym), sym))
    np.testing.assert_allclose(via_features, direct, atol=1e-6)
    # The mirrored motion's joints are the mirror of the recovered joints.
    np.testing.assert_allclose(features_to_joints(mirror_features(features)),
                               mirror_joints(features_to_joints(features)), atol=1e-5)
    # On HumanML3D's own target skeleton, whose right leg is 1 cm shorter than its left, the two
    # differ by that order (measured 23.6 mm max on this clip).
    direct = np.asarray(features_to_joints(jit_features(np.asarray(mirror_joints(joints)), skeleton=SK)))
    via = np.asarray(features_to_joints(mirror_features(features)))
    assert np.abs(direct - via).max() < 0.03


def test_errors():
    with pytest.raises(T2LMError, match=r"\[\.\.\., T, 22, 3\]"):
        joints_to_features(np.zeros((10, 21, 3)))
    with pytest.raises(T2LMError, match="at least 2 frames"):
        joints_to_features(np.zeros((1, 22, 3)))
    with pytest.raises(T2LMError, match="263"):
        features_to_joints(np.zeros((10, 262)))
    with pytest.raises(T2LMError, match="no target bone lengths"):
        from t2lm_jax.motion import KIT_SKELETON
        joints_to_features(np.zeros((3, 21, 3)), KIT_SKELETON)


def test_kit_skeleton_21_joints_matches_reference():
    from t2lm_jax.motion import KIT_SKELETON

    rest = synthetic_clip(8, num_frames=2, skeleton=KIT_SKELETON.with_target_bone_lengths(
        np.r_[0.0, np.full(20, 0.2)]), bone_scale=1.0)[0]
    kit = KIT_SKELETON.with_target_from_pose(rest)
    joints = synthetic_clip(9, num_frames=50, skeleton=kit, turn=0.8)
    expected, global_positions = reference(joints, kit)
    with jax.enable_x64():
        got = np.asarray(joints_to_features(joints, kit))
        recovered = np.asarray(features_to_joints(got, joints_num=21))
        fixed = np.asarray(joints_to_features(joints, kit, fix_heading_wrap=True))
        recovered_fixed = np.asarray(features_to_joints(fixed, joints_num=21))
    assert got.shape == (49, 251)
    layout = FeatureLayout(21)
    np.testing.assert_allclose(got[:, : layout.rotations.start], expected[:, : layout.rotations.start], atol=1e-9)
    np.testing.assert_allclose(got[:, layout.rotations], expected[:, layout.rotations], atol=3e-7)
    np.testing.assert_allclose(got[:, layout.local_velocity.start:], expected[:, layout.local_velocity.start:], atol=1e-9)
    np.testing.assert_allclose(recovered, ref.recover_from_ric(expected, 21), atol=1e-9)
    # KIT's raw offsets put its right side at +x, so a rest-pose body faces -Z to HumanML3D's IK and
    # this clip's heading crosses the wrap; with the fix the positions come back exactly.
    np.testing.assert_allclose(recovered_fixed, global_positions[:-1], atol=1e-9)


def test_round_trip_on_every_deepmimic_clip():
    """Real mocap: recovery reproduces the canonical positions (measured max 0.0011 mm, float32)."""
    from t2lm_jax.motion import deepmimic_to_t2m, list_deepmimic_clips

    worst_mm = {}
    for name in list_deepmimic_clips():
        joints = deepmimic_to_t2m(name)
        recovered = np.asarray(features_to_joints(joints_to_features(joints)))
        canonical = np.asarray(canonical_joints(joints))[:-1]
        worst_mm[name] = 1000 * np.linalg.norm(recovered - canonical, axis=-1).max()
    assert len(worst_mm) == 20
    assert max(worst_mm.values()) < 0.01, worst_mm
