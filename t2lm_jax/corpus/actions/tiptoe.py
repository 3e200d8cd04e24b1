"""The tiptoe family: walking forward on tiptoe (sneaking), or rising onto the toes in place.

How it moves. A tiptoe walk is a careful, sneaking gait on the balls of the feet: 70-96 steps a
minute (a normal walk has 100-120), short steps of 0.3-0.42 leg lengths (0.3-0.6 m/s), a long stance
(65 % of the cycle), the heels raised the whole time (the foot pitched 20-32 degrees about the toe
joint, which stays on the floor), the knees bent 17-26 degrees, low swings (3-4 cm of clearance), the
trunk leaning forward 6-11 degrees and the arms bent, held a little forward and swinging little.
The person rises onto the toes as the walk starts and settles back onto the heels as it ends.
A calf raise ("rise") goes up onto the toes with straight knees in 0.5-0.8 s, the pelvis rising
5-7.5 cm and shifting 1-2.5 cm forward over the toes, holds 0.3-0.9 s, comes down in 0.5-0.8 s
and pauses 0.3-0.6 s before the next one.

`generate` uses the gait planner (t2lm_jax/corpus/gait.py): `gait_plan` lays out the steps of the
walk; every stance then pivots on the toe joint (a toe rocker longer than the stance holds the heel
up), and the pelvis height is planned from the stance legs with the bent tiptoe knee (`_tiptoe_height`),
so `build` keeps the toes fixed and solves the legs. For the rise both feet pivot on their toes all
clip long and the heels rise exactly as far as the planned pelvis needs.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d

from t2lm_jax.corpus.body import FPS, SIDES, ActionSample, Body
from t2lm_jax.corpus.gait import (
    MAX_FRAMES, SIGN, STAND_KNEE, SWING, Leg, Plan, Stance, Swing, apply, arm_swing, build, contact_arrays,
    gait_plan, pelvis_gait, ry, scale, standing_height, trunk,
)
from t2lm_jax.corpus.phrasing import (
    END_STILL, END_STOP, START_STANDING, Phrasings, choice, count_param, count_times,
)
from t2lm_jax.corpus.poses import DEG, apply_arm, checked_length, fit_length, frames, keys, rest_arm

FAMILY = "tiptoe"
# Lemmas of which every caption of the family contains at least one.
KEYWORDS = frozenset({"tiptoe", "toe", "heel"})
LEXICON = """
tiptoe = NOUN,VERB
tiptoes tiptoe VERB,NOUN
tiptoeing tiptoe VERB
heel = NOUN
heels heel NOUN
sneak = VERB
sneaks sneak VERB
sneaking sneak VERB
creep = VERB
creeps creep VERB
creeping creep VERB
carefully = ADV
careful = ADJ
silently = ADV
onto = ADP
going go VERB
"""

KINDS = ("walk", "rise")
HOLD_ROCKER = 10_000        # frames: a toe rocker this long keeps the heel up over a whole stance
CADENCE = (70.0, 96.0)      # steps per minute of a tiptoe walk
STEP = (0.3, 0.42)          # step length / (leg length + foot height)
TIPTOE_PITCH_DEG = (20.0, 32.0)
TIPTOE_KNEE_DEG = (17.0, 26.0)
RISE_M = (0.05, 0.075)      # pelvis rise of a calf raise (reference body)


def _tiptoe_height(plan: Plan, body: Body, knee: np.ndarray) -> np.ndarray:
    """[T] pelvis height that gives the stance legs the knee flexion `knee` [T] with their feet as the
    plan's contacts put them (toe pivots included): the lowest over the legs on the floor."""
    height = np.full(plan.num_frames, np.inf)
    turn = ry(plan.heading + plan.pelvis_angles[:, 1])
    for side in SIDES:
        leg = Leg(body, side)
        mode, flat_xz, yaw, pitch, _ = contact_arrays(plan, side)
        ankle = leg.ankle(mode, flat_xz, yaw, pitch)
        hip = apply(turn, leg.hip)
        horizontal = np.linalg.norm(plan.root_xz + hip[:, [0, 2]] - ankle[:, [0, 2]], axis=-1)
        vertical = np.sqrt(np.maximum(leg.reach(knee) ** 2 - horizontal ** 2, 1e-4))
        height = np.where(mode != SWING, np.minimum(height, ankle[:, 1] + vertical - hip[:, 1]), height)
    valid = np.isfinite(height)
    t = np.arange(plan.num_frames)
    height = np.interp(t, t[valid], height[valid])
    return gaussian_filter1d(height, 1.5, mode="nearest")


