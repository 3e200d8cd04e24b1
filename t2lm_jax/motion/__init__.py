"""Skeletons, rotations, the HumanML3D representation and mocap import (no model code)."""

from t2lm_jax.motion import rotations
from t2lm_jax.motion.bvh import BvhMocap, read_bvh, write_bvh
from t2lm_jax.motion.deepmimic import DEEPMIMIC_JOINT_NAMES, deepmimic_to_t2m, list_deepmimic_clips, read_deepmimic
from t2lm_jax.motion.kinematics import forward_kinematics, inverse_kinematics, uniform_skeleton
from t2lm_jax.motion.mocap import Mocap, check_finite, resample_linear
from t2lm_jax.motion.representation import (
    FeatureLayout,
    canonical_joints,
    features_to_joints,
    joints_to_features,
    mirror_features,
    mirror_joints,
)
from t2lm_jax.motion.retarget import retarget_to_t2m
from t2lm_jax.motion.skeleton import KIT_SKELETON, T2M_JOINT_NAMES, T2M_SKELETON, Skeleton

__all__ = [
    "BvhMocap", "DEEPMIMIC_JOINT_NAMES", "canonical_joints", "deepmimic_to_t2m", "list_deepmimic_clips",
    "read_bvh", "read_deepmimic", "retarget_to_t2m", "rotations", "write_bvh",
    "FeatureLayout", "KIT_SKELETON", "Mocap", "Skeleton", "T2M_JOINT_NAMES", "T2M_SKELETON",
    "check_finite", "features_to_joints", "forward_kinematics", "inverse_kinematics",
    "joints_to_features", "mirror_features", "mirror_joints", "resample_linear", "uniform_skeleton",
]
