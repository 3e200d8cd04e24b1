"""Transformer blocks and the explicit KV cache: numpy references for attention and the full stack, cached
decoding (scan, prefill, per-row positions) against the full forward, padding invariance, jit/dropout, sizes."""

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.special import erf

from t2lm_jax import T2LMError
from t2lm_jax.configs import t2m as t2m_configs
from t2lm_jax.models.text2code import stack_config
from t2lm_jax.models.transformer import (
    MultiHeadAttention,
    Transformer,
    TransformerConfig,
    attention_mask,
    count_params,
    decode_step,
    init_cache,
    prefill,
)

TOL = 1e-5


def tiny_config(causal: bool = True, **fields) -> TransformerConfig:
    """A stack of the tiny text-to-code config (`t2m_configs.get_config("tiny").model`: width 32, 4 heads, inner
    64), the section's `fields` overridden; 2 layers (the KV cache is per layer, the config's stacks have 1) and
    32 positions."""
    section = t2m_configs.get_config("tiny").model
    section.update(fields)
    return stack_config(section, num_layers=2, causal=causal, max_len=32)


def _max_diff(a, b):
    return float(np.max(np.abs(np.asarray(a, np.float64) - np.asarray(b, np.float64))))


def _scramble(params, seed, scale=0.3):
    """Replaces every parameter by N(0, scale) noise (LayerNorm scales by 1 + noise) so that attention patterns
    and biases matter; the N(0, 0.02) init leaves outputs close to the residual stream."""
    rng = np.random.default_rng(seed)

    def draw(path, leaf):
        noise = scale * rng.standard_normal(leaf.shape).astype(np.float32)
        return jnp.asarray(1.0 + noise if getattr(path[-1], "key", None) == "scale" else noise)

    return jax.tree_util.tree_map_with_path(draw, params)


@functools.lru_cache(maxsize=None)
def _init_params(cfg):
    dummy = jnp.zeros((1, 4, cfg.width), jnp.float32)
    return jax.eval_shape(Transformer(cfg).init, jax.random.PRNGKey(0), dummy)["params"]


def _model_and_params(seed=0, **overrides):
    """Tiny config (dropout 0), its module and random N(0, 0.3) parameters drawn from `seed`."""
    cfg = tiny_config(dropout=0.0, **overrides)
    return cfg, Transformer(cfg), _scramble(_init_params(cfg), seed + 100)


def _forward(model, params, x, mask=None):
    """The full forward, jitted (eager op-by-op dispatch is slow on CPU); mask None = all tokens real."""
    if mask is None:
        mask = jnp.ones(x.shape[:2], bool)
    return _jit_apply(model)({"params": params}, x, mask)


_JITTED = {}


def _jit_apply(model):
    if model.config not in _JITTED:
        _JITTED[model.config] = jax.jit(model.apply)
    return _JITTED[model.config]


def _prefill(model, max_len):
    """`prefill` for this model and cache length, jitted."""
    key = ("prefill", model.config, max_len)
    if key not in _JITTED:
        _JITTED[key] = jax.jit(lambda params, x, mask: prefill(model, params, x, mask, max_len))
    return _JITTED[key]


def _step(model):
    """`decode_step` for this model, jitted."""
    key = ("decode", model.config)
    if key not in _JITTED:
        _JITTED[key] = jax.jit(lambda *args: decode_step(model, *args))
    return _JITTED[key]


def _inputs(seed, batch, length, width):
    """N(0, 1) float32 inputs [B, T, C] (numpy rng: no per-shape compilation)."""
    return jnp.asarray(np.random.default_rng(seed).standard_normal((batch, length, width), np.float32))


def _length_mask(lengths, total, left=False):
    idx = np.arange(total)[None, :]
    lengths = np.asarray(lengths)[:, None]
    return jnp.asarray(idx >= total - lengths if left else idx < lengths)


# ----------------------------------------------------------------------------- numpy references

