"""Sentence embeddings cached on disk, keyed by backbone name + weights hash + text.

Layout: ``ROOT/<backbone name>/<weights hash[:16]>/`` holds ``backbone.json`` (name, full weights hash, dim)
and shards ``shard-<uuid>.npz``, each with ``keys`` (hex SHA-256 of ``name \\0 weights_hash \\0 text``,
``<U64[n]``) and ``embeddings`` (float32 ``[n, dim]``). Each shard is written to a temporary file in the same
folder and renamed into place (``t2lm_jax.files.atomic_write``), so a reader never sees a partial shard and an
interrupted write leaves nothing behind. Different weights hashes live in different folders: embeddings made
with other weights are never read. ``compact`` merges a folder's shards into one.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import uuid
import warnings
from pathlib import Path
from typing import Protocol, Sequence, runtime_checkable

import numpy as np

from t2lm_jax.errors import T2LMError, first_line
from t2lm_jax.files import atomic_write

__all__ = [
    "TextBackbone",
    "EmbeddingCache",
    "CachedTextBackbone",
    "default_cache_dir",
    "text_key",
    "CACHE_ENV",
]

CACHE_ENV = "T2LM_TEXT_CACHE"
_SHARD_GLOB = "shard-*.npz"
_INFO_FILE = "backbone.json"


@runtime_checkable
class TextBackbone(Protocol):
    """What the cache needs from a frozen text encoder."""

    name: str
    dim: int

    @property
    def weights_hash(self) -> str: ...

    def embed(self, texts: Sequence[str], batch_size: int = 64) -> np.ndarray: ...


def default_cache_dir() -> Path:
    """``$T2LM_TEXT_CACHE``, else ``$XDG_CACHE_HOME/t2lm_jax/text_embeddings`` (``~/.cache`` by default)."""
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV])
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "t2lm_jax" / "text_embeddings"


def text_key(backbone_name: str, weights_hash: str, text: str) -> str:
    """Hex SHA-256 identifying one text's embedding under one backbone and weights."""
    payload = "\0".join((backbone_name, weights_hash, text)).encode("utf-8", "surrogatepass")
    return hashlib.sha256(payload).hexdigest()


def _safe_name(name: str) -> str:
    cleaned = re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("._")
    return cleaned or "backbone"


class _Folder:
    """The in-memory index of one backbone folder: key → embedding row, refreshed from new shards."""

    def __init__(self, path: Path, dim: int):
        self.path = path
        self.dim = dim
        self.vectors: dict[str, np.ndarray] = {}
        self.shards: set[str] = set()

    def refresh(self) -> None:
        if not self.path.is_dir():
            return
        for shard in sorted(self.path.glob(_SHARD_GLOB)):
            if shard.name in self.shards:
                continue
            try:
                with np.load(shard, allow_pickle=False) as data:
                    keys, embeddings = data["keys"], data["embeddings"]
                problem = None
                if embeddings.ndim != 2 or embeddings.shape != (len(keys), self.dim):
                    problem = f"embeddings of shape {embeddings.shape}, expected ({len(keys)}, {self.dim})"
                elif not np.all(np.isfinite(embeddings)):
                    problem = "non-finite embeddings"
            except FileNotFoundError:  # compacted away by another process meanwhile
                continue
            except Exception as error:  # noqa: BLE001 - zip, pickle-free npy and key errors of a damaged file
                problem = f"unreadable: {first_line(error, limit=None)}"
            if problem is not None:
                # Derived data: drop the shard; its texts are embedded again when next needed.
                warnings.warn(f"text-embedding cache shard {shard} is damaged ({problem}); removed it, its "
                              f"embeddings will be computed again", RuntimeWarning, stacklevel=2)
                shard.unlink(missing_ok=True)
                continue
            for key, vector in zip(keys.tolist(), embeddings):
                self.vectors[key] = vector
            self.shards.add(shard.name)


