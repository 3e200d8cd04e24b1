"""wave: waving a raised hand (or both) side to side.

The action (`detect_action`): a wrist WAVE_RAISED above its shoulder with the elbow bent (WAVE_MIN_ELBOW)
for WAVE_MIN_FRAMES, the wrist swinging sideways in the body frame (oscillations of WAVE_OSCILLATION
prominence) during its longest raise, and the hands never meeting (hands that meet clap). Everything is
measured relative to the shoulders in the body frame, so it holds whatever the legs and pelvis do.

The single-family detector (`detect`) asks for no context beyond the action: a wave has always been judged
by the arms alone (walking, squatting or sitting do not raise a wrist above the shoulder with a bent elbow,
let alone swing it).
"""

from __future__ import annotations

from t2lm_jax.eval.detection import Detection, absent, hands_distance, rounded
from t2lm_jax.eval.kinematics import FPS, SHOULDER, SIDES, WRIST, Kinematics, count_peaks, runs

FAMILY = "wave"

WAVE_RAISED = 0.06              # wrist above the shoulder (m) ...
WAVE_MIN_FRAMES = 8             # ... for at least this many frames ...
WAVE_MIN_ELBOW = 25.0           # ... with the elbow bent (degrees) ...
WAVE_OSCILLATION = 0.025        # ... swinging sideways (prominence of the outward wrist position, m) ...
WAVE_HANDS_APART = 0.3          # ... and the hands never meeting (m; hands that meet clap)


def detect_action(kin: Kinematics) -> Detection:
    """The wave alone, whatever the rest of the body does."""
    m: dict = {"min_hands_distance_m": rounded(hands_distance(kin).min(), 3)}
    waving = {}
    for side in SIDES:
        above = kin.body[:, WRIST[side], 1] - kin.body[:, SHOULDER[side], 1]
        elbow = kin.elbow_flexion(side)
        raised = runs((above >= WAVE_RAISED) & (elbow >= WAVE_MIN_ELBOW), WAVE_MIN_FRAMES)
        m[f"{side}_wrist_above_shoulder_m"] = rounded(above.max(), 3)
        m[f"{side}_oscillations"] = 0
        if not raised:
            continue
        a, b = max(raised, key=lambda r: r[1] - r[0])
        lateral = kin.wrist_from_shoulder(side)[a:b, 0]
        oscillations = count_peaks(lateral, WAVE_OSCILLATION, 4)
        m[f"{side}_oscillations"] = oscillations
        m[f"{side}_raised_s"] = rounded((b - a) / FPS, 2)
        if oscillations >= 1:
            waving[side] = oscillations
    if not waving or m["min_hands_distance_m"] < WAVE_HANDS_APART:
        return absent(FAMILY, f"no waving hand: wrists up to {m['left_wrist_above_shoulder_m']} m (left) / "
                      f"{m['right_wrist_above_shoulder_m']} m (right) above the shoulders, sideways oscillations "
                      f"{m['left_oscillations']} / {m['right_oscillations']}, hands as close as "
                      f"{m['min_hands_distance_m']} m", m)
    hand = "both" if len(waving) == 2 else next(iter(waving))
    count = max(waving.values())
    parts = ", ".join(f"{s} wrist {m[f'{s}_wrist_above_shoulder_m']} m above the shoulder, {m[f'{s}_oscillations']} "
                      f"oscillations" for s in SIDES)
    return Detection(FAMILY, True, {"hand": hand, "count": count}, m, f"waves with {hand} hand(s): {parts}")


def detect(kin: Kinematics) -> Detection:
    """The single-family detector: the action; a wave needs no context (see the module docstring)."""
    return detect_action(kin)
