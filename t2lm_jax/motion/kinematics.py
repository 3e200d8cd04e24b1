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

import jax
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
    weights = jnp.asarray(_gaussian_weights(float(sigma)), values.dtype)
    radius = (weights.shape[0] - 1) // 2
    pad = [(0, 0)] * values.ndim
    pad[-2] = (radius, radius)
    padded = jnp.pad(values, pad, mode="edge")
    # One correlation over time for every leading index and channel: [N, 1, T + 2r] * [1, 1, 2r + 1].
    channels_first = jnp.moveaxis(padded, -2, -1)
    flat = channels_first.reshape((-1, 1, channels_first.shape[-1]))
    out = jax.lax.conv_general_dilated(
        flat, weights[None, None, :], window_strides=(1,), padding="VALID",
        precision=jax.lax.Precision.HIGHEST,
    )
    out = out.reshape(channels_first.shape[:-1] + (values.shape[-2],))
    return jnp.moveaxis(out, -1, -2)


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


def _tree_tables(skeleton: Skeleton):
    """Static index tables: bone parents, chain starts, and joints grouped by depth in the tree."""
    parents = np.array(skeleton.parents)
    chain_start = np.zeros(skeleton.num_joints, bool)
    for chain in skeleton.kinematic_chains:
        chain_start[chain[1]] = True
    depth = np.zeros(skeleton.num_joints, int)
    for chain in skeleton.kinematic_chains:  # chains are listed parents first
        for parent, child in zip(chain[:-1], chain[1:]):
            depth[child] = depth[parent] + 1
    levels = [np.flatnonzero(depth == d) for d in range(1, depth.max() + 1)]
    return parents, chain_start, levels


@functools.partial(jax.jit, static_argnames=("skeleton", "smooth_forward"))
def inverse_kinematics(joints, skeleton: Skeleton, smooth_forward: bool = False):
    """Local joint rotations [..., T, J, 4] that put the raw offsets onto the bones of `joints`.

    HumanML3D's `Skeleton.inverse_kinematics_np`: the root rotation turns the (optionally smoothed)
    facing direction to +Z, the first frame's root rotation is the identity, and each bone's local
    rotation is inv(R_parent) * between(raw_offset, bone direction). Walking a chain, R_parent is
    the previous bone's global rotation, which is its between-rotation; at a chain's first bone it
    is the root rotation. All bones are computed at once.
    """
    joints = rot._float(joints)
    forward = forward_direction(joints, ik_across_pairs(skeleton), smooth=smooth_forward)
    target = jnp.broadcast_to(jnp.array([0.0, 0.0, 1.0], joints.dtype), forward.shape)
    root_quat = rot.qbetween(forward, target)
    identity = jnp.array([1.0, 0.0, 0.0, 0.0], joints.dtype)
    root_quat = root_quat.at[..., 0, :].set(identity)

    parents, chain_start, _ = _tree_tables(skeleton)
    bones = _normalize(joints[..., 1:, :] - joints[..., parents[1:], :])
    rest = jnp.broadcast_to(jnp.asarray(skeleton.raw_offsets[1:], joints.dtype), bones.shape)
    between = rot.qbetween(rest, bones)  # global rotation of each bone, joints 1..J-1
    between_all = jnp.concatenate([root_quat[..., None, :], between], axis=-2)
    parent_global = jnp.where(
        chain_start[1:, None], root_quat[..., None, :], between_all[..., parents[1:], :]
    )
    local = rot.qmul(rot.qinv(parent_global), between)
    return jnp.concatenate([root_quat[..., None, :], local], axis=-2)


@functools.partial(jax.jit, static_argnames=("skeleton", "use_root_rotation"))
def forward_kinematics(local_quats, root_positions, offsets, skeleton: Skeleton, use_root_rotation=True):
    """Joint positions [..., T, J, 3] from local rotations [..., T, J, 4] and root positions [..., T, 3].

    HumanML3D's `Skeleton.forward_kinematics_np`: offsets [J, 3] (or broadcastable to
    [..., T, J, 3]) are bone vectors in the rest pose; along every chain the rotation accumulates
    from the root rotation (or the identity when use_root_rotation is False). Joints of equal
    depth in the tree are placed together.
    """
    local_quats = rot._float(local_quats)
    dtype = local_quats.dtype
    offsets = jnp.broadcast_to(jnp.asarray(offsets, dtype), local_quats.shape[:-1] + (3,))
    parents, chain_start, levels = _tree_tables(skeleton)
    if use_root_rotation:
        root_rot = local_quats[..., 0, :]
    else:
        root_rot = jnp.broadcast_to(jnp.array([1.0, 0.0, 0.0, 0.0], dtype), local_quats[..., 0, :].shape)
    global_rot = jnp.broadcast_to(root_rot[..., None, :], local_quats.shape)
    positions = jnp.zeros(local_quats.shape[:-1] + (3,), dtype)
    positions = positions.at[..., 0, :].set(jnp.asarray(root_positions, dtype))
    for level in levels:
        parent_rot = jnp.where(chain_start[level, None], root_rot[..., None, :], global_rot[..., parents[level], :])
        level_rot = rot.qmul(parent_rot, local_quats[..., level, :])
        global_rot = global_rot.at[..., level, :].set(level_rot)
        placed = rot.qrot(level_rot, offsets[..., level, :]) + positions[..., parents[level], :]
        positions = positions.at[..., level, :].set(placed)
    return positions


@functools.partial(jax.jit, static_argnames=("skeleton",))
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
