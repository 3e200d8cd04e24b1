"""The stretch family: stretching: arms overhead, a side bend or a toe touch.

`generate` draws a motion (the poses of t2lm_jax/corpus/poses.py), `phrasings` the candidate
templates of its captions (the contract: t2lm_jax/corpus/FAMILIES.md).
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.corpus.body import L_FOOT, R_FOOT, ActionSample, Body, PoseTrack, body_frame_joints
from t2lm_jax.corpus.phrasing import Phrasings, checked_side, choice, pick
from t2lm_jax.corpus.poses import (
    DEG, SIGN, apply_arm, apply_legs, checked_length, frames, plateau, rest_arm, shift_hips, solve_arm,
)

FAMILY = "stretch"
# Lemmas of which every caption of the family contains at least one.
KEYWORDS = frozenset({"stretch", "touch", "reach", "bend"})


def generate(rng: np.random.Generator, body: Body) -> ActionSample:
    """Stretching: arms overhead, a side bend with the arms overhead, or a toe touch.

    params: kind {"arms_up","side_bend","toe_touch"}, side {"left","right",None} (the side bent
    towards; side_bend only, None otherwise).
    """
    kind = str(rng.choice(["arms_up", "side_bend", "toe_touch"]))
    side = str(rng.choice(["left", "right"])) if kind == "side_bend" else None
    d = {"start": frames(rng, 0.4, 0.8), "in": frames(rng, 0.9, 1.4), "hold": frames(rng, 1.0, 2.2),
         "out": frames(rng, 0.9, 1.4), "end": frames(rng, 0.4, 0.8)}
    if kind == "side_bend":
        d["arms"] = frames(rng, 0.6, 0.9)  # arms go up before and come down after the bend
    num_frames = checked_length(sum(d.values()) + d.get("arms", 0))
    rest = rest_arm(rng)
    track = PoseTrack.standing(num_frames)
    a0 = d["start"]
    if kind == "side_bend":
        b0 = a0 + d["arms"]
        b1 = b0 + d["in"] + d["hold"] + d["out"]
        arms_up = plateau(num_frames, a0, b0, b1, b1 + d["arms"])
        bend = plateau(num_frames, b0, b0 + d["in"], b0 + d["in"] + d["hold"], b1)
    else:
        arms_up = bend = plateau(num_frames, a0, a0 + d["in"], a0 + d["in"] + d["hold"],
                                 a0 + d["in"] + d["hold"] + d["out"])
    if kind in ("arms_up", "side_bend"):
        overhead = np.array([rng.uniform(165, 178), rng.uniform(8, 15), 0, rng.uniform(5, 15)]) * DEG
        for arm_side in ("left", "right"):
            apply_arm(track, arm_side, rest + (overhead - rest) * arms_up[:, None])
            track.collar_raise(arm_side, rng.uniform(8, 15) * DEG * arms_up)  # reaching up
        if kind == "arms_up":
            track.spine_flex(-rng.uniform(5, 10) * DEG * arms_up)
            track.neck_flex(-rng.uniform(10, 20) * DEG * arms_up)
        else:
            lateral = SIGN[side] * rng.uniform(25, 35) * DEG
            track.spine_side(lateral * bend)
            # The hips shift the other way a little (both legs tilt together).
            shift_hips(track, -lateral * 0.12 * bend)
            track.neck_flex(-rng.uniform(0, 8) * DEG * bend)
    else:
        tilt = rng.uniform(100, 110) * DEG
        spine = rng.uniform(45, 55) * DEG
        bottom = PoseTrack.standing(1)
        legs = (-rng.uniform(6, 10) * DEG, rng.uniform(0, 8) * DEG)  # hips back, knees nearly straight
        neck = rng.uniform(0, 10) * DEG
        for part in (track, bottom):
            weight = bend if part is track else 1.0
            apply_legs(part, legs[0] * weight, legs[1] * weight, tilt * weight)
            part.spine_flex(spine * weight)
            part.neck_flex(neck * weight)
        # Fingertips to the toes: the wrists end a hand's length above the toes.
        toes = body_frame_joints(bottom, body)[0]
        reach = {}
        for arm_side in ("left", "right"):
            foot = toes[L_FOOT if arm_side == "left" else R_FOOT]
            target = foot + np.array([-SIGN[arm_side] * 0.02, rng.uniform(0.1, 0.16), rng.uniform(-0.04, 0.0)])
            reach[arm_side] = solve_arm(body, arm_side, target, np.array([tilt + spine, 5 * DEG, 0, 5 * DEG]),
                                        np.array([0, -10, -30, 0]) * DEG, np.array([200, 30, 30, 40]) * DEG,
                                        base=bottom.angles[0])
        for arm_side in ("left", "right"):
            apply_arm(track, arm_side, rest + (reach[arm_side] - rest) * bend[:, None])
    return ActionSample(FAMILY, {"kind": kind, "side": side}, track)


# --- captions --------------------------------------------------------------------------------------

def phrasings(p: dict, r: np.random.Generator) -> Phrasings:
    """Candidate caption templates true of a stretch motion with params `p`."""
    kind = choice(p, "kind", ("arms_up", "side_bend", "toe_touch"))
    if kind == "arms_up":
        return Phrasings(["stretches {poss} arms up over {poss} head", "reaches both arms up high and stretches",
                          "raises both arms overhead in a stretch", "stretches by reaching both hands up above the head",
                          "reaches up high with both arms, stretching", "stretches upward with both arms",
                          "lifts both arms overhead to/PART stretch/VERB", "does an overhead/ADJ stretch",
                          "stretches {poss} arms above {poss} head"],
                         ["an overhead/ADJ stretch", "a stretch with both arms up", "stretching both arms up overhead",
                          "reaching both arms up high"])
    if kind == "toe_touch":
        return Phrasings(["bends down and touches {poss} toes", "reaches down to/PART touch the toes",
                          "stretches by bending forward to/PART touch {poss} toes", "bends over and reaches for the toes",
                          "touches {poss} toes", "bends over to/PART touch {poss} toes", "does a toe touch/NOUN",
                          "bends forward and reaches for {poss} toes", "stretches down to/PART touch the toes"],
                         ["a toe touch/NOUN", "touching the toes", "bending down to/PART touch the toes",
                          "a forward/ADJ bend to/PART touch the toes"])
    side = checked_side(p.get("side"))

    def to_side():
        return pick(r, [f"to the {side}/NOUN", f"to the {side}/NOUN", f"toward the {side}/NOUN"])

    sentences = [f"bends to the {side}/ADJ side to/PART stretch/VERB", f"leans {to_side()} in a side stretch",
                 f"stretches by bending the body {to_side()}", f"does a side stretch {to_side()}",
                 f"stretches, leaning {to_side()}", f"does a side bend/NOUN {to_side()}",
                 f"bends sideways {to_side()} with {{poss}} arms overhead",
                 f"with both arms overhead, {{subj}} bends {to_side()}",
                 f"raises the arms and leans {side}ward in a stretch",
                 f"stretches {{poss}} arms up and bends {to_side()}"]
    phrases = [f"a side stretch {to_side()}", f"a side bend/NOUN {to_side()}", f"leaning {to_side()} in a stretch",
               f"bending sideways {to_side()} with the arms overhead"]
    return Phrasings(sentences, phrases)
