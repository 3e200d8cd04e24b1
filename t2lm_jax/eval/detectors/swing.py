"""swing: a golf swing, a tennis forehand or a baseball bat swing (right-handed), feet planted.

A swing is a fast turn of the shoulders on planted feet: the facing of the shoulder line (left shoulder - right
shoulder, seen from above) turns at SWING_TURN_SPEED or more, the hips' facing (left hip - right hip) turns over a
range of at least HIP_RANGE_DEG while the shoulders turn further, so that their difference (the "X-factor") moves
over at least TWIST_RANGE_DEG (a throw or a punch turns the trunk on still hips; turning in place turns hips and
shoulders together and steps), both feet stay on the floor (`detection.feet_planted`), the pelvis stays in
place and the body faces where it started within RETURN_MAX_DEG. Each fast turn at least SWING_GAP_S apart is
one swing.

The sport: the hands hold one club or bat together (the wrists at most TWO_HANDS_M apart, median over the fast
turn), else one racket (tennis); with both hands, the hands passing low (the lowest wrist in the fast turn at
most GOLF_HEIGHT times the standing pelvis height above the floor: down at the ball) is golf, at chest height
baseball.
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.eval.detection import Detection, absent, in_place, rounded
from t2lm_jax.eval.kinematics import (
    FPS, L_HIP, L_SHOULDER, L_WRIST, R_HIP, R_SHOULDER, R_WRIST, Kinematics, find_peaks,
)

FAMILY = "swing"

SWING_TURN_SPEED = 300.0        # the shoulders' facing turns at least this fast (deg/s) ...
HIP_RANGE_DEG = 30.0            # ... the hips' facing ranging over at least this much ...
TWIST_RANGE_DEG = 45.0          # ... and the shoulders-minus-hips angle over at least this much
RETURN_MAX_DEG = 30.0           # the body ends facing within this of where it started
SWING_GAP_S = 1.0               # two swings are at least this far apart (s)
FAST_HALF_FRAMES = 4            # the fast turn: this many frames either side of the peak turning speed
TWO_HANDS_M = 0.25              # the wrists at most this far apart: both hands on one club or bat
GOLF_HEIGHT = 1.0               # the lowest wrist at most this share of the standing pelvis height: golf


def _facing(kin: Kinematics, left: int, right: int) -> np.ndarray:
    """[T] degrees, unwrapped: where the line from `right` to `left` joint faces (forward = left x up)."""
    across = kin.joints[:, left] - kin.joints[:, right]
    return np.degrees(np.unwrap(np.arctan2(-across[:, 2], across[:, 0])))


def detect(kin: Kinematics) -> Detection:
    hips = _facing(kin, L_HIP, R_HIP)
    shoulders = _facing(kin, L_SHOULDER, R_SHOULDER)
    twist = shoulders - hips
    turning = np.concatenate([[0.0], np.diff(shoulders)]) * FPS
    hands = np.linalg.norm(kin.joints[:, L_WRIST] - kin.joints[:, R_WRIST], axis=-1)
    low = np.minimum(kin.body[:, L_WRIST, 1], kin.body[:, R_WRIST, 1]) / kin.standing_height
    m = {"max_turn_speed_dps": rounded(np.abs(turning).max(), 1), "hip_range_deg": rounded(np.ptp(hips), 1),
         "twist_range_deg": rounded(np.ptp(twist), 1), "facing_change_deg": rounded(kin.facing_change(), 1)}
    standing_in_place = in_place(kin, m)
    peaks = [int(t) for t in find_peaks(np.abs(turning), 0.5 * SWING_TURN_SPEED, int(SWING_GAP_S * FPS))
             if abs(turning[t]) >= SWING_TURN_SPEED]
    if (not peaks or m["hip_range_deg"] < HIP_RANGE_DEG or m["twist_range_deg"] < TWIST_RANGE_DEG
            or abs(m["facing_change_deg"]) > RETURN_MAX_DEG or not standing_in_place):
        return absent(FAMILY, f"no swing: shoulders turning up to {m['max_turn_speed_dps']} deg/s, hips over "
                      f"{m['hip_range_deg']} deg, shoulders against hips over {m['twist_range_deg']} deg, facing "
                      f"changed {m['facing_change_deg']} deg, feet up to {m['max_foot_height_m']} m, pelvis moved "
                      f"{m['moved_m']} m", m)
    sports = []
    for t in peaks:
        fast = slice(max(t - FAST_HALF_FRAMES, 0), t + FAST_HALF_FRAMES + 1)
        together = float(np.median(hands[fast]))
        lowest = float(low[fast].min())
        m.setdefault("hands_apart_m", []).append(rounded(together, 2))
        m.setdefault("lowest_wrist_share", []).append(rounded(lowest, 2))
        sports.append("tennis" if together > TWO_HANDS_M else "golf" if lowest <= GOLF_HEIGHT else "baseball")
    sport = max(("golf", "tennis", "baseball"), key=sports.count)
    m["swings"] = len(peaks)
    return Detection(FAMILY, True, {"sport": sport, "count": len(peaks)}, m,
                     f"{len(peaks)} {sport} swing(s): shoulders turning up to {m['max_turn_speed_dps']} deg/s, hips "
                     f"over {m['hip_range_deg']} deg, hands {m['hands_apart_m'][0]} m apart, lowest wrist at "
                     f"{m['lowest_wrist_share'][0]} of the standing pelvis height")
