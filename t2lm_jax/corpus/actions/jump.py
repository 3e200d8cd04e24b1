"""The jump family: two-footed jumps in place or forward, low or high.

`generate` draws a motion (the gait planner of t2lm_jax/corpus/gait.py), `phrasings` the candidate
templates of its captions (the contract: t2lm_jax/corpus/FAMILIES.md).
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.corpus.body import FPS, SIDES, ActionSample, Body
from t2lm_jax.corpus.gait import GRAVITY, SIGN, Plan, Stance, Swing, build, scale, spline, standing_height
from t2lm_jax.corpus.phrasing import Phrasings, choice, count_noun, count_param, count_times, pick

FAMILY = "jump"
# Lemmas of which every caption of the family contains at least one.
KEYWORDS = frozenset({"jump", "leap", "bound", "spring"})


def generate(rng: np.random.Generator, body: Body) -> ActionSample:
    """Two-footed jumps: crouch (knees and hips flex, arms swing back), push-off (heels rise, arms
    swing forward and up), flight on a ballistic parabola, toe-first landing into a crouch, then the
    next jump or recovery to standing.

    params: kind {"in_place","forward"}, count 1..3, height {"low","high"}, distance_m (total
    forward distance of the feet; 0.0 in place); _rise_m (pelvis rise at the apex above take-off).
    """
    kind = str(rng.choice(["in_place", "forward"]))
    count = int(rng.integers(1, 4))
    height_name = str(rng.choice(["low", "high"]))
    body_scale = scale(body)
    half_width = 0.09 * body_scale
    ankle_back = 0.03 * body_scale
    stand = standing_height(body, half_width, ankle_back)
    depth = (rng.uniform(0.12, 0.17) if height_name == "low" else rng.uniform(0.2, 0.27)) * body_scale
    rise = rng.uniform(0.08, 0.13) if height_name == "low" else rng.uniform(0.25, 0.35)
    flight = max(3, int(round(np.sqrt(8 * rise / GRAVITY) * FPS)))
    rise = GRAVITY * (flight / FPS) ** 2 / 8
    v0 = GRAVITY * flight / FPS / 2 / FPS  # m per frame at take-off
    per_jump = (rng.uniform(0.4, 0.8) if height_name == "low" else rng.uniform(0.6, 1.1)) * body_scale if kind == "forward" else 0.0
    take_off = stand + 0.05 * body_scale
    crouch_frames = int(rng.integers(9, 13))
    push_frames = int(np.clip(np.floor(3 * (take_off - stand + depth) / v0), 4, 6))
    absorb_depth = 0.65 * depth
    absorb_frames = int(np.clip(np.floor(3 * (take_off - stand + absorb_depth) / v0), 3, 6))
    start_rest = int(rng.integers(6, 11))
    t_c0 = start_rest
    t_c1 = t_c0 + crouch_frames
    knots = [(0, stand, 0.0), (t_c0, stand, 0.0), (t_c1, stand - depth, 0.0)]
    z_knots = [(0, 0.0, 0.0), (t_c0, 0.0, 0.0), (t_c1, -0.03, 0.0)]
    arm_knots = [(0, 0.0, 0.0), (t_c0, 0.0, 0.0), (t_c1, -0.9, 0.0)]
    lean_knots = [(0, 0.0, 0.0), (t_c0, 0.0, 0.0), (t_c1, 0.55 if height_name == "high" else 0.4, 0.0)]
    feet_z = [0.0]
    events = []
    t = t_c1
    for j in range(count):
        t_to = t + push_frames
        t_ld = t_to + flight
        t_ab = t_ld + absorb_frames
        z_from = feet_z[-1]
        z_to_feet = z_from + per_jump
        z_takeoff = z_from + (0.12 * body_scale if kind == "forward" else 0.0)
        z_land = z_to_feet - (0.1 * body_scale if kind == "forward" else 0.0)
        vh = (z_land - z_takeoff) / flight
        knots += [(t_to, take_off, v0), (t_ld, take_off, -v0), (t_ab, stand - absorb_depth, 0.0)]
        z_knots += [(t_to, z_takeoff, vh), (t_ld, z_land, vh), (t_ab, z_to_feet - 0.03, 0.0)]
        arm_up = 2.3 if height_name == "high" else 1.4
        arm_knots += [(t_to, arm_up, 0.0), (t_ld, 0.9, -0.1), (t_ab, -0.3 if j < count - 1 else 0.4, 0.0)]
        lean_knots += [(t_to, 0.05, 0.0), (t_ld, 0.15, 0.0), (t_ab, 0.45 if height_name == "high" else 0.35, 0.0)]
        events.append((t_to, t_ld))
        feet_z.append(z_to_feet)
        t = t_ab
    t_rec = t + int(rng.integers(9, 13))
    knots.append((t_rec, stand, 0.0))
    z_knots.append((t_rec, feet_z[-1], 0.0))
    arm_knots.append((t_rec, 0.0, 0.0))
    lean_knots.append((t_rec, 0.0, 0.0))
    num_frames = t_rec + int(rng.integers(6, 11))
    height = spline(num_frames, knots)
    root_z = spline(num_frames, z_knots)
    stances = {}
    for foot in SIDES:
        sign = SIGN[foot]
        st = [Stance(0, events[0][0], sign * half_width, -ankle_back, sign * 0.07, push_frames=3, push_pitch=0.9)]
        for j, (t_to, t_ld) in enumerate(events):
            off = events[j + 1][0] if j + 1 < count else num_frames - 1
            st.append(Stance(t_ld, off, sign * half_width, feet_z[j + 1] - ankle_back, sign * 0.07, land_frames=2,
                             land_pitch=0.5, push_frames=3 if j + 1 < count else 0, push_pitch=0.9))
        stances[foot] = st
    pelvis = np.zeros((num_frames, 3))
    lean = spline(num_frames, lean_knots)
    pelvis[:, 0] = 0.5 * lean
    swing = {foot: Swing(height=0.6 * rise + (0.12 if height_name == "high" else 0.03) * body_scale, peak=0.5,
                         clearance=0.03) for foot in SIDES}
    plan = Plan(root_xz=np.stack([np.zeros(num_frames), root_z], -1), heading=np.zeros(num_frames),
                stances=stances, pelvis_angles=pelvis, swing=swing, height=height, smooth=0.0)
    track, _ = build(plan, body)
    track.spine_flex(0.5 * lean)
    track.neck_flex(-0.6 * lean)
    arms = spline(num_frames, arm_knots)
    for arm in SIDES:
        track.shoulder_flex(arm, arms)
        track.shoulder_abduct(arm, 0.1)
        track.elbow_flex(arm, 0.25 + 0.2 * np.abs(arms) / 2.3)
    params = dict(kind=kind, count=count, height=height_name, distance_m=round(float(feet_z[-1]), 2),
                  _rise_m=round(float(rise), 3))
    return ActionSample(FAMILY, params, track)


# --- captions --------------------------------------------------------------------------------------

def phrasings(p: dict, r: np.random.Generator) -> Phrasings:
    """Candidate caption templates true of a jump motion with params `p`."""
    kind = choice(p, "kind", ("in_place", "forward"))
    count = count_param(p, "count", 1, 9)
    height = choice(p, "height", ("low", "high"))

    def h_adj():
        return pick(r, {"low": ["small", "low", "little"], "high": ["high", "big"]}[height])

    def h_adv():
        high = ["high", "up high" if kind == "in_place" else "high"]
        return pick(r, {"low": ["lightly", "a little", "low"], "high": high}[height])

    def where():
        return pick(r, {"in_place": ["in place", "on the spot"] + (["straight up"] if height == "high" else []),
                        "forward": ["forward", "ahead", "forwards"]}[kind])

    def times():
        return count_times(count, r)

    def jumps(adjective=True):
        return count_noun(count, "jump", "jumps", h_adj() if adjective else "", r)

    manner = "jumping high" if height == "high" else "staying low"
    sentences = [f"does {jumps()} {where()}", f"jumps {h_adv()} {where()} {times()}", f"makes {jumps()} {where()}",
                 f"jumps {h_adv()} {where()} {times()} with both feet", f"crouches and jumps {h_adv()} {where()} {times()}",
                 f"with both feet, {{subj}} jumps {h_adv()} {where()} {times()}"]
    phrases = [f"{jumps()} {where()}", f"jumping {h_adv()} {where()} {times()}"]
    if kind == "in_place":
        sentences += [f"jumps up/ADV and down/ADV {times()}, {manner}", f"springs up {times()}, {manner}",
                      f"leaps {h_adv()} {where()} {times()}" if height == "high"
                      else f"springs {pick(r, ['lightly', 'a little'])} {where()} {times()}"]
    else:
        sentences += [f"leaps forward {times()}, {manner}", f"bounds forward {times()}, {manner}",
                      f"leaps {h_adv()} {where()} {times()}"]
        phrases.append(f"{count_noun(count, 'leap', 'leaps', h_adj(), r)} forward")
    return Phrasings(sentences, phrases)
