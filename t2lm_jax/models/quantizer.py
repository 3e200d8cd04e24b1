"""Product quantizer of the T2LM VQ-VAE, as pure functions over explicit pytrees.

A latent ``z[..., d]`` is split into ``K`` chunks of ``d / K`` dims; chunk ``k`` is replaced by its nearest
entry (squared Euclidean distance) in codebook ``k`` of ``C`` entries. The paper uses K=2, C=256, d=512;
T2M-GPT's single codebook is K=1, C=512, d=512.

Training signal (paper): ``L = L_recon + ||sg[z] - ẑ||² + β||z - sg[ẑ]||²`` with the straight-through
estimator ``z_q = z + sg[ẑ - z]``. With ``ema=True`` (T2M-GPT's QuantizeEMAReset scheme) the codebooks are not
parameters: they follow exponential moving averages of assignment counts and sums (``ema_update``), unused
entries are reset to random encoder outputs of the batch, and only the commitment term is a loss.

Shapes: ``codebooks[K, C, d/K]``, ``codes[..., K]`` int32, EMA state
``{"codebooks": [K, C, d/K], "cluster_size": [K, C], "embed_sum": [K, C, d/K], "initialised": bool[]}``.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import chex
import jax
import jax.numpy as jnp

from t2lm_jax.models.config_rules import assert_valid

__all__ = [
    "QuantizerConfig",
    "QuantizerOutput",
    "init_codebooks",
    "init_ema_state",
    "ema_state_from_batch",
    "maybe_init_from_batch",
    "quantize",
    "latents_to_codes",
    "codes_to_latents",
    "ema_update",
    "code_histogram",
    "usage_fraction",
    "perplexity",
]


@dataclasses.dataclass(frozen=True)
class QuantizerConfig:
    """Product-quantizer hyper-parameters (frozen, hashable: usable as a jit static argument).

    num_books: K, the number of chunks / codebooks (paper 2).
    codebook_size: C, entries per codebook (paper 256).
    code_dim: d, the latent width; must be divisible by K (chunk width d / K).
    beta: commitment weight β (T2M-GPT 0.02).
    ema: codebooks follow EMA statistics (``ema_update``) instead of gradients; the codebook loss is then
        left out of ``QuantizerOutput.loss``. Default False: the paper's loss, codebook term included;
        T2M-GPT's QuantizeEMAReset corresponds to True.
    ema_decay: EMA decay μ of counts and sums.
    dead_code_threshold: entries whose EMA count is below it are reset to random batch chunks (T2M-GPT
        resets entries with count < 1.0); 0 disables resets.
    init_from_batch: ``maybe_init_from_batch`` replaces an uninitialised state's codebooks by random chunks
        of the first batch (T2M-GPT's first-forward initialisation).
    eps: Laplace-smoothing constant of the EMA normalisation.
    """

    num_books: int = 2
    codebook_size: int = 256
    code_dim: int = 512
    beta: float = 0.02
    ema: bool = False
    ema_decay: float = 0.99
    dead_code_threshold: float = 1.0
    init_from_batch: bool = True
    eps: float = 1e-5

    def __post_init__(self):  # values from a user are refused by models.configs.fields_from_mapping
        assert_valid(self)

    @property
    def chunk_dim(self) -> int:
        """Width d / K of one chunk."""
        return self.code_dim // self.num_books


class QuantizerOutput(NamedTuple):
    """Result of ``quantize``.

    z_q: straight-through latents ``z + sg[ẑ - z]`` [..., d] (value ẑ, gradient identity w.r.t. z).
    codes: int32 [..., K], entry index per book.
    codebook_loss: mean over valid steps and dims of (sg[z] - ẑ)² (gradient reaches codebooks only).
    commitment_loss: β times the mean of (z - sg[ẑ])² (gradient reaches z only).
    loss: commitment_loss, plus codebook_loss unless ``config.ema``.
    usage: [K] fraction of the C entries used at least once by the valid steps of this batch.
    perplexity: [K] exp(entropy) of this batch's code histogram per book.
    """

    z_q: jax.Array
    codes: jax.Array
    codebook_loss: jax.Array
    commitment_loss: jax.Array
    loss: jax.Array
    usage: jax.Array
    perplexity: jax.Array


# ----------------------------------------------------------------------------------------------------------
# Initialisation


def init_codebooks(rng: jax.Array, config: QuantizerConfig, dtype=jnp.float32) -> jax.Array:
    """Codebooks [K, C, d/K] drawn uniformly from [-1/C, 1/C] (the VQ-VAE embedding initialisation)."""
    bound = 1.0 / config.codebook_size
    shape = (config.num_books, config.codebook_size, config.chunk_dim)
    return jax.random.uniform(rng, shape, dtype, minval=-bound, maxval=bound)


def init_ema_state(codebooks: jax.Array, initialised: bool = False) -> dict:
    """EMA state around given codebooks: counts of one per entry, sums equal to the entries.

    ``initialised=False`` lets ``maybe_init_from_batch`` replace the codebooks by batch chunks once.
    """
    chex.assert_rank(codebooks, 3)
    num_books, codebook_size, _ = codebooks.shape
    return {
        "codebooks": codebooks,
        "cluster_size": jnp.ones((num_books, codebook_size), codebooks.dtype),
        "embed_sum": codebooks,
        "initialised": jnp.asarray(initialised, jnp.bool_),
    }


def _flatten(z: jax.Array, config: QuantizerConfig, mask: jax.Array | None):
    """z [..., d] -> chunks [N, K, d/K] and weights [N] (1 for valid steps, 0 for padding)."""
    chex.assert_axis_dimension(z, -1, config.code_dim)
    lead = z.shape[:-1]
    chunks = z.reshape((-1, config.num_books, config.chunk_dim))
    if mask is None:
        weights = jnp.ones(chunks.shape[:1], jnp.float32)
    else:
        chex.assert_shape(mask, lead)
        weights = mask.reshape(-1).astype(jnp.float32)
    return chunks, weights


def _sample_rows(rng, rows, weights, num, noise_scale=0.0):
    """``num`` rows drawn without replacement from the rows with weight > 0, cycled if there are fewer.

    rows [N, w], weights [N] -> ([num, w], indices [num]). Cycled repeats get Gaussian noise of std
    ``noise_scale`` (T2M-GPT perturbs tiled copies so they do not tie). Returns rows[0] if none is valid.
    """
    perm_rng, noise_rng = jax.random.split(rng)
    valid = weights > 0
    keys = jnp.where(valid, jax.random.uniform(perm_rng, weights.shape), 2.0)
    order = jnp.argsort(keys)  # valid rows first, in random order
    n_valid = jnp.maximum(jnp.sum(valid), 1)
    slot = jnp.arange(num)
    indices = order[slot % n_valid]
    picked = rows[indices]
    if noise_scale:
        repeat = (slot >= n_valid)[:, None]
        noise = noise_scale * jax.random.normal(noise_rng, picked.shape, picked.dtype)
        picked = jnp.where(repeat, picked + noise, picked)
    return picked, indices


def ema_state_from_batch(
    z: jax.Array, config: QuantizerConfig, rng: jax.Array, mask: jax.Array | None = None
) -> dict:
    """EMA state whose codebook k holds C random valid chunks k of the batch z [..., d] (T2M-GPT's init).

    Each book draws its own rows; if the batch has fewer than C valid steps the rows repeat with noise of
    std 0.01 / sqrt(d/K). Counts start at one, sums at the entries, ``initialised`` is True.
    """
    chunks, weights = _flatten(z, config, mask)
    rngs = jax.random.split(rng, config.num_books)
    noise_scale = 0.01 / config.chunk_dim**0.5
    books = [
        _sample_rows(rngs[k], chunks[:, k], weights, config.codebook_size, noise_scale)[0]
        for k in range(config.num_books)
    ]
    return init_ema_state(jnp.stack(books).astype(z.dtype), initialised=True)


def maybe_init_from_batch(
    state: dict, z: jax.Array, config: QuantizerConfig, rng: jax.Array, mask: jax.Array | None = None
) -> dict:
    """``state`` if initialised (or ``config.init_from_batch`` is off), else ``ema_state_from_batch``.

    Jit-friendly (a select, no Python branch on the flag). Call it before ``quantize`` so the codes of the
    first step are computed with the initialised codebooks, as T2M-GPT does.
    """
    if not config.init_from_batch:
        return state
    fresh = ema_state_from_batch(z, config, rng, mask)
    flag = state["initialised"]
    return jax.tree_util.tree_map(lambda old, new: jnp.where(flag, old, new.astype(old.dtype)), state, fresh)


# ----------------------------------------------------------------------------------------------------------
# Metrics


def code_histogram(codes: jax.Array, codebook_size: int, mask: jax.Array | None = None) -> jax.Array:
    """Counts [K, C] of codes [..., K] over the steps with mask > 0 (all steps without a mask)."""
    num_books = codes.shape[-1]
    flat = codes.reshape((-1, num_books))
    if mask is None:
        weights = jnp.ones(flat.shape[:1], jnp.float32)
    else:
        chex.assert_shape(mask, codes.shape[:-1])
        weights = mask.reshape(-1).astype(jnp.float32)
    one_hot = jax.nn.one_hot(flat, codebook_size, dtype=jnp.float32)  # [N, K, C]
    return jnp.einsum("nkc,n->kc", one_hot, weights)


def usage_fraction(counts: jax.Array, threshold: float = 0.0) -> jax.Array:
    """Fraction of entries per book whose count exceeds ``threshold`` (counts [K, C] -> [K]).

    With the default 0 this is "used at least once" for a batch histogram.
    """
    return jnp.mean((counts > threshold).astype(jnp.float32), axis=-1)


def perplexity(counts: jax.Array) -> jax.Array:
    """exp(entropy) of each book's normalised histogram (counts [K, C] -> [K]); 0·log 0 = 0; 1 if empty."""
    counts = counts.astype(jnp.float32)
    total = jnp.sum(counts, axis=-1, keepdims=True)
    probs = counts / jnp.maximum(total, 1e-12)
    plogp = jnp.where(probs > 0, probs * jnp.log(jnp.where(probs > 0, probs, 1.0)), 0.0)
    return jnp.exp(-jnp.sum(plogp, axis=-1))


# ----------------------------------------------------------------------------------------------------------
# Quantisation


def _nearest(chunks: jax.Array, codebooks: jax.Array) -> jax.Array:
    """Argmin over entries of ||chunk_k - e_kc||², chunks [N, K, w], codebooks [K, C, w] -> int32 [N, K]."""
    chunks32 = chunks.astype(jnp.float32)
    books32 = codebooks.astype(jnp.float32)
    cross = jnp.einsum("nkw,kcw->nkc", chunks32, books32, precision=jax.lax.Precision.HIGHEST)
    # ||z||² is constant per row and does not change the argmin; kept so the values are distances.
    distances = (
        jnp.sum(chunks32**2, axis=-1)[..., None] - 2.0 * cross + jnp.sum(books32**2, axis=-1)[None]
    )
    return jnp.argmin(distances, axis=-1).astype(jnp.int32)


def latents_to_codes(z: jax.Array, codebooks: jax.Array) -> jax.Array:
    """Codes int32 [..., K] of latents z [..., d]: per book, the nearest entry to chunk k."""
    chex.assert_rank(codebooks, 3)
    num_books, _, chunk_dim = codebooks.shape
    chex.assert_axis_dimension(z, -1, num_books * chunk_dim)
    chunks = z.reshape((-1, num_books, chunk_dim))
    return _nearest(chunks, codebooks).reshape(z.shape[:-1] + (num_books,))


def codes_to_latents(codes: jax.Array, codebooks: jax.Array) -> jax.Array:
    """Latents ẑ [..., d] of codes [..., K]: entry codes[..., k] of book k, chunks concatenated (decode path)."""
    chex.assert_rank(codebooks, 3)
    num_books, _, chunk_dim = codebooks.shape
    chex.assert_axis_dimension(codes, -1, num_books)
    entries = codebooks[jnp.arange(num_books), codes]  # [..., K, w]
    return entries.reshape(codes.shape[:-1] + (num_books * chunk_dim,))


def _masked_mean_sq(diff: jax.Array, mask: jax.Array | None) -> jax.Array:
    """Mean of diff² over valid steps and all dims (diff [..., d], mask [...])."""
    sq = jnp.square(diff.astype(jnp.float32))
    if mask is None:
        return jnp.mean(sq)
    weights = mask.astype(jnp.float32)
    denominator = jnp.maximum(jnp.sum(weights) * diff.shape[-1], 1.0)
    return jnp.sum(sq * weights[..., None]) / denominator


def quantize(
    z: jax.Array,
    codebooks: jax.Array,
    config: QuantizerConfig | None = None,
    mask: jax.Array | None = None,
) -> QuantizerOutput:
    """Product-quantize z [..., d] with codebooks [K, C, d/K]; see ``QuantizerOutput``.

    ``config`` supplies β and the EMA switch (defaults: ``QuantizerConfig()`` adapted to the codebooks'
    shape). ``mask`` [...] marks valid steps; padded steps (0) still get codes and z_q but are left out of
    the losses and the usage/perplexity statistics.
    """
    chex.assert_rank(codebooks, 3)
    num_books, codebook_size, chunk_dim = codebooks.shape
    if config is None:
        config = QuantizerConfig(
            num_books=num_books, codebook_size=codebook_size, code_dim=num_books * chunk_dim
        )
    chex.assert_shape(codebooks, (config.num_books, config.codebook_size, config.chunk_dim))
    chex.assert_axis_dimension(z, -1, config.code_dim)
    if mask is not None:
        chex.assert_shape(mask, z.shape[:-1])

    codes = latents_to_codes(z, codebooks)
    z_hat = codes_to_latents(codes, codebooks).astype(z.dtype)
    z_q = z + jax.lax.stop_gradient(z_hat - z)

    codebook_loss = _masked_mean_sq(jax.lax.stop_gradient(z) - z_hat, mask)
    commitment_loss = config.beta * _masked_mean_sq(z - jax.lax.stop_gradient(z_hat), mask)
    loss = commitment_loss if config.ema else commitment_loss + codebook_loss

    counts = code_histogram(codes, config.codebook_size, mask)
    return QuantizerOutput(
        z_q=z_q,
        codes=codes,
        codebook_loss=codebook_loss,
        commitment_loss=commitment_loss,
        loss=loss,
        usage=usage_fraction(counts),
        perplexity=perplexity(counts),
    )


# ----------------------------------------------------------------------------------------------------------
# EMA codebook update with dead-code reset


def ema_update(
    state: dict,
    z: jax.Array,
    codes: jax.Array,
    config: QuantizerConfig,
    rng: jax.Array,
    mask: jax.Array | None = None,
    reset_indices: jax.Array | None = None,
) -> tuple[dict, dict]:
    """One EMA step of the codebooks from latents z [..., d] and their codes [..., K] -> (new_state, metrics).

    Per book k, with n_kc the (masked) count of code c and s_kc the sum of the chunks assigned to it:
      cluster_size ← μ·cluster_size + (1-μ)·n,   embed_sum ← μ·embed_sum + (1-μ)·s,
      smoothed = (cluster_size + eps) / (Σ_c cluster_size + C·eps) · Σ_c cluster_size   (Laplace),
      codebook = embed_sum / smoothed.
    Entries with cluster_size < ``dead_code_threshold`` afterwards are reset to a random valid chunk k of
    the batch (drawn with ``rng`` without replacement, cycled if the batch is small; no reset if the batch
    has no valid step): codebook and embed_sum become that chunk and cluster_size becomes 1 (so
    codebook = embed_sum / cluster_size holds for the reset entry; it is reset again while unused).

    ``reset_indices`` int [K, C] (a test hook) picks the replacement rows of the flattened batch instead of
    ``rng``. Metrics: ``resets`` [K] and ``resets_total``; ``ema_usage`` [K] (fraction of entries with
    updated count >= threshold) and ``ema_perplexity`` [K] of the updated counts, both before resets.
    The ``initialised`` flag is carried over unchanged.
    """
    assert config.ema, "ema_update needs a quantizer config with ema=True (got ema=False)"
    chunks, weights = _flatten(z, config, mask)
    chex.assert_shape(codes, z.shape[:-1] + (config.num_books,))
    chex.assert_shape(state["cluster_size"], (config.num_books, config.codebook_size))
    chex.assert_shape(state["codebooks"], (config.num_books, config.codebook_size, config.chunk_dim))
    chex.assert_equal_shape([state["codebooks"], state["embed_sum"]])

    flat_codes = codes.reshape((-1, config.num_books))
    chunks32 = chunks.astype(jnp.float32)
    one_hot = jax.nn.one_hot(flat_codes, config.codebook_size, dtype=jnp.float32) * weights[:, None, None]
    batch_counts = jnp.sum(one_hot, axis=0)  # [K, C]
    batch_sums = jnp.einsum("nkc,nkw->kcw", one_hot, chunks32, precision=jax.lax.Precision.HIGHEST)

    decay = config.ema_decay
    cluster_size = decay * state["cluster_size"].astype(jnp.float32) + (1.0 - decay) * batch_counts
    embed_sum = decay * state["embed_sum"].astype(jnp.float32) + (1.0 - decay) * batch_sums
    total = jnp.sum(cluster_size, axis=-1, keepdims=True)
    smoothed = (cluster_size + config.eps) / (total + config.codebook_size * config.eps) * total
    codebooks = embed_sum / smoothed[..., None]

    metrics = {
        "ema_usage": jnp.mean((cluster_size >= config.dead_code_threshold).astype(jnp.float32), axis=-1),
        "ema_perplexity": perplexity(cluster_size),
    }

    n_valid = jnp.sum(weights > 0)
    if config.dead_code_threshold > 0:
        if reset_indices is None:
            rngs = jax.random.split(rng, config.num_books)
            replacements = jnp.stack(
                [
                    _sample_rows(rngs[k], chunks32[:, k], weights, config.codebook_size)[0]
                    for k in range(config.num_books)
                ]
            )  # [K, C, w]
        else:
            chex.assert_shape(reset_indices, (config.num_books, config.codebook_size))
            replacements = chunks32[reset_indices, jnp.arange(config.num_books)[:, None]]
        dead = (cluster_size < config.dead_code_threshold) & (n_valid > 0)  # [K, C]
        codebooks = jnp.where(dead[..., None], replacements, codebooks)
        embed_sum = jnp.where(dead[..., None], replacements, embed_sum)
        cluster_size = jnp.where(dead, 1.0, cluster_size)
        resets = jnp.sum(dead, axis=-1).astype(jnp.int32)
    else:
        resets = jnp.zeros((config.num_books,), jnp.int32)
    metrics["resets"] = resets
    metrics["resets_total"] = jnp.sum(resets)

    dtype = state["codebooks"].dtype
    new_state = {
        "codebooks": codebooks.astype(dtype),
        "cluster_size": cluster_size.astype(state["cluster_size"].dtype),
        "embed_sum": embed_sum.astype(state["embed_sum"].dtype),
        "initialised": jnp.asarray(state["initialised"], jnp.bool_),
    }
    return new_state, metrics
