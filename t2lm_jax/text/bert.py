"""A BERT encoder in Flax linen that reads Hugging Face ``model.safetensors`` checkpoints.

transformers 5 has no Flax models, so this module carries its own. Numerics follow transformers'
``BertModel`` (eager attention): embeddings = LayerNorm(word + absolute position + token type); each layer is
post-LayerNorm self-attention (scores / sqrt(head_dim), padded keys masked out) and a feed-forward block with
exact (erf) GELU for ``hidden_act="gelu"``. Dropout is left out (inference only); so is the pooler.

Flax parameter names mirror the checkpoint's, so ``load_bert_params`` is a mechanical rename:
``encoder.layer.3.attention.self.query.weight`` → ``params["encoder"]["layer_3"]["attention"]["self"]
["query"]["kernel"]`` (Linear weights transposed), ``*_embeddings.weight`` → ``embedding``, ``LayerNorm.weight``
→ ``scale``.

Shapes: ``input_ids``/``attention_mask``/``token_type_ids`` int ``[B, L]``; hidden states float32
``[B, L, hidden_size]``.
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path
from typing import Any, Mapping

import chex
import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np

from t2lm_jax.errors import T2LMError
from t2lm_jax.programs import output_shapes
from t2lm_jax.text.weights import load_safetensors_tree, merged_name_parts

__all__ = [
    "BertConfig",
    "BertModel",
    "init_bert_params",
    "load_bert_params",
    "bert_apply",
    "mean_pool",
    "l2_normalize",
    "WEIGHTS_FILE",
]

WEIGHTS_FILE = "model.safetensors"
CONFIG_FILE = "config.json"

_ACTIVATIONS = {
    "gelu": lambda x: jax.nn.gelu(x, approximate=False),
    "gelu_new": lambda x: jax.nn.gelu(x, approximate=True),
    "gelu_pytorch_tanh": lambda x: jax.nn.gelu(x, approximate=True),
    "relu": jax.nn.relu,
}


@dataclasses.dataclass(frozen=True)
class BertConfig:
    """The fields of a Hugging Face BERT ``config.json`` this encoder uses (frozen, hashable)."""

    vocab_size: int = 30522
    hidden_size: int = 384
    num_hidden_layers: int = 6
    num_attention_heads: int = 12
    intermediate_size: int = 1536
    max_position_embeddings: int = 512
    type_vocab_size: int = 2
    layer_norm_eps: float = 1e-12
    hidden_act: str = "gelu"
    pad_token_id: int = 0

    def __post_init__(self):
        if self.hidden_size % self.num_attention_heads:
            raise T2LMError(
                f"BERT hidden_size={self.hidden_size} is not divisible by "
                f"num_attention_heads={self.num_attention_heads}"
            )
        if self.hidden_act not in _ACTIVATIONS:
            raise T2LMError(f"BERT hidden_act={self.hidden_act!r} is not one of {sorted(_ACTIVATIONS)}")

    @property
    def head_dim(self) -> int:
        return self.hidden_size // self.num_attention_heads

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "config") -> "BertConfig":
        """Builds the config from a parsed ``config.json``; ``source`` names the file in error messages."""
        model_type = data.get("model_type", "bert")
        if model_type != "bert":
            raise T2LMError(f"{source}: model_type={model_type!r}, expected 'bert'")
        position_type = data.get("position_embedding_type", "absolute")
        if position_type != "absolute":
            raise T2LMError(f"{source}: position_embedding_type={position_type!r} is not supported (only 'absolute')")
        fields = {f.name for f in dataclasses.fields(cls)}
        return cls(**{key: data[key] for key in fields if key in data})

    @classmethod
    def from_json(cls, path: str | os.PathLike) -> "BertConfig":
        """Reads a ``config.json`` file."""
        path = Path(path)
        try:
            data = json.loads(path.read_text())
        except FileNotFoundError:
            raise T2LMError(f"BERT config file {path} does not exist") from None
        except json.JSONDecodeError as error:
            raise T2LMError(f"BERT config file {path} is not valid JSON: {error}") from None
        return cls.from_dict(data, source=str(path))

    @classmethod
    def from_folder(cls, folder: str | os.PathLike) -> "BertConfig":
        """Reads ``folder/config.json``."""
        return cls.from_json(Path(folder) / CONFIG_FILE)


def _dense(features: int, name: str, precision) -> nn.Dense:
    return nn.Dense(features, precision=precision, name=name)


def _layer_norm(config: BertConfig, name: str) -> nn.LayerNorm:
    # Two-pass variance, as torch.nn.LayerNorm.
    return nn.LayerNorm(epsilon=config.layer_norm_eps, use_fast_variance=False, name=name)


class BertEmbeddings(nn.Module):
    config: BertConfig

    @nn.compact
    def __call__(self, input_ids, token_type_ids, position_ids):
        c = self.config
        word = nn.Embed(c.vocab_size, c.hidden_size, name="word_embeddings")(input_ids)
        position = nn.Embed(c.max_position_embeddings, c.hidden_size, name="position_embeddings")(position_ids)
        token_type = nn.Embed(c.type_vocab_size, c.hidden_size, name="token_type_embeddings")(token_type_ids)
        return _layer_norm(c, "LayerNorm")(word + position + token_type)


class BertSelfAttention(nn.Module):
    config: BertConfig
    precision: Any = None

    @nn.compact
    def __call__(self, hidden, attention_mask):
        c = self.config
        batch, length, _ = hidden.shape
        split = lambda x: x.reshape(batch, length, c.num_attention_heads, c.head_dim)
        query = split(_dense(c.hidden_size, "query", self.precision)(hidden))
        key = split(_dense(c.hidden_size, "key", self.precision)(hidden))
        value = split(_dense(c.hidden_size, "value", self.precision)(hidden))
        scores = jnp.einsum("bqhd,bkhd->bhqk", query, key, precision=self.precision) / np.sqrt(c.head_dim)
        keep = attention_mask[:, None, None, :].astype(bool)
        scores = jnp.where(keep, scores, jnp.finfo(scores.dtype).min)
        probs = jax.nn.softmax(scores, axis=-1)
        context = jnp.einsum("bhqk,bkhd->bqhd", probs, value, precision=self.precision)
        return context.reshape(batch, length, c.hidden_size)


class BertResidualOutput(nn.Module):
    """``LayerNorm(dense(x) + residual)``: BERT's ``BertSelfOutput`` and ``BertOutput``."""

    config: BertConfig
    precision: Any = None

    @nn.compact
    def __call__(self, hidden, residual):
        hidden = _dense(self.config.hidden_size, "dense", self.precision)(hidden)
        return _layer_norm(self.config, "LayerNorm")(hidden + residual)


