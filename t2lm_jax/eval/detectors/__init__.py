"""The family detectors: one module `t2lm_jax/eval/detectors/<name>.py` per family spec
(`t2lm_jax.families.specs()`), found by the spec's name (t2lm_jax/corpus/FAMILIES.md, "detector module").

A detector module defines `FAMILY = "<name>"`, `detect(kin) -> Detection` (the single-family detector: the
action and its context), optionally `detect_action(kin)` (the action alone, whatever the rest of the body
does; required for upper-region families, used to judge compositions) and `expected_from_params(params)`
(the judged attributes a corpus motion's params state; default `detection.stated_attributes`).

`detector(name)` imports the module when it is first asked for; a spec whose detector module is missing
(a family whose detector is not written yet) raises a T2LMError only then, so every other family keeps working:
`DETECTORS` (and so `families.detect_all` and `families.calibrate`) holds the families that have a module.
`check_registry()` is the test that the specs and the detector modules hold the same names.
"""

from __future__ import annotations

import importlib
import pkgutil
from types import ModuleType
from typing import Callable, Iterator, Mapping

from t2lm_jax.errors import T2LMError
from t2lm_jax.families import family_names, spec


def _module_names() -> list[str]:
    return sorted(info.name for info in pkgutil.iter_modules(__path__) if not info.name.startswith("_"))


def detector(name: str) -> ModuleType:
    """The detector module of family `name` (`FAMILY`, `detect`, maybe `detect_action` and
    `expected_from_params`). T2LMError for a name that has no spec or no detector module."""
    if name not in family_names():
        raise T2LMError(f"unknown action family {name!r} (known: {', '.join(family_names())})")
    try:
        module = importlib.import_module(f"{__name__}.{name}")
    except ModuleNotFoundError as error:
        if error.name != f"{__name__}.{name}":
            raise
        raise T2LMError(f"family {name!r} has a spec (t2lm_jax/families/{name}.py) but no detector module "
                        f"t2lm_jax/eval/detectors/{name}.py") from None
    if getattr(module, "FAMILY", None) != name or not callable(getattr(module, "detect", None)):
        raise T2LMError(f"t2lm_jax/eval/detectors/{name}.py must define FAMILY = {name!r} and detect(kin)")
    return module


def available() -> tuple[str, ...]:
    """The spec names that have a detector module, sorted (all of them, once every family is complete)."""
    modules = set(_module_names())
    return tuple(name for name in family_names() if name in modules)


class _Detectors(Mapping):
    """family -> its single-family detector `detect(kin)`: every spec name that has a detector module (a
    spec whose module is still missing is left out of the iteration, and reading its entry raises the
    T2LMError of `detector`). Modules are imported when an entry is first read."""

    def __iter__(self) -> Iterator[str]:
        return iter(available())

    def __len__(self) -> int:
        return len(available())

    def __contains__(self, name) -> bool:
        return name in available()

    def __getitem__(self, name: str) -> Callable:
        return detector(name).detect

    def __repr__(self) -> str:
        return f"DETECTORS({', '.join(self)})"


DETECTORS: Mapping[str, Callable] = _Detectors()


def detect_action(name: str) -> Callable:
    """The family's action detector: `detect_action` where the module has one, else `detect` (lower and
    whole-body families are their own action)."""
    module = detector(name)
    return getattr(module, "detect_action", module.detect)


def check_registry() -> None:
    """T2LMError unless the family specs and the detector modules hold the same names, every module defines
    FAMILY and detect, and every upper-region family's module defines detect_action."""
    specs, modules = set(family_names()), set(_module_names())
    problems = []
    if specs - modules:
        problems.append(f"specs without a detector module: {', '.join(sorted(specs - modules))}")
    if modules - specs:
        problems.append(f"detector modules without a spec: {', '.join(sorted(modules - specs))}")
    for name in sorted(specs & modules):
        try:
            module = detector(name)
        except T2LMError as error:
            problems.append(str(error))
            continue
        if spec(name).region == "upper" and not callable(getattr(module, "detect_action", None)):
            problems.append(f"t2lm_jax/eval/detectors/{name}.py: an upper-region family needs detect_action(kin)")
    if problems:
        raise T2LMError("family detector registry: " + "; ".join(problems))


__all__ = ["DETECTORS", "available", "check_registry", "detect_action", "detector"]
