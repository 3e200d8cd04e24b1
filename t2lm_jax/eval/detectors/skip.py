"""skip: skipping forward, a step-hop on each foot in turn, slow or fast.

Contacts are the runs of frames a foot is on the floor (its height below CONTACT_DOWN until it rises above
CONTACT_UP). Skipping lands each foot twice in a row, step then hop: in the contacts of both feet in time
order, at least MIN_STEP_HOPS pairs of consecutive contacts of the same foot, on both feet, and never three
in a row (a hop stays on one foot; a walk or a run changes feet at every contact), with at least MIN_FLIGHTS
flights (`flights`: both feet up) and forward travel of at least MIN_FORWARD_M, mostly along the body's
forward axis (WALK_MIN_ALONG) and slower than MAX_CRUISE. The speed is the band of the cruise speed
(SPEED_EDGE m/s between slow and fast).
"""

from __future__ import annotations

from t2lm_jax.eval.detection import WALK_MIN_ALONG, Detection, absent, band, flights, rounded
from t2lm_jax.eval.kinematics import SIDES, Kinematics, hysteresis, runs

FAMILY = "skip"
SPEEDS = ("slow", "fast")

CONTACT_DOWN = 0.02             # a foot is down below this height (m) ...
CONTACT_UP = 0.035              # ... until it rises above this one
MIN_STEP_HOPS = 3               # pairs of consecutive contacts of one foot (step, hop) ...
MIN_PER_FOOT = 1                # ... of which each foot makes at least this many
MIN_FLIGHTS = 2
MIN_FORWARD_M = 1.5
MAX_CRUISE = 2.5                # m/s
SPEED_EDGE = 1.33               # m/s of cruise speed between a slow and a fast skip


def contacts(kin: Kinematics) -> list[tuple[int, int, str]]:
    """(start, end, side) of every contact of either foot, in time order."""
    out = []
    for index, side in enumerate(SIDES):
        up = hysteresis(kin.foot_height[:, index], CONTACT_UP, CONTACT_DOWN)
        out += [(a, b, side) for a, b in runs(~up, 1)]
    return sorted(out)


def detect(kin: Kinematics) -> Detection:
    order = [side for _, _, side in contacts(kin)]
    pairs = [a for a, b in zip(order[:-1], order[1:]) if a == b]
    triples = sum(1 for a, b, c in zip(order[:-2], order[1:-1], order[2:]) if a == b == c)
    travel = kin.travel()
    cruise = kin.cruise_speed()
    along = travel["forward"] / max(travel["path"], 1e-6)
    m = {"contacts": "".join(side[0].upper() for side in order), "step_hops": len(pairs),
         "step_hops_left": pairs.count("left"), "step_hops_right": pairs.count("right"), "triples": triples,
         "flights": len(flights(kin)), "forward_m": rounded(travel["forward"], 2), "forward_share": rounded(along, 2),
         "cruise_speed_mps": rounded(cruise, 2)}
    if len(pairs) < MIN_STEP_HOPS or min(m["step_hops_left"], m["step_hops_right"]) < MIN_PER_FOOT or triples \
            or m["flights"] < MIN_FLIGHTS or travel["forward"] < MIN_FORWARD_M or along < WALK_MIN_ALONG \
            or cruise > MAX_CRUISE:
        return absent(FAMILY, f"no skipping: {m['step_hops']} step-hops ({m['step_hops_left']} left, "
                      f"{m['step_hops_right']} right; contacts {m['contacts']}), {m['flights']} flights, "
                      f"{m['forward_m']} m forward ({m['forward_share']:.0%} of the path) at "
                      f"{m['cruise_speed_mps']} m/s", m)
    speed, accepts = band(cruise, (SPEED_EDGE,), SPEEDS)
    return Detection(FAMILY, True, {"speed": speed}, m,
                     f"skips {m['forward_m']} m forward at {m['cruise_speed_mps']} m/s ({speed}): {m['step_hops']} "
                     f"step-hops ({m['step_hops_left']} left, {m['step_hops_right']} right), {m['flights']} flights",
                     {"speed": accepts})

