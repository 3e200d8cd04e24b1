"""The long fuzz profile: every fuzz test of tests/test_fuzz_*.py under hypothesis' `long` profile, and the counts.

    python3 experiments/fuzz.py                                  # 10,000 examples per reader test, 500 per command test
    python3 experiments/fuzz.py --examples=300 --command_examples=20 --files=tests/test_fuzz_bvh.py

Each test file runs in its own pytest process (`--jobs` at a time) with HYPOTHESIS_PROFILE=long (random
examples, no example database), T2LM_FUZZ_EXAMPLES and T2LM_FUZZ_COMMAND_EXAMPLES (`tests/fuzzing.py`: a test
of a reader function gets the first, a test that runs a whole `t2lm` command per example the second). From
hypothesis' statistics (`--hypothesis-show-statistics`) and pytest's JUnit report it writes
experiments/results/fuzz.md: per test its reader, the examples tried (passing, failing, invalid), the outcome,
its wall time and the most frequent outcome labels (`event(...)`). A failing example is a defect: the test's
assertion (a traceback, a message that is not one line naming the file, a changed input, a partly written
output) is printed in full in the log beside the table.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ElementTree
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "experiments" / "results"

# What each fuzz file feeds: the reader its tests are about.
READERS = {
    "test_fuzz_prompts.py": "prompts files (`--prompts`, text and JSON)",
    "test_fuzz_bvh.py": "BVH files (`read_bvh`, render / info --bvh, prepare --source=bvh)",
    "test_fuzz_model_folder.py": "model folders (`load_model`, generate --model)",
    "test_fuzz_generate_folder.py": "generate folders (edit, render, info --input)",
    "test_fuzz_humanml3d.py": "HumanML3D folders (`HumanML3DDataset`, info --data)",
    "test_fuzz_config_overrides.py": "config overrides (`t2lm train --config.FIELD=VALUE`)",
}

_TEST_HEADER = re.compile(r"^(tests/\S+\.py)::(\S+?):\s*$")
_COUNTS = re.compile(r"(\d+) passing examples?, (\d+) failing examples?, (\d+) invalid examples?")
_EVENT = re.compile(r"^\s+\*\s+([\d.]+)%,\s+(.*)$")


def parse_statistics(output: str) -> dict[str, dict]:
    """Per test id: passing / failing / invalid examples summed over hypothesis' phases, and its events
    ({label: percent} of the generate phase)."""
    stats: dict[str, dict] = {}
    current = None
    phase = None
    for line in output.splitlines():
        header = _TEST_HEADER.match(line)
        if header:
            current = stats.setdefault(f"{header.group(1)}::{header.group(2)}",
                                       {"passing": 0, "failing": 0, "invalid": 0, "events": {}})
            continue
        if current is None:
            continue
        if "during " in line and " phase" in line:
            phase = line.split("during ", 1)[1].split(" phase", 1)[0]
        counts = _COUNTS.search(line)
        if counts:
            current["passing"] += int(counts.group(1))
            current["failing"] += int(counts.group(2))
            current["invalid"] += int(counts.group(3))
        event = _EVENT.match(line)
        if event and phase == "generate" and not event.group(2).startswith(("invalid because", "Retried")):
            current["events"][event.group(2).strip()] = float(event.group(1))
    return stats


def parse_junit(path: Path) -> dict[str, tuple[str, float]]:
    """Per test id: (outcome, seconds) from pytest's JUnit XML."""
    outcomes = {}
    for case in ElementTree.parse(path).getroot().iter("testcase"):
        module = case.get("classname", "").replace(".", "/") + ".py"
        test_id = f"{module}::{case.get('name')}"
        outcome = "passed"
        for child in case:
            if child.tag in ("failure", "error"):
                outcome = "FAILED"
            elif child.tag == "skipped":
                outcome = "skipped"
        outcomes[test_id] = (outcome, float(case.get("time", 0.0)))
    return outcomes


def run_file(test_file: Path, examples: int, command_examples: int, log_dir: Path) -> tuple[str, float]:
    """Runs one fuzz test file under the long profile; returns (the combined output, wall seconds)."""
    env = dict(os.environ, HYPOTHESIS_PROFILE="long", T2LM_FUZZ_EXAMPLES=str(examples),
               T2LM_FUZZ_COMMAND_EXAMPLES=str(command_examples))
    junit = log_dir / f"{test_file.stem}.xml"
    basetemp = Path(tempfile.gettempdir()) / "t2lm-fuzz" / test_file.stem  # removed after the file's run
    basetemp.parent.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    try:
        result = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                                 "--hypothesis-show-statistics", f"--junitxml={junit}", f"--basetemp={basetemp}",
                                 str(test_file.relative_to(REPO))],
                                cwd=REPO, env=env, capture_output=True, text=True)
    finally:
        shutil.rmtree(basetemp, ignore_errors=True)
    seconds = time.perf_counter() - started
    output = result.stdout + result.stderr
    (log_dir / f"{test_file.stem}.log").write_text(output)
    return output, seconds


