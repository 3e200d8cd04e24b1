"""squat: squatting in place, shallow or deep, one or more times.

Dips of the pelvis (at least SQUAT_MIN_DROP below standing, knees bent SQUAT_MIN_KNEE at the bottom) with
both feet on the floor, never seated, the pelvis about in place; the depth band comes from the median knee
angle at the bottoms.
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.eval.detection import (
    FEET_PLANTED,
    IN_PLACE_MAX_MOVE,
    SIT_MIN_FRAMES,
    Detection,
    absent,
    band,
    feet_planted,
    rounded,
    seated,
)
from t2lm_jax.eval.kinematics import FPS, Kinematics, find_peaks, runs

FAMILY = "squat"

SQUAT_MIN_DROP = 0.06           # pelvis below standing (m)
SQUAT_MIN_KNEE = 35.0           # degrees at the bottom
SQUAT_DEEP_KNEE = 88.0


def detect(kin: Kinematics) -> Detection:
    drop = kin.standing_height - kin.pelvis_height
    knee = 0.5 * (kin.knee_flexion("left") + kin.knee_flexion("right"))
    feet = feet_planted(kin)
    bottoms = [int(t) for t in find_peaks(drop, 0.6 * SQUAT_MIN_DROP, 8)
               if drop[t] >= SQUAT_MIN_DROP and knee[t] >= SQUAT_MIN_KNEE]
    seated_runs = runs(seated(kin), SIT_MIN_FRAMES)
    net = kin.travel()["net"]
    m = {"dips": len(bottoms), "max_drop_m": rounded(drop.max(), 3), "max_knee_deg": rounded(knee.max(), 1),
         "max_foot_height_m": rounded(feet, 3), "seated_s": rounded(sum(b - a for a, b in seated_runs) / FPS, 2),
         "moved_m": rounded(net, 2)}
    if not bottoms or feet > FEET_PLANTED or seated_runs or net > IN_PLACE_MAX_MOVE:
        return absent(FAMILY, f"no squat: {len(bottoms)} dip(s) of the pelvis >= {SQUAT_MIN_DROP} m with knees >= "
                      f"{SQUAT_MIN_KNEE:g} deg (deepest {m['max_drop_m']} m, knees {m['max_knee_deg']} deg), feet "
                      f"up to {m['max_foot_height_m']} m, seated {m['seated_s']} s, pelvis moved {m['moved_m']} m", m)
    depth_knee = float(np.median([knee[t] for t in bottoms]))
    m["bottom_knee_deg"] = rounded(depth_knee, 1)
    depth, accepts = band(depth_knee, (SQUAT_DEEP_KNEE,), ("shallow", "deep"))
    return Detection(FAMILY, True, {"count": len(bottoms), "depth": depth}, m,
                     f"{len(bottoms)} squat(s), knees {m['bottom_knee_deg']} deg at the bottom ({depth}), pelvis down "
                     f"{m['max_drop_m']} m", {"depth": accepts})
