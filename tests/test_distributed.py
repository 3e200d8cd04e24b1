"""Training across processes (t2lm_jax.train.distributed): 2 processes x 2 CPU devices, connected by JAX's
distributed runtime on localhost, train to the same eval rows as 1 process x 4 devices; a run written by 2
processes continues in 1; process 0 alone writes the logs; bad flags are one line."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from t2lm_jax import cli
from t2lm_jax.corpus.build import build_starter_corpus
from t2lm_jax.train.distributed import launch_local

REPO = Path(__file__).resolve().parents[1]
RELATIVE = 1e-5  # the bar; the runs differ only by the order of the cross-process sums
# The corpus' families: a fixed list, so that the corpus does not grow as families are added.
CORPUS_FAMILIES = ("walk", "run", "jump", "turn", "squat", "sit", "wave", "clap")


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    root = tmp_path_factory.mktemp("corpus") / "starter"
    build_starter_corpus(root, seed=3, per_family=5, per_pair=0, transitions=0, deepmimic=False, progress=False,
                         families=CORPUS_FAMILIES)
    return root


def vqvae_args(corpus, workdir, steps: int) -> list[str]:
    return ["train", "--config=vqvae:tiny", f"--workdir={workdir}", f"--config.data.root={corpus}",
            "--config.data.batch_size=16", "--config.data.val_items=32", "--config.model.width=32",
            "--config.model.code_dim=32", "--config.quantizer.codebook_size=32", "--config.optim.warmup_steps=5",
            f"--config.train.total_steps={steps}", "--config.train.log_every=5", "--config.train.eval_every=6",
            "--config.train.checkpoint_every=6", "--config.train.progress=False"]


def launch(args: list[str], processes: int, devices: int) -> list[str]:
    return launch_local(args, processes, devices, timeout=420, cwd=REPO)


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


def test_a_launchers_environment_starts_the_runtime_without_flags(monkeypatch):
    from t2lm_jax.train import distributed

    calls = []
    monkeypatch.setattr(distributed.jax.distributed, "initialize", lambda *a, **k: calls.append((a, k)))
    for variable in ("SLURM_NTASKS", "OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "TPU_WORKER_HOSTNAMES"):
        monkeypatch.delenv(variable, raising=False)
    assert distributed.detected_cluster() is None and distributed.initialize() == 1 and not calls
    monkeypatch.setenv("SLURM_NTASKS", "1")  # a one-task Slurm job is one process
    assert distributed.detected_cluster() is None
    for variable, value, name in (("SLURM_NTASKS", "4", "Slurm"), ("OMPI_COMM_WORLD_SIZE", "2", "Open MPI"),
                                  ("TPU_WORKER_HOSTNAMES", "w0,w1", "Cloud TPU slice")):
        monkeypatch.delenv("SLURM_NTASKS", raising=False)
        monkeypatch.setenv(variable, value)
        assert distributed.detected_cluster() == name
        distributed.initialize()
        assert calls[-1] == ((), {})  # JAX reads the launcher's environment itself
        monkeypatch.delenv(variable)
    explicit = distributed.initialize("host0:1234", 2, 1)
    assert calls[-1] == (("host0:1234", 2, 1), {}) and explicit == 1  # jax.process_count() of this test


def test_local_rows_are_each_process_share_in_device_order():
    import jax
    from jax.sharding import Mesh, NamedSharding, PartitionSpec

    from t2lm_jax.train.distributed import local_rows

    mesh = Mesh(jax.devices(), ("data",))
    assert local_rows(NamedSharding(mesh, PartitionSpec("data")), 8 * mesh.size) == slice(0, 8 * mesh.size)
    assert local_rows(NamedSharding(mesh, PartitionSpec()), 6) == slice(0, 6)
