"""pick_up: picking something up from the floor with one hand or both.

Three things in order. (1) Reach: a wrist comes within PICK_WRIST_LOW_M of the floor. (2) Bent legs and a
pitched trunk at that moment: knees bent at least PICK_MIN_KNEE_DEG (a toe touch keeps them nearly straight)
and the trunk PICK_MIN_PITCH_DEG..PICK_MAX_PITCH_DEG forward (a toe touch folds past 80 deg). (3) Carry: later
that hand is held in front of the body at waist to chest height (PICK_HOLD_LOW_M..PICK_HOLD_HIGH_M from the
pelvis, PICK_HOLD_AHEAD_M ahead of it, the elbow bent PICK_HOLD_ELBOW_DEG) while standing upright, for
PICK_HOLD_FRAMES: the hand brings the object up (a toe touch, a squat or a bow ends with the arms hanging).
Both hands: both wrists reach the floor within PICK_TOGETHER_FRAMES of each other and both carry; a squat's
or a bow's hands stay higher than PICK_WRIST_LOW_M.
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.eval.detection import Detection, absent, rounded
from t2lm_jax.eval.kinematics import FPS, PELVIS, SIDES, WRIST, Kinematics, runs

FAMILY = "pick_up"

PICK_WRIST_LOW_M = 0.25         # a wrist this close to the floor: at the object ...
PICK_MIN_KNEE_DEG = 40.0        # ... the knees bent at least this much (mean of both) ...
PICK_MIN_PITCH_DEG = 30.0       # ... the trunk pitched forward this much ...
PICK_MAX_PITCH_DEG = 85.0       # ... but not folded over like a toe touch
PICK_TOGETHER_FRAMES = 6        # both hands: their lowest moments at most this many frames apart
PICK_HOLD_LOW_M = -0.1          # carrying: the wrist from this far below the pelvis ...
PICK_HOLD_HIGH_M = 0.45         # ... to this far above it (waist to chest) ...
PICK_HOLD_AHEAD_M = 0.15        # ... at least this far in front of the pelvis ...
PICK_HOLD_ELBOW_DEG = 40.0      # ... the elbow bent at least this much ...
PICK_HOLD_PITCH_DEG = 30.0      # ... standing upright (trunk pitch at most this) ...
PICK_HOLD_STAND = 0.9           # ... the pelvis at least this share of the standing height ...
PICK_HOLD_FRAMES = 6            # ... for at least this many frames after the reach


def detect(kin: Kinematics) -> Detection:
    pitch, _ = kin.trunk()
    knee = 0.5 * (kin.knee_flexion("left") + kin.knee_flexion("right"))
    upright = (pitch <= PICK_HOLD_PITCH_DEG) & (kin.pelvis_height >= PICK_HOLD_STAND * kin.standing_height)
    m: dict = {}
    picked = {}
    for side in SIDES:
        height = kin.body[:, WRIST[side], 1]
        low = int(np.argmin(height))
        relative = kin.body[:, WRIST[side]] - kin.body[:, PELVIS]
        holding = (upright & (relative[:, 1] >= PICK_HOLD_LOW_M) & (relative[:, 1] <= PICK_HOLD_HIGH_M)
                   & (relative[:, 2] >= PICK_HOLD_AHEAD_M) & (kin.elbow_flexion(side) >= PICK_HOLD_ELBOW_DEG))
        held = max([b - a for a, b in runs(holding[low:])], default=0)
        m.update({f"{side}_lowest_wrist_m": rounded(height[low], 3), f"{side}_knee_at_reach_deg": rounded(knee[low], 1),
                  f"{side}_pitch_at_reach_deg": rounded(pitch[low], 1), f"{side}_held_after_s": rounded(held / FPS, 2)})
        if (height[low] <= PICK_WRIST_LOW_M and knee[low] >= PICK_MIN_KNEE_DEG
                and PICK_MIN_PITCH_DEG <= pitch[low] <= PICK_MAX_PITCH_DEG and held >= PICK_HOLD_FRAMES):
            picked[side] = low
    if not picked:
        return absent(FAMILY, "nothing picked up: lowest wrists " + ", ".join(
            f"{s} {m[f'{s}_lowest_wrist_m']} m (knees {m[f'{s}_knee_at_reach_deg']} deg, trunk "
            f"{m[f'{s}_pitch_at_reach_deg']} deg, held in front {m[f'{s}_held_after_s']} s)" for s in SIDES)
            + f"; needed <= {PICK_WRIST_LOW_M} m with knees >= {PICK_MIN_KNEE_DEG:g} deg, trunk "
            f"{PICK_MIN_PITCH_DEG:g}..{PICK_MAX_PITCH_DEG:g} deg, then held {PICK_HOLD_FRAMES / FPS:.1f} s", m)
    if len(picked) == 2 and abs(picked["left"] - picked["right"]) <= PICK_TOGETHER_FRAMES:
        hand = "both"
    else:
        hand = min(picked, key=lambda s: m[f"{s}_lowest_wrist_m"])
    reach = "both hands" if hand == "both" else f"the {hand} hand"
    side = "left" if hand == "both" else hand
    return Detection(FAMILY, True, {"hand": hand}, m,
                     f"picks something up with {reach}: wrist {m[f'{side}_lowest_wrist_m']} m above the floor, knees "
                     f"{m[f'{side}_knee_at_reach_deg']} deg, trunk {m[f'{side}_pitch_at_reach_deg']} deg, then held in "
                     f"front {m[f'{side}_held_after_s']} s")
