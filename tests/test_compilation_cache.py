"""JAX's persistent compilation cache of command-line runs (t2lm_jax.compilation_cache): where it lives, how it
is turned off, and that a second run loads what the first compiled and writes the same bytes."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from t2lm_jax.compilation_cache import CACHE_ENV, ENTRY_SUFFIX, default_cache_dir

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


# ----------------------------------------------------------------------------------------------------------
# entries that cannot be read: one warning line naming the file, compiled again, the entry replaced

PROGRAMS = '''
import sys
from t2lm_jax.compilation_cache import enable_compilation_cache
enable_compilation_cache(sys.argv[1])
import jax, jax.numpy as jnp
x = jnp.linspace(0.0, 1.0, 8)
print([float(jax.jit(f)(x).sum()) for f in (jnp.sin, jnp.cos, jnp.tanh)])
'''


def _programs(cache) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", PROGRAMS, str(cache)], capture_output=True, text=True, timeout=300,
                          env=dict(os.environ, JAX_PLATFORMS="cpu"))


def _entry(cache, program):
    (path,) = cache.glob(f"jit_{program}-*{ENTRY_SUFFIX}")
    return path


def test_damaged_entries_are_one_line_each_and_replaced(tmp_path):
    cache = tmp_path / "cache"
    clean = _programs(cache)
    assert clean.returncode == 0 and clean.stderr == "", clean.stderr
    entries = sorted(p.name for p in cache.iterdir())
    sin, cos, tanh = (_entry(cache, name) for name in ("sin", "cos", "tanh"))
    sin.write_bytes(np.random.default_rng(0).bytes(sin.stat().st_size))  # random bytes
    cos.write_bytes(cos.read_bytes()[: cos.stat().st_size // 2])  # truncated
    tanh.write_bytes(_other_program_entry(cache, tanh))  # wrong key: another program's entry
    damaged = _programs(cache)
    assert damaged.returncode == 0 and damaged.stdout == clean.stdout, damaged.stderr  # the right numbers
    lines = damaged.stderr.splitlines()
    assert len(lines) == 3 and all("damaged" in line for line in lines), damaged.stderr
    for path, why in ((sin, "not an entry of this cache"), (cos, "checksum"), (tanh, "another program")):
        (line,) = [line for line in lines if str(path) in line]
        assert why in line, line
    healed = _programs(cache)
    assert healed.returncode == 0 and healed.stderr == "" and healed.stdout == clean.stdout, healed.stderr
    assert sorted(p.name for p in cache.iterdir()) == entries


def _other_program_entry(cache, target):
    """The bytes of another program's entry, as if saved under `target`'s key (JAX's own file cache runs such
    an entry: a wrong result without any error)."""
    other = next(p for p in sorted(cache.glob(f"*{ENTRY_SUFFIX}")) if p != target)
    return other.read_bytes()


def test_checked_file_cache_entries(tmp_path):
    from test_cache_healing import printed_warnings

    from t2lm_jax.compilation_cache import CheckedFileCache, pack_entry, unpack_entry

    cache = CheckedFileCache(tmp_path)
    value = np.random.default_rng(1).bytes(4096)
    cache.put("jit_f-1", value)
    assert cache.get("jit_f-1") == value and cache.get("jit_g-2") is None
    assert unpack_entry("jit_f-1", pack_entry("jit_f-1", value)) == (value, None)
    path = cache.entry_path("jit_f-1")
    damages = {
        "random bytes": np.random.default_rng(2).bytes(4096),
        "truncated": pack_entry("jit_f-1", value)[:2000],
        "cut in its header": pack_entry("jit_f-1", value)[:40],
        "wrong key": pack_entry("jit_g-2", value),
        "JAX's own format": value,
    }
    for how, data in damages.items():
        path.write_bytes(data)
        with printed_warnings() as lines:
            assert cache.get("jit_f-1") is None, how
        assert len(lines) == 1 and str(path) in lines[0], (how, lines)
        assert not path.exists(), how  # removed: the next put writes it anew
        cache.put("jit_f-1", value)
        with printed_warnings() as lines:
            assert cache.get("jit_f-1") == value
        assert lines == []


def test_a_folder_that_cannot_be_written_is_used_read_only(tmp_path, monkeypatch):
    from test_cache_healing import printed_warnings

    import t2lm_jax.compilation_cache as compilation_cache

    cache = compilation_cache.CheckedFileCache(tmp_path)
    cache.put("jit_f-1", b"compiled")

    def refuse(path, data):
        raise PermissionError(13, "Permission denied", str(path))

    monkeypatch.setattr(compilation_cache, "_write_whole", refuse)
    with printed_warnings() as lines:
        cache.put("jit_g-2", b"other")
        cache.put("jit_h-3", b"third")
        assert cache.get("jit_f-1") == b"compiled" and cache.get("jit_g-2") is None
    assert len(lines) == 1 and "cannot be written" in lines[0] and "read-only" in lines[0], lines
    assert str(tmp_path) in lines[0] and not cache.writable


def test_a_cache_folder_that_cannot_be_made_or_written_is_one_line(tmp_path):
    (tmp_path / "file").write_text("not a folder")
    below_a_file = _programs(tmp_path / "file" / "cache")
    assert below_a_file.returncode == 0, below_a_file.stderr
    lines = below_a_file.stderr.splitlines()
    assert len(lines) == 1 and "cannot be made" in lines[0] and str(tmp_path / "file" / "cache") in lines[0], lines
    if os.geteuid() == 0:  # root writes anywhere a mode allows nothing: /proc takes no new file from anyone
        read_only = Path("/proc")
    else:
        read_only = tmp_path / "read_only"
        read_only.mkdir()
        read_only.chmod(0o555)
    run = _programs(read_only)
    assert run.returncode == 0 and run.stdout == _programs(tmp_path / "fresh").stdout, run.stderr
    lines = run.stderr.splitlines()
    assert len(lines) == 1 and "cannot be written" in lines[0] and "read-only" in lines[0], lines
