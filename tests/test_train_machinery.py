"""Tests of t2lm_jax.train: sharded update == single-device update, Orbax round trip, resumption, logs,
schedule, batch purity. Tiny MLP, CPU, a few seconds each."""

from __future__ import annotations

import json
import logging
import os
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from t2lm_jax.errors import T2LMError, TrainingStopped
from t2lm_jax.train import (
    Checkpointer,
    LoopConfig,
    adamw_with_warmup_step_decay,
    batch_sharding,
    create_train_state,
    make_eval_fn,
    make_mesh,
    make_update_fn,
    mean_metrics,
    read_jsonl,
    read_tensorboard_scalars,
    run_training,
    warmup_step_decay_schedule,
)

REPO = Path(__file__).resolve().parents[1]

# The tiny model, its loss and its data; the subprocess test imports this same code as text.
MODEL_SRC = '''
import jax, jax.numpy as jnp, numpy as np

BATCH, DIN, HIDDEN, DOUT = 16, 4, 16, 2

def init_fn(rng):
    k1, k2 = jax.random.split(rng)
    params = {
        "dense1": {"kernel": jax.random.normal(k1, (DIN, HIDDEN)) * 0.5, "bias": jnp.zeros((HIDDEN,))},
        "dense2": {"kernel": jax.random.normal(k2, (HIDDEN, DOUT)) * 0.5, "bias": jnp.zeros((DOUT,))},
    }
    extra = {"ema_mean": jnp.zeros((DIN,)), "count": jnp.zeros((), jnp.int32)}
    return params, extra

def loss_fn(params, extra, batch, rng):
    inputs = batch["x"] + 0.01 * jax.random.normal(rng, batch["x"].shape)  # uses the step's key
    hidden = jnp.tanh(inputs @ params["dense1"]["kernel"] + params["dense1"]["bias"])
    pred = hidden @ params["dense2"]["kernel"] + params["dense2"]["bias"]
    loss = jnp.mean((pred - batch["y"]) ** 2)
    new_extra = {"ema_mean": 0.9 * extra["ema_mean"] + 0.1 * jnp.mean(batch["x"], axis=0),
                 "count": extra["count"] + 1}
    return loss, (new_extra, {"mse": loss})

def make_batch_fn(seed):
    def batch_fn(step):
        gen = np.random.default_rng([seed, step])
        x = gen.normal(size=(BATCH, DIN)).astype(np.float32)
        y = np.stack([np.sin(x[:, 0]) + x[:, 1], x[:, 2] * x[:, 3]], axis=1).astype(np.float32)
        return {"x": x, "y": y}
    return batch_fn
'''
exec(MODEL_SRC)  # defines init_fn, loss_fn, make_batch_fn, sizes


def _setup(seed=0, lr=1e-2, warmup=0, decay=(), mesh=None):
    mesh = mesh or make_mesh(1)
    optimizer = adamw_with_warmup_step_decay(lr, warmup, decay, weight_decay=1e-4, grad_clip=1.0)
    state, state_sharding = create_train_state(init_fn, optimizer, jax.random.PRNGKey(seed), mesh)
    update = make_update_fn(loss_fn, optimizer, mesh, state_sharding, batch_sharding(mesh))
    return state, state_sharding, update, mesh


def _host(tree):
    return jax.tree.map(np.asarray, jax.device_get(tree))


def _assert_trees_equal(a, b, atol=0.0):
    assert jax.tree.structure(a) == jax.tree.structure(b)
    for (path, x), y in zip(jax.tree_util.tree_leaves_with_path(a), jax.tree.leaves(b)):
        x, y = np.asarray(x), np.asarray(y)
        assert x.dtype == y.dtype and x.shape == y.shape, jax.tree_util.keystr(path)
        np.testing.assert_allclose(x, y, rtol=0, atol=atol, err_msg=jax.tree_util.keystr(path))


