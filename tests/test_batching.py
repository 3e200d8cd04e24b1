"""Tests of t2lm_jax.data.batching: VQ-VAE windows, time-resampling, mirroring, determinism."""

from __future__ import annotations

import numpy as np
import pytest

from t2lm_jax.data import humanml3d as hml
from t2lm_jax.data.batching import MotionWindows, eval_windows, mirror_permutation, vqvae_batch
from t2lm_jax.errors import T2LMError
from t2lm_jax.motion.representation import FeatureLayout, mirror_features

D = 263
LAYOUT = FeatureLayout(22)
# 50 frames is shorter than the 64-frame window; 64 fits exactly once (speed clamped to 1).
LENGTHS = {"m0": 50, "m1": 64, "m2": 80, "m3": 120, "m4": 160, "m5": 199, "m6": 97}


def _features(seed: int, length: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    features = rng.normal(size=(length, D)).astype(np.float32)
    features[:, LAYOUT.foot_contacts] = (rng.random((length, 4)) < 0.6).astype(np.float32)
    return features


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    root = tmp_path_factory.mktemp("hml") / "data"
    motions = {
        motion_id: (_features(i, length), None, ["a person moves#a/DET person/NOUN move/VERB#0.0#0.0"])
        for i, (motion_id, length) in enumerate(LENGTHS.items())
    }
    rng = np.random.default_rng(99)
    mean = rng.normal(size=D).astype(np.float32)
    std = rng.uniform(0.5, 2.0, size=D).astype(np.float32)
    hml.write_folder(root, motions, {"train": list(LENGTHS)}, mean_std=(mean, std))
    return root


@pytest.fixture(scope="module")
def dataset(folder):
    return hml.HumanML3DDataset(folder, "train")


@pytest.fixture(scope="module")
def source(dataset):
    return MotionWindows.from_dataset(dataset, window=64)


def _reference_window(motion: np.ndarray, start: int, speed: float, window: int) -> np.ndarray:
    """np.interp per channel at times start + k*speed; velocities x speed; contacts from the nearest frame."""
    times = start + np.arange(window) * speed
    frames = np.arange(motion.shape[0])
    out = np.stack([np.interp(times, frames, motion[:, c].astype(np.float64)) for c in range(motion.shape[1])], -1)
    for group in (LAYOUT.root_rot_velocity, LAYOUT.root_linear_velocity, LAYOUT.local_velocity):
        out[:, group] *= speed
    nearest = np.minimum(np.floor(times + 0.5).astype(int), motion.shape[0] - 1)
    out[:, LAYOUT.foot_contacts] = motion[nearest][:, LAYOUT.foot_contacts]
    return out


def test_source_keeps_motions_long_enough(dataset, source):
    assert sorted(source.ids) == sorted(i for i, n in LENGTHS.items() if n >= 64)
    for index, motion_id in enumerate(source.ids):
        np.testing.assert_array_equal(source.motion(index), dataset.motions[motion_id])
    np.testing.assert_array_equal(source.mean, dataset.mean)
    np.testing.assert_array_equal(source.std, dataset.std)
    with pytest.raises(T2LMError):
        MotionWindows.from_dataset(dataset, window=500)


def test_shapes_and_determinism(source):
    batch = vqvae_batch(source, seed=3, step=7, batch_size=16)
    assert batch["motion"].shape == (16, 64, D) and batch["motion"].dtype == np.float32
    assert batch["mask"].shape == (16, 64) and np.all(batch["mask"] == 1)
    again = vqvae_batch(source, seed=3, step=7, batch_size=16)
    np.testing.assert_array_equal(batch["motion"], again["motion"])
    assert not np.array_equal(batch["motion"], vqvae_batch(source, 3, 8, 16)["motion"])
    assert not np.array_equal(batch["motion"], vqvae_batch(source, 4, 7, 16)["motion"])
    # Independent of call history: a step computed after others is the same.
    vqvae_batch(source, 3, 100, 16)
    np.testing.assert_array_equal(batch["motion"], vqvae_batch(source, 3, 7, 16)["motion"])
    short = vqvae_batch(source, 3, 7, 4, window=32)
    assert short["motion"].shape == (4, 32, D)
    # A process's rows of a multi-process run are those rows of the whole batch, bit for bit.
    whole = vqvae_batch(source, 3, 7, 16, return_info=True)
    for rows in (slice(0, 4), slice(4, 12), slice(12, 16)):
        part = vqvae_batch(source, 3, 7, 16, return_info=True, rows=rows)
        for key in ("motion", "mask", "motion_index", "start", "speed", "mirrored"):
            np.testing.assert_array_equal(part[key], whole[key][rows], err_msg=key)
    with pytest.raises(T2LMError):
        vqvae_batch(source, 3, 7, 4, window=65)


def test_resampling_matches_np_interp_per_channel():
    motions = [_features(10 + i, n) for i, n in enumerate([64, 90, 150])]
    raw = MotionWindows(motions, window=64)  # identity normalisation
    batch = vqvae_batch(raw, seed=1, step=2, batch_size=24, mirror_prob=0.0, return_info=True)
    assert not np.all(batch["speed"] == 1.0)
    for item in range(24):
        motion = motions[batch["motion_index"][item]]
        expected = _reference_window(motion, batch["start"][item], batch["speed"][item], 64)
        np.testing.assert_allclose(batch["motion"][item], expected, rtol=1e-5, atol=1e-5)


def test_batches_are_normalised_with_dataset_stats(source):
    batch = vqvae_batch(source, seed=0, step=5, batch_size=12, mirror_prob=0.0, return_info=True)
    for item in range(12):
        motion = source.motion(batch["motion_index"][item])
        expected = _reference_window(motion, batch["start"][item], batch["speed"][item], 64)
        np.testing.assert_allclose(batch["motion"][item], (expected - source.mean) / source.std, rtol=1e-4, atol=1e-4)


def test_no_speed_range_gives_exact_crops(source, dataset):
    batch = vqvae_batch(source, seed=2, step=0, batch_size=20, speed_range=None, mirror_prob=0.0, return_info=True)
    assert np.all(batch["speed"] == 1.0)
    for item in range(20):
        start = batch["start"][item]
        crop = source.motion(batch["motion_index"][item])[start:start + 64]
        np.testing.assert_array_equal(batch["motion"][item], ((crop - source.mean) / source.std).astype(np.float32))
        np.testing.assert_array_equal(batch["motion"][item], dataset.normalize_features(crop))


def test_crops_inside_motion_and_speeds_in_range(source):
    infos = [vqvae_batch(source, 5, step, 64, return_info=True) for step in range(20)]
    index = np.concatenate([i["motion_index"] for i in infos])
    start = np.concatenate([i["start"] for i in infos])
    speed = np.concatenate([i["speed"] for i in infos])
    length = source.lengths[index]
    assert np.all(start >= 0)
    assert np.all(start + 63 * speed <= length - 1 + 1e-9)
    assert np.all(speed >= 0.8 - 1e-12) and np.all(speed <= 1.25 + 1e-12)
    assert np.all(speed[length == 64] <= 1.0)  # clamped: faster would not fit
    assert np.any(speed[length == 64] == 1.0)
    long = length >= 120
    assert speed[long].min() < 0.85 and speed[long].max() > 1.2
    # Uniform over motions: every motion drawn, roughly equally often.
    counts = np.bincount(index, minlength=len(source))
    assert counts.min() > 0.6 * counts.mean()


def test_length_weighting(source):
    index = np.concatenate(
        [vqvae_batch(source, 1, s, 128, weighting="length", return_info=True)["motion_index"] for s in range(30)]
    )
    expected = (source.lengths - 63) / np.sum(source.lengths - 63)
    frequency = np.bincount(index, minlength=len(source)) / index.size
    np.testing.assert_allclose(frequency, expected, atol=0.02)


def test_mirror_probability_and_equality(source):
    flags = np.concatenate([vqvae_batch(source, 9, s, 128, return_info=True)["mirrored"] for s in range(40)])
    assert abs(flags.mean() - 0.5) < 0.03
    assert not vqvae_batch(source, 9, 0, 64, mirror_prob=0.0, return_info=True)["mirrored"].any()
    assert vqvae_batch(source, 9, 0, 64, mirror_prob=1.0, return_info=True)["mirrored"].all()
    plain = vqvae_batch(source, 9, 0, 32, mirror_prob=0.0)
    mirrored = vqvae_batch(source, 9, 0, 32, mirror_prob=1.0)
    expected = np.asarray(mirror_features(plain["motion"] * source.std + source.mean))
    np.testing.assert_allclose(mirrored["motion"] * source.std + source.mean, expected, rtol=1e-5, atol=1e-5)
    half = vqvae_batch(source, 9, 0, 32, mirror_prob=0.5, return_info=True)
    np.testing.assert_allclose(half["motion"][half["mirrored"]], mirrored["motion"][half["mirrored"]], atol=1e-6)
    np.testing.assert_allclose(half["motion"][~half["mirrored"]], plain["motion"][~half["mirrored"]], atol=1e-6)


def test_mirror_permutation_equals_mirror_features():
    index, sign = mirror_permutation(D)
    x = np.random.default_rng(0).normal(size=(5, D)).astype(np.float32)
    np.testing.assert_array_equal(sign * x[:, index], np.asarray(mirror_features(x)))
    assert sorted(index.tolist()) == list(range(D))


def test_eval_windows(source):
    windows = eval_windows(source, 64)
    expected_count = int(np.sum(source.lengths // 64))
    assert windows["motion"].shape == (expected_count, 64, D)
    pairs = list(zip(windows["motion_index"].tolist(), windows["start"].tolist()))
    assert len(set(pairs)) == expected_count
    for row, (motion_index, start) in enumerate(pairs):
        assert start % 64 == 0 and start + 64 <= source.lengths[motion_index]
        frames = source.motion(motion_index)[start:start + 64]
        np.testing.assert_allclose(windows["motion"][row], (frames - source.mean) / source.std, rtol=1e-5, atol=1e-5)
    # First windows of every motion come first.
    assert windows["start"][: len(source)].tolist() == [0] * len(source)
    capped = eval_windows(source, 64, max_items=3)
    np.testing.assert_array_equal(capped["motion"], windows["motion"][:3])
    np.testing.assert_array_equal(eval_windows(source, 64)["motion"], windows["motion"])
