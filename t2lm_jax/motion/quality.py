"""Motion-quality measures on joint positions [..., T, J, 3] (metres, Y up, floor at y = 0).

Array-API generic: JAX arrays (also traced, under `jax.jit`; the skeleton, fps and threshold are
then static) are measured with `jax.numpy` and give JAX arrays; anything else (numpy arrays, lists)
with numpy, giving numpy values (no compilation per clip length). Batched over leading axes.

- `foot_contacts`: HumanML3D's contact rule (squared per-frame displacement of each foot joint below
  a threshold), flags [..., T-1, 4] ordered like the last 4 features: left ankle, left toe, right
  ankle, right toe (T2M joints 7, 10, 8, 11).
- `foot_skating_speed`: mean horizontal speed (m/s) of the foot joints over the frame steps where
  they are flagged in contact, overall and per foot.
- `ground_penetration`: deepest point below the floor and the fraction of frames with a joint below
  the floor by more than a tolerance.
- `floor_height`: HumanML3D's floor estimate (lowest y over all joints and frames).

HumanML3D applies its contact rule to the retargeted, floor-aligned positions (`canonical_joints`);
here it applies to the joints as given.
"""

from __future__ import annotations

from typing import NamedTuple, Sequence, Union

import jax
import jax.numpy as jnp
import numpy as np

from t2lm_jax.errors import T2LMError
from t2lm_jax.motion.skeleton import KIT_SKELETON, T2M_SKELETON, Skeleton

ArrayLike = Union[np.ndarray, jax.Array]

CONTACT_THRESHOLD = 0.002  # m^2 per frame (HumanML3D's velfactor)
PENETRATION_TOLERANCE = 0.01  # m


class SkatingSpeed(NamedTuple):
    """Mean horizontal speed (m/s) of contact-flagged foot joints; NaN where nothing is flagged.

    Attributes:
      mean: over all four foot joints' flagged steps [...].
      left, right: over the flagged steps of that foot's two joints [...].
      contact_fraction: fraction of (step, foot joint) pairs flagged in contact [...].
    """

    mean: ArrayLike
    left: ArrayLike
    right: ArrayLike
    contact_fraction: ArrayLike


class Penetration(NamedTuple):
    """How far a motion goes below the floor.

    Attributes:
      max_depth: metres below the floor of the lowest joint over all frames, 0 if none is below [...].
      frame_fraction: fraction of frames with any joint lower than floor - tolerance [...].
    """

    max_depth: ArrayLike
    frame_fraction: ArrayLike


def _skeleton_for(joints, skeleton: Skeleton | None) -> Skeleton:
    if skeleton is not None:
        return skeleton
    for known in (T2M_SKELETON, KIT_SKELETON):
        if joints.shape[-2] == known.num_joints:
            return known
    raise T2LMError(f"no built-in skeleton with {joints.shape[-2]} joints (known: 22, 21): pass skeleton=")


def _xp(array):
    return jnp if isinstance(array, jax.Array) else np


def _check(joints, skeleton: Skeleton | None, min_frames: int, what: str):
    """Returns (float array, skeleton) after checking [..., T, J, 3], T >= min_frames and finiteness."""
    if not isinstance(joints, jax.Array):
        joints = np.asarray(joints)
        if not np.issubdtype(joints.dtype, np.floating):
            joints = joints.astype(np.float32)
    if joints.ndim < 3 or joints.shape[-1] != 3:
        raise T2LMError(f"{what}: joints must be [..., T, J, 3], got shape {tuple(joints.shape)}")
    skeleton = _skeleton_for(joints, skeleton)
    if joints.shape[-2] != skeleton.num_joints:
        raise T2LMError(
            f"{what}: joints have {joints.shape[-2]} joints, skeleton {skeleton.name!r} has {skeleton.num_joints}"
        )
    if joints.shape[-3] < min_frames:
        raise T2LMError(f"{what}: needs at least {min_frames} frames, got {joints.shape[-3]}")
    if not isinstance(joints, jax.core.Tracer) and not bool(np.all(np.isfinite(np.asarray(joints)))):
        bad = np.argwhere(~np.isfinite(np.asarray(joints)))[0]
        raise T2LMError(f"{what}: joints contain NaN or Inf (first at index {tuple(int(i) for i in bad)})")
    return joints, skeleton


