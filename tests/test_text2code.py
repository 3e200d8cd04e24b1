"""Text2Code (H1 + causal H2): shapes over mixed lengths, padding invariance, causality, H1 token dropping,
cached decoding (scan, prefill, per-row positions) against teacher forcing, input corruption, the loss against
numpy, the paper parameter count and a short optax run on a synthetic task."""

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from t2lm_jax import T2LMError
from t2lm_jax.configs import t2m as t2m_configs
from t2lm_jax.models.text2code import (
    Text2Code,
    Text2CodeConfig,
    condition,
    corrupt_codes,
    h2_prefill,
    h2_step,
    init_h2_cache,
    init_text2code,
    shift_codes,
    step_mask,
    text2code_config,
    text2code_loss,
)
from t2lm_jax.models.transformer import Transformer, count_params
from t2lm_jax.sampler import CodeSampler, SamplingConfig, code_bucket
from t2lm_jax.text.features import TextFeatures, fixed_length_tokens, pad_rows, select_rows

TOL = 1e-5


def tiny_config(text_tokens: int = 0, token_dim: int = 0, **fields) -> Text2CodeConfig:
    """The Text2CodeConfig of the tiny text-to-code config (`t2m_configs.get_config("tiny").model`: width 32, one
    4-head layer of inner 64 per stack, dropout 0.1), the section's `fields` overridden, for 24-d text, K=2 books
    of C=16 entries and 12 code steps."""
    section = t2m_configs.get_config("tiny").model
    section.update(fields)
    return text2code_config(section, text_dim=24, num_books=2, codebook_size=16, max_code_len=12,
                            text_tokens=text_tokens, token_dim=token_dim)


TINY = tiny_config()
# No dropout; two layers per stack, so that the cached decoding is compared across layers.
CFG = tiny_config(dropout=0.0, input_dropout=0.0, h1_layers=2, h2_layers=2)
MODEL = Text2Code(CFG)
T_MAX = CFG.max_code_len


def _max_diff(a, b):
    return float(np.max(np.abs(np.asarray(a, np.float64) - np.asarray(b, np.float64))))


def _scramble(params, seed, scale=0.2):
    """Every parameter replaced by N(0, scale) noise (LayerNorm scales 1 + noise) so that attention, embeddings
    and biases matter (the N(0, 0.02) init leaves logits near zero)."""
    rng = np.random.default_rng(seed)

    def draw(path, leaf):
        noise = scale * rng.standard_normal(leaf.shape).astype(np.float32)
        return jnp.asarray(1.0 + noise if getattr(path[-1], "key", None) == "scale" else noise)

    return jax.tree_util.tree_map_with_path(draw, params)


@functools.lru_cache(maxsize=None)
def _params(seed=0):
    shapes = jax.eval_shape(lambda rng: init_text2code(CFG, rng), jax.random.PRNGKey(0))["params"]
    return _scramble(shapes, seed + 100)


@functools.lru_cache(maxsize=None)
def _apply():
    return jax.jit(lambda params, text, lengths, codes: MODEL.apply({"params": params}, text, lengths, codes))


def _batch(seed, lengths, num_steps=T_MAX):
    """Text embeddings [B, text_dim], lengths [B], random codes [B, T, K] (padding holds random junk too)."""
    rng = np.random.default_rng(seed)
    batch = len(lengths)
    text = jnp.asarray(rng.standard_normal((batch, CFG.text_dim), np.float32))
    codes = jnp.asarray(rng.integers(0, CFG.codebook_size, (batch, num_steps, CFG.num_books)), jnp.int32)
    return text, jnp.asarray(lengths, jnp.int32), codes


# ----------------------------------------------------------------------------- shapes and masks

