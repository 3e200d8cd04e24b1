"""The stand family: a person standing in place, relaxed or shifting the weight from one leg to the other.

A person told to stand still does not freeze: the body sways slowly over the feet (quiet-standing
postural sway is a few millimetres to about a centimetre, mostly forward-backward, at 0.1-0.4 Hz),
the chest rises and falls with breathing (12-18 breaths a minute), the head may glance to one side
and back, and the arms hang relaxed. A weight shift ("contrapposto") moves the pelvis 4-5.5 cm over
one foot in about a second; the hip of the unloaded leg drops 4-7 degrees and its knee bends
15-25 degrees while both feet stay flat; the weight stays there for one to two seconds and moves to
the other foot. Both feet stay planted throughout, so this clip is also the calm lower body of
compositions ("stands still and waves") and the idle filler between sentences; it starts and ends in
the neutral stance (sway and shifts fade in and out).

`generate` builds the legs with the gait planner (t2lm_jax/corpus/gait.py: both feet flat for the
whole clip, the pelvis path and obliquity planned, the legs solved), `phrasings` gives the captions.
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.corpus.body import FPS, SIDES, ActionSample, Body
from t2lm_jax.corpus.gait import MAX_FRAMES, MIN_FRAMES, SIGN, Plan, Stance, Swing, build, scale, trunk
from t2lm_jax.corpus.phrasing import Phrasings, choice
from t2lm_jax.corpus.poses import DEG, apply_arm, checked_length, fit_length, frames, keys, plateau, rest_arm
from t2lm_jax.families.stand import SPEC

FAMILY = "stand"
# Lemmas of which every caption of the family contains at least one.
KEYWORDS = frozenset({"stand", "stay", "remain", "wait"})
LEXICON = """
wait = VERB
waits wait VERB
waiting wait VERB
idle = ADJ
quietly = ADV
just = ADV
weight = NOUN
shift = VERB
shifts shift VERB
shifting shift VERB
between = ADP
seconds second NOUN
briefly = ADV
relaxed = ADJ
"""

SWAY_AP_M = (0.004, 0.009)          # forward-backward sway amplitude (m, reference body)
SWAY_ML_M = (0.002, 0.005)          # side-to-side sway amplitude (m)
SWAY_HZ = (0.1, 0.4)                # sway frequencies
SHIFT_M = (0.04, 0.055)             # pelvis shift over the loaded foot (m)
SHIFT_OBLIQUITY_DEG = (4.0, 7.0)    # the unloaded side's hip drops this much
BREATH_S = (3.3, 5.0)               # seconds per breath
GLANCE_DEG = (10.0, 22.0)           # a glance to one side (neck twist)
SHORT_S = 4.0                       # clips shorter than this are "a moment", longer ones "a few seconds"


def _sway(rng: np.random.Generator, num_frames: int, amplitude: float) -> np.ndarray:
    """[T] slow sway: two sinusoids of random frequency and phase, peak about `amplitude`."""
    t = np.arange(num_frames) / FPS
    total = np.zeros(num_frames)
    for weight in (1.0, rng.uniform(0.3, 0.7)):
        total += weight * np.sin(2 * np.pi * rng.uniform(*SWAY_HZ) * t + rng.uniform(0, 2 * np.pi))
    return amplitude * total / max(float(np.abs(total).max()), 1e-9)


def _shift_keys(rng: np.random.Generator) -> tuple[list, int, str]:
    """Keys (frame, -1..1: +1 on the left foot) of the weight shifts, the clip length, the first side."""
    first = str(rng.choice(SIDES))
    visits = int(rng.integers(2, 4))  # feet loaded in turn: first, other (, first)
    d = {"start": frames(rng, 0.4, 0.9)}
    for i in range(visits):
        d[f"move{i}"] = frames(rng, 0.7, 1.1)
        d[f"hold{i}"] = frames(rng, 0.8, 2.0)
    d["back"] = frames(rng, 0.7, 1.1)
    d["end"] = frames(rng, 0.4, 0.9)
    d = fit_length(d, fixed=[name for name in d if not name.startswith("hold")])  # shorter holds if need be
    cursor = d["start"]
    shift_keys = [(0, 0.0), (cursor, 0.0)]
    for i in range(visits):
        value = SIGN[first] * (1.0 if i % 2 == 0 else -1.0)
        cursor += d[f"move{i}"]
        shift_keys.append((cursor, value))
        cursor += d[f"hold{i}"]
        shift_keys.append((cursor, value))
    cursor += d["back"]
    shift_keys.append((cursor, 0.0))
    return shift_keys, cursor + d["end"], first


def generate(rng: np.random.Generator, body: Body) -> ActionSample:
    """Standing in place, both feet planted the whole time, arms hanging relaxed.

    params: posture {"relaxed","weight_shift"} ("relaxed": postural sway, breathing, maybe a glance;
    "weight_shift": the weight moves over one foot, then the other (2-3 times), then back to both);
    _seconds (clip length), _glance {"left","right",None} (the head glances to that side and back),
    _first_foot {"left","right",None} (weight_shift: the foot loaded first).
    Lengths: relaxed 41..196 frames (2-9.8 s), weight_shift about 4.5-9.6 s.
    """
    posture = str(rng.choice(SPEC.attributes["posture"]))
    body_scale = scale(body)
    if posture == "weight_shift":
        shift_keys, num_frames, first = _shift_keys(rng)
    else:
        num_frames, first = int(rng.integers(MIN_FRAMES, MAX_FRAMES + 1)), None
    num_frames = checked_length(num_frames)
    ramp = min(12, num_frames // 4)
    calm = plateau(num_frames, 0, ramp, num_frames - 1 - ramp, num_frames - 1)  # sway fades in and out
    shift = keys(num_frames, shift_keys) if posture == "weight_shift" else np.zeros(num_frames)

    half_width = rng.uniform(0.075, 0.095) * body_scale
    ankle_back = 0.03 * body_scale
    root_x = (_sway(rng, num_frames, rng.uniform(*SWAY_ML_M) * body_scale) * calm
              + rng.uniform(*SHIFT_M) * body_scale * shift)
    root_z = _sway(rng, num_frames, rng.uniform(*SWAY_AP_M) * body_scale) * calm
    pelvis = np.zeros((num_frames, 3))
    pelvis[:, 2] = rng.uniform(*SHIFT_OBLIQUITY_DEG) * DEG * shift  # Rz +: the right hip drops (weight on the left)
    pelvis[:, 1] = rng.uniform(-2.0, 2.0) * DEG * shift            # and the pelvis turns a little with it
    stances = {side: [Stance(0, num_frames - 1, SIGN[side] * half_width, -ankle_back,
                             SIGN[side] * rng.uniform(0.05, 0.12))] for side in SIDES}
    swing = {side: Swing() for side in SIDES}  # no swings: both feet stay down
    plan = Plan(root_xz=np.stack([root_x, root_z], -1), heading=np.zeros(num_frames), stances=stances,
                pelvis_angles=pelvis, swing=swing, smooth=1.0)
    track, _ = build(plan, body)
    trunk(track, lean=rng.uniform(0.0, 0.03))

    # Breathing: the chest lifts (a little spine extension, shoulders up) and settles.
    t = np.arange(num_frames) / FPS
    breath = 0.5 - 0.5 * np.cos(2 * np.pi * t / rng.uniform(*BREATH_S) + rng.uniform(0, 2 * np.pi))
    track.spine_flex(-rng.uniform(0.4, 0.9) * DEG * breath)
    for side in SIDES:
        track.collar_raise(side, rng.uniform(0.6, 1.4) * DEG * breath)
    # The head drifts a little and may glance to one side and back.
    track.neck_flex(rng.uniform(-3, 5) * DEG + _sway(rng, num_frames, rng.uniform(0.5, 1.5) * DEG) * calm)
    glance = None
    turn, hold = frames(rng, 0.5, 0.8), frames(rng, 0.5, 1.5)
    room = num_frames - 2 * ramp - 2 * turn - hold  # the glance fits between the calm ends
    if room >= 0 and rng.random() < 0.5:
        glance = str(rng.choice(SIDES))
        start = ramp + int(rng.integers(0, room + 1))
        look = plateau(num_frames, start, start + turn, start + turn + hold, start + 2 * turn + hold)
        track.neck_twist(SIGN[glance] * rng.uniform(*GLANCE_DEG) * DEG * look)
    # The arms hang relaxed, each in its own slightly different pose.
    for side in SIDES:
        apply_arm(track, side, rest_arm(rng))
    params = {"posture": posture, "_seconds": round(num_frames / FPS, 2), "_glance": glance, "_first_foot": first}
    return ActionSample(FAMILY, params, track)


# --- captions --------------------------------------------------------------------------------------

_STILL = ["stands still", "stands in place", "remains standing", "stays still", "waits, standing",
          "stands idle", "stands without moving", "stands still and waits", "stands quietly in place",
          "stands on the spot", "stays standing in one place", "just stands there", "remains standing in place",
          "stays in place, standing still", "waits in one spot", "stands relaxed in one place"]
_STILL_PHRASES = ["standing still", "a person standing in place", "standing idle", "standing in one place",
                  "standing still on the spot", "waiting, standing still"]
_SHIFT = ["stands in place, shifting {poss} weight from one foot to the other",
          "stands still and shifts {poss} weight from one leg to the other",
          "shifts {poss} weight from side/NOUN to side/NOUN while standing",
          "stands and shifts {poss} weight between {poss} feet",
          "stands in place, moving {poss} weight from foot to foot",
          "waits in place, shifting {poss} weight from leg to leg",
          "stands on the spot and shifts {poss} weight onto one leg, then the other",
          "while standing, {subj} shifts {poss} weight from one foot to the other",
          "remains standing, shifting {poss} weight between {poss} legs",
          "stays in place and shifts {poss} weight from foot to foot"]
_SHIFT_PHRASES = ["standing and shifting weight from foot to foot",
                  "standing, shifting weight from one leg to the other",
                  "a person standing in place, shifting weight", "standing in place, shifting weight between the feet"]


def phrasings(p: dict, r: np.random.Generator) -> Phrasings:
    """Candidate caption templates true of a standing motion with params `p`."""
    posture = choice(p, "posture", SPEC.attributes["posture"])
    if posture == "relaxed":
        return Phrasings(list(_STILL), list(_STILL_PHRASES))
    return Phrasings(list(_SHIFT), list(_SHIFT_PHRASES))


def gerunds(p: dict, r: np.random.Generator) -> list[str]:
    """Participle phrases of the motion, for compositions ("... while standing still")."""
    posture = choice(p, "posture", SPEC.attributes["posture"])
    if posture == "relaxed":
        return ["standing still", "standing in place", "standing on the spot", "staying still",
                "standing without moving", "standing idle"]
    return ["standing and shifting {poss} weight from foot to foot",
            "standing still, shifting {poss} weight from one leg to the other",
            "standing in place, shifting {poss} weight"]


def caption_frames(p: dict) -> tuple[list, list]:
    """Start and end frames of long captions: how long the person stands (a moment, or a few seconds),
    and that the feet never move."""
    seconds = float(p.get("_seconds", SHORT_S))
    starts = ["for a moment,", "briefly,"] if seconds < SHORT_S else ["for a few seconds,", "for several seconds,"]
    return starts, ["without taking a step", "without moving from the spot"]
