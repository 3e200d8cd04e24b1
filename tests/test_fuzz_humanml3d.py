"""Property (fuzz) tests of HumanML3D-layout dataset folders: `HumanML3DDataset` and `t2lm info --data=DIR`.

The property: `HumanML3DDataset(DIR, split=S, normalize=N)` (the reader `t2lm train` and `t2lm evaluate` use)
either loads — every entry a frame range of a loaded motion within the length rules, every window it gives out
a finite float32 [length, 263] array — or raises one T2LMError line naming the file (or folder) that was changed,
with no warning on the way; `t2lm info --data=DIR [--split=S]` exits 0 or exits 2 with one line naming it
(`fuzzing.run_command_checked`); never a traceback, never a changed folder (`fuzzing.tree_digest`).

Inputs are mutated copies of a small valid folder (three synthetic motions, whole-clip and cropped captions,
train and test splits, Mean/Std written by `write_folder`):
  * texts/ID.txt, line by line: missing and extra '#' fields; start/end times that are words, negative, NaN,
    Inf, 1e308, 1e400, thousands of digits, end before start, beyond the motion; empty captions; tokens without
    '/'; blank, repeated and very long lines; and as bytes: a BOM, CRLF or CR line ends, UTF-16, bytes that are
    not UTF-8, NUL, other Unicode line breaks, byte-level damage (`fuzzing.mutated_bytes`);
  * SPLIT.txt: IDs that do not exist, listed twice, path-like ("../x", "/etc/passwd", "a/b"), too long for a file
    name, padded or with odd characters; blank lines, CRLF, a BOM, bytes that are not UTF-8, an empty file,
    hundreds of kilobytes of garbage;
  * new_joint_vecs/ID.npy, new_joints/ID.npy, Mean.npy, Std.npy: other shapes and widths (251, 262, 264, 0 and
    1 frames, too short or too long motions, scalars), other dtypes (float16/64, long double, integers, bool,
    complex, strings, structured, big-endian, object arrays in a pickle), NaN, Inf, values beyond float32, zero,
    negative or tiny std, Fortran order, .npz and pickle files, headers claiming huge or impossible shapes,
    truncated files, byte-level damage, random bytes;
  * the layout: a file or folder removed, a file where a folder should be, a folder where a file should be.
"""

from __future__ import annotations

import functools
import io
import pickle
import re
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import event, given
from hypothesis import strategies as st

from fuzzing import check_one_line, fresh_example_folder, fuzz_settings, mutated_bytes, run_command_checked, tree_digest
from t2lm_jax.data import humanml3d as hml
from t2lm_jax.errors import T2LMError

D = 263
IDS = ("000001", "000002", "M000003")
LENGTHS = {"000001": 64, "000002": 48, "M000003": 120}
CAPTIONS = {
    "000001": [("a person waves with the left hand#a/DET person/NOUN wave/VERB with/ADP the/DET left/ADJ "
                "hand/NOUN#0.0#0.0"),
               "then the person walks#then/ADV the/DET person/NOUN walk/VERB#0.5#2.9"],
    "000002": ["a person walks forward#a/DET person/NOUN walk/VERB forward/ADV#0.0#0.0"],
    # crops only: one usable, one past the end (clipped to it)
    "M000003": ["a person turns around#a/DET person/NOUN turn/VERB around/ADV#0.0#2.5",
                "a person sits down#a/DET person/NOUN sit/VERB down/ADV#3.0#9.0"],
}
# The raw HumanML3D spelling of a whole-clip caption, which write_folder would write as 0.0#0.0.
RAW_LINE = "someone waves#someone/PRON wave/VERB#nan#nan\n"
SPLITS = {"train": list(IDS), "test": ["000002", "M000003"]}
FOLDER = object()  # in a files dict: an empty folder at that path