def test_shapes_for_mixed_lengths():
    text, lengths, codes = _batch(0, [1, 4, 12, 7])
    logits = _apply()(_params(), text, lengths, codes)
    assert logits.shape == (4, T_MAX, CFG.num_books, CFG.codebook_size)
    assert logits.dtype == jnp.float32
    assert bool(jnp.all(jnp.isfinite(logits)))
    cond, mask = jax.jit(lambda p, t, n: condition(CFG, p, t, n))(_params(), text, lengths)
    assert cond.shape == (4, T_MAX, CFG.width) and mask.shape == (4, T_MAX)
    np.testing.assert_array_equal(mask, step_mask(lengths, T_MAX))
    assert float(jnp.max(jnp.abs(jnp.where(mask[..., None], 0.0, cond)))) == 0.0  # padded rows are zeros
    # shorter code arrays than max_code_len work too
    text, lengths, codes = _batch(1, [2, 5], num_steps=5)
    assert _apply()(_params(), text, lengths, codes).shape == (2, 5, CFG.num_books, CFG.codebook_size)


def test_padding_invariance_against_sample_alone():
    lengths = [3, 12, 6, 9]
    text, lengths_arr, codes = _batch(2, lengths)
    logits = _apply()(_params(), text, lengths_arr, codes)
    # junk in padded steps (including out-of-range values) changes nothing in real steps
    junk = jnp.where(step_mask(lengths_arr, T_MAX)[..., None], codes, jnp.int32(-7))
    junk = junk.at[0, 5:].set(10_000)
    logits_junk = _apply()(_params(), text, lengths_arr, junk)
    worst = 0.0
    for row, length in enumerate(lengths):
        worst = max(worst, _max_diff(logits_junk[row, :length], logits[row, :length]))
        alone = _apply()(_params(), text[row:row + 1], lengths_arr[row:row + 1], codes[row:row + 1])
        worst = max(worst, _max_diff(alone[0, :length], logits[row, :length]))
    # a sample alone with code arrays cut to its own length (no padding at all)
    row, length = 0, lengths[0]
    alone = _apply()(_params(), text[row:row + 1], lengths_arr[row:row + 1], codes[row:row + 1, :length])
    worst = max(worst, _max_diff(alone[0], logits[row, :length]))
    print(f"padding invariance max diff {worst:.2e}")
    assert worst < TOL


def test_causality():
    text, lengths, codes = _batch(3, [T_MAX, T_MAX])
    logits = _apply()(_params(), text, lengths, codes)
    for step in (0, 4, T_MAX - 2):
        changed = codes.at[:, step].set((codes[:, step] + 1) % CFG.codebook_size)
        other = _apply()(_params(), text, lengths, changed)
        per_step = np.max(np.abs(np.asarray(other - logits)), axis=(0, 2, 3))
        assert np.all(per_step[:step + 1] == 0.0), (step, per_step)
        assert np.all(per_step[step + 1:] > 1e-3), (step, per_step)
    # the last step's codes are never an input
    changed = codes.at[:, -1].set((codes[:, -1] + 1) % CFG.codebook_size)
    assert float(jnp.max(jnp.abs(_apply()(_params(), text, lengths, changed) - logits))) == 0.0


def test_h1_drops_the_first_two_tokens():
    params = _params()
    text, lengths, _ = _batch(4, [2, 12, 7])
    text_token = text @ params["text_proj"]["kernel"] + params["text_proj"]["bias"]
    length_token = params["length_embedding"][lengths - 1]
    positions = jnp.broadcast_to(params["pe1"], (3, T_MAX, CFG.width))
    sequence = jnp.concatenate([text_token[:, None], length_token[:, None], positions], axis=1)
    mask = jnp.concatenate([jnp.ones((3, 2), bool), jnp.arange(T_MAX)[None] < lengths[:, None]], axis=1)
    outputs = Transformer(CFG.h1).apply({"params": params["h1"]}, sequence, mask)
    cond, cond_mask = condition(CFG, params, text, lengths)
    diff = _max_diff(jnp.where(cond_mask[..., None], outputs[:, 2:], 0.0), cond)
    print(f"H1 vs Transformer on the constructed sequence: max diff {diff:.2e}")
    assert diff < TOL
    # the length token matters, and the conditioning differs between lengths
    cond_other, _ = condition(CFG, params, text, lengths.at[0].set(3))
    assert _max_diff(cond_other[0, :2], cond[0, :2]) > 1e-3


