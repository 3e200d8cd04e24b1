"""Motion of the 22-joint T2M skeleton as a BVH file that Blender and MotionBuilder-style readers import.

    from t2lm_jax.motion.bvh_export import write_t2m_bvh
    write_t2m_bvh("motion.bvh", joints)          # joints [T, 22, 3], metres, Y up, 20 fps

The file:
  * joints `T2M_BVH_NAMES` (SMPL's names: Pelvis, L_Hip, R_Hip, Spine1, ...; `T2M_JOINT_NAMES` in order), the
    T2M parents, the root (Pelvis) with Xposition Yposition Zposition and every joint with Zrotation Xrotation
    Yrotation channels (R = Rz Rx Ry, degrees), and an End Site after each of the 5 leaves (feet, head,
    wrists) so that their bones have a length in Blender;
  * units: metres, Y up, +Z forward (the HumanML3D frame; Blender's importer with its defaults turns it Z up);
  * rest pose: HumanML3D's raw offset directions (a T pose: arms along +-X, legs down -Y) with the bone lengths
    of the motion (each halfway between its shortest and longest frame: generated joints are not rigid, and
    this keeps the largest length error smallest), hips, spine, neck and collars where the motion has them;
  * Frame Time 1 / fps.

Rotations come from the joints themselves, frame by frame, down the tree: the root's rotation is the best fit
(Kabsch) of its three rest offsets (hips, spine; their mean geometry in the motion, see `t2m_bvh_motion`) to
the frame's vectors, every joint with one child gets the smallest rotation (in its parent's frame) that
points its child's rest offset from the *reconstructed* joint at the frame's child position (errors do not add
up down a chain), Spine3 (neck and both collars) gets the best fit of its three, and hips and shoulders aim
the knee / elbow so that it and the ankle / wrist share the length error of the limb. A joint is thus
reproduced up to its bones' length differences from the rest skeleton: the motion facing any way, backwards
included. Euler angles are unwrapped over time (no 360-degree jumps between frames).
"""

from __future__ import annotations

import os
from typing import Union

import numpy as np

from t2lm_jax.errors import T2LMError
from t2lm_jax.motion.bvh import write_bvh
from t2lm_jax.motion.skeleton import T2M_SKELETON

T2M_BVH_NAMES = (
    "Pelvis", "L_Hip", "R_Hip", "Spine1", "L_Knee", "R_Knee", "Spine2", "L_Ankle", "R_Ankle", "Spine3", "L_Foot",
    "R_Foot", "Neck", "L_Collar", "R_Collar", "Head", "L_Shoulder", "R_Shoulder", "L_Elbow", "R_Elbow", "L_Wrist",
    "R_Wrist",
)
CHANNEL_ORDER = "ZXY"
LIMB_ROOTS = (1, 2, 16, 17)  # hips and shoulders: knee / elbow aimed to share the error with ankle / wrist
END_SITE_FRACTION = 0.5  # an End Site continues its leaf's bone direction for this fraction of its length


