"""Property (fuzz) tests of the folders `t2lm generate` writes, as the commands that take them read them.

The readers: `generate.read_outputs(DIR, generator)` (what `t2lm edit` reads, with the bundled model's
generator; and without one), `render.formats.read_motion_input(DIR)` (`t2lm render --input=DIR`) and
`cli._motion_info(DIR)` (`t2lm info --input=DIR`); and the whole commands `t2lm edit --input=DIR --delete=1`
and `--move=1:2` (no sampling), `t2lm render --input=DIR --formats=npy` and `t2lm info --input=DIR`.

The property: a reader returns a motion its command can use (finite float32 features and joints of one frame
count, codes the model has, one code sequence per sentence whose frames are its code steps) or raises one
T2LMError line naming the folder or one of its files; a command exits 0 (edit and render: a complete --out the
readers accept again) or exits 2 with one line naming the folder or the file, never a traceback, never a
partly written --out, never a changed input (`fuzzing.run_command_checked`).

Inputs are mutated copies of one real folder (`t2lm generate` with the bundled demo model, two sentences,
--formats=npy): segments.json (values replaced by other types, huge, negative, NaN and infinite numbers,
keys deleted and added, the segments list shortened and lengthened, start / end / frames inconsistent, the
method changed to blend / independent / transition / unknown, empty and non-string texts, sampling and edits
garbage; byte-level damage), codes.npz (codes outside the codebooks, negative or beyond int32, another dtype,
another shape, lengths that do not sum or are zero or negative, arrays missing or added, a pickled object
array, a plain .npy, truncation and byte damage), joints.npy and features.npy (another shape, another frame
count, NaN and inf, another dtype, a pickled object array, truncation and byte damage), a file missing; and
random bytes in place of any file.
"""

from __future__ import annotations

import contextlib
import copy
import functools
import io
import json
import math
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import event, given
from hypothesis import strategies as st

from fuzzing import (ChangedFiles, check_one_line, fuzz_settings, json_paths, mutated_bytes, run_command_checked,
                    tree_digest)
from t2lm_jax.errors import T2LMError

SEGMENTS, CODES, JOINTS, FEATURES = "segments.json", "codes.npz", "joints.npy", "features.npy"
FILES = (SEGMENTS, CODES, JOINTS, FEATURES)
MANIFEST = ".t2lm-manifest.json"
SENTENCES = (("a person waves.", 40), ("a person walks forward.", 48))


@functools.lru_cache(maxsize=None)
def generated_files() -> dict[str, bytes]:
    """The files of one `t2lm generate --formats=npy` folder of the bundled demo model (two sentences), made once
    per session."""
    from t2lm_jax import cli

    parent = Path(tempfile.mkdtemp(prefix="t2lm-fuzz-generate-"))
    out = parent / "motion"
    argv = ["t2lm", "generate", *[f"--{key}={value}" for text, frames in SENTENCES
                                  for key, value in (("text", text), ("length", frames))],
            "--seed=0", "--formats=npy", f"--out={out}"]
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            assert cli.main(argv) == 0
        return {entry.name: entry.read_bytes() for entry in out.iterdir()}
    finally:
        shutil.rmtree(parent, ignore_errors=True)


@functools.lru_cache(maxsize=None)
def demo_generator():
    from t2lm_jax.generate import Generator

    return Generator.load()


@pytest.fixture(autouse=True, scope="module")
def _generated_once():
    """The folder is generated before any strategy draws from it."""
    generated_files()


def write_folder(parent: Path, files: dict[str, bytes | None]) -> Path:
    folder = Path(tempfile.mkdtemp(dir=parent)) / "motion"
    folder.mkdir()
    for name, data in files.items():
        if data is not None:
            (folder / name).write_bytes(data)
    return folder


def _npz(**arrays) -> bytes:
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


def _npy(array) -> bytes:
    buffer = io.BytesIO()
    np.save(buffer, array)  # allow_pickle=True: an object array is written as a pickle
    return buffer.getvalue()


def stored_arrays(name: str) -> dict[str, np.ndarray]:
    data = generated_files()[name]
    if name.endswith(".npz"):
        with np.load(io.BytesIO(data)) as stored:
            return {key: stored[key] for key in stored.files}
    return {name: np.load(io.BytesIO(data))}


_UNPICKLED: list = []


def _tripwire():
    _UNPICKLED.append(True)
    return "unpickled"


class Tripwire:
    """An object whose unpickling is recorded: a reader that unpickles part of an input trips it."""

    def __reduce__(self):
        return _tripwire, ()


def _object_array(shape=(3,)) -> np.ndarray:
    array = np.empty(shape, object)
    array.flat[0] = Tripwire()
    return array


# ------------------------------------------------------------------------------------------ strategies

