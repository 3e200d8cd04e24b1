"""kick: kicks with the left or right leg, forward or to the side, low or high.

A foot lifted KICK_LIFT off the floor and reaching KICK_REACH ahead of or out from its hip while the pelvis
stays about in place; the kicking leg is the one with the most kicks, the direction the most common one,
the height band the median leg angle from vertical.
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.eval.detection import IN_PLACE_MAX_MOVE, Detection, absent, band, rounded
from t2lm_jax.eval.kinematics import OTHER, SIDES, Kinematics, hysteresis, runs

FAMILY = "kick"

KICK_LIFT = 0.1                 # foot above the floor (m) ...
KICK_REACH = 0.2                # ... ahead of / out from the hip (m) ...
KICK_MAX_MOVE = IN_PLACE_MAX_MOVE  # ... while the pelvis stays about in place
KICK_HIGH_DEG = {"forward": 52.0, "side": 58.5}  # leg angle from vertical of a high kick


def detect(kin: Kinematics) -> Detection:
    travel = kin.travel()
    m: dict = {"moved_m": rounded(travel["net"], 2)}
    found = {}
    for side in SIDES:
        height = kin.foot_height[:, SIDES.index(side)]
        leg = kin.leg_from_hip(side)
        kicks = []
        for a, b in runs(hysteresis(height, KICK_LIFT, 0.8 * KICK_LIFT), 3):
            ahead, out = float(leg[a:b, 2].max()), float(leg[a:b, 0].max())
            if max(ahead, out) < KICK_REACH:
                continue
            reach = np.hypot(np.maximum(leg[a:b, 2], 0), np.maximum(leg[a:b, 0], 0))
            angle = float(np.max(np.degrees(np.arctan2(reach, -leg[a:b, 1]))))
            kicks.append(("forward" if ahead >= out else "side", angle))
        m[f"{side}_max_foot_height_m"] = rounded(height.max(), 3)
        if kicks:
            found[side] = kicks
    if not found or travel["net"] > KICK_MAX_MOVE:
        return absent(FAMILY, f"no kick: feet up to {m['left_max_foot_height_m']} m (left) / "
                      f"{m['right_max_foot_height_m']} m (right) above the floor, pelvis moved {m['moved_m']} m", m)
    leg = max(found, key=lambda s: len(found[s]))
    kicks = found[leg]
    directions = [d for d, _ in kicks]
    direction = max(set(directions), key=directions.count)
    angle = float(np.median([a for _, a in kicks]))
    height, accepts = band(angle, (KICK_HIGH_DEG[direction],), ("low", "high"))
    m.update({"kicks": len(kicks), "leg_angle_deg": rounded(angle, 1), "kicking_leg": leg})
    if len(found) == 2:
        m["other_leg_kicks"] = len(found[OTHER[leg]])
    return Detection(FAMILY, True, {"leg": leg, "count": len(kicks), "height": height, "direction": direction}, m,
                     f"{len(kicks)} {direction} kick(s) with the {leg} leg, leg {m['leg_angle_deg']} deg from "
                     f"vertical ({height})", {"height": accepts})
