"""Property (fuzz) tests of the BVH reader and the commands that read BVH files.

The property: `read_bvh` returns a motion (finite joints, one name and a valid parent per joint, a positive
frame rate) or raises one T2LMError line naming the file; `t2lm render --input=X.bvh`, `t2lm info --bvh=X.bvh`
and `t2lm prepare --source=bvh` exit 0 or exit 2 with one line naming the file, never a traceback, never a
partly written --out, never a changed input (`fuzzing.run_command_checked`).

Inputs are mutations of real files (DeepMimic clips written by the project's BVH exporter, a synthetic body,
a small hand-written file): truncation, bad numbers (nan, inf, 1e400, words), missing or extra channels, wrong
channel counts, renamed and duplicated joints, deep and wide hierarchies, huge or bad frame counts and frame
times, CRLF, a BOM, binary garbage; and random bytes.
"""

from __future__ import annotations

import functools
import math
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import event, given
from hypothesis import strategies as st

from fuzzing import check_one_line, fresh_example_folder, fuzz_settings, mutated_bytes, run_command_checked
from t2lm_jax.errors import T2LMError
from t2lm_jax.motion.bvh import BvhWarning, read_bvh

SMALL_BVH = """HIERARCHY
ROOT Hips
{
\tOFFSET 0 0 0
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
\tJOINT Spine
\t{
\t\tOFFSET 0 10 0
\t\tCHANNELS 3 Zrotation Xrotation Yrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 0 10 0
\t\t}
\t}
}
MOTION
Frames: 2
Frame Time: 0.033333
0 90 0 0 0 0 0 0 0
1 90 0 5 0 0 10 0 0
"""


@functools.lru_cache(maxsize=None)
def base_files() -> dict[str, str]:
    """The valid files the mutations start from: DeepMimic clips (real mocap) and a synthetic body, each
    written by the project's BVH exporter, and SMALL_BVH."""
    from motion_fixtures import synthetic_clip
    from t2lm_jax.motion import deepmimic_to_t2m
    from t2lm_jax.motion.bvh_export import write_t2m_bvh

    clips = {"punch": deepmimic_to_t2m("punch"), "walk": deepmimic_to_t2m("walk"),
             "synthetic": synthetic_clip(5, num_frames=44).astype(np.float32)}
    texts = {"small": SMALL_BVH}
    with tempfile.TemporaryDirectory() as folder:
        for name, joints in clips.items():
            path = Path(folder) / f"{name}.bvh"
            write_t2m_bvh(path, joints, fps=20.0)
            texts[name] = path.read_text()
    return texts


# ------------------------------------------------------------------------------------------ strategies

BAD_NUMBERS = ["nan", "NaN", "inf", "-inf", "1e400", "-1e400", "1e-400", "abc", "0x10", "--1", "1,5", "1.2.3",
               "", "∞", "1e38", "3.5e38", "-0", "1_000", "١٢", "1e30", "-1e30", "1e-30", "123456789", "720", "-0.0"]
FRAME_COUNTS = ["999999999", "99999999999999999999999", "9" * 5000, "0", "-5", "1e3", "many", "", "2.5", "0x10",
                "1", "3"]
FRAME_TIMES = ["0", "0.0", "-0.05", "nan", "inf", "1e-300", "5e-324", "1e300", "1e400", "abc", "", "100",
               "3600", "1", "0.008333", "-0", "1e-9"]
CHANNEL_WORDS = ["Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation", "Wrotation",
                 "xrotation", "rotation", "{", "}", "6"]
JOINT_NAMES = ["Pelvis", "L_Hip", "Spine1", "Hips", "", "{", "}", "End", "Site", "JOINT", "ROOT", "MOTION",
               "a b", "名前", "\x00", "Head"]
GARBAGE = st.one_of(st.sampled_from(["{", "}", "ROOT x", "JOINT y", "End Site", "OFFSET 0 0 0", "CHANNELS 3",
                                     "MOTION", "Frames: 1", "Frame Time: 0.05", "HIERARCHY", "\x00\x01",
                                     "\ufeff", "0 0 0"]),
                    st.text(max_size=12))


def _number_positions(lines):
    return [(i, k) for i, line in enumerate(lines) for k, token in enumerate(line.split())
            if token.lstrip("-").replace(".", "", 1).replace("e", "", 1).lstrip("-").isdigit()]


