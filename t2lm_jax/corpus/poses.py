"""Pose building blocks of the in-place and upper-body families (contract: FAMILIES.md).

Timing: durations drawn in seconds and turned into frames (`frames`), curves through keyed values with
smoothstep between keys (`keys`, `plateau`) or monotone cubic ones (`monotone_curve`), durations scaled to
fit the clip (`fit_length`), the clip length checked against the corpus range (`checked_length`).

Arm poses are 4-vectors (shoulder flexion, shoulder abduction, shoulder outward twist, elbow
flexion) in radians, blended per frame (`apply_arm`, `rest_arm`). The arm's forward kinematics is one
chain, pelvis -> spine -> collar -> shoulder (`arm_chain`, once per base pose) -> elbow -> wrist
(`wrist_positions`, batched over arm poses); target poses (clapping hands, punching fists, reaching for
the floor, pushing) are found by inverse kinematics on the given body so that hands meet where they
should: `solve_arm` (one wrist, bounded least squares) and `solve_arms` (many wrists at once, damped
Gauss-Newton). Leg poses that move while both feet are planted are
left-right symmetric and keep the feet flat (ankle dorsiflexion = knee flexion - thigh angle,
`apply_legs`), so the realiser never has to make a foot slide; `shift_hips` moves the pelvis
sideways over planted feet. Generators using these write a `PoseTrack` facing +z (heading 0) and
start and end calm, with smooth ramps in and out of the action.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from scipy.optimize import least_squares

from t2lm_jax.corpus.body import (
    FPS,
    L_ANKLE,
    L_COLLAR,
    L_ELBOW,
    L_HIP,
    L_SHOULDER,
    L_WRIST,
    PELVIS,
    R_ANKLE,
    R_COLLAR,
    R_ELBOW,
    R_HIP,
    R_SHOULDER,
    R_WRIST,
    SPINE1,
    SPINE2,
    SPINE3,
    Body,
    PoseTrack,
    body_frame_joints,
    euler_matrices,
    smoothstep,
)

DEG = np.pi / 180.0
MAX_FRAMES = 196
MIN_FRAMES = 41  # features have T - 1 frames; HumanML3D's reader keeps 40 or more
WRIST = {"left": L_WRIST, "right": R_WRIST}
ELBOW_JOINT = {"left": L_ELBOW, "right": R_ELBOW}
SHOULDER_JOINT = {"left": L_SHOULDER, "right": R_SHOULDER}
COLLAR_JOINT = {"left": L_COLLAR, "right": R_COLLAR}
OTHER = {"left": "right", "right": "left"}
SIGN = {"left": 1.0, "right": -1.0}  # body-frame x of each side (x is the body's left)


# --- small building blocks ------------------------------------------------------------------------


def frames(rng: np.random.Generator, low_s: float, high_s: float) -> int:
    """A duration drawn uniformly in [low_s, high_s] seconds, in whole frames (at least 1)."""
    return max(1, int(round(rng.uniform(low_s, high_s) * FPS)))


def keys(num_frames: int, keys: Sequence[tuple[float, object]]) -> np.ndarray:
    """[T, ...] values through (frame, value) keys, smoothstep between keys (zero speed at each key).

    Held at the first value before the first key and at the last value after the last one.
    """
    t = np.arange(num_frames, dtype=np.float64)
    first = np.asarray(keys[0][1], np.float64)
    out = np.broadcast_to(first, (num_frames,) + first.shape).copy()
    for (f0, v0), (f1, v1) in zip(keys[:-1], keys[1:]):
        v0, v1 = np.asarray(v0, np.float64), np.asarray(v1, np.float64)
        weight = smoothstep((t - f0) / max(f1 - f0, 1e-9)).reshape((-1,) + (1,) * first.ndim)
        later = t >= f0
        out[later] = (v0 + (v1 - v0) * weight)[later]
    return out


def plateau(num_frames: int, start: float, full: float, stop: float, end: float) -> np.ndarray:
    """[T] 0 before `start`, smooth rise to 1 at `full`, 1 until `stop`, smooth fall to 0 at `end`."""
    return keys(num_frames, [(start, 0.0), (full, 1.0), (stop, 1.0), (end, 0.0)])


def monotone_curve(times, values) -> callable:
    """A function frames [T] -> values [T, D] through (times [K], values [K, D]): per coordinate a monotone
    cubic Hermite curve (Fritsch-Carlson slopes, zero speed at the first and last key and where a coordinate
    turns back), held outside the keys: nothing overshoots, and the coordinates still moving at an inner key
    keep their speed through it."""
    times = np.asarray(times, np.float64)
    values = np.asarray(values, np.float64)
    steps = np.diff(times)
    secant = np.diff(values, axis=0) / steps[:, None]
    slopes = np.zeros_like(values)
    for k in range(1, len(times) - 1):
        d1, d2 = secant[k - 1], secant[k]
        w1, w2 = 2 * steps[k] + steps[k - 1], steps[k] + 2 * steps[k - 1]
        same = d1 * d2 > 0
        safe1, safe2 = np.where(same, d1, 1.0), np.where(same, d2, 1.0)
        slopes[k] = np.where(same, (w1 + w2) / (w1 / safe1 + w2 / safe2), 0.0)

    def at(t):
        t = np.clip(np.asarray(t, np.float64), times[0], times[-1])
        k = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
        h = steps[k]
        tau = ((t - times[k]) / h)[:, None]
        h00, h10 = 2 * tau ** 3 - 3 * tau ** 2 + 1, tau ** 3 - 2 * tau ** 2 + tau
        h01, h11 = -2 * tau ** 3 + 3 * tau ** 2, tau ** 3 - tau ** 2
        return (h00 * values[k] + h10 * h[:, None] * slopes[k] + h01 * values[k + 1]
                + h11 * h[:, None] * slopes[k + 1])

    return at


def fit_length(durations: dict, fixed: Sequence[str] = (), limit: int = MAX_FRAMES - 4) -> dict:
    """Scales the non-fixed durations (frames) down so that they sum to at most `limit`."""
    total = sum(durations.values())
    if total <= limit:
        return durations
    fixed_total = sum(durations[k] for k in fixed)
    scale = (limit - fixed_total) / max(total - fixed_total, 1)
    return {k: (v if k in fixed else max(1, int(np.floor(v * scale)))) for k, v in durations.items()}


def apply_arm(track: PoseTrack, side: str, pose, t=slice(None)) -> None:
    """Adds arm pose(s) [..., 4] = (shoulder flex, abduct, outward twist, elbow flex) to one arm (on the
    frames `t`, default all)."""
    pose = np.asarray(pose, np.float64)
    track.shoulder_flex(side, pose[..., 0], t)
    track.shoulder_abduct(side, pose[..., 1], t)
    track.shoulder_twist(side, pose[..., 2], t)
    track.elbow_flex(side, pose[..., 3], t)


def apply_legs(track: PoseTrack, thigh, knee, tilt=0.0, sides: Sequence[str] = ("left", "right")) -> None:
    """Both legs (symmetric) with flat feet: thigh angle forward of vertical in the world, knee
    flexion, and a forward pelvis tilt (trunk lean from the hips) that the hips compensate."""
    thigh, knee, tilt = (np.asarray(v, np.float64) for v in (thigh, knee, tilt))
    track.pelvis_tilt(tilt)
    for side in sides:
        track.hip_flex(side, thigh + tilt)
        track.knee_flex(side, knee)
        track.ankle_flex(side, knee - thigh)


def shift_hips(track: PoseTrack, angle) -> None:
    """Both legs tilt together in the frontal plane so the pelvis moves to the body's left
    (positive angle, radians) over planted feet; the ankles roll back so the feet stay flat."""
    angle = np.asarray(angle, np.float64)
    for joint_hip, joint_ankle in ((L_HIP, L_ANKLE), (R_HIP, R_ANKLE)):
        track.angles[:, joint_hip, 2] -= angle
        track.angles[:, joint_ankle, 2] += angle


def rest_arm(rng: np.random.Generator) -> np.ndarray:
    """A relaxed hanging arm: a little abduction and elbow bend."""
    return np.array([rng.uniform(0, 6), rng.uniform(2, 6), 0.0, rng.uniform(6, 14)]) * DEG


def rest_joints(body: Body) -> np.ndarray:
    """[22, 3] standing rest pose, pelvis at the origin, facing +z."""
    return body_frame_joints(PoseTrack.standing(1), body)[0]


# --- the arm: forward and inverse kinematics -------------------------------------------------------


def arm_chain(body: Body, side: str, base: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(shoulder position [3], the rotation above the shoulder [3, 3]) of the base angles [22, 3] (pelvis at
    the origin, heading 0): forward kinematics of the pelvis, the spine and the collar."""
    offsets = body.rest_offsets
    local = euler_matrices(base)
    rotation, position = local[PELVIS], np.zeros(3)
    for joint in (SPINE1, SPINE2, SPINE3, COLLAR_JOINT[side]):
        position = position + rotation @ offsets[joint]
        rotation = rotation @ local[joint]
    return position + rotation @ offsets[SHOULDER_JOINT[side]], rotation


