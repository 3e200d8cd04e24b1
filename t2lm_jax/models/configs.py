"""Building the models' frozen config dataclasses from dicts or ml_collections ConfigDicts."""

from __future__ import annotations

import dataclasses
from typing import Any, Mapping

from t2lm_jax.errors import T2LMError


def fields_from_mapping(cls, mapping: Mapping[str, Any], what: str) -> dict:
    """The fields of dataclass `cls` given by `mapping` (a dict or ConfigDict); unknown keys are an error."""
    if hasattr(mapping, "to_dict"):
        mapping = mapping.to_dict()
    mapping = dict(mapping)
    known = {field.name for field in dataclasses.fields(cls)}
    unknown = sorted(set(mapping) - known)
    if unknown:
        raise T2LMError(f"{what} config: unknown field(s) {unknown}; known fields are {sorted(known)}")
    return mapping
