"""Output folders that appear complete or not at all, and never take anything t2lm did not write with them.

`staged_folder(out, overwrite, what)` yields an empty staging folder beside `out`; when the block ends without an
error, a manifest (`.t2lm-manifest.json`, the names of the entries written) is added and the staging folder
replaces `out` by renames; on any error it is removed and `out` is left as it was. `check_output_folder` runs
the same checks up front, so a command can refuse a bad `--out` before any work starts:

  * `out` does not exist, or is an empty folder: fine (missing parents are created, and removed again if the
    write fails);
  * `out` is a folder t2lm wrote (every entry is listed in its manifest): replaced only with `overwrite`;
  * anything else — a file, a folder holding anything t2lm did not write (`--out=.` in a home folder), the
    file-system root — is refused with one line naming a foreign entry: `--overwrite` replaces t2lm's own
    output folders only; it never deletes a user's files.

Errors of the file system while writing (no space left, read-only, permission denied) become T2LMError naming
the folder. `read_json` / `read_npy` read inputs with errors that name the file.

Single files (dataset files, cache shards, a run's config, rendered images, reports) are written the same way,
whole or not at all: `atomic_path(path)` yields a temporary sibling that replaces `path` by a rename when the
block ends without an error (and is removed otherwise), `atomic_write(path)` the same opened as a binary file;
`write_bytes_atomic` and `write_text_atomic` write a value in one call.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import BinaryIO, Iterator

from t2lm_jax import interrupts
from t2lm_jax.errors import T2LMError

MANIFEST = ".t2lm-manifest.json"
_MANIFEST_FORMAT = "t2lm_jax.output/1"
_WRITE_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EPERM}


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def written_entries(folder: Path) -> set[str] | None:
    """The entry names the manifest of `folder` lists (None without a readable manifest)."""
    try:
        manifest = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    if not isinstance(manifest, dict) or manifest.get("format") != _MANIFEST_FORMAT:
        return None
    entries = manifest.get("entries")
    return {str(name) for name in entries} if isinstance(entries, list) else None


def foreign_entries(folder: Path) -> list[str]:
    """Names of the entries of `folder` that t2lm did not write (not in its manifest), sorted."""
    present = sorted(entry.name for entry in folder.iterdir() if entry.name != MANIFEST)
    own = written_entries(folder) or set()
    return [name for name in present if name not in own]


def _overwrite_name(what: str) -> str:
    """How a message says "overwrite" to the caller that names its folder `what`: "overwrite=True" when `what`
    is a Python parameter's name (`write_outputs(..., out)` names it "out"), else the flag --overwrite."""
    return "overwrite=True" if what.isidentifier() else "--overwrite"


def check_output_folder(out: str | os.PathLike, overwrite: bool = False, what: str = "output folder") -> Path:
    """The absolute path of `out` after the checks of the module docstring (T2LMError naming `what` and the
    path otherwise); nothing is created."""
    out = Path(os.path.abspath(out))
    if out.parent == out:
        raise T2LMError(f"{what} {out}: the file-system root cannot be an output folder")
    if out.exists() or out.is_symlink():
        if out.is_symlink() or not out.is_dir():
            raise T2LMError(f"{what} {out} exists and is not a folder; t2lm does not replace it")
        try:
            entries = [entry.name for entry in out.iterdir()]
        except OSError as error:
            raise T2LMError(f"{what} {out} cannot be read: {error.strerror or error}") from None
        if entries:
            foreign = foreign_entries(out)
            if foreign:
                listed = ", ".join(foreign[:3]) + (f" and {len(foreign) - 3} more" if len(foreign) > 3 else "")
                raise T2LMError(f"{what} {out} holds files t2lm did not write ({listed}); choose an empty or new "
                                f"folder ({_overwrite_name(what)} replaces only folders t2lm wrote)")
            if not overwrite:
                raise T2LMError(f"{what} {out} exists and is not empty (use {_overwrite_name(what)} to replace it)")
    ancestor = out.parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise T2LMError(f"cannot create {what} {out}: {ancestor} is a file, not a folder")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise T2LMError(f"cannot create {what} {out}: {ancestor} is not writable")
    return out


