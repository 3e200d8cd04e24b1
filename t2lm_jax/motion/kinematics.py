"""Inverse and forward kinematics on a `Skeleton`, in HumanML3D's conventions (jax.numpy).

Joint arrays are [..., T, J, 3] and quaternion arrays [..., T, J, 4], any leading batch shape.
Every function is jit/vmap friendly (the kinematic tree is static Python data).

Two HumanML3D quirks are kept on purpose, because the dataset's features were made with them:
- Every chain starts from the root rotation, so the first rotation of the arm chains (which
  start at spine3) is expressed relative to the root, not to spine3; FK composes the same way.
- `inverse_kinematics` sets the root rotation of the first frame to the identity; the feature
  recovery (`features_to_joints`) assumes exactly that.
"""

from __future__ import annotations

import functools

import jax.numpy as jnp
import numpy as np

from t2lm_jax.motion import rotations as rot
from t2lm_jax.motion.skeleton import Skeleton

# scipy.ndimage.gaussian_filter1d's default truncation (radius = int(truncate * sigma + 0.5)).
_GAUSSIAN_TRUNCATE = 4.0
SMOOTH_FORWARD_SIGMA = 20.0


@functools.lru_cache(maxsize=8)
def _gaussian_weights(sigma: float) -> np.ndarray:
    radius = int(_GAUSSIAN_TRUNCATE * sigma + 0.5)
    taps = np.arange(-radius, radius + 1, dtype=np.float64)
    weights = np.exp(-0.5 * taps**2 / sigma**2)
    return weights / weights.sum()


def gaussian_smooth_time(values, sigma: float = SMOOTH_FORWARD_SIGMA):
    """Gaussian filter along axis -2 of [..., T, C], edge values repeated at both ends.

    Equals scipy.ndimage.gaussian_filter1d(values, sigma, axis=-2, mode='nearest').
    """
    values = rot._float(values)
    weights = _gaussian_weights(float(sigma))
    radius = (len(weights) - 1) // 2
    num_frames = values.shape[-2]
    pad = [(0, 0)] * values.ndim
    pad[-2] = (radius, radius)
    padded = jnp.pad(values, pad, mode="edge")
    out = jnp.zeros_like(values)
    for k, weight in enumerate(weights):
        out = out + weight * padded[..., k:k + num_frames, :]
    return out


def _normalize(v):
    return v / jnp.sqrt(jnp.sum(v * v, axis=-1, keepdims=True))


def forward_direction(joints, across_pairs, smooth: bool = False):
    """Unit horizontal facing direction [..., T, 3] from two left-right joint pairs.

    across = (j[a0] - j[b0]) + (j[a1] - j[b1]) for across_pairs ((a0, b0), (a1, b1)); forward =
    up x across, optionally smoothed over time (sigma 20 frames), then normalised.
    """
    (a0, b0), (a1, b1) = across_pairs
    across = (joints[..., a0, :] - joints[..., b0, :]) + (joints[..., a1, :] - joints[..., b1, :])
    across = _normalize(across)
    up = jnp.array([0.0, 1.0, 0.0], across.dtype)
    forward = jnp.cross(jnp.broadcast_to(up, across.shape), across)
    if smooth:
        forward = gaussian_smooth_time(forward)
    return _normalize(forward)


def ik_across_pairs(skeleton: Skeleton):
    """The left-right pairs HumanML3D's `inverse_kinematics_np` uses.

    Quirk kept for identical numerics: it unpacks the face joints (r_hip, l_hip, r_sdr, l_sdr) as
    (l_hip, r_hip, ...), so its hip vector points the opposite way to its shoulder vector. Shoulders
    are wider than hips, so the sum still points to the person's right.
    """
    r_hip, l_hip, r_sdr, l_sdr = skeleton.face_joints
    return ((l_hip, r_hip), (r_sdr, l_sdr))


def root_across_pairs(skeleton: Skeleton):
    """The left-right pairs `process_file` uses to face the first frame to +Z (no quirk)."""
    r_hip, l_hip, r_sdr, l_sdr = skeleton.face_joints
    return ((r_hip, l_hip), (r_sdr, l_sdr))