@st.composite
def line_mutation(draw, lines):
    """One structural change of a BVH file's lines."""
    kind = draw(st.sampled_from(["number", "frames", "frame_time", "channels", "frame_values", "delete",
                                 "duplicate", "swap", "rename", "brace", "garbage", "cut"]))
    lines = list(lines)
    if not lines:
        return lines
    index = draw(st.integers(0, len(lines) - 1))
    if kind == "number":
        positions = _number_positions(lines)
        if positions:
            row, column = draw(st.sampled_from(positions))
            tokens = lines[row].split()
            tokens[column] = draw(st.one_of(st.sampled_from(BAD_NUMBERS),
                                            st.floats(allow_nan=True, allow_infinity=True).map(repr),
                                            st.integers(-10**30, 10**30).map(str)))
            lines[row] = " ".join(tokens)
    elif kind in ("frames", "frame_time"):
        label, values = ("Frames:", FRAME_COUNTS) if kind == "frames" else ("Frame Time:", FRAME_TIMES)
        rows = [i for i, line in enumerate(lines) if line.strip().startswith(label)]
        if rows:
            lines[rows[0]] = f"{label} {draw(st.sampled_from(values))}"
    elif kind == "channels":
        rows = [i for i, line in enumerate(lines) if line.strip().startswith("CHANNELS")]
        if rows:
            row = draw(st.sampled_from(rows))
            tokens = lines[row].split()
            how = draw(st.sampled_from(["count", "drop", "add", "replace"]))
            if how == "count":
                tokens[1] = draw(st.sampled_from(["-1", "0", "2", "3", "5", "6", "7", "9", "x", "1e1", "03"]))
            elif how == "drop" and len(tokens) > 2:
                del tokens[draw(st.integers(2, len(tokens) - 1))]
            elif how == "add":
                tokens.insert(draw(st.integers(2, len(tokens))), draw(st.sampled_from(CHANNEL_WORDS)))
            elif len(tokens) > 2:
                tokens[draw(st.integers(2, len(tokens) - 1))] = draw(st.sampled_from(CHANNEL_WORDS))
            lines[row] = "\t" + " ".join(tokens)
    elif kind == "frame_values":
        start = next((i for i, line in enumerate(lines) if line.strip().startswith("Frame Time")), None)
        if start is not None and start + 1 < len(lines):
            row = draw(st.integers(start + 1, len(lines) - 1))
            tokens = lines[row].split()
            how = draw(st.sampled_from(["drop", "add", "empty", "double"]))
            if how == "drop" and tokens:
                del tokens[draw(st.integers(0, len(tokens) - 1))]
            elif how == "add":
                tokens.append(draw(st.sampled_from(["0", "1.5", "nan", "x"])))
            elif how == "empty":
                tokens = []
            else:
                tokens = tokens * 2
            lines[row] = " ".join(tokens)
    elif kind == "delete":
        del lines[index]
    elif kind == "duplicate":
        lines.insert(index, lines[index])
    elif kind == "swap":
        other = draw(st.integers(0, len(lines) - 1))
        lines[index], lines[other] = lines[other], lines[index]
    elif kind == "rename":
        rows = [i for i, line in enumerate(lines) if line.strip().split()[:1] in (["JOINT"], ["ROOT"])]
        if rows:
            row = draw(st.sampled_from(rows))
            names = [lines[i].split(None, 1)[1] for i in rows if len(lines[i].split(None, 1)) > 1]
            name = draw(st.sampled_from(names + JOINT_NAMES))
            keyword = lines[row].split()[0]
            lines[row] = f"{keyword} {name}"
    elif kind == "brace":
        if draw(st.booleans()):
            rows = [i for i, line in enumerate(lines) if line.strip() in ("{", "}")]
            if rows:
                del lines[draw(st.sampled_from(rows))]
        else:
            lines.insert(index, draw(st.sampled_from(["{", "}"])))
    elif kind == "garbage":
        lines.insert(index, draw(GARBAGE))
    else:
        lines = lines[:index]
    return lines


