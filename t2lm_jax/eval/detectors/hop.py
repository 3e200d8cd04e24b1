"""hop: hopping on one foot, in place or forward.

One foot held up (`Kinematics.held_foot`: HOP_HELD_HEIGHT for HOP_HELD_FRAMES) while the pelvis bounces; the
held foot stays under or behind the hip (a foot out in front kicks). The family's `foot` is the supporting
foot, the one hopped on.
"""

from __future__ import annotations

from t2lm_jax.eval.detection import Detection, absent, rounded
from t2lm_jax.eval.kinematics import FPS, HOP_HELD_FRAMES, HOP_HELD_HEIGHT, OTHER, Kinematics, count_peaks

FAMILY = "hop"

HOP_BOUNCE = 0.012              # pelvis bounce prominence (m)
HOP_FORWARD_M = 0.3
HOP_MAX_AHEAD = 0.2             # the held foot stays under / behind the hip (m; a foot out in front kicks)


def detect(kin: Kinematics) -> Detection:
    m: dict = {}
    best = None
    for free, a, b in kin.held_foot():
        bounces = count_peaks(kin.pelvis_height[a:b], HOP_BOUNCE, 4)
        ahead = float(kin.leg_from_hip(free)[a:b, 2].max())
        candidate = (bounces, b - a, free, ahead)
        if best is None or candidate[:2] > best[:2]:
            best = candidate
    if best is None:
        return absent(FAMILY, f"no foot held {HOP_HELD_HEIGHT} m off the floor for {HOP_HELD_FRAMES / FPS:.1f} s", m)
    bounces, frames, free, ahead = best
    support = OTHER[free]
    forward = kin.travel()["forward"]
    m.update({"held_foot": free, "held_s": rounded(frames / FPS, 2), "pelvis_bounces": bounces,
              "held_ankle_ahead_of_hip_m": rounded(ahead, 2), "forward_m": rounded(forward, 2)})
    if bounces < 1 or ahead > HOP_MAX_AHEAD:
        return absent(FAMILY, f"the {free} foot is held up {m['held_s']} s but the pelvis bounces {bounces} times "
                      f"(ankle {m['held_ankle_ahead_of_hip_m']} m ahead of the hip)", m)
    direction = "forward" if forward >= HOP_FORWARD_M else "in_place"
    return Detection(FAMILY, True, {"foot": support, "count": bounces, "direction": direction}, m,
                     f"hops on the {support} foot ({free} foot held up {m['held_s']} s): {bounces} pelvis bounces, "
                     f"{m['forward_m']} m forward")
