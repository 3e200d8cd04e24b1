"""Kinematics of a segment: what every family detector reads (t2lm_jax/corpus/FAMILIES.md, "detector
module").

Frames, sides and units. Everything is measured in the body frame of each frame: the facing direction comes
from the across vectors (left hip - right hip) + (left shoulder - right shoulder) (HumanML3D's face joints),
so "left" is the person's own left as the corpus generators define it (body x = left, z = forward; a left
turn turns counter-clockwise seen from above). `Kinematics.of` smooths the joints (Gaussian, sigma 1 frame)
and scales them to HumanML3D's leg length (REFERENCE_LEG, thigh + shin = 0.821 m; the corpus's new_joints and
every model output already have it, so there the scale is 1; raw generator output of other body sizes is
scaled as HumanML3D's retargeting scales it). Heights are above the segment's floor, the 10th percentile of
the per-frame lowest foot point (robust to a few frames of ground penetration); speeds in m/s at 20 fps.

Plain numpy; the joint indices are HumanML3D's (`t2lm_jax.motion.skeleton.T2M_JOINT_NAMES`).
"""

from __future__ import annotations

import dataclasses
from typing import Optional

import numpy as np

from t2lm_jax.errors import T2LMError
from t2lm_jax.motion.skeleton import T2M_JOINT_NAMES, T2M_SKELETON

FPS = 20
SIDES = ("left", "right")

# Joint indices (HumanML3D / SMPL body order, `T2M_JOINT_NAMES`).
PELVIS, L_HIP, R_HIP, SPINE1, L_KNEE, R_KNEE, SPINE2, L_ANKLE, R_ANKLE, SPINE3, L_FOOT, R_FOOT = range(12)
NECK, L_COLLAR, R_COLLAR, HEAD, L_SHOULDER, R_SHOULDER, L_ELBOW, R_ELBOW, L_WRIST, R_WRIST = range(12, 22)
assert T2M_JOINT_NAMES[L_COLLAR] == "left_collar" and T2M_JOINT_NAMES[R_WRIST] == "right_wrist"

SIGN = {"left": 1.0, "right": -1.0}
OTHER = {"left": "right", "right": "left"}
WRIST = {"left": L_WRIST, "right": R_WRIST}
ELBOW = {"left": L_ELBOW, "right": R_ELBOW}
SHOULDER = {"left": L_SHOULDER, "right": R_SHOULDER}
COLLAR = {"left": L_COLLAR, "right": R_COLLAR}
HIP = {"left": L_HIP, "right": R_HIP}
KNEE = {"left": L_KNEE, "right": R_KNEE}
ANKLE = {"left": L_ANKLE, "right": R_ANKLE}
FOOT = {"left": L_FOOT, "right": R_FOOT}


# ----------------------------------------------------------------------------------------------------------
# small helpers (plain numpy)


