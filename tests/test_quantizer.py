"""Product quantizer against numpy reference math (brute-force nearest neighbours, EMA re-statement)."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from t2lm_jax.errors import T2LMError
from t2lm_jax.models import quantizer as vq
from t2lm_jax.models.configs import fields_from_mapping

ATOL = 1e-5  # float32 arithmetic on unit-scale values

# Jitted entry points: one compilation per shape keeps the file fast (eager dispatch compiles every op).
quantize = jax.jit(vq.quantize, static_argnums=2)
latents_to_codes = jax.jit(vq.latents_to_codes)
ema_update = jax.jit(vq.ema_update, static_argnums=3)
ema_state_from_batch = jax.jit(vq.ema_state_from_batch, static_argnums=1)


# ---------------------------------------------------------------------------------------------------------
# numpy references, written from the definitions


def np_codes(z, books):
    """Brute force: for every step and book, the index of the entry with the smallest squared distance."""
    z = np.asarray(z, np.float64)
    books = np.asarray(books, np.float64)
    num_books, size, width = books.shape
    rows = z.reshape(-1, num_books * width)
    out = np.empty((rows.shape[0], num_books), np.int64)
    for n in range(rows.shape[0]):
        for k in range(num_books):
            chunk = rows[n, k * width:(k + 1) * width]
            dist = [np.sum((chunk - books[k, c]) ** 2) for c in range(size)]
            out[n, k] = int(np.argmin(dist))
    return out.reshape(z.shape[:-1] + (num_books,))


def np_decode(codes, books):
    books = np.asarray(books, np.float64)
    num_books = books.shape[0]
    parts = [books[k][codes[..., k]] for k in range(num_books)]
    return np.concatenate(parts, axis=-1)


def np_perplexity(hist):
    out = []
    for row in np.asarray(hist, np.float64):
        p = row / row.sum() if row.sum() > 0 else row
        p = p[p > 0]
        out.append(np.exp(-np.sum(p * np.log(p))))
    return np.array(out)


def np_histogram(codes, size, mask=None):
    num_books = codes.shape[-1]
    flat = codes.reshape(-1, num_books)
    weight = np.ones(flat.shape[0]) if mask is None else np.asarray(mask, np.float64).reshape(-1)
    hist = np.zeros((num_books, size))
    for n in range(flat.shape[0]):
        for k in range(num_books):
            hist[k, flat[n, k]] += weight[n]
    return hist


def np_ema(state, z, codes, decay, eps, threshold, replacement_rows, mask=None):
    """EMA re-statement: counts/sums, Laplace-smoothed normalisation, reset of entries below threshold."""
    books = np.asarray(state["codebooks"], np.float64)
    num_books, size, width = books.shape
    rows = np.asarray(z, np.float64).reshape(-1, num_books, width)
    flat_codes = np.asarray(codes).reshape(-1, num_books)
    weight = np.ones(rows.shape[0]) if mask is None else np.asarray(mask, np.float64).reshape(-1)
    counts = np.zeros((num_books, size))
    sums = np.zeros((num_books, size, width))
    for n in range(rows.shape[0]):
        for k in range(num_books):
            counts[k, flat_codes[n, k]] += weight[n]
            sums[k, flat_codes[n, k]] += weight[n] * rows[n, k]
    cluster = decay * np.asarray(state["cluster_size"], np.float64) + (1 - decay) * counts
    embed = decay * np.asarray(state["embed_sum"], np.float64) + (1 - decay) * sums
    new_books = np.empty_like(embed)
    for k in range(num_books):
        total = cluster[k].sum()
        smooth = (cluster[k] + eps) / (total + size * eps) * total
        new_books[k] = embed[k] / smooth[:, None]
    dead = cluster < threshold
    for k in range(num_books):
        for c in range(size):
            if dead[k, c]:
                chunk = rows[replacement_rows[k, c], k]
                new_books[k, c] = chunk
                embed[k, c] = chunk
                cluster[k, c] = 1.0
    return new_books, cluster, embed, dead.sum(axis=1)


def random_setup(seed, lead=(3, 7), num_books=2, size=16, dim=8):
    rng = np.random.default_rng(seed)
    z = rng.normal(size=lead + (dim,)).astype(np.float32)
    books = rng.normal(size=(num_books, size, dim // num_books)).astype(np.float32)
    config = vq.QuantizerConfig(num_books=num_books, codebook_size=size, code_dim=dim, beta=0.25)
    return z, books, config


# ---------------------------------------------------------------------------------------------------------
# config


def test_config_validates():
    assert vq.QuantizerConfig().chunk_dim == 256  # paper K=2, d=512
    assert vq.QuantizerConfig(num_books=1, codebook_size=512, code_dim=512).chunk_dim == 512  # T2M-GPT
    # built in code, a bad value is a programmer error; read from a user (config, model.json), a T2LMError
    with pytest.raises(AssertionError, match="code_dim=10.*num_books=3"):
        vq.QuantizerConfig(num_books=3, code_dim=10)
    with pytest.raises(AssertionError, match="ema_decay"):
        vq.QuantizerConfig(ema_decay=1.0)
    with pytest.raises(T2LMError, match="quantizer config: code_dim=10 is not divisible by num_books=3"):
        fields_from_mapping(vq.QuantizerConfig, {"num_books": 3, "code_dim": 10}, "quantizer")
    for bad, message in [({"num_books": 0}, "num_books must be >= 1, got 0"),
                         ({"codebook_size": 0}, "codebook_size must be >= 1, got 0"),
                         ({"ema_decay": 1.0}, r"ema_decay must be in \[0, 1\), got 1.0"),
                         ({"eps": 0.0}, "eps > 0"), ({"beta": -1.0}, "beta=-1.0")]:
        with pytest.raises(T2LMError, match=message):
            fields_from_mapping(vq.QuantizerConfig, bad, "quantizer")
    assert fields_from_mapping(vq.QuantizerConfig, {"num_books": 4, "code_dim": 8}, "quantizer") == {
        "num_books": 4, "code_dim": 8}
    hash(vq.QuantizerConfig())  # usable as a jit static argument


def test_init_shapes_and_range():
    config = vq.QuantizerConfig(num_books=2, codebook_size=8, code_dim=6)
    books = vq.init_codebooks(jax.random.PRNGKey(0), config)
    assert books.shape == (2, 8, 3) and books.dtype == jnp.float32
    assert float(jnp.max(jnp.abs(books))) <= 1.0 / 8
    state = vq.init_ema_state(books)
    assert state["cluster_size"].shape == (2, 8) and state["embed_sum"].shape == (2, 8, 3)
    np.testing.assert_array_equal(state["cluster_size"], 1.0)
    np.testing.assert_array_equal(state["embed_sum"], books)
    assert not bool(state["initialised"])


# ---------------------------------------------------------------------------------------------------------
# nearest neighbours, decode path, product split


def test_codes_match_brute_force_and_are_int32():
    z, books, config = random_setup(0, lead=(4, 9), size=32, dim=12, num_books=3)
    out = quantize(jnp.asarray(z), jnp.asarray(books), config)
    assert out.codes.dtype == jnp.int32 and out.codes.shape == (4, 9, 3)
    np.testing.assert_array_equal(np.asarray(out.codes), np_codes(z, books))
    np.testing.assert_array_equal(np.asarray(latents_to_codes(jnp.asarray(z), jnp.asarray(books))),
                                  np_codes(z, books))
    np.testing.assert_allclose(np.asarray(out.z_q), np_decode(np_codes(z, books), books), atol=ATOL)


def test_codes_to_latents_roundtrip():
    _, books, _ = random_setup(1, size=10, dim=8)
    codes = np.random.default_rng(1).integers(0, 10, size=(5, 3, 2)).astype(np.int32)
    latents = vq.codes_to_latents(jnp.asarray(codes), jnp.asarray(books))
    assert latents.shape == (5, 3, 8)
    np.testing.assert_allclose(np.asarray(latents), np_decode(codes, books), atol=0)
    # a latent that is exactly a codebook entry maps back to its code
    np.testing.assert_array_equal(np.asarray(latents_to_codes(latents, jnp.asarray(books))), codes)


def test_product_split_book_k_sees_chunk_k():
    z, books, config = random_setup(2, lead=(20,), num_books=2, size=16, dim=8)
    full = quantize(jnp.asarray(z), jnp.asarray(books), config).codes
    single = vq.QuantizerConfig(num_books=1, codebook_size=16, code_dim=4)
    for k in range(2):
        alone = quantize(jnp.asarray(z[:, 4 * k:4 * (k + 1)]), jnp.asarray(books[k:k + 1]), single).codes
        np.testing.assert_array_equal(np.asarray(full[:, k]), np.asarray(alone[:, 0]))
    # changing book 1 or chunk 1 never changes the codes of book 0
    shuffled = books.copy()
    shuffled[1] = shuffled[1][::-1]
    z_other = z.copy()
    z_other[:, 4:] = np.random.default_rng(3).normal(size=(20, 4))
    for z_, b_ in [(z, shuffled), (z_other, books)]:
        codes = quantize(jnp.asarray(z_), jnp.asarray(b_), config).codes
        np.testing.assert_array_equal(np.asarray(codes[:, 0]), np.asarray(full[:, 0]))


def test_single_codebook_t2m_gpt_shape():
    """K=1, C=512, d=512: plain VQ (nearest full-width vector)."""
    rng = np.random.default_rng(4)
    config = vq.QuantizerConfig(num_books=1, codebook_size=512, code_dim=512, beta=0.02)
    z = rng.normal(size=(2, 6, 512)).astype(np.float32)
    book = rng.normal(size=(512, 512)).astype(np.float32)
    out = quantize(jnp.asarray(z), jnp.asarray(book[None]), config)
    rows = z.reshape(-1, 512).astype(np.float64)
    dist = ((rows[:, None, :] - book[None].astype(np.float64)) ** 2).sum(-1)
    expected = dist.argmin(1).reshape(2, 6)
    np.testing.assert_array_equal(np.asarray(out.codes[..., 0]), expected)
    z_hat = book[expected].astype(np.float64)
    mse = np.mean((z - z_hat) ** 2)
    np.testing.assert_allclose(float(out.codebook_loss), mse, rtol=1e-5)
    np.testing.assert_allclose(float(out.commitment_loss), 0.02 * mse, rtol=1e-5)


# ---------------------------------------------------------------------------------------------------------
# losses, straight-through estimator, metrics


def test_losses_and_metrics_match_numpy():
    z, books, config = random_setup(5, lead=(6, 5), size=8)
    out = quantize(jnp.asarray(z), jnp.asarray(books), config)
    codes = np_codes(z, books)
    mse = np.mean((z.astype(np.float64) - np_decode(codes, books)) ** 2)
    np.testing.assert_allclose(float(out.codebook_loss), mse, rtol=1e-5)
    np.testing.assert_allclose(float(out.commitment_loss), 0.25 * mse, rtol=1e-5)
    np.testing.assert_allclose(float(out.loss), 1.25 * mse, rtol=1e-5)
    hist = np_histogram(codes, 8)
    np.testing.assert_allclose(np.asarray(out.usage), (hist > 0).mean(1), atol=0)
    np.testing.assert_allclose(np.asarray(out.perplexity), np_perplexity(hist), rtol=1e-5)
    # EMA mode: only the commitment term is a loss
    ema_out = quantize(jnp.asarray(z), jnp.asarray(books), dataclasses.replace(config, ema=True))
    np.testing.assert_allclose(float(ema_out.loss), 0.25 * mse, rtol=1e-5)


def test_perplexity_and_usage_helpers():
    counts = jnp.array([[4.0, 0.0, 0.0, 0.0], [1.0, 1.0, 1.0, 1.0], [3.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]])
    ppl, usage = jax.jit(lambda c: (vq.perplexity(c), vq.usage_fraction(c)))(counts)
    np.testing.assert_allclose(np.asarray(ppl)[:3], np_perplexity(np.asarray(counts)[:3]), rtol=1e-6)
    np.testing.assert_allclose(np.asarray(ppl), [1.0, 4.0, np_perplexity([[3.0, 1.0]])[0], 1.0], rtol=1e-6)
    np.testing.assert_allclose(np.asarray(usage), [0.25, 1.0, 0.5, 0.0])


def test_straight_through_gradients():
    z, books, config = random_setup(6, lead=(4, 3), size=8)
    w = np.random.default_rng(6).normal(size=z.shape).astype(np.float32)
    z_j, books_j, w_j = jnp.asarray(z), jnp.asarray(books), jnp.asarray(w)

    def through_zq(z_, b_):
        return jnp.sum(w_j * quantize(z_, b_, config).z_q)

    grad_z, grad_books = jax.jit(jax.grad(through_zq, argnums=(0, 1)))(z_j, books_j)
    np.testing.assert_allclose(np.asarray(grad_z), w, atol=1e-6)  # identity
    np.testing.assert_array_equal(np.asarray(grad_books), 0.0)  # no codebook gradient through z_q

    codes = np_codes(z, books)
    z_hat = np_decode(codes, books)
    size = z.size
    loss_grad = jax.jit(jax.grad(lambda a, b, name: getattr(quantize(a, b, config), name), argnums=(0, 1)),
                        static_argnums=2)
    g_z_cb, g_b_cb = loss_grad(z_j, books_j, "codebook_loss")
    np.testing.assert_array_equal(np.asarray(g_z_cb), 0.0)
    expected_books = np.zeros(books.shape)
    rows_hat = (z_hat - z).reshape(-1, 2, 4)
    flat_codes = codes.reshape(-1, 2)
    for n in range(rows_hat.shape[0]):
        for k in range(2):
            expected_books[k, flat_codes[n, k]] += 2.0 * rows_hat[n, k] / size
    np.testing.assert_allclose(np.asarray(g_b_cb), expected_books, atol=1e-6)

    g_z_cm, g_b_cm = loss_grad(z_j, books_j, "commitment_loss")
    np.testing.assert_array_equal(np.asarray(g_b_cm), 0.0)
    np.testing.assert_allclose(np.asarray(g_z_cm), 0.25 * 2.0 * (z - z_hat) / size, atol=1e-6)


def test_mask_excludes_padded_steps():
    z, books, config = random_setup(7, lead=(3, 6), size=8)
    mask = np.zeros((3, 6), bool)
    mask[0, :4] = mask[1, :6] = mask[2, :1] = True
    z_pad = z.copy()
    z_pad[~mask] = 1e3  # garbage in padded steps must not reach losses or statistics
    out = quantize(jnp.asarray(z_pad), jnp.asarray(books), config, mask=jnp.asarray(mask))
    valid = quantize(jnp.asarray(z[mask]), jnp.asarray(books), config)
    for name in ("codebook_loss", "commitment_loss", "loss", "usage", "perplexity"):
        np.testing.assert_allclose(np.asarray(getattr(out, name)), np.asarray(getattr(valid, name)), rtol=1e-6)
    np.testing.assert_array_equal(np.asarray(out.codes)[mask], np.asarray(valid.codes))
    hist = np_histogram(np_codes(z_pad, books), 8, mask)
    np.testing.assert_allclose(np.asarray(vq.code_histogram(out.codes, 8, jnp.asarray(mask))), hist)
    # padded steps get no gradient from the losses
    grad = jax.jit(jax.grad(lambda a: vq.quantize(a, jnp.asarray(books), config, jnp.asarray(mask)).loss))(
        jnp.asarray(z_pad))
    np.testing.assert_array_equal(np.asarray(grad)[~mask], 0.0)


def test_jit_and_vmap():
    z, books, config = random_setup(8, lead=(4, 5), size=8)
    mask = jnp.asarray(np.random.default_rng(8).random((4, 5)) > 0.3)
    eager = quantize(jnp.asarray(z), jnp.asarray(books), config, mask)
    jitted = jax.jit(vq.quantize, static_argnums=2)(jnp.asarray(z), jnp.asarray(books), config, mask)
    for a, b in zip(eager, jitted):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-6)
    per_example = jax.vmap(lambda a, m: vq.quantize(a, jnp.asarray(books), config, m))(jnp.asarray(z), mask)
    assert per_example.codes.shape == (4, 5, 2) and per_example.codes.dtype == jnp.int32
    np.testing.assert_array_equal(np.asarray(per_example.codes), np.asarray(eager.codes))
    z_hat = np_decode(np_codes(z, books), books)
    for i in range(4):
        m = np.asarray(mask[i])
        expected = 0.25 * np.mean((z[i][m] - z_hat[i][m]) ** 2)
        np.testing.assert_allclose(float(per_example.commitment_loss[i]), expected, rtol=1e-5)
    decoded = jax.jit(jax.vmap(vq.codes_to_latents, in_axes=(0, None)))(eager.codes, jnp.asarray(books))
    np.testing.assert_allclose(np.asarray(decoded), np.asarray(eager.z_q), atol=ATOL)


# ---------------------------------------------------------------------------------------------------------
# EMA update and dead-code reset


def ema_setup(seed, threshold=0.5, lead=(4, 6), size=8, dim=8):
    z, books, _ = random_setup(seed, lead=lead, size=size, dim=dim)
    config = vq.QuantizerConfig(num_books=2, codebook_size=size, code_dim=dim, ema=True, ema_decay=0.9,
                                dead_code_threshold=threshold, eps=1e-5)
    rng = np.random.default_rng(seed + 100)
    state = vq.init_ema_state(jnp.asarray(books), initialised=True)
    state["cluster_size"] = jnp.asarray(rng.uniform(0.0, 2.0, size=(2, size)).astype(np.float32))
    state["embed_sum"] = jnp.asarray(books * np.asarray(state["cluster_size"])[..., None])
    return z, config, state


def test_ema_update_matches_numpy_with_explicit_resets():
    z, config, state = ema_setup(9, threshold=1.0)
    codes = latents_to_codes(jnp.asarray(z), state["codebooks"])
    rows = np.random.default_rng(9).integers(0, 24, size=(2, 8))
    new, metrics = ema_update(state, jnp.asarray(z), codes, config, jax.random.PRNGKey(0),
                                 reset_indices=jnp.asarray(rows))
    books, cluster, embed, resets = np_ema(state, z, np.asarray(codes), 0.9, 1e-5, 1.0, rows)
    assert resets.sum() > 0  # the setup exercises the reset path
    np.testing.assert_allclose(np.asarray(new["codebooks"]), books, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(np.asarray(new["cluster_size"]), cluster, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(np.asarray(new["embed_sum"]), embed, rtol=1e-5, atol=1e-6)
    np.testing.assert_array_equal(np.asarray(metrics["resets"]), resets)
    assert int(metrics["resets_total"]) == resets.sum()
    assert bool(new["initialised"])


def test_ema_update_without_resets_and_running_metrics():
    z, config, state = ema_setup(10, threshold=0.0)
    codes = latents_to_codes(jnp.asarray(z), state["codebooks"])
    new, metrics = ema_update(state, jnp.asarray(z), codes, config, jax.random.PRNGKey(1))
    books, cluster, embed, _ = np_ema(state, z, np.asarray(codes), 0.9, 1e-5, 0.0, None)
    np.testing.assert_allclose(np.asarray(new["codebooks"]), books, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(np.asarray(new["cluster_size"]), cluster, rtol=1e-5, atol=1e-6)
    np.testing.assert_array_equal(np.asarray(metrics["resets"]), 0)
    np.testing.assert_allclose(np.asarray(metrics["ema_perplexity"]), np_perplexity(cluster), rtol=1e-5)
    np.testing.assert_allclose(np.asarray(metrics["ema_usage"]), np.mean(cluster >= 0.0, axis=1))


def test_ema_random_resets_use_valid_batch_chunks():
    """Statistics independent of the random choice: which entries reset, and that each is a valid chunk."""
    z, config, state = ema_setup(11, threshold=1.0, lead=(5, 8))
    mask = np.ones((5, 8), bool)
    mask[3:, 4:] = False
    z[~mask] = 1e3
    codes = latents_to_codes(jnp.asarray(z), state["codebooks"])
    new, metrics = jax.jit(vq.ema_update, static_argnums=3)(
        state, jnp.asarray(z), codes, config, jax.random.PRNGKey(2), jnp.asarray(mask))
    _, cluster_np, _, resets = np_ema(state, z, np.asarray(codes), 0.9, 1e-5, 0.0, None, mask)
    dead = cluster_np < 1.0
    np.testing.assert_array_equal(np.asarray(metrics["resets"]), dead.sum(1))
    assert dead.sum() > 0
    valid_chunks = z[mask].reshape(-1, 2, 4)
    books = np.asarray(new["codebooks"])
    for k in range(2):
        picked = []
        for c in np.flatnonzero(dead[k]):
            match = np.flatnonzero(np.all(np.isclose(valid_chunks[:, k], books[k, c]), axis=1))
            assert match.size >= 1, (k, c)
            picked.append(match[0])
            np.testing.assert_allclose(np.asarray(new["embed_sum"])[k, c], books[k, c])
            assert float(new["cluster_size"][k, c]) == 1.0
        assert len(set(picked)) == len(picked)  # drawn without replacement (32 valid rows >= 8 entries)
    # a different rng changes the choice but not the statistics
    _, metrics2 = ema_update(state, jnp.asarray(z), codes, config, jax.random.PRNGKey(3), jnp.asarray(mask))
    np.testing.assert_array_equal(np.asarray(metrics2["resets"]), np.asarray(metrics["resets"]))


def test_ema_mask_equals_valid_subset():
    z, config, state = ema_setup(12, threshold=0.5)
    mask = np.random.default_rng(12).random((4, 6)) > 0.4
    z_pad = z.copy()
    z_pad[~mask] = -1e3
    codes = latents_to_codes(jnp.asarray(z_pad), state["codebooks"])
    valid_rows = np.flatnonzero(mask.reshape(-1))
    local = np.random.default_rng(0).integers(0, valid_rows.size, size=(2, 8))
    masked, m1 = ema_update(state, jnp.asarray(z_pad), codes, config, jax.random.PRNGKey(0),
                               jnp.asarray(mask), reset_indices=jnp.asarray(valid_rows[local]))
    subset, m2 = ema_update(state, jnp.asarray(z[mask]), codes[jnp.asarray(mask)], config,
                               jax.random.PRNGKey(0), reset_indices=jnp.asarray(local))
    for key in ("codebooks", "cluster_size", "embed_sum"):
        np.testing.assert_allclose(np.asarray(masked[key]), np.asarray(subset[key]), rtol=1e-5, atol=1e-6)
    for key in m1:
        np.testing.assert_allclose(np.asarray(m1[key]), np.asarray(m2[key]), rtol=1e-6)


def test_ema_update_requires_ema_config():
    z, config, state = ema_setup(13)
    with pytest.raises(AssertionError, match="ema=True"):
        ema_update(state, jnp.asarray(z), jnp.zeros((4, 6, 2), jnp.int32),
                      vq.QuantizerConfig(num_books=2, codebook_size=8, code_dim=8), jax.random.PRNGKey(0))


def test_ema_state_from_batch_and_lazy_init():
    config = vq.QuantizerConfig(num_books=2, codebook_size=8, code_dim=6, ema=True)
    rng = np.random.default_rng(14)
    z = rng.normal(size=(3, 5, 6)).astype(np.float32)
    mask = np.ones((3, 5), bool)
    mask[2, 2:] = False
    z[~mask] = 1e3
    state = ema_state_from_batch(jnp.asarray(z), config, jax.random.PRNGKey(4), jnp.asarray(mask))
    assert bool(state["initialised"])
    books = np.asarray(state["codebooks"])
    valid = z[mask].reshape(-1, 2, 3)
    for k in range(2):
        idx = [np.flatnonzero(np.all(np.isclose(valid[:, k], e), axis=1)) for e in books[k]]
        assert all(i.size == 1 for i in idx)
        assert len({int(i[0]) for i in idx}) == 8  # distinct rows
    np.testing.assert_array_equal(np.asarray(state["cluster_size"]), 1.0)
    np.testing.assert_array_equal(np.asarray(state["embed_sum"]), books)

    # fewer valid steps than entries: rows repeat, perturbed by small noise
    small = ema_state_from_batch(jnp.asarray(z[:1, :3]), config, jax.random.PRNGKey(5))
    small_books = np.asarray(small["codebooks"])
    assert np.abs(small_books).max() < 10
    assert len({tuple(np.round(e, 6)) for e in small_books[0]}) == 8
    dist = np.min(np.abs(small_books[0][:, None] - z[0, :3, None, :3].transpose(1, 0, 2)).max(-1), axis=1)
    assert dist.max() < 0.1

    # lazy init: replaces an uninitialised state, keeps an initialised one (and works under jit)
    fresh = vq.init_ema_state(vq.init_codebooks(jax.random.PRNGKey(6), config))
    lazy = jax.jit(vq.maybe_init_from_batch, static_argnums=2)
    inited = lazy(fresh, jnp.asarray(z), config, jax.random.PRNGKey(4), jnp.asarray(mask))
    np.testing.assert_array_equal(np.asarray(inited["codebooks"]), books)
    assert bool(inited["initialised"])
    kept = lazy(inited, jnp.asarray(z) * 2, config, jax.random.PRNGKey(7), jnp.asarray(mask))
    np.testing.assert_array_equal(np.asarray(kept["codebooks"]), books)


def test_ema_training_loop_reduces_distortion():
    """A jitted init → quantize → EMA-update loop fits clustered data (4 clusters per book, 8 entries)."""
    config = vq.QuantizerConfig(num_books=2, codebook_size=8, code_dim=4, ema=True, ema_decay=0.8)
    centres = np.random.default_rng(15).normal(size=(2, 4, 2)) * 3

    def batch(step):
        r = np.random.default_rng(step)
        picks = r.integers(0, 4, size=(64, 2))
        chunks = centres[np.arange(2), picks] + 0.05 * r.normal(size=(64, 2, 2))
        return jnp.asarray(chunks.reshape(64, 4).astype(np.float32))

    @jax.jit
    def step(state, z, rng):
        init_rng, reset_rng = jax.random.split(rng)
        state = vq.maybe_init_from_batch(state, z, config, init_rng)
        out = vq.quantize(z, state["codebooks"], config)
        state, metrics = vq.ema_update(state, z, out.codes, config, reset_rng)
        return state, out.commitment_loss, metrics

    state = vq.init_ema_state(vq.init_codebooks(jax.random.PRNGKey(0), config))
    losses = []
    for s in range(60):
        state, loss, metrics = step(state, batch(s), jax.random.fold_in(jax.random.PRNGKey(1), s))
        losses.append(float(loss))
    assert losses[-1] < 0.02 * 0.005  # β · 2 × the within-cluster variance 0.0025
    assert losses[-1] < 0.1 * losses[0]
    assert float(jnp.min(metrics["ema_usage"])) == 1.0
