"""The side_step family: discrete steps to one side, then standing.

`generate` draws a motion (the gait planner of t2lm_jax/corpus/gait.py), `phrasings` the candidate
templates of its captions (the contract: t2lm_jax/corpus/FAMILIES.md).
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.corpus.body import SIDES, ActionSample, Body
from t2lm_jax.corpus.gait import MIN_FRAMES, lateral, scale
from t2lm_jax.corpus.phrasing import Phrasings, checked_side, choice, count_param, count_times, number, pick

FAMILY = "side_step"
# Lemmas of which every caption of the family contains at least one.
KEYWORDS = frozenset({"step", "sidestep"})


def generate(rng: np.random.Generator, body: Body) -> ActionSample:
    """Discrete side steps: the foot on `side` steps out, the other closes beside it, a short pause,
    `steps` times; then standing.

    params: side {"left","right"}, steps 1..4; _step_m.
    """
    side = str(rng.choice(SIDES))
    steps = int(rng.integers(1, 5))
    stride = rng.uniform(0.28, 0.42) * scale(body)
    step_frames = rng.uniform(9, 12)
    track = lateral(rng, body, side, 2 * steps, stride, step_frames, 0.6 * step_frames, int(rng.integers(3, 9)),
                    int(rng.integers(10, 16)))
    track = track.held_to(MIN_FRAMES)
    return ActionSample(FAMILY, dict(side=side, steps=steps, _step_m=round(float(stride), 3)), track)


# --- captions --------------------------------------------------------------------------------------

def _words(p: dict, r: np.random.Generator) -> tuple:
    """The params of a side_step motion and the phrases its captions and gerunds draw from `r` (each call
    draws anew): (side, steps, to_side(), times(), how_many())."""
    side = checked_side(choice(p, "side", ("left", "right")))
    steps = count_param(p, "steps", 1, 9)
    return (side, steps, lambda: pick(r, [f"to the {side}/NOUN", f"to the {side}/NOUN", f"toward the {side}/NOUN"]),
            lambda: count_times(steps, r), lambda: number(steps, r))


def phrasings(p: dict, r: np.random.Generator) -> Phrasings:
    """Candidate caption templates true of a side_step motion with params `p`."""
    side, steps, to_side, times, how_many = _words(p, r)
    if steps == 1:
        sentences = [f"takes a step {to_side()}", f"steps/VERB {to_side()} once", f"sidesteps once {to_side()}",
                     f"takes a single step {to_side()} and stands", f"steps/VERB sideways {to_side()} one time",
                     f"makes one sidestep/NOUN {to_side()}", f"steps/VERB {side}ward once",
                     f"moves one step {to_side()}"]
        phrases = [f"a step {to_side()}", f"a single sidestep/NOUN {to_side()}", f"one side step/NOUN {side}ward"]
        return Phrasings(sentences, phrases)
    sentences = [f"takes {how_many()} steps/NOUN {to_side()}", f"steps/VERB {to_side()} {times()}",
                 f"sidesteps {times()} {to_side()}", f"takes {how_many()} side steps/NOUN {to_side()}",
                 f"steps/VERB sideways {times()} {to_side()}",
                 f"takes {how_many()} steps/NOUN {to_side()}, pausing after each one",
                 f"moves {how_many()} steps/NOUN {side}ward", f"{to_side()}, {{subj}} takes {how_many()} sidesteps/NOUN",
                 f"makes {how_many()} sidesteps/NOUN {to_side()}"]
    phrases = [f"{how_many()} steps/NOUN {to_side()}", f"{how_many()} sidesteps/NOUN {to_side()}",
               f"{how_many()} side steps/NOUN {side}ward", f"stepping sideways {to_side()} {times()}",
               f"{how_many()} separate steps/NOUN {to_side()}"]
    return Phrasings(sentences, phrases)


def gerunds(p: dict, r: np.random.Generator) -> list[str]:
    """Participle phrases of a side_step motion with params `p`, for compositions ("taking two steps to the
    left", "stepping to the right once")."""
    side, steps, to_side, times, how_many = _words(p, r)
    if steps == 1:
        return [f"taking a step {to_side()}", f"stepping {to_side()} once", f"sidestepping once {to_side()}",
                f"taking a single step {to_side()}", f"stepping sideways {to_side()} one time",
                f"stepping {side}ward once", f"making one sidestep/NOUN {to_side()}"]
    # at most eight words: "sidestepping a couple of times toward the left"
    return [f"taking {how_many()} steps/NOUN {to_side()}", f"stepping {to_side()} {times()}",
            f"sidestepping {times()} {to_side()}", f"taking {how_many()} side steps/NOUN {to_side()}",
            f"taking {how_many()} sidesteps/NOUN {to_side()}", f"stepping sideways {how_many()} times {to_side()}",
            f"stepping {side}ward {times()}"]
