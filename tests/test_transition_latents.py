"""Transition latents (T2LM ablation): span substitution vs numpy, the n = 0 loss unchanged, a checkpointed
training run keeps the transition vectors, and the transition decode (`MotionDecoder.decode(codes,
"transition")`) = one decode of the hand-built sequence."""

import dataclasses

import jax
import jax.numpy as jnp
import ml_collections
import numpy as np
import pytest

from t2lm_jax import T2LMError
from t2lm_jax.decode import MotionDecoder
from t2lm_jax.configs import vqvae as vqvae_configs
from t2lm_jax.corpus.build import build_starter_corpus
from t2lm_jax.models import VQVAE, QuantizerConfig, VQVAEConfig
from t2lm_jax.models.configs import fields_from_mapping
from t2lm_jax.models.transition import (
    TRANSITION_INIT_STD,
    insert_transitions,
    substitute_transitions,
    transition_draws,
)
from t2lm_jax.train.checkpoint import Checkpointer
from t2lm_jax.train.vqvae import build_vqvae, make_loss_fn, train_and_evaluate, transition_settings
from test_vqvae_training import tiny_config as tiny_training_config

FRAMES = 4  # frames per code step of the tiny configs
WIDTH = 16  # one small shape for every model here, so eagerly compiled ops are shared between the tests
MODEL = VQVAEConfig.from_mapping({**vqvae_configs.get_config("tiny").model, "width": WIDTH, "code_dim": WIDTH})
QUANTIZER = QuantizerConfig(num_books=2, codebook_size=16, code_dim=WIDTH)
# The corpus' families: a fixed list, so that the corpus does not grow as families are added.
CORPUS_FAMILIES = ("walk", "run", "jump", "squat", "wave", "clap")


# ----------------------------------------------------------------------------- substitution

def np_substitute(z_q, transition, apply, start):
    """Explicit loops: sequence b, if apply[b], gets transition[j] at step start[b] + j for j < n."""
    out, mask = np.array(z_q, copy=True), np.zeros(z_q.shape[:2], bool)
    for b in range(z_q.shape[0]):
        if apply[b]:
            for j in range(transition.shape[0]):
                out[b, start[b] + j] = transition[j]
                mask[b, start[b] + j] = True
    return out, mask


def random_inputs(batch, length, n, seed=0, dim=8):
    rng = np.random.default_rng(seed)
    return (rng.normal(size=(batch, length, dim)).astype(np.float32),
            rng.normal(size=(n, dim)).astype(np.float32))


@pytest.mark.parametrize("batch,length,n,prob", [(64, 10, 3, 0.5), (16, 7, 1, 0.3), (8, 6, 6, 0.5)])
def test_substitution_matches_numpy(batch, length, n, prob):
    z_q, transition = random_inputs(batch, length, n)
    rng = jax.random.PRNGKey(7)
    out, mask = substitute_transitions(jnp.asarray(z_q), jnp.asarray(transition), rng, prob)
    # The documented draws, re-derived from the same key.
    apply_rng, start_rng = jax.random.split(rng)
    apply = np.asarray(jax.random.uniform(apply_rng, (batch,)) < prob)
    start = np.asarray(jax.random.randint(start_rng, (batch,), 0, length - n + 1))
    np.testing.assert_array_equal(np.asarray(transition_draws(rng, batch, length, n, prob)[0]), apply)
    expected, expected_mask = np_substitute(z_q, transition, apply, start)
    assert out.shape == z_q.shape and mask.shape == (batch, length) and mask.dtype == jnp.bool_
    np.testing.assert_array_equal(np.asarray(out), expected)
    np.testing.assert_array_equal(np.asarray(mask), expected_mask)
    assert set(np.asarray(mask).sum(axis=1).tolist()) <= {0, n}
    if batch >= 16:
        assert 0 < apply.sum() < batch  # both cases occur


def test_prob_zero_is_identity_and_prob_one_always_substitutes():
    z_q, transition = random_inputs(32, 9, 2, seed=1)
    for seed in range(3):
        out, mask = substitute_transitions(jnp.asarray(z_q), jnp.asarray(transition), jax.random.PRNGKey(seed), 0.0)
        np.testing.assert_array_equal(np.asarray(out), z_q)
        assert not np.asarray(mask).any()
        out, mask = substitute_transitions(jnp.asarray(z_q), jnp.asarray(transition), jax.random.PRNGKey(seed), 1.0)
        out, mask = np.asarray(out), np.asarray(mask)
        assert (mask.sum(axis=1) == 2).all()
        for b in range(32):
            (steps,) = np.nonzero(mask[b])
            assert steps[1] == steps[0] + 1
            np.testing.assert_array_equal(out[b, steps], transition)
            np.testing.assert_array_equal(out[b, ~mask[b]], z_q[b, ~mask[b]])


