"""CLIP's text tower (ViT-B/32 by default) in Flax linen, reading a local Hugging Face folder.

transformers 5 has no Flax models, so this module carries its own. Numerics follow transformers'
``CLIPTextModel`` (eager attention): hidden = token embedding + absolute position embedding; each layer is
pre-LayerNorm: ``h + attn(LN1(h))`` then ``h + fc2(act(fc1(LN2(h))))`` with ``act = hidden_act``
(``quick_gelu``: ``x * sigmoid(1.702 x)`` for CLIP); attention scores ``q·k / sqrt(head_dim)`` masked causally
and at padded keys; a final LayerNorm. The pooled output is the final hidden state at the end-of-text token,
chosen by transformers' rule: with the legacy ``eos_token_id == 2`` the position of the highest token id, else
the first position holding ``eos_token_id`` (both restricted to positions where ``attention_mask`` is 1, which
changes nothing for tokenizer-made batches and keeps bucket padding harmless). ``text_projection`` (bias-free)
maps it to the joint embedding space when the checkpoint has it (``CLIPModel``,
``CLIPTextModelWithProjection``). Dropout is left out (inference only).

The folder holds ``config.json`` (a full ``CLIPModel`` config with ``text_config`` or a flat text config),
``model.safetensors`` and ``tokenizer.json`` (read by `tokenizers`; Hugging Face's CLIP folders have it). Checkpoint
names: ``text_model.`` prefix (``CLIPModel``, ``CLIPTextModelWithProjection``) or none (``CLIPTextModel`` as
transformers 5 saves it); vision tower, ``visual_projection``, ``logit_scale`` and ``position_ids`` are skipped.
Flax parameter names mirror the checkpoint's: ``text_model.encoder.layers.3.self_attn.q_proj.weight`` →
``params["encoder"]["layers_3"]["self_attn"]["q_proj"]["kernel"]`` (Linear weights transposed),
``*_embedding.weight`` → ``embedding``, LayerNorm ``weight`` → ``scale``.

Shapes: ``input_ids``/``attention_mask`` int ``[B, L]`` (L ≤ 77); hidden states float32 ``[B, L, hidden_size]``;
text embeddings float32 ``[B, projection_dim]`` (``[B, hidden_size]`` without a projection).
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path
from typing import Any, Mapping, NamedTuple, Sequence

import chex
import flax.linen as nn
import jax
import jax.numpy as jnp

from t2lm_jax.errors import T2LMError
from t2lm_jax.programs import StoredProgram, output_shapes
from t2lm_jax.text.encoding import (
    WEIGHTS_FILE,
    BucketedTextEncoder,
    load_tokenizer,
    special_token_id,
    token_ids,
)
from t2lm_jax.text.weights import load_safetensors_tree, merged_name_parts
from t2lm_jax.text.bert import l2_normalize

__all__ = [
    "CLIPTextConfig",
    "CLIPTextModel",
    "CLIPTextOutputs",
    "CLIPTextEncoder",
    "CLIP_TEXT_NAME",
    "clip_text_apply",
    "eos_positions",
    "init_clip_text_params",
    "load_clip_text_params",
]

CLIP_TEXT_NAME = "clip-vit-b32-text"
CONFIG_FILE = "config.json"
_PROJECTION_WEIGHT = "text_projection.weight"
_LEGACY_EOS_TOKEN_ID = 2

_ACTIVATIONS = {
    "quick_gelu": lambda x: x * jax.nn.sigmoid(1.702 * x),
    "gelu": lambda x: jax.nn.gelu(x, approximate=False),
    "gelu_new": lambda x: jax.nn.gelu(x, approximate=True),
    "gelu_pytorch_tanh": lambda x: jax.nn.gelu(x, approximate=True),
    "relu": jax.nn.relu,
}


@dataclasses.dataclass(frozen=True)
class CLIPTextConfig:
    """The fields of a CLIP text ``config.json`` this encoder uses (frozen, hashable); defaults are ViT-B/32's.

    ``with_projection``: whether the tower ends in ``text_projection`` (``projection_dim`` outputs).
    """

    vocab_size: int = 49408
    hidden_size: int = 512
    intermediate_size: int = 2048
    num_hidden_layers: int = 12
    num_attention_heads: int = 8
    max_position_embeddings: int = 77
    layer_norm_eps: float = 1e-5
    hidden_act: str = "quick_gelu"
    pad_token_id: int = 1
    bos_token_id: int = 49406
    eos_token_id: int = 49407
    projection_dim: int = 512
    with_projection: bool = True

    def __post_init__(self):
        if self.hidden_size % self.num_attention_heads:
            raise T2LMError(
                f"CLIP hidden_size={self.hidden_size} is not divisible by "
                f"num_attention_heads={self.num_attention_heads}"
            )
        if self.hidden_act not in _ACTIVATIONS:
            raise T2LMError(f"CLIP hidden_act={self.hidden_act!r} is not one of {sorted(_ACTIVATIONS)}")
        if isinstance(self.eos_token_id, bool) or not isinstance(self.eos_token_id, int):
            raise T2LMError(f"CLIP eos_token_id={self.eos_token_id!r} must be one integer")

    @property
    def head_dim(self) -> int:
        return self.hidden_size // self.num_attention_heads

    @property
    def output_dim(self) -> int:
        """Width of the text embedding: ``projection_dim`` with a projection, else ``hidden_size``."""
        return self.projection_dim if self.with_projection else self.hidden_size

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "config") -> "CLIPTextConfig":
        """Builds the config from a parsed ``config.json`` (``CLIPModel`` with ``text_config``, or flat).

        ``with_projection`` defaults to True for ``CLIPModel`` and ``*WithProjection`` architectures;
        ``source`` names the file in error messages.
        """
        model_type = data.get("model_type")
        if "text_config" in data or model_type == "clip":
            if model_type not in (None, "clip"):
                raise T2LMError(f"{source}: model_type={model_type!r}, expected 'clip' or 'clip_text_model'")
            text = dict(data.get("text_config") or {})
            if "projection_dim" in data:  # CLIPModel's projection width lives at the top level
                text["projection_dim"] = data["projection_dim"]
            with_projection = True
        elif model_type == "clip_text_model":
            text = dict(data)
            architectures = data.get("architectures") or []
            with_projection = any("WithProjection" in str(a) for a in architectures)
        else:
            raise T2LMError(f"{source}: model_type={model_type!r}, expected 'clip' or 'clip_text_model'")
        text_type = text.get("model_type", "clip_text_model")
        if text_type != "clip_text_model":
            raise T2LMError(f"{source}: text model_type={text_type!r}, expected 'clip_text_model'")
        fields = {f.name for f in dataclasses.fields(cls)} - {"with_projection"}
        values = {key: text[key] for key in fields if text.get(key) is not None}
        eos = values.get("eos_token_id", cls.eos_token_id)
        if isinstance(eos, bool) or not isinstance(eos, int):
            raise T2LMError(f"{source}: eos_token_id={eos!r} must be one integer")
        return cls(**values, with_projection=with_projection)

    @classmethod
    def from_json(cls, path: str | os.PathLike) -> "CLIPTextConfig":
        """Reads a ``config.json`` file."""
        path = Path(path)
        try:
            data = json.loads(path.read_text())
        except FileNotFoundError:
            raise T2LMError(f"CLIP config file {path} does not exist") from None
        except json.JSONDecodeError as error:
            raise T2LMError(f"CLIP config file {path} is not valid JSON: {error}") from None
        if not isinstance(data, dict):
            raise T2LMError(f"CLIP config file {path} does not hold a JSON object")
        return cls.from_dict(data, source=str(path))

    @classmethod
    def from_folder(cls, folder: str | os.PathLike) -> "CLIPTextConfig":
        """Reads ``folder/config.json``; ``with_projection`` follows ``folder/model.safetensors`` when present."""
        folder = Path(folder)
        config = cls.from_json(folder / CONFIG_FILE)
        weights = folder / WEIGHTS_FILE
        if weights.is_file():
            has_projection = _PROJECTION_WEIGHT in _tensor_names(weights)
            if has_projection != config.with_projection:
                config = dataclasses.replace(config, with_projection=has_projection)
        return config


# --- the module -----------------------------------------------------------------------------------------


class CLIPTextOutputs(NamedTuple):
    """``last_hidden_state`` ``[B, L, H]`` (after the final LayerNorm), ``pooler_output`` ``[B, H]`` (at the
    end-of-text token), ``text_embeds`` ``[B, output_dim]`` (projected pooled output; unnormalised)."""

    last_hidden_state: jax.Array
    pooler_output: jax.Array
    text_embeds: jax.Array


def _dense(features: int, name: str, precision, use_bias: bool = True) -> nn.Dense:
    return nn.Dense(features, use_bias=use_bias, precision=precision, name=name)


def _layer_norm(config: CLIPTextConfig, name: str) -> nn.LayerNorm:
    # Two-pass variance, as torch.nn.LayerNorm.
    return nn.LayerNorm(epsilon=config.layer_norm_eps, use_fast_variance=False, name=name)


class CLIPTextEmbeddings(nn.Module):
    config: CLIPTextConfig

    @nn.compact
    def __call__(self, input_ids, position_ids):
        c = self.config
        token = nn.Embed(c.vocab_size, c.hidden_size, name="token_embedding")(input_ids)
        position = nn.Embed(c.max_position_embeddings, c.hidden_size, name="position_embedding")(position_ids)
        return token + position


class CLIPAttention(nn.Module):
    config: CLIPTextConfig
    precision: Any = None

    @nn.compact
    def __call__(self, hidden, keep):
        """``keep`` bool ``[B, 1, L, L]``: query may attend to key."""
        c = self.config
        batch, length, _ = hidden.shape
        split = lambda x: x.reshape(batch, length, c.num_attention_heads, c.head_dim)
        query = split(_dense(c.hidden_size, "q_proj", self.precision)(hidden))
        key = split(_dense(c.hidden_size, "k_proj", self.precision)(hidden))
        value = split(_dense(c.hidden_size, "v_proj", self.precision)(hidden))
        scores = jnp.einsum("bqhd,bkhd->bhqk", query, key, precision=self.precision) * (c.head_dim ** -0.5)
        scores = jnp.where(keep, scores, jnp.finfo(scores.dtype).min)
        probs = jax.nn.softmax(scores, axis=-1)
        context = jnp.einsum("bhqk,bkhd->bqhd", probs, value, precision=self.precision)
        return _dense(c.hidden_size, "out_proj", self.precision)(context.reshape(batch, length, c.hidden_size))


class CLIPMLP(nn.Module):
    config: CLIPTextConfig
    precision: Any = None

    @nn.compact
    def __call__(self, hidden):
        c = self.config
        hidden = _dense(c.intermediate_size, "fc1", self.precision)(hidden)
        hidden = _ACTIVATIONS[c.hidden_act](hidden)
        return _dense(c.hidden_size, "fc2", self.precision)(hidden)


class CLIPEncoderLayer(nn.Module):
    config: CLIPTextConfig
    precision: Any = None

    @nn.compact
    def __call__(self, hidden, keep):
        attended = CLIPAttention(self.config, self.precision, name="self_attn")(
            _layer_norm(self.config, "layer_norm1")(hidden), keep
        )
        hidden = hidden + attended
        inner = CLIPMLP(self.config, self.precision, name="mlp")(_layer_norm(self.config, "layer_norm2")(hidden))
        return hidden + inner


class CLIPEncoder(nn.Module):
    config: CLIPTextConfig
    precision: Any = None

    @nn.compact
    def __call__(self, hidden, keep):
        for index in range(self.config.num_hidden_layers):
            hidden = CLIPEncoderLayer(self.config, self.precision, name=f"layers_{index}")(hidden, keep)
        return hidden


def eos_positions(config: CLIPTextConfig, input_ids: jax.Array, attention_mask: jax.Array) -> jax.Array:
    """Index ``[B]`` of the end-of-text token per row (transformers' rule, over positions with mask 1)."""
    valid = attention_mask.astype(bool)
    if config.eos_token_id == _LEGACY_EOS_TOKEN_ID:
        # Legacy configs (eos_token_id == 2): the highest token id is the end-of-text token.
        ids = jnp.where(valid, input_ids.astype(jnp.int32), jnp.iinfo(jnp.int32).min)
        return jnp.argmax(ids, axis=-1)
    return jnp.argmax((input_ids == config.eos_token_id) & valid, axis=-1)


class CLIPTextModel(nn.Module):
    """CLIP text tower: ``(input_ids, attention_mask=None) -> CLIPTextOutputs``.

    ``precision`` is passed to every matmul; the default ``HIGHEST`` keeps float32 matmuls exact on
    accelerators too (cached embeddings then do not depend on the device).
    """

    config: CLIPTextConfig
    precision: Any = jax.lax.Precision.HIGHEST

    @nn.compact
    def __call__(self, input_ids, attention_mask=None) -> CLIPTextOutputs:
        c = self.config
        chex.assert_rank(input_ids, 2)
        if attention_mask is None:
            attention_mask = jnp.ones_like(input_ids)
        chex.assert_equal_shape([input_ids, attention_mask])
        batch, length = input_ids.shape
        if length > c.max_position_embeddings:
            raise T2LMError(f"sequence length {length} exceeds max_position_embeddings={c.max_position_embeddings}")
        position_ids = jnp.broadcast_to(jnp.arange(length, dtype=jnp.int32), (batch, length))
        hidden = CLIPTextEmbeddings(c, name="embeddings")(input_ids, position_ids)
        causal = jnp.tril(jnp.ones((length, length), bool))
        keep = causal[None, None] & attention_mask.astype(bool)[:, None, None, :]
        hidden = CLIPEncoder(c, self.precision, name="encoder")(hidden, keep)
        hidden = _layer_norm(c, "final_layer_norm")(hidden)
        chex.assert_shape(hidden, (batch, length, c.hidden_size))
        pooled = hidden[jnp.arange(batch), eos_positions(c, input_ids, attention_mask)]
        if c.with_projection:
            embeds = _dense(c.projection_dim, "text_projection", self.precision, use_bias=False)(pooled)
        else:
            embeds = pooled
        chex.assert_shape(embeds, (batch, c.output_dim))
        return CLIPTextOutputs(hidden, pooled, embeds)


def init_clip_text_params(config: CLIPTextConfig, rng: jax.Array, length: int = 8) -> dict:
    """Randomly initialised parameters (the tree ``load_clip_text_params`` fills)."""
    ids = jnp.zeros((1, length), jnp.int32)
    return CLIPTextModel(config).init(rng, ids, jnp.ones_like(ids))["params"]


def clip_text_apply(
    config: CLIPTextConfig,
    params: Mapping,
    input_ids: jax.Array,
    attention_mask: jax.Array | None = None,
    precision: Any = jax.lax.Precision.HIGHEST,
) -> CLIPTextOutputs:
    """``CLIPTextOutputs`` of the tower: a pure function (jit it with ``config`` static or closed over)."""
    return CLIPTextModel(config, precision=precision).apply({"params": params}, input_ids, attention_mask)


# --- checkpoint loading ---------------------------------------------------------------------------------

_IGNORED_PREFIXES = ("vision_model.", "visual_projection.", "logit_scale")
_IGNORED_SUFFIXES = ("position_ids",)


def _flax_path(name: str) -> tuple[tuple[str, ...], bool] | None:
    """Flax path of a checkpoint tensor name and whether it is a Linear weight (to transpose); None: unused."""
    if name.startswith(_IGNORED_PREFIXES) or name.endswith(_IGNORED_SUFFIXES):
        return None
    if name.startswith("text_model."):
        name = name[len("text_model."):]
    merged = merged_name_parts(name, "layers")
    *modules, leaf = merged
    if not modules:
        return (tuple(merged), False)
    owner = modules[-1]
    if owner.endswith("_embedding") and leaf == "weight":
        return (*modules, "embedding"), False
    if "layer_norm" in owner:
        return (*modules, "scale" if leaf == "weight" else leaf), False
    if leaf == "weight":
        return (*modules, "kernel"), True
    return (*modules, leaf), False


def _weights_file(folder: str | os.PathLike) -> Path:
    path = Path(folder)
    if path.is_dir() or path.suffix != ".safetensors":
        path = path / WEIGHTS_FILE
    if not path.is_file():
        raise T2LMError(f"CLIP weights file {path} does not exist")
    return path


def _tensor_names(path: Path) -> list[str]:
    from safetensors import SafetensorError, safe_open

    try:
        with safe_open(str(path), framework="numpy") as handle:
            return list(handle.keys())
    except (SafetensorError, OSError) as error:
        raise T2LMError(f"CLIP weights file {path} cannot be read: {error}") from None


def load_clip_text_params(folder: str | os.PathLike, config: CLIPTextConfig | None = None) -> dict:
    """Flax parameters of ``CLIPTextModel`` from ``folder/model.safetensors`` (or a ``.safetensors`` path).

    ``config`` defaults to ``CLIPTextConfig.from_folder``. Linear weights are transposed to ``[in, out]``;
    vision tensors, ``logit_scale`` and ``position_ids`` are skipped; a missing, extra or mis-shaped text
    tensor raises ``T2LMError`` naming the file. Returns numpy float32 arrays in the tree of
    ``init_clip_text_params``.
    """
    path = _weights_file(folder)
    if config is None:
        config = CLIPTextConfig.from_folder(path.parent)
    expected = output_shapes("clip.init", init_clip_text_params, (config, jax.ShapeDtypeStruct((2,), jnp.uint32)),
                             static_argnums=(0,))
    return load_safetensors_tree(path, expected, _flax_path, "a CLIP text tower", path.parent / CONFIG_FILE)


# --- the backbone ---------------------------------------------------------------------------------------


class CLIPTextEncoder(BucketedTextEncoder):
    """Frozen CLIP text encoder over a local Hugging Face folder (a ``TextBackbone``).

    Sentence embedding: CLIP BPE tokens (``<|startoftext|> … <|endoftext|>``, truncated to ``max_length`` =
    77), the text tower, the projected end-of-text state, L2-normalised when ``normalize`` → float32
    ``[N, dim]``. Batches are padded to multiples of ``length_bucket`` tokens (capped at ``max_length``) and to
    power-of-two batch sizes, so jit compiles a few shapes only.

    Attributes: ``name`` (``"clip-vit-b32-text:<folder name>"`` unless given), ``dim`` (``projection_dim``, or
    ``hidden_size`` for a checkpoint without ``text_projection``), ``max_length``, ``weights_hash`` (SHA-256
    of ``model.safetensors``), ``model_calls`` (batched forward passes run so far).
    """

    def __init__(
        self,
        folder: str | os.PathLike,
        normalize: bool = True,
        *,
        name: str | None = None,
        max_length: int = 77,
        length_bucket: int = 16,
        precision=jax.lax.Precision.HIGHEST,
    ):
        folder = Path(folder)
        if not folder.is_dir():
            raise T2LMError(f"CLIP folder {folder} does not exist")
        for required in (CONFIG_FILE, WEIGHTS_FILE):
            if not (folder / required).is_file():
                raise T2LMError(f"CLIP folder {folder} lacks {required} ({folder / required} does not exist)")
        if length_bucket < 1:
            raise T2LMError(f"length_bucket={length_bucket} must be ≥ 1")
        self.model_dir = folder
        self.config = CLIPTextConfig.from_folder(folder)
        if not 1 <= max_length <= self.config.max_position_embeddings:
            raise T2LMError(
                f"max_length={max_length} must be in [1, {self.config.max_position_embeddings}] for {folder}"
            )
        self.name = name if name is not None else f"{CLIP_TEXT_NAME}:{folder.name}"
        self.dim = self.config.output_dim
        self.hidden_size = self.config.hidden_size
        self.max_length = int(max_length)
        self.length_bucket = int(length_bucket)
        self.normalize = bool(normalize)
        self.params = jax.device_put(load_clip_text_params(folder, self.config))
        self.tokenizer = load_tokenizer(folder, self.max_length, "CLIP")
        pad = special_token_id(folder, self.tokenizer, "pad_token")
        self.pad_token_id = int(pad if pad is not None else self.config.pad_token_id)
        self.model_calls = 0
        self._weights_hash: str | None = None

        config = self.config
        normalize_flag = self.normalize

        def hidden_fn(params, input_ids, attention_mask):
            hidden = clip_text_apply(config, params, input_ids, attention_mask, precision).last_hidden_state
            return hidden * attention_mask[..., None].astype(hidden.dtype)

        def sentence_fn(params, input_ids, attention_mask):
            embeds = clip_text_apply(config, params, input_ids, attention_mask, precision).text_embeds
            return l2_normalize(embeds) if normalize_flag else embeds

        weights = lambda: self.weights_hash  # noqa: E731 - the stored programs' model fingerprint
        self._hidden_fn = StoredProgram("clip.hidden_states", jax.jit(hidden_fn), (config, precision), weights)
        self._sentence_fn = StoredProgram("clip.sentence_embedding", jax.jit(sentence_fn),
                                          (config, precision, normalize_flag), weights)

    # --- tokenization -----------------------------------------------------------------------------------

    def _token_lists(self, texts: Sequence[str]) -> list[list[int]]:
        if isinstance(texts, str) or not all(isinstance(text, str) for text in texts):
            raise T2LMError("texts must be a list of strings")
        if not texts:
            return []
        return token_ids(self.tokenizer, texts)

    def __repr__(self) -> str:
        return (
            f"CLIPTextEncoder(name={self.name!r}, dim={self.dim}, max_length={self.max_length}, "
            f"normalize={self.normalize}, dir={self.model_dir})"
        )
