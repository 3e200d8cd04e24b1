"""Editing one sentence of a 100-sentence stream against regenerating the whole stream, side by side.

    python3 experiments/bench/edit.py [--sentences 100] [--repeats 3]

The bundled demo model; sentences cycle through eight prompts of 40-120 frames. Timed after one untimed call
of each (compilation): `Generator.generate` of the whole stream (every sentence sampled, one decode), and
`MotionSession.replace` of sentences near the start, the middle and the end (one sentence sampled, the
frames its codes reach decoded). Prints the medians and their ratio, and the frames each edit re-decoded.
"""

from __future__ import annotations

import argparse
import statistics
import time

from t2lm_jax.edit import MotionSession
from t2lm_jax.generate import Generator, Prompt

TEXTS = [("a person walks forward.", 100), ("a person raises both arms up high.", 60),
         ("a person does two deep squats.", 80), ("a person waves with the right hand.", 64),
         ("a person turns around to the left.", 72), ("a person jumps twice.", 48),
         ("a person runs forward.", 120), ("a person kicks with the left leg.", 40)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sentences", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    generator = Generator.load()
    prompts = [Prompt(*TEXTS[i % len(TEXTS)]) for i in range(args.sentences)]
    motion = generator.generate(prompts, seed=0)
    full = []
    for repeat in range(args.repeats):
        start = time.perf_counter()
        motion = generator.generate(prompts, seed=repeat)
        full.append(time.perf_counter() - start)
    positions = [1, args.sentences // 2, args.sentences - 2]
    MotionSession(generator, motion).replace(positions[1], "a person jumps twice.", 48)  # compile
    edits, reports = [], []
    for repeat in range(args.repeats):
        for position in positions:
            session = MotionSession(generator, motion)
            start = time.perf_counter()
            report = session.replace(position, "a person jumps twice.", 48, seed=repeat)
            edits.append(time.perf_counter() - start)
            reports.append(report)
    frames = motion.num_frames
    print(f"{args.sentences} sentences, {frames} frames ({frames / 20:.0f} s at 20 fps), bundled demo model")
    print(f"regenerate the whole stream: {statistics.median(full):.3f} s median of {len(full)} "
          f"({', '.join(f'{t:.3f}' for t in full)})")
    print(f"replace one sentence (sentences {', '.join(str(p + 1) for p in positions)}): "
          f"{statistics.median(edits):.3f} s median of {len(edits)} ({', '.join(f'{t:.3f}' for t in edits)})")
    print(f"frames re-decoded per edit: {sorted({r.decoded_frames for r in reports})} of {frames}")
    print(f"regenerate / edit: {statistics.median(full) / statistics.median(edits):.1f}")


if __name__ == "__main__":
    main()
