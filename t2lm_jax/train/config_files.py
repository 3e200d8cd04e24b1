"""Finding and loading the ml_collections config files (`get_config(arg)`) of `t2lm train --config=FILE:ARG`.

FILE is the path of a config file (`path/to/my_vqvae.py`), or the name of one shipped in `t2lm_jax/configs`
with or without `.py` (`vqvae`, `vqvae.py`, `t2m`, `evaluator`), found from any working directory and in an
installed package. A path that exists wins over a packaged name. ARG, after the first colon, goes to
`get_config`.
"""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

from t2lm_jax import configs
from t2lm_jax.errors import T2LMError

CONFIG_DIR = Path(configs.__file__).resolve().parent  # the packaged config files
CONFIG_NAMES = configs.CONFIG_NAMES


def resolve_config_file(file: str | os.PathLike) -> Path:
    """The config file that `file` names: `file` itself when it is a file, else the packaged config of that
    name (`vqvae` or `vqvae.py`, no folder). T2LMError naming `file` when it is neither."""
    if not str(file):
        raise T2LMError(f"no config file given (a path, or a packaged config: {', '.join(CONFIG_NAMES)})")
    path = Path(file)
    if path.is_file():
        return path
    name = path.name[:-len(".py")] if path.name.endswith(".py") else path.name
    if str(file) in (name, f"{name}.py") and name in CONFIG_NAMES:
        return CONFIG_DIR / f"{name}.py"
    what = "is a folder, not a config file" if path.is_dir() else "no such config file"
    hint = f"; the packaged {name} config is named without a folder: {name}" if name in CONFIG_NAMES else ""
    raise T2LMError(f"{file}: {what} (a path, or a packaged config: {', '.join(CONFIG_NAMES)}){hint}")


def resolve_config_argument(value: str) -> str:
    """`--config`'s FILE:ARG with FILE replaced by the config file it names (`resolve_config_file`)."""
    file, colon, arg = str(value).partition(":")
    return f"{resolve_config_file(file)}{colon}{arg}"


def load_config(file: str | os.PathLike, arg: str | None = None):
    """`get_config(arg)` of the config file `file` (a path or a packaged name, as `t2lm train
    --config=FILE:ARG` reads it); `get_config()` when arg is None."""
    path = resolve_config_file(file)
    spec = importlib.util.spec_from_file_location(f"t2lm_config_{path.stem}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    if not hasattr(module, "get_config"):
        raise T2LMError(f"{path}: has no get_config(arg)")
    return module.get_config() if arg is None else module.get_config(arg)
