"""Skeletons of the HumanML3D representation: topology, rest directions, target bone lengths.

`T2M_SKELETON` is HumanML3D's 22-joint (SMPL body) skeleton, `KIT_SKELETON` KIT-ML's 21-joint one.
Raw offsets are unit rest-pose directions of each joint from its parent (HumanML3D's paramUtil);
target offsets are those directions scaled by the target bone lengths, onto which every motion is
retargeted before its features are computed.
"""

from __future__ import annotations

import dataclasses
from typing import Optional

import numpy as np

from t2lm_jax.errors import T2LMError


@dataclasses.dataclass(frozen=True, eq=False)
class Skeleton:
    """A kinematic tree with HumanML3D's conventions.

    Compared and hashed by identity, so it can be a static argument of `jax.jit`.

    Attributes:
      name: a short name used in messages.
      joint_names: one name per joint.
      raw_offsets: [J, 3] unit rest directions (child minus parent); row 0 (root) is zero.
      kinematic_chains: chains of joint indices, each starting at an already placed joint.
      face_joints: (right hip, left hip, right shoulder, left shoulder), HumanML3D's order.
      foot_left, foot_right: the joints whose velocity decides foot contact.
      lower_legs: the two joints whose bone lengths give the scale ratio to the target skeleton
        (HumanML3D's l_idx1, l_idx2: for T2M joints 5 and 8, the right thigh and shin).
      target_bone_lengths: [J] metres, joint j to its parent (entry 0 unused, 0), or None when unknown.
      contact_threshold: squared per-frame displacement (m^2) under which a foot is in contact.
    """

    name: str
    joint_names: tuple[str, ...]
    raw_offsets: np.ndarray
    kinematic_chains: tuple[tuple[int, ...], ...]
    face_joints: tuple[int, int, int, int]
    foot_left: tuple[int, ...]
    foot_right: tuple[int, ...]
    lower_legs: tuple[int, int]
    target_bone_lengths: Optional[np.ndarray] = None
    contact_threshold: float = 0.002

    @property
    def num_joints(self) -> int:
        return len(self.joint_names)

    @property
    def feature_dim(self) -> int:
        """D = 4 + 9(J-1) + 3J + 4 (root, ric, 6-D rotations, local velocities, contacts)."""
        j = self.num_joints
        return 4 + 9 * (j - 1) + 3 * j + 4

    @property
    def parents(self) -> tuple[int, ...]:
        """Parent of each joint, derived from the kinematic chains (-1 for the root)."""
        parents = [0] * self.num_joints
        parents[0] = -1
        for chain in self.kinematic_chains:
            for parent, child in zip(chain[:-1], chain[1:]):
                parents[child] = parent
        return tuple(parents)

    @property
    def mirror_map(self) -> tuple[int, ...]:
        """For each joint, the index of its left/right counterpart (itself on the midline)."""
        mapping = list(range(self.num_joints))
        for index, name in enumerate(self.joint_names):
            for side, other in (("left_", "right_"), ("right_", "left_")):
                if name.startswith(side):
                    mapping[index] = self.joint_names.index(other + name[len(side):])
        return tuple(mapping)

    def target_offsets(self) -> np.ndarray:
        """[J, 3] float64: raw directions scaled by the target bone lengths."""
        if self.target_bone_lengths is None:
            raise T2LMError(
                f"skeleton {self.name!r} has no target bone lengths: build one with "
                "Skeleton.with_target_from_pose(reference_frame)"
            )
        return self.raw_offsets * np.asarray(self.target_bone_lengths, np.float64)[:, None]

    def bone_lengths(self, pose: np.ndarray) -> np.ndarray:
        """[..., J] lengths of each joint's bone to its parent in `pose` [..., J, 3] (root: 0)."""
        pose = np.asarray(pose, np.float64)
        parents = np.array(self.parents)
        parents[0] = 0
        return np.linalg.norm(pose - pose[..., parents, :], axis=-1)

    def with_target_from_pose(self, reference_frame: np.ndarray) -> "Skeleton":
        """This skeleton with target bone lengths read off one pose [J, 3] (HumanML3D's way)."""
        reference_frame = np.asarray(reference_frame, np.float64)
        if reference_frame.shape != (self.num_joints, 3):
            raise T2LMError(
                f"reference pose for skeleton {self.name!r} must be [{self.num_joints}, 3], "
                f"got {reference_frame.shape}"
            )
        return dataclasses.replace(self, target_bone_lengths=self.bone_lengths(reference_frame))

    def with_target_bone_lengths(self, lengths: np.ndarray) -> "Skeleton":
        lengths = np.asarray(lengths, np.float64)
        if lengths.shape != (self.num_joints,):
            raise T2LMError(f"target bone lengths must have {self.num_joints} entries, got {lengths.shape}")
        return dataclasses.replace(self, target_bone_lengths=lengths)


