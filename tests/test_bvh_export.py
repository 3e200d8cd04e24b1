"""BVH export of T2M motion (t2lm_jax.motion.bvh_export): its rotation math against numpy statements of it, exact
round trips of rigid motions in every facing, and generated motion reproduced within 2 cm mean / 6 cm max by the
project's reader and by an independent one (bvhio)."""

from __future__ import annotations

import numpy as np
import pytest

from t2lm_jax.errors import T2LMError
from t2lm_jax.motion import read_bvh
from t2lm_jax.motion.bvh_export import (
    T2M_BVH_NAMES,
    best_rotation,
    euler_zxy_degrees,
    rotation_between,
    t2m_bvh_motion,
    write_t2m_bvh,
)
from t2lm_jax.motion.skeleton import T2M_SKELETON


def axis_rotation(axis: str, degrees: np.ndarray) -> np.ndarray:
    radians = np.radians(degrees)
    c, s = np.cos(radians), np.sin(radians)
    out = np.zeros(np.shape(degrees) + (3, 3))
    i, j = {"x": (1, 2), "y": (2, 0), "z": (0, 1)}[axis]
    k = "xyz".index(axis)
    out[..., k, k] = 1
    out[..., i, i], out[..., j, j], out[..., i, j], out[..., j, i] = c, c, -s, s
    return out


def random_rotations(rng, count: int) -> np.ndarray:
    q = rng.normal(size=(count, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], axis=1)


def joint_errors(path, joints: np.ndarray) -> np.ndarray:
    """[T, 22] distances (m) between `read_bvh(path)`'s named joints and `joints`."""
    mocap = read_bvh(path)
    index = [list(mocap.names).index(name) for name in T2M_BVH_NAMES]
    return np.linalg.norm(mocap.joints[:, index] - joints, axis=-1)


def rigid_motion(rng, frames: int, turns: float) -> np.ndarray:
    """T2M joints [T, 22, 3] by forward kinematics of the target skeleton with random smooth local rotations
    and a root that turns `turns` full circles while walking."""
    parents = T2M_SKELETON.parents
    offsets = T2M_SKELETON.target_offsets()
    time = np.linspace(0, 1, frames)
    world = np.zeros((frames, 22, 3, 3))
    joints = np.zeros((frames, 22, 3))
    joints[:, 0] = np.stack([np.sin(2 * np.pi * time), 0.9 + 0.05 * time, 2 * time], -1)
    phases = rng.uniform(0, 2 * np.pi, size=(22, 3))
    for joint, parent in enumerate(parents):
        angles = 25 * np.sin(2 * np.pi * 2 * time[:, None] + phases[joint])  # degrees, smooth
        local = axis_rotation("z", angles[:, 0]) @ axis_rotation("x", angles[:, 1]) @ axis_rotation("y", angles[:, 2])
        if parent < 0:
            world[:, joint] = axis_rotation("y", 360 * turns * time) @ local
        else:
            world[:, joint] = world[:, parent] @ local
            joints[:, joint] = joints[:, parent] + np.einsum("tij,j->ti", world[:, parent], offsets[joint])
    return joints


def test_euler_zxy_is_the_inverse_of_rz_rx_ry():
    rng = np.random.default_rng(0)
    angles = np.stack([rng.uniform(-180, 180, 500), rng.uniform(-89, 89, 500), rng.uniform(-180, 180, 500)], -1)
    matrices = axis_rotation("z", angles[:, 0]) @ axis_rotation("x", angles[:, 1]) @ axis_rotation("y", angles[:, 2])
    np.testing.assert_allclose(euler_zxy_degrees(matrices), angles, atol=1e-8)


def test_rotation_between_is_the_smallest_rotation_taking_u_to_v():
    rng = np.random.default_rng(1)
    u, v = rng.normal(size=(3,)), rng.normal(size=(200, 3))
    v[0] = -u * 2.0  # opposite
    v[1] = u * 0.5  # the same direction
    rotations = rotation_between(u, v)
    unit_u, unit_v = u / np.linalg.norm(u), v / np.linalg.norm(v, axis=1, keepdims=True)
    np.testing.assert_allclose(np.einsum("tij,j->ti", rotations, unit_u), unit_v, atol=1e-9)
    np.testing.assert_allclose(rotations @ rotations.transpose(0, 2, 1), np.broadcast_to(np.eye(3), rotations.shape),
                               atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(rotations), 1.0, atol=1e-9)
    # Smallest: its angle is the angle between u and v (trace = 1 + 2 cos).
    cos = np.clip(unit_v @ unit_u, -1, 1)
    np.testing.assert_allclose((np.trace(rotations, axis1=1, axis2=2) - 1) / 2, cos, atol=1e-9)