def markdown(rows: list[dict], examples: int, command_examples: int, files_seconds: dict[str, float],
             command: str) -> str:
    lines = ["# Fuzzing every reader of user input (the long profile)", "",
             f"Command: `{command}`", "",
             f"hypothesis `long` profile (random examples, no example database): {examples:,} examples per test of a "
             f"reader function, {command_examples:,} per test that runs a whole `t2lm` command per example. The "
             "property of every test: success, or one line naming the file (exit 2 from the CLI); no traceback, no "
             "changed input, nothing partly written (`tests/fuzzing.py`). `examples` counts what hypothesis ran "
             "(passing + failing; invalid: examples a strategy discarded).", ""]
    by_file: dict[str, list[dict]] = {}
    for row in rows:
        by_file.setdefault(row["file"], []).append(row)
    lines += ["| reader | test | examples | failing | invalid | outcome | seconds | most frequent outcomes |",
              "|---|---|---:|---:|---:|---|---:|---|"]
    for file, file_rows in by_file.items():
        for row in file_rows:
            events = ", ".join(f"{label} {percent:.0f} %" for label, percent in
                               sorted(row["events"].items(), key=lambda item: -item[1])[:3])
            lines.append(f"| {READERS.get(file, file)} | `{row['test']}` | {row['passing'] + row['failing']:,} | "
                         f"{row['failing']} | {row['invalid']:,} | {row['outcome']} | {row['seconds']:.1f} | "
                         f"{events} |")
    totals = {file: sum(r["passing"] + r["failing"] for r in file_rows) for file, file_rows in by_file.items()}
    lines += ["", "| reader | examples, all its tests | failing | wall time of its file (s) |", "|---|---:|---:|---:|"]
    for file, file_rows in by_file.items():
        lines.append(f"| {READERS.get(file, file)} | {totals[file]:,} | {sum(r['failing'] for r in file_rows)} | "
                     f"{files_seconds.get(file, 0.0):.1f} |")
    failed = [row for row in rows if row["outcome"] != "passed"]
    lines += ["", f"{len(rows)} fuzz tests, {len(failed)} not passing"
              + (": " + ", ".join(f"`{row['test']}` ({row['outcome']})" for row in failed) if failed else "") + "."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--examples", type=int, default=10_000, help="examples per reader test")
    parser.add_argument("--command_examples", type=int, default=500, help="examples per whole-command test")
    parser.add_argument("--files", nargs="*", default=None, help="fuzz test files (default tests/test_fuzz_*.py)")
    parser.add_argument("--jobs", type=int, default=2, help="test files run at the same time")
    parser.add_argument("--out", default=str(RESULTS / "fuzz.md"))
    args = parser.parse_args(argv)
    if args.examples < 1 or args.command_examples < 1 or args.jobs < 1:
        parser.error("--examples, --command_examples and --jobs must be >= 1")
    files = [Path(f).resolve() for f in args.files] if args.files else sorted((REPO / "tests").glob("test_fuzz_*.py"))
    missing = [str(f) for f in files if not f.is_file()]
    if missing:
        parser.error(f"--files: no such file {', '.join(missing)}")
    log_dir = RESULTS / "fuzz_logs"
    log_dir.mkdir(parents=True, exist_ok=True)
    rows, files_seconds = [], {}
    with concurrent.futures.ThreadPoolExecutor(args.jobs) as pool:
        futures = {pool.submit(run_file, f, args.examples, args.command_examples, log_dir): f for f in files}
        for future in concurrent.futures.as_completed(futures):
            test_file = futures[future]
            output, seconds = future.result()
            files_seconds[test_file.name] = seconds
            stats = parse_statistics(output)
            junit = parse_junit(log_dir / f"{test_file.stem}.xml")
            for test_id, (outcome, test_seconds) in junit.items():
                if test_id not in stats and outcome == "passed":  # an example-based test of the same file
                    continue
                counts = stats.get(test_id, {"passing": 0, "failing": 0, "invalid": 0, "events": {}})
                rows.append(dict(counts, file=test_file.name, test=test_id.split("::", 1)[1], outcome=outcome,
                                 seconds=test_seconds))
            print(f"{test_file.name}: {seconds:.1f} s, "
                  f"{sum(1 for r in rows if r['file'] == test_file.name and r['outcome'] == 'passed')} tests passed",
                  flush=True)
    order = {f.name: i for i, f in enumerate(files)}
    rows.sort(key=lambda row: (order[row["file"]], row["test"]))
    command = "python3 experiments/fuzz.py" + "".join(
        f" {arg}" for arg in (argv if argv is not None else sys.argv[1:]))
    text = markdown(rows, args.examples, args.command_examples, files_seconds, command)
    Path(args.out).write_text(text)
    print(text)
    return 0 if all(row["outcome"] == "passed" for row in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
