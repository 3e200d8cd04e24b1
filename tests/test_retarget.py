"""Retargeting BVH skeletons (CMU, Mixamo, user-named) onto the 22-joint T2M layout.

Expected positions come from an independent frame-by-frame FK with Rodrigues rotations and an
explicit axis permutation for Z-up files. Tolerance 1e-5 m unless stated.
"""

import numpy as np
import pytest

from t2lm_jax.errors import T2LMError
from t2lm_jax.motion.bvh import read_bvh, write_bvh
from t2lm_jax.motion.mocap import Mocap
from t2lm_jax.motion.retarget import map_joints_to_t2m, retarget_to_t2m
from t2lm_jax.motion.skeleton import T2M_JOINT_NAMES, T2M_SKELETON

ATOL = 1e-5
AXES = {"X": np.array([1.0, 0, 0]), "Y": np.array([0, 1.0, 0]), "Z": np.array([0, 0, 1.0])}
T2M = {name: i for i, name in enumerate(T2M_JOINT_NAMES)}
# DESIGN.md target bone lengths (joint 1..21 to its parent), metres.
TARGET = dict(zip(T2M_JOINT_NAMES[1:], [
    0.10307, 0.10988, 0.13157, 0.39362, 0.39019, 0.14319, 0.43243, 0.42564, 0.05736, 0.14338,
    0.14942, 0.21936, 0.13749, 0.14338, 0.10304, 0.13161, 0.12298, 0.25684, 0.26309, 0.26601, 0.26988]))


def rodrigues(axis, angle_rad):
    x, y, z = np.asarray(axis, np.float64) / np.linalg.norm(axis)
    k = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])
    return np.eye(3) + np.sin(angle_rad) * k + (1 - np.cos(angle_rad)) * (k @ k)


def reference_fk(parents, offsets, rotations_deg, root_positions, order="ZXY"):
    num_frames, num_joints = rotations_deg.shape[:2]
    positions = np.zeros((num_frames, num_joints, 3))
    for t in range(num_frames):
        world = [None] * num_joints
        for j in range(num_joints):
            local = np.eye(3)
            for axis, angle in zip(order, rotations_deg[t, j]):
                local = local @ rodrigues(AXES[axis], np.deg2rad(angle))
            p = parents[j]
            if p < 0:
                positions[t, j], world[j] = offsets[j] + root_positions[t], local
            else:
                positions[t, j] = positions[t, p] + world[p] @ offsets[j]
                world[j] = world[p] @ local
    return positions


def tree(spec):
    """[(name, parent name or None, offset)] -> names, parents, offsets (listed parents first)."""
    names = [s[0] for s in spec]
    parents = [names.index(s[1]) if s[1] is not None else -1 for s in spec]
    return names, parents, np.array([s[2] for s in spec], np.float64)


# CMU BVH conversion skeleton (31 joints + end sites), CMU ASF units, y up, facing +z.
CMU_SPEC = [
    ("Hips", None, [0, 0, 0]),
    ("LHipJoint", "Hips", [0, 0, 0]),
    ("LeftUpLeg", "LHipJoint", [1.85590, -1.73949, 0.84976]),
    ("LeftLeg", "LeftUpLeg", [2.36836, -6.50702, 0]),
    ("LeftFoot", "LeftLeg", [2.53268, -6.95849, 0]),
    ("LeftToeBase", "LeftFoot", [0.15935, -0.43781, 1.94506]),
    ("LeftToeBase_end", "LeftToeBase", [0, 0, 1.00661]),
    ("RHipJoint", "Hips", [0, 0, 0]),
    ("RightUpLeg", "RHipJoint", [-1.68297, -1.73949, 0.84976]),
    ("RightLeg", "RightUpLeg", [-2.44709, -6.72334, 0]),
    ("RightFoot", "RightLeg", [-2.43843, -6.69953, 0]),
    ("RightToeBase", "RightFoot", [-0.20854, -0.57295, 2.02172]),
    ("RightToeBase_end", "RightToeBase", [0, 0, 1.05594]),
    ("LowerBack", "Hips", [0, 0, 0]),
    ("Spine", "LowerBack", [-0.01560, 2.23971, -0.03712]),
    ("Spine1", "Spine", [0.05490, 2.19225, -0.19086]),
    ("Neck", "Spine1", [0, 0, 0]),
    ("Neck1", "Neck", [-0.12403, 1.43168, 0.27585]),
    ("Head", "Neck1", [0.17855, 1.46173, -0.32578]),
    ("Head_end", "Head", [0.07217, 1.51590, -0.14537]),
    ("LeftShoulder", "Spine1", [0, 0, 0]),
    ("LeftArm", "LeftShoulder", [3.27650, 0.85634, 0.05396]),
    ("LeftForeArm", "LeftArm", [4.96755, 0, 0]),
    ("LeftHand", "LeftForeArm", [3.35751, 0, 0]),
    ("LeftHand_end", "LeftHand", [0.79697, 0, 0]),
    ("RightShoulder", "Spine1", [0, 0, 0]),
    ("RightArm", "RightShoulder", [-3.24434, 1.02034, 0.34688]),
    ("RightForeArm", "RightArm", [-5.21859, 0, 0]),
    ("RightHand", "RightForeArm", [-3.36504, 0, 0]),
    ("RightHand_end", "RightHand", [-0.62044, 0, 0]),
]
CMU_UNIT = 0.0254 / 0.45


