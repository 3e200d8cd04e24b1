"""jumping_jacks: jumping jacks, also called star jumps (the generator and the phrasings of its captions).

One jumping jack is two small two-footed jumps: out (the feet land wide apart while the straight arms
swing out to the sides and up until the hands nearly meet above the head) and in (the feet land together
again while the arms swing back down to the sides). Numbers used (adult, 20 fps): a cycle of 0.85-1.15 s;
each of its two jumps is a flight of 0.2-0.3 s (4-6 frames: a pelvis rise of 5-11 cm above take-off on a
ballistic parabola, the feet 4.5-10 cm off the floor) and a ground contact of 0.2-0.4 s: a toe-first
landing whose knees soften the landing (the pelvis sinks 1.5-4 cm below the stance height, knees up to
~45 deg), then a push-off on the toes. Feet together: ankles 0.12-0.18 m apart; feet apart: 0.48-0.64 m
apart, toes turned out 10-20 deg. Arms: elbows almost straight (5-15 deg), abducted in the frontal plane
from hanging to overhead (wrists 0.17-0.27 m apart, 0.25-0.35 m above the head), the shoulders shrugging a
little at the top; they are overhead at the middle of the wide stance and down at the middle of the
narrow one. The trunk stays upright.
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.corpus.body import FPS, SIDES, ActionSample, Body, PoseTrack
from t2lm_jax.corpus.gait import GRAVITY, Plan, Stance, Swing, build, scale, spline, standing_height
from t2lm_jax.corpus.phrasing import Phrasings, count_noun, count_param, count_times, pick
from t2lm_jax.corpus.poses import DEG, MAX_FRAMES, SIGN, apply_arm, checked_length, keys, rest_arm, wrist_positions

FAMILY = "jumping_jacks"
# Lemmas of which every caption of the family contains at least one.
KEYWORDS = frozenset({"jack", "star", "spread", "apart"})
LEXICON = """
jack = NOUN
jacks jack NOUN
star = NOUN
spreading spread VERB
apart = ADV
"""

COUNTS = (2, 8)                  # jumping jacks per clip (inclusive)
FLIGHT_FRAMES = (4, 6)           # frames in the air per jump (inclusive): 4.9 / 7.7 / 11 cm of rise
NARROW_HALF_WIDTH = (0.06, 0.09)  # ankle from the midline with the feet together (m, x body scale)
WIDE_HALF_WIDTH = (0.24, 0.32)    # ... with the feet apart
WIDE_TOE_OUT = (0.17, 0.35)      # rad, each foot turned out when landing wide
HEEL_RISE = 0.03                 # pelvis above its stance height at take-off and touch-down (m, x scale)
SINK = (0.015, 0.04)             # knees soften: the pelvis sinks this far below stance height (m, x scale)
CONTACT_FRAMES = (2, 4)          # frames from touch-down to the lowest point (and from there to take-off)
APART_X = (0.095, 0.13)           # wrist from the midline with the arms overhead (m, x body scale)
TOP_ABDUCTION = (150 * DEG, 215 * DEG)  # searched for the overhead pose
CYCLE_S = (0.8, 1.3)             # the cycle stays within this (seconds)
REST_FRAMES = (6, 11)            # calm standing at the start and the end (frames, exclusive high)
PUSH_FRAMES = 3                  # the first push-off from the dip (frames)
DIP_FRAMES = (6, 9)              # the knees dip before the first jump (frames, exclusive high) ...
RECOVER_FRAMES = (8, 12)         # ... and straighten after the last landing
NARROW_TOE_OUT = 0.07            # rad, each foot turned out with the feet together
LAND_PITCH = 0.45                # rad of heel rise at touch-down (toes first) ...
PUSH_PITCH = 0.55                # ... and at take-off
TOP_FLEX_DEG = (4, 12)           # the overhead arms: a little forward of the frontal plane ...
TOP_ELBOW_DEG = (5, 15)          # ... elbows almost straight ...
SHRUG_DEG = (6, 12)              # ... shoulders raised
LEAN_DEG = (2, 5)                # the trunk leans forward a touch while bouncing ...
BOUNCE_LEAN_DEG = 3.0            # ... and a little more when the knees soften
ATTEMPTS = 12                    # draws of the timing before the quickest one is taken


def _contact_frames(rng, sink, speed):
    """Frames of one ground contact, touch-down to lowest point and lowest point to take-off: a cubic
    from the landing speed to rest has no overshoot when it lasts at most 3 depth / speed frames."""
    most = int(np.floor(3 * sink / max(speed, 1e-6)))
    down = int(np.clip(most, *CONTACT_FRAMES))
    up = int(np.clip(most - int(rng.integers(0, 2)), *CONTACT_FRAMES))
    return down, up


def _abduction_for(body: Body, side: str, base: np.ndarray, flex: float, elbow: float, apart_x: float) -> float:
    """The shoulder abduction (past vertical) that brings the wrist to `apart_x` from the midline."""
    grid = np.linspace(*TOP_ABDUCTION, 241)
    poses = np.stack([np.full_like(grid, flex), grid, np.zeros_like(grid), np.full_like(grid, elbow)], -1)
    outward = SIGN[side] * wrist_positions(body, side, base, poses)[:, 0]  # falls as the arm passes vertical
    return float(np.interp(-apart_x, -outward, grid))


def generate(rng: np.random.Generator, body: Body) -> ActionSample:
    """Jumping jacks in place: `count` cycles of a jump out to a wide stance with the arms swinging up
    overhead and a jump back in with the arms coming down, from standing to standing.

    params: count int 2..8 (jumping jacks, each one out and one in); _cycle_s (mean seconds per cycle),
    _rise_m (pelvis rise of each flight above take-off), _feet_apart_m (ankle distance in the wide stance).
    """
    count = int(rng.integers(COUNTS[0], COUNTS[1] + 1))
    body_scale = scale(body)
    ankle_back = 0.03 * body_scale
    narrow = rng.uniform(*NARROW_HALF_WIDTH) * body_scale
    wide = rng.uniform(*WIDE_HALF_WIDTH) * body_scale
    toe_out = rng.uniform(*WIDE_TOE_OUT)
    stand = {False: standing_height(body, narrow, ankle_back), True: standing_height(body, wide, ankle_back)}
    rise_toe = HEEL_RISE * body_scale
    start_rest = int(rng.integers(*REST_FRAMES))
    end_rest = int(rng.integers(*REST_FRAMES))

    # Time line: a dip and push-off from standing, then 2 * count flights, each followed by a contact;
    # a draw that does not fit the clip is drawn again, quicker (the shortest contacts fit 8 cycles).
    for attempt in range(ATTEMPTS):
        quick = attempt >= ATTEMPTS // 2
        flight = FLIGHT_FRAMES[0] if quick else int(rng.integers(FLIGHT_FRAMES[0], FLIGHT_FRAMES[1] + 1))
        speed = GRAVITY * flight / FPS / 2 / FPS  # vertical metres per frame at take-off and touch-down
        contacts = []
        for _ in range(2 * count):
            sink = rng.uniform(SINK[0], SINK[0] if quick else SINK[1]) * body_scale
            contacts.append((sink,) + _contact_frames(rng, sink + rise_toe, speed))
        dip = int(rng.integers(*DIP_FRAMES))
        recover = int(rng.integers(*RECOVER_FRAMES))
        cycle = sum(flight + c[1] + c[2] for c in contacts[:-1]) + flight + contacts[-1][1]
        total = start_rest + dip + PUSH_FRAMES + cycle + recover + end_rest
        if total <= MAX_FRAMES and cycle / count / FPS <= CYCLE_S[1]:
            break
        start_rest, end_rest = min(start_rest, REST_FRAMES[0]), min(end_rest, REST_FRAMES[0])
    num_frames = checked_length(total)

    # Pelvis height knots (frame, height, slope per frame) and the stances of each foot.
    t = start_rest
    knots = [(0, stand[False], 0.0), (t, stand[False], 0.0), (t + dip, stand[False] - SINK[0] * body_scale, 0.0)]
    t += dip
    take_off = t + PUSH_FRAMES
    knots.append((take_off, stand[False] + rise_toe, speed))
    stance_list = {side: [Stance(0, take_off, SIGN[side] * narrow, -ankle_back, SIGN[side] * NARROW_TOE_OUT,
                                 push_frames=PUSH_FRAMES, push_pitch=PUSH_PITCH)] for side in SIDES}
    lows_out, lows_in = [], [start_rest + dip]
    t = take_off
    for j, (sink, down, up) in enumerate(contacts):
        apart = j % 2 == 0
        land = t + flight
        low = land + down
        last = j == len(contacts) - 1
        knots.append((land, stand[apart] + rise_toe, -speed))
        knots.append((low, stand[apart] - sink, 0.0))
        (lows_out if apart else lows_in).append(low)
        off = num_frames - 1 if last else low + up
        if not last:
            knots.append((off, stand[apart] + rise_toe, speed))
        half = wide if apart else narrow
        yaw = toe_out if apart else NARROW_TOE_OUT
        for side in SIDES:
            stance_list[side].append(Stance(land, off, SIGN[side] * half, -ankle_back, SIGN[side] * yaw,
                                            land_frames=2, land_pitch=LAND_PITCH, push_frames=0 if last else up,
                                            push_pitch=0.0 if last else PUSH_PITCH))
        t = off
    knots.append((lows_in[-1] + recover, stand[False], 0.0))
    height = spline(num_frames, knots)
    rise = GRAVITY * (flight / FPS) ** 2 / 8
    swing = {side: Swing(height=0.9 * rise, peak=0.5, clearance=0.02 * body_scale) for side in SIDES}
    pelvis = np.zeros((num_frames, 3))
    plan = Plan(root_xz=np.zeros((num_frames, 2)), heading=np.zeros(num_frames), stances=stance_list,
                pelvis_angles=pelvis, swing=swing, height=height, smooth=0.0)
    track, _ = build(plan, body)

    # Arms: 0 hanging at the middle of each narrow contact, 1 overhead at the middle of each wide one.
    arm_keys = [(0, 0.0), (lows_in[0] - 2, 0.0)]
    for j in range(count):
        arm_keys += [(lows_out[j], 1.0), (lows_in[j + 1], 0.0)]
    overhead = keys(num_frames, arm_keys)
    # The top pose: nearly straight arms abducted past vertical until the wrists are APART_X from the
    # midline, a little flexed (hands a bit ahead of the shoulders), on shrugged shoulders.
    apart_x = rng.uniform(*APART_X) * body_scale
    rest = rest_arm(rng)
    shrug = rng.uniform(*SHRUG_DEG) * DEG
    lean = rng.uniform(*LEAN_DEG) * DEG
    base = PoseTrack.standing(1)
    base.spine_flex(lean)
    for side in SIDES:
        base.collar_raise(side, shrug)
    flex, elbow = rng.uniform(*TOP_FLEX_DEG) * DEG, rng.uniform(*TOP_ELBOW_DEG) * DEG
    for side in SIDES:
        top = np.array([flex, _abduction_for(body, side, base.angles[0], flex, elbow, apart_x), 0.0, elbow])
        apply_arm(track, side, rest + (top - rest) * overhead[:, None])
        track.collar_raise(side, shrug * overhead ** 2)
    # Upright trunk: a touch of forward lean while bouncing, the head level.
    bounce = np.clip((stand[False] - height) / (SINK[1] * body_scale), 0.0, 1.0)
    active = keys(num_frames, [(start_rest, 0.0), (start_rest + dip, 1.0), (lows_in[-1], 1.0),
                               (lows_in[-1] + recover, 0.0)])
    track.spine_flex(lean * active + BOUNCE_LEAN_DEG * DEG * bounce)
    track.neck_flex(-0.5 * lean * active)
    params = {"count": count, "_cycle_s": round(float(cycle / count / FPS), 2), "_rise_m": round(float(rise), 3),
              "_feet_apart_m": round(float(2 * wide), 2)}
    return ActionSample(FAMILY, params, track)


# --- captions --------------------------------------------------------------------------------------

def _jacks(count: int, r: np.random.Generator) -> str:
    """'five jumping jacks', '5 jumping jacks' (a count of 2 or more)."""
    return count_noun(count, "jumping jack", "jumping jacks", "", r)


def _stars(count: int, r: np.random.Generator) -> str:
    """'five star jumps'."""
    return count_noun(count, "star jump", "star jumps", "", r)


def phrasings(p: dict, r: np.random.Generator) -> Phrasings:
    count = count_param(p, "count", 1, 20)

    def times():
        return count_times(count, r)

    def jacks():
        return _jacks(count, r)

    def spread():
        return pick(r, ["spreading the arms and legs", "spreading {poss} arms and legs",
                        "spreading {poss} legs and arms"])

    sentences = [f"does {jacks()}", f"performs {jacks()}", f"does {_stars(count, r)}",
                 f"performs {_stars(count, r)}", f"does {jacks()} in place", f"jumps {times()}, {spread()}",
                 f"jumps in place {times()}, {spread()} each time",
                 f"does {jacks()}, raising {{poss}} arms over {{poss}} head",
                 f"jumps {{poss}} feet apart and back together {times()}, raising the arms overhead",
                 f"in place, {{subj}} does {jacks()}", f"does {jacks()} on the spot",
                 f"jumps with the legs apart and the arms overhead {times()}"]
    phrases = [jacks(), f"{jacks()} in place", _stars(count, r), f"{jacks()} on the spot",
               f"jumping and {spread()} {times()}"]
    return Phrasings(sentences, phrases)


def gerunds(p: dict, r: np.random.Generator) -> list[str]:
    """Participle phrases: 'jumping five times, spreading the arms and legs', 'jumping in place five times,
    spreading the legs and arms'."""
    count = count_param(p, "count", 1, 20)
    return [f"jumping {count_times(count, r)}, spreading the arms and legs",
            f"jumping in place {count_times(count, r)}, spreading the legs and arms",
            f"jumping and spreading the arms and legs {count_times(count, r)}"]