# (a) ---------------------------------------------------------------------------------------------------------
SUBPROCESS_SRC = MODEL_SRC + '''
import functools, json
import optax
from t2lm_jax.errors import T2LMError
from t2lm_jax.train import (adamw_with_warmup_step_decay, batch_sharding, create_train_state, make_mesh,
                            make_update_fn, param_sharding, shard_batch)

assert jax.device_count() == 8, jax.devices()
optimizer = adamw_with_warmup_step_decay(1e-2, 1, [2], weight_decay=1e-4, grad_clip=1.0)
batch_fn = make_batch_fn(3)
results = {}
for name, n, rule in [("single", 1, None), ("data8", 8, functools.partial(param_sharding, min_size=32))]:
    mesh = make_mesh(n)
    state, sharding = create_train_state(init_fn, optimizer, jax.random.PRNGKey(0), mesh, rule)
    update = make_update_fn(loss_fn, optimizer, mesh, sharding, batch_sharding(mesh))
    losses = []
    for step in range(2):
        state, metrics = update(state, shard_batch(batch_fn(step), mesh))
        losses.append(float(metrics["loss"]))
    results[name] = dict(
        losses=losses,
        leaves=[np.asarray(x).tolist() for x in jax.tree.leaves(jax.device_get(state))],
        kernel_spec=list(state.params["dense1"]["kernel"].sharding.spec),
        mu_spec=list(state.opt_state[1][0].mu["dense1"]["kernel"].sharding.spec),
        bias_spec=list(state.params["dense1"]["bias"].sharding.spec),
        num_shards=len(state.params["dense1"]["kernel"].addressable_shards),
    )
try:
    shard_batch({"x": np.zeros((12, 3))}, make_mesh(8))
    results["indivisible_error"] = None
except T2LMError as err:
    results["indivisible_error"] = str(err)
print("RESULT " + json.dumps(results))
'''


def test_update_on_8_devices_equals_single_device():
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=8", JAX_PLATFORMS="cpu")
    proc = subprocess.run(
        [sys.executable, "-c", SUBPROCESS_SRC], env=env, cwd=REPO, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    line = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")][-1]
    results = json.loads(line[len("RESULT ") :])
    single, data8 = results["single"], results["data8"]
    # The 8-device run really is sharded: kernels split over "data", small biases replicated.
    assert data8["kernel_spec"] == [None, "data"] and data8["num_shards"] == 8
    assert data8["mu_spec"] == [None, "data"]  # Adam moments follow their parameter
    assert data8["bias_spec"] == []
    np.testing.assert_allclose(data8["losses"], single["losses"], rtol=0, atol=1e-5)
    assert single["losses"][1] != single["losses"][0]
    assert len(single["leaves"]) == len(data8["leaves"])
    for a, b in zip(single["leaves"], data8["leaves"]):
        np.testing.assert_allclose(np.asarray(b), np.asarray(a), rtol=0, atol=1e-5)
    assert "multiple of the 8 devices" in results["indivisible_error"]


# (b) ---------------------------------------------------------------------------------------------------------
def test_checkpoint_round_trip_restores_everything(tmp_path):
    state, _, update, _ = _setup(seed=0)
    batch_fn = make_batch_fn(1)
    for step in range(3):
        state, _ = update(state, batch_fn(step))
    saved = _host(state)
    # Moments are non-zero and differ from a fresh state's, so a restore that dropped them would be caught.
    mu, nu = saved.opt_state[1][0].mu, saved.opt_state[1][0].nu
    assert all(np.abs(x).min() > 0 for x in jax.tree.leaves(nu))
    assert all(np.abs(x).max() > 0 for x in jax.tree.leaves(mu))

    fresh, _, _, _ = _setup(seed=1)  # other params, zero moments, step 0, other extra and rng
    assert Checkpointer(tmp_path / "empty").restore_latest(fresh) is None

    config = {"model": {"width": 8}, "lr": 1e-2}
    with Checkpointer(tmp_path, every=10, keep=2, config=config) as ckpt:
        assert not ckpt.save(3, state)  # not on the interval
        assert ckpt.save(3, state, force=True)
    assert json.loads((tmp_path / "config.json").read_text()) == config

    with Checkpointer(tmp_path) as ckpt:
        assert ckpt.latest_step() == 3
        restored = ckpt.restore_latest(fresh)
    assert type(restored) is type(state)
    assert int(restored.step) == 3 and int(restored.extra["count"]) == 3
    _assert_trees_equal(_host(restored), saved)
    # Opt-state counts (schedule position) survive as well.
    _assert_trees_equal(_host(restored.opt_state), saved.opt_state)
    _assert_trees_equal(_host(restored.rng), saved.rng)
    # The restored state trains on exactly like the original.
    next_a, _ = update(restored, batch_fn(3))
    with Checkpointer(tmp_path) as ckpt:
        next_b, _ = update(ckpt.restore_latest(fresh), batch_fn(3))
    _assert_trees_equal(_host(next_a), _host(next_b))


def test_checkpointer_keeps_newest(tmp_path):
    state, _, _, _ = _setup()
    with Checkpointer(tmp_path, every=2, keep=2) as ckpt:
        for step in range(1, 9):
            ckpt.save(step, state.replace(step=jnp.asarray(step, jnp.int32)))
        ckpt.wait_until_finished()
        assert ckpt.all_steps() == [6, 8]


# (c) + (d) ---------------------------------------------------------------------------------------------------
class _Stop(Exception):
    pass


def _run(workdir, total, update, seed_state=0, stop_at=None, interrupt=False, calls=None):
    state, state_sharding, _, mesh = _setup(seed=seed_state)
    base = make_batch_fn(7)

    def batch_fn(step):
        if calls is not None:
            calls.append(step)
        if step == stop_at:
            raise KeyboardInterrupt if interrupt else _Stop(f"killed at {step}")
        return base(step)

    def metric_fn(params, extra, batch):
        return {"eval_loss": loss_fn(params, extra, batch, jax.random.PRNGKey(0))[0]}

    eval_step = make_eval_fn(metric_fn, mesh, state_sharding, batch_sharding(mesh))

    def eval_fn(state):
        return mean_metrics(eval_step, state, [make_batch_fn(99)(i) for i in range(2)])

    args = LoopConfig(
        workdir=str(workdir), total_steps=total, log_every=2, eval_every=5, checkpoint_every=3, keep=2,
        progress=False,
    )
    return run_training(args, state, update, batch_fn, eval_fn, config={"total_steps": total})


@pytest.fixture(scope="module")
def update_fn():
    return _setup()[2]


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory, update_fn):
    workdir = tmp_path_factory.mktemp("full")
    return workdir, _host(_run(workdir, 10, update_fn))


