"""walk_sideways: walking sideways to the left or right without stopping, slow to fast.

Sideways travel (`detection.sideways`) in at least two steps of the lead foot with no pause of the pelvis
between them (a pause makes discrete side steps: `side_step`); the speed band comes from the cruise speed.
"""

from __future__ import annotations

from t2lm_jax.eval.detection import Detection, absent, band, sideways
from t2lm_jax.eval.kinematics import Kinematics

FAMILY = "walk_sideways"

SIDEWAYS_SPEED_EDGES = (0.345, 0.52)


def detect(kin: Kinematics) -> Detection:
    none, m, side = sideways(kin, FAMILY)
    if none:
        return none
    if m["lead_foot_steps"] < 2 or m["pauses"] > 0:
        return absent(FAMILY, f"moves {abs(m['left_m'])} m to the {side} in {m['lead_foot_steps']} "
                      f"step(s) of the {side} foot with {m['pauses']} stop(s) between them: side steps, not a "
                      f"sideways walk", m)
    speed, accepts = band(m["cruise_speed_mps"], SIDEWAYS_SPEED_EDGES, ("slow", "normal", "fast"))
    return Detection(FAMILY, True, {"side": side, "speed": speed}, m,
                     f"walks {abs(m['left_m'])} m sideways to the {side} at {m['cruise_speed_mps']} m/s ({speed}), "
                     f"{m['lead_foot_steps']} steps of the {side} foot without stopping", {"speed": accepts})
