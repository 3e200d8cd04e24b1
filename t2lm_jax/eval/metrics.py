"""Evaluation metrics of text-to-motion work (Guo et al. protocol) and of T2LM's long-term protocol.

Everything here works on evaluator embeddings or joint positions that are already computed; the
evaluator itself lives beside this module.

Single-sentence metrics (Guo et al. 2022, as reused by T2M-GPT and later work):
- `euclidean_distance_matrix`: pairwise L2 distances [N, M].
- `r_precision`: top-1/2/3 retrieval accuracy of the true motion among the 32 motions of its pool,
  and MM-dist (the "matching score": mean distance of matched text/motion pairs).
- `activation_statistics`, `frechet_distance_from_stats`, `frechet_distance`: FID on the host in
  float64. FID_VQ (VQ-VAE reconstruction quality) is `frechet_distance(embeddings of the
  reconstructions, embeddings of the ground truth)`; no separate function is needed.
- `diversity`, `multimodality`: mean distance between random pairs (300 pairs over the whole set;
  10 pairs among the 30 samples of each text).
- `replication_summary`, `summarize_replications`: mean and 95% interval 1.96 * std / sqrt(R)
  over R replications (20 in the papers).

Long-term metrics (T2LM paper):
- `sliding_windows` (80-frame windows, stride 40) -> SS-FID / SS-Div;
  `transition_windows` (80-frame windows centred on each transition) -> TS-FID / TS-Div;
  both scored by `window_embeddings_metrics` on the evaluator embeddings of those windows against
  embeddings of ground-truth windows.
- Jerk (FlowMDM): `per_sample_jerk`, `jerk_curve`, `peak_jerk`, `area_under_jerk`,
  `transition_jerk`.
- `mpjpe`: mean per-joint position error.

Randomness is explicit: `diversity`/`multimodality` take a numpy `Generator` or `RandomState`. Given
`np.random.RandomState(seed)` they draw exactly what the reference code draws after
`np.random.seed(seed)` (the legacy global stream); a `Generator` gives a different, equally valid
stream.

Inputs are checked as programmer errors (the protocols build them): a wrong shape fails an assertion, a bad
argument (pool size, pairs, windows, too few rows for the pairs asked for) raises ValueError or TypeError.
What the data itself can cause raises `T2LMError` naming it: non-finite embeddings, and fewer than 2
embeddings for a Fréchet distance (e.g. the windows of very few long-term streams).
"""

from __future__ import annotations

import functools
from typing import Mapping, NamedTuple, Sequence, Union

import chex
import jax
import jax.numpy as jnp
import numpy as np

from t2lm_jax.errors import T2LMError
from t2lm_jax.motion.quality import jerk_per_frame

ArrayLike = Union[np.ndarray, jax.Array]
RandomSource = Union[np.random.Generator, np.random.RandomState]

R_PRECISION_POOL_SIZE = 32  # Guo et al.'s evaluation batch size: 1 true motion + 31 others
DIVERSITY_PAIRS = 300
MULTIMODALITY_SAMPLES = 30
MULTIMODALITY_PAIRS = 10
CONFIDENCE_Z = 1.96  # two-sided 95% normal quantile
LONG_TERM_WINDOW = 80  # frames (T2LM: SS/TS windows)
LONG_TERM_STRIDE = 40  # frames (T2LM: SS windows)
JERK_TRANSITION_WINDOW = 60  # frames; FlowMDM's default transition length (HumanML3D)
# FlowMDM's ground-truth jerk level for HumanML3D (22 joints, metres, 20 fps, per frame^3, i.e. the
# third difference is not scaled by fps^3), the level subtracted in its area under the jerk curve.
HUMANML3D_GT_JERK = 0.033031363


# ------------------------------------------------------------------------------------------------
# Checks


def _floating(array) -> jax.Array:
    """A JAX array of `array`, cast to float32 unless it already has a floating dtype."""
    array = jnp.asarray(array)
    if not jnp.issubdtype(array.dtype, jnp.floating):
        array = array.astype(jnp.float32)
    return array


def _require_rank(array, rank: int, name: str, layout: str) -> None:
    assert np.ndim(array) == rank, f"{name} must be {layout}, got shape {tuple(np.shape(array))}"


def _require_finite_host(array: np.ndarray, name: str) -> None:
    if not np.all(np.isfinite(array)):
        raise T2LMError(f"{name} contains NaN or infinite values")


def _check_rng(rng) -> None:
    if not isinstance(rng, (np.random.Generator, np.random.RandomState)):
        raise TypeError(
            f"rng must be a numpy Generator (np.random.default_rng(seed)) or RandomState, "
            f"got {type(rng).__name__}"
        )


# ------------------------------------------------------------------------------------------------
# Distances and R-precision


