"""The raise_arms family: raising one or both arms up, forward or sideways, and lowering them.

`generate` draws a motion (the poses of t2lm_jax/corpus/poses.py), `phrasings` the candidate
templates of its captions (the contract: t2lm_jax/corpus/FAMILIES.md).
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.corpus.body import ActionSample, Body, PoseTrack
from t2lm_jax.corpus.phrasing import Phrasings, choice, count_param, count_times, fitting, limb, pick
from t2lm_jax.corpus.poses import DEG, SIGN, apply_arm, checked_length, frames, keys, rest_arm

FAMILY = "raise_arms"
# Lemmas of which every caption of the family contains at least one.
KEYWORDS = frozenset({"raise", "lift", "put", "extend", "reach", "hold"})
# Words of the gerunds that t2lm_jax/corpus/lexicon.txt lacks.
LEXICON = """
putting put VERB
extending extend VERB
"""


def generate(rng: np.random.Generator, body: Body) -> ActionSample:
    """Raising one or both arms (straight, elbow nearly locked), holding, lowering.

    params: arms {"left","right","both"}, direction {"up","forward","sideways"}, count int 1..2.
    """
    arms = str(rng.choice(["left", "right", "both"]))
    direction = str(rng.choice(["up", "forward", "sideways"]))
    count = int(rng.integers(1, 3))
    d = {"start": frames(rng, 0.3, 0.8)}
    for i in range(count):
        d[f"raise{i}"] = frames(rng, 0.6, 1.0)
        d[f"hold{i}"] = frames(rng, 0.3, 1.0)
        d[f"lower{i}"] = frames(rng, 0.6, 1.0)
        d[f"pause{i}"] = frames(rng, 0.2, 0.5) if i < count - 1 else 0
    d["end"] = frames(rng, 0.3, 0.8)
    num_frames = checked_length(sum(d.values()))
    timeline = [(0, 0.0)]
    cursor = d["start"]
    for i in range(count):
        timeline += [(cursor, 0.0), (cursor + d[f"raise{i}"], 1.0)]
        cursor += d[f"raise{i}"] + d[f"hold{i}"]
        timeline += [(cursor, 1.0), (cursor + d[f"lower{i}"], 0.0)]
        cursor += d[f"lower{i}"] + d[f"pause{i}"]
    s = keys(num_frames, timeline)
    elbow = rng.uniform(3, 10) * DEG
    if direction == "up":
        target = np.array([rng.uniform(165, 178) * DEG, rng.uniform(5, 12) * DEG, 0.0, elbow])
    elif direction == "forward":
        target = np.array([rng.uniform(85, 95) * DEG, rng.uniform(0, 6) * DEG, 0.0, elbow])
    else:
        target = np.array([rng.uniform(0, 10) * DEG, rng.uniform(85, 95) * DEG, 0.0, elbow])
    rest = rest_arm(rng)
    track = PoseTrack.standing(num_frames)
    sides = ("left", "right") if arms == "both" else (arms,)
    for side in ("left", "right"):
        pose = rest + (target - rest) * s[:, None] if side in sides else np.broadcast_to(rest, (num_frames, 4))
        apply_arm(track, side, pose)
    if direction == "up":
        track.neck_flex(-rng.uniform(5, 15) * DEG * s)  # looks up a little
        track.spine_flex(-rng.uniform(2, 6) * DEG * s)
    if arms != "both" and direction == "sideways":
        track.spine_side(-SIGN[arms] * rng.uniform(2, 4) * DEG * s)
    return ActionSample(FAMILY, {"arms": arms, "direction": direction, "count": count}, track)


# --- captions --------------------------------------------------------------------------------------

def _where(sides: str) -> dict:
    """Where the arms go, by direction ({sides}: "side" or "sides")."""
    return {"up": ["up", "above {poss} head", "overhead", "up high", "upward", "straight up"],
            "forward": ["forward", "out in front", "to the front", "straight out in front", "in front of {poss} body"],
            "sideways": ["sideways", f"out to the {sides}", f"to the {sides}", f"straight out to the {sides}",
                         "laterally"]}


def _out_where(sides: str) -> dict:
    """Where the arms are held out ("holds ... out ..."): the places of `_where` without "out"."""
    return {"forward": ["in front", "to the front", "forward", "in front of {poss} body"],
            "sideways": [f"to the {sides}", "sideways"]}


def _words(p: dict, r: np.random.Generator) -> tuple:
    """The params of a raise_arms motion and the phrases its captions and gerunds draw from `r` (each call
    draws anew): (arms, direction, count, it, where(), arm(), limb(), out_where())."""
    arms = choice(p, "arms", ("left", "right", "both"))
    direction = choice(p, "direction", ("up", "forward", "sideways"))
    count = count_param(p, "count", 1, 9)
    sides = "sides" if arms == "both" else "side"
    return (arms, direction, count, "them" if arms == "both" else "it",
            lambda: pick(r, _where(sides)[direction]), lambda: limb(arms, r, "arm", "arms"),
            lambda: limb(arms, r, pick(r, ["arm", "arm", "hand"]), pick(r, ["arms", "arms", "hands"])),
            lambda: pick(r, _out_where(sides)[direction]))


def phrasings(p: dict, r: np.random.Generator) -> Phrasings:
    """Candidate caption templates true of a raise_arms motion with params `p`."""
    _, direction, count, it, where, arm_, limb_, out_where = _words(p, r)
    times = "" if count == 1 else count_times(count, r)
    again = "once" if count == 1 else count_times(count, r)
    sentences = [f"raises {limb_()} {where()} {times}", f"lifts {arm_()} {where()} {times}",
                 f"raises {arm_()} {where()} and lowers {it} {again}",
                 f"puts {arm_()} {where()} {times} and lowers {it} again",
                 f"extends {arm_()} {where()} {times} and brings {it} back down",
                 f"keeping {it} straight, {{subj}} raises {arm_()} {where()} {times}",
                 f"raises {arm_()} {where()}, holds {it} there/ADV, and lowers {it} {again}"]
    if direction == "up":
        sentences += [f"reaches {arm_()} up {times}", f"puts {limb_()} up {times}"]
    else:  # "holds ... out": places without "out"
        sentences += [f"holds {arm_()} out {out_where()} {times}", f"holds out {arm_()} {out_where()} {times}"]
    phrases = [f"raising {arm_()} {where()} {times}", f"lifting {arm_()} {where()} {times}"]
    return Phrasings(sentences, phrases)


def parts(params: dict) -> frozenset:
    """What the action moves: the raised arm, or both."""
    arms = choice(params, "arms", ("left", "right", "both"))
    return frozenset({"left_arm", "right_arm"}) if arms == "both" else frozenset({f"{arms}_arm"})


def gerunds(p: dict, r: np.random.Generator) -> list[str]:
    """Participle phrases of a raise_arms motion with params `p`, for compositions ("raising both arms above
    {poss} head", "holding the left arm out to the side")."""
    _, direction, count, it, where, arm_, limb_, out_where = _words(p, r)

    def times():
        return "" if count == 1 else count_times(count, r)

    templates = [lambda: f"raising {arm_()} {where()} {times()}", lambda: f"lifting {arm_()} {where()} {times()}",
                 lambda: f"raising {limb_()} {where()} {times()}", lambda: f"putting {arm_()} {where()} {times()}",
                 lambda: f"extending {arm_()} {where()} {times()}",
                 lambda: f"raising {arm_()} {where()} and lowering {it} {'once' if count == 1 else times()}"]
    if direction == "up":
        templates += [lambda: f"reaching {arm_()} up {times()}", lambda: f"putting {limb_()} up {times()}"]
    else:
        templates += [lambda: f"holding {arm_()} out {out_where()} {times()}",
                      lambda: f"holding out {arm_()} {out_where()} {times()}"]
    return fitting(templates)
