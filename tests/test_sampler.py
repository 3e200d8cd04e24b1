"""Tests of the code sampler (`t2lm_jax.sampler.CodeSampler`): cached scan vs full recomputation, greedy vs
a reference loop, determinism, top-k / top-p filters vs numpy, padding and batch independence, one
compilation per step bucket."""

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from t2lm_jax.configs import t2m as t2m_configs
from t2lm_jax.models.text2code import Text2Code, init_text2code, step_mask, text2code_config
from t2lm_jax import sampler as sampler_module
from t2lm_jax.sampler import CodeSampler, SamplingConfig, code_bucket, top_k_filter, top_p_filter

CFG = text2code_config(t2m_configs.get_config("tiny").model, text_dim=24, num_books=2, codebook_size=16,
                       max_code_len=12)
GREEDY = SamplingConfig(method="greedy")


@pytest.fixture(scope="module")
def params():
    """Random N(0, 0.2) parameters so that logits are far from flat."""
    variables = init_text2code(CFG, jax.random.PRNGKey(0))
    leaves, treedef = jax.tree_util.tree_flatten(variables)
    keys = jax.random.split(jax.random.PRNGKey(1), len(leaves))
    leaves = [0.2 * jax.random.normal(k, x.shape, x.dtype) for k, x in zip(keys, leaves)]
    return jax.tree_util.tree_unflatten(treedef, leaves)


def _text(batch, seed=2):
    return jax.random.normal(jax.random.PRNGKey(seed), (batch, CFG.text_dim))


@jax.jit
def _full_logits(params, text_emb, lengths, codes):
    return Text2Code(CFG).apply(params, text_emb, lengths, codes, deterministic=True)


def _reference_greedy(params, text_emb, lengths, num_steps):
    """Greedy decode that recomputes the full teacher-forced model at every step."""
    batch = text_emb.shape[0]
    codes = np.zeros((batch, num_steps, CFG.num_books), np.int32)
    for t in range(num_steps):
        logits = _full_logits(params, text_emb, jnp.asarray(lengths), jnp.asarray(codes))
        codes[:, t] = np.asarray(jnp.argmax(logits[:, t], axis=-1))
    mask = np.asarray(step_mask(jnp.asarray(lengths), num_steps))
    return np.where(mask[..., None], codes, 0)


def test_scan_logits_match_full_model(params):
    lengths = np.array([12, 5, 9], np.int32)
    codes = jax.random.randint(jax.random.PRNGKey(3), (3, 12, CFG.num_books), 0, CFG.codebook_size)
    mask = np.asarray(step_mask(jnp.asarray(lengths), 12))
    scan = np.asarray(CodeSampler(CFG, params).teacher_forced_logits(_text(3), lengths, codes))
    full = np.asarray(_full_logits(params, _text(3), jnp.asarray(lengths), codes))
    assert np.abs(full).max() > 1.0  # logits are not flat
    np.testing.assert_allclose(scan[mask], full[mask], atol=1e-5, rtol=1e-5)


def test_greedy_matches_reference_loop(params):
    lengths = np.array([7, 3, 8, 1], np.int32)
    text_emb = _text(4)
    codes = np.asarray(CodeSampler(CFG, params).sample(text_emb, lengths, jax.random.PRNGKey(0), GREEDY))
    assert codes.shape == (4, code_bucket(CFG, 8), CFG.num_books) and codes.dtype == np.int32
    np.testing.assert_array_equal(codes, _reference_greedy(params, text_emb, lengths, codes.shape[1]))
    assert len(np.unique(codes[0, :7])) > 1


def test_rng_determinism(params):
    sampling = SamplingConfig(method="sample", temperature=1.0)
    lengths = np.array([12, 10], np.int32)
    a = CodeSampler(CFG, params).sample(_text(2), lengths, jax.random.PRNGKey(5), sampling)
    b = CodeSampler(CFG, params).sample(_text(2), lengths, jax.random.PRNGKey(5), sampling)
    c = CodeSampler(CFG, params).sample(_text(2), lengths, jax.random.PRNGKey(6), sampling)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(np.asarray(a), np.asarray(c))


def test_top_k_one_is_greedy(params):
    lengths = np.array([6, 8, 2], np.int32)
    greedy = CodeSampler(CFG, params).sample(_text(3), lengths, jax.random.PRNGKey(0), GREEDY)
    top1 = CodeSampler(CFG, params).sample(_text(3), lengths, jax.random.PRNGKey(9),
                        SamplingConfig(method="sample", temperature=2.0, top_k=1))
    np.testing.assert_array_equal(greedy, top1)


def _np_top_k(logits, k):
    out = np.full_like(logits, -np.inf)
    for idx in np.ndindex(logits.shape[:-1]):
        row = logits[idx]
        keep = np.argsort(-row)[:k]
        out[idx][keep] = row[keep]
    return out


def _np_top_p(logits, p):
    out = np.full_like(logits, -np.inf)
    for idx in np.ndindex(logits.shape[:-1]):
        row = logits[idx].astype(np.float64)
        order = np.argsort(-row)
        probs = np.exp(row[order] - row.max())
        probs /= probs.sum()
        cum = np.cumsum(probs)
        n = int(np.searchsorted(cum, p - 1e-12) + 1)  # smallest n with cum[n-1] >= p
        n = min(max(n, 1), len(row))
        keep = order[:n]
        out[idx][keep] = logits[idx][keep]
    return out


