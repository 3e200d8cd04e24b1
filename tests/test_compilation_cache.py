"""JAX's persistent compilation cache of command-line runs (t2lm_jax.compilation_cache): where it lives, how it
is turned off, and that a second run loads what the first compiled and writes the same bytes."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np

from t2lm_jax.compilation_cache import CACHE_ENV, default_cache_dir

ARGS = ["generate", "--text=a person walks forward.", "--length=40", "--text=then jumps.", "--length=36",
        "--formats=npy"]


def test_default_cache_dir_follows_the_environment(monkeypatch, tmp_path):
    monkeypatch.delenv(CACHE_ENV, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert default_cache_dir() == tmp_path / "xdg" / "t2lm_jax" / "jax_compilation"
    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "mine"))
    assert default_cache_dir() == tmp_path / "mine"
    for off in ("off", "0", "", "OFF", "false"):
        monkeypatch.setenv(CACHE_ENV, off)
        assert default_cache_dir() is None


def _run(tmp_path, out, cache) -> subprocess.CompletedProcess:
    env = dict(os.environ, **{CACHE_ENV: str(cache)})
    return subprocess.run([sys.executable, "-m", "t2lm_jax.cli", *ARGS, f"--out={out}"], env=env,
                          capture_output=True, text=True, timeout=600)


def test_a_second_run_reads_the_cache_and_writes_the_same_bytes(tmp_path):
    cache = tmp_path / "cache"
    first = _run(tmp_path, tmp_path / "a", cache)
    assert first.returncode == 0 and first.stderr == "", first.stderr
    entries = sorted(p.name for p in cache.iterdir())
    assert len(entries) >= 5  # text encoder, sampler, decoder, features_to_joints, ...
    second = _run(tmp_path, tmp_path / "b", cache)
    assert second.returncode == 0 and second.stderr == ""
    assert sorted(p.name for p in cache.iterdir()) == entries  # nothing new to compile
    off = _run(tmp_path, tmp_path / "c", "off")
    assert off.returncode == 0
    for name in ("joints.npy", "features.npy"):
        a, b, c = (np.load(tmp_path / d / name) for d in "abc")
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(a, c)