@functools.lru_cache(maxsize=None)
def base_files() -> dict[str, bytes]:
    """The files of the valid folder the mutations start from, relative path -> bytes."""
    rng = np.random.default_rng(3)
    motions = {}
    for motion_id in IDS:
        length = LENGTHS[motion_id]
        features = (rng.normal(size=(length, D)) * np.linspace(0.2, 2.0, D)).astype(np.float32)
        joints = rng.normal(size=(length, 22, 3)).astype(np.float32)
        motions[motion_id] = (features, joints, CAPTIONS[motion_id])
    with tempfile.TemporaryDirectory() as parent:
        root = hml.write_folder(Path(parent) / "HumanML3D", motions, SPLITS)
        files = {str(path.relative_to(root)): path.read_bytes() for path in sorted(root.rglob("*")) if path.is_file()}
    files["texts/000001.txt"] += RAW_LINE.encode()
    return files


def write_tree(parent: Path, files: dict) -> Path:
    """The files (relative path -> bytes, or FOLDER) written into a new folder under `parent`."""
    root = fresh_example_folder(parent) / "HumanML3D"
    root.mkdir()
    for name, data in sorted(files.items(), key=lambda item: item[0].count("/")):
        path = root / name
        if data is FOLDER:
            path.mkdir(parents=True, exist_ok=True)
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(data)
    return root


def npy_bytes(array: np.ndarray, allow_pickle: bool = False) -> bytes:
    stream = io.BytesIO()
    np.save(stream, array, allow_pickle=allow_pickle)
    return stream.getvalue()


def npy_header(header: str) -> bytes:
    """The start of a version 1.0 .npy file whose header dictionary is `header` (any text)."""
    text = header.encode("latin1", "replace")
    text += b" " * (-(len(text) + 11) % 64) + b"\n"
    return b"\x93NUMPY\x01\x00" + len(text).to_bytes(2, "little") + text


def load_base_array(name: str) -> np.ndarray:
    return np.load(io.BytesIO(base_files()[name]))


# ------------------------------------------------------------------------------------------ strategies

ODD_FIELDS = ["", " ", "nan", "NaN", "-nan", "inf", "-inf", "Infinity", "-1", "-0.0", "-1e-9", "1e308", "-1e308",
              "1e400", "9" * 400, "1e-320", "5e-324", "abc", "0x10", "1_0", "1,5", "1.2.3", "١", "½", "∞", "2.5",
              "3.2", "1000", "1e20", "0.0", "  2.5  ", "\x00", "\ufeff1.0", "\x0b", "\x0c", "\x1c", "\x85",
              "\u2028"]
ODD_TOKENS = ["", "noslash", "/", "a/", "/NOUN", "a/b/c", "left/ADJ", "a/DET person/NOUN", "\x00/X", "🙂/X", "a//b",
              "a/DET\tb/NOUN"]
LINE_BREAKS = ["\x0b", "\x0c", "\x1c", "\x1d", "\x1e", "\x85", "\u2028", "\u2029", "\r"]
NOT_UTF8 = [b"\xff", b"\xfe", b"\xc3", b"\xe9", b"\x80", b"\xed\xa0\x80", b"\xf8\x88\x80\x80\x80", b"\xc0\xaf"]
ODD_IDS = ["zzz", "000004", "../000001", "../../etc/passwd", "/etc/passwd", "a/b", "000001/", ".hidden", "-x", "_x",
           "000001.npy", "000001.txt", "x" * 300, "é", "\x00", "000001 000002", "000001\t#", "000001\x00",
           "M000003.", "..", ".", "~", "$HOME", "*", "000001\\x", "ID" * 120]


