"""A container for imported motion capture and the one time-resampling helper.

Readers of real mocap (BVH, DeepMimic) return `Mocap`; `resample_linear` changes its frame rate.
"""

from __future__ import annotations

import dataclasses
from typing import Sequence

import numpy as np

from t2lm_jax.errors import T2LMError


@dataclasses.dataclass(frozen=True)
class Mocap:
    """Joint positions of a captured motion.

    Attributes:
      joints: float32 array [T, J, 3], metres, in the file's own axes.
      names: the J joint names, in the order of `joints`.
      parents: the J parent indices (-1 for the root).
      fps: frames per second.
      source: where it came from (a path), for error messages.
    """

    joints: np.ndarray
    names: tuple[str, ...]
    parents: tuple[int, ...]
    fps: float
    source: str = ""

    def __post_init__(self):
        joints = np.asarray(self.joints)
        if joints.ndim != 3 or joints.shape[-1] != 3:
            raise T2LMError(f"{self.source or 'mocap'}: joints must be [T, J, 3], got {joints.shape}")
        if len(self.names) != joints.shape[1] or len(self.parents) != joints.shape[1]:
            raise T2LMError(
                f"{self.source or 'mocap'}: {joints.shape[1]} joints but {len(self.names)} names "
                f"and {len(self.parents)} parents"
            )
        if not self.fps > 0:
            raise T2LMError(f"{self.source or 'mocap'}: fps must be positive, got {self.fps}")

    @property
    def num_frames(self) -> int:
        return int(self.joints.shape[0])

    def index(self, name: str) -> int:
        return self.names.index(name)


def resample_linear(values: np.ndarray, src_fps: float, dst_fps: float) -> np.ndarray:
    """Resamples a sequence along axis 0 from `src_fps` to `dst_fps` by linear interpolation.

    Output frame k sits at time k / dst_fps; frames run while that time is within the source
    clip, [0, (T - 1) / src_fps]. Any trailing axes are carried along.
    """
    values = np.asarray(values)
    if values.shape[0] == 0:
        raise T2LMError("cannot resample an empty sequence")
    if not (src_fps > 0 and dst_fps > 0):
        raise T2LMError(f"fps must be positive, got src_fps={src_fps}, dst_fps={dst_fps}")
    duration = (values.shape[0] - 1) / src_fps
    num_out = int(np.floor(duration * dst_fps + 1e-9)) + 1
    src_pos = np.arange(num_out) * (src_fps / dst_fps)
    lower = np.clip(np.floor(src_pos).astype(np.int64), 0, values.shape[0] - 1)
    upper = np.clip(lower + 1, 0, values.shape[0] - 1)
    frac = (src_pos - lower).reshape((-1,) + (1,) * (values.ndim - 1))
    out = values[lower] * (1.0 - frac) + values[upper] * frac
    return out.astype(values.dtype, copy=False)


def check_finite(array: np.ndarray, what: str) -> None:
    """Raises T2LMError naming `what` if `array` holds NaN or Inf."""
    array = np.asarray(array)
    if not np.all(np.isfinite(array)):
        bad = np.argwhere(~np.isfinite(array))[0]
        raise T2LMError(f"{what}: contains NaN or Inf (first at index {tuple(int(i) for i in bad)})")


def finite_float32(array: np.ndarray, what: str) -> np.ndarray:
    """`array` as float32; T2LMError naming `what` (`check_finite`) for NaN, Inf, or a finite value beyond
    float32's range (1e300 in a float64 file), which the cast turns into Inf."""
    with np.errstate(over="ignore"):  # the overflow is refused below, as the Inf it became
        cast = np.asarray(array).astype(np.float32, copy=False)
    check_finite(cast, what)
    return cast


__all__: Sequence[str] = ("Mocap", "resample_linear", "check_finite", "finite_float32")
