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


def best_seconds(fn, *args, repeats: int = 5) -> float:
    """Best wall seconds of `repeats` calls of the jitted fn(*args), after one call that compiles it."""
    jax.block_until_ready(fn(*args))
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        jax.block_until_ready(fn(*args))
        best = min(best, time.perf_counter() - start)
    return best


def matmul_ceiling_gflops(m: int = 4096, k: int = 4096, n: int = 4096, repeats: int = 5,
                          flop_per_timing: float = 1e9) -> float:
    """GFLOP/s of the best of `repeats` jitted float32 [m, k] @ [k, n] products (at least one, about
    `flop_per_timing` FLOP of them per timing): the default 4096-cube is a CPU's practical ceiling for
    matmul-bound steps, measured in the same run as them; a step's own shapes give the ceiling at those shapes.
    A GPU needs a larger cube and tens of ms per timing (experiments/bench/run_all.py)."""
    a = jax.random.normal(jax.random.PRNGKey(0), (m, k), jax.numpy.float32)
    b = jax.random.normal(jax.random.PRNGKey(1), (k, n), jax.numpy.float32)
    calls = max(1, int(flop_per_timing // (2 * m * k * n)))

    @jax.jit
    def product(x, y):
        def body(i, acc):  # x shifted by i: a product XLA cannot hoist out of the loop
            return acc + (x + i.astype(jax.numpy.float32)) @ y
        return jax.lax.fori_loop(0, calls, body, jax.numpy.zeros((m, n), jax.numpy.float32))

    return 2.0 * m * k * n * calls / best_seconds(product, a, b, repeats=repeats) / 1e9


def read_bandwidth_gbs(megabytes: int = 512, repeats: int = 5) -> float:
    """GB/s of the best of `repeats` jitted sums over a float32 array of `megabytes` (read once each): the
    ceiling for the memory-bound steps (batch-1 sampling reads every weight once per step)."""
    count = megabytes * 2 ** 20 // 4
    a = jax.numpy.ones((count,), jax.numpy.float32)
    return count * 4 / best_seconds(jax.jit(jax.numpy.sum), a, repeats=repeats) / 1e9
