"""Streaming decode with the PAPER-config decoder (random init) on this machine: 10k vs 100k frames.

    python3 experiments/bench/streaming_decode.py [--chunk 256] [--frames 10000 100000]

Each stream length runs in its own subprocess, so peak RSS (resource.getrusage ru_maxrss) is per run. The
worker consumes `t2lm_jax.decode.MotionDecoder.stream` over random codes fed lazily in 64-code chunks and drops
the output chunks (as a renderer/writer would); it records wall time (compilation included, and without it:
the first window timed separately), peak RSS and the tracemalloc peak of host Python/numpy allocations. For the
first (shortest) stream it also runs the one-shot `VQVAE.decode` AFTER the streaming measurement (RSS peak
recorded separately) and reports max |streaming - full|. Results go to experiments/results/streaming_decode.md.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np


def worker(frames: int, chunk: int, compare: bool) -> dict:
    import jax
    import jax.numpy as jnp

    from t2lm_jax import decode as decoding
    from t2lm_jax.configs import vqvae as vqvae_configs
    from t2lm_jax.models import VQVAE, QuantizerConfig, VQVAEConfig, decoder_receptive_field

    traces = []

    def counted_window_decode(*args):  # the module's window decode, counting its traces
        traces.append(1)
        return decoding._decode_codes_impl(*args)

    decoding._window_decode = jax.jit(counted_window_decode, static_argnums=0)

    vqvae = VQVAE(VQVAEConfig.from_mapping(vqvae_configs.get_config("paper").model), QuantizerConfig())
    params, extra = vqvae.init(jax.random.PRNGKey(0))
    # N(0, 1) codebook entries instead of the ±1/C init, so the decoded motion is not near-constant.
    params["codebooks"] = jax.random.normal(jax.random.PRNGKey(1), params["codebooks"].shape)
    decoder = decoding.MotionDecoder.of(vqvae, params, extra, np.zeros(vqvae.model.input_dim, np.float32),
                                        np.ones(vqvae.model.input_dim, np.float32))
    codes_total = frames // vqvae.model.frames_per_code
    seed = 1234

    def lazy_codes():
        rng = np.random.default_rng(seed)
        remaining = codes_total
        while remaining:
            size = min(64, remaining)
            remaining -= size
            yield rng.integers(0, vqvae.quantizer.codebook_size, size=(size, vqvae.quantizer.num_books))

    rss_before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    stats: dict = {}
    kept = [] if compare else None
    tracemalloc.start()
    start = time.perf_counter()
    first_window_s = None
    out_frames = 0
    for piece in decoder.stream(lazy_codes(), chunk_codes=chunk, stats=stats, normalized=True):
        if first_window_s is None:
            first_window_s = time.perf_counter() - start
        out_frames += len(piece)
        if kept is not None:
            kept.append(piece)
    wall = time.perf_counter() - start
    _, py_peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    rss_stream = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    result = dict(frames=frames, out_frames=out_frames, codes=codes_total, chunk=chunk,
                  radius=decoder_receptive_field(vqvae.model), window=stats["window_codes"],
                  windows=stats["windows"], max_buffer_codes=stats["max_buffer_codes"], wall_s=wall,
                  first_window_s=first_window_s,
                  traces=len(traces),
                  rss_before_mib=rss_before / 1024, rss_peak_stream_mib=rss_stream / 1024,
                  tracemalloc_peak_mib=py_peak / 2**20, platform=jax.devices()[0].platform)
    if compare:
        # tracemalloc peak above includes the kept output chunks (needed for the comparison).
        streamed = np.concatenate(kept)
        codes = np.concatenate(list(lazy_codes()))
        start = time.perf_counter()
        full = np.asarray(jax.jit(vqvae.decode)(params, extra, jnp.asarray(codes)[None])[0])
        result["full_decode_s"] = time.perf_counter() - start
        result["rss_peak_after_full_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        result["max_abs_diff"] = float(np.abs(streamed - full).max())
        result["full_abs_max"] = float(np.abs(full).max())
        result["full_std"] = float(full.std(axis=0).mean())
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--chunk", type=int, default=256)
    parser.add_argument("--frames", type=int, nargs="+", default=[10000, 100000])
    parser.add_argument("--worker", type=int, default=None, help=argparse.SUPPRESS)
    parser.add_argument("--compare", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker is not None:
        print(json.dumps(worker(args.worker, args.chunk, args.compare)))
        return
    results = []
    for index, frames in enumerate(args.frames):
        command = [sys.executable, __file__, "--worker", str(frames), "--chunk", str(args.chunk)]
        if index == 0:
            command.append("--compare")
        output = subprocess.run(command, check=True, capture_output=True, text=True).stdout
        results.append(json.loads(output.strip().splitlines()[-1]))
        print(json.dumps(results[-1]))
    lines = [
        "# Streaming decode, paper-config decoder (random init), CPU",
        "",
        f"`python3 experiments/bench/streaming_decode.py --chunk {args.chunk}`; machine: {platform.machine()}, "
        f"{os.cpu_count()} CPU(s), jax platform {results[0]['platform']}. Decoder width 512, d 512, depth 3, "
        f"l = 4; codebooks N(0, 1) (K = 2, C = 256); random codes fed in 64-code chunks; output chunks dropped "
        f"after counting. r = {results[0]['radius']} code steps, window W = chunk + 2r = {results[0]['window']} "
        "code steps. Each stream length in its own process.",
        "",
        "| frames | codes | windows | wall (s) | first window incl. compile (s) | peak RSS (MiB) | "
        "tracemalloc peak (MiB) | max code buffer | compilations |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in results:
        lines.append(f"| {r['frames']} | {r['codes']} | {r['windows']} | {r['wall_s']:.2f} | "
                     f"{r['first_window_s']:.2f} | {r['rss_peak_stream_mib']:.0f} | "
                     f"{r['tracemalloc_peak_mib']:.2f} | {r['max_buffer_codes']} | {r['traces']} |")
    first = results[0]
    lines += [
        "",
        f"Peak RSS is ru_maxrss of the worker process (includes the JAX runtime and parameters; "
        f"{first['rss_before_mib']:.0f} MiB before streaming in the {first['frames']}-frame run). "
        f"The {first['frames']}-frame run keeps its output for the comparison, so its tracemalloc peak "
        "includes the whole output; the others drop it.",
        "",
        f"Equality on {first['frames']} frames: max |streaming - full decode| = {first['max_abs_diff']:.3g} "
        f"(full decode max |x| = {first['full_abs_max']:.3g}, mean per-dim std {first['full_std']:.3g}); "
        f"one-shot jitted full decode took {first['full_decode_s']:.2f} s (compile included), peak RSS after it "
        f"{first['rss_peak_after_full_mib']:.0f} MiB. The 100k-frame full decode was not run.",
    ]
    out = Path(__file__).resolve().parents[1] / "results" / "streaming_decode.md"
    out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
