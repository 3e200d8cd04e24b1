"""Live mode (`t2lm_jax.live.LiveSession`) on the bundled demo model: submit-to-first-frame latency and
frames per second, for 1 and 8 sessions.

    nice -n 10 python3 experiments/bench/live_stream.py [--sessions 1 8] [--pull 16] [--submits 3]

Sessions run in one process, round-robin in one thread: each round calls `next_frames(pull)` once on every
session (a consumer pulling as fast as it can, shared by all sessions). Each session pulls `--warm` frames of
idle motion, then submits a sentence, pulls until that sentence's first frame has been returned (the latency:
wall time from `submit` returning to the `next_frames` call that returns the frame; and in frames of motion
produced in between), pulls until the sentence has played, and submits the next one (`--submits` in all).
Frames/s counts every frame of every session over the whole timed run; "x real time" divides it by 20 fps
(aggregate over the sessions, and per session). A warm-up session (not timed) compiles the decoder window and
the sampler lengths first. Writes experiments/results/live_stream.md.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

SENTENCES = [("a person waves with the right hand.", 60), ("a person jumps up and down.", 60),
             ("a person walks forward.", 80), ("a person kicks with the left leg.", 60),
             ("a person raises both arms.", 60), ("a person squats down and stands up.", 80)]


def run(generator, sessions: int, pull: int, submits: int, warm: int, chunk_codes: int, idle_frames: int,
        seed: int) -> dict:
    """Times `sessions` round-robin sessions; returns the measurements."""
    from t2lm_jax.live import LiveSession

    live = [LiveSession(generator, seed=seed + i, chunk_codes=chunk_codes, idle_frames=idle_frames)
            for i in range(sessions)]
    state = [{"submitted": 0, "waiting": None, "playing": None, "at": 0.0, "produced_at": 0} for _ in live]
    latencies_s, latencies_frames, call_s = [], [], []
    frames = 0
    start = time.perf_counter()
    while any(s["submitted"] < submits or s["waiting"] is not None or s["playing"] is not None for s in state):
        for session, s in zip(live, state):
            if s["waiting"] is None and s["playing"] is None and s["submitted"] < submits \
                    and session.frames_produced >= warm:
                text, length = SENTENCES[(s["submitted"] + len(latencies_s)) % len(SENTENCES)]
                s["produced_at"] = session.frames_produced
                s["waiting"] = session.submit(text, length)
                s["at"] = time.perf_counter()
                s["submitted"] += 1
            before = time.perf_counter()
            chunk = session.next_frames(pull)
            after = time.perf_counter()
            call_s.append(after - before)
            frames += chunk.num_frames
            if s["waiting"] is not None and s["waiting"] in chunk.sentence:
                entry = session.sentence(s["waiting"])
                latencies_s.append(after - s["at"])
                latencies_frames.append(entry.start - s["produced_at"])
                s["playing"], s["waiting"] = entry.end, None
            if s["playing"] is not None and session.frames_produced >= s["playing"]:
                s["playing"] = None
    wall = time.perf_counter() - start
    buffered = max(session.buffered_code_steps for session in live)
    return dict(sessions=sessions, frames=frames, wall_s=wall, fps=frames / wall,
                latency_s=np.array(latencies_s), latency_frames=np.array(latencies_frames),
                call_s=np.array(call_s), buffered=buffered,
                logged=sum(len(session.sentences) for session in live))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sessions", type=int, nargs="+", default=[1, 8])
    parser.add_argument("--pull", type=int, default=10, help="frames per next_frames call")
    parser.add_argument("--submits", type=int, default=3, help="sentences submitted per session")
    parser.add_argument("--warm", type=int, default=60, help="idle frames before the first submission")
    parser.add_argument("--chunk_codes", type=int, default=16)
    parser.add_argument("--idle_frames", type=int, default=40)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="experiments/results/live_stream.md")
    args = parser.parse_args(argv)

    import jax

    from t2lm_jax.generate import FPS, Generator
    from t2lm_jax.live import LiveSession

    generator = Generator.load()
    decoder = generator.model.decoder
    began = time.perf_counter()
    warmup = LiveSession(generator, seed=10_000, chunk_codes=args.chunk_codes, idle_frames=args.idle_frames)
    last = [warmup.submit(text, length) for text, length in SENTENCES][-1]
    until = warmup.sentence(last).end + 120
    while warmup.frames_produced < until:
        warmup.next_frames(args.pull)
    warm_s = time.perf_counter() - began

    rows = [run(generator, n, args.pull, args.submits, args.warm, args.chunk_codes, args.idle_frames, args.seed)
            for n in args.sessions]
    step, radius = decoder.frames_per_code, decoder.receptive_field
    lines = [
        "# Live mode: submit-to-first-frame latency and throughput",
        "",
        "Command: `" + " ".join(["nice -n 10 python3 experiments/bench/live_stream.py",
                                 *(sys.argv[1:] if argv is None else argv)]) + "`",
        "",
        f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, JAX {jax.__version__} on "
        f"{jax.default_backend()} ({jax.devices()[0].device_kind}); shared with a background training job, so "
        f"times are upper bounds. Model: the bundled demo model (l = {step} frames per code step, decoder "
        f"receptive field r = {radius} code steps). Sessions: idle sentence {args.idle_frames} frames, "
        f"chunk_codes {args.chunk_codes}, `next_frames({args.pull})` per call; {args.submits} sentences of 60-80 "
        f"frames submitted per session, each after the previous one played, the first after {args.warm} frames. "
        f"Several sessions run round-robin in one thread of one process (one `next_frames` call per session per "
        f"round). Warm-up (compilation, untimed): {warm_s:.1f} s.",
        "",
        "| sessions | frames | wall s | frames/s | x real time (all) | x real time (each) | latency s median | "
        "latency s max | latency frames | next_frames ms mean | next_frames ms max | code steps held (max) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        lat, lat_f, calls = row["latency_s"], row["latency_frames"], row["call_s"] * 1e3
        lines.append(
            f"| {row['sessions']} | {row['frames']} | {row['wall_s']:.2f} | {row['fps']:.0f} | "
            f"{row['fps'] / FPS:.1f} | {row['fps'] / FPS / row['sessions']:.1f} | {np.median(lat):.3f} | "
            f"{lat.max():.3f} | {lat_f.min()}-{lat_f.max()} | {calls.mean():.1f} | {calls.max():.1f} | "
            f"{row['buffered']} |")
    lines += [
        "",
        f"Latency in frames is the motion produced between `submit` and the sentence's first frame: l * "
        f"(ceil(n / l) + r) - n for a submission after n frames, {radius * step} to {radius * step + step - 1} "
        f"frames ({radius * step / FPS:.2f} to {(radius * step + step - 1) / FPS:.2f} s of motion), fixed by the "
        f"decoder's receptive field (every frame produced already depends on the next r code steps), not by "
        f"idle_frames. The wall-clock latency is what a consumer that pulls as fast as it can sees; one that "
        f"plays at 20 fps sees the motion latency. next_frames max includes the calls that sample a sentence.",
        "",
    ]
    Path(args.out).write_text("\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
