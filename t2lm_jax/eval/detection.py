"""What a detector returns (`Detection`, `Judgement`), how it rounds and bands its measurements, and the
context predicates several detectors share (standing upright, feet planted, seated, flights, steps, ...).

Each predicate's thresholds are the named constants beside it; a family's own thresholds live at the top of
its module `t2lm_jax/eval/detectors/<name>.py` (t2lm_jax/corpus/FAMILIES.md, "detector module").
"""

from __future__ import annotations

import dataclasses
from typing import Any, Mapping, Optional, Sequence

import numpy as np

from t2lm_jax.eval.kinematics import (
    ANKLE,
    FPS,
    KNEE,
    L_WRIST,
    R_WRIST,
    Kinematics,
    hysteresis,
    runs,
)
from t2lm_jax.families import spec

# a value within this share of an ordinal band's edge also accepts the neighbouring band
ORDINAL_MARGIN = 0.03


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


def rounded(value, digits=3):
    """A measurement as it is reported: a float rounded to `digits`."""
    return round(float(value), digits)


def band(value: float, edges: Sequence[float], labels: Sequence[str]) -> tuple[str, tuple[str, ...]]:
    """The band of `value` (labels[i] below edges[i]) and every band within ORDINAL_MARGIN of it."""
    label = labels[int(np.searchsorted(np.asarray(edges), value, side="right"))]
    near = {label}
    for edge, (below, above) in zip(edges, zip(labels[:-1], labels[1:])):
        if abs(value - edge) <= ORDINAL_MARGIN * abs(edge):
            near.update((below, above))
    return label, tuple(l for l in labels if l in near)


def absent(family: str, why: str, measurements: dict) -> Detection:
    """The family is not there: `why` says so with the measurements."""
    return Detection(family, False, {}, measurements, why)


def stated_attributes(family: str, params: Mapping[str, Any]) -> dict:
    """Every judged attribute of the family's spec that a corpus motion's params state (not None), in the
    spec's order: the default `expected_from_params` of a detector module."""
    return {name: params[name] for name in spec(family).attributes if params.get(name) is not None}


# ----------------------------------------------------------------------------------------------------------
# feet, stance and seat

FEET_PLANTED = 0.05             # feet at most this high (m): both stay on the floor
IN_PLACE_MAX_MOVE = 0.4         # pelvis displacement (m) of an action done in place (squat, kick)


def feet_planted(kin: Kinematics) -> float:
    """The highest either foot gets above the floor (m)."""
    return float(kin.foot_height.max())


def in_place(kin: Kinematics, measurements: dict) -> bool:
    """Both feet on the floor (FEET_PLANTED) and the pelvis within IN_PLACE_MAX_MOVE of where it started:
    an action done standing in place; adds max_foot_height_m and moved_m to `measurements`."""
    measurements["max_foot_height_m"] = rounded(feet_planted(kin), 3)
    measurements["moved_m"] = rounded(kin.travel()["net"], 2)
    return measurements["max_foot_height_m"] <= FEET_PLANTED and measurements["moved_m"] <= IN_PLACE_MAX_MOVE


UPRIGHT_MAX_DROP = 0.05         # standing upright: pelvis at most this far below standing (m) ...
UPRIGHT_MAX_PITCH = 25.0        # ... trunk pitch (degrees) ...
UPRIGHT_MAX_LEAN = 12.0         # ... and sideways lean (degrees), both feet planted (FEET_PLANTED)


def upright(kin: Kinematics) -> tuple[bool, dict]:
    """Standing upright in place the whole segment (pelvis near standing height, trunk about vertical, both
    feet on the floor), and the measurements behind it."""
    pitch, lean = kin.trunk()
    m = {"max_pelvis_drop_m": rounded((kin.standing_height - kin.pelvis_height).max(), 3),
         "max_trunk_pitch_deg": rounded(np.abs(pitch).max(), 1), "max_trunk_lean_deg": rounded(np.abs(lean).max(), 1),
         "max_foot_height_m": rounded(feet_planted(kin), 3)}
    ok = (m["max_pelvis_drop_m"] <= UPRIGHT_MAX_DROP and m["max_trunk_pitch_deg"] <= UPRIGHT_MAX_PITCH
          and m["max_trunk_lean_deg"] <= UPRIGHT_MAX_LEAN and m["max_foot_height_m"] <= FEET_PLANTED)
    return ok, m


