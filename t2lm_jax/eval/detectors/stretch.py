"""stretch: stretching both arms up, a side bend to the left or right, or a toe touch.

Toe touch: the trunk pitched TOE_TOUCH_PITCH forward with the wrists down at the floor. Side bend: the trunk
bent SIDE_BEND_DEG sideways for SIDE_BEND_FRAMES with both feet on the floor, in the frontal plane: measured
across the hips (`_hip_frame_tilt`: the pelvis->neck line's tilt toward the hip line, so that a trunk tipped
forward and turned against the hips, a golf swing's, reads as tipped forward and not as leaning to a side) and
leaning more to the side than it tips forward (SIDE_BEND_FRONTAL: a trunk bent far forward, picking something up,
leaks a little of its forward tip into any sideways measure). Arms up: both straight arms
above the head for STRETCH_HELD_FRAMES, not clapping (the claps of `clap.detect_action`: hands that clap
overhead clap, whatever else the body does).
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.eval.detection import FEET_PLANTED, Detection, absent, feet_planted, rounded, stated_attributes
from t2lm_jax.eval.detectors import clap
from t2lm_jax.eval.kinematics import (
    FPS,
    HEAD,
    L_HIP,
    L_WRIST,
    NECK,
    PELVIS,
    R_HIP,
    R_WRIST,
    SIDES,
    SIGN,
    Kinematics,
    runs,
)

FAMILY = "stretch"

STRETCH_ABOVE_HEAD = 0.1        # both wrists this far above the head (m) ...
STRETCH_STRAIGHT = 35.0         # ... elbows at most this bent (degrees) ...
STRETCH_HELD_FRAMES = 34        # ... with straight elbows for this long (and no clapping): arms stretched up
SIDE_BEND_DEG = 12.0            # trunk bent sideways at least this far (degrees) ...
SIDE_BEND_FRAMES = 16           # ... for this long, both feet on the floor: a side-bend stretch
# A side bend tilts the trunk over the pelvis in the hips' frontal plane: the sideways bend is the tilt of the
# pelvis->neck line toward the person's left across the hips (left hip - right hip, seen from above), not across
# the body frame of `Kinematics` (the mean of the hip and shoulder lines). A golf address tips the trunk 33-40 deg
# forward and the backswing turns the shoulders 80-95 deg against the hips, which turns the body frame halfway
# round, so that its forward tip read as a lean of 29-36 deg for up to 2 s; across the hips it stays a forward
# tip (the corpus's side bends, hips square, lean the same either way). And the trunk leans further to the side
# than it tips forward (the forward tip across the hips at most SIDE_BEND_FRONTAL times the sideways lean): a
# side bend stands upright in the sagittal plane, whereas a trunk bent far forward to pick something up with one
# hand turns the pelvis a little and leaks 12-16 deg of its 60-90 deg forward tip into the sideways measure.
SIDE_BEND_FRONTAL = 1.0
TOE_TOUCH_PITCH = 80.0          # a toe touch: trunk pitched at least this far forward (degrees) ...
TOE_TOUCH_WRIST = 0.35          # ... wrists this close to the floor (m; a bow never gets them this low)


def _hip_frame_tilt(kin: Kinematics) -> tuple[np.ndarray, np.ndarray]:
    """([T] lean to the person's left, [T] forward tip) in degrees of the pelvis->neck line in the hips' frame
    (across: left hip - right hip seen from above; forward: across x up), see SIDE_BEND_FRONTAL."""
    spine = kin.joints[:, NECK] - kin.joints[:, PELVIS]
    across = (kin.joints[:, L_HIP] - kin.joints[:, R_HIP]) * np.array([1.0, 0.0, 1.0])
    across /= np.maximum(np.linalg.norm(across, axis=-1, keepdims=True), 1e-9)
    forward = np.cross(across, np.array([0.0, 1.0, 0.0]))
    return (np.degrees(np.arctan2(np.sum(spine * across, axis=-1), spine[:, 1])),
            np.degrees(np.arctan2(np.sum(spine * forward, axis=-1), spine[:, 1])))


def detect(kin: Kinematics) -> Detection:
    pitch, _ = kin.trunk()
    lean, tip = _hip_frame_tilt(kin)
    frontal = np.abs(tip) <= SIDE_BEND_FRONTAL * np.abs(lean)
    head = kin.body[:, HEAD, 1]
    above = np.minimum(kin.body[:, L_WRIST, 1], kin.body[:, R_WRIST, 1]) - head
    elbows = np.maximum(kin.elbow_flexion("left"), kin.elbow_flexion("right"))
    wrists_low = np.minimum(kin.body[:, L_WRIST, 1], kin.body[:, R_WRIST, 1])
    up = (above >= STRETCH_ABOVE_HEAD) & (elbows <= STRETCH_STRAIGHT)
    longest_up = max([b - a for a, b in runs(up)], default=0)
    claps = clap.detect_action(kin).measurements["claps"]
    m = {"arms_up_s": rounded(longest_up / FPS, 2), "max_lean_left_deg": rounded(lean.max(), 1),
         "max_lean_right_deg": rounded(-lean.min(), 1), "max_pitch_deg": rounded(pitch.max(), 1),
         "lowest_wrist_m": rounded(wrists_low.min(), 2), "claps": claps}
    if pitch.max() >= TOE_TOUCH_PITCH and wrists_low.min() <= TOE_TOUCH_WRIST:
        return Detection(FAMILY, True, {"kind": "toe_touch"}, m,
                         f"touches the toes: trunk {m['max_pitch_deg']} deg forward, wrists {m['lowest_wrist_m']} m "
                         f"above the floor")
    bend = max(m["max_lean_left_deg"], m["max_lean_right_deg"])
    bent = {side: max([b - a for a, b in runs((SIGN[side] * lean >= SIDE_BEND_DEG) & frontal)], default=0)
            for side in SIDES}
    m["feet_up_m"] = rounded(feet_planted(kin), 3)
    side = max(SIDES, key=lambda s: bent[s])
    if bent[side] >= SIDE_BEND_FRAMES and m["feet_up_m"] <= FEET_PLANTED:
        m["side_bend_s"] = rounded(bent[side] / FPS, 2)
        return Detection(FAMILY, True, {"kind": "side_bend", "side": side}, m,
                         f"bends {bend} deg to the {side} for {m['side_bend_s']} s (arms above the head "
                         f"{m['arms_up_s']} s)")
    if longest_up >= STRETCH_HELD_FRAMES and claps < 2:
        return Detection(FAMILY, True, {"kind": "arms_up"}, m,
                         f"stretches both arms up: straight arms above the head for {m['arms_up_s']} s")
    return absent(FAMILY, f"no stretch: straight arms above the head for {m['arms_up_s']} s, trunk lean up to "
                  f"{bend} deg ({max(bent.values()) / FPS:.2f} s beyond {SIDE_BEND_DEG:g}, leaning more than tipped "
                  f"forward), pitch {m['max_pitch_deg']} deg, wrists down to {m['lowest_wrist_m']} m", m)


def expected_from_params(params: dict) -> dict:
    """The judged attributes of a stretch's params: the side only for a side bend."""
    out = stated_attributes(FAMILY, params)
    if params.get("kind") != "side_bend":
        out.pop("side", None)
    return out
