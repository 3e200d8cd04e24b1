"""What a training workdir guards: one run at a time (a lock file), and the config it was started with.

`WorkdirLock(workdir)` creates WORKDIR/.lock (JSON: pid, host, start time) with O_EXCL. A lock held by a live
process is an error naming the holder; one left by a process of this host that no longer runs (killed) is taken
over with a message; a lock of another host cannot be checked and is an error that says so (delete the file once
that run is known to be gone).

`resume_config_changes(saved, config, step)` lists the fields whose values differ between the config a run saved
(WORKDIR/config.json) and the one it is resumed with, leaving out the fields that are safe to change on resume
(`RESUMABLE_FIELDS`: how long to train, how often to log / evaluate / checkpoint, progress display, where the
data and caches live), learning-rate milestones at or after the step it resumes from, and the fields added to
the config files since the run started that are at their "off" value (0, False, empty: the behaviour the run had).
"""

from __future__ import annotations

import json
import os
import socket
import time
from pathlib import Path
from typing import Any, Callable, Mapping

from t2lm_jax.errors import T2LMError

LOCK_FILE = ".lock"

# Fields a resumed run may change: they alter neither the model nor the data it sees at a given step.
RESUMABLE_FIELDS = frozenset({
    "train.total_steps", "train.log_every", "train.eval_every", "train.checkpoint_every", "train.keep",
    "train.progress", "train.async_checkpointing", "train.tensorboard", "data.root", "text.cache_dir",
})


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    return True


class WorkdirLock:
    """Context manager holding WORKDIR/.lock for the life of a run (see the module docstring)."""

    def __init__(self, workdir: str | os.PathLike, announce: Callable[[str], None] | None = None):
        self.workdir = Path(workdir)
        self.path = self.workdir / LOCK_FILE
        self.announce = announce or (lambda message: None)
        self.owner = {"pid": os.getpid(), "host": socket.gethostname(), "started": time.strftime(
            "%Y-%m-%d %H:%M:%S %z")}
        self.held = False

    def _holder(self) -> dict | None:
        try:
            holder = json.loads(self.path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            return None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            return {}
        return holder if isinstance(holder, dict) else {}

    def _stale(self, holder: dict) -> bool:
        """A lock left by a process of this host that no longer runs."""
        pid = holder.get("pid")
        return holder.get("host") == self.owner["host"] and isinstance(pid, int) and not _pid_alive(pid)

    def _in_use(self, holder: dict) -> T2LMError:
        if not holder:
            return T2LMError(f"workdir {self.workdir} is locked by an unreadable {self.path}; delete it if no run "
                             f"uses this workdir")
        pid, host = holder.get("pid"), holder.get("host")
        where = "on this host" if host == self.owner["host"] else f"on host {host} (cannot be checked here)"
        return T2LMError(f"workdir {self.workdir} is in use by process {pid} {where}, started "
                         f"{holder.get('started')}; wait for it, or delete {self.path} if that run is gone")

    def check_free(self) -> None:
        """Raises the error `acquire` would for a lock held by a live run, without taking the lock (a check
        before minutes of data loading; `acquire` stays the authoritative one)."""
        holder = self._holder()
        if holder is not None and not self._stale(holder):
            raise self._in_use(holder)

    def acquire(self) -> None:
        text = json.dumps(self.owner) + "\n"
        for _ in range(3):
            try:
                handle = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
            except FileExistsError:
                holder = self._holder()
                if holder is None:
                    continue  # released meanwhile
                if self._stale(holder):
                    self.announce(f"taking over the stale lock {self.path} of process {holder['pid']} (no longer "
                                  f"running, started {holder.get('started')})")
                    self.path.unlink(missing_ok=True)
                    continue
                raise self._in_use(holder) from None
            except OSError as error:
                raise T2LMError(f"cannot lock workdir {self.workdir}: {error.strerror or error}") from None
            with os.fdopen(handle, "w", encoding="utf-8") as stream:
                stream.write(text)
            self.held = True
            return
        raise T2LMError(f"cannot lock workdir {self.workdir}: {self.path} keeps changing")

    def release(self) -> None:
        if self.held:
            holder = self._holder()
            if holder and holder.get("pid") == self.owner["pid"] and holder.get("host") == self.owner["host"]:
                self.path.unlink(missing_ok=True)
            self.held = False

    def __enter__(self) -> "WorkdirLock":
        self.acquire()
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def flatten_config(config: Any, prefix: str = "") -> dict[str, Any]:
    """{dotted field name: value} of a nested mapping / ConfigDict (lists and tuples compared as lists)."""
    if hasattr(config, "to_dict"):
        config = config.to_dict()
    flat: dict[str, Any] = {}
    for key, value in dict(config).items():
        name = f"{prefix}{key}"
        if hasattr(value, "to_dict") or isinstance(value, Mapping):
            flat.update(flatten_config(value, name + "."))
        else:
            flat[name] = list(value) if isinstance(value, tuple) else value
    return flat


def _future_milestones_only(before: Any, after: Any, step: int | None) -> bool:
    """True when two decay-milestone lists differ only in milestones the run has not reached.

    The updates done so far used step counts 0 .. step - 1, so a milestone at ``step`` or later has not changed
    any of them: moving, adding or dropping such milestones continues the run exactly as a fresh run with the
    new schedule would have gone.
    """
    if step is None or not isinstance(before, list) or not isinstance(after, list):
        return False
    try:
        differing = set(map(int, before)) ^ set(map(int, after))
    except (TypeError, ValueError):
        return False
    return all(milestone >= step for milestone in differing)


def resume_config_changes(saved: Any, config: Any, step: int | None = None) -> list[str]:
    """'field: saved → new' for every field (outside RESUMABLE_FIELDS) that differs, sorted.

    ``step``, the step the run resumes from, also admits changes to ``optim.decay_steps`` that only touch
    milestones at or after it (the learning rate of every update done so far is unchanged).
    """
    changes = []
    for name, before, after in _differences(saved, config):
        if name in RESUMABLE_FIELDS:
            continue
        if name == "optim.decay_steps" and _future_milestones_only(before, after, step):
            continue
        if before == "(absent)" and after in (0, 0.0, False, None, "", []):
            continue  # a field added since the run started, at its "off" value: the run's behaviour
        changes.append(f"{name}: {before!r} → {after!r}")
    return changes


def config_differences(saved: Any, config: Any) -> list[str]:
    """'field: saved → new' for every field that differs, resumable or not, sorted."""
    return [f"{name}: {before!r} → {after!r}" for name, before, after in _differences(saved, config)]


def _differences(saved: Any, config: Any) -> list[tuple[str, Any, Any]]:
    old = json.loads(json.dumps(flatten_config(saved), default=str))
    new = json.loads(json.dumps(flatten_config(config), default=str))
    rows = []
    for name in sorted(set(old) | set(new)):
        before, after = old.get(name, "(absent)"), new.get(name, "(absent)")
        if before != after:
            rows.append((name, before, after))
    return rows