@pytest.mark.parametrize("interrupt", [False, True], ids=["killed", "keyboard_interrupt"])
def test_resumed_run_matches_uninterrupted(tmp_path, update_fn, uninterrupted, caplog, interrupt):
    _, reference = uninterrupted
    with pytest.raises(TrainingStopped if interrupt else _Stop):  # Ctrl-C: saved, then TrainingStopped
        _run(tmp_path, 10, update_fn, stop_at=7, interrupt=interrupt)
    # Killed: the last periodic checkpoint (6) survives. Interrupted: the loop saved step 7 on the way out.
    expected = 7 if interrupt else 6
    with Checkpointer(tmp_path) as ckpt:
        assert ckpt.latest_step() == expected

    calls = []
    with caplog.at_level(logging.INFO, logger="t2lm_jax.train"):
        # Another seed for the passed-in state: everything must come from the checkpoint.
        final = _run(tmp_path, 10, update_fn, seed_state=5, calls=calls)
    assert calls == list(range(expected, 10))  # the resumed run asks for exactly the remaining steps
    assert f"restored step {expected} from" in caplog.text
    assert f"starting at step {expected}" in caplog.text
    assert int(final.step) == 10
    _assert_trees_equal(_host(final), reference, atol=1e-6)

    messages = [r["message"] for r in read_jsonl(tmp_path / "metrics.jsonl") if "message" in r]
    assert any(m.startswith(f"restored step {expected} from") for m in messages)
    with Checkpointer(tmp_path) as ckpt:
        assert ckpt.latest_step() == 10

    # Already finished: a third call trains nothing and returns the checkpointed state.
    again = _run(tmp_path, 10, update_fn, seed_state=9, calls=(calls := []))
    assert calls == [] and int(again.step) == 10
    _assert_trees_equal(_host(again), reference, atol=1e-6)


