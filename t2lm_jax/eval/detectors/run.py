"""run: jogging, running or sprinting forward, straight or turning.

A run goes at least WALK_RUN_SPEED (cruise speed), mostly forward (WALK_MIN_ALONG); its speed band comes
from the cruise speed, its path from the change of facing (a run never goes round a circle: "turn").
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

FAMILY = "run"

RUN_SPEED_EDGES = (3.05, 4.1)


def detect(kin: Kinematics) -> Detection:
    travel = kin.travel()
    cruise = kin.cruise_speed()
    m = {"path_m": rounded(travel["path"], 2), "forward_m": rounded(travel["forward"], 2),
         "cruise_speed_mps": rounded(cruise, 2)}
    m.update(steps(kin))
    along = travel["forward"] / max(travel["path"], 1e-6)
    m["forward_share"] = rounded(along, 2)
    if cruise < WALK_RUN_SPEED or along < WALK_MIN_ALONG:
        return absent(FAMILY, f"no run: cruise speed {m['cruise_speed_mps']} m/s (a run needs >= {WALK_RUN_SPEED}), "
                      f"{m['forward_share']:.0%} of the path forward", m)
    speed, accepts = band(cruise, RUN_SPEED_EDGES, ("jog", "run", "sprint"))
    attributes = {"speed": speed}
    turn = turn_attributes(kin, m)
    if turn["path"] == "circle":
        turn["path"] = "turn"
    attributes.update(turn)
    summary = (f"runs {m['forward_m']} m forward at {m['cruise_speed_mps']} m/s ({speed}), "
               f"{m['flight_frames']} flight frames, facing turned {m['facing_change_deg']} deg")
    return Detection(FAMILY, True, attributes, m, summary, {"speed": accepts})


def expected_from_params(params: dict) -> dict:
    """The judged attributes of a run's params: the turn side and angle only for turning paths."""
    return stated_path_attributes(FAMILY, params)