# ----------------------------------------------------------------------------- cached decoding

@functools.lru_cache(maxsize=None)
def _scan_decode():
    def run(params, text, lengths, codes):
        cond, mask = condition(CFG, params, text, lengths)
        prev = shift_codes(codes)
        cache = init_h2_cache(CFG, text.shape[0])

        def body(cache, inputs):
            cond_t, prev_t, mask_t, position = inputs
            logits_t, cache = h2_step(CFG, params, cond_t, prev_t, cache, position, mask_t)
            return cache, logits_t

        steps = (jnp.swapaxes(cond, 0, 1), jnp.swapaxes(prev, 0, 1), mask.T, jnp.arange(T_MAX))
        _, logits = jax.lax.scan(body, cache, steps)
        return jnp.swapaxes(logits, 0, 1)

    return jax.jit(run)


def test_scan_h2_step_equals_teacher_forcing():
    text, lengths, codes = _batch(5, [12, 3, 8])
    forced = _apply()(_params(), text, lengths, codes)
    stepped = _scan_decode()(_params(), text, lengths, codes)
    mask = np.asarray(step_mask(lengths, T_MAX))
    diff = _max_diff(np.asarray(stepped)[mask], np.asarray(forced)[mask])  # padded logits are meaningless
    print(f"scan h2_step vs teacher forcing: max diff {diff:.2e}")
    assert diff < TOL


def test_prefill_then_per_row_steps_equals_teacher_forcing():
    params = _params()
    text, lengths, codes = _batch(6, [12, 10])
    forced = _apply()(params, text, lengths, codes)
    cond, _ = condition(CFG, params, text, lengths)
    prev = shift_codes(codes)
    prefix = 4
    logits_prefix, cache = jax.jit(lambda p, c, q: h2_prefill(CFG, p, c, q))(
        params, cond[:, :prefix], prev[:, :prefix])
    worst = _max_diff(logits_prefix, forced[:, :prefix])
    step = jax.jit(lambda p, c, q, cache, pos: h2_step(CFG, p, c, q, cache, pos))
    for position in range(prefix, 10):
        per_row = jnp.full((2,), position, jnp.int32)  # per-row positions [B]
        logits_t, cache = step(params, cond[:, position], prev[:, position], cache, per_row)
        worst = max(worst, _max_diff(logits_t, forced[:, position]))
    print(f"prefill + h2_step vs teacher forcing: max diff {worst:.2e}")
    assert worst < TOL


# ----------------------------------------------------------------------------- corruption and loss

def test_corrupt_codes_rate_and_padding():
    batch, steps, books, size = 64, 40, 2, 1 << 20  # large C: a random code repeats the original ~never
    rng = np.random.default_rng(7)
    codes = jnp.asarray(rng.integers(0, size, (batch, steps, books)), jnp.int32)
    lengths = jnp.asarray(rng.integers(1, steps + 1, batch), jnp.int32)
    mask = step_mask(lengths, steps)
    for prob in (0.0, 0.2, 0.5):
        corrupted = jax.jit(corrupt_codes, static_argnums=3)(codes, jax.random.PRNGKey(3), prob, size, mask)
        assert corrupted.shape == codes.shape and corrupted.dtype == codes.dtype
        changed = np.asarray(corrupted != codes)
        step_changed = changed.any(-1)
        assert not step_changed[~np.asarray(mask)].any()  # padding never touched
        # a replaced step gets new codes in every book
        np.testing.assert_array_equal(changed[step_changed], np.ones((step_changed.sum(), books), bool))
        real = int(np.asarray(mask).sum())
        rate = step_changed.sum() / real
        assert abs(rate - prob) < 4 * np.sqrt(prob * (1 - prob) / real) + 1e-9, (prob, rate)
        assert int(corrupted.min()) >= 0 and int(corrupted.max()) < size
    # different keys give different corruptions; no mask = every step eligible
    a = corrupt_codes(codes, jax.random.PRNGKey(0), 0.5, size)
    b = corrupt_codes(codes, jax.random.PRNGKey(1), 0.5, size)
    assert bool(jnp.any(a != b))
    assert abs(float(jnp.mean(jnp.any(a != codes, -1))) - 0.5) < 0.05


