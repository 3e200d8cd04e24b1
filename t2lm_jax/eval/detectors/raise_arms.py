"""raise_arms: raising one or both straight arms up, forward or sideways, and lowering them.

The action (`detect_action`): an arm raised ARM_RAISED from hanging with a straight elbow (ARM_STRAIGHT,
`detection.raised_straight`) for ARM_HELD_FRAMES, and straight all along: from where it leaves hanging
(ARM_HANGING) until it hangs again the elbow never bends beyond RAISE_MAX_ELBOW (a raise lifts and lowers a
straight arm; a push or a pull opens or closes the elbow while the hands travel forward from the chest or
back to it, a sports swing bends it as the hands wrap around the body). Its direction comes from the highest
raised frame (up beyond ARM_UP, else forward or sideways by where the wrist is); hands that clap (two or more
claps of `clap.detect_action`) or wave (`wave.detect_action`) are not raised arms, nor is an arm that follows
a squat's pelvis down and up (SQUAT_COUPLING: the squat's forward arms). Measured relative to the shoulders
in the body frame, so it holds whatever the legs and pelvis do.

The single-family detector (`detect`): the action while standing upright (`detection.upright`: pelvis near
standing height, trunk about vertical, feet planted), as it has always been judged.
"""

from __future__ import annotations

from typing import Optional

import numpy as np

from t2lm_jax.eval.detection import ARM_RAISED, ARM_STRAIGHT, Detection, absent, raised_straight, rounded, upright
from t2lm_jax.eval.detectors import clap, wave
from t2lm_jax.eval.detectors.squat import SQUAT_MIN_DROP
from t2lm_jax.eval.kinematics import FPS, SIDES, Kinematics, runs

FAMILY = "raise_arms"

ARM_HELD_FRAMES = 8             # a raised straight arm held at least this many frames
ARM_UP = 130.0                  # elevation of an arm raised up
# The action alone (`detect_action`) leaves out an arm whose elevation follows the pelvis down and up (Pearson
# correlation over the segment at least this, the pelvis dipping SQUAT_MIN_DROP): a squat's forward arms, its
# counterbalance, not a raise. `detect` needs no such rule: standing upright, the pelvis never dips that far.
SQUAT_COUPLING = 0.95
# A raised arm is straight all along: over its whole excursion (from the last frame it hung, elevation below
# ARM_HANGING, until it hangs again) the elbow stays within RAISE_MAX_ELBOW of straight. A raise swings the straight
# arm about the shoulder (the corpus's raises, also during a walk or a squat: elbows at most 18 deg; arms held out
# with soft elbows for balance: at most 33); a push drives the hands out from the chest and a pull draws them back
# to it, the elbow opening or closing 70-110 deg while the arm is up (at least 92 deg over the excursion), and a
# golf, tennis or baseball swing bends the elbows as the hands wrap around the body (at least 37 deg): their arms
# pass through straight and forward at chest height, and may even hold there briefly, but they are not raised.
ARM_HANGING = 35.0
RAISE_MAX_ELBOW = 35.0


def _straight_all_along(kin: Kinematics, side: str, held: list[tuple[int, int]], elevation: np.ndarray,
                        m: dict) -> list[tuple[int, int]]:
    """The held runs whose whole excursion (ARM_HANGING to ARM_HANGING) keeps the elbow within RAISE_MAX_ELBOW;
    adds the straightest excursion's elbow to `m`."""
    elbow = kin.elbow_flexion(side)
    up = elevation >= ARM_HANGING
    kept, bends = [], []
    for a, b in held:
        start, end = a, b
        while start > 0 and up[start - 1]:
            start -= 1
        while end < len(up) and up[end]:
            end += 1
        bend = float(elbow[start:end].max())
        bends.append(bend)
        if bend <= RAISE_MAX_ELBOW:
            kept.append((a, b))
    m[f"{side}_raise_elbow_deg"] = rounded(min(bends), 1)
    return kept


def _squat_coupling(kin: Kinematics, elevation: np.ndarray) -> Optional[float]:
    """Correlation of an arm's elevation with the pelvis drop, where the pelvis dips like a squat's."""
    drop = kin.standing_height - kin.pelvis_height
    if drop.max() < SQUAT_MIN_DROP or elevation.std() < 1e-6:
        return None
    return float(np.corrcoef(elevation, drop)[0, 1])


