"""experiments/bench/run_all.py: `--device=cpu --quick` writes a markdown file with every row kind (train steps,
code sampler, end to end) of finite positive figures and the same rows as JSON beside it; `--device=gpu` on a
machine without a GPU is one line naming --device and exit 2."""

from __future__ import annotations

import importlib.util
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RUN_ALL = ROOT / "experiments" / "bench" / "run_all.py"


def _run_all_module():
    spec = importlib.util.spec_from_file_location("bench_run_all", RUN_ALL)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses resolve their annotations through it
    spec.loader.exec_module(module)
    return module


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(RUN_ALL), *args], capture_output=True, text=True, timeout=600,
                          cwd=ROOT, check=False)


def markdown_tables(text: str) -> list[tuple[list[str], list[list[str]]]]:
    """(column titles, rows of cells) of each pipe table in text."""
    tables, block = [], []
    for line in [*text.splitlines(), ""]:
        if line.startswith("|"):
            block.append([cell.strip() for cell in line.strip().strip("|").split("|")])
        elif block:
            assert len(block) >= 2 and all(set(cell) <= set("-:") for cell in block[1]), block
            tables.append((block[0], block[2:]))
            block = []
    return tables


def shown_precision(cell: str) -> float:
    """Half a unit of the last digit a number is shown with ("0.0123" -> 5e-5, "1.25e-05" -> 5e-8, "12" -> 0.5)."""
    mantissa, _, exponent = cell.lower().partition("e")
    decimals = len(mantissa.partition(".")[2])
    return 0.5 * 10.0 ** (int(exponent or 0) - decimals)


def same_figure(cell: str, value) -> bool:
    if value is None:
        return cell == "n/a"
    if isinstance(value, bool):
        return cell == ("yes" if value else "no")
    if isinstance(value, str):
        return cell == value
    return abs(float(cell) - value) <= shown_precision(cell) * (1 + 1e-9)


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench") / "bench.md"
    done = _run("--device=cpu", "--quick", f"--out={out}")
    assert done.returncode == 0, done.stderr[-4000:]
    return out.read_text(), json.loads(out.with_suffix(".json").read_text())


def test_shown_precision():
    assert shown_precision("12") == 0.5
    assert math.isclose(shown_precision("0.0123"), 5e-5)
    assert math.isclose(shown_precision("1.25e-05"), 5e-8)
    assert math.isclose(shown_precision("3.353e+04"), 5.0)
    assert same_figure("3.353e+04", 33525.4) and not same_figure("3.353e+04", 33536.0)


def test_quick_run_has_every_row_kind_with_finite_positive_figures(quick_run):
    _, data = quick_run
    head, rows = data["header"], data["rows"]
    import jax

    assert head["backend"] == "cpu" and head["jax"] == jax.__version__ and head["quick"] is True
    assert "--device=cpu" in head["command"] and head["cpu_count"] >= 1 and head["wall_s"] > 0
    by_kind = {kind: [row for row in rows if row["kind"] == kind] for kind in ("train_step", "sampler", "end_to_end")}
    assert sum(map(len, by_kind.values())) == len(rows)
    assert [row["stage"] for row in by_kind["train_step"]] == ["VQ-VAE", "text-to-code"]
    assert len(by_kind["sampler"]) >= 1
    assert [row["size"] for row in by_kind["end_to_end"]] == ["demo", "paper"]
    for row in rows:
        for key, value in row.items():
            if key == "device_peak_mb" and value is None:  # the CPU backend reports no device memory
                continue
            if isinstance(value, int | float) and not isinstance(value, bool):
                assert math.isfinite(value) and value > 0, (row["kind"], key, value)
    for row in by_kind["train_step"]:
        assert math.isclose(row["tflops"], row["tflop"] / row["step_s"])
        assert math.isclose(row["ceiling_percent"], 100 * row["tflops"] / row["ceiling_tflops"])
    for row in by_kind["sampler"]:  # the KV-cached scan decodes the same greedy codes as the full recomputation
        assert row["codes_equal"] and row["equal_fraction"] == 1.0
        assert math.isclose(row["speedup"], row["full_s"] / row["sampler_s"])
        assert math.isclose(row["sampler_steps_per_s"], row["sentences"] * row["code_steps"] / row["sampler_s"])
    for row in by_kind["end_to_end"]:
        assert row["backend"] == "cpu" and row["frames"] == row["sentences"] * 100


def test_json_rows_are_the_markdown_rows(quick_run):
    text, data = quick_run
    tables = markdown_tables(text)
    columns = _run_all_module().COLUMNS
    assert len(tables) == len(columns)
    for kind, spec in columns.items():
        titles = [title for _, title, _ in spec]
        (cells,) = [table_rows for table_titles, table_rows in tables if table_titles == titles]
        rows = [row for row in data["rows"] if row["kind"] == kind]
        assert len(cells) == len(rows) > 0, kind
        for row_cells, row in zip(cells, rows, strict=True):
            for (key, title, _), cell in zip(spec, row_cells, strict=True):
                assert same_figure(cell, row[key]), (kind, title, cell, row[key])
    assert data["header"]["command"] in text


def test_gpu_without_a_gpu_is_one_line_and_exit_2(tmp_path):
    import jax

    if any(device.platform == "gpu" for device in jax.devices()):
        pytest.skip("this machine has a GPU")
    out = tmp_path / "bench.md"
    done = _run("--device=gpu", f"--out={out}")
    assert done.returncode == 2, done.stderr
    lines = (done.stdout + done.stderr).strip().splitlines()
    assert len(lines) == 1 and "--device=gpu" in lines[0] and "GPU" in lines[0], lines
    assert not out.exists()
