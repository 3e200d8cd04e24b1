"""The squat family: squats in place.

`generate` draws a motion (the poses of t2lm_jax/corpus/poses.py), `phrasings` the candidate
templates of its captions (the contract: t2lm_jax/corpus/FAMILIES.md).
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.corpus.body import ActionSample, Body, PoseTrack
from t2lm_jax.corpus.phrasing import Phrasings, choice, count_noun, count_param, count_times, pick, short
from t2lm_jax.corpus.poses import DEG, apply_arm, apply_legs, checked_length, fit_length, frames, keys, rest_arm

FAMILY = "squat"
# Lemmas of which every caption of the family contains at least one.
# Params that describe the arms: a composition whose upper action moves the arms drops them from the captions.
ARM_PARAMS = ("arms",)
KEYWORDS = frozenset({"squat", "crouch", "knee"})
# Words of the gerunds that t2lm_jax/corpus/lexicon.txt lacks.
LEXICON = """
crouching crouch VERB
"""


def generate(rng: np.random.Generator, body: Body) -> ActionSample:
    """Squats in place, heels down, hips back, trunk leaning forward.

    params: count int 1..3, depth {"shallow","deep"}, arms {"forward","down"} (arms reach forward
    as the body goes down, or stay hanging at the sides).
    """
    count = int(rng.integers(1, 4))
    depth = str(rng.choice(["shallow", "deep"]))
    arms = str(rng.choice(["forward", "down"]))
    if depth == "deep":
        knee = rng.uniform(110, 125) * DEG
        thigh = knee - rng.uniform(28, 35) * DEG  # shin forward 28..35 deg: knees over the toes
        lean = rng.uniform(35, 45) * DEG
    else:
        knee = rng.uniform(50, 65) * DEG
        thigh = knee - rng.uniform(12, 18) * DEG
        lean = rng.uniform(14, 22) * DEG
    d = {"start": frames(rng, 0.4, 0.8)}
    reps = []
    for i in range(count):
        reps.append((frames(rng, 0.8, 1.2), frames(rng, 0.1, 0.4), frames(rng, 0.8, 1.1),
                     frames(rng, 0.2, 0.5) if i < count - 1 else 0))
    for i, (down, hold, up, pause) in enumerate(reps):
        d.update({f"down{i}": down, f"hold{i}": hold, f"up{i}": up, f"pause{i}": pause})
    d["end"] = frames(rng, 0.4, 0.8)
    d = fit_length(d, fixed=("start", "end"))
    num_frames = checked_length(sum(d.values()))

    timeline = [(0, 0.0)]
    t = d["start"]
    for i in range(count):
        timeline += [(t, 0.0), (t + d[f"down{i}"], 1.0)]
        t += d[f"down{i}"] + d[f"hold{i}"]
        timeline += [(t, 1.0), (t + d[f"up{i}"], 0.0)]
        t += d[f"up{i}"] + d[f"pause{i}"]
    s = keys(num_frames, timeline)  # 0 standing .. 1 at the bottom
    track = PoseTrack.standing(num_frames)
    # Knees lead, the trunk lean follows slightly behind on the way down.
    trunk = lean * s ** 1.3
    spine = rng.uniform(4, 10) * DEG * s
    apply_legs(track, thigh * s, knee * s, trunk)
    track.spine_flex(spine)
    track.neck_flex(-0.5 * trunk)  # eyes stay forward
    rest = rest_arm(rng)
    # Shoulder flexion is relative to the trunk: world arm angle = flexion - trunk lean.
    if arms == "forward":  # arms straight out in front, about horizontal in the world
        world = rng.uniform(80, 92) * DEG * s ** 0.8
        elbow = rest[3] + (5 * DEG - rest[3]) * s
    else:  # arms hang, a little forward of vertical
        world = rng.uniform(5, 15) * DEG * s
        elbow = rest[3] + 8 * DEG * s
    for side in ("left", "right"):
        pose = np.zeros((num_frames, 4)) + rest
        pose[:, 0] = rest[0] + world + trunk + spine
        pose[:, 1] = rest[1] + 6 * DEG * s
        pose[:, 3] = elbow
        apply_arm(track, side, pose)
    return ActionSample(FAMILY, {"count": count, "depth": depth, "arms": arms}, track)


# --- captions --------------------------------------------------------------------------------------

def phrasings(p: dict, r: np.random.Generator) -> Phrasings:
    """Candidate caption templates true of a squat motion with params `p`."""
    count = count_param(p, "count", 1, 9)
    depth = choice(p, "depth", ("shallow", "deep"))
    arms = choice(p, "arms", ("forward", "down")) if p.get("arms") is not None else None

    def d_adv():
        return pick(r, {"shallow": ["slightly", "a little", "halfway"],
                        "deep": ["deeply", "low", "all the way down"]}[depth])

    def d_adj():
        return pick(r, {"shallow": ["shallow", "half", "slight"], "deep": ["deep", "low", "full"]}[depth])

    def with_arms():
        if arms is None:  # a composition's upper action has the arms: the squat leaves them unsaid
            return ""
        return pick(r, {"forward": ["with {poss} arms stretched forward", "with the arms held out in front",
                                    "with {poss} arms extended forward", "reaching {poss} arms forward",
                                    "holding the arms out in front"],
                        "down": ["with {poss} arms at {poss} sides", "with the arms hanging down",
                                 "keeping the arms down", "with {poss} hands by {poss} sides"]}[arms])

    def times():
        return count_times(count, r)

    squats = lambda: count_noun(count, "squat", "squats", d_adj(), r)  # noqa: E731
    bends = lambda: count_noun(count, "knee bend", "knee bends", d_adj(), r)  # noqa: E731
    sentences = [f"squats {d_adv()} {times()} {with_arms()}", f"does {squats()} {with_arms()}",
                 f"bends the knees and squats {d_adv()} {times()}, {with_arms()}",
                 f"{with_arms()}, {{subj}} squats {d_adv()} {times()}", f"crouches {d_adv()} {times()} {with_arms()}",
                 f"squats down {d_adv()} and stands back up {times()}, {with_arms()}",
                 f"does {bends()} {with_arms()}", f"performs {squats()}, {with_arms()}"]
    if arms is None:  # no comma left before or after the arms that are not said
        sentences = [t.strip(" ,") for t in sentences]
    phrases = [squats(), f"{squats()} {with_arms()}", f"squatting {d_adv()} {times()}", bends()]
    return Phrasings(sentences, phrases)


def gerunds(p: dict, r: np.random.Generator) -> list[str]:
    """Participle phrases of a squat with params `p`, for compositions ("squatting deeply twice", "doing a
    deep squat"). They leave the arms out: in a composition the upper action moves them."""
    count = count_param(p, "count", 1, 9)
    depth = choice(p, "depth", ("shallow", "deep"))
    if p.get("arms") is not None:
        choice(p, "arms", ("forward", "down"))

    def d_adv():
        return pick(r, {"shallow": ["slightly", "a little", "halfway"],
                        "deep": ["deeply", "low", "all the way down"]}[depth])

    def d_adj():
        return pick(r, {"shallow": ["shallow", "half", "slight"], "deep": ["deep", "low", "full"]}[depth])

    def times():
        return count_times(count, r)

    squats = lambda: count_noun(count, "squat", "squats", d_adj(), r)  # noqa: E731
    bends = lambda: count_noun(count, "knee bend", "knee bends", d_adj(), r)  # noqa: E731
    candidates = [f"squatting {d_adv()} {times()}", f"doing {squats()}", f"crouching {d_adv()} {times()}",
                  f"doing {bends()}", f"performing {squats()}"]
    return short(candidates)
