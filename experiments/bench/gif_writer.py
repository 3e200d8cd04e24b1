"""Time of `render_gif` (and of its frame drawing) on the README's motion: 240 frames, three sentences.

    python3 experiments/bench/gif_writer.py [--joints runs/readme/joints.npy] [--repeats 3]

Without --joints the motion is generated first by the bundled model (seed 0, the README stream). Prints the
median seconds of `--repeats` calls of the frame drawing alone and of the whole GIF (drawing, palette,
quantisation, writing), after one untimed call (fonts, imports).
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

SEGMENTS = [("a person raises both arms up high.", 0, 60), ("the person walks forward.", 60, 160),
            ("a person does two deep squats.", 160, 240)]


def readme_joints() -> np.ndarray:
    from t2lm_jax.generate import Generator, Prompt

    generator = Generator.load()
    motion = generator.generate([Prompt(text, end - start) for text, start, end in SEGMENTS], seed=0)
    return np.asarray(motion.joints)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--joints", default=None)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    from t2lm_jax.render import stick

    joints = np.load(args.joints) if args.joints else readme_joints()
    skeleton = stick._skeleton(joints, None)
    picks = range(0, len(joints), stick.gif_stride(len(joints), 20.0, 400))

    def draw():
        stick._draw_frames(joints, skeleton, SEGMENTS, 20.0, picks, title=None, view="auto", elevation=15.0,
                           azimuth=-60.0, size=None, dpi=100)

    with tempfile.TemporaryDirectory() as tmp:
        def gif():
            stick.render_gif(joints, Path(tmp) / "motion.gif", segments=SEGMENTS)

        timings = {}
        for name, call in (("draw frames", draw), ("render_gif", gif)):
            call()
            times = []
            for _ in range(args.repeats):
                start = time.perf_counter()
                call()
                times.append(time.perf_counter() - start)
            timings[name] = times
    for name, times in timings.items():
        print(f"{name}: {statistics.median(times):.3f} s median of {args.repeats} "
              f"({', '.join(f'{t:.3f}' for t in times)}); {len(picks)} frames")


if __name__ == "__main__":
    main()
