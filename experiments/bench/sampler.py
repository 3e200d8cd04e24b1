"""Code-sampler throughput: scan + KV cache (`CodeSampler.sample`, greedy) vs full recomputation (a jitted loop that
re-runs the whole teacher-forced Text2Code model once per code step), PAPER config, random init, 49 code
steps per sentence, batches of 1 and 32. Both timed after compilation, side by side in one run.

Usage: python experiments/bench/sampler.py [--repeats N]; writes experiments/results/sampler_bench.md.
"""

from __future__ import annotations

import argparse
import functools
import pathlib
import platform
import time

import jax
import jax.numpy as jnp
import numpy as np

from step_timing import matmul_ceiling_gflops, read_bandwidth_gbs

from t2lm_jax.configs import t2m as t2m_configs
from t2lm_jax.models.text2code import Text2Code, init_text2code, step_mask, text2code_config
from t2lm_jax.sampler import CodeSampler, SamplingConfig

STEPS = 49
RESULTS = pathlib.Path(__file__).resolve().parents[1] / "results" / "sampler_bench.md"


@functools.partial(jax.jit, static_argnums=(0, 4))
def full_recompute_greedy(cfg, params, text_emb, lengths, num_steps):
    """Greedy decode that re-runs the full teacher-forced model (H1 + H2 over all T steps) at every step."""
    model = Text2Code(cfg)
    codes = jnp.zeros((text_emb.shape[0], num_steps, cfg.num_books), jnp.int32)

    def body(t, codes):
        logits = model.apply(params, text_emb, lengths, codes, deterministic=True)
        step = jax.lax.dynamic_index_in_dim(logits, t, axis=1, keepdims=False)
        return jax.lax.dynamic_update_index_in_dim(codes, jnp.argmax(step, -1).astype(jnp.int32), t, axis=1)

    codes = jax.lax.fori_loop(0, num_steps, body, codes)
    return jnp.where(step_mask(lengths, num_steps)[..., None], codes, 0)