def np_attention(x, p, key_mask, causal):
    """softmax(Q K^T / sqrt(d) + M) V per head, then the output projection. x [B, T, C] float64;
    p the MultiHeadAttention params; key_mask [B, T] bool. M is 0 where attending, -inf elsewhere."""
    batch, length, _ = x.shape
    wq, bq = np.asarray(p["query"]["kernel"], np.float64), np.asarray(p["query"]["bias"], np.float64)
    wk, bk = np.asarray(p["key"]["kernel"], np.float64), np.asarray(p["key"]["bias"], np.float64)
    wv, bv = np.asarray(p["value"]["kernel"], np.float64), np.asarray(p["value"]["bias"], np.float64)
    wo, bo = np.asarray(p["out"]["kernel"], np.float64), np.asarray(p["out"]["bias"], np.float64)
    heads, head_dim = bq.shape
    out = np.zeros(x.shape, np.float64)
    for b in range(batch):
        mixed = np.zeros((length, heads, head_dim))
        for h in range(heads):
            q = x[b] @ wq[:, h, :] + bq[h]
            k = x[b] @ wk[:, h, :] + bk[h]
            v = x[b] @ wv[:, h, :] + bv[h]
            scores = q @ k.T / math.sqrt(head_dim)
            allowed = np.ones((length, length), bool)
            if key_mask is not None:
                allowed &= np.asarray(key_mask[b], bool)[None, :]
            if causal:
                allowed &= np.tril(np.ones((length, length), bool))
            scores = np.where(allowed, scores, -np.inf)
            scores = scores - scores.max(axis=1, keepdims=True)
            weights = np.exp(scores)
            weights /= weights.sum(axis=1, keepdims=True)
            mixed[:, h, :] = weights @ v
        out[b] = np.einsum("thd,hdc->tc", mixed, wo) + bo
    return out


def np_layer_norm(x, p, eps=1e-5):
    mean = x.mean(-1, keepdims=True)
    var = ((x - mean) ** 2).mean(-1, keepdims=True)
    return (x - mean) / np.sqrt(var + eps) * np.asarray(p["scale"], np.float64) + np.asarray(p["bias"], np.float64)


def np_dense(x, p):
    return x @ np.asarray(p["kernel"], np.float64) + np.asarray(p["bias"], np.float64)


def np_transformer(x, params, num_layers, key_mask, causal):
    """Pre-LN stack: x += MHA(LN(x)); x += W2 gelu(W1 LN(x)); final LN. GELU exact (erf)."""
    hidden = np.asarray(x, np.float64)
    for layer in range(num_layers):
        p = params[f"block_{layer}"]
        hidden = hidden + np_attention(np_layer_norm(hidden, p["ln_attn"]), p["attn"], key_mask, causal)
        inner = np_dense(np_layer_norm(hidden, p["ln_mlp"]), p["mlp_in"])
        inner = 0.5 * inner * (1.0 + erf(inner / math.sqrt(2.0)))
        hidden = hidden + np_dense(inner, p["mlp_out"])
    return np_layer_norm(hidden, params["ln_final"])


# ----------------------------------------------------------------------------- (a) attention and stack vs numpy

@pytest.mark.parametrize("causal", [True, False])
def test_attention_matches_numpy(causal):
    cfg = tiny_config(dropout=0.0, causal=causal)
    attn = MultiHeadAttention(cfg)
    x = _inputs(1, 3, 6, cfg.width)
    key_mask = _length_mask([6, 4, 1], 6)  # right padding: every query row keeps key 0
    params = _scramble(jax.jit(attn.init)(jax.random.PRNGKey(2), x)["params"], 3)
    mask = attention_mask(key_mask, 6, causal)
    got = jax.jit(attn.apply)({"params": params}, x, mask)
    want = np_attention(np.asarray(x, np.float64), params, np.asarray(key_mask), causal)
    assert _max_diff(got, want) < TOL


def test_attention_fully_masked_rows_are_zero():
    cfg = tiny_config(dropout=0.0)
    attn = MultiHeadAttention(cfg)
    x = _inputs(4, 2, 5, cfg.width)
    params = attn.init(jax.random.PRNGKey(0), x)["params"]
    query, key, value = attn.apply({"params": params}, x, method=MultiHeadAttention.project)
    assert query.shape == key.shape == value.shape == (2, cfg.num_heads, 5, cfg.head_dim)
    mask = jnp.zeros((2, 1, 5, 5), bool)
    out = attn.apply({"params": params}, query, key, value, mask, method=MultiHeadAttention.attend)
    # No key allowed: the mixed values are zero, so only the output bias remains.
    np.testing.assert_allclose(out, jnp.broadcast_to(params["out"]["bias"], out.shape), atol=1e-7)


@pytest.mark.parametrize("causal", [True, False])
def test_transformer_matches_numpy(causal):
    cfg, model, params = _model_and_params(seed=5, causal=causal)
    x = _inputs(6, 3, 8, cfg.width)
    key_mask = _length_mask([8, 5, 2], 8)
    got = _forward(model, params, x, key_mask)
    want = np_transformer(x, params, cfg.num_layers, np.asarray(key_mask), causal)
    valid = np.asarray(key_mask)
    assert _max_diff(np.asarray(got)[valid], want[valid]) < TOL


