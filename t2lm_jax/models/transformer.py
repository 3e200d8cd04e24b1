"""Pre-LayerNorm Transformer blocks over [B, T, C] with an explicit key/value cache (the base of H1, H2 and the
scan-based sampler).

Block (GPT / T2M-GPT style): x + Dropout(MHA(LN(x))), then x + Dropout(MLP(LN(x))), MLP = Dense(mlp_dim) → GELU
(exact) → Dense(width). `Transformer` = `num_layers` blocks + final LayerNorm. No positional embedding is added
here: callers (H1, H2) add their own PE to the inputs.

Masks are boolean, True = attend / valid. A key padding mask is [B, T] (True = real token); an attention mask is
[B, 1|H, T_query, T_key].

KV cache: a plain pytree (a dict of arrays), not Flax's mutable 'cache' collection, so it can be a `lax.scan`
carry, donated, sharded or checkpointed like any other array:

    cache = {
        "k":    (k_0, ..., k_{L-1})   keys of each layer, each [B, num_heads, S, head_dim], slot s = position s,
        "v":    (v_0, ..., v_{L-1})   values, same layout,
        "mask": [B, S] bool           True where slot s holds a real (non-padding) token,
    }

One array per layer (not one [L, B, H, S, Dh] stack): a layer's attention then reads its own keys and values in
place, where a stack would copy the layer's slice out of the scan carry at every step.

S = cache length (`max_len`). `decode_step` at position p (scalar, or [B] per-row) writes this step's k/v and
validity into slot p of every layer and lets the query attend to slots s <= p with mask[b, s] True. Slots past
the position are never read, so stale or zero contents there do not matter. Positions must lie in [0, S):
out-of-range writes are clamped (scalar) or dropped (per-row) by XLA, not reported.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Mapping

import chex
import flax.linen as nn
import jax
import jax.numpy as jnp

from t2lm_jax.models.config_rules import assert_valid
from t2lm_jax.models.configs import fields_from_mapping

_DTYPES = {"float32": jnp.float32, "bfloat16": jnp.bfloat16, "float16": jnp.float16, "float64": jnp.float64}
_INIT_STDDEV = 0.02  # GPT / T2M-GPT: Linear weights ~ N(0, 0.02), biases zero, LayerNorm (1, 0)

Cache = dict[str, Any]  # {"k": tuple of L arrays, "v": tuple of L arrays, "mask": array}


@dataclasses.dataclass(frozen=True)
class TransformerConfig:
    """Shape of a Transformer stack.

    width: model size C (input and output channels). num_layers: blocks. num_heads: attention heads (width must
    be divisible by it; head_dim = width // num_heads). mlp_dim: inner size of the MLP. dropout: rate used on
    attention probabilities and on both residual branches (only when deterministic=False). max_len: default
    cache length S for `init_cache` / `prefill`. causal: True = position t attends to positions <= t (H2);
    False = bidirectional (H1). dtype: computation dtype; parameters are float32 ("float64" needs x64 mode).
    """

    width: int = 512
    num_layers: int = 3
    num_heads: int = 16
    mlp_dim: int = 2048
    dropout: float = 0.1
    max_len: int = 256
    causal: bool = True
    dtype: str = "float32"

    def __post_init__(self):  # values from a user are refused by models.configs.fields_from_mapping
        assert_valid(self)

    @property
    def head_dim(self) -> int:
        """Per-head size width // num_heads."""
        return self.width // self.num_heads

    @property
    def compute_dtype(self):
        """The jnp dtype named by `dtype`."""
        return _DTYPES[self.dtype]

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any]) -> "TransformerConfig":
        """Builds a config from a dict / ml_collections ConfigDict; unknown keys are an error."""
        return cls(**fields_from_mapping(cls, mapping, "Transformer"))


# ----------------------------------------------------------------------------- masks and cache

def causal_mask(length: int) -> jax.Array:
    """[1, 1, T, T] bool, True where key position <= query position."""
    return jnp.tril(jnp.ones((length, length), bool))[None, None]


