"""A warm `t2lm generate` against Python + JAX start-up, side by side in one run.

    python3 experiments/bench/warm_cli.py [--repeats 3] [--out experiments/results/warm_cli.md]

Times, as subprocesses of this script, in one run: `python3 -c "import jax, flax.linen"`; the README's
`t2lm generate` (three sentences, 12 s of motion) with a fresh cache folder (cold: nothing compiled, no
program stored), then again (warm: the programs read from the program store, `t2lm_jax.programs`, and their
executables from the compilation cache), once with --formats=npy and once with the default formats
(npy,gif,bvh,html); and --formats=npy cold and warm with the program store off (T2LM_PROGRAMS=off: every
program traced, warm its executable read from the compilation cache: how `t2lm` ran before the store). Each
figure is the median of `--repeats` runs; the warm/import ratio is the target (<= 2).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

README_ARGS = ["generate", "--text=a person raises both arms up high.", "--length=60",
               "--text=the person walks forward.", "--length=100", "--text=a person does two deep squats.",
               "--length=80", "--overwrite"]


def seconds(command: list[str], env: dict) -> float:
    start = time.perf_counter()
    done = subprocess.run(command, env=env, capture_output=True, text=True)
    elapsed = time.perf_counter() - start
    if done.returncode:
        sys.exit(f"{' '.join(command)} failed:\n{done.stderr[-2000:]}")
    return elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", default="experiments/results/warm_cli.md")
    args = parser.parse_args()
    python = sys.executable
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ)
        runs = [("npy", "on"), ("npy", "off"), ("npy,gif,bvh,html", "on")]
        times = {(run, state): [] for run in runs for state in ("cold", "warm")}
        import_times = []
        for repeat in range(args.repeats):  # the commands interleaved: a change of the machine's load hits all
            import_times.append(seconds([python, "-c", "import jax, flax.linen"], env))
            for formats, store in runs:
                run_env = dict(env, T2LM_JAX_CACHE=str(Path(tmp) / f"cache_{formats}_{store}_{repeat}"),
                               T2LM_PROGRAMS=store)
                command = [python, "-m", "t2lm_jax.cli", *README_ARGS, f"--out={Path(tmp) / 'out'}",
                           f"--formats={formats}"]
                times[(formats, store), "cold"].append(seconds(command, run_env))
                times[(formats, store), "warm"].append(seconds(command, run_env))
        imports = statistics.median(import_times)
        rows.append(("python3 -c \"import jax, flax.linen\"", imports))
        for formats, store in runs:
            label = f"t2lm generate (README) --formats={formats}{', program store off' if store == 'off' else ''}"
            for state in ("cold", "warm"):
                rows.append((f"{label}, {state} cache", statistics.median(times[(formats, store), state])))
    lines = ["# Warm CLI against Python + JAX start-up", "",
             f"`python3 experiments/bench/warm_cli.py --repeats {args.repeats}` (medians of {args.repeats} runs, "
             f"one run of the script, {os.cpu_count()} CPU cores):", "",
             "| command | seconds | / import |", "|---|---:|---:|"]
    for name, value in rows:
        lines.append(f"| {name} | {value:.2f} | {value / imports:.2f} |")
    Path(args.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
