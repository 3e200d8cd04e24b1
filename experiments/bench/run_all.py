"""Every performance bench of the project in one run on one device, written as one results file (markdown tables
and the same rows as JSON).

    python3 experiments/bench/run_all.py --device=cpu|gpu [--quick] [--out FILE]

Rows, each measured in this run beside its ceiling or reference:
  - train steps (step_timing.time_update through vqvae_step.jax_step and t2m_step.jax_step): the VQ-VAE and the
    text-to-code update at batch 128 of the paper configs (--quick: the tiny configs at batch 8); seconds per
    step, XLA's FLOP count, TFLOP/s, and the share of the device's float32 matmul ceiling
    (step_timing.matmul_ceiling_gflops; 4096-cube on CPU, 8192-cube with tens of ms per timing on GPU);
  - the code sampler (`CodeSampler.sample`, greedy, 49 code steps, 1 and 32 sentences, random init of the paper
    config; --quick: tiny config, 4 sentences) against T2M-GPT's scheme, the whole model re-run per code
    step (sampler.full_recompute_greedy): code steps/s of both, the ratio, whether the codes are equal;
  - end to end (end_to_end.one, each in its own process so that its memory figures are its own):
    `Generator.generate` of N sentences x 100 frames (N = 1000; --quick: 4), demo size (the bundled model) and
    paper size (random weights), the second call timed; frames/s, peak host RSS and, where the backend reports
    it, the device's peak bytes in use.

--device=cpu forces JAX's CPU backend (with --quick compiled at XLA's backend optimisation level 0, which halves
the compile time that dominates the tiny configs: a smoke run, not figures to compare); --device=gpu needs a GPU
in `jax.devices()` (`pip install -e ".[cuda]"`) and exits 2 with one line otherwise. The default --out is
experiments/results/bench_<device>[_quick].md, with the JSON beside it (same name, .json).
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import math
import os
import platform
import shlex
import subprocess
import sys
import time
from pathlib import Path

RESULTS = Path(__file__).resolve().parents[1] / "results"
FRAMES_PER_SENTENCE = 100


@dataclasses.dataclass(frozen=True)
class Plan:
    """What one run measures."""

    vqvae_config: str
    t2m_config: str
    train_batch: int
    train_steps: int  # timed steps after the compiling one
    ceiling_cube: int  # the matmul ceiling's [m, k] @ [k, n] with m = k = n
    ceiling_repeats: int
    ceiling_flop_per_timing: float
    sampler_config: str
    sampler_sentences: tuple[int, ...]
    sampler_repeats: int
    full_recompute_repeats: int
    end_to_end_sizes: tuple[str, ...]
    end_to_end_sentences: int


def plan_for(device: str, quick: bool) -> Plan:
    """Full runs: the paper's sizes. --quick: the tiny configs, small batches (a smoke run of every row). A GPU
    gets more timed repeats (its steps take ms) and a matmul ceiling of about 20 TFLOP per timing."""
    gpu = device == "gpu"
    if quick:
        return Plan(vqvae_config="tiny", t2m_config="tiny", train_batch=8, train_steps=5 if gpu else 2,
                    ceiling_cube=4096 if gpu else 1024, ceiling_repeats=5 if gpu else 3,
                    ceiling_flop_per_timing=2e12 if gpu else 1e9, sampler_config="tiny", sampler_sentences=(4,),
                    sampler_repeats=2, full_recompute_repeats=2, end_to_end_sizes=("demo", "paper"),
                    end_to_end_sentences=4)
    return Plan(vqvae_config="paper", t2m_config="paper", train_batch=128, train_steps=10 if gpu else 3,
                ceiling_cube=8192 if gpu else 4096, ceiling_repeats=10 if gpu else 5,
                ceiling_flop_per_timing=2e13 if gpu else 1e9, sampler_config="paper", sampler_sentences=(1, 32),
                sampler_repeats=10 if gpu else 3, full_recompute_repeats=10 if gpu else 3,
                end_to_end_sizes=("demo", "paper"), end_to_end_sentences=1000)


# (JSON key, markdown column title, format spec; None: the value as text, "yesno": a bool as yes/no).
COLUMNS = {
    "train_step": [("stage", "stage", None), ("config", "config", None), ("batch", "batch", "d"),
                   ("first_s", "first call s", ".2f"), ("step_s", "s/step", ".4g"),
                   ("tflop", "TFLOP/step (XLA)", ".4g"), ("tflops", "TFLOP/s", ".4g"),
                   ("ceiling_tflops", "matmul ceiling TFLOP/s", ".4g"), ("ceiling_percent", "% of ceiling", ".1f")],
    "sampler": [("config", "config", None), ("sentences", "sentences", "d"),
                ("code_steps", "code steps/sentence", "d"),
                ("sampler_steps_per_s", "CodeSampler code steps/s", ".4g"), ("sampler_s", "CodeSampler s/call", ".4g"),
                ("sampler_first_s", "CodeSampler first call s", ".2f"),
                ("full_steps_per_s", "full recompute code steps/s", ".4g"),
                ("full_s", "full recompute s/call", ".4g"), ("full_first_s", "full recompute first call s", ".2f"),
                ("speedup", "speed-up", ".2f"), ("codes_equal", "codes equal", "yesno"),
                ("equal_fraction", "equal fraction", ".3f")],
    "end_to_end": [("size", "size", None), ("sentences", "sentences", "d"), ("frames", "frames", "d"),
                   ("first_s", "first call s", ".2f"), ("seconds", "s", ".3f"), ("frames_per_s", "frames/s", ".0f"),
                   ("peak_rss_mb", "peak RSS MB", ".0f"), ("device_peak_mb", "device peak MB", ".0f")],
}


QUICK_CPU_XLA_FLAG = "--xla_backend_optimization_level=0"


def select_backend(device: str, quick: bool) -> None:
    """Make JAX run on `device`: the CPU backend forced for "cpu"; for "gpu" a GPU in jax.devices(), else one
    line on stderr and exit 2. GPU memory is allocated as needed (not 75% up front), so that the end-to-end
    processes started beside this one get theirs. --quick on CPU: XLA's backend optimisation level 0 (unless
    XLA_FLAGS names a level), which halves the compile time that dominates the tiny configs' run."""
    if device == "cpu":
        os.environ["JAX_PLATFORMS"] = "cpu"
        flags = os.environ.get("XLA_FLAGS", "")
        if quick and "xla_backend_optimization_level" not in flags:
            os.environ["XLA_FLAGS"] = f"{flags} {QUICK_CPU_XLA_FLAG}".strip()
    else:
        os.environ.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")
    import jax

    try:
        platforms = sorted({d.platform for d in jax.devices()})
    except RuntimeError as error:  # a named backend that failed to start
        platforms = [f"none ({str(error).splitlines()[0]})"]
    if device == "gpu" and "gpu" not in platforms:
        print(f"run_all.py: --device=gpu but jax.devices() has no GPU (it has: {', '.join(platforms)}); "
              "on a CUDA 12 machine: pip install -e '.[cuda]'", file=sys.stderr)
        sys.exit(2)


