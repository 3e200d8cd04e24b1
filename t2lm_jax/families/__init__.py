"""The motion families: one small spec per family that the corpus, the evaluation and the model's
self-description all read (`t2lm_jax/corpus/FAMILIES.md` is the contract).

A family is one module `t2lm_jax/families/<name>.py` defining `SPEC = FamilySpec(...)`; `specs()` finds
every such module (sorted by name), so adding a family adds files and edits none. Per stage there is one
module per family with the same name: `t2lm_jax/corpus/actions/<name>.py` (its generator and its
phrasings) and `t2lm_jax/eval/detectors/<name>.py` (its detector); a test checks that the three
registries hold the same names. Compositions (an upper-body action performed during a lower-body one)
are described in `t2lm_jax.families.compositions`.

Attribute kinds: a tuple of allowed values (categorical or ordinal), "count" (an int >= 1) or "angle"
(degrees). `side_attribute` names the attribute that holds a side ("left" / "right"), for mirrored
captions and per-side pass rates.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import pkgutil
from typing import Any, Mapping, Optional

REGIONS = ("lower", "upper", "whole")
SIDES = ("left", "right")
# Modules of this package that are not family specs.
_NOT_FAMILIES = frozenset({"compositions"})


@dataclasses.dataclass(frozen=True)
class FamilySpec:
    """One motion family.

    name: the family's name (== its module name). region: which part of the body performs it: "lower"
    (legs, pelvis and path: walk, squat, sit), "upper" (arms or head only: wave, clap), "whole" (jump, bow).
    attributes: judged attribute -> kind (allowed values, "count" or "angle"); the generator's params
    carry these names and values. side_attribute: the attribute that names a side, or None. weight: how
    many motions per `--per_family` the corpus draws (families with many parameter combinations draw
    more). short: a column label for tables. summary: the family in a few words. example: one sentence a
    user could type.
    """

    name: str
    region: str
    attributes: Mapping[str, Any]
    summary: str
    example: str
    side_attribute: Optional[str] = None
    weight: int = 1
    short: str = ""

    def __post_init__(self):
        if self.region not in REGIONS:
            raise ValueError(f"family {self.name!r}: region must be one of {REGIONS}, got {self.region!r}")
        for attribute, kind in self.attributes.items():
            if not (kind in ("count", "angle") or (isinstance(kind, tuple) and kind)):
                raise ValueError(f"family {self.name!r}: attribute {attribute!r} has kind {kind!r}")
        if self.side_attribute is not None and self.side_attribute not in self.attributes:
            raise ValueError(f"family {self.name!r}: side attribute {self.side_attribute!r} is not an attribute")
        if int(self.weight) < 1:
            raise ValueError(f"family {self.name!r}: weight must be >= 1")
        if not self.short:
            object.__setattr__(self, "short", self.name[:7])


def _spec_module_names() -> list[str]:
    return sorted(info.name for info in pkgutil.iter_modules(__path__)
                  if not info.name.startswith("_") and info.name not in _NOT_FAMILIES)


@functools.lru_cache(maxsize=None)
def _specs() -> tuple:
    out = []
    for name in _spec_module_names():
        spec = getattr(importlib.import_module(f"{__name__}.{name}"), "SPEC", None)
        if not isinstance(spec, FamilySpec):
            raise TypeError(f"t2lm_jax/families/{name}.py defines no SPEC = FamilySpec(...)")
        if spec.name != name:
            raise ValueError(f"t2lm_jax/families/{name}.py: SPEC.name is {spec.name!r}")
        out.append(spec)
    return tuple(out)


def specs() -> dict[str, FamilySpec]:
    """Every family's spec by name, sorted by name."""
    return {spec.name: spec for spec in _specs()}


def family_names() -> tuple[str, ...]:
    return tuple(spec.name for spec in _specs())


def spec(name: str) -> FamilySpec:
    table = specs()
    if name not in table:
        raise KeyError(f"unknown motion family {name!r} (known: {', '.join(table)})")
    return table[name]


def region_of(name: str) -> str:
    return spec(name).region


__all__ = ["REGIONS", "SIDES", "FamilySpec", "family_names", "region_of", "spec", "specs"]