@st.composite
def text_mutation(draw, data: bytes) -> tuple[bytes, str]:
    """A texts/ID.txt file with a line-level change, a change of its encoding or byte-level damage."""
    lines = data.decode("utf-8").splitlines()
    index = draw(st.integers(0, len(lines) - 1))
    kind = draw(st.sampled_from(["field", "field", "field", "times", "hashes", "caption", "tokens", "blank",
                                 "repeat", "long", "empty", "encoding", "encoding", "bytes"]))
    fields = lines[index].split("#")
    if kind == "field":
        column = draw(st.integers(0, 3))
        fields[column] = draw(st.one_of(st.sampled_from(ODD_FIELDS), st.text(max_size=8),
                                        st.floats(allow_nan=True, allow_infinity=True).map(repr)))
        lines[index] = "#".join(fields)
        label = f"line {index + 1} field {column} = {fields[column]!r}"
    elif kind == "times":
        start, end = draw(st.sampled_from([("4.0", "1.0"), ("2.0", "2.0"), ("0.0", "100.0"), ("50.0", "60.0"),
                                           ("0.0", "0.05"), ("nan", "2.0"), ("1.0", "nan"), ("0", "0"),
                                           ("1e308", "1e308"), ("0", "1e308"), ("-0.0", "-0.0"),
                                           ("0.0", "1.95"), ("0.0", "2.0"), ("0.5", "10.45")]))
        lines[index] = "#".join(fields[:2] + [start, end])
        label = f"line {index + 1} times {start}#{end}"
    elif kind == "hashes":
        text = lines[index]
        if draw(st.booleans()) and "#" in text:
            cut = draw(st.sampled_from([i for i, ch in enumerate(text) if ch == "#"]))
            lines[index] = text[:cut] + text[cut + 1:]
            label = f"line {index + 1}: a '#' removed"
        else:
            cut = draw(st.integers(0, len(text)))
            lines[index] = text[:cut] + draw(st.sampled_from(["#", "##", "#0.0#0.0"])) + text[cut:]
            label = f"line {index + 1}: '#' added"
    elif kind == "caption":
        fields[0] = draw(st.sampled_from(["", " ", "\t", "\x00", "a" * 5000, "left right", "🙂"] + LINE_BREAKS))
        lines[index] = "#".join(fields)
        label = f"line {index + 1} caption {fields[0][:10]!r}"
    elif kind == "tokens":
        fields[1] = draw(st.sampled_from(ODD_TOKENS))
        lines[index] = "#".join(fields)
        label = f"line {index + 1} tokens {fields[1]!r}"
    elif kind == "blank":
        lines.insert(index, draw(st.sampled_from(["", " ", "\t", "   \t "])))
        label = f"blank line at {index + 1}"
    elif kind == "repeat":
        lines = lines[:index] + [lines[index]] * draw(st.sampled_from([2, 50, 500])) + lines[index + 1:]
        label = f"line {index + 1} repeated"
    elif kind == "long":
        fields[1] = " ".join(["word/NOUN"] * 5000)
        lines[index] = "#".join(fields)
        label = f"line {index + 1}: 5000 tokens"
    elif kind == "empty":
        lines = draw(st.sampled_from([[], [""], ["   "], ["#", "#"]]))
        label = f"file of lines {lines!r}"
    text = "\n".join(lines) + draw(st.sampled_from(["\n", ""]))
    if kind == "encoding":
        how = draw(st.sampled_from(["bom", "crlf", "cr", "utf16", "latin1", "not_utf8", "nul", "break"]))
        label = how
        if how == "bom":
            return "\ufeff".encode() + data, label
        if how == "crlf":
            return data.replace(b"\n", b"\r\n"), label
        if how == "cr":
            return data.replace(b"\n", b"\r"), label
        if how == "utf16":
            return data.decode().encode("utf-16"), label
        if how == "latin1":
            return data.decode().replace("person", "personné").encode("latin1"), label
        position = draw(st.integers(0, len(data)))
        insert = {"not_utf8": draw(st.sampled_from(NOT_UTF8)), "nul": b"\x00",
                  "break": draw(st.sampled_from(LINE_BREAKS)).encode()}[how]
        return data[:position] + insert + data[position:], f"{how} {insert!r} at byte {position}"
    if kind == "bytes":
        return draw(mutated_bytes(data)), "byte-level damage"
    return text.encode("utf-8", "surrogatepass"), label


