"""Loading an ml_collections config file (`get_config(arg)`) outside the command line."""

from __future__ import annotations

import importlib.util
from pathlib import Path

from t2lm_jax.errors import T2LMError


def load_config(path: str | Path, arg: str | None = None):
    """`get_config(arg)` of the config file at `path` (the same files `t2lm train --config=FILE:ARG` reads)."""
    path = Path(path)
    if not path.is_file():
        raise T2LMError(f"{path}: config file not found")
    spec = importlib.util.spec_from_file_location(f"t2lm_config_{path.stem}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    if not hasattr(module, "get_config"):
        raise T2LMError(f"{path}: has no get_config(arg)")
    return module.get_config() if arg is None else module.get_config(arg)