ODD_VALUES = st.one_of(
    st.sampled_from([None, True, False, "", "x", "a\nb", "concat", "blend", "independent", "transition",
                     "greedy", "sample", [], [1, 2], [{}], {}, {"a": 1}, {"a\nb": 1}, 0, -1, -40, 1, 3, 4, 40, 88,
                     2.5, 40.0, 1e308, -1e308, 10**6, 10**12, 10**30, 2**63, 2**64 + 1, 0.0, -0.0, float("nan"),
                     float("inf"), float("-inf"), "40", "nan", "1e999"]),
    st.integers(-100, 300), st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=8))


def _at(value, path):
    for key in path:
        value = value[key]
    return value


@st.composite
def summary_mutation(draw) -> tuple[dict, str]:
    """(segments.json's value with 1-3 changes, the changes as text)."""
    value = json.loads(generated_files()[SEGMENTS])
    labels = []
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["replace", "replace", "replace", "delete", "add", "segments", "segment",
                                     "method", "text", "sampling", "edits"]))
        if not isinstance(value, dict):
            break
        segments = value.get("segments")
        if kind == "segments" and isinstance(segments, list):
            how = draw(st.sampled_from(["shorten", "empty", "lengthen", "swap", "many"]))
            if how == "shorten":
                del segments[draw(st.integers(0, max(0, len(segments) - 1))):]
            elif how == "empty":
                segments.clear()
            elif how == "lengthen" and segments:
                segments.append(copy.deepcopy(draw(st.sampled_from(segments))))
            elif how == "swap":
                segments.reverse()
            else:
                segments.extend(copy.deepcopy(segments) * draw(st.integers(1, 50)))
            labels.append(f"segments: {how}")
        elif kind == "segment" and isinstance(segments, list) and segments and isinstance(segments[0], dict):
            index = draw(st.integers(0, len(segments) - 1))
            key = draw(st.sampled_from(["start", "end", "frames", "requested_frames"]))
            if isinstance(segments[index], dict):
                number = segments[index].get(key, 0)
                number = number if isinstance(number, int) else 0
                segments[index][key] = draw(st.sampled_from(
                    [number + 4, number - 4, number + 1, -number, 0, number * 1000, 2**40]))
                labels.append(f"segments.{index}.{key} = {segments[index][key]!r}")
        elif kind == "method":
            value["method"] = draw(st.sampled_from(["blend", "independent", "transition", "unknown", "Concat",
                                                    " concat", "", None, 1, ["concat"]]))
            if value["method"] == "blend" and draw(st.booleans()):
                value["blend_frames"] = draw(st.sampled_from([8, 0, -1, "x", None, 1e9]))
            labels.append(f"method = {value['method']!r}")
        elif kind == "text" and isinstance(segments, list) and segments and isinstance(segments[0], dict):
            index = draw(st.integers(0, len(segments) - 1))
            if isinstance(segments[index], dict):
                segments[index]["text"] = draw(st.sampled_from(["", " ", "\n", "a\nb", "#", None, 0, [], {},
                                                                "\udcff", "x" * 10000]))
                labels.append(f"segments.{index}.text = {segments[index]['text']!r:.40}")
        elif kind == "sampling":
            value["sampling"] = draw(st.one_of(
                ODD_VALUES, st.fixed_dictionaries({}, optional={
                    "method": ODD_VALUES, "temperature": ODD_VALUES, "top_k": ODD_VALUES, "top_p": ODD_VALUES,
                    "extra": ODD_VALUES, "a\nb": ODD_VALUES})))
            labels.append(f"sampling = {value['sampling']!r:.60}")
        elif kind == "edits":
            value["edits"] = draw(st.one_of(ODD_VALUES, st.lists(ODD_VALUES, max_size=4)))
            labels.append(f"edits = {value['edits']!r:.60}")
        else:
            path = draw(st.sampled_from(json_paths(value)))
            where = ".".join(map(str, path)) or "(document)"
            if not path:
                if kind == "replace":
                    value = draw(ODD_VALUES)
                    labels.append(f"document = {value!r:.60}")
                continue
            parent = _at(value, path[:-1])
            if kind == "replace":
                parent[path[-1]] = draw(ODD_VALUES)
                labels.append(f"{where} = {parent[path[-1]]!r:.60}")
            elif kind == "delete":
                del parent[path[-1]]
                labels.append(f"del {where}")
            elif isinstance(parent, dict):
                key = draw(st.sampled_from(["extra", "blend_frames", "edits", "Frames", "", "a\nb"]))
                parent[key] = draw(ODD_VALUES)
                labels.append(f"{where.rpartition('.')[0] or '(top)'}[{key!r}] = {parent[key]!r:.60}")
    return value, "; ".join(labels)