def _np_loss(logits, targets, mask):
    logits = np.asarray(logits, np.float64)
    shifted = logits - logits.max(-1, keepdims=True)
    log_probs = shifted - np.log(np.exp(shifted).sum(-1, keepdims=True))
    nll = -np.take_along_axis(log_probs, np.asarray(targets)[..., None], -1)[..., 0]  # [B, T, K]
    mask = np.asarray(mask, bool)
    loss = nll[mask].mean()
    correct = logits.argmax(-1) == np.asarray(targets)
    return loss, correct[mask].mean(0)


def test_loss_matches_numpy():
    rng = np.random.default_rng(8)
    logits = jnp.asarray(3 * rng.standard_normal((3, 6, 2, 10)), jnp.float32)
    targets = jnp.asarray(rng.integers(0, 10, (3, 6, 2)), jnp.int32)
    mask = step_mask(jnp.asarray([6, 2, 4]), 6)
    loss, metrics = jax.jit(text2code_loss)(logits, targets, mask)
    ref_loss, ref_acc = _np_loss(logits, targets, mask)
    assert abs(float(loss) - ref_loss) < 1e-5
    assert abs(float(metrics["loss"]) - ref_loss) < 1e-5
    for book in range(2):
        assert abs(float(metrics[f"accuracy_book{book}"]) - ref_acc[book]) < 1e-6
    assert abs(float(metrics["accuracy"]) - ref_acc.mean()) < 1e-6
    assert float(metrics["num_steps"]) == 12
    # padded logits do not matter
    noisy = jnp.where(mask[..., None, None], logits, 1e4)
    assert abs(float(text2code_loss(noisy, targets, mask)[0]) - ref_loss) < 1e-5


# ----------------------------------------------------------------------------- sizes, config, training

def test_paper_config_parameter_count():
    cfg = text2code_config(t2m_configs.get_config("paper").model, text_dim=384, num_books=2, codebook_size=256,
                           max_code_len=49)
    shapes = jax.eval_shape(lambda rng: init_text2code(cfg, rng), jax.random.PRNGKey(0))["params"]
    w, k, c, t, d = 512, 2, 256, 49, 384
    stack = 9_458_176  # a paper Transformer stack (tests/test_transformer.py)
    expected = (2 * stack + (d * w + w) + 3 * t * w + k * c * w + w + (2 * w * w + w) + (w * k * c + k * c))
    print(f"paper text2code parameters: {count_params(shapes):,}")
    assert count_params(shapes) == expected == 20_238_848


