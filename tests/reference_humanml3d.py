"""Test-only numpy re-statement of HumanML3D's motion processing (float64, loop style).

Written from the published algorithm (quaternion formulas, `process_file`, `recover_from_ric`),
independently of t2lm_jax: quaternions are handled through explicit component formulas, rotations
of vectors through rotation matrices, and the Gaussian filter is scipy's.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d


def q_mul(a, b):
    w1, x1, y1, z1 = np.moveaxis(a, -1, 0)
    w2, x2, y2, z2 = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ],
        axis=-1,
    )


def q_conj(q):
    out = q.copy()
    out[..., 1:] *= -1
    return out


def q_matrix(q):
    """Rotation matrix of a (not necessarily unit) quaternion, by the textbook formula."""
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    m = np.empty(q.shape[:-1] + (3, 3))
    m[..., 0, 0] = w * w + x * x - y * y - z * z
    m[..., 0, 1] = 2 * (x * y - w * z)
    m[..., 0, 2] = 2 * (x * z + w * y)
    m[..., 1, 0] = 2 * (x * y + w * z)
    m[..., 1, 1] = w * w - x * x + y * y - z * z
    m[..., 1, 2] = 2 * (y * z - w * x)
    m[..., 2, 0] = 2 * (x * z - w * y)
    m[..., 2, 1] = 2 * (y * z + w * x)
    m[..., 2, 2] = w * w - x * x - y * y + z * z
    return m


def q_rotate(q, v):
    shape = np.broadcast_shapes(q.shape[:-1], v.shape[:-1])
    m = q_matrix(np.broadcast_to(q, shape + (4,)))
    return np.einsum("...ij,...j->...i", m, np.broadcast_to(v, shape + (3,)))


def q_between(u, v):
    """Shortest arc from u to v (HumanML3D's formula; the inputs here are never opposite)."""
    u, v = np.broadcast_arrays(u, v)
    w = np.sqrt((u**2).sum(-1) * (v**2).sum(-1)) + (u * v).sum(-1)
    q = np.concatenate([w[..., None], np.cross(u, v)], axis=-1)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def ik(joints, raw_offsets, chains, face_joints, smooth):
    """HumanML3D's inverse_kinematics_np, including its hip-naming quirk and frame-0 identity."""
    a_hip, b_hip, r_sdr, l_sdr = face_joints  # unpacked as (l_hip, r_hip, sdr_r, sdr_l) there
    across = (joints[:, b_hip] - joints[:, a_hip]) + (joints[:, r_sdr] - joints[:, l_sdr])
    across = unit(across)
    forward = np.cross(np.array([0.0, 1.0, 0.0]), across)
    if smooth:
        forward = gaussian_filter1d(forward, 20, axis=0, mode="nearest")
    forward = unit(forward)
    root = q_between(forward, np.array([0.0, 0.0, 1.0]))
    root[0] = np.array([1.0, 0.0, 0.0, 0.0])
    quats = np.zeros(joints.shape[:2] + (4,))
    quats[:, 0] = root
    for chain in chains:
        acc = root.copy()
        for i in range(len(chain) - 1):
            parent, child = chain[i], chain[i + 1]
            bone = unit(joints[:, child] - joints[:, parent])
            turn = q_between(np.broadcast_to(raw_offsets[child], bone.shape), bone)
            local = q_mul(q_conj(acc), turn)
            quats[:, child] = local
            acc = q_mul(acc, local)
    return quats


def fk(quats, root_pos, offsets, chains):
    joints = np.zeros(quats.shape[:2] + (3,))
    joints[:, 0] = root_pos
    for chain in chains:
        acc = quats[:, 0]
        for i in range(1, len(chain)):
            acc = q_mul(acc, quats[:, chain[i]])
            joints[:, chain[i]] = q_rotate(acc, np.broadcast_to(offsets[chain[i]], acc.shape[:-1] + (3,))) + joints[:, chain[i - 1]]
    return joints


def parents_of(chains, num_joints):
    parents = [-1] * num_joints
    for chain in chains:
        for i in range(1, len(chain)):
            parents[chain[i]] = chain[i - 1]
    return parents


def process_file(positions, raw_offsets, chains, face_joints, feet_left, feet_right, lower_legs,
                 target_offsets, threshold):
    """HumanML3D's process_file. Returns (features [T-1, D], global_positions [T, J, 3])."""
    positions = np.array(positions, np.float64)
    num_joints = positions.shape[1]
    parents = parents_of(chains, num_joints)

    # uniform_skeleton
    src_lengths = np.array([np.linalg.norm(positions[0, j] - positions[0, parents[j]]) if j else 0.0
                            for j in range(num_joints)])
    src_offsets = raw_offsets * src_lengths[:, None]
    src_leg = sum(np.abs(src_offsets[j]).max() for j in lower_legs)
    tgt_leg = sum(np.abs(target_offsets[j]).max() for j in lower_legs)
    quats = ik(positions, raw_offsets, chains, face_joints, smooth=False)
    positions = fk(quats, positions[:, 0] * (tgt_leg / src_leg), target_offsets, chains)

    positions[:, :, 1] -= positions[:, :, 1].min()
    first_root = positions[0, 0] * np.array([1.0, 0.0, 1.0])
    positions = positions - first_root

    r_hip, l_hip, r_sdr, l_sdr = face_joints
    first = positions[0]
    across = unit((first[r_hip] - first[l_hip]) + (first[r_sdr] - first[l_sdr]))
    forward = unit(np.cross(np.array([0.0, 1.0, 0.0]), across))
    face = q_between(forward, np.array([0.0, 0.0, 1.0]))
    positions = q_rotate(np.broadcast_to(face, positions.shape[:-1] + (4,)), positions)
    global_positions = positions.copy()

    def contact(feet):
        step = global_positions[1:, feet] - global_positions[:-1, feet]
        return ((step**2).sum(-1) < threshold).astype(np.float64)

    c_left, c_right = contact(list(feet_left)), contact(list(feet_right))

    quats = ik(global_positions, raw_offsets, chains, face_joints, smooth=True)
    mats = q_matrix(quats.astype(np.float32).astype(np.float64))
    cont6d = np.concatenate([mats[..., :, 0], mats[..., :, 1]], axis=-1).astype(np.float32).astype(np.float64)
    r_rot = quats[:, 0]
    velocity = q_rotate(r_rot[1:], global_positions[1:, 0] - global_positions[:-1, 0])
    r_step = q_mul(r_rot[1:], q_conj(r_rot[:-1]))

    ric = global_positions.copy()
    ric[:, :, 0] -= ric[:, 0:1, 0]
    ric[:, :, 2] -= ric[:, 0:1, 2]
    ric = q_rotate(np.broadcast_to(r_rot[:, None], ric.shape[:-1] + (4,)), ric)

    local_vel = q_rotate(np.broadcast_to(r_rot[:-1, None], (len(r_rot) - 1, num_joints, 4)),
                         global_positions[1:] - global_positions[:-1])
    frames = len(global_positions) - 1
    features = np.concatenate(
        [
            np.arcsin(r_step[:, 2:3]),
            velocity[:, [0, 2]],
            ric[:-1, 0, 1:2],
            ric[:-1, 1:].reshape(frames, -1),
            cont6d[:-1, 1:].reshape(frames, -1),
            local_vel.reshape(frames, -1),
            c_left,
            c_right,
        ],
        axis=-1,
    )
    return features, global_positions


def recover_from_ric(features, num_joints):
    """HumanML3D's recover_from_ric in float64 numpy."""
    features = np.asarray(features, np.float64)
    frames = features.shape[0]
    heading = np.concatenate([[0.0], np.cumsum(features[:-1, 0])])
    root_pos = np.zeros((frames, 3))
    for t in range(1, frames):
        c, s = np.cos(2 * heading[t]), np.sin(2 * heading[t])
        # inverse of a rotation by 2*heading about +y
        inv = np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])
        step = np.array([features[t - 1, 1], 0.0, features[t - 1, 2]])
        root_pos[t] = root_pos[t - 1] + inv @ step
    root_pos[:, 1] = features[:, 3]
    ric = features[:, 4:4 + 3 * (num_joints - 1)].reshape(frames, num_joints - 1, 3)
    joints = np.zeros((frames, num_joints, 3))
    joints[:, 0] = root_pos
    for t in range(frames):
        c, s = np.cos(2 * heading[t]), np.sin(2 * heading[t])
        inv = np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])
        joints[t, 1:] = ric[t] @ inv.T + root_pos[t] * np.array([1.0, 0.0, 1.0])
    return joints
