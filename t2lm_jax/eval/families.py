"""Text following by action family: does a motion do what its sentence says?

Kinematic detectors, one per action family of the starter corpus (t2lm_jax/corpus/FAMILIES.md),
read joints [T, 22, 3] (metres, Y up, 20 fps) and say whether the family is present, which attributes it
shows (under the corpus params' names and values: `{"hand": "left", "count": 3}`) and the numbers behind
them ("left wrist 0.31 m above the shoulder, 3 oscillations"). `judge(joints, family, expected)` checks one
sentence's expectation; `calibrate(data_root, split)` runs every detector on every procedural motion of a
corpus split (recall against the true params, and how often each detector fires on other families);
`text_following(generator, streams, seeds)` generates each prompt stream as one continuous motion and judges
every sentence's segment.

Frames, sides and units. Everything is measured in the body frame of each frame: the facing direction comes
from the across vectors (left hip - right hip) + (left shoulder - right shoulder) (HumanML3D's face joints),
so "left" is the person's own left as the corpus generators define it (body x = left, z = forward; a left
turn turns counter-clockwise seen from above). `Kinematics.of` smooths the joints (Gaussian, sigma 1 frame)
and scales them to HumanML3D's leg length (REFERENCE_LEG, thigh + shin = 0.821 m; the corpus's new_joints and
every model output already have it, so there the scale is 1; raw generator output of other body sizes is
scaled as HumanML3D's retargeting scales it). Heights are above the segment's floor, the 10th percentile of
the per-frame lowest foot point (robust to a few frames of ground penetration); speeds in m/s at 20 fps.

Tolerances of `judge` (the same for calibration and for generated motion):
  * categorical attributes (side, hand, direction, kind, path, position, ...): exact;
  * counts (waves, claps, punches, kicks, squats, bows, jumps, hops, side steps, raises): within +-1
    (COUNT_TOLERANCE); a detector that finds none of the action reports the family absent;
  * angles (turn angle_deg, walk/run turn_deg, degrees walked around a circle): within +-35 degrees
    (ANGLE_TOLERANCE_DEG), measured as the change of the facing angle over the segment;
  * ordinal bands (walking / running / sideways speed, jump height, squat depth, bow depth, kick height): the
    measured value's band; a value within ORDINAL_MARGIN (3 %) of a band edge also accepts the neighbouring
    band, because a few corpus motions lie there (running speed grows with the square root of body size in
    the generator, backward walking shortens steps by a random factor, so those bands overlap slightly).
Every threshold is a named constant below, chosen on the corpus `train` split and checked on `test` and
`val` (experiments/results/family_detectors.md), and looked at on a few generated motions so that the
measurement itself is robust to a model's hovering feet and jitter (never to make a sentence pass).
Detectors are discriminative where the movement differs: side_step needs the pelvis to (nearly) stop
between steps, walk_sideways needs it not to; raise_arms excludes waving and clapping; a stretch with the
arms up needs them up for 1.7 s. The one overlap left is physical: stretch arms_up is raising both arms up,
so raise_arms fires on it; `calibrate` reports how often each detector fires on every other family.

Text-following protocol: each stream is generated once per seed with `t2lm_jax.generate.Generator`; each
sentence is judged on its segment `[start, end)` with JUNCTION_TRIM frames (one code step) removed on each
side of every junction between two sentences (not at the stream's first or last frame), never more than a
quarter of the segment: the decoder's receptive field blends neighbouring sentences there.
"""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path
from typing import Any, Callable, Mapping, Optional, Sequence

import numpy as np

from t2lm_jax.corpus.body import (
    HEAD,
    L_ANKLE,
    L_ELBOW,
    L_FOOT,
    L_HIP,
    L_KNEE,
    L_SHOULDER,
    L_WRIST,
    NECK,
    PELVIS,
    R_ANKLE,
    R_ELBOW,
    R_FOOT,
    R_HIP,
    R_KNEE,
    R_SHOULDER,
    R_WRIST,
)
from t2lm_jax.errors import T2LMError
from t2lm_jax.files import write_text_atomic  # reports are written with it (this module's API)
from t2lm_jax.motion.skeleton import T2M_SKELETON

FPS = 20
SIDES = ("left", "right")
_SIGN = {"left": 1.0, "right": -1.0}
_OTHER = {"left": "right", "right": "left"}
_WRIST = {"left": L_WRIST, "right": R_WRIST}
_ELBOW = {"left": L_ELBOW, "right": R_ELBOW}
_SHOULDER = {"left": L_SHOULDER, "right": R_SHOULDER}
_HIP = {"left": L_HIP, "right": R_HIP}
_KNEE = {"left": L_KNEE, "right": R_KNEE}
_ANKLE = {"left": L_ANKLE, "right": R_ANKLE}
_FOOT = {"left": L_FOOT, "right": R_FOOT}

# --- tolerances of the judge ---------------------------------------------------------------------------
COUNT_TOLERANCE = 1
ANGLE_TOLERANCE_DEG = 35.0
ORDINAL_MARGIN = 0.03
JUNCTION_TRIM = 4

# --- the families, their judged attributes and the values they take (FAMILIES.md) ------------------------
# kind of attribute: a tuple of allowed values (categorical / ordinal), "count" (int), "angle" (degrees).
ATTRIBUTES: dict[str, dict[str, Any]] = {
    "walk": {"direction": ("forward", "backward"), "speed": ("slow", "normal", "fast"),
             "path": ("straight", "circle", "turn"), "turn_side": ("left", "right"), "turn_deg": "angle"},
    "walk_sideways": {"side": SIDES, "speed": ("slow", "normal", "fast")},
    "run": {"speed": ("jog", "run", "sprint"), "path": ("straight", "turn"), "turn_side": SIDES,
            "turn_deg": "angle"},
    "jump": {"kind": ("in_place", "forward"), "count": "count", "height": ("low", "high")},
    "turn": {"side": SIDES, "angle_deg": "angle"},
    "side_step": {"side": SIDES, "steps": "count"},
    "hop": {"foot": SIDES, "count": "count", "direction": ("in_place", "forward")},
    "squat": {"count": "count", "depth": ("shallow", "deep")},
    "sit": {"kind": ("sit_down", "stand_up", "sit_down_and_stand_up")},
    "wave": {"hand": ("left", "right", "both"), "count": "count"},
    "raise_arms": {"arms": ("left", "right", "both"), "direction": ("up", "forward", "sideways"),
                   "count": "count"},
    "clap": {"count": "count", "position": ("front", "overhead")},
    "punch": {"hand": ("left", "right", "alternate"), "count": "count"},
    "kick": {"leg": SIDES, "count": "count", "height": ("low", "high"), "direction": ("forward", "side")},
    "bow": {"depth": ("slight", "deep"), "count": "count"},
    "stretch": {"kind": ("arms_up", "side_bend", "toe_touch"), "side": SIDES},
}
FAMILIES = tuple(ATTRIBUTES)
# The attribute that names a side, per sided family (for per-side pass rates).
SIDE_ATTRIBUTE = {"walk": "turn_side", "walk_sideways": "side", "run": "turn_side", "turn": "side",
                  "side_step": "side", "hop": "foot", "wave": "hand", "raise_arms": "arms", "punch": "hand",
                  "kick": "leg", "stretch": "side"}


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
        return 180.0 - angle_between(j[:, _HIP[side]] - j[:, _KNEE[side]], j[:, _ANKLE[side]] - j[:, _KNEE[side]])

    def elbow_flexion(self, side: str) -> np.ndarray:
        j = self.joints
        return 180.0 - angle_between(j[:, _SHOULDER[side]] - j[:, _ELBOW[side]],
                                     j[:, _WRIST[side]] - j[:, _ELBOW[side]])

    def arm_elevation(self, side: str) -> np.ndarray:
        """[T] degrees between the shoulder->wrist line and straight down (0 hanging, 180 straight up)."""
        vector = self.body[:, _WRIST[side]] - self.body[:, _SHOULDER[side]]
        return angle_between(vector, np.array([0.0, -1.0, 0.0]))

    def wrist_from_shoulder(self, side: str) -> np.ndarray:
        """[T, 3] wrist minus shoulder in the body frame, lateral axis pointing outward for that side."""
        vector = self.body[:, _WRIST[side]] - self.body[:, _SHOULDER[side]]
        return vector * np.array([_SIGN[side], 1.0, 1.0])

    def trunk(self) -> tuple[np.ndarray, np.ndarray]:
        """Trunk pitch forward and lean to the person's left, degrees, from the pelvis->neck line."""
        vector = self.body[:, NECK] - self.body[:, PELVIS]
        return (np.degrees(np.arctan2(vector[:, 2], vector[:, 1])),
                np.degrees(np.arctan2(vector[:, 0], vector[:, 1])))

    def leg_from_hip(self, side: str) -> np.ndarray:
        """[T, 3] ankle minus hip in the body frame, lateral axis pointing outward for that side."""
        vector = self.body[:, _ANKLE[side]] - self.body[:, _HIP[side]]
        return vector * np.array([_SIGN[side], 1.0, 1.0])

    def steps(self, side: str) -> np.ndarray:
        """Frames where a foot is highest in each of its steps: peaks of its height of at least STEP_HEIGHT
        with STEP_PROMINENCE (robust to feet that hover a little above the floor between steps)."""
        height = self.foot_height[:, SIDES.index(side)]
        return np.asarray([t for t in find_peaks(height, STEP_PROMINENCE, 3) if height[t] >= STEP_HEIGHT], int)

    def held_foot(self) -> list[tuple[str, int, int]]:
        """(side, start, end) of every run of a foot held at least HOP_HELD_HEIGHT up for HOP_HELD_FRAMES."""
        return [(side, a, b) for side in SIDES
                for a, b in runs(self.foot_height[:, SIDES.index(side)] >= HOP_HELD_HEIGHT, HOP_HELD_FRAMES)]