class BertAttention(nn.Module):
    config: BertConfig
    precision: Any = None

    @nn.compact
    def __call__(self, hidden, attention_mask):
        context = BertSelfAttention(self.config, self.precision, name="self")(hidden, attention_mask)
        return BertResidualOutput(self.config, self.precision, name="output")(context, hidden)


class BertIntermediate(nn.Module):
    config: BertConfig
    precision: Any = None

    @nn.compact
    def __call__(self, hidden):
        hidden = _dense(self.config.intermediate_size, "dense", self.precision)(hidden)
        return _ACTIVATIONS[self.config.hidden_act](hidden)


class BertLayer(nn.Module):
    config: BertConfig
    precision: Any = None

    @nn.compact
    def __call__(self, hidden, attention_mask):
        attended = BertAttention(self.config, self.precision, name="attention")(hidden, attention_mask)
        inner = BertIntermediate(self.config, self.precision, name="intermediate")(attended)
        return BertResidualOutput(self.config, self.precision, name="output")(inner, attended)


class BertEncoder(nn.Module):
    config: BertConfig
    precision: Any = None

    @nn.compact
    def __call__(self, hidden, attention_mask):
        for index in range(self.config.num_hidden_layers):
            hidden = BertLayer(self.config, self.precision, name=f"layer_{index}")(hidden, attention_mask)
        return hidden


class BertModel(nn.Module):
    """BERT without pooler: ``(input_ids, attention_mask, token_type_ids=None) -> last hidden states``.

    ``precision`` is passed to every matmul; the default ``HIGHEST`` keeps float32 matmuls exact on
    accelerators too (cached embeddings then do not depend on the device).
    """

    config: BertConfig
    precision: Any = jax.lax.Precision.HIGHEST

    @nn.compact
    def __call__(self, input_ids, attention_mask, token_type_ids=None):
        chex.assert_rank(input_ids, 2)
        chex.assert_equal_shape([input_ids, attention_mask])
        batch, length = input_ids.shape
        if length > self.config.max_position_embeddings:
            raise T2LMError(
                f"sequence length {length} exceeds max_position_embeddings={self.config.max_position_embeddings}"
            )
        if token_type_ids is None:
            token_type_ids = jnp.zeros_like(input_ids)
        position_ids = jnp.broadcast_to(jnp.arange(length, dtype=jnp.int32), (batch, length))
        hidden = BertEmbeddings(self.config, name="embeddings")(input_ids, token_type_ids, position_ids)
        hidden = BertEncoder(self.config, self.precision, name="encoder")(hidden, attention_mask)
        chex.assert_shape(hidden, (batch, length, self.config.hidden_size))
        return hidden