@pytest.mark.parametrize("k", [1, 3, 7, 16])
def test_top_k_filter_vs_numpy(k):
    logits = np.asarray(jax.random.normal(jax.random.PRNGKey(k), (3, 2, 16)), np.float32)
    np.testing.assert_array_equal(np.asarray(top_k_filter(jnp.asarray(logits), k)), _np_top_k(logits, k))


@pytest.mark.parametrize("p", [0.05, 0.3, 0.6, 0.9, 0.99])
def test_top_p_filter_vs_numpy(p):
    logits = 2.0 * np.asarray(jax.random.normal(jax.random.PRNGKey(int(p * 100)), (4, 2, 16)), np.float32)
    got = np.asarray(top_p_filter(jnp.asarray(logits), p))
    np.testing.assert_array_equal(got, _np_top_p(logits, p))
    assert np.all(np.isfinite(got).sum(-1) >= 1)
    np.testing.assert_array_equal(np.asarray(top_p_filter(jnp.asarray(logits), 1.0)), logits)


def test_padding_zero_and_batch_independence(params):
    text_emb = _text(3)
    lengths = np.array([4, 11, 2], np.int32)
    codes = np.asarray(CodeSampler(CFG, params).sample(text_emb, lengths, jax.random.PRNGKey(0), GREEDY))
    mask = np.asarray(step_mask(jnp.asarray(lengths), codes.shape[1]))
    assert np.all(codes[~mask] == 0)
    alone = np.asarray(CodeSampler(CFG, params).sample(text_emb[:1], lengths[:1], jax.random.PRNGKey(0), GREEDY))
    np.testing.assert_array_equal(codes[0, :4], alone[0, :4])
    other = np.array([4, 3, 5], np.int32)  # other samples' lengths change (and the bucket: 12 → 8)
    codes2 = np.asarray(CodeSampler(CFG, params).sample(text_emb, other, jax.random.PRNGKey(0), GREEDY))
    np.testing.assert_array_equal(codes[0, :4], codes2[0, :4])


def test_one_compilation_per_bucket(params, monkeypatch):
    """Batches of new lengths in one bucket of 8 steps reuse one compilation: the jitted sampler, re-jitted the
    way the module jits it around `chex.assert_max_traces(n=1)`, would raise on a second trace; a new bucket
    (12 steps) is a new trace (the negative control)."""
    monkeypatch.setattr(sampler_module, "_sample",
                        jax.jit(chex.assert_max_traces(sampler_module._sample_impl, n=1), static_argnums=(0, 5, 6)))
    sampling = SamplingConfig(method="sample", top_k=5, top_p=0.9)
    assert code_bucket(CFG, 3) == code_bucket(CFG, 7) == 8
    assert code_bucket(CFG, 9) == 12
    sampler = CodeSampler(CFG, params)
    for lengths in ([3, 5], [7, 2], [8, 8], [1, 6]):
        codes = sampler.sample(_text(2), np.array(lengths, np.int32), jax.random.PRNGKey(1), sampling)
        assert codes.shape == (2, 8, CFG.num_books)
    with pytest.raises(AssertionError):
        sampler.sample(_text(2), np.array([9, 2], np.int32), jax.random.PRNGKey(1), sampling)


def _h1_whole_and_blocked(cfg, params, text, lengths):
    from t2lm_jax.models.text2code import condition

    whole = jax.jit(lambda p, t, n: condition(cfg, p, t, n, cfg.max_code_len))(params, text, lengths)
    blocked = jax.jit(lambda p, t, n: sampler_module._conditioned(cfg, p, t, n, cfg.max_code_len))(
        params, text, lengths)
    return whole, blocked


def test_h1_in_blocks_equals_h1_over_the_whole_batch(params):
    """Batches larger than the sampler's H1 block run H1 block by block (the last block padded): cond and mask
    equal those of one pass over the whole batch; at this tiny width XLA's kernels round a few rows
    differently at the two batch sizes (<= 1e-6)."""
    batch = 2 * sampler_module._H1_ROWS + 37
    lengths = jnp.asarray(np.random.default_rng(9).integers(1, CFG.max_code_len + 1, batch), jnp.int32)
    whole, blocked = _h1_whole_and_blocked(CFG, params, _text(batch, seed=9), lengths)
    np.testing.assert_array_equal(np.asarray(blocked[1]), np.asarray(whole[1]))
    assert blocked[0].shape == whole[0].shape
    np.testing.assert_allclose(np.asarray(blocked[0]), np.asarray(whole[0]), rtol=0, atol=1e-6)


def test_h1_in_blocks_is_bit_equal_for_the_bundled_model():
    """At the bundled model's sizes (token states included) the blocked H1 is the whole-batch H1 bit for bit,
    so long streams keep the codes one batch gives."""
    from t2lm_jax.generate import load_demo_model
    from t2lm_jax.text.features import TextFeatures

    sampler = load_demo_model().sampler
    cfg, batch = sampler.config, sampler_module._H1_ROWS + 45
    rng = np.random.default_rng(4)
    text = TextFeatures(rng.normal(size=(batch, cfg.text_dim)).astype(np.float32),
                        rng.normal(size=(batch, cfg.text_tokens, cfg.token_width)).astype(np.float32),
                        rng.random((batch, cfg.text_tokens)) < 0.4)
    lengths = jnp.asarray(rng.integers(1, cfg.max_code_len + 1, batch), jnp.int32)
    whole, blocked = _h1_whole_and_blocked(cfg, sampler.params, text, lengths)
    for got, expected in zip(blocked, whole):
        np.testing.assert_array_equal(np.asarray(got), np.asarray(expected))
