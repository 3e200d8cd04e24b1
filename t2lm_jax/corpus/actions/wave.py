"""The wave family: waving one raised hand or both.

`generate` draws a motion (the poses of t2lm_jax/corpus/poses.py), `phrasings` the candidate
templates of its captions (the contract: t2lm_jax/corpus/FAMILIES.md).
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.corpus.body import FPS, ActionSample, Body, PoseTrack
from t2lm_jax.corpus.phrasing import (
    Phrasings, choice, count_noun, count_param, count_times, fitting, limb, with_limb,
)
from t2lm_jax.corpus.poses import DEG, SIGN, apply_arm, checked_length, frames, plateau, rest_arm

FAMILY = "wave"
# Lemmas of which every caption of the family contains at least one.
KEYWORDS = frozenset({"wave"})


def generate(rng: np.random.Generator, body: Body) -> ActionSample:
    """Waving a raised hand (or both) side to side: upper arm out and up, elbow bent, forearm up.

    params: hand {"left","right","both"}, count int 2..5 (side-to-side waves).
    """
    hand = str(rng.choice(["left", "right", "both"]))
    count = int(rng.integers(2, 6))
    period = FPS / rng.uniform(1.4, 2.0)  # frames per wave
    d = {"start": frames(rng, 0.3, 0.7), "raise": frames(rng, 0.5, 0.8),
         "wave": int(round(count * period)), "lower": frames(rng, 0.5, 0.8), "end": frames(rng, 0.3, 0.7)}
    num_frames = checked_length(sum(d.values()))
    t = np.arange(num_frames, dtype=np.float64)
    w0 = d["start"] + d["raise"]
    w1 = w0 + d["wave"]
    up = plateau(num_frames, d["start"], w0, w1, w1 + d["lower"])
    lead = plateau(num_frames, d["start"], w0 - 0.35 * d["raise"], w1 + 0.35 * d["lower"], w1 + d["lower"])
    # Oscillation: whole cycles between w0 and w1, faded in and out over a quarter wave.
    fade = plateau(num_frames, w0 - 0.1 * period, w0 + 0.25 * period, w1 - 0.25 * period, w1 + 0.1 * period)
    swing = np.sin(2 * np.pi * (t - w0) / period) * fade
    abduct = rng.uniform(100, 125) * DEG
    raised = np.array([rng.uniform(5, 20) * DEG, abduct, rng.uniform(80, 95) * DEG,
                       np.clip(178 * DEG - abduct + rng.uniform(-6, 6) * DEG, 55 * DEG, 85 * DEG)])
    amplitude = rng.uniform(15, 25) * DEG
    rest = rest_arm(rng)
    track = PoseTrack.standing(num_frames)
    sides = ("left", "right") if hand == "both" else (hand,)
    for side in ("left", "right"):
        if side in sides:
            pose = rest + (raised - rest) * up[:, None]
            # The elbow bends and the arm turns out early in the raise: the hand comes up first.
            pose[:, 2:] = rest[2:] + (raised[2:] - rest[2:]) * lead[:, None]
            pose[:, 3] += amplitude * swing
            pose[:, 1] += 0.25 * amplitude * swing
        else:
            pose = np.broadcast_to(rest, (num_frames, 4))
        apply_arm(track, side, pose)
    if hand != "both":  # the trunk leans a touch away from the raised arm
        track.spine_side(-SIGN[hand] * rng.uniform(2, 5) * DEG * up)
        track.neck_flex(rng.uniform(-6, 0) * DEG * up)
    return ActionSample(FAMILY, {"hand": hand, "count": count}, track)


# --- captions --------------------------------------------------------------------------------------

def _words(p: dict, r: np.random.Generator) -> tuple:
    """The params of a wave and the phrases its captions and gerunds draw from `r` (each call draws anew):
    (hand, count, times(), hand(), arm(), with_hand(), waves())."""
    hand = choice(p, "hand", ("left", "right", "both"))
    count = count_param(p, "count", 1, 20)
    return (hand, count, lambda: count_times(count, r), lambda: limb(hand, r, "hand", "hands"),
            lambda: limb(hand, r, "arm", "arms"), lambda: with_limb(hand, r, "hand", "hands"),
            lambda: count_noun(count, "wave", "waves", "", r))


def phrasings(p: dict, r: np.random.Generator) -> Phrasings:
    """Candidate caption templates true of a wave motion with params `p`."""
    hand, count, times, hand_, arm_, with_hand, waves = _words(p, r)
    it = "them" if hand == "both" else "it"
    sentences = [f"waves {with_hand()} {times()}", f"waves {hand_()} {times()}", f"raises {arm_()} and waves {times()}",
                 f"waves {times()} {with_hand()}", f"waves hello {with_hand()} {times()}",
                 f"waves goodbye {with_hand()}, {times()}", f"waves at someone {with_hand()} {times()}",
                 f"greets someone by waving {hand_()} {times()}", f"{with_hand()}, {{subj}} waves {times()}",
                 f"lifts {arm_()} and waves {it} from side/NOUN to side/NOUN {times()}",
                 f"waves {hand_()} back and forth {times()}", f"gives {waves()} {with_hand()}"]
    phrases = [f"{waves()} {with_hand()}", f"{waves()} of {hand_()}", f"waving {hand_()} {times()}"]
    return Phrasings(sentences, phrases)


def parts(params: dict) -> frozenset:
    """What the action moves: the waving arm, or both."""
    hand = choice(params, "hand", ("left", "right", "both"))
    return frozenset({"left_arm", "right_arm"}) if hand == "both" else frozenset({f"{hand}_arm"})


def gerunds(p: dict, r: np.random.Generator) -> list[str]:
    """Participle phrases of a wave with params `p`, for compositions ("waving {poss} right hand twice",
    "waving three times with the left hand")."""
    _, _, times, hand_, arm_, with_hand, waves = _words(p, r)
    return fitting([lambda: f"waving {hand_()} {times()}", lambda: f"waving {times()} {with_hand()}",
                    lambda: f"waving {with_hand()} {times()}", lambda: f"waving hello {with_hand()} {times()}",
                    lambda: f"waving {hand_()} back and forth {times()}",
                    lambda: f"raising {arm_()} and waving {times()}",
                    lambda: f"giving {waves()} {with_hand()}", lambda: f"waving goodbye {times()} {with_hand()}",
                    lambda: f"waving {hand_()} from side/NOUN to side/NOUN {times()}"])
