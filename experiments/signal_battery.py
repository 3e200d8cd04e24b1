"""Ctrl-C and SIGTERM at evenly spread moments of a generate, an edit, a render and a prepare.

    python3 experiments/signal_battery.py                      # 20 moments per command, SIGINT and SIGTERM alternating
    python3 experiments/signal_battery.py --moments=5 --commands=generate,edit

Each command is first run twice to the end (the second run's time is its duration D: the first fills JAX's
compilation cache); then it is started again `--moments` times and sent the signal at S + (D - S) * (i + 0.5) /
moments for i = 0..moments-1 (SIGINT on even i, SIGTERM on odd i), S being the interpreter's start-up before the
package's first line can run (`interpreter_startup`). A run passes when it exits 130 / 143 with one "interrupted
by ..." line and no traceback on stderr — or, when the signal came at the end, exits 0 —, ends within `--limit`
seconds of the signal (default 1), leaves its --out either absent or
complete (a t2lm manifest listing exactly the files there, the same names as the uninterrupted run's), no
staging entry beside it, and its inputs byte-identical. The table goes to experiments/results/signals.md
(tests/test_stop_signals.py runs the same check at fewer moments).
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "experiments" / "results" / "signals.md"
MANIFEST = ".t2lm-manifest.json"


def _digest(paths) -> dict[str, str]:
    digests = {}
    for path in map(Path, paths):
        files = [path] if path.is_file() else sorted(p for p in path.rglob("*") if p.is_file())
        for file in files:
            digests[str(file)] = hashlib.sha256(file.read_bytes()).hexdigest()
    return digests


@dataclasses.dataclass
class Case:
    """One command of the battery: its argv after `t2lm` (with {out} for the output folder) and its inputs."""

    name: str
    argv: list[str]
    inputs: list[Path]


def _cli(argv, env=None, **kwargs) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "t2lm_jax.cli", *argv], cwd=REPO, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, **kwargs)


def _run_to_end(argv, env) -> float:
    started = time.perf_counter()
    process = _cli(argv, env)
    _, err = process.communicate(timeout=600)
    if process.returncode != 0:
        raise RuntimeError(f"t2lm {' '.join(argv)} failed: {err}")
    return time.perf_counter() - started


def interpreter_startup(env, runs: int = 5) -> float:
    """Seconds before a command's first line can run: the slowest of `runs` starts of the interpreter importing
    the package (`python3 -c "import t2lm_jax"`: Python's own start-up, `site` and its .pth files included). A
    signal inside it meets the interpreter, not the project (Python raises KeyboardInterrupt in `site`, or the
    signal's default action ends the process); the battery's moments are spread over the command after it."""
    times = []
    for _ in range(runs):
        started = time.perf_counter()
        subprocess.run([sys.executable, "-c", "import t2lm_jax"], cwd=REPO, env=env, check=True)
        times.append(time.perf_counter() - started)
    return max(times)


def prepare_cases(work: Path, env, names) -> list[Case]:
    """The commands, with their inputs made under `work` (a generate folder for edit and render)."""
    source = work / "generated"
    generate = ["generate", "--text=a person walks forward.", "--length=80", "--text=a person waves.",
                "--length=60", "--text=a person squats.", "--length=60", "--formats=npy,gif,bvh,html"]
    if {"edit", "render"} & set(names):
        _run_to_end([*generate, f"--out={source}"], env)
    cases = {
        "generate": Case("generate", [*generate, "--out={out}"], []),
        "edit": Case("edit", ["edit", f"--input={source}", "--replace=2", "--text=a person claps.", "--out={out}"],
                     [source]),
        "render": Case("render", ["render", f"--input={source}", "--formats=npy,gif,bvh,html", "--out={out}"],
                       [source]),
        "prepare": Case("prepare", ["prepare", "--per_family=2", "--per_pair=1", "--transitions=2",
                                    "--families=walk,wave,squat,clap", "--out={out}"], []),
    }
    return [cases[name] for name in names]


def _output_state(out: Path, expected: set[str] | None) -> str:
    if not out.exists():
        return "absent"
    try:
        manifest = json.loads((out / MANIFEST).read_text())
    except (OSError, ValueError):
        return "partial (no manifest)"
    present = {entry.name for entry in out.iterdir() if entry.name != MANIFEST}
    if set(manifest.get("entries", [])) != present or (expected is not None and present != expected):
        return "partial"
    return "complete"


def interrupt_once(case: Case, work: Path, moment: float, number: int, env, expected, limit: float) -> dict:
    """Starts `case`, sends `number` after `moment` seconds, and checks what it left (see the module doc)."""
    out = work / f"out_{case.name}"
    shutil.rmtree(out, ignore_errors=True)
    before = _digest(case.inputs)
    process = _cli([arg.replace("{out}", str(out)) for arg in case.argv], env)
    time.sleep(moment)
    sent = time.perf_counter()
    process.send_signal(number)
    try:
        _, err = process.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        process.kill()
        _, err = process.communicate()
    stopped_after = time.perf_counter() - sent
    lines = [line for line in err.splitlines() if line.strip()]
    interrupt_lines = [line for line in lines if "interrupted by" in line]
    state = _output_state(out, expected)
    leftovers = sorted(p.name for p in out.parent.glob(f".{out.name}.*"))
    code = process.returncode
    problems = []
    if code not in (0, 128 + number):
        problems.append(f"exit {code}")
    if code == 128 + number and len(interrupt_lines) != 1:
        problems.append(f"{len(interrupt_lines)} interrupt lines")
    if "Traceback" in err or "Exception ignored" in err:
        problems.append("traceback")
    if code == 0 and state != "complete":
        problems.append("exit 0 without a complete output")
    if state not in ("absent", "complete"):
        problems.append(state)
    if leftovers:
        problems.append(f"left {', '.join(leftovers)}")
    if _digest(case.inputs) != before:
        problems.append("input changed")
    if stopped_after > limit:  # an exit 0 long after the signal is a signal that was not obeyed
        problems.append(f"{'stopped' if code else 'finished'} {stopped_after:.2f} s after the signal")
    return {"command": case.name, "moment": moment, "signal": signal.Signals(number).name, "exit": code,
            "stopped_after": stopped_after, "output": state, "line": interrupt_lines[0] if interrupt_lines else "",
            "problems": problems}


def battery(names, moments: int, work: Path, limit: float = 1.0, env=None, timed_runs: int = 2) -> tuple[list[dict], dict]:
    """Runs the battery; returns (one record per run, duration of each command's last of `timed_runs`
    uninterrupted runs, and "startup": `interpreter_startup`)."""
    env = dict(os.environ if env is None else env)
    env.setdefault("T2LM_TEXT_CACHE", str(work / "text_cache"))
    records, durations = [], {}
    startup = interpreter_startup(env)
    for case in prepare_cases(work, env, names):
        out = work / f"out_{case.name}"
        for _ in range(timed_runs):  # the last run is the one timed: the first fills JAX's compilation cache
            shutil.rmtree(out, ignore_errors=True)
            durations[case.name] = _run_to_end([arg.replace("{out}", str(out)) for arg in case.argv], env)
        expected = {entry.name for entry in out.iterdir() if entry.name != MANIFEST}
        for index in range(moments):
            number = signal.SIGINT if index % 2 == 0 else signal.SIGTERM
            moment = startup + (durations[case.name] - startup) * (index + 0.5) / moments
            records.append(interrupt_once(case, work, moment, number, env, expected, limit))
    return records, dict(durations, startup=startup)


def markdown(records, durations, moments: int, limit: float) -> str:
    lines = ["# Stop signals at evenly spread moments", "",
             f"`python3 experiments/signal_battery.py --moments={moments} --limit={limit:g}`: each command run to the end (its "
             "duration, below), then started again and sent SIGINT (even moments) or SIGTERM (odd) at the moments "
             "below. A run passes when it exits 130 / 143 with one `interrupted by` line and no traceback (or 0 "
             f"when the signal came at the end), within {limit:g} s of the signal, its --out absent or complete, no "
             "staging entry beside it, its inputs unchanged.", "",
             "| command | uninterrupted run (s) | runs | passed | exit 130 | exit 143 | exit 0 (finished first) | "
             "output absent | output complete | slowest stop after the signal (s) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    durations = dict(durations)
    startup = durations.pop("startup")
    lines[3:3] = ["", f"Interpreter start-up before the package's first line (slowest of 5 `python3 -c \"import t2lm_jax\"`): "
                    f"{startup:.3f} s; moment i of a command of duration D is {startup:.3f} + (D - {startup:.3f}) x (i + 0.5) / "
                    f"{moments}. D is the second uninterrupted run (the first fills JAX's compilation cache)."]
    for name, duration in durations.items():
        mine = [r for r in records if r["command"] == name]
        stops = [r["stopped_after"] for r in mine if r["exit"] != 0]
        lines.append(f"| {name} | {duration:.2f} | {len(mine)} | {sum(not r['problems'] for r in mine)} | "
                     f"{sum(r['exit'] == 130 for r in mine)} | {sum(r['exit'] == 143 for r in mine)} | "
                     f"{sum(r['exit'] == 0 for r in mine)} | {sum(r['output'] == 'absent' for r in mine)} | "
                     f"{sum(r['output'] == 'complete' for r in mine)} | {max(stops) if stops else 0:.2f} |")
    lines += ["", "| command | moment (s) | signal | exit | stopped after (s) | output | line | problems |",
              "|---|---|---|---|---|---|---|---|"]
    for r in records:
        lines.append(f"| {r['command']} | {r['moment']:.2f} | {r['signal']} | {r['exit']} | {r['stopped_after']:.2f} | "
                     f"{r['output']} | {r['line'].replace('|', '/')} | {'; '.join(r['problems']) or 'none'} |")
    return "\n".join(lines) + "\n"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--moments", type=int, default=20)
    parser.add_argument("--commands", default="generate,edit,render,prepare")
    parser.add_argument("--limit", type=float, default=1.0, help="seconds from the signal to the exit")
    parser.add_argument("--out", default=str(RESULTS))
    args = parser.parse_args()
    # A shell starts a background job with SIGINT ignored, and an ignored signal stays ignored in the children:
    # the commands get SIGINT's default disposition, as from a terminal.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    with tempfile.TemporaryDirectory(prefix="t2lm_signals_") as work:
        records, durations = battery(args.commands.split(","), args.moments, Path(work), args.limit)
    text = markdown(records, durations, args.moments, args.limit)
    Path(args.out).write_text(text)
    print(text)
    return 0 if all(not r["problems"] for r in records) else 1


if __name__ == "__main__":
    sys.exit(main())
