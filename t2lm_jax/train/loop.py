"""The generic training loop shared by every stage: resume, update, log, evaluate, checkpoint.

What it guarantees (the workdir's side of it is `t2lm_jax.train.workdir`):
  * one run per workdir: WORKDIR/.lock, a stale lock of a killed process is taken over;
  * a resumed run has the config it was started with (T2LMError listing the changed fields; the fields of
    `workdir.RESUMABLE_FIELDS` may change), checked before anything is written;
  * resume from the newest checkpoint that can be read: an unreadable step is moved to
    WORKDIR/unreadable_checkpoints/ with a one-line message naming it, and the previous one is used;
  * SIGINT / SIGTERM stop the run at the end of the current step, save it and raise `TrainingStopped` (a second
    SIGINT interrupts at once, saving what is consistent);
  * a NaN or Inf metric (loss, gradient norm, ...) raises `NonFiniteError` naming the step and the metric; a state
    with a non-finite metric is never saved, so the last good checkpoint stays the newest.
Messages (restored, saved, stopped) go to the console (stderr) and to metrics.jsonl.

Across processes (`t2lm_jax.train.distributed`) every process runs the loop and saves checkpoints together; the
lock, config.json, metrics.jsonl, TensorBoard and the console are process 0's; a stop signal received by any
process stops all of them after the same step.
"""

from __future__ import annotations

import contextlib
import dataclasses
import errno
import logging
import os
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any, Callable

import jax
import numpy as np
from tqdm.auto import tqdm

from t2lm_jax.errors import NonFiniteError, T2LMError, TrainingStopped, first_line
from t2lm_jax.interrupts import handled_by_caller
from t2lm_jax.train.checkpoint import CHECKPOINT_SUBDIR, Checkpointer, read_saved_config
from t2lm_jax.train.distributed import any_process, is_primary, sync
from t2lm_jax.train.logging import MetricsWriter
from t2lm_jax.train.workdir import WorkdirLock, config_differences, resume_config_changes

logger = logging.getLogger("t2lm_jax.train")


@dataclasses.dataclass
class LoopConfig:
    """Loop settings; ``run_training`` also accepts any object (ConfigDict, Namespace) with these attributes.

    Intervals are in steps; 0 disables periodic eval / logging. A checkpoint is also written at the end.
    """

    workdir: str
    total_steps: int
    log_every: int = 100
    eval_every: int = 0
    checkpoint_every: int = 1000
    keep: int = 3
    async_checkpointing: bool = True
    progress: bool = True
    tensorboard: bool = True


def _loop_config(args: Any) -> LoopConfig:
    if isinstance(args, LoopConfig):
        return args
    values = {}
    for field in dataclasses.fields(LoopConfig):
        if hasattr(args, field.name):
            values[field.name] = getattr(args, field.name)
        elif field.default is dataclasses.MISSING:
            raise T2LMError(f"training config: missing field {field.name!r}")
    return LoopConfig(**values)


def _is_deleted(state: Any) -> bool:
    return any(getattr(leaf, "is_deleted", lambda: False)() for leaf in jax.tree.leaves(state))


def _mean(history: list[dict]) -> dict[str, float]:
    host = jax.device_get(history)
    keys = host[-1].keys()
    return {k: float(np.mean([np.asarray(m[k], np.float64) for m in host if k in m])) for k in keys}


def _non_finite(metrics: dict) -> tuple[str, float] | None:
    """The first scalar metric that is NaN or Inf (name, value), or None."""
    for name, value in jax.device_get(metrics).items():
        value = np.asarray(value)
        if value.size == 1 and np.issubdtype(value.dtype, np.floating) and not np.isfinite(value):
            return name, float(value)
    return None


