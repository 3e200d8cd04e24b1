"""Single files are written whole or not at all through t2lm_jax.files (dataset files, cache shards, a run's
config, rendered images, reports)."""

from __future__ import annotations

import os

import numpy as np
import pytest

from t2lm_jax.files import atomic_path, atomic_write, write_bytes_atomic, write_text_atomic


def test_atomic_writes_replace_whole_files_with_the_usual_permissions(tmp_path):
    target = tmp_path / "new" / "folder" / "file.bin"
    assert write_bytes_atomic(target, b"\x00one") == target and target.read_bytes() == b"\x00one"
    assert write_text_atomic(target, "zwei — 2\n") == target and target.read_bytes() == "zwei — 2\n".encode()
    mask = os.umask(0)
    os.umask(mask)
    assert target.stat().st_mode & 0o777 == 0o666 & ~mask
    with atomic_write(tmp_path / "array.npy", fsync=True) as stream:
        np.save(stream, np.arange(3, dtype=np.float32), allow_pickle=False)
    np.testing.assert_array_equal(np.load(tmp_path / "array.npy"), [0, 1, 2])
    with atomic_path(tmp_path / "by_name.txt") as temporary:
        assert temporary.parent == tmp_path and temporary.name.endswith(".tmp") and temporary.is_file()
        temporary.write_text("written by name")
    assert (tmp_path / "by_name.txt").read_text() == "written by name"
    assert not [name for name in os.listdir(tmp_path) if name.endswith(".tmp")]


def test_a_failed_atomic_write_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "file.txt"
    target.write_text("old")
    with pytest.raises(OSError, match="No space left"):
        with atomic_write(target) as stream:
            stream.write(b"partial")
            raise OSError(28, "No space left on device")
    with pytest.raises(KeyboardInterrupt):
        with atomic_path(target) as temporary:
            temporary.write_text("partial")
            raise KeyboardInterrupt
    assert target.read_text() == "old" and sorted(os.listdir(tmp_path)) == ["file.txt"]