@jax.jit
def _distance_matrix(a: jax.Array, b: jax.Array) -> jax.Array:
    chex.assert_rank([a, b], 2)
    chex.assert_equal_shape_suffix([a, b], 1)
    squared = (
        jnp.sum(a * a, axis=1)[:, None]
        + jnp.sum(b * b, axis=1)[None, :]
        - 2.0 * jnp.matmul(a, b.T, precision=jax.lax.Precision.HIGHEST)
    )
    return jnp.sqrt(jnp.maximum(squared, 0.0))


def euclidean_distance_matrix(a: ArrayLike, b: ArrayLike) -> jax.Array:
    """Pairwise Euclidean distances, dist[i, j] = ||a[i] - b[j]||_2.

    Computed as sqrt(|a|^2 + |b|^2 - 2 a.b) like the reference (Guo et al., utils/metrics.py
    `euclidean_distance_matrix`), with the squared distance clamped at 0 before the square root so
    rounding never gives NaN for (near-)identical rows.

    Args:
      a: [N, D] embeddings.
      b: [M, D] embeddings.
    Returns:
      [N, M] distances, float32 for float32/integer inputs.
    """
    _require_rank(a, 2, "a", "[N, D]")
    _require_rank(b, 2, "b", "[M, D]")
    assert np.shape(a)[1] == np.shape(b)[1], (
        f"embedding widths differ: a is {tuple(np.shape(a))}, b is {tuple(np.shape(b))}")
    return _distance_matrix(_floating(a), _floating(b))


class RPrecision(NamedTuple):
    """R-precision over pools of `pool_size` rows.

    Attributes:
      accuracy: [top_k] fraction of texts whose true motion is among the k nearest motions of the
        pool, k = 1..top_k (cumulative: accuracy[k-1] counts ranks < k).
      matching_distance: scalar MM-dist, mean text-to-true-motion distance over the rows scored.
      num_rows: rows scored (N rounded down to a multiple of pool_size).
    """

    accuracy: jax.Array
    matching_distance: jax.Array
    num_rows: int


@functools.partial(jax.jit, static_argnames=("pool_size",))
def _pooled_ranks(text_emb: jax.Array, motion_emb: jax.Array, pool_size: int):
    """Rank of the true motion of each kept row within its pool, and the matched distances."""
    num_pools = text_emb.shape[0] // pool_size
    kept = num_pools * pool_size
    width = text_emb.shape[1]
    texts = text_emb[:kept].reshape(num_pools, pool_size, width)
    motions = motion_emb[:kept].reshape(num_pools, pool_size, width)
    distances = jax.vmap(_distance_matrix)(texts, motions)  # [P, S, S]
    chex.assert_shape(distances, (num_pools, pool_size, pool_size))
    order = jnp.argsort(distances, axis=-1, stable=True)  # motion indices, nearest first
    own_index = jnp.arange(pool_size)[None, :, None]
    ranks = jnp.argmax(order == own_index, axis=-1)  # position of motion i in row i's order
    matched = jnp.diagonal(distances, axis1=-2, axis2=-1)
    return ranks.reshape(kept), matched.reshape(kept)


def _check_pairs(text_emb, motion_emb, pool_size: int) -> None:
    _require_rank(text_emb, 2, "text_emb", "[N, D]")
    _require_rank(motion_emb, 2, "motion_emb", "[N, D]")
    assert np.shape(text_emb) == np.shape(motion_emb), (
        f"text_emb {tuple(np.shape(text_emb))} and motion_emb {tuple(np.shape(motion_emb))} must have "
        "the same shape (row i of each is one matched pair)")
    if pool_size < 1:
        raise ValueError(f"pool_size must be >= 1, got {pool_size}")
    num_rows = np.shape(text_emb)[0]
    if num_rows < pool_size:
        raise ValueError(f"R-precision needs at least pool_size={pool_size} text/motion pairs, got {num_rows}")


def matched_ranks(text_emb: ArrayLike, motion_emb: ArrayLike, pool_size: int = R_PRECISION_POOL_SIZE) -> jax.Array:
    """Rank (0 = nearest) of each text's own motion among the motions of its pool.

    Rows are grouped into consecutive pools of `pool_size` (the reference scores each evaluation
    batch of 32 as one pool; its loaders use drop_last, so an incomplete last pool is dropped
    here). Ranking is by Euclidean distance with a stable sort: a tie with a motion of lower index
    in the pool counts as nearer (the reference's np.argsort leaves ties to the sort algorithm).

    Args:
      text_emb: [N, D] text embeddings; row i matches row i of motion_emb.
      motion_emb: [N, D] motion embeddings.
      pool_size: rows per pool.
    Returns:
      [N // pool_size * pool_size] int ranks in [0, pool_size).
    """
    _check_pairs(text_emb, motion_emb, pool_size)
    ranks, _ = _pooled_ranks(_floating(text_emb), _floating(motion_emb), pool_size)
    return ranks


