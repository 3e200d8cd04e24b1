"""jumping_jacks: jumping jacks (star jumps), counted.

A jumping jack is a peak of the distance between the ankles across the body (the feet jump apart, at least
JACK_SPREAD_M, and back together by JACK_PROMINENCE_M) at which both wrists are above the head together,
with a two-footed flight near it (both feet JACK_FLIGHT_M off the floor). The count is the number of such
peaks. A plain jump keeps the feet together and the arms low; overhead clapping and an arms-up stretch keep
the feet together on the floor; side steps spread the feet with the arms down and no flight.
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.eval.detection import Detection, absent, rounded
from t2lm_jax.eval.kinematics import (
    ANKLE, FPS, HEAD, L_WRIST, R_WRIST, Kinematics, find_peaks, hysteresis, runs,
)

FAMILY = "jumping_jacks"

JACK_SPREAD_M = 0.34            # ankles at least this far apart across the body at a jack's widest ...
JACK_PROMINENCE_M = 0.12        # ... coming together by at least this much before and after ...
JACK_MIN_GAP = 8                # ... at least this many frames after the previous jack ...
JACK_WRISTS_ABOVE_M = 0.04      # ... both wrists at least this far above the head (within JACK_WINDOW) ...
JACK_WINDOW = 4                 # ... frames around the widest point ...
JACK_FLIGHT_M = 0.02            # ... and a flight, both feet at least this high, ...
JACK_FLIGHT_FRAMES = 2          # ... for this many frames ...
JACK_FLIGHT_WINDOW = 12         # ... within this many frames of the widest point


def _flight_frames(kin: Kinematics) -> np.ndarray:
    """[T] both feet off the floor (a small flight)."""
    low_foot = kin.foot_height.min(axis=1)
    mask = np.zeros(kin.num_frames, bool)
    for a, b in runs(hysteresis(low_foot, JACK_FLIGHT_M, 0.7 * JACK_FLIGHT_M), JACK_FLIGHT_FRAMES):
        mask[a:b] = True
    return mask


def detect(kin: Kinematics) -> Detection:
    spread = np.abs(kin.body[:, ANKLE["left"], 0] - kin.body[:, ANKLE["right"], 0])
    wrists = np.minimum(kin.body[:, L_WRIST, 1], kin.body[:, R_WRIST, 1]) - kin.body[:, HEAD, 1]
    flying = _flight_frames(kin)
    peaks = [int(t) for t in find_peaks(spread, JACK_PROMINENCE_M, JACK_MIN_GAP) if spread[t] >= JACK_SPREAD_M]
    jacks, no_arms, no_flight = [], 0, 0
    for t in peaks:
        near = slice(max(t - JACK_WINDOW, 0), t + JACK_WINDOW + 1)
        around = slice(max(t - JACK_FLIGHT_WINDOW, 0), t + JACK_FLIGHT_WINDOW + 1)
        if wrists[near].max() < JACK_WRISTS_ABOVE_M:
            no_arms += 1
        elif not flying[around].any():
            no_flight += 1
        else:
            jacks.append(t)
    m = {"jacks": len(jacks), "wide_stances": len(peaks), "wide_without_arms_up": no_arms,
         "wide_without_flight": no_flight, "max_ankle_spread_m": rounded(spread.max(), 3),
         "min_ankle_spread_m": rounded(spread.min(), 3), "max_wrists_above_head_m": rounded(wrists.max(), 3),
         "flight_s": rounded(flying.sum() / FPS, 2)}
    if not jacks:
        return absent(FAMILY, f"no jumping jack: {len(peaks)} wide stance(s) (ankles up to {m['max_ankle_spread_m']} m "
                      f"apart, {JACK_SPREAD_M} m needed), {no_arms} without both wrists above the head (highest "
                      f"{m['max_wrists_above_head_m']} m), {no_flight} without a flight", m)
    m["cycle_s"] = rounded(np.mean(np.diff(jacks)) / FPS, 2) if len(jacks) > 1 else None
    return Detection(FAMILY, True, {"count": len(jacks)}, m,
                     f"{len(jacks)} jumping jack(s): ankles {m['max_ankle_spread_m']} m apart at the widest, wrists "
                     f"{m['max_wrists_above_head_m']} m above the head, {m['flight_s']} s in the air")
