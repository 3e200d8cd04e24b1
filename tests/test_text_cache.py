"""The on-disk text-embedding cache: hits from disk, keys, invalidation by weights hash, atomic shards."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest

from t2lm_jax.errors import T2LMError
from t2lm_jax.text import CachedTextBackbone, EmbeddingCache, MiniLMEncoder, TextBackbone, text_key
import t2lm_jax.text.cache as cache_module


class CountingBackbone:
    """Deterministic fake: the vector of a text is a function of (name, weights hash, text)."""

    def __init__(self, name="fake", weights_hash="a" * 64, dim=8, fail=False):
        self.name, self.weights_hash, self.dim, self.fail = name, weights_hash, dim, fail
        self.calls: list[list[str]] = []

    def embed(self, texts, batch_size=64):
        self.calls.append(list(texts))
        if self.fail:
            raise RuntimeError("backbone exploded")
        rows = []
        for text in texts:
            seed = int.from_bytes(hashlib.sha256(f"{self.name}|{self.weights_hash}|{text}".encode()).digest()[:8])
            rows.append(np.random.default_rng(seed).standard_normal(self.dim))
        return np.asarray(rows, np.float32).reshape(len(texts), self.dim)


def _all_files(root):
    return sorted(p.relative_to(root).as_posix() for p in root.rglob("*") if p.is_file())


def test_second_call_reads_from_disk(tmp_path):
    backbone = CountingBackbone()
    texts = ["walk", "run", "sit down", "walk"]
    first = EmbeddingCache(tmp_path).embed(backbone, texts)
    assert backbone.calls == [["walk", "run", "sit down"]]  # duplicates computed once
    second = EmbeddingCache(tmp_path).embed(backbone, texts)  # a fresh object: only the disk is shared
    assert len(backbone.calls) == 1
    np.testing.assert_array_equal(first, second)
    np.testing.assert_array_equal(first, backbone.embed(texts))


def test_only_missing_texts_are_computed(tmp_path):
    backbone = CountingBackbone()
    cache = EmbeddingCache(tmp_path)
    cache.embed(backbone, ["a", "b"])
    out = EmbeddingCache(tmp_path).embed(backbone, ["b", "c", "a", "d"])
    assert backbone.calls[-1] == ["c", "d"]
    np.testing.assert_array_equal(out, backbone.embed(["b", "c", "a", "d"]))
    assert cache.embed(backbone, []).shape == (0, 8)


def test_keys_differ_by_backbone_and_text(tmp_path):
    one, other = CountingBackbone(name="one"), CountingBackbone(name="other")
    cache = EmbeddingCache(tmp_path)
    a = cache.embed(one, ["walk"])
    b = cache.embed(other, ["walk"])
    assert len(one.calls) == 1 and len(other.calls) == 1
    assert not np.allclose(a, b)
    np.testing.assert_array_equal(EmbeddingCache(tmp_path).embed(other, ["walk"]), b)
    assert text_key("one", "h", "walk") != text_key("other", "h", "walk")
    assert text_key("one", "h", "walk") != text_key("one", "h", "walk ")
    assert text_key("one", "h", "walk") != text_key("one", "g", "walk")


def test_invalidated_when_weights_hash_differs(tmp_path):
    old = CountingBackbone(weights_hash="1" * 64)
    EmbeddingCache(tmp_path).embed(old, ["walk", "run"])
    new = CountingBackbone(weights_hash="2" * 64)
    out = EmbeddingCache(tmp_path).embed(new, ["walk", "run"])
    assert new.calls == [["walk", "run"]]
    np.testing.assert_array_equal(out, new.embed(["walk", "run"]))
    assert not np.allclose(out, old.embed(["walk", "run"]))


def test_backbone_failure_leaves_nothing(tmp_path):
    with pytest.raises(RuntimeError, match="exploded"):
        EmbeddingCache(tmp_path).embed(CountingBackbone(fail=True), ["walk"])
    assert _all_files(tmp_path) == []


def test_interrupted_write_leaves_no_partial_file(tmp_path, monkeypatch):
    backbone = CountingBackbone()
    cache = EmbeddingCache(tmp_path)
    cache.embed(backbone, ["walk"])
    before = _all_files(tmp_path)
    real_savez = np.savez

    def broken_savez(handle, **arrays):
        handle.write(b"PK\x03\x04 partial")
        raise OSError("disk full")

    monkeypatch.setattr(cache_module.np, "savez", broken_savez)
    with pytest.warns(RuntimeWarning, match="cannot be written.*disk full.*read-only"):  # the run goes on
        out = cache.embed(backbone, ["run"])
    np.testing.assert_array_equal(out, backbone.embed(["run"]))
    assert _all_files(tmp_path) == before  # no shard, no temporary file
    monkeypatch.setattr(cache_module.np, "savez", real_savez)
    out = EmbeddingCache(tmp_path).embed(backbone, ["walk", "run"])
    np.testing.assert_array_equal(out, backbone.embed(["walk", "run"]))


def test_compact_merges_shards(tmp_path):
    backbone = CountingBackbone()
    cache = EmbeddingCache(tmp_path)
    for text in ["a", "b", "c"]:
        cache.embed(backbone, [text])
    assert cache.num_shards(backbone.name, backbone.weights_hash) == 3
    cache.compact(backbone.name, backbone.weights_hash, backbone.dim)
    assert cache.num_shards(backbone.name, backbone.weights_hash) == 1
    calls = len(backbone.calls)
    out = EmbeddingCache(tmp_path).embed(backbone, ["c", "a", "b"])
    assert len(backbone.calls) == calls
    np.testing.assert_array_equal(out, backbone.embed(["c", "a", "b"]))


def test_bad_shard_is_dropped_and_bad_backbone_output_raises(tmp_path):
    backbone = CountingBackbone()
    cache = EmbeddingCache(tmp_path)
    first = cache.embed(backbone, ["walk"])
    folder = cache.folder(backbone.name, backbone.weights_hash)
    np.savez(folder / "shard-bad.npz", keys=np.array(["x" * 64]), embeddings=np.zeros((1, 3), np.float32))
    with pytest.warns(RuntimeWarning, match="shard-bad.npz"):  # a damaged shard: removed, not fatal
        again = EmbeddingCache(tmp_path).embed(backbone, ["walk"])
    np.testing.assert_array_equal(first, again)
    assert not (folder / "shard-bad.npz").exists()

    class NaNBackbone(CountingBackbone):
        def embed(self, texts, batch_size=64):
            return np.full((len(texts), self.dim), np.nan, np.float32)

    with pytest.raises(T2LMError, match="non-finite"):
        EmbeddingCache(tmp_path).embed(NaNBackbone(name="nan"), ["walk"])
    with pytest.raises(T2LMError, match="list of strings"):
        cache.embed(backbone, "walk")


def test_cached_minilm_reads_from_disk(tmp_path):
    encoder = MiniLMEncoder()
    cached = CachedTextBackbone(encoder, tmp_path)
    assert isinstance(cached, TextBackbone) and cached.dim == 384 and cached.max_length == 256
    texts = ["a person walks forward", "a person jumps", "a person walks forward"]
    first = cached.embed(texts)
    calls = encoder.model_calls
    second = CachedTextBackbone(encoder, tmp_path).embed(texts)
    assert encoder.model_calls == calls
    np.testing.assert_array_equal(first, second)
    assert np.max(np.abs(first - encoder.embed(texts))) < 1e-6
    folder = EmbeddingCache(tmp_path).folder(encoder.name, encoder.weights_hash)
    assert folder.is_dir() and encoder.weights_hash[:16] in str(folder)


# ----------------------------------------------------------------------------------------------------------
# the cache heals: a damaged file is one warning line naming it, the result is the clean one, the next run is quiet


def _damage_file(path, how, backbone):
    """Damages one file of a cache folder: random bytes, cut short, an array / description of the wrong shape,
    or one of another backbone."""
    data = path.read_bytes()
    if how == "random bytes":
        path.write_bytes(np.random.default_rng(len(data)).bytes(max(len(data), 64)))
    elif how == "truncated":
        path.write_bytes(data[: len(data) // 2])
    elif how == "wrong shape" and path.suffix == ".npz":
        with np.load(path) as stored:
            keys = stored["keys"]
        np.savez(path, keys=keys, embeddings=np.zeros((len(keys), backbone.dim + 1), np.float32))
    elif how == "wrong shape":  # backbone.json: the right values in a list, not an object
        path.write_text(json.dumps([backbone.name, backbone.weights_hash, backbone.dim]))
    elif how == "wrong backbone" and path.suffix == ".npz":  # a shard of a 3-d backbone copied in
        other = CountingBackbone(name="other", dim=3)
        keys = np.array([text_key(other.name, other.weights_hash, "walk")], dtype="<U64")
        np.savez(path, keys=keys, embeddings=other.embed(["walk"]))
    elif how == "wrong backbone":
        path.write_text(json.dumps({"name": "other", "weights_hash": "b" * 64, "dim": backbone.dim}))
    else:
        raise ValueError(how)


DAMAGES = ["random bytes", "truncated", "wrong shape", "wrong backbone"]


@pytest.mark.parametrize("target", ["shard", "backbone.json"])
@pytest.mark.parametrize("how", DAMAGES)
def test_a_damaged_cache_file_is_one_warning_line_and_heals(tmp_path, target, how):
    from test_cache_healing import printed_warnings

    backbone = CountingBackbone()
    texts = ["walk", "run", "sit down"]
    clean = EmbeddingCache(tmp_path).embed(backbone, texts)
    folder = EmbeddingCache(tmp_path).folder(backbone.name, backbone.weights_hash)
    path = next(folder.glob("shard-*.npz")) if target == "shard" else folder / "backbone.json"
    _damage_file(path, how, backbone)
    with printed_warnings() as lines:
        again = EmbeddingCache(tmp_path).embed(backbone, texts)
    np.testing.assert_array_equal(again, clean)
    assert len(lines) == 1 and str(path) in lines[0] and "damaged" in lines[0], lines
    calls = len(backbone.calls)
    with printed_warnings() as lines:  # healed: a fresh cache reads everything from disk, silently
        healed = EmbeddingCache(tmp_path).embed(backbone, texts)
    assert lines == [] and len(backbone.calls) == calls
    np.testing.assert_array_equal(healed, clean)
    info = json.loads((folder / "backbone.json").read_text())
    assert info == {"name": backbone.name, "weights_hash": backbone.weights_hash, "dim": backbone.dim}


def test_every_file_damaged_is_still_one_warning_line(tmp_path):
    from test_cache_healing import printed_warnings

    backbone = CountingBackbone()
    cache = EmbeddingCache(tmp_path)
    clean = [cache.embed(backbone, [text]) for text in ("walk", "run", "jump", "sit", "wave")]  # 5 shards
    folder = cache.folder(backbone.name, backbone.weights_hash)
    files = sorted(p for p in folder.iterdir() if p.is_file())
    assert len(files) == 6
    for path in files:
        _damage_file(path, "random bytes", backbone)
    with printed_warnings() as lines:
        again = [EmbeddingCache(tmp_path).embed(backbone, [text]) for text in ("walk", "run", "jump", "sit", "wave")]
    np.testing.assert_array_equal(np.concatenate(again), np.concatenate(clean))
    assert len(lines) == 1 and "6 damaged files" in lines[0] and str(folder) in lines[0], lines
    with printed_warnings() as lines:
        EmbeddingCache(tmp_path).embed(backbone, ["walk", "wave"])
    assert lines == []


def test_a_folder_that_cannot_be_written_is_used_read_only(tmp_path):
    from test_cache_healing import printed_warnings

    (tmp_path / "file").write_text("not a folder")
    backbone = CountingBackbone()
    cache = EmbeddingCache(tmp_path / "file" / "cache")  # no folder can be made below a file
    with printed_warnings() as lines:
        first = cache.embed(backbone, ["walk", "run"])
        second = cache.embed(backbone, ["run", "jump"])
    np.testing.assert_array_equal(first, backbone.embed(["walk", "run"]))
    np.testing.assert_array_equal(second, backbone.embed(["run", "jump"]))
    assert len(lines) == 1 and "cannot be written" in lines[0] and "read-only" in lines[0], lines
    assert str(tmp_path / "file" / "cache") in lines[0]
    assert backbone.calls[:2] == [["walk", "run"], ["jump"]]  # still reused within the process