# ----------------------------------------------------------------------------------------------------------
# results


@dataclasses.dataclass(frozen=True)
class Detection:
    """What one family's detector saw in a segment.

    present: the family's movement is there. attributes: the measured attributes (params' names and
    values; only those it could measure). measurements: the numbers behind them (rounded floats / ints).
    accepts: for ordinal attributes near a band edge, every value the measurement is compatible with.
    summary: the measurements in words.
    """

    family: str
    present: bool
    attributes: dict
    measurements: dict
    summary: str
    accepts: dict = dataclasses.field(default_factory=dict)

    def to_json(self) -> dict:
        return {"family": self.family, "present": bool(self.present), "attributes": dict(self.attributes),
                "measurements": dict(self.measurements), "summary": self.summary,
                "accepts": {k: list(v) for k, v in self.accepts.items()}}


@dataclasses.dataclass(frozen=True)
class Judgement:
    """One expectation judged: passed, the reason (what failed, with the measurement), the detection."""

    family: str
    expected: dict
    passed: bool
    reason: str
    detection: Detection

    def to_json(self) -> dict:
        return {"family": self.family, "expected": dict(self.expected), "passed": bool(self.passed),
                "reason": self.reason, "detection": self.detection.to_json()}


def _r(value, digits=3):
    return round(float(value), digits)


def _band(value: float, edges: Sequence[float], labels: Sequence[str]) -> tuple[str, tuple[str, ...]]:
    """The band of `value` (labels[i] below edges[i]) and every band within ORDINAL_MARGIN of it."""
    label = labels[int(np.searchsorted(np.asarray(edges), value, side="right"))]
    near = {label}
    for edge, (below, above) in zip(edges, zip(labels[:-1], labels[1:])):
        if abs(value - edge) <= ORDINAL_MARGIN * abs(edge):
            near.update((below, above))
    return label, tuple(l for l in labels if l in near)


def _absent(family: str, why: str, measurements: dict) -> Detection:
    return Detection(family, False, {}, measurements, why)


# ----------------------------------------------------------------------------------------------------------
# locomotion detectors

# walking / running
WALK_MIN_PATH_M = 0.35
WALK_FLIGHT_HEIGHT = 0.05       # both feet this high (m): a flight frame, which a walk has at most 2 of
WALK_RUN_SPEED = 1.95           # m/s of cruise speed between a fast walk and a jog
WALK_MIN_ALONG = 0.7            # share of the path travelled forward/backward (body frame)
WALK_SPEED_EDGES = {"forward": (1.0, 1.4), "backward": (0.6, 0.83)}
RUN_SPEED_EDGES = (3.05, 4.1)
STRAIGHT_MAX_DEG = 22.5
CIRCLE_MIN_DEG = 225.0
# sideways
SIDEWAYS_MIN_M = 0.2
SIDEWAYS_MIN_ACROSS = 0.75      # share of the path travelled to the side (body frame)
SIDEWAYS_MAX_TURN_DEG = 30.0
SIDEWAYS_SPEED_EDGES = (0.345, 0.52)
SIDEWAYS_PAUSE = 0.35           # between two discrete side steps the sideways speed drops below this share
# turning in place
TURN_MIN_DEG = 25.0
TURN_MAX_NET_M = 0.45           # pelvis displacement (m) of a turn in place ...
TURN_MAX_SPEED = 0.3            # ... and its cruise speed (m/s)


def _turn_attributes(kin: Kinematics, measurements: dict) -> dict:
    change = kin.facing_change()
    measurements["facing_change_deg"] = _r(change, 1)
    if abs(change) < STRAIGHT_MAX_DEG:
        return {"path": "straight"}
    path = "circle" if abs(change) >= CIRCLE_MIN_DEG else "turn"
    return {"path": path, "turn_side": "left" if change > 0 else "right", "turn_deg": int(round(abs(change)))}


def _steps(kin: Kinematics) -> dict:
    return {"steps_left": len(kin.steps("left")), "steps_right": len(kin.steps("right")),
            "held_foot_s": _r(sum(b - a for _, a, b in kin.held_foot()) / FPS, 2),
            "flight_frames": int(np.sum(kin.foot_height.min(axis=1) >= WALK_FLIGHT_HEIGHT)),
            "two_footed_jumps": len(_two_footed_flights(kin))}


def detect_walk(kin: Kinematics) -> Detection:
    travel = kin.travel()
    cruise = kin.cruise_speed()
    m = {"path_m": _r(travel["path"], 2), "forward_m": _r(travel["forward"], 2), "left_m": _r(travel["left"], 2),
         "cruise_speed_mps": _r(cruise, 2)}
    m.update(_steps(kin))
    along = abs(travel["forward"]) / max(travel["path"], 1e-6)
    m["along_share"] = _r(along, 2)
    steps = m["steps_left"] + m["steps_right"]
    if travel["path"] < WALK_MIN_PATH_M or along < WALK_MIN_ALONG or cruise >= WALK_RUN_SPEED \
            or min(m["steps_left"], m["steps_right"]) < 1 or m["flight_frames"] > 2 or m["held_foot_s"] > 0 \
            or m["two_footed_jumps"]:
        return _absent("walk", f"no walk: pelvis path {m['path_m']} m ({m['along_share']:.0%} forward/backward), "
                       f"cruise {m['cruise_speed_mps']} m/s, steps {m['steps_left']} left / {m['steps_right']} right, "
                       f"a foot held up {m['held_foot_s']} s, {m['flight_frames']} flight frames, "
                       f"{m['two_footed_jumps']} jumps", m)
    direction = "forward" if travel["forward"] > 0 else "backward"
    speed, accepts = _band(cruise, WALK_SPEED_EDGES[direction], ("slow", "normal", "fast"))
    attributes = {"direction": direction, "speed": speed}
    attributes.update(_turn_attributes(kin, m))
    summary = (f"walks {direction} {abs(m['forward_m'])} m at {m['cruise_speed_mps']} m/s ({speed}), "
               f"{steps} steps, facing turned {m['facing_change_deg']} deg ({attributes['path']})")
    return Detection("walk", True, attributes, m, summary, {"speed": accepts})


def detect_run(kin: Kinematics) -> Detection:
    travel = kin.travel()
    cruise = kin.cruise_speed()
    m = {"path_m": _r(travel["path"], 2), "forward_m": _r(travel["forward"], 2), "cruise_speed_mps": _r(cruise, 2)}
    m.update(_steps(kin))
    along = travel["forward"] / max(travel["path"], 1e-6)
    m["forward_share"] = _r(along, 2)
    if cruise < WALK_RUN_SPEED or along < WALK_MIN_ALONG:
        return _absent("run", f"no run: cruise speed {m['cruise_speed_mps']} m/s (a run needs >= {WALK_RUN_SPEED}), "
                       f"{m['forward_share']:.0%} of the path forward", m)
    speed, accepts = _band(cruise, RUN_SPEED_EDGES, ("jog", "run", "sprint"))
    attributes = {"speed": speed}
    turn = _turn_attributes(kin, m)
    if turn["path"] == "circle":
        turn["path"] = "turn"
    attributes.update(turn)
    summary = (f"runs {m['forward_m']} m forward at {m['cruise_speed_mps']} m/s ({speed}), "
               f"{m['flight_frames']} flight frames, facing turned {m['facing_change_deg']} deg")
    return Detection("run", True, attributes, m, summary, {"speed": accepts})


def _sideways(kin: Kinematics, family: str) -> tuple[Optional[Detection], dict, str]:
    """Sideways travel and its steps: the lead foot's steps and the pauses (the pelvis nearly stopping
    sideways) between consecutive lead steps."""
    travel = kin.travel()
    change = kin.facing_change()
    m = {"left_m": _r(travel["left"], 2), "forward_m": _r(travel["forward"], 2), "path_m": _r(travel["path"], 2),
         "facing_change_deg": _r(change, 1), "cruise_speed_mps": _r(kin.cruise_speed(), 2)}
    across = abs(travel["left"]) / max(travel["path"], 1e-6)
    m["across_share"] = _r(across, 2)
    side = "left" if travel["left"] > 0 else "right"
    if abs(travel["left"]) < SIDEWAYS_MIN_M or across < SIDEWAYS_MIN_ACROSS or abs(change) > SIDEWAYS_MAX_TURN_DEG:
        return (_absent(family, f"no sideways travel: {m['left_m']} m to the left ({m['across_share']:.0%} of the "
                        f"path), facing turned {m['facing_change_deg']} deg", m), m, side)
    lead = kin.steps(side)
    lateral = np.abs(kin.velocity[:, 0])
    peak = float(lateral.max())
    pauses = 0
    for a, b in zip(lead[:-1], lead[1:]):
        if lateral[a:b].min() < SIDEWAYS_PAUSE * peak:
            pauses += 1
    m.update({"lead_foot_steps": len(lead), "pauses": pauses})
    return None, m, side


