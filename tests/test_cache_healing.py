"""Every cache the project keeps on disk heals: an entry that cannot be read (random bytes, a truncated file, an
array of the wrong shape, an entry of another backbone or key) is treated as missing, with one warning line on
stderr naming the file; the result equals the clean one, and the next run reads the rebuilt entry silently.

Here: the precomputed code sets of a text-to-code workdir (t2lm_jax/data/codes.py), the evaluator's word vectors
(t2lm_jax/evaluator/training.py `cached_word_vectors`), the model folder's optional quality reference (derived data
that needs the training data to rebuild: a damaged one is treated as absent with one warning line saying how to
rebuild it, t2lm_jax/models/bundle.py `read_quality_reference`), and `t2lm generate` end to end over a text
cache whose every file is random bytes. The text-embedding cache and JAX's compilation cache have their own
files (tests/test_text_cache.py, tests/test_compilation_cache.py)."""

from __future__ import annotations

import contextlib
import json
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest

from t2lm_jax.errors import T2LMError

DAMAGES = ["random bytes", "truncated", "wrong shape", "wrong key"]


@contextlib.contextmanager
def printed_warnings():
    """The lines Python would print on stderr for the warnings raised inside (its default filters, so
    DeprecationWarnings of libraries are not shown; `warnings.formatwarning`, source line included), in a list
    filled on exit."""
    lines: list[str] = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.resetwarnings()
        warnings.simplefilter("default")
        for category in (DeprecationWarning, PendingDeprecationWarning, ImportWarning, ResourceWarning):
            warnings.simplefilter("ignore", category)
        yield lines
    for record in caught:
        text = warnings.formatwarning(record.message, record.category, record.filename, record.lineno, record.line)
        lines.extend(text.splitlines())


def _random_bytes(path: Path) -> None:
    size = path.stat().st_size
    path.write_bytes(np.random.default_rng(size).bytes(max(size, 64)))


def _truncate(path: Path) -> None:
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])


# ----------------------------------------------------------------------------------------------------------
# code sets (codes_train.npz / codes_val.npz of a text-to-code workdir)


class _Encoder:
    """A deterministic stand-in for a VQ-VAE encoder: codes from the window's mean features."""

    frames_per_code, num_books = 4, 2

    def __init__(self, dim: int):
        self.mean = np.zeros(dim, np.float32)
        self.std = np.ones(dim, np.float32)
        self.calls = 0

    def encode(self, normalized):
        self.calls += 1
        steps = normalized.reshape(normalized.shape[0], -1, self.frames_per_code, normalized.shape[2]).mean((2, 3))
        return np.stack([np.floor(steps * 7) % 16, np.floor(steps * 13) % 16], -1).astype(np.int32)


def _embed(texts):
    return np.array([[len(text), text.count(" "), 1.0] for text in texts], np.float32), None, None


@pytest.fixture
def code_dataset(tmp_path):
    from t2lm_jax.data import humanml3d as hml

    rng = np.random.default_rng(0)
    motions = {f"m{i}": (rng.normal(size=(length, 263)).astype(np.float32), None,
                         [f"a person walks {i}#a/DET person/NOUN walk/VERB#0.0#0.0"])
               for i, length in enumerate([40, 52, 64])}
    root = tmp_path / "data"
    hml.write_folder(root, motions, {"train": list(motions)},
                     mean_std=(np.zeros(263, np.float32), np.ones(263, np.float32)))
    return hml.HumanML3DDataset(root, "train", normalize=False)


def _code_set(path, dataset, encoder, sources=None):
    from t2lm_jax.data.codes import cached_code_set

    return cached_code_set(path, dataset, encoder, _embed, sources or {"vqvae": "toy"}, (0, 2), True, 64,
                           progress=False)