def init_bert_params(config: BertConfig, rng: jax.Array, length: int = 8) -> dict:
    """Randomly initialised parameters (the tree ``load_bert_params`` fills)."""
    ids = jnp.zeros((1, length), jnp.int32)
    return BertModel(config).init(rng, ids, jnp.ones_like(ids))["params"]


def bert_apply(
    config: BertConfig,
    params: Mapping,
    input_ids: jax.Array,
    attention_mask: jax.Array,
    token_type_ids: jax.Array | None = None,
    precision: Any = jax.lax.Precision.HIGHEST,
) -> jax.Array:
    """Last hidden states ``[B, L, H]``: a pure function (jit it with ``config`` static or closed over)."""
    model = BertModel(config, precision=precision)
    return model.apply({"params": params}, input_ids, attention_mask, token_type_ids)


def mean_pool(hidden: jax.Array, attention_mask: jax.Array) -> jax.Array:
    """Mean of ``hidden[B, L, H]`` over the positions where ``attention_mask`` is 1 (sentence-transformers)."""
    mask = attention_mask.astype(hidden.dtype)[..., None]
    total = jnp.sum(hidden * mask, axis=-2)
    count = jnp.maximum(jnp.sum(mask, axis=-2), 1e-9)
    return total / count


def l2_normalize(vectors: jax.Array, eps: float = 1e-12) -> jax.Array:
    """``v / max(||v||, eps)`` along the last axis (``torch.nn.functional.normalize``)."""
    norm = jnp.sqrt(jnp.sum(vectors * vectors, axis=-1, keepdims=True))
    return vectors / jnp.maximum(norm, eps)


# --- checkpoint loading ---------------------------------------------------------------------------------

_IGNORED_PREFIXES = ("pooler.", "cls.")
_IGNORED_SUFFIXES = ("position_ids",)


def _flax_path(name: str) -> tuple[tuple[str, ...], bool] | None:
    """Flax path of a checkpoint tensor name and whether it is a Linear weight (to transpose); None: unused."""
    if name.startswith("bert."):
        name = name[len("bert."):]
    if name.startswith(_IGNORED_PREFIXES) or name.endswith(_IGNORED_SUFFIXES):
        return None
    merged = merged_name_parts(name, "layer")
    *modules, leaf = merged
    if not modules:
        return (tuple(merged), False)
    owner = modules[-1]
    if owner.endswith("_embeddings") and leaf == "weight":
        return (*modules, "embedding"), False
    if owner == "LayerNorm":
        leaf = {"weight": "scale", "gamma": "scale", "beta": "bias"}.get(leaf, leaf)
        return (*modules, leaf), False
    if leaf == "weight":
        return (*modules, "kernel"), True
    return (*modules, leaf), False


def _weights_file(folder: str | os.PathLike) -> Path:
    path = Path(folder)
    if path.is_dir():
        path = path / WEIGHTS_FILE
    if not path.is_file():
        raise T2LMError(f"BERT weights file {path} does not exist")
    return path


def load_bert_params(folder: str | os.PathLike, config: BertConfig | None = None) -> dict:
    """Flax parameters of ``BertModel`` from ``folder/model.safetensors`` (or a ``.safetensors`` path).

    ``config`` defaults to ``folder/config.json``. Linear weights are transposed to ``[in, out]``; the pooler
    and ``position_ids`` buffers are skipped; a missing, extra or mis-shaped tensor raises ``T2LMError``
    naming the file. Returns numpy float32 arrays in the tree of ``init_bert_params``.
    """
    path = _weights_file(folder)
    if config is None:
        config = BertConfig.from_folder(path.parent)
    expected = output_shapes("bert.init", init_bert_params, (config, jax.ShapeDtypeStruct((2,), jnp.uint32)),
                             static_argnums=(0,))
    return load_safetensors_tree(path, expected, _flax_path, "a BERT encoder", path.parent / CONFIG_FILE)
