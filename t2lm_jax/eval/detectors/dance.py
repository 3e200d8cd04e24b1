"""dance: a simple dance — step touches from side to side, or a spin on the spot with the arms out.

* step_touch: the pelvis sways from side to side in the body frame (its sideways travel, step by step in each
  frame's body frame, turns back at least SWAY_MIN_TURNS times with SWAY_MIN_M prominence: it goes one way
  and comes back at least once), both feet step (STEP_MIN steps each, `Kinematics.steps`), the arms take part
  (a wrist moves at least ARM_MOTION_M relative to its shoulder, the diagonal of the box its path spans in
  the body frame, or an arm is raised ARM_RAISED_DEG for ARM_RAISED_FRAMES), and the body does not travel
  away (the net displacement at most SWAY_MAX_NET_M) or turn around (facing change at most SWAY_MAX_TURN_DEG).
  Side steps and walking sideways go one way only (their sideways travel never turns back); kicks, hops and
  turns shift the pelvis by centimetres, not decimetres.
* spin: the facing turns at least SPIN_MIN_DEG within SPIN_MAX_S, on the spot (the pelvis's path during the
  spin at most SPIN_MAX_PATH_M: a dancer's spin may drift a little), the feet near the floor (at most
  SPIN_MAX_FOOT_M: not a spin kick or a cartwheel), with the arms out: while the facing turns faster than
  SPIN_TURNING_DPS, the median elevation of the two arms (their mean) is at least SPIN_ARMS_DEG. A turn in
  place keeps the arms down (it is the same turn otherwise: the turn detector fires on a spin, physically
  rightly); walking in a circle travels.

A dance is a whole-body action: `detect` is its only detector (no separate `detect_action`).
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.eval.detection import Detection, absent, rounded
from t2lm_jax.eval.kinematics import FPS, SHOULDER, SIDES, WRIST, Kinematics, find_peaks, runs

FAMILY = "dance"

SWAY_MIN_M = 0.15               # step_touch: the pelvis sways at least this far sideways ...
SWAY_MIN_TURNS = 1              # ... turning back at least this many times ...
STEP_MIN = 2                    # ... both feet stepping at least this many times ...
ARM_MOTION_M = 0.25             # ... a wrist moving this much relative to its shoulder ...
ARM_RAISED_DEG = 100.0          # ... (or an arm raised this high ...
ARM_RAISED_FRAMES = 8           # ... this long) ...
SWAY_MAX_NET_M = 0.6            # ... ending near where it started ...
SWAY_MAX_TURN_DEG = 60.0        # ... facing about the same way
SPIN_MIN_DEG = 300.0            # spin: the facing turns at least this much ...
SPIN_MAX_S = 4.0                # ... within this time ...
SPIN_MAX_PATH_M = 1.5           # ... the pelvis travelling at most this far meanwhile ...
SPIN_MAX_FOOT_M = 0.3           # ... the feet staying this close to the floor (a spin kick's foot flies) ...
SPIN_TURNING_DPS = 60.0         # ... and while it turns faster than this (degrees per second) ...
SPIN_ARMS_DEG = 45.0            # ... the arms are out: median elevation (mean of both arms) at least this


def lateral_travel(kin: Kinematics) -> np.ndarray:
    """[T] metres the pelvis has moved to the person's left since the first frame (each step in the body frame
    of that step)."""
    return np.concatenate([[0.0], np.cumsum(kin.velocity[:, 0]) / FPS])


def sway_turns(kin: Kinematics) -> int:
    """How often the pelvis's sideways travel turns back (peaks of it and of its negative, SWAY_MIN_M)."""
    lateral = lateral_travel(kin)
    return int(len(find_peaks(lateral, SWAY_MIN_M, 4)) + len(find_peaks(-lateral, SWAY_MIN_M, 4)))


def arm_motion(kin: Kinematics) -> float:
    """The most a wrist moves relative to its shoulder in the body frame: the diagonal of its path's box (m)."""
    return float(max(np.linalg.norm(np.ptp(kin.body[:, WRIST[s]] - kin.body[:, SHOULDER[s]], axis=0))
                     for s in SIDES))