def inverse_kinematics(joints, skeleton: Skeleton, smooth_forward: bool = False):
    """Local joint rotations [..., T, J, 4] that put the raw offsets onto the bones of `joints`.

    HumanML3D's `Skeleton.inverse_kinematics_np`: the root rotation turns the (optionally smoothed)
    facing direction to +Z, the first frame's root rotation is the identity, and each bone's local
    rotation is inv(R_parent) * between(raw_offset, bone direction) along every kinematic chain.
    """
    joints = rot._float(joints)
    forward = forward_direction(joints, ik_across_pairs(skeleton), smooth=smooth_forward)
    target = jnp.broadcast_to(jnp.array([0.0, 0.0, 1.0], joints.dtype), forward.shape)
    root_quat = rot.qbetween(forward, target)
    identity = jnp.array([1.0, 0.0, 0.0, 0.0], joints.dtype)
    root_quat = root_quat.at[..., 0, :].set(identity)

    raw = jnp.asarray(skeleton.raw_offsets, joints.dtype)
    local = [None] * skeleton.num_joints
    local[0] = root_quat
    for chain in skeleton.kinematic_chains:
        global_rot = root_quat
        for parent, child in zip(chain[:-1], chain[1:]):
            bone = _normalize(joints[..., child, :] - joints[..., parent, :])
            rest = jnp.broadcast_to(raw[child], bone.shape)
            rot_rest_to_bone = rot.qbetween(rest, bone)
            local_rot = rot.qmul(rot.qinv(global_rot), rot_rest_to_bone)
            local[child] = local_rot
            global_rot = rot.qmul(global_rot, local_rot)
    return jnp.stack(local, axis=-2)


def forward_kinematics(local_quats, root_positions, offsets, skeleton: Skeleton, use_root_rotation=True):
    """Joint positions [..., T, J, 3] from local rotations [..., T, J, 4] and root positions [..., T, 3].

    HumanML3D's `Skeleton.forward_kinematics_np`: offsets [J, 3] (or broadcastable to
    [..., T, J, 3]) are bone vectors in the rest pose; along every chain the rotation accumulates
    from the root rotation (or the identity when use_root_rotation is False).
    """
    local_quats = rot._float(local_quats)
    dtype = local_quats.dtype
    offsets = jnp.broadcast_to(jnp.asarray(offsets, dtype), local_quats.shape[:-1] + (3,))
    positions = [None] * skeleton.num_joints
    positions[0] = jnp.asarray(root_positions, dtype)
    for chain in skeleton.kinematic_chains:
        if use_root_rotation:
            global_rot = local_quats[..., 0, :]
        else:
            global_rot = jnp.broadcast_to(jnp.array([1.0, 0.0, 0.0, 0.0], dtype), local_quats[..., 0, :].shape)
        for parent, child in zip(chain[:-1], chain[1:]):
            global_rot = rot.qmul(global_rot, local_quats[..., child, :])
            positions[child] = rot.qrot(global_rot, offsets[..., child, :]) + positions[parent]
    return jnp.stack(positions, axis=-2)


def uniform_skeleton(joints, skeleton: Skeleton):
    """Retargets `joints` [..., T, J, 3] onto the skeleton's target bone lengths.

    HumanML3D's `uniform_skeleton`: root trajectory scaled by the ratio of the target to the source
    lower-leg lengths (first frame), rotations from IK, positions from FK with the target offsets.
    """
    joints = rot._float(joints)
    parents = np.array(skeleton.parents)
    first = joints[..., 0, :, :]
    lengths = []
    for leg in skeleton.lower_legs:
        bone = jnp.linalg.norm(first[..., leg, :] - first[..., parents[leg], :], axis=-1)
        raw_abs_max = float(np.abs(skeleton.raw_offsets[leg]).max())
        lengths.append(bone * raw_abs_max)
    target = skeleton.target_offsets()
    target_leg = sum(float(np.abs(target[leg]).max()) for leg in skeleton.lower_legs)
    scale = target_leg / (lengths[0] + lengths[1])
    root = joints[..., 0, :] * scale[..., None, None]
    local = inverse_kinematics(joints, skeleton, smooth_forward=False)
    return forward_kinematics(local, root, target, skeleton)


__all__ = [
    "gaussian_smooth_time", "forward_direction", "inverse_kinematics", "forward_kinematics",
    "uniform_skeleton", "SMOOTH_FORWARD_SIGMA",
]
