"""turn: turning in place to the left or right by some angle.

The facing turns at least TURN_MIN_DEG while the pelvis stays about in place (net displacement and cruise
speed); the angle is the change of facing over the segment (+ left).
"""

from __future__ import annotations

from t2lm_jax.eval.detection import Detection, absent, rounded
from t2lm_jax.eval.kinematics import Kinematics

FAMILY = "turn"

TURN_MIN_DEG = 25.0
TURN_MAX_NET_M = 0.45           # pelvis displacement (m) of a turn in place ...
TURN_MAX_SPEED = 0.3            # ... and its cruise speed (m/s)


def detect(kin: Kinematics) -> Detection:
    change = kin.facing_change()
    travel = kin.travel()
    m = {"facing_change_deg": rounded(change, 1), "net_m": rounded(travel["net"], 2),
         "cruise_speed_mps": rounded(kin.cruise_speed(), 2)}
    if abs(change) < TURN_MIN_DEG or travel["net"] > TURN_MAX_NET_M or m["cruise_speed_mps"] > TURN_MAX_SPEED:
        return absent(FAMILY, f"no turn in place: facing turned {m['facing_change_deg']} deg, pelvis moved "
                      f"{m['net_m']} m (cruise {m['cruise_speed_mps']} m/s)", m)
    side = "left" if change > 0 else "right"
    return Detection(FAMILY, True, {"side": side, "angle_deg": int(round(abs(change)))}, m,
                     f"turns {abs(m['facing_change_deg'])} deg to the {side} in place (pelvis moved {m['net_m']} m)")