def detect_walk_sideways(kin: Kinematics) -> Detection:
    absent, m, side = _sideways(kin, "walk_sideways")
    if absent:
        return absent
    if m["lead_foot_steps"] < 2 or m["pauses"] > 0:
        return _absent("walk_sideways", f"moves {abs(m['left_m'])} m to the {side} in {m['lead_foot_steps']} "
                       f"step(s) of the {side} foot with {m['pauses']} stop(s) between them: side steps, not a "
                       f"sideways walk", m)
    speed, accepts = _band(m["cruise_speed_mps"], SIDEWAYS_SPEED_EDGES, ("slow", "normal", "fast"))
    return Detection("walk_sideways", True, {"side": side, "speed": speed}, m,
                     f"walks {abs(m['left_m'])} m sideways to the {side} at {m['cruise_speed_mps']} m/s ({speed}), "
                     f"{m['lead_foot_steps']} steps of the {side} foot without stopping", {"speed": accepts})


def detect_side_step(kin: Kinematics) -> Detection:
    absent, m, side = _sideways(kin, "side_step")
    if absent:
        return absent
    steps = m["lead_foot_steps"]
    if steps < 1 or (steps >= 2 and m["pauses"] < steps - 1):
        return _absent("side_step", f"moves {abs(m['left_m'])} m to the {side} in {steps} step(s) of the {side} foot "
                       f"with only {m['pauses']} stop(s) between them: a sideways walk, not discrete steps", m)
    return Detection("side_step", True, {"side": side, "steps": steps}, m,
                     f"steps {abs(m['left_m'])} m to the {side}: {steps} step(s) of the {side} foot, stopping "
                     f"{m['pauses']} time(s) in between")


def detect_turn(kin: Kinematics) -> Detection:
    change = kin.facing_change()
    travel = kin.travel()
    m = {"facing_change_deg": _r(change, 1), "net_m": _r(travel["net"], 2),
         "cruise_speed_mps": _r(kin.cruise_speed(), 2)}
    if abs(change) < TURN_MIN_DEG or travel["net"] > TURN_MAX_NET_M or m["cruise_speed_mps"] > TURN_MAX_SPEED:
        return _absent("turn", f"no turn in place: facing turned {m['facing_change_deg']} deg, pelvis moved "
                       f"{m['net_m']} m (cruise {m['cruise_speed_mps']} m/s)", m)
    side = "left" if change > 0 else "right"
    return Detection("turn", True, {"side": side, "angle_deg": int(round(abs(change)))}, m,
                     f"turns {abs(m['facing_change_deg'])} deg to the {side} in place (pelvis moved {m['net_m']} m)")


# jumping and hopping
FLIGHT_MIN_HEIGHT = 0.03        # both feet at least this high (m) ...
FLIGHT_MIN_FRAMES = 2           # ... for at least this many frames: a flight
JUMP_MIN_RISE = 0.05            # pelvis above standing height during a two-footed jump (m)
JUMP_HIGH_RISE = 0.2            # pelvis rise above standing of a high jump (m)
JUMP_FORWARD_M = 0.2
JUMP_MAX_SPEED = 2.5
HOP_BOUNCE = 0.012              # pelvis bounce prominence (m)
HOP_FORWARD_M = 0.3
HOP_MAX_AHEAD = 0.2             # the held foot stays under / behind the hip (m; a foot out in front kicks)


def _flights(kin: Kinematics) -> list[tuple[int, int]]:
    """[start, end) of the runs with both feet at least FLIGHT_MIN_HEIGHT up."""
    low_foot = kin.foot_height.min(axis=1)
    return runs(hysteresis(low_foot, FLIGHT_MIN_HEIGHT, FLIGHT_MIN_HEIGHT * 0.7), FLIGHT_MIN_FRAMES)


def _two_footed_flights(kin: Kinematics) -> list[tuple[int, int]]:
    """Flights where both feet are up together (the lower at least half as high as the higher at some
    frame) and the pelvis rises JUMP_MIN_RISE above standing height: jumps (a run's flights are neither)."""
    low_foot, high_foot = kin.foot_height.min(axis=1), kin.foot_height.max(axis=1)
    rise = kin.pelvis_height - kin.standing_height
    return [(a, b) for a, b in _flights(kin)
            if (low_foot[a:b] / np.maximum(high_foot[a:b], 1e-6)).max() >= 0.5 and rise[a:b].max() >= JUMP_MIN_RISE]


def detect_jump(kin: Kinematics) -> Detection:
    low_foot = kin.foot_height.min(axis=1)
    rise = kin.pelvis_height - kin.standing_height
    flights = _flights(kin)
    two_footed = _two_footed_flights(kin)
    travel = kin.travel()
    cruise = kin.cruise_speed()
    m = {"flights": len(flights), "two_footed_flights": len(two_footed), "forward_m": _r(travel["forward"], 2),
         "cruise_speed_mps": _r(cruise, 2)}
    if two_footed:
        m["max_pelvis_rise_m"] = _r(max(rise[a:b].max() for a, b in two_footed), 3)
        m["max_feet_height_m"] = _r(max(low_foot[a:b].max() for a, b in two_footed), 3)
    if not two_footed or cruise > JUMP_MAX_SPEED:
        return _absent("jump", f"no two-footed jump: {len(flights)} flight phase(s), {len(two_footed)} with both "
                       f"feet up together and the pelvis {JUMP_MIN_RISE} m above standing; cruise "
                       f"{m['cruise_speed_mps']} m/s", m)
    kind = "forward" if travel["forward"] >= JUMP_FORWARD_M else "in_place"
    height, accepts = _band(m["max_pelvis_rise_m"], (JUMP_HIGH_RISE,), ("low", "high"))
    return Detection("jump", True, {"kind": kind, "count": len(two_footed), "height": height}, m,
                     f"{len(two_footed)} two-footed jump(s), pelvis up to {m['max_pelvis_rise_m']} m above standing "
                     f"({height}), {m['forward_m']} m forward", {"height": accepts})


def detect_hop(kin: Kinematics) -> Detection:
    m: dict = {}
    best = None
    for free, a, b in kin.held_foot():
        bounces = count_peaks(kin.pelvis_height[a:b], HOP_BOUNCE, 4)
        ahead = float(kin.leg_from_hip(free)[a:b, 2].max())
        candidate = (bounces, b - a, free, ahead)
        if best is None or candidate[:2] > best[:2]:
            best = candidate
    if best is None:
        return _absent("hop", f"no foot held {HOP_HELD_HEIGHT} m off the floor for {HOP_HELD_FRAMES / FPS:.1f} s", m)
    bounces, frames, free, ahead = best
    support = _OTHER[free]
    forward = kin.travel()["forward"]
    m.update({"held_foot": free, "held_s": _r(frames / FPS, 2), "pelvis_bounces": bounces,
              "held_ankle_ahead_of_hip_m": _r(ahead, 2), "forward_m": _r(forward, 2)})
    if bounces < 1 or ahead > HOP_MAX_AHEAD:
        return _absent("hop", f"the {free} foot is held up {m['held_s']} s but the pelvis bounces {bounces} times "
                       f"(ankle {m['held_ankle_ahead_of_hip_m']} m ahead of the hip)", m)
    direction = "forward" if forward >= HOP_FORWARD_M else "in_place"
    return Detection("hop", True, {"foot": support, "count": bounces, "direction": direction}, m,
                     f"hops on the {support} foot ({free} foot held up {m['held_s']} s): {bounces} pelvis bounces, "
                     f"{m['forward_m']} m forward")


# ----------------------------------------------------------------------------------------------------------
# in-place detectors

SQUAT_MIN_DROP = 0.06           # pelvis below standing (m)
SQUAT_MIN_KNEE = 35.0           # degrees at the bottom
SQUAT_DEEP_KNEE = 88.0
SIT_KNEE = 60.0                 # seated: both knees at least this bent ...
SIT_MAX_SHIN = 14.0             # ... the shins about vertical (degrees forward of vertical) ...
SIT_MIN_FRAMES = 10             # ... for at least this long
STAND_KNEE = 30.0               # standing: knees at most this bent and the pelvis near standing height ...
SIT_EDGE_FRAMES = 3             # ... in the first / last frames of the segment (sat down / stood up)
FEET_PLANTED = 0.05             # feet at most this high (m): both stay on the floor
IN_PLACE_MAX_MOVE = 0.4         # pelvis displacement (m) of an action done in place (squat, kick)


def _shin_forward(kin: Kinematics, side: str) -> np.ndarray:
    """Degrees the shin leans forward (knee ahead of the ankle) in the body frame."""
    vector = kin.body[:, _KNEE[side]] - kin.body[:, _ANKLE[side]]
    return np.degrees(np.arctan2(vector[:, 2], vector[:, 1]))


def _seated(kin: Kinematics) -> np.ndarray:
    knee = np.minimum(kin.knee_flexion("left"), kin.knee_flexion("right"))
    shin = np.maximum(_shin_forward(kin, "left"), _shin_forward(kin, "right"))
    low = kin.pelvis_height < 0.8 * kin.standing_height
    return (knee >= SIT_KNEE) & (shin <= SIT_MAX_SHIN) & low


def _standing(kin: Kinematics) -> np.ndarray:
    knee = np.maximum(kin.knee_flexion("left"), kin.knee_flexion("right"))
    return (knee <= STAND_KNEE) & (kin.pelvis_height >= 0.9 * kin.standing_height)