def attention_mask(key_mask: jax.Array | None, length: int, causal: bool) -> jax.Array | None:
    """Combines a [B, T] key padding mask (True = real token) and the causal mask into [B|1, 1, T, T] bool.

    Returns None when there is nothing to mask (no key mask, not causal).
    """
    mask = causal_mask(length) if causal else None
    if key_mask is not None:
        chex.assert_shape(key_mask, (None, length))
        keys = key_mask.astype(bool)[:, None, None, :]
        mask = keys if mask is None else mask & keys
    return mask


def init_cache(config: TransformerConfig, batch: int, max_len: int | None = None, dtype=None) -> Cache:
    """An empty cache: "k"/"v" tuples of L zero arrays [B, H, S, Dh] and an all-False "mask" [B, S]; S = max_len
    or config.max_len, dtype defaults to the config's compute dtype."""
    length = config.max_len if max_len is None else max_len
    dtype = config.compute_dtype if dtype is None else dtype
    shape = (batch, config.num_heads, length, config.head_dim)
    layers = range(config.num_layers)
    return {"k": tuple(jnp.zeros(shape, dtype) for _ in layers), "v": tuple(jnp.zeros(shape, dtype) for _ in layers),
            "mask": jnp.zeros((batch, length), bool)}


def _check_cache(config: TransformerConfig, cache: Cache) -> tuple[int, int]:
    """Asserts the cache layout; returns (B, S)."""
    assert set(cache) == {"k", "v", "mask"}, f"KV cache: expected keys ['k', 'mask', 'v'], got {sorted(cache)}"
    batch, length = cache["mask"].shape
    for name in ("k", "v"):
        assert isinstance(cache[name], (tuple, list)) and len(cache[name]) == config.num_layers, (
            f"KV cache: {name!r} must hold one array per layer ({config.num_layers})")
        chex.assert_shape(list(cache[name]), (batch, config.num_heads, length, config.head_dim))
    return batch, length


def _write_slot(array: jax.Array, update: jax.Array, position: jax.Array) -> jax.Array:
    """Writes `update` ([B, H, Dh] into a layer's k or v [B, H, S, Dh]; [B] into the mask [B, S]) at slot
    `position`.

    Scalar position: one `dynamic_update_slice`. Per-row position [B]: a scatter with row-wise slots.
    """
    update = update.astype(array.dtype)
    batch = update.shape[0]
    keys = update.ndim == 3
    if position.ndim == 0:
        zero = jnp.zeros((), jnp.int32)
        if keys:
            return jax.lax.dynamic_update_slice(array, update[:, :, None, :], (zero, zero, position, zero))
        return jax.lax.dynamic_update_slice(array, update[:, None], (zero, position))
    rows = jnp.arange(batch)
    if keys:
        return array.at[rows, :, position, :].set(update)
    return array.at[rows, position].set(update)


# ----------------------------------------------------------------------------- modules

def _dense_init():
    return nn.initializers.normal(stddev=_INIT_STDDEV)


