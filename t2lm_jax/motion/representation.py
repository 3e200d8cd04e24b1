"""The HumanML3D motion representation: joints <-> features, and left-right mirroring.

Feature layout for J joints, D = 4 + 9(J-1) + 3J + 4 (263 for J = 22):
  [0]                 root rotation velocity about Y (arcsin of the y part of the quaternion step)
  [1:3]               root linear velocity x, z, in the root's own frame
  [3]                 root height
  [4 : 4+3(J-1)]      "ric": joints relative to the root's xz, rotated to face +Z
  next 6(J-1)         continuous 6-D local joint rotations from IK (smoothed facing)
  next 3J             joint velocities in the root frame
  last 4              foot contacts: left (2 joints), right (2 joints)

`joints_to_features` is HumanML3D's `process_file` and `features_to_joints` its `recover_from_ric`.
Both are pure jax.numpy, jitted (skeleton static), vmap friendly, batched over leading axes; `features_to_joints` is
differentiable. Run under `jax.enable_x64()` (with float64 input) to reproduce HumanML3D's float64
numpy pipeline to ~1e-12; in float32 they agree to ~1e-5.

HumanML3D quirks kept on purpose: the root rotation velocity is arcsin(q_y) of the per-frame
quaternion step, a half angle that recovery doubles back, and it wraps wrongly on the one frame where
the facing direction crosses exactly backward relative to the first frame (w of the heading
quaternion changes sign there; `fix_heading_wrap=True` opts out); the 6-D rotations are computed in float32 (HumanML3D converts
to a float32 torch tensor there); see also the IK quirks in `kinematics`.
"""

from __future__ import annotations

import dataclasses
import functools

import chex
import jax
import jax.numpy as jnp
import numpy as np

from t2lm_jax.errors import T2LMError
from t2lm_jax.motion import kinematics
from t2lm_jax.motion import rotations as rot
from t2lm_jax.motion.skeleton import KIT_SKELETON, T2M_SKELETON, Skeleton
from t2lm_jax.programs import call


