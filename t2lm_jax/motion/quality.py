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
- `jerk_per_frame`: FlowMDM's jerk (third difference of positions, L1 over xyz, max over joints) per frame.
- `boundary_measures` / `reference_levels` / `boundary_report`: the transition between two sentences of a
  long motion measured over the window around it (peak jerk, foot skating, ground penetration, root speed
  jump), against the levels of the same measures on the training data's motions (`quality_reference.json`
  of a model folder), flagging what lies beyond them.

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


def jerk_per_frame(joints) -> ArrayLike:
    """Jerk [..., T-3] of joints [..., T, J, 3]: max over joints of sum over xyz |x[t+3] - 3x[t+2] + 3x[t+1] -
    x[t]| (metres per frame^3; FlowMDM's `calculate_jerk`, whose HumanML3D level is 0.0330)."""
    xp = _xp(joints)
    joints = joints if xp is jnp else np.asarray(joints, np.float64)
    if joints.ndim < 3 or joints.shape[-1] != 3 or joints.shape[-3] < 4:
        raise T2LMError(f"jerk_per_frame: joints must be [..., T >= 4, J, 3], got shape {tuple(joints.shape)}")
    third = joints[..., 3:, :, :] - 3 * joints[..., 2:-1, :, :] + 3 * joints[..., 1:-2, :, :] - joints[..., :-3, :, :]
    return xp.max(xp.sum(xp.abs(third), axis=-1), axis=-1)


TRANSITION_WINDOW = 60  # frames around a boundary (FlowMDM's transition window at 20 fps)
SPEED_FRAMES = 10  # frames each side whose mean root speed the jump compares
BOUNDARY_MEASURES = ("peak_jerk", "foot_skating", "penetration", "root_speed_jump")


