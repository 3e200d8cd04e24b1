"""The VQ-VAE stage end to end on a small starter corpus: the loss falls, codes and decode work, a run resumes."""

import json
from pathlib import Path

import jax
import numpy as np
import pytest

from t2lm_jax import cli
from t2lm_jax.configs import vqvae as vqvae_configs
from t2lm_jax.corpus.build import build_starter_corpus
from t2lm_jax.train.vqvae import build_vqvae, train_and_evaluate

REPO = Path(__file__).resolve().parents[1]
CONFIG = "vqvae:tiny"  # the packaged config file, found from any working directory
# The corpus' families: a fixed list, so that the corpus does not grow as families are added.
CORPUS_FAMILIES = ("walk", "run", "jump", "turn", "squat", "sit", "wave", "clap")


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    root = tmp_path_factory.mktemp("corpus") / "starter"
    build_starter_corpus(root, seed=3, per_family=5, per_pair=0, transitions=0, deepmimic=False, progress=False,
                         families=CORPUS_FAMILIES)
    return root


def tiny_config(root, **train):
    config = vqvae_configs.get_config("tiny")
    config.data.root = str(root)
    config.data.batch_size = 16
    config.data.val_items = 32
    config.model.width = 32
    config.model.code_dim = 32
    config.quantizer.codebook_size = 32
    config.optim.warmup_steps = 5
    config.optim.decay_steps = (1000,)
    config.train.update(dict(log_every=5, eval_every=0, checkpoint_every=1000, progress=False) | train)
    return config


def read_log(workdir):
    return [json.loads(line) for line in (workdir / "metrics.jsonl").read_text().splitlines()]


def test_tiny_run_lowers_the_loss_and_codes_round_trip(corpus, tmp_path):
    config = tiny_config(corpus, total_steps=80, eval_every=80)
    state = train_and_evaluate(config, tmp_path)
    log = read_log(tmp_path)
    train = [entry for entry in log if entry.get("split") == "train" and "features" in entry]
    first, last = train[0]["features"], np.mean([e["features"] for e in train[-3:]])
    assert last < 0.85 * first, (first, last)
    evals = [entry for entry in log if entry.get("split") == "eval"]
    assert evals and 0 < evals[-1]["mpjpe_mm"] < 2000 and 0 < evals[-1]["usage_book0"] <= 1
    # Public encode / decode on the trained state: int32 codes [B, T/4, K], features back.
    vqvae = build_vqvae(config)
    motion = np.random.default_rng(0).normal(size=(2, 64, 263)).astype(np.float32)
    codes = vqvae.encode(state.params, state.extra, motion)
    assert codes.shape == (2, 16, 2) and codes.dtype == jax.numpy.int32
    assert int(codes.max()) < 32
    assert vqvae.decode(state.params, state.extra, codes).shape == (2, 64, 263)


def test_cli_train_resumes_from_the_last_checkpoint(corpus, tmp_path, capsys):
    base = ["t2lm", "train", f"--config={CONFIG}", f"--workdir={tmp_path}", f"--config.data.root={corpus}",
            "--config.data.batch_size=8", "--config.data.val_items=16", "--config.model.width=32",
            "--config.model.code_dim=32", "--config.quantizer.codebook_size=32", "--config.train.log_every=5",
            "--config.train.eval_every=0", "--config.train.checkpoint_every=10", "--config.train.progress=False"]
    assert cli.main(base + ["--config.train.total_steps=20"]) == 0
    assert cli.main(base + ["--config.train.total_steps=30"]) == 0
    messages = [entry.get("message", "") for entry in read_log(tmp_path)]
    assert any("restored step 20" in m for m in messages), messages
    assert any("starting at step 20 of 30" in m for m in messages), messages
    steps = [entry["step"] for entry in read_log(tmp_path) if entry.get("split") == "train" and "loss" in entry]
    assert steps == [5, 10, 15, 20, 25, 30]
    assert (tmp_path / "config.json").is_file()


_EIGHT_DEVICE_SCRIPT = r"""
import os
os.environ["XLA_FLAGS"] = "--xla_force_host_platform_device_count=8"
import jax, numpy as np
from t2lm_jax.configs import vqvae as vqvae_configs
from t2lm_jax.train.mesh import batch_sharding, make_mesh, shard_batch
from t2lm_jax.train.state import adamw_with_warmup_step_decay, create_train_state, make_update_fn
from t2lm_jax.train.vqvae import build_vqvae, make_loss_fn
assert jax.device_count() == 8
config = vqvae_configs.get_config("tiny")
config.model.width = 16; config.model.code_dim = 16; config.quantizer.codebook_size = 16
vqvae = build_vqvae(config)
rng = np.random.default_rng(0)
batches = [{"motion": rng.normal(size=(8, 16, 263)).astype(np.float32)} for _ in range(2)]
mean, std = np.zeros(263, np.float32), np.ones(263, np.float32)
results = []
for devices in (1, 8):
    mesh = make_mesh(devices)
    optimizer = adamw_with_warmup_step_decay(1e-3, 0, ())
    state, sharding = create_train_state(vqvae.init, optimizer, jax.random.PRNGKey(0), mesh)
    update = make_update_fn(make_loss_fn(vqvae, mean, std, config), optimizer, mesh, sharding, batch_sharding(mesh))
    losses = []
    for batch in batches:
        state, metrics = update(state, shard_batch(batch, mesh))
        losses.append(float(metrics["loss"]))
    results.append((jax.device_get(state.params), jax.device_get(state.extra), losses))
(p1, e1, l1), (p8, e8, l8) = results
np.testing.assert_allclose(l1, l8, rtol=1e-5, atol=1e-5)
for a, b in zip(jax.tree_util.tree_leaves((p1, e1)), jax.tree_util.tree_leaves((p8, e8))):
    np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-5)
print("OK", l1, l8)
"""


def test_vqvae_step_on_8_fake_devices_equals_one_device():
    """Two VQ-VAE updates (EMA codebooks included) on a data-parallel 8-device mesh vs 1 device, 1e-5."""
    import subprocess
    import sys

    result = subprocess.run([sys.executable, "-c", _EIGHT_DEVICE_SCRIPT], capture_output=True, text=True,
                            timeout=300, cwd=REPO)
    assert result.returncode == 0, result.stderr[-3000:]
    assert result.stdout.startswith("OK"), result.stdout
