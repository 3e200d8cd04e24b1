"""Orbax checkpoints of a TrainState under ``WORKDIR/checkpoints``, plus the run's config beside them.

Orbax writes each step into a temporary directory and renames it when finalised, and prunes old steps only
after a newer one is finalised, so an interrupted save never costs the previous good checkpoint.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import os
import time
from pathlib import Path
from typing import Any, Iterator

import jax
import orbax.checkpoint as ocp

from t2lm_jax.errors import T2LMError, first_line
from t2lm_jax.files import read_json, write_text_atomic
from t2lm_jax.train.distributed import is_primary, sync
from t2lm_jax.train.state import abstract_state as _abstract_state

logger = logging.getLogger("t2lm_jax.train")

CHECKPOINT_SUBDIR = "checkpoints"
CONFIG_FILE = "config.json"
UNREADABLE_SUBDIR = "unreadable_checkpoints"
DRAIN_SECONDS = 30.0  # how long a closing restore loop waits for the reads still in flight


def _drain(loop: asyncio.AbstractEventLoop) -> None:
    """Runs `loop` until its pending tasks are done (cancelling those left after DRAIN_SECONDS), retrieves their
    results and closes its async generators: nothing of it is left to call back into it once it is closed."""
    pending = [task for task in asyncio.all_tasks(loop) if not task.done()]
    if pending:
        _, late = loop.run_until_complete(asyncio.wait(pending, timeout=DRAIN_SECONDS))
        for task in late:
            task.cancel()
        if late:
            loop.run_until_complete(asyncio.wait(late, timeout=DRAIN_SECONDS))
        for task in pending:
            if task.done() and not task.cancelled():
                task.exception()  # retrieved: no "exception was never retrieved" log when it is collected
    loop.run_until_complete(loop.shutdown_asyncgens())


@contextlib.contextmanager
def _loops_that_finish_their_tasks() -> Iterator[None]:
    """While inside, every new asyncio event loop drains itself (`_drain`) before it closes.

    Orbax runs each restore on a fresh event loop (`orbax.checkpoint._src.asyncio_utils.run_sync`: a new loop,
    `run_until_complete`, `close`) and reads the arrays concurrently (`asyncio.gather` over TensorStore reads).
    When one read fails (a truncated file), gather raises at once and the loop is closed with the other reads
    still in flight; each of them completes later on a TensorStore thread whose callback calls
    `loop.call_soon_threadsafe` on the closed loop: an unraisable `RuntimeError('Event loop is closed')` with its
    traceback on stderr, long after the fallback to the previous step. Draining the loop before it closes
    waits for those reads; the loop itself is unchanged (the policy's own class, only its `close` wrapped)."""
    policy = asyncio.get_event_loop_policy()
    new_event_loop = policy.new_event_loop
    own = vars(policy).get("new_event_loop")  # an instance attribute already there (None: the class's method)

    def draining_event_loop() -> asyncio.AbstractEventLoop:
        loop = new_event_loop()
        close = loop.close

        def drain_then_close() -> None:
            try:
                if not loop.is_closed() and not loop.is_running():
                    _drain(loop)
            finally:
                close()

        try:
            loop.close = drain_then_close
        except AttributeError:  # a loop type without instance attributes: left as it is
            pass
        return loop

    policy.new_event_loop = draining_event_loop
    try:
        yield
    finally:
        if own is None:
            del policy.new_event_loop  # the class's method again
        else:
            policy.new_event_loop = own


def config_to_json(config: Any) -> str:
    """JSON text of an ml_collections ConfigDict, a dataclass, a mapping or anything with ``to_dict``."""
    if hasattr(config, "to_json_best_effort"):
        return config.to_json_best_effort(indent=2, sort_keys=True)
    if hasattr(config, "to_dict"):
        config = config.to_dict()
    elif hasattr(config, "__dataclass_fields__"):
        import dataclasses

        config = dataclasses.asdict(config)
    elif hasattr(config, "__dict__") and not isinstance(config, dict):
        config = vars(config)
    return json.dumps(config, indent=2, sort_keys=True, default=str)


class Checkpointer:
    """Saves every ``every`` steps (0: only forced saves), keeps the newest ``keep``; restores the latest.

    Use as a context manager (or call ``close``): pending asynchronous saves are waited for on exit.
    """

    def __init__(
        self,
        workdir: str | os.PathLike,
        every: int = 1000,
        keep: int = 3,
        config: Any = None,
        async_save: bool = True,
    ):
        if every < 0:
            raise T2LMError(f"checkpoint_every={every} must be ≥ 0 (0: only forced saves)")
        self.workdir = Path(workdir).absolute()
        self.directory = self.workdir / CHECKPOINT_SUBDIR
        self.config = config
        self.every = int(every)
        self._options = ocp.CheckpointManagerOptions(
            save_interval_steps=max(int(every), 1),
            max_to_keep=keep,
            create=True,
            enable_async_checkpointing=async_save,
        )
        self.manager = ocp.CheckpointManager(self.directory, options=self._options)

    @property
    def config_path(self) -> Path:
        return self.workdir / CONFIG_FILE

    def _write_config(self, replace: bool = False) -> None:
        if self.config is None or not is_primary() or (self.config_path.exists() and not replace):
            return
        write_text_atomic(self.config_path, config_to_json(self.config) + "\n")

    def record_config(self) -> None:
        """Replaces WORKDIR/config.json by this checkpointer's config: a resume accepted with changes in fields
        that are safe to change continues under the new config, which describes the whole run (the steps done
        so far are those it would have made)."""
        self._write_config(replace=True)

    def due(self, step: int) -> bool:
        """Whether the interval asks for a checkpoint of `step` (and it is not on disk yet)."""
        return bool(self.every and int(step) % self.every == 0 and int(step) not in self.manager.all_steps())

    def missing_part(self, step: int) -> Path | None:
        """The first file or folder a complete checkpoint of `step` has and this one lacks (None if none is).

        Orbax's errors for such a step speak of pytree structures and `args` types; naming the missing path
        tells the user what happened to the folder.
        """
        step_dir = self.directory / str(int(step))
        item = step_dir / "default"  # the one item a StandardSave writes
        for part in (item, item / "_METADATA", item / "manifest.ocdbt"):
            if not part.exists():
                return part
        return None

    def set_aside(self, step: int) -> Path:
        """Moves the (unreadable) checkpoint of `step` to WORKDIR/unreadable_checkpoints/ so that training can go
        on from the previous one and write this step anew; returns where it went."""
        self.manager.wait_until_finished()
        source = self.directory / str(int(step))
        target = self.workdir / UNREADABLE_SUBDIR / f"{int(step)}-{time.strftime('%Y%m%d-%H%M%S')}"
        if is_primary():
            target.parent.mkdir(parents=True, exist_ok=True)
            if source.exists():
                os.replace(source, target)
        sync(f"t2lm_set_aside_{int(step)}")
        self.manager.close()
        self.manager = ocp.CheckpointManager(self.directory, options=self._options)
        return target

    def latest_step(self) -> int | None:
        """Newest finalised step, or None."""
        return self.manager.latest_step()

    def all_steps(self) -> list[int]:
        return list(self.manager.all_steps())

    def save(self, step: int, state: Any, force: bool = False) -> bool:
        """Saves ``state`` as ``step`` when the interval says so (always with ``force``); True if it saved.

        A step that already exists on disk is left alone. Asynchronous: arrays are copied to host before return.
        """
        step = int(step)
        if step in self.manager.all_steps():
            return False
        if not (force or (self.every and step % self.every == 0)):
            return False
        self._write_config()
        # force=True: the interval is decided here, so Orbax never skips a due save (e.g. while the previous
        # asynchronous save is still being written; it waits for it instead).
        saved = self.manager.save(step, args=ocp.args.StandardSave(state), force=True)
        if saved:
            logger.info("saving checkpoint step %d to %s", step, self.directory)
        return bool(saved)

    def restore(self, step: int, abstract_state: Any) -> Any:
        """State of ``step``; ``abstract_state`` (arrays or ShapeDtypeStructs with shardings) fixes the tree."""
        target = _abstract_state(abstract_state)
        with _loops_that_finish_their_tasks():
            return self.manager.restore(int(step), args=ocp.args.StandardRestore(target))

    def restore_latest(self, abstract_state: Any) -> Any | None:
        """State of the newest checkpoint, or None in a fresh workdir."""
        step = self.latest_step()
        if step is None:
            return None
        state = self.restore(step, abstract_state)
        logger.info("restored step %d from %s", step, self.directory / str(step))
        return state

    def wait_until_finished(self) -> None:
        self.manager.wait_until_finished()

    def close(self) -> None:
        """Waits for pending saves, then releases the manager."""
        self.manager.wait_until_finished()
        self.manager.close()

    def __enter__(self) -> "Checkpointer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def read_saved_config(workdir: str | os.PathLike) -> dict | None:
    """The config a run saved as WORKDIR/config.json (a dict), or None when there is none yet."""
    path = Path(workdir) / CONFIG_FILE
    return read_json(path, "run config") if path.is_file() else None


def read_run_config(workdir: str | os.PathLike):
    """The ml_collections ConfigDict a run saved as ``WORKDIR/config.json`` (T2LMError if there is none)."""
    import ml_collections

    path = Path(workdir) / CONFIG_FILE
    if not path.is_file():
        raise T2LMError(f"{path}: not found (is {workdir} a training workdir?)")
    return ml_collections.ConfigDict(read_json(path, "run config"))


def read_checkpoint(workdir: str | os.PathLike, step: int | None = None) -> tuple[int, dict]:
    """(step, tree) of a run's checkpoint (default: the newest) as saved: a dict with "step", "params",
    "opt_state", "extra", "rng" holding arrays on this process's first device, whatever devices and processes
    wrote it; no abstract state needed (for inference, export and the later stages' inputs, where the
    optimizer is irrelevant)."""
    directory = Path(workdir).absolute() / CHECKPOINT_SUBDIR
    if not directory.is_dir():
        raise T2LMError(f"{directory}: no checkpoints (is {workdir} a training workdir?)")
    manager = ocp.CheckpointManager(directory, item_handlers=ocp.StandardCheckpointHandler())
    local = jax.sharding.SingleDeviceSharding(jax.local_devices()[0])
    try:
        steps = sorted(manager.all_steps())
        if not steps:
            raise T2LMError(f"{directory}: no finished checkpoint")
        if step is not None and int(step) not in steps:
            raise T2LMError(f"{directory}: no checkpoint of step {step} (have {steps})")
        candidates = [int(step)] if step is not None else steps[::-1]  # newest first; fall back when unreadable
        for index, candidate in enumerate(candidates):
            try:
                # The saved shapes on one local device: a checkpoint of another topology (more devices or
                # processes) restores too.
                with _loops_that_finish_their_tasks():
                    target = jax.tree.map(
                        lambda leaf: jax.ShapeDtypeStruct(leaf.shape, leaf.dtype, sharding=local),
                        manager.item_metadata(candidate))
                    tree = manager.restore(candidate, args=ocp.args.StandardRestore(target))
            except Exception as error:  # noqa: BLE001 - whatever Orbax raises for a damaged step
                first = first_line(error)
                if index + 1 == len(candidates):
                    raise T2LMError(f"{directory / str(candidate)}: checkpoint cannot be read ({first})") from None
                logger.warning("checkpoint %s cannot be read (%s); using step %d", directory / str(candidate),
                               first, candidates[index + 1])
                continue
            return candidate, tree
    finally:
        manager.close()
    raise AssertionError("unreachable")
