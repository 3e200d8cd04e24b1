"""bow: bowing from the hips, slight or deep, one or more times.

Peaks of the trunk pitch (at least BOW_MIN_PITCH) with nearly straight knees, never pitched beyond
BOW_MAX_PITCH and the wrists never down at the floor (that is a toe-touch stretch), the shoulders square to the
hips all through each bow (BOW_MAX_TWIST: a bow bends the trunk forward in the sagittal plane and straightens it
again; a sports stance tipped forward the same way then turns the shoulders against the hips for the swing);
the depth band comes from the median pitch of the bows.
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.eval.detection import Detection, absent, band, rounded
from t2lm_jax.eval.detectors.stretch import TOE_TOUCH_WRIST
from t2lm_jax.eval.kinematics import (
    L_HIP,
    L_SHOULDER,
    L_WRIST,
    R_HIP,
    R_SHOULDER,
    R_WRIST,
    Kinematics,
    angle_between,
    find_peaks,
)

FAMILY = "bow"

BOW_MIN_PITCH = 12.0
BOW_DEEP_PITCH = 42.0
BOW_MAX_PITCH = 95.0
BOW_MAX_KNEE = 30.0
# A bow keeps the shoulders square to the hips: over each bow (the frames around its peak with the trunk pitched
# at least half of BOW_MIN_PITCH forward) the shoulder line turns at most this many degrees against the hip line
# (seen from above). A bow bends the trunk in the sagittal plane (the corpus's bows: 0 deg of turn; picking
# something up: at most 11); a tennis player's ready stance tips the trunk forward 12 deg like a slight bow, but
# keeps it tipped through the unit turn and the swing, the shoulders turned 39-62 deg against the hips.
BOW_MAX_TWIST = 25.0


def _shoulder_turn(kin: Kinematics) -> np.ndarray:
    """[T] degrees between the shoulder line and the hip line seen from above (0: shoulders square to the hips)."""
    horizontal = np.array([1.0, 0.0, 1.0])
    shoulders = (kin.joints[:, L_SHOULDER] - kin.joints[:, R_SHOULDER]) * horizontal
    hips = (kin.joints[:, L_HIP] - kin.joints[:, R_HIP]) * horizontal
    return angle_between(shoulders, hips)


def _square(pitch: np.ndarray, turn: np.ndarray, t: int) -> float:
    """The most the shoulders turn against the hips over the bow peaking at t (trunk pitched at least half of
    BOW_MIN_PITCH)."""
    start, end = t, t + 1
    while start > 0 and pitch[start - 1] >= 0.5 * BOW_MIN_PITCH:
        start -= 1
    while end < len(pitch) and pitch[end] >= 0.5 * BOW_MIN_PITCH:
        end += 1
    return float(turn[start:end].max())


def detect(kin: Kinematics) -> Detection:
    pitch, _ = kin.trunk()
    knee = np.maximum(kin.knee_flexion("left"), kin.knee_flexion("right"))
    wrists = np.minimum(kin.body[:, L_WRIST, 1], kin.body[:, R_WRIST, 1])
    peaks = [int(t) for t in find_peaks(pitch, 0.6 * BOW_MIN_PITCH, 8) if pitch[t] >= BOW_MIN_PITCH]
    turn = _shoulder_turn(kin)
    turns = [_square(pitch, turn, t) for t in peaks]
    bows = [t for t, degrees in zip(peaks, turns) if degrees <= BOW_MAX_TWIST]
    m = {"bows": len(bows), "max_pitch_deg": rounded(pitch.max(), 1), "max_knee_deg": rounded(knee.max(), 1),
         "lowest_wrist_m": rounded(wrists.min(), 2), "max_shoulder_turn_deg": rounded(max(turns, default=0.0), 1)}
    if not bows or pitch.max() > BOW_MAX_PITCH or knee.max() > BOW_MAX_KNEE or wrists.min() < TOE_TOUCH_WRIST:
        twisted = len(peaks) - len(bows)
        return absent(FAMILY, f"no bow: trunk pitched {m['max_pitch_deg']} deg forward ({len(bows)} bows"
                      + (f"; {twisted} with the shoulders turned up to {m['max_shoulder_turn_deg']} deg against the "
                         f"hips" if twisted else "")
                      + f"), knees up to {m['max_knee_deg']} deg, wrists down to {m['lowest_wrist_m']} m", m)
    angle = float(np.median([pitch[t] for t in bows]))
    m["bow_pitch_deg"] = rounded(angle, 1)
    depth, accepts = band(angle, (BOW_DEEP_PITCH,), ("slight", "deep"))
    return Detection(FAMILY, True, {"depth": depth, "count": len(bows)}, m,
                     f"{len(bows)} bow(s), trunk {m['bow_pitch_deg']} deg forward ({depth})", {"depth": accepts})