def _codes_change(draw, codes: np.ndarray, lengths: np.ndarray) -> tuple[dict | bytes, str]:
    """(the arrays of a changed codes.npz, or its bytes; the change as text)."""
    kind = draw(st.sampled_from(["value", "value", "dtype", "wide", "shape", "books", "lengths", "lengths",
                                 "missing", "extra", "object", "empty", "npy"]))
    codes, lengths = codes.copy(), lengths.copy()
    if kind == "value":
        step, book = draw(st.integers(0, len(codes) - 1)), draw(st.integers(0, codes.shape[1] - 1))
        codes[step, book] = draw(st.sampled_from([-1, -256, -2**31, 255, 0, 256, 257, 1000, 2**31 - 1]))
        return {"codes": codes, "lengths": lengths}, f"codes[{step}, {book}] = {codes[step, book]}"
    if kind == "dtype":
        dtype = draw(st.sampled_from(["float32", "float64", "float16", "bool", "int8", "uint8", "int16", "int64",
                                      "uint64", "complex64", "U4", "S2", "datetime64[s]"]))
        changed = codes.astype(dtype)
        if dtype.startswith("float") and draw(st.booleans()):
            changed = changed + draw(st.sampled_from([0.5, np.nan, np.inf, -np.inf, 1e10]))
        return {"codes": changed, "lengths": lengths}, f"codes as {dtype}"
    if kind == "wide":  # values an int32 cannot hold, or that wrap onto a valid code
        wide = codes.astype(np.int64)
        wide[draw(st.integers(0, len(codes) - 1)), 0] = draw(st.sampled_from([2**32, 2**32 + 5, -2**32 + 3,
                                                                              2**62, -2**63]))
        return {"codes": wide, "lengths": lengths}, "int64 codes beyond int32"
    if kind == "shape":
        shaped = draw(st.sampled_from([codes.reshape(-1), codes[None], codes[..., None], np.asarray(codes[0, 0]),
                                       codes.T, codes[:, :0]]))
        return {"codes": shaped, "lengths": lengths}, f"codes of shape {shaped.shape}"
    if kind == "books":
        shaped = draw(st.sampled_from([codes[:, :1], np.concatenate([codes, codes], axis=1)]))
        return {"codes": shaped, "lengths": lengths}, f"codes of shape {shaped.shape}"
    if kind == "lengths":
        total = int(lengths.sum())
        changed = draw(st.sampled_from([
            np.array([], np.int64), np.array([0, total]), np.array([total, 0]), np.array([-1, total + 1]),
            np.array([total]), np.array([1] * total), lengths + 1, lengths[::-1].copy(), lengths - lengths,
            np.array([2**62, 2**62]), np.array([-2**63, 2**63 - 1], np.int64), lengths.astype(np.float64) + 0.5,
            lengths.astype(np.float64), lengths.astype(bool), lengths.astype("U4"), lengths[None], lengths[0],
            np.array([np.nan, np.nan]), lengths.astype(np.uint64), lengths.astype(np.int8)]))
        return {"codes": codes, "lengths": changed}, f"lengths = {changed!r}"
    if kind == "missing":
        name = draw(st.sampled_from(["codes", "lengths"]))
        arrays = {"codes": codes, "lengths": lengths}
        del arrays[name]
        return arrays, f"no {name}"
    if kind == "extra":
        return {"codes": codes, "lengths": lengths, draw(st.sampled_from(["extra", "features", "codes_"])):
                np.zeros(3)}, "an extra array"
    if kind == "object":
        name = draw(st.sampled_from(["codes", "lengths", "extra"]))
        return {"codes": codes, "lengths": lengths, name: _object_array()}, f"{name} a pickled object array"
    if kind == "empty":
        return {"codes": codes[:0], "lengths": np.zeros(len(lengths), np.int64)}, "no code steps"
    return _npy(codes), "a plain .npy of the codes"


@st.composite
def codes_mutation(draw) -> tuple[bytes, str]:
    arrays = stored_arrays(CODES)
    result, change = _codes_change(draw, arrays["codes"], arrays["lengths"])
    return (result if isinstance(result, bytes) else _npz(**result)), change


@st.composite
def motion_array_mutation(draw, name: str) -> tuple[bytes, str]:
    """(joints.npy or features.npy changed, the change as text)."""
    array = stored_arrays(name)[name]
    kind = draw(st.sampled_from(["frames", "frames", "shape", "value", "dtype", "object", "npz"]))
    if kind == "frames":
        frames = draw(st.sampled_from([0, 1, len(array) - 4, len(array) - 1, len(array) + 1, len(array) + 4,
                                       2 * len(array)]))
        changed = np.resize(array, (frames, *array.shape[1:]))
        return _npy(changed), f"{frames} frames"
    if kind == "shape":
        if array.ndim == 3:
            changed = draw(st.sampled_from([array[:, :21], array[:, :20], array[..., :2], array.reshape(len(array), -1),
                                            array[None], array[0], np.zeros(()), array.reshape(-1, 22, 3, 1)]))
        else:
            changed = draw(st.sampled_from([array[:, :251], array[:, :262], np.concatenate([array, array[:, :1]], 1),
                                            array[None], array[0], np.zeros(()), array.reshape(len(array), 263, 1),
                                            array.reshape(-1)]))
        return _npy(np.ascontiguousarray(changed)), f"shape {changed.shape}"
    if kind == "value":
        changed = array.copy()
        index = tuple(draw(st.integers(0, size - 1)) for size in changed.shape)
        changed[index] = draw(st.sampled_from([np.nan, np.inf, -np.inf, 3e38, -3e38, 1e6]))
        return _npy(changed), f"{name}[{index}] = {changed[index]}"
    if kind == "dtype":
        dtype = draw(st.sampled_from(["float64", "float16", "int32", "int64", "bool", "uint8", "complex64", "U4",
                                      ">f4", "datetime64[s]"]))
        return _npy(array.astype(dtype)), f"as {dtype}"
    if kind == "object":
        return _npy(_object_array()), "a pickled object array"
    return _npz(joints=array), "an .npz archive"