@st.composite
def split_mutation(draw, data: bytes) -> tuple[bytes, str]:
    """A SPLIT.txt file with IDs added, repeated, removed or damaged, or damaged as bytes."""
    ids = data.decode().split()
    kind = draw(st.sampled_from(["add", "add", "duplicate", "remove", "pad", "blank", "encoding", "garbage",
                                 "empty", "bytes"]))
    if kind == "add":
        new = draw(st.one_of(st.sampled_from(ODD_IDS), st.text(max_size=10)))
        ids.insert(draw(st.integers(0, len(ids))), new)
        return ("\n".join(ids) + "\n").encode("utf-8", "surrogatepass"), f"ID {new!r} added"
    if kind == "duplicate":
        ids.insert(draw(st.integers(0, len(ids))), draw(st.sampled_from(ids + list(IDS))))
        return ("\n".join(ids) + "\n").encode(), "an ID twice"
    if kind == "remove":
        kept = draw(st.lists(st.sampled_from(ids), unique=True))
        return ("\n".join(kept) + "\n").encode(), f"only {kept}"
    if kind == "pad":
        pad = draw(st.sampled_from([" ", "\t", "  \t", "\x0b", "\x0c", "\u3000", "\xa0"]))
        return "\n".join(pad + i + pad for i in ids).encode(), f"IDs padded with {pad!r}"
    if kind == "blank":
        return "\n\n  \n".join(ids).encode() + b"\n\n", "blank lines"
    if kind == "encoding":
        how = draw(st.sampled_from(["bom", "crlf", "cr", "utf16", "not_utf8", "nul"]))
        if how == "bom":
            return "\ufeff".encode() + data, how
        if how == "crlf":
            return data.replace(b"\n", b"\r\n"), how
        if how == "cr":
            return data.replace(b"\n", b"\r"), how
        if how == "utf16":
            return data.decode().encode("utf-16"), how
        position = draw(st.integers(0, len(data)))
        insert = b"\x00" if how == "nul" else draw(st.sampled_from(NOT_UTF8))
        return data[:position] + insert + data[position:], f"{insert!r} at byte {position}"
    if kind == "garbage":
        chunk = draw(st.binary(min_size=1, max_size=64))
        return data + chunk * draw(st.sampled_from([1, 100, 5000])), f"garbage {chunk[:8]!r}..."
    if kind == "empty":
        value = draw(st.sampled_from([b"", b"\n", b"   \n\n", b"\x00"]))
        return value, f"file {value!r}"
    return draw(mutated_bytes(data)), "byte-level damage"


ODD_VALUES = [np.nan, np.inf, -np.inf, 0.0, -0.0, -1.0, 3e38, -3e38, 3.4e38, 1e-45, 1e-38, 1e300, -1e300, 65504.0,
              1e30]
ODD_DTYPES = ["float16", "float64", "longdouble", ">f4", ">f8", "int32", "int64", "uint8", "bool", "complex64",
              "<U4", "S4", "datetime64[s]", "V4", [("x", "<f4")], "(3,)f4"]


def _resized(array: np.ndarray, shape) -> np.ndarray:
    return np.resize(array, shape).astype(array.dtype)