def boundary_measures(joints, frame: int, fps: float = 20.0, window: int = TRANSITION_WINDOW) -> dict:
    """The measures of the `window` frames centred on `frame` (clipped to the motion) of joints [T, J, 3]:
    peak_jerk (max `jerk_per_frame`), foot_skating (m/s, `foot_skating_speed` mean; 0 without contact),
    penetration (m below y = 0, `ground_penetration` max depth) and root_speed_jump (m/s: the mean horizontal
    root speed over the SPEED_FRAMES steps after `frame` minus that over the steps before it, absolute)."""
    joints = np.asarray(joints)  # only the frames read below are converted: O(window) per boundary
    if joints.ndim != 3 or joints.shape[0] < 8:
        raise T2LMError(f"boundary_measures: joints must be [T >= 8, J, 3], got {joints.shape}")
    frame = int(frame)
    first = max(0, frame - window // 2)
    last = min(len(joints), first + window)
    first = max(0, last - window)
    part = joints[first:last].astype(np.float64)
    skating = float(foot_skating_speed(part, fps=fps).mean)
    lo, hi = max(0, frame - SPEED_FRAMES), min(len(joints), frame + SPEED_FRAMES + 1)
    root = joints[lo:hi, 0, [0, 2]].astype(np.float64)
    speed = np.linalg.norm(np.diff(root, axis=0), axis=-1) * fps  # step k: frames lo + k -> lo + k + 1
    before = speed[:max(0, frame - lo)]
    after = speed[frame - lo:frame - lo + SPEED_FRAMES]
    jump = abs(float(after.mean()) - float(before.mean())) if len(before) and len(after) else 0.0
    return {"peak_jerk": float(np.max(jerk_per_frame(part))),
            "foot_skating": 0.0 if np.isnan(skating) else skating,
            "penetration": float(ground_penetration(part).max_depth),
            "root_speed_jump": jump}


def reference_levels(motions: Sequence, fps: float = 20.0, per_motion: int = 4, seed: int = 0,
                     window: int = TRANSITION_WINDOW) -> dict:
    """{measure: {"median", "p99"}} of `boundary_measures` at up to `per_motion` random frames of each motion
    (joints [T, J, 3], metres; those shorter than `window` are skipped), plus "windows" counted: the range a
    transition of a model trained on these motions is compared with."""
    rng = np.random.default_rng(seed)
    values = {name: [] for name in BOUNDARY_MEASURES}
    for joints in motions:
        joints = np.asarray(joints)
        if len(joints) < window:
            continue
        for frame in rng.integers(window // 2, len(joints) - window // 2 + 1, size=per_motion):
            for name, value in boundary_measures(joints, int(frame), fps, window).items():
                values[name].append(value)
    count = len(values["peak_jerk"])
    if not count:
        raise T2LMError(f"reference_levels: no motion has {window} frames")
    levels = {name: {"median": float(np.median(v)), "p99": float(np.percentile(v, 99))} for name, v in values.items()}
    return {"windows": count, "window_frames": window, **levels}


def dataset_reference_levels(root, split: str = "train", max_motions: int = 2000, seed: int = 0) -> dict:
    """`reference_levels` of up to `max_motions` motions (drawn with `seed`) of a HumanML3D-layout folder's
    split, their joints recovered from the features (new_joint_vecs) as generated motions' are."""
    from t2lm_jax.data.humanml3d import HumanML3DDataset
    from t2lm_jax.motion.representation import features_to_joints

    dataset = HumanML3DDataset(root, split=split, normalize=False)
    names = sorted(dataset.motions)
    rng = np.random.default_rng(seed)
    if len(names) > max_motions:
        names = [names[i] for i in sorted(rng.choice(len(names), max_motions, replace=False))]
    joints_num = (dataset.feature_dim + 1) // 12
    motions = [np.asarray(features_to_joints(dataset.motions[name], joints_num=joints_num)) for name in names]
    return dict(reference_levels(motions, seed=seed), data_root=str(root), split=split, motions=len(motions))


def flag_level(reference: dict, name: str) -> float:
    """The value of measure `name` beyond which a boundary is flagged: the reference's 99th percentile (for
    penetration at least PENETRATION_TOLERANCE)."""
    level = float(reference[name]["p99"])
    return max(level, PENETRATION_TOLERANCE) if name == "penetration" else level


def boundary_report(joints, boundaries: Sequence[int], fps: float = 20.0, reference: dict | None = None) -> list[dict]:
    """One entry per boundary frame: {"frame", "seconds", measures..., "flags"}: the measures above the
    reference's 99th percentile (`reference_levels`; none without a reference), penetration only beyond
    PENETRATION_TOLERANCE too (floor-aligned data has none at all)."""
    report = []
    for frame in boundaries:
        measures = boundary_measures(joints, int(frame), fps)
        flags = [] if reference is None else [
            name for name in BOUNDARY_MEASURES if measures[name] > flag_level(reference, name)]
        report.append({"frame": int(frame), "seconds": round(int(frame) / fps, 3), **measures, "flags": flags})
    return report


def describe_boundary(entry: dict, reference: dict | None = None) -> str:
    """One console line of a `boundary_report` entry."""
    def level(name, unit, digits):
        text = f"{name.replace('_', ' ')} {entry[name]:.{digits}f}{unit}"
        if reference is not None:
            text += f" (data ≤ {flag_level(reference, name):.{digits}f})"
        return text
    parts = [level("peak_jerk", "", 4), level("foot_skating", " m/s", 3), level("penetration", " m", 3),
             level("root_speed_jump", " m/s", 3)]
    verdict = "" if reference is None else (
        "  OUTSIDE the training data: " + ", ".join(entry["flags"]) if entry["flags"] else "  within the data")
    return f"boundary at frame {entry['frame']} ({entry['seconds']:.2f} s): " + ", ".join(parts) + verdict


__all__: Sequence[str] = (
    "CONTACT_THRESHOLD", "PENETRATION_TOLERANCE", "Penetration", "SkatingSpeed", "floor_height",
    "foot_contacts", "foot_joints", "foot_skating_speed", "ground_penetration", "jerk_per_frame",
    "boundary_measures", "reference_levels", "dataset_reference_levels", "boundary_report", "describe_boundary", "BOUNDARY_MEASURES",
)