@st.composite
def mutated_folder(draw) -> ChangedFiles:
    """The generated folder with one (sometimes two) of its files changed or removed."""
    files = dict(generated_files())
    changes = []
    for _ in range(draw(st.sampled_from([1, 1, 1, 2]))):
        name = draw(st.sampled_from([SEGMENTS, SEGMENTS, SEGMENTS, CODES, CODES, CODES, JOINTS, JOINTS, FEATURES,
                                     FEATURES]))
        how = draw(st.sampled_from(["structure"] * 6 + ["bytes", "bytes", "missing", "random"]))
        if how == "missing":
            files[name], change = None, "removed"
        elif how == "random":
            files[name] = draw(st.binary(max_size=200))
            change = f"random bytes {files[name][:20]!r}"
        elif how == "bytes":
            files[name] = draw(mutated_bytes(generated_files()[name]))
            change = f"byte-level damage ({len(files[name])} bytes)"
        elif name == SEGMENTS:
            value, change = draw(summary_mutation())
            files[name] = json.dumps(value, indent=1, allow_nan=True).encode()
        elif name == CODES:
            files[name], change = draw(codes_mutation())
        else:
            files[name], change = draw(motion_array_mutation(name))
        changes.append(f"{name}: {change}")
    return ChangedFiles(files, "; ".join(changes))


# ------------------------------------------------------------------------------------------ the property


def note(label: str) -> None:
    """`event(label)` inside a hypothesis test; nothing in a plain one."""
    from hypothesis.errors import InvalidArgument

    try:
        event(label)
    except InvalidArgument:
        pass


def _refused(error: T2LMError, folder: Path, reader: str) -> None:
    check_one_line(str(error), [folder])
    note(f"{reader}: refused")


def check_read_outputs(folder: Path, with_generator: bool):
    from t2lm_jax.generate import read_outputs

    generator = demo_generator() if with_generator else None
    reader = "read_outputs" + (" (generator)" if with_generator else "")
    try:
        motion = read_outputs(folder, generator)
    except T2LMError as error:
        return _refused(error, folder, reader)
    note(f"{reader}: read")
    frames = sum(segment.frames for segment in motion.segments)
    assert motion.features.dtype == np.float32 and motion.features.ndim == 2
    assert motion.features.shape[0] == frames == motion.joints.shape[0]
    assert np.isfinite(motion.features).all() and np.isfinite(motion.joints).all()
    assert motion.joints.ndim == 3 and motion.joints.shape[2] == 3
    assert len(motion.codes) == len(motion.segments) >= 1
    assert all(isinstance(segment.text, str) for segment in motion.segments)
    for segment in motion.segments:
        assert segment.frames >= 1
        segment.text.encode("utf-8")  # edit prints the texts
    if with_generator:
        decoder = generator.model.decoder
        assert motion.features.shape[1] == decoder.config.input_dim
        for segment, codes in zip(motion.segments, motion.codes):
            assert codes.dtype == np.int32 and codes.ndim == 2 and codes.shape[1] == decoder.num_books
            assert len(codes) >= 1 and codes.min() >= 0 and codes.max() < decoder.codebook_size
            assert segment.frames == len(codes) * decoder.frames_per_code
    return motion


def check_read_motion_input(folder: Path):
    from t2lm_jax.render.formats import read_motion_input

    try:
        motion = read_motion_input(folder)
    except T2LMError as error:
        return _refused(error, folder, "read_motion_input")
    note("read_motion_input: read")
    joints = motion.joints
    assert joints.dtype == np.float32 and joints.ndim == 3 and joints.shape[1:] in ((22, 3), (21, 3))
    assert len(joints) >= 1 and np.isfinite(joints).all()
    if motion.features is not None:
        features = motion.features
        assert np.issubdtype(features.dtype, np.floating) and features.shape == (len(joints), {22: 263, 21: 251}[
            joints.shape[1]]), features.shape
        assert np.isfinite(features).all()
    assert math.isfinite(motion.fps) and motion.fps > 0
    from t2lm_jax.render.stick import _check_segments

    _check_segments(motion.segments, len(joints))  # what captions the pictures: no T2LMError without the file
    for text, _, _ in motion.segments:
        text.encode("utf-8")  # the captions of gif, mp4 and html
    return motion