def header() -> dict:
    """The run's device, software and command."""
    import jax
    import jaxlib

    return {"device_kind": jax.devices()[0].device_kind, "backend": jax.default_backend(),
            "devices": jax.device_count(), "jax": jax.__version__, "jaxlib": jaxlib.__version__,
            "cpu_count": os.cpu_count(), "cpus_usable": len(os.sched_getaffinity(0)),
            "machine": platform.machine(), "python": platform.python_version(),
            "command": shlex.join(["python3", *sys.argv]), "xla_flags": os.environ.get("XLA_FLAGS", ""),
            "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")}


def train_step_row(stage: str, config: str, batch: int, tflop: float, first: float, times: list[float],
                   ceiling_tflops: float) -> dict:
    step = sum(times) / len(times)
    return {"kind": "train_step", "stage": stage, "config": config, "batch": batch, "first_s": first,
            "step_s": step, "timed_steps": len(times), "tflop": tflop, "tflops": tflop / step,
            "ceiling_tflops": ceiling_tflops, "ceiling_percent": 100 * tflop / step / ceiling_tflops}


def train_step_rows(plan: Plan, ceiling_tflops: float) -> list[dict]:
    """The VQ-VAE and the text-to-code update, one after the other (the first one's state freed)."""
    import t2m_step
    import vqvae_step

    from t2lm_jax.train.config_files import load_config

    state, _, _, tflop, first, times = vqvae_step.jax_step(load_config("vqvae", plan.vqvae_config),
                                                           plan.train_batch, 64, plan.train_steps)
    del state
    rows = [train_step_row("VQ-VAE", plan.vqvae_config, plan.train_batch, tflop, first, times, ceiling_tflops)]
    state, *_, tflop, first, times = t2m_step.jax_step(plan.t2m_config, plan.train_batch, plan.train_steps)
    del state
    rows.append(train_step_row("text-to-code", plan.t2m_config, plan.train_batch, tflop, first, times,
                               ceiling_tflops))
    return rows