def _feet_planted(kin: Kinematics) -> float:
    """The highest either foot gets above the floor (m)."""
    return float(kin.foot_height.max())


def detect_squat(kin: Kinematics) -> Detection:
    drop = kin.standing_height - kin.pelvis_height
    knee = 0.5 * (kin.knee_flexion("left") + kin.knee_flexion("right"))
    feet = _feet_planted(kin)
    bottoms = [int(t) for t in find_peaks(drop, 0.6 * SQUAT_MIN_DROP, 8)
               if drop[t] >= SQUAT_MIN_DROP and knee[t] >= SQUAT_MIN_KNEE]
    seated_runs = runs(_seated(kin), SIT_MIN_FRAMES)
    net = kin.travel()["net"]
    m = {"dips": len(bottoms), "max_drop_m": _r(drop.max(), 3), "max_knee_deg": _r(knee.max(), 1),
         "max_foot_height_m": _r(feet, 3), "seated_s": _r(sum(b - a for a, b in seated_runs) / FPS, 2),
         "moved_m": _r(net, 2)}
    if not bottoms or feet > FEET_PLANTED or seated_runs or net > IN_PLACE_MAX_MOVE:
        return _absent("squat", f"no squat: {len(bottoms)} dip(s) of the pelvis >= {SQUAT_MIN_DROP} m with knees >= "
                       f"{SQUAT_MIN_KNEE:g} deg (deepest {m['max_drop_m']} m, knees {m['max_knee_deg']} deg), feet "
                       f"up to {m['max_foot_height_m']} m, seated {m['seated_s']} s, pelvis moved {m['moved_m']} m", m)
    depth_knee = float(np.median([knee[t] for t in bottoms]))
    m["bottom_knee_deg"] = _r(depth_knee, 1)
    depth, accepts = _band(depth_knee, (SQUAT_DEEP_KNEE,), ("shallow", "deep"))
    return Detection("squat", True, {"count": len(bottoms), "depth": depth}, m,
                     f"{len(bottoms)} squat(s), knees {m['bottom_knee_deg']} deg at the bottom ({depth}), pelvis down "
                     f"{m['max_drop_m']} m", {"depth": accepts})


def detect_sit(kin: Kinematics) -> Detection:
    seated = _seated(kin)
    standing = _standing(kin)
    seated_runs = runs(seated, SIT_MIN_FRAMES)
    edge = SIT_EDGE_FRAMES
    m = {"seated_s": _r(seated.sum() / FPS, 2), "standing_at_start": bool(standing[:edge].any()),
         "standing_at_end": bool(standing[-edge:].any()), "min_pelvis_m": _r(kin.pelvis_height.min(), 3)}
    if not seated_runs:
        return _absent("sit", f"never seated (knees >= {SIT_KNEE:g} deg, shins within {SIT_MAX_SHIN:g} deg of "
                       f"vertical, pelvis low, for {SIT_MIN_FRAMES / FPS:.1f} s): lowest pelvis "
                       f"{m['min_pelvis_m']} m", m)
    starts, ends = m["standing_at_start"], m["standing_at_end"]
    if starts and ends:
        kind = "sit_down_and_stand_up"
    elif starts:
        kind = "sit_down"
    elif ends:
        kind = "stand_up"
    else:
        return _absent("sit", f"seated {m['seated_s']} s but standing neither at the start nor at the end: neither "
                       f"sits down nor stands up", m)
    words = {"stand_up": "stands up from a seat", "sit_down": "sits down",
             "sit_down_and_stand_up": "sits down and stands up"}
    return Detection("sit", True, {"kind": kind}, m, f"{words[kind]}: seated {m['seated_s']} s, lowest pelvis "
                     f"{m['min_pelvis_m']} m, standing at the start {starts}, at the end {ends}")


# arms
WAVE_RAISED = 0.06              # wrist above the shoulder (m) ...
WAVE_MIN_FRAMES = 8             # ... for at least this many frames ...
WAVE_MIN_ELBOW = 25.0           # ... with the elbow bent (degrees) ...
WAVE_OSCILLATION = 0.025        # ... swinging sideways (prominence of the outward wrist position, m) ...
WAVE_HANDS_APART = 0.3          # ... and the hands never meeting (m; hands that meet clap)
ARM_STRAIGHT = 50.0             # a raised arm: elbow at most this bent (degrees; waving forearms are more) ...
ARM_RAISED = 60.0               # ... elevated at least this far from hanging (degrees) ...
ARM_HELD_FRAMES = 8             # ... for at least this many frames ...
UPRIGHT_MAX_DROP = 0.05         # ... standing upright: pelvis at most this far below standing (m) ...
UPRIGHT_MAX_PITCH = 25.0        # ... trunk pitch (degrees) ...
UPRIGHT_MAX_LEAN = 12.0         # ... and sideways lean (degrees)
ARM_UP = 130.0                  # elevation of an arm raised up
CLAP_CLOSED = 0.16              # wrists closer than this (m) ...
CLAP_OPEN = 0.06                # ... after opening by at least this much (prominence) ...
CLAP_IN_M = 0.02                # ... each hand coming in sideways by at least this much ...
CLAP_IN_FRAMES = 3              # ... over the last frames before the clap
PUNCH_FORWARD = 0.75            # wrist ahead of the shoulder by this share of the arm length ...
PUNCH_EXTENSION = 0.85          # ... the arm extended to this share of its length ...
PUNCH_HEIGHT = 0.2              # ... the wrist within this of shoulder height (m) ...
PUNCH_SPEED = 1.0               # ... reached fast (peak wrist speed in the 6 frames before, m/s) ...
PUNCH_MAX_HOLD = 8              # ... and not held (frames near the peak; a held straight arm is a raise)
KICK_LIFT = 0.1                 # foot above the floor (m) ...
KICK_REACH = 0.2                # ... ahead of / out from the hip (m) ...
KICK_MAX_MOVE = IN_PLACE_MAX_MOVE  # ... while the pelvis stays about in place
KICK_HIGH_DEG = {"forward": 52.0, "side": 58.5}  # leg angle from vertical of a high kick


def _upright(kin: Kinematics) -> tuple[bool, dict]:
    pitch, lean = kin.trunk()
    m = {"max_pelvis_drop_m": _r((kin.standing_height - kin.pelvis_height).max(), 3),
         "max_trunk_pitch_deg": _r(np.abs(pitch).max(), 1), "max_trunk_lean_deg": _r(np.abs(lean).max(), 1),
         "max_foot_height_m": _r(_feet_planted(kin), 3)}
    ok = (m["max_pelvis_drop_m"] <= UPRIGHT_MAX_DROP and m["max_trunk_pitch_deg"] <= UPRIGHT_MAX_PITCH
          and m["max_trunk_lean_deg"] <= UPRIGHT_MAX_LEAN and m["max_foot_height_m"] <= FEET_PLANTED)
    return ok, m


def _raised_straight(kin: Kinematics, side: str) -> np.ndarray:
    return (kin.elbow_flexion(side) <= ARM_STRAIGHT) & (kin.arm_elevation(side) >= ARM_RAISED)


def _hands_distance(kin: Kinematics) -> np.ndarray:
    return np.linalg.norm(kin.joints[:, L_WRIST] - kin.joints[:, R_WRIST], axis=-1)


def detect_wave(kin: Kinematics) -> Detection:
    m: dict = {"min_hands_distance_m": _r(_hands_distance(kin).min(), 3)}
    waving = {}
    for side in SIDES:
        above = kin.body[:, _WRIST[side], 1] - kin.body[:, _SHOULDER[side], 1]
        elbow = kin.elbow_flexion(side)
        raised = runs((above >= WAVE_RAISED) & (elbow >= WAVE_MIN_ELBOW), WAVE_MIN_FRAMES)
        m[f"{side}_wrist_above_shoulder_m"] = _r(above.max(), 3)
        m[f"{side}_oscillations"] = 0
        if not raised:
            continue
        a, b = max(raised, key=lambda r: r[1] - r[0])
        lateral = kin.wrist_from_shoulder(side)[a:b, 0]
        oscillations = count_peaks(lateral, WAVE_OSCILLATION, 4)
        m[f"{side}_oscillations"] = oscillations
        m[f"{side}_raised_s"] = _r((b - a) / FPS, 2)
        if oscillations >= 1:
            waving[side] = oscillations
    if not waving or m["min_hands_distance_m"] < WAVE_HANDS_APART:
        return _absent("wave", f"no waving hand: wrists up to {m['left_wrist_above_shoulder_m']} m (left) / "
                       f"{m['right_wrist_above_shoulder_m']} m (right) above the shoulders, sideways oscillations "
                       f"{m['left_oscillations']} / {m['right_oscillations']}, hands as close as "
                       f"{m['min_hands_distance_m']} m", m)
    hand = "both" if len(waving) == 2 else next(iter(waving))
    count = max(waving.values())
    parts = ", ".join(f"{s} wrist {m[f'{s}_wrist_above_shoulder_m']} m above the shoulder, {m[f'{s}_oscillations']} "
                      f"oscillations" for s in SIDES)
    return Detection("wave", True, {"hand": hand, "count": count}, m, f"waves with {hand} hand(s): {parts}")