def _damage_code_set(path: Path, how: str) -> None:
    if how == "random bytes":
        _random_bytes(path)
    elif how == "truncated":
        _truncate(path)
    elif how == "wrong shape":  # a valid .npz whose codes lost their code-book axis
        with np.load(path) as stored:
            arrays = {name: stored[name] for name in stored.files}
        arrays["codes"] = arrays["codes"][..., 0]
        np.savez(path, **arrays)
    elif how == "wrong key":  # the set of other sources (another VQ-VAE): meta differs, so it is rebuilt
        with np.load(path) as stored:
            arrays = {name: stored[name] for name in stored.files}
        meta = json.loads(str(arrays["meta"]))
        arrays["meta"] = np.array(json.dumps(dict(meta, vqvae="another"), sort_keys=True))
        arrays["codes"] = np.zeros_like(arrays["codes"])
        np.savez(path, **arrays)
    else:
        raise ValueError(how)


def _assert_same_code_set(a, b):
    for name in ("codes", "lengths", "item_variant", "item_text", "text_emb"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.texts == b.texts and a.meta == b.meta


@pytest.mark.parametrize("how", DAMAGES)
def test_a_damaged_code_set_is_rebuilt(tmp_path, code_dataset, how):
    path = tmp_path / "work" / "codes_train.npz"
    clean = _code_set(path, code_dataset, _Encoder(263))
    _damage_code_set(path, how)
    encoder = _Encoder(263)
    with printed_warnings() as lines:
        again = _code_set(path, code_dataset, encoder)
    _assert_same_code_set(again, clean)
    assert encoder.calls > 0  # computed again
    if how == "wrong key":  # not damaged: made from other sources, recomputed without a warning
        assert lines == []
    else:
        assert len(lines) == 1 and str(path) in lines[0] and "computing it again" in lines[0], lines
    healed_encoder = _Encoder(263)
    with printed_warnings() as lines:
        healed = _code_set(path, code_dataset, healed_encoder)
    assert lines == [] and healed_encoder.calls == 0  # read from the rewritten file
    _assert_same_code_set(healed, clean)


@pytest.mark.parametrize("how", ["random bytes", "truncated", "wrong shape"])
def test_loading_a_damaged_code_set_is_one_line_naming_it(tmp_path, code_dataset, how):
    from t2lm_jax.data.codes import CodeSet

    path = tmp_path / "codes_train.npz"
    _code_set(path, code_dataset, _Encoder(263))
    _damage_code_set(path, how)
    with pytest.raises(T2LMError) as caught:
        CodeSet.load(path)
    assert f"code set {path} cannot be read" in str(caught.value) and "\n" not in str(caught.value)


# ----------------------------------------------------------------------------------------------------------
# the evaluator's word vectors (WORKDIR/word_vectors/)

VOCABULARY = ["sos", "eos", "unk", "a", "person", "walks", "forward"]


def _official_folder(folder: Path) -> Path:
    import pickle

    folder.mkdir(parents=True)
    vectors = np.arange(len(VOCABULARY) * 4, dtype=np.float32).reshape(len(VOCABULARY), 4)
    np.save(folder / "our_vab_data.npy", vectors)
    (folder / "our_vab_words.pkl").write_bytes(pickle.dumps(VOCABULARY, protocol=3))
    (folder / "our_vab_idx.pkl").write_bytes(pickle.dumps({w: i for i, w in enumerate(VOCABULARY)}, protocol=3))
    return folder


def _words_config(tmp_path):
    import ml_collections

    return ml_collections.ConfigDict({"words": {"source": str(_official_folder(tmp_path / "glove"))},
                                      "data": {"root": str(tmp_path / "data"), "train_split": "train"}})


def _damage_words(folder: Path, target: str, how: str) -> Path:
    path = folder / target
    if how == "random bytes":
        _random_bytes(path)
    elif how == "truncated":
        _truncate(path)
    elif how == "wrong shape" and target == "vectors.npy":
        np.save(path, np.zeros((len(VOCABULARY), 5), np.float32))  # 5-d vectors where 4-d are recorded
    elif how == "wrong shape" and target == "words.json":
        path.write_text(json.dumps({"words": VOCABULARY}))  # an object, not a list of words
    elif how == "wrong shape":
        path.write_text(json.dumps(list(json.loads(path.read_text()).items())))  # a list, not the record
    elif how == "wrong key":  # a record of another source: rebuilt (no warning: not damaged)
        record = json.loads(path.read_text())
        path.write_text(json.dumps(dict(record, source="/elsewhere")))
    else:
        raise ValueError(how)
    return path


@pytest.mark.parametrize("target,how", [(target, how) for target in ("vectors.npy", "words.json", "source.json")
                                         for how in DAMAGES if how != "wrong key" or target == "source.json"])
def test_damaged_word_vectors_are_rebuilt(tmp_path, target, how):
    """Each file of the word-vector cache damaged each way (a record's key lives in source.json only)."""
    from t2lm_jax.evaluator.training import cached_word_vectors

    config = _words_config(tmp_path)
    workdir = tmp_path / "work"
    clean, record = cached_word_vectors(workdir, config, None)
    path = _damage_words(workdir / "word_vectors", target, how)
    with printed_warnings() as lines:
        again, again_record = cached_word_vectors(workdir, config, None)
    assert again.word_to_row == clean.word_to_row and again_record == record
    np.testing.assert_array_equal(again.vectors, clean.vectors)
    if how == "wrong key":
        assert lines == []
    else:
        assert len(lines) == 1 and str(path) in lines[0] and "rebuilding the word vectors" in lines[0], lines
    with printed_warnings() as lines:
        healed, _ = cached_word_vectors(workdir, config, None)
    assert lines == []
    np.testing.assert_array_equal(healed.vectors, clean.vectors)


def test_word_vectors_with_every_file_damaged_are_rebuilt(tmp_path):
    from t2lm_jax.evaluator.training import cached_word_vectors

    config = _words_config(tmp_path)
    workdir = tmp_path / "work"
    clean, _ = cached_word_vectors(workdir, config, None)
    folder = workdir / "word_vectors"
    for path in folder.iterdir():  # the manifest of the folder too
        _random_bytes(path)
    with printed_warnings() as lines:
        again, _ = cached_word_vectors(workdir, config, None)
    np.testing.assert_array_equal(again.vectors, clean.vectors)
    assert len(lines) == 1 and str(folder / "source.json") in lines[0], lines
    with printed_warnings() as lines:
        cached_word_vectors(workdir, config, None)
    assert lines == []


# ----------------------------------------------------------------------------------------------------------
# the model folder's quality reference: optional; a damaged one is treated as absent, with one line


def _model_copy(tmp_path) -> Path:
    from t2lm_jax.generate import DEMO_MODEL_DIR

    folder = tmp_path / "model"
    shutil.copytree(DEMO_MODEL_DIR, folder)
    return folder


@pytest.mark.parametrize("how", ["random bytes", "truncated", "wrong shape", "not finite", "a list"])
def test_a_damaged_quality_reference_is_one_line_naming_it(tmp_path, how):
    from t2lm_jax.models.bundle import QUALITY_FILE, read_quality_reference

    folder = _model_copy(tmp_path)
    path = folder / QUALITY_FILE
    clean = read_quality_reference(folder)
    assert clean is not None
    if how == "random bytes":
        _random_bytes(path)
    elif how == "truncated":
        _truncate(path)
    elif how == "wrong shape":  # a measure whose level is a list
        path.write_text(json.dumps({name: {"p99": [1.0]} if isinstance(value, dict) else value
                                    for name, value in clean.items()}))
    elif how == "not finite":
        path.write_text(json.dumps({name: dict(value, p99=float("nan")) if isinstance(value, dict) else value
                                    for name, value in clean.items()}))
    else:
        path.write_text("[]")
    with printed_warnings() as lines:
        assert read_quality_reference(folder) is None
    assert len(lines) == 1 and str(path) in lines[0] and "experiments/quality_reference.py" in lines[0], lines
    path.unlink()  # absent: the model goes without boundary flags, silently
    with printed_warnings() as lines:
        assert read_quality_reference(folder) is None
    assert lines == []


def test_generate_with_a_damaged_quality_reference_goes_on_with_one_line(tmp_path):
    """The motion is made (equal to the one of the intact folder), one warning line names the file, and the
    boundaries are reported without the data's levels; the model folder is left as it is."""
    import io

    from fuzzing import tree_digest

    from t2lm_jax import cli
    from t2lm_jax.models.bundle import QUALITY_FILE

    folder = _model_copy(tmp_path)
    argv = ["t2lm", "generate", f"--model={folder}", "--text=a person walks forward.", "--length=40",
            "--text=a person jumps.", "--length=40", "--formats=npy"]
    with contextlib.redirect_stdout(io.StringIO()):
        assert cli.main([*argv, f"--out={tmp_path / 'clean'}"]) == 0
    _random_bytes(folder / QUALITY_FILE)
    before = tree_digest([folder])
    stderr, stdout = io.StringIO(), io.StringIO()
    with printed_warnings() as lines, contextlib.redirect_stderr(stderr), contextlib.redirect_stdout(stdout):
        code = cli.main([*argv, f"--out={tmp_path / 'out'}"])
    assert code == 0, stderr.getvalue()
    assert "Traceback" not in stderr.getvalue()
    assert len(lines) == 1 and str(folder / QUALITY_FILE) in lines[0], lines
    assert tree_digest([folder]) == before
    np.testing.assert_array_equal(np.load(tmp_path / "out" / "joints.npy"), np.load(tmp_path / "clean" / "joints.npy"))
    assert "within the data" not in stdout.getvalue() and "data ≤" not in stdout.getvalue(), stdout.getvalue()


# ----------------------------------------------------------------------------------------------------------
# end to end: `t2lm generate` over a text cache whose every file is random bytes


def _generate(out: Path) -> tuple[int, str, list[str]]:
    import io

    from t2lm_jax import cli
    from t2lm_jax import generate

    generate._text_backbone.cache_clear()  # a fresh backbone and cache, as in a new process
    stderr = io.StringIO()
    with printed_warnings() as lines, contextlib.redirect_stderr(stderr), contextlib.redirect_stdout(io.StringIO()):
        code = cli.main(["t2lm", "generate", "--text=a person walks forward.", "--length=40", "--text=then jumps.",
                         "--length=36", "--formats=npy", "--seed=3", f"--out={out}"])
    return code, stderr.getvalue(), lines


def test_generate_heals_a_text_cache_of_random_bytes(tmp_path, monkeypatch):
    from t2lm_jax import generate

    cache = tmp_path / "text_cache"
    monkeypatch.setenv("T2LM_TEXT_CACHE", str(cache))
    try:
        code, err, lines = _generate(tmp_path / "clean")
        assert code == 0 and lines == [] and "Traceback" not in err, (err, lines)
        files = sorted(p for p in cache.rglob("*") if p.is_file())
        assert any(p.name == "backbone.json" for p in files) and any(p.suffix == ".npz" for p in files)
        for path in files:
            _random_bytes(path)
        code, err, lines = _generate(tmp_path / "first")
        assert code == 0 and "Traceback" not in err, err
        assert len(lines) == 1 and "damaged" in lines[0], lines
        assert all(str(path) in lines[0] or path.name in lines[0] for path in files), (files, lines)
        code, err, lines = _generate(tmp_path / "second")
        assert code == 0 and lines == [] and "Traceback" not in err, (err, lines)  # healed
    finally:
        generate._text_backbone.cache_clear()
    for name in ("joints.npy", "features.npy"):
        clean = np.load(tmp_path / "clean" / name)
        np.testing.assert_array_equal(np.load(tmp_path / "first" / name), clean)
        np.testing.assert_array_equal(np.load(tmp_path / "second" / name), clean)
