"""look_around: turning the head to look to one side, or around to both sides.

Where the head faces. The 22 joints have no nose: the head joint sits on top of the neck joint, a little in
front of the neck's axis (in the corpus skeleton the neck->head bone points (0, 1, 0.25): HEAD_FORWARD_SHARE
of it lies ahead of the axis). Turning the head about the neck's axis therefore moves the head joint sideways
by HEAD_FORWARD_SHARE * sin(yaw) of the bone (2-2.5 cm for a 60-80 deg turn), and pitching it moves the head
joint forward. Both are measured in the frame of the upper trunk (`head_angles`): up along spine3 -> neck, left
along the collar line (collars hang rigidly off spine3) made perpendicular to up, forward their cross product.
In that frame a side bend or a bow of the trunk does not move the head joint, and the sideways share of the
bone does not depend on the head's pitch. Making the collar line perpendicular to up matters: HumanML3D's
target skeleton has collars of unequal lengths, so after the feature round trip the raw collar line is rolled
~2 deg, which would read as an ~8 deg head turn. The head's turn from the body's front is that neck yaw plus
the upper trunk's twist against the pelvis (collar line against hip line, seen from above). Measured on corpus
clips, neck yaw and pitch change by under 0.7 deg through the feature round trip. A skeleton whose head joint
lies on the neck's axis shows no head turn at all: the DeepMimic clips' synthesised head is such a point, and
what moves it sideways there is the neck bending, which reads as a turn (large bends are caught by TILT_SHARE,
smaller ones are not: the action fires on 8 of those 20 clips, getting up, rolling, kicking, punching and a
dance, and two walking turns whose head leads into the turn).

The action (`detect_action`): the head turned at least LOOK_MIN_DEG to one side (hysteresis down to
LOOK_RELEASE) for LOOK_HELD_FRAMES, once or more; looks to both sides are "around" (count: looks per side),
looks to one side are that side. A head shake never holds a turn that long; walking, running and turning
turn the head a few degrees at most. A body that turns under a head held still (a golf swing's pelvis turning
away while the eyes stay on the ball) also has its head turned from the pelvis's front: the action fires
there. The single-family detector (`detect`) adds the context: the body stays in place (IN_PLACE_MAX_MOVE) and
the pelvis faces about the same way throughout (PELVIS_MAX_TURN_DEG): a look, not a turn.
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.eval.detection import IN_PLACE_MAX_MOVE, Detection, absent, rounded, stated_attributes
from t2lm_jax.eval.kinematics import (
    FPS,
    HEAD,
    L_COLLAR,
    L_HIP,
    NECK,
    R_COLLAR,
    R_HIP,
    SIDES,
    SPINE3,
    Kinematics,
    hysteresis,
    runs,
)

FAMILY = "look_around"

HEAD_FORWARD_SHARE = 0.25 / np.sqrt(1.0 + 0.25 ** 2)  # of the neck->head bone, ahead of the neck's axis at rest
TILT_SHARE = 1.25 * HEAD_FORWARD_SHARE  # a head joint further out to the side is a tilted neck, not a turned head
LOOK_MIN_DEG = 35.0             # the head turned at least this far from the pelvis's front ...
LOOK_RELEASE = 0.8              # ... (staying a look until it falls below this share of it) ...
LOOK_HELD_FRAMES = 8            # ... for at least this many frames: one look to that side
PELVIS_MAX_TURN_DEG = 30.0      # context: the pelvis faces at most this far from its first facing


def _unit(vectors: np.ndarray) -> np.ndarray:
    return vectors / np.maximum(np.linalg.norm(vectors, axis=-1, keepdims=True), 1e-9)


def _left_angle(left: np.ndarray) -> np.ndarray:
    """[T] radians of horizontal left-pointing vectors [T, 3] (0 for +x, + turned to the person's left)."""
    return np.arctan2(-left[:, 2], left[:, 0])


def head_angles(kin: Kinematics) -> dict:
    """Per frame, in degrees: "neck_yaw" (the head turned about the neck, + to the left) and "pitch" (the
    neck->head bone forward of the upper trunk's axis, + chin down) in the upper trunk's frame, "trunk_twist"
    (the collar line turned against the hip line, + left), and "yaw" = neck_yaw + trunk_twist (the head's turn
    from the pelvis's front). Where the head joint is further to the side than a turn can put it
    (TILT_SHARE of the bone) the neck is bent sideways, not turned: neck_yaw is 0 there. See the module
    docstring."""
    j = kin.joints
    up = _unit(j[:, NECK] - j[:, SPINE3])
    across = j[:, L_COLLAR] - j[:, R_COLLAR]
    across = _unit(across - np.sum(across * up, axis=-1, keepdims=True) * up)
    forward = np.cross(across, up)
    bone = _unit(j[:, HEAD] - j[:, NECK])
    lateral = np.sum(bone * across, axis=-1)
    turned = np.abs(lateral) <= TILT_SHARE  # a turn moves the head joint sideways at most HEAD_FORWARD_SHARE
    neck_yaw = np.where(turned, np.degrees(np.arcsin(np.clip(lateral / HEAD_FORWARD_SHARE, -1.0, 1.0))), 0.0)
    pitch = np.degrees(np.arctan2(np.sum(bone * forward, axis=-1), np.sum(bone * up, axis=-1)))
    twist = _left_angle(j[:, L_COLLAR] - j[:, R_COLLAR]) - _left_angle(j[:, L_HIP] - j[:, R_HIP])
    twist = np.degrees((twist + np.pi) % (2 * np.pi) - np.pi)
    return {"neck_yaw": neck_yaw, "pitch": pitch, "trunk_twist": twist, "yaw": neck_yaw + twist}


def pelvis_facing(kin: Kinematics) -> np.ndarray:
    """[T] degrees the hip line faces (unwrapped; + turned to the left), the pelvis's own heading."""
    return np.degrees(np.unwrap(_left_angle(kin.joints[:, L_HIP] - kin.joints[:, R_HIP])))


def _looks(yaw: np.ndarray, side: str) -> list[tuple[int, int]]:
    toward = yaw if side == "left" else -yaw
    return runs(hysteresis(toward, LOOK_MIN_DEG, LOOK_RELEASE * LOOK_MIN_DEG), LOOK_HELD_FRAMES)


def detect_action(kin: Kinematics) -> Detection:
    """The look alone, whatever the rest of the body does."""
    yaw = head_angles(kin)["yaw"]
    looks = {side: _looks(yaw, side) for side in SIDES}
    m = {"max_head_yaw_left_deg": rounded(max(yaw.max(), 0.0), 1),
         "max_head_yaw_right_deg": rounded(max(-yaw.min(), 0.0), 1),
         "looks_left": len(looks["left"]), "looks_right": len(looks["right"])}
    if not looks["left"] and not looks["right"]:
        return absent(FAMILY, f"no look to a side: the head turned up to {m['max_head_yaw_left_deg']} deg left / "
                      f"{m['max_head_yaw_right_deg']} deg right of the pelvis's front (a look holds >= "
                      f"{LOOK_MIN_DEG:g} deg for {LOOK_HELD_FRAMES / FPS:.1f} s)", m)
    order = sorted((a, side) for side in SIDES for a, _ in looks[side])
    m["order"] = "".join(side[0].upper() for _, side in order)
    if looks["left"] and looks["right"]:
        direction, count = "around", max(len(looks["left"]), len(looks["right"]))
    else:
        direction = "left" if looks["left"] else "right"
        count = len(looks[direction])
    held = sum(b - a for side in SIDES for a, b in looks[side]) / FPS
    m["looking_s"] = rounded(held, 2)
    return Detection(FAMILY, True, {"direction": direction, "count": count}, m,
                     f"looks {direction} ({m['order']}): head up to {m['max_head_yaw_left_deg']} deg left / "
                     f"{m['max_head_yaw_right_deg']} deg right of the pelvis's front, held {m['looking_s']} s")


def detect(kin: Kinematics) -> Detection:
    """The look, standing in place with the pelvis facing about the same way (not a turn)."""
    action = detect_action(kin)
    facing = pelvis_facing(kin)
    m = dict(action.measurements)
    m["pelvis_turn_deg"] = rounded(np.abs(facing - facing[0]).max(), 1)
    m["moved_m"] = rounded(kin.travel()["net"], 2)
    if not action.present:
        return absent(FAMILY, action.summary, m)
    if m["pelvis_turn_deg"] > PELVIS_MAX_TURN_DEG or m["moved_m"] > IN_PLACE_MAX_MOVE:
        return absent(FAMILY, f"the head turns ({action.summary}) but the body turns {m['pelvis_turn_deg']} deg "
                      f"and moves {m['moved_m']} m: not a look from one place", m)
    return Detection(FAMILY, True, action.attributes, m, action.summary)


def expected_from_params(params: dict) -> dict:
    """The judged attributes of a corpus motion: the direction, and the count only for "around" (a look to one
    side is one look)."""
    out = stated_attributes(FAMILY, params)
    if out.get("direction") != "around":
        out.pop("count", None)
    return out