SIT_KNEE = 60.0                 # seated: both knees at least this bent ...
SIT_MAX_SHIN = 14.0             # ... the shins about vertical (degrees forward of vertical) ...
SIT_MIN_FRAMES = 10             # ... for at least this long
STAND_KNEE = 30.0               # standing: knees at most this bent and the pelvis near standing height


def shin_forward(kin: Kinematics, side: str) -> np.ndarray:
    """Degrees the shin leans forward (knee ahead of the ankle) in the body frame."""
    vector = kin.body[:, KNEE[side]] - kin.body[:, ANKLE[side]]
    return np.degrees(np.arctan2(vector[:, 2], vector[:, 1]))


def seated(kin: Kinematics) -> np.ndarray:
    """[T] seated: both knees bent at least SIT_KNEE, shins about vertical, pelvis low (SIT_MIN_FRAMES is
    the shortest seated run a detector counts)."""
    knee = np.minimum(kin.knee_flexion("left"), kin.knee_flexion("right"))
    shin = np.maximum(shin_forward(kin, "left"), shin_forward(kin, "right"))
    low = kin.pelvis_height < 0.8 * kin.standing_height
    return (knee >= SIT_KNEE) & (shin <= SIT_MAX_SHIN) & low


def standing(kin: Kinematics) -> np.ndarray:
    """[T] standing: knees at most STAND_KNEE bent and the pelvis near standing height."""
    knee = np.maximum(kin.knee_flexion("left"), kin.knee_flexion("right"))
    return (knee <= STAND_KNEE) & (kin.pelvis_height >= 0.9 * kin.standing_height)


# ----------------------------------------------------------------------------------------------------------
# flights, steps and turns (locomotion, jumps, hops)

FLIGHT_MIN_HEIGHT = 0.03        # both feet at least this high (m) ...
FLIGHT_MIN_FRAMES = 2           # ... for at least this many frames: a flight
JUMP_MIN_RISE = 0.05            # pelvis above standing height during a two-footed jump (m)


def flights(kin: Kinematics) -> list[tuple[int, int]]:
    """[start, end) of the runs with both feet at least FLIGHT_MIN_HEIGHT up."""
    low_foot = kin.foot_height.min(axis=1)
    return runs(hysteresis(low_foot, FLIGHT_MIN_HEIGHT, FLIGHT_MIN_HEIGHT * 0.7), FLIGHT_MIN_FRAMES)


def two_footed_flights(kin: Kinematics) -> list[tuple[int, int]]:
    """Flights where both feet are up together (the lower at least half as high as the higher at some
    frame) and the pelvis rises JUMP_MIN_RISE above standing height: jumps (a run's flights are neither)."""
    low_foot, high_foot = kin.foot_height.min(axis=1), kin.foot_height.max(axis=1)
    rise = kin.pelvis_height - kin.standing_height
    return [(a, b) for a, b in flights(kin)
            if (low_foot[a:b] / np.maximum(high_foot[a:b], 1e-6)).max() >= 0.5 and rise[a:b].max() >= JUMP_MIN_RISE]


WALK_FLIGHT_HEIGHT = 0.05       # both feet this high (m): a flight frame, which a walk has at most 2 of
WALK_RUN_SPEED = 1.95           # m/s of cruise speed between a fast walk (below) and a jog (at or above)
WALK_MIN_ALONG = 0.7            # share of the path a walk / run travels forward (or backward) in the body frame


def steps(kin: Kinematics) -> dict:
    """The measurements of a gait: steps per foot, how long a foot is held up, flight frames, jumps."""
    return {"steps_left": len(kin.steps("left")), "steps_right": len(kin.steps("right")),
            "held_foot_s": rounded(sum(b - a for _, a, b in kin.held_foot()) / FPS, 2),
            "flight_frames": int(np.sum(kin.foot_height.min(axis=1) >= WALK_FLIGHT_HEIGHT)),
            "two_footed_jumps": len(two_footed_flights(kin))}


STRAIGHT_MAX_DEG = 22.5         # a path whose facing turns less than this is straight ...
CIRCLE_MIN_DEG = 225.0          # ... at least this much: a circle


def stated_path_attributes(family: str, params: Mapping[str, Any]) -> dict:
    """The judged attributes of a walk's or a run's params: every attribute they state, the turn side and
    angle only for turning paths (the `expected_from_params` of both)."""
    out = stated_attributes(family, params)
    if params.get("path") == "straight":
        out.pop("turn_side", None)
        out.pop("turn_deg", None)
    return out