def detect_raise_arms(kin: Kinematics) -> Detection:
    upright, m = _upright(kin)
    raised = {}
    for side in SIDES:
        held = runs(_raised_straight(kin, side), ARM_HELD_FRAMES)
        elevation = kin.arm_elevation(side)
        m[f"{side}_max_elevation_deg"] = _r(elevation.max(), 1)
        if not held:
            continue
        inside = np.zeros(kin.num_frames, bool)
        for a, b in held:
            inside[a:b] = True
        peak = int(np.argmax(np.where(inside, elevation, -1.0)))
        vector = kin.wrist_from_shoulder(side)[peak]
        if elevation[peak] >= ARM_UP:
            direction = "up"
        elif vector[2] >= vector[0]:
            direction = "forward"
        else:
            direction = "sideways"
        raised[side] = (len(held), direction, float(elevation[peak]))
        m[f"{side}_raises"] = len(held)
        m[f"{side}_wrist_out_up_forward_m"] = [_r(v, 2) for v in vector]
    claps = detect_clap(kin).measurements["claps"]
    waving = detect_wave(kin).present
    m.update({"claps": claps, "waving": waving})
    if not raised or not upright or claps >= 2 or waving:
        return _absent("raise_arms", f"no arm raised >= {ARM_RAISED:g} deg (elbow <= {ARM_STRAIGHT:g} deg) for "
                       f"{ARM_HELD_FRAMES / FPS:.1f} s while standing upright (elevation left "
                       f"{m['left_max_elevation_deg']} / right {m['right_max_elevation_deg']} deg; pelvis down "
                       f"{m['max_pelvis_drop_m']} m, trunk pitch {m['max_trunk_pitch_deg']} / lean "
                       f"{m['max_trunk_lean_deg']} deg, feet up to {m['max_foot_height_m']} m; {claps} claps, "
                       f"waving {waving})", m)
    arms = "both" if len(raised) == 2 else next(iter(raised))
    count = max(c for c, _, _ in raised.values())
    direction = max(raised.values(), key=lambda r: r[2])[1]
    return Detection("raise_arms", True, {"arms": arms, "direction": direction, "count": count}, m,
                     f"raises {arms} arm(s) {direction} {count} time(s): elevation left "
                     f"{m['left_max_elevation_deg']} / right {m['right_max_elevation_deg']} deg")


def detect_clap(kin: Kinematics) -> Detection:
    distance = _hands_distance(kin)
    # both hands come in from the sides (a punch's fist passing the other hand does not clap)
    inward = {side: kin.body[:, _WRIST[side], 0] * _SIGN[side] for side in SIDES}

    def both_move_in(t):
        before = max(t - CLAP_IN_FRAMES, 0)
        return all(inward[side][before] - inward[side][t] >= CLAP_IN_M for side in SIDES)

    closings = [int(t) for t in find_peaks(-distance, CLAP_OPEN, 3) if distance[t] <= CLAP_CLOSED and both_move_in(t)]
    m = {"claps": len(closings), "min_hands_distance_m": _r(distance.min(), 3)}
    if len(closings) < 2:
        return _absent("clap", f"{len(closings)} clap(s): wrists come within {CLAP_CLOSED} m after opening "
                       f"{CLAP_OPEN} m (closest {m['min_hands_distance_m']} m)", m)
    head = kin.body[:, HEAD, 1]
    wrists = 0.5 * (kin.body[:, L_WRIST, 1] + kin.body[:, R_WRIST, 1])
    above = float(np.median([wrists[t] - head[t] for t in closings]))
    m["wrists_above_head_m"] = _r(above, 3)
    position = "overhead" if above > 0.0 else "front"
    return Detection("clap", True, {"count": len(closings), "position": position}, m,
                     f"{len(closings)} claps, hands {abs(m['wrists_above_head_m'])} m "
                     f"{'above' if above > 0 else 'below'} the head ({position})")


def detect_punch(kin: Kinematics) -> Detection:
    m: dict = {"max_foot_height_m": _r(_feet_planted(kin), 3)}
    strikes = []
    for side in SIDES:
        vector = kin.wrist_from_shoulder(side)
        ahead = vector[:, 2] / max(kin.arm, 1e-6)
        extension = np.linalg.norm(vector, axis=-1) / max(kin.arm, 1e-6)
        speed = np.linalg.norm(np.diff(kin.body[:, _WRIST[side]], axis=0), axis=-1) * FPS
        hits = []
        for t in find_peaks(ahead, 0.2, 3):
            before = speed[max(t - 6, 0): max(t, 1)].max()
            held = int(np.sum(ahead[max(t - 10, 0): t + 11] >= ahead[t] - 0.1))
            moved = vector[t] - vector[max(t - 4, 0)]  # a punch drives the wrist forward, a raise lifts it
            if (ahead[t] >= PUNCH_FORWARD and extension[t] >= PUNCH_EXTENSION and abs(vector[t, 1]) <= PUNCH_HEIGHT
                    and before >= PUNCH_SPEED and held <= PUNCH_MAX_HOLD and moved[2] >= abs(moved[1])):
                hits.append(int(t))
        m[f"{side}_punches"] = len(hits)
        m[f"{side}_max_reach"] = _r(ahead.max(), 2)
        strikes += [(t, side) for t in hits]
    if not strikes or m["max_foot_height_m"] > FEET_PLANTED:
        return _absent("punch", f"no punch: wrists up to {m['left_max_reach']} (left) / {m['right_max_reach']} (right) "
                       f"arm lengths ahead of the shoulders, feet up to {m['max_foot_height_m']} m", m)
    strikes.sort()
    sides = [s for _, s in strikes]
    hand = sides[0] if len(set(sides)) == 1 else "alternate"
    m["order"] = "".join(s[0].upper() for s in sides)
    return Detection("punch", True, {"hand": hand, "count": len(strikes)}, m,
                     f"{len(strikes)} punch(es) ({m['order']}), wrists up to {m['left_max_reach']} (left) / "
                     f"{m['right_max_reach']} (right) arm lengths ahead of the shoulders")


def detect_kick(kin: Kinematics) -> Detection:
    travel = kin.travel()
    m: dict = {"moved_m": _r(travel["net"], 2)}
    found = {}
    for side in SIDES:
        height = kin.foot_height[:, SIDES.index(side)]
        leg = kin.leg_from_hip(side)
        kicks = []
        for a, b in runs(hysteresis(height, KICK_LIFT, 0.8 * KICK_LIFT), 3):
            ahead, out = float(leg[a:b, 2].max()), float(leg[a:b, 0].max())
            if max(ahead, out) < KICK_REACH:
                continue
            angle = float(np.max(np.degrees(np.arctan2(np.hypot(np.maximum(leg[a:b, 2], 0), np.maximum(leg[a:b, 0], 0)),
                                                       -leg[a:b, 1]))))
            kicks.append(("forward" if ahead >= out else "side", angle))
        m[f"{side}_max_foot_height_m"] = _r(height.max(), 3)
        if kicks:
            found[side] = kicks
    if not found or travel["net"] > KICK_MAX_MOVE:
        return _absent("kick", f"no kick: feet up to {m['left_max_foot_height_m']} m (left) / "
                       f"{m['right_max_foot_height_m']} m (right) above the floor, pelvis moved {m['moved_m']} m", m)
    leg = max(found, key=lambda s: len(found[s]))
    kicks = found[leg]
    directions = [d for d, _ in kicks]
    direction = max(set(directions), key=directions.count)
    angle = float(np.median([a for _, a in kicks]))
    height, accepts = _band(angle, (KICK_HIGH_DEG[direction],), ("low", "high"))
    m.update({"kicks": len(kicks), "leg_angle_deg": _r(angle, 1), "kicking_leg": leg})
    if len(found) == 2:
        m["other_leg_kicks"] = len(found[_OTHER[leg]])
    return Detection("kick", True, {"leg": leg, "count": len(kicks), "height": height, "direction": direction}, m,
                     f"{len(kicks)} {direction} kick(s) with the {leg} leg, leg {m['leg_angle_deg']} deg from vertical "
                     f"({height})", {"height": accepts})


BOW_MIN_PITCH = 12.0
BOW_DEEP_PITCH = 42.0
BOW_MAX_PITCH = 95.0
BOW_MAX_KNEE = 30.0
STRETCH_ABOVE_HEAD = 0.1        # both wrists this far above the head (m) ...
STRETCH_STRAIGHT = 35.0         # ... elbows at most this bent (degrees) ...
STRETCH_HELD_FRAMES = 34        # ... with straight elbows for this long (and no clapping): arms stretched up
SIDE_BEND_DEG = 12.0            # trunk bent sideways at least this far (degrees) ...
SIDE_BEND_FRAMES = 16           # ... for this long, both feet on the floor: a side-bend stretch
TOE_TOUCH_PITCH = 80.0
TOE_TOUCH_WRIST = 0.35          # wrists this close to the floor (m)


