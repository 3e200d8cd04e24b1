"""The generic training loop shared by every stage: resume, update, log, evaluate, checkpoint."""

from __future__ import annotations

import dataclasses
import logging
import os
import time
from typing import Any, Callable

import jax
import numpy as np
from tqdm.auto import tqdm

from t2lm_jax.errors import T2LMError
from t2lm_jax.train.checkpoint import Checkpointer
from t2lm_jax.train.logging import MetricsWriter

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

    On start the latest checkpoint in the workdir (if any) replaces ``state`` and training continues from its
    step; the batch of step s is ``batch_fn(s)`` (put on devices by ``shard_fn`` when given), so a resumed
    run sees the same data as an uninterrupted one. ``update_fn(state, batch) -> (state, metrics)`` may donate
    its input. Every ``log_every`` steps the mean of the metrics since the last log is written; every
    ``eval_every`` steps and at the end ``eval_fn(state)`` (a dict, or None to skip) is written as split
    "eval". Checkpoints every ``checkpoint_every`` steps, keeping ``keep``, and at the end; ``config`` is saved
    as JSON beside them. KeyboardInterrupt: the current state is saved, then the interrupt is re-raised.
    Other exceptions propagate without a save (the last periodic checkpoint stays the latest).
    """
    loop = _loop_config(args)
    workdir = os.fspath(loop.workdir)
    checkpointer = Checkpointer(
        workdir, every=loop.checkpoint_every, keep=loop.keep, config=config, async_save=loop.async_checkpointing
    )
    writer = MetricsWriter(workdir, tensorboard=loop.tensorboard)

    def say(step: int, message: str) -> None:
        logger.info(message)
        writer.write_message(step, message)

    try:
        latest = checkpointer.latest_step()
        if latest is not None:
            state = checkpointer.restore(latest, state)
            say(latest, f"restored step {latest} from {checkpointer.directory / str(latest)}")
        start_step = int(jax.device_get(state.step))
        if start_step >= loop.total_steps:
            say(start_step, f"step {start_step} ≥ total_steps={loop.total_steps}: nothing to train")
            return state
        say(start_step, f"starting at step {start_step} of {loop.total_steps}")

        history: list[dict] = []
        last_log_time, last_log_step = time.perf_counter(), start_step
        step = start_step
        progress = tqdm(
            total=loop.total_steps, initial=start_step, desc="train", disable=not loop.progress, dynamic_ncols=True
        )
        try:
            for step in range(start_step, loop.total_steps):
                batch = batch_fn(step)
                if shard_fn is not None:
                    batch = shard_fn(batch)
                state, metrics = update_fn(state, batch)
                history.append(metrics)
                done = step + 1
                progress.update(1)

                if loop.log_every and (done % loop.log_every == 0 or done == loop.total_steps):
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
                    eval_metrics = eval_fn(state)
                    if eval_metrics:
                        writer.write_scalars(done, eval_metrics, split="eval")

                checkpointer.save(done, state)
        except KeyboardInterrupt:
            if _is_deleted(state):
                say(step, "interrupted inside an update: no consistent state to save")
            else:
                done = int(jax.device_get(state.step))
                checkpointer.save(done, state, force=True)
                checkpointer.wait_until_finished()
                say(done, f"interrupted: saved step {done} to {checkpointer.directory}")
            raise
        finally:
            progress.close()

        checkpointer.save(loop.total_steps, state, force=True)
        checkpointer.wait_until_finished()
        say(loop.total_steps, f"finished at step {loop.total_steps}; checkpoint in {checkpointer.directory}")
        return state
    finally:
        checkpointer.close()
        writer.close()