def _walk(rng: np.random.Generator, body: Body) -> tuple:
    """(params, track) of a tiptoe walk forward: up onto the toes, 4-10 careful steps, back onto the heels."""
    body_scale = scale(body)
    cadence = rng.uniform(*CADENCE)
    step_frames = 60.0 / cadence * FPS
    step_length = rng.uniform(*STEP) * (body.leg_length + 0.065 * body_scale)
    speed = step_length * cadence / 60.0
    pitch = rng.uniform(*TIPTOE_PITCH_DEG) * DEG
    knee = rng.uniform(*TIPTOE_KNEE_DEG) * DEG
    rise, settle = int(rng.integers(7, 10)), int(rng.integers(8, 12))
    start_rest, end_rest = rise + int(rng.integers(3, 7)), settle + int(rng.integers(4, 8))
    budget = int((MAX_FRAMES - start_rest - end_rest - 6) / step_frames)
    num_steps = int(rng.integers(4, min(budget, 10) + 1))
    frames_ = np.full(num_steps, step_frames)
    frames_[0] = 0.85 * step_frames
    lead = str(rng.choice(SIDES))
    g = gait_plan(rng, body, step_frames=frames_, duty=np.full(num_steps, 0.65), speeds=np.full(num_steps, speed),
                  lead=lead, half_width=0.07 * body_scale, start_rest=start_rest, end_rest=end_rest,
                  land=[(0, 0.0)] * num_steps, push=[(0, 0.0)] * num_steps, knee_load=np.full(num_steps, 0.05),
                  mid_frac=0.48, ankle_back=0.035 * body_scale)
    num_frames = checked_length(g["num_frames"])
    up_from = start_rest - rise
    down_by = int(round(g["landings"][-1])) + settle
    for side in SIDES:
        stances = g["stances"][side]
        first = stances[0]  # standing: the heel rises over the frames before the foot first leaves
        first.push_frames, first.push_pitch = max(first.off - up_from, 2), pitch
        for stance in stances[1:]:  # on the toes the whole stance
            stance.land_frames, stance.land_pitch = HOLD_ROCKER, pitch
            stance.push_frames, stance.push_pitch = 0, 0.0
        last = stances[-1]  # the heel settles by `down_by`
        last.land_frames = max(down_by - last.land, 2)
    pelvis, root_xz = pelvis_gait(g, yaw_amp=0.04, roll_amp=0.03, sway_amp=0.015 * body_scale, tilt=0.05)
    swing = {side: Swing(height=0.02 * body_scale, peak=0.45, clearance=0.03 * body_scale) for side in SIDES}
    plan = Plan(root_xz=root_xz, heading=g["heading"], stances=g["stances"], pelvis_angles=pelvis, swing=swing,
                smooth=1.5)
    on_toes = keys(num_frames, [(up_from, 0.0), (start_rest, 1.0), (g["landings"][-1], 1.0), (down_by, 0.0)])
    plan.height = _tiptoe_height(plan, body, STAND_KNEE + (knee - STAND_KNEE) * on_toes)
    track, _ = build(plan, body)
    trunk(track, lean=rng.uniform(6, 11) * DEG * on_toes)
    arm_swing(track, gain=0.3, elbow=rng.uniform(0.5, 0.9) * on_toes + 0.15, elbow_gain=0.2, abduct=0.15 * on_toes)
    for side in SIDES:  # hands held a little forward, as when sneaking
        track.shoulder_flex(side, rng.uniform(0.1, 0.3) * on_toes)
    params = {"kind": "walk", "count": None, "_speed_mps": round(float(speed), 3), "_steps": int(num_steps)}
    return params, track


