"""Sentence embeddings cached on disk, keyed by backbone name + weights hash + text.

Layout: ``ROOT/<backbone name>/<weights hash[:16]>/`` holds ``backbone.json`` (name, full weights hash, dim)
and shards ``shard-<uuid>.npz``, each with ``keys`` (hex SHA-256 of ``name \\0 weights_hash \\0 text``,
``<U64[n]``) and ``embeddings`` (float32 ``[n, dim]``). Each shard is written to a temporary file in the same
folder and renamed into place (``t2lm_jax.files.atomic_write``), so a reader never sees a partial shard and an
interrupted write leaves nothing behind. Different weights hashes live in different folders: embeddings made
with other weights are never read. ``compact`` merges a folder's shards into one.

The cache heals: a shard that cannot be read (random bytes, cut short, arrays of the wrong shape or type) or a
``backbone.json`` that cannot be read or describes another backbone is removed (a foreign folder's shards with
it), with one warning line (a RuntimeWarning) naming the file, or the files when a folder has several; what it
held is computed again and stored anew (``backbone.json`` is written again at once). A cache folder that cannot
be written is used read-only from then on (one warning line).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import uuid
from pathlib import Path
from typing import Protocol, Sequence, runtime_checkable

import numpy as np

from t2lm_jax.errors import T2LMError, first_line, warn_line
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


def _warn(message: str) -> None:
    """`message` as a RuntimeWarning of one line (no source line printed under it: the message names the file)."""
    warn_line(message, __name__)


def _remove(path: Path) -> bool:
    """Removes `path`; False when it cannot be (a read-only folder)."""
    try:
        path.unlink(missing_ok=True)
    except OSError:
        return False
    return True


def _report(folder: Path, damaged: list[tuple[Path, str, bool]]) -> None:
    """One warning line for the damaged files of one folder: [(file, what is wrong with it, removed)]."""
    if not damaged:
        return
    removed = all(gone for *_, gone in damaged)
    if len(damaged) == 1:
        (path, problem, _), = damaged
        _warn(f"text-embedding cache file {path} is damaged ({problem}); {'removed it' if removed else 'skipped it'}"
              f", its embeddings will be computed again")
        return
    shown = "; ".join(f"{path.name}: {problem}" for path, problem, _ in damaged[:3])
    more = f"; and {len(damaged) - 3} more" if len(damaged) > 3 else ""
    _warn(f"text-embedding cache folder {folder} has {len(damaged)} damaged files ({shown}{more}); "
          f"{'removed them' if removed else 'skipped them'}, their embeddings will be computed again")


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

    def refresh(self) -> list[tuple[Path, str, bool]]:
        """Reads the shards not read yet; returns the damaged ones [(shard, what is wrong, removed)]: derived
        data, removed (when the folder allows), their texts embedded again when next needed."""
        damaged = []
        if not self.path.is_dir():
            return damaged
        for shard in sorted(self.path.glob(_SHARD_GLOB)):
            if shard.name in self.shards:
                continue
            try:
                with np.load(shard, allow_pickle=False) as data:
                    keys, embeddings = data["keys"], data["embeddings"]
                problem = None
                if keys.ndim != 1 or keys.dtype.kind != "U":
                    problem = f"keys of shape {keys.shape} and dtype {keys.dtype}, expected text [n]"
                elif embeddings.dtype.kind != "f":
                    problem = f"embeddings of dtype {embeddings.dtype}, expected floats"
                elif embeddings.ndim != 2 or embeddings.shape != (len(keys), self.dim):
                    problem = f"embeddings of shape {embeddings.shape}, expected ({len(keys)}, {self.dim})"
                elif not np.all(np.isfinite(embeddings)):
                    problem = "non-finite embeddings"
            except FileNotFoundError:  # compacted away by another process meanwhile
                continue
            except Exception as error:  # noqa: BLE001 - zip, pickle-free npy and key errors of a damaged file
                problem = f"unreadable: {first_line(error, limit=None)}"
            self.shards.add(shard.name)  # read once per process (a damaged one too, when it cannot be removed)
            if problem is not None:
                damaged.append((shard, problem, _remove(shard)))
                continue
            for key, vector in zip(keys.tolist(), embeddings):
                self.vectors[key] = vector
        return damaged


class EmbeddingCache:
    """On-disk store of sentence embeddings under ``root`` (default ``default_cache_dir()``)."""

    def __init__(self, root: str | os.PathLike | None = None):
        self.root = Path(root) if root is not None else default_cache_dir()
        self._folders: dict[tuple[str, str], _Folder] = {}
        self.read_only = False  # set when a write failed: the cache is read, not written, from then on

    def folder(self, backbone_name: str, weights_hash: str) -> Path:
        """The folder holding one backbone's embeddings for one weights hash."""
        if not weights_hash:
            raise T2LMError(f"backbone {backbone_name!r} has an empty weights hash")
        return self.root / _safe_name(backbone_name) / _safe_name(weights_hash)[:16]

    def _index(self, backbone_name: str, weights_hash: str, dim: int) -> _Folder:
        key = (backbone_name, weights_hash)
        index = self._folders.get(key)
        damaged = []
        if index is None:
            path = self.folder(backbone_name, weights_hash)
            damaged = self._check_info(path, backbone_name, weights_hash, dim)
            index = self._folders[key] = _Folder(path, dim)
        _report(index.path, damaged + index.refresh())
        if damaged and not self.read_only:  # healed at once: the folder described again
            self._write(lambda: self._write_info(index.path, backbone_name, weights_hash, dim), index.path)
        return index

    @staticmethod
    def _write_info(folder: Path, backbone_name: str, weights_hash: str, dim: int) -> None:
        folder.mkdir(parents=True, exist_ok=True)
        info_path = folder / _INFO_FILE
        if not info_path.is_file():
            info = {"name": backbone_name, "weights_hash": weights_hash, "dim": dim}
            with atomic_write(info_path, fsync=True) as stream:
                stream.write((json.dumps(info, indent=2) + "\n").encode())

    def _write(self, write, folder: Path) -> bool:
        """Runs `write()`; on an OSError (a read-only or full disk) the cache is read-only from then on (one
        warning line) and the run goes on. True when it wrote."""
        try:
            write()
        except OSError as error:
            self.read_only = True
            _warn(f"text-embedding cache folder {folder} cannot be written ({error.strerror or error}); using the "
                  f"cache read-only")
            return False
        return True

    @staticmethod
    def _check_info(folder: Path, backbone_name: str, weights_hash: str, dim: int
                    ) -> list[tuple[Path, str, bool]]:
        """[(backbone.json, what is wrong, removed)] when the folder's backbone.json cannot be read or describes
        another backbone (removed, and written anew by `_index`), else []. The shards of a folder whose
        backbone.json names another backbone go with it (none of them is this backbone's)."""
        info_path = folder / _INFO_FILE
        if not info_path.is_file():
            return []
        try:
            info = json.loads(info_path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
            problem = f"unreadable: {first_line(error, limit=None)}"
        else:
            wanted = {"name": backbone_name, "weights_hash": weights_hash, "dim": dim}
            if not isinstance(info, dict):
                problem = f"a JSON {type(info).__name__}, not an object"
            elif {field: info.get(field) for field in wanted} == wanted:
                return []
            else:
                stored = {field: info.get(field) for field in wanted}
                shards = sorted(folder.glob(_SHARD_GLOB))
                for shard in shards:
                    _remove(shard)
                problem = f"it describes {stored}, not {wanted}; its {len(shards)} shards removed too"
        return [(info_path, problem, _remove(info_path))]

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
        keys = np.array([text_key(backbone_name, weights_hash, text) for text in texts], dtype="<U64")

        def write():
            self._write_info(index.path, backbone_name, weights_hash, dim)
            self._write_shard(index, keys, embeddings)

        if self.read_only or not self._write(write, index.path):
            self._remember(index, keys, embeddings)  # this process still reuses them

    @staticmethod
    def _remember(index: _Folder, keys: np.ndarray, embeddings: np.ndarray) -> None:
        for key, vector in zip(keys.tolist(), embeddings):
            index.vectors[key] = vector

    def _write_shard(self, index: _Folder, keys: np.ndarray, embeddings: np.ndarray) -> Path:
        shard = index.path / f"shard-{uuid.uuid4().hex}.npz"
        with atomic_write(shard, fsync=True) as stream:
            np.savez(stream, keys=keys, embeddings=embeddings)
        index.shards.add(shard.name)
        self._remember(index, keys, embeddings)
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
