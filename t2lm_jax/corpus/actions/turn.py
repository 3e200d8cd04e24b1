"""The turn family: turning in place by stepping.

`generate` draws a motion (the gait planner of t2lm_jax/corpus/gait.py), `phrasings` the candidate
templates of its captions (the contract: t2lm_jax/corpus/FAMILIES.md).
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d

from t2lm_jax.corpus.body import SIDES, ActionSample, Body
from t2lm_jax.corpus.gait import MAX_FRAMES, MIN_FRAMES, SIGN, Plan, Swing, build, ease, scale, trunk, turning_stances
from t2lm_jax.corpus.phrasing import (
    CLOCKWISE, GERUND_WORDS, Phrasings, checked_side, choice, shuffled, turn_nouns, turn_phrases,
)

FAMILY = "turn"
# Lemmas of which every caption of the family contains at least one.
KEYWORDS = frozenset({"turn", "rotate", "rotation", "pivot", "spin"})


def generate(rng: np.random.Generator, body: Body) -> ActionSample:
    """Turning in place by stepping: the foot on the turning side opens, the other follows, each
    step turning ~30-40 deg, while the heading changes smoothly by angle_deg.

    params: side {"left","right"}, angle_deg one of 45, 90, 135, 180, 270, 360.
    """
    side = str(rng.choice(SIDES))
    angle = int(rng.choice([45, 90, 135, 180, 270, 360]))
    body_scale = scale(body)
    sign = SIGN[side]
    per_step = rng.uniform(30, 40)
    num_steps = max(2, int(np.ceil(angle / per_step)) + 1)
    step_frames = rng.uniform(8.5, 11.0)
    swing_frames = 0.6 * step_frames
    start_rest, end_rest = int(rng.integers(6, 12)), int(rng.integers(8, 12))
    while start_rest + end_rest + num_steps * step_frames + 4 > MAX_FRAMES:
        step_frames *= 0.95
        swing_frames = 0.6 * step_frames
    landings = start_rest + swing_frames + step_frames * np.arange(num_steps)
    num_frames = int(np.ceil(landings[-1])) + end_rest
    t = np.arange(num_frames, dtype=np.float64)
    turn_start, turn_end = start_rest - 1.0, landings[-1] - 0.3 * step_frames
    progress = (t - turn_start) / (turn_end - turn_start)
    heading = sign * np.deg2rad(angle) * ease(progress)
    half_width = 0.085 * body_scale
    ankle_back = 0.03 * body_scale
    stances = turning_stances(heading, landings, swing_frames, step_frames, side, half_width, ankle_back,
                              push_pitch=0.25, land_pitch=0.1, step_knee=lambda f: np.full(np.shape(f), 0.12))
    # the pelvis leans toward the supporting foot
    support = np.zeros(num_frames)
    for index, foot in enumerate(SIDES):
        for st in stances[foot]:
            support[st.land: st.off + 1] += 1.0 if foot == "left" else -1.0
    sway = gaussian_filter1d(support, 0.3 * step_frames, mode="nearest") * 0.015 * body_scale
    root_xz = np.stack([sway * np.cos(heading), -sway * np.sin(heading)], -1)
    pelvis = np.zeros((num_frames, 3))
    swing = {foot: Swing(height=0.04 * body_scale, peak=0.45, clearance=0.02 * body_scale) for foot in SIDES}
    plan = Plan(root_xz=root_xz, heading=heading, stances=stances, pelvis_angles=pelvis, swing=swing, smooth=1.5)
    track, _ = build(plan, body)
    trunk(track, lean=0.02)
    track.neck_twist(0.15 * sign * np.sin(np.pi * np.clip(progress, 0, 1)))  # look into the turn
    for arm in SIDES:
        track.shoulder_abduct(arm, 0.08)
        track.elbow_flex(arm, 0.3)
    track = track.held_to(MIN_FRAMES)
    return ActionSample(FAMILY, dict(side=side, angle_deg=angle, _steps=num_steps), track)


# --- captions --------------------------------------------------------------------------------------

def phrasings(p: dict, r: np.random.Generator) -> Phrasings:
    """Candidate caption templates true of a turn motion with params `p`."""
    side = checked_side(choice(p, "side", ("left", "right")))
    deg = int(choice(p, "angle_deg", (45, 90, 135, 180, 270, 360)))
    turns = shuffled(r, turn_phrases(side, deg, r))
    nouns = shuffled(r, turn_nouns(side, deg, r))

    def tp(k):
        return turns[k % len(turns)]

    def tn(k):
        return nouns[k % len(nouns)]

    sentences = [f"turns {tp(0)}", f"turns in place {tp(1)}", f"pivots {tp(2)}", f"turns on the spot {tp(3)}",
                 f"rotates {tp(4)} while standing", f"makes {tn(0)} in place", f"does {tn(1)}",
                 f"staying in place, {{subj}} turns {tp(5)}", f"steps/VERB in place, turning {tp(6)}",
                 f"rotates {{poss}} body {tp(7)}", f"performs {tn(2)}", f"pivots in place, making {tn(3)}"]
    phrases = [tn(4), f"{tn(5)} in place", f"turning {tp(8)}", f"pivoting {tp(9)}"]
    if deg == 360:
        sentences += [f"spins all the way around to the {side}/NOUN", f"spins around once {CLOCKWISE[side]}"]
        phrases.append(f"a full spin {CLOCKWISE[side]}")
    return Phrasings(sentences, phrases)


def gerunds(p: dict, r: np.random.Generator) -> list[str]:
    """Participle phrases of a turn with params `p`, for compositions ("turning to the right by ninety
    degrees", "pivoting left", "making a quarter turn in place")."""
    side = checked_side(choice(p, "side", ("left", "right")))
    deg = int(choice(p, "angle_deg", (45, 90, 135, 180, 270, 360)))
    # the turn phrases short enough for each frame (word counts are the same for either side)
    turns = [t for t in shuffled(r, turn_phrases(side, deg, r)) if "turning" not in t]
    nouns = shuffled(r, turn_nouns(side, deg, r))

    def fit(options, room, k):
        fitting = [o for o in options if len(o.split()) <= room]
        return fitting[k % len(fitting)] if fitting else None

    frames = [("turning {}", turns, 0), ("pivoting {}", turns, 1), ("rotating {}", turns, 2),
              ("turning in place {}", turns, 3), ("turning on the spot {}", turns, 4), ("making {} in place", nouns, 0),
              ("doing {}", nouns, 1), ("making {}", nouns, 2), ("performing {}", nouns, 3)]
    candidates = []
    for frame, options, k in frames:
        phrase = fit(options, GERUND_WORDS - len(frame.split()) + 1, k)
        if phrase is not None:
            candidates.append(frame.format(phrase))
    if deg == 360:
        candidates += [f"spinning all the way around to the {side}/NOUN",
                       f"spinning all the way around {CLOCKWISE[side]}"]
    return list(dict.fromkeys(candidates))