def sampler_rows(plan: Plan) -> list[dict]:
    """`CodeSampler.sample` against full recomputation per code step, for each sentence count."""
    import jax
    import numpy as np
    import sampler

    from t2lm_jax.models.text2code import init_text2code

    cfg = sampler.bench_config(plan.sampler_config)
    params = init_text2code(cfg, jax.random.PRNGKey(0))
    rows = []
    for sentences in plan.sampler_sentences:
        text_emb, lengths = sampler.bench_input(cfg, sentences)
        (scan_first, scan_best, scan_codes), (full_first, full_best, full_codes) = sampler.compare_decoders(
            cfg, params, text_emb, lengths, plan.sampler_repeats, plan.full_recompute_repeats)
        equal = np.asarray(scan_codes) == np.asarray(full_codes)
        steps = sentences * sampler.STEPS
        rows.append({"kind": "sampler", "config": plan.sampler_config, "sentences": sentences,
                     "code_steps": sampler.STEPS, "sampler_steps_per_s": steps / scan_best, "sampler_s": scan_best,
                     "sampler_first_s": scan_first, "full_steps_per_s": steps / full_best, "full_s": full_best,
                     "full_first_s": full_first, "speedup": full_best / scan_best, "codes_equal": bool(equal.all()),
                     "equal_fraction": float(equal.mean())})
    return rows


def end_to_end_row(size: str, sentences: int) -> dict:
    """end_to_end.one in this process (its own peak RSS), with the backend and the device's peak bytes in use
    (None where the backend does not report it)."""
    import end_to_end
    import jax

    row = end_to_end.one(size, sentences, FRAMES_PER_SENTENCE)
    stats = jax.devices()[0].memory_stats() or {}
    peak = stats.get("peak_bytes_in_use")
    return {"kind": "end_to_end", **row, "backend": jax.default_backend(),
            "device_peak_mb": None if peak is None else peak / 2 ** 20}


def end_to_end_rows(plan: Plan, device: str) -> list[dict]:
    """One process per (size, N) (this script with --end-to-end-one), so that each memory figure is its own."""
    rows = []
    for size in plan.end_to_end_sizes:
        done = subprocess.run([sys.executable, __file__, f"--device={device}", "--end-to-end-one", size,
                               str(plan.end_to_end_sentences)], capture_output=True, text=True, check=False)
        if done.returncode:
            sys.exit(f"run_all.py: end to end {size} x {plan.end_to_end_sentences} failed:\n{done.stderr[-3000:]}")
        rows.append(json.loads(done.stdout.strip().splitlines()[-1]))
    return rows


def cell(value, spec) -> str:
    if value is None:
        return "n/a"
    if spec == "yesno":
        return "yes" if value else "no"
    return str(value) if spec is None else format(value, spec)


def markdown_table(kind: str, rows: list[dict]) -> list[str]:
    columns = COLUMNS[kind]
    lines = ["| " + " | ".join(title for _, title, _ in columns) + " |",
             "|" + "|".join("---" if spec is None else "---:" for _, _, spec in columns) + "|"]
    for row in rows:
        if row["kind"] == kind:
            lines.append("| " + " | ".join(cell(row[key], spec) for key, _, spec in columns) + " |")
    return lines


