"""Property (fuzz) tests of model folders: `load_model` and `t2lm generate --model=DIR`.

The property: `load_model(DIR)` returns a model (finite float32 weights, a frame range it can generate) or
raises one T2LMError line naming the folder or one of its files; `t2lm generate --model=DIR` exits 0 (a finite
motion) or exits 2 with one line naming the folder, never a traceback, never a partly written --out, never a
changed model folder (`fuzzing.run_command_checked`).

Inputs are mutated copies of the bundled demo model: model.json (wrong types, missing and extra keys, huge and
negative sizes, another format string, damaged text), the two safetensors files (truncated, bytes flipped in
the header and in the data, other dtypes and shapes, headers claiming huge sizes, tensors dropped, added or
renamed, NaN written into a weight), quality_reference.json (damaged), a missing file; and random bytes.
"""

from __future__ import annotations

import copy
import functools
import json
import struct
import warnings
from pathlib import Path

import numpy as np
from hypothesis import event, given
from hypothesis import strategies as st

from fuzzing import (ChangedFiles, check_one_line, fresh_example_folder, fuzz_settings, json_paths, mutated_bytes,
                    run_command_checked)
from t2lm_jax.errors import T2LMError
from t2lm_jax.models.bundle import MODEL_FILE, QUALITY_FILE, TEXT2CODE_FILE, VQVAE_FILE, load_model

FILES = (MODEL_FILE, VQVAE_FILE, TEXT2CODE_FILE, QUALITY_FILE)


@functools.lru_cache(maxsize=None)
def demo_files() -> dict[str, bytes]:
    """The bytes of the bundled demo model's files."""
    from t2lm_jax.generate import DEMO_MODEL_DIR

    return {name: (DEMO_MODEL_DIR / name).read_bytes() for name in FILES}


def write_folder(parent: Path, files: dict[str, bytes | None]) -> Path:
    folder = fresh_example_folder(parent) / "model"
    folder.mkdir()
    for name, data in files.items():
        if data is not None:
            (folder / name).write_bytes(data)
    return folder


# ------------------------------------------------------------------------------------------ strategies

ODD_VALUES = st.one_of(
    st.sampled_from([None, True, False, "", "x", "float32", "relu", [], [1, 2], {}, {"a": 1}, 0, -1, -256, 1, 3,
                     2.5, 1e308, -1e308, 10**6, 10**12, 10**30, 2**63, 2**64 + 1, 0.0, float("nan"),
                     float("inf"), "t2lm_jax.model/2", "minilm", "clip:/nonexistent", "minilm:/nonexistent"]),
    st.integers(-10, 600), st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=8))


@st.composite
def json_mutation(draw, value):
    """(`value` (a parsed JSON document) with 1-3 changes: a value replaced, a key deleted, a key added, the
    changes as text)."""
    value, labels = copy.deepcopy(value), []
    for _ in range(draw(st.integers(1, 3))):
        paths = json_paths(value)
        path = draw(st.sampled_from(paths))
        kind = draw(st.sampled_from(["replace", "replace", "delete", "add"]))
        where = ".".join(map(str, path)) or "(document)"
        if not path:
            if kind == "replace":
                value = draw(ODD_VALUES)
                labels.append(f"document = {value!r}")
            continue
        parent = value
        for key in path[:-1]:
            parent = parent[key]
        if kind == "replace":
            parent[path[-1]] = draw(ODD_VALUES)
            labels.append(f"{where} = {parent[path[-1]]!r}")
        elif kind == "delete":
            del parent[path[-1]]
            labels.append(f"del {where}")
        elif isinstance(parent, dict):
            key = draw(st.sampled_from(["extra", "width", "h3", "Format", ""]))
            parent[key] = draw(ODD_VALUES)
            labels.append(f"{where.rpartition('.')[0] or '(top)'}[{key!r}] = {parent[key]!r}")
    return value, "; ".join(labels)


def _dump_json(value) -> bytes:
    return json.dumps(value, indent=1, allow_nan=True).encode()


def _split_safetensors(data: bytes) -> tuple[dict, bytes]:
    size = struct.unpack("<Q", data[:8])[0]
    return json.loads(data[8:8 + size]), data[8 + size:]


def _join_safetensors(header: dict, body: bytes, size: int | None = None) -> bytes:
    text = json.dumps(header, separators=(",", ":")).encode()
    return struct.pack("<Q", len(text) if size is None else size) + text + body


@st.composite
def safetensors_mutation(draw, data: bytes) -> tuple[bytes, str]:
    """(A safetensors file with a structural change of its header or damage to its data or bytes, the change as
    text)."""
    header, body = _split_safetensors(data)
    names = sorted(key for key in header if key != "__metadata__")
    name = draw(st.sampled_from(names))
    entry = header[name]
    kind = draw(st.sampled_from(["dtype", "shape", "offsets", "drop", "add", "rename", "header_size", "nan",
                                 "data_byte", "header_byte", "bytes", "truncate"]))
    before = json.dumps(entry)
    result = _safetensors_change(draw, kind, header, body, name, entry, data)
    return result, f"{kind} of {name} (was {before})"


