"""Stateless VQ-VAE training batches: random windows, time-resampling and mirroring, all in numpy.

`vqvae_batch(source, seed, step, ...)` is a pure function of (seed, step) (and the other arguments):
it draws everything from `np.random.default_rng([seed, step])`, so a resumed run sees exactly the data
it would have seen.

Per item, in this order of draws (each a vector over the batch, always all four, whatever the options):
  1. motion: uniform over the source's motions at least `window` frames long (T2M-GPT's VQ loader
     samples motions uniformly), or `weighting="length"`: proportional to the number of window starts;
  2. speed factor s: log-uniform in `speed_range` (so s and 1/s are equally likely); clamped per item
     to (T - 1) / (window - 1) so the resampled window fits in the motion (short motions play at most
     that fast; every motion allows s = 1);
  3. start frame t0: an integer, uniform over 0 .. floor((T - 1) - (window - 1) s);
  4. mirror flag: uniform < mirror_prob.

Time-resampling: output frame k is the motion at time t0 + k s, linearly interpolated between the two
neighbouring frames (HumanML3D features; s = 1 copies frames exactly). Velocity-type channels (root
rotation velocity, root linear velocity, local joint velocities) are per-frame quantities, so they are
multiplied by s: playing s times faster moves s times farther per output frame. The root rotation
velocity is the half-angle step itself (arcsin of sin), so the rule is linear there too. Foot contacts
stay binary: they take the value of the nearest source frame (frac >= 0.5 takes the later one).
Interpolated 6-D rotations are left as they are (not re-orthonormalised). This is a first-order
approximation of resampling the joints and recomputing the features (exact, but far slower): root
velocities are expressed in the per-frame root frame, and contacts would depend on speed.

Mirroring is `mirror_features` (a signed permutation of the channels), applied to de-normalised
features, then the batch is normalised with the source's Mean/Std.
"""

from __future__ import annotations

from typing import Optional, Sequence

import numpy as np

from t2lm_jax.errors import T2LMError
from t2lm_jax.motion.representation import FeatureLayout, mirror_features


def mirror_permutation(dim: int) -> tuple[np.ndarray, np.ndarray]:
    """(index [D] int, sign [D] float32) with mirror_features(x) == sign * x[..., index].

    Read off `mirror_features` applied to the identity matrix (it is linear: a signed permutation).
    """
    matrix = np.asarray(mirror_features(np.eye(dim, dtype=np.float32)))  # row i: mirror of e_i
    # output channel c = sum_i x_i * matrix[i, c]
    index = np.argmax(np.abs(matrix), axis=0)
    sign = matrix[index, np.arange(dim)].astype(np.float32)
    if not (np.count_nonzero(matrix) == dim and np.all(np.abs(sign) == 1.0)):
        raise T2LMError("mirror_features is not a signed permutation; cannot build the numpy mirror")
    return index.astype(np.int64), sign


def velocity_channels(layout: FeatureLayout) -> np.ndarray:
    """Bool [D]: the channels scaled by the speed factor (root rot/linear velocity, local velocities)."""
    mask = np.zeros(layout.dim, bool)
    for group in (layout.root_rot_velocity, layout.root_linear_velocity, layout.local_velocity):
        mask[group] = True
    return mask


