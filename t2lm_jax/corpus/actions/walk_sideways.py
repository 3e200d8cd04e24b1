"""The walk_sideways family: walking sideways, the feet stepping apart and closing, without pauses.

`generate` draws a motion (the gait planner of t2lm_jax/corpus/gait.py), `phrasings` the candidate
templates of its captions (the contract: t2lm_jax/corpus/FAMILIES.md).
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.corpus.body import FPS, SIDES, ActionSample, Body
from t2lm_jax.corpus.gait import MAX_FRAMES, lateral, scale
from t2lm_jax.corpus.phrasing import (
    END_STOP, SPEED_ADJ, SPEED_ADV, SPEED_FRONT, SPEED_PRE, START_STANDING, Phrasings, checked_side, choice,
    count_param, number, pick, short,
)

FAMILY = "walk_sideways"
# Lemmas of which every caption of the family contains at least one.
KEYWORDS = frozenset({"walk", "sideways", "shuffle", "step", "sidestep", "move"})


def _then(adverb: str) -> str:
    """", slowly" after a phrase, or nothing for an empty adverb (no stray comma inside a longer caption)."""
    return f", {adverb}" if adverb else ""


_SIDEWAYS = {"slow": (0.36, 90), "normal": (0.48, 105), "fast": (0.6, 120)}


def generate(rng: np.random.Generator, body: Body) -> ActionSample:
    """Walking sideways: the leading foot steps out to `side`, the other closes, repeatedly; heading
    fixed, hips abduct alternately.

    params: side {"left","right"}, speed {"slow","normal","fast"}, steps (foot steps, even); _speed_mps.
    """
    side = str(rng.choice(SIDES))
    speed_name = str(rng.choice(list(_SIDEWAYS)))
    stride, cadence = _SIDEWAYS[speed_name]
    stride *= scale(body) * rng.uniform(0.9, 1.1)
    step_frames = 60.0 / (cadence * rng.uniform(0.93, 1.07)) * FPS
    pairs_max = int((MAX_FRAMES - 30) / (2 * step_frames))
    num_steps = 2 * int(rng.integers(2, min(pairs_max, 7) + 1))
    track = lateral(rng, body, side, num_steps, stride, step_frames, 0.45 * step_frames, 0, int(rng.integers(8, 12)))
    params = dict(side=side, speed=speed_name, steps=num_steps,
                  _speed_mps=round(float(stride / (2 * step_frames / FPS)), 3))
    return ActionSample(FAMILY, params, track)


# --- captions --------------------------------------------------------------------------------------

def phrasings(p: dict, r: np.random.Generator) -> Phrasings:
    """Candidate caption templates true of a walk_sideways motion with params `p`."""
    side = checked_side(choice(p, "side", ("left", "right")))
    speed = choice(p, "speed", ("slow", "normal", "fast"))
    steps = count_param(p, "steps", 0, 999)

    def adv():  # not "with quick steps": these captions say "steps" already
        return pick(r, [a for a in SPEED_ADV[speed] if "steps" not in a])

    def adj():
        return pick(r, SPEED_ADJ[speed])

    def to_side():
        return pick(r, [f"to the {side}/NOUN", f"to the {side}/NOUN", f"toward the {side}/NOUN", f"{side}ward"])

    sentences = [f"walks sideways {to_side()} {adv()}", f"{pick(r, SPEED_PRE[speed])} moves sideways {to_side()}",
                 f"walks {to_side()} {adv()}, stepping sideways", f"shuffles sideways {to_side()} {adv()}",
                 f"steps/VERB sideways {to_side()} {adv()}", f"sidesteps {to_side()} {adv()}",
                 f"moves {side}ward {adv()}, walking sideways",
                 f"facing forward, {{subj}} walks sideways {to_side()} {adv()}",
                 f"{pick(r, SPEED_FRONT[speed])}, {{subj}} walks sideways {to_side()}",
                 f"keeps walking sideways {to_side()} {adv()} without pausing",
                 f"moves sideways {to_side()} continuously{_then(adv())}", f"shuffles {to_side()} {adv()}"]
    phrases = [f"a {adj()} sideways/ADJ walk {to_side()}", f"walking sideways {to_side()} {adv()}",
               f"sidestepping {to_side()} {adv()}",
               f"shuffling sideways {to_side()} {adv()}, in one continuous movement"]
    if 2 <= steps <= 14:
        how_many = number(steps, r)
        sentences.append(f"takes {how_many} {adj()} sideways/ADJ steps/NOUN {to_side()}")
        phrases.append(f"{how_many} {adj()} sideways/ADJ steps/NOUN {to_side()}")
    return Phrasings(sentences, phrases)


def gerunds(p: dict, r: np.random.Generator) -> list[str]:
    """Participle phrases of a walk_sideways motion with params `p`, for compositions ("walking sideways to
    the left", "shuffling to the right")."""
    side = checked_side(choice(p, "side", ("left", "right")))
    speed = choice(p, "speed", ("slow", "normal", "fast"))
    steps = count_param(p, "steps", 0, 999)

    def adv():  # not "with quick steps", as in the captions
        return pick(r, [a for a in SPEED_ADV[speed] if "steps" not in a])

    def to_side():
        return pick(r, [f"to the {side}/NOUN", f"to the {side}/NOUN", f"toward the {side}/NOUN", f"{side}ward"])

    candidates = [f"walking sideways {to_side()} {adv()}", f"shuffling sideways {to_side()} {adv()}",
                  f"sidestepping {to_side()} {adv()}", f"{pick(r, SPEED_PRE[speed])} moving sideways {to_side()}",
                  f"stepping sideways {to_side()} {adv()}", f"shuffling {to_side()} {adv()}",
                  f"moving sideways {side}ward {adv()}"]
    if 2 <= steps <= 14:
        candidates.append(f"taking {number(steps, r)} {pick(r, SPEED_ADJ[speed])} sideways/ADJ steps/NOUN {to_side()}")
    return short(candidates)


def caption_frames(params: dict) -> tuple[list, list]:
    """Start and end frames of long captions: from standing, and the walk comes to a stop."""
    return list(START_STANDING), list(END_STOP)