def check_motion_info(folder: Path):
    from t2lm_jax.cli import _motion_info

    printed = io.StringIO()
    try:
        with contextlib.redirect_stdout(printed):
            _motion_info(folder)
    except T2LMError as error:
        return _refused(error, folder, "info")
    note("info: printed")
    printed.getvalue().encode("utf-8")  # what a console takes
    return printed.getvalue()


def check_readers(folder: Path) -> None:
    before = tree_digest([folder])
    check_read_outputs(folder, with_generator=True)
    check_read_outputs(folder, with_generator=False)
    check_read_motion_input(folder)
    check_motion_info(folder)
    assert tree_digest([folder]) == before, "a reader changed its input"
    assert not _UNPICKLED, "a reader unpickled part of an input"


@contextlib.contextmanager
def example_folder(parent: Path, files: dict[str, bytes | None]):
    """`write_folder` for one example, removed with what the commands wrote beside it once checked (a long run
    tries ten thousand)."""
    folder = write_folder(parent, files)
    try:
        yield folder
    finally:
        shutil.rmtree(folder.parent, ignore_errors=True)


@fuzz_settings(300)
@given(files=mutated_folder())
def test_readers_return_a_motion_or_name_the_file(tmp_path, files):
    with example_folder(tmp_path, files.files) as folder:
        check_readers(folder)


@fuzz_settings(40)
@given(files=st.dictionaries(st.sampled_from(FILES), st.one_of(st.none(), st.binary(max_size=300)), min_size=1))
def test_readers_on_random_bytes(tmp_path, files):
    with example_folder(tmp_path, {**generated_files(), **files}) as folder:
        check_readers(folder)


EDITS = (["--delete=1"], ["--move=1:2"], ["--delete=2"])


def check_edit(folder: Path, edit: list[str]) -> None:
    """Exit 0 only for a folder `read_outputs` accepts, with the edited motion written whole: its sentences
    those of the input, one deleted or two swapped, with their codes."""
    source = check_read_outputs(folder, with_generator=True)
    out = folder.parent / "edited"
    code, _ = run_command_checked(["edit", f"--input={folder}", *edit, "--formats=npy", f"--out={out}"], [folder],
                                  out, [folder])
    note(f"edit: exit {code}")
    if code != 0:
        return
    assert source is not None, "edit took a folder its reader refuses"
    assert {entry.name for entry in out.iterdir()} == {MANIFEST, *FILES}
    edited = check_read_outputs(out, with_generator=True)
    assert edited is not None, "edit wrote a folder its own reader refuses"
    order = list(range(len(source.segments)))
    if edit[0].startswith("--delete="):
        del order[int(edit[0].split("=")[1]) - 1]
    else:
        order[0], order[1] = order[1], order[0]
    assert [segment.text for segment in edited.segments] == [source.segments[i].text for i in order]
    for codes, index in zip(edited.codes, order):
        np.testing.assert_array_equal(codes, source.codes[index])


def check_render(folder: Path) -> None:
    """Exit 0 only for a folder `read_motion_input` accepts, with joints.npy (and features.npy when the input has
    them) written whole."""
    source = check_read_motion_input(folder)
    out = folder.parent / "rendered"
    code, _ = run_command_checked(["render", f"--input={folder}", "--formats=npy", f"--out={out}"], [folder], out,
                                  [folder])
    note(f"render: exit {code}")
    if code != 0:
        return
    assert source is not None, "render took a folder its reader refuses"
    names = {entry.name for entry in out.iterdir()}
    assert names == {MANIFEST, JOINTS} | ({FEATURES} if source.features is not None else set()), names
    np.testing.assert_array_equal(np.load(out / JOINTS), source.joints)
    if source.features is not None:
        np.testing.assert_array_equal(np.load(out / FEATURES), source.features)


def check_info(folder: Path) -> None:
    """Exit 0 exactly when the reader prints."""
    printed = check_motion_info(folder)
    code, _ = run_command_checked(["info", f"--input={folder}"], [folder], None, [folder])
    note(f"info: exit {code}")
    assert (code == 0) == (printed is not None)


@fuzz_settings(30, whole_command=True)
@given(files=mutated_folder(), edit=st.sampled_from(EDITS))
def test_edit_of_a_damaged_folder(tmp_path, files, edit):
    with example_folder(tmp_path, files.files) as folder:
        check_edit(folder, edit)


@fuzz_settings(30, whole_command=True)
@given(files=mutated_folder())
def test_render_of_a_damaged_folder(tmp_path, files):
    with example_folder(tmp_path, files.files) as folder:
        check_render(folder)