def test_config_errors():
    # built in code, a config that breaks its rules is a programmer error (read from a user: below, T2LMError)
    with pytest.raises(AssertionError, match="h1 must be bidirectional"):
        dataclasses.replace(TINY, h1=dataclasses.replace(TINY.h1, causal=True))
    with pytest.raises(AssertionError, match="h2 must be causal"):
        dataclasses.replace(TINY, h2=dataclasses.replace(TINY.h2, causal=False))
    with pytest.raises(AssertionError, match="h1.width"):
        dataclasses.replace(TINY, width=64)
    with pytest.raises(AssertionError, match="h2.max_len"):
        dataclasses.replace(TINY, max_code_len=40)
    with pytest.raises(AssertionError, match="max_code_len"):
        _batch_codes = jnp.zeros((1, T_MAX + 1, 2), jnp.int32)
        MODEL.apply({"params": _params()}, jnp.zeros((1, CFG.text_dim)), jnp.ones((1,), jnp.int32), _batch_codes)
    cfg = Text2CodeConfig.from_mapping({"width": 32, "text_dim": 8, "max_code_len": 12,
                                        "h1": {"width": 32, "num_heads": 4, "causal": False},
                                        "h2": {"width": 32, "num_heads": 4, "max_len": 12}})
    assert cfg.h1.width == 32 and cfg.h2.causal
    with pytest.raises(T2LMError, match="unknown"):
        Text2CodeConfig.from_mapping({"widht": 3})
    stack = {"width": 32, "num_heads": 4, "max_len": 14}
    for bad, message in [({"h1": {**stack, "causal": True}}, "h1 must be bidirectional"),
                         ({"h2": {**stack, "causal": False}}, "h2 must be causal"),
                         ({"width": 64}, "h1.width=32 differs from width=64"),
                         ({"max_code_len": 40}, "h2.max_len=14 is shorter than max_code_len=40"),
                         ({"text_tokens": 8}, "h1.max_len=14 cannot hold 8 text tokens"),
                         ({"dropout": 1.0}, r"dropout must be in \[0, 1\), got 1.0"),
                         ({"h1": [3]}, "h1 must be a TransformerConfig, got list"),
                         ({"h2": {**stack, "width": 30}}, "text2code h2 config: width 30 is not divisible")]:
        values = {"width": 32, "text_dim": 8, "max_code_len": 12, "h1": {**stack, "causal": False}, "h2": stack}
        with pytest.raises(T2LMError, match=message):
            Text2CodeConfig.from_mapping({**values, **bad})


def test_dropout_only_when_not_deterministic():
    cfg = TINY  # dropout 0.1 everywhere
    model = Text2Code(cfg)
    params = _scramble(jax.eval_shape(lambda rng: init_text2code(cfg, rng), jax.random.PRNGKey(0))["params"], 9)
    text, lengths, codes = _batch(9, [5, 12])
    apply = jax.jit(lambda det, key: model.apply({"params": params}, text, lengths, codes, deterministic=det,
                                                 rngs={"dropout": key}), static_argnums=0)
    np.testing.assert_array_equal(apply(True, jax.random.PRNGKey(0)), apply(True, jax.random.PRNGKey(1)))
    assert float(jnp.max(jnp.abs(apply(False, jax.random.PRNGKey(0)) - apply(False, jax.random.PRNGKey(1))))) > 0


def test_few_optax_steps_lower_the_loss():
    """Synthetic task: 4 text classes; each class has a fixed code sequence; lengths vary per sample."""
    cfg = tiny_config(input_dropout=0.0)
    model = Text2Code(cfg)
    rng = np.random.default_rng(10)
    class_text = rng.standard_normal((4, cfg.text_dim)).astype(np.float32)
    class_codes = rng.integers(0, cfg.codebook_size, (4, T_MAX, cfg.num_books))
    labels = rng.integers(0, 4, 32)
    text = jnp.asarray(class_text[labels])
    codes = jnp.asarray(class_codes[labels], jnp.int32)
    lengths = jnp.asarray(rng.integers(3, T_MAX + 1, 32), jnp.int32)
    mask = step_mask(lengths, T_MAX)
    params = init_text2code(cfg, jax.random.PRNGKey(1))["params"]
    optimizer = optax.adamw(3e-3)
    opt_state = optimizer.init(params)

    @jax.jit
    def update(params, opt_state, step):
        def loss_fn(params):
            inputs = corrupt_codes(codes, jax.random.fold_in(jax.random.PRNGKey(2), step), 0.1,
                                   cfg.codebook_size, mask)
            logits = model.apply({"params": params}, text, lengths, inputs)
            return text2code_loss(logits, codes, mask)

        (loss, metrics), grads = jax.value_and_grad(loss_fn, has_aux=True)(params)
        updates, opt_state = optimizer.update(grads, opt_state, params)
        return optax.apply_updates(params, updates), opt_state, metrics

    losses = []
    for step in range(30):
        params, opt_state, metrics = update(params, opt_state, step)
        losses.append(float(metrics["loss"]))
    print(f"synthetic loss {losses[0]:.3f} -> {losses[-1]:.3f}, accuracy {float(metrics['accuracy']):.2f}")
    assert losses[0] > np.log(cfg.codebook_size) - 0.3
    assert losses[-1] < 0.5 * losses[0]


