"""punch: punches with the left or right fist, or alternating.

Strikes: peaks of the wrist's reach ahead of its shoulder (body frame) where the arm is extended
PUNCH_EXTENSION at about shoulder height, reached fast (PUNCH_SPEED) and not held (PUNCH_MAX_HOLD; a held
straight arm is a raise), the wrist driven forward rather than lifted, and the fist coming out of a guard in
front of the body: over the PUNCH_GUARD_FRAMES before the peak the wrist never goes behind the shoulder
(PUNCH_GUARD_AHEAD). A throw reaches the same straight arm ahead of the shoulder just after its release, but
winds up with the wrist behind the shoulder (overarm: cocked behind the head; underarm: swung back past the
hip), and a sports swing takes the hands back behind the shoulder before sweeping them through.

The action (`detect_action`): strikes into which the elbow straightens (PUNCH_EXTEND_DEG), whatever the legs
and pelvis do (everything is measured relative to the shoulders in the body frame); the elbow rule keeps a
sprint's or a jump's arm swing out. The single-family detector (`detect`): strikes with both feet planted
(`detection.feet_planted`: punching while standing), exactly as it has always been judged; the planted
feet rule out running and jumping arms there.
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.eval.detection import FEET_PLANTED, Detection, absent, feet_planted, rounded
from t2lm_jax.eval.kinematics import FPS, SIDES, WRIST, Kinematics, find_peaks

FAMILY = "punch"

PUNCH_FORWARD = 0.75            # wrist ahead of the shoulder by this share of the arm length ...
PUNCH_EXTENSION = 0.85          # ... the arm extended to this share of its length ...
PUNCH_HEIGHT = 0.2              # ... the wrist within this of shoulder height (m) ...
PUNCH_SPEED = 1.0               # ... reached fast (peak wrist speed in the 6 frames before, m/s) ...
PUNCH_MAX_HOLD = 8              # ... and not held (frames near the peak; a held straight arm is a raise) ...
# ... and the fist comes from a guard in front of the chest: over the PUNCH_GUARD_FRAMES frames (0.5 s) before the
# peak the wrist stays at least PUNCH_GUARD_AHEAD arm lengths ahead of the shoulder (0: never behind the shoulder's
# frontal plane). A punch is driven out of the guard (wrist 0.35-0.55 arm lengths ahead of the shoulder in the
# corpus) and returns to it; a throw is wound up with the wrist behind the shoulder (overarm: cocked behind the
# head, underarm: swung back past the hip; -0.3 to -0.8 arm lengths) and a bat's swing starts from the hands
# behind the rear shoulder (-0.25), so their straight arm ahead of the shoulder after the release is no punch.
PUNCH_GUARD_AHEAD = 0.0
PUNCH_GUARD_FRAMES = 10
# The action alone (`detect_action`) also asks the elbow to straighten into the strike: by at least this many
# degrees over the PUNCH_EXTEND_FRAMES frames before the peak (a fist driven out of its guard). A sprint's or a
# jump's arm swing meets the criteria above with a nearly constant elbow; `detect` rules them out by the
# planted feet instead, as it always has.
PUNCH_EXTEND_DEG = 35.0
PUNCH_EXTEND_FRAMES = 8


def _strikes(kin: Kinematics, m: dict, extending: bool = False) -> list[tuple[int, str]]:
    """(frame, side) of every punch, in time order; adds each side's punches and reach to `m`, and how many
    straight-arm strikes came from behind the shoulder ("wound_up": not from a guard, PUNCH_GUARD_AHEAD).
    extending: only strikes into which the elbow straightens PUNCH_EXTEND_DEG (the action alone)."""
    strikes = []
    m["wound_up"] = 0
    for side in SIDES:
        elbow = kin.elbow_flexion(side) if extending else None
        vector = kin.wrist_from_shoulder(side)
        ahead = vector[:, 2] / max(kin.arm, 1e-6)
        extension = np.linalg.norm(vector, axis=-1) / max(kin.arm, 1e-6)
        speed = np.linalg.norm(np.diff(kin.body[:, WRIST[side]], axis=0), axis=-1) * FPS
        hits = []
        for t in find_peaks(ahead, 0.2, 3):
            before = speed[max(t - 6, 0): max(t, 1)].max()
            held = int(np.sum(ahead[max(t - 10, 0): t + 11] >= ahead[t] - 0.1))
            moved = vector[t] - vector[max(t - 4, 0)]  # a punch drives the wrist forward, a raise lifts it
            guard = ahead[max(t - PUNCH_GUARD_FRAMES, 0): t + 1].min()  # where the fist comes from
            if (ahead[t] >= PUNCH_FORWARD and extension[t] >= PUNCH_EXTENSION and abs(vector[t, 1]) <= PUNCH_HEIGHT
                    and before >= PUNCH_SPEED and held <= PUNCH_MAX_HOLD and moved[2] >= abs(moved[1])):
                if guard < PUNCH_GUARD_AHEAD:  # wound up from behind the shoulder: a throw or a swing
                    m["wound_up"] += 1
                    continue
                if extending and elbow[max(t - PUNCH_EXTEND_FRAMES, 0): t + 1].max() - elbow[t] < PUNCH_EXTEND_DEG:
                    continue
                hits.append(int(t))
        m[f"{side}_punches"] = len(hits)
        m[f"{side}_max_reach"] = rounded(ahead.max(), 2)
        strikes += [(t, side) for t in hits]
    return sorted(strikes)


def _wound_up(m: dict) -> str:
    """The absent summary's note on straight-arm strikes that came from behind the shoulder."""
    if not m["wound_up"]:
        return ""
    return (f"; {m['wound_up']} straight-arm strike(s) wound up from behind the shoulder (a throw or a swing, not "
            f"from a guard)")


def _punches(strikes: list[tuple[int, str]], m: dict) -> Detection:
    sides = [s for _, s in strikes]
    hand = sides[0] if len(set(sides)) == 1 else "alternate"
    m["order"] = "".join(s[0].upper() for s in sides)
    return Detection(FAMILY, True, {"hand": hand, "count": len(strikes)}, m,
                     f"{len(strikes)} punch(es) ({m['order']}), wrists up to {m['left_max_reach']} (left) / "
                     f"{m['right_max_reach']} (right) arm lengths ahead of the shoulders")


def detect_action(kin: Kinematics) -> Detection:
    """The punches alone, whatever the legs and pelvis do."""
    m: dict = {}
    strikes = _strikes(kin, m, extending=True)
    if not strikes:
        return absent(FAMILY, f"no punch: wrists up to {m['left_max_reach']} (left) / {m['right_max_reach']} "
                      f"(right) arm lengths ahead of the shoulders (a strike straightens the elbow "
                      f"{PUNCH_EXTEND_DEG:g} deg){_wound_up(m)}", m)
    return _punches(strikes, m)


def detect(kin: Kinematics) -> Detection:
    """The single-family detector: the punches with both feet planted."""
    m: dict = {"max_foot_height_m": rounded(feet_planted(kin), 3)}
    strikes = _strikes(kin, m)
    if not strikes or m["max_foot_height_m"] > FEET_PLANTED:
        return absent(FAMILY, f"no punch: wrists up to {m['left_max_reach']} (left) / {m['right_max_reach']} "
                      f"(right) arm lengths ahead of the shoulders, feet up to {m['max_foot_height_m']} m"
                      f"{_wound_up(m)}", m)
    return _punches(strikes, m)
