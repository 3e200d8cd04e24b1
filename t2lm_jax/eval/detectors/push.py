"""push: pushing something away with both hands, or pulling it in.

Both hands work together at chest height: while both wrists are between CHEST_LOW and CHEST_HIGH relative to
their shoulders (along the trunk: the body frame pitched with the pelvis-to-neck line), their mean reach ahead
of the shoulders goes out and back. A stroke is a stretch of that reach between two turning points (peaks and
troughs of prominence TURN_M) that changes by at least STROKE_M, in which each hand's own reach changes by at
least PARALLEL_SHARE of the mean change the same way (both hands, in parallel: a punch or a throw moves one), each
elbow opens or closes by at least ELBOW_CHANGE_DEG (arms held straight out, as in a forward raise, do not), the
wrists stay within LEVEL_M of their height (an arm raised forward from the side sweeps up), move at most
MAX_WRIST_SPEED and take at least MIN_STROKE_FRAMES (pushing a load is slow; a punch, or the fists coming up into
a guard, is several times faster). These are measured over the moving part of the stroke, from MOVING_SPAN[0] to
MOVING_SPAN[1] of the way (holds, and the hands still arriving at chest height, left out).

The first stroke says which: hands going out from the chest is a push, hands coming in from arms' length a pull
(the hands come up to the chest before a push and reach out to grasp before a pull). The count is the number of
strokes that way. The action (`detect_action`) is this whatever the legs do; the single-family detector
(`detect`) also asks for both feet on the floor and the pelvis in place.
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.eval.detection import Detection, absent, in_place, rounded
from t2lm_jax.eval.kinematics import FPS, SIDES, WRIST, Kinematics, find_peaks, runs

FAMILY = "push"

CHEST_LOW = -0.38               # both wrists at chest height: at least this far below the shoulders (m) ...
CHEST_HIGH = 0.12               # ... and at most this far above
CHEST_MIN_FRAMES = 10           # ... for at least this many frames
STROKE_M = 0.2                  # a stroke changes the hands' mean reach ahead of the shoulders by this much (m)
TURN_M = 0.03                   # ... between turning points of that reach (peaks / troughs of this prominence)
MOVING_SPAN = (0.1, 0.9)        # ... measured over the part of it from 10 % to 90 % of the way:
PARALLEL_SHARE = 0.6            # each hand's reach changes by this share of the mean change, the same way
ELBOW_CHANGE_DEG = 30.0         # each elbow opens / closes by at least this much over a stroke
LEVEL_M = 0.28                  # the wrists' height changes by at most this much over a stroke (m)
MIN_STROKE_FRAMES = 6           # the moving part of a stroke lasts at least this many frames (0.3 s)
MAX_WRIST_SPEED = 2.2           # the wrists move at most this fast in a stroke (m/s)


def strokes(kin: Kinematics) -> tuple[list[tuple[int, int, str]], dict]:
    """(start, end, "out" / "in") of every two-handed stroke at chest height, in time order, and the
    measurements behind them."""
    hands = {side: kin.wrist_in_trunk(side) for side in SIDES}
    elbows = {side: kin.elbow_flexion(side) for side in SIDES}
    speed = {side: np.concatenate([[0.0], np.linalg.norm(np.diff(kin.body[:, WRIST[side]], axis=0), axis=-1) * FPS])
             for side in SIDES}
    heights = np.stack([hands[side][:, 1] for side in SIDES])
    at_chest = np.all((heights >= CHEST_LOW) & (heights <= CHEST_HIGH), axis=0)
    reach = 0.5 * (hands["left"][:, 2] + hands["right"][:, 2])
    m: dict = {"chest_height_s": rounded(at_chest.sum() / FPS, 2), "reach_range_m": rounded(np.ptp(reach), 3)}
    found = []
    rejected = []
    for a, b in runs(at_chest, CHEST_MIN_FRAMES):
        inner = reach[a:b]
        turns = sorted(set([0, b - a - 1] + list(find_peaks(inner, TURN_M)) + list(find_peaks(-inner, TURN_M))))
        segments = []  # (start, end) between turning points, consecutive ones the same way merged
        for s, e in zip(turns[:-1], turns[1:]):
            if segments and np.sign(inner[e] - inner[s]) == np.sign(inner[segments[-1][1]] - inner[segments[-1][0]]):
                segments[-1] = (segments[-1][0], e)
            else:
                segments.append((s, e))
        for s, e in segments:
            s, e = a + s, a + e
            change = reach[e] - reach[s]
            if abs(change) < STROKE_M:
                continue
            # The moving part: from where the reach has gone MOVING_SPAN[0] of the way to where it has gone
            # MOVING_SPAN[1] (holds and the hands arriving at chest height are left out).
            direction = np.sign(change)
            progress = direction * (reach[s: e + 1] - reach[s]) / abs(change)
            s, e = s + int(np.argmax(progress >= MOVING_SPAN[0])), s + int(np.argmax(progress >= MOVING_SPAN[1]))
            window = slice(s, e + 1)
            moved = abs(reach[e] - reach[s])
            parallel = all(direction * (hands[side][e, 2] - hands[side][s, 2]) >= PARALLEL_SHARE * moved
                           for side in SIDES)
            elbow = min(abs(elbows[side][e] - elbows[side][s]) for side in SIDES)
            level = float(np.ptp(heights[:, window], axis=1).max())
            fastest = max(float(speed[side][window].max()) for side in SIDES)
            if (parallel and elbow >= ELBOW_CHANGE_DEG and level <= LEVEL_M and fastest <= MAX_WRIST_SPEED
                    and e - s >= MIN_STROKE_FRAMES):
                found.append((s, e, "out" if change > 0 else "in"))
            else:
                rejected.append({"frames": [s, e], "reach_change_m": rounded(change, 2), "parallel": parallel,
                                 "elbow_change_deg": rounded(elbow, 1), "height_change_m": rounded(level, 2),
                                 "wrist_speed_mps": rounded(fastest, 2)})
    m["strokes"] = len(found)
    if rejected:
        m["rejected_strokes"] = rejected[:4]
    return found, m


def _result(found: list, m: dict) -> Detection:
    kind = "push" if found[0][2] == "out" else "pull"
    effort = "out" if kind == "push" else "in"
    count = sum(1 for _, _, way in found if way == effort)
    m["order"] = "".join("O" if way == "out" else "I" for _, _, way in found)
    noun = kind if count == 1 else {"push": "pushes", "pull": "pulls"}[kind]
    return Detection(FAMILY, True, {"kind": kind, "count": count}, m,
                     f"{count} {noun} with both hands at chest height (strokes {m['order']}: O out, I in)")


def detect_action(kin: Kinematics) -> Detection:
    found, m = strokes(kin)
    if not found:
        return absent(FAMILY, f"no two-handed push or pull: hands at chest height {m['chest_height_s']} s, their "
                      f"reach ahead of the shoulders ranging {m['reach_range_m']} m, no stroke out or in of "
                      f"{STROKE_M} m with both elbows working", m)
    return _result(found, m)


def detect(kin: Kinematics) -> Detection:
    found, m = strokes(kin)
    if not in_place(kin, m) or not found:
        return absent(FAMILY, f"no push or pull standing in place: {len(found)} stroke(s), feet up to "
                      f"{m['max_foot_height_m']} m, pelvis moved {m['moved_m']} m", m)
    return _result(found, m)
