"""JAX's persistent compilation cache for command-line runs: a second identical `t2lm generate` loads its
compiled programs from disk instead of compiling them again.

The cache lives in ``$T2LM_JAX_CACHE``, else ``$XDG_CACHE_HOME/t2lm_jax/jax_compilation`` (``~/.cache`` by
default); ``T2LM_JAX_CACHE=off`` turns it off. JAX keys every entry by the program, the jax / jaxlib versions,
the backend and device kind and the compile options, so one folder is safe across upgrades and machines.
`t2lm` (the console script and ``python3 -m t2lm_jax.cli``) turns it on; code that imports the library decides
for itself (``enable_compilation_cache()``, or JAX's own ``jax_compilation_cache_dir`` option).

Entries are checked before JAX reads them. JAX's own file cache (``jax._src.lru_cache.LRUCache``) hands an
entry's bytes to the decompressor and the executable loader as they are: random bytes or a truncated file give
a two-line warning that does not name the file, on every later run too (an existing entry is never written
again), and the entry of another program saved under this key runs that program (a wrong result, no error). So
the folder enabled here is read and written by `CheckedFileCache`: each entry ``<key>.t2lm-cache`` starts with
a header naming its key and the SHA-256 of its bytes, and is written whole (temporary file, then rename). An
entry that fails the check is one warning line naming the file; it is removed and compiled again, and the
fresh entry replaces it. A folder that cannot be written is used read-only (one line); one that cannot be
made is not used (one line). Entries of JAX's own format (``<key>-cache``) in the same folder are left alone.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

from t2lm_jax.errors import warn_line

CACHE_ENV = "T2LM_JAX_CACHE"
OFF = ("", "0", "off", "false", "no")
ENTRY_SUFFIX = ".t2lm-cache"
ENTRY_MAGIC = b"t2lm_jax compilation cache entry/1\n"


def _warn(message: str) -> None:
    """`message` as a RuntimeWarning of one line (no source line printed under it: the message names the file)."""
    warn_line(message, __name__)


def pack_entry(key: str, value: bytes) -> bytes:
    """An entry's bytes on disk: ENTRY_MAGIC, the key, the SHA-256 (hex) of `value`, each on its line, then
    `value` (JAX's compressed executable and compile time)."""
    return ENTRY_MAGIC + key.encode("utf-8") + b"\n" + hashlib.sha256(value).hexdigest().encode() + b"\n" + value


def unpack_entry(key: str, data: bytes) -> tuple[bytes | None, str | None]:
    """(value, None) when `data` is a whole entry of `key` (`pack_entry`), else (None, what is wrong)."""
    if not data.startswith(ENTRY_MAGIC):
        return None, "not an entry of this cache"
    parts = data[len(ENTRY_MAGIC):].split(b"\n", 2)
    if len(parts) != 3:
        return None, "cut short in its header"
    stored_key, digest, value = parts
    if stored_key != key.encode("utf-8"):
        return None, f"an entry of another program ({stored_key[:80].decode('utf-8', 'replace')!r})"
    if hashlib.sha256(value).hexdigest().encode() != digest:
        return None, "its bytes do not match their checksum (truncated or overwritten)"
    return value, None


class CheckedFileCache:
    """What JAX asks of a persistent cache (``jax._src.compilation_cache_interface.CacheInterface``: get and put
    by key, the folder as ``_path``) over one folder of checked entries (see the module doc)."""

    def __init__(self, path: str | os.PathLike, writable: bool = True, what: str = "JAX compilation cache",
                 again: str = "compiling the program again"):
        self._path = Path(path)
        self.writable = writable
        self.what, self.again = what, again  # how a warning names the cache and what happens next

    def entry_path(self, key: str) -> Path:
        return self._path / f"{key}{ENTRY_SUFFIX}"

    def get(self, key: str) -> bytes | None:
        path = self.entry_path(key)
        try:
            data = path.read_bytes()
        except FileNotFoundError:
            return None
        except OSError as error:
            _warn(f"{self.what} entry {path} cannot be read ({error.strerror or error}); {self.again}")
            return None
        value, problem = unpack_entry(key, data)
        if problem is None:
            return value
        if self.writable:
            try:
                path.unlink(missing_ok=True)
            except OSError:
                pass
        _warn(f"{self.what} entry {path} is damaged ({problem}); "
              f"{'removed it, ' if self.writable else ''}{self.again}")
        return None

    def put(self, key: str, value: bytes) -> None:
        if not self.writable:
            return
        try:
            _write_whole(self.entry_path(key), pack_entry(key, value))
        except OSError as error:
            self.writable = False
            _warn(f"{self.what} folder {self._path} cannot be written ({error.strerror or error}); "
                  f"using it read-only")

    def clear(self) -> None:
        for path in self._path.glob(f"*{ENTRY_SUFFIX}"):
            path.unlink(missing_ok=True)


def _write_whole(path: Path, data: bytes) -> None:
    """`data` in `path` through a temporary file beside it and a rename: a reader sees all of it or nothing."""
    from t2lm_jax.files import atomic_write

    with atomic_write(path) as stream:
        stream.write(data)


def _write_problem(folder: Path) -> OSError | None:
    """The error creating a file in `folder` raises (None when it can be written)."""
    try:
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as error:
        return error
    return None


_CHECKED_FOLDERS: dict[str, CheckedFileCache] = {}


def _install(folder: Path, writable: bool) -> None:
    """Makes JAX read and write `folder` through a `CheckedFileCache` (other folders: JAX's own file cache)."""
    from jax._src import compilation_cache as jax_cache

    _CHECKED_FOLDERS[str(folder)] = CheckedFileCache(folder, writable)
    if getattr(jax_cache.get_file_cache, "t2lm_checked", False):
        return
    jax_get_file_cache = jax_cache.get_file_cache

    def get_file_cache(path: str):
        import jax

        checked = _CHECKED_FOLDERS.get(str(path))
        if (checked is None or getattr(jax.config, "jax_compilation_cache_max_size", -1) != -1
                or getattr(jax.config, "jax_compilation_cache_check_contents", False)):  # JAX's own eviction or
            # verification asked for: its own cache
            return jax_get_file_cache(path)
        return checked, path

    get_file_cache.t2lm_checked = True
    jax_cache.get_file_cache = get_file_cache


def default_cache_dir() -> Path | None:
    """The cache folder (see the module doc), or None when ``$T2LM_JAX_CACHE`` turns the cache off."""
    value = os.environ.get(CACHE_ENV)
    if value is not None:
        return None if value.strip().lower() in OFF else Path(value)
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "t2lm_jax" / "jax_compilation"


def enable_compilation_cache(directory: str | os.PathLike | None = None) -> Path | None:
    """Points JAX's persistent compilation cache at `directory` (default `default_cache_dir()`), its entries
    checked (`CheckedFileCache`), and caches every program, however fast it compiled; returns the folder, or None
    when the cache is off, the folder cannot be made (one warning line), or JAX already has a cache folder set
    (that one is kept). A folder that cannot be written is used read-only (one warning line)."""
    import jax

    if jax.config.jax_compilation_cache_dir:
        return None
    folder = Path(directory) if directory is not None else default_cache_dir()
    if folder is None:
        return None
    folder = folder.absolute()
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:  # a read-only home: run without the cache
        _warn(f"JAX compilation cache folder {folder} cannot be made ({error.strerror or error}); compiling "
              f"without it")
        return None
    problem = _write_problem(folder)
    if problem is not None:
        _warn(f"JAX compilation cache folder {folder} cannot be written ({problem.strerror or problem}); using it "
              f"read-only")
    _install(folder, writable=problem is None)
    jax.config.update("jax_compilation_cache_dir", str(folder))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    return folder


__all__ = ["CACHE_ENV", "CheckedFileCache", "ENTRY_SUFFIX", "default_cache_dir", "enable_compilation_cache",
           "pack_entry", "unpack_entry"]
