"""nod: nodding yes (the head pitches forward and back) or shaking the head no (it turns side to side).

The head's pitch and turn are read as in `t2lm_jax.eval.detectors.look_around.head_angles`: the head joint
relative to the neck in the frame of the upper trunk, so that a bow, a trunk lean or the trunk's twist in a
punch or in walking is not a nod or a shake (the neck alone moves the head in both).

The action (`detect_action`):
* nods: peaks of the head's pitch against the trunk with at least NOD_PROMINENCE_DEG prominence (forward and
  back again), at least NOD_MIN_FRAMES apart, following each other within NOD_MAX_GAP_S; at least
  NOD_MIN_COUNT in a row (a single dip of the head goes with bows and squats). At each such peak the head
  must also pitch forward in the world (the neck->head bone in the body frame: at least NOD_WORLD_RISE_DEG
  above its lowest within NOD_WORLD_WINDOW frames): a jump's crouch tips the trunk forward while the neck
  bends back to keep the eyes level, so its peaks of pitch against the trunk are where the head is level
  again, not forward. The count is the run's length.
* shakes: turning points of the neck's turn (peaks of the turn to the left and to the right, each with at
  least SHAKE_PROMINENCE_DEG prominence), alternating sides, each within SHAKE_MAX_GAP_S of the one before;
  at least SHAKE_MIN_SWINGS in a row (one and a half cycles). The count is the number of cycles: the turning
  points to the side with more of them. A look around holds each side far longer than SHAKE_MAX_GAP_S; a
  throw turns the neck against the trunk once each way.
Measured on 60 corpus clips through the feature round trip: the pitch changes by under 0.04 deg and the neck's
turn by under 0.6 deg; after Kinematics' smoothing the smallest nod still spans 14 deg of pitch and the smallest
shake turns 15 deg to each side (signal to noise above 20 for both).

On a skeleton whose head joint lies on the neck's axis (the DeepMimic clips' synthesised head) a turn of the
head does not show and bending the neck sideways reads as one: the action fires on 9 of those 20 clips
(acrobatics, getting up, a punch, both dances), 8 of them as shakes.

The single-family detector (`detect`) adds the context: the body stays in place (IN_PLACE_MAX_MOVE).
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.eval.detection import IN_PLACE_MAX_MOVE, Detection, absent, rounded
from t2lm_jax.eval.detectors.look_around import head_angles
from t2lm_jax.eval.kinematics import FPS, HEAD, NECK, Kinematics, find_peaks

FAMILY = "nod"

NOD_PROMINENCE_DEG = 7.0        # a nod: the head pitches forward at least this much and back ...
NOD_MIN_FRAMES = 4              # ... nods at least this many frames apart ...
NOD_MAX_GAP_S = 0.9             # ... following each other within this time ...
NOD_MIN_COUNT = 2               # ... at least this many in a row ...
NOD_WORLD_RISE_DEG = 4.0        # ... the head pitching forward in the world too, at least this much above ...
NOD_WORLD_WINDOW = 6            # ... its lowest within this many frames of the peak
SHAKE_PROMINENCE_DEG = 9.0      # a shake: turning points of the head's turn with this prominence ...
SHAKE_MAX_GAP_S = 0.6           # ... alternating sides, each within this time of the one before ...
SHAKE_MIN_SWINGS = 3            # ... at least this many in a row


def _chains(times: list[int], max_gap: float) -> list[list[int]]:
    """Runs of event frames in which each follows the one before within `max_gap` seconds."""
    chains: list[list[int]] = []
    for t in sorted(times):
        if chains and (t - chains[-1][-1]) / FPS <= max_gap:
            chains[-1].append(t)
        else:
            chains.append([t])
    return chains


def world_pitch(kin: Kinematics) -> np.ndarray:
    """[T] degrees the neck->head bone leans forward of vertical in the body frame."""
    bone = kin.body[:, HEAD] - kin.body[:, NECK]
    return np.degrees(np.arctan2(bone[:, 2], bone[:, 1]))


def nods(pitch: np.ndarray, world: np.ndarray) -> list[int]:
    """Frames of the longest run of nods (peaks of the head's pitch against the trunk where the head also
    pitches forward in the world; see the module docstring)."""
    peaks = []
    for t in find_peaks(pitch, NOD_PROMINENCE_DEG, NOD_MIN_FRAMES):
        window = world[max(t - NOD_WORLD_WINDOW, 0): t + NOD_WORLD_WINDOW + 1]
        if world[t] - window.min() >= NOD_WORLD_RISE_DEG:
            peaks.append(int(t))
    return max(_chains(peaks, NOD_MAX_GAP_S), key=len, default=[])


def shakes(yaw: np.ndarray) -> list[tuple[int, str]]:
    """(frame, side) of the longest run of alternating turning points of the head's turn."""
    points = sorted([(int(t), "left") for t in find_peaks(yaw, SHAKE_PROMINENCE_DEG, 3)]
                    + [(int(t), "right") for t in find_peaks(-yaw, SHAKE_PROMINENCE_DEG, 3)])
    best: list[tuple[int, str]] = []
    current: list[tuple[int, str]] = []
    for t, side in points:
        if current and side != current[-1][1] and (t - current[-1][0]) / FPS <= SHAKE_MAX_GAP_S:
            current.append((t, side))
        else:
            current = [(t, side)]
        if len(current) > len(best):
            best = list(current)
    return best