class EmbeddingCache:
    """On-disk store of sentence embeddings under ``root`` (default ``default_cache_dir()``)."""

    def __init__(self, root: str | os.PathLike | None = None):
        self.root = Path(root) if root is not None else default_cache_dir()
        self._folders: dict[tuple[str, str], _Folder] = {}

    def folder(self, backbone_name: str, weights_hash: str) -> Path:
        """The folder holding one backbone's embeddings for one weights hash."""
        if not weights_hash:
            raise T2LMError(f"backbone {backbone_name!r} has an empty weights hash")
        return self.root / _safe_name(backbone_name) / _safe_name(weights_hash)[:16]

    def _index(self, backbone_name: str, weights_hash: str, dim: int) -> _Folder:
        key = (backbone_name, weights_hash)
        index = self._folders.get(key)
        if index is None:
            path = self.folder(backbone_name, weights_hash)
            info_path = path / _INFO_FILE
            if info_path.is_file():
                info = json.loads(info_path.read_text())
                if info.get("weights_hash") != weights_hash or info.get("name") != backbone_name:
                    raise T2LMError(
                        f"text-embedding cache folder {path} belongs to {info.get('name')!r} with weights "
                        f"{info.get('weights_hash')!r}, not {backbone_name!r} with {weights_hash!r}; delete it"
                    )
                if int(info.get("dim", dim)) != dim:
                    raise T2LMError(f"text-embedding cache folder {path} holds {info['dim']}-d vectors, not {dim}-d")
            index = self._folders[key] = _Folder(path, dim)
        index.refresh()
        return index

    def lookup(
        self, backbone_name: str, weights_hash: str, dim: int, texts: Sequence[str]
    ) -> tuple[np.ndarray, list[int]]:
        """``(embeddings float32[N, dim], indices of texts not cached)``; rows of missing texts are zero."""
        index = self._index(backbone_name, weights_hash, dim)
        out = np.zeros((len(texts), dim), np.float32)
        missing = []
        for row, text in enumerate(texts):
            vector = index.vectors.get(text_key(backbone_name, weights_hash, text))
            if vector is None:
                missing.append(row)
            else:
                out[row] = vector
        return out, missing

    def put(self, backbone_name: str, weights_hash: str, texts: Sequence[str], embeddings: np.ndarray) -> None:
        """Stores ``embeddings[N, dim]`` of ``texts`` as one new shard (atomically)."""
        embeddings = np.asarray(embeddings, np.float32)
        if embeddings.ndim != 2 or embeddings.shape[0] != len(texts):
            raise T2LMError(f"embeddings of shape {embeddings.shape} do not match {len(texts)} texts")
        if not np.all(np.isfinite(embeddings)):
            raise T2LMError(f"backbone {backbone_name!r} produced non-finite embeddings; not caching them")
        if not len(texts):
            return
        dim = embeddings.shape[1]
        index = self._index(backbone_name, weights_hash, dim)
        index.path.mkdir(parents=True, exist_ok=True)
        info_path = index.path / _INFO_FILE
        if not info_path.is_file():
            info = {"name": backbone_name, "weights_hash": weights_hash, "dim": dim}
            with atomic_write(info_path, fsync=True) as stream:
                stream.write((json.dumps(info, indent=2) + "\n").encode())
        keys = np.array([text_key(backbone_name, weights_hash, text) for text in texts], dtype="<U64")
        self._write_shard(index, keys, embeddings)

    def _write_shard(self, index: _Folder, keys: np.ndarray, embeddings: np.ndarray) -> Path:
        shard = index.path / f"shard-{uuid.uuid4().hex}.npz"
        with atomic_write(shard, fsync=True) as stream:
            np.savez(stream, keys=keys, embeddings=embeddings)
        index.shards.add(shard.name)
        for key, vector in zip(keys.tolist(), embeddings):
            index.vectors[key] = vector
        return shard

    def compact(self, backbone_name: str, weights_hash: str, dim: int) -> None:
        """Merges the folder's shards into one (the new shard is in place before the old ones go)."""
        index = self._index(backbone_name, weights_hash, dim)
        old = sorted(index.path.glob(_SHARD_GLOB)) if index.path.is_dir() else []
        if len(old) < 2:
            return
        keys = np.array(list(index.vectors), dtype="<U64")
        embeddings = np.stack([index.vectors[key] for key in keys.tolist()]).astype(np.float32)
        self._write_shard(index, keys, embeddings)
        for shard in old:
            shard.unlink(missing_ok=True)
            index.shards.discard(shard.name)

    def num_shards(self, backbone_name: str, weights_hash: str) -> int:
        path = self.folder(backbone_name, weights_hash)
        return len(list(path.glob(_SHARD_GLOB))) if path.is_dir() else 0

    def embed(self, backbone: TextBackbone, texts: Sequence[str], batch_size: int = 64) -> np.ndarray:
        """``backbone.embed(texts)``, reading cached rows and computing (then storing) only the others."""
        if isinstance(texts, str) or not all(isinstance(text, str) for text in texts):
            raise T2LMError("texts must be a list of strings")
        texts = list(texts)
        name, weights_hash, dim = backbone.name, backbone.weights_hash, int(backbone.dim)
        out, missing = self.lookup(name, weights_hash, dim, texts)
        if missing:
            unique = list(dict.fromkeys(texts[row] for row in missing))
            computed = np.asarray(backbone.embed(unique, batch_size=batch_size), np.float32)
            if computed.shape != (len(unique), dim):
                raise T2LMError(
                    f"backbone {name!r} returned embeddings of shape {computed.shape}, expected {(len(unique), dim)}"
                )
            self.put(name, weights_hash, unique, computed)
            position = {text: row for row, text in enumerate(unique)}
            for row in missing:
                out[row] = computed[position[texts[row]]]
        return out


class CachedTextBackbone:
    """A backbone whose ``embed`` goes through an ``EmbeddingCache``; other attributes are the backbone's."""

    def __init__(self, backbone: TextBackbone, cache: EmbeddingCache | str | os.PathLike | None = None):
        self.backbone = backbone
        self.cache = cache if isinstance(cache, EmbeddingCache) else EmbeddingCache(cache)

    @property
    def name(self) -> str:
        return self.backbone.name

    @property
    def dim(self) -> int:
        return self.backbone.dim

    @property
    def weights_hash(self) -> str:
        return self.backbone.weights_hash

    def embed(self, texts: Sequence[str], batch_size: int = 64) -> np.ndarray:
        return self.cache.embed(self.backbone, texts, batch_size=batch_size)

    def __getattr__(self, attribute):
        if attribute == "backbone":
            raise AttributeError(attribute)
        return getattr(self.backbone, attribute)