def test_best_rotation_recovers_a_rotation_from_exact_and_noisy_vectors():
    rng = np.random.default_rng(2)
    truth = random_rotations(rng, 50)
    rest = rng.normal(size=(3, 3))
    target = np.einsum("tij,cj->tci", truth, rest)
    np.testing.assert_allclose(best_rotation(rest, target), truth, atol=1e-9)
    noisy = target + rng.normal(scale=1e-3, size=target.shape)
    assert np.abs(best_rotation(rest, noisy) - truth).max() < 1e-2
    assert np.allclose(np.linalg.det(best_rotation(rest, noisy)), 1.0)


@pytest.mark.parametrize("turns", [0.0, 0.5, 1.25])
def test_rigid_motion_round_trips_exactly_in_every_facing(tmp_path, turns):
    joints = rigid_motion(np.random.default_rng(3), 90, turns)
    path = tmp_path / "rigid.bvh"
    write_t2m_bvh(path, joints, fps=20)
    errors = joint_errors(path, joints)
    assert errors.max() < 1e-5, errors.max()  # 7 decimals in the file
    mocap = read_bvh(path)
    assert mocap.fps == 20 and mocap.joints.shape == (90, 27, 3)  # 22 joints and 5 end sites
    assert [mocap.names[i] for i in range(3)] == ["Pelvis", "L_Hip", "L_Knee"]  # depth first


def test_the_file_layout(tmp_path):
    joints = rigid_motion(np.random.default_rng(4), 12, 0.5)
    path = tmp_path / "m.bvh"
    write_t2m_bvh(path, joints, fps=20)
    text = path.read_text()
    assert text.startswith("HIERARCHY\nROOT Pelvis\n{\n\tOFFSET 0.0000000 0.0000000 0.0000000\n"
                           "\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n")
    assert text.count("JOINT ") == 21 and text.count("End Site") == 5 and "Frames: 12\nFrame Time: 0.05\n" in text
    offsets, local, placed = t2m_bvh_motion(joints)
    lengths = np.linalg.norm(offsets[1:], axis=1)
    np.testing.assert_allclose(lengths, T2M_SKELETON.target_bone_lengths[1:], atol=1e-9)  # rigid: its lengths
    # Angles are continuous in time: no 360-degree jumps for the turning root.
    rows = np.loadtxt(text.split("Frame Time: 0.05\n")[1].splitlines())
    assert np.abs(np.diff(rows[:, 3:6], axis=0)).max() < 90


def test_generated_motion_turning_around_is_reproduced_by_both_readers(tmp_path):
    from t2lm_jax.generate import Generator, Prompt

    bvhio = pytest.importorskip("bvhio")
    motion = Generator.load().generate([Prompt("a person turns around to the left.", 80),
                                        Prompt("then walks forward.", 100)], seed=0)
    joints = motion.joints
    across = joints[:, 1] - joints[:, 2]  # right hip to left hip
    heading = np.degrees(np.arctan2(across[:, 2], -across[:, 0]))
    assert np.ptp(np.unwrap(np.radians(heading))) > np.radians(150)  # it really turns around
    path = tmp_path / "generated.bvh"
    write_t2m_bvh(path, joints, fps=20)
    ours = joint_errors(path, joints)
    root = bvhio.readAsHierarchy(str(path))
    by_name = {joint.Name: joint for joint, *_ in root.layout()}
    first, last = root.getKeyframeRange()
    theirs = np.zeros(joints.shape)
    for frame in range(first, last + 1):
        root.loadPose(frame, recursive=True)
        for k, name in enumerate(T2M_BVH_NAMES):
            position = by_name[name].PositionWorld
            theirs[frame - first, k] = (position.x, position.y, position.z)
    independent = np.linalg.norm(theirs - joints, axis=-1)
    for errors in (ours, independent):
        assert errors.mean() <= 0.02 and errors.max() <= 0.06, (errors.mean(), errors.max())
    np.testing.assert_allclose(ours, independent, atol=1e-4)


def test_bad_joints_are_refused(tmp_path):
    with pytest.raises(T2LMError, match=r"\[T, 22, 3\]"):
        write_t2m_bvh(tmp_path / "a.bvh", np.zeros((10, 21, 3)))
    bad = rigid_motion(np.random.default_rng(5), 5, 0)
    bad[2, 3, 1] = np.nan
    with pytest.raises(T2LMError, match="finite"):
        write_t2m_bvh(tmp_path / "b.bvh", bad)
    assert not list(tmp_path.iterdir())