def turn_attributes(kin: Kinematics, measurements: dict) -> dict:
    """The path of a walk or run (straight / turn / circle) and its turn side and degrees; adds
    facing_change_deg to `measurements`."""
    change = kin.facing_change()
    measurements["facing_change_deg"] = rounded(change, 1)
    if abs(change) < STRAIGHT_MAX_DEG:
        return {"path": "straight"}
    path = "circle" if abs(change) >= CIRCLE_MIN_DEG else "turn"
    return {"path": path, "turn_side": "left" if change > 0 else "right", "turn_deg": int(round(abs(change)))}


SIDEWAYS_MIN_M = 0.2
SIDEWAYS_MIN_ACROSS = 0.75      # share of the path travelled to the side (body frame)
SIDEWAYS_MAX_TURN_DEG = 30.0
SIDEWAYS_PAUSE = 0.35           # between two discrete side steps the sideways speed drops below this share


def sideways(kin: Kinematics, family: str) -> tuple[Optional[Detection], dict, str]:
    """Sideways travel and its steps (walk_sideways, side_step): the lead foot's steps and the pauses (the
    pelvis nearly stopping sideways) between consecutive lead steps. (absent detection or None,
    measurements, side)."""
    travel = kin.travel()
    change = kin.facing_change()
    m = {"left_m": rounded(travel["left"], 2), "forward_m": rounded(travel["forward"], 2),
         "path_m": rounded(travel["path"], 2), "facing_change_deg": rounded(change, 1),
         "cruise_speed_mps": rounded(kin.cruise_speed(), 2)}
    across = abs(travel["left"]) / max(travel["path"], 1e-6)
    m["across_share"] = rounded(across, 2)
    side = "left" if travel["left"] > 0 else "right"
    if abs(travel["left"]) < SIDEWAYS_MIN_M or across < SIDEWAYS_MIN_ACROSS or abs(change) > SIDEWAYS_MAX_TURN_DEG:
        return (absent(family, f"no sideways travel: {m['left_m']} m to the left ({m['across_share']:.0%} of the "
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


# ----------------------------------------------------------------------------------------------------------
# arms

ARM_STRAIGHT = 50.0             # a raised arm: elbow at most this bent (degrees; waving forearms are more) ...
ARM_RAISED = 60.0               # ... elevated at least this far from hanging (degrees)


def raised_straight(kin: Kinematics, side: str) -> np.ndarray:
    """[T] that arm raised (elevation >= ARM_RAISED) with a straight elbow (<= ARM_STRAIGHT)."""
    return (kin.elbow_flexion(side) <= ARM_STRAIGHT) & (kin.arm_elevation(side) >= ARM_RAISED)


def hands_distance(kin: Kinematics) -> np.ndarray:
    """[T] distance between the wrists (m)."""
    return np.linalg.norm(kin.joints[:, L_WRIST] - kin.joints[:, R_WRIST], axis=-1)


__all__ = [
    "ARM_RAISED", "ARM_STRAIGHT", "CIRCLE_MIN_DEG", "Detection", "FEET_PLANTED", "FLIGHT_MIN_FRAMES",
    "FLIGHT_MIN_HEIGHT", "IN_PLACE_MAX_MOVE", "JUMP_MIN_RISE", "Judgement", "ORDINAL_MARGIN", "SIDEWAYS_MAX_TURN_DEG",
    "SIDEWAYS_MIN_ACROSS", "SIDEWAYS_MIN_M", "SIDEWAYS_PAUSE", "SIT_KNEE", "SIT_MAX_SHIN", "SIT_MIN_FRAMES",
    "STAND_KNEE", "STRAIGHT_MAX_DEG", "UPRIGHT_MAX_DROP", "UPRIGHT_MAX_LEAN", "UPRIGHT_MAX_PITCH",
    "WALK_FLIGHT_HEIGHT", "WALK_MIN_ALONG", "WALK_RUN_SPEED", "absent", "band", "feet_planted", "flights",
    "hands_distance", "in_place", "raised_straight", "rounded", "seated", "shin_forward", "sideways", "standing",
    "stated_attributes", "stated_path_attributes", "steps", "turn_attributes", "two_footed_flights", "upright",
]