def test_starts_cover_every_position_uniformly():
    z_q, transition = random_inputs(4000, 8, 3, seed=2, dim=1)
    _, mask = substitute_transitions(jnp.asarray(z_q), jnp.asarray(transition), jax.random.PRNGKey(3), 1.0)
    starts = np.argmax(np.asarray(mask), axis=1)
    counts = np.bincount(starts, minlength=8)
    assert counts[6:].sum() == 0 and (counts[:6] > 0).all()  # starts 0..Tz-n only
    np.testing.assert_allclose(counts[:6] / 4000, 1 / 6, atol=0.03)


def test_sequences_shorter_than_the_span_are_untouched():
    z_q, transition = random_inputs(5, 2, 3, seed=4)
    out, mask = substitute_transitions(jnp.asarray(z_q), jnp.asarray(transition), jax.random.PRNGKey(0), 1.0)
    np.testing.assert_array_equal(np.asarray(out), z_q)
    assert mask.shape == (5, 2) and not np.asarray(mask).any()


def test_gradients_reach_the_transition_vectors_only_inside_spans():
    z_q, transition = random_inputs(6, 8, 2, seed=5)
    rng = jax.random.PRNGKey(1)

    def total(z, t):
        return jnp.sum(substitute_transitions(z, t, rng, 1.0)[0] ** 2)

    grad_z, grad_t = jax.grad(total, argnums=(0, 1))(jnp.asarray(z_q), jnp.asarray(transition))
    _, mask = substitute_transitions(jnp.asarray(z_q), jnp.asarray(transition), rng, 1.0)
    mask = np.asarray(mask)
    np.testing.assert_allclose(np.asarray(grad_t), 2 * 6 * transition, rtol=1e-6)
    np.testing.assert_array_equal(np.asarray(grad_z)[mask], 0.0)
    np.testing.assert_allclose(np.asarray(grad_z)[~mask], 2 * z_q[~mask], rtol=1e-6)


def test_insert_transitions_layout():
    transition = np.arange(6, dtype=np.float32).reshape(2, 3)
    a, b = np.ones((3, 3), np.float32), 2 * np.ones((1, 3), np.float32)
    joined = np.asarray(insert_transitions([jnp.asarray(a), jnp.asarray(b)], jnp.asarray(transition)))
    np.testing.assert_array_equal(joined, np.concatenate([a, transition, b]))
    np.testing.assert_array_equal(np.asarray(insert_transitions([jnp.asarray(a)], jnp.asarray(transition))), a)


# ----------------------------------------------------------------------------- the model

def test_init_adds_only_the_transition_vectors():
    plain = VQVAE(MODEL, QUANTIZER)
    with_transition = VQVAE(MODEL, QUANTIZER, transition_latents=4)
    params0, extra0 = plain.init(jax.random.PRNGKey(0))
    params4, extra4 = with_transition.init(jax.random.PRNGKey(0))
    assert set(params4) == set(params0) | {"transition"} and "transition" not in params0
    assert params4["transition"].shape == (4, WIDTH)
    assert 0.5 * TRANSITION_INIT_STD < float(params4["transition"].std()) < 2 * TRANSITION_INIT_STD
    same = jax.tree_util.tree_map(np.array_equal, (params0, extra0),
                                        ({k: params4[k] for k in params0}, extra4))
    assert all(jax.tree_util.tree_leaves(same))
    with pytest.raises(AssertionError, match="no transition latents"):
        plain.transition(params0)
    for bad in (-1, 1.5, True):
        with pytest.raises(AssertionError, match="transition_latents"):  # built in code: a programmer error
            VQVAE(MODEL, QUANTIZER, transition_latents=bad)
        with pytest.raises(T2LMError, match=f"transition_latents must be a non-negative integer, got {bad!r}"):
            fields_from_mapping(VQVAE, {"model": MODEL, "quantizer": QUANTIZER, "transition_latents": bad},
                                "VQ-VAE bundle")  # read from a model folder's model.json


# ----------------------------------------------------------------------------- the loss

def small_config(num_latents=0, prob=0.5):
    config = tiny_training_config("unused")
    config.model.width = WIDTH
    config.model.code_dim = WIDTH
    config.quantizer.codebook_size = 16
    config.transition.num_latents = num_latents
    config.transition.prob = prob
    return config


