"""jump: two-footed jumps in place or forward, low or high.

A jump is a flight with both feet up together and the pelvis above standing height
(`detection.two_footed_flights`), not at running speed; its height band comes from the highest pelvis rise.
"""

from __future__ import annotations

from t2lm_jax.eval.detection import JUMP_MIN_RISE, Detection, absent, band, flights, rounded, two_footed_flights
from t2lm_jax.eval.kinematics import Kinematics

FAMILY = "jump"

JUMP_HIGH_RISE = 0.2            # pelvis rise above standing of a high jump (m)
JUMP_FORWARD_M = 0.2
JUMP_MAX_SPEED = 2.5


def detect(kin: Kinematics) -> Detection:
    low_foot = kin.foot_height.min(axis=1)
    rise = kin.pelvis_height - kin.standing_height
    all_flights = flights(kin)
    two_footed = two_footed_flights(kin)
    travel = kin.travel()
    cruise = kin.cruise_speed()
    m = {"flights": len(all_flights), "two_footed_flights": len(two_footed),
         "forward_m": rounded(travel["forward"], 2), "cruise_speed_mps": rounded(cruise, 2)}
    if two_footed:
        m["max_pelvis_rise_m"] = rounded(max(rise[a:b].max() for a, b in two_footed), 3)
        m["max_feet_height_m"] = rounded(max(low_foot[a:b].max() for a, b in two_footed), 3)
    if not two_footed or cruise > JUMP_MAX_SPEED:
        return absent(FAMILY, f"no two-footed jump: {len(all_flights)} flight phase(s), {len(two_footed)} with both "
                      f"feet up together and the pelvis {JUMP_MIN_RISE} m above standing; cruise "
                      f"{m['cruise_speed_mps']} m/s", m)
    kind = "forward" if travel["forward"] >= JUMP_FORWARD_M else "in_place"
    height, accepts = band(m["max_pelvis_rise_m"], (JUMP_HIGH_RISE,), ("low", "high"))
    return Detection(FAMILY, True, {"kind": kind, "count": len(two_footed), "height": height}, m,
                     f"{len(two_footed)} two-footed jump(s), pelvis up to {m['max_pelvis_rise_m']} m above standing "
                     f"({height}), {m['forward_m']} m forward", {"height": accepts})
