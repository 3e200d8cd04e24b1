"""The skip family: skipping forward, a step-hop on each foot in turn.

`generate` draws a motion (the gait planner of t2lm_jax/corpus/gait.py), `phrasings` the candidate
templates of its captions (the contract: t2lm_jax/corpus/FAMILIES.md).

Biomechanics used (adult, 20 fps). A skip is a step and a hop on the same foot: the foot lands from a step,
the knee flexes ~25 deg and the foot pushes off from the forefoot into a short flight (0.15-0.2 s, the pelvis
rising ~3-5 cm), lands again on its forefoot (the hop) while the other leg swings through with the knee driven
up to 60-75 deg of hip flexion, and the other foot steps down in front: the contacts of one foot come in
pairs (step, hop), the rhythm long-short (step to hop ~0.35-0.45 s, hop to the next step ~0.15-0.2 s). One
step-hop takes 0.5-0.65 s (about two a second), the body travels 0.95-1.2 m/s (slow) or 1.45-1.75 m/s (fast),
the trunk leans ~3 deg forward and the arms swing wide opposite to the legs (the arm opposite the lifted knee
comes up in front). The clip starts standing, a walking step leads into the first step-hop, and after the
last hop the other foot steps down beside the hopping foot and the body comes to a stop.
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.corpus.body import FPS, SIDES, ActionSample, Body, smoothstep
from t2lm_jax.corpus.gait import (
    MAX_FRAMES, SIGN, STAND_KNEE, Leg, Plan, Stance, Swing, apply, arm_swing, build, rx, scale, skew_bump, trunk,
)
from t2lm_jax.corpus.phrasing import END_STOP, START_STANDING, Phrasings, choice, pick

FAMILY = "skip"
# Lemmas of which every caption of the family contains at least one.
KEYWORDS = frozenset({"skip"})
# Words of these captions that t2lm_jax/corpus/lexicon.txt lacks (and no other module lists: "happily"
# comes from the dance module's LEXICON).
LEXICON = """
skip = VERB,NOUN
skips skip VERB,NOUN
skipping skip VERB
joyfully = ADV
along = ADV,ADP
playfully = ADV
merrily = ADV
springy = ADJ
"""

SPEEDS = ("slow", "fast")
OTHER = {"left": "right", "right": "left"}
# pelvis speed (m/s, reference body) and frames of one step-hop per speed
_PACE = {"slow": ((0.95, 1.2), (12, 13)), "fast": ((1.45, 1.75), (10, 11))}
FLIGHT = 4                 # frames of the hop's flight ...
HOP_CONTACT = {10: 3, 11: 3, 12: 4, 13: 4}  # ... and of the hop's contact, per step-hop frames (the rest: the step)
FIRST_SWING = 7            # frames of the walking step that leads in
KNEE_UP_DEG = (60.0, 75.0)  # hip flexion of the swinging leg during the hop
STEP_KNEE = 0.45           # stance knee bend (rad) of the stepping contact ...
HOP_KNEE = 0.5             # ... and of the hop landing


def generate(rng: np.random.Generator, body: Body) -> ActionSample:
    """Skipping forward (step-hops on alternate feet) from standing to standing.

    params: speed {"slow","fast"}; _speed_mps (pelvis speed), _skips (step-hops).
    """
    speed_name = str(rng.choice(SPEEDS))
    return skip_with(rng, body, speed_name)


def skip_with(rng: np.random.Generator, body: Body, speed_name: str) -> ActionSample:
    """Skipping at the given speed name; everything else drawn from `rng`."""
    (v_lo, v_hi), periods = _PACE[speed_name]
    body_scale = scale(body)
    speed = rng.uniform(v_lo, v_hi) * body_scale
    period = int(rng.choice(periods))
    flight = FLIGHT
    step_frames = period - FLIGHT - HOP_CONTACT[period]
    start_rest, end_rest = int(rng.integers(8, 12)), int(rng.integers(8, 12))
    units_max = (MAX_FRAMES - start_rest - end_rest - FIRST_SWING - 14) // period
    units = int(rng.integers(4, min(units_max, 9) + 1))
    lead = str(rng.choice(SIDES))
    half_width, ankle_back = 0.075 * body_scale, 0.03 * body_scale
    first = start_rest + FIRST_SWING
    close_land = first + units * period + 2      # the closing step lands beside the last hopping foot
    num_frames = close_land + end_rest + 1
    t = np.arange(num_frames, dtype=np.float64)

    # the pelvis speeds up over the leading step and slows down over the last step-hop
    up = smoothstep((t - start_rest + 1) / (FIRST_SWING + 0.6 * period))
    down = smoothstep((close_land - 1 - t) / (1.2 * period))
    going = np.minimum(up, down)
    root_z = np.concatenate([[0.0], np.cumsum(speed * going[1:]) / FPS])

    def foot_z(a, b):  # a contact's foot sits under the pelvis at the contact's middle
        return float(np.interp(0.5 * (a + b), t, root_z)) - ankle_back

    stances = {side: [Stance(0, start_rest, SIGN[side] * half_width, -ankle_back, SIGN[side] * 0.06)]
               for side in SIDES}
    stances[lead][0].push_frames, stances[lead][0].push_pitch = 3, 0.5
    legs = {side: Leg(body, side) for side in SIDES}
    hold = {side: np.zeros((num_frames, 3)) for side in SIDES}
    weight = {side: np.zeros(num_frames) for side in SIDES}
    pitch = {side: np.zeros(num_frames) for side in SIDES}
    knee_up = np.deg2rad(rng.uniform(*KNEE_UP_DEG))
    for k in range(units):
        side, free = (lead, OTHER[lead]) if k % 2 == 0 else (OTHER[lead], lead)
        land = first + k * period
        off = land + step_frames
        hop = off + flight
        hop_off = land + period + 1             # one frame of double support with the next step
        if k == 0:                              # the trailing foot leaves as the first step lands
            stances[free][-1].off = land + 1
            stances[free][-1].push_frames, stances[free][-1].push_pitch = 2, 0.6
        def step_knee(f, a=land, b=off):  # the knee bends through the stepping contact ...
            return STAND_KNEE + STEP_KNEE * np.sin(np.pi * np.clip((f - a) / (b - a), 0, 1))

        def hop_knee(f, a=hop, b=hop_off):  # ... and absorbs the hop's landing
            return STAND_KNEE + HOP_KNEE * np.sin(np.pi * np.clip((f - a) / (b - a + 2), 0, 1))

        x = SIGN[side] * half_width
        stances[side].append(Stance(land, off, x, foot_z(land, off), SIGN[side] * 0.05, land_frames=1,
                                    land_pitch=-0.15, push_frames=2, push_pitch=0.7, knee=step_knee))
        stances[side].append(Stance(hop, hop_off, x, foot_z(hop, hop_off), SIGN[side] * 0.05, land_frames=1,
                                    land_pitch=0.3, push_frames=2, push_pitch=0.5, knee=hop_knee))
        # the free leg swings through, the knee driven up during the hop
        a, b = land + 1, land + period
        leg = legs[free]
        hold[free][a:b + 1] = leg.hip + apply(rx(-knee_up), leg.thigh + apply(rx(knee_up + 0.35), leg.shin))
        weight[free][a:b + 1] = 0.8 * skew_bump((t[a:b + 1] - a) / (b - a), 0.55)
        pitch[free][a:b + 1] = 0.3
    last = lead if (units - 1) % 2 == 0 else OTHER[lead]
    closer = OTHER[last]
    stances[last][-1].off, stances[last][-1].push_frames = num_frames - 1, 0
    stances[closer].append(Stance(close_land, num_frames - 1, SIGN[closer] * half_width, stances[last][-1].z,
                                  SIGN[closer] * 0.06, land_frames=1, land_pitch=-0.1,
                                  knee=lambda f: STAND_KNEE + 0.2 * np.exp(-0.5 * ((f - close_land - 1) / 2.5) ** 2)))

    root_xz = np.stack([np.zeros(num_frames), root_z], -1)
    pelvis = np.zeros((num_frames, 3))
    pelvis[:, 0] = 0.04 * going
    swing = {side: Swing(height=0.1 * body_scale, peak=0.45, clearance=0.03 * body_scale, hold_rel=hold[side],
                         hold_weight=weight[side], hold_pitch=pitch[side]) for side in SIDES}
    plan = Plan(root_xz=root_xz, heading=np.zeros(num_frames), stances=stances, pelvis_angles=pelvis, swing=swing,
                gap_fill="ballistic", smooth=1.0)
    track, _ = build(plan, body)
    trunk(track, lean=0.06 * going)
    arm_swing(track, gain=1.3, elbow=0.3 + 0.9 * going, elbow_gain=0.3, abduct=0.12)
    params = dict(speed=speed_name, _speed_mps=round(float(speed), 3), _skips=int(units))
    return ActionSample(FAMILY, params, track)


# --- captions --------------------------------------------------------------------------------------

_ADV = {"slow": ["slowly", "at a slow pace", "at an easy pace", "at a leisurely pace", "gently"],
        "fast": ["quickly", "fast/ADV", "briskly", "at a quick pace", "at a brisk pace"]}
_PRE = {"slow": ["slowly", "gently"], "fast": ["quickly", "briskly"]}
_PACE_PHRASE = {"slow": ["at a slow pace", "at an easy pace", "at a leisurely pace"],
                "fast": ["at a quick pace", "at a brisk pace", "at a fast/ADJ pace"]}
_ADJ = {"slow": ["a slow", "a leisurely", "an easy"], "fast": ["a quick", "a fast/ADJ", "a brisk"]}
_MOOD = ["happily", "happily", "joyfully", "playfully", "merrily"]


def caption_frames(params: dict) -> tuple[list, list]:
    """Start and end frames of long captions: from standing, and the skipping comes to a stop."""
    return list(START_STANDING), list(END_STOP)


def phrasings(p: dict, r: np.random.Generator) -> Phrasings:
    """Candidate caption templates true of a skip motion with params `p`."""
    speed = choice(p, "speed", SPEEDS)

    def adv():
        return pick(r, _ADV[speed])

    def pre():
        return pick(r, _PRE[speed])

    def adj():
        return pick(r, _ADJ[speed])

    def way():
        return pick(r, ["forward", "forward", "ahead", "forwards"])

    sentences = [f"skips {way()} {adv()}", f"{pre()} skips {way()}",
                 f"skips along {pick(r, _MOOD)} {pick(r, _PACE_PHRASE[speed])}",
                 f"{pre()} skips {way()} {pick(r, _MOOD)}", f"{pre()} skips ahead", f"goes skipping {way()} {adv()}",
                 f"skips {way()} {adv()}, hopping on each foot in turn",
                 f"{pick(r, _PACE_PHRASE[speed])}, {{subj}} skips {way()}", f"skips {way()} {adv()}, arms moving back and forth",
                 f"moves {way()} with {adj()} skip/NOUN",
                 f"skips {way()} {adv()} with springy steps/NOUN"]
    phrases = [f"skipping {way()} {adv()}", f"{pre()} skipping {way()}", f"{adj()} skip/NOUN {way()}",
               f"skipping along {pick(r, _MOOD)} {pick(r, _PACE_PHRASE[speed])}"]
    return Phrasings(sentences, phrases)


def gerunds(p: dict, r: np.random.Generator) -> list[str]:
    """Participle phrases of a skip motion ("skipping forward quickly")."""
    speed = choice(p, "speed", SPEEDS)
    return [f"skipping forward {pick(r, _ADV[speed])}", f"{pick(r, _PRE[speed])} skipping ahead",
            f"skipping along {pick(r, _ADV[speed])}"]