def r_precision(
    text_emb: ArrayLike, motion_emb: ArrayLike, top_k: int = 3, pool_size: int = R_PRECISION_POOL_SIZE
) -> RPrecision:
    """R-precision top-1..top_k and MM-dist, Guo et al.'s protocol.

    Follows text-to-motion `final_evaluations.py` `evaluate_matching_score` with
    `utils/metrics.py` `calculate_top_k` (also T2M-GPT `utils/eval_trans.py`
    `calculate_R_precision`): per pool of 32 consecutive rows, the 32x32 text-to-motion distance
    matrix; each text ranks the pool's motions by distance; top-k counts are summed over pools and
    divided by the number of rows scored. MM-dist is the sum over pools of the distance matrix's
    trace divided by the same number of rows, i.e. the mean matched-pair distance. The reference
    loaders shuffle before batching; pass rows in the order whose pools you want scored.

    Args:
      text_emb: [N, D] text embeddings, N >= pool_size; row i matches row i of motion_emb.
      motion_emb: [N, D] motion embeddings.
      top_k: largest k reported (1 <= top_k <= pool_size).
      pool_size: rows per pool (32 in every paper; the last N % pool_size rows are dropped).
    Returns:
      RPrecision(accuracy [top_k], matching_distance [], num_rows).
    """
    _check_pairs(text_emb, motion_emb, pool_size)
    if not 1 <= top_k <= pool_size:
        raise ValueError(f"top_k must be in [1, pool_size={pool_size}], got {top_k}")
    ranks, matched = _pooled_ranks(_floating(text_emb), _floating(motion_emb), pool_size)
    thresholds = jnp.arange(1, top_k + 1)
    accuracy = jnp.mean((ranks[:, None] < thresholds[None, :]).astype(jnp.float32), axis=0)
    return RPrecision(accuracy=accuracy, matching_distance=jnp.mean(matched), num_rows=int(ranks.shape[0]))


# ------------------------------------------------------------------------------------------------
# Frechet distance (host, float64)