def _rise(rng: np.random.Generator, body: Body) -> tuple:
    """(params, track) of 1-4 rises onto the toes in place, knees straight, each held and lowered again."""
    body_scale = scale(body)
    count = int(rng.integers(1, 5))
    d = {"start": frames(rng, 0.4, 0.8)}
    for i in range(count):
        d[f"up{i}"] = frames(rng, 0.5, 0.8)
        d[f"top{i}"] = frames(rng, 0.3, 0.9)
        d[f"down{i}"] = frames(rng, 0.5, 0.8)
        d[f"pause{i}"] = frames(rng, 0.3, 0.6) if i < count - 1 else 0
    d["end"] = frames(rng, 0.4, 0.8)
    d = fit_length(d, fixed=("start", "end"))
    num_frames = checked_length(sum(d.values()))
    cursor = d["start"]
    rise_keys = [(0, 0.0)]
    for i in range(count):
        rise_keys += [(cursor, 0.0), (cursor + d[f"up{i}"], 1.0)]
        cursor += d[f"up{i}"] + d[f"top{i}"]
        rise_keys += [(cursor, 1.0), (cursor + d[f"down{i}"], 0.0)]
        cursor += d[f"down{i}"] + d[f"pause{i}"]
    up = keys(num_frames, rise_keys)
    half_width = rng.uniform(0.07, 0.09) * body_scale
    ankle_back = 0.03 * body_scale
    # Both feet pivot on their toes all clip long (a toe rocker longer than the clip); `build` raises each
    # heel as far as the leg, straight, needs to reach the planned pelvis: flat at standing height.
    stances = {side: [Stance(0, num_frames - 1, SIGN[side] * half_width, -ankle_back,
                             SIGN[side] * rng.uniform(0.05, 0.1), land_frames=HOLD_ROCKER, land_pitch=1e-3)]
               for side in SIDES}
    root_z = rng.uniform(0.01, 0.025) * body_scale * up  # the body comes forward over the toes
    height = standing_height(body, half_width, ankle_back) - 0.001 + rng.uniform(*RISE_M) * body_scale * up
    plan = Plan(root_xz=np.stack([np.zeros(num_frames), root_z], -1), heading=np.zeros(num_frames), stances=stances,
                pelvis_angles=np.zeros((num_frames, 3)), swing={side: Swing() for side in SIDES}, height=height,
                smooth=0.0)
    track, _ = build(plan, body)
    trunk(track, lean=rng.uniform(0.0, 0.03))
    lift = rng.uniform(0, 12) * DEG
    for side in SIDES:
        pose = rest_arm(rng) + np.array([lift, 0.0, 0.0, 0.0]) * up[:, None]  # hands come forward a little
        apply_arm(track, side, pose)
    return {"kind": "rise", "count": count}, track


def generate(rng: np.random.Generator, body: Body) -> ActionSample:
    """Walking forward on tiptoe, or rising onto the toes and down again in place.

    params: kind {"walk","rise"}, count int 1..4 (rises; None for "walk"); walk extras _speed_mps,
    _steps (foot steps, the last closing beside the other foot).
    """
    kind = str(rng.choice(KINDS))
    params, track = _walk(rng, body) if kind == "walk" else _rise(rng, body)
    return ActionSample(FAMILY, params, track)


# --- captions --------------------------------------------------------------------------------------

_WALK = ["walks forward on tiptoe", "tiptoes forward", "sneaks forward on tiptoe", "walks forward on {poss} toes",
         "creeps forward on tiptoe", "tiptoes forward quietly", "sneaks ahead on {poss} toes with small steps",
         "walks forward on tiptoe with {poss} heels raised/VERB", "tiptoes carefully forward",
         "takes small careful steps forward on {poss} toes", "walks on tiptoe, moving forward slowly",
         "carefully tiptoes ahead", "sneaks forward silently on tiptoe", "moves forward on tiptoe"]
_WALK_PHRASES = ["tiptoeing forward", "walking forward on tiptoe", "a slow walk forward on tiptoe",
                 "sneaking forward on the toes", "creeping forward on tiptoe"]


def phrasings(p: dict, r: np.random.Generator) -> Phrasings:
    """Candidate caption templates true of a tiptoe motion with params `p`."""
    kind = choice(p, "kind", KINDS)
    if kind == "walk":
        return Phrasings(list(_WALK), list(_WALK_PHRASES))
    count = count_param(p, "count", 1, 20)

    def times():
        return count_times(count, r)

    sentences = [f"rises onto {{poss}} toes {times()}", f"goes up on tiptoe {times()}",
                 f"raises {{poss}} heels {times()}",
                 f"stands up on {{poss}} toes {times()}", f"lifts {{poss}} heels {times()}",
                 f"rises up on tiptoe and comes back down {times()}",
                 f"comes up onto {{poss}} toes and lowers {{poss}} heels again, {times()}",
                 f"goes up on {{poss}} toes and back down {times()}", f"{times()}, {{subj}} rises onto {{poss}} toes",
                 f"lifts {{poss}} heels and rises onto {{poss}} toes {times()} in place"]
    phrases = [f"rising onto the toes {times()}", f"going up on tiptoe {times()}", f"lifting the heels {times()}"]
    return Phrasings(sentences, phrases)


def gerunds(p: dict, r: np.random.Generator) -> list[str]:
    """Participle phrases of the motion, for compositions."""
    kind = choice(p, "kind", KINDS)
    if kind == "walk":
        return ["tiptoeing forward", "walking forward on tiptoe", "sneaking forward on {poss} toes"]
    times = count_times(count_param(p, "count", 1, 20), r)
    return [f"rising onto {{poss}} toes {times}", f"going up on tiptoe {times}", f"raising {{poss}} heels {times}"]


def caption_frames(p: dict) -> tuple[list, list]:
    """Start and end frames of long captions: from standing; a walk comes to a stop, a rise ends standing."""
    ends = END_STOP if p.get("kind") == "walk" else END_STILL
    return list(START_STANDING), list(ends)
