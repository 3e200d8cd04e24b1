"""Training across processes (t2lm_jax.train.distributed): 2 processes x 2 CPU devices, connected by JAX's
distributed runtime on localhost, train to the same eval rows as 1 process x 4 devices; a run written by 2
processes continues in 1; process 0 alone writes the logs; bad flags are one line."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from t2lm_jax import cli
from t2lm_jax.corpus.build import build_starter_corpus

REPO = Path(__file__).resolve().parents[1]
RELATIVE = 1e-5  # the bar; the runs differ only by the order of the cross-process sums


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    root = tmp_path_factory.mktemp("corpus") / "starter"
    build_starter_corpus(root, seed=3, size=48, transitions=0, deepmimic=False, progress=False)
    return root


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("localhost", 0))
        return sock.getsockname()[1]


def vqvae_args(corpus, workdir, steps: int) -> list[str]:
    return ["train", "--config=vqvae:tiny", f"--workdir={workdir}", f"--config.data.root={corpus}",
            "--config.data.batch_size=16", "--config.data.val_items=32", "--config.model.width=32",
            "--config.model.code_dim=32", "--config.quantizer.codebook_size=32", "--config.optim.warmup_steps=5",
            f"--config.train.total_steps={steps}", "--config.train.log_every=5", "--config.train.eval_every=6",
            "--config.train.checkpoint_every=6", "--config.train.progress=False"]


def launch(args: list[str], processes: int, devices: int, timeout: float = 420) -> list[str]:
    """Runs `t2lm ARGS` as `processes` processes of `devices` CPU devices each; returns their stderr."""
    env = dict(os.environ, XLA_FLAGS=f"--xla_force_host_platform_device_count={devices}", JAX_PLATFORMS="cpu")
    port = free_port()
    extra = [[]] if processes == 1 else [
        [f"--coordinator_address=localhost:{port}", f"--num_processes={processes}", f"--process_id={i}"]
        for i in range(processes)]
    running = [subprocess.Popen([sys.executable, "-m", "t2lm_jax.cli", *args, *flags], cwd=REPO, env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for flags in extra]
    outputs = []
    try:
        for proc in running:
            _, err = proc.communicate(timeout=timeout)
            outputs.append(err)
            assert proc.returncode == 0, err[-3000:]
    finally:
        for proc in running:
            if proc.poll() is None:
                proc.kill()
    return outputs


def eval_rows(workdir: Path) -> list[dict]:
    lines = (workdir / "metrics.jsonl").read_text().splitlines()
    return [row for row in map(json.loads, lines) if row.get("split") == "eval"]


def assert_same_rows(expected: list[dict], got: list[dict]) -> None:
    assert [row["step"] for row in got] == [row["step"] for row in expected]
    for want, have in zip(expected, got):
        keys = sorted(k for k in want if k not in ("step", "wall_time", "split"))
        assert keys and keys == sorted(k for k in have if k not in ("step", "wall_time", "split"))
        for key in keys:
            assert abs(have[key] - want[key]) <= RELATIVE * max(abs(want[key]), 1e-6), (want["step"], key,
                                                                                     want[key], have[key])


def test_two_processes_train_the_vqvae_as_one_and_hand_the_run_to_one(corpus, tmp_path):
    one, two = tmp_path / "one", tmp_path / "two"
    launch(vqvae_args(corpus, one, 18), processes=1, devices=4)
    reference = eval_rows(one)
    assert [row["step"] for row in reference] == [6, 12, 18]
    errors = launch(vqvae_args(corpus, two, 12), processes=2, devices=2)
    assert_same_rows(reference[:2], eval_rows(two))
    # Process 0 alone speaks and logs: the console lines are on its stderr only.
    assert "finished at step 12" in errors[0] and "finished at step 12" not in errors[1]
    assert (two / "checkpoints" / "12").is_dir()

    # The checkpoint the 2 processes wrote at step 12 continues in 1 process, as if never interrupted.
    errors = launch(vqvae_args(corpus, two, 18), processes=1, devices=4)
    assert "restored step 12" in errors[0]
    assert_same_rows(reference, eval_rows(two))


@pytest.mark.parametrize("flags, message", [
    (["--num_processes=2"], "--coordinator_address, --process_id missing"),
    (["--coordinator_address=localhost", "--num_processes=2", "--process_id=0"], "expected HOST:PORT"),
    (["--coordinator_address=localhost:1234", "--num_processes=2", "--process_id=2"], "must be in 0..1"),
    (["--coordinator_address=localhost:1234", "--num_processes=0", "--process_id=0"], "positive integer"),
])
def test_bad_process_flags_are_one_line(tmp_path, capsys, flags, message):
    code = cli.main(["t2lm", "train", "--config=vqvae:tiny", f"--workdir={tmp_path / 'run'}", *flags])
    assert code == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not (tmp_path / "run").exists()