@st.composite
def array_mutation(draw, data: bytes) -> tuple[bytes, str]:
    """A .npy file (motion [T, 263], joints [T, 22, 3] or statistics [263]) with another shape, dtype, odd values,
    another file format or a damaged header, or damaged as bytes, or random bytes."""
    array = np.load(io.BytesIO(data))
    kind = draw(st.sampled_from(["shape", "width", "frames", "dtype", "value", "value", "fill", "object",
                                 "fortran", "npz", "pickle", "header", "bytes", "bytes", "random"]))
    if kind == "shape":
        shape = draw(st.sampled_from([(), (0,), (1,), array.shape[::-1], array.shape + (1,), (1,) + array.shape,
                                      (int(array.size),), array.shape[:-1], (2, 2, 2, 2)]))
        return npy_bytes(_resized(array, shape)), f"shape {shape}"
    if kind in ("width", "frames"):
        shape = list(array.shape)
        axis = 0 if kind == "frames" and len(shape) > 1 else len(shape) - 1 if kind == "width" else 0
        shape[axis] = draw(st.sampled_from([0, 1, 2, 3, 21, 39, 40, 41, 199, 200, 251, 262, 264, 500]))
        return npy_bytes(_resized(array, tuple(shape))), f"shape {tuple(shape)}"
    if kind == "dtype":
        dtype = np.dtype(draw(st.sampled_from(ODD_DTYPES)))
        return npy_bytes(array.astype(dtype)), f"dtype {dtype}"
    if kind == "value":
        value = draw(st.sampled_from(ODD_VALUES))
        changed = array.astype(np.float64 if abs(value) > 3.5e38 else array.dtype)
        index = draw(st.integers(0, array.size - 1))
        changed.reshape(-1)[index] = value
        return npy_bytes(changed), f"{value!r} at flat index {index} ({changed.dtype})"
    if kind == "fill":
        value = draw(st.sampled_from(ODD_VALUES))
        changed = np.full(array.shape, value, np.float64 if abs(value) > 3.5e38 else array.dtype)
        return npy_bytes(changed), f"every value {value!r}"
    if kind == "object":
        changed = np.empty(len(array), object)
        for index in range(len(array)):
            changed[index] = array[index]
        return npy_bytes(changed, allow_pickle=True), "object array"
    if kind == "fortran":
        return npy_bytes(np.asfortranarray(array)), "Fortran order"
    if kind == "npz":
        stream = io.BytesIO()
        np.savez(stream, array) if draw(st.booleans()) else np.savez_compressed(stream, array)
        return stream.getvalue(), ".npz"
    if kind == "pickle":
        return pickle.dumps(array), "a pickle"
    if kind == "header":
        shape = draw(st.sampled_from(["(10000000000, 263)", "(1099511627776,)", "(2**40,)", "(-1, 263)",
                                      "(-5, 263)", "(0, 99999999999999999999)", "(99999999999999999999,)",
                                      "(4611686018427387904, 4)", "(1.5, 263)", "'x'", "None", "()",
                                      str(array.shape)]))
        descr = draw(st.sampled_from(["'<f4'", "'<f8'", "'|O'", "'V0'", "'V1000000000'", "'<U0'", "'x'",
                                      "[('a', '<f4')]", "0", "'<f2'"]))
        fortran = draw(st.sampled_from(["False", "True", "1", "'no'"]))
        header = f"{{'descr': {descr}, 'fortran_order': {fortran}, 'shape': {shape}, }}"
        header = draw(st.sampled_from([header, header[:-3], header + "(((((", header + " " * 20000,
                                       "{" * 300 + "}" * 300]))
        body = data[128:] if draw(st.booleans()) else data[128:200]
        return npy_header(header) + body, f"header {header[:80]!r}"
    if kind == "bytes":
        return draw(mutated_bytes(data)), "byte-level damage"
    value = draw(st.binary(max_size=200))
    return draw(st.sampled_from([value, b"\x93NUMPY" + value, b"PK\x03\x04" + value])), "random bytes"


class Folder:
    """The files of a dataset folder (relative path -> bytes or FOLDER), the paths that were changed and, as its
    repr, how (a failing example then prints the changes, not kilobytes of arrays)."""

    def __init__(self, files: dict, changed: list[str], changes: list[str]):
        self.files, self.changed, self.changes = files, changed, changes

    def __repr__(self) -> str:
        return f"Folder({'; '.join(self.changes)})"


TEXT_FILES = tuple(f"texts/{i}.txt" for i in IDS)
SPLIT_FILES = ("train.txt", "test.txt")
MOTION_FILES = tuple(f"new_joint_vecs/{i}.npy" for i in IDS)
JOINT_FILES = tuple(f"new_joints/{i}.npy" for i in IDS)
STAT_FILES = ("Mean.npy", "Std.npy")
FOLDERS = ("texts", "new_joint_vecs", "new_joints")