# ----------------------------------------------------------------------------- (b) scan decode == full forward

@pytest.mark.parametrize("per_row_position", [False, True])
def test_scan_decode_equals_full_forward(per_row_position):
    cfg, model, params = _model_and_params(seed=7)
    batch, length, vocab = 3, 8, 11
    x = _inputs(8, batch, length, cfg.width)
    readout = np.random.default_rng(9).standard_normal((cfg.width, vocab)) / math.sqrt(cfg.width)
    full = _forward(model, params, x)

    def step(cache, inputs):
        x_t, t = inputs
        position = jnp.full((batch,), t) if per_row_position else t
        y_t, cache = decode_step(model, params, x_t, cache, position)
        return cache, y_t

    @jax.jit
    def run(x):
        cache = init_cache(cfg, batch, max_len=length + 2)
        _, ys = jax.lax.scan(step, cache, (jnp.swapaxes(x, 0, 1), jnp.arange(length)))
        return jnp.swapaxes(ys, 0, 1)

    stepped = run(x)
    assert stepped.shape == full.shape
    assert _max_diff(stepped, full) < TOL
    assert _max_diff(stepped @ readout, full @ readout) < TOL


def test_decode_step_accepts_both_input_ranks_and_writes_one_slot():
    cfg, model, params = _model_and_params(seed=10)
    x = _inputs(11, 3, 6, cfg.width)
    _, cache = _prefill(model, 8)(params, x[:, :5], jnp.ones((3, 5), bool))
    y2, cache2 = _step(model)(params, x[:, 5], cache, 5)
    y3, cache3 = _step(model)(params, x[:, 5:6], cache, jnp.array([5, 5, 5]))
    assert y2.shape == (3, cfg.width) and y3.shape == (3, 1, cfg.width)
    assert _max_diff(y2, y3[:, 0]) < TOL
    for name in ("k", "v"):
        stacked, stacked3, before = (np.stack(c[name]) for c in (cache2, cache3, cache))
        assert stacked.shape == (cfg.num_layers, 3, cfg.num_heads, 8, cfg.head_dim)
        changed = np.any(stacked != before, axis=(0, 1, 2, 4))
        assert changed.tolist() == [False] * 5 + [True] + [False] * 2
        assert _max_diff(stacked, stacked3) < TOL
    assert np.asarray(cache2["mask"]).tolist() == [[True] * 6 + [False] * 2] * 3


# ----------------------------------------------------------------------------- (c) prefill + decode == full

def test_prefill_then_decode_equals_full_forward():
    cfg, model, params = _model_and_params(seed=12)
    batch, length, prefix = 3, 8, 4
    x = _inputs(13, batch, length, cfg.width)
    full = _forward(model, params, x)
    y_prefix, cache = _prefill(model, length)(params, x[:, :prefix], jnp.ones((batch, prefix), bool))
    assert len(cache["k"]) == len(cache["v"]) == cfg.num_layers
    assert all(k.shape == (batch, cfg.num_heads, length, cfg.head_dim) for k in cache["k"] + cache["v"])
    outputs = [y_prefix]

    def step(cache, inputs):
        x_t, t = inputs
        y_t, cache = decode_step(model, params, x_t, cache, t)
        return cache, y_t

    _, ys = jax.jit(lambda c, xs: jax.lax.scan(step, c, xs))(
        cache, (jnp.swapaxes(x[:, prefix:], 0, 1), jnp.arange(prefix, length)))
    outputs.append(jnp.swapaxes(ys, 0, 1))
    combined = jnp.concatenate(outputs, axis=1)
    assert _max_diff(combined, full) < TOL


def test_prefill_cache_equals_stepwise_cache():
    cfg, model, params = _model_and_params(seed=14)
    x = _inputs(15, 3, 5, cfg.width)
    _, filled = _prefill(model, 8)(params, x, jnp.ones((3, 5), bool))
    cache = init_cache(cfg, 3, max_len=8)
    for t in range(5):
        _, cache = _step(model)(params, x[:, t], cache, t)
    for name in ("k", "v"):
        assert _max_diff(filled[name], cache[name]) < TOL
    assert np.array_equal(filled["mask"], cache["mask"])


# ----------------------------------------------------------------------------- (d) padding, causal

