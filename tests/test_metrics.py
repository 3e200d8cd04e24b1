"""t2lm_jax.eval.metrics against independent numpy/scipy re-statements and hand-built cases.

Tolerances: float32 JAX results vs float64 loop references at rtol 1e-5 (distances, diversity,
multimodality, jerk, MPJPE; atol where values can be 0; the cubic-trajectory jerk uses the float32
rounding bound of its positions); host float64 FID vs the scipy.linalg.sqrtm
formula at rtol 1e-9 for full-rank covariances and atol 1e-6 when they are rank-deficient (both
routes then carry ~1e-8 rounding from the zero eigenvalues).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import linalg

from t2lm_jax.errors import T2LMError
from t2lm_jax.eval import metrics

F32 = dict(rtol=1e-5, atol=1e-6)


# ------------------------------------------------------------------------------------------------
# References, written with loops / scipy


def ref_distance_matrix(a, b):
    out = np.zeros((a.shape[0], b.shape[0]))
    for i in range(a.shape[0]):
        for j in range(b.shape[0]):
            out[i, j] = math.sqrt(sum((float(a[i, d]) - float(b[j, d])) ** 2 for d in range(a.shape[1])))
    return out


def ref_r_precision(text, motion, top_k, pool_size):
    """Per pool: distance matrix, stable argsort per text, cumulative top-k hits; trace / rows."""
    pools = text.shape[0] // pool_size
    hits = np.zeros(top_k)
    trace_sum = 0.0
    for p in range(pools):
        rows = slice(p * pool_size, (p + 1) * pool_size)
        dist = ref_distance_matrix(text[rows], motion[rows])
        trace_sum += np.trace(dist)
        for i in range(pool_size):
            order = list(np.argsort(dist[i], kind="stable"))
            position = order.index(i)
            for k in range(top_k):
                if position <= k:
                    hits[k] += 1
    rows_scored = pools * pool_size
    return hits / rows_scored, trace_sum / rows_scored


def ref_frechet_sqrtm(mu1, sigma1, mu2, sigma2, eps=1e-6):
    """The pytorch-fid / Guo et al. formula with scipy.linalg.sqrtm of the product."""
    diff = mu1 - mu2
    covmean = linalg.sqrtm(sigma1 @ sigma2)
    if not np.isfinite(covmean).all():
        offset = np.eye(sigma1.shape[0]) * eps
        covmean = linalg.sqrtm((sigma1 + offset) @ (sigma2 + offset))
    if np.iscomplexobj(covmean):
        assert np.allclose(np.diagonal(covmean).imag, 0, atol=1e-3)
        covmean = covmean.real
    return diff @ diff + np.trace(sigma1) + np.trace(sigma2) - 2 * np.trace(covmean)


def ref_stats(emb):
    emb = np.asarray(emb, np.float64)
    n, d = emb.shape
    mu = np.array([sum(emb[i, k] for i in range(n)) / n for k in range(d)])
    cov = np.zeros((d, d))
    for a in range(d):
        for b in range(d):
            cov[a, b] = sum((emb[i, a] - mu[a]) * (emb[i, b] - mu[b]) for i in range(n)) / (n - 1)
    return mu, cov


def ref_jerk(joints, lengths=None):
    """Third difference, L1 over xyz, max over joints; frames k >= length - 3 zeroed."""
    b_count, t_count, j_count, _ = joints.shape
    out = np.zeros((b_count, t_count - 3))
    for b in range(b_count):
        for k in range(t_count - 3):
            if lengths is not None and k >= lengths[b] - 3:
                continue
            best = 0.0
            for j in range(j_count):
                x = [joints[b, k + s, j].astype(np.float64) for s in range(4)]
                third = x[3] - 3 * x[2] + 3 * x[1] - x[0]
                best = max(best, float(np.abs(third).sum()))
            out[b, k] = best
    return out


def ref_mpjpe(pred, gt, mask=None):
    pred = pred.reshape(-1, *pred.shape[-3:])
    gt = gt.reshape(-1, *gt.shape[-3:])
    mask = np.ones(pred.shape[:2]) if mask is None else mask.reshape(-1, pred.shape[1])
    total, count = 0.0, 0.0
    for b in range(pred.shape[0]):
        for t in range(pred.shape[1]):
            for j in range(pred.shape[2]):
                d = math.sqrt(sum((float(pred[b, t, j, c]) - float(gt[b, t, j, c])) ** 2 for c in range(3)))
                total += mask[b, t] * d
                count += mask[b, t]
    return 1000.0 * total / count


# ------------------------------------------------------------------------------------------------
# Distances and R-precision


def test_euclidean_distance_matrix_matches_loops():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(7, 16)).astype(np.float32)
    b = rng.normal(size=(5, 16)).astype(np.float32)
    got = metrics.euclidean_distance_matrix(a, b)
    assert got.shape == (7, 5) and got.dtype == jnp.float32
    np.testing.assert_allclose(np.asarray(got), ref_distance_matrix(a, b), **F32)


def test_euclidean_distance_matrix_identical_rows_are_finite_and_near_zero():
    rng = np.random.default_rng(1)
    a = (10.0 * rng.normal(size=(6, 64))).astype(np.float32)
    got = np.asarray(metrics.euclidean_distance_matrix(a, a))
    assert np.all(np.isfinite(got))
    # Expansion |a|^2 + |b|^2 - 2ab in float32: |a|^2 ~ 6400, so the diagonal is sqrt(rounding) < 0.1.
    assert np.max(np.diag(got)) < 0.1


def test_euclidean_distance_matrix_rejects_mismatched_width():
    with pytest.raises(AssertionError, match="widths differ"):
        metrics.euclidean_distance_matrix(np.zeros((3, 4)), np.zeros((3, 5)))


def test_r_precision_matches_reference_restatement():
    rng = np.random.default_rng(2)
    n, d = 100, 8  # 3 pools of 32, the last 4 rows dropped
    motion = rng.normal(size=(n, d)).astype(np.float32)
    text = (motion + 0.8 * rng.normal(size=(n, d))).astype(np.float32)
    got = metrics.r_precision(text, motion, top_k=3, pool_size=32)
    want_acc, want_mm = ref_r_precision(text, motion, 3, 32)
    assert got.num_rows == 96
    np.testing.assert_allclose(np.asarray(got.accuracy), want_acc, rtol=0, atol=1e-7)
    np.testing.assert_allclose(float(got.matching_distance), want_mm, **F32)
    # Not a degenerate case: some texts miss their motion, some find it.
    assert 0.0 < want_acc[0] < want_acc[2] < 1.0


def test_r_precision_constructed_ranks():
    # Pool 0 (rows 0-3): all texts at the origin, motion i at distance i + 1, so row i's own motion
    # has rank i. Pool 1 (rows 4-7): each text sits on its own motion, far from the others: rank 0.
    # Row 8 is an incomplete pool and must be dropped (it would be a miss at distance 100).
    text = np.zeros((9, 2), np.float32)
    motion = np.zeros((9, 2), np.float32)
    motion[:4, 0] = [1.0, 2.0, 3.0, 4.0]
    for i in range(4, 8):
        text[i] = motion[i] = [10.0 * i, -10.0 * i]
    text[8], motion[8] = [0.0, 0.0], [100.0, 0.0]
    np.testing.assert_array_equal(np.asarray(metrics.matched_ranks(text, motion, pool_size=4)), [0, 1, 2, 3, 0, 0, 0, 0])
    got = metrics.r_precision(text, motion, top_k=3, pool_size=4)
    assert got.num_rows == 8
    np.testing.assert_allclose(np.asarray(got.accuracy), [5 / 8, 6 / 8, 7 / 8], atol=1e-7)
    # MM-dist = sum of the pools' traces / rows = (1 + 2 + 3 + 4 + 0 * 4) / 8.
    np.testing.assert_allclose(float(got.matching_distance), 10 / 8, rtol=1e-6)


def test_matched_ranks_ties_break_by_index():
    # Every motion identical: all distances in a row tie, the stable order is by index, so row i's
    # own motion has rank i.
    text = np.random.default_rng(3).normal(size=(4, 3)).astype(np.float32)
    motion = np.ones((4, 3), np.float32)
    np.testing.assert_array_equal(np.asarray(metrics.matched_ranks(text, motion, pool_size=4)), [0, 1, 2, 3])


def test_r_precision_errors():
    with pytest.raises(ValueError, match="pool_size=32.*got 31"):
        metrics.r_precision(np.zeros((31, 4)), np.zeros((31, 4)))
    with pytest.raises(AssertionError, match="same shape"):
        metrics.r_precision(np.zeros((32, 4)), np.zeros((33, 4)))
    with pytest.raises(ValueError, match="top_k"):
        metrics.r_precision(np.zeros((32, 4)), np.zeros((32, 4)), top_k=33)


# ------------------------------------------------------------------------------------------------
# FID


def test_activation_statistics_matches_loops():
    emb = np.random.default_rng(4).normal(size=(12, 3))
    mu, cov = metrics.activation_statistics(emb)
    want_mu, want_cov = ref_stats(emb)
    np.testing.assert_allclose(mu, want_mu, rtol=1e-12)
    np.testing.assert_allclose(cov, want_cov, rtol=1e-12)
    assert mu.dtype == np.float64 and cov.dtype == np.float64


def test_fid_of_identical_sets_is_zero():
    emb = np.random.default_rng(5).normal(size=(64, 16)).astype(np.float32)
    assert abs(metrics.frechet_distance(emb, emb)) < 1e-9


def test_fid_matches_scipy_sqrtm_full_rank():
    rng = np.random.default_rng(6)
    a = rng.normal(size=(200, 8))
    b = rng.normal(size=(150, 8)) @ rng.normal(size=(8, 8)) * 0.5 + 0.3
    want = ref_frechet_sqrtm(*ref_stats(a), *ref_stats(b))
    np.testing.assert_allclose(metrics.frechet_distance(a, b), want, rtol=1e-9)
    np.testing.assert_allclose(metrics.frechet_distance(b, a), want, rtol=1e-9)


@pytest.mark.parametrize("n_a,n_b", [(5, 5), (5, 300), (300, 4)])
def test_fid_matches_scipy_sqrtm_rank_deficient(n_a, n_b):
    # n samples give a covariance of rank n - 1 < D = 8: the product of covariances is singular.
    rng = np.random.default_rng(7)
    a = rng.normal(size=(n_a, 8))
    b = rng.normal(size=(n_b, 8)) + 0.5
    mu_a, cov_a = metrics.activation_statistics(a)
    mu_b, cov_b = metrics.activation_statistics(b)
    assert min(np.linalg.matrix_rank(cov_a), np.linalg.matrix_rank(cov_b)) < 8
    want = ref_frechet_sqrtm(mu_a, cov_a, mu_b, cov_b)
    np.testing.assert_allclose(metrics.frechet_distance_from_stats(mu_a, cov_a, mu_b, cov_b), want, rtol=0, atol=1e-6)


def test_fid_closed_form_for_diagonal_covariances():
    # Commuting covariances: d^2 = |mu1 - mu2|^2 + sum (sqrt(a_k) - sqrt(b_k))^2, zeros included.
    var1 = np.array([4.0, 1.0, 0.0, 2.0])
    var2 = np.array([1.0, 9.0, 0.0, 0.0])
    mu1, mu2 = np.array([1.0, 0.0, 0.0, 2.0]), np.array([0.0, 0.0, 3.0, 2.0])
    want = 1.0 + 9.0 + sum((math.sqrt(x) - math.sqrt(y)) ** 2 for x, y in zip(var1, var2))
    got = metrics.frechet_distance_from_stats(mu1, np.diag(var1), mu2, np.diag(var2))
    np.testing.assert_allclose(got, want, rtol=1e-12)


def test_fid_errors():
    with pytest.raises(T2LMError, match="at least 2 embeddings, got 1"):  # what the data can cause
        metrics.frechet_distance(np.zeros((1, 4)), np.zeros((5, 4)))
    with pytest.raises(AssertionError, match="widths differ"):
        metrics.frechet_distance(np.zeros((5, 4)), np.zeros((5, 3)))
    with pytest.raises(ValueError, match="positive semi-definite"):
        metrics.frechet_distance_from_stats(np.zeros(2), -np.eye(2), np.zeros(2), np.eye(2))
    with pytest.raises(T2LMError, match="NaN"):  # what the data can cause
        metrics.frechet_distance(np.full((5, 2), np.nan), np.zeros((5, 2)))


# ------------------------------------------------------------------------------------------------
# Diversity and multimodality


def test_diversity_matches_restatement_and_is_deterministic():
    emb = np.random.default_rng(8).normal(size=(400, 16)).astype(np.float32)
    got = metrics.diversity(emb, 300, rng=np.random.default_rng(123))
    again = metrics.diversity(emb, 300, rng=np.random.default_rng(123))
    assert got == again
    draws = np.random.default_rng(123)
    first = draws.choice(400, 300, replace=False)
    second = draws.choice(400, 300, replace=False)
    want = np.mean([np.linalg.norm(emb[i].astype(np.float64) - emb[j]) for i, j in zip(first, second)])
    np.testing.assert_allclose(got, want, **F32)
    assert metrics.diversity(emb, 300, rng=np.random.default_rng(124)) != got


def test_diversity_with_random_state_reproduces_legacy_global_draws():
    # The reference draws with np.random.choice after np.random.seed(seed).
    emb = np.random.default_rng(9).normal(size=(350, 4))
    np.random.seed(77)
    first = np.random.choice(350, 300, replace=False)
    second = np.random.choice(350, 300, replace=False)
    want = np.linalg.norm(emb[first] - emb[second], axis=1).mean()
    np.testing.assert_allclose(metrics.diversity(emb, 300, rng=np.random.RandomState(77)), want, **F32)


def test_diversity_errors():
    with pytest.raises(ValueError, match="num_pairs=300.*got 299"):
        metrics.diversity(np.zeros((299, 4)), 300, rng=np.random.default_rng(0))
    with pytest.raises(TypeError, match="rng must be"):
        metrics.diversity(np.zeros((400, 4)), 300, rng=0)


def test_multimodality_matches_restatement():
    emb = np.random.default_rng(10).normal(size=(6, 30, 8)).astype(np.float32)
    got = metrics.multimodality(emb, 10, rng=np.random.default_rng(5))
    draws = np.random.default_rng(5)
    first = draws.choice(30, 10, replace=False)
    second = draws.choice(30, 10, replace=False)
    total = 0.0
    for t in range(6):
        for p in range(10):
            total += np.linalg.norm(emb[t, first[p]].astype(np.float64) - emb[t, second[p]])
    np.testing.assert_allclose(got, total / 60, **F32)


def test_multimodality_errors():
    with pytest.raises(ValueError, match="num_pairs=10.*got 9"):
        metrics.multimodality(np.zeros((4, 9, 2)), 10, rng=np.random.default_rng(0))
    with pytest.raises(AssertionError, match="num_texts, num_samples, D"):
        metrics.multimodality(np.zeros((30, 2)), 10, rng=np.random.default_rng(0))


# ------------------------------------------------------------------------------------------------
# Replications


def test_replication_summary_matches_formula():
    values = np.array([0.41, 0.47, 0.45, 0.50, 0.39])
    mean, conf = metrics.replication_summary(values)
    want_mean = sum(values) / 5
    want_std = math.sqrt(sum((v - want_mean) ** 2 for v in values) / 5)  # ddof = 0
    np.testing.assert_allclose(mean, want_mean, rtol=1e-12)
    np.testing.assert_allclose(conf, 1.96 * want_std / math.sqrt(5), rtol=1e-12)


def test_summarize_replications_handles_vectors_and_checks_keys():
    reps = [{"fid": 0.5, "r_precision": [0.4, 0.6, 0.7]}, {"fid": 0.3, "r_precision": [0.5, 0.6, 0.8]}]
    summary = metrics.summarize_replications(reps)
    assert list(summary) == ["fid", "r_precision"]
    np.testing.assert_allclose(summary["fid"][0], 0.4)
    np.testing.assert_allclose(summary["fid"][1], 1.96 * 0.1 / math.sqrt(2))
    np.testing.assert_allclose(summary["r_precision"][0], [0.45, 0.6, 0.75])
    np.testing.assert_allclose(summary["r_precision"][1], 1.96 * np.array([0.05, 0.0, 0.05]) / math.sqrt(2))
    with pytest.raises(ValueError, match="replication 1.*missing \\['fid'\\]"):
        metrics.summarize_replications([{"fid": 1.0}, {"div": 1.0}])
    with pytest.raises(ValueError, match="at least one"):
        metrics.summarize_replications([])


# ------------------------------------------------------------------------------------------------
# Long-term windows


def test_sliding_windows():
    motion = np.arange(200 * 3, dtype=np.float32).reshape(200, 3)
    np.testing.assert_array_equal(metrics.sliding_window_starts(200), [0, 40, 80, 120])
    windows = metrics.sliding_windows(motion)
    assert windows.shape == (4, 80, 3)
    for w, start in enumerate([0, 40, 80, 120]):
        np.testing.assert_array_equal(windows[w], motion[start : start + 80])
    assert metrics.sliding_windows(motion[:79]).shape == (0, 80, 3)
    assert metrics.sliding_windows(motion[:80]).shape == (1, 80, 3)
    jax_windows = metrics.sliding_windows(jnp.asarray(motion), window=50, stride=75)
    assert isinstance(jax_windows, jax.Array)
    np.testing.assert_array_equal(np.asarray(jax_windows), np.stack([motion[0:50], motion[75:125], motion[150:200]]))


def test_transition_windows_centring_and_skips():
    motion = np.arange(200, dtype=np.float32)[:, None, None] * np.ones((1, 2, 3), np.float32)
    # 30: would start at -10 (skipped); 40: [0, 80); 100: [60, 140); 160: [120, 200); 161: ends at 201 (skipped).
    transitions = [30, 40, 100, 160, 161]
    np.testing.assert_array_equal(metrics.transition_window_starts(200, transitions), [0, 60, 120])
    windows = metrics.transition_windows(motion, transitions)
    assert windows.shape == (3, 80, 2, 3)
    for w, t in enumerate([40, 100, 160]):
        np.testing.assert_array_equal(windows[w, :, 0, 0], np.arange(t - 40, t + 40))
    # Odd window: l_margin = 81 // 2 = 40 frames before t, 41 from t on (FlowMDM's margins).
    np.testing.assert_array_equal(metrics.transition_windows(motion, [100], window=81)[0, :, 0, 0], np.arange(60, 141))
    assert metrics.transition_windows(motion, []).shape == (0, 80, 2, 3)
    np.testing.assert_array_equal(metrics.transition_frames([60, 80, 40]), [60, 140])


def test_transition_windows_errors():
    with pytest.raises(ValueError, match="transition frame 201 is outside"):
        metrics.transition_windows(np.zeros((200, 3)), [100, 201])
    with pytest.raises(ValueError, match="transition frame -1"):
        metrics.transition_windows(np.zeros((200, 3)), [-1])
    with pytest.raises(ValueError, match="integer"):
        metrics.transition_windows(np.zeros((200, 3)), [10.5])
    with pytest.raises(ValueError, match="window must be"):
        metrics.sliding_windows(np.zeros((200, 3)), window=0)


def test_window_embeddings_metrics():
    rng = np.random.default_rng(11)
    gen = rng.normal(size=(40, 6))
    gt = rng.normal(size=(50, 6)) + 0.2
    got = metrics.window_embeddings_metrics(gen, gt, rng=np.random.default_rng(3), diversity_pairs=300)
    assert got.diversity_pairs == 40 and got.num_generated == 40 and got.num_ground_truth == 50
    np.testing.assert_allclose(got.fid, metrics.frechet_distance(gen, gt), rtol=1e-12)
    np.testing.assert_allclose(got.diversity, metrics.diversity(gen, 40, rng=np.random.default_rng(3)), rtol=1e-12)
    big = metrics.window_embeddings_metrics(rng.normal(size=(400, 6)), gt, rng=np.random.default_rng(3))
    assert big.diversity_pairs == 300


# ------------------------------------------------------------------------------------------------
# Jerk


def test_per_sample_jerk_matches_loops_with_lengths():
    rng = np.random.default_rng(12)
    joints = rng.normal(size=(3, 20, 5, 3)).astype(np.float32)
    lengths = np.array([20, 12, 4])
    got = metrics.per_sample_jerk(joints, lengths)
    assert got.shape == (3, 17)
    np.testing.assert_allclose(np.asarray(got), ref_jerk(joints, lengths), rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(np.asarray(metrics.jerk_curve(joints, lengths)), ref_jerk(joints, lengths).mean(0), rtol=1e-5, atol=1e-5)


def test_jerk_of_a_cubic_trajectory_is_constant():
    # x(t) = c t^3 on one joint (others still): third difference is 6c on every frame.
    c = 0.001
    t = np.arange(30, dtype=np.float64)
    joints = np.zeros((2, 30, 4, 3))
    joints[:, :, 2, 0] = c * t**3
    joints[1, :, 3, 1] = -0.5 * c * t**3  # 3c in magnitude: the max over joints stays 6c
    curve = metrics.jerk_curve(joints)
    # float32 positions up to c * 29^3 = 24.4 m: the 8-term third difference carries up to
    # 8 * eps32 * 24.4 = 2.3e-5 of rounding.
    atol = 8 * np.finfo(np.float32).eps * c * 29**3
    np.testing.assert_allclose(np.asarray(curve), np.full(27, 6 * c), rtol=0, atol=atol)
    np.testing.assert_allclose(float(metrics.peak_jerk(curve)), 6 * c, rtol=0, atol=atol)
    np.testing.assert_allclose(
        float(metrics.area_under_jerk(curve, gt_level=0.002)), 27 * (6 * c - 0.002), rtol=0, atol=27 * atol
    )


def test_transition_jerk_stacks_windows_around_transitions():
    rng = np.random.default_rng(13)
    seq_a = rng.normal(size=(150, 4, 3)).astype(np.float32)
    seq_b = rng.normal(size=(100, 4, 3)).astype(np.float32)
    got = metrics.transition_jerk([seq_a, seq_b], [[60, 140], [50]], gt_level=metrics.HUMANML3D_GT_JERK, window=60)
    # 140 would end at 170 > 150: skipped. Windows: a[30:90], b[20:80].
    windows = np.stack([seq_a[30:90], seq_b[20:80]])
    want_curve = ref_jerk(windows).mean(0)
    assert got.num_windows == 2 and got.curve.shape == (57,)
    np.testing.assert_allclose(np.asarray(got.curve), want_curve, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(float(got.peak_jerk), want_curve.max(), rtol=1e-5)
    np.testing.assert_allclose(
        float(got.area_under_jerk), np.abs(want_curve - metrics.HUMANML3D_GT_JERK).sum(), rtol=1e-5
    )
    with pytest.raises(ValueError, match="no transition window"):
        metrics.transition_jerk([seq_b], [[10]], gt_level=0.0)


def test_jerk_errors():
    with pytest.raises(ValueError, match="at least 4 frames"):
        metrics.per_sample_jerk(np.zeros((1, 3, 2, 3)))
    with pytest.raises(ValueError, match="lengths must be in"):
        metrics.per_sample_jerk(np.zeros((2, 10, 2, 3)), np.array([10, 3]))
    with pytest.raises(AssertionError, match="B, T, J, 3"):
        metrics.per_sample_jerk(np.zeros((10, 2, 3)))


# ------------------------------------------------------------------------------------------------
# MPJPE


def test_mpjpe_matches_loops_in_millimetres():
    rng = np.random.default_rng(14)
    gt = rng.normal(size=(2, 6, 5, 3)).astype(np.float32)
    pred = (gt + 0.01 * rng.normal(size=gt.shape)).astype(np.float32)
    mask = np.array([[1, 1, 1, 1, 0, 0], [1, 1, 1, 1, 1, 1]], bool)
    np.testing.assert_allclose(float(metrics.mpjpe(pred, gt)), ref_mpjpe(pred, gt), rtol=1e-5)
    np.testing.assert_allclose(float(metrics.mpjpe(pred, gt, mask)), ref_mpjpe(pred, gt, mask.astype(float)), rtol=1e-5)
    # A 3-4-5 offset of every joint by (0.03, 0.04, 0) m is 50 mm.
    np.testing.assert_allclose(float(metrics.mpjpe(gt + np.array([0.03, 0.04, 0.0], np.float32), gt)), 50.0, rtol=1e-4)
    jitted = jax.jit(metrics.mpjpe)
    np.testing.assert_allclose(float(jitted(pred, gt, mask)), ref_mpjpe(pred, gt, mask.astype(float)), rtol=1e-5)


def test_mpjpe_errors():
    with pytest.raises(AssertionError, match="differ in shape"):
        metrics.mpjpe(np.zeros((4, 5, 3)), np.zeros((4, 6, 3)))
    with pytest.raises(AssertionError, match="mask must be"):
        metrics.mpjpe(np.zeros((4, 5, 3)), np.zeros((4, 5, 3)), mask=np.ones(5))
