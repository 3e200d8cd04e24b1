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

from step_timing import best_seconds, matmul_ceiling_gflops, read_bandwidth_gbs

from t2lm_jax.configs import t2m as t2m_configs
from t2lm_jax.models.text2code import Text2Code, init_text2code, step_mask, text2code_config
from t2lm_jax.sampler import CodeSampler, SamplingConfig

STEPS = 49
ROUNDS = 3  # alternations of the sampler's timing and its roofline's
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


def bench_config(name: str = "paper"):
    """The bench's Text2CodeConfig: the `name` text2code config's model with MiniLM text, the paper VQ-VAE's K
    and C, 196 frames / 4 code steps at most."""
    return text2code_config(t2m_configs.get_config(name).model, text_dim=384, num_books=2, codebook_size=256,
                            max_code_len=STEPS)


def bench_input(cfg, batch: int):
    """(random text embeddings [batch, text_dim], STEPS code steps for each sentence): the bench's input."""
    return jax.random.normal(jax.random.PRNGKey(batch), (batch, cfg.text_dim)), np.full((batch,), STEPS, np.int32)


def compare_decoders(cfg, params, text_emb, lengths, repeats: int, full_repeats: int):
    """`timed` (first, best, codes) of greedy `CodeSampler.sample` (best of `repeats`) and the same of
    `full_recompute_greedy` (best of `full_repeats`), on the same inputs."""
    greedy = SamplingConfig(method="greedy")
    scan = timed(lambda: CodeSampler(cfg, params).sample(text_emb, lengths, jax.random.PRNGKey(0), greedy), repeats)
    full = timed(lambda: full_recompute_greedy(cfg, params, text_emb, jnp.asarray(lengths), STEPS), full_repeats)
    return scan, full


def sampler_matmuls(cfg, batch: int, steps: int) -> dict[str, list[tuple[int, int, int, int]]]:
    """The sampler's block matmuls as (rows, inner, outer, count): "h1" runs once over batch x (prefix + steps)
    rows (text and token projections, then per layer q, k, v, out and the two MLP products), "h2_step" once
    per code step over `batch` rows (the input projection, the same per layer, the K x C heads)."""
    width, inner = cfg.width, cfg.h1.mlp_dim

    def layers(rows, count):
        return [(rows, width, width, 4 * count), (rows, width, inner, count), (rows, inner, width, count)]

    h1 = [(batch, cfg.text_dim, width, 1)] + layers(batch * (cfg.h1_prefix + steps), cfg.h1.num_layers)
    if cfg.text_tokens:
        h1.append((batch * cfg.text_tokens, cfg.token_width, width, 1))
    h2_step = ([(batch, 2 * width, width, 1)] + layers(batch, cfg.h2.num_layers)
               + [(batch, width, cfg.num_books * cfg.codebook_size, 1)])
    return {"h1": h1, "h2_step": h2_step}


def _flop(matmuls) -> float:
    return sum(2.0 * rows * inner * outer * count for rows, inner, outer, count in matmuls)


def streamed_step_seconds(matmuls, steps: int, repeats: int = 5) -> float:
    """Best seconds of `steps` code steps of only the step's matmuls, in its order, each with its own weight
    matrix (all of them read from memory every step, as the sampler must), chained so none is hoisted."""
    keys = iter(jax.random.split(jax.random.PRNGKey(7), 1 + sum(count for *_, count in matmuls)))
    weights = [0.02 * jax.random.normal(next(keys), (inner, outer)) for _, inner, outer, count in matmuls
               for _ in range(count)]
    rows = matmuls[0][0]
    start = jax.random.normal(next(keys), (rows, max(inner for _, inner, _, _ in matmuls)))

    @jax.jit
    def run(weights, start):
        def step(_, x):
            total = 0.0
            for weight in weights:
                total = total + jnp.sum(x[:, :weight.shape[0]] @ weight)
            return x + 1e-9 * total
        return jax.lax.fori_loop(0, steps, step, start)

    return best_seconds(run, weights, start, repeats=repeats)