def _make_parents(folder: Path, what: str, out: Path) -> list[Path]:
    """Creates the missing ancestors of `folder`'s contents (folder included); returns those created, deepest
    last."""
    missing = []
    current = folder
    while not current.exists():
        missing.append(current)
        current = current.parent
    created = []
    try:
        for path in reversed(missing):
            path.mkdir()
            created.append(path)
    except OSError as error:
        _remove_empty(created)
        raise T2LMError(f"cannot create {what} {out}: {error.strerror or error} ({error.filename})") from None
    return created


def _remove_empty(folders: list[Path]) -> None:
    for path in reversed(folders):
        try:
            path.rmdir()
        except OSError:
            break


def _write_error(error: OSError, staging: Path) -> bool:
    """Whether an OSError raised while the caller wrote into `staging` is a failure to write the output."""
    if error.errno in (errno.ENOSPC, errno.EDQUOT):
        return True
    filename = str(error.filename or "")
    return error.errno in _WRITE_ERRNOS and filename.startswith(str(staging))


@contextlib.contextmanager
def staged_folder(out: str | os.PathLike, overwrite: bool = False, what: str = "output folder") -> Iterator[Path]:
    """Yields an empty staging folder beside `out` to write into; see the module docstring. On success the
    entries get the usual permissions (0o777 / 0o666 minus the umask; temporary files are created 0o600), the
    manifest is added and the folder replaces `out`."""
    out = check_output_folder(out, overwrite, what)
    created = _make_parents(out.parent, what, out)
    try:
        staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent))
    except OSError as error:
        _remove_empty(created)
        raise T2LMError(f"cannot create {what} {out}: {error.strerror or error}") from None
    old = None
    try:
        with interrupts.pending(staging):
            try:
                yield staging
            except OSError as error:
                if _write_error(error, staging):
                    raise T2LMError(f"cannot write {what} {out}: {error.strerror or error}") from None
                raise
            interrupts.raise_if_interrupted()  # a stop signal that was dropped on the way never commits
            entries = sorted(entry.name for entry in staging.iterdir())
            manifest = {"format": _MANIFEST_FORMAT, "entries": entries}
            try:
                (staging / MANIFEST).write_text(json.dumps(manifest, indent=1) + "\n", encoding="utf-8")
                mask = _umask()
                for folder, _, names in os.walk(staging):
                    os.chmod(folder, 0o777 & ~mask)
                    for name in names:
                        os.chmod(os.path.join(folder, name), 0o666 & ~mask)
                check_output_folder(out, overwrite, what)  # nothing foreign appeared meanwhile
                with interrupts.deferred():  # the renames finish even when a stop signal arrives
                    if out.exists():
                        old = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".old", dir=out.parent))
                        os.replace(out, old)  # an empty folder may be replaced; old was created empty
                        os.replace(staging, out)
                    else:
                        os.replace(staging, out)
                    interrupts.note_written(out)
            except OSError as error:
                raise T2LMError(f"cannot write {what} {out}: {error.strerror or error}") from None
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        _remove_empty(created)
        raise
    finally:
        if old is not None:
            with interrupts.pending(old):
                shutil.rmtree(old, ignore_errors=True)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yields the path of an empty temporary file beside `path` (missing parent folders are created) for a
    writer that opens files by name. When the block ends without an error the file gets the usual permissions
    (0o666 minus the umask) and replaces `path` by a rename, so a reader sees the old file or the whole new
    one; on any error it is removed and `path` is left as it was (OSErrors propagate unchanged)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(handle)
    try:
        with interrupts.pending(temporary):
            yield Path(temporary)
            interrupts.raise_if_interrupted()
            os.chmod(temporary, 0o666 & ~_umask())
            with interrupts.deferred():
                os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike, fsync: bool = False) -> Iterator[BinaryIO]:
    """`atomic_path` with the temporary file open for writing (binary). `fsync`: the data reaches the disk
    before the rename (the file survives a crash of the machine, not only of the process)."""
    with atomic_path(path) as temporary, open(temporary, "wb") as stream:
        yield stream
        if fsync:
            stream.flush()
            os.fsync(stream.fileno())


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> Path:
    """Writes `data` to `path` through `atomic_write`; returns the path."""
    with atomic_write(path) as stream:
        stream.write(data)
    return Path(path)


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """Writes `text` (UTF-8) to `path` through `atomic_write`; returns the path."""
    return write_bytes_atomic(path, text.encode("utf-8"))


