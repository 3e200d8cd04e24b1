"""JAX's persistent compilation cache for command-line runs: a second identical `t2lm generate` loads its
compiled programs from disk instead of compiling them again.

The cache lives in ``$T2LM_JAX_CACHE``, else ``$XDG_CACHE_HOME/t2lm_jax/jax_compilation`` (``~/.cache`` by
default); ``T2LM_JAX_CACHE=off`` turns it off. JAX keys every entry by the program, the jax / jaxlib versions,
the backend and device kind and the compile options, so one folder is safe across upgrades and machines.
`t2lm` (the console script and ``python3 -m t2lm_jax.cli``) turns it on; code that imports the library decides
for itself (``enable_compilation_cache()``, or JAX's own ``jax_compilation_cache_dir`` option).
"""

from __future__ import annotations

import os
from pathlib import Path

CACHE_ENV = "T2LM_JAX_CACHE"
OFF = ("", "0", "off", "false", "no")


def default_cache_dir() -> Path | None:
    """The cache folder (see the module doc), or None when ``$T2LM_JAX_CACHE`` turns the cache off."""
    value = os.environ.get(CACHE_ENV)
    if value is not None:
        return None if value.strip().lower() in OFF else Path(value)
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "t2lm_jax" / "jax_compilation"


def enable_compilation_cache(directory: str | os.PathLike | None = None) -> Path | None:
    """Points JAX's persistent compilation cache at `directory` (default `default_cache_dir()`) and caches every
    program, however fast it compiled; returns the folder, or None when the cache is off, the folder cannot be
    made, or JAX already has a cache folder set (that one is kept)."""
    import jax

    if jax.config.jax_compilation_cache_dir:
        return None
    folder = Path(directory) if directory is not None else default_cache_dir()
    if folder is None:
        return None
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:  # a read-only home: run without the cache
        return None
    jax.config.update("jax_compilation_cache_dir", str(folder))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    return folder


__all__ = ["CACHE_ENV", "default_cache_dir", "enable_compilation_cache"]