class MotionWindows:
    """The motions VQ-VAE windows are cut from: raw features concatenated in one float32 array.

    Args:
      motions: raw (unnormalised) features [T_i, D], one array per motion.
      mean, std: [D] statistics the batches are normalised with (None: zeros / ones).
      ids: names of the motions (for reports), default "0", "1", ...
      window: motions shorter than this are dropped.
    """

    def __init__(
        self,
        motions: Sequence[np.ndarray],
        mean: Optional[np.ndarray] = None,
        std: Optional[np.ndarray] = None,
        ids: Optional[Sequence[str]] = None,
        window: int = 64,
    ):
        window = int(window)
        if window < 2:
            raise T2LMError(f"window must be at least 2 frames, got {window}")
        motions = [np.asarray(m, np.float32) for m in motions]
        ids = [str(i) for i in range(len(motions))] if ids is None else [str(i) for i in ids]
        if len(ids) != len(motions):
            raise T2LMError(f"MotionWindows: {len(ids)} ids for {len(motions)} motions")
        keep = [i for i, m in enumerate(motions) if m.ndim == 2 and m.shape[0] >= window]
        if not keep:
            raise T2LMError(f"MotionWindows: no motion has at least window={window} frames")
        dim = motions[keep[0]].shape[1]
        for i in keep:
            if motions[i].shape[1] != dim:
                raise T2LMError(f"MotionWindows: motion {ids[i]!r} has width {motions[i].shape[1]}, expected {dim}")
        self.layout = FeatureLayout.from_dim(dim, "MotionWindows")
        self.window = window
        self.ids = [ids[i] for i in keep]
        self.lengths = np.array([motions[i].shape[0] for i in keep], np.int64)
        self.offsets = np.concatenate([[0], np.cumsum(self.lengths)[:-1]]).astype(np.int64)
        self.frames = np.concatenate([motions[i] for i in keep], axis=0)  # [sum T, D] raw
        self.mean = np.zeros(dim, np.float32) if mean is None else np.asarray(mean, np.float32)
        self.std = np.ones(dim, np.float32) if std is None else np.asarray(std, np.float32)
        if self.mean.shape != (dim,) or self.std.shape != (dim,):
            raise T2LMError(f"MotionWindows: mean/std must have shape ({dim},)")
        if np.any(self.std <= 0):
            raise T2LMError("MotionWindows: every std entry must be > 0")
        self.velocity_mask = velocity_channels(self.layout)
        self.contact_channels = np.arange(self.layout.dim)[self.layout.foot_contacts]
        self.mirror_index, self.mirror_sign = mirror_permutation(dim)

    @classmethod
    def from_dataset(cls, dataset, window: int = 64) -> "MotionWindows":
        """Every loaded motion of a `HumanML3DDataset` (whole stored arrays, not caption crops) that
        has at least `window` frames, with the dataset's Mean/Std (identity if it is unnormalised)."""
        ids = list(dataset.motions)
        return cls([dataset.motions[i] for i in ids], dataset.mean, dataset.std, ids, window)

    @property
    def dim(self) -> int:
        return self.layout.dim

    def __len__(self) -> int:
        return len(self.lengths)

    def normalize(self, features: np.ndarray) -> np.ndarray:
        return ((np.asarray(features, np.float32) - self.mean) / self.std).astype(np.float32)

    def denormalize(self, features: np.ndarray) -> np.ndarray:
        return (np.asarray(features, np.float32) * self.std + self.mean).astype(np.float32)

    def motion(self, index: int) -> np.ndarray:
        """Raw features [T, D] of motion `index` (a view)."""
        return self.frames[self.offsets[index]:self.offsets[index] + self.lengths[index]]