def detect_bow(kin: Kinematics) -> Detection:
    pitch, _ = kin.trunk()
    knee = np.maximum(kin.knee_flexion("left"), kin.knee_flexion("right"))
    wrists = np.minimum(kin.body[:, L_WRIST, 1], kin.body[:, R_WRIST, 1])
    bows = [int(t) for t in find_peaks(pitch, 0.6 * BOW_MIN_PITCH, 8) if pitch[t] >= BOW_MIN_PITCH]
    m = {"bows": len(bows), "max_pitch_deg": _r(pitch.max(), 1), "max_knee_deg": _r(knee.max(), 1),
         "lowest_wrist_m": _r(wrists.min(), 2)}
    if not bows or pitch.max() > BOW_MAX_PITCH or knee.max() > BOW_MAX_KNEE or wrists.min() < TOE_TOUCH_WRIST:
        return _absent("bow", f"no bow: trunk pitched {m['max_pitch_deg']} deg forward ({len(bows)} bows), knees up to "
                       f"{m['max_knee_deg']} deg, wrists down to {m['lowest_wrist_m']} m", m)
    angle = float(np.median([pitch[t] for t in bows]))
    m["bow_pitch_deg"] = _r(angle, 1)
    depth, accepts = _band(angle, (BOW_DEEP_PITCH,), ("slight", "deep"))
    return Detection("bow", True, {"depth": depth, "count": len(bows)}, m,
                     f"{len(bows)} bow(s), trunk {m['bow_pitch_deg']} deg forward ({depth})", {"depth": accepts})


def detect_stretch(kin: Kinematics) -> Detection:
    pitch, lean = kin.trunk()
    head = kin.body[:, HEAD, 1]
    above = np.minimum(kin.body[:, L_WRIST, 1], kin.body[:, R_WRIST, 1]) - head
    elbows = np.maximum(kin.elbow_flexion("left"), kin.elbow_flexion("right"))
    wrists_low = np.minimum(kin.body[:, L_WRIST, 1], kin.body[:, R_WRIST, 1])
    up = (above >= STRETCH_ABOVE_HEAD) & (elbows <= STRETCH_STRAIGHT)
    longest_up = max([b - a for a, b in runs(up)], default=0)
    claps = detect_clap(kin).measurements["claps"]
    m = {"arms_up_s": _r(longest_up / FPS, 2), "max_lean_left_deg": _r(lean.max(), 1),
         "max_lean_right_deg": _r(-lean.min(), 1), "max_pitch_deg": _r(pitch.max(), 1),
         "lowest_wrist_m": _r(wrists_low.min(), 2), "claps": claps}
    if pitch.max() >= TOE_TOUCH_PITCH and wrists_low.min() <= TOE_TOUCH_WRIST:
        return Detection("stretch", True, {"kind": "toe_touch"}, m,
                         f"touches the toes: trunk {m['max_pitch_deg']} deg forward, wrists {m['lowest_wrist_m']} m "
                         f"above the floor")
    bend = max(m["max_lean_left_deg"], m["max_lean_right_deg"])
    bent = {side: max([b - a for a, b in runs(_SIGN[side] * lean >= SIDE_BEND_DEG)], default=0) for side in SIDES}
    m["feet_up_m"] = _r(_feet_planted(kin), 3)
    side = max(SIDES, key=lambda s: bent[s])
    if bent[side] >= SIDE_BEND_FRAMES and m["feet_up_m"] <= FEET_PLANTED:
        m["side_bend_s"] = _r(bent[side] / FPS, 2)
        return Detection("stretch", True, {"kind": "side_bend", "side": side}, m,
                         f"bends {bend} deg to the {side} for {m['side_bend_s']} s (arms above the head "
                         f"{m['arms_up_s']} s)")
    if longest_up >= STRETCH_HELD_FRAMES and claps < 2:
        return Detection("stretch", True, {"kind": "arms_up"}, m,
                         f"stretches both arms up: straight arms above the head for {m['arms_up_s']} s")
    return _absent("stretch", f"no stretch: straight arms above the head for {m['arms_up_s']} s, trunk lean up to "
                   f"{bend} deg ({max(bent.values()) / FPS:.2f} s beyond {SIDE_BEND_DEG:g}), pitch "
                   f"{m['max_pitch_deg']} deg, wrists down to {m['lowest_wrist_m']} m", m)


DETECTORS: dict[str, Callable[[Kinematics], Detection]] = {
    "walk": detect_walk, "walk_sideways": detect_walk_sideways, "run": detect_run, "jump": detect_jump,
    "turn": detect_turn, "side_step": detect_side_step, "hop": detect_hop, "squat": detect_squat, "sit": detect_sit,
    "wave": detect_wave, "raise_arms": detect_raise_arms, "clap": detect_clap, "punch": detect_punch,
    "kick": detect_kick, "bow": detect_bow, "stretch": detect_stretch,
}


def detect(joints_or_kinematics, family: str) -> Detection:
    """Runs one family's detector on joints [T, 22, 3] (or a `Kinematics`)."""
    if family not in DETECTORS:
        raise T2LMError(f"unknown action family {family!r} (known: {', '.join(FAMILIES)})")
    kin = joints_or_kinematics if isinstance(joints_or_kinematics, Kinematics) else Kinematics.of(joints_or_kinematics)
    return DETECTORS[family](kin)


def detect_all(joints_or_kinematics) -> dict[str, Detection]:
    kin = joints_or_kinematics if isinstance(joints_or_kinematics, Kinematics) else Kinematics.of(joints_or_kinematics)
    return {family: fn(kin) for family, fn in DETECTORS.items()}


# ----------------------------------------------------------------------------------------------------------
# judging one expectation


def check_expected(family: str, expected: Mapping[str, Any], where: str = "expected attributes") -> dict:
    """The expectation validated against ATTRIBUTES: known family, known attribute names, allowed values
    (counts: int >= 1, angles: a number in 1..1080). T2LMError naming `where` otherwise."""
    if family not in ATTRIBUTES:
        raise T2LMError(f"{where}: unknown family {family!r} (known: {', '.join(FAMILIES)})")
    if not isinstance(expected, Mapping):
        raise T2LMError(f"{where}: attributes must be an object, got {type(expected).__name__}")
    out = {}
    for name, value in expected.items():
        kind = ATTRIBUTES[family].get(name)
        if kind is None:
            raise T2LMError(f"{where}: {family} has no attribute {name!r} (known: {', '.join(ATTRIBUTES[family])})")
        if kind == "count":
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise T2LMError(f"{where}: {family}.{name} must be an integer >= 1, got {value!r}")
            value = int(value)
        elif kind == "angle":
            if isinstance(value, bool) or not isinstance(value, (int, float, np.number)) or not 1 <= value <= 1080:
                raise T2LMError(f"{where}: {family}.{name} must be degrees in 1..1080, got {value!r}")
            value = float(value) if not float(value).is_integer() else int(value)
        elif value not in kind:
            raise T2LMError(f"{where}: {family}.{name} must be one of {', '.join(kind)}, got {value!r}")
        out[name] = value
    return out


def _compare(family: str, name: str, want, detection: Detection) -> Optional[str]:
    """None when the measured attribute matches `want` within the tolerances, else why not."""
    kind = ATTRIBUTES[family][name]
    got = detection.attributes.get(name)
    if got is None:
        if name == "turn_side" and detection.attributes.get("path") == "straight":
            return f"{name}: expected {want}, measured a straight path"
        if name == "turn_deg" and detection.attributes.get("path") == "straight":
            return f"{name}: expected {want} deg, measured {detection.measurements.get('facing_change_deg', 0)} deg"
        return f"{name}: expected {want}, not measured"
    if kind == "count":
        if abs(int(got) - int(want)) > COUNT_TOLERANCE:
            return f"{name}: expected {want}, measured {got} (tolerance +-{COUNT_TOLERANCE})"
        return None
    if kind == "angle":
        if abs(float(got) - float(want)) > ANGLE_TOLERANCE_DEG:
            return f"{name}: expected {want} deg, measured {got} deg (tolerance +-{ANGLE_TOLERANCE_DEG:g})"
        return None
    if got == want or want in detection.accepts.get(name, ()):
        return None
    return f"{name}: expected {want}, measured {got}"


def judge(joints: np.ndarray, family: str, expected: Optional[Mapping[str, Any]] = None) -> Judgement:
    """Does this segment (joints [T, 22, 3]) show `family` with the `expected` attributes (only those the
    sentence states)? Pass = the family's detector finds it and every expected attribute matches within the
    tolerances of the module docstring; the reason names every mismatch with its measurement."""
    expected = check_expected(family, {} if expected is None else expected)
    detection = detect(joints, family)
    if not detection.present:
        return Judgement(family, expected, False, f"{family} not detected: {detection.summary}", detection)
    problems = [p for p in (_compare(family, name, want, detection) for name, want in expected.items()) if p]
    if problems:
        return Judgement(family, expected, False, "; ".join(problems) + f" ({detection.summary})", detection)
    return Judgement(family, expected, True, detection.summary, detection)


def expected_from_params(family: str, params: Mapping[str, Any]) -> dict:
    """Every judged attribute a corpus motion's params state (for calibration): the turn side and angle only
    for turning paths, the stretch side only for side bends, the walk's foot steps and the squat's arms not
    judged."""
    if family not in ATTRIBUTES:
        raise T2LMError(f"unknown family {family!r}")
    out = {name: params[name] for name in ATTRIBUTES[family] if params.get(name) is not None}
    if family in ("walk", "run") and params.get("path") == "straight":
        out.pop("turn_side", None)
        out.pop("turn_deg", None)
    if family == "stretch" and params.get("kind") != "side_bend":
        out.pop("side", None)
    return check_expected(family, out, where=f"params of a {family} motion")


# ----------------------------------------------------------------------------------------------------------
# calibration on ground truth


