"""Timing one jitted train update (shared by vqvae_step.py and t2m_step.py): XLA's FLOP count, the first
(compiling) call, then `steps` timed calls."""

from __future__ import annotations

import time

import jax


def time_update(update, state, batch, steps: int):
    """(state, TFLOP per step by XLA's cost analysis, first-call seconds, [seconds of each timed step])."""
    cost = update.lower(state, batch).compile().cost_analysis()
    cost = cost[0] if isinstance(cost, (list, tuple)) else cost
    tflop = float(cost.get("flops", float("nan"))) / 1e12 if cost else float("nan")
    start = time.perf_counter()
    state, metrics = update(state, batch)
    jax.block_until_ready(metrics)
    first = time.perf_counter() - start
    times = []
    for _ in range(steps):
        start = time.perf_counter()
        state, metrics = update(state, batch)
        jax.block_until_ready(metrics)
        times.append(time.perf_counter() - start)
    return state, tflop, first, times
