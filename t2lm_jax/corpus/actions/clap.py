"""The clap family: clapping in front of the chest or overhead.

`generate` draws a motion (the poses of t2lm_jax/corpus/poses.py), `phrasings` the candidate
templates of its captions (the contract: t2lm_jax/corpus/FAMILIES.md).
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.corpus.body import FPS, HEAD, L_SHOULDER, L_WRIST, NECK, ActionSample, Body, PoseTrack
from t2lm_jax.corpus.phrasing import Phrasings, choice, count_noun, count_param, count_times, fitting, pick
from t2lm_jax.corpus.poses import (
    DEG, SIGN, apply_arm, checked_length, frames, plateau, rest_arm, rest_joints, solve_arm,
)

FAMILY = "clap"
# Lemmas of which every caption of the family contains at least one.
KEYWORDS = frozenset({"clap", "applaud"})


def generate(rng: np.random.Generator, body: Body) -> ActionSample:
    """Clapping: the hands come together in front of the chest (or above the head) `count` times.

    params: count int 2..8, position {"front","overhead"}.
    """
    count = int(rng.integers(2, 9))
    position = str(rng.choice(["front", "overhead"]))
    period = FPS / rng.uniform(2.0, 3.0)  # frames per clap
    d = {"start": frames(rng, 0.3, 0.7), "raise": frames(rng, 0.5, 0.8),
         "clap": int(round(count * period)), "lower": frames(rng, 0.5, 0.8), "end": frames(rng, 0.3, 0.7)}
    num_frames = checked_length(sum(d.values()))
    t = np.arange(num_frames, dtype=np.float64)
    standing_joints = rest_joints(body)
    shoulder_y = standing_joints[L_SHOULDER, 1]
    arm = np.linalg.norm(standing_joints[L_SHOULDER] - standing_joints[L_WRIST])
    contact_x = rng.uniform(0.025, 0.035)  # wrist centres; the hands fill the gap
    open_x = rng.uniform(0.12, 0.17)
    if position == "front":
        height = shoulder_y - rng.uniform(0.08, 0.16)
        forward = standing_joints[NECK, 2] + rng.uniform(0.28, 0.34) * arm / 0.53
        closed_target = np.array([contact_x, height, forward])
        open_target = np.array([open_x, height - 0.02, forward - 0.04])
        guess = np.array([50, 20, -40, 80]) * DEG
    else:
        height = standing_joints[HEAD, 1] + rng.uniform(0.2, 0.28) * arm / 0.53
        forward = standing_joints[NECK, 2] + rng.uniform(0.05, 0.12)
        closed_target = np.array([contact_x, height, forward])
        open_target = np.array([open_x + 0.03, height - 0.03, forward])
        guess = np.array([150, 20, 0, 40]) * DEG
    lower = np.array([-10, -10, -90, 0]) * DEG
    upper = np.array([180, 120, 90, 150]) * DEG
    poses = {}
    for side in ("left", "right"):
        mirror = np.array([SIGN[side], 1.0, 1.0])
        closed = solve_arm(body, side, closed_target * mirror, guess, lower, upper)
        # Opening stays close to the clapping pose: the forearms swing apart.
        poses[side] = (closed, solve_arm(body, side, open_target * mirror, closed, lower, upper, regularise=0.1))
    c0 = d["start"] + d["raise"]
    c1 = c0 + d["clap"]
    ready = plateau(num_frames, d["start"], c0, c1, c1 + d["lower"])
    phase = np.clip((t - c0) / period, 0, count)
    together = np.sin(np.pi * phase) ** 2  # 1 at each clap (phase k + 1/2)
    rest = rest_arm(rng)
    track = PoseTrack.standing(num_frames)
    for side in ("left", "right"):
        closed, opened = poses[side]
        hands = opened + (closed - opened) * together[:, None]
        apply_arm(track, side, rest + (hands - rest) * ready[:, None])
    if position == "overhead":
        track.neck_flex(-rng.uniform(5, 12) * DEG * ready)
    else:
        track.neck_flex(rng.uniform(3, 10) * DEG * ready)
    return ActionSample(FAMILY, {"count": count, "position": position}, track)


# --- captions --------------------------------------------------------------------------------------

# Where the hands meet.
_WHERE = {"front": ["in front of {poss} chest", "in front of the body", "in front of {poss} body", "at chest height",
                    "in front of the chest"],
          "overhead": ["above {poss} head", "over the head", "overhead", "high above {poss} head", "above the head"]}


def _words(p: dict, r: np.random.Generator) -> tuple:
    """The params of a clap and the phrases its captions and gerunds draw from `r` (each call draws anew):
    (count, position, where(), times(), claps())."""
    count = count_param(p, "count", 1, 20)
    position = choice(p, "position", ("front", "overhead"))
    return (count, position, lambda: pick(r, _WHERE[position]), lambda: count_times(count, r),
            lambda: count_noun(count, "clap", "claps", "", r))


def phrasings(p: dict, r: np.random.Generator) -> Phrasings:
    """Candidate caption templates true of a clap motion with params `p`."""
    count, position, where, times, claps = _words(p, r)
    lead = {"front": "holds the hands in front and claps", "overhead": "raises the hands over the head and claps"}
    sentences = [f"claps {times()} {where()}", f"claps {{poss}} hands {where()} {times()}", f"does {claps()} {where()}",
                 f"{lead[position]} {times()}", f"claps {{poss}} hands together {times()} {where()}",
                 f"claps, bringing {{poss}} hands together {where()} {times()}", f"gives {claps()} {where()}",
                 f"{where()}, {{subj}} claps {times()}"]
    if count >= 3:
        sentences.append(f"applauds {where()}, clapping {times()}")
    phrases = [f"{claps()} {where()}", f"clapping {where()} {times()}",
               f"{count_noun(count, 'hand clap', 'hand claps', '', r)} {where()}"]
    return Phrasings(sentences, phrases)


def parts(params: dict) -> frozenset:
    """What the action moves: both arms."""
    return frozenset({"left_arm", "right_arm"})


def gerunds(p: dict, r: np.random.Generator) -> list[str]:
    """Participle phrases of a clap with params `p`, for compositions ("clapping {poss} hands three times
    at chest height", "clapping above {poss} head twice")."""
    _, _, where, times, claps = _words(p, r)
    return fitting([lambda: f"clapping {times()} {where()}", lambda: f"clapping {where()} {times()}",
                    lambda: f"clapping {{poss}} hands {where()} {times()}",
                    lambda: f"clapping {{poss}} hands {times()} {where()}", lambda: f"giving {claps()} {where()}",
                    lambda: f"doing {claps()} {where()}",
                    lambda: f"clapping {{poss}} hands together {times()} {where()}"])