def detect_action(kin: Kinematics) -> Detection:
    """The nodding or head shaking alone, whatever the rest of the body does."""
    angles = head_angles(kin)
    pitch, yaw = angles["pitch"], angles["neck_yaw"]
    nodding = nods(pitch, world_pitch(kin))
    swings = shakes(yaw)
    m = {"nods": len(nodding), "shake_turning_points": len(swings),
         "pitch_range_deg": rounded(np.ptp(pitch), 1), "neck_turn_range_deg": rounded(np.ptp(yaw), 1)}
    is_nod = len(nodding) >= NOD_MIN_COUNT
    is_shake = len(swings) >= SHAKE_MIN_SWINGS
    if not is_nod and not is_shake:
        return absent(FAMILY, f"no nodding or head shaking: {len(nodding)} nod(s) in a row (>= {NOD_MIN_COUNT} "
                      f"of {NOD_PROMINENCE_DEG:g} deg), {len(swings)} alternating head turns in a row (>= "
                      f"{SHAKE_MIN_SWINGS} of {SHAKE_PROMINENCE_DEG:g} deg); pitch range {m['pitch_range_deg']} "
                      f"deg, turn range {m['neck_turn_range_deg']} deg", m)
    cycles = max(sum(1 for _, s in swings if s == side) for side in ("left", "right")) if swings else 0
    if is_shake and (not is_nod or cycles >= len(nodding)):
        span = (swings[-1][0] - swings[0][0]) / FPS
        m.update({"shake_cycles": cycles, "shake_span_s": rounded(span, 2)})
        return Detection(FAMILY, True, {"kind": "shake", "count": cycles}, m,
                         f"shakes the head {cycles} time(s): {len(swings)} alternating turns over "
                         f"{m['shake_span_s']} s, turn range {m['neck_turn_range_deg']} deg")
    span = (nodding[-1] - nodding[0]) / FPS
    m["nod_span_s"] = rounded(span, 2)
    return Detection(FAMILY, True, {"kind": "nod", "count": len(nodding)}, m,
                     f"nods {len(nodding)} time(s) over {m['nod_span_s']} s, pitch range {m['pitch_range_deg']} deg")


def detect(kin: Kinematics) -> Detection:
    """The nodding or head shaking, in place."""
    action = detect_action(kin)
    m = dict(action.measurements)
    m["moved_m"] = rounded(kin.travel()["net"], 2)
    if not action.present:
        return absent(FAMILY, action.summary, m)
    if m["moved_m"] > IN_PLACE_MAX_MOVE:
        return absent(FAMILY, f"{action.summary}, but the body moves {m['moved_m']} m", m)
    return Detection(FAMILY, True, action.attributes, m, action.summary)
