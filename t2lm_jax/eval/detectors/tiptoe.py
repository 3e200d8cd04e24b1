"""tiptoe: walking forward on tiptoe, or rising onto the toes in place (calf raises).

Heels are the ankle joints, toes the foot joints. A foot is "on its toes" when its toe joint is on the
floor (TOE_DOWN_M) and its ankle is HEEL_UP_M above where a flat foot holds it, "flat" when the toe is
down and the ankle within FLAT_M of that height. A flat foot's ankle height is FLAT_ANKLE_RATIO of the
foot's length (ankle to toe joint; HumanML3D's skeleton as the corpus builds it), so the measure does not
depend on the floor estimate of the ankle.

walk: for at least TIPTOE_WALK_MIN_S and TIPTOE_WALK_SHARE of the segment no foot stands flat while one is
on its toes (a normal walk puts a flat foot down every step, a run flies between its steps), the pelvis
travels TIPTOE_MIN_TRAVEL_M forward and no faster than a walk. rise: in place (the pelvis and the toes stay
where they are, no flight), both feet on their toes at once, counted as the peaks of the mean heel rise
(RISE_PROMINENCE_M) where both feet are on their toes.
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.eval.detection import WALK_RUN_SPEED, Detection, absent, flights, rounded
from t2lm_jax.eval.kinematics import ANKLE, FOOT, FPS, SIDES, Kinematics, find_peaks, runs

FAMILY = "tiptoe"

TOE_DOWN_M = 0.03               # the toe joint at most this high: on the floor
FLAT_ANKLE_RATIO = 0.447        # a flat foot's ankle height / its ankle-to-toe length
HEEL_UP_M = 0.022               # the heel raised: the ankle at least this above its flat height ...
FLAT_M = 0.012                  # ... flat: at most this above it
GAP_FRAMES = 2                  # a break of at most this many frames does not end a run on the toes
TIPTOE_WALK_MIN_S = 1.5         # walk: on the toes, no foot flat, at least this long ...
TIPTOE_WALK_SHARE = 0.45        # ... and this share of the segment ...
TIPTOE_MIN_TRAVEL_M = 0.3       # ... travelling at least this far forward
RISE_MAX_MOVE_M = 0.2           # rise: the pelvis stays within this of where it was (m) ...
RISE_FEET_MOVE_M = 0.04         # ... the toes within this of where they stand (no steps, no jumping jacks) ...
RISE_PROMINENCE_M = 0.02        # ... the heels rise by this much (prominence of the mean heel rise) ...
RISE_MIN_FRAMES = 3             # ... with both feet on their toes for at least this many frames around the peak


def heel_rise(kin: Kinematics) -> np.ndarray:
    """[T, 2] (left, right) how far each ankle is above its toe joint beyond a flat foot's height (m)."""
    out = []
    for side in SIDES:
        length = float(np.median(np.linalg.norm(kin.joints[:, ANKLE[side]] - kin.joints[:, FOOT[side]], axis=-1)))
        out.append(kin.body[:, ANKLE[side], 1] - kin.body[:, FOOT[side], 1] - FLAT_ANKLE_RATIO * length)
    return np.stack(out, -1)


def horizontal_travel(kin: Kinematics, joint: int) -> float:
    """How far (m) a joint gets from its median horizontal position over the segment."""
    xz = kin.joints[:, joint, [0, 2]]
    return float(np.linalg.norm(xz - np.median(xz, axis=0), axis=-1).max())


def foot_states(kin: Kinematics) -> tuple[np.ndarray, np.ndarray]:
    """([T, 2] on the toes, [T, 2] flat) per foot."""
    toe_down = np.stack([kin.body[:, FOOT[side], 1] <= TOE_DOWN_M for side in SIDES], -1)
    rise = heel_rise(kin)
    return toe_down & (rise >= HEEL_UP_M), toe_down & (rise <= FLAT_M)


def _closed(mask: np.ndarray, gap: int) -> np.ndarray:
    """`mask` with False runs of at most `gap` frames between True frames filled."""
    out = mask.copy()
    for a, b in runs(~mask):
        if b - a <= gap and a > 0 and b < len(mask):
            out[a:b] = True
    return out


def detect(kin: Kinematics) -> Detection:
    toes, flat = foot_states(kin)
    rise = heel_rise(kin)
    travel = kin.travel()
    tiptoe = _closed(toes.any(axis=1) & ~flat.any(axis=1), GAP_FRAMES)
    longest = max((b - a for a, b in runs(tiptoe)), default=0)
    net = float(np.linalg.norm(kin.joints[:, 0, [0, 2]] - kin.joints[:, 0, [0, 2]].mean(axis=0), axis=-1).max())
    toes_moved = max(horizontal_travel(kin, FOOT[side]) for side in SIDES)
    m = {"on_toes_s": rounded(longest / FPS, 2), "on_toes_share": rounded(longest / kin.num_frames, 2),
         "forward_m": rounded(travel["forward"], 2), "cruise_speed_mps": rounded(kin.cruise_speed(), 2),
         "max_heel_rise_m": rounded(rise.max(), 3), "flights": len(flights(kin)), "pelvis_moved_m": rounded(net, 2),
         "toes_moved_m": rounded(toes_moved, 3)}
    walking = (longest >= TIPTOE_WALK_MIN_S * FPS and longest >= TIPTOE_WALK_SHARE * kin.num_frames
               and travel["forward"] >= TIPTOE_MIN_TRAVEL_M and kin.cruise_speed() < WALK_RUN_SPEED
               and not m["flights"])
    if walking:
        return Detection(FAMILY, True, {"kind": "walk"}, m,
                         f"walks {m['forward_m']} m forward on tiptoe: {m['on_toes_s']} s on the toes with no foot "
                         f"flat ({m['on_toes_share']:.0%} of the segment)")
    both = toes.all(axis=1)
    mean_rise = rise.mean(axis=1)
    peaks = [int(t) for t in find_peaks(mean_rise, RISE_PROMINENCE_M, 4)
             if both[max(t - RISE_MIN_FRAMES // 2, 0): t + RISE_MIN_FRAMES // 2 + 1].all()]
    m["rises"] = len(peaks)
    if not peaks or net > RISE_MAX_MOVE_M or toes_moved > RISE_FEET_MOVE_M or m["flights"]:
        return absent(FAMILY, f"no tiptoe: {m['on_toes_s']} s on the toes without a flat foot "
                      f"({m['on_toes_share']:.0%}), {m['forward_m']} m forward; {len(peaks)} rise(s) onto both toes "
                      f"(heels up to {m['max_heel_rise_m']} m), pelvis moved {m['pelvis_moved_m']} m, toes "
                      f"{m['toes_moved_m']} m, "
                      f"{m['flights']} flight(s)", m)
    return Detection(FAMILY, True, {"kind": "rise", "count": len(peaks)}, m,
                     f"rises onto the toes {len(peaks)} time(s) in place, heels up to {m['max_heel_rise_m']} m")