def _unit(vectors: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(vectors, axis=-1, keepdims=True)
    return vectors / np.maximum(norm, 1e-12)


def rotation_between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """[T, 3, 3] smallest rotations taking direction u [3] (or [T, 3]) to directions v [T, 3] (Rodrigues; a
    half turn about an axis perpendicular to u when v is opposite)."""
    u = np.broadcast_to(_unit(np.asarray(u, np.float64)), np.shape(v))
    v = _unit(np.asarray(v, np.float64))
    axis = np.cross(u, v)
    sin = np.linalg.norm(axis, axis=-1)
    cos = np.einsum("ti,ti->t", u, v)
    angle = np.arctan2(sin, cos)
    opposite = (sin < 1e-9) & (cos < 0)
    if opposite.any():  # a half turn about any axis perpendicular to u
        helper = np.where(np.abs(u[opposite, 0:1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
        axis[opposite] = np.cross(u[opposite], helper)
    k = axis / np.maximum(np.linalg.norm(axis, axis=-1), 1e-12)[:, None]
    cross = np.zeros(k.shape + (3,))
    cross[:, 0, 1], cross[:, 0, 2], cross[:, 1, 2] = -k[:, 2], k[:, 1], -k[:, 0]
    cross[:, 1, 0], cross[:, 2, 0], cross[:, 2, 1] = k[:, 2], -k[:, 1], k[:, 0]
    eye = np.broadcast_to(np.eye(3), cross.shape)
    return eye + np.sin(angle)[:, None, None] * cross + (1 - np.cos(angle))[:, None, None] * (cross @ cross)


def best_rotation(rest: np.ndarray, target: np.ndarray) -> np.ndarray:
    """[T, 3, 3] rotations R minimising sum_c |R rest[c] - target[t, c]|^2 (Kabsch): rest [C, 3], target [T, C, 3]."""
    covariance = np.einsum("ci,tcj->tij", rest, target)  # sum_c rest_c target_c^T
    u, _, vt = np.linalg.svd(covariance)
    sign = np.sign(np.linalg.det(np.einsum("tji,tkj->tik", vt, u)))  # det(V U^T)
    fix = np.broadcast_to(np.eye(3), u.shape).copy()
    fix[:, 2, 2] = sign
    return np.einsum("tji,tjk,tlk->til", vt, fix, u)  # V diag(1, 1, det) U^T


def euler_zxy_degrees(rotations: np.ndarray) -> np.ndarray:
    """[..., 3] angles (z, x, y) in degrees with R = Rz(z) Rx(x) Ry(y), from rotations [..., 3, 3]."""
    x = np.arcsin(np.clip(rotations[..., 2, 1], -1.0, 1.0))
    z = np.arctan2(-rotations[..., 0, 1], rotations[..., 1, 1])
    y = np.arctan2(-rotations[..., 2, 0], rotations[..., 2, 2])
    return np.degrees(np.stack([z, x, y], axis=-1))


def _two_bone_middle(start: np.ndarray, middle: np.ndarray, end: np.ndarray, upper: float, lower: float,
                     steps: int = 17) -> np.ndarray:
    """[T, 3] aim points for the middle joint of a two-bone limb from `start` [T, 3] (bone lengths `upper`,
    `lower`) that share the error between the middle joint and the end: of the points on the arc from the
    direction of the frame's `middle` [T, 3] to the middle of a limb that reaches `end` [T, 3] exactly (where it
    can be reached), the one whose larger error (middle joint's, or end's once aimed at) is smallest."""
    axis = end - start
    distance = np.linalg.norm(axis, axis=-1)
    safe = np.maximum(distance, 1e-9)
    along = np.clip((upper ** 2 - lower ** 2 + distance ** 2) / (2 * safe), -upper, upper)
    radius = np.sqrt(np.maximum(upper ** 2 - along ** 2, 0.0))
    axis_unit = axis / safe[:, None]
    side = middle - start
    side -= np.einsum("ti,ti->t", side, axis_unit)[:, None] * axis_unit
    reach = start + along[:, None] * axis_unit + radius[:, None] * _unit(side)
    first, last = _unit(middle - start), _unit(reach - start)
    cos = np.clip(np.einsum("ti,ti->t", first, last), -1.0, 1.0)
    angle = np.arccos(cos)
    best = np.full(len(start), np.inf)
    chosen = start + upper * first
    for alpha in np.linspace(0.0, 1.0, steps):  # slerp from `first` to `last`
        weights = np.where(angle > 1e-9, np.sin((1 - alpha) * angle) / np.maximum(np.sin(angle), 1e-12), 1 - alpha)
        weights_last = np.where(angle > 1e-9, np.sin(alpha * angle) / np.maximum(np.sin(angle), 1e-12), alpha)
        candidate = start + upper * _unit(weights[:, None] * first + weights_last[:, None] * last)
        error = np.maximum(np.linalg.norm(candidate - middle, axis=-1),
                           np.abs(np.linalg.norm(end - candidate, axis=-1) - lower))
        better = error < best
        best = np.where(better, error, best)
        chosen = np.where(better[:, None], candidate, chosen)
    return chosen


def _solve(joints: np.ndarray, offsets: np.ndarray, children: list[list[int]]):
    """(local rotations [T, J, 3, 3], world rotations [T, J, 3, 3], reconstructed joints [T, J, 3]) for rest
    offsets `offsets` [J, 3] (see the module doc)."""
    parents = T2M_SKELETON.parents
    num_frames, num_joints = joints.shape[:2]
    local = np.zeros((num_frames, num_joints, 3, 3))
    world = np.zeros_like(local)
    placed = np.zeros_like(joints)
    placed[:, 0] = joints[:, 0]
    for joint in range(num_joints):  # parents come before their children in the T2M order
        parent = parents[joint]
        parent_world = np.broadcast_to(np.eye(3), (num_frames, 3, 3)) if parent < 0 else world[:, parent]
        if parent >= 0:
            placed[:, joint] = placed[:, parent] + np.einsum("tij,j->ti", parent_world, offsets[joint])
        kids = children[joint]
        aims = joints[:, kids]
        if joint in LIMB_ROOTS:  # the knee / elbow shares the error with the ankle / wrist
            middle = kids[0]
            end = children[middle][0]
            aims = _two_bone_middle(placed[:, joint], joints[:, middle], joints[:, end],
                                    np.linalg.norm(offsets[middle]), np.linalg.norm(offsets[end]))[:, None]
        targets = np.einsum("tji,tcj->tci", parent_world, aims - placed[:, joint:joint + 1])
        if not kids:
            local[:, joint] = np.eye(3)
        elif len(kids) == 1:
            local[:, joint] = rotation_between(offsets[kids[0]], targets[:, 0])
        else:
            local[:, joint] = best_rotation(offsets[kids], targets)
        world[:, joint] = parent_world @ local[:, joint]
    return local, world, placed


def t2m_bvh_motion(joints: np.ndarray, refinements: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(rest offsets [22, 3] m, local rotations [T, 22, 3, 3], reconstructed joints [T, 22, 3]) of T2M joints
    [T, 22, 3] (see the module doc).

    Rest offsets start as HumanML3D's raw directions times the motion's mean bone lengths. The children of the
    joints with several (Pelvis: hips and spine; Spine3: neck and collars) then take, `refinements` times, the
    mean over frames of their vector in their parent's fitted frame, so that the fit has no rest-pose error
    to absorb (the raw directions put the hips level with the pelvis, which they are not)."""
    joints = np.asarray(joints, np.float64)
    parents = T2M_SKELETON.parents
    num_joints = len(parents)
    children = [[c for c in range(num_joints) if parents[c] == j] for j in range(num_joints)]
    bones = joints[:, 1:] - joints[:, np.asarray(parents[1:])]
    norms = np.linalg.norm(bones, axis=-1)
    lengths = np.concatenate([[0.0], (norms.min(axis=0) + norms.max(axis=0)) / 2])
    offsets = np.asarray(T2M_SKELETON.raw_offsets, np.float64) * lengths[:, None]
    branching = [j for j in range(num_joints) if len(children[j]) > 1]
    for _ in range(refinements):
        _, world, placed = _solve(joints, offsets, children)
        for joint in branching:
            kids = children[joint]
            vectors = joints[:, kids] - placed[:, joint:joint + 1]
            offsets[kids] = np.einsum("tji,tcj->ci", world[:, joint], vectors) / len(joints)
    local, _, placed = _solve(joints, offsets, children)
    return offsets, local, placed


def write_t2m_bvh(path: Union[str, os.PathLike], joints: np.ndarray, fps: float = 20.0) -> None:
    """Writes T2M joints [T, 22, 3] (metres, Y up) as a BVH file (see the module doc)."""
    joints = np.asarray(joints)
    if joints.ndim != 3 or joints.shape[1:] != (22, 3):
        raise T2LMError(f"{os.fspath(path)}: a T2M BVH needs joints [T, 22, 3], got {joints.shape}")
    if joints.shape[0] < 1 or not np.all(np.isfinite(joints)):
        raise T2LMError(f"{os.fspath(path)}: joints must be at least one frame of finite values")
    offsets, local, _ = t2m_bvh_motion(joints)
    angles = np.degrees(np.unwrap(np.radians(euler_zxy_degrees(local)), axis=0))
    leaves = [j for j in range(22) if j not in T2M_SKELETON.parents]
    names = list(T2M_BVH_NAMES) + [f"{T2M_BVH_NAMES[leaf]}_end" for leaf in leaves]
    parents = list(T2M_SKELETON.parents) + leaves
    end_offsets = [offsets[leaf] * END_SITE_FRACTION for leaf in leaves]
    all_offsets = np.concatenate([offsets, np.asarray(end_offsets)], axis=0)
    rotations = np.concatenate([angles, np.zeros((angles.shape[0], len(leaves), 3))], axis=1)
    write_bvh(path, names, parents, all_offsets, rotations, joints[:, 0], fps, channel_order=CHANNEL_ORDER)


__all__ = ["CHANNEL_ORDER", "T2M_BVH_NAMES", "best_rotation", "euler_zxy_degrees", "rotation_between",
           "t2m_bvh_motion", "write_t2m_bvh"]
