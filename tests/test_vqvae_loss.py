"""Tests of t2lm_jax.models.vqvae_loss against numpy re-statements."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import ml_collections
import numpy as np
import pytest

from t2lm_jax.errors import T2LMError
from t2lm_jax.models.quantizer import QuantizerConfig
from t2lm_jax.models.vqvae import VQVAE, VQVAEConfig
from t2lm_jax.models.vqvae_loss import reconstruction_loss
from t2lm_jax.motion.representation import FeatureLayout, features_to_joints
from t2lm_jax.train.vqvae import make_loss_fn

D = 263
LAYOUT = FeatureLayout(22)
B, T = 3, 16


@pytest.fixture(scope="module")
def case():
    rng = np.random.default_rng(0)
    mean = rng.normal(scale=0.1, size=D).astype(np.float32)
    std = rng.uniform(0.02, 0.3, size=D).astype(np.float32)
    target = rng.normal(size=(B, T, D)).astype(np.float32)
    pred = (target + rng.normal(scale=0.7, size=(B, T, D))).astype(np.float32)
    mask = np.ones((B, T), np.float32)
    mask[1, 10:] = 0.0
    mask[2, 5:] = 0.0
    return pred, target, mean, std, mask


def _np_loss(diff, kind):
    a = np.abs(diff)
    return a if kind == "l1" else np.where(a < 1.0, 0.5 * diff ** 2, a - 0.5)


def _np_masked_mean(values, mask):
    """Mean over the entries of the frames with mask 1, by boolean selection."""
    return values[mask.astype(bool)].mean() if mask is not None else values.mean()


def _np_joints(features_norm, mean, std):
    return features_to_joints(np.asarray(features_norm, np.float32) * std + mean).astype(np.float64)


@pytest.mark.parametrize("kind", ["l1", "smooth_l1"])
@pytest.mark.parametrize("use_mask", [False, True])
@pytest.mark.parametrize("velocity_source", ["local_velocity", "joints", "t2m_gpt"])
def test_terms_match_numpy(case, kind, use_mask, velocity_source):
    pred, target, mean, std, mask = case
    mask = mask if use_mask else None
    weights = {"features": 1.0, "joints": 2.0, "velocity": 0.5, "pose": 1.5}
    loss, metrics = reconstruction_loss(pred, target, mean, std, weights=weights, kind=kind, mask=mask,
                                        velocity_source=velocity_source)
    features = _np_masked_mean(_np_loss(pred - target, kind), mask)
    pj, tj = _np_joints(pred, mean, std), _np_joints(target, mean, std)
    joints = _np_masked_mean(_np_loss(pj - tj, kind), mask)
    if velocity_source == "joints":
        step_mask = None if mask is None else mask[:, 1:] * mask[:, :-1]
        velocity = _np_masked_mean(_np_loss(np.diff(pj, axis=1) - np.diff(tj, axis=1), kind), step_mask)
    else:
        start = 4 + 9 * 21 if velocity_source == "local_velocity" else 4
        width = 3 * 22 if velocity_source == "local_velocity" else 3 * 21
        channels = slice(start, start + width)
        velocity = _np_masked_mean(_np_loss(pred[..., channels] - target[..., channels], kind), mask)
    mpjpe = 1000.0 * _np_masked_mean(np.linalg.norm(pj - tj, axis=-1), mask)
    aligned = (pj - pj[..., :1, :]) - (tj - tj[..., :1, :])
    mpjpe_aligned = 1000.0 * _np_masked_mean(np.linalg.norm(aligned, axis=-1), mask)
    pose = _np_masked_mean(aligned ** 2, mask)  # squared error whatever the kind
    np.testing.assert_allclose(metrics["pose"], pose, rtol=1e-4)
    np.testing.assert_allclose(metrics["features"], features, rtol=1e-5)
    np.testing.assert_allclose(metrics["joints"], joints, rtol=1e-4)
    np.testing.assert_allclose(metrics["velocity"], velocity, rtol=1e-4)
    np.testing.assert_allclose(loss, features + 2.0 * joints + 0.5 * velocity + 1.5 * pose, rtol=1e-4)
    np.testing.assert_allclose(metrics["loss"], loss)
    np.testing.assert_allclose(metrics["mpjpe_mm"], mpjpe, rtol=1e-4)
    np.testing.assert_allclose(metrics["mpjpe_root_aligned_mm"], mpjpe_aligned, rtol=1e-4)


def test_velocity_channel_slices():
    assert LAYOUT.local_velocity == slice(193, 259)
    assert LAYOUT.ric == slice(4, 67)


def test_zero_error_gives_zero_loss(case):
    _, target, mean, std, mask = case
    for velocity_source in ("local_velocity", "joints"):
        loss, metrics = reconstruction_loss(target, target, mean, std, kind="smooth_l1", mask=mask,
                                            velocity_source=velocity_source)
        for name, value in metrics.items():
            assert float(value) == 0.0, name
        assert float(loss) == 0.0


def test_padding_does_not_change_masked_loss(case):
    pred, target, mean, std, mask = case
    changed = pred.copy()
    changed[mask == 0] += 5.0  # only padded frames (at the ends) change
    for velocity_source in ("local_velocity", "joints"):
        a, ma = reconstruction_loss(pred, target, mean, std, mask=mask, velocity_source=velocity_source)
        b, mb = reconstruction_loss(changed, target, mean, std, mask=mask, velocity_source=velocity_source)
        np.testing.assert_allclose(a, b, rtol=1e-6)
        np.testing.assert_allclose(ma["mpjpe_mm"], mb["mpjpe_mm"], rtol=1e-6)


def test_jit_and_gradient(case):
    pred, target, mean, std, mask = case

    @functools.partial(jax.jit, static_argnames=("kind", "velocity_source"))
    def loss_fn(p, kind, velocity_source):
        return reconstruction_loss(p, target, mean, std, kind=kind, mask=mask, velocity_source=velocity_source)

    for kind, velocity_source in (("l1", "joints"), ("smooth_l1", "local_velocity")):
        eager, _ = reconstruction_loss(pred, target, mean, std, kind=kind, mask=mask,
                                       velocity_source=velocity_source)
        jitted, _ = loss_fn(jnp.asarray(pred), kind, velocity_source)
        np.testing.assert_allclose(jitted, eager, rtol=1e-5)
        grad, metrics = jax.grad(loss_fn, has_aux=True)(jnp.asarray(pred), kind, velocity_source)
        grad = np.asarray(grad)
        assert np.all(np.isfinite(grad)) and np.abs(grad).max() > 0
        assert np.all(grad[mask == 0] == 0)  # padded frames get no gradient
        assert np.all(np.isfinite([float(v) for v in metrics.values()]))
    # A zero-error prediction: gradient still finite.
    grad, _ = jax.grad(loss_fn, has_aux=True)(jnp.asarray(target), "l1", "joints")
    assert np.all(np.isfinite(np.asarray(grad)))


def test_bad_arguments(case):
    pred, target, mean, std, _ = case
    with pytest.raises(ValueError, match="loss kind"):
        reconstruction_loss(pred, target, mean, std, kind="l2")
    with pytest.raises(ValueError, match="velocity_source"):
        reconstruction_loss(pred, target, mean, std, velocity_source="speed")
    with pytest.raises(ValueError, match="unknown loss weights"):
        reconstruction_loss(pred, target, mean, std, weights={"joint": 1.0})
    with pytest.raises(AssertionError):  # 100 channels are not the features of 22 joints
        reconstruction_loss(pred[..., :100], target[..., :100], mean[:100], std[:100])


def test_loss_kind_flag_is_checked_when_the_stage_is_set_up(case):
    _, _, mean, std, _ = case
    config = ml_collections.ConfigDict({"loss": {"kind": "l2", "features": 1.0, "joints": 1.0, "velocity": 0.5},
                                        "transition": {"num_latents": 0, "prob": 0.5}})
    vqvae = VQVAE(VQVAEConfig(width=16, code_dim=16, depth=1), QuantizerConfig(code_dim=16))
    with pytest.raises(T2LMError, match="--config.loss.kind must be one of l1, smooth_l1, got 'l2'"):
        make_loss_fn(vqvae, mean, std, config)


def _np_root_path(features):
    """Heading (2 x the running sum of channel 0, frame 0 at zero) and the root x, z path: each step's
    root-frame velocity (channels 1, 2 of the previous frame) rotated by the heading about +Y, summed."""
    batch, frames, _ = features.shape
    half = np.concatenate([np.zeros((batch, 1)), np.cumsum(features[:, :-1, 0], axis=1)], axis=1)
    path = np.zeros((batch, frames, 3))
    path[..., 0] = 2.0 * half
    for b in range(batch):
        x = z = 0.0
        for t in range(1, frames):
            c, s = np.cos(2.0 * half[b, t]), np.sin(2.0 * half[b, t])
            vx, vz = features[b, t - 1, 1], features[b, t - 1, 2]
            x, z = x + c * vx - s * vz, z + s * vx + c * vz
            path[b, t, 1:] = x, z
    return path


def test_trajectory_term_matches_numpy():
    rng = np.random.default_rng(4)
    batch, frames, dim = 3, 20, 263
    mean = (0.1 * rng.standard_normal(dim)).astype(np.float32)
    std = (0.5 + rng.random(dim)).astype(np.float32)
    pred = (0.3 * rng.standard_normal((batch, frames, dim))).astype(np.float32)
    target = (0.3 * rng.standard_normal((batch, frames, dim))).astype(np.float32)
    loss, metrics = reconstruction_loss(pred, target, mean, std, weights={"features": 0.0, "joints": 0.0,
                                                                          "velocity": 0.0, "trajectory": 2.0})
    expected = np.mean((_np_root_path(pred * std + mean) - _np_root_path(target * std + mean)) ** 2)
    np.testing.assert_allclose(metrics["trajectory"], expected, rtol=1e-5)
    np.testing.assert_allclose(loss, 2.0 * expected, rtol=1e-5)
    # a turn decoded 14 % short: the integrated heading error grows along the window
    turn = np.zeros((1, frames, dim), np.float32)
    turn[..., 0] = 0.04
    short = turn.copy()
    short[..., 0] = 0.04 * 0.86
    _, metrics = reconstruction_loss(short, turn, np.zeros(dim), np.ones(dim))
    half = 0.04 * 0.14 * np.arange(frames)
    np.testing.assert_allclose(metrics["trajectory"], np.mean((2 * half) ** 2) / 3, rtol=1e-5)
