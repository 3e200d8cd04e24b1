"""The walk family: walking from standing to standing: forward or backward, straight, in a circle or with a turn.

`generate` draws a motion (the gait planner of t2lm_jax/corpus/gait.py), `phrasings` the candidate
templates of its captions (the contract: t2lm_jax/corpus/FAMILIES.md).
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.corpus.body import FPS, SIDES, ActionSample, Body
from t2lm_jax.corpus.gait import (
    MAX_FRAMES, Plan, Swing, arm_swing, build, gait_plan, pelvis_gait, reverse, scale, trunk,
)
from t2lm_jax.corpus.phrasing import (
    CLOCKWISE, DIRECTION, END_STOP, SPEED_ADJ, SPEED_ADV, SPEED_FRONT, SPEED_PRE, START_STANDING, Phrasings,
    checked_side, choice, count_param, number, pick, short, short_turns, shuffled, turn_nouns, turn_phrases,
    turning_gerunds,
)

FAMILY = "walk"
# Lemmas of which every caption of the family contains at least one.
KEYWORDS = frozenset({"walk", "stroll", "amble", "march", "stride", "hurry", "step", "back", "circle", "move"})
# Words of the gerunds that t2lm_jax/corpus/lexicon.txt lacks.
LEXICON = """
ambling amble VERB
striding stride VERB
hurrying hurry VERB
backing back VERB
"""


# step length / leg length (hip joint to floor) and cadence (steps/min) per speed
_WALK_SPEEDS = {"slow": ((0.55, 0.65), (85, 98)), "normal": ((0.72, 0.8), (100, 114)),
                "fast": ((0.85, 0.93), (115, 128))}


def generate(rng: np.random.Generator, body: Body) -> ActionSample:
    """Walking from standing to standing.

    params: direction {"forward","backward"}, speed {"slow","normal","fast"},
    path {"straight","circle","turn"}, turn_side {"left","right",None}, turn_deg (path "turn": 45, 90,
    135 or 180, the total heading change; "circle": 270..360 degrees walked around the circle;
    straight: 0), steps (foot steps, the last one closing beside the other foot); _speed_mps.
    """
    direction = str(rng.choice(["forward", "forward", "backward"]))
    speed_name = str(rng.choice(list(_WALK_SPEEDS)))
    path = str(rng.choice(["straight", "straight", "circle", "turn"]))
    return walk_with(rng, body, direction, speed_name, path)


def walk_with(rng, body, direction, speed_name, path, turn_side=None, turn_deg=None, steps=None):
    """A walk with the given direction, speed name and path (and, where given, turn side, turn
    angle and number of steps); everything else drawn from `rng`."""
    body_scale = scale(body)
    (r_lo, r_hi), (c_lo, c_hi) = _WALK_SPEEDS[speed_name]
    cadence = rng.uniform(c_lo, c_hi)
    step_length = rng.uniform(r_lo, r_hi) * (body.leg_length + 0.065 * body_scale)
    if direction == "backward":  # backward steps are shorter and a little slower
        step_length *= rng.uniform(0.6, 0.7)
        cadence *= 0.92
    speed = step_length * cadence / 60.0
    step_frames = 60.0 / cadence * FPS
    if path == "straight":
        turn_side, turn_deg = None, 0
    else:
        turn_side = turn_side or str(rng.choice(["left", "right"]))
        if turn_deg is None:
            turn_deg = int(rng.choice([45, 90, 135, 180])) if path == "turn" else int(rng.integers(27, 37) * 10)
    turn_steps = {0: 0, 45: 2, 90: 3, 135: 4, 180: 5}.get(turn_deg, 0) if path == "turn" else 0
    start_rest, end_rest = int(rng.integers(6, 13)), int(rng.integers(6, 12))
    budget = (MAX_FRAMES - start_rest - end_rest - 6) / step_frames
    lo = {"straight": 3, "turn": turn_steps + 4, "circle": 9}[path]
    hi = int(min(budget, {"straight": 14, "turn": 16, "circle": 18}[path]))
    lo = min(lo, hi)
    num_steps = steps if steps is not None else int(rng.integers(lo, hi + 1))
    if path == "circle":  # a circle needs room: at least ~0.45 m radius for the path walked
        num_steps = max(num_steps, lo)
    frames = np.full(num_steps, step_frames)
    frames[0] = 0.8 * step_frames
    amp = {"slow": 0.8, "normal": 1.0, "fast": 1.2}[speed_name]
    duty = np.full(num_steps, {"slow": 0.62, "normal": 0.6, "fast": 0.58}[speed_name])
    speeds = np.full(num_steps, speed)
    lead = str(rng.choice(["left", "right"]))
    land = [(2, {"slow": -0.22, "normal": -0.3, "fast": -0.36}[speed_name])] * num_steps
    push_frames = int(round(0.45 * step_frames))
    push = [(push_frames, {"slow": 0.75, "normal": 0.9, "fast": 1.0}[speed_name])] * num_steps
    knee_load = np.full(num_steps, 0.22 * amp)
    knee_load[-1] = 0.08
    sign = {"left": 1.0, "right": -1.0, None: 0.0}[turn_side]
    if direction == "backward":
        sign = -sign  # the reversed clip turns the other way
    g = gait_plan(rng, body, step_frames=frames, duty=duty, speeds=speeds, lead=lead,
                  half_width=0.075 * body_scale, path=path, sign=sign, turn_rad=np.deg2rad(turn_deg),
                  turn_steps=turn_steps, start_rest=start_rest, end_rest=end_rest, land=land, push=push,
                  knee_load=knee_load, mid_frac=0.46, ankle_back=0.035 * body_scale)
    pelvis, root_xz = pelvis_gait(g, yaw_amp=0.07 * amp, roll_amp=0.05 * amp, sway_amp=0.022 * body_scale,
                                  tilt=0.03 * amp)
    swing = {side: Swing(height=0.035 * amp * body_scale, peak=0.3, clearance=0.02 * body_scale) for side in SIDES}
    plan = Plan(root_xz=root_xz, heading=g["heading"], stances=g["stances"], pelvis_angles=pelvis,
                swing=swing, smooth=2.0)
    track, info = build(plan, body)
    trunk(track, lean=0.04 * amp * g["envelope"])
    arm_swing(track, gain=0.8, elbow=0.2 + 0.15 * amp * g["envelope"], elbow_gain=0.35)
    root = info["root"]
    if direction == "backward":
        track, root = reverse(track, body, root)
    params = dict(direction=direction, speed=speed_name, path=path, turn_side=turn_side, turn_deg=int(turn_deg),
                  steps=int(num_steps), _speed_mps=round(float(speed), 3))
    return ActionSample(FAMILY, params, track)


# --- captions --------------------------------------------------------------------------------------

# Walking verb phrases by direction and speed ({way}: a direction word, {adv}/{pre}: speed adverbs).
_WALK_VERBS = {
    ("forward", "slow"): ["{pre} walks {way}", "walks {way} {adv}", "strolls {way}", "strolls {way} {adv}",
                          "ambles {way}", "slowly ambles {way}"],
    ("forward", "normal"): ["walks {way}", "walks {way} {adv}", "{pre} walks {way}", "marches {way}",
                            "marches {way} {adv}"],
    ("forward", "fast"): ["{pre} walks {way}", "walks {way} {adv}", "strides {way} {adv}", "hurries {way}",
                          "marches {way} briskly", "quickly strides {way}"],
    ("backward", "slow"): ["{pre} walks {way}", "walks {way} {adv}", "slowly backs up", "backs away slowly",
                           "slowly steps/VERB {way}", "moves {way} {adv}"],
    ("backward", "normal"): ["walks {way}", "walks {way} {adv}", "backs up", "backs away", "steps/VERB {way}",
                             "moves {way}"],
    ("backward", "fast"): ["{pre} walks {way}", "walks {way} {adv}", "backs up quickly", "hurries {way}",
                           "quickly steps/VERB {way}", "moves {way} {adv}"],
}


def phrasings(p: dict, r: np.random.Generator) -> Phrasings:
    """Candidate caption templates true of a walk motion with params `p`."""
    direction = choice(p, "direction", ("forward", "backward"))
    speed = choice(p, "speed", ("slow", "normal", "fast"))
    path = choice(p, "path", ("straight", "circle", "turn"))
    steps = count_param(p, "steps", 0, 999)

    def adv():
        return pick(r, SPEED_ADV[speed])

    def pre():
        return pick(r, SPEED_PRE[speed])

    def adj():
        return pick(r, SPEED_ADJ[speed])

    def front():
        return pick(r, SPEED_FRONT[speed])

    def way():
        return pick(r, DIRECTION[direction])

    def walks():
        return pick(r, _WALK_VERBS[direction, speed]).format(pre=pre(), way=way(), adv=adv())

    def walk_noun():
        noun = "stroll" if (direction, speed) == ("forward", "slow") and r.random() < 0.3 else "walk"
        return f"a {adj()} {noun}/NOUN {way()}"

    if path == "straight":
        sentences = [walks(), walks(), f"{walks()} in a straight/ADJ line", f"{front()}, {{subj}} walks {way()}",
                     f"walks straight {way()} {adv()}", f"{walks()}, moving in a straight/ADJ line",
                     f"goes {way()} {adv()}, walking in a straight/ADJ line"]
        phrases = [walk_noun(), f"walking {way()} {adv()}", f"{pre()} walking {way()}"]
        if 2 <= steps <= 14:
            how_many = number(steps, r)
            sentences += [f"takes {how_many} {adj()} steps/NOUN {way()}", f"{walks()} for {how_many} steps/NOUN"]
            phrases.append(f"{how_many} {adj()} steps/NOUN {way()}")
        return Phrasings(sentences, phrases)
    side = checked_side(p.get("turn_side"))
    deg = count_param(p, "turn_deg", 0, 1080)
    back = f" {way()}" if direction == "backward" else ""
    if path == "circle":
        shape = "a full circle" if deg >= 340 else "a circle"
        clock = CLOCKWISE[side]
        sentences = [
            f"walks{back} in {shape} to the {side}/NOUN {adv()}",
            f"{pre()} walks{back} around in {shape}, turning {side}/ADV",
            f"walks{back} {adv()} in {shape}, turning to the {side}/NOUN",
            f"circles to the {side}/NOUN while walking{back} {adv()}",
            f"walks{back} in {shape} {clock} {adv()}",
            f"{front()}, {{subj}} walks{back} in {shape} to the {side}/NOUN",
            f"goes around in {shape} to the {side}/NOUN, walking{back} {adv()}",
            f"walks{back} around {shape} {clock} {adv()}",
        ]
        phrases = [f"a {adj()} walk{back} in {shape} to the {side}/NOUN", f"walking{back} in {shape} {clock} {adv()}",
                   f"walking{back} {adv()} around {shape} to the {side}/NOUN"]
        return Phrasings(sentences, phrases)
    turns = shuffled(r, turn_phrases(side, deg, r))
    nouns = shuffled(r, turn_nouns(side, deg, r))
    sentences = [
        f"{walks()} and turns {turns[0]}",
        f"{walks()}, then turns {turns[1 % len(turns)]}",
        f"{walks()} while turning {turns[2 % len(turns)]}",
        f"{walks()}, turning {turns[3 % len(turns)]}",
        f"{walks()} and makes {nouns[0]}",
        f"makes {nouns[1 % len(nouns)]} while walking {way()} {adv()}",
        f"while walking {way()} {adv()}, {{subj}} turns {turns[4 % len(turns)]}",
        f"walks {way()} {adv()}, making {nouns[2 % len(nouns)]}",
    ]
    phrases = [f"{walk_noun()} with {nouns[3 % len(nouns)]}", f"walking {way()} {adv()} and turning {turns[5 % len(turns)]}",
               f"{nouns[4 % len(nouns)]} while walking {way()} {adv()}"]
    return Phrasings(sentences, phrases)


# The walking verbs of `_WALK_VERBS` and their participles.
_PARTICIPLES = {"walks": "walking", "strolls": "strolling", "ambles": "ambling", "marches": "marching",
                "strides": "striding", "hurries": "hurrying", "backs": "backing", "steps/VERB": "stepping",
                "moves": "moving"}
# The walking verb phrases of `_WALK_VERBS` as participles ({way}: a direction word, {adv}/{pre}: speed adverbs).
_WALK_GERUNDS = {key: [" ".join(_PARTICIPLES.get(word, word) for word in verb.split()) for verb in verbs]
                 for key, verbs in _WALK_VERBS.items()}


def gerunds(p: dict, r: np.random.Generator) -> list[str]:
    """Participle phrases of a walk with params `p`, for compositions ("walking forward slowly", "strolling
    ahead", "walking in a circle to the left", "walking forward and turning right")."""
    direction = choice(p, "direction", ("forward", "backward"))
    speed = choice(p, "speed", ("slow", "normal", "fast"))
    path = choice(p, "path", ("straight", "circle", "turn"))
    # one-word speed adverbs where the phrase has more to say (a path, a turn)
    short_adv = [a for a in SPEED_ADV[speed] if len(a.split()) <= 1]

    def way():
        return pick(r, DIRECTION[direction])

    def walking(adverbs=SPEED_ADV[speed]):
        return [t.format(pre=pick(r, SPEED_PRE[speed]), way=way(), adv=pick(r, adverbs))
                for t in _WALK_GERUNDS[direction, speed]]

    if path == "straight":
        return short(walking() + [f"walking straight {way()} {pick(r, short_adv)}",
                                   f"walking {way()} {pick(r, short_adv)} in a straight/ADJ line"])
    side = checked_side(p.get("turn_side"))
    deg = count_param(p, "turn_deg", 0, 1080)
    back = f" {way()}" if direction == "backward" else ""
    adv = lambda: pick(r, short_adv)  # noqa: E731
    pre = lambda: pick(r, SPEED_PRE[speed])  # noqa: E731
    if path == "circle":
        shape = "a full circle" if deg >= 340 else "a circle"
        clock = CLOCKWISE[side]
        return short([f"walking{back} {adv()} in {shape} {clock}",
                       f"walking{back} {adv()} in a circle to the {side}/NOUN",
                       f"{pre()} walking{back} in a circle to the {side}/NOUN",
                       f"{pre()} walking{back} around in a circle {clock}",
                       f"walking{back} {adv()} in {shape}, turning {side}/ADV",
                       f"walking{back} {adv()} around {shape} {clock}",
                       f"moving{back} {adv()} in a circle {clock}"]
                      + ([f"{pre()} backing up in a circle to the {side}/NOUN",
                          f"backing up {adv()} in a circle {clock}"] if direction == "backward" else []))
    turns, nouns = short_turns(side, deg, r)
    gaits = shuffled(r, walking(short_adv))
    frames = ("{g} and turning {t}", "{g}, turning {t}", "{g} and then turning {t}")
    return short(turning_gerunds(gaits, frames, turns, nouns))


def caption_frames(params: dict) -> tuple[list, list]:
    """Start and end frames of long captions: from standing, and the walk comes to a stop."""
    return list(START_STANDING), list(END_STOP)
