"""Codes for sentences: a text-to-code model bound to its parameters (`CodeSampler`).

H1 runs once over [text, length, PE1] (`models.text2code.condition`); H2 then runs position by position with an
explicit KV cache inside one jitted `lax.scan`: step 0 feeds the start vector, step t > 0 the codes drawn at
t - 1. Each book's code is drawn independently from its logits (`choose_codes`: greedy, or temperature, top-k,
top-p and a categorical draw) with the key fold_in(rng, t), so the result is a deterministic function of rng.
The jitted computation takes the (hashable) `Text2CodeConfig`, the `SamplingConfig` and the number of steps
as static arguments: batches of new lengths in the same bucket of 8 code steps reuse the compilation.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import chex
import jax
import jax.numpy as jnp
import numpy as np

from t2lm_jax.errors import T2LMError
from t2lm_jax.models.text2code import Text2CodeConfig, condition, h2_step, init_h2_cache
from t2lm_jax.programs import call
from t2lm_jax.text.features import TextFeatures

_BUCKET = 8  # code-step buckets: max(lengths) rounded up to a multiple of this, capped at max_code_len
_H1_ROWS = 128  # larger batches run H1 in blocks of this many sentences (its activations' memory)


@dataclasses.dataclass(frozen=True)
class SamplingConfig:
    """How codes are drawn from the per-book logits (frozen, hashable: a static jit argument).

    method: "greedy" (argmax; temperature / top_k / top_p ignored) or "sample" (categorical draw).
    temperature: logits are divided by it before filtering (> 0). top_k: keep the k largest logits per book
    (0 = off). top_p: nucleus filter, keep the smallest set of largest-probability codes whose cumulative
    probability is >= top_p, at least one (1.0 = off). Order: temperature, top-k, top-p, draw.
    """

    method: str = "sample"
    temperature: float = 1.0
    top_k: int = 0
    top_p: float = 1.0

    def __post_init__(self):
        if self.method not in ("greedy", "sample"):
            raise T2LMError(f"sampling config: method must be 'greedy' or 'sample', got {self.method!r}")
        if not isinstance(self.temperature, (int, float)) or not self.temperature > 0:
            raise T2LMError(f"sampling config: temperature must be > 0, got {self.temperature!r}")
        if not isinstance(self.top_k, (int, np.integer)) or isinstance(self.top_k, bool) or self.top_k < 0:
            raise T2LMError(f"sampling config: top_k must be a non-negative integer, got {self.top_k!r}")
        if not isinstance(self.top_p, (int, float)) or not 0.0 < self.top_p <= 1.0:
            raise T2LMError(f"sampling config: top_p must be in (0, 1], got {self.top_p!r}")


def top_k_filter(logits: jax.Array, k: int) -> jax.Array:
    """Logits [..., C] with all but the k largest entries of the last axis set to -inf (entries tied with the
    k-th largest are kept too). k = 0 or k >= C returns the logits unchanged."""
    size = logits.shape[-1]
    if k <= 0 or k >= size:
        return logits
    kth = jax.lax.top_k(logits, k)[0][..., -1:]
    return jnp.where(logits >= kth, logits, -jnp.inf)


def top_p_filter(logits: jax.Array, p: float) -> jax.Array:
    """Nucleus filter on logits [..., C]: keeps the smallest set of largest-probability entries whose
    cumulative softmax probability is >= p (always at least the largest; entries tied with the smallest kept
    logit are kept too); the rest become -inf. p >= 1 returns the logits unchanged."""
    if p >= 1.0:
        return logits
    order = jnp.argsort(-logits, axis=-1)
    sorted_logits = jnp.take_along_axis(logits, order, axis=-1)
    probs = jax.nn.softmax(sorted_logits, axis=-1)
    before = jnp.cumsum(probs, axis=-1) - probs  # probability mass strictly before each sorted entry
    keep_sorted = before < p
    keep_sorted = keep_sorted.at[..., 0].set(True)
    threshold = jnp.min(jnp.where(keep_sorted, sorted_logits, jnp.inf), axis=-1, keepdims=True)
    return jnp.where(logits >= threshold, logits, -jnp.inf)


def choose_codes(logits: jax.Array, rng: jax.Array, sampling: SamplingConfig) -> jax.Array:
    """Codes int32 [...] from logits [..., C]: argmax (greedy) or one independent categorical draw per row
    after temperature, top-k and top-p."""
    if sampling.method == "greedy":
        return jnp.argmax(logits, axis=-1).astype(jnp.int32)
    scaled = logits.astype(jnp.float32) / sampling.temperature
    scaled = top_p_filter(top_k_filter(scaled, sampling.top_k), sampling.top_p)
    return jax.random.categorical(rng, scaled, axis=-1).astype(jnp.int32)


def code_bucket(cfg: Text2CodeConfig, max_length: int) -> int:
    """Number of code steps T the sampler runs for a batch whose longest sentence has max_length steps:
    max_length rounded up to a multiple of 8, capped at cfg.max_code_len."""
    return min(-(-int(max_length) // _BUCKET) * _BUCKET, cfg.max_code_len)


def _conditioned(cfg: Text2CodeConfig, params, text, lengths: jax.Array, num_steps: int):
    """H1's (cond [B, T, W], mask [B, T]) of `condition`, run over blocks of `_H1_ROWS` sentences (`lax.map`)
    when the batch is larger: H1's activations (B x (P + T) rows of the MLP's inner width) then take the memory
    of one block instead of the whole batch. At the bundled model's and the paper's sizes each sentence's rows
    are bit for bit those of one pass (tests/test_sampler.py); XLA may round tiny widths differently (<= 1e-6)."""
    batch = lengths.shape[0]
    if batch <= _H1_ROWS:
        return condition(cfg, params, text, lengths, num_steps)
    blocks = -(-batch // _H1_ROWS)
    rows = jnp.minimum(jnp.arange(blocks * _H1_ROWS), batch - 1)  # the last block padded with the last sentence
    blocked = lambda array: array[rows].reshape(blocks, _H1_ROWS, *array.shape[1:])
    cond, mask = jax.lax.map(lambda part: condition(cfg, params, part[0], part[1], num_steps),
                             (jax.tree_util.tree_map(blocked, text), blocked(lengths)))
    unblocked = lambda array: array.reshape(blocks * _H1_ROWS, *array.shape[2:])[:batch]
    return unblocked(cond), unblocked(mask)


def _h2_scan(cfg: Text2CodeConfig, params, cond: jax.Array, mask: jax.Array, step_fn, forced=None):
    """Runs H2 over positions 0..T-1 in `lax.scan` with a KV cache of T slots.

    step_fn(t, logits [B, K, C], mask_t [B], forced_t) -> (codes_t [B, K] fed as the next step's previous
    codes, per-step output). forced: optional [T, B, K] scanned alongside. Returns the stacked outputs
    (time-major)."""
    batch, num_steps, _ = cond.shape
    cache = init_h2_cache(cfg, batch, num_steps)
    prev = jnp.zeros((batch, cfg.num_books), jnp.int32)  # ignored at position 0 (start vector)
    xs = (jnp.arange(num_steps, dtype=jnp.int32), jnp.swapaxes(cond, 0, 1), jnp.swapaxes(mask, 0, 1),
          forced)

    def body(carry, x):
        cache, prev = carry
        t, cond_t, mask_t, forced_t = x
        logits, cache = h2_step(cfg, params, cond_t, prev, cache, t, mask_t)
        codes_t, out = step_fn(t, logits, mask_t, forced_t)
        prev = jnp.where(mask_t[:, None], codes_t, 0)  # like the full model: padding steps feed zeros
        return (cache, prev), out

    _, outputs = jax.lax.scan(body, (cache, prev), xs)
    return outputs


def _teacher_forced_logits_impl(cfg: Text2CodeConfig, params, text, lengths: jax.Array,
                                codes_in: jax.Array) -> jax.Array:
    """Teacher-forced logits [B, T, K, C] of codes_in [B, T, K] computed the sampler's way (H1 once, cached H2
    steps in `lax.scan`); equals `Text2Code.apply(..., codes_in, deterministic=True)` on real steps."""
    num_steps = codes_in.shape[1]
    cond, mask = _conditioned(cfg, params, text, lengths, num_steps)
    forced = jnp.swapaxes(jnp.asarray(codes_in, jnp.int32), 0, 1)

    def step_fn(t, logits, mask_t, forced_t):
        return forced_t, logits

    logits = _h2_scan(cfg, params, cond, mask, step_fn, forced)
    return jnp.swapaxes(logits, 0, 1)


def _sample_impl(cfg: Text2CodeConfig, params, text, lengths, rng, sampling: SamplingConfig,
                 num_steps: int) -> jax.Array:
    """Codes int32 [B, num_steps, K]; steps t >= lengths[b] are 0."""
    cond, mask = _conditioned(cfg, params, text, lengths, num_steps)

    def step_fn(t, logits, mask_t, forced_t):
        codes_t = choose_codes(logits, jax.random.fold_in(rng, t), sampling)
        codes_t = jnp.where(mask_t[:, None], codes_t, 0)
        return codes_t, codes_t

    codes = _h2_scan(cfg, params, cond, mask, step_fn)
    return jnp.swapaxes(codes, 0, 1)


_teacher_forced_logits = jax.jit(_teacher_forced_logits_impl, static_argnums=0)
_sample = jax.jit(_sample_impl, static_argnums=(0, 5, 6))


@dataclasses.dataclass(frozen=True, eq=False)
class CodeSampler:
    """A text-to-code model with its parameters: `config` (`Text2CodeConfig`) and `params` (the params
    pytree of `Text2Code`, no "params" wrapper)."""

    config: Text2CodeConfig
    params: Any

    def _text(self, text, batch: int) -> TextFeatures:
        """text (embeddings [B, text_dim] or `TextFeatures` with the token states of a model with
        text_tokens > 0) as device `TextFeatures` of the shapes this model takes."""
        cfg = self.config
        text = text if isinstance(text, TextFeatures) else TextFeatures(text)
        chex.assert_shape(text.embedding, (batch, cfg.text_dim))
        if not cfg.text_tokens:
            return TextFeatures(jnp.asarray(text.embedding, jnp.float32))
        assert text.tokens is not None, "this model attends to token states (TextFeatures.tokens)"
        chex.assert_shape(text.tokens, (batch, cfg.text_tokens, cfg.token_width))
        chex.assert_shape(text.token_mask, (batch, cfg.text_tokens))
        return TextFeatures(jnp.asarray(text.embedding, jnp.float32), jnp.asarray(text.tokens, jnp.float32),
                            jnp.asarray(text.token_mask, bool))

    @staticmethod
    def _lengths(lengths, max_code_len: int) -> np.ndarray:
        lengths = np.asarray(lengths)
        assert lengths.ndim == 1 and lengths.size and np.issubdtype(lengths.dtype, np.integer), lengths
        assert 1 <= lengths.min() and lengths.max() <= max_code_len, (lengths.tolist(), max_code_len)
        return lengths

    def sample(self, text, steps, rng: jax.Array, sampling: SamplingConfig = SamplingConfig(),
               num_steps: int | None = None) -> jax.Array:
        """Codes int32 [B, T, K] for text (embeddings [B, text_dim] or `TextFeatures`) and steps [B] (code
        steps Tz_i, concrete ints in 1..max_code_len); steps t >= Tz_i are 0. T = num_steps, default
        `code_bucket(config, max(steps))`. One jitted computation per (config, sampling, T)."""
        cfg = self.config
        steps = self._lengths(steps, cfg.max_code_len)
        if num_steps is None:
            num_steps = code_bucket(cfg, steps.max())
        assert steps.max() <= num_steps <= cfg.max_code_len, (num_steps, steps.max(), cfg.max_code_len)
        return call("sampler.sample", _sample, (cfg, self.params, self._text(text, len(steps)),
                                                jnp.asarray(steps, jnp.int32), rng, sampling, int(num_steps)),
                    static_argnums=(0, 5, 6))

    def teacher_forced_logits(self, text, steps, codes_in: jax.Array) -> jax.Array:
        """Logits [B, T, K, C] of codes_in [B, T, K] through the sampler's cached scan (for checks against
        the full-sequence model)."""
        steps = self._lengths(steps, self.config.max_code_len)
        return call("sampler.teacher_forced_logits", _teacher_forced_logits,
                    (self.config, self.params, self._text(text, len(steps)), jnp.asarray(steps, jnp.int32),
                     codes_in), static_argnums=(0,))