def spin(kin: Kinematics) -> tuple[float, float, float, float]:
    """(degrees, path metres, arms degrees, foot metres) of the largest facing change within SPIN_MAX_S: how
    far it turns (signed, + left), how far the pelvis travels meanwhile, the arms' median elevation while
    turning faster than SPIN_TURNING_DPS (0 where it never does) and the highest a foot gets meanwhile."""
    facing = np.degrees(kin.facing)
    window = int(SPIN_MAX_S * FPS)
    best, span = 0.0, (0, 1)
    for start in range(kin.num_frames):
        segment = facing[start: start + window + 1] - facing[start]
        end = int(np.argmax(np.abs(segment)))
        if abs(segment[end]) > abs(best):
            best, span = float(segment[end]), (start, start + end + 1)
    a, b = span
    steps = np.linalg.norm(np.diff(kin.joints[a:b, 0, [0, 2]], axis=0), axis=-1)
    rate = np.abs(np.gradient(facing)) * FPS
    arms = 0.5 * (kin.arm_elevation("left") + kin.arm_elevation("right"))
    turning = (rate >= SPIN_TURNING_DPS) & (np.arange(kin.num_frames) >= a) & (np.arange(kin.num_frames) < b)
    arms_out = float(np.median(arms[turning])) if turning.any() else 0.0
    return best, float(steps.sum()), arms_out, float(kin.foot_height[a:b].max())


def detect(kin: Kinematics) -> Detection:
    turned, path, arms, foot = spin(kin)
    m = {"spin_deg": rounded(turned, 1), "spin_path_m": rounded(path, 2), "spin_arms_deg": rounded(arms, 1),
         "spin_foot_m": rounded(foot, 2)}
    if abs(turned) >= SPIN_MIN_DEG and path <= SPIN_MAX_PATH_M and foot <= SPIN_MAX_FOOT_M and arms >= SPIN_ARMS_DEG:
        return Detection(FAMILY, True, {"style": "spin"}, m,
                         f"spins {abs(m['spin_deg'])} deg on the spot (pelvis path {m['spin_path_m']} m) with the "
                         f"arms out ({m['spin_arms_deg']} deg)")
    raised = max(max((b - a for a, b in runs(kin.arm_elevation(s) >= ARM_RAISED_DEG)), default=0) for s in SIDES)
    m.update({"sway_turns": sway_turns(kin), "sway_range_m": rounded(np.ptp(lateral_travel(kin)), 2),
              "steps_left": len(kin.steps("left")), "steps_right": len(kin.steps("right")),
              "arm_motion_m": rounded(arm_motion(kin), 2), "arm_raised_s": rounded(raised / FPS, 2),
              "net_m": rounded(kin.travel()["net"], 2), "facing_change_deg": rounded(kin.facing_change(), 1)})
    arms_move = m["arm_motion_m"] >= ARM_MOTION_M or raised >= ARM_RAISED_FRAMES
    if (m["sway_turns"] >= SWAY_MIN_TURNS and min(m["steps_left"], m["steps_right"]) >= STEP_MIN and arms_move
            and m["net_m"] <= SWAY_MAX_NET_M and abs(m["facing_change_deg"]) <= SWAY_MAX_TURN_DEG):
        return Detection(FAMILY, True, {"style": "step_touch"}, m,
                         f"dances from side to side: the pelvis sways {m['sway_range_m']} m and turns back "
                         f"{m['sway_turns']} time(s), {m['steps_left']} / {m['steps_right']} steps, wrists moving "
                         f"{m['arm_motion_m']} m")
    return absent(FAMILY, f"no dance: sideways sway {m['sway_range_m']} m turning back {m['sway_turns']} time(s), "
                  f"steps {m['steps_left']} / {m['steps_right']}, wrists moving {m['arm_motion_m']} m (raised "
                  f"{m['arm_raised_s']} s), moved {m['net_m']} m, facing turned {m['facing_change_deg']} deg; largest "
                  f"turn {m['spin_deg']} deg within {SPIN_MAX_S:g} s with the arms at {m['spin_arms_deg']} deg", m)