@st.composite
def mutated_bvh(draw, bases=("small", "walk", "punch", "synthetic")) -> bytes:
    """A BVH file from `base_files` with 0-3 line mutations, then maybe other line ends, a BOM and byte-level
    damage."""
    text = base_files()[draw(st.sampled_from(bases))]
    lines = text.split("\n")
    for _ in range(draw(st.sampled_from([0, 1, 1, 1, 2, 3]))):
        lines = draw(line_mutation(lines))
    newline = draw(st.sampled_from(["\n", "\n", "\r\n", "\r"]))
    data = newline.join(lines).encode("utf-8", "surrogatepass")
    if draw(st.integers(0, 3)) == 0:
        data = "\ufeff".encode() + data
    if draw(st.integers(0, 3)) == 0:
        data = draw(mutated_bytes(data))
    return data


@st.composite
def deep_bvh(draw) -> bytes:
    """Thousands of nested JOINTs (or siblings), names that repeat in a cycle, with or without a MOTION."""
    depth = draw(st.sampled_from([3, 250, 257, 300, 2000, 6000]))
    cycle = draw(st.sampled_from([0, 1, 2, 7]))  # 0: unique names; n: names repeat every n joints
    nested = draw(st.booleans())
    lines = ["HIERARCHY", "ROOT Hips", "{", "OFFSET 0 0 0", "CHANNELS 6 Xposition Yposition Zposition Zrotation "
             "Xrotation Yrotation"]
    for index in range(depth):
        name = f"j{index % cycle if cycle else index}"
        lines += [f"JOINT {name}", "{", "OFFSET 0 0.01 0", "CHANNELS 3 Zrotation Xrotation Yrotation"]
        if not nested:
            lines.append("}")
    lines += ["}"] * ((depth if nested else 0) + 1)
    if draw(st.booleans()):
        lines += ["MOTION", f"Frames: {draw(st.sampled_from(['2', '999999999']))}", "Frame Time: 0.05"]
        lines += [" ".join(["0"] * (6 + 3 * depth))] * draw(st.integers(0, 2))
    return "\n".join(lines).encode()


ANY_BVH = st.one_of(mutated_bvh(), mutated_bvh(), deep_bvh(), st.binary(max_size=600))
# What the commands read: mostly mutations of the 22-joint clips, which a command can read through.
BODY_BVH = st.one_of(mutated_bvh(("walk", "punch", "synthetic")), mutated_bvh(("walk", "punch", "synthetic")),
                     mutated_bvh(("walk", "punch", "synthetic")), deep_bvh(), st.binary(max_size=300))


# ------------------------------------------------------------------------------------------ the property


