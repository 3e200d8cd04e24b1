"""The corpus modules of the motion families: `t2lm_jax/corpus/actions/<name>.py` per family spec.

Each module holds one family's generator and the phrasings of its captions (the contract:
t2lm_jax/corpus/FAMILIES.md): `FAMILY`, `generate(rng, body)`, `phrasings(params, rng)`, `KEYWORDS`,
optionally `LEXICON`, `caption_frames(params)`, `gerunds(params, rng)` and `parts(params)`.
`registry()` finds them by the spec names (`t2lm_jax.families.family_names()`, sorted by name),
`families()` gives their generators (`t2lm_jax.corpus.families()`); `check_registry()` also checks
that every module of this package has a spec and that every module defines the contract.
"""

from __future__ import annotations

import functools
import importlib
import pkgutil
from types import ModuleType
from typing import TYPE_CHECKING, Callable

from t2lm_jax.errors import T2LMError

if TYPE_CHECKING:
    import numpy as np

    from t2lm_jax.corpus.body import ActionSample, Body

# What every action module defines (FAMILIES.md); the rest of the contract is optional.
REQUIRED = ("FAMILY", "generate", "phrasings", "KEYWORDS")


def _import(name: str) -> ModuleType:
    module_name = f"{__name__}.{name}"
    try:
        return importlib.import_module(module_name)
    except ModuleNotFoundError as error:
        if error.name != module_name:
            raise
        raise T2LMError(f"motion family {name!r} has a spec (t2lm_jax/families/{name}.py) but no corpus "
                        f"module t2lm_jax/corpus/actions/{name}.py") from None


@functools.lru_cache(maxsize=None)
def _registry() -> tuple[tuple[str, ModuleType], ...]:
    from t2lm_jax.families import family_names

    return tuple((name, _import(name)) for name in family_names())


def registry() -> dict[str, ModuleType]:
    """name -> action module of every family spec, in the specs' order (sorted by name)."""
    return dict(_registry())


def families() -> dict[str, Callable[[np.random.Generator, Body], ActionSample]]:
    """Every family's generator `generate(rng, body) -> ActionSample` by name, in the registry's order."""
    return {name: module.generate for name, module in _registry()}


def module_names() -> list[str]:
    """The modules of this package (sorted), whether or not they have a spec."""
    return sorted(info.name for info in pkgutil.iter_modules(__path__) if not info.name.startswith("_"))


def check_registry() -> None:
    """Raises T2LMError unless the package's modules and the family specs hold the same names and every
    module defines FAMILY (== its name), generate, phrasings and KEYWORDS."""
    from t2lm_jax.families import family_names

    specs, modules = set(family_names()), set(module_names())
    problems = [f"t2lm_jax/corpus/actions/{name}.py has no spec t2lm_jax/families/{name}.py"
                for name in sorted(modules - specs)]
    problems += [f"spec {name!r} has no module t2lm_jax/corpus/actions/{name}.py" for name in sorted(specs - modules)]
    if problems:
        raise T2LMError("corpus action registry: " + "; ".join(problems))
    for name, module in registry().items():
        missing = [attribute for attribute in REQUIRED if not hasattr(module, attribute)]
        if missing:
            raise T2LMError(f"t2lm_jax/corpus/actions/{name}.py lacks {', '.join(missing)}")
        if module.FAMILY != name:
            raise T2LMError(f"t2lm_jax/corpus/actions/{name}.py: FAMILY is {module.FAMILY!r}")


__all__ = ["REQUIRED", "check_registry", "families", "module_names", "registry"]
