"""throw: throwing with the left or right hand, overarm or underarm.

A throw is a fast forward whip of one wrist out of a wind-up: peaks of the wrist's forward speed relative to
its shoulder (body frame, m/s) of at least THROW_SPEED where, in the WINDUP_S before, the wrist was at least
WINDUP_BEHIND behind the shoulder (the arm drawn back: a punch starts from a guard in front of the chest and
never gets there), and in the RELEASE_FRAMES after, the wrist gets RELEASE_AHEAD ahead of the shoulder with the
arm extended to RELEASE_EXTENSION of its length and follows through up to at least FOLLOW_HEIGHT relative to
the shoulder (a running arm swing stays bent and low). Heights and reaches are taken along the trunk (the body
frame pitched with the pelvis-to-neck line), so that a throw made while leaning or sitting down reads the same.
One hand only: the other wrist moves forward at most OTHER_HAND_SHARE as fast within OTHER_HAND_FRAMES (a jump's
or a two-handed swing's arms move together; a running arm swing's other arm swings forward half a stride
later). The style is
the wrist's height at the fastest moment: at or above OVERARM_HEIGHT relative to the shoulder an overarm throw
(the hand passes over the shoulder), below it an underarm one (the hand sweeps past the hip).

The action (`detect_action`): these throws whatever the legs do (everything is relative to the shoulders in
the body frame), so it finds a throw made while walking or running. The single-family detector (`detect`):
throws with both feet planted (`detection.feet_planted`) and the pelvis in place.
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.eval.detection import Detection, absent, in_place, rounded
from t2lm_jax.eval.kinematics import FPS, OTHER, SIDES, Kinematics, find_peaks

FAMILY = "throw"

THROW_SPEED = 2.5               # peak forward wrist speed relative to the shoulder (m/s) ...
SPEED_PROMINENCE = 1.0          # ... a peak standing out by this much (m/s) ...
WINDUP_S = 1.25                 # ... after a wind-up within this many seconds before it ...
WINDUP_BEHIND = 0.12            # ... with the wrist at least this far behind the shoulder (m) ...
RELEASE_FRAMES = 8              # ... then within this many frames ...
RELEASE_AHEAD = 0.3             # ... the wrist this far ahead of the shoulder (m) ...
RELEASE_EXTENSION = 0.85        # ... the arm extended to this share of its length ...
FOLLOW_FRAMES = 12              # ... and within this many frames ...
FOLLOW_HEIGHT = -0.05           # ... the wrist up to at least this height relative to the shoulder (m)
OTHER_HAND_SHARE = 0.6          # the other wrist's forward speed at most this share of the throwing one's
OTHER_HAND_FRAMES = 8           # ... within this many frames of the peak (a running arm swing's other arm
                                # swings forward half a stride later)
OVERARM_HEIGHT = -0.12          # wrist height relative to the shoulder at the fastest moment: overarm above
THROW_GAP_S = 0.6               # two throws of one hand are at least this far apart (s)


def throws(kin: Kinematics) -> tuple[list[tuple[int, str, str]], dict]:
    """(frame, hand, style) of every throw, in time order, and the measurements behind them."""
    m: dict = {}
    found = []
    for side in SIDES:
        vector = kin.wrist_in_trunk(side)
        other = kin.wrist_in_trunk(OTHER[side])
        forward = np.concatenate([[0.0], np.diff(vector[:, 2]) * FPS])
        other_forward = np.concatenate([[0.0], np.diff(other[:, 2]) * FPS])
        extension = np.linalg.norm(vector, axis=-1) / max(kin.arm, 1e-6)
        m[f"{side}_max_forward_speed_mps"] = rounded(forward.max(), 2)
        events = []
        for t in find_peaks(forward, SPEED_PROMINENCE, int(THROW_GAP_S * FPS)):
            before = slice(max(t - int(WINDUP_S * FPS), 0), t + 1)
            release = slice(t, t + RELEASE_FRAMES + 1)
            follow = slice(t, t + FOLLOW_FRAMES + 1)
            nearby = slice(max(t - OTHER_HAND_FRAMES, 0), t + OTHER_HAND_FRAMES + 1)
            if (forward[t] >= THROW_SPEED and vector[before, 2].min() <= -WINDUP_BEHIND
                    and vector[release, 2].max() >= RELEASE_AHEAD and extension[release].max() >= RELEASE_EXTENSION
                    and vector[follow, 1].max() >= FOLLOW_HEIGHT
                    and other_forward[nearby].max() <= OTHER_HAND_SHARE * forward[t]):
                style = "overarm" if vector[t, 1] >= OVERARM_HEIGHT else "underarm"
                events.append((int(t), side, style))
                m.setdefault("release_height_m", []).append(rounded(vector[t, 1], 2))
                m.setdefault("release_speed_mps", []).append(rounded(forward[t], 2))
        m[f"{side}_throws"] = len(events)
        found += events
    found.sort()
    return found, m


def _result(found: list, m: dict) -> Detection:
    hands = [hand for _, hand, _ in found]
    hand = max(SIDES, key=hands.count)
    styles = [style for _, h, style in found if h == hand]
    style = max(("overarm", "underarm"), key=styles.count)
    count = hands.count(hand)
    return Detection(FAMILY, True, {"hand": hand, "style": style, "count": count}, m,
                     f"{count} {style} throw(s) with the {hand} hand: wrist up to {max(m['release_speed_mps'])} m/s "
                     f"forward, {m['release_height_m'][0]} m from shoulder height at the release")


def detect_action(kin: Kinematics) -> Detection:
    found, m = throws(kin)
    if not found:
        return absent(FAMILY, f"no throw: forward wrist speed up to {m['left_max_forward_speed_mps']} (left) / "
                      f"{m['right_max_forward_speed_mps']} (right) m/s, none out of a wind-up behind the shoulder "
                      f"into an extended release with one hand", m)
    return _result(found, m)


def detect(kin: Kinematics) -> Detection:
    found, m = throws(kin)
    if not in_place(kin, m) or not found:
        return absent(FAMILY, f"no throw standing in place: {len(found)} throw(s), feet up to "
                      f"{m['max_foot_height_m']} m, pelvis moved {m['moved_m']} m (forward wrist speed up to "
                      f"{m['left_max_forward_speed_mps']} / {m['right_max_forward_speed_mps']} m/s)", m)
    return _result(found, m)