def smooth(values: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian smoothing along axis 0 (edges padded with the end values); sigma in frames, 0: a copy."""
    values = np.asarray(values, np.float64)
    if sigma <= 0 or len(values) < 2:
        return values.copy()
    radius = int(np.ceil(3 * sigma))
    kernel = np.exp(-0.5 * (np.arange(-radius, radius + 1) / sigma) ** 2)
    kernel /= kernel.sum()
    padded = np.pad(values, [(radius, radius)] + [(0, 0)] * (values.ndim - 1), mode="edge")
    out = np.zeros_like(values)
    for offset, weight in enumerate(kernel):
        out += weight * padded[offset: offset + len(values)]
    return out


def facing_angles(joints: np.ndarray) -> np.ndarray:
    """[T] facing (heading) angle in radians, unwrapped: 0 faces +z, positive turns to the person's left
    (counter-clockwise seen from above; forward = (sin a, 0, cos a)). From the across vectors
    (left hip - right hip) + (left shoulder - right shoulder), i.e. the person's left; forward = left x up."""
    joints = np.asarray(joints, np.float64)
    left = (joints[:, L_HIP] - joints[:, R_HIP]) + (joints[:, L_SHOULDER] - joints[:, R_SHOULDER])
    return np.unwrap(np.arctan2(-left[:, 2], left[:, 0]))


def world_to_body(vectors_xz: np.ndarray, facing: np.ndarray) -> np.ndarray:
    """World (x, z) vectors [..., 2] -> body-frame (left, forward) [..., 2] for facing angles [...]."""
    c, s = np.cos(facing), np.sin(facing)
    x, z = vectors_xz[..., 0], vectors_xz[..., 1]
    return np.stack([c * x - s * z, s * x + c * z], -1)


def body_frame_velocity(joints: np.ndarray, facing: Optional[np.ndarray] = None) -> np.ndarray:
    """[T-1, 2] pelvis velocity (m/s) in the body frame (left, forward) of each step's mean facing."""
    joints = np.asarray(joints, np.float64)
    facing = facing_angles(joints) if facing is None else facing
    step = np.diff(joints[:, PELVIS, [0, 2]], axis=0) * FPS
    return world_to_body(step, 0.5 * (facing[1:] + facing[:-1]))


def body_frame_travel(joints: np.ndarray, facing: Optional[np.ndarray] = None) -> dict:
    """How far the pelvis went: 'left' and 'forward' (metres, each step in the body frame of that step
    and summed: a walk around a circle has all its path 'forward'), 'path' (horizontal path length) and
    'net' (straight-line displacement)."""
    joints = np.asarray(joints, np.float64)
    velocity = body_frame_velocity(joints, facing) / FPS
    steps = np.diff(joints[:, PELVIS, [0, 2]], axis=0)
    return {"left": float(velocity[:, 0].sum()), "forward": float(velocity[:, 1].sum()),
            "path": float(np.linalg.norm(steps, axis=-1).sum()),
            "net": float(np.linalg.norm(joints[-1, PELVIS, [0, 2]] - joints[0, PELVIS, [0, 2]]))}


def find_peaks(signal: np.ndarray, prominence: float, min_distance: int = 1) -> np.ndarray:
    """Indices of the local maxima of a 1-D signal with at least this prominence, at least `min_distance`
    frames apart (the more prominent peak wins).

    Prominence is the topographic one: the peak's height above the higher of the lowest points on its two
    sides, each side running until a higher value (on the left also an equal one, so that of two equal peaks
    only the first gets the full prominence) or the signal's end. Values are first rounded to 1/1000 of
    `prominence`, so float noise on a held pose does not make extra peaks; a flat top counts once, at its
    middle."""
    x = np.asarray(signal, np.float64).ravel()
    n = len(x)
    if n < 3:
        return np.zeros(0, int)
    if prominence > 0:
        quantum = prominence * 1e-3
        x = np.round(x / quantum) * quantum
    kept, scores = [], []
    i = 1
    while i < n - 1:
        if x[i] > x[i - 1]:
            j = i
            while j + 1 < n and x[j + 1] == x[i]:
                j += 1
            if j + 1 < n and x[j + 1] < x[i]:
                height = x[i]
                left = i
                while left > 0 and x[left - 1] < height:
                    left -= 1
                right = j
                while right < n - 1 and x[right + 1] <= height:
                    right += 1
                score = height - max(x[left: i + 1].min(), x[j: right + 1].min())
                if score >= prominence:
                    kept.append((i + j) // 2)
                    scores.append(score)
            i = j + 1
        else:
            i += 1
    if min_distance > 1 and kept:
        chosen: list[int] = []
        for index in np.argsort(scores, kind="stable")[::-1]:
            if all(abs(kept[index] - other) >= min_distance for other in chosen):
                chosen.append(kept[index])
        kept = sorted(chosen)
    return np.asarray(kept, int)


def count_peaks(signal: np.ndarray, prominence: float, min_distance: int = 1) -> int:
    """How many peaks `find_peaks` finds."""
    return int(len(find_peaks(signal, prominence, min_distance)))


def runs(mask: np.ndarray, min_length: int = 1) -> list[tuple[int, int]]:
    """[start, end) of every run of True of at least `min_length` frames."""
    mask = np.asarray(mask, bool)
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return [(int(a), int(b)) for a, b in zip(starts, ends) if b - a >= min_length]


def hysteresis(values: np.ndarray, high: float, low: float) -> np.ndarray:
    """True from where `values` rises above `high` until it falls below `low`."""
    out = np.zeros(len(values), bool)
    state = False
    for i, v in enumerate(values):
        state = v > high if not state else v >= low
        out[i] = state
    return out


def angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle in degrees between vectors a and b [..., 3]."""
    na, nb = np.linalg.norm(a, axis=-1), np.linalg.norm(b, axis=-1)
    cos = np.sum(a * b, axis=-1) / np.maximum(na * nb, 1e-9)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


# ----------------------------------------------------------------------------------------------------------
# per-segment kinematics


def _bone(joints: np.ndarray, child: int, parent: int) -> float:
    return float(np.median(np.linalg.norm(joints[:, child] - joints[:, parent], axis=-1)))


def _leg_length(joints: np.ndarray) -> float:
    """Mean thigh + shin length (median over frames) of the two legs."""
    return 0.5 * (_bone(joints, L_KNEE, L_HIP) + _bone(joints, L_ANKLE, L_KNEE)
                  + _bone(joints, R_KNEE, R_HIP) + _bone(joints, R_ANKLE, R_KNEE))


# HumanML3D's target skeleton (the corpus and the models): thigh + shin, mean of both legs (0.821 m).
_TARGET = np.asarray(T2M_SKELETON.target_bone_lengths, np.float64)
REFERENCE_LEG = float(0.5 * (_TARGET[L_KNEE] + _TARGET[L_ANKLE] + _TARGET[R_KNEE] + _TARGET[R_ANKLE]))
FLOOR_PERCENTILE = 10           # the floor: this percentile of the per-frame lowest foot point
STEP_HEIGHT = 0.025             # a step lifts the foot at least this high (m) ...
STEP_PROMINENCE = 0.015         # ... above where it was before and after
HOP_HELD_HEIGHT = 0.07          # a foot held up: at least this high (m) ...
HOP_HELD_FRAMES = 12            # ... for at least this many frames


@dataclasses.dataclass(frozen=True)
class Kinematics:
    """What the detectors read, computed once per segment.

    joints: [T, 22, 3] smoothed world joints; facing [T] (rad); body [T, 22, 3]: each joint relative to the
    pelvis in that frame's body frame (left, up above the floor, forward); velocity [T-1, 2] body-frame pelvis
    velocity (m/s); speed [T-1] horizontal pelvis speed (m/s, smoothed); foot_height [T, 2] (left, right:
    the lower of ankle and toe joint above the floor); leg / arm: thigh + shin, upper arm + forearm lengths
    after scaling (leg = REFERENCE_LEG); scale: the input's leg length / REFERENCE_LEG.
    """

    joints: np.ndarray
    facing: np.ndarray
    body: np.ndarray
    velocity: np.ndarray
    speed: np.ndarray
    foot_height: np.ndarray
    floor: float
    leg: float
    arm: float
    scale: float = 1.0

    @classmethod
    def of(cls, joints: np.ndarray, sigma: float = 1.0) -> "Kinematics":
        joints = np.asarray(joints, np.float64)
        if joints.ndim != 3 or joints.shape[1] != 22 or joints.shape[2] != 3:
            raise T2LMError(f"joints must be [T, 22, 3], got {list(joints.shape)}")
        if joints.shape[0] < 8:
            raise T2LMError(f"a segment of {joints.shape[0]} frames is too short to judge (at least 8)")
        if not np.all(np.isfinite(joints)):
            raise T2LMError("joints contain NaN or infinite values")
        joints = smooth(joints, sigma)
        leg = _leg_length(joints)
        joints = joints * (REFERENCE_LEG / leg)  # the standard body's size (a no-op on HumanML3D's skeleton)
        facing = facing_angles(joints)
        feet = joints[:, [L_ANKLE, L_FOOT, R_ANKLE, R_FOOT], 1]
        floor = float(np.percentile(feet.min(axis=1), FLOOR_PERCENTILE))
        foot_height = np.maximum(np.stack([feet[:, :2].min(1), feet[:, 2:].min(1)], -1) - floor, 0.0)
        relative = joints.copy()
        relative[:, :, [0, 2]] -= joints[:, :1, [0, 2]]
        relative[:, :, 1] -= floor
        lateral_forward = world_to_body(relative[..., [0, 2]], facing[:, None])
        body = np.stack([lateral_forward[..., 0], relative[..., 1], lateral_forward[..., 1]], -1)
        velocity = body_frame_velocity(joints, facing)
        speed = smooth(np.linalg.norm(np.diff(joints[:, PELVIS, [0, 2]], axis=0), axis=-1) * FPS, 1.0)

        arm = 0.5 * (_bone(joints, L_SHOULDER, L_ELBOW) + _bone(joints, L_ELBOW, L_WRIST)
                     + _bone(joints, R_SHOULDER, R_ELBOW) + _bone(joints, R_ELBOW, R_WRIST))
        return cls(joints, facing, body, velocity, speed, foot_height, floor, REFERENCE_LEG, arm, leg / REFERENCE_LEG)

    @property
    def num_frames(self) -> int:
        return int(self.joints.shape[0])

    @property
    def seconds(self) -> float:
        return self.num_frames / FPS

    @property
    def standing_height(self) -> float:
        """Pelvis height of a person standing upright (1.18 leg lengths: hip offset, legs, ankle)."""
        return 1.18 * self.leg

    @property
    def pelvis_height(self) -> np.ndarray:
        return self.body[:, PELVIS, 1]

    def facing_change(self, ends: int = 2) -> float:
        """Degrees the facing turned from the first to the last frames (means of `ends` frames; + left)."""
        ends = max(1, min(ends, self.num_frames // 4))
        return float(np.degrees(self.facing[-ends:].mean() - self.facing[:ends].mean()))

    def travel(self) -> dict:
        return body_frame_travel(self.joints, self.facing)

    def cruise_speed(self, window: int = 8) -> float:
        """Highest mean horizontal pelvis speed over `window` frames (m/s)."""
        if len(self.speed) <= window:
            return float(self.speed.mean())
        means = np.convolve(self.speed, np.ones(window) / window, mode="valid")
        return float(means.max())

    def knee_flexion(self, side: str) -> np.ndarray:
        """[T] degrees (0 straight)."""
        j = self.joints
        return 180.0 - angle_between(j[:, HIP[side]] - j[:, KNEE[side]], j[:, ANKLE[side]] - j[:, KNEE[side]])

    def elbow_flexion(self, side: str) -> np.ndarray:
        j = self.joints
        return 180.0 - angle_between(j[:, SHOULDER[side]] - j[:, ELBOW[side]],
                                     j[:, WRIST[side]] - j[:, ELBOW[side]])

    def arm_elevation(self, side: str) -> np.ndarray:
        """[T] degrees between the shoulder->wrist line and straight down (0 hanging, 180 straight up)."""
        vector = self.body[:, WRIST[side]] - self.body[:, SHOULDER[side]]
        return angle_between(vector, np.array([0.0, -1.0, 0.0]))

    def wrist_from_shoulder(self, side: str) -> np.ndarray:
        """[T, 3] wrist minus shoulder in the body frame, lateral axis pointing outward for that side."""
        vector = self.body[:, WRIST[side]] - self.body[:, SHOULDER[side]]
        return vector * np.array([SIGN[side], 1.0, 1.0])

    def trunk(self) -> tuple[np.ndarray, np.ndarray]:
        """Trunk pitch forward and lean to the person's left, degrees, from the pelvis->neck line."""
        vector = self.body[:, NECK] - self.body[:, PELVIS]
        return (np.degrees(np.arctan2(vector[:, 2], vector[:, 1])),
                np.degrees(np.arctan2(vector[:, 0], vector[:, 1])))

    def wrist_in_trunk(self, side: str) -> np.ndarray:
        """[T, 3] wrist minus shoulder (outward, up, ahead) with up and ahead along the trunk (the body frame
        pitched with the pelvis-to-neck line), so that leaning or sitting down does not read as the hands
        moving."""
        vector = self.wrist_from_shoulder(side)
        pitch = np.radians(self.trunk()[0])
        c, s = np.cos(pitch), np.sin(pitch)
        return np.stack([vector[:, 0], c * vector[:, 1] + s * vector[:, 2], -s * vector[:, 1] + c * vector[:, 2]], -1)

    def leg_from_hip(self, side: str) -> np.ndarray:
        """[T, 3] ankle minus hip in the body frame, lateral axis pointing outward for that side."""
        vector = self.body[:, ANKLE[side]] - self.body[:, HIP[side]]
        return vector * np.array([SIGN[side], 1.0, 1.0])

    def steps(self, side: str) -> np.ndarray:
        """Frames where a foot is highest in each of its steps: peaks of its height of at least STEP_HEIGHT
        with STEP_PROMINENCE (robust to feet that hover a little above the floor between steps)."""
        height = self.foot_height[:, SIDES.index(side)]
        return np.asarray([t for t in find_peaks(height, STEP_PROMINENCE, 3) if height[t] >= STEP_HEIGHT], int)

    def held_foot(self) -> list[tuple[str, int, int]]:
        """(side, start, end) of every run of a foot held at least HOP_HELD_HEIGHT up for HOP_HELD_FRAMES."""
        return [(side, a, b) for side in SIDES
                for a, b in runs(self.foot_height[:, SIDES.index(side)] >= HOP_HELD_HEIGHT, HOP_HELD_FRAMES)]


__all__ = [
    "ANKLE", "COLLAR", "ELBOW", "FLOOR_PERCENTILE", "FOOT", "FPS", "HEAD", "HIP", "HOP_HELD_FRAMES", "HOP_HELD_HEIGHT",
    "KNEE", "Kinematics", "L_ANKLE", "L_COLLAR", "L_ELBOW", "L_FOOT", "L_HIP", "L_KNEE", "L_SHOULDER", "L_WRIST",
    "NECK", "OTHER", "PELVIS", "REFERENCE_LEG", "R_ANKLE", "R_COLLAR", "R_ELBOW", "R_FOOT", "R_HIP", "R_KNEE",
    "R_SHOULDER", "R_WRIST", "SHOULDER", "SIDES", "SIGN", "SPINE1", "SPINE2", "SPINE3", "STEP_HEIGHT",
    "STEP_PROMINENCE", "WRIST", "angle_between", "body_frame_travel", "body_frame_velocity", "count_peaks",
    "facing_angles", "find_peaks", "hysteresis", "runs", "smooth", "world_to_body",
]