def _safetensors_change(draw, kind, header, body, name, entry, data) -> bytes:
    if kind == "dtype":
        entry["dtype"] = draw(st.sampled_from(["F16", "BF16", "F64", "I32", "I64", "U8", "BOOL", "X", ""]))
        if entry["dtype"] in ("F16", "BF16"):  # the data shrinks to match, as a real half-precision save would
            start, end = entry["data_offsets"]
            entry["data_offsets"] = [start, start + (end - start) // 2]
    elif kind == "shape":
        shape = list(entry["shape"])
        entry["shape"] = draw(st.sampled_from([shape[::-1], shape + [1], shape[:-1], [int(np.prod(shape))], [],
                                               [2**40, 2**40], [-1] + shape[1:], [0]]))
    elif kind == "offsets":
        start, end = entry["data_offsets"]
        entry["data_offsets"] = draw(st.sampled_from([[start, end + 4], [start + 4, end], [end, start],
                                                      [0, 2**62], [start, 2**64 - 1], [-1, end]]))
    elif kind == "drop":
        del header[name]
    elif kind == "add":
        header["params/extra/kernel"] = {"dtype": "F32", "shape": [1], "data_offsets": [0, 4]}
    elif kind == "rename":
        header[name.replace("params/", "params/x", 1) if name.startswith("params/") else name + "_"] = \
            header.pop(name)
    elif kind == "header_size":
        text_size = len(json.dumps(header, separators=(",", ":")))
        return _join_safetensors(header, body, draw(st.sampled_from([0, 1, text_size - 1, text_size + 1,
                                                                     2**32, 2**63, 2**64 - 1])))
    elif kind == "nan":
        start, end = entry["data_offsets"]
        position = start + 4 * draw(st.integers(0, max(0, (end - start) // 4 - 1)))
        value = draw(st.sampled_from([np.float32("nan"), np.float32("inf"), np.float32(3e38), np.float32(-3e38)]))
        body = body[:position] + value.tobytes() + body[position + 4:]
    elif kind == "data_byte":
        position = draw(st.integers(0, len(body) - 1))
        body = body[:position] + bytes([body[position] ^ draw(st.integers(1, 255))]) + body[position + 1:]
    elif kind == "header_byte":
        whole = bytearray(_join_safetensors(header, body))
        position = draw(st.integers(0, 8 + len(json.dumps(header, separators=(",", ":")))))
        whole[position] ^= draw(st.integers(1, 255))
        return bytes(whole)
    elif kind == "bytes":
        return draw(mutated_bytes(data))
    else:
        return data[:draw(st.integers(0, len(data) - 1))]
    return _join_safetensors(header, body)


@st.composite
def mutated_model(draw) -> ChangedFiles:
    """The demo model's files with one of them changed (or removed)."""
    files = dict(demo_files())
    name = draw(st.sampled_from([MODEL_FILE, MODEL_FILE, VQVAE_FILE, TEXT2CODE_FILE, QUALITY_FILE]))
    how = draw(st.sampled_from(["structure", "structure", "structure", "bytes", "missing", "random"]))
    if how == "missing":
        files[name], change = None, "removed"
    elif how == "random":
        files[name] = draw(st.binary(max_size=200))
        change = f"random bytes {files[name]!r}"
    elif how == "bytes":
        files[name] = draw(mutated_bytes(files[name]))
        change = f"byte-level damage ({len(files[name])} bytes)"
    elif name.endswith(".json"):
        value, change = draw(json_mutation(json.loads(files[name])))
        files[name] = _dump_json(value)
    else:
        files[name], change = draw(safetensors_mutation(files[name]))
    return ChangedFiles(files, f"{name}: {change}")


# ------------------------------------------------------------------------------------------ the property


def check_load_model(folder: Path):
    """`load_model(folder)`: a usable model, or one T2LMError line naming the folder (then None). The one warning
    a model may load with: a damaged quality reference, one line naming it (the model then has none)."""
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            model = load_model(folder)
    except T2LMError as error:
        check_one_line(str(error), [folder])
        event("T2LMError")
        return None
    shown = [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)]
    if shown:
        assert len(shown) == 1 and str(folder / QUALITY_FILE) in shown[0] and "\n" not in shown[0], shown
        assert model.quality_reference is None
        event("loaded without its damaged quality reference")
    else:
        event("loaded")
    import jax

    for leaf in jax.tree_util.tree_leaves((model.decoder.params, model.decoder.codebooks, model.sampler.params,
                                           model.encoder_params)):
        leaf = np.asarray(leaf)
        assert leaf.dtype == np.float32 and np.isfinite(leaf).all()
    assert np.isfinite(model.mean).all() and np.isfinite(model.std).all() and (model.std > 0).all()
    step = model.frames_per_code
    assert 0 < model.min_frames <= model.max_frames <= model.sampler.config.max_code_len * step
    assert model.min_frames % step == 0 and model.max_frames % step == 0
    return model


@fuzz_settings(200)
@given(files=mutated_model())
def test_load_model_returns_a_model_or_names_the_folder(tmp_path, files):
    check_load_model(write_folder(tmp_path, files.files))


@fuzz_settings(60)
@given(files=st.dictionaries(st.sampled_from(FILES), st.binary(max_size=300), min_size=1))
def test_load_model_on_random_bytes(tmp_path, files):
    check_load_model(write_folder(tmp_path, files))


@fuzz_settings(25, whole_command=True)
@given(files=mutated_model())
def test_generate_with_a_damaged_model_folder(tmp_path, files):
    folder = write_folder(tmp_path, files.files)
    out = folder.parent / "out"
    code, _ = run_command_checked(["generate", f"--model={folder}", "--text=a person walks forward",
                                   "--length=40", "--formats=npy", f"--out={out}"], [folder], out, [folder])
    event(f"exit {code}")
    if code == 0:
        joints = np.load(out / "joints.npy")
        assert joints.shape == (40, 22, 3) and np.isfinite(joints).all()


# ------------------------------------------------------------------------------------------ defects found
