"""The sit family: sitting down on or standing up from an unseen chair.

`generate` draws a motion (the poses of t2lm_jax/corpus/poses.py), `phrasings` the candidate
templates of its captions (the contract: t2lm_jax/corpus/FAMILIES.md).
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.corpus.body import ActionSample, Body, PoseTrack, smoothstep
from t2lm_jax.corpus.phrasing import END_STILL, START_STANDING, Phrasings, choice
from t2lm_jax.corpus.poses import DEG, apply_arm, apply_legs, checked_length, frames, keys, rest_arm

FAMILY = "sit"
# Lemmas of which every caption of the family contains at least one.
KEYWORDS = frozenset({"sit", "stand", "seat", "chair", "rise", "get"})


def generate(rng: np.random.Generator, body: Body) -> ActionSample:
    """Sitting down on / standing up from an unseen chair (thighs about horizontal when seated).

    params: kind {"sit_down","stand_up","sit_down_and_stand_up"} ("stand_up" starts seated,
    "sit_down" ends seated).
    """
    kind = str(rng.choice(["sit_down", "stand_up", "sit_down_and_stand_up"]))
    seat_thigh = rng.uniform(84, 96) * DEG
    seat_knee = seat_thigh + rng.uniform(0, 10) * DEG  # shins about vertical
    seat_lean = rng.uniform(8, 16) * DEG
    move_lean = rng.uniform(30, 40) * DEG  # extra forward lean while the hips travel
    d = {"start": frames(rng, 0.4, 0.9)}
    if kind in ("sit_down", "sit_down_and_stand_up"):
        d["down"] = frames(rng, 1.2, 1.7)
    d["hold"] = frames(rng, 0.8, 1.8)
    if kind in ("stand_up", "sit_down_and_stand_up"):
        d["up"] = frames(rng, 1.2, 1.7)
    d["end"] = frames(rng, 0.4, 0.9)
    num_frames = checked_length(sum(d.values()))
    t = np.arange(num_frames, dtype=np.float64)

    seated = np.zeros(num_frames)  # 0 standing .. 1 seated (legs)
    lean = np.zeros(num_frames)    # extra lean bump while moving
    knee_forward = np.zeros(num_frames)
    cursor = d["start"]
    timeline = [(0, 0.0 if kind != "stand_up" else 1.0)]
    if "down" in d:
        n = d["down"]
        timeline += [(cursor, 0.0), (cursor + n, 1.0)]
        # Going down: lean builds as the hips move back, peaks just before the seat, eases back.
        lean += np.interp(t, [cursor, cursor + 0.65 * n, cursor + n + 0.4 * d["hold"]], [0, 1, 0], 0, 0)
        knee_forward += np.interp(t, [cursor, cursor + 0.5 * n, cursor + n], [0, 1, 0], 0, 0)
        cursor += n
    cursor += d["hold"]
    if "up" in d:
        n = d["up"]
        # Standing up: lean forward first (nose over toes), then the legs extend.
        lean_start = cursor
        cursor += int(0.3 * n)
        timeline += [(cursor, 1.0), (lean_start + n, 0.0)]
        lean += np.interp(t, [lean_start, cursor + 0.1 * n, lean_start + n], [0, 1, 0], 0, 0)
        knee_forward += np.interp(t, [cursor, cursor + 0.35 * n, lean_start + n], [0, 1, 0], 0, 0)
        cursor = lean_start + n
    seated = keys(num_frames, timeline)
    lean = smoothstep(lean)
    knee_forward = smoothstep(knee_forward)

    track = PoseTrack.standing(num_frames)
    trunk = seat_lean * seated + move_lean * lean
    knee = seat_knee * seated + rng.uniform(12, 20) * DEG * knee_forward
    apply_legs(track, seat_thigh * seated, knee, trunk)
    track.spine_flex(rng.uniform(4, 10) * DEG * (seated + lean) / 2)
    track.neck_flex(-0.45 * trunk)
    rest = rest_arm(rng)
    # Arms reach a little forward for balance while moving, hands on the thighs when seated.
    on_thighs = np.array([rng.uniform(30, 40), rng.uniform(4, 10), 0, rng.uniform(45, 60)]) * DEG
    reach = np.array([move_lean + rng.uniform(0, 15) * DEG, 0, 0, 0])  # with the lean, hands forward
    for side in ("left", "right"):
        pose = rest + (on_thighs - rest) * seated[:, None] + reach * lean[:, None]
        apply_arm(track, side, pose)
    return ActionSample(FAMILY, {"kind": kind}, track)


# --- captions --------------------------------------------------------------------------------------

def phrasings(p: dict, r: np.random.Generator) -> Phrasings:
    """Candidate caption templates true of a sit motion with params `p`."""
    kind = choice(p, "kind", ("sit_down", "stand_up", "sit_down_and_stand_up"))
    sentences = {
        "sit_down": ["sits down", "sits down on a chair", "lowers {poss} body and sits down on a seat",
                     "bends the knees and sits down", "takes a seat", "sits on a chair", "sits down in a chair",
                     "takes a seat on a chair"],
        "stand_up": ["stands up from a chair", "stands up from a seated position", "gets up from sitting on a chair",
                     "rises from a chair and stands", "gets up from a chair", "rises to {own} feet from a chair",
                     "stands up", "gets up from a seat"],
        "sit_down_and_stand_up": ["sits down and stands back up", "sits down on a chair, then gets up again",
                                  "sits on a chair and then stands up", "lowers into a seat and rises again",
                                  "takes a seat and then gets back up", "sits down, then rises to {own} feet again",
                                  "sits on a chair for a moment/NOUN and stands up again",
                                  "gets into a seated position and then stands back up"],
    }[kind]
    phrases = {"sit_down": ["sitting down on a chair", "sitting down", "taking a seat"],
               "stand_up": ["standing up from a chair", "getting up from a seat", "rising from a chair"],
               "sit_down_and_stand_up": ["sitting down and standing back up", "sitting on a chair, then getting up",
                                         "taking a seat and getting back up"]}[kind]
    return Phrasings(list(sentences), list(phrases))


def gerunds(p: dict, r: np.random.Generator) -> list[str]:
    """Participle phrases of a sit motion with params `p`, for compositions ("sitting down on a chair",
    "getting up from a chair", "sitting down and standing back up")."""
    kind = choice(p, "kind", ("sit_down", "stand_up", "sit_down_and_stand_up"))
    return list({
        "sit_down": ["sitting down on a chair", "sitting down", "taking a seat", "sitting down in a chair",
                     "taking a seat on a chair", "bending the knees and sitting down", "lowering into a seat"],
        "stand_up": ["standing up from a chair", "getting up from a seat", "rising from a chair",
                     "getting up from a chair", "standing up from a seated position", "rising from a seat",
                     "getting up from sitting on a chair"],
        "sit_down_and_stand_up": ["sitting down and standing back up", "sitting on a chair and then getting up",
                                  "taking a seat and getting back up", "sitting down and then getting up again",
                                  "sitting down on a chair and standing up", "lowering into a seat and rising again"],
    }[kind])


# Frames of long captions: a "sit" starts seated when it stands up and ends seated when it sits down.
_START_SEATED = ["from a seated position,", "starting from a seated position,"]
_END_SEATED = ["and stays seated", "and remains seated"]


def caption_frames(params: dict) -> tuple[list, list]:
    """Start and end frames of long captions, true of every clip with these params."""
    kind = params.get("kind")
    starts = _START_SEATED if kind == "stand_up" else START_STANDING
    ends = _END_SEATED if kind == "sit_down" else END_STILL
    return list(starts), list(ends)
