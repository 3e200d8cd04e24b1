"""kneel: kneeling on one knee or both.

A knee is on the floor where its joint is at most KNEE_DOWN_M above the floor while the pelvis is low
(below KNEEL_PELVIS_SHARE of the standing height), for at least KNEEL_MIN_FRAMES. Both knees down together
for that long is a kneel on both knees; otherwise the knee that is down names the leg. A squat, a seat or a
bow keeps the knees high (a deep squat's knees are ~0.45 m up), a lunge keeps the back knee off the floor.
"""

from __future__ import annotations

from t2lm_jax.eval.detection import Detection, absent, rounded, standing
from t2lm_jax.eval.kinematics import FPS, KNEE, PELVIS, SIDES, Kinematics, runs

FAMILY = "kneel"

KNEE_DOWN_M = 0.15              # a knee joint at most this high: on the floor ...
KNEEL_PELVIS_SHARE = 0.7        # ... the pelvis below this share of the standing height ...
KNEEL_MIN_FRAMES = 10           # ... for at least this many frames (both knees: together for as long)
EDGE_FRAMES = 3                 # standing in the first / last frames: knelt down / got back up


def detect(kin: Kinematics) -> Detection:
    pelvis_low = kin.pelvis_height <= KNEEL_PELVIS_SHARE * kin.standing_height
    down = {side: (kin.body[:, KNEE[side], 1] <= KNEE_DOWN_M) & pelvis_low for side in SIDES}
    longest = {side: max([b - a for a, b in runs(down[side])], default=0) for side in SIDES}
    together = max([b - a for a, b in runs(down["left"] & down["right"])], default=0)
    upright = standing(kin)
    m = {"lowest_left_knee_m": rounded(kin.body[:, KNEE["left"], 1].min(), 3),  # above the floor
         "lowest_right_knee_m": rounded(kin.body[:, KNEE["right"], 1].min(), 3),
         "lowest_pelvis_m": rounded(kin.body[:, PELVIS, 1].min(), 3),
         "left_knee_down_s": rounded(longest["left"] / FPS, 2), "right_knee_down_s": rounded(longest["right"] / FPS, 2),
         "both_knees_down_s": rounded(together / FPS, 2), "standing_at_start": bool(upright[:EDGE_FRAMES].any()),
         "standing_at_end": bool(upright[-EDGE_FRAMES:].any())}
    if max(longest.values()) < KNEEL_MIN_FRAMES:
        return absent(FAMILY, f"no knee on the floor (at most {KNEE_DOWN_M} m up with the pelvis low) for "
                      f"{KNEEL_MIN_FRAMES / FPS:.1f} s: knees down to {m['lowest_left_knee_m']} m (left) / "
                      f"{m['lowest_right_knee_m']} m (right), pelvis down to {m['lowest_pelvis_m']} m", m)
    if together >= KNEEL_MIN_FRAMES:
        return Detection(FAMILY, True, {"knees": "both"}, m,
                         f"kneels on both knees for {m['both_knees_down_s']} s, pelvis down to "
                         f"{m['lowest_pelvis_m']} m")
    leg = max(SIDES, key=lambda side: longest[side])
    return Detection(FAMILY, True, {"knees": "one", "leg": leg}, m,
                     f"kneels on the {leg} knee for {m[f'{leg}_knee_down_s']} s (knee {m[f'lowest_{leg}_knee_m']} m "
                     f"up), pelvis down to {m['lowest_pelvis_m']} m")