def wrist_positions(body: Body, side: str, base: np.ndarray, poses: np.ndarray, chain=None) -> np.ndarray:
    """[N, 3] wrist positions (pelvis at the origin) of arm poses [N, 4] (`apply_arm`'s order) added to the
    base angles [22, 3]: the shoulder and the elbow turned by the pose, the two bones walked from the
    shoulder; `chain` = `arm_chain(body, side, base)` (computed when not given)."""
    shoulder_position, above = arm_chain(body, side, base) if chain is None else chain
    sign, zero = SIGN[side], np.zeros(len(poses))
    shoulder = base[SHOULDER_JOINT[side]] + np.stack([-poses[:, 0], sign * poses[:, 2], sign * poses[:, 1]], -1)
    elbow = base[ELBOW_JOINT[side]] + np.stack([-poses[:, 3], zero, zero], -1)
    upper = above @ euler_matrices(shoulder)
    offsets = body.rest_offsets
    return (shoulder_position + upper @ offsets[ELBOW_JOINT[side]]
            + (upper @ euler_matrices(elbow)) @ offsets[WRIST[side]])


def solve_arm(body: Body, side: str, target, guess, lower, upper, base: np.ndarray | None = None,
              regularise: float = 0.03) -> np.ndarray:
    """Arm pose (4,) putting the wrist at `target` (body frame, pelvis at origin) on the base angles [22, 3]
    (standing when None), near `guess`: bounded least squares (scipy) on `wrist_positions`."""
    base = np.zeros((22, 3)) if base is None else np.asarray(base, np.float64)
    guess = np.clip(np.asarray(guess, np.float64), lower, upper)
    chain = arm_chain(body, side, base)

    def residual(pose):
        wrist = wrist_positions(body, side, base, pose[None], chain)[0]
        return np.concatenate([wrist - target, regularise * (pose - guess)])

    return least_squares(residual, guess, bounds=(lower, upper), xtol=1e-10, ftol=1e-10).x