def loss_outputs(vqvae, config, params, extra, batch, rng):
    """(loss, (extra, metrics)) of make_loss_fn, evaluated eagerly (the ops compile once for all models here,
    a jit would compile once per model)."""
    mean, std = np.zeros(263, np.float32), np.ones(263, np.float32)
    return jax.device_get(make_loss_fn(vqvae, mean, std, config)(params, extra, batch, rng))


def assert_trees_identical(a, b):
    assert jax.tree_util.tree_structure(a) == jax.tree_util.tree_structure(b)
    for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)):
        np.testing.assert_array_equal(x, y)


def test_loss_without_transitions_is_bit_identical_and_with_them_substitutes():
    config = small_config(num_latents=0)
    vqvae = build_vqvae(config)
    assert vqvae.transition_latents == 0
    # The model and config as they were before the ablation existed: no field, no config section.
    legacy_config = ml_collections.ConfigDict({k: v for k, v in config.to_dict().items() if k != "transition"})
    legacy = VQVAE(vqvae.model, vqvae.quantizer)
    assert transition_settings(legacy_config) == (0, 0.0) and build_vqvae(legacy_config) == legacy
    params, extra = legacy.init(jax.random.PRNGKey(0))
    assert_trees_identical(vqvae.init(jax.random.PRNGKey(0)), (params, extra))
    batch = {"motion": np.random.default_rng(0).normal(size=(4, 32, 263)).astype(np.float32)}
    rng = jax.random.PRNGKey(5)
    old = loss_outputs(legacy, legacy_config, params, extra, batch, rng)
    new = loss_outputs(vqvae, config, params, extra, batch, rng)
    assert "transition_fraction" not in new[1][1]
    assert_trees_identical(new, old)  # loss, new EMA state, every metric

    # n = 2 with prob 0: the same loss, EMA state and metrics (plus transition_fraction 0).
    config2 = small_config(num_latents=2, prob=0.0)
    vqvae2 = build_vqvae(config2)
    params2 = dict(params, transition=jnp.ones((2, WIDTH)))
    loss, (extra2, metrics) = loss_outputs(vqvae2, config2, params2, extra, batch, rng)
    assert metrics.pop("transition_fraction") == 0.0
    assert_trees_identical((loss, (extra2, metrics)), old)
    # prob 1: every sequence gets a span; the reconstruction changes, the quantizer side does not.
    config2.transition.prob = 1.0
    loss, (extra2, metrics) = loss_outputs(vqvae2, config2, params2, extra, batch, rng)
    assert metrics["transition_fraction"] == 1.0 and float(loss) != float(old[0])
    assert metrics["recon_loss"] != old[1][1]["recon_loss"]
    assert metrics["commitment_loss"] == old[1][1]["commitment_loss"]
    assert_trees_identical(extra2, old[1][0])


def test_bad_transition_settings_name_the_flag():
    with pytest.raises(T2LMError, match="--config.transition.num_latents"):
        build_vqvae(small_config(num_latents=-2))
    with pytest.raises(T2LMError, match="--config.transition.prob"):
        transition_settings(small_config(num_latents=2, prob=1.5))


# ----------------------------------------------------------------------------- training + checkpoint

@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    root = tmp_path_factory.mktemp("corpus") / "starter"
    build_starter_corpus(root, seed=3, per_family=3, per_pair=0, transitions=0, deepmimic=False, progress=False,
                         families=CORPUS_FAMILIES)
    return root


def test_training_run_checkpoints_and_restores_the_transition_vectors(corpus, tmp_path):
    config = tiny_training_config(corpus, total_steps=4, log_every=2, checkpoint_every=4)
    config.data.batch_size = 8
    config.data.val_items = 8
    config.model.width = WIDTH
    config.model.code_dim = WIDTH
    config.quantizer.codebook_size = 16
    config.transition.num_latents = 2
    config.transition.prob = 1.0
    state = jax.device_get(train_and_evaluate(config, tmp_path))
    trained = np.asarray(state.params["transition"])
    assert trained.shape == (2, WIDTH) and int(state.step) == 4

    def transition_moments(opt_state):  # Adam's moments of the [2, WIDTH] transition vectors
        return [np.asarray(leaf) for leaf in jax.tree_util.tree_leaves(opt_state) if np.shape(leaf) == (2, WIDTH)]

    moments = transition_moments(state.opt_state)
    assert len(moments) == 2 and all(np.abs(m).max() > 0 for m in moments)  # gradients reached them
    # Restore from disk into a shape-only target (no values to fall back on). The resume path of
    # `train_and_evaluate` itself is tested in test_vqvae_training.py; a second run here would recompile.
    target = jax.tree_util.tree_map(lambda leaf: jax.ShapeDtypeStruct(np.shape(leaf), np.asarray(leaf).dtype), state)
    with Checkpointer(tmp_path) as checkpointer:
        assert checkpointer.latest_step() == 4
        restored = jax.device_get(checkpointer.restore_latest(target))
    assert int(restored.step) == 4
    np.testing.assert_array_equal(np.asarray(restored.params["transition"]), trained)
    assert_trees_identical((restored.params, restored.extra), (state.params, state.extra))
    assert_trees_identical(transition_moments(restored.opt_state), moments)
    # A crop too short for the span is a flag error, not a silent no-op.
    config.transition.num_latents = config.data.window // FRAMES
    with pytest.raises(T2LMError, match="--config.transition.num_latents"):
        train_and_evaluate(config, tmp_path / "short")