@st.composite
def mutated_folder(draw) -> Folder:
    """The valid folder with one or two of its files changed, then maybe a change of its layout."""
    files = dict(base_files())
    changed, changes = [], []
    for _ in range(draw(st.sampled_from([1, 1, 1, 2]))):
        kind = draw(st.sampled_from(["text", "text", "split", "split", "motion", "motion", "joints", "stats",
                                     "stats"]))
        pool = {"text": TEXT_FILES, "split": SPLIT_FILES, "motion": MOTION_FILES, "joints": JOINT_FILES,
                "stats": STAT_FILES}[kind]
        name = draw(st.sampled_from(pool))
        if name in changed:
            continue
        strategy = {"text": text_mutation, "split": split_mutation}.get(kind, array_mutation)
        files[name], change = draw(strategy(files[name]))
        changed.append(name)
        changes.append(f"{name}: {change}")
    if draw(st.integers(0, 3)) == 0:
        how = draw(st.sampled_from(["remove", "remove_folder", "file_for_folder", "folder_for_file"]))
        if how in ("remove", "folder_for_file"):
            name = draw(st.sampled_from(sorted(files)))
            files[name] = FOLDER if how == "folder_for_file" else None
        else:
            name = draw(st.sampled_from(FOLDERS))
            files = {key: value for key, value in files.items() if not key.startswith(name + "/")}
            if how == "file_for_folder":
                files[name] = b"not a folder\n"
        files = {key: value for key, value in files.items() if value is not None}
        changed.append(name)
        changes.append(f"{name}: {how}")
    return Folder(files, changed, changes)


# ------------------------------------------------------------------------------------------ the property


def check_dataset(root: Path, split: str, normalize, names):
    """`HumanML3DDataset(root, ...)`: a dataset whose windows are all finite, or one T2LMError line naming one of
    `names`; no warning either way, the folder unchanged. Returns the dataset, or None."""
    before = tree_digest([root])
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            dataset = hml.HumanML3DDataset(root, split=split, normalize=normalize)
            records = list(dataset.iter_items())
            rng = np.random.default_rng(0)
            records += [dataset.get(index, rng) for index in range(len(dataset))]
    except T2LMError as error:
        check_one_line(str(error), names)
        event("T2LMError")
        return None
    finally:
        assert tree_digest([root]) == before, f"{root} was modified"
    event("loaded" if len(dataset) else "loaded, no entries")
    for entry in dataset.entries:
        stored = dataset.motions[entry.motion_id]
        assert 0 <= entry.start < entry.end <= stored.shape[0] and entry.captions
        assert dataset.min_motion_len <= entry.length < dataset.max_motion_len
    for record in records:
        assert record.motion.dtype == np.float32 and record.motion.shape == (record.length, D)
        assert 0 < record.length <= dataset.max_motion_length and record.length % dataset.unit_length == 0
        assert np.isfinite(record.motion).all(), record.motion_id
        assert record.caption.strip()
    summary = dataset.summary()
    assert summary["entries"] == len(dataset) and summary["motions"] == len(dataset.motions)
    return dataset


def _names(root: Path, folder: Folder, split: str) -> list[Path]:
    """What an error may name: a changed file or folder, or the split file when the split does not exist."""
    names = [root / name for name in folder.changed]
    if f"{split}.txt" not in base_files():
        names.append(root / f"{split}.txt")
    return names


@fuzz_settings(300)
@given(folder=mutated_folder(), split=st.sampled_from(["train", "train", "test", "val"]),
       normalize=st.sampled_from([True, True, False, "evaluator"]))
def test_dataset_loads_or_names_the_file(tmp_path, folder, split, normalize):
    root = write_tree(tmp_path, folder.files)
    check_dataset(root, split, normalize, _names(root, folder, split))


@fuzz_settings(60)
@given(files=st.dictionaries(st.sampled_from(TEXT_FILES + SPLIT_FILES + MOTION_FILES + STAT_FILES),
                             st.binary(max_size=300), min_size=1, max_size=3),
       normalize=st.sampled_from([True, False]))