# HumanML3D paramUtil.t2m_raw_offsets: left is +x, up is +y, forward is +z.
_T2M_RAW_OFFSETS = np.array(
    [
        [0, 0, 0], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0],
        [0, -1, 0], [0, 1, 0], [0, -1, 0], [0, -1, 0], [0, 1, 0],
        [0, 0, 1], [0, 0, 1], [0, 1, 0], [1, 0, 0], [-1, 0, 0],
        [0, 0, 1], [0, -1, 0], [0, -1, 0], [0, -1, 0], [0, -1, 0],
        [0, -1, 0], [0, -1, 0],
    ],
    dtype=np.float64,
)

# Bone lengths (joint 1..21 to its parent) of HumanML3D's reference motion 000021, frame 0.
_T2M_TARGET_BONE_LENGTHS = np.array(
    [0.0, 0.10307, 0.10988, 0.13157, 0.39362, 0.39019, 0.14319, 0.43243, 0.42564, 0.05736, 0.14338,
     0.14942, 0.21936, 0.13749, 0.14338, 0.10304, 0.13161, 0.12298, 0.25684, 0.26309, 0.26601, 0.26988],
    dtype=np.float64,
)

T2M_JOINT_NAMES = (
    "pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee", "spine2",
    "left_ankle", "right_ankle", "spine3", "left_foot", "right_foot", "neck", "left_collar",
    "right_collar", "head", "left_shoulder", "right_shoulder", "left_elbow", "right_elbow",
    "left_wrist", "right_wrist",
)

T2M_SKELETON = Skeleton(
    name="t2m",
    joint_names=T2M_JOINT_NAMES,
    raw_offsets=_T2M_RAW_OFFSETS,
    kinematic_chains=((0, 2, 5, 8, 11), (0, 1, 4, 7, 10), (0, 3, 6, 9, 12, 15), (9, 14, 17, 19, 21),
                      (9, 13, 16, 18, 20)),
    face_joints=(2, 1, 17, 16),
    foot_left=(7, 10),
    foot_right=(8, 11),
    lower_legs=(5, 8),
    target_bone_lengths=_T2M_TARGET_BONE_LENGTHS,
    contact_threshold=0.002,
)

# HumanML3D paramUtil.kit_raw_offsets / kit_kinematic_chain.
_KIT_RAW_OFFSETS = np.array(
    [
        [0, 0, 0], [0, 1, 0], [0, 1, 0], [0, 1, 0], [0, 1, 0],
        [1, 0, 0], [0, -1, 0], [0, -1, 0], [-1, 0, 0], [0, -1, 0],
        [0, -1, 0], [1, 0, 0], [0, -1, 0], [0, -1, 0], [0, 0, 1],
        [0, 0, 1], [-1, 0, 0], [0, -1, 0], [0, -1, 0], [0, 0, 1],
        [0, 0, 1],
    ],
    dtype=np.float64,
)

# KIT-ML's right side lies along +x of its raw offsets (face joints 11/16/5/8 = r_hip, l_hip, r/l shoulder).
KIT_JOINT_NAMES = (
    "root", "bp", "bt", "bln", "bun", "right_shoulder", "right_elbow", "right_wrist",
    "left_shoulder", "left_elbow", "left_wrist", "right_hip", "right_knee", "right_ankle",
    "right_heel", "right_toe", "left_hip", "left_knee", "left_ankle", "left_heel", "left_toe",
)

# KIT-ML's target lengths come from its own reference clip, which is not bundled: build them with
# KIT_SKELETON.with_target_from_pose(frame) from a KIT-ML motion before computing features.
KIT_SKELETON = Skeleton(
    name="kit",
    joint_names=KIT_JOINT_NAMES,
    raw_offsets=_KIT_RAW_OFFSETS,
    kinematic_chains=((0, 11, 12, 13, 14, 15), (0, 16, 17, 18, 19, 20), (0, 1, 2, 3, 4), (3, 5, 6, 7),
                      (3, 8, 9, 10)),
    face_joints=(11, 16, 5, 8),
    foot_left=(19, 20),
    foot_right=(14, 15),
    lower_legs=(17, 18),
    target_bone_lengths=None,
    contact_threshold=0.002,  # the value HumanML3D's KIT script passes to process_file
)