# ----------------------------------------------------------------------------- long-term decode

@pytest.fixture(scope="module")
def model():
    """Tiny VQ-VAE with 2 transition latents; codebooks and transition vectors N(0, 1), decoder x1.5."""
    vqvae = VQVAE(MODEL, QUANTIZER, transition_latents=2)
    params, extra = vqvae.init(jax.random.PRNGKey(0))
    params["codebooks"] = jax.random.normal(jax.random.PRNGKey(1), params["codebooks"].shape)
    params["transition"] = jax.random.normal(jax.random.PRNGKey(2), params["transition"].shape)
    params["decoder"] = jax.tree_util.tree_map(lambda leaf: 1.5 * leaf, params["decoder"])
    return vqvae, params, extra


def random_codes(length, seed):
    return np.random.default_rng(seed).integers(0, 16, size=(length, 2)).astype(np.int32)


def np_latents(codes, codebooks):
    """codes [Tz, K] -> [Tz, d]: entry codes[t, k] of book k, chunks concatenated."""
    return np.concatenate([codebooks[k][codes[:, k]] for k in range(codebooks.shape[0])], axis=-1)


def decoder_of(vqvae, params, extra):
    return MotionDecoder.of(vqvae, params, extra, np.zeros(263, np.float32), np.ones(263, np.float32))


def test_transition_decode_equals_decoding_the_hand_built_sequence(model):
    vqvae, params, extra = model
    segments = [random_codes(n, seed) for seed, n in enumerate([5, 3, 7])]
    decoder = decoder_of(vqvae, params, extra)
    assert decoder.transition_latents == 2
    features, bounds = decoder.decode(segments, "transition")
    codebooks, transition = np.asarray(params["codebooks"]), np.asarray(params["transition"])
    pieces = [np_latents(segments[0], codebooks), transition, np_latents(segments[1], codebooks), transition,
              np_latents(segments[2], codebooks)]
    latents = np.concatenate(pieces)
    assert latents.shape == (5 + 3 + 7 + 2 * 2, WIDTH)
    expected = np.asarray(vqvae.decode_latents(params, jnp.asarray(latents)[None])[0])
    assert features.shape == (FRAMES * (15 + 4), 263) and features.dtype == np.float32
    np.testing.assert_allclose(features, expected, atol=1e-6, rtol=0)
    assert bounds == [(0, 20), (28, 40), (48, 76)]
    # The transition frames differ from a plain concatenation's junction (they decode other latents).
    concat, _ = decoder.decode(segments, "concat")
    assert np.abs(features[:20] - concat[:20]).max() > 1e-3


def test_transition_decode_single_segment_is_the_plain_decode(model):
    decoder = decoder_of(*model)
    codes = random_codes(6, 11)
    features, bounds = decoder.decode([codes], "transition")
    concat, concat_bounds = decoder.decode([codes], "concat")
    np.testing.assert_allclose(features, concat, atol=1e-6, rtol=0)
    assert bounds == concat_bounds == [(0, 24)]


def test_transition_decode_needs_transition_latents(model):
    vqvae, params, extra = model
    plain = dataclasses.replace(vqvae, transition_latents=0)
    with pytest.raises(T2LMError, match="transition_latents=0"):
        decoder_of(plain, params, extra).decode([random_codes(3, 0), random_codes(3, 1)], "transition")
    without = {k: v for k, v in params.items() if k != "transition"}
    with pytest.raises(AssertionError, match="'transition'"):  # a model folder's loader checks its tensors
        decoder_of(vqvae, without, extra)
    with pytest.raises(T2LMError, match="segment 1"):
        decoder_of(vqvae, params, extra).decode([random_codes(3, 0), np.zeros((2, 3), np.int32)], "transition")