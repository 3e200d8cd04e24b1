"""The program store (t2lm_jax.programs): the bundled model's programs give the same bits through it as through
plain jit; a second process reads them instead of tracing them; an entry of another model, JAX or source is
not read (the program is exported again); a damaged entry is one warning line and is rebuilt; a folder that
cannot be written is used read-only.

    python3 -m pytest -q tests/test_programs.py
"""

from __future__ import annotations

import collections
import contextlib
import json
import os
import subprocess
import sys
from pathlib import Path

import jax
import numpy as np
import pytest

from t2lm_jax import programs
from t2lm_jax.compilation_cache import ENTRY_SUFFIX, pack_entry, unpack_entry
from t2lm_jax.generate import Generator, Prompt, load_demo_model
from t2lm_jax.models.bundle import _expected_shapes
from t2lm_jax.motion.representation import features_to_joints
from t2lm_jax.text.select import load_text_backbone

PROMPTS = [Prompt("a person raises both arms up high.", 60), Prompt("the person walks forward.", 100)]
SEED = 3
# The functions of the programs `t2lm generate` runs, as jax.monitoring names their traces, and the names of
# their exported programs' traces.
MODEL_FUNCTIONS = {"_sample_impl", "hidden_fn", "_decode_codes_impl", "_features_to_joints"}
STORED_NAMES = {"sampler.sample", "minilm.hidden_states", "decode.decode_codes", "representation.features_to_joints"}
EXPORTED_FUNCTIONS = {name.replace(".", "_") for name in STORED_NAMES}
TRACE_EVENT = "/jax/core/compile/jaxpr_trace_duration"


@contextlib.contextmanager
def traces():
    """A Counter of the functions traced inside (jax.monitoring's trace events, by function name)."""
    counts: collections.Counter = collections.Counter()
    active = [True]

    def listen(event, duration, **fields):
        if active[0] and event == TRACE_EVENT:
            counts[fields.get("fun_name", "?")] += 1

    jax.monitoring.register_event_duration_secs_listener(listen)
    try:
        yield counts
    finally:
        active[0] = False


@contextlib.contextmanager
def store_in(folder: Path):
    """The program store on in `folder` (a fresh store: nothing loaded in memory), off again after."""
    assert programs.enable_program_store(folder) == folder.absolute()
    try:
        yield programs.program_store()
    finally:
        programs.disable_program_store()


def _entries(folder: Path, name: str = "") -> list[Path]:
    return sorted(folder.glob(f"{name}*{ENTRY_SUFFIX}"))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The bundled model's motion of PROMPTS without the store, with a new store (exported), and with a store
    reading the same folder again (deserialized); the traces of each run; the folders."""
    root = tmp_path_factory.mktemp("programs")
    folder, text_cache = root / "programs", root / "text"
    _expected_shapes.cache_clear()  # the parameter shapes of the model folder: read through the store below
    with store_in(folder) as store:
        generator = Generator(load_demo_model(), backbone=load_text_backbone("minilm", cache=text_cache))
        assert store.exported == 3 and len(_entries(folder, "bundle.")) == 2 and _entries(folder, "bert.init-")
    assert programs.program_store() is None
    plain = generator.generate(PROMPTS, seed=SEED)
    with store_in(folder) as store, traces() as exported_traces:
        exported = generator.generate(PROMPTS, seed=SEED)
        exported_count = store.exported
    with store_in(folder) as store, traces() as loaded_traces:
        loaded = generator.generate(PROMPTS, seed=SEED)
        loaded_counts = (store.exported, store.read)
    return dict(generator=generator, plain=plain, exported=exported, loaded=loaded, folder=folder,
                text_cache=text_cache, exported_traces=exported_traces, loaded_traces=loaded_traces,
                exported_count=exported_count, loaded_counts=loaded_counts)


def test_the_store_gives_the_bits_of_plain_jit(runs):
    plain = runs["plain"]
    for name in ("exported", "loaded"):
        motion = runs[name]
        assert len(motion.codes) == len(plain.codes)
        for mine, theirs in zip(motion.codes, plain.codes):
            np.testing.assert_array_equal(mine, theirs)
        np.testing.assert_array_equal(motion.features, plain.features)
        np.testing.assert_array_equal(motion.joints, plain.joints)
    for name in STORED_NAMES:
        assert len(_entries(runs["folder"], name + "-")) == 1, name
    assert runs["exported_count"] >= 4
    assert EXPORTED_FUNCTIONS <= set(runs["exported_traces"])  # exporting traced them once
    assert not (MODEL_FUNCTIONS | EXPORTED_FUNCTIONS) & set(runs["loaded_traces"]), runs["loaded_traces"]
    assert runs["loaded_counts"][0] == 0 and runs["loaded_counts"][1] >= 4


def test_the_other_programs_give_the_bits_of_plain_jit(runs, tmp_path):
    model = runs["generator"].model
    sampler, decoder, backbone = model.sampler, model.decoder, runs["generator"].backbone
    from t2lm_jax.text.features import text_features

    text = text_features(backbone, [prompt.text for prompt in PROMPTS], sampler.config.text_tokens)
    steps = np.array([15, 25])
    codes = np.asarray(runs["plain"].codes[1])

    def outputs():
        return {"teacher_forced": sampler.teacher_forced_logits(text, steps, jax.numpy.zeros((2, 32, 2), int)),
                "span": decoder.decode_span(codes, 8, 50),
                "embedding": backbone.backbone.embed(["a person kneels down."])}

    plain = outputs()
    with store_in(tmp_path) as store:
        stored = outputs()
        assert store.exported == 3
    with store_in(tmp_path) as store:
        loaded = outputs()
        assert store.exported == 0 and store.read == 3
    for name, value in plain.items():
        np.testing.assert_array_equal(np.asarray(stored[name]), np.asarray(value), err_msg=name)
        np.testing.assert_array_equal(np.asarray(loaded[name]), np.asarray(value), err_msg=name)


SECOND_PROCESS = """
import collections, json, sys
import jax, numpy as np
traced = collections.Counter()
jax.monitoring.register_event_duration_secs_listener(
    lambda event, duration, **fields: traced.update([fields.get("fun_name")]) if event == sys.argv[4] else None)