def _raises(kin: Kinematics, m: dict, alone: bool = False) -> dict:
    """side -> (raises, direction, highest elevation) of each arm raised (held straight, and straight all along:
    RAISE_MAX_ELBOW); adds the per-side numbers to `m`. alone (the action alone): not an arm that follows a
    squat's pelvis (SQUAT_COUPLING)."""
    raised = {}
    for side in SIDES:
        held = runs(raised_straight(kin, side), ARM_HELD_FRAMES)
        elevation = kin.arm_elevation(side)
        m[f"{side}_max_elevation_deg"] = rounded(elevation.max(), 1)
        if held:
            held = _straight_all_along(kin, side, held, elevation, m)
        if not held:
            continue
        if alone:
            coupling = _squat_coupling(kin, elevation)
            if coupling is not None:
                m[f"{side}_squat_coupling"] = rounded(coupling, 2)
                if coupling >= SQUAT_COUPLING:
                    continue
        inside = np.zeros(kin.num_frames, bool)
        for a, b in held:
            inside[a:b] = True
        peak = int(np.argmax(np.where(inside, elevation, -1.0)))
        vector = kin.wrist_from_shoulder(side)[peak]
        if elevation[peak] >= ARM_UP:
            direction = "up"
        elif vector[2] >= vector[0]:
            direction = "forward"
        else:
            direction = "sideways"
        raised[side] = (len(held), direction, float(elevation[peak]))
        m[f"{side}_raises"] = len(held)
        m[f"{side}_wrist_out_up_forward_m"] = [rounded(v, 2) for v in vector]
    return raised


def _bent(m: dict) -> str:
    """The absent summary's note on arms held straight that bent on the way up or down (RAISE_MAX_ELBOW)."""
    bent = [f"{side} {m[f'{side}_raise_elbow_deg']:g}" for side in SIDES
            if m.get(f"{side}_raise_elbow_deg", 0.0) > RAISE_MAX_ELBOW]
    if not bent:
        return ""
    return (f"; arm(s) held straight but bent on the way up or down (elbow {', '.join(bent)} deg > "
            f"{RAISE_MAX_ELBOW:g}: a push, pull or swing)")


def _hands_busy(kin: Kinematics, m: dict) -> bool:
    """Clapping or waving hands (the actions, whatever the legs do); adds both to `m`."""
    claps = clap.detect_action(kin).measurements["claps"]
    waving = wave.detect_action(kin).present
    m.update({"claps": claps, "waving": waving})
    return claps >= 2 or waving


def _raised_arms(raised: dict, m: dict) -> Detection:
    arms = "both" if len(raised) == 2 else next(iter(raised))
    count = max(c for c, _, _ in raised.values())
    direction = max(raised.values(), key=lambda r: r[2])[1]
    return Detection(FAMILY, True, {"arms": arms, "direction": direction, "count": count}, m,
                     f"raises {arms} arm(s) {direction} {count} time(s): elevation left "
                     f"{m['left_max_elevation_deg']} / right {m['right_max_elevation_deg']} deg")


def detect_action(kin: Kinematics) -> Detection:
    """The raised arms alone, whatever the legs and pelvis do."""
    m: dict = {}
    raised = _raises(kin, m, alone=True)
    busy = _hands_busy(kin, m)
    if not raised or busy:
        coupled = [s for s in SIDES if m.get(f"{s}_squat_coupling", 0.0) >= SQUAT_COUPLING]
        return absent(FAMILY, f"no arm raised >= {ARM_RAISED:g} deg (elbow <= {ARM_STRAIGHT:g} deg) for "
                      f"{ARM_HELD_FRAMES / FPS:.1f} s (elevation left {m['left_max_elevation_deg']} / right "
                      f"{m['right_max_elevation_deg']} deg; {m['claps']} claps, waving {m['waving']}"
                      + (f"; {' and '.join(coupled)} arm(s) following the squat's pelvis" if coupled else "")
                      + _bent(m) + ")", m)
    return _raised_arms(raised, m)


def detect(kin: Kinematics) -> Detection:
    """The single-family detector: raised arms while standing upright."""
    is_upright, m = upright(kin)
    raised = _raises(kin, m)
    busy = _hands_busy(kin, m)
    if not raised or not is_upright or busy:
        return absent(FAMILY, f"no arm raised >= {ARM_RAISED:g} deg (elbow <= {ARM_STRAIGHT:g} deg) for "
                      f"{ARM_HELD_FRAMES / FPS:.1f} s while standing upright (elevation left "
                      f"{m['left_max_elevation_deg']} / right {m['right_max_elevation_deg']} deg; pelvis down "
                      f"{m['max_pelvis_drop_m']} m, trunk pitch {m['max_trunk_pitch_deg']} / lean "
                      f"{m['max_trunk_lean_deg']} deg, feet up to {m['max_foot_height_m']} m; {m['claps']} claps, "
                      f"waving {m['waving']}{_bent(m)})", m)
    return _raised_arms(raised, m)