def activation_statistics(emb: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Mean and covariance of embeddings, in float64 on the host.

    As the reference `calculate_activation_statistics`: mean over rows and `np.cov(rowvar=False)`,
    i.e. the unbiased covariance (divides by N - 1).

    Args:
      emb: [N, D] embeddings, N >= 2.
    Returns:
      (mu [D], cov [D, D]) float64.
    """
    _require_rank(emb, 2, "emb", "[N, D]")
    emb = np.asarray(emb, dtype=np.float64)
    if emb.shape[0] < 2:
        raise T2LMError(f"activation statistics need at least 2 embeddings, got {emb.shape[0]}")
    _require_finite_host(emb, "emb")
    return emb.mean(axis=0), np.cov(emb, rowvar=False).reshape(emb.shape[1], emb.shape[1])


def _psd_eigh(cov: np.ndarray, name: str) -> tuple[np.ndarray, np.ndarray]:
    """Eigen-decomposition of a symmetric positive semi-definite matrix, eigenvalues clamped at 0."""
    scale = max(float(np.max(np.abs(cov))), np.finfo(np.float64).tiny)
    if not np.allclose(cov, cov.T, rtol=1e-6, atol=1e-9 * scale):
        raise ValueError(f"{name} is not symmetric, so it is not a covariance matrix")
    values, vectors = np.linalg.eigh(cov)
    if values.min() < -1e-6 * max(values.max(), scale):
        raise ValueError(f"{name} is not positive semi-definite (eigenvalue {values.min():.3g})")
    return np.clip(values, 0.0, None), vectors


def _trace_sqrt_product(cov1: np.ndarray, cov2: np.ndarray) -> float:
    """tr(sqrtm(cov1 @ cov2)) for PSD cov1, cov2.

    cov1 @ cov2 is similar to R cov2 R with R = cov1^(1/2) (symmetric PSD), so the eigenvalues of
    the product are those of R cov2 R: real and >= 0, and the trace of the principal square root is
    the sum of their square roots. Rounding can make some slightly negative: clamped at 0, which is
    what taking the real part of scipy's complex sqrtm amounts to for such eigenvalues.
    """
    values1, vectors1 = _psd_eigh(cov1, "cov1")
    root1 = (vectors1 * np.sqrt(values1)) @ vectors1.T
    inner = root1 @ cov2 @ root1
    inner_values = np.linalg.eigvalsh((inner + inner.T) * 0.5)
    return float(np.sqrt(np.clip(inner_values, 0.0, None)).sum())


def frechet_distance_from_stats(mu1: ArrayLike, cov1: ArrayLike, mu2: ArrayLike, cov2: ArrayLike) -> float:
    """Frechet distance between N(mu1, cov1) and N(mu2, cov2), in float64 on the host.

    d^2 = |mu1 - mu2|^2 + tr(cov1) + tr(cov2) - 2 tr(sqrtm(cov1 cov2)), the reference
    `calculate_frechet_distance` (text-to-motion / T2M-GPT / FlowMDM `utils/metrics.py`, after the
    pytorch-fid formula). The reference takes scipy.linalg.sqrtm of the non-symmetric product,
    drops a small imaginary part, and only when sqrtm returns non-finite values retries with 1e-6
    added to both diagonals. Here tr(sqrtm(cov1 cov2)) comes from symmetric eigen-decompositions
    (see `_trace_sqrt_product`), which is finite for every finite PSD input, so the eps retry is
    never needed; on ordinary and rank-deficient covariances it agrees with the sqrtm route to
    ~1e-8 relative.

    Args:
      mu1, mu2: [D] means.
      cov1, cov2: [D, D] covariances (symmetric positive semi-definite).
    Returns:
      The distance as a Python float (>= 0 up to rounding).
    """
    mu1 = np.atleast_1d(np.asarray(mu1, dtype=np.float64))
    mu2 = np.atleast_1d(np.asarray(mu2, dtype=np.float64))
    cov1 = np.atleast_2d(np.asarray(cov1, dtype=np.float64))
    cov2 = np.atleast_2d(np.asarray(cov2, dtype=np.float64))
    assert mu1.ndim == 1 and mu1.shape == mu2.shape, f"means must both be [D], got {mu1.shape} and {mu2.shape}"
    width = mu1.shape[0]
    assert cov1.shape == cov2.shape == (width, width), (
        f"covariances must both be [{width}, {width}], got {cov1.shape} and {cov2.shape}")
    for name, value in (("mu1", mu1), ("mu2", mu2), ("cov1", cov1), ("cov2", cov2)):
        _require_finite_host(value, name)
    _psd_eigh(cov2, "cov2")
    diff = mu1 - mu2
    return float(diff @ diff + np.trace(cov1) + np.trace(cov2) - 2.0 * _trace_sqrt_product(cov1, cov2))


def frechet_distance(emb_a: ArrayLike, emb_b: ArrayLike) -> float:
    """FID between two sets of evaluator embeddings (order of the sets does not matter).

    Args:
      emb_a: [N, D] embeddings, N >= 2 (e.g. generated motions).
      emb_b: [M, D] embeddings, M >= 2 (e.g. ground truth).
    Returns:
      The Frechet distance of their Gaussian fits (`activation_statistics`), a Python float.
    """
    _require_rank(emb_a, 2, "emb_a", "[N, D]")
    _require_rank(emb_b, 2, "emb_b", "[M, D]")
    assert np.shape(emb_a)[1] == np.shape(emb_b)[1], (
        f"embedding widths differ: {tuple(np.shape(emb_a))} vs {tuple(np.shape(emb_b))}")
    mu_a, cov_a = activation_statistics(emb_a)
    mu_b, cov_b = activation_statistics(emb_b)
    return frechet_distance_from_stats(mu_a, cov_a, mu_b, cov_b)


# ------------------------------------------------------------------------------------------------
# Diversity and multimodality


@jax.jit
def _mean_pair_distance(first: jax.Array, second: jax.Array) -> jax.Array:
    chex.assert_equal_shape([first, second])
    return jnp.mean(jnp.linalg.norm(first - second, axis=-1))


def diversity(emb: ArrayLike, num_pairs: int = DIVERSITY_PAIRS, *, rng: RandomSource) -> float:
    """Mean distance between two random index sets of the embeddings.

    As the reference `calculate_diversity`: two index sets of size num_pairs, each drawn without
    replacement from range(N) (first, then second, from the same stream), and the mean of
    ||emb[first[p]] - emb[second[p]]||. The reference asserts N > num_pairs; N == num_pairs is
    allowed here (each set is then a permutation of all rows).

    Args:
      emb: [N, D] embeddings, N >= num_pairs.
      num_pairs: pairs averaged (300 in every paper).
      rng: numpy Generator or RandomState (a RandomState(seed) reproduces the reference's draws
        after np.random.seed(seed)).
    Returns:
      The mean pair distance, a Python float.
    """
    _require_rank(emb, 2, "emb", "[N, D]")
    _check_rng(rng)
    num_rows = np.shape(emb)[0]
    if num_pairs < 1:
        raise ValueError(f"num_pairs must be >= 1, got {num_pairs}")
    if num_rows < num_pairs:
        raise ValueError(f"diversity with num_pairs={num_pairs} needs at least {num_pairs} embeddings, got {num_rows}")
    first = rng.choice(num_rows, num_pairs, replace=False)
    second = rng.choice(num_rows, num_pairs, replace=False)
    emb = _floating(emb)
    return float(_mean_pair_distance(emb[first], emb[second]))


def multimodality(emb: ArrayLike, num_pairs: int = MULTIMODALITY_PAIRS, *, rng: RandomSource) -> float:
    """Mean distance between pairs of samples generated for the same text.

    As the reference `calculate_multimodality`: ONE pair of index sets of size num_pairs, each drawn
    without replacement from range(num_samples), shared by all texts; the mean over texts and pairs
    of ||emb[t, first[p]] - emb[t, second[p]]||. The reference asserts num_samples > num_pairs;
    num_samples == num_pairs is allowed here.

    Args:
      emb: [num_texts, num_samples, D] embeddings (papers: 30 samples per text).
      num_pairs: pairs per text (10 in every paper).
      rng: numpy Generator or RandomState.
    Returns:
      The mean pair distance, a Python float.
    """
    _require_rank(emb, 3, "emb", "[num_texts, num_samples, D]")
    _check_rng(rng)
    num_texts, num_samples = np.shape(emb)[:2]
    if num_texts < 1:
        raise ValueError("multimodality needs at least one text, got 0")
    if num_pairs < 1:
        raise ValueError(f"num_pairs must be >= 1, got {num_pairs}")
    if num_samples < num_pairs:
        raise ValueError(
            f"multimodality with num_pairs={num_pairs} needs at least {num_pairs} samples per text, got {num_samples}"
        )
    first = rng.choice(num_samples, num_pairs, replace=False)
    second = rng.choice(num_samples, num_pairs, replace=False)
    emb = _floating(emb)
    return float(_mean_pair_distance(emb[:, first], emb[:, second]))


# ------------------------------------------------------------------------------------------------
# Replications


def replication_summary(values: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Mean and 95% confidence half-width over replications.

    As the reference `get_metric_statistics` (text-to-motion `final_evaluations.py`, FlowMDM
    `utils/metrics.py`): mean and population std (np.std, ddof=0) over axis 0, and
    conf = 1.96 * std / sqrt(R), R = number of replications.

    Args:
      values: [R, ...] one value (or array, e.g. R-precision [3]) per replication, R >= 1.
    Returns:
      (mean [...], conf [...]) float64; 0-d arrays become numpy scalars.
    """
    values = np.asarray(values, dtype=np.float64)
    if values.ndim == 0 or values.shape[0] == 0:
        raise ValueError(f"replication_summary needs [R, ...] values with R >= 1, got shape {values.shape}")
    replications = values.shape[0]
    mean = np.mean(values, axis=0)
    conf = CONFIDENCE_Z * np.std(values, axis=0) / np.sqrt(replications)
    return mean, conf


def summarize_replications(replications: Sequence[Mapping[str, ArrayLike]]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """`replication_summary` of every metric of a list of per-replication metric dicts.

    Args:
      replications: R dicts with the same keys, e.g. {"fid": 0.45, "r_precision": [.44, .63, .73]}.
    Returns:
      {name: (mean, conf)} in the key order of the first dict.
    """
    if len(replications) == 0:
        raise ValueError("summarize_replications needs at least one replication, got none")
    names = list(replications[0].keys())
    for index, metrics in enumerate(replications):
        if set(metrics.keys()) != set(names):
            missing = sorted(set(names) - set(metrics.keys()))
            extra = sorted(set(metrics.keys()) - set(names))
            raise ValueError(
                f"replication {index} has different metrics than replication 0 (missing {missing}, extra {extra})"
            )
    summary = {}
    for name in names:
        stacked = [np.asarray(metrics[name], dtype=np.float64) for metrics in replications]
        shapes = {value.shape for value in stacked}
        if len(shapes) != 1:
            raise ValueError(f"metric {name!r} has different shapes across replications: {sorted(shapes)}")
        summary[name] = replication_summary(np.stack(stacked))
    return summary


# ------------------------------------------------------------------------------------------------
# Long-term windows


def _check_window(window: int, name: str = "window") -> None:
    if int(window) != window or window < 1:
        raise ValueError(f"{name} must be a positive integer number of frames, got {window}")


def _gather_windows(motion, starts: np.ndarray, window: int):
    assert np.ndim(motion) >= 1, f"motion must be [T, ...], got shape {tuple(np.shape(motion))}"
    if not isinstance(motion, jax.Array):
        motion = np.asarray(motion)
    index = starts[:, None] + np.arange(window)[None, :]
    return motion[index]


def sliding_window_starts(num_frames: int, window: int = LONG_TERM_WINDOW, stride: int = LONG_TERM_STRIDE) -> np.ndarray:
    """First frames of all full windows [s, s + window) with s = 0, stride, 2 stride, ...

    Args:
      num_frames: T.
      window: frames per window (T2LM: 80).
      stride: frames between window starts (T2LM: 40).
    Returns:
      [W] int starts, W = max(0, (T - window) // stride + 1); empty if T < window.
    """
    _check_window(window)
    _check_window(stride, "stride")
    if num_frames < window:
        return np.zeros((0,), dtype=np.int64)
    return np.arange(0, num_frames - window + 1, stride, dtype=np.int64)


def sliding_windows(motion: ArrayLike, window: int = LONG_TERM_WINDOW, stride: int = LONG_TERM_STRIDE):
    """All full sliding windows of a motion (SS-FID / SS-Div windows).

    Args:
      motion: [T, ...] (features [T, D] or joints [T, J, 3]); numpy or JAX.
      window, stride: as `sliding_window_starts`.
    Returns:
      [W, window, ...] windows, motion[s : s + window] for each start s (same array type as motion;
      W = 0 when T < window).
    """
    starts = sliding_window_starts(np.shape(motion)[0] if np.ndim(motion) else 0, window, stride)
    return _gather_windows(motion, starts, window)


def transition_frames(segment_lengths: Sequence[int]) -> np.ndarray:
    """Transition frames of a stream of concatenated segments: first frame of each later segment.

    Args:
      segment_lengths: [S] frames per segment, in stream order.
    Returns:
      [S - 1] ints, the cumulative sums lengths[0], lengths[0] + lengths[1], ... (FlowMDM's `mid`).
    """
    lengths = np.asarray(segment_lengths)
    if lengths.ndim != 1 or (lengths.size and (np.any(lengths < 1) or not np.issubdtype(lengths.dtype, np.integer))):
        raise ValueError(f"segment_lengths must be positive integers, got {segment_lengths!r}")
    return np.cumsum(lengths)[:-1].astype(np.int64)


def transition_window_starts(num_frames: int, transitions: Sequence[int], window: int = LONG_TERM_WINDOW) -> np.ndarray:
    """First frames of the windows centred on each transition that fit inside the motion.

    A transition t is the first frame of the new segment. Its window is the frames
    [t - window // 2, t - window // 2 + window), i.e. [t - 40, t + 40) for 80 frames, as FlowMDM
    (`datasets_composition.py`: l_margin = L // 2, r_margin = L - l_margin). Windows that would
    start before frame 0 or end after frame T are skipped.

    Args:
      num_frames: T.
      transitions: transition frames, integers in [0, T].
      window: frames per window (T2LM: 80).
    Returns:
      [W] int starts of the kept windows, in the order of `transitions`.
    """
    _check_window(window)
    frames = np.asarray(transitions)
    if frames.ndim != 1 or (frames.size and not np.issubdtype(frames.dtype, np.integer)):
        raise ValueError(f"transitions must be a 1-D list of integer frame indices, got {transitions!r}")
    outside = frames[(frames < 0) | (frames > num_frames)]
    if outside.size:
        raise ValueError(f"transition frame {int(outside[0])} is outside the motion's frames 0..{num_frames}")
    starts = frames.astype(np.int64) - window // 2
    fits = (starts >= 0) & (starts + window <= num_frames)
    return starts[fits]


def transition_windows(motion: ArrayLike, transitions: Sequence[int], window: int = LONG_TERM_WINDOW):
    """Windows centred on each transition (TS-FID / TS-Div windows).

    Args:
      motion: [T, ...] (features [T, D] or joints [T, J, 3]); numpy or JAX.
      transitions: transition frames (first frame of each new segment), see `transition_frames`.
      window: frames per window; window of transition t is motion[t - window // 2 : t - window // 2 + window].
    Returns:
      [W, window, ...] windows of the transitions whose window fits (same array type as motion).
    """
    assert np.ndim(motion) >= 1, f"motion must be [T, ...], got shape {tuple(np.shape(motion))}"
    starts = transition_window_starts(np.shape(motion)[0], transitions, window)
    return _gather_windows(motion, starts, window)


class WindowMetrics(NamedTuple):
    """FID and diversity of window embeddings (SS-* or TS-* depending on the windows).

    Attributes:
      fid: Frechet distance between generated and ground-truth window embeddings.
      diversity: diversity of the generated window embeddings.
      diversity_pairs: pairs used, min(requested pairs, number of generated windows).
      num_generated, num_ground_truth: windows in each set.
    """

    fid: float
    diversity: float
    diversity_pairs: int
    num_generated: int
    num_ground_truth: int


def window_embeddings_metrics(
    gen_emb: ArrayLike, gt_emb: ArrayLike, *, rng: RandomSource, diversity_pairs: int = DIVERSITY_PAIRS
) -> WindowMetrics:
    """SS-FID/SS-Div or TS-FID/TS-Div from evaluator embeddings of windows.

    SS: windows from `sliding_windows` (80 frames, stride 40); TS: windows from
    `transition_windows` (80 frames centred on each transition). The generated windows are scored
    against embeddings of windows of ground-truth motions. Diversity uses
    min(diversity_pairs, number of generated windows) pairs, so small evaluation sets still get a
    value (with N pairs each index set is a permutation of all windows).

    Args:
      gen_emb: [N, D] embeddings of generated windows, N >= 2.
      gt_emb: [M, D] embeddings of ground-truth windows, M >= 2.
      rng: numpy Generator or RandomState for the diversity pairs.
      diversity_pairs: requested diversity pairs (300).
    Returns:
      WindowMetrics.
    """
    _require_rank(gen_emb, 2, "gen_emb", "[N, D]")
    _require_rank(gt_emb, 2, "gt_emb", "[M, D]")
    fid = frechet_distance(gen_emb, gt_emb)
    num_generated = np.shape(gen_emb)[0]
    pairs = min(diversity_pairs, num_generated)
    return WindowMetrics(
        fid=fid,
        diversity=diversity(gen_emb, pairs, rng=rng),
        diversity_pairs=pairs,
        num_generated=num_generated,
        num_ground_truth=np.shape(gt_emb)[0],
    )


# ------------------------------------------------------------------------------------------------
# Jerk (FlowMDM)


@jax.jit
def _jerk_frames(joints: jax.Array, valid_frames: jax.Array) -> jax.Array:
    chex.assert_rank(joints, 4)
    per_frame = jerk_per_frame(joints)  # [B, T-3]: max over joints of the L1 third difference
    frame = jnp.arange(per_frame.shape[1])[None, :]
    return jnp.where(frame < valid_frames[:, None], per_frame, 0.0)


def per_sample_jerk(joints: ArrayLike, lengths: ArrayLike | None = None) -> jax.Array:
    """Jerk per sample and frame, FlowMDM's `calculate_jerk` (data_loaders/humanml/utils/metrics.py).

    jerk[b, k] = max over joints j of sum over xyz |x[k+3] - 3x[k+2] + 3x[k+1] - x[k]| of
    joints[b, :, j]: the third finite difference in metres per frame^3, NOT scaled by fps^3 (as
    FlowMDM; its ground-truth level `HUMANML3D_GT_JERK` is in these units; multiply by fps^3 for
    m/s^3). Frame k uses frames k..k+3. With lengths, frames k >= lengths[b] - 3 (those reaching
    into padding) are set to 0, as FlowMDM.

    Args:
      joints: [B, T, J, 3] joint positions (metres), T >= 4.
      lengths: optional [B] valid frames per sample, each in [4, T]; None = all T frames.
    Returns:
      [B, T - 3] jerk.
    """
    _require_rank(joints, 4, "joints", "[B, T, J, 3]")
    batch, num_frames, _, coords = np.shape(joints)
    assert coords == 3, f"joints must be [B, T, J, 3], got shape {tuple(np.shape(joints))}"
    if num_frames < 4:
        raise ValueError(f"jerk needs at least 4 frames, got T={num_frames}")
    if lengths is None:
        valid = np.full((batch,), num_frames - 3, dtype=np.int32)
    else:
        lengths = np.asarray(lengths)
        if lengths.shape != (batch,) or not np.issubdtype(lengths.dtype, np.integer):
            raise ValueError(f"lengths must be [{batch}] integers, got {lengths!r}")
        if np.any(lengths < 4) or np.any(lengths > num_frames):
            raise ValueError(f"lengths must be in [4, T={num_frames}], got min {lengths.min()} max {lengths.max()}")
        valid = (lengths - 3).astype(np.int32)
    return _jerk_frames(_floating(joints), jnp.asarray(valid))


def jerk_curve(joints: ArrayLike, lengths: ArrayLike | None = None) -> jax.Array:
    """Mean jerk per frame over samples, FlowMDM's `evaluate_jerk` curve.

    The mean over the batch includes the zeroed frames of shorter samples, as FlowMDM's
    `all_jerks.mean(axis=0)`; FlowMDM only reports jerk on equal-length transition windows.

    Args:
      joints: [B, T, J, 3] joint positions (metres).
      lengths: optional [B] valid frames, see `per_sample_jerk`.
    Returns:
      [T - 3] curve; index k covers frames k..k+3.
    """
    return jnp.mean(per_sample_jerk(joints, lengths), axis=0)


def peak_jerk(curve: ArrayLike) -> jax.Array:
    """Peak Jerk (PJ): the maximum of a jerk curve [T - 3] (FlowMDM `evaluate_jerk`)."""
    _require_rank(curve, 1, "curve", "[T - 3]")
    return jnp.max(_floating(curve))


def area_under_jerk(curve: ArrayLike, gt_level: float) -> jax.Array:
    """Area Under the Jerk curve (AUJ): sum over frames of |curve - gt_level| (FlowMDM `evaluate_jerk`).

    Args:
      curve: [T - 3] jerk curve.
      gt_level: ground-truth jerk level in the curve's units, e.g. `HUMANML3D_GT_JERK` for
        HumanML3D joints at 20 fps (FlowMDM's constant).
    """
    _require_rank(curve, 1, "curve", "[T - 3]")
    return jnp.sum(jnp.abs(_floating(curve) - gt_level))


class TransitionJerk(NamedTuple):
    """Jerk around transitions.

    Attributes:
      curve: [window - 3] mean jerk over all transition windows; with transition frame t and window
        [t - window // 2, ...), index k covers frames t - window // 2 + k .. + 3, so the jerks that
        include the step t-1 -> t are k = window // 2 - 3 .. window // 2 - 1 (centred at
        window // 2 - 2, where FlowMDM's plot puts the transition).
      peak_jerk: max of the curve.
      area_under_jerk: sum of |curve - gt_level|.
      num_windows: transition windows that fit and were stacked.
    """

    curve: jax.Array
    peak_jerk: jax.Array
    area_under_jerk: jax.Array
    num_windows: int


def transition_jerk(
    joints_list: Sequence[ArrayLike],
    transitions_list: Sequence[Sequence[int]],
    *,
    gt_level: float,
    window: int = JERK_TRANSITION_WINDOW,
) -> TransitionJerk:
    """Peak Jerk and AUJ over windows centred on transitions, FlowMDM's transition evaluation.

    FlowMDM cuts `transition_length` frames (default 60) around each transition of every generated
    sequence (`datasets_composition.py`), stacks them, and scores them with `evaluate_jerk`; this
    does the same with `transition_windows` (windows that do not fit are skipped).

    Args:
      joints_list: sequences of joint positions, each [T_i, J, 3] (metres).
      transitions_list: per sequence, its transition frames (first frame of each new segment).
      gt_level: ground-truth jerk level, e.g. `HUMANML3D_GT_JERK`.
      window: frames per transition window.
    Returns:
      TransitionJerk.
    """
    if len(joints_list) != len(transitions_list):
        raise ValueError(
            f"joints_list has {len(joints_list)} sequences but transitions_list has {len(transitions_list)}"
        )
    _check_window(window)
    if window < 4:
        raise ValueError(f"jerk windows need at least 4 frames, got window={window}")
    stacked = []
    for index, (joints, transitions) in enumerate(zip(joints_list, transitions_list)):
        assert np.ndim(joints) == 3 and np.shape(joints)[-1] == 3, (
            f"joints_list[{index}] must be [T, J, 3], got shape {tuple(np.shape(joints))}")
        windows = transition_windows(np.asarray(joints), transitions, window)
        if windows.shape[0]:
            stacked.append(windows)
    if not stacked:
        raise ValueError(f"no transition window of {window} frames fits in any sequence")
    windows = np.concatenate(stacked, axis=0)
    curve = jerk_curve(windows)
    return TransitionJerk(
        curve=curve,
        peak_jerk=peak_jerk(curve),
        area_under_jerk=area_under_jerk(curve, gt_level),
        num_windows=int(windows.shape[0]),
    )


# ------------------------------------------------------------------------------------------------
# Position error


def mpjpe(pred_joints: ArrayLike, gt_joints: ArrayLike, mask: ArrayLike | None = None, scale: float = 1000.0) -> jax.Array:
    """Mean per-joint position error: mean Euclidean distance between matching joints, times scale.

    With inputs in metres and the default scale 1000 the result is in millimetres. Works under
    `jax.jit` (scale static). A mask selecting no frame gives NaN.

    Args:
      pred_joints: [..., T, J, 3] predicted positions.
      gt_joints: same shape, ground truth.
      mask: optional [..., T] frame weights (bool or 0/1), e.g. valid frames of padded clips.
      scale: unit factor applied to the mean distance (1000: metres -> millimetres).
    Returns:
      Scalar mean over all leading axes, (masked) frames and joints.
    """
    assert np.ndim(pred_joints) >= 3 and np.shape(pred_joints)[-1] == 3, (
        f"pred_joints must be [..., T, J, 3], got shape {tuple(np.shape(pred_joints))}")
    assert np.shape(pred_joints) == np.shape(gt_joints), (
        f"pred_joints {tuple(np.shape(pred_joints))} and gt_joints {tuple(np.shape(gt_joints))} differ in shape")
    distances = jnp.linalg.norm(_floating(pred_joints) - _floating(gt_joints), axis=-1)  # [..., T, J]
    if mask is None:
        return scale * jnp.mean(distances)
    assert np.shape(mask) == np.shape(distances)[:-1], (
        f"mask must be {tuple(np.shape(distances)[:-1])} ([..., T]), got {tuple(np.shape(mask))}")
    weights = jnp.broadcast_to(jnp.asarray(mask).astype(distances.dtype)[..., None], distances.shape)
    return scale * jnp.sum(distances * weights) / jnp.sum(weights)