def mixamo_spec(prefix="mixamorig:", spine2=True, toes=True):
    """A Mixamo-like T-pose in metres, y up, facing +z (left is +x)."""
    p = prefix
    spec = [
        (p + "Hips", None, [0, 0, 0]),
        (p + "Spine", p + "Hips", [0, 0.10, 0.01]),
        (p + "Spine1", p + "Spine", [0, 0.12, 0]),
    ]
    top = p + "Spine1"
    if spine2:
        spec.append((p + "Spine2", p + "Spine1", [0, 0.13, 0]))
        top = p + "Spine2"
    spec += [
        (p + "Neck", top, [0, 0.15, 0]),
        (p + "Head", p + "Neck", [0, 0.10, 0.02]),
        (p + "HeadTop_End", p + "Head", [0, 0.18, 0]),
    ]
    for side, sign in (("Left", 1.0), ("Right", -1.0)):
        spec += [
            (p + side + "Shoulder", top, [sign * 0.06, 0.10, 0]),
            (p + side + "Arm", p + side + "Shoulder", [sign * 0.12, 0, 0]),
            (p + side + "ForeArm", p + side + "Arm", [sign * 0.26, 0, 0]),
            (p + side + "Hand", p + side + "ForeArm", [sign * 0.25, 0, 0]),
        ]
    for side, sign in (("Left", 1.0), ("Right", -1.0)):
        spec += [
            (p + side + "UpLeg", p + "Hips", [sign * 0.09, -0.06, 0]),
            (p + side + "Leg", p + side + "UpLeg", [0, -0.42, 0]),
            (p + side + "Foot", p + side + "Leg", [0, -0.41, 0]),
        ]
        if toes:
            spec += [
                (p + side + "ToeBase", p + side + "Foot", [0, -0.05, 0.13]),
                (p + side + "Toe_End", p + side + "ToeBase", [0, 0, 0.06]),
            ]
    return spec


MIXAMO_SLOTS = {
    "pelvis": "Hips", "left_hip": "LeftUpLeg", "right_hip": "RightUpLeg", "spine1": "Spine",
    "left_knee": "LeftLeg", "right_knee": "RightLeg", "spine2": "Spine1", "left_ankle": "LeftFoot",
    "right_ankle": "RightFoot", "spine3": "Spine2", "left_foot": "LeftToeBase",
    "right_foot": "RightToeBase", "neck": "Neck", "left_collar": "LeftShoulder",
    "right_collar": "RightShoulder", "head": "Head", "left_shoulder": "LeftArm",
    "right_shoulder": "RightArm", "left_elbow": "LeftForeArm", "right_elbow": "RightForeArm",
    "left_wrist": "LeftHand", "right_wrist": "RightHand",
}
CMU_SLOTS = {
    "pelvis": "Hips", "left_hip": "LeftUpLeg", "right_hip": "RightUpLeg", "spine1": "Spine",
    "left_knee": "LeftLeg", "right_knee": "RightLeg", "left_ankle": "LeftFoot",
    "right_ankle": "RightFoot", "spine3": "Spine1", "left_foot": "LeftToeBase",
    "right_foot": "RightToeBase", "neck": "Neck1", "head": "Head", "left_shoulder": "LeftArm",
    "right_shoulder": "RightArm", "left_elbow": "LeftForeArm", "right_elbow": "RightForeArm",
    "left_wrist": "LeftHand", "right_wrist": "RightHand",
}