@fuzz_settings(30, whole_command=True)
@given(files=mutated_folder())
def test_info_of_a_damaged_folder(tmp_path, files):
    with example_folder(tmp_path, files.files) as folder:
        check_info(folder)


# ------------------------------------------------------------------------------------------ the cases


def _folder_with_codes(tmp_path: Path, sentence: int, value: int, features: bool = True) -> Path:
    arrays = stored_arrays(CODES)
    codes, lengths = arrays["codes"].copy(), arrays["lengths"]
    codes[int(lengths[:sentence - 1].sum()) + 1, 1] = value
    files = {**generated_files(), CODES: _npz(codes=codes, lengths=lengths)}
    if not features:
        files[FEATURES] = None
    return write_folder(tmp_path, files)


@pytest.mark.parametrize("value", [256, 300, -1, 2**31 - 1])
@pytest.mark.parametrize("features", [True, False])
def test_out_of_range_codes_name_codes_npz_and_the_sentence(tmp_path, value, features):
    """The out-of-range code is named by codes.npz, the sentence from 1 and the code: not the decoder's
    'span decode: code values must lie in [0, 256)'."""
    from t2lm_jax.generate import read_outputs

    folder = _folder_with_codes(tmp_path, 2, value, features)
    out = folder.parent / "edited"
    code, err = run_command_checked(["edit", f"--input={folder}", "--delete=1", "--formats=npy", f"--out={out}"],
                                    [folder], out, [folder / CODES])
    assert code == 2 and f"{folder / CODES}: sentence 2: code {value} " in err and "span decode" not in err, err
    with pytest.raises(T2LMError, match=rf"codes\.npz: sentence 2: code {value} \(step 2, book 2\)"):
        read_outputs(folder, demo_generator())


@pytest.mark.parametrize("method", ["blend", "independent", "transition", "unknown"])
def test_editing_another_method_says_only_concat_can_be_edited(tmp_path, method):
    summary = json.loads(generated_files()[SEGMENTS])
    summary["method"] = method
    folder = write_folder(tmp_path, {**generated_files(), SEGMENTS: json.dumps(summary).encode()})
    out = folder.parent / "edited"
    code, err = run_command_checked(["edit", f"--input={folder}", "--move=1:2", "--formats=npy", f"--out={out}"],
                                    [folder], out, [folder])
    assert code == 2 and "only concat motions can be edited" in err and f"--method={method}" in err, err
    assert str(folder / SEGMENTS) in err, err


def test_the_object_arrays_of_the_mutations_are_pickles_that_record_their_unpickling():
    """What makes `assert not _UNPICKLED` mean something: loading such an array with pickles allowed trips it."""
    data = _npy(_object_array())
    assert not _UNPICKLED
    assert np.load(io.BytesIO(data), allow_pickle=True)[0] == "unpickled"
    assert _UNPICKLED
    _UNPICKLED.clear()


@pytest.mark.parametrize("name", ["codes", "lengths"])
def test_a_pickled_object_array_in_codes_npz_is_refused_unread(tmp_path, name):
    from t2lm_jax.generate import read_outputs

    arrays = stored_arrays(CODES)
    arrays[name] = _object_array()
    folder = write_folder(tmp_path, {**generated_files(), CODES: _npz(**arrays)})
    with pytest.raises(T2LMError, match=r"codes\.npz"):
        read_outputs(folder, demo_generator())
    assert not _UNPICKLED


@pytest.mark.parametrize("name", [JOINTS, FEATURES])
def test_a_pickled_object_array_in_a_motion_file_is_refused_unread(tmp_path, name):
    folder = write_folder(tmp_path, {**generated_files(), name: _npy(_object_array())})
    check_readers(folder)
    assert not _UNPICKLED


def test_the_generated_folder_reads_back_and_edits(tmp_path):
    """The unchanged folder: every reader accepts it and the edit commands write a complete folder."""
    folder = write_folder(tmp_path, generated_files())
    for reader, result in (("read_outputs", check_read_outputs(folder, True)),
                           ("read_outputs", check_read_outputs(folder, False)),
                           ("read_motion_input", check_read_motion_input(folder)),
                           ("info", check_motion_info(folder))):
        assert result is not None, reader
    for edit in EDITS:
        out = folder.parent / f"edited{edit[0].split('=')[0]}{edit[0][-1]}"
        code, err = run_command_checked(["edit", f"--input={folder}", *edit, "--formats=npy", f"--out={out}"],
                                        [folder], out, [folder])
        assert code == 0, err
        assert check_read_outputs(out, True) is not None


# ------------------------------------------------------------------------------------------ defects found


def _summary(change) -> bytes:
    summary = json.loads(generated_files()[SEGMENTS])
    change(summary)
    return json.dumps(summary, allow_nan=True).encode()


