"""Building the models' frozen config dataclasses from dicts or ml_collections ConfigDicts."""

from __future__ import annotations

import dataclasses
from typing import Any, Mapping

from t2lm_jax.errors import T2LMError
from t2lm_jax.models.config_rules import config_problem


def fields_from_mapping(cls, mapping: Mapping[str, Any], what: str) -> dict:
    """The fields of dataclass `cls` given by `mapping` (a dict or ConfigDict); unknown keys and values that
    break the rules of `cls` (`config_rules`) are an error naming them. A field whose default is a config
    (text2code's h1, h2) may be given as a mapping; it is built the same way."""
    if hasattr(mapping, "to_dict"):
        mapping = mapping.to_dict()
    mapping = dict(mapping)
    known = {field.name for field in dataclasses.fields(cls)}
    unknown = sorted(set(mapping) - known)
    for field in dataclasses.fields(cls):
        value = mapping.get(field.name)
        if not unknown and dataclasses.is_dataclass(field.default) and (isinstance(value, Mapping)
                                                                         or hasattr(value, "to_dict")):
            nested = type(field.default)
            mapping[field.name] = nested(**fields_from_mapping(nested, value, f"{what} {field.name}"))
    problem = (f"unknown field(s) {unknown}; known fields are {sorted(known)}" if unknown
               else config_problem(cls, mapping))
    if problem:
        raise T2LMError(f"{what} config: {problem}")
    return mapping


def config_from_mapping(cls, mapping: Mapping[str, Any], what: str, *, exclude=(), **derived):
    """The config dataclass `cls` of a config section: the entries of `mapping` (a dict or ConfigDict: a
    section of a config file, of a saved run's config.json) but its `exclude` keys (read by something else),
    and the fields `derived` from elsewhere (the data, the text backbone, another stage). The one way configs
    from files and flags become model configs: checked by `fields_from_mapping`, a bad or unknown key is a
    T2LMError naming `what`, and so is a derived field that the section gives too."""
    if hasattr(mapping, "to_dict"):
        mapping = mapping.to_dict()
    values = {key: value for key, value in dict(mapping).items() if key not in exclude}
    given_twice = sorted(set(values) & set(derived))
    if given_twice:
        raise T2LMError(f"{what} config: {given_twice} come from elsewhere and cannot be set in the config")
    return cls(**fields_from_mapping(cls, {**values, **derived}, what))
