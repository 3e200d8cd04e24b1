"""side_step: discrete steps to the left or right, the pelvis (nearly) stopping between them.

Sideways travel (`detection.sideways`) in steps of the lead foot with a pause of the pelvis between every
two of them (no pauses: `walk_sideways`); the count is the lead foot's steps.
"""

from __future__ import annotations

from t2lm_jax.eval.detection import Detection, absent, sideways
from t2lm_jax.eval.kinematics import Kinematics

FAMILY = "side_step"


def detect(kin: Kinematics) -> Detection:
    none, m, side = sideways(kin, FAMILY)
    if none:
        return none
    steps = m["lead_foot_steps"]
    if steps < 1 or (steps >= 2 and m["pauses"] < steps - 1):
        return absent(FAMILY, f"moves {abs(m['left_m'])} m to the {side} in {steps} step(s) of the {side} foot "
                      f"with only {m['pauses']} stop(s) between them: a sideways walk, not discrete steps", m)
    return Detection(FAMILY, True, {"side": side, "steps": steps}, m,
                     f"steps {abs(m['left_m'])} m to the {side}: {steps} step(s) of the {side} foot, stopping "
                     f"{m['pauses']} time(s) in between")