def markdown(head: dict, plan: Plan, rows: list[dict]) -> str:
    cube = plan.ceiling_cube
    code_steps = next(row["code_steps"] for row in rows if row["kind"] == "sampler")
    lines = [f"# Benchmarks: {head['device_kind']} ({head['backend']})", "", f"`{head['command']}`", "",
             f"{head['device_kind']} x{head['devices']}, backend {head['backend']}; jax {head['jax']}, jaxlib "
             f"{head['jaxlib']}, Python {head['python']}; {head['cpu_count']} CPUs ({head['cpus_usable']} usable), "
             f"{head['machine']}; XLA_FLAGS {head['xla_flags'] or '(none)'}; {head['date']}; "
             f"wall {head['wall_s']:.0f} s ("
             + ", ".join(f"{phase} {seconds:.0f} s" for phase, seconds in head["phase_s"].items()) + ")."
             + (" Quick run: tiny configs, small batches; a smoke run of every row, not figures to compare with a "
                "full run's." if head["quick"] else ""), "",
             "## Train steps", "",
             f"The jitted, donated update on random data: the first (compiling) call, then the mean of "
             f"{plan.train_steps} timed steps; XLA's FLOP count from the compiled step's cost analysis. Matmul "
             f"ceiling: the best of {plan.ceiling_repeats} jitted float32 [{cube}, {cube}] @ [{cube}, {cube}] "
             "products in this run.", "",
             *markdown_table("train_step", rows), "",
             "## Code sampler against T2M-GPT's scheme", "",
             f"Greedy, {code_steps} code steps per sentence, random init "
             f"of the {plan.sampler_config} text-to-code config. CodeSampler: scan + KV cache; full recompute: the "
             "whole teacher-forced model re-run at every code step (T2M-GPT's sampling). Best of "
             f"{plan.sampler_repeats} calls after the first (full recompute: {plan.full_recompute_repeats}); speed-up "
             "= full recompute s / CodeSampler s; codes equal: every code of the two decoders the same.", "",
             *markdown_table("sampler", rows), "",
             "## End to end", "",
             f"`Generator.generate` of N sentences x {FRAMES_PER_SENTENCE} frames decoded as one motion, twice; "
             "the second call timed. demo: the bundled model; paper: the paper's sizes with random weights. Each "
             "row in its own process: peak RSS of that process (VmHWM); device peak: the backend's peak bytes in use "
             "(n/a where it reports none).", "",
             *markdown_table("end_to_end", rows)]
    return "\n".join(lines) + "\n"


def not_finite_positive(rows: list[dict]) -> list[tuple[str, str, float]]:
    """(kind, key, value) of each number in rows that is not finite and positive (bools and None are not
    numbers here)."""
    return [(row["kind"], key, value) for row in rows for key, value in row.items()
            if isinstance(value, int | float) and not isinstance(value, bool)
            and not (math.isfinite(value) and value > 0)]


def default_out(device: str, quick: bool) -> Path:
    return RESULTS / f"bench_{device}{'_quick' if quick else ''}.md"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", required=True, choices=["cpu", "gpu"])
    parser.add_argument("--quick", action="store_true",
                        help="tiny configs and small batches (on CPU compiled at XLA optimisation level 0): a "
                             "smoke run of every row, not figures to compare with a full run's")
    parser.add_argument("--out", type=Path, help="markdown file (default experiments/results/bench_<device>"
                                                 "[_quick].md); the JSON goes beside it")
    parser.add_argument("--end-to-end-one", nargs=2, metavar=("SIZE", "SENTENCES"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    start = time.perf_counter()
    select_backend(args.device, args.quick)
    if args.end_to_end_one:
        print(json.dumps(end_to_end_row(args.end_to_end_one[0], int(args.end_to_end_one[1]))))
        return
    import step_timing

    plan = plan_for(args.device, args.quick)
    head = {**header(), "quick": args.quick}
    print(f"{head['device_kind']} ({head['backend']}), jax {head['jax']}: {plan}", flush=True)
    begin = time.perf_counter()
    ceiling_tflops = step_timing.matmul_ceiling_gflops(*(plan.ceiling_cube,) * 3, repeats=plan.ceiling_repeats,
                                                       flop_per_timing=plan.ceiling_flop_per_timing) / 1e3
    phases = {"ceiling": time.perf_counter() - begin}
    print(f"matmul ceiling {ceiling_tflops:.4g} TFLOP/s", flush=True)
    rows = []
    for phase, measure in (("train steps", lambda: train_step_rows(plan, ceiling_tflops)),
                           ("sampler", lambda: sampler_rows(plan)),
                           ("end to end", lambda: end_to_end_rows(plan, args.device))):
        begin = time.perf_counter()
        rows += measure()
        phases[phase] = time.perf_counter() - begin
        print(f"{phase}: {phases[phase]:.1f} s", flush=True)
    head["wall_s"] = time.perf_counter() - start
    head["phase_s"] = phases
    out = args.out or default_out(args.device, args.quick)
    out.parent.mkdir(parents=True, exist_ok=True)
    text = markdown(head, plan, rows)
    out.write_text(text)
    out.with_suffix(".json").write_text(json.dumps({"header": head, "plan": dataclasses.asdict(plan), "rows": rows},
                                                   indent=1) + "\n")
    print(text)
    print(f"wrote {out} and {out.with_suffix('.json')}")
    bad = not_finite_positive(rows)
    if bad:
        sys.exit(f"run_all.py: figures that are not finite positive numbers (kind, key, value): {bad}")


if __name__ == "__main__":
    main()