def _procedural_motions(data_root, split: str) -> list[tuple[str, str, dict]]:
    """(ID, family, params) of the procedural motions of a corpus split (metadata.json)."""
    from t2lm_jax.data import humanml3d as hml
    from t2lm_jax.files import read_json

    root = Path(data_root)
    ids = hml.read_split(root, split)
    metadata = read_json(root / "metadata.json", "--data metadata file")
    motions = metadata.get("motions")
    if not isinstance(motions, dict):
        raise T2LMError(f"{root / 'metadata.json'}: no 'motions' object")
    out = []
    for motion_id in ids:
        record = motions.get(motion_id)
        if not isinstance(record, dict) or record.get("source") != "procedural":
            continue
        if record.get("family") not in ATTRIBUTES:
            raise T2LMError(f"{root / 'metadata.json'}: {motion_id} has unknown family {record.get('family')!r}")
        out.append((motion_id, record["family"], dict(record.get("params") or {})))
    if not out:
        raise T2LMError(f"{root}: split {split!r} has no procedural motions (metadata.json source 'procedural')")
    return out


def calibrate(data_root, split: str = "test", progress: bool = False) -> dict:
    """Every detector on every procedural motion of a corpus split (new_joints, metadata.json).

    Returns {"data", "split", "motions", "families": {family: {"motions", "detected", "passed", "recall",
    "detected_rate", "attributes": {name: [correct, judged]}}}, "fires": {detector: {true family: motions it
    fired on}}, "precision": {detector: share of its firings on its own family}, "failures": [{"id",
    "family", "expected", "reason"}]}. recall = family detected and every attribute its params state
    (`expected_from_params`) within the tolerances."""
    from tqdm.auto import tqdm

    from t2lm_jax.data import humanml3d as hml

    motions = _procedural_motions(data_root, split)
    families = {f: {"motions": 0, "detected": 0, "passed": 0, "attributes": {}} for f in FAMILIES}
    fires = {f: {g: 0 for g in FAMILIES} for f in FAMILIES}
    failures = []
    for motion_id, family, params in tqdm(motions, desc=f"calibrating on {split}", disable=not progress):
        kin = Kinematics.of(hml.read_joints(data_root, motion_id))
        detections = detect_all(kin)
        for name, detection in detections.items():
            fires[name][family] += int(detection.present)
        expected = expected_from_params(family, params)
        row = families[family]
        row["motions"] += 1
        detection = detections[family]
        if not detection.present:
            failures.append({"id": motion_id, "family": family, "expected": expected,
                             "reason": f"{family} not detected: {detection.summary}"})
            continue
        row["detected"] += 1
        problems = []
        for name, want in expected.items():
            problem = _compare(family, name, want, detection)
            counts = row["attributes"].setdefault(name, [0, 0])
            counts[0] += problem is None
            counts[1] += 1
            if problem:
                problems.append(problem)
        if problems:
            failures.append({"id": motion_id, "family": family, "expected": expected,
                             "reason": "; ".join(problems) + f" ({detection.summary})"})
        else:
            row["passed"] += 1
    for row in families.values():
        row["recall"] = row["passed"] / row["motions"] if row["motions"] else None
        row["detected_rate"] = row["detected"] / row["motions"] if row["motions"] else None
    precision = {}
    for name in FAMILIES:
        total = sum(fires[name].values())
        precision[name] = fires[name][name] / total if total else None
    return {"data": str(data_root), "split": split, "motions": len(motions), "families": families, "fires": fires,
            "precision": precision, "failures": failures, "tolerances": tolerances()}


def tolerances() -> dict:
    return {"count": COUNT_TOLERANCE, "angle_deg": ANGLE_TOLERANCE_DEG, "ordinal_margin": ORDINAL_MARGIN,
            "junction_trim_frames": JUNCTION_TRIM}


def _pct(value) -> str:
    return "–" if value is None else f"{100 * value:.1f} %"


_SHORT = {"walk": "walk", "walk_sideways": "w_side", "run": "run", "jump": "jump", "turn": "turn",
          "side_step": "s_step", "hop": "hop", "squat": "squat", "sit": "sit", "wave": "wave", "raise_arms": "raise",
          "clap": "clap", "punch": "punch", "kick": "kick", "bow": "bow", "stretch": "stretch"}


def calibration_markdown(result: dict, title: Optional[str] = None) -> str:
    """Markdown tables of a `calibrate` result: recall per family (with per-attribute accuracy), the
    confusion table (share of each true family's motions a detector fires on) and every failure."""
    title = title or f"Family detectors on {result['data']} ({result['split']})"
    families = result["families"]
    lines = [f"## {title}", "",
             f"{result['motions']} procedural motions. Recall = family detected and every attribute of its params "
             f"judged correct (counts +-{COUNT_TOLERANCE}, angles +-{ANGLE_TOLERANCE_DEG:g} deg, ordinal bands with a "
             f"{100 * ORDINAL_MARGIN:g} % edge margin).", "",
             "| family | motions | detected | recall | precision | attributes (correct / judged) |",
             "|---|---:|---:|---:|---:|---|"]
    for name in FAMILIES:
        row = families[name]
        if not row["motions"] and not sum(result["fires"][name].values()):
            continue
        attributes = ", ".join(f"{a} {c}/{n}" for a, (c, n) in row["attributes"].items()) or "–"
        lines.append(f"| {name} | {row['motions']} | {_pct(row['detected_rate'])} | {_pct(row['recall'])} | "
                     f"{_pct(result['precision'][name])} | {attributes} |")
    present = [g for g in FAMILIES if families[g]["motions"]]
    lines += ["", "Confusion: share of the motions of each true family (columns) that each detector (rows) fires on; "
              "precision = share of a detector's firings that are on its own family.", "",
              "| detector \\ true | " + " | ".join(_SHORT[g] for g in present) + " |",
              "|---|" + "---:|" * len(present)]
    for name in FAMILIES:
        cells = []
        for g in present:
            share = result["fires"][name][g] / families[g]["motions"]
            text = f"{share:.2f}" if share else "."
            cells.append(f"**{text}**" if g == name else text)
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    failures = result["failures"]
    lines += ["", f"Failures ({len(failures)}):" if failures else "Failures: none.", ""]
    for failure in failures:
        lines.append(f"- {failure['id']} ({failure['family']}, {json.dumps(failure['expected'])}): {failure['reason']}")
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------------------------------------
# prompt streams with expectations


@dataclasses.dataclass(frozen=True)
class ExpectedPrompt:
    """One sentence of a stream, its length (frames at 20 fps) and what it asks for: the family and only
    the attributes the sentence states."""

    text: str
    frames: int
    family: str
    attributes: dict


@dataclasses.dataclass(frozen=True)
class PromptStream:
    name: str
    items: tuple[ExpectedPrompt, ...]


_ITEM_KEYS = {"text", "frames", "family", "attributes"}


def parse_prompt_streams(value, source: str = "prompts") -> list[PromptStream]:
    """Streams from a decoded JSON value: {"streams": [{"name": ..., "items": [item, ...]}, ...]} or a list
    of such streams (a stream may also be a plain list of items); item = {"text", "frames", "family",
    "attributes"}. T2LMError naming `source` and the stream / item for anything malformed."""
    streams = value.get("streams") if isinstance(value, dict) else value
    if not isinstance(streams, list) or not streams:
        raise T2LMError(f"{source}: expected a non-empty list of streams (an object with \"streams\": [...])")
    out, names = [], set()
    for s_index, stream in enumerate(streams):
        where = f"{source}: stream {s_index + 1}"
        if isinstance(stream, dict):
            if set(stream) - {"name", "items"} or "items" not in stream:
                raise T2LMError(f"{where}: a stream object has 'items' (and optionally 'name'), got keys "
                                f"{sorted(stream)}")
            name, items = stream.get("name", f"stream {s_index + 1}"), stream["items"]
        else:
            name, items = f"stream {s_index + 1}", stream
        if not isinstance(name, str) or not name.strip():
            raise T2LMError(f"{where}: 'name' must be a non-empty string")
        if name in names:
            raise T2LMError(f"{where}: duplicate stream name {name!r}")
        names.add(name)
        if not isinstance(items, list) or not items:
            raise T2LMError(f"{where} ({name}): 'items' must be a non-empty list")
        prompts = []
        for i_index, item in enumerate(items):
            at = f"{where} ({name}), item {i_index + 1}"
            if not isinstance(item, dict):
                raise T2LMError(f"{at}: must be an object with {', '.join(sorted(_ITEM_KEYS))}")
            if set(item) != _ITEM_KEYS:
                missing, extra = sorted(_ITEM_KEYS - set(item)), sorted(set(item) - _ITEM_KEYS)
                problems = ([f"missing {', '.join(missing)}"] if missing else []) + (
                    [f"unknown {', '.join(extra)}"] if extra else [])
                raise T2LMError(f"{at}: " + "; ".join(problems))
            text, frames = item["text"], item["frames"]
            if not isinstance(text, str) or not text.strip():
                raise T2LMError(f"{at}: 'text' must be a non-empty string")
            if isinstance(frames, bool) or not isinstance(frames, int) or frames < 8:
                raise T2LMError(f"{at} ({text!r}): 'frames' must be an integer >= 8, got {frames!r}")
            if not isinstance(item["family"], str):
                raise T2LMError(f"{at} ({text!r}): 'family' must be a string")
            attributes = check_expected(item["family"], item["attributes"], where=f"{at} ({text!r})")
            prompts.append(ExpectedPrompt(text.strip(), frames, item["family"], attributes))
        out.append(PromptStream(name, tuple(prompts)))
    return out


