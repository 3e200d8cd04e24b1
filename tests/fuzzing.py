"""How many examples a fuzz (property) test tries: a few hundred under the `ci` hypothesis profile (the
default, tests/conftest.py); under `long` (experiments/fuzz.py), T2LM_FUZZ_EXAMPLES (default 10,000) for a test
of a reader function and T2LM_FUZZ_COMMAND_EXAMPLES (default 500) for one that runs a whole command per
example (model loading, sampling, writing: a second or so each), whose readers the reader tests cover."""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

from hypothesis import settings


def fuzz_examples(ci_examples: int, whole_command: bool = False) -> int:
    """Examples for one fuzz test: `ci_examples` under the ci profile; under the long one T2LM_FUZZ_EXAMPLES
    (default 10,000), or T2LM_FUZZ_COMMAND_EXAMPLES (default 500) for a test that runs a whole command per
    example (`whole_command`)."""
    if settings.default is settings.get_profile("long"):
        if whole_command:
            return int(os.environ.get("T2LM_FUZZ_COMMAND_EXAMPLES", "500"))
        return int(os.environ.get("T2LM_FUZZ_EXAMPLES", "10000"))
    return ci_examples


def fuzz_settings(ci_examples: int, whole_command: bool = False):
    """The settings decorator of a fuzz test: `fuzz_examples(ci_examples, whole_command)` examples on the active
    profile."""
    return settings(max_examples=fuzz_examples(ci_examples, whole_command))


def json_paths(value, prefix=()):
    """Every key path of a JSON value (dicts and lists)."""
    paths = [prefix]
    if isinstance(value, dict):
        for key, item in value.items():
            paths += json_paths(item, prefix + (key,))
    elif isinstance(value, list):
        for index, item in enumerate(value):
            paths += json_paths(item, prefix + (index,))
    return paths


_EXAMPLE_FOLDERS: dict = {}


def fresh_example_folder(parent) -> Path:
    """A new empty folder under `parent` for one example. The folder the previous example got under the same
    parent is removed first: a long run tries ten thousand examples, whose files would otherwise fill the disk
    (one model folder is 11 MB)."""
    parent = Path(parent)
    previous = _EXAMPLE_FOLDERS.pop(parent, None)
    if previous is not None:
        shutil.rmtree(previous, ignore_errors=True)
    folder = Path(tempfile.mkdtemp(dir=parent))
    _EXAMPLE_FOLDERS[parent] = folder
    return folder


def check_one_line(message: str, names) -> None:
    """The fuzzing property of a refusal: `message` is one line and names one of `names` (paths or flags)."""
    assert "\n" not in message and "\r" not in message, message
    assert any(str(name) in message for name in names), (names, message)


class ChangedFiles:
    """The files of an input folder (name -> bytes, None: absent) and, as its repr, how they were changed (a
    failing example then prints the change, not megabytes of data)."""

    def __init__(self, files: dict, change: str):
        self.files, self.change = files, change

    def __repr__(self) -> str:
        return f"ChangedFiles({self.change})"


def tree_digest(paths) -> dict[str, str]:
    """SHA-256 of every file under `paths` (files or folders), keyed by path: to show an input unchanged."""
    import hashlib

    digests = {}
    for path in map(Path, paths):
        files = [path] if path.is_file() else sorted(p for p in path.rglob("*") if p.is_file()) if path.exists() else []
        for file in files:
            digests[str(file)] = hashlib.sha256(file.read_bytes()).hexdigest()
    return digests


def run_command_checked(argv, inputs=(), out=None, names=()) -> tuple[int, str]:
    """Runs `t2lm_jax.cli.main(["t2lm", *argv])` in this process and asserts the fuzzing property: it exits 0,
    or exits 2 with exactly one line on stderr that starts "t2lm CMD: error:" and names one of `names` (a path or
    flag, when given); no traceback; the files under `inputs` unchanged; on a failure `out` (when given) is as
    before (absent, or the same files) and no staging entry is left beside it. Returns (exit code, stderr)."""
    import contextlib
    import io

    from t2lm_jax import cli

    before = tree_digest(inputs)
    out = Path(out) if out is not None else None
    out_before = tree_digest([out]) if out is not None and out.exists() else None
    stderr, stdout = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(stderr), contextlib.redirect_stdout(stdout):
        code = cli.main(["t2lm", *map(str, argv)])
    err = stderr.getvalue()
    assert "Traceback" not in err, err
    assert tree_digest(inputs) == before, f"an input was modified by t2lm {' '.join(map(str, argv))}"
    assert code in (0, 2), (code, err)
    if code == 2:
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"t2lm {argv[0]}: error:"), err
        if names:
            assert any(str(name) in lines[0] for name in names), (names, err)
        if out is not None:
            if out_before is None:
                assert not out.exists(), f"{out} was partly written: {err}"
            else:
                assert tree_digest([out]) == out_before, f"{out} changed on a failure: {err}"
            leftovers = [p.name for p in out.parent.glob(f".{out.name}.*")] if out.parent.exists() else []
            assert not leftovers, leftovers
    return code, err


def mutated_bytes(data: bytes, max_edits: int = 3):
    """A hypothesis strategy: `data` with 1..max_edits byte-level edits (truncation, a flipped byte, inserted
    or deleted bytes, a slice repeated): damage a valid file of any format."""
    from hypothesis import strategies as st

    @st.composite
    def strategy(draw):
        result = bytearray(data)
        for _ in range(draw(st.integers(1, max_edits))):
            position = draw(st.integers(0, len(result)))
            kind = draw(st.sampled_from(["truncate", "flip", "insert", "delete", "repeat"]))
            if kind == "truncate":
                del result[position:]
            elif kind == "flip" and position < len(result):
                result[position] ^= draw(st.integers(1, 255))
            elif kind == "insert":
                result[position:position] = draw(st.binary(min_size=1, max_size=16))
            elif kind == "delete":
                del result[position:position + draw(st.integers(1, 16))]
            elif kind == "repeat":
                end = min(len(result), position + draw(st.integers(1, 64)))
                result[position:position] = result[position:end]
        return bytes(result)

    return strategy()
