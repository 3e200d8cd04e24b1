"""The bow family: bowing from the hips.

`generate` draws a motion (the poses of t2lm_jax/corpus/poses.py), `phrasings` the candidate
templates of its captions (the contract: t2lm_jax/corpus/FAMILIES.md).
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.corpus.body import ActionSample, Body, PoseTrack
from t2lm_jax.corpus.phrasing import Phrasings, choice, count_noun, count_param, count_times, pick
from t2lm_jax.corpus.poses import DEG, apply_arm, apply_legs, checked_length, frames, keys, rest_arm

FAMILY = "bow"
# Lemmas of which every caption of the family contains at least one.
KEYWORDS = frozenset({"bow"})


def generate(rng: np.random.Generator, body: Body) -> ActionSample:
    """Bowing from the hips, back and head following, arms along the body.

    params: depth {"slight","deep"}, count int 1..2.
    """
    depth = str(rng.choice(["slight", "deep"]))
    count = int(rng.integers(1, 3))
    if depth == "slight":
        tilt, spine, neck = rng.uniform(12, 20) * DEG, rng.uniform(5, 10) * DEG, rng.uniform(8, 15) * DEG
    else:
        tilt, spine, neck = rng.uniform(45, 60) * DEG, rng.uniform(12, 20) * DEG, rng.uniform(5, 12) * DEG
    d = {"start": frames(rng, 0.4, 0.8)}
    for i in range(count):
        d[f"down{i}"] = frames(rng, 0.7, 1.1)
        d[f"hold{i}"] = frames(rng, 0.3, 0.9)
        d[f"up{i}"] = frames(rng, 0.7, 1.1)
        d[f"pause{i}"] = frames(rng, 0.2, 0.5) if i < count - 1 else 0
    d["end"] = frames(rng, 0.4, 0.8)
    num_frames = checked_length(sum(d.values()))
    timeline = [(0, 0.0)]
    cursor = d["start"]
    for i in range(count):
        timeline += [(cursor, 0.0), (cursor + d[f"down{i}"], 1.0)]
        cursor += d[f"down{i}"] + d[f"hold{i}"]
        timeline += [(cursor, 1.0), (cursor + d[f"up{i}"], 0.0)]
        cursor += d[f"up{i}"] + d[f"pause{i}"]
    s = keys(num_frames, timeline)
    track = PoseTrack.standing(num_frames)
    back = (tilt / (60 * DEG)) * rng.uniform(3, 6) * DEG  # hips go back a little to balance
    apply_legs(track, -back * s, rng.uniform(0, 4) * DEG * s, tilt * s)
    track.spine_flex(spine * s)
    track.neck_flex(neck * s)
    rest = rest_arm(rng)
    hang = np.array([0.25 * tilt, 0, 0, 5 * DEG])
    for side in ("left", "right"):
        apply_arm(track, side, rest + hang * s[:, None])
    return ActionSample(FAMILY, {"depth": depth, "count": count}, track)


# --- captions --------------------------------------------------------------------------------------

def phrasings(p: dict, r: np.random.Generator) -> Phrasings:
    """Candidate caption templates true of a bow motion with params `p`."""
    depth = choice(p, "depth", ("slight", "deep"))
    count = count_param(p, "count", 1, 9)

    def d_adv():
        return pick(r, {"slight": ["slightly", "a little"], "deep": ["deeply", "low"]}[depth])

    def d_adj():
        return pick(r, {"slight": ["slight", "small"], "deep": ["deep", "low"]}[depth])

    def times():
        return count_times(count, r)

    bows = lambda: count_noun(count, "bow", "bows", d_adj(), r)  # noqa: E731
    sentences = [f"bows {d_adv()} {times()}", f"takes {bows()}", f"bends forward at the waist in {bows()}",
                 f"bows forward {d_adv()} {times()}", f"bows down {d_adv()} {times()}", f"makes {bows()}",
                 f"bows {d_adv()} from the waist {times()}", f"gives {bows()}",
                 f"with the arms at {{poss}} sides, {{subj}} bows {d_adv()} {times()}",
                 f"bends forward {d_adv()} at the waist, bowing {times()}"]
    phrases = [bows(), f"bowing {d_adv()} {times()}", f"{bows()} from the waist"]
    return Phrasings(sentences, phrases)
