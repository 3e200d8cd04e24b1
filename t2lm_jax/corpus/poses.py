"""Pose building blocks of the in-place and upper-body families (contract: FAMILIES.md).

Timing: durations drawn in seconds and turned into frames (`frames`), curves through keyed values with
smoothstep between keys (`keys`, `plateau`), durations scaled to fit the clip (`fit_length`), the
clip length checked against the corpus range (`checked_length`).

Arm poses are 4-vectors (shoulder flexion, shoulder abduction, shoulder outward twist, elbow
flexion) in radians, blended per frame (`apply_arm`, `rest_arm`); a few target poses (clapping
hands, punching fists) are found by a small inverse kinematics solve on the given body so that hands
meet where they should (`solve_arm`). Leg poses that move while both feet are planted are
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
    L_HIP,
    L_SHOULDER,
    L_WRIST,
    PARENTS,
    R_ANKLE,
    R_HIP,
    R_SHOULDER,
    R_WRIST,
    Body,
    PoseTrack,
    body_frame_joints,
    body_frame_pose,
    euler_matrices,
    smoothstep,
)

DEG = np.pi / 180.0
MAX_FRAMES = 196
MIN_FRAMES = 41  # features have T - 1 frames; HumanML3D's reader keeps 40 or more
WRIST = {"left": L_WRIST, "right": R_WRIST}
SHOULDER_JOINT = {"left": L_SHOULDER, "right": R_SHOULDER}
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


def fit_length(durations: dict, fixed: Sequence[str] = (), limit: int = MAX_FRAMES - 4) -> dict:
    """Scales the non-fixed durations (frames) down so that they sum to at most `limit`."""
    total = sum(durations.values())
    if total <= limit:
        return durations
    fixed_total = sum(durations[k] for k in fixed)
    scale = (limit - fixed_total) / max(total - fixed_total, 1)
    return {k: (v if k in fixed else max(1, int(np.floor(v * scale)))) for k, v in durations.items()}


def apply_arm(track: PoseTrack, side: str, pose) -> None:
    """Adds arm pose(s) [..., 4] = (shoulder flex, abduct, outward twist, elbow flex) to one arm."""
    pose = np.asarray(pose, np.float64)
    track.shoulder_flex(side, pose[..., 0])
    track.shoulder_abduct(side, pose[..., 1])
    track.shoulder_twist(side, pose[..., 2])
    track.elbow_flex(side, pose[..., 3])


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


def solve_arm(body: Body, side: str, target, guess, lower, upper, base: np.ndarray | None = None,
              regularise: float = 0.03) -> np.ndarray:
    """Arm pose (4,) putting the wrist at `target` (body frame, pelvis at origin), near `guess`.

    The pose moves only the shoulder and the elbow, so the solver's forward kinematics starts from the base
    pose's shoulder frame (computed once) and walks the two bones to the wrist.
    """
    track = PoseTrack.standing(1)
    if base is not None:
        track.angles[0] = base
    guess = np.clip(np.asarray(guess, np.float64), lower, upper)
    shoulder, elbow, wrist = SHOULDER_JOINT[side], PARENTS[WRIST[side]], WRIST[side]
    world, positions = (values[0] for values in body_frame_pose(track, body))  # the base pose's frames
    offsets = body.rest_offsets
    collar_rotation = world[PARENTS[shoulder]]

    def wrist_at(pose):
        trial = PoseTrack.standing(1)
        trial.angles[0, [shoulder, elbow]] = track.angles[0, [shoulder, elbow]]
        apply_arm(trial, side, pose)
        local = euler_matrices(trial.angles[0, [shoulder, elbow]])
        upper_arm = collar_rotation @ local[0]
        return positions[shoulder] + upper_arm @ offsets[elbow] + upper_arm @ local[1] @ offsets[wrist]

    def residual(pose):
        return np.concatenate([wrist_at(pose) - target, regularise * (pose - guess)])

    return least_squares(residual, guess, bounds=(lower, upper), xtol=1e-10, ftol=1e-10).x


def checked_length(num_frames: int) -> int:
    """The clip length, asserted to be within the corpus range (an internal invariant)."""
    if not MIN_FRAMES <= num_frames <= MAX_FRAMES:
        raise AssertionError(f"clip length {num_frames} outside {MIN_FRAMES}..{MAX_FRAMES}")
    return num_frames


__all__ = ["DEG", "MAX_FRAMES", "MIN_FRAMES", "OTHER", "SHOULDER_JOINT", "SIGN", "WRIST", "apply_arm", "apply_legs",
           "checked_length", "fit_length", "frames", "keys", "plateau", "rest_arm", "rest_joints", "shift_hips",
           "solve_arm"]
