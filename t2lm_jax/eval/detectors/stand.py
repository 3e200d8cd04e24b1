"""stand: standing still in place, relaxed or shifting the weight from one leg to the other.

Standing still is the absence of every action, so the detector checks that nothing happens: the pelvis
stays within STAND_MAX_MOVE_M of its mean position and within STAND_MAX_HEIGHT_RANGE_M of one height,
not far below standing height (no squat, no sitting); both feet stay on the floor where they are (no
step: each ankle within STAND_FOOT_MOVE_M of its median position, feet at most STAND_FEET_DOWN_M up, heels
down); the knees stay nearly straight, the trunk upright; the arms hang (elevation at most STAND_ARM_DEG)
and nothing moves fast (wrists and ankles under their peak speeds: a wave, a clap or a punch has fast
wrists); the head may glance to a side but neither looks around, nor shakes, nor nods (its turn and pitch
as `t2lm_jax.eval.detectors.look_around.head_angles` reads them).

posture: "weight_shift" where the pelvis moves at least WEIGHT_SHIFT_M sideways from the middle of the
feet (onto one foot), else "relaxed" (quiet sway is a few millimetres).

The action (`detect_action`, for compositions: "stands still and waves"): the legs-and-pelvis part of standing
still alone (pelvis travel, height and drop, feet planted where they are with the heels down, knees nearly
straight, slow ankles: no step), without the conditions on the arms, the head and the trunk that `detect` adds
(an upper action moves the arms or the head, and half of its own spine movement goes into the trunk).
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.eval.detection import Detection, absent, rounded
from t2lm_jax.eval.detectors.look_around import head_angles
from t2lm_jax.eval.detectors.tiptoe import heel_rise, horizontal_travel
from t2lm_jax.eval.kinematics import (
    ANKLE, FPS, L_ANKLE, PELVIS, R_ANKLE, SIDES, WRIST, Kinematics, hysteresis, runs,
)

FAMILY = "stand"

STAND_MAX_MOVE_M = 0.1          # pelvis within this of its mean horizontal position (m) ...
STAND_MAX_HEIGHT_RANGE_M = 0.04  # ... and its height within this range ...
STAND_MAX_DROP_M = 0.06         # ... not more than this below standing height
STAND_FOOT_MOVE_M = 0.04        # each ankle within this of its median horizontal position: no step
STAND_FEET_DOWN_M = 0.03        # both feet at most this high (m)
STAND_HEEL_UP_M = 0.02          # heels down: the ankle at most this above a flat foot's height
STAND_MAX_KNEE_DEG = 35.0       # knees nearly straight (an unloaded knee in a weight shift bends ~25)
STAND_MAX_PITCH_DEG = 15.0      # trunk about upright ...
STAND_MAX_LEAN_DEG = 10.0
STAND_ARM_DEG = 35.0            # arms hanging: shoulder->wrist at most this far from straight down
STAND_WRIST_SPEED = 0.5         # peak speeds (m/s): wrists ...
STAND_ANKLE_SPEED = 0.25        # ... and ankles
STAND_HEAD_TURN_DEG = 30.0      # the head turned at most this far (a glance; a look around turns 35+) ...
STAND_HEAD_TURN_SPEED = 120.0   # ... at most this fast (deg/s; a head shake swings ~200) ...
STAND_HEAD_PITCH_DEG = 10.0     # ... and its pitch within this range (a nod pitches 15+)
WEIGHT_SHIFT_M = 0.025          # the pelvis this far sideways from the middle of the feet: weight on one foot


def _peak_speed(positions: np.ndarray) -> float:
    """Peak speed (m/s) of [T, 3] positions."""
    if len(positions) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(positions, axis=0), axis=-1).max() * FPS)


def weight_offset(kin: Kinematics) -> np.ndarray:
    """[T] the pelvis's sideways offset from the middle of the two ankles (m, + toward the left foot)."""
    return -0.5 * (kin.body[:, L_ANKLE, 0] + kin.body[:, R_ANKLE, 0])


# The legs-and-pelvis checks of standing still that `detect_action` keeps (the measurements of `_legs`).
_ACTION_CHECKS = (("pelvis_moved_m", STAND_MAX_MOVE_M), ("pelvis_height_range_m", STAND_MAX_HEIGHT_RANGE_M),
                  ("max_pelvis_drop_m", STAND_MAX_DROP_M), ("feet_moved_m", STAND_FOOT_MOVE_M),
                  ("max_foot_height_m", STAND_FEET_DOWN_M), ("max_heel_rise_m", STAND_HEEL_UP_M),
                  ("max_knee_deg", STAND_MAX_KNEE_DEG), ("max_ankle_speed_mps", STAND_ANKLE_SPEED))