from t2lm_jax.programs import enable_program_store, program_store
enable_program_store(sys.argv[1])
from t2lm_jax.generate import Generator, Prompt, load_demo_model
from t2lm_jax.text.select import load_text_backbone
generator = Generator(load_demo_model(), backbone=load_text_backbone("minilm", cache=sys.argv[2]))
motion = generator.generate([Prompt(**prompt) for prompt in json.loads(sys.argv[3])], seed=int(sys.argv[5]))
np.save(sys.argv[6], motion.joints)
store = program_store()
print(json.dumps({"traced": traced, "read": store.read, "exported": store.exported}))
"""


def test_a_second_process_reads_the_programs_instead_of_tracing_them(runs, tmp_path):
    prompts = json.dumps([{"text": prompt.text, "frames": prompt.frames} for prompt in PROMPTS])
    done = subprocess.run([sys.executable, "-c", SECOND_PROCESS, str(runs["folder"]), str(runs["text_cache"]),
                           prompts, TRACE_EVENT, str(SEED), str(tmp_path / "joints.npy")],
                          capture_output=True, text=True, timeout=600, env=dict(os.environ, T2LM_JAX_CACHE="off"))
    assert done.returncode == 0 and done.stderr == "", done.stderr
    report = json.loads(done.stdout.splitlines()[-1])
    traced = set(report["traced"])
    assert not (MODEL_FUNCTIONS | EXPORTED_FUNCTIONS) & traced, traced
    assert not any(name.startswith("shapes_of_") for name in traced), traced  # the parameter shapes were read
    assert report["exported"] == 0 and report["read"] >= 7  # 4 programs, 3 shape trees
    np.testing.assert_array_equal(np.load(tmp_path / "joints.npy"), runs["plain"].joints)


# ----------------------------------------------------------------------------------------------------------
# keys, damaged entries, read-only folders: one small program

FEATURES = np.random.default_rng(0).normal(size=(64, 263)).astype(np.float32)


def _joints():
    return programs.call("test.joints", features_to_joints, (FEATURES, 22, None), static_argnums=(1, 2))


def test_without_the_store_a_call_is_the_function_itself():
    assert programs.program_store() is None
    seen = []
    assert programs.call("test.plain", lambda *args: seen.append(args) or "out", (1, 2), static_argnums=(0,)) == "out"
    assert seen == [(1, 2)]


def test_an_entry_of_another_model_jax_or_source_is_not_read(tmp_path, monkeypatch):
    expected = np.asarray(features_to_joints(FEATURES, 22, None))
    environment = programs.environment()
    with store_in(tmp_path) as store:
        np.testing.assert_array_equal(_joints(), expected)
        assert (store.exported, store.read) == (1, 0)
    with store_in(tmp_path) as store:
        _joints()
        assert (store.exported, store.read) == (0, 1)  # the same key: read
    changes = {
        "model": lambda: programs.for_model("another model"),
        "jax": lambda: monkeypatch.setattr(programs, "environment", lambda: {**environment, "jax": "0.0.1"}),
        "source": lambda: monkeypatch.setattr(programs, "source_digest", lambda module: "0" * 64),
    }
    for count, (what, change) in enumerate(changes.items(), start=2):
        with monkeypatch.context():
            scope = change()
            with scope if scope is not None else contextlib.nullcontext(), store_in(tmp_path) as store, \
                    traces() as traced:
                np.testing.assert_array_equal(_joints(), expected)
                assert (store.exported, store.read) == (1, 0), what
                assert traced["test_joints"] == 1, what
        assert len(_entries(tmp_path, "test.joints-")) == count, what  # beside the first entry, not over it


def _damage_cases(path: Path, key: str):
    data = path.read_bytes()
    yield "random bytes", np.random.default_rng(1).bytes(len(data))
    yield "truncated", data[: len(data) // 2]
    yield "not a program", pack_entry(key, b"checksummed bytes that are no exported program")


def test_a_damaged_entry_is_one_warning_line_and_rebuilt(tmp_path):
    from test_cache_healing import printed_warnings

    expected = np.asarray(features_to_joints(FEATURES, 22, None))
    with store_in(tmp_path):
        _joints()
    path, = _entries(tmp_path)
    key = path.name[: -len(ENTRY_SUFFIX)]
    for problem, data in _damage_cases(path, key):
        path.write_bytes(data)
        with printed_warnings() as lines, store_in(tmp_path) as store:
            np.testing.assert_array_equal(_joints(), expected)
            assert (store.exported, store.read) == (1, 0), problem
        assert len(lines) == 1 and str(path) in lines[0] and "damaged" in lines[0], (problem, lines)
        assert unpack_entry(key, path.read_bytes())[1] is None, problem  # written anew, whole
        with printed_warnings() as lines, store_in(tmp_path) as store:
            _joints()
            assert (store.exported, store.read) == (0, 1), problem
        assert lines == [], problem


def test_a_folder_that_cannot_be_written_is_used_read_only(tmp_path, monkeypatch):
    from test_cache_healing import printed_warnings

    import t2lm_jax.compilation_cache as compilation_cache

    expected = np.asarray(features_to_joints(FEATURES, 22, None))
    with store_in(tmp_path):
        _joints()
    entries = _entries(tmp_path)

    def refuse(path, data):
        raise PermissionError(13, "Permission denied", str(path))

    monkeypatch.setattr(compilation_cache, "_write_whole", refuse)
    with printed_warnings() as lines, store_in(tmp_path) as store:
        np.testing.assert_array_equal(_joints(), expected)  # read from the folder
        np.testing.assert_array_equal(programs.call("test.joints", features_to_joints, (FEATURES[:32], 22, None),
                                                    static_argnums=(1, 2)), expected[:32])  # new: exported, not kept
        np.testing.assert_array_equal(programs.call("test.joints", features_to_joints, (FEATURES[:16], 22, None),
                                                    static_argnums=(1, 2)), expected[:16])
        assert (store.exported, store.read) == (2, 1)
    assert len(lines) == 1 and "cannot be written" in lines[0] and "read-only" in lines[0], lines
    assert _entries(tmp_path) == entries
    monkeypatch.undo()
    read_only = Path("/proc") if os.geteuid() == 0 else tmp_path / "read_only"  # root writes in a 0o555 folder
    if read_only != Path("/proc"):
        read_only.mkdir()
        read_only.chmod(0o555)
    with printed_warnings() as lines:
        assert programs.enable_program_store(read_only) == read_only
    try:
        np.testing.assert_array_equal(_joints(), expected)
        assert not programs.program_store().entries.writable
    finally:
        programs.disable_program_store()
    assert len(lines) == 1 and "cannot be written" in lines[0] and str(read_only) in lines[0], lines


def test_the_store_lives_in_the_compilation_cache_folder(tmp_path, monkeypatch):
    from t2lm_jax.compilation_cache import CACHE_ENV

    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "cache"))
    try:
        assert programs.enable_program_store() == tmp_path / "cache" / programs.FOLDER_NAME
    finally:
        programs.disable_program_store()
    monkeypatch.setenv(programs.PROGRAMS_ENV, "off")
    assert programs.enable_program_store() is None and programs.program_store() is None
    monkeypatch.delenv(programs.PROGRAMS_ENV)
    monkeypatch.setenv(CACHE_ENV, "off")
    assert programs.enable_program_store() is None and programs.program_store() is None


def test_a_program_that_fails_raises_as_plain_jit_does_and_stores_nothing(tmp_path):
    from t2lm_jax.errors import T2LMError

    with store_in(tmp_path) as store:
        with pytest.raises(T2LMError, match="features must be"):
            programs.call("test.joints", features_to_joints, (FEATURES[:, :100], 22, None), static_argnums=(1, 2))
        assert store.exported == 0
    assert _entries(tmp_path) == []