def test_dataset_on_random_bytes(tmp_path, files, normalize):
    root = write_tree(tmp_path, {**base_files(), **files})
    check_dataset(root, "train", normalize, [root / name for name in files])


@fuzz_settings(15)
@given(folder=mutated_folder(), split=st.sampled_from([None, "train", "test"]))
def test_info_on_a_damaged_folder(tmp_path, folder, split):
    root = write_tree(tmp_path, folder.files)
    argv = ["info", f"--data={root}"] + ([f"--split={split}"] if split else [])
    code, _ = run_command_checked(argv, [root], None, _names(root, folder, split or "train"))
    event(f"exit {code}")


@pytest.mark.parametrize("flag", ["--split=../train", "--split=", "--split=a/b", "--split=train.txt",
                                  "--split=" + "x" * 300, "--split=train ", "--split=Train", "--split=.train",
                                  "--min_motion_len=0", "--min_motion_len=-1", "--min_motion_len=1000",
                                  "--min_motion_len=4", "--min_motion_len=x"])
def test_info_with_odd_split_and_length_flags(tmp_path, flag):
    root = write_tree(tmp_path, base_files())
    name, _, value = flag.partition("=")
    run_command_checked(["info", f"--data={root}", flag], [root], None, [root, repr(value), name.lstrip("-")])


@pytest.mark.parametrize("where", ["missing", "a file", "an empty folder"])
def test_info_on_what_is_not_a_dataset_folder(tmp_path, where):
    data = {"missing": tmp_path / "nothing", "a file": tmp_path / "file", "an empty folder": tmp_path}[where]
    if where == "a file":
        data.write_text("not a folder\n")
    assert run_command_checked(["info", f"--data={data}"], [data], None, [data])[0] == 2


def test_the_valid_folder_loads_and_info_prints_it(tmp_path):
    root = write_tree(tmp_path, base_files())
    dataset = hml.HumanML3DDataset(root)
    assert len(dataset.motions) == 3 and dataset.skipped_crops == 0
    assert [(e.motion_id, e.start, e.end) for e in dataset.entries] == [
        ("000001", 0, 64), ("000001", 10, 58), ("000002", 0, 48), ("M000003", 0, 50), ("M000003", 60, 120)]
    assert run_command_checked(["info", f"--data={root}", "--split=test"], [root])[0] == 0


# ------------------------------------------------------------------------------------------ defects found


def _base_with(tmp_path: Path, changes: dict[str, bytes]) -> Path:
    return write_tree(tmp_path, {**base_files(), **changes})


@pytest.mark.parametrize("times, entries", [("1e308#1e308", []), ("1e300#1e301", []), ("0#1e308", [(0, 120)])])
def test_caption_times_past_any_frame_index_are_crops_clipped_to_the_motion(tmp_path, times, entries):
    # 1e308 s is 2e309 frames: int(inf) raised OverflowError in Caption.frame_range.
    line = f"a person waves#a/DET person/NOUN wave/VERB#{times}\n"
    root = _base_with(tmp_path, {"texts/M000003.txt": line.encode()})
    dataset = hml.HumanML3DDataset(root)
    assert [(e.start, e.end) for e in dataset.entries if e.motion_id == "M000003"] == entries
    assert dataset.skipped_crops == 1 - len(entries)


def test_a_split_id_too_long_for_a_file_name_is_named(tmp_path):
    # Path.is_file() raised OSError (ENAMETOOLONG) for new_joint_vecs/ID.npy.
    root = _base_with(tmp_path, {"train.txt": ("x" * 300 + "\n").encode()})
    with pytest.raises(T2LMError, match=r"train\.txt: names 'x{300}' but .* cannot be read \(File name too long\)"):
        hml.HumanML3DDataset(root)


