"""Synthetic joint clips for representation tests: smooth random poses on a random body."""

import jax
import numpy as np

from t2lm_jax.motion import T2M_SKELETON, forward_kinematics
from t2lm_jax.motion import rotations as rot


def synthetic_clip(seed: int, num_frames: int = 60, turn: float = 1.0, skeleton=T2M_SKELETON,
                   bone_scale: float = 1.1, height: float = 0.95, symmetric: bool = False) -> np.ndarray:
    """[T, J, 3] float64 joints: smooth joint rotations, a walk-like root path turning by `turn` rad."""
    rng = np.random.default_rng(seed)
    num_joints = skeleton.num_joints
    knots = rng.normal(scale=0.35, size=(4, num_joints, 3))
    time = np.linspace(0, 1, num_frames)
    knot_time = np.linspace(0, 1, 4)
    axis_angle = np.stack(
        [np.stack([np.interp(time, knot_time, knots[:, j, c]) for c in range(3)], -1) for j in range(num_joints)],
        axis=1,
    )
    heading = rng.uniform(-np.pi, np.pi) + turn * time
    axis_angle[:, 0] = np.stack([np.zeros_like(time), heading, np.zeros_like(time)], -1)
    local = np.asarray(rot.axis_angle_to_quat(axis_angle), np.float64)
    local /= np.linalg.norm(local, axis=-1, keepdims=True)
    speed = rng.uniform(0.5, 1.5)
    root = np.stack(
        [np.cumsum(np.sin(heading)) * speed / 20, height + 0.03 * np.sin(6 * time), np.cumsum(np.cos(heading)) * speed / 20],
        -1,
    )
    lengths = skeleton.target_bone_lengths * bone_scale * rng.uniform(0.9, 1.1, size=num_joints)
    if symmetric:
        lengths = (lengths + lengths[list(skeleton.mirror_map)]) / 2
    offsets = skeleton.raw_offsets * lengths[:, None]
    with jax.enable_x64():
        return np.asarray(forward_kinematics(local, root, offsets, skeleton), np.float64)
