"""march: marching in place, or high knees (running in place).

A march lifts the feet in turn, many times, while the pelvis stays where it is. A lift is a peak of a foot's
height of at least LIFT_HEIGHT (LIFT_PROMINENCE above the floor around it) with the thigh raised (the median
thigh elevation at the lifts at least MIN_THIGH_DEG: a walk's or a turn's steps barely lift the foot, a jump's
thighs stay low); at every lift the other foot is on the floor (OTHER_FOOT_DOWN: the feet do not leave
together, as in a jump), each foot lifts at least MIN_LIFTS times, consecutive lifts alternate between the feet
(MIN_ALTERNATION: a hop or a kick lifts one foot), and the pelvis ends within MAX_NET_M of where it started
without cruising (MAX_CRUISE: walks and runs travel). The style is the side of the line through
(HIGH_KNEES_THIGH_DEG, HIGH_KNEES_CADENCE) the lifts fall on, thigh elevation and cadence each in units of its
spread (THIGH_SPREAD_DEG, CADENCE_SPREAD): marching lifts the thighs to ~55-72 deg at 100-130 steps/min, high
knees to ~83-95 deg at 150-180.
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.eval.detection import Detection, absent, rounded
from t2lm_jax.eval.kinematics import FPS, HIP, KNEE, SIDES, Kinematics, angle_between, find_peaks

FAMILY = "march"

LIFT_HEIGHT = 0.08              # a lift: the foot at least this high (m) ...
LIFT_PROMINENCE = 0.05          # ... above the floor before and after (m) ...
LIFT_MIN_GAP = 4                # ... peaks of one foot at least this many frames apart
OTHER_FOOT_DOWN = 0.04          # at a lift the other foot is at most this high (m) ...
MIN_DOWN_SHARE = 0.8            # ... at this share of the lifts
MIN_THIGH_DEG = 40.0            # median thigh elevation from hanging at the lifts
MIN_LIFTS = 3                   # lifts of each foot
MIN_ALTERNATION = 0.8           # share of consecutive lifts made by different feet
MAX_NET_M = 0.4                 # pelvis displacement (m) of marching in place ...
MAX_CRUISE = 0.6                # ... and its cruise speed (m/s)
HIGH_KNEES_THIGH_DEG = 77.0     # style line: thigh elevation ...
HIGH_KNEES_CADENCE = 140.0      # ... and cadence (steps/min) of the boundary between the styles
THIGH_SPREAD_DEG = 8.0
CADENCE_SPREAD = 12.0


def thigh_elevation(kin: Kinematics, side: str) -> np.ndarray:
    """[T] degrees between the hip->knee line and straight down (0 standing, 90 thigh horizontal)."""
    thigh = kin.body[:, KNEE[side]] - kin.body[:, HIP[side]]
    return angle_between(thigh, np.array([0.0, -1.0, 0.0]))


def lifts(kin: Kinematics) -> list[tuple[int, str]]:
    """(frame, side) of every foot lift (a peak of the foot's height, LIFT_HEIGHT / LIFT_PROMINENCE), in time order."""
    events = []
    for index, side in enumerate(SIDES):
        height = kin.foot_height[:, index]
        peaks = find_peaks(height, LIFT_PROMINENCE, LIFT_MIN_GAP)
        events += [(int(t), side) for t in peaks if height[t] >= LIFT_HEIGHT]
    return sorted(events)


def detect(kin: Kinematics) -> Detection:
    events = lifts(kin)
    travel = kin.travel()
    cruise = kin.cruise_speed()
    per_foot = {side: sum(1 for _, s in events if s == side) for side in SIDES}
    changes = sum(1 for a, b in zip(events[:-1], events[1:]) if a[1] != b[1])
    alternation = changes / max(len(events) - 1, 1)
    thighs = {side: thigh_elevation(kin, side) for side in SIDES}
    thigh = float(np.median([thighs[side][t] for t, side in events])) if events else 0.0
    other_down = [kin.foot_height[t, 1 - SIDES.index(side)] <= OTHER_FOOT_DOWN for t, side in events]
    down_share = float(np.mean(other_down)) if events else 0.0
    times = [t for t, _ in events]
    span = (times[-1] - times[0]) / FPS if len(times) >= 2 else 0.0
    cadence = 60.0 * (len(times) - 1) / span if span > 0 else 0.0
    m = {"lifts_left": per_foot["left"], "lifts_right": per_foot["right"], "alternation": rounded(alternation, 2),
         "thigh_deg": rounded(thigh, 1), "other_foot_down_share": rounded(down_share, 2),
         "cadence_spm": rounded(cadence, 1), "net_m": rounded(travel["net"], 2), "cruise_speed_mps": rounded(cruise, 2)}
    if min(per_foot.values()) < MIN_LIFTS or alternation < MIN_ALTERNATION or thigh < MIN_THIGH_DEG \
            or down_share < MIN_DOWN_SHARE or travel["net"] > MAX_NET_M or cruise > MAX_CRUISE:
        return absent(FAMILY, f"no march in place: {m['lifts_left']} left / {m['lifts_right']} right foot lifts "
                      f">= {LIFT_HEIGHT} m ({m['alternation']:.0%} alternating, thighs {m['thigh_deg']} deg, the other "
                      f"foot down at {m['other_foot_down_share']:.0%}), pelvis moved {m['net_m']} m (cruise "
                      f"{m['cruise_speed_mps']} m/s)", m)
    score = (thigh - HIGH_KNEES_THIGH_DEG) / THIGH_SPREAD_DEG + (cadence - HIGH_KNEES_CADENCE) / CADENCE_SPREAD
    m["style_score"] = rounded(score, 2)
    style = "high_knees" if score >= 0.0 else "march"
    words = {"march": "marches in place", "high_knees": "does high knees"}
    return Detection(FAMILY, True, {"style": style}, m,
                     f"{words[style]}: {len(events)} alternating foot lifts at {m['cadence_spm']} steps/min, thighs "
                     f"up to {m['thigh_deg']} deg, pelvis moved {m['net_m']} m")
