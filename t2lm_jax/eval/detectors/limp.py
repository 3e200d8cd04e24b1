"""limp: walking forward with a limp, favoring the hurt leg.

A limp is a forward walk (at least MIN_FORWARD_M, mostly along the body's forward axis, below the running
speed, steps of both feet, at most two flight frames, no foot held up, no jumps: the walk's own context) whose
feet are unequal: the stance of the hurt foot (a contact: the foot below CONTACT_DOWN until it rises above
CONTACT_UP; only contacts that start and end inside the segment, at least MIN_STANCES of each foot) is short,
the median of one foot's stances at most MAX_STANCE_RATIO of the other's, and the trunk leans toward that foot
while it stands (the mean sideways lean toward the foot over its stances at least MIN_LEAN_DEG more than toward
the other). Measured on generated motions: even walks have stance ratios of 0.87-1 and lean differences within
0.5 deg, limps 0.71-0.86 and 4.4-6.5 deg (both measures must agree). The hurt leg (`leg`) is the one with the
shorter stance.
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.eval.detection import WALK_MIN_ALONG, WALK_RUN_SPEED, Detection, absent, rounded, steps
from t2lm_jax.eval.kinematics import FPS, OTHER, SIDES, SIGN, Kinematics, hysteresis, runs

FAMILY = "limp"

CONTACT_DOWN = 0.02             # a foot is down below this height (m) ...
CONTACT_UP = 0.035              # ... until it rises above this one
MIN_FORWARD_M = 0.8
MIN_STANCES = 1                 # inner stances of each foot
MAX_STANCE_RATIO = 0.92         # the hurt foot's median stance at most this share of the other's ...
MIN_LEAN_DEG = 2.0              # ... and the trunk leaning this much more toward it while it stands


def stances(kin: Kinematics, side: str) -> list[tuple[int, int]]:
    """[start, end) of the contacts of one foot that start and end inside the segment."""
    up = hysteresis(kin.foot_height[:, SIDES.index(side)], CONTACT_UP, CONTACT_DOWN)
    return [(a, b) for a, b in runs(~up, 1) if a > 0 and b < kin.num_frames]


def detect(kin: Kinematics) -> Detection:
    travel = kin.travel()
    cruise = kin.cruise_speed()
    along = travel["forward"] / max(travel["path"], 1e-6)
    m = {"forward_m": rounded(travel["forward"], 2), "forward_share": rounded(along, 2),
         "cruise_speed_mps": rounded(cruise, 2)}
    m.update(steps(kin))
    if travel["forward"] < MIN_FORWARD_M or along < WALK_MIN_ALONG or cruise >= WALK_RUN_SPEED \
            or min(m["steps_left"], m["steps_right"]) < 1 or m["flight_frames"] > 2 or m["held_foot_s"] > 0 \
            or m["two_footed_jumps"]:
        return absent(FAMILY, f"no forward walk: {m['forward_m']} m forward ({m['forward_share']:.0%} of the path), "
                      f"cruise {m['cruise_speed_mps']} m/s, steps {m['steps_left']} left / {m['steps_right']} right, "
                      f"a foot held up {m['held_foot_s']} s, {m['flight_frames']} flight frames", m)
    _, lean = kin.trunk()
    contacts = {side: stances(kin, side) for side in SIDES}
    median = {side: float(np.median([b - a for a, b in contacts[side]])) if contacts[side] else 0.0 for side in SIDES}
    toward = {side: float(np.mean([SIGN[side] * lean[a:b].mean() for a, b in contacts[side]]))
              if contacts[side] else 0.0 for side in SIDES}
    short = min(SIDES, key=lambda side: median[side])
    ratio = median[short] / max(median[OTHER[short]], 1e-6)
    lean_difference = toward[short] - toward[OTHER[short]]
    m.update({"stances_left": len(contacts["left"]), "stances_right": len(contacts["right"]),
              "stance_left_s": rounded(median["left"] / FPS, 2), "stance_right_s": rounded(median["right"] / FPS, 2),
              "stance_ratio": rounded(ratio, 2), "shorter_stance": short,
              "lean_toward_it_deg": rounded(lean_difference, 1)})
    if min(len(contacts[side]) for side in SIDES) < MIN_STANCES or ratio > MAX_STANCE_RATIO \
            or lean_difference < MIN_LEAN_DEG:
        return absent(FAMILY, f"an even walk: stances {m['stance_left_s']} s left / {m['stance_right_s']} s right "
                      f"(ratio {m['stance_ratio']}), the trunk leaning {m['lean_toward_it_deg']} deg more toward the "
                      f"{short} foot while it stands", m)
    return Detection(FAMILY, True, {"leg": short}, m,
                     f"limps on the {short} leg: its stance {m[f'stance_{short}_s']} s against "
                     f"{m[f'stance_{OTHER[short]}_s']} s (ratio {m['stance_ratio']}), the trunk leaning "
                     f"{m['lean_toward_it_deg']} deg more toward it, {m['forward_m']} m forward at "
                     f"{m['cruise_speed_mps']} m/s")