def block_matmul_roofline(cfg, batch: int, steps: int) -> dict:
    """Seconds the sampler's block matmuls need on this device, measured now: "hot" = each matmul at the
    GFLOP/s of its own shape (`matmul_ceiling_gflops(rows, inner, outer)`: one weight matrix, repeated), H1
    once plus H2's step `steps` times; "streamed" = H1 as hot plus `streamed_step_seconds` of H2's steps (every
    weight matrix its own, as the sampler reads them). Also the GFLOP of each part."""
    matmuls = sampler_matmuls(cfg, batch, steps)
    rates = {shape: matmul_ceiling_gflops(*shape) for shape in {m[:3] for part in matmuls.values() for m in part}}
    hot = {part: sum(2.0 * r * i * o * c / (rates[(r, i, o)] * 1e9) for r, i, o, c in ms)
           for part, ms in matmuls.items()}
    streamed_h2 = streamed_step_seconds(matmuls["h2_step"], steps)
    return {"h1_gflop": _flop(matmuls["h1"]) / 1e9, "h2_gflop": steps * _flop(matmuls["h2_step"]) / 1e9,
            "hot_s": hot["h1"] + steps * hot["h2_step"], "streamed_s": hot["h1"] + streamed_h2,
            "h1_hot_s": hot["h1"], "h2_hot_s": steps * hot["h2_step"], "h2_streamed_s": streamed_h2,
            "rates": {f"[{r}, {i}] @ [{i}, {o}]": rate for (r, i, o), rate in sorted(rates.items())}}


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--full-repeats-32", type=int, default=3,
                        help="repeats of the (slow) full recomputation at batch 32")
    args = parser.parse_args()
    cfg = bench_config("paper")
    params = init_text2code(cfg, jax.random.PRNGKey(0))
    ceiling, bandwidth = matmul_ceiling_gflops(), read_bandwidth_gbs()
    # The matmuls of one sampling step at 32 sentences: [32, width] @ [width, 4 width] (the MLP's first layer).
    step_ceiling = matmul_ceiling_gflops(32, cfg.width, 4 * cfg.width)
    param_bytes = sum(leaf.size * leaf.dtype.itemsize for leaf in jax.tree_util.tree_leaves(params))
    # What a code step must read: H2's matrices (its input projection, blocks and heads), float32.
    step_bytes = 4 * sum(inner * outer * count for _, inner, outer, count in sampler_matmuls(cfg, 1, STEPS)["h2_step"])
    print(f"matmul ceiling {ceiling:.1f} GFLOP/s, read bandwidth {bandwidth:.1f} GB/s, "
          f"[32, {cfg.width}] @ [{cfg.width}, {4 * cfg.width}] matmul {step_ceiling:.1f} GFLOP/s, "
          f"parameters {param_bytes / 1e6:.1f} MB, H2's matrices {step_bytes / 1e6:.1f} MB", flush=True)
    rows, work = [], []
    for batch in (1, 32):
        text_emb, lengths = bench_input(cfg, batch)
        full_repeats = args.full_repeats_32 if batch > 1 else args.repeats
        (scan_first, scan_best, scan_codes), (full_first, full_best, full_codes) = compare_decoders(
            cfg, params, text_emb, lengths, args.repeats, full_repeats)
        agree = float(np.mean(np.asarray(scan_codes) == np.asarray(full_codes)))
        # The sampler's useful work: one teacher-forced forward over the same steps (XLA's count; the KV cache
        # makes each step compute exactly its row of it). Weights read: all of them at every step.
        forward = jax.jit(lambda p, e, n, c: Text2Code(cfg).apply(p, e, n, c, deterministic=True))
        cost = forward.lower(params, text_emb, jnp.asarray(lengths),
                             jnp.zeros((batch, STEPS, cfg.num_books), jnp.int32)).compile().cost_analysis()
        cost = cost[0] if isinstance(cost, (list, tuple)) else cost
        gflop = float(cost["flops"]) / 1e9
        work.append((batch, gflop, gflop / scan_best, 100 * gflop / scan_best / ceiling,
                     step_bytes * STEPS / scan_best / 1e9, 100 * step_bytes * STEPS / scan_best / 1e9 / bandwidth))
        print(work[-1], flush=True)
        steps = batch * STEPS
        rows.append((batch, steps / scan_best, scan_best, scan_first, steps / full_best, full_best, full_first,
                     full_best / scan_best, agree))
        print(rows[-1], flush=True)

    # The sampler and its roofline timed in alternation, ROUNDS times, each figure the best of its rounds: a
    # change of the machine's speed during the run then reaches both sides of the ratio.
    text_emb, lengths = bench_input(cfg, 32)
    greedy, sampler = SamplingConfig(method="greedy"), CodeSampler(cfg, params)
    sampler_s, rounds = rows[-1][2], []
    for _ in range(ROUNDS):
        sampler_s = min(sampler_s, timed(lambda: sampler.sample(text_emb, lengths, jax.random.PRNGKey(0), greedy),
                                         args.repeats)[1])
        rounds.append(block_matmul_roofline(cfg, 32, STEPS))
    roofline = {key: min(r[key] for r in rounds) for key in rounds[0] if key.endswith("_s")}
    roofline.update({key: rounds[0][key] for key in ("h1_gflop", "h2_gflop")})
    roofline["rates"] = {name: max(r["rates"][name] for r in rounds) for name in rounds[0]["rates"]}
    roofline["hot_s"] = roofline["h1_hot_s"] + roofline["h2_hot_s"]
    roofline["streamed_s"] = roofline["h1_hot_s"] + roofline["h2_streamed_s"]
    print(roofline, flush=True)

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
        f"parameters {param_bytes / 1e6:.1f} MB, of which H2's matrices ({step_bytes / 1e6:.1f} MB) are read once "
        "per code step. Work = XLA's FLOP count of one "
        "teacher-forced forward over the same steps.",
        "",
        "| sentences | GFLOP per call | GFLOP/s | % of matmul ceiling | % of the step-shape matmul | "
        "weight reads GB/s | % of read bandwidth |",
        "|---|---|---|---|---|---|---|",
    ]
    for b, gflop, rate, share, reads, read_share in work:
        lines.append(f"| {b} | {gflop:.2f} | {rate:.1f} | {share:.0f}% | {100 * rate / step_ceiling:.0f}% | "
                     f"{reads:.1f} | {read_share:.0f}% |")
    lines += [
        "",
        "## Against the roofline of its own block matmuls (32 sentences)",
        "",
        f"The sampler's matmuls at 32 sentences (`sampler_matmuls`): H1 once over 32 x {cfg.h1_prefix + STEPS} "
        f"rows ({roofline['h1_gflop']:.1f} GFLOP), H2's 32-row step {STEPS} times ({roofline['h2_gflop']:.1f} "
        f"GFLOP), each timed in this run at its own shape (`block_matmul_roofline`), in {ROUNDS} rounds "
        "alternating with the sampler's own timing, each figure the best of its rounds. 'Hot' gives every shape the "
        "rate of one jitted product repeated on the same weights; 'streamed' times H2's steps as a chain of "
        "only its matmuls with every weight matrix its own, read from memory each step as the sampler must "
        f"({step_bytes / 1e6:.1f} MB of H2's matrices per step).",
        "",
        "| roofline | H1 s | H2 s | total s | sampler s | sampler / roofline |",
        "|---|---:|---:|---:|---:|---:|",
        f"| hot (each shape's own rate) | {roofline['h1_hot_s']:.4f} | {roofline['h2_hot_s']:.4f} | "
        f"{roofline['hot_s']:.4f} | {sampler_s:.4f} | {100 * roofline['hot_s'] / sampler_s:.0f}% |",
        f"| streamed (H2's weights read every step) | {roofline['h1_hot_s']:.4f} | "
        f"{roofline['h2_streamed_s']:.4f} | {roofline['streamed_s']:.4f} | {sampler_s:.4f} | "
        f"{100 * roofline['streamed_s'] / sampler_s:.0f}% |",
        "",
        "Shape rates (GFLOP/s): " + ", ".join(f"{name} {rate:.1f}" for name, rate in roofline["rates"].items()),
    ]
    text = "\n".join(lines) + "\n"
    print(text)
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(text)


if __name__ == "__main__":
    main()
