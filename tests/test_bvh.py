"""BVH reading and writing against hand-computed positions and an independent numpy FK.

The reference math here builds rotations with Rodrigues' formula (axis-angle), not with the
module's own helpers. Tolerances: 1e-5 m for positions, 1e-6 relative for fps.
"""

import os
import textwrap

import numpy as np
import pytest

from t2lm_jax.errors import T2LMError
from t2lm_jax.motion.bvh import parse_bvh, read_bvh, write_bvh

ATOL = 1e-5
AXES = {"X": np.array([1.0, 0, 0]), "Y": np.array([0, 1.0, 0]), "Z": np.array([0, 0, 1.0])}


def rodrigues(axis, angle_rad):
    axis = np.asarray(axis, np.float64) / np.linalg.norm(axis)
    x, y, z = axis
    k = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])
    return np.eye(3) + np.sin(angle_rad) * k + (1 - np.cos(angle_rad)) * (k @ k)


def euler(angles_deg, order):
    """R = R_order[0] @ R_order[1] @ R_order[2] (BVH's listed-order composition)."""
    rotation = np.eye(3)
    for axis, angle in zip(order, angles_deg):
        rotation = rotation @ rodrigues(AXES[axis], np.deg2rad(angle))
    return rotation


def reference_fk(parents, offsets, rotations_deg, root_positions, orders):
    """World positions, frame by frame; joints must be listed parents first."""
    num_frames, num_joints = rotations_deg.shape[:2]
    positions = np.zeros((num_frames, num_joints, 3))
    for t in range(num_frames):
        world = [None] * num_joints
        for j in range(num_joints):
            local = euler(rotations_deg[t, j], orders[j])
            p = parents[j]
            if p < 0:
                positions[t, j] = offsets[j] + root_positions[t]
                world[j] = local
            else:
                positions[t, j] = positions[t, p] + world[p] @ offsets[j]
                world[j] = world[p] @ local
    return positions


def write_text(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text).lstrip("\n"))
    return str(path)


CHAIN = """
HIERARCHY
ROOT a
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT b
  {
    OFFSET 0 1 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT c
    {
      OFFSET 0 1 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      End Site
      {
        OFFSET 0 0.5 0
      }
    }
  }
}
MOTION
Frames: 3
Frame Time: 0.0333333
1 2 3 0 0 0 0 0 0 0 0 0
1 2 3 90 0 0 0 0 0 0 0 0
1 2 3 0 0 0 90 0 0 0 0 0
"""


def test_root_z_rotation_moves_children(tmp_path):
    mocap = read_bvh(write_text(tmp_path, "chain.bvh", CHAIN), units="m")
    assert mocap.names == ("a", "b", "c", "c_end")
    assert mocap.parents == (-1, 0, 1, 2)
    assert mocap.joints.dtype == np.float32 and mocap.joints.shape == (3, 4, 3)
    expected = np.array([
        [[1, 2, 3], [1, 3, 3], [1, 4, 3], [1, 4.5, 3]],          # rest: straight up +y
        [[1, 2, 3], [0, 2, 3], [-1, 2, 3], [-1.5, 2, 3]],        # root +90 about z: +y -> -x
        [[1, 2, 3], [1, 3, 3], [0, 3, 3], [-0.5, 3, 3]],         # b +90 about z bends c to -x
    ])
    np.testing.assert_allclose(mocap.joints, expected, atol=ATOL)
    assert mocap.fps == 30.0
    assert mocap.source.endswith("chain.bvh")


def _two_joint_file(tmp_path, name, channels, values):
    return write_text(tmp_path, name, f"""
        HIERARCHY
        ROOT r
        {{
          OFFSET 0 0 0
          CHANNELS 3 {channels}
          JOINT s
          {{
            OFFSET 0 1 0
            CHANNELS 3 Zrotation Xrotation Yrotation
            End Site
            {{
              OFFSET 0 1 0
            }}
          }}
        }}
        MOTION
        Frames: 1
        Frame Time: 0.05
        {values} 0 0 0
        """)