@pytest.mark.parametrize("left", [False, True])
def test_causal_padded_rows_equal_rows_alone(left):
    cfg, model, params = _model_and_params(seed=16)
    lengths, total = [8, 5, 2], 8
    x = np.array(_inputs(17, 3, total, cfg.width))
    key_mask = _length_mask(lengths, total, left=left)
    x[~np.asarray(key_mask)] = 1e3  # garbage in the padding must not leak
    batched = _forward(model, params, jnp.asarray(x), key_mask)
    for row, n in enumerate(lengths):
        valid = slice(total - n, total) if left else slice(0, n)
        alone = _forward(model, params, jnp.asarray(x[row:row + 1, valid]))
        assert _max_diff(batched[row, valid], alone[0]) < TOL


def test_cached_decode_with_per_row_lengths_equals_rows_alone():
    """Right-padded prefixes of different lengths, prefilled together, then each row decodes at its own
    position: every row matches its own unpadded full forward."""
    cfg, model, params = _model_and_params(seed=18)
    lengths, prefix_total, steps = np.array([5, 3, 1]), 5, 3
    seqs = [np.asarray(_inputs(19 + row, 1, n + steps, cfg.width))[0] for row, n in enumerate(lengths)]
    prefix = np.full((3, prefix_total, cfg.width), 1e3, np.float32)
    for row, n in enumerate(lengths):
        prefix[row, :n] = seqs[row][:n]
    key_mask = _length_mask(lengths, prefix_total)
    y_prefix, cache = _prefill(model, 8)(params, jnp.asarray(prefix), key_mask)
    new_tokens = np.stack([seqs[row][n:] for row, n in enumerate(lengths)], axis=1)  # [steps, B, C]

    def step(cache, inputs):
        x_t, i = inputs
        y_t, cache = decode_step(model, params, x_t, cache, jnp.asarray(lengths) + i)
        return cache, y_t

    _, ys = jax.jit(lambda c, xs: jax.lax.scan(step, c, xs))(cache, (jnp.asarray(new_tokens), jnp.arange(steps)))
    for row, n in enumerate(lengths):
        alone = _forward(model, params, jnp.asarray(seqs[row][None]))[0]
        assert _max_diff(y_prefix[row, :n], alone[:n]) < TOL
        assert _max_diff(ys[:, row], alone[n:]) < TOL


def test_invalid_decode_step_is_not_attended_later():
    """A step with mask False writes its slot as padding: later steps ignore it."""
    cfg, model, params = _model_and_params(seed=23)
    x = _inputs(24, 3, 4, cfg.width)
    cache = init_cache(cfg, 3, max_len=8)
    _, cache = _step(model)(params, x[:, 0], cache, 0)
    _, cache = _step(model)(params, x[:, 1] + 5.0, cache, 1, jnp.zeros((3,), bool))
    y, _ = _step(model)(params, x[:, 2], cache, 2)
    want = _forward(model, params, x[:, jnp.array([0, 2])])[:, 1]
    assert _max_diff(y, want) < TOL


# ----------------------------------------------------------------------------- (e) padding, bidirectional

def test_bidirectional_padded_rows_equal_rows_alone():
    cfg, model, params = _model_and_params(seed=25, causal=False)
    lengths, total = [8, 5, 2], 8
    x = np.array(_inputs(26, 3, total, cfg.width))
    key_mask = _length_mask(lengths, total)
    x[~np.asarray(key_mask)] = -7e2
    batched = _forward(model, params, jnp.asarray(x), key_mask)
    for row, n in enumerate(lengths):
        alone = _forward(model, params, jnp.asarray(x[row:row + 1, :n]))
        assert _max_diff(batched[row, :n], alone[0]) < TOL
    # Bidirectional really looks ahead: changing the last valid token changes the first output.
    x2 = x.copy()
    x2[0, 7] += np.asarray(_inputs(0, 1, 1, cfg.width))[0, 0]  # not a constant shift, which LayerNorm removes
    moved = _forward(model, params, jnp.asarray(x2), key_mask)
    assert _max_diff(moved[0, 0], batched[0, 0]) > 1e-3


def test_bidirectional_config_has_no_cached_decoding():
    cfg, model, params = _model_and_params(seed=27, causal=False)
    x = _inputs(28, 1, 3, cfg.width)
    with pytest.raises(AssertionError, match="causal"):
        prefill(model, params, x)
    with pytest.raises(AssertionError, match="causal"):
        decode_step(model, params, x[:, 0], init_cache(cfg, 1), 0)


# ----------------------------------------------------------------------------- (f) jit, dropout, sizes

