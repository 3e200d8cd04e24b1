"""Skeletons, rotations, the HumanML3D representation and mocap import (no model code)."""

from t2lm_jax.motion.kinematics import forward_kinematics, inverse_kinematics, uniform_skeleton
from t2lm_jax.motion.mocap import Mocap, check_finite, resample_linear
from t2lm_jax.motion.representation import (
    FeatureLayout,
    features_to_joints,
    joints_to_features,
    mirror_features,
    mirror_joints,
)
from t2lm_jax.motion.skeleton import KIT_SKELETON, T2M_JOINT_NAMES, T2M_SKELETON, Skeleton

__all__ = [
    "FeatureLayout", "KIT_SKELETON", "Mocap", "Skeleton", "T2M_JOINT_NAMES", "T2M_SKELETON",
    "check_finite", "features_to_joints", "forward_kinematics", "inverse_kinematics",
    "joints_to_features", "mirror_features", "mirror_joints", "resample_linear", "uniform_skeleton",
]