# ----------------------------------------------------------------------------- token states attended by H1

TOKENS = 5
TOKEN_CFG = tiny_config(TOKENS, 20, dropout=0.0, input_dropout=0.0, h1_layers=2, h2_layers=2)


@functools.lru_cache(maxsize=None)
def _token_params(seed=0):
    shapes = jax.eval_shape(lambda rng: init_text2code(TOKEN_CFG, rng), jax.random.PRNGKey(0))["params"]
    return _scramble(shapes, seed + 200)


def _token_text(seed, counts):
    """TextFeatures for len(counts) sentences with counts[i] real tokens (padding rows hold random junk)."""
    rng = np.random.default_rng(seed)
    batch = len(counts)
    mask = np.arange(TOKENS)[None, :] < np.asarray(counts)[:, None]
    return TextFeatures(jnp.asarray(rng.standard_normal((batch, TOKEN_CFG.text_dim)), jnp.float32),
                        jnp.asarray(rng.standard_normal((batch, TOKENS, 20)), jnp.float32), jnp.asarray(mask))


def _np_layer_norm(x, scale, bias, eps=1e-6):
    x = np.asarray(x, np.float64)
    mean = x.mean(-1, keepdims=True)
    var = ((x - mean) ** 2).mean(-1, keepdims=True)
    return (x - mean) / np.sqrt(var + eps) * np.asarray(scale) + np.asarray(bias)


def test_h1_with_token_states_matches_the_constructed_sequence():
    params = _token_params()
    text = _token_text(11, [5, 2, 3])
    lengths = jnp.asarray([4, 12, 7], jnp.int32)
    norm = _np_layer_norm(text.tokens, params["token_norm"]["scale"], params["token_norm"]["bias"])
    tokens = norm @ np.asarray(params["token_proj"]["kernel"]) + np.asarray(params["token_proj"]["bias"])
    tokens = tokens + np.asarray(params["token_pe"])
    text_token = np.asarray(text.embedding) @ np.asarray(params["text_proj"]["kernel"]) + np.asarray(
        params["text_proj"]["bias"])
    length_token = np.asarray(params["length_embedding"])[np.asarray(lengths) - 1]
    positions = np.broadcast_to(np.asarray(params["pe1"]), (3, T_MAX, TOKEN_CFG.width))
    sequence = np.concatenate([tokens, text_token[:, None], length_token[:, None], positions], axis=1)
    mask = np.concatenate([np.asarray(text.token_mask), np.ones((3, 2), bool),
                           np.arange(T_MAX)[None] < np.asarray(lengths)[:, None]], axis=1)
    outputs = Transformer(TOKEN_CFG.h1).apply({"params": params["h1"]}, jnp.asarray(sequence, jnp.float32),
                                              jnp.asarray(mask))
    cond, cond_mask = condition(TOKEN_CFG, params, text, lengths)
    diff = _max_diff(jnp.where(cond_mask[..., None], outputs[:, TOKENS + 2:], 0.0), cond)
    print(f"H1 with {TOKENS} token states vs Transformer on the constructed sequence: max diff {diff:.2e}")
    assert diff < 1e-4