def motion(num_frames, num_joints, seed, amplitude=12.0):
    """Small random joint rotations (frame 0: rest pose) and a root path with a yaw about +y."""
    rng = np.random.default_rng(seed)
    rotations = rng.uniform(-amplitude, amplitude, size=(num_frames, num_joints, 3))
    rotations[0] = 0.0
    rotations[:, 0] = 0.0
    rotations[:, 0, 2] = np.linspace(0, 40, num_frames)  # ZXY order: third angle is about y
    root = np.stack([np.linspace(0, 1, num_frames), np.full(num_frames, 0.95),
                     np.linspace(0, 0.5, num_frames)], axis=-1)
    return rotations, root


def check_body_layout(frame):
    """Semantic checks on a T-pose frame [22, 3], Y up, facing +z."""
    j = {name: frame[i] for name, i in T2M.items()}
    assert j["left_wrist"][0] > j["right_wrist"][0] + 0.5
    assert j["left_hip"][0] > j["right_hip"][0]
    assert j["left_shoulder"][0] > j["right_shoulder"][0]
    assert np.argmax(frame[:, 1]) == T2M["head"]
    assert min(j["left_foot"][1], j["right_foot"][1]) <= frame[:, 1].min() + 1e-6
    assert j["left_foot"][2] > j["left_ankle"][2] and j["right_foot"][2] > j["right_ankle"][2]
    bones = np.linalg.norm(frame[1:] - frame[list(T2M_SKELETON.parents[1:])], axis=-1)
    assert bones.min() > 0.01, bones


def test_cmu_skeleton_maps_onto_t2m(tmp_path):
    names, parents, offsets = tree(CMU_SPEC)
    rotations, root = motion(31, len(names), seed=1)
    path = str(tmp_path / "cmu_walk.bvh")
    order = write_bvh(path, names, parents, offsets, rotations, root / CMU_UNIT, fps=60)
    assert list(order) == list(range(len(names)))
    mocap = read_bvh(path)
    assert mocap.unit == "cmu"
    assert map_joints_to_t2m(mocap.names)[0] == "cmu"
    joints = retarget_to_t2m(mocap, fps=20)
    assert joints.shape == (11, 22, 3) and joints.dtype == np.float32
    expected = reference_fk(parents, offsets * CMU_UNIT, rotations, root)[::3]  # 60 -> 20 fps
    for t2m_name, cmu_name in CMU_SLOTS.items():
        np.testing.assert_allclose(joints[:, T2M[t2m_name]], expected[:, names.index(cmu_name)],
                                   atol=ATOL, err_msg=t2m_name)
    check_body_layout(joints[0])
    # spine2 is interpolated on spine1 -> spine3 at the target-length fraction.
    fraction = TARGET["spine2"] / (TARGET["spine2"] + TARGET["spine3"])
    np.testing.assert_allclose(
        joints[:, T2M["spine2"]],
        joints[:, T2M["spine1"]] + fraction * (joints[:, T2M["spine3"]] - joints[:, T2M["spine1"]]),
        atol=ATOL)
    # Collars lie on spine3 -> shoulder.
    fraction = TARGET["left_collar"] / (TARGET["left_collar"] + TARGET["left_shoulder"])
    spine3, shoulder = joints[:, T2M["spine3"]], joints[:, T2M["left_shoulder"]]
    np.testing.assert_allclose(joints[:, T2M["left_collar"]], spine3 + fraction * (shoulder - spine3),
                               atol=ATOL)


def y_up_to_z_up(points):
    """(x, y, z) y-up facing +z -> (x, -z, y): z up, facing -y (Blender's convention)."""
    points = np.asarray(points)
    return np.stack([points[..., 0], -points[..., 2], points[..., 1]], axis=-1)


def z_up_to_y_up(points):
    return np.stack([points[..., 0], points[..., 2], -points[..., 1]], axis=-1)


@pytest.mark.parametrize("up_axis", ["auto", "z"])
def test_mixamo_z_up_centimetres(tmp_path, up_axis):
    names, parents, offsets = tree(mixamo_spec("mixamorig:"))
    rotations, root = motion(21, len(names), seed=2)
    # Author the clip directly in z-up centimetres: rotate the rest pose, keep the joint rotations.
    offsets_z, root_z = y_up_to_z_up(offsets) * 100, y_up_to_z_up(root) * 100
    path = str(tmp_path / "mixamo_zup.bvh")
    write_bvh(path, names, parents, offsets_z, rotations, root_z, fps=20, channel_order="XYZ")
    mocap = read_bvh(path)
    assert mocap.unit == "cm"
    assert map_joints_to_t2m(mocap.names)[0] == "mixamo"
    joints = retarget_to_t2m(mocap, fps=20, up_axis=up_axis)
    expected = z_up_to_y_up(reference_fk(parents, offsets_z / 100, rotations, root_z / 100, "XYZ"))
    assert joints.shape == (21, 22, 3)
    for t2m_name, mixamo_name in MIXAMO_SLOTS.items():
        np.testing.assert_allclose(joints[:, T2M[t2m_name]],
                                   expected[:, names.index("mixamorig:" + mixamo_name)],
                                   atol=ATOL, err_msg=t2m_name)
    check_body_layout(joints[0])


