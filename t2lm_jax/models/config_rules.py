"""The rules of the models' config dataclasses: which values a VQ-VAE, quantizer, Transformer or
text-to-code config may hold.

`config_problem` says what is wrong with a config's values; `models.configs.fields_from_mapping` turns that
into one T2LMError naming the field and value, where values from a user are read (command-line overrides, a
model folder's model.json, a training run's config). The dataclasses `assert_valid` themselves when built in
code, where a bad value is a programmer error.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Iterator, Mapping

# The names the model modules map to dtypes / activation functions (their tables hold exactly these).
DTYPE_NAMES = ("bfloat16", "float16", "float32", "float64")
ACTIVATION_NAMES = ("gelu", "relu", "silu")


def config_problem(cls, values: Mapping[str, Any]) -> str | None:
    """What is wrong with the fields `values` of dataclass `cls` (missing ones take their defaults), as a
    phrase naming the field and value; None when nothing is (or `cls` has no rules, or lacks a required
    field, which its constructor reports)."""
    rules = _RULES.get(cls.__name__)
    fields = {field.name: field for field in dataclasses.fields(cls)}
    defaults = {name: field.default for name, field in fields.items() if field.default is not dataclasses.MISSING}
    values = {**defaults, **values}
    if rules is None or set(fields) - set(values):
        return None
    for name, field in fields.items():  # nested configs have the type of their default
        if dataclasses.is_dataclass(field.default) and not isinstance(values[name], type(field.default)):
            return f"{name} must be a {type(field.default).__name__}, got {type(values[name]).__name__}"
    return next(rules(values), None)


def assert_valid(config) -> None:
    """Asserts that the dataclass `config` keeps its rules (for `__post_init__`: values from a user are
    refused earlier, by `fields_from_mapping`)."""
    values = {field.name: getattr(config, field.name) for field in dataclasses.fields(config)}
    problem = config_problem(type(config), values)
    assert problem is None, f"{type(config).__name__}: {problem}"


def _is_int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _positive_ints(values: Mapping, names) -> Iterator[str]:
    for name in names:
        if not _is_int(values[name]) or values[name] < 1:
            yield f"{name} must be a positive integer, got {values[name]!r}"


def _rate(values: Mapping, name: str) -> Iterator[str]:
    value = values[name]
    if not isinstance(value, (int, float)) or not 0.0 <= value < 1.0:
        yield f"{name} must be in [0, 1), got {value!r}"


def _one_of(values: Mapping, name: str, choices) -> Iterator[str]:
    if values[name] not in choices:
        yield f"{name} must be one of {sorted(choices)}, got {values[name]!r}"


def _quantizer_rules(v: Mapping) -> Iterator[str]:
    for name in ("num_books", "codebook_size"):
        if v[name] < 1:
            yield f"{name} must be >= 1, got {v[name]}"
    if v["code_dim"] < 1 or v["code_dim"] % v["num_books"]:
        yield f"code_dim={v['code_dim']} is not divisible by num_books={v['num_books']}"
    if not 0.0 <= v["ema_decay"] < 1.0:
        yield f"ema_decay must be in [0, 1), got {v['ema_decay']}"
    if v["beta"] < 0 or v["dead_code_threshold"] < 0 or v["eps"] <= 0:
        yield (f"beta and dead_code_threshold must be >= 0 and eps > 0, got beta={v['beta']}, "
               f"dead_code_threshold={v['dead_code_threshold']}, eps={v['eps']}")


def _vqvae_model_rules(v: Mapping) -> Iterator[str]:
    yield from _positive_ints(v, ("input_dim", "width", "code_dim", "depth", "dilation_growth", "down_levels"))
    yield from _one_of(v, "activation", ACTIVATION_NAMES)
    yield from _one_of(v, "dtype", DTYPE_NAMES)


def _vqvae_rules(v: Mapping) -> Iterator[str]:
    if not _is_int(v["transition_latents"]) or v["transition_latents"] < 0:
        yield f"transition_latents must be a non-negative integer, got {v['transition_latents']!r}"
    if v["quantizer"].code_dim != v["model"].code_dim:
        yield f"quantizer.code_dim={v['quantizer'].code_dim} must equal model.code_dim={v['model'].code_dim}"


def _transformer_rules(v: Mapping) -> Iterator[str]:
    yield from _positive_ints(v, ("width", "num_layers", "num_heads", "mlp_dim", "max_len"))
    if v["width"] % v["num_heads"]:
        yield f"width {v['width']} is not divisible by num_heads {v['num_heads']}"
    yield from _rate(v, "dropout")
    if not isinstance(v["causal"], bool):
        yield f"causal must be a bool, got {v['causal']!r}"
    yield from _one_of(v, "dtype", DTYPE_NAMES)


def _text2code_rules(v: Mapping) -> Iterator[str]:
    yield from _positive_ints(v, ("text_dim", "width", "num_books", "codebook_size", "max_code_len"))
    for name in ("h1", "h2"):
        if v[name].width != v["width"]:
            yield f"{name}.width={v[name].width} differs from width={v['width']}"
    if v["h1"].causal:
        yield "h1 must be bidirectional (h1.causal=False)"
    if not v["h2"].causal:
        yield "h2 must be causal (h2.causal=True)"
    if v["h2"].max_len < v["max_code_len"]:
        yield f"h2.max_len={v['h2'].max_len} is shorter than max_code_len={v['max_code_len']}"
    yield from _rate(v, "dropout")
    for name in ("text_tokens", "token_dim"):
        if not _is_int(v[name]) or v[name] < 0:
            yield f"{name} must be an integer >= 0, got {v[name]!r}"
    if v["text_tokens"] and v["h1"].max_len < v["text_tokens"] + 2 + v["max_code_len"]:
        yield (f"h1.max_len={v['h1'].max_len} cannot hold {v['text_tokens']} text tokens + 2 + "
               f"max_code_len={v['max_code_len']} positions")


# Rules by class name (the model modules import this one). A generator stops at its first problem, so later
# rules may rely on the earlier ones (e.g. a positive num_books before code_dim % num_books).
_RULES = {
    "QuantizerConfig": _quantizer_rules,
    "VQVAEConfig": _vqvae_model_rules,
    "VQVAE": _vqvae_rules,
    "TransformerConfig": _transformer_rules,
    "Text2CodeConfig": _text2code_rules,
}
