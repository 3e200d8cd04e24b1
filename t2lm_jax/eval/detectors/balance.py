"""balance: standing on one leg, the other foot held off the floor.

A foot is held when it is at least BALANCE_LIFT_M off the floor and keeps still relative to the pelvis
(speed under BALANCE_HELD_SPEED: a kicking foot is thrown fast); the family needs such a hold of at least
BALANCE_MIN_S during which the other foot stays on the floor (no flight: a hop leaves it), the pelvis does not
bounce (no peak of BALANCE_BOUNCE_M prominence, height within BALANCE_HEIGHT_RANGE_M) and stays in place
(BALANCE_MAX_MOVE_M). `foot` is the foot stood ON (the one on the floor); `arms` is "out" where both arms
are held out at least BALANCE_ARMS_OUT_DEG from hanging for most of the hold, "down" otherwise.
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.eval.detection import Detection, absent, rounded
from t2lm_jax.eval.kinematics import ANKLE, FPS, OTHER, PELVIS, SIDES, Kinematics, count_peaks, runs, smooth

FAMILY = "balance"

BALANCE_LIFT_M = 0.07           # the free foot at least this high (m) ...
BALANCE_HELD_SPEED = 0.35       # ... moving less than this relative to the pelvis (m/s) ...
BALANCE_MIN_S = 1.5             # ... for at least this long
BALANCE_SUPPORT_DOWN_M = 0.03   # the stance foot stays this close to the floor during the hold
BALANCE_BOUNCE_M = 0.012        # no pelvis bounce of this prominence (a hop) ...
BALANCE_HEIGHT_RANGE_M = 0.04   # ... the pelvis height within this range ...
BALANCE_MAX_MOVE_M = 0.15       # ... and the pelvis within this of its mean position (m) during the hold
BALANCE_ARMS_OUT_DEG = 40.0     # arms out: elevation at least this (degrees) ...
BALANCE_ARMS_SHARE = 0.5        # ... for this share of the hold, both arms


def held_runs(kin: Kinematics) -> list[tuple[str, int, int]]:
    """(free side, start, end) of every run of a foot held up and still for BALANCE_MIN_S."""
    out = []
    for index, side in enumerate(SIDES):
        relative = kin.body[:, ANKLE[side]]
        speed = np.linalg.norm(np.diff(relative, axis=0), axis=-1) * FPS
        speed = smooth(np.concatenate([speed[:1], speed]), 1.0)
        held = (kin.foot_height[:, index] >= BALANCE_LIFT_M) & (speed < BALANCE_HELD_SPEED)
        out += [(side, a, b) for a, b in runs(held, int(round(BALANCE_MIN_S * FPS)))]
    return out


def detect(kin: Kinematics) -> Detection:
    m: dict = {}
    best = None
    for free, a, b in held_runs(kin):
        support = OTHER[free]
        pelvis = kin.joints[a:b, PELVIS, [0, 2]]
        candidate = {
            "free": free, "start": a, "end": b,
            "support_height": float(kin.foot_height[a:b, SIDES.index(support)].max()),
            "bounces": count_peaks(kin.pelvis_height[a:b], BALANCE_BOUNCE_M, 4),
            "height_range": float(np.ptp(kin.pelvis_height[a:b])),
            "moved": float(np.linalg.norm(pelvis - pelvis.mean(axis=0), axis=-1).max()),
        }
        if best is None or b - a > best["end"] - best["start"]:
            best = candidate
    if best is None:
        return absent(FAMILY, f"no foot held {BALANCE_LIFT_M} m off the floor and still for {BALANCE_MIN_S} s "
                      f"(feet up to {rounded(kin.foot_height[:, 0].max(), 3)} m left / "
                      f"{rounded(kin.foot_height[:, 1].max(), 3)} m right)", m)
    a, b, free = best["start"], best["end"], best["free"]
    support = OTHER[free]
    m.update({"held_foot": free, "held_s": rounded((b - a) / FPS, 2),
              "support_foot_height_m": rounded(best["support_height"], 3), "pelvis_bounces": best["bounces"],
              "pelvis_height_range_m": rounded(best["height_range"], 3), "pelvis_moved_m": rounded(best["moved"], 3)})
    if (best["support_height"] > BALANCE_SUPPORT_DOWN_M or best["bounces"]
            or best["height_range"] > BALANCE_HEIGHT_RANGE_M or best["moved"] > BALANCE_MAX_MOVE_M):
        return absent(FAMILY, f"the {free} foot is held up {m['held_s']} s, but the {support} foot rises "
                      f"{m['support_foot_height_m']} m, the pelvis bounces {m['pelvis_bounces']} time(s) (height range "
                      f"{m['pelvis_height_range_m']} m) and moves {m['pelvis_moved_m']} m: not a balance on one leg", m)
    out = [float(np.mean(kin.arm_elevation(side)[a:b] >= BALANCE_ARMS_OUT_DEG)) for side in SIDES]
    m["arms_out_share"] = rounded(min(out), 2)
    arms = "out" if min(out) >= BALANCE_ARMS_SHARE else "down"
    return Detection(FAMILY, True, {"foot": support, "arms": arms}, m,
                     f"balances on the {support} foot for {m['held_s']} s ({free} foot held up), arms {arms}")