def _legs(kin: Kinematics) -> dict:
    """The legs-and-pelvis measurements of standing still: the pelvis's travel, height range and drop, the
    feet's travel, height and heel rise, the knees, the ankles' peak speed."""
    pelvis_xz = kin.joints[:, PELVIS, [0, 2]]
    moved = float(np.linalg.norm(pelvis_xz - pelvis_xz.mean(axis=0), axis=-1).max())
    feet_moved = max(horizontal_travel(kin, ANKLE[side]) for side in SIDES)
    knee = max(float(kin.knee_flexion(side).max()) for side in SIDES)
    return {"pelvis_moved_m": rounded(moved, 3), "pelvis_height_range_m": rounded(np.ptp(kin.pelvis_height), 3),
            "max_pelvis_drop_m": rounded((kin.standing_height - kin.pelvis_height).max(), 3),
            "feet_moved_m": rounded(feet_moved, 3), "max_foot_height_m": rounded(kin.foot_height.max(), 3),
            "max_heel_rise_m": rounded(heel_rise(kin).max(), 3), "max_knee_deg": rounded(knee, 1),
            "max_ankle_speed_mps": rounded(max(_peak_speed(kin.joints[:, ANKLE[s]]) for s in SIDES), 2)}


def detect_action(kin: Kinematics) -> Detection:
    """Standing still as the lower part of a composition ("stands still and waves"): the legs-and-pelvis
    checks of `detect` alone (the pelvis stays put at about standing height, both feet stay planted, heels
    down, knees nearly straight, no fast ankle: no step), whatever the arms, the head and the trunk do. The
    posture is read as in `detect`."""
    return _standing_still(kin, _legs(kin), _ACTION_CHECKS, "legs not standing still", "legs stand still")


def _standing_still(kin: Kinematics, m: dict, checks, failing: str, standing: str) -> Detection:
    """Standing still if no measurement of `m` exceeds its limit in `checks`, with the posture (relaxed, or
    the weight shifted over one foot and back); `failing` / `standing` begin the summary."""
    failed = [f"{name} {m[name]} > {limit}" for name, limit in checks if m[name] > limit]
    if failed:
        return absent(FAMILY, f"{failing}: " + ", ".join(failed), m)
    offset = weight_offset(kin)
    shifted = hysteresis(np.abs(offset), WEIGHT_SHIFT_M, 0.7 * WEIGHT_SHIFT_M)
    m.update({"max_weight_offset_m": rounded(np.abs(offset).max(), 3), "weight_shifts": len(runs(shifted))})
    posture = "weight_shift" if m["weight_shifts"] else "relaxed"
    words = (f"shifting the weight {m['weight_shifts']} time(s), the pelvis up to {m['max_weight_offset_m']} m over "
             f"one foot" if m["weight_shifts"] else f"relaxed, pelvis within {m['pelvis_moved_m']} m")
    return Detection(FAMILY, True, {"posture": posture}, m, f"{standing} ({words}), both feet planted")


# The checks of `detect`: the legs and pelvis (`_ACTION_CHECKS`), the trunk, the arms and the head (the ankles'
# speed after the wrists').
_CHECKS = (_ACTION_CHECKS[:-1]
           + (("max_trunk_pitch_deg", STAND_MAX_PITCH_DEG), ("max_trunk_lean_deg", STAND_MAX_LEAN_DEG),
              ("max_arm_elevation_deg", STAND_ARM_DEG), ("max_wrist_speed_mps", STAND_WRIST_SPEED),
              _ACTION_CHECKS[-1], ("max_head_turn_deg", STAND_HEAD_TURN_DEG),
              ("max_head_turn_speed_dps", STAND_HEAD_TURN_SPEED), ("head_pitch_range_deg", STAND_HEAD_PITCH_DEG)))


def detect(kin: Kinematics) -> Detection:
    pitch, lean = kin.trunk()
    head = head_angles(kin)
    m = _legs(kin)
    ankle_speed = m.pop("max_ankle_speed_mps")
    m.update({"max_trunk_pitch_deg": rounded(np.abs(pitch).max(), 1),
              "max_trunk_lean_deg": rounded(np.abs(lean).max(), 1),
              "max_arm_elevation_deg": rounded(max(kin.arm_elevation(s).max() for s in SIDES), 1),
              "max_wrist_speed_mps": rounded(max(_peak_speed(kin.joints[:, WRIST[s]]) for s in SIDES), 2),
              "max_ankle_speed_mps": ankle_speed,
              "max_head_turn_deg": rounded(np.abs(head["yaw"]).max(), 1),
              "max_head_turn_speed_dps": rounded(np.abs(np.diff(head["yaw"])).max(initial=0.0) * FPS, 1),
              "head_pitch_range_deg": rounded(np.ptp(head["pitch"]), 1)})
    return _standing_still(kin, m, _CHECKS, "not standing still", "stands still")