def test_wrong_up_axis_is_not_silently_fixed(tmp_path):
    names, parents, offsets = tree(mixamo_spec("mixamorig:"))
    rotations, root = motion(3, len(names), seed=2)
    path = str(tmp_path / "zup.bvh")
    write_bvh(path, names, parents, y_up_to_z_up(offsets), rotations * 0, y_up_to_z_up(root), fps=20)
    as_y = retarget_to_t2m(read_bvh(path), up_axis="y")
    assert np.argmax(as_y[0, :, 2]) == T2M["head"]  # head stays along +z when told y is up
    with pytest.raises(T2LMError, match="zup.bvh.*unknown up_axis 'w'"):
        retarget_to_t2m(read_bvh(path), up_axis="w")


def test_mixamo_without_prefix_fewer_spine_joints_and_no_toes(tmp_path):
    names, parents, offsets = tree(mixamo_spec("", spine2=False, toes=False))
    rotations, root = motion(5, len(names), seed=4)
    path = str(tmp_path / "mixamo_small.bvh")
    write_bvh(path, names, parents, offsets, rotations, root, fps=20)
    mocap = read_bvh(path)
    assert mocap.unit == "m"
    chosen, found = map_joints_to_t2m(mocap.names)
    assert chosen == "mixamo"
    assert found["spine3"] is None and found["left_foot"] is None
    # By meaning (the default with the hierarchy) the chest is where the arms hang: Spine1 is spine3 there.
    chosen, by_meaning = map_joints_to_t2m(mocap.names, parents=mocap.parents, joints=mocap.joints)
    assert chosen == "meaning" and mocap.names[by_meaning["spine3"]] == "Spine1"
    assert by_meaning["spine2"] is None and by_meaning["left_foot"] is None
    joints = retarget_to_t2m(mocap, name_map="mixamo")
    expected = reference_fk(parents, offsets, rotations, root)
    np.testing.assert_allclose(joints[:, T2M["spine2"]], expected[:, names.index("Spine1")], atol=ATOL)
    # spine3 on spine2 -> neck at the target-length fraction.
    fraction = TARGET["spine3"] / (TARGET["spine3"] + TARGET["neck"])
    neck, spine2 = expected[:, names.index("Neck")], expected[:, names.index("Spine1")]
    np.testing.assert_allclose(joints[:, T2M["spine3"]], spine2 + fraction * (neck - spine2), atol=ATOL)
    check_body_layout(joints[0])
    # Synthesised toes: below and in front of the ankle, about a third of the shin away.
    shin = np.linalg.norm(joints[0, T2M["left_ankle"]] - joints[0, T2M["left_knee"]])
    toe = joints[0, T2M["left_foot"]] - joints[0, T2M["left_ankle"]]
    assert toe[1] < 0 and toe[2] > 0 and 0.2 * shin < np.linalg.norm(toe) < 0.5 * shin


def test_user_name_map_and_its_errors(tmp_path):
    french = {name: f"os_{i:02d}" for i, name in enumerate(T2M_JOINT_NAMES)}
    rng = np.random.default_rng(5)
    joints = rng.normal(size=(4, 22, 3)).astype(np.float32)
    joints[:, T2M["head"], 1] += 5.0  # head well above the feet: y up
    shuffled = rng.permutation(22)
    mocap = Mocap(joints=joints[:, shuffled], names=tuple(french[T2M_JOINT_NAMES[i]] for i in shuffled),
                  parents=(-1,) + (0,) * 21, fps=20.0, source="user.npz")
    out = retarget_to_t2m(mocap, fps=20, name_map=french)
    np.testing.assert_allclose(out, joints, atol=1e-6)

    partial = {k: v for k, v in french.items() if k not in ("left_wrist", "right_elbow", "spine2")}
    with pytest.raises(T2LMError) as info:
        retarget_to_t2m(mocap, name_map=partial)
    assert "user.npz" in str(info.value)
    assert "right_elbow, left_wrist" in str(info.value) and "spine2" not in str(info.value)
    no_spine = dict(french, spine2=None)
    out = retarget_to_t2m(mocap, name_map=no_spine)  # spine2 is interpolated, not an error
    assert np.isfinite(out).all()
    with pytest.raises(T2LMError, match="user.npz.*not T2M joints: \\['left_hand'\\]"):
        retarget_to_t2m(mocap, name_map=dict(french, left_hand="os_01"))
    with pytest.raises(T2LMError, match="user.npz.*not in the file: \\['nope'\\]"):
        retarget_to_t2m(mocap, name_map=dict(french, pelvis="nope"))


