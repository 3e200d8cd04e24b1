"""sit: sitting down, standing up from a seat, or both.

Seated (`detection.seated`) for at least SIT_MIN_FRAMES; standing (`detection.standing`) in the first
SIT_EDGE_FRAMES frames means it sat down, in the last ones that it stood up.
"""

from __future__ import annotations

from t2lm_jax.eval.detection import (
    SIT_KNEE,
    SIT_MAX_SHIN,
    SIT_MIN_FRAMES,
    Detection,
    absent,
    rounded,
    seated,
    standing,
)
from t2lm_jax.eval.kinematics import FPS, Kinematics, runs

FAMILY = "sit"

SIT_EDGE_FRAMES = 3             # standing in the first / last frames of the segment: sat down / stood up


def detect(kin: Kinematics) -> Detection:
    is_seated = seated(kin)
    is_standing = standing(kin)
    seated_runs = runs(is_seated, SIT_MIN_FRAMES)
    edge = SIT_EDGE_FRAMES
    m = {"seated_s": rounded(is_seated.sum() / FPS, 2), "standing_at_start": bool(is_standing[:edge].any()),
         "standing_at_end": bool(is_standing[-edge:].any()), "min_pelvis_m": rounded(kin.pelvis_height.min(), 3)}
    if not seated_runs:
        return absent(FAMILY, f"never seated (knees >= {SIT_KNEE:g} deg, shins within {SIT_MAX_SHIN:g} deg of "
                      f"vertical, pelvis low, for {SIT_MIN_FRAMES / FPS:.1f} s): lowest pelvis "
                      f"{m['min_pelvis_m']} m", m)
    starts, ends = m["standing_at_start"], m["standing_at_end"]
    if starts and ends:
        kind = "sit_down_and_stand_up"
    elif starts:
        kind = "sit_down"
    elif ends:
        kind = "stand_up"
    else:
        return absent(FAMILY, f"seated {m['seated_s']} s but standing neither at the start nor at the end: neither "
                      f"sits down nor stands up", m)
    words = {"stand_up": "stands up from a seat", "sit_down": "sits down",
             "sit_down_and_stand_up": "sits down and stands up"}
    return Detection(FAMILY, True, {"kind": kind}, m, f"{words[kind]}: seated {m['seated_s']} s, lowest pelvis "
                     f"{m['min_pelvis_m']} m, standing at the start {starts}, at the end {ends}")