@dataclasses.dataclass(frozen=True)
class FeatureLayout:
    """Slices of the feature vector for J joints (D = 12J - 1)."""

    joints_num: int

    @property
    def dim(self) -> int:
        return 4 + 9 * (self.joints_num - 1) + 3 * self.joints_num + 4

    @property
    def root_rot_velocity(self) -> slice:
        return slice(0, 1)

    @property
    def root_linear_velocity(self) -> slice:
        return slice(1, 3)

    @property
    def root_height(self) -> slice:
        return slice(3, 4)

    @property
    def ric(self) -> slice:
        return slice(4, 4 + 3 * (self.joints_num - 1))

    @property
    def rotations(self) -> slice:
        start = 4 + 3 * (self.joints_num - 1)
        return slice(start, start + 6 * (self.joints_num - 1))

    @property
    def local_velocity(self) -> slice:
        start = 4 + 9 * (self.joints_num - 1)
        return slice(start, start + 3 * self.joints_num)

    @property
    def foot_contacts(self) -> slice:
        return slice(self.dim - 4, self.dim)

    def groups(self) -> dict[str, slice]:
        """The seven groups, in order (HumanML3D's Mean/Std grouping)."""
        return {
            "root_rot_velocity": self.root_rot_velocity,
            "root_linear_velocity": self.root_linear_velocity,
            "root_height": self.root_height,
            "ric": self.ric,
            "rotations": self.rotations,
            "local_velocity": self.local_velocity,
            "foot_contacts": self.foot_contacts,
        }

    @classmethod
    def from_dim(cls, dim: int, what: str = "features") -> "FeatureLayout":
        """The layout whose width is `dim`; T2LMError if no joint count gives that width."""
        if (dim + 1) % 12 != 0 or dim < 23:
            raise T2LMError(
                f"{what}: feature width {dim} is not 4 + 9(J-1) + 3J + 4 for any joint count J "
                "(263 for the 22-joint skeleton, 251 for KIT's 21)"
            )
        return cls((dim + 1) // 12)


def skeleton_for_joints(joints_num: int) -> Skeleton:
    for skeleton in (T2M_SKELETON, KIT_SKELETON):
        if skeleton.num_joints == joints_num:
            return skeleton
    raise T2LMError(f"no built-in skeleton with {joints_num} joints (known: 22, 21)")


def _check_joints(joints, skeleton: Skeleton):
    if joints.ndim < 3 or joints.shape[-1] != 3 or joints.shape[-2] != skeleton.num_joints:
        raise T2LMError(
            f"joints must be [..., T, {skeleton.num_joints}, 3] for skeleton {skeleton.name!r}, "
            f"got {tuple(joints.shape)}"
        )
    if joints.shape[-3] < 2:
        raise T2LMError(f"joints need at least 2 frames, got {joints.shape[-3]}")
    _check_finite_values(joints, "joints", "joint")


def _check_finite_values(values, what: str, unit: str) -> None:
    """T2LMError naming the first frame (and joint / channel) holding NaN or Inf; concrete arrays only (inside
    jit the values are unknown, and nothing is checked)."""
    if isinstance(values, jax.core.Tracer):
        return
    finite = np.isfinite(np.asarray(values))
    if finite.all():
        return
    where = tuple(int(i) for i in np.argwhere(~finite)[0])
    # [..., T, J, 3] for joints, [..., T, D] for features
    frame, index = (where[-3], where[-2]) if unit == "joint" else (where[-2], where[-1])
    batch = f"sequence {where[:-3] if unit == 'joint' else where[:-2]}, " if len(where) > (3 if unit == "joint" else 2) else ""
    count = int((~finite).sum())
    raise T2LMError(f"{what}: {batch}frame {frame}, {unit} {index} is not finite (NaN or Inf; {count} bad values)")


@functools.partial(jax.jit, static_argnames=("skeleton",))
def canonical_joints(joints, skeleton: Skeleton = T2M_SKELETON):
    """The positions [..., T, J, 3] HumanML3D computes features of (`process_file`'s global_positions).

    Retargeted to the skeleton's target bone lengths, lowest point on the floor, first root xz at
    the origin, first frame facing +Z. `features_to_joints(joints_to_features(j))` gives these back
    (frames 0..T-2).
    """
    joints = rot._float(joints)
    _check_joints(joints, skeleton)
    dtype = joints.dtype
    positions = kinematics.uniform_skeleton(joints, skeleton)

    # Put on the floor: the lowest y over all frames and joints becomes 0.
    floor = jnp.min(positions[..., 1], axis=(-2, -1))
    positions = positions - jnp.stack([jnp.zeros_like(floor), floor, jnp.zeros_like(floor)], -1)[..., None, None, :]

    # First root xz at the origin.
    first_root = positions[..., 0, 0, :]
    positions = positions - (first_root * jnp.array([1.0, 0.0, 1.0], dtype))[..., None, None, :]

    # Face +Z in the first frame.
    first_forward = kinematics.forward_direction(
        positions[..., 0:1, :, :], kinematics.root_across_pairs(skeleton)
    )[..., 0, :]
    face_z = rot.qbetween(first_forward, jnp.broadcast_to(jnp.array([0.0, 0.0, 1.0], dtype), first_forward.shape))
    return rot.qrot(face_z[..., None, None, :], positions)


def joints_to_features(joints, skeleton: Skeleton = T2M_SKELETON, contact_threshold: float | None = None,
                       fix_heading_wrap: bool = False, length_bucket: int | None = 64):
    """HumanML3D features [..., T-1, D] of joint positions [..., T, J, 3] (metres, Y up).

    numpy input gives a numpy result, jax input a jax result (also under jit and vmap).
    See `_joints_to_features` for the steps. To avoid one compilation per clip length, the clip is
    padded to a multiple of `length_bucket` frames by repeating its last frame and the result cut
    back. That is exact: the only non-local steps are the floor (a minimum, unchanged by repeats)
    and the facing smoothing, whose 'nearest' boundary already repeats the last frame.
    `length_bucket=None` compiles for the exact length.
    """
    host = not isinstance(joints, jax.Array)  # numpy in, numpy out: pad and cut on the host
    xp = np if host else jnp
    joints = xp.asarray(joints)
    if not xp.issubdtype(joints.dtype, xp.floating):
        joints = joints.astype(xp.float32)
    _check_joints(joints, skeleton)
    num_frames = joints.shape[-3]
    if length_bucket:
        padded = -(-num_frames // length_bucket) * length_bucket
        if padded > num_frames:
            repeat = xp.broadcast_to(joints[..., -1:, :, :], joints.shape[:-3] + (padded - num_frames,) + joints.shape[-2:])
            joints = xp.concatenate([joints, repeat], axis=-3)
    features = _joints_to_features(joints, skeleton, contact_threshold, fix_heading_wrap)
    if host:
        features = np.asarray(features)
    return features[..., : num_frames - 1, :]


@functools.partial(jax.jit, static_argnames=("skeleton", "contact_threshold", "fix_heading_wrap"))
def _joints_to_features(joints, skeleton: Skeleton, contact_threshold: float | None, fix_heading_wrap: bool):
    """HumanML3D features [..., T-1, D] of joint positions [..., T, J, 3] (jitted, exact length).

    Steps of HumanML3D's `process_file`: `canonical_joints` (target bone lengths, floor, origin,
    facing +Z), then foot contacts, root velocities, root height, ric positions, 6-D IK rotations
    and local velocities. `fix_heading_wrap=True` keeps the root quaternions sign-continuous before
    taking the rotation velocity, which removes HumanML3D's wrap error (module docstring); the
    default reproduces the dataset.
    """
    joints = rot._float(joints)
    _check_joints(joints, skeleton)
    threshold = skeleton.contact_threshold if contact_threshold is None else contact_threshold
    dtype = joints.dtype
    global_positions = canonical_joints(joints, skeleton)

    # Foot contacts: squared displacement per frame below the threshold.
    def contacts(feet):
        step = global_positions[..., 1:, feet, :] - global_positions[..., :-1, feet, :]
        return (jnp.sum(step * step, axis=-1) < threshold).astype(dtype)

    feet_left = contacts(list(skeleton.foot_left))
    feet_right = contacts(list(skeleton.foot_right))

    # Rotations from IK with the smoothed facing direction.
    local = kinematics.inverse_kinematics(global_positions, skeleton, smooth_forward=True)
    cont6d = rot.quat_to_cont6d(local.astype(jnp.float32)).astype(dtype)
    root_rot = local[..., 0, :]
    if fix_heading_wrap:
        root_rot = rot.qfix(root_rot, axis=-2)
    root_step = global_positions[..., 1:, 0, :] - global_positions[..., :-1, 0, :]
    linear_velocity = rot.qrot(root_rot[..., 1:, :], root_step)
    rot_velocity_quat = rot.qmul(root_rot[..., 1:, :], rot.qinv(root_rot[..., :-1, :]))
    rot_velocity = jnp.arcsin(jnp.clip(rot_velocity_quat[..., 2:3], -1.0, 1.0))

    # Root-relative positions facing +Z ("ric").
    root_xz = global_positions[..., 0:1, :] * jnp.array([1.0, 0.0, 1.0], dtype)
    ric = rot.qrot(root_rot[..., None, :], global_positions - root_xz)
    root_height = ric[..., 0, 1:2]

    local_velocity = rot.qrot(
        root_rot[..., :-1, None, :], global_positions[..., 1:, :, :] - global_positions[..., :-1, :, :]
    )

    lead = joints.shape[:-3]
    frames = joints.shape[-3] - 1

    def flat(x):
        return x.reshape(lead + (x.shape[-3], -1))

    features = jnp.concatenate(
        [
            rot_velocity,
            linear_velocity[..., [0, 2]],
            root_height[..., :-1, :],
            flat(ric[..., :-1, 1:, :]),
            flat(cont6d[..., :-1, 1:, :]),
            flat(local_velocity),
            feet_left,
            feet_right,
        ],
        axis=-1,
    )
    chex.assert_shape(features, lead + (frames, skeleton.feature_dim))
    return features


def root_half_angles(features):
    """[..., T]: the root heading as HumanML3D stores it, in half angles (radians): the running sum of the
    per-frame steps of channel 0, frame 0 at zero, not wrapped (a full turn is pi)."""
    features = rot._float(features)
    rot_velocity = features[..., 0]
    angle = jnp.concatenate([jnp.zeros_like(rot_velocity[..., :1]), rot_velocity[..., :-1]], axis=-1)
    return jnp.cumsum(angle, axis=-1)


def recover_root(features):
    """Root rotation quaternions [..., T, 4] and root positions [..., T, 3] from features.

    HumanML3D's `recover_root_rot_pos`: the heading is the running sum of the stored half-angle
    steps (frame 0 at zero, `root_half_angles`), root xz the running sum of the velocities rotated back
    to the world, root y the stored height.
    """
    features = rot._float(features)
    angle = root_half_angles(features)
    zero = jnp.zeros_like(angle)
    root_quat = jnp.stack([jnp.cos(angle), zero, jnp.sin(angle), zero], axis=-1)
    velocity = features[..., :-1, 1:3]
    step = jnp.stack([velocity[..., 0], jnp.zeros_like(velocity[..., 0]), velocity[..., 1]], axis=-1)
    step = jnp.concatenate([jnp.zeros_like(step[..., :1, :]), step], axis=-2)
    step = rot.qrot(rot.qinv(root_quat), step)
    position = jnp.cumsum(step, axis=-2)
    position = position.at[..., 1].set(features[..., 3])
    return root_quat, position


def features_to_joints(features, joints_num: int = 22, length_bucket: int | None = 64):
    """Joint positions [..., T, J, 3] from HumanML3D features [..., T, D] (`recover_from_ric`).

    Differentiable, vmap friendly; numpy input gives a numpy result. Recovery only looks back in time, so the features are padded
    with zeros to a multiple of `length_bucket` frames (one compilation per bucket) and the result
    cut back, exactly; `length_bucket=None` compiles for the exact length. Numpy input runs the bucket's program
    through the program store when it is on (`t2lm_jax.programs`; it depends on no model).
    """
    host = not isinstance(features, jax.Array)  # numpy in, numpy out: pad and cut on the host
    xp = np if host else jnp
    features = xp.asarray(features)
    if not xp.issubdtype(features.dtype, xp.floating):
        features = features.astype(xp.float32)
    num_frames = features.shape[-2] if features.ndim >= 2 else 0
    _check_finite_values(features, "features", "channel")
    if length_bucket and features.ndim >= 2:
        padded = -(-num_frames // length_bucket) * length_bucket
        if padded > num_frames:
            pad = [(0, 0)] * features.ndim
            pad[-2] = (0, padded - num_frames)
            features = xp.pad(features, pad)
    if host:  # concrete host arrays (never a trace): the bucket's program may come from the program store
        joints = np.asarray(call("representation.features_to_joints", _features_to_joints, (features, joints_num),
                                 static_argnums=(1,), fingerprint=""))
    else:
        joints = _features_to_joints(features, joints_num)
    return joints[..., :num_frames, :, :]


@functools.partial(jax.jit, static_argnames=("joints_num",))
def _features_to_joints(features, joints_num: int):
    """`features_to_joints` for the exact length (jitted)."""
    features = rot._float(features)
    layout = FeatureLayout(joints_num)
    if features.ndim < 2 or features.shape[-1] != layout.dim:
        raise T2LMError(
            f"features must be [..., T, {layout.dim}] for {joints_num} joints, got {tuple(features.shape)}"
        )
    root_quat, root_position = recover_root(features)
    ric = features[..., layout.ric]
    ric = ric.reshape(ric.shape[:-1] + (joints_num - 1, 3))
    world = rot.qrot(rot.qinv(root_quat)[..., None, :], ric)
    world = world + (root_position * jnp.array([1.0, 0.0, 1.0], features.dtype))[..., None, :]
    return jnp.concatenate([root_position[..., None, :], world], axis=-2)


@functools.partial(jax.jit, static_argnames=("skeleton",))
def mirror_joints(joints, skeleton: Skeleton = T2M_SKELETON):
    """Left-right mirror of joint positions [..., J, 3]: x negated, left and right joints swapped."""
    joints = rot._float(joints)
    mirrored = joints * jnp.array([-1.0, 1.0, 1.0], joints.dtype)
    return mirrored[..., list(skeleton.mirror_map), :]


@functools.partial(jax.jit, static_argnames=("skeleton",))
def mirror_features(features, skeleton: Skeleton | None = None):
    """Left-right mirror of HumanML3D features [..., T, D].

    Equals the features of the mirrored joints when both the source body and the target skeleton
    are left-right symmetric. HumanML3D's "M" files were made by mirroring joints and re-running
    process_file; its target skeleton is asymmetric by a few mm and its scale ratio uses the right
    leg only, so on real data the two agree to within that.
    """
    features = rot._float(features)
    layout = FeatureLayout.from_dim(features.shape[-1])
    skeleton = skeleton or skeleton_for_joints(layout.joints_num)
    if skeleton.num_joints != layout.joints_num:
        raise T2LMError(f"features of width {features.shape[-1]} do not match skeleton {skeleton.name!r}")
    dtype = features.dtype
    body_map = [j - 1 for j in skeleton.mirror_map[1:]]  # joints 1..J-1, indexed from 0

    def per_joint(block, width, signs, mapping):
        block = block.reshape(block.shape[:-1] + (-1, width))
        block = block * jnp.array(signs, dtype)
        return block[..., mapping, :].reshape(block.shape[:-2] + (-1,))

    root = features[..., 0:4] * jnp.array([-1.0, -1.0, 1.0, 1.0], dtype)
    ric = per_joint(features[..., layout.ric], 3, [-1.0, 1.0, 1.0], body_map)
    rotations = per_joint(features[..., layout.rotations], 6, [1.0, -1.0, -1.0, -1.0, 1.0, 1.0], body_map)
    velocity = per_joint(features[..., layout.local_velocity], 3, [-1.0, 1.0, 1.0], list(skeleton.mirror_map))
    contacts = features[..., layout.foot_contacts]
    contacts = jnp.concatenate([contacts[..., 2:4], contacts[..., 0:2]], axis=-1)
    return jnp.concatenate([root, ric, rotations, velocity, contacts], axis=-1)


__all__ = [
    "FeatureLayout", "canonical_joints", "joints_to_features", "features_to_joints", "recover_root", "mirror_joints",
    "mirror_features", "skeleton_for_joints",
]