def check_input_file(path: str | os.PathLike, what: str) -> Path:
    """`path` as a Path when it is a file; T2LMError "`what`: PATH does not exist / is a folder, not a file"."""
    path = Path(path)
    if path.is_dir():
        raise T2LMError(f"{what}: {path} is a folder, not a file")
    if not path.is_file():
        raise T2LMError(f"{what}: {path} does not exist")
    return path


def stored_text(value) -> str:
    """A sentence's text as segments.json holds it, as str; UnicodeEncodeError (a ValueError) for one that is not
    valid Unicode (a lone surrogate, which JSON's \\u escapes can write), which no print or file write takes."""
    text = str(value)
    text.encode("utf-8")
    return text


def json_kind(value) -> str:
    """The JSON name of a parsed value's type ("object", "list", "string", "integer", "number", "true", "false",
    "null"): what a message says was found."""
    if isinstance(value, bool) or value is None:
        return {True: "true", False: "false", None: "null"}[value]
    return {dict: "object", list: "list", str: "string", int: "integer", float: "number"}.get(type(value), "value")


def json_shown(value) -> str:
    """How a message shows a parsed JSON value it refuses: a number or boolean as itself, anything else by its
    kind ("a JSON list")."""
    if isinstance(value, (bool, int, float)):
        return json.dumps(value)
    return f"a JSON {json_kind(value)}"


def read_json(path: str | os.PathLike, what: str, kind: type | None = dict):
    """The JSON value in `path`; T2LMError "`what` PATH cannot be read: ..." when unreadable or not JSON, and
    "... is not a JSON object/list" when `kind` (dict, list; None: anything) does not match."""
    path = Path(path)
    try:
        value = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise T2LMError(f"{what} {path} cannot be read: {error}") from None
    if kind is not None and not isinstance(value, kind):
        raise T2LMError(f"{what} {path} is not a JSON {'object' if kind is dict else kind.__name__}")
    return value


def load_npy(path: str | os.PathLike):
    """The array in the .npy file `path`, read without pickles and without trusting the header: a file that is
    not a .npy file (random bytes, a pickle, a zip / .npz), holds Python objects, or is shorter than its header's
    shape says raises ValueError before any memory is allocated for it (np.load raises MemoryError,
    OverflowError or zipfile.BadZipFile for some of these). OSErrors of the file system propagate."""
    import math

    import numpy as np
    from numpy.lib import format as npy_format

    with open(path, "rb") as stream:
        version = npy_format.read_magic(stream)  # ValueError for anything but a .npy file
        if version not in ((1, 0), (2, 0)):
            raise ValueError(f"unsupported .npy format version {version[0]}.{version[1]}")
        read_header = npy_format.read_array_header_1_0 if version == (1, 0) else npy_format.read_array_header_2_0
        try:
            shape, _, dtype = read_header(stream)
        except Exception as error:  # numpy's header parser lets tokenize.TokenError and others through
            reason = " ".join(str(error).split())  # numpy's messages may span lines
            raise ValueError(reason if isinstance(error, ValueError) else
                             f"the .npy header cannot be parsed ({type(error).__name__}: {reason})") from None
        if dtype.hasobject:
            raise ValueError(f"the array holds Python objects (dtype {dtype}), which are not read")
        if not all(0 <= size < 2**62 for size in shape):
            raise ValueError(f"the header's shape {shape} is not an array shape")
        needed = math.prod(shape) * dtype.itemsize
        present = os.fstat(stream.fileno()).st_size - stream.tell()
        if needed > present:
            raise ValueError(f"the header's shape {shape} of {dtype} needs {needed} bytes of data, the file has "
                             f"{present} (a truncated file?)")
    return np.load(path, allow_pickle=False)  # a .npy file whose data is all there


def read_npy(path: str | os.PathLike, what: str):
    """The array in the .npy file `path` (`load_npy`: no pickles); T2LMError "`what` PATH cannot be read: ..."
    otherwise."""
    try:
        return load_npy(path)
    except (OSError, ValueError, EOFError) as error:
        raise T2LMError(f"{what} {path} cannot be read: {error}") from None