def test_jit_matches_eager():
    cfg, model, params = _model_and_params(seed=29)
    x = _inputs(30, 2, 6, cfg.width)
    mask = _length_mask([6, 3], 6)
    eager = model.apply({"params": params}, x, mask)
    jitted = jax.jit(lambda p, x, m: model.apply({"params": p}, x, m))(params, x, mask)
    assert _max_diff(eager, jitted) < TOL


def test_dropout_only_when_not_deterministic():
    cfg = tiny_config(dropout=0.3)
    model = Transformer(cfg)
    x = _inputs(31, 3, 8, cfg.width)
    mask = jnp.ones((3, 8), bool)
    params = {"params": _scramble(_init_params(tiny_config(dropout=0.0)), 33)}
    apply = jax.jit(lambda p, x, rng, deterministic: model.apply(p, x, mask, deterministic, rngs={"dropout": rng}),
                    static_argnames="deterministic")
    det = _forward(Transformer(tiny_config(dropout=0.0)), params["params"], x)
    det1 = apply(params, x, jax.random.PRNGKey(1), deterministic=True)
    det2 = apply(params, x, jax.random.PRNGKey(2), deterministic=True)
    assert _max_diff(det, det1) < TOL and _max_diff(det1, det2) == 0.0
    drop1 = apply(params, x, jax.random.PRNGKey(1), deterministic=False)
    drop1b = apply(params, x, jax.random.PRNGKey(1), deterministic=False)
    drop2 = apply(params, x, jax.random.PRNGKey(2), deterministic=False)
    assert _max_diff(drop1, drop1b) == 0.0
    assert _max_diff(drop1, det) > 1e-3 and _max_diff(drop1, drop2) > 1e-3
    # Rate 0: stochastic mode equals deterministic mode.
    plain = Transformer(tiny_config(dropout=0.0))
    stochastic = plain.apply(params, x, mask, False, rngs={"dropout": jax.random.PRNGKey(3)})
    assert _max_diff(stochastic, det) < TOL


def test_paper_config_parameter_count():
    paper = t2m_configs.get_config("paper").model
    cfg = stack_config(paper, num_layers=paper.h2_layers, causal=True, max_len=49)
    assert (cfg.num_layers, cfg.num_heads, cfg.mlp_dim, cfg.width) == (3, 16, 2048, 512)
    shapes = jax.eval_shape(lambda: Transformer(cfg).init(jax.random.PRNGKey(0), jnp.zeros((1, 4, 512))))
    c, m = 512, 2048
    per_block = 4 * (c * c + c) + (c * m + m) + (m * c + c) + 2 * (2 * c)  # q,k,v,out; MLP; two LayerNorms
    assert count_params(shapes["params"]) == 3 * per_block + 2 * c == 9_458_176


def test_init_cache_layout():
    cfg = tiny_config()
    cache = init_cache(cfg, 5)
    assert len(cache["k"]) == len(cache["v"]) == 2
    assert all(array.shape == (5, 4, 32, 8) and not array.any() for array in cache["k"] + cache["v"])
    assert cache["mask"].shape == (5, 32) and cache["mask"].dtype == jnp.bool_ and not cache["mask"].any()
    assert all(array.dtype == jnp.bfloat16 for array in init_cache(cfg, 2, max_len=7, dtype=jnp.bfloat16)["k"])


def test_config_errors():
    with pytest.raises(AssertionError, match="divisible"):  # built in code: a programmer error
        TransformerConfig(width=30, num_heads=4)
    with pytest.raises(AssertionError, match="dropout"):
        TransformerConfig(dropout=1.0)
    for bad, message in [({"width": 30, "num_heads": 4}, "Transformer config: width 30 is not divisible by "
                                                         "num_heads 4"),
                         ({"dropout": 1.0}, r"dropout must be in \[0, 1\), got 1.0"),
                         ({"num_layers": 0}, "num_layers must be a positive integer, got 0"),
                         ({"causal": 1}, "causal must be a bool, got 1"),
                         ({"dtype": "int8"}, "dtype must be one of .*, got 'int8'")]:
        with pytest.raises(T2LMError, match=message):  # read from a user (config, model.json)
            TransformerConfig.from_mapping(bad)
    with pytest.raises(T2LMError, match="unknown"):
        TransformerConfig.from_mapping({"width": 64, "heads": 4})
    cfg, model, params = _model_and_params(seed=32)
    with pytest.raises(AssertionError, match="exceeds"):
        prefill(model, params, _inputs(0, 1, 5, cfg.width), max_len=4)