class _StopRequests:
    """SIGINT / SIGTERM handlers for the loop: the first signal asks the loop to stop after the current step; a
    second SIGINT raises KeyboardInterrupt at once. Handlers are installed only in the main thread."""

    def __init__(self):
        self.signal_number: int | None = None
        self._previous: dict[int, Any] = {}

    def _handle(self, number, frame):
        if self.signal_number is not None and number == signal.SIGINT:
            raise KeyboardInterrupt
        self.signal_number = number

    def __enter__(self) -> "_StopRequests":
        if threading.current_thread() is threading.main_thread():
            self._caller = handled_by_caller()  # the CLI's stop watchdog leaves the run to these handlers
            self._caller.__enter__()
            for number in (signal.SIGINT, signal.SIGTERM):
                self._previous[number] = signal.signal(number, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        for number, handler in self._previous.items():
            signal.signal(number, handler)
        if self._previous:
            self._caller.__exit__(None, None, None)


def check_resumable(workdir: str | os.PathLike, config: Any) -> None:
    """The checks `run_training` makes before it writes anything, without writing: --workdir is not a file,
    not locked by a live run, and holds no run with a config that differs in a field unsafe to change.

    Commands call it before their data loading (minutes) so that a refused resume is refused at once.
    """
    workdir = Path(os.fspath(workdir)).absolute()
    _refuse_a_file(workdir)
    if workdir.is_dir():
        WorkdirLock(workdir).check_free()
        _check_saved_config(workdir, config)


def _check_saved_config(workdir: Path, config: Any) -> dict | None:
    """The config the run in `workdir` saved (None if none); T2LMError if `config` differs in an unsafe field."""
    saved_config = read_saved_config(workdir)
    if saved_config is None or config is None:
        return saved_config
    changes = resume_config_changes(saved_config, config, step=_newest_saved_step(workdir))
    if changes:
        shown = "; ".join(changes[:8]) + (f"; and {len(changes) - 8} more" if len(changes) > 8 else "")
        raise T2LMError(f"--workdir {workdir} holds a run with another config ({shown}); resume it with its own "
                        f"config or use a new workdir")
    return saved_config


def _newest_saved_step(workdir: Path) -> int | None:
    """The highest step folder under WORKDIR/checkpoints (None without any): where a resume starts at the latest."""
    steps = [int(entry.name) for entry in (workdir / CHECKPOINT_SUBDIR).glob("*") if entry.name.isdigit()]
    return max(steps, default=None)


def _refuse_a_file(workdir: Path) -> None:
    if workdir.exists() and not workdir.is_dir():
        raise T2LMError(f"--workdir {workdir} exists and is not a folder")


def _check_workdir(workdir: Path) -> bool:
    """T2LMError unless `workdir` is a folder or can be created; returns whether it had to be created."""
    _refuse_a_file(workdir)
    if workdir.is_dir():
        return False
    try:
        workdir.mkdir(parents=True, exist_ok=True)  # exist_ok: another process of the run may create it too
    except OSError as error:
        raise T2LMError(f"cannot create --workdir {workdir}: {error.strerror or error}") from None
    return True


def run_training(
    args: Any,
    state: Any,
    update_fn: Callable[[Any, Any], tuple[Any, dict]],
    batch_fn: Callable[[int], Any],
    eval_fn: Callable[[Any], dict | None] | None = None,
    *,
    config: Any = None,
    shard_fn: Callable[[Any], Any] | None = None,
) -> Any:
    """Trains ``state`` to ``args.total_steps`` updates in ``args.workdir``; returns the final state.

    On start the newest readable checkpoint in the workdir (if any) replaces ``state`` and training continues
    from its step; the batch of step s is ``batch_fn(s)`` (put on devices by ``shard_fn`` when given), so a
    resumed run sees the same data as an uninterrupted one. ``update_fn(state, batch) -> (state, metrics)`` may
    donate its input. Every ``log_every`` steps the mean of the metrics since the last log is written; every
    ``eval_every`` steps and at the end ``eval_fn(state)`` (a dict, or None to skip) is written as split
    "eval". Checkpoints every ``checkpoint_every`` steps, keeping ``keep``, and at the end; ``config`` is saved
    as JSON beside them and compared with on resume. See the module docstring for the lock, signals and the
    non-finite guard. Other exceptions propagate without a save (the last periodic checkpoint stays the newest).
    """
    loop = _loop_config(args)
    workdir = Path(os.fspath(loop.workdir)).absolute()
    primary = is_primary()
    created = _check_workdir(workdir)
    writer = checkpointer = None

    def say(step: int, message: str) -> None:
        logger.info(message)
        if primary:
            tqdm.write(f"[{workdir.name}] {message}", file=sys.stderr)
        if writer is not None:
            writer.write_message(step, message)

    lock = WorkdirLock(workdir, announce=lambda message: say(0, message))
    refused = None
    if primary:
        try:
            lock.acquire()
        except BaseException as error:  # noqa: BLE001 - re-raised below, after the other processes know
            refused = error
    if any_process(refused is not None):
        if created:
            with contextlib.suppress(OSError):
                workdir.rmdir()
        if refused is not None:
            raise refused
        raise T2LMError(f"--workdir {workdir}: process 0 could not take the workdir's lock (see its message)")
    try:
        saved_config = _check_saved_config(workdir, config)
        checkpointer = Checkpointer(workdir, every=loop.checkpoint_every, keep=loop.keep, config=config,
                                    async_save=loop.async_checkpointing)
        writer = MetricsWriter(workdir, tensorboard=loop.tensorboard) if primary else _Unwritten()
        state = _restore_newest_readable(checkpointer, state, say)
        if saved_config is not None and config is not None:
            accepted = config_differences(saved_config, config)
            if accepted:
                say(int(jax.device_get(state.step)), "resuming with changed " + "; ".join(accepted)
                    + f" (recorded in {checkpointer.config_path})")
                checkpointer.record_config()
        return _train(loop, state, update_fn, batch_fn, eval_fn, shard_fn, checkpointer, writer, say)
    except OSError as error:
        if error.errno in (errno.ENOSPC, errno.EDQUOT, errno.EROFS):  # the workdir cannot take more
            raise T2LMError(f"cannot write to --workdir {workdir}: {error.strerror or error}; the newest "
                            f"checkpoint is step {checkpointer.latest_step() if checkpointer else None}") from None
        raise
    finally:
        if checkpointer is not None:
            checkpointer.close()
        if writer is not None:
            writer.close()
        if primary:
            lock.release()


def _restore_newest_readable(checkpointer: Checkpointer, state: Any, say) -> Any:
    """The state of the newest checkpoint that restores (unreadable steps moved aside), or `state` in a fresh
    workdir."""
    while True:
        latest = checkpointer.latest_step()
        if latest is None:
            return state
        try:
            restored = checkpointer.restore(latest, state)
        except Exception as error:  # noqa: BLE001 - whatever Orbax raises for a damaged step
            missing = checkpointer.missing_part(latest)
            why = f"{missing} is missing" if missing is not None else first_line(error)
            sync(f"t2lm_restore_failed_{latest}")  # every process has tried the step before it moves
            moved = checkpointer.set_aside(latest)
            say(latest, f"checkpoint step {latest} ({checkpointer.directory / str(latest)}) cannot be read "
                        f"({why}); moved it to {moved} "
                        f"and trying the previous step")
            continue
        say(latest, f"restored step {latest} from {checkpointer.directory / str(latest)}")
        return restored


def _train(loop: LoopConfig, state, update_fn, batch_fn, eval_fn, shard_fn, checkpointer: Checkpointer,
           writer: MetricsWriter, say):
    start_step = int(jax.device_get(state.step))
    if start_step >= loop.total_steps:
        say(start_step, f"step {start_step} ≥ total_steps={loop.total_steps}: nothing to train")
        return state
    say(start_step, f"starting at step {start_step} of {loop.total_steps}")
    history: list[dict] = []
    last_log_time, last_log_step = time.perf_counter(), start_step
    step = start_step
    pending: tuple[int, dict] | None = None  # the previous step's metrics, checked one step behind

    def guard(done: int, metrics: dict) -> None:
        bad = _non_finite(metrics)
        if bad is not None:
            name, value = bad
            last = checkpointer.latest_step()
            kept = f"the newest checkpoint is step {last}" if last is not None else "no checkpoint was written"
            raise NonFiniteError(f"step {done}: {name} is {value} (not finite); stopped without saving that state; "
                                 f"{kept} in {checkpointer.directory}")

    progress = tqdm(total=loop.total_steps, initial=start_step, desc="train",
                    disable=not (loop.progress and is_primary()), dynamic_ncols=True)
    with _StopRequests() as stops:
        try:
            for step in range(start_step, loop.total_steps):
                batch = batch_fn(step)
                if shard_fn is not None:
                    batch = shard_fn(batch)
                state, metrics = update_fn(state, batch)
                done = step + 1
                if pending is not None:
                    guard(*pending)
                pending = (done, metrics)
                history.append(metrics)
                progress.update(1)

                if loop.log_every and (done % loop.log_every == 0 or done == loop.total_steps):
                    guard(done, metrics)
                    scalars = _mean(history)
                    now = time.perf_counter()
                    scalars["steps_per_sec"] = (done - last_log_step) / max(now - last_log_time, 1e-9)
                    last_log_time, last_log_step = now, done
                    history = []
                    writer.write_scalars(done, scalars, split="train")
                    if "loss" in scalars:
                        progress.set_postfix(loss=f"{scalars['loss']:.4g}")
                else:
                    history = history[-1000:]

                if eval_fn is not None and (
                    (loop.eval_every and done % loop.eval_every == 0) or done == loop.total_steps
                ):
                    guard(done, metrics)
                    eval_metrics = eval_fn(state)
                    if eval_metrics:
                        writer.write_scalars(done, eval_metrics, split="eval")

                if checkpointer.due(done):
                    guard(done, metrics)
                    checkpointer.save(done, state)
                if any_process(stops.signal_number is not None) and done < loop.total_steps:
                    guard(done, metrics)
                    raise _Stopped(stops.signal_number or signal.SIGTERM)
            if pending is not None:
                guard(*pending)
        except (KeyboardInterrupt, _Stopped) as stop:
            number = stop.signal_number if isinstance(stop, _Stopped) else signal.SIGINT
            number = number or signal.SIGTERM  # another process received it
            name = signal.Signals(number).name
            if _is_deleted(state):
                say(step, f"{name}: interrupted inside an update, no consistent state to save; the newest "
                          f"checkpoint is step {checkpointer.latest_step()}")
                raise TrainingStopped(number, checkpointer.latest_step(), f"{name}: stopped") from None
            done = int(jax.device_get(state.step))
            if pending is not None and pending[0] == done and _non_finite(pending[1]) is not None:
                guard(*pending)
            checkpointer.save(done, state, force=True)
            checkpointer.wait_until_finished()
            say(done, f"{name}: saved step {done} to {checkpointer.directory / str(done)}")
            raise TrainingStopped(number, done, f"{name}: saved step {done} to {checkpointer.directory}") from None
        finally:
            progress.close()

    checkpointer.save(loop.total_steps, state, force=True)
    checkpointer.wait_until_finished()
    say(loop.total_steps, f"finished at step {loop.total_steps}; saved step {loop.total_steps} to "
                          f"{checkpointer.directory / str(loop.total_steps)}")
    return state


class _Unwritten:
    """The metrics writer of processes other than 0: they write nothing."""

    def write_scalars(self, step: int, metrics, split: str = "train") -> dict:
        return {}

    def write_message(self, step: int, message: str) -> None:
        pass

    def close(self) -> None:
        pass


class _Stopped(Exception):
    def __init__(self, signal_number: int):
        super().__init__(signal_number)
        self.signal_number = signal_number