def timed(fn, repeats):
    """(compile+first-call seconds, best seconds of `repeats` later calls, last output)."""
    start = time.perf_counter()
    out = jax.block_until_ready(fn())
    first = time.perf_counter() - start
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        out = jax.block_until_ready(fn())
        best = min(best, time.perf_counter() - start)
    return first, best, out


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--full-repeats-32", type=int, default=3,
                        help="repeats of the (slow) full recomputation at batch 32")
    args = parser.parse_args()
    cfg = text2code_config(t2m_configs.get_config("paper").model, text_dim=384, num_books=2, codebook_size=256,
                           max_code_len=49)  # MiniLM text, the paper VQ-VAE's K and C, 196 frames / 4
    params = init_text2code(cfg, jax.random.PRNGKey(0))
    greedy = SamplingConfig(method="greedy")
    ceiling, bandwidth = matmul_ceiling_gflops(), read_bandwidth_gbs()
    # The matmuls of one sampling step at 32 sentences: [32, width] @ [width, 4 width] (the MLP's first layer).
    step_ceiling = matmul_ceiling_gflops(32, cfg.width, 4 * cfg.width)
    param_bytes = sum(leaf.size * leaf.dtype.itemsize for leaf in jax.tree_util.tree_leaves(params))
    print(f"matmul ceiling {ceiling:.1f} GFLOP/s, read bandwidth {bandwidth:.1f} GB/s, "
          f"[32, {cfg.width}] @ [{cfg.width}, {4 * cfg.width}] matmul {step_ceiling:.1f} GFLOP/s, "
          f"parameters {param_bytes / 1e6:.1f} MB", flush=True)
    rows, work = [], []
    for batch in (1, 32):
        text_emb = jax.random.normal(jax.random.PRNGKey(batch), (batch, cfg.text_dim))
        lengths = np.full((batch,), STEPS, np.int32)
        scan_first, scan_best, scan_codes = timed(
            lambda: CodeSampler(cfg, params).sample(text_emb, lengths, jax.random.PRNGKey(0), greedy), args.repeats)
        full_repeats = args.full_repeats_32 if batch > 1 else args.repeats
        full_first, full_best, full_codes = timed(
            lambda: full_recompute_greedy(cfg, params, text_emb, jnp.asarray(lengths), STEPS), full_repeats)
        agree = float(np.mean(np.asarray(scan_codes) == np.asarray(full_codes)))
        # The sampler's useful work: one teacher-forced forward over the same steps (XLA's count; the KV cache
        # makes each step compute exactly its row of it). Weights read: all of them at every step.
        forward = jax.jit(lambda p, e, n, c: Text2Code(cfg).apply(p, e, n, c, deterministic=True))
        cost = forward.lower(params, text_emb, jnp.asarray(lengths),
                             jnp.zeros((batch, STEPS, cfg.num_books), jnp.int32)).compile().cost_analysis()
        cost = cost[0] if isinstance(cost, (list, tuple)) else cost
        gflop = float(cost["flops"]) / 1e9
        work.append((batch, gflop, gflop / scan_best, 100 * gflop / scan_best / ceiling,
                     param_bytes * STEPS / scan_best / 1e9, 100 * param_bytes * STEPS / scan_best / 1e9 / bandwidth))
        print(work[-1], flush=True)
        steps = batch * STEPS
        rows.append((batch, steps / scan_best, scan_best, scan_first, steps / full_best, full_best, full_first,
                     full_best / scan_best, agree))
        print(rows[-1], flush=True)

    header = ("| sentences | scan+KV code steps/s | scan+KV s/call | scan+KV first call s | full-recompute "
              "code steps/s | full-recompute s/call | full-recompute first call s | speed-up | codes equal |")
    lines = [
        "# Code sampler: scan + KV cache vs full recomputation",
        "",
        f"PAPER text2code config (width 512, H1/H2 3 layers x 16 heads, K=2, C=256), random init; greedy; "
        f"{STEPS} code steps per sentence (1 code step = K=2 codes). Backend: {jax.default_backend()} "
        f"({jax.devices()[0].device_kind}), {platform.processor() or platform.machine()}, jax {jax.__version__}. "
        f"Times are the best of {args.repeats} calls after compilation (full recomputation at 32 sentences: "
        f"best of {args.full_repeats_32}); 'first call' includes compilation. 'codes equal' = fraction of "
        "identical codes between the two decoders.",
        "",
        header,
        "|" + "---|" * 9,
    ]
    for b, sr, sb, sf, fr, fb, ff, speed, agree in rows:
        lines.append(f"| {b} | {sr:.0f} | {sb:.4f} | {sf:.2f} | {fr:.0f} | {fb:.4f} | {ff:.2f} | "
                     f"{speed:.1f}x | {agree:.3f} |")
    lines += [
        "",
        f"Achieved rates of the scan+KV sampler in the same run: matmul ceiling {ceiling:.1f} GFLOP/s (best jitted "
        f"float32 4096 x 4096 product), {step_ceiling:.1f} GFLOP/s for the step's own shape at 32 sentences "
        f"([32, {cfg.width}] @ [{cfg.width}, {4 * cfg.width}]), read bandwidth {bandwidth:.1f} GB/s (best "
        "jitted sum of 512 MB); "
        f"parameters {param_bytes / 1e6:.1f} MB, read once per code step. Work = XLA's FLOP count of one "
        "teacher-forced forward over the same steps.",
        "",
        "| sentences | GFLOP per call | GFLOP/s | % of matmul ceiling | % of the step-shape matmul | "
        "weight reads GB/s | % of read bandwidth |",
        "|---|---|---|---|---|---|---|",
    ]
    for b, gflop, rate, share, reads, read_share in work:
        lines.append(f"| {b} | {gflop:.2f} | {rate:.1f} | {share:.0f}% | {100 * rate / step_ceiling:.0f}% | "
                     f"{reads:.1f} | {read_share:.0f}% |")
    text = "\n".join(lines) + "\n"
    print(text)
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(text)


if __name__ == "__main__":
    main()