def load_prompt_streams(path) -> list[PromptStream]:
    """`parse_prompt_streams` of a JSON file; T2LMError when it is missing or not JSON."""
    from t2lm_jax.files import check_input_file, read_json

    path = check_input_file(path, "--prompts")
    return parse_prompt_streams(read_json(path, "--prompts file", kind=None), source=str(path))


def normalize_text(text: str) -> str:
    """Lower case, punctuation removed, whitespace collapsed (how prompts are compared with captions)."""
    return " ".join(re.sub(r"[^\w\s]", " ", text.lower()).split())


def corpus_caption_clashes(streams: Sequence[PromptStream], data_root) -> list[tuple[str, str]]:
    """(prompt text, motion ID) for every prompt identical (`normalize_text`) to a caption of the corpus
    folder's texts/ (all its files, every split)."""
    from t2lm_jax.data import humanml3d as hml

    folder = Path(data_root) / "texts"
    if not folder.is_dir():
        raise T2LMError(f"--corpus: {folder} is not a folder")
    wanted = {normalize_text(p.text): p.text for s in streams for p in s.items}
    clashes = []
    for path in sorted(folder.glob("*.txt")):
        for caption in hml.read_texts(path):
            key = normalize_text(caption.caption)
            if key in wanted:
                clashes.append((wanted[key], path.stem))
    return clashes


# ----------------------------------------------------------------------------------------------------------
# the text-following protocol


def judged_span(start: int, end: int, total: int, trim: int = JUNCTION_TRIM) -> tuple[int, int]:
    """[start, end) less `trim` frames at each side that borders another sentence (not at frame 0 or the
    stream's end), never more than a quarter of the segment per side."""
    cut = min(trim, (end - start) // 4)
    return start + (cut if start > 0 else 0), end - (cut if end < total else 0)


def check_stream_lengths(generator, streams: Sequence[PromptStream]) -> None:
    """T2LMError naming the stream for a sentence the generator's model cannot generate (empty, or a length
    outside its trained range after rounding to a multiple of l: `Generator.frames`)."""
    from t2lm_jax.generate import Prompt

    if not streams:
        raise T2LMError("no prompt streams")
    for stream in streams:
        try:
            generator.frames([Prompt(p.text, p.frames) for p in stream.items])
        except T2LMError as error:
            raise T2LMError(f"stream {stream.name!r}: {error}") from None


def text_following(generator, streams: Sequence[PromptStream], seeds: Sequence[int] = (0, 1),
                   trim: int = JUNCTION_TRIM, progress: bool = False) -> dict:
    """Generates every stream once per seed as one continuous motion (`t2lm_jax.generate.Generator.generate`,
    with the generator's method and sampling) and judges each sentence on its segment (`judged_span`).
    Returns {"seeds", "method", "trim", "sentences": [one record per seed x sentence: seed, stream, position,
    text, family, expected, frames, segment, judged, passed, detected, reason, detection]}. Lengths are
    validated for every stream first."""
    from tqdm.auto import tqdm

    from t2lm_jax.generate import Prompt

    seeds = [int(s) for s in seeds]
    if not seeds:
        raise T2LMError("--seeds: give at least one seed")
    check_stream_lengths(generator, streams)
    sentences = []
    jobs = [(seed, stream) for seed in seeds for stream in streams]
    for seed, stream in tqdm(jobs, desc="text following", disable=not progress):
        motion = generator.generate([Prompt(p.text, p.frames) for p in stream.items], seed=seed)
        total = motion.num_frames
        for position, (prompt, segment) in enumerate(zip(stream.items, motion.segments)):
            a, b = judged_span(segment.start, segment.end, total, trim)
            verdict = judge(motion.joints[a:b], prompt.family, prompt.attributes)
            sentences.append({
                "seed": seed, "stream": stream.name, "position": position, "text": prompt.text,
                "family": prompt.family, "expected": dict(prompt.attributes), "frames": int(segment.frames),
                "segment": [int(segment.start), int(segment.end)], "judged": [int(a), int(b)],
                "passed": bool(verdict.passed), "detected": bool(verdict.detection.present),
                "reason": verdict.reason, "detection": verdict.detection.to_json(),
            })
    return {"seeds": seeds, "method": generator.method, "trim": int(trim), "streams": len(streams),
            "sentences": sentences, "tolerances": tolerances()}


def _rate(records: Sequence[dict], key: str = "passed") -> str:
    if not records:
        return "–"
    passed = sum(bool(r[key]) for r in records)
    return f"{passed}/{len(records)} ({100 * passed / len(records):.0f} %)"


def text_following_summary(results: dict) -> dict:
    """Pass rates: overall, per family and per (family, side), each per seed; counts as [passed, total]."""
    sentences = results["sentences"]
    seeds = results["seeds"]
    summary = {"overall": {}, "detected": {}, "families": {}, "sides": {}}
    for seed in seeds:
        mine = [r for r in sentences if r["seed"] == seed]
        summary["overall"][str(seed)] = [sum(r["passed"] for r in mine), len(mine)]
        summary["detected"][str(seed)] = [sum(r["detected"] for r in mine), len(mine)]
        for r in mine:
            row = summary["families"].setdefault(r["family"], {})
            counts = row.setdefault(str(seed), [0, 0])
            counts[0] += r["passed"]
            counts[1] += 1
            side_key = SIDE_ATTRIBUTE.get(r["family"])
            side = r["expected"].get(side_key) if side_key else None
            if side is not None:
                row = summary["sides"].setdefault(f"{r['family']} {side_key}={side}", {})
                counts = row.setdefault(str(seed), [0, 0])
                counts[0] += r["passed"]
                counts[1] += 1
    return summary


def _cell(counts) -> str:
    if not counts:
        return "–"
    passed, total = counts
    return f"{passed}/{total} ({100 * passed / total:.0f} %)"


def text_following_markdown(results: dict, title: str = "Text following by family") -> str:
    """The report: overall / per-family / per-side pass rates per seed, then every failure with its
    measurements."""
    summary = text_following_summary(results)
    seeds = [str(s) for s in results["seeds"]]
    head = "| | " + " | ".join(f"seed {s}" for s in seeds) + " |"
    rule = "|---|" + "---:|" * len(seeds)
    lines = [f"# {title}", "",
             f"{results['streams']} stream(s), {len(results['sentences']) // max(len(seeds), 1)} sentences, seeds "
             f"{', '.join(seeds)}, decoding {results['method']}; each sentence judged on its segment less "
             f"{results['trim']} frames at each junction. Tolerances: counts +-{COUNT_TOLERANCE}, angles "
             f"+-{ANGLE_TOLERANCE_DEG:g} deg, ordinal bands with a {100 * ORDINAL_MARGIN:g} % edge margin.", "",
             "## Overall", "", head, rule,
             "| passed (family and stated attributes) | "
             + " | ".join(_cell(summary["overall"][s]) for s in seeds) + " |",
             "| family detected (attributes not checked) | " + " | ".join(_cell(summary["detected"][s]) for s in seeds)
             + " |", "", "## Per family", "", "| family | " + " | ".join(f"seed {s}" for s in seeds) + " |", rule]
    for family in FAMILIES:
        if family in summary["families"]:
            lines.append(f"| {family} | " + " | ".join(_cell(summary["families"][family].get(s)) for s in seeds) + " |")
    lines += ["", "## Per side (sided families)", "", "| family and side | " + " | ".join(f"seed {s}" for s in seeds)
              + " |", rule]
    for key in sorted(summary["sides"]):
        lines.append(f"| {key} | " + " | ".join(_cell(summary["sides"][key].get(s)) for s in seeds) + " |")
    failures = [r for r in results["sentences"] if not r["passed"]]
    lines += ["", f"## Failures ({len(failures)})", ""]
    for r in failures:
        lines.append(f"- seed {r['seed']}, {r['stream']} #{r['position'] + 1}, frames "
                     f"{r['judged'][0]}-{r['judged'][1]}: "
                     f"\"{r['text']}\" — expected {r['family']} {json.dumps(r['expected'])}: {r['reason']}")
    return "\n".join(lines) + "\n"


def to_json_text(value) -> str:
    def default(item):
        if isinstance(item, np.generic):
            return item.item()
        if isinstance(item, np.ndarray):
            return item.tolist()
        raise TypeError(f"not JSON serialisable: {item!r}")

    return json.dumps(value, indent=1, default=default) + "\n"


__all__ = [
    "ANGLE_TOLERANCE_DEG", "ATTRIBUTES", "COUNT_TOLERANCE", "DETECTORS", "Detection", "ExpectedPrompt", "FAMILIES",
    "JUNCTION_TRIM", "Judgement", "Kinematics", "ORDINAL_MARGIN", "PromptStream", "SIDE_ATTRIBUTE", "angle_between",
    "body_frame_travel", "body_frame_velocity", "calibrate", "calibration_markdown", "check_expected",
    "check_stream_lengths",
    "corpus_caption_clashes", "count_peaks", "detect", "detect_all", "expected_from_params", "facing_angles",
    "find_peaks", "hysteresis", "judge", "judged_span", "load_prompt_streams", "normalize_text",
    "parse_prompt_streams", "runs", "smooth", "text_following", "text_following_markdown", "text_following_summary",
    "tolerances", "to_json_text", "world_to_body", "write_text_atomic",
]
