"""Learned transition latents (the T2LM "transition vectors" ablation).

A VQ-VAE with n > 0 transition latents owns n learned vectors `transition` [n, d] (one parameter array shared
by every sequence). Training: with probability `prob` per sequence, a span of n consecutive quantized latents
z_q (after the straight-through estimator) at a uniformly random start is replaced by the n vectors, so the
decoder learns to decode across them (`substitute_transitions`). Long-term decoding: the n vectors are
inserted between consecutive sentences' quantized latents, z_q_1, T, z_q_2, T, ..., z_q_S, and the whole
sequence is decoded once (`insert_transitions`; `t2lm_jax.decode`, method "transition").

The paper reports this variant (n = 2, 4, 6) as worse than plain concatenation; it is here as an ablation.
"""

from __future__ import annotations

from typing import Sequence

import chex
import jax
import jax.numpy as jnp

# Standard deviation of the initial transition vectors: small, so that at the start of training a transition
# span looks to the decoder like the near-zero latents it already meets in its zero padding at sequence ends.
TRANSITION_INIT_STD = 0.02


def init_transition(rng: jax.Array, num_latents: int, code_dim: int, dtype=jnp.float32) -> jax.Array:
    """Fresh transition vectors [num_latents, code_dim] ~ N(0, TRANSITION_INIT_STD²)."""
    return TRANSITION_INIT_STD * jax.random.normal(rng, (num_latents, code_dim), dtype)


def transition_draws(rng: jax.Array, batch: int, code_length: int, num_latents: int,
                     prob: float | jax.Array) -> tuple[jax.Array, jax.Array]:
    """The random choices of `substitute_transitions`: (apply bool [B], start int32 [B]).

    `apply_rng, start_rng = jax.random.split(rng)`; apply = uniform(apply_rng, [B]) < prob (so prob 0 never
    and prob 1 always applies); start = randint(start_rng, [B], 0, Tz - n + 1), uniform over [0, Tz - n].
    Requires Tz >= n.
    """
    apply_rng, start_rng = jax.random.split(rng)
    apply = jax.random.uniform(apply_rng, (batch,)) < prob
    start = jax.random.randint(start_rng, (batch,), 0, code_length - num_latents + 1, dtype=jnp.int32)
    return apply, start


def substitute_transitions(z_q: jax.Array, transition: jax.Array, rng: jax.Array,
                           prob: float | jax.Array) -> tuple[jax.Array, jax.Array]:
    """Random substitution of n consecutive latents by the transition vectors.

    z_q [B, Tz, d] (quantized latents), transition [n, d] → (z_q' [B, Tz, d], mask bool [B, Tz]). Each sequence
    independently, with probability `prob`, gets z_q'[b, s + j] = transition[j] for j < n at a uniformly random
    start s in [0, Tz - n] (draws: `transition_draws`); mask marks the replaced steps. Elsewhere z_q' = z_q
    exactly (gradients reach z_q there and `transition` inside the spans). When Tz < n no sequence fits a span:
    z_q comes back unchanged with an all-False mask. n = 0 is the identity.
    """
    chex.assert_rank(z_q, 3)
    chex.assert_rank(transition, 2)
    batch, code_length, code_dim = z_q.shape
    num_latents = transition.shape[0]
    chex.assert_axis_dimension(transition, 1, code_dim)
    if num_latents == 0 or code_length < num_latents:
        return z_q, jnp.zeros((batch, code_length), bool)
    apply, start = transition_draws(rng, batch, code_length, num_latents, prob)
    offset = jnp.arange(code_length, dtype=jnp.int32)[None, :] - start[:, None]  # [B, Tz]
    mask = apply[:, None] & (offset >= 0) & (offset < num_latents)
    rows = transition.astype(z_q.dtype)[jnp.clip(offset, 0, num_latents - 1)]  # [B, Tz, d]
    substituted = jnp.where(mask[..., None], rows, z_q)
    chex.assert_shape(substituted, (batch, code_length, code_dim))
    chex.assert_shape(mask, (batch, code_length))
    return substituted, mask


def insert_transitions(latent_segments: Sequence[jax.Array], transition: jax.Array) -> jax.Array:
    """z_1, T, z_2, T, ..., z_S: segments [Tz_i, d] joined with the transition vectors [n, d] between them.

    Returns [sum_i Tz_i + (S-1)*n, d]; one segment comes back as it is.
    """
    chex.assert_rank(transition, 2)
    assert latent_segments, "insert_transitions: need at least one latent segment"
    pieces = []
    for index, latents in enumerate(latent_segments):
        chex.assert_rank(latents, 2)
        chex.assert_axis_dimension(latents, 1, transition.shape[1])
        if index:
            pieces.append(transition.astype(latents.dtype))
        pieces.append(latents)
    return jnp.concatenate(pieces, axis=0)