def test_channel_order_matters(tmp_path):
    # ZXY with Z=90, X=90: R = Rz(90) Rx(90); (0,1,0) -> Rx -> (0,0,1) -> Rz -> (0,0,1).
    zxy = read_bvh(_two_joint_file(tmp_path, "zxy.bvh", "Zrotation Xrotation Yrotation", "90 90 0"),
                   units="m")
    # XYZ with X=90, Z=90: R = Rx(90) Rz(90); (0,1,0) -> Rz -> (-1,0,0) -> Rx -> (-1,0,0).
    xyz = read_bvh(_two_joint_file(tmp_path, "xyz.bvh", "Xrotation Yrotation Zrotation", "90 0 90"),
                   units="m")
    np.testing.assert_allclose(zxy.joints[0, 1], [0, 0, 1], atol=ATOL)
    np.testing.assert_allclose(xyz.joints[0, 1], [-1, 0, 0], atol=ATOL)
    np.testing.assert_allclose(zxy.joints[0, 2], [0, 0, 2], atol=ATOL)
    np.testing.assert_allclose(xyz.joints[0, 2], [-2, 0, 0], atol=ATOL)


@pytest.mark.parametrize("order", ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"])
def test_every_channel_order_against_rodrigues(tmp_path, order):
    rng = np.random.default_rng(7)
    angles = rng.uniform(-170, 170, size=3)
    channels = " ".join(a + "rotation" for a in order)
    values = " ".join(f"{v:.6f}" for v in angles)
    mocap = read_bvh(_two_joint_file(tmp_path, f"{order}.bvh", channels, values), units="m")
    rotation = euler(angles, order)
    np.testing.assert_allclose(mocap.joints[0, 1], rotation @ [0, 1, 0], atol=ATOL)
    np.testing.assert_allclose(mocap.joints[0, 2], rotation @ [0, 2, 0], atol=ATOL)


@pytest.mark.parametrize("b_channels,b_values", [
    ("Xposition Yposition Zposition Zrotation Xrotation Yrotation", "0.5 0 0 90 0 0"),
    ("Zrotation Xrotation Yrotation Xposition Yposition Zposition", "90 0 0 0.5 0 0"),
])
def test_six_channel_joint_and_rotation_only_root(tmp_path, b_channels, b_values):
    path = write_text(tmp_path, "six.bvh", f"""
        HIERARCHY
        ROOT a
        {{
          OFFSET 0 1 0
          CHANNELS 3 Zrotation Xrotation Yrotation
          JOINT b
          {{
            OFFSET 0 1 0
            CHANNELS 6 {b_channels}
            JOINT c
            {{
              OFFSET 0 1 0
              CHANNELS 3 Zrotation Xrotation Yrotation
              End Site
              {{
                OFFSET 0 1 0
              }}
            }}
          }}
        }}
        MOTION
        Frames: 1
        Frame Time: 0.05
        90 0 0 {b_values} 0 0 0
        """)
    mocap = read_bvh(path, units="m")
    # Rotation-only root sits at its OFFSET; b = root + Rz90 (offset + translation)
    #                                          = (0,1,0) + Rz90 (0.5,1,0).
    np.testing.assert_allclose(mocap.joints[0, 0], [0, 1, 0], atol=ATOL)
    np.testing.assert_allclose(mocap.joints[0, 1], [-1, 1.5, 0], atol=ATOL)
    # c = b + Rz90 Rz90 (0,1,0) = b + (0,-1,0).
    np.testing.assert_allclose(mocap.joints[0, 2], [-1, 0.5, 0], atol=ATOL)


def test_end_sites_optional_and_uniquely_named(tmp_path):
    path = write_text(tmp_path, "ends.bvh", """
        HIERARCHY
        ROOT hip
        {
          OFFSET 0 0 0
          CHANNELS 3 Xposition Yposition Zposition
          End Site
          {
            OFFSET 1 0 0
          }
          End Site
          {
            OFFSET -1 0 0
          }
          JOINT hip_end
          {
            OFFSET 0 1 0
            CHANNELS 0
          }
        }
        MOTION
        Frames: 2
        Frame Time: 0.1
        0 0 0
        0 5 0
        """)
    mocap = read_bvh(path, units="m")
    assert len(set(mocap.names)) == 4
    assert mocap.names[3] == "hip_end"  # the real joint keeps its name
    assert mocap.end_site == (False, True, True, False)
    np.testing.assert_allclose(mocap.joints[1], [[0, 5, 0], [1, 5, 0], [-1, 5, 0], [0, 6, 0]], atol=ATOL)
    without = read_bvh(path, units="m", end_sites=False)
    assert without.names == ("hip", "hip_end") and without.parents == (-1, 0)
    np.testing.assert_allclose(without.joints, mocap.joints[:, [0, 3]], atol=ATOL)


def _stick_figure():
    """A 1.70 m T-pose (metres, y up, facing +z), joints listed parents first."""
    names = ["hips", "spine", "neck", "head", "head_end", "l_arm", "l_hand", "r_arm", "r_hand",
             "l_leg", "l_foot", "r_leg", "r_foot"]
    parents = [-1, 0, 1, 2, 3, 2, 5, 2, 7, 0, 9, 0, 11]
    offsets = np.array([
        [0, 0, 0], [0, 0.25, 0], [0, 0.25, 0], [0, 0.1, 0], [0, 0.15, 0],
        [0.2, 0, 0], [0.5, 0, 0], [-0.2, 0, 0], [-0.5, 0, 0],
        [0.1, -0.45, 0], [0, -0.45, 0.05], [-0.1, -0.45, 0], [0, -0.45, 0.05],
    ])
    return names, parents, offsets


@pytest.mark.parametrize("metres_per_unit,unit", [
    (1.0, "m"), (0.01, "cm"), (0.001, "mm"), (0.0254, "inch"), (0.0254 / 0.45, "cmu"),
])
def test_unit_detection_from_rest_height(tmp_path, metres_per_unit, unit):
    names, parents, offsets = _stick_figure()
    rng = np.random.default_rng(3)
    rotations = rng.uniform(-30, 30, size=(4, len(names), 3))
    root = np.array([0.2, 0.9, -0.4]) + rng.normal(scale=0.1, size=(4, 3))
    path = str(tmp_path / f"figure_{unit}.bvh")
    write_bvh(path, names, parents, offsets / metres_per_unit, rotations, root / metres_per_unit, fps=30)
    mocap = read_bvh(path)
    assert mocap.unit == unit
    assert mocap.metres_per_unit == pytest.approx(metres_per_unit)
    expected = reference_fk(parents, offsets, rotations, root, ["ZXY"] * len(names))
    np.testing.assert_allclose(mocap.joints, expected, atol=ATOL)


def test_explicit_units(tmp_path):
    path = write_text(tmp_path, "chain_cm.bvh", CHAIN)
    metres = read_bvh(path, units="m").joints
    np.testing.assert_allclose(read_bvh(path, units="cm").joints, metres / 100, atol=1e-7)
    np.testing.assert_allclose(read_bvh(path, units="mm").joints, metres / 1000, atol=1e-8)
    np.testing.assert_allclose(read_bvh(path, units="inch").joints, metres * 0.0254, atol=1e-7)
    np.testing.assert_allclose(read_bvh(path, units=0.5).joints, metres * 0.5, atol=1e-7)
    assert read_bvh(path, units="cm").unit == "cm"
    assert read_bvh(path, units=0.5).unit == "custom"
    with pytest.raises(T2LMError, match="chain_cm.bvh.*unknown units 'furlong'"):
        read_bvh(path, units="furlong")
    with pytest.raises(T2LMError, match="chain_cm.bvh"):
        read_bvh(path, units=-1.0)


def test_write_read_roundtrip_random(tmp_path):
    rng = np.random.default_rng(0)
    num_joints, num_frames = 16, 9
    parents = [-1] + [int(rng.integers(0, j)) for j in range(1, num_joints)]
    offsets = rng.normal(scale=0.3, size=(num_joints, 3))
    rotations = rng.uniform(-180, 180, size=(num_frames, num_joints, 3))
    root = rng.normal(size=(num_frames, 3))
    orders = ["".join(rng.permutation(list("XYZ"))) for _ in range(num_joints)]
    has_child = {p for p in parents if p >= 0}
    end_sites = [j not in has_child and j % 2 == 0 for j in range(num_joints)]
    names = [f"j{j}" for j in range(num_joints)]
    path = str(tmp_path / "random.bvh")
    order = write_bvh(path, names, parents, offsets, rotations, root, fps=60, channel_order=orders,
                      end_sites=end_sites)
    assert sorted(order) == list(range(num_joints))
    mocap = read_bvh(path, units="m")
    expected = reference_fk(parents, offsets, rotations, root, orders)
    np.testing.assert_allclose(mocap.joints, expected[:, list(order)], atol=ATOL)
    assert len(set(mocap.names)) == num_joints
    for new, old in enumerate(order):
        if end_sites[old]:
            assert mocap.names[new].startswith(f"j{parents[old]}_end") and mocap.end_site[new]
        else:
            assert mocap.names[new] == names[old]
        assert mocap.parents[new] == (order.index(parents[old]) if parents[old] >= 0 else -1)
    assert mocap.fps == pytest.approx(60.0, rel=1e-6)
    # Raw channel values come back exactly (to the written precision).
    bvh = parse_bvh(path)
    assert bvh.motion.shape == (num_frames, 6 + 3 * (num_joints - 1 - sum(end_sites)))
    np.testing.assert_allclose(bvh.motion[:, :3], root, atol=1e-6)


@pytest.mark.parametrize("frame_time,fps", [
    ("0.0333333", 30.0), ("0.008333", 120.0), ("0.0333667", 1 / 0.0333667), ("0.04", 25.0), ("0.1", 10.0),
])
def test_fps_from_frame_time(tmp_path, frame_time, fps):
    text = CHAIN.replace("Frame Time: 0.0333333", f"Frame Time: {frame_time}")
    mocap = read_bvh(write_text(tmp_path, "ft.bvh", text), units="m")
    assert mocap.fps == pytest.approx(fps, rel=1e-12)  # rounded frame times snap to whole fps


def test_writer_fps(tmp_path):
    names, parents, offsets = _stick_figure()
    path = str(tmp_path / "w24.bvh")
    write_bvh(path, names, parents, offsets, np.zeros((2, len(names), 3)), np.zeros((2, 3)), fps=24)
    assert read_bvh(path).fps == pytest.approx(24.0, rel=1e-9)


def test_long_clip_shapes(tmp_path):
    names, parents, offsets = _stick_figure()
    rng = np.random.default_rng(11)
    num_frames = 600
    rotations = rng.uniform(-90, 90, size=(num_frames, len(names), 3))
    root = rng.normal(size=(num_frames, 3))
    path = str(tmp_path / "long.bvh")
    write_bvh(path, names, parents, offsets, rotations, root, fps=120, channel_order="XYZ")
    mocap = read_bvh(path, units="m")
    assert mocap.joints.shape == (num_frames, len(names), 3)
    expected = reference_fk(parents, offsets, rotations[::97], root[::97], ["XYZ"] * len(names))
    np.testing.assert_allclose(mocap.joints[::97], expected, atol=ATOL)


# ------------------------------------------------------------------ errors


def _lines(text):
    return textwrap.dedent(text).lstrip("\n").splitlines()


def _mutate(fn):
    lines = _lines(CHAIN)
    return "\n".join(fn(lines)) + "\n"


def _replace(old, new):
    return lambda lines: [line.replace(old, new) for line in lines]


def _drop_line(predicate):
    def fn(lines):
        index = next(i for i, line in enumerate(lines) if predicate(line))
        return lines[:index] + lines[index + 1:]
    return fn


ERROR_CASES = {
    # name: (mutation of CHAIN, regex the message must match after the file name)
    "unbalanced_missing_close": (_drop_line(lambda l: l.strip() == "}"), r"unbalanced braces"),
    "unbalanced_extra_close": (lambda ls: ls[:ls.index("MOTION")] + ["}"] + ls[ls.index("MOTION"):],
                               r"line 21: unbalanced braces"),
    "joint_without_offset": (_drop_line(lambda l: l.strip() == "OFFSET 0 1 0"),
                             r"line 6: JOINT b has no OFFSET"),
    "joint_without_channels": (_drop_line(lambda l: l.strip().startswith("CHANNELS 3")),
                               r"line 6: JOINT b has no CHANNELS"),
    "unknown_channel": (_replace("CHANNELS 3 Zrotation Xrotation Yrotation",
                                 "CHANNELS 3 Zrotation Wrotation Yrotation"),
                        r"line 9: unknown channel 'Wrotation'"),
    "missing_motion": (lambda ls: ls[:ls.index("MOTION")], r"missing MOTION section"),
    "missing_frames_line": (_drop_line(lambda l: l.startswith("Frames:")), r"line 22: expected 'Frames:"),
    "wrong_value_count": (_replace("1 2 3 90 0 0 0 0 0 0 0 0", "1 2 3 90 0 0 0 0 0 0 0"),
                          r"line 25: frame has 11 values, the hierarchy declares 12 channels"),
    "non_numeric": (_replace("1 2 3 0 0 0 90 0 0 0 0 0", "1 2 3 0 0 0 ninety 0 0 0 0 0"),
                    r"line 26: value 7 \('ninety'\) is not a number"),
    "nan_value": (_replace("1 2 3 0 0 0 90 0 0 0 0 0", "1 2 3 0 0 0 nan 0 0 0 0 0"),
                  r"line 26: value 7 is not finite"),
    "zero_frame_time": (_replace("Frame Time: 0.0333333", "Frame Time: 0"),
                        r"line 23: Frame Time must be positive"),
    "negative_frame_time": (_replace("Frame Time: 0.0333333", "Frame Time: -0.01"),
                            r"line 23: Frame Time must be positive"),
    "bad_offset": (_replace("OFFSET 0 0.5 0", "OFFSET 0 half 0"),
                   r"line 16: OFFSET .*'half' is not a number"),
    "no_hierarchy": (lambda ls: ls[1:], r"line 1: expected HIERARCHY"),
    "empty": (lambda ls: [], r"empty file"),
}


def test_chain_line_numbers_are_as_the_error_cases_assume():
    lines = _lines(CHAIN)
    assert lines[5].strip() == "JOINT b" and lines[8].startswith("    CHANNELS 3 Zrotation")
    assert lines[15].strip() == "OFFSET 0 0.5 0" and lines[20] == "MOTION"
    assert lines[22].startswith("Frame Time") and lines[24].startswith("1 2 3 90")


@pytest.mark.parametrize("case", sorted(ERROR_CASES))
def test_errors_name_file_and_line(tmp_path, case):
    mutation, pattern = ERROR_CASES[case]
    path = tmp_path / f"broken_{case}.bvh"
    path.write_text(_mutate(mutation))
    with pytest.raises(T2LMError) as info:
        read_bvh(str(path), units="m")
    message = str(info.value)
    assert f"broken_{case}.bvh" in message
    assert __import__("re").search(pattern, message), message


@pytest.mark.parametrize("header", ["Frames: 2", "Frames: 4"])
def test_a_frame_count_off_by_one_is_a_warning_and_the_lines_are_used(tmp_path, header):
    from t2lm_jax.motion.bvh import BvhWarning

    path = tmp_path / "off_by_one.bvh"
    # Also what exporters write: CRLF line ends, tabs, a long Frame Time, trailing blank lines. Line 23 of
    # the file (CHAIN starts with an empty line) is the Frames line.
    text = CHAIN.replace("Frames: 3", header).replace("Frame Time: 0.0333333", "Frame Time:\t0.033333333333")
    path.write_bytes((text.replace("  ", "\t") + "\n\n  \n").replace("\n", "\r\n").encode())
    with pytest.warns(BvhWarning, match=rf"off_by_one\.bvh: line 23: header says {header} but 3 frame lines"):
        mocap = read_bvh(str(path), units="m")
    assert mocap.joints.shape == (3, 4, 3)
    np.testing.assert_allclose(mocap.joints, read_bvh(write_text(tmp_path, "chain.bvh", CHAIN), units="m").joints,
                               atol=ATOL)


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(T2LMError, match=r"nope\.bvh: no such BVH file"):
        read_bvh(str(tmp_path / "nope.bvh"))
    with pytest.raises(T2LMError, match="is a directory"):
        read_bvh(str(tmp_path))


def test_zero_frames_is_an_error(tmp_path):
    text = _mutate(lambda ls: [l for l in ls if not l.startswith("1 2 3")])
    path = tmp_path / "zero.bvh"
    path.write_text(text.replace("Frames: 3", "Frames: 0"))
    assert parse_bvh(str(path)).num_frames == 0
    with pytest.raises(T2LMError, match="zero.bvh: the MOTION section has no frames"):
        read_bvh(str(path))


def test_writer_rejects_bad_input(tmp_path):
    names, parents, offsets = _stick_figure()
    rot = np.zeros((2, len(names), 3))
    root = np.zeros((2, 3))
    path = str(tmp_path / "bad.bvh")
    with pytest.raises(T2LMError, match="bad.bvh.*permutation of XYZ"):
        write_bvh(path, names, parents, offsets, rot, root, fps=30, channel_order="XXY")
    with pytest.raises(T2LMError, match="bad.bvh.*exactly one root"):
        write_bvh(path, names, [-1] * len(names), offsets, rot, root, fps=30)
    with pytest.raises(T2LMError, match="bad.bvh.*rotations_deg"):
        write_bvh(path, names, parents, offsets, rot[:, :3], root, fps=30)
    with pytest.raises(T2LMError, match="bad.bvh.*cannot be an End Site"):
        write_bvh(path, names, parents, offsets, rot, root, fps=30, end_sites=[True] * len(names))
    with pytest.raises(T2LMError, match="bad.bvh.*fps"):
        write_bvh(path, names, parents, offsets, rot, root, fps=0)
    assert not os.path.exists(path)