class MultiHeadAttention(nn.Module):
    """Multi-head scaled dot-product attention, softmax(Q K^T / sqrt(Dh) + mask) V, over [B, T, C].

    Parameters: query/key/value `kernel` [C, H, Dh], `bias` [H, Dh]; out `kernel` [H, Dh, C], `bias` [C].
    Logits and softmax are computed in float32. Query rows whose mask is all False give zeros (finite).
    """

    config: TransformerConfig

    def setup(self):
        cfg = self.config
        dense = dict(dtype=cfg.compute_dtype, param_dtype=jnp.float32, kernel_init=_dense_init(),
                     bias_init=nn.initializers.zeros)
        self.query = nn.DenseGeneral((cfg.num_heads, cfg.head_dim), **dense)
        self.key = nn.DenseGeneral((cfg.num_heads, cfg.head_dim), **dense)
        self.value = nn.DenseGeneral((cfg.num_heads, cfg.head_dim), **dense)
        self.out = nn.DenseGeneral(cfg.width, axis=(-2, -1), **dense)
        self.prob_dropout = nn.Dropout(cfg.dropout)

    def project(self, inputs: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
        """[B, T, C] → q, k, v, each [B, H, T, Dh]."""
        chex.assert_rank(inputs, 3)
        chex.assert_axis_dimension(inputs, 2, self.config.width)
        heads = lambda t: jnp.swapaxes(t, 1, 2)  # [B, T, H, Dh] → [B, H, T, Dh]
        return heads(self.query(inputs)), heads(self.key(inputs)), heads(self.value(inputs))

    def attend(self, query, key, value, mask: jax.Array | None, deterministic: bool = True) -> jax.Array:
        """q [B, H, Tq, Dh], k/v [B, H, Tk, Dh], mask bool broadcastable to [B, H, Tq, Tk] → [B, Tq, C]."""
        batch, heads, q_len, head_dim = query.shape
        chex.assert_shape([key, value], (batch, heads, None, head_dim))
        logits = jnp.einsum("bhqd,bhkd->bhqk", query.astype(jnp.float32), key.astype(jnp.float32))
        logits = logits / math.sqrt(head_dim)
        if mask is not None:
            chex.assert_rank(mask, 4)
            mask = jnp.broadcast_to(mask, logits.shape)
            logits = jnp.where(mask, logits, jnp.finfo(jnp.float32).min)
        probs = jax.nn.softmax(logits, axis=-1)
        if mask is not None:
            probs = jnp.where(mask, probs, 0.0)  # all-masked rows: uniform → zeros
        probs = self.prob_dropout(probs, deterministic=deterministic).astype(value.dtype)
        mixed = jnp.einsum("bhqk,bhkd->bqhd", probs, value)
        outputs = self.out(mixed)
        chex.assert_shape(outputs, (batch, q_len, self.config.width))
        return outputs

    def __call__(self, inputs: jax.Array, mask: jax.Array | None = None, deterministic: bool = True,
                 return_kv: bool = False):
        """Self-attention over [B, T, C] with an attention mask [B|1, 1|H, T, T] (True = attend).

        Returns outputs [B, T, C], or (outputs, (k, v)) with k, v [B, H, T, Dh] when return_kv.
        """
        query, key, value = self.project(inputs)
        outputs = self.attend(query, key, value, mask, deterministic)
        return (outputs, (key, value)) if return_kv else outputs


class TransformerBlock(nn.Module):
    """Pre-LN block: x + Drop(MHA(LN(x))), then x + Drop(Dense(GELU(Dense(LN(x)))))."""

    config: TransformerConfig

    def setup(self):
        cfg = self.config
        dense = dict(dtype=cfg.compute_dtype, param_dtype=jnp.float32, kernel_init=_dense_init(),
                     bias_init=nn.initializers.zeros)
        norm = dict(dtype=cfg.compute_dtype, param_dtype=jnp.float32, epsilon=1e-5)
        self.ln_attn = nn.LayerNorm(**norm)
        self.attn = MultiHeadAttention(cfg)
        self.ln_mlp = nn.LayerNorm(**norm)
        self.mlp_in = nn.Dense(cfg.mlp_dim, **dense)
        self.mlp_out = nn.Dense(cfg.width, **dense)
        self.residual_dropout = nn.Dropout(cfg.dropout)

    def _mlp_residual(self, hidden: jax.Array, deterministic: bool) -> jax.Array:
        update = self.mlp_out(nn.gelu(self.mlp_in(self.ln_mlp(hidden)), approximate=False))
        return hidden + self.residual_dropout(update, deterministic=deterministic)

    def __call__(self, inputs: jax.Array, mask: jax.Array | None = None, deterministic: bool = True,
                 return_kv: bool = False):
        """[B, T, C] → [B, T, C] (and (k, v) [B, H, T, Dh] of this layer when return_kv)."""
        attended, kv = self.attn(self.ln_attn(inputs), mask, deterministic, return_kv=True)
        hidden = inputs + self.residual_dropout(attended, deterministic=deterministic)
        outputs = self._mlp_residual(hidden, deterministic)
        return (outputs, kv) if return_kv else outputs

    def decode(self, inputs: jax.Array, cache_k: jax.Array, cache_v: jax.Array, position: jax.Array,
               slot_mask: jax.Array):
        """One cached step (deterministic). inputs [B, 1, C]; cache_k/v this layer's [B, H, S, Dh]; writes this
        step's k/v at `position` and attends to the slots allowed by slot_mask [B, 1, 1, S].

        Returns (outputs [B, 1, C], cache_k, cache_v).
        """
        query, key, value = self.attn.project(self.ln_attn(inputs))
        cache_k = _write_slot(cache_k, key[:, :, 0], position)
        cache_v = _write_slot(cache_v, value[:, :, 0], position)
        attended = self.attn.attend(query, cache_k, cache_v, slot_mask, deterministic=True)
        outputs = self._mlp_residual(inputs + attended, deterministic=True)
        return outputs, cache_k, cache_v


class Transformer(nn.Module):
    """`num_layers` pre-LN blocks + a final LayerNorm over [B, T, C]; causal or bidirectional per config.

    Methods: `__call__` (full sequences, training and H1), `prefill` (fill a cache from a prefix) and
    `decode_step` (one position with the cache; causal configs only). All three share the same parameters.
    """

    config: TransformerConfig

    def setup(self):
        cfg = self.config
        self.blocks = [TransformerBlock(cfg, name=f"block_{index}") for index in range(cfg.num_layers)]
        self.ln_final = nn.LayerNorm(dtype=cfg.compute_dtype, param_dtype=jnp.float32, epsilon=1e-5)

    def _forward(self, inputs, mask, deterministic, return_kv):
        chex.assert_rank(inputs, 3)
        chex.assert_axis_dimension(inputs, 2, self.config.width)
        batch, length, _ = inputs.shape
        if mask is not None:
            chex.assert_shape(mask, (batch, length))
        attn_mask = attention_mask(mask, length, self.config.causal)
        hidden = inputs.astype(self.config.compute_dtype)
        kvs = []
        for block in self.blocks:
            hidden, kv = block(hidden, attn_mask, deterministic, return_kv=True)
            kvs.append(kv)
        outputs = self.ln_final(hidden)
        chex.assert_shape(outputs, inputs.shape)
        return (outputs, kvs) if return_kv else outputs

    def __call__(self, inputs: jax.Array, mask: jax.Array | None = None, deterministic: bool = True) -> jax.Array:
        """inputs [B, T, C], key padding mask [B, T] (True = real token; None = all real) → [B, T, C].

        Outputs at padding positions are finite but meaningless. Dropout needs the 'dropout' rng when
        deterministic=False.
        """
        return self._forward(inputs, mask, deterministic, return_kv=False)

    def _require_causal(self, what: str):
        assert self.config.causal, (f"Transformer.{what}: needs a causal config (causal=True); a bidirectional "
                                    "stack has no incremental decoding")

    def prefill(self, inputs: jax.Array, mask: jax.Array | None = None,
                max_len: int | None = None) -> tuple[jax.Array, Cache]:
        """Runs the prefix [B, T, C] in one pass (deterministic) and returns (outputs [B, T, C], cache).

        The cache has S = max_len or config.max_len slots (T <= S): slots < T hold the prefix's k/v and its key
        mask (all True when mask is None); later slots are zeros / False. Continue with `decode_step` at
        position T (shared) or at each row's own length for right-padded prefixes.
        """
        self._require_causal("prefill")
        batch, length, _ = inputs.shape
        slots = self.config.max_len if max_len is None else max_len
        assert length <= slots, f"Transformer.prefill: prefix length {length} exceeds the cache length {slots}"
        outputs, kvs = self._forward(inputs, mask, deterministic=True, return_kv=True)
        pad = ((0, 0), (0, 0), (0, slots - length), (0, 0))
        layers = lambda arrays: tuple(jnp.pad(array.astype(self.config.compute_dtype), pad) for array in arrays)
        key_mask = jnp.ones((batch, length), bool) if mask is None else mask.astype(bool)
        cache = {"k": layers([k for k, _ in kvs]), "v": layers([v for _, v in kvs]),
                 "mask": jnp.pad(key_mask, ((0, 0), (0, slots - length)))}
        _check_cache(self.config, cache)
        return outputs, cache

    def decode_step(self, inputs: jax.Array, cache: Cache, position, mask: jax.Array | None = None
                    ) -> tuple[jax.Array, Cache]:
        """One causal step with the cache (deterministic; fixed shapes, usable inside `lax.scan` / jit).

        inputs [B, 1, C] or [B, C]; position: int scalar (all rows) or [B] (per row), the slot of this step;
        mask: [B] bool, whether this step's token is real (default all True), stored in cache["mask"].
        Attends to slots s <= position[b] with cache["mask"][b, s]. Returns (outputs shaped like inputs,
        new cache).
        """
        self._require_causal("decode_step")
        squeeze = inputs.ndim == 2
        hidden = inputs[:, None] if squeeze else inputs
        chex.assert_rank(hidden, 3)
        chex.assert_axis_dimension(hidden, 1, 1)
        chex.assert_axis_dimension(hidden, 2, self.config.width)
        batch, slots = _check_cache(self.config, cache)
        chex.assert_axis_dimension(hidden, 0, batch)
        position = jnp.asarray(position, jnp.int32)
        chex.assert_rank(position, {0, 1})  # a scalar or [B]
        if position.ndim == 1:
            chex.assert_shape(position, (batch,))
        valid = jnp.ones((batch,), bool) if mask is None else jnp.asarray(mask, bool)
        chex.assert_shape(valid, (batch,))

        key_mask = _write_slot(cache["mask"], valid, position)
        row_position = jnp.broadcast_to(position, (batch,))
        slot_mask = (jnp.arange(slots)[None, :] <= row_position[:, None]) & key_mask  # [B, S]
        slot_mask = slot_mask[:, None, None, :]
        keys, values = [], []
        hidden = hidden.astype(self.config.compute_dtype)
        for block, cache_k, cache_v in zip(self.blocks, cache["k"], cache["v"]):
            hidden, cache_k, cache_v = block.decode(hidden, cache_k, cache_v, position, slot_mask)
            keys.append(cache_k)
            values.append(cache_v)
        outputs = self.ln_final(hidden)
        if squeeze:
            outputs = outputs[:, 0]
        chex.assert_shape(outputs, inputs.shape)
        return outputs, {"k": tuple(keys), "v": tuple(values), "mask": key_mask}


# ----------------------------------------------------------------------------- functional wrappers

def _as_model(model: Transformer | TransformerConfig) -> Transformer:
    return model if isinstance(model, Transformer) else Transformer(model)


def _as_variables(params) -> dict:
    return params if isinstance(params, Mapping) and set(params) == {"params"} else {"params": params}


def prefill(model: Transformer | TransformerConfig, params, inputs: jax.Array, mask: jax.Array | None = None,
            max_len: int | None = None) -> tuple[jax.Array, Cache]:
    """`Transformer.prefill` as a pure function of (params, inputs, mask); params = the "params" collection
    (or the full variables dict)."""
    return _as_model(model).apply(_as_variables(params), inputs, mask, max_len, method=Transformer.prefill)


def decode_step(model: Transformer | TransformerConfig, params, inputs: jax.Array, cache: Cache, position,
                mask: jax.Array | None = None) -> tuple[jax.Array, Cache]:
    """`Transformer.decode_step` as a pure function of (params, inputs, cache, position, mask)."""
    return _as_model(model).apply(_as_variables(params), inputs, cache, position, mask,
                                  method=Transformer.decode_step)


def count_params(params) -> int:
    """Total number of parameter scalars in a pytree."""
    return sum(int(leaf.size) for leaf in jax.tree_util.tree_leaves(params))
