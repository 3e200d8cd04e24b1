"""The motions `t2lm serve` made: one folder per motion under the store's root, named by the motion's id.

    store = MotionStore(None, max_motions=64)   # a fresh temporary folder, removed when the store is closed
    motion_id = store.new_id()
    write_outputs(motion, store.folder_for(motion_id), what=f"motion {motion_id}")
    record = store.add(motion_id)              # the oldest motions beyond max_motions are removed
    store.get(motion_id).files                 # ("segments.json", "codes.npz", "joints.npy", ...)
    store.file(motion_id, "motion.gif")        # the path, or None for an unknown id, name or missing file

An id is a random URL-safe token (`secrets.token_urlsafe(16)`: 22 characters of A-Z a-z 0-9 - _). What a client
sends as an id is only ever looked up in the store's dictionary, never joined to a path, and a file name only
ever chosen from `SERVED_FILES`.

A store over a folder given by the user keeps it at exit; the motion folders an earlier server left there (an id
for a name, a `t2lm_jax.files` manifest and a segments.json inside) are served again, newest last, and the
staging folders an interrupted write left behind are removed. Nothing else in the folder is touched.
"""

from __future__ import annotations

import collections
import dataclasses
import json
import re
import secrets
import shutil
import tempfile
import threading
import weakref
from pathlib import Path
from typing import Sequence

from t2lm_jax.errors import T2LMError

# The files of a motion folder a client may fetch, with their media types.
SERVED_FILES: dict[str, str] = {
    "segments.json": "application/json",
    "codes.npz": "application/zip",
    "joints.npy": "application/octet-stream",
    "features.npy": "application/octet-stream",
    "motion.bvh": "text/plain; charset=utf-8",
    "motion.mp4": "video/mp4",
    "motion.gif": "image/gif",
    "motion.html": "text/html; charset=utf-8",
}
ID_PATTERN = re.compile(r"[A-Za-z0-9_-]{22}")
_LEFTOVER_PATTERN = re.compile(r"\.[A-Za-z0-9_-]{22}\..+\.(tmp|old)")


@dataclasses.dataclass(frozen=True)
class StoredMotion:
    """One motion of the store: its id, its folder, its segments.json (`summary`) and the served files the
    folder holds (in `SERVED_FILES` order)."""

    id: str
    folder: Path
    summary: dict
    files: tuple[str, ...]

    @property
    def formats(self) -> tuple[str, ...]:
        """The --formats its files correspond to (`t2lm_jax.render.formats.FORMAT_FILES`)."""
        from t2lm_jax.render.formats import FORMAT_FILES

        return tuple(name for name, files in FORMAT_FILES.items() if files[0] in self.files)


def _read_summary(folder: Path) -> dict | None:
    try:
        summary = json.loads((folder / "segments.json").read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError):
        return None
    if not isinstance(summary, dict):
        return None
    kinds = {"frames": int, "seed": int, "method": str, "segments": list, "boundaries": list}
    if any(not isinstance(summary.get(key), kind) or isinstance(summary.get(key), bool) for key, kind in kinds.items()):
        return None  # not a summary `write_outputs` wrote
    if not all(isinstance(item, dict) for key in ("segments", "boundaries") for item in summary[key]):
        return None
    return summary


class MotionStore:
    """At most `max_motions` motion folders under `root` (None: a fresh temporary folder, removed by `close`
    or at exit), the oldest removed first. Thread-safe."""

    def __init__(self, root: str | Path | None = None, max_motions: int = 64):
        if isinstance(max_motions, bool) or not isinstance(max_motions, int) or max_motions < 1:
            raise T2LMError(f"max_motions must be an integer >= 1, got {max_motions!r}")
        self.max_motions = max_motions
        self._lock = threading.Lock()
        self._motions: collections.OrderedDict[str, StoredMotion] = collections.OrderedDict()
        self.temporary = root is None
        if root is None:
            self.root = Path(tempfile.mkdtemp(prefix="t2lm-serve-"))
            self._cleanup = weakref.finalize(self, shutil.rmtree, str(self.root), True)
            return
        self.root = Path(root)
        self._cleanup = None
        if self.root.exists() and not self.root.is_dir():
            raise T2LMError(f"--store={root}: is a file, not a folder")
        try:
            self.root.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise T2LMError(f"--store={root}: cannot create the folder ({error.strerror or error})") from None
        self._adopt()

    def _adopt(self) -> None:
        """The motion folders an earlier server left under the root, oldest first; staging leftovers removed."""
        from t2lm_jax.files import written_entries

        found = []
        for entry in self.root.iterdir():
            if _LEFTOVER_PATTERN.fullmatch(entry.name) and entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry, ignore_errors=True)
            elif ID_PATTERN.fullmatch(entry.name) and entry.is_dir() and not entry.is_symlink() \
                    and written_entries(entry) is not None:
                record = self._record(entry.name)
                if record is not None:
                    found.append((entry.stat().st_mtime_ns, entry.name, record))
        for _, _, record in sorted(found):
            self._motions[record.id] = record
        self._evict()

    def _record(self, motion_id: str) -> StoredMotion | None:
        folder = self.root / motion_id
        summary = _read_summary(folder)
        if summary is None:
            return None
        files = tuple(name for name in SERVED_FILES if (folder / name).is_file())
        return StoredMotion(motion_id, folder, summary, files)

    def _evict(self) -> list[str]:
        evicted = []
        while len(self._motions) > self.max_motions:
            motion_id, record = self._motions.popitem(last=False)
            shutil.rmtree(record.folder, ignore_errors=True)
            evicted.append(motion_id)
        return evicted

    def new_id(self) -> str:
        """A fresh random id, used by no motion of the store and no entry of its folder."""
        while True:
            motion_id = secrets.token_urlsafe(16)
            if ID_PATTERN.fullmatch(motion_id) and motion_id not in self._motions \
                    and not (self.root / motion_id).exists():
                return motion_id

    def folder_for(self, motion_id: str) -> Path:
        """Where the motion `motion_id` (from `new_id`) is to be written."""
        if not ID_PATTERN.fullmatch(motion_id):
            raise T2LMError(f"not a motion id: {motion_id[:40]!r}")
        return self.root / motion_id

    def add(self, motion_id: str) -> StoredMotion:
        """Registers the folder written for `motion_id` as the newest motion and removes the oldest beyond
        max_motions."""
        record = self._record(motion_id)
        if record is None:
            raise T2LMError(f"motion {motion_id}: its folder has no readable segments.json")
        with self._lock:
            self._motions[motion_id] = record
            self._motions.move_to_end(motion_id)
            self._evict()
        return record

    def get(self, motion_id: str) -> StoredMotion | None:
        """The motion `motion_id`, None for an id the store does not hold (never made, or removed)."""
        with self._lock:
            return self._motions.get(motion_id) if isinstance(motion_id, str) else None

    def file(self, motion_id: str, name: str) -> Path | None:
        """The path of file `name` of motion `motion_id`; None unless the store holds the motion, `name` is one
        of SERVED_FILES and the motion has that file."""
        record = self.get(motion_id)
        if record is None or name not in SERVED_FILES or name not in record.files:
            return None
        return record.folder / name

    def ids(self) -> list[str]:
        """The ids held, oldest first."""
        with self._lock:
            return list(self._motions)

    def close(self) -> None:
        """Removes the root of a temporary store (a user's folder is kept)."""
        if self._cleanup is not None:
            self._cleanup()


__all__: Sequence[str] = ("MotionStore", "StoredMotion", "SERVED_FILES", "ID_PATTERN")