def test_jsonl_and_tensorboard_logs(uninterrupted):
    workdir, _ = uninterrupted
    records = read_jsonl(workdir / "metrics.jsonl")
    train = [r for r in records if r.get("split") == "train"]
    evals = [r for r in records if r.get("split") == "eval"]
    assert [r["step"] for r in train] == [2, 4, 6, 8, 10]
    assert all({"loss", "mse", "grad_norm", "steps_per_sec", "wall_time"} <= r.keys() for r in train)
    assert all(np.isfinite(r["loss"]) for r in train)
    assert [r["step"] for r in evals] == [5, 10] and all("eval_loss" in r for r in evals)
    assert any(r.get("message", "").startswith("starting at step 0") for r in records)
    assert json.loads((workdir / "config.json").read_text()) == {"total_steps": 10}

    event_files = list((workdir / "tensorboard").rglob("events.out.tfevents.*"))
    assert event_files and all(f.stat().st_size > 0 for f in event_files)
    assert b"train/loss" in b"".join(f.read_bytes() for f in event_files)
    scalars = read_tensorboard_scalars(workdir / "tensorboard")
    loss_tb = {step: value for tag, step, value in scalars if tag == "train/loss"}
    assert sorted(loss_tb) == [2, 4, 6, 8, 10]
    for r in train:
        np.testing.assert_allclose(loss_tb[r["step"]], r["loss"], rtol=1e-6)  # TB stores float32
    assert {step for tag, step, _ in scalars if tag == "eval/eval_loss"} == {5, 10}


# (e) ---------------------------------------------------------------------------------------------------------
def _hand_schedule(step, lr, warmup, milestones, factor):
    if step < warmup:
        return lr * step / warmup
    return lr * factor ** sum(step >= m for m in milestones)


@pytest.mark.parametrize("warmup,milestones", [(4, [10, 20]), (0, [3, 7, 8]), (5, [])])
def test_schedule_matches_hand_computed(warmup, milestones):
    lr = 2e-4
    schedule = warmup_step_decay_schedule(lr, warmup, milestones, 0.5)
    for step in [0, 1, 2, 3, 4, 5, 7, 8, 9, 10, 11, 15, 19, 20, 21, 100]:
        np.testing.assert_allclose(
            float(schedule(step)), _hand_schedule(step, lr, warmup, milestones, 0.5), rtol=1e-6, atol=1e-12
        )
    with pytest.raises(T2LMError, match="decay_steps"):
        warmup_step_decay_schedule(lr, 10, [5])


def test_optimizer_follows_schedule():
    # Warm-up from 0: the first update leaves the parameters unchanged (besides weight decay × lr = 0).
    state, _, update, _ = _setup(lr=1e-2, warmup=2)
    before = _host(state.params)
    state, _ = update(state, make_batch_fn(0)(0))
    _assert_trees_equal(_host(state.params), before)
    state, _ = update(state, make_batch_fn(0)(1))
    assert not np.allclose(np.asarray(state.params["dense1"]["kernel"]), before["dense1"]["kernel"])


# (f) ---------------------------------------------------------------------------------------------------------
def test_batch_fn_is_pure():
    batch_fn = make_batch_fn(11)
    a, b = batch_fn(5), batch_fn(5)
    _assert_trees_equal(a, b)
    _ = batch_fn(6)  # calling other steps in between changes nothing
    _assert_trees_equal(batch_fn(5), a)
    assert not np.array_equal(batch_fn(6)["x"], a["x"])
    assert not np.array_equal(make_batch_fn(12)(5)["x"], a["x"])


def test_optimizer_from_config_is_the_configured_adamw_and_schedule():
    import ml_collections

    from t2lm_jax.train.state import adamw_with_warmup_step_decay, optimizer_from_config, warmup_step_decay_schedule

    optim = ml_collections.ConfigDict(dict(lr=1e-3, warmup_steps=3, decay_steps=(5, 8), decay_factor=0.5,
                                           weight_decay=0.01, grad_clip=0.0))
    optimizer, schedule = optimizer_from_config(optim)
    reference = warmup_step_decay_schedule(1e-3, 3, (5, 8), 0.5)
    np.testing.assert_allclose([float(schedule(s)) for s in range(10)], [float(reference(s)) for s in range(10)])
    params = {"w": jnp.arange(4.0)}
    grads = {"w": jnp.array([1.0, -2.0, 3.0, -4.0])}
    expected_opt = adamw_with_warmup_step_decay(1e-3, 3, (5, 8), 0.5, weight_decay=0.01, grad_clip=None)
    state, expected_state = optimizer.init(params), expected_opt.init(params)
    for _ in range(4):
        updates, state = optimizer.update(grads, state, params)
        expected, expected_state = expected_opt.update(grads, expected_state, params)
        np.testing.assert_array_equal(updates["w"], expected["w"])
