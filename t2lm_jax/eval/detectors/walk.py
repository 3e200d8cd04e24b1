"""walk: walking forward or backward, slow to fast, straight, turning or in a circle.

A walk travels at least WALK_MIN_PATH_M, mostly along the body's forward axis (WALK_MIN_ALONG), below the
running speed (WALK_RUN_SPEED), with steps of both feet, at most two flight frames, no foot held up and no
jumps. Its speed band depends on the direction (backward steps are shorter); the path (straight / turn /
circle) and the turn come from the change of facing (`turn_attributes`).
"""

from __future__ import annotations

from t2lm_jax.eval.detection import (
    WALK_MIN_ALONG,
    WALK_RUN_SPEED,
    Detection,
    absent,
    band,
    rounded,
    stated_path_attributes,
    steps,
    turn_attributes,
)
from t2lm_jax.eval.kinematics import Kinematics

FAMILY = "walk"

WALK_MIN_PATH_M = 0.35
WALK_SPEED_EDGES = {"forward": (1.0, 1.4), "backward": (0.6, 0.83)}


def detect(kin: Kinematics) -> Detection:
    travel = kin.travel()
    cruise = kin.cruise_speed()
    m = {"path_m": rounded(travel["path"], 2), "forward_m": rounded(travel["forward"], 2),
         "left_m": rounded(travel["left"], 2), "cruise_speed_mps": rounded(cruise, 2)}
    m.update(steps(kin))
    along = abs(travel["forward"]) / max(travel["path"], 1e-6)
    m["along_share"] = rounded(along, 2)
    step_count = m["steps_left"] + m["steps_right"]
    if travel["path"] < WALK_MIN_PATH_M or along < WALK_MIN_ALONG or cruise >= WALK_RUN_SPEED \
            or min(m["steps_left"], m["steps_right"]) < 1 or m["flight_frames"] > 2 or m["held_foot_s"] > 0 \
            or m["two_footed_jumps"]:
        return absent(FAMILY, f"no walk: pelvis path {m['path_m']} m ({m['along_share']:.0%} forward/backward), "
                      f"cruise {m['cruise_speed_mps']} m/s, steps {m['steps_left']} left / {m['steps_right']} right, "
                      f"a foot held up {m['held_foot_s']} s, {m['flight_frames']} flight frames, "
                      f"{m['two_footed_jumps']} jumps", m)
    direction = "forward" if travel["forward"] > 0 else "backward"
    speed, accepts = band(cruise, WALK_SPEED_EDGES[direction], ("slow", "normal", "fast"))
    attributes = {"direction": direction, "speed": speed}
    attributes.update(turn_attributes(kin, m))
    summary = (f"walks {direction} {abs(m['forward_m'])} m at {m['cruise_speed_mps']} m/s ({speed}), "
               f"{step_count} steps, facing turned {m['facing_change_deg']} deg ({attributes['path']})")
    return Detection(FAMILY, True, attributes, m, summary, {"speed": accepts})


def expected_from_params(params: dict) -> dict:
    """The judged attributes of a walk's params: the turn side and angle only for turning paths."""
    return stated_path_attributes(FAMILY, params)