def _codes(codes=None, lengths=None) -> bytes:
    arrays = stored_arrays(CODES)
    return _npz(codes=arrays["codes"] if codes is None else codes(arrays["codes"]),
                lengths=arrays["lengths"] if lengths is None else lengths(arrays["lengths"]))


def _flipped_in_data(name: str, array_name: str) -> bytes:
    """The file with one byte of `array_name`'s data flipped (in an .npz: a CRC-32 mismatch)."""
    data = bytearray(generated_files()[name])
    position = bytes(data).index(stored_arrays(name)[array_name].tobytes()) + 5
    data[position] ^= 0xFF
    return bytes(data)


def _frames(name: str, change) -> bytes:
    return _npy(change(stored_arrays(name)[name]))


def _header(name: str, change) -> bytes:
    """The .npy file with its header (the text after the 10-byte preamble of format 1.0) changed."""
    data = generated_files()[name]
    size = int.from_bytes(data[8:10], "little")
    header = change(data[10:10 + size])
    if len(header) < 2**16:
        return data[:8] + len(header).to_bytes(2, "little") + header + data[10 + size:]
    return b"\x93NUMPY\x02\x00" + len(header).to_bytes(4, "little") + header + data[10 + size:]


# (the change, the file the message must name, the commands that must refuse it). Before the fixes each gave a
# traceback, a message of two lines or not naming the file, or an output built from a misread input.
FOUND = {
    # codes.npz (read_outputs): zipfile.BadZipFile, TypeError (np.load gave an ndarray / len() of a 0-d array)
    "codes.npz cut short": (lambda: {CODES: generated_files()[CODES][:300]}, CODES, {"edit"}),
    "codes.npz a byte of its data flipped": (lambda: {CODES: _flipped_in_data(CODES, "codes")}, CODES, {"edit"}),
    "codes.npz a plain .npy": (lambda: {CODES: _npy(stored_arrays(CODES)["codes"])}, CODES, {"edit"}),
    "codes a 0-d array": (lambda: {CODES: _codes(codes=lambda c: np.asarray(c[0, 0]))}, CODES, {"edit"}),
    "lengths a 0-d array": (lambda: {CODES: _codes(lengths=lambda n: np.asarray(n.sum()))}, CODES, {"edit"}),
    # codes.npz misread: fractions truncated, int64 codes wrapped onto valid int32 ones, lengths that split the
    # codes elsewhere than the sentences (an edit then gave a sentence another's codes and length)
    "codes with fractions": (lambda: {CODES: _codes(codes=lambda c: c + 0.5)}, CODES, {"edit"}),
    "int64 codes beyond int32": (lambda: {CODES: _codes(codes=lambda c: c.astype(np.int64) + 2**32)}, CODES, {"edit"}),
    "lengths swapped": (lambda: {CODES: _codes(lengths=lambda n: n[::-1].copy())}, SEGMENTS, {"edit"}),
    "a negative length": (lambda: {CODES: _codes(lengths=lambda n: np.array([-1, n.sum() + 1]))}, CODES, {"edit"}),
    # features.npy (read_outputs): ValueError / EOFError / AttributeError tracebacks, a NaN message without the
    # file; a width the model does not decode; (render) non-finite or mismatched features written out
    "features.npy cut short": (lambda: {FEATURES: generated_files()[FEATURES][:5000]}, FEATURES, {"edit", "render"}),
    "features.npy empty": (lambda: {FEATURES: b""}, FEATURES, {"edit", "render"}),
    "features.npy an .npz": (lambda: {FEATURES: _npz(features=stored_arrays(FEATURES)[FEATURES])}, FEATURES,
                             {"edit", "render"}),
    "features.npy with inf": (lambda: {FEATURES: _frames(FEATURES, lambda f: np.where(f == f.flat[3], np.inf, f))},
                              FEATURES, {"edit", "render"}),
    "features.npy of 251 channels": (lambda: {FEATURES: _frames(FEATURES, lambda f: f[:, :251].copy())}, FEATURES,
                                     {"edit", "render"}),
    "features.npy of 87 frames": (lambda: {FEATURES: _frames(FEATURES, lambda f: f[:87].copy())}, FEATURES,
                                  {"edit", "render"}),
    "features.npy of datetimes": (lambda: {FEATURES: _frames(FEATURES, lambda f: f.astype("datetime64[s]"))},
                                  FEATURES, {"edit", "render"}),
    # joints.npy (render): isfinite of strings (TypeError); float64 beyond float32 written as inf
    "joints.npy of strings": (lambda: {JOINTS: _frames(JOINTS, lambda j: j.astype("U4"))}, JOINTS, {"render"}),
    "joints.npy beyond float32": (lambda: {JOINTS: _frames(JOINTS, lambda j: j.astype(np.float64) * 1e300)}, JOINTS,
                                  {"render"}),
    # joints.npy / features.npy headers (files.read_npy): tokenize.TokenError from numpy's header parser, and
    # numpy's three-line refusal of a long header
    "joints.npy with an unclosed header": (lambda: {JOINTS: _header(JOINTS, lambda h: h.replace(b"}", b"("))},
                                           JOINTS, {"render"}),
    "features.npy with a 70,000-byte header": (
        lambda: {FEATURES: _header(FEATURES, lambda h: h[:-1] + b" " * 70000 + b"\n")}, FEATURES, {"render"}),
    # segments.json: a sentence of no frames read (without a generator) as a motion of no frames
    "sentences of 0 frames": (lambda: {SEGMENTS: _summary(lambda s: [x.update(frames=0) for x in s["segments"]]),
                                       FEATURES: _frames(FEATURES, lambda f: f[:0].copy())}, SEGMENTS, {"edit"}),
    # segments.json: int(inf) (OverflowError) in every reader; a two-line message (a sampling key, a method with a
    # line break); boundaries not a list (TypeError); fps 0 (ZeroDivisionError in render's report)
    "a start of Infinity": (lambda: {SEGMENTS: _summary(lambda s: s["segments"][1].update(start=math.inf))},
                            SEGMENTS, {"edit", "render", "info"}),
    "a sampling key with a line break": (lambda: {SEGMENTS: _summary(lambda s: s["sampling"].update({"a\nb": 1}))},
                                         SEGMENTS, {"edit"}),
    "a method with a line break": (lambda: {SEGMENTS: _summary(lambda s: s.update(method="blend\nx"))}, SEGMENTS,
                                   {"edit"}),
    "boundaries a number": (lambda: {SEGMENTS: _summary(lambda s: s.update(boundaries=5))}, SEGMENTS, {"edit"}),
    "fps 0": (lambda: {SEGMENTS: _summary(lambda s: s.update(fps=0))}, SEGMENTS, {"render", "info"}),
    "fps NaN": (lambda: {SEGMENTS: _summary(lambda s: s.update(fps=math.nan))}, SEGMENTS, {"render", "info"}),
    "a sentence beyond the frames": (lambda: {SEGMENTS: _summary(lambda s: s["segments"][1].update(end=400))},
                                     SEGMENTS, {"render"}),
}


