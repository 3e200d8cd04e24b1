"""dance: a simple dance — step touches from side to side to a beat, or a spin on the spot with the arms out.

The movement, at 20 fps:

* step_touch: to a beat of 100-130 beats per minute (a beat every 0.46-0.6 s), the foot on one side steps
  out to that side (0.34-0.48 m) and lands on a beat, the weight moves over it, and the other foot closes
  and touches the floor beside it (ankles 13-17 cm apart) on the next beat without taking the weight; then
  the same the other way: 4-8 moves, one every two beats (two steps per second). The pelvis rides over the
  foot that bears the weight, swaying 0.2-0.3 m to each side, its far hip dropping a few degrees, and
  the knees bounce on every beat (10-18 deg of extra flexion); the pelvis dips 7-13 cm below standing
  at each step, where the feet are widest apart and the knees most bent. The arms
  either swing from side to side with the sway (elbows bent ~60-100 deg: the arm on the side the body
  moves to opens out, the other swings across the front, the trunk swaying 3-6 deg against the hips) or
  are raised out and up with the elbows bent 55-70 deg, hands above the head, pumping forward on the beat,
  the trunk kept upright over the swaying hips. The feet lift 6-9 cm: dance steps are lifted, not shuffled.
* spin: the arms open out to the sides (abducted 75-90 deg, elbows nearly straight) while the knees dip
  (0.4-0.6 s), then a full turn on the spot in quick turning steps (7-8 steps of 0.33-0.43 s, each turning
  the body 55-70 deg; the turn takes 1.7-2.4 s with a peak of 150-220 deg/s), the head leading into the
  turn by 15-25 deg, a short hold with the arms out, and the arms come down.

Clips start and end standing still (0.5-0.9 s of calm before, 0.4-0.9 s after).
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d

from t2lm_jax.corpus.body import FPS, SIDES, ActionSample, Body
from t2lm_jax.corpus.gait import MAX_FRAMES, Plan, Stance, Swing, build, ease, scale, trunk, turning_stances
from t2lm_jax.corpus.phrasing import Phrasings, choice, pick
from t2lm_jax.corpus.poses import DEG, OTHER, SIGN, apply_arm, checked_length, frames, plateau, rest_arm

FAMILY = "dance"
STYLES = ("step_touch", "spin")
ARM_STYLES = ("swing", "raised")
# Lemmas of which every caption of the family contains at least one.
KEYWORDS = frozenset({"dance", "spin", "twirl"})
LEXICON = """
dance = VERB,NOUN
dances dance VERB,NOUN
dancing dance VERB
happily = ADV
happy = ADJ
cheerfully = ADV
sway = VERB
sways sway VERB
swaying sway VERB
twirl = VERB,NOUN
twirls twirl VERB
twirling twirl VERB
beat = NOUN
music = NOUN
rhythm = NOUN
spread = VERB
wide = ADV,ADJ
open = ADJ,VERB
opens open VERB
"""

BPM = (100.0, 130.0)             # step_touch tempo (beats per minute; a move every two beats)
MOVES = (4, 8)                   # step touches (each to one side)
STEP_M = (0.34, 0.48)            # travel of the stepping foot (x body scale)
TOUCH_GAP_M = (0.13, 0.17)       # ankle to ankle where the closing foot touches (x body scale)
LEAD_SWING = 0.55                # beats the stepping foot swings (it lands on a beat)
TRAIL_LIFT = 0.3                 # beats after that landing the other foot lifts (it touches on the next beat)
KNEE_BASE = 0.2                  # rad: the stance knee between bounces ...
KNEE_BOUNCE = (0.18, 0.32)       # ... and the extra flexion on each beat
STEP_LIFT_M = (0.06, 0.09)       # swing height of the dance steps (x body scale)
HIP_DROP_DEG = (3.0, 5.0)        # pelvic obliquity at the far side of the sway
ARM_LAG = 2                      # frames the swinging arms lag the sway
SPIN_STEP_DEG = (55.0, 70.0)     # heading change per turning step of the spin
SPIN_STEP_S = (0.33, 0.43)
ARMS_OUT_DEG = (75.0, 90.0)      # spin: shoulder abduction of the open arms
SPOT_DEG = (15.0, 25.0)          # spin: the head leads into the turn


def generate(rng: np.random.Generator, body: Body) -> ActionSample:
    """A little dance: step touches from side to side, or a spin on the spot with the arms out.

    params: style {"step_touch","spin"}; _arms {"swing","raised"} (step_touch: the arms swing with the sway,
    or are raised and pump; "out" for a spin), _moves (step touches; 0 for a spin), _bpm (step_touch tempo;
    0 for a spin), _first {"left","right"} (the side stepped to first, or the spin's direction).
    """
    style = str(rng.choice(STYLES))
    if style == "step_touch":
        return _step_touch(rng, body)
    return _spin(rng, body)


def _beat_pulse(t: np.ndarray, first_beat: float, beat: float) -> np.ndarray:
    """[T] 1 on every beat, 0 half-way between beats (a raised cosine)."""
    return 0.5 * (1.0 + np.cos(2 * np.pi * (t - first_beat) / beat))


def _step_touch(rng: np.random.Generator, body: Body) -> ActionSample:
    body_scale = scale(body)
    beat = 60.0 / rng.uniform(*BPM) * FPS
    step = rng.uniform(*STEP_M) * body_scale
    gap = rng.uniform(*TOUCH_GAP_M) * body_scale
    reach = 0.5 * (step + gap)  # a stepping foot lands this far from the middle
    half_width = 0.085 * body_scale
    ankle_back = 0.03 * body_scale
    first = str(rng.choice(SIDES))
    arms = str(rng.choice(ARM_STYLES))
    start, end = frames(rng, 0.5, 0.9), frames(rng, 0.4, 0.9)
    first_beat = start + LEAD_SWING * beat
    most = int((MAX_FRAMES - 2 - first_beat - end - 1.5 * beat) // (2 * beat))
    moves = int(rng.integers(MOVES[0], min(MOVES[1], most) + 1))
    last_touch = first_beat + (2 * moves - 1) * beat
    num_frames = checked_length(int(np.ceil(last_touch + 1.5 * beat)) + end)
    t = np.arange(num_frames, dtype=np.float64)

    bounce = rng.uniform(*KNEE_BOUNCE)
    dancing = plateau(num_frames, start - 0.5 * beat, first_beat, last_touch, last_touch + 1.5 * beat)
    knee = lambda f: KNEE_BASE * np.interp(f, t, dancing) + 0.06 + bounce * np.interp(  # noqa: E731
        f, t, dancing * _beat_pulse(t, first_beat, beat))
    stances = {foot: [Stance(0, 0, SIGN[foot] * half_width, -ankle_back, SIGN[foot] * 0.06, knee=knee)]
               for foot in SIDES}
    sway_keys = [(0.0, 0.0), (first_beat - LEAD_SWING * beat - 0.5 * beat, 0.0)]
    for k in range(moves):
        direction = first if k % 2 == 0 else OTHER[first]
        lead, trail = direction, OTHER[direction]
        sign = SIGN[direction]
        landing = first_beat + 2 * k * beat
        touch = landing + beat
        before = stances[lead][-1]
        before.off = int(round(landing - LEAD_SWING * beat))
        before.push_frames, before.push_pitch = 2, 0.3
        stances[lead].append(Stance(int(round(landing)), 0, sign * reach, -ankle_back, SIGN[lead] * 0.06,
                                    land_frames=1, land_pitch=0.12, knee=knee))
        support = stances[trail][-1]
        support.off = int(round(landing + TRAIL_LIFT * beat))
        support.push_frames, support.push_pitch = 2, 0.3
        stances[trail].append(Stance(int(round(touch)), 0, sign * (reach - gap), -ankle_back, SIGN[trail] * 0.06,
                                     land_frames=2, land_pitch=0.25, knee=knee))
        if k == 0:  # the weight goes onto the other foot just before the first step
            sway_keys.append((landing - LEAD_SWING * beat, -sign * 0.4 * half_width))
        sway_keys += [(landing + TRAIL_LIFT * beat, sign * (reach - 0.015 * body_scale)),
                      (touch + 0.2 * beat, sign * (reach - 0.3 * gap))]
    for foot in SIDES:
        stances[foot][-1].off = num_frames - 1
    final = SIGN[first if (moves - 1) % 2 == 0 else OTHER[first]]
    sway_keys.append((last_touch + beat, final * (reach - 0.5 * gap)))
    times, values = zip(*sway_keys)
    root_x = gaussian_filter1d(np.interp(t, times, values), 0.25 * beat, mode="nearest")
    sway = root_x / reach  # -1 (over the right foot) .. 1 (over the left)
    pelvis = np.zeros((num_frames, 3))
    pelvis[:, 2] = rng.uniform(*HIP_DROP_DEG) * DEG * sway  # the far hip drops (Rz +: the right hip)
    lift = rng.uniform(*STEP_LIFT_M) * body_scale
    swing = {foot: Swing(height=lift, peak=0.45, clearance=0.03 * body_scale) for foot in SIDES}
    plan = Plan(root_xz=np.stack([root_x, np.zeros(num_frames)], -1), heading=np.zeros(num_frames),
                stances=stances, pelvis_angles=pelvis, swing=swing, smooth=1.5)
    track, _ = build(plan, body)
    trunk(track, lean=0.02 * dancing)
    trunk_sway = rng.uniform(3, 6) * DEG
    if arms == "swing":
        track.spine_side(-trunk_sway * sway)  # the trunk sways against the hips
    else:  # under raised arms the trunk stays upright: the spine takes out the rest of the pelvic obliquity
        track.spine_side(0.3 * pelvis[:, 2])
    pulse = dancing * _beat_pulse(t, first_beat, beat)
    lagged = np.concatenate([np.repeat(sway[:1], ARM_LAG), sway[:-ARM_LAG]])  # the arms follow the sway
    rest = rest_arm(rng)
    if arms == "swing":
        out = np.array([rng.uniform(15, 25), rng.uniform(40, 55), rng.uniform(0, 10), rng.uniform(55, 70)]) * DEG
        # the upper arm forward and turned in, the forearm across the front of the chest
        across = np.array([rng.uniform(50, 60), rng.uniform(0, 8), -rng.uniform(30, 45), rng.uniform(85, 100)]) * DEG
        for side in SIDES:
            toward = SIGN[side] * lagged  # 1: the body moves to this arm's side, the arm opens out
            pose = 0.5 * (out + across) + 0.5 * (out - across) * toward[:, None]
            pose[:, 3] += 10 * DEG * pulse
            apply_arm(track, side, rest + (pose - rest) * dancing[:, None])
    else:
        # upper arms out and up, forearms up, hands above the head (the wave's raised pose, elbows more bent)
        up = np.array([rng.uniform(10, 20), rng.uniform(115, 130), rng.uniform(80, 95), rng.uniform(55, 70)]) * DEG
        for side in SIDES:
            pose = np.broadcast_to(up, (num_frames, 4)).copy()
            pose[:, 0] += 12 * DEG * pulse  # the arms pump forward on the beat
            apply_arm(track, side, rest + (pose - rest) * dancing[:, None])
    params = {"style": "step_touch", "_arms": arms, "_moves": moves, "_bpm": round(60.0 * FPS / beat, 1),
              "_first": first}
    return ActionSample(FAMILY, params, track)


def _spin(rng: np.random.Generator, body: Body) -> ActionSample:
    body_scale = scale(body)
    side = str(rng.choice(SIDES))
    sign = SIGN[side]
    per_step = rng.uniform(*SPIN_STEP_DEG)
    num_steps = int(np.ceil(360.0 / per_step)) + 1
    step_frames = rng.uniform(*SPIN_STEP_S) * FPS
    swing_frames = 0.6 * step_frames
    d = {"start": frames(rng, 0.5, 0.9), "open": frames(rng, 0.4, 0.6), "hold": frames(rng, 0.3, 0.5),
         "close": frames(rng, 0.4, 0.6), "end": frames(rng, 0.4, 0.8)}
    turning = d["start"] + d["open"]
    landings = turning + swing_frames + step_frames * np.arange(num_steps)
    stop = int(np.ceil(landings[-1]))
    num_frames = checked_length(stop + d["hold"] + d["close"] + d["end"])
    t = np.arange(num_frames, dtype=np.float64)
    turn_start, turn_end = turning - 1.0, landings[-1] - 0.3 * step_frames
    progress = (t - turn_start) / (turn_end - turn_start)
    heading = sign * 2 * np.pi * ease(progress)
    half_width = 0.08 * body_scale
    ankle_back = 0.03 * body_scale
    dip = rng.uniform(0.15, 0.25)
    prep = plateau(num_frames, d["start"], turning - 2, turning + 2, turning + 0.5 * step_frames)
    knee = lambda f: 0.12 + dip * np.interp(f, t, prep)  # noqa: E731
    stances = turning_stances(heading, landings, swing_frames, step_frames, side, half_width, ankle_back,
                              push_pitch=0.35, land_pitch=0.15, knee=knee, step_knee=knee)
    pelvis = np.zeros((num_frames, 3))
    swing = {foot: Swing(height=0.05 * body_scale, peak=0.45, clearance=0.025 * body_scale) for foot in SIDES}
    plan = Plan(root_xz=np.zeros((num_frames, 2)), heading=heading, stances=stances, pelvis_angles=pelvis,
                swing=swing, smooth=1.5)
    track, _ = build(plan, body)
    trunk(track, lean=0.02)
    spinning = np.sin(np.pi * np.clip(progress, 0.0, 1.0))
    track.neck_twist(sign * rng.uniform(*SPOT_DEG) * DEG * spinning)
    open_arms = plateau(num_frames, d["start"], turning, stop + d["hold"], stop + d["hold"] + d["close"])
    out = np.array([rng.uniform(0, 15), rng.uniform(*ARMS_OUT_DEG), rng.uniform(-5, 10), rng.uniform(10, 25)]) * DEG
    rest = rest_arm(rng)
    for arm in SIDES:
        apply_arm(track, arm, rest + (out - rest) * open_arms[:, None])
    params = {"style": "spin", "_arms": "out", "_moves": 0, "_bpm": 0.0, "_first": side}
    return ActionSample(FAMILY, params, track)


# --- captions --------------------------------------------------------------------------------------


def phrasings(p: dict, r: np.random.Generator) -> Phrasings:
    """Candidate caption templates true of a dance with params `p`."""
    style = choice(p, "style", STYLES)
    if style == "step_touch":
        arms = choice(p, "_arms", ARM_STYLES)

        def sides_():
            return pick(r, ["from side/NOUN to side/NOUN", "side/NOUN to side/NOUN"])

        sentences = [f"dances, stepping {sides_()}", f"does a little dance, stepping {sides_()}",
                     f"dances happily, stepping {sides_()}", f"dances in place, stepping {sides_()} and bouncing",
                     f"steps/VERB {sides_()} to the beat/NOUN, dancing", f"dances {sides_()} to the music",
                     f"sways {sides_()}, dancing to the rhythm", f"bounces to the beat/NOUN, dancing {sides_()}",
                     f"does a step touch/NOUN dance {sides_()}", f"dances cheerfully, swaying {sides_()}"]
        phrases = [f"a little dance {sides_()}", f"dancing {sides_()}", "a step touch/NOUN dance",
                   f"a happy dance, stepping {sides_()}"]
        if arms == "swing":
            sentences += ["dances, swaying and moving the arms to the beat/NOUN",
                          f"dances {sides_()}, moving {{poss}} arms with the beat/NOUN"]
            phrases.append("dancing and moving the arms from side/NOUN to side/NOUN")
        else:
            sentences += [f"dances with {{poss}} arms up, stepping {sides_()}", "dances with the hands in the air",
                          f"raises {{poss}} arms and dances, stepping {sides_()}"]
            phrases.append("dancing with the arms up")
        return Phrasings(sentences, phrases)
    sentences = ["spins around while dancing", "dances and spins around once",
                 "does a dance spin/NOUN with {poss} arms out", "spins around with the arms out",
                 "dances, turning a full circle with {poss} arms out",
                 "twirls around once with the arms out", "spins all the way around with {poss} arms held out",
                 "spins in place once, arms spread/VERB wide", "spins around on the spot with open arms",
                 "opens {poss} arms and spins around, dancing"]
    phrases = ["a dance spin/NOUN", "a spin/NOUN with the arms out", "spinning around with the arms out",
               "a little dance with a spin/NOUN", "twirling around once with open arms"]
    return Phrasings(sentences, phrases)


def gerunds(p: dict, r: np.random.Generator) -> list[str]:
    """Participle phrases of the dance ("dancing from side to side", "spinning around with the arms out")."""
    style = choice(p, "style", STYLES)
    if style == "step_touch":
        out = ["dancing from side/NOUN to side/NOUN", "stepping from side/NOUN to side/NOUN to the beat/NOUN, dancing",
               "dancing happily from side/NOUN to side/NOUN"]
        if p.get("_arms") == "swing":
            out.append("dancing and moving {poss} arms from side/NOUN to side/NOUN")
        return out
    return ["spinning around with {poss} arms out", "dancing and spinning around once", "twirling around once"]