def foot_joints(skeleton: Skeleton = T2M_SKELETON) -> tuple[int, ...]:
    """The four foot joints in contact-feature order: left (2), then right (2)."""
    return tuple(skeleton.foot_left) + tuple(skeleton.foot_right)


def foot_contacts(joints, threshold: float = CONTACT_THRESHOLD, skeleton: Skeleton | None = None) -> ArrayLike:
    """Bool [..., T-1, 4]: step t (frame t to t+1) of each foot joint has squared displacement < threshold.

    Joint order: left ankle, left toe, right ankle, right toe (the contact features' order).
    """
    joints, skeleton = _check(joints, skeleton, 2, "foot_contacts")
    feet = joints[..., list(foot_joints(skeleton)), :]
    step = feet[..., 1:, :, :] - feet[..., :-1, :, :]
    return _xp(joints).sum(step * step, axis=-1) < threshold


def _masked_mean(xp, values, mask, axes):
    mask = mask.astype(values.dtype)
    count = xp.sum(mask, axis=axes)
    total = xp.sum(values * mask, axis=axes)
    return xp.where(count > 0, total / xp.maximum(count, 1), xp.nan)


def foot_skating_speed(joints, contacts=None, fps: float = 20.0, skeleton: Skeleton | None = None,
                       threshold: float = CONTACT_THRESHOLD) -> SkatingSpeed:
    """Mean horizontal (xz) speed in m/s of the foot joints over the steps where they are in contact.

    `contacts`: bool/0-1 [..., T-1, 4] flags in `foot_contacts` order (e.g. the last 4 features of a
    motion); default `foot_contacts(joints, threshold)`. The speed of step t is
    |xz(t+1) - xz(t)| * fps. Means are NaN where no step is flagged.
    """
    joints, skeleton = _check(joints, skeleton, 2, "foot_skating_speed")
    if fps <= 0:
        raise T2LMError(f"foot_skating_speed: fps must be positive, got {fps}")
    xp = _xp(joints)
    steps = joints.shape[-3] - 1
    if contacts is None:
        contacts = foot_contacts(joints, threshold, skeleton)
    else:
        contacts = xp.asarray(contacts)
        expected = tuple(joints.shape[:-3]) + (steps, 4)
        if tuple(contacts.shape) != expected:
            raise T2LMError(f"foot_skating_speed: contacts must have shape {expected}, got {tuple(contacts.shape)}")
        contacts = contacts > 0.5 if xp.issubdtype(contacts.dtype, xp.floating) else contacts.astype(bool)
    feet = joints[..., list(foot_joints(skeleton)), :]
    step = feet[..., 1:, :, :] - feet[..., :-1, :, :]
    speed = xp.sqrt(step[..., 0] ** 2 + step[..., 2] ** 2) * fps  # [..., T-1, 4]
    return SkatingSpeed(
        mean=_masked_mean(xp, speed, contacts, (-2, -1)),
        left=_masked_mean(xp, speed[..., :2], contacts[..., :2], (-2, -1)),
        right=_masked_mean(xp, speed[..., 2:], contacts[..., 2:], (-2, -1)),
        contact_fraction=xp.mean(contacts.astype(speed.dtype), axis=(-2, -1)),
    )


def ground_penetration(joints, floor: float = 0.0, tolerance: float = PENETRATION_TOLERANCE,
                       skeleton: Skeleton | None = None) -> Penetration:
    """Depth below the floor plane y = `floor`: the deepest joint, and the fraction of frames with any
    joint lower than floor - tolerance (default 1 cm)."""
    joints, _ = _check(joints, skeleton, 1, "ground_penetration")
    xp = _xp(joints)
    lowest = xp.min(joints[..., 1], axis=-1)  # [..., T]
    return Penetration(
        max_depth=xp.maximum(floor - xp.min(lowest, axis=-1), 0.0),
        frame_fraction=xp.mean((lowest < floor - tolerance).astype(joints.dtype), axis=-1),
    )


def floor_height(joints, skeleton: Skeleton | None = None) -> ArrayLike:
    """HumanML3D's floor: the lowest y over all joints and frames [...]."""
    joints, _ = _check(joints, skeleton, 1, "floor_height")
    return _xp(joints).min(joints[..., 1], axis=(-2, -1))


__all__: Sequence[str] = (
    "CONTACT_THRESHOLD", "PENETRATION_TOLERANCE", "Penetration", "SkatingSpeed", "floor_height",
    "foot_contacts", "foot_joints", "foot_skating_speed", "ground_penetration",
)