def _run(command: str, folder: Path) -> tuple[int, str]:
    out = folder.parent / f"out-{command}"
    argv = {"edit": ["edit", f"--input={folder}", "--delete=1", "--formats=npy", f"--out={out}"],
            "render": ["render", f"--input={folder}", "--formats=npy", f"--out={out}"],
            "info": ["info", f"--input={folder}"]}[command]
    return run_command_checked(argv, [folder], None if command == "info" else out, [folder])


@pytest.mark.parametrize("case", sorted(FOUND))
def test_damage_found_by_fuzzing_is_one_line_naming_the_file(tmp_path, case):
    change, name, refused = FOUND[case]
    folder = write_folder(tmp_path, {**generated_files(), **change()})
    check_readers(folder)
    for command in refused:
        code, err = _run(command, folder)
        assert code == 2 and str(folder / name) in err, (command, err)


@pytest.mark.parametrize("command", ["info", "edit"])
def test_a_text_that_is_not_valid_unicode_is_refused_before_printing(tmp_path, command):
    """A lone surrogate (JSON "\\ud800") passed the readers and failed in print() on a UTF-8 console
    (UnicodeEncodeError traceback; edit after writing --out); the captured stdout of the other tests hid it."""
    from t2lm_jax import cli

    summary = _summary(lambda s: s["segments"][0].update(text="\ud800 waves"))
    assert b"\\ud800" in summary
    folder = write_folder(tmp_path, {**generated_files(), SEGMENTS: summary})
    out = folder.parent / "edited"
    argv = {"info": ["info", f"--input={folder}"],
            "edit": ["edit", f"--input={folder}", "--move=1:2", "--formats=npy", f"--out={out}"]}[command]
    console = io.TextIOWrapper(io.BytesIO(), encoding="utf-8")  # strict, as a terminal's stdout
    stderr = io.StringIO()
    with contextlib.redirect_stdout(console), contextlib.redirect_stderr(stderr):
        code = cli.main(["t2lm", *argv])
    assert code == 2 and f"{folder / SEGMENTS}: " in stderr.getvalue() and "Unicode" in stderr.getvalue(), \
        stderr.getvalue()
    assert not out.exists()


@pytest.mark.parametrize("command", ["edit", "render", "info"])
@pytest.mark.parametrize("what", ["missing", "a file", "empty"])
def test_an_input_that_is_no_generate_folder_is_named(tmp_path, command, what):
    folder = tmp_path / "motion"
    if what == "a file":
        folder.write_bytes(generated_files()[SEGMENTS])
    elif what == "empty":
        folder.mkdir()
    code, err = _run(command, folder)
    assert code == 2 and str(folder) in err, err
