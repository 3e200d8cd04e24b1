"""Faults and bad input: output folders that never lose a user's files, checkpoints that fall back to the last
good step, the workdir lock, SIGTERM / SIGINT on a real run, the non-finite guard, resumes with another config,
and user errors that must end in one line with exit code 2."""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from t2lm_jax import cli
from t2lm_jax.errors import NonFiniteError, T2LMError, TrainingStopped
from t2lm_jax.files import MANIFEST, check_output_folder, staged_folder
from t2lm_jax.train import Checkpointer, LoopConfig, run_training
from t2lm_jax.train.workdir import LOCK_FILE, WorkdirLock, resume_config_changes

from test_train_machinery import _assert_trees_equal, _host, _setup, make_batch_fn

REPO = Path(__file__).resolve().parents[1]


def _tree(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


# ----------------------------------------------------------------------------------------------------------
# output folders


def test_overwrite_never_deletes_files_t2lm_did_not_write(tmp_path, monkeypatch, capsys):
    home = tmp_path / "home"
    home.mkdir()
    (home / "thesis.tex").write_text("years of work")
    (home / "data").mkdir()
    (home / "data" / "x.npy").write_bytes(b"\x93NUMPY")
    before = _tree(home)
    monkeypatch.chdir(home)
    code = cli.main(["t2lm", "generate", "--text=a person walks forward.", "--length=60", "--out=.", "--overwrite"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "did not write" in err and "thesis.tex" in err, err
    assert _tree(home) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["home"]  # no staging folder left beside it
    with pytest.raises(T2LMError, match="did not write"):
        with staged_folder(home, overwrite=True) as staging:
            (staging / "joints.npy").write_bytes(b"new")
    assert _tree(home) == before


def test_own_folders_are_replaced_and_foreign_additions_protect_them(tmp_path):
    out = tmp_path / "out"
    with staged_folder(out) as staging:
        (staging / "a.txt").write_text("first")
        (staging / "sub").mkdir()
        (staging / "sub" / "b.txt").write_text("b")
    manifest = json.loads((out / MANIFEST).read_text())
    assert manifest["entries"] == ["a.txt", "sub"]
    with pytest.raises(T2LMError, match="not empty"):  # needs --overwrite
        check_output_folder(out)
    with staged_folder(out, overwrite=True) as staging:
        (staging / "a.txt").write_text("second")
    assert (out / "a.txt").read_text() == "second" and not (out / "sub").exists()
    (out / "notes.md").write_text("mine")  # the user adds a file to an output folder
    with pytest.raises(T2LMError, match="notes.md"):
        check_output_folder(out, overwrite=True)
    assert (out / "notes.md").read_text() == "mine"
    empty = tmp_path / "empty"
    empty.mkdir()
    with staged_folder(empty) as staging:  # an existing empty folder is fine without --overwrite
        (staging / "c.txt").write_text("c")
    assert (empty / "c.txt").read_text() == "c"


def test_output_paths_that_cannot_work_are_refused_up_front(tmp_path):
    afile = tmp_path / "afile"
    afile.write_text("x")
    with pytest.raises(T2LMError, match="is a file, not a folder"):
        check_output_folder(afile / "out")
    with pytest.raises(T2LMError, match="not a folder"):
        check_output_folder(afile, overwrite=True)
    with pytest.raises(T2LMError, match="root"):
        check_output_folder("/", overwrite=True)
    assert afile.read_text() == "x"


def test_write_errors_name_the_folder_and_leave_nothing(tmp_path):
    out = tmp_path / "deep" / "er" / "out"
    with pytest.raises(T2LMError, match="No space left"):
        with staged_folder(out, what="--out"):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    assert list(tmp_path.iterdir()) == []  # the parents it created are gone too
    with pytest.raises(T2LMError, match="Read-only"):
        with staged_folder(out, what="--out") as staging:
            raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(staging / "joints.npy"))
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(RuntimeError):  # other errors pass through unchanged
        with staged_folder(out):
            raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []


def test_generate_checks_out_before_any_work(tmp_path, capsys, monkeypatch):
    import t2lm_jax.generate as generate_module

    def fail(*args, **kwargs):
        raise AssertionError("generation started before --out was checked")

    monkeypatch.setattr(generate_module, "load_demo_model", fail)
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("k")
    code = cli.main(["t2lm", "generate", "--text=a person walks.", "--length=60", f"--out={out}"])
    assert code == 2 and "keep.txt" in capsys.readouterr().err
    (tmp_path / "file").write_text("f")
    code = cli.main(["t2lm", "generate", "--text=a person walks.", "--length=60", f"--out={tmp_path / 'file' / 'o'}"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "is a file" in err


def test_prompt_files_that_are_not_utf8_are_one_line_errors(tmp_path, capsys):
    bad = tmp_path / "prompts.txt"
    bad.write_bytes(b"a person walks#60\n\xff\xfe waves#40\n")
    code = cli.main(["t2lm", "generate", f"--prompts={bad}", f"--out={tmp_path / 'o'}"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "not UTF-8" in err and str(bad) in err
    assert not (tmp_path / "o").exists()
    directory = tmp_path / "adir.txt"
    directory.mkdir()
    code = cli.main(["t2lm", "generate", f"--prompts={directory}", f"--out={tmp_path / 'o'}"])
    assert code == 2 and f"--prompts: {directory} is a folder, not a file" in capsys.readouterr().err
    code = cli.main(["t2lm", "evaluate", "--protocol=families", f"--prompts={directory}", f"--out={tmp_path / 'o'}"])
    assert code == 2 and f"--prompts: {directory} is a folder, not a file" in capsys.readouterr().err
    code = cli.main(["t2lm", "generate", f"--prompts={tmp_path / 'none.txt'}", f"--out={tmp_path / 'o'}"])
    assert code == 2 and "none.txt does not exist" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


# ----------------------------------------------------------------------------------------------------------
# training: checkpoints, lock, config, signals, non-finite values


def _loop(workdir, total, update, state, batch_fn=None, config=None, **overrides):
    args = LoopConfig(workdir=str(workdir), total_steps=total, log_every=2, eval_every=0, checkpoint_every=2,
                      keep=3, progress=False, **overrides)
    return run_training(args, state, update, batch_fn or make_batch_fn(7),
                        config=config if config is not None else {"lr": 0.01})


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An uninterrupted 8-step run."""
    state, _, update, _ = _setup()
    return _host(_loop(tmp_path_factory.mktemp("ref"), 8, update, state))


def _damage(step_dir: Path, how: str) -> str:
    if how == "truncated array file":  # every array data file cut to a third (OCDBT keeps them in d/ folders)
        arrays = [p for p in step_dir.rglob("*") if p.is_file() and p.parent.name == "d"]
        assert arrays
        for target in arrays:
            target.write_bytes(target.read_bytes()[: target.stat().st_size // 3])
        return arrays[0].name
    if how == "missing metadata":
        for path in step_dir.rglob("_METADATA"):
            path.unlink()
        return "_METADATA"
    if how == "missing item folder":
        item = next(p for p in step_dir.iterdir() if p.is_dir())
        import shutil

        shutil.rmtree(item)
        return item.name
    raise ValueError(how)


@pytest.mark.parametrize("how", ["truncated array file", "missing metadata", "missing item folder"])
def test_an_unreadable_newest_checkpoint_falls_back_to_the_previous_step(tmp_path, reference, capsys, how):
    state, _, update, _ = _setup()
    _loop(tmp_path, 6, update, state)  # checkpoints 2, 4, 6
    damaged = _damage(tmp_path / "checkpoints" / "6", how)
    capsys.readouterr()
    state, _, update, _ = _setup(seed=3)  # everything must come from the checkpoint
    final = _loop(tmp_path, 8, update, state)
    err = capsys.readouterr().err
    assert f"checkpoint step 6 ({tmp_path / 'checkpoints' / '6'}) cannot be read" in err, err
    assert "unreadable_checkpoints" in err
    if how != "truncated array file":  # (the array store's own error is shown for a truncated file)
        assert f"{tmp_path / 'checkpoints' / '6'}/" in err and f"{damaged} is missing" in err, err
    assert "restored step 4 from" in err and "Traceback" not in err
    _assert_trees_equal(_host(final), reference, atol=1e-6)  # as if never interrupted
    with Checkpointer(tmp_path) as checkpointer:
        assert checkpointer.latest_step() == 8 and 6 in checkpointer.all_steps()  # step 6 written anew


def test_partial_folders_of_an_interrupted_save_are_ignored(tmp_path, reference, capsys):
    """A save killed half-way leaves Orbax's temporary folder (damaged arrays, no commit metadata): it is not taken
    for a checkpoint, and the run finishes as if never interrupted (a damaged committed step: the test above)."""
    import shutil

    state, _, update, _ = _setup()
    _loop(tmp_path, 6, update, state)  # checkpoints 2, 4, 6
    checkpoints = tmp_path / "checkpoints"
    partial = checkpoints / "8.orbax-checkpoint-tmp-1797350000000000"
    shutil.copytree(checkpoints / "6", partial)
    for path in partial.rglob("*"):
        if path.is_file() and path.parent.name == "d":
            path.write_bytes(path.read_bytes()[:10])
    (partial / "_CHECKPOINT_METADATA").unlink(missing_ok=True)
    capsys.readouterr()
    state, _, update, _ = _setup(seed=3)
    final = _loop(tmp_path, 8, update, state)
    err = capsys.readouterr().err
    assert "restored step 6 from" in err and "cannot be read" not in err and "Traceback" not in err, err
    _assert_trees_equal(_host(final), reference, atol=1e-6)
    with Checkpointer(tmp_path) as checkpointer:
        assert checkpointer.latest_step() == 8
        assert sorted(checkpointer.all_steps()) == [4, 6, 8]  # keep=3 readable steps


def test_a_changed_config_is_refused_on_resume_before_anything_is_written(tmp_path):
    state, _, update, _ = _setup()
    _loop(tmp_path, 4, update, state, config={"model": {"width": 64}, "train": {"total_steps": 4}})
    before = _tree(tmp_path)
    state, _, update, _ = _setup()
    with pytest.raises(T2LMError, match=r"model\.width: 64 → 128"):
        _loop(tmp_path, 6, update, state, config={"model": {"width": 128}, "train": {"total_steps": 6}})
    assert _tree(tmp_path) == before
    # total_steps may change: the run goes on
    state, _, update, _ = _setup()
    final = _loop(tmp_path, 6, update, state, config={"model": {"width": 64}, "train": {"total_steps": 6}})
    assert int(final.step) == 6
    assert resume_config_changes({"a": (1, 2), "train": {"keep": 3}}, {"a": [1, 2], "train": {"keep": 9}}) == []


def test_decay_milestones_the_run_has_not_reached_may_change_on_resume(tmp_path, capsys):
    saved = {"optim": {"decay_steps": [6000]}}
    assert resume_config_changes(saved, {"optim": {"decay_steps": [2750]}}, step=1500) == []
    assert resume_config_changes(saved, {"optim": {"decay_steps": [1500, 7000]}}, step=1500) == []
    assert resume_config_changes(saved, {"optim": {"decay_steps": []}}, step=1500) == []
    # a milestone before the resume step would have changed updates already done
    assert resume_config_changes(saved, {"optim": {"decay_steps": [1499]}}, step=1500) == [
        "optim.decay_steps: [6000] → [1499]"]
    assert resume_config_changes({"optim": {"decay_steps": [1000]}}, {"optim": {"decay_steps": [3000]}},
                                 step=1500) == ["optim.decay_steps: [1000] → [3000]"]
    # without a step (nothing saved) nothing is admitted
    assert resume_config_changes(saved, {"optim": {"decay_steps": [2750]}}) == [
        "optim.decay_steps: [6000] → [2750]"]
    # through the loop: a run saved at step 4 resumes with a milestone moved from 100 to 5, not to 3
    state, _, update, _ = _setup()
    _loop(tmp_path, 4, update, state, config={"optim": {"decay_steps": [100]}})
    state, _, update, _ = _setup()
    with pytest.raises(T2LMError, match=r"optim\.decay_steps: \[100\] → \[3\]"):
        _loop(tmp_path, 6, update, state, config={"optim": {"decay_steps": [3]}})
    state, _, update, _ = _setup()
    capsys.readouterr()
    final = _loop(tmp_path, 6, update, state, config={"optim": {"decay_steps": [5]}})
    assert int(final.step) == 6
    assert "resuming with changed optim.decay_steps: [100] → [5]" in capsys.readouterr().err
    # config.json now records the schedule the run went on with: resuming with it again changes nothing
    assert json.loads((tmp_path / "config.json").read_text()) == {"optim": {"decay_steps": [5]}}
    state, _, update, _ = _setup()
    final = _loop(tmp_path, 8, update, state, config={"optim": {"decay_steps": [5]}})
    assert int(final.step) == 8 and "resuming with changed" not in capsys.readouterr().err


def test_the_workdir_lock(tmp_path):
    holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        import socket

        (tmp_path / LOCK_FILE).write_text(json.dumps({"pid": holder.pid, "host": socket.gethostname(),
                                                      "started": "earlier"}))
        state, _, update, _ = _setup()
        with pytest.raises(T2LMError, match=f"in use by process {holder.pid}"):
            _loop(tmp_path, 2, update, state)
        assert not (tmp_path / "checkpoints").exists() and not (tmp_path / "metrics.jsonl").exists()
    finally:
        holder.kill()
        holder.wait()
    messages = []
    with WorkdirLock(tmp_path, announce=messages.append) as lock:  # the holder is gone: a stale lock
        assert lock.held and json.loads((tmp_path / LOCK_FILE).read_text())["pid"] == os.getpid()
        with pytest.raises(T2LMError, match="in use"):
            WorkdirLock(tmp_path).acquire()
    assert messages and "stale lock" in messages[0] and not (tmp_path / LOCK_FILE).exists()
    (tmp_path / LOCK_FILE).write_text(json.dumps({"pid": 1, "host": "another-host", "started": "x"}))
    with pytest.raises(T2LMError, match="another-host"):
        WorkdirLock(tmp_path).acquire()


def test_train_refuses_a_locked_or_reconfigured_workdir_before_loading_data(tmp_path, capsys):
    import socket

    from t2lm_jax.configs import vqvae as vqvae_configs
    from t2lm_jax.train.checkpoint import CONFIG_FILE, config_to_json

    workdir, missing = tmp_path / "run", tmp_path / "no_data"
    workdir.mkdir()
    args = ["t2lm", "train", f"--config={REPO / 't2lm_jax/configs/vqvae.py'}:tiny", f"--workdir={workdir}",
            f"--config.data.root={missing}"]
    assert cli.main(args) == 2  # a fresh workdir gets as far as the data, which is missing
    assert str(missing) in capsys.readouterr().err
    saved = vqvae_configs.get_config("tiny")
    saved.data.root, saved.model.width = str(missing), 32
    (workdir / CONFIG_FILE).write_text(config_to_json(saved))
    assert cli.main(args) == 2
    err = capsys.readouterr().err.strip()
    assert "model.width: 32 → 64" in err and str(missing) not in err and len(err.splitlines()) == 1, err
    (workdir / CONFIG_FILE).unlink()
    holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        (workdir / LOCK_FILE).write_text(json.dumps({"pid": holder.pid, "host": socket.gethostname(),
                                                     "started": "earlier"}))
        assert cli.main(args) == 2
        err = capsys.readouterr().err
        assert f"in use by process {holder.pid}" in err and str(missing) not in err, err
    finally:
        holder.kill()
        holder.wait()
    assert sorted(p.name for p in workdir.iterdir()) == [LOCK_FILE]  # nothing written by the refused runs


def test_a_workdir_that_is_a_file_is_a_user_error(tmp_path):
    afile = tmp_path / "w"
    afile.write_text("x")
    state, _, update, _ = _setup()
    with pytest.raises(T2LMError, match="not a folder"):
        _loop(afile, 2, update, state)


def test_non_finite_loss_stops_the_run_and_keeps_the_last_good_checkpoint(tmp_path):
    state, _, update, _ = _setup()
    good = make_batch_fn(7)

    def batch_fn(step):
        batch = good(step)
        if step == 4:  # the update of step 5 sees a NaN input
            batch["x"][0, 0] = np.nan
        return batch

    with pytest.raises(NonFiniteError, match=r"step 5: \w+ is nan"):
        _loop(tmp_path, 8, update, state, batch_fn=batch_fn)
    with Checkpointer(tmp_path) as checkpointer:
        assert checkpointer.all_steps() == [2, 4]
    state, _, update, _ = _setup(lr=float("nan"))
    with pytest.raises(NonFiniteError, match="step"):
        _loop(tmp_path / "nan_lr", 4, update, state)
    with Checkpointer(tmp_path / "nan_lr") as checkpointer:
        assert checkpointer.all_steps() == []


SIGNAL_SCRIPT = textwrap.dedent('''
    import sys, time
    sys.path.insert(0, {tests!r})
    from test_train_machinery import _setup, make_batch_fn
    from t2lm_jax.errors import TrainingStopped
    from t2lm_jax.train import LoopConfig, run_training

    state, _, update, _ = _setup()
    base = make_batch_fn(7)

    def batch_fn(step):
        time.sleep(0.05)
        return base(step)

    args = LoopConfig(workdir={workdir!r}, total_steps=2000, log_every=10, checkpoint_every=500, keep=3,
                      progress=False)
    try:
        run_training(args, state, update, batch_fn, config={{"lr": 0.01}})
    except TrainingStopped as stop:
        print(f"t2lm train: {{stop}}", file=sys.stderr)
        sys.exit(stop.exit_code)
''')


@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)], ids=["SIGTERM", "SIGINT"])
def test_signals_save_the_current_step_and_exit_cleanly(tmp_path, sig, code):
    script = SIGNAL_SCRIPT.format(tests=str(REPO / "tests"), workdir=str(tmp_path / "run"))
    proc = subprocess.Popen([sys.executable, "-c", script], cwd=REPO, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    metrics = tmp_path / "run" / "metrics.jsonl"
    while time.time() < deadline:  # wait until it trains (some steps logged)
        if metrics.exists() and '"split": "train"' in metrics.read_text():
            break
        time.sleep(0.2)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == code, err
    assert "Traceback" not in err and "saved step" in err, err
    saved = int(err.split("saved step ")[1].split()[0])
    assert 10 <= saved < 2000
    with Checkpointer(tmp_path / "run") as checkpointer:
        assert checkpointer.latest_step() == saved
    assert not (tmp_path / "run" / LOCK_FILE).exists()


def test_cli_exit_codes_for_stopped_and_non_finite_runs(monkeypatch, capsys):
    def stopped(flag_values):
        raise TrainingStopped(signal.SIGTERM, 12, "SIGTERM: saved step 12 to /w/checkpoints")

    def nan(flag_values):
        raise NonFiniteError("step 3: loss is nan (not finite)")

    monkeypatch.setitem(cli.COMMANDS, "train", stopped)
    assert cli.main(["t2lm", "train"]) == 143
    assert "saved step 12" in capsys.readouterr().err
    monkeypatch.setitem(cli.COMMANDS, "train", nan)
    assert cli.main(["t2lm", "train"]) == 3
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "step 3: loss is nan" in err


# ----------------------------------------------------------------------------------------------------------
# user errors: one line, exit 2, nothing written


def _copy_model(tmp_path) -> Path:
    import shutil

    from t2lm_jax.generate import DEMO_MODEL_DIR

    folder = tmp_path / "model"
    shutil.copytree(DEMO_MODEL_DIR, folder)
    return folder


@pytest.mark.parametrize("damage", ["truncated", "empty", "garbage"])
def test_damaged_safetensors_in_a_model_folder(tmp_path, capsys, damage):
    folder = _copy_model(tmp_path)
    path = folder / "text2code.safetensors"
    data = path.read_bytes()
    path.write_bytes({"truncated": data[: len(data) // 2], "empty": b"", "garbage": b"not a tensor file" * 9}[damage])
    code = cli.main(["t2lm", "generate", "--text=a person walks.", "--length=60", f"--model={folder}",
                     f"--out={tmp_path / 'out'}"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "text2code.safetensors" in err, err
    assert not (tmp_path / "out").exists()


def test_model_json_that_disagrees_with_its_weights(tmp_path, capsys):
    folder = _copy_model(tmp_path)
    description = json.loads((folder / "model.json").read_text())
    description["text2code"]["width"] *= 2
    for stack in ("h1", "h2"):
        description["text2code"][stack]["width"] *= 2
    (folder / "model.json").write_text(json.dumps(description))
    code = cli.main(["t2lm", "generate", "--text=a person walks.", "--length=60", f"--model={folder}",
                     f"--out={tmp_path / 'out'}"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "text2code.safetensors" in err and "shape" in err, err
    description = json.loads((folder / "model.json").read_text())
    description["text2code"]["width"] //= 2
    for stack in ("h1", "h2"):
        description["text2code"][stack]["width"] //= 2
    description["vqvae"]["model"]["width"] = 64
    (folder / "model.json").write_text(json.dumps(description))
    code = cli.main(["t2lm", "generate", "--text=a person walks.", "--length=60", f"--model={folder}",
                     f"--out={tmp_path / 'out'}"])
    err = capsys.readouterr().err
    assert code == 2 and "vqvae.safetensors" in err and "shape" in err, err


@pytest.mark.parametrize("seed", [2**63, -1])
def test_seeds_out_of_range(tmp_path, capsys, seed):
    code = cli.main(["t2lm", "generate", "--text=a person walks.", "--length=60", f"--seed={seed}",
                     f"--out={tmp_path / 'out'}"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "--seed" in err, err
    assert not (tmp_path / "out").exists()


def test_a_damaged_cache_shard_is_rebuilt_with_a_warning(tmp_path):
    from t2lm_jax.text.cache import EmbeddingCache

    class Backbone:
        name, dim, weights_hash, calls = "toy", 3, "abc123", 0

        def embed(self, texts, batch_size=64):
            Backbone.calls += 1
            return np.array([[len(t), 1.0, 2.0] for t in texts], np.float32)

    cache = EmbeddingCache(tmp_path)
    first = cache.embed(Backbone(), ["walk", "run fast"])
    shard = next(cache.folder("toy", "abc123").glob("shard-*.npz"))
    shard.write_bytes(b"PK\x03\x04 half a zip file")
    with pytest.warns(RuntimeWarning, match="damaged"):
        again = EmbeddingCache(tmp_path).embed(Backbone(), ["walk", "run fast"])
    np.testing.assert_array_equal(first, again)
    assert Backbone.calls == 2 and not shard.exists()


def test_non_finite_joints_and_features_name_the_frame(tmp_path):
    from t2lm_jax.motion.representation import features_to_joints, joints_to_features

    joints = np.random.default_rng(0).standard_normal((30, 22, 3)).astype(np.float32)
    joints[7, 13, 1] = np.nan
    with pytest.raises(T2LMError, match="frame 7, joint 13"):
        joints_to_features(joints)
    features = np.zeros((12, 263), np.float32)
    features[4, 100] = np.inf
    with pytest.raises(T2LMError, match="frame 4, channel 100"):
        features_to_joints(features)


def test_a_5000_deep_bvh_hierarchy_is_refused(tmp_path):
    from t2lm_jax.motion import read_bvh

    lines = ["HIERARCHY", "ROOT Hips", "{", "OFFSET 0 0 0",
             "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"]
    for index in range(5000):
        lines += [f"JOINT j{index}", "{", "OFFSET 0 1 0", "CHANNELS 3 Zrotation Xrotation Yrotation"]
    lines += ["}"] * 5001 + ["MOTION", "Frames: 1", "Frame Time: 0.05", " ".join(["0"] * (6 + 3 * 5000))]
    path = tmp_path / "deep.bvh"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(T2LMError, match="nested more than"):
        read_bvh(path)


def test_output_folders_that_are_not_writable(tmp_path, monkeypatch):
    import t2lm_jax.files as files

    monkeypatch.setattr(files.os, "access", lambda path, mode: False)  # as if read-only (root bypasses modes)
    with pytest.raises(T2LMError, match="not writable"):
        check_output_folder(tmp_path / "new")


def test_training_that_diverges_to_nan_exits_3_and_saves_nothing(tmp_path, capsys):
    """A learning rate of 1e38 (finite: --config.optim.lr=nan itself is refused as an override) sends the weights
    past float32's range after the first update; the next loss is not finite."""
    from t2lm_jax.corpus.build import build_starter_corpus

    root = tmp_path / "starter"
    build_starter_corpus(root, seed=3, per_family=3, per_pair=0, transitions=0, deepmimic=False, progress=False,
                         families=["walk", "wave", "squat", "jump"])  # 15 motions
    workdir = tmp_path / "run"
    code = cli.main(["t2lm", "train", "--config=vqvae:tiny",
                     f"--workdir={workdir}", f"--config.data.root={root}", "--config.optim.lr=1e38",
                     "--config.data.batch_size=4", "--config.data.val_items=4", "--config.model.width=16",
                     "--config.model.code_dim=16", "--config.train.total_steps=4", "--config.train.progress=False"])
    err = capsys.readouterr().err
    assert code == 3 and "not finite" in err and "Traceback" not in err, err
    with Checkpointer(workdir) as checkpointer:
        assert checkpointer.all_steps() == []


def test_reading_a_run_falls_back_from_an_unreadable_newest_checkpoint(tmp_path):
    from t2lm_jax.train.checkpoint import read_checkpoint

    state, _, update, _ = _setup()
    _loop(tmp_path, 6, update, state)
    _damage(tmp_path / "checkpoints" / "6", "truncated array file")
    step, tree = read_checkpoint(tmp_path)
    assert step == 4 and int(tree["step"]) == 4
    with pytest.raises(T2LMError, match=r"checkpoints/6: checkpoint cannot be read"):
        read_checkpoint(tmp_path, 6)