def vqvae_batch(
    source: MotionWindows,
    seed: int,
    step: int,
    batch_size: int,
    window: Optional[int] = None,
    speed_range: Optional[tuple[float, float]] = (0.8, 1.25),
    mirror_prob: float = 0.5,
    weighting: str = "uniform",
    return_info: bool = False,
    rows: Optional[slice] = None,
) -> dict:
    """The VQ-VAE batch of step `step`: dict(motion [B, window, D] float32 normalised, mask [B, window]).

    A pure function of its arguments (see the module docstring for the draws). `window` defaults to
    `source.window` and must not exceed it. `speed_range=None` disables resampling (s = 1).
    `weighting`: "uniform" over motions, or "length" (proportional to the number of start frames).
    `return_info` adds motion_index, start (int), speed (float64) and mirrored (bool), each [B].
    The mask is all ones (every window is full); it is there for losses that take one.
    `rows` (a slice of range(batch_size)): only those rows of that batch, each equal to the same row of the
    whole batch (the draws are made for all rows; the windows are built for these only): what one process of
    a multi-process run feeds.
    """
    window = source.window if window is None else int(window)
    if not 2 <= window <= source.window:
        raise T2LMError(f"window {window} must be between 2 and the source's window ({source.window})")
    batch_size = int(batch_size)
    if batch_size < 1:
        raise T2LMError(f"batch_size must be >= 1, got {batch_size}")
    if not 0.0 <= mirror_prob <= 1.0:
        raise T2LMError(f"mirror_prob must be in [0, 1], got {mirror_prob}")
    if speed_range is not None:
        lo, hi = float(speed_range[0]), float(speed_range[1])
        if not 0 < lo <= hi:
            raise T2LMError(f"speed_range must be 0 < low <= high, got {speed_range}")
    if seed < 0 or step < 0:
        raise T2LMError(f"seed and step must be >= 0, got seed={seed}, step={step}")

    rng = np.random.default_rng([int(seed), int(step)])
    lengths = source.lengths
    u_motion = rng.random(batch_size)
    u_speed = rng.random(batch_size)
    u_start = rng.random(batch_size)
    u_mirror = rng.random(batch_size)

    if weighting == "uniform":
        motion_index = np.minimum((u_motion * len(lengths)).astype(np.int64), len(lengths) - 1)
    elif weighting == "length":
        cumulative = np.cumsum(lengths - window + 1, dtype=np.float64)
        motion_index = np.searchsorted(cumulative, u_motion * cumulative[-1], side="right")
        motion_index = np.minimum(motion_index, len(lengths) - 1)
    else:
        raise T2LMError(f"weighting must be 'uniform' or 'length', got {weighting!r}")

    length = lengths[motion_index]
    if speed_range is None:
        speed = np.ones(batch_size)
    else:
        speed = np.exp(np.log(lo) + u_speed * (np.log(hi) - np.log(lo)))
    speed = np.minimum(speed, (length - 1) / (window - 1))
    last_start = np.floor((length - 1) - (window - 1) * speed + 1e-9).astype(np.int64)
    start = np.minimum((u_start * (last_start + 1)).astype(np.int64), last_start)
    mirrored = u_mirror < mirror_prob
    if rows is not None:
        motion_index, length, speed, start, mirrored = (
            value[rows] for value in (motion_index, length, speed, start, mirrored))
        batch_size = len(motion_index)

    # Source times [B, W] -> neighbouring frames and weights.
    times = start[:, None] + np.arange(window)[None, :] * speed[:, None]
    frame0 = np.floor(times + 1e-9).astype(np.int64)
    frame0 = np.minimum(frame0, (length - 1)[:, None])
    frac = np.clip(times - frame0, 0.0, 1.0).astype(np.float32)
    frame1 = np.minimum(frame0 + 1, (length - 1)[:, None])
    base = source.offsets[motion_index][:, None]
    first = source.frames[base + frame0]  # [B, W, D]
    second = source.frames[base + frame1]
    later = frac >= 0.5
    contacts = np.where(later[..., None], second[..., source.contact_channels], first[..., source.contact_channels])
    second -= first
    second *= frac[..., None]
    first += second  # linear interpolation, in place
    first[..., source.contact_channels] = contacts

    # Velocity channels scale with the speed; then mirror; then normalise.
    scale = np.where(source.velocity_mask[None, :], speed[:, None], 1.0).astype(np.float32)  # [B, D]
    first *= scale[:, None, :]
    if mirrored.any():
        first[mirrored] = first[mirrored][..., source.mirror_index] * source.mirror_sign
    first -= source.mean
    first /= source.std  # (x - mean) / std, bit-identical to HumanML3DDataset.normalize_features

    batch = {"motion": first, "mask": np.ones((batch_size, window), np.float32)}
    if return_info:
        batch.update(motion_index=motion_index, start=start, speed=speed, mirrored=mirrored)
    return batch


def eval_windows(source: MotionWindows, window: Optional[int] = None, max_items: Optional[int] = None) -> dict:
    """Deterministic validation windows: non-overlapping, from frame 0 of each motion, no augmentation.

    Ordered by window number, then motion (every motion's first window, then every second window, ...),
    so a `max_items` cap still covers as many motions as possible. Returns dict(motion [N, window, D]
    float32 normalised, mask [N, window] ones, motion_index [N], start [N]).
    """
    window = source.window if window is None else int(window)
    if not 2 <= window <= source.window:
        raise T2LMError(f"window {window} must be between 2 and the source's window ({source.window})")
    counts = source.lengths // window
    most = int(counts.max())
    number, motion = np.meshgrid(np.arange(most), np.arange(len(counts)), indexing="ij")
    valid = number < counts[motion]
    number, motion = number[valid], motion[valid]  # row-major: by window number, then motion
    if max_items is not None:
        if max_items < 1:
            raise T2LMError(f"max_items must be >= 1 or None, got {max_items}")
        number, motion = number[:max_items], motion[:max_items]
    start = number * window
    rows = source.offsets[motion][:, None] + start[:, None] + np.arange(window)[None, :]
    motion_frames = source.normalize(source.frames[rows])
    return {
        "motion": motion_frames,
        "mask": np.ones(motion_frames.shape[:2], np.float32),
        "motion_index": motion.astype(np.int64),
        "start": start.astype(np.int64),
    }


__all__ = ["MotionWindows", "vqvae_batch", "eval_windows", "mirror_permutation", "velocity_channels"]