def check_read_bvh(path: Path):
    """`read_bvh(path)`: a consistent motion, or one T2LMError line naming the file (then None)."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", BvhWarning)  # a Frames: count that is off is a warning by design
            mocap = read_bvh(path)
    except T2LMError as error:
        check_one_line(str(error), [path])
        event("T2LMError")
        return None
    event("read")
    joints = mocap.joints
    count = len(mocap.names)
    assert joints.dtype == np.float32 and joints.ndim == 3 and joints.shape[1:] == (count, 3) and len(joints) >= 1
    assert np.isfinite(joints).all()
    assert len(set(mocap.names)) == count and len(mocap.parents) == count
    assert mocap.parents[0] == -1 and all(-1 <= parent < joint for joint, parent in enumerate(mocap.parents))
    assert math.isfinite(mocap.fps) and mocap.fps > 0
    return mocap


@fuzz_settings(300)
@given(data=ANY_BVH)
def test_read_bvh_returns_a_motion_or_names_the_file(tmp_path, data):
    path = tmp_path / "clip.bvh"
    path.write_bytes(data)
    check_read_bvh(path)


@fuzz_settings(120)
@given(data=st.binary(max_size=400))
def test_read_bvh_on_random_bytes(tmp_path, data):
    path = tmp_path / "random.bvh"
    path.write_bytes(data)
    check_read_bvh(path)


@fuzz_settings(60, whole_command=True)
@given(data=BODY_BVH, command=st.sampled_from(["render", "info"]))
def test_render_and_info_of_a_bvh_file(tmp_path, data, command):
    folder = fresh_example_folder(tmp_path)
    path = folder / "take.bvh"
    path.write_bytes(data)
    out = folder / "out"
    if command == "render":
        code, _ = run_command_checked(["render", f"--input={path}", f"--out={out}", "--formats=npy"], [path], out,
                                      [path])
        event(f"render exit {code}")
        if code == 0:
            joints = np.load(out / "joints.npy")
            assert joints.shape[1:] == (22, 3) and np.isfinite(joints).all()
    else:
        code, _ = run_command_checked(["info", f"--bvh={path}"], [path], None, [path])
        event(f"info exit {code}")


@fuzz_settings(12, whole_command=True)
@given(takes=st.lists(BODY_BVH, min_size=1, max_size=2))
def test_prepare_from_bvh_files(tmp_path, takes):
    folder = fresh_example_folder(tmp_path)
    source = folder / "takes"
    source.mkdir()
    for index, data in enumerate(takes):
        (source / f"take{index}.bvh").write_bytes(data)
    captions = folder / "captions.txt"
    captions.write_text("".join(f"take{index}#a person moves.\n" for index in range(len(takes))))
    out = folder / "data"
    code, _ = run_command_checked(["prepare", "--source=bvh", f"--input={source}", f"--captions={captions}",
                                   f"--out={out}", "--mirror=false"], [source, captions], out, [source])
    event(f"exit {code}")
    if code == 0:
        from t2lm_jax.data.humanml3d import HumanML3DDataset

        HumanML3DDataset(out, split="all")  # what prepare wrote, its readers accept


# ------------------------------------------------------------------------------------------ defects found


@fuzz_settings(150)
@given(data=st.one_of(
    st.binary(max_size=300),
    st.tuples(st.integers(0, len(SMALL_BVH)), st.integers(0, len(SMALL_BVH)), st.binary(max_size=8)).map(
        lambda cut: SMALL_BVH.encode()[: cut[0]] + cut[2] + SMALL_BVH.encode()[cut[1]:])))
def test_bvh_reader_on_random_and_mutated_files(tmp_path, data):
    """Any splice of the small file (a cut with a few bytes put in) or random bytes: a motion or one line."""
    path = tmp_path / "clip.bvh"
    path.write_bytes(data)
    check_read_bvh(path)


def _small(tmp_path: Path, text: str, name: str = "clip.bvh") -> Path:
    path = tmp_path / name
    path.write_bytes(text.encode())
    return path


@pytest.mark.parametrize("frame_time", ["5e-324", "1e-300", "1e-5", "1e300", "3600", "1.5"])
def test_frame_times_no_capture_has_are_refused_with_the_line(tmp_path, frame_time):
    # 5e-324 made fps infinite (OverflowError in BvhFile.fps); 1e300 s per frame made a 20 fps resampling
    # allocate ~1e301 frames.
    path = _small(tmp_path, SMALL_BVH.replace("Frame Time: 0.033333", f"Frame Time: {frame_time}"))
    with pytest.raises(T2LMError, match=rf"clip\.bvh: line 18: Frame Time {frame_time} s is not that of motion"):
        read_bvh(path)


@pytest.mark.parametrize("frame_time", ["0.0001", "0.008333", "1"])
def test_frame_times_at_the_limits_are_read(tmp_path, frame_time):
    path = _small(tmp_path, SMALL_BVH.replace("Frame Time: 0.033333", f"Frame Time: {frame_time}"))
    assert read_bvh(path).fps == pytest.approx(1 / float(frame_time), rel=1e-4)  # fps snaps to 120


def test_a_frame_count_of_thousands_of_digits_is_a_warning_not_a_crash(tmp_path):
    # int() refuses strings of more than 4300 digits (ValueError); the count is only compared with the lines.
    path = _small(tmp_path, SMALL_BVH.replace("Frames: 2", "Frames: " + "9" * 5000))
    with pytest.warns(BvhWarning, match=r"header says Frames: a 5000-digit number but 2 frame lines follow"):
        assert read_bvh(path).joints.shape == (2, 3, 3)
    path = _small(tmp_path, SMALL_BVH.replace("Frames: 2", "Frames: 999999999"))
    with pytest.warns(BvhWarning, match=r"Frames: 999999999 but 2 frame lines"):
        assert read_bvh(path).num_frames == 2  # the count is never allocated


def test_a_utf8_bom_is_read_as_windows_tools_write_it(tmp_path):
    plain = read_bvh(_small(tmp_path, SMALL_BVH))
    with_bom = read_bvh(_small(tmp_path, "\ufeff" + SMALL_BVH.replace("\n", "\r\n"), "bom.bvh"))
    np.testing.assert_array_equal(with_bom.joints, plain.joints)


def test_a_failing_file_gives_its_error_and_no_frame_count_warning(tmp_path, recwarn):
    # The warning used to come before the error of a later frame line, or of a file with no frame lines at all
    # (one error line and two warning lines on the terminal).
    bad_value = SMALL_BVH.replace("Frames: 2", "Frames: 3").replace("1 90 0 5", "1 90 0 five")
    with pytest.raises(T2LMError, match=r"line 20: value 4 \('five'\) is not a number"):
        read_bvh(_small(tmp_path, bad_value))
    no_frames = SMALL_BVH.split("0 90 0 0")[0]
    with pytest.raises(T2LMError, match="the MOTION section has no frames"):
        read_bvh(_small(tmp_path, no_frames, "empty.bvh"))
    assert not [w for w in recwarn if issubclass(w.category, BvhWarning)]


def test_thousands_of_nested_joints_are_refused_without_recursion(tmp_path):
    lines = ["HIERARCHY", "ROOT Hips", "{", "OFFSET 0 0 0", "CHANNELS 3 Xposition Yposition Zposition"]
    for index in range(20000):
        lines += [f"JOINT j{index}", "{", "OFFSET 0 1 0", "CHANNELS 1 Zrotation"]
    lines += ["}"] * 20001 + ["MOTION", "Frames: 1", "Frame Time: 0.05", " ".join(["0"] * 20003)]
    with pytest.raises(T2LMError, match=r"deep\.bvh: line \d+: the hierarchy is nested more than 256 joints"):
        read_bvh(_small(tmp_path, "\n".join(lines), "deep.bvh"))


def test_prepare_of_unreadable_files_prints_one_line_and_no_progress_bar(tmp_path, capsys):
    from t2lm_jax import cli

    source = tmp_path / "takes"
    source.mkdir()
    (source / "take.bvh").write_bytes(b"\x00\xffnot a bvh file")
    captions = tmp_path / "captions.txt"
    captions.write_text("take#a person waves.\n")
    code = cli.main(["t2lm", "prepare", "--source=bvh", f"--input={source}", f"--captions={captions}",
                     f"--out={tmp_path / 'data'}"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "\r" not in err, err
    assert err.startswith(f"t2lm prepare: error: --input={source}: none of the 1 BVH files could be written"), err


def test_prepare_of_a_capture_with_constant_features_writes_a_dataset_its_readers_accept(tmp_path, capsys):
    """A capture of one pose carried straight forward at a constant speed has constant feature groups: their
    std is written as 1.0 with one warning line naming them (was: Std.npy entries of 0, refused by info and
    train)."""
    from motion_fixtures import synthetic_clip
    from t2lm_jax import cli
    from t2lm_jax.data.humanml3d import HumanML3DDataset, read_mean_std
    from t2lm_jax.motion.bvh_export import write_t2m_bvh
    from t2lm_jax.motion.representation import FeatureLayout

    pose = synthetic_clip(3, num_frames=2, turn=0.0)[0]
    frames = 80
    joints = pose[None] + np.linspace(0.0, 2.0, frames)[:, None, None] * np.array([0.0, 0.0, 1.0])
    source = tmp_path / "takes"
    source.mkdir()
    write_t2m_bvh(source / "glide.bvh", joints.astype(np.float32), fps=20.0)
    captions = tmp_path / "captions.txt"
    captions.write_text("glide#a person glides forward.\n")
    out = tmp_path / "data"
    code = cli.main(["t2lm", "prepare", "--source=bvh", f"--input={source}", f"--captions={captions}",
                     f"--out={out}", "--mirror=false"])
    printed = capsys.readouterr()
    assert code == 0, printed.err
    warnings_printed = [line for line in printed.out.splitlines() if line.startswith("warning: Std.npy")]
    assert len(warnings_printed) == 1 and "root_height" in warnings_printed[0], printed.out
    _, std = read_mean_std(out)
    assert np.all(std > 0)
    for name, group in FeatureLayout(22).groups().items():  # the groups named, and only they, are 1.0
        assert (name in warnings_printed[0]) == bool(np.all(std[group] == 1.0)), name
    HumanML3DDataset(out, split="all")
    assert cli.main(["t2lm", "info", f"--data={out}", "--split=all"]) == 0, capsys.readouterr().err