def test_missing_essential_joints_are_listed(tmp_path):
    spec = [s for s in CMU_SPEC if "Left" not in s[0] or "Leg" in s[0] or "Foot" in s[0]
            or "Toe" in s[0]]  # no left arm
    names, parents, offsets = tree(spec)
    path = str(tmp_path / "one_armed.bvh")
    write_bvh(path, names, parents, offsets, np.zeros((2, len(names), 3)), np.zeros((2, 3)), fps=30)
    with pytest.raises(T2LMError) as info:
        retarget_to_t2m(read_bvh(path))
    message = str(info.value)
    assert "one_armed.bvh" in message
    assert "left_shoulder, left_elbow, left_wrist" in message
    assert "right_wrist" not in message.split("source joints")[0]


def test_t2m_named_bvh_round_trip(tmp_path):
    # A T2M skeleton exported with T2M names comes back in the same slots.
    offsets = T2M_SKELETON.target_offsets()
    parents = T2M_SKELETON.parents
    rotations, root = motion(6, 22, seed=6)
    path = str(tmp_path / "t2m.bvh")
    order = write_bvh(path, T2M_JOINT_NAMES, parents, offsets, rotations, root, fps=20)
    joints = retarget_to_t2m(read_bvh(path, units="m"))
    np.testing.assert_allclose(joints, reference_fk(parents, offsets, rotations, root), atol=ATOL)
    assert list(order) != list(range(22))  # the file's order differs; names put joints back


def test_resample_length_and_linear_values(tmp_path):
    names, parents, offsets = tree(mixamo_spec(""))
    num_frames, src_fps = 16, 30.0
    rotations = np.zeros((num_frames, len(names), 3))
    frames = np.arange(num_frames, dtype=np.float64)
    root = np.stack([0.01 * frames ** 2, np.full(num_frames, 0.95), np.zeros(num_frames)], axis=-1)
    path = str(tmp_path / "accelerating.bvh")
    write_bvh(path, names, parents, offsets, rotations, root, fps=src_fps)
    mocap = read_bvh(path)
    joints = retarget_to_t2m(mocap, fps=20)
    # Output frame k at time k / 20 s = source frame 1.5 k; frames while 1.5 k <= 15.
    assert joints.shape[0] == 11
    expected_x = np.interp(1.5 * np.arange(11), frames, root[:, 0])
    np.testing.assert_allclose(joints[:, T2M["pelvis"], 0], expected_x, atol=ATOL)
    # Odd frames are midpoints of neighbours (0.01 * 1.5^2 would be the exact quadratic at k = 1).
    assert joints[1, T2M["pelvis"], 0] == pytest.approx(0.5 * (root[1, 0] + root[2, 0]), abs=ATOL)
    assert retarget_to_t2m(mocap, fps=None).shape[0] == num_frames
    assert retarget_to_t2m(mocap, fps=60).shape[0] == 31


@pytest.mark.parametrize("rename", [
    lambda n: "mixamorig1:" + n,
    lambda n: "mixamorig_" + n,
    lambda n: "Character|" + n.upper(),
    lambda n: n.lower(),
])
def test_names_match_case_and_prefix_insensitively(rename):
    names, parents, offsets = tree(mixamo_spec(""))
    rotations, root = motion(3, len(names), seed=8)
    positions = reference_fk(parents, offsets, rotations, root)
    mocap = Mocap(joints=positions.astype(np.float32), names=tuple(rename(n) for n in names),
                  parents=tuple(parents), fps=20.0, source="renamed.bvh")
    assert map_joints_to_t2m(mocap.names)[0] == "mixamo"
    joints = retarget_to_t2m(mocap)
    for t2m_name, mixamo_name in MIXAMO_SLOTS.items():
        np.testing.assert_allclose(joints[:, T2M[t2m_name]], positions[:, names.index(mixamo_name)],
                                   atol=ATOL, err_msg=t2m_name)