@pytest.mark.parametrize("header", [
    "{'descr': '<f4', 'fortran_order': False, 'shape': (10000000000, 263), }",  # np.load: MemoryError
    "{'descr': '<f4', 'fortran_order': False, 'shape': (0, 99999999999999999999), }",  # OverflowError
])
def test_npy_headers_claiming_more_data_than_the_file_holds_are_refused(tmp_path, header):
    data = npy_header(header) + b"\x00" * 64
    root = _base_with(tmp_path, {"new_joint_vecs/000001.npy": data})
    with pytest.raises(T2LMError, match=r"new_joint_vecs/000001\.npy: cannot read motion \(the header's shape"):
        hml.HumanML3DDataset(root)
    from t2lm_jax.files import read_npy

    with pytest.raises(T2LMError, match=r"motion file .*000001\.npy cannot be read: the header's shape"):
        read_npy(root / "new_joint_vecs" / "000001.npy", "motion file")


@pytest.mark.parametrize("header, reason", [
    # numpy's parser let tokenize.TokenError through
    ("{'descr': '<f4', 'fortran_order': False, 'shape': (5, 263)", r"the \.npy header cannot be parsed \(TokenError"),
    # numpy's ValueError spans two lines
    ("{'descr': '<f4', 'fortran_order': False, 'shape': (5, 263), }" + " " * 20000,
     r"Header info length \(\d+\) is large and may not be safe to load securely\. To allow loading"),
])
def test_npy_headers_numpy_cannot_parse_give_one_line(tmp_path, header, reason):
    root = _base_with(tmp_path, {"new_joint_vecs/000001.npy": npy_header(header) + b"\x00" * 5260})
    with pytest.raises(T2LMError, match=r"000001\.npy: cannot read motion \(" + reason) as caught:
        hml.HumanML3DDataset(root)
    assert "\n" not in str(caught.value)


@pytest.mark.parametrize("data", [b"PK\x03\x04 not a zip", b"PK\x05\x06" + b"\x00" * 18])
def test_zip_bytes_in_an_npy_file_are_refused(tmp_path, data):
    # np.load took them for an .npz: zipfile.BadZipFile, or an NpzFile (its file left open) refused as shape ().
    root = _base_with(tmp_path, {"Std.npy": data})
    with pytest.raises(T2LMError, match=r"Std\.npy: cannot read std \(the magic string is not correct"):
        hml.HumanML3DDataset(root)


def test_an_npz_file_is_refused(tmp_path):
    # Refused before too (as shape ()), with the archive left open.
    stream = io.BytesIO()
    np.savez(stream, load_base_array("Mean.npy"))
    root = _base_with(tmp_path, {"Mean.npy": stream.getvalue()})
    with pytest.raises(T2LMError, match=r"Mean\.npy: cannot read mean \(the magic string is not correct"):
        hml.HumanML3DDataset(root)


@pytest.mark.parametrize("name", ["new_joint_vecs/000001.npy", "Mean.npy", "Std.npy"])
def test_float64_values_beyond_float32_are_named(tmp_path, name):
    # They passed the finiteness check and became Inf in the float32 copy (a RuntimeWarning, Inf windows).
    array = load_base_array(name).astype(np.float64)
    array.reshape(-1)[5] = 1e300
    root = _base_with(tmp_path, {name: npy_bytes(array)})
    with pytest.raises(T2LMError, match=rf"{re.escape(name)}: value 1e\+300 at index \((0, 5|5,)\) is beyond float32"):
        hml.HumanML3DDataset(root)


@pytest.mark.parametrize("normalize", [True, "evaluator"])
def test_a_std_too_small_to_divide_by_is_named(tmp_path, normalize):
    # A Std.npy of 1e-45 (> 0) made every normalised window Inf.
    root = _base_with(tmp_path, {"Std.npy": npy_bytes(np.full(D, 1e-45, np.float32))})
    with pytest.raises(T2LMError, match=r"000001\.npy: feature 0 of frame 0 is not finite once normalised with "
                                        r".*Mean\.npy and .*Std\.npy"):
        hml.HumanML3DDataset(root, normalize=normalize)
    assert len(hml.HumanML3DDataset(root, normalize=False)) == 5