def test_padding_tokens_are_ignored_and_real_tokens_matter():
    params = _token_params()
    text = _token_text(12, [2, 4])
    lengths = jnp.asarray([9, 6], jnp.int32)
    cond, mask = condition(TOKEN_CFG, params, text, lengths)
    junk = text.tokens.at[:, 4:].set(100.0).at[0, 2:].set(-7.0)  # only padding positions change
    cond_junk, _ = condition(TOKEN_CFG, params, text._replace(tokens=junk), lengths)
    assert _max_diff(cond, cond_junk) < 1e-5
    changed = text.tokens.at[1, 1].add(jnp.linspace(-1.0, 1.0, 20))  # a real token (not a shift: LayerNorm)
    cond_changed, _ = condition(TOKEN_CFG, params, text._replace(tokens=changed), lengths)
    assert _max_diff(cond_changed[1][mask[1]], cond[1][mask[1]]) > 1e-3
    assert _max_diff(cond_changed[0], cond[0]) < 1e-5  # rows stay independent


def test_sampler_scan_with_token_states_equals_teacher_forcing():
    params = _token_params()
    text = _token_text(13, [5, 1, 3])
    rng = np.random.default_rng(14)
    lengths = jnp.asarray([12, 3, 8], jnp.int32)
    codes = jnp.asarray(rng.integers(0, TOKEN_CFG.codebook_size, (3, T_MAX, 2)), jnp.int32)
    forced = Text2Code(TOKEN_CFG).apply({"params": params}, text, lengths, codes)
    stepped = CodeSampler(TOKEN_CFG, params).teacher_forced_logits(text, lengths, codes)
    mask = np.asarray(step_mask(lengths, T_MAX))
    diff = _max_diff(np.asarray(stepped)[mask], np.asarray(forced)[mask])
    print(f"token model: scan + cache vs teacher forcing: max diff {diff:.2e}")
    assert diff < TOL
    sampled = CodeSampler(TOKEN_CFG, params).sample(text, np.array([12, 3, 8]), jax.random.PRNGKey(0),
                                                    SamplingConfig(method="greedy"))
    assert sampled.shape == (3, code_bucket(TOKEN_CFG, 12), 2)


def test_token_config_errors():
    with pytest.raises(AssertionError, match="h1.max_len"):
        dataclasses.replace(TINY, text_tokens=8)  # 8 + 2 + 12 positions do not fit h1.max_len 14
    with pytest.raises(AssertionError, match="text_tokens"):
        dataclasses.replace(TINY, text_tokens=-1)
    params = _token_params()
    with pytest.raises(AssertionError, match="token states"):
        condition(TOKEN_CFG, params, jnp.zeros((1, TOKEN_CFG.text_dim)), jnp.ones((1,), jnp.int32))
    with pytest.raises(AssertionError, match="token states"):
        CodeSampler(TOKEN_CFG, params).sample(np.zeros((1, TOKEN_CFG.text_dim), np.float32), np.array([3]),
                                              jax.random.PRNGKey(0))
    assert TOKEN_CFG.token_width == 20 and TINY.token_width == TINY.text_dim
    round_trip = Text2CodeConfig.from_mapping(dataclasses.asdict(TOKEN_CFG))
    assert round_trip == TOKEN_CFG


def test_fixed_length_tokens_against_numpy():
    rng = np.random.default_rng(15)
    counts = np.array([3, 7, 1, 5])
    hidden = rng.standard_normal((4, 7, 6)).astype(np.float32)
    mask = (np.arange(7)[None] < counts[:, None]).astype(np.int32)
    for length in (4, 7, 10):
        states, kept = fixed_length_tokens(hidden * mask[..., None], mask, length)
        expected = np.zeros((4, length, 6), np.float32)
        expected_mask = np.zeros((4, length), bool)
        for row, count in enumerate(counts):
            keep = min(count, length)
            expected[row, :keep] = hidden[row, :keep]
            expected_mask[row, :keep] = True
        np.testing.assert_array_equal(states, expected)
        np.testing.assert_array_equal(kept, expected_mask)
    features = TextFeatures(np.arange(4.0)[:, None], states, kept)
    padded = pad_rows(select_rows(features, np.array([2, 0])), 4)
    np.testing.assert_array_equal(padded.embedding[:, 0], [2.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(padded.tokens[3], states[0])