def solve_arms(body: Body, tasks, lower: np.ndarray, upper: np.ndarray, iterations: int, step: float = 1e-4,
               regularise: float = 0.03) -> list[np.ndarray]:
    """Arm poses (4,) putting wrists at targets, all solved together: `tasks` is a list of (side, target (3,),
    guess (4,), base angles [22, 3] or None). Damped Gauss-Newton with a finite-difference Jacobian (`step`
    rad) on `wrist_positions`, pulled toward the guess (`regularise`: metres of wrist error per radian) and
    kept within `lower`..`upper`."""
    poses = np.array([np.clip(guess, lower, upper) for _, _, guess, _ in tasks], np.float64)
    guesses = poses.copy()
    targets = np.array([target for _, target, _, _ in tasks], np.float64)
    bases = [np.zeros((22, 3)) if angles is None else np.asarray(angles, np.float64) for _, _, _, angles in tasks]
    chains = [arm_chain(body, side, base) for (side, _, _, _), base in zip(tasks, bases)]
    probes = np.concatenate([np.zeros((1, 4)), step * np.eye(4)])  # the pose and its 4 perturbations
    for _ in range(iterations):
        wrists = np.stack([wrist_positions(body, side, base, poses[i] + probes, chain)
                           for i, ((side, _, _, _), base, chain) in enumerate(zip(tasks, bases, chains))])
        jacobian = np.swapaxes((wrists[:, 1:] - wrists[:, :1]) / step, 1, 2)  # [n, 3, 4]
        residual = wrists[:, 0] - targets
        normal = np.swapaxes(jacobian, 1, 2) @ jacobian + regularise ** 2 * np.eye(4)
        gradient = (np.swapaxes(jacobian, 1, 2) @ residual[..., None])[..., 0] + regularise ** 2 * (poses - guesses)
        poses = np.clip(poses - np.linalg.solve(normal, gradient[..., None])[..., 0], lower, upper)
    return list(poses)


def checked_length(num_frames: int) -> int:
    """The clip length, asserted to be within the corpus range (an internal invariant)."""
    if not MIN_FRAMES <= num_frames <= MAX_FRAMES:
        raise AssertionError(f"clip length {num_frames} outside {MIN_FRAMES}..{MAX_FRAMES}")
    return num_frames


__all__ = ["COLLAR_JOINT", "DEG", "ELBOW_JOINT", "MAX_FRAMES", "MIN_FRAMES", "OTHER", "SHOULDER_JOINT", "SIGN",
           "WRIST", "apply_arm", "apply_legs", "arm_chain", "checked_length", "fit_length", "frames", "keys",
           "monotone_curve", "plateau", "rest_arm", "rest_joints", "shift_hips", "solve_arm", "solve_arms",
           "wrist_positions"]
