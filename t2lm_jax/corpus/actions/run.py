"""The run family: running from standing to standing, straight or with a turn, at three speeds.

`generate` draws a motion (the gait planner of t2lm_jax/corpus/gait.py), `phrasings` the candidate
templates of its captions (the contract: t2lm_jax/corpus/FAMILIES.md).
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.corpus.body import FPS, SIDES, ActionSample, Body
from t2lm_jax.corpus.gait import MAX_FRAMES, Plan, Swing, arm_swing, build, gait_plan, pelvis_gait, scale, trunk
from t2lm_jax.corpus.phrasing import (
    END_STOP, START_STANDING, Phrasings, checked_side, choice, count_param, pick, short, short_turns, shuffled,
    turn_nouns, turn_phrases, turning_gerunds,
)

FAMILY = "run"
# Lemmas of which every caption of the family contains at least one.
KEYWORDS = frozenset({"run", "jog", "sprint", "dash", "race", "trot"})


_RUN_SPEEDS = {"jog": ((2.3, 2.9), (150, 165), 0.40), "run": ((3.2, 3.9), (165, 180), 0.34),
               "sprint": ((4.3, 5.0), (180, 195), 0.31)}


def generate(rng: np.random.Generator, body: Body) -> ActionSample:
    """Running from standing to standing: ~2-3 accelerating steps, steady running with flight phases
    (no foot on the floor), ~2-3 steps to stop.

    params: speed {"jog","run","sprint"}, path {"straight","turn"}, turn_side {"left","right",None},
    turn_deg (45, 90, 135 or 180 for "turn", 0 straight); _speed_mps, _steps.
    """
    body_scale = scale(body)
    speed_name = str(rng.choice(list(_RUN_SPEEDS)))
    path = str(rng.choice(["straight", "straight", "turn"]))
    (v_lo, v_hi), (c_lo, c_hi), duty_run = _RUN_SPEEDS[speed_name]
    speed = rng.uniform(v_lo, v_hi) * np.sqrt(body_scale)
    cadence = rng.uniform(c_lo, c_hi)
    turn_side = str(rng.choice(["left", "right"])) if path == "turn" else None
    turn_deg = int(rng.choice([45, 90, 135, 180])) if path == "turn" else 0
    step_run = 60.0 / cadence * FPS
    ramp = [0.3, 0.55, 0.8] if speed_name != "jog" else [0.4, 0.75]
    cruise = int(rng.integers(4, 9)) + (2 if path == "turn" else 0)
    fractions = np.array(ramp + [1.0] * cruise + [0.75, 0.45, 0.2][-len(ramp):])
    num_steps = len(fractions)
    frames = np.array([60.0 / (70 + (cadence - 70) * min(f * 1.3, 1.0)) * FPS for f in fractions])
    frames[0] *= 0.8
    start_rest, end_rest = int(rng.integers(6, 11)), int(rng.integers(16, 20))
    while start_rest + end_rest + frames.sum() + 6 > MAX_FRAMES and cruise > 1:
        fractions = np.delete(fractions, len(ramp))
        frames = np.delete(frames, len(ramp))
        cruise -= 1
    num_steps = len(fractions)
    duty = np.array([0.62 - (0.62 - duty_run) * min(f * 1.2, 1.0) for f in fractions])
    speeds = speed * fractions
    lead = str(rng.choice(["left", "right"]))
    land = [(0, 0.0) if f > 0.5 else (1, -0.15) for f in fractions]
    push = [(max(2, int(round(0.45 * 2 * d * fr))), 0.85 + 0.25 * min(f, 1.0)) for d, fr, f in zip(duty, frames, fractions)]
    knee_load = np.zeros(num_steps)
    g = gait_plan(rng, body, step_frames=frames, duty=duty, speeds=speeds, lead=lead, half_width=0.055 * body_scale,
                  path=path, sign={"left": 1.0, "right": -1.0, None: 0.0}[turn_side],
                  turn_rad=np.deg2rad(turn_deg), turn_steps={0: 0, 45: 2, 90: 3, 135: 4, 180: 5}[turn_deg],
                  start_rest=start_rest, end_rest=end_rest, land=land, push=push, knee_load=knee_load,
                  knee_base=(0.3, 0.72), mid_frac=0.42, ankle_back=0.02 * body_scale, toe_out=0.05,
                  ramp_steps=(0.8, 0.8))
    pelvis, root_xz = pelvis_gait(g, yaw_amp=0.09, roll_amp=0.04, sway_amp=0.01 * body_scale, tilt=0.06)
    swing_height = {"jog": 0.14, "run": 0.22, "sprint": 0.3}[speed_name] * body_scale
    swing = {side: Swing(height=swing_height, peak=0.4, clearance=0.03 * body_scale) for side in SIDES}
    plan = Plan(root_xz=root_xz, heading=g["heading"], stances=g["stances"], pelvis_angles=pelvis, swing=swing,
                gap_fill="ballistic", smooth=1.0)
    track, _ = build(plan, body)
    env = g["envelope"]
    lean = {"jog": 0.08, "run": 0.12, "sprint": 0.18}[speed_name]
    trunk(track, lean=lean * env)
    arm_swing(track, gain=1.4, elbow=0.25 + 1.15 * env, elbow_gain=0.2, abduct=0.1)
    params = dict(speed=speed_name, path=path, turn_side=turn_side, turn_deg=turn_deg,
                  _speed_mps=round(float(speed), 3), _steps=int(num_steps))
    return ActionSample(FAMILY, params, track)


# --- captions --------------------------------------------------------------------------------------

# Running verb phrases by speed ({dir}: where to).
_RUN_VERB = {"jog": ["jogs {dir}", "runs {dir} slowly", "jogs {dir} at an easy pace", "trots {dir}", "jogs lightly {dir}"],
             "run": ["runs {dir}", "runs {dir} steadily", "runs {dir} at a steady pace", "runs {dir} at a moderate pace"],
             "sprint": ["sprints {dir}", "runs {dir} very fast", "dashes {dir}", "races {dir}", "runs {dir} at full speed",
                        "sprints {dir} at top speed"]}


_RUN_GERUND = {"jog": ["jogging", "running slowly", "jogging lightly"], "run": ["running", "running steadily"],
               "sprint": ["sprinting", "running fast", "running at full speed", "racing"]}


_RUN_NOUN = {"jog": ["a slow jog", "a light jog", "an easy jog", "a jog"], "run": ["a run", "a steady run"],
             "sprint": ["a sprint", "a fast/ADJ sprint", "a dash"]}


_RUN_FRONT = {"jog": ["at an easy pace, {subj} jogs", "slowly, {subj} jogs", "at a slow pace, {subj} runs"],
              "run": ["at a steady pace, {subj} runs", "at a moderate pace, {subj} runs"],
              "sprint": ["at full speed, {subj} runs", "at top speed, {subj} sprints", "very fast, {subj} runs"]}


def phrasings(p: dict, r: np.random.Generator) -> Phrasings:
    """Candidate caption templates true of a run motion with params `p`."""
    speed = choice(p, "speed", ("jog", "run", "sprint"))
    path = choice(p, "path", ("straight", "turn"))

    def verb(where="forward"):
        return pick(r, _RUN_VERB[speed]).format(dir=where)

    def gerund():
        return pick(r, _RUN_GERUND[speed])

    def noun():
        return pick(r, _RUN_NOUN[speed])

    if path == "straight":
        sentences = [verb(), verb("straight ahead"), f"{verb()} in a straight/ADJ line",
                     {"jog": "goes for a slow jog forward", "run": "runs forward at a steady pace",
                      "sprint": "sprints ahead at full speed"}[speed],
                     f"{pick(r, _RUN_FRONT[speed])} forward", f"picks up speed and {verb()}",
                     f"breaks into {noun()}, moving forward", verb("ahead")]
        phrases = [f"{noun()} forward", f"{gerund()} forward", f"{gerund()} straight ahead"]
        return Phrasings(sentences, phrases)
    side = checked_side(p.get("turn_side"))
    deg = count_param(p, "turn_deg", 1, 1080)
    turns = shuffled(r, turn_phrases(side, deg, r))
    nouns = shuffled(r, turn_nouns(side, deg, r))
    sentences = [
        f"{verb()} and turns {turns[0]}",
        f"{verb()}, then turns {turns[1 % len(turns)]}",
        f"turns {turns[2 % len(turns)]} while {gerund()}",
        f"{verb()} and makes {nouns[0]}",
        f"{verb('ahead')}, turning {turns[3 % len(turns)]}",
        f"while {gerund()} forward, {{subj}} turns {turns[4 % len(turns)]}",
        f"makes {nouns[1 % len(nouns)]} while {gerund()}",
    ]
    phrases = [f"{noun()} forward with {nouns[2 % len(nouns)]}", f"{gerund()} forward and turning {turns[5 % len(turns)]}",
               f"{nouns[3 % len(nouns)]} while {gerund()}"]
    return Phrasings(sentences, phrases)


def gerunds(p: dict, r: np.random.Generator) -> list[str]:
    """Participle phrases of a run with params `p`, for compositions ("jogging forward", "sprinting ahead",
    "running forward and turning left")."""
    speed = choice(p, "speed", ("jog", "run", "sprint"))
    path = choice(p, "path", ("straight", "turn"))
    gaits = _RUN_GERUND[speed]
    if path == "straight":
        candidates = [f"{g} {where}" for where in ("forward", "ahead", "straight ahead") for g in gaits]
        candidates += [f"{g} forward in a straight/ADJ line" for g in gaits]
    else:
        side = checked_side(p.get("turn_side"))
        deg = count_param(p, "turn_deg", 1, 1080)
        turns, nouns = short_turns(side, deg, r)
        frames = ("{g} forward and turning {t}", "{g}, turning {t}", "{g} and turning {t}",
                  "{g} ahead and then turning {t}")
        candidates = turning_gerunds(gaits, frames, turns, nouns)
    return short(candidates)


def caption_frames(params: dict) -> tuple[list, list]:
    """Start and end frames of long captions: from standing, and the run comes to a stop."""
    return list(START_STANDING), list(END_STOP)
