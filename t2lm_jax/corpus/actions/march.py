"""The march family: marching in place (knees lifted, arms swinging) or high knees (running in place).

`generate` draws a motion (the gait planner of t2lm_jax/corpus/gait.py), `phrasings` the candidate
templates of its captions (the contract: t2lm_jax/corpus/FAMILIES.md).

Biomechanics used (adult, 20 fps). Marching in place: 100-130 steps/min (0.46-0.6 s a step), the thigh
lifted to 60-78 deg of hip flexion with the knee bent ~30 deg more than the hip (the foot hangs a little
behind the knee, toes pointing down), the stance leg about straight, a short double support (stance ~56-62 %
of the cycle), forefoot-first landings, the pelvis swaying ~2 cm over the stance foot with the lifted side's
hip hitched up, the trunk upright, the arms swinging opposite to the legs with the elbows bent ~60-80 deg.
High knees: running in place at 150-180 steps/min (0.33-0.4 s a step), the thighs driven to horizontal or a
little above (88-100 deg) with the heel pulled under the knee (knee ~125-145 deg), landings and push-offs
on the balls of the feet, stance ~34-40 % of the cycle so that each step has a short flight, the stance knee
flexing ~30 deg, a slight forward lean and the arms pumping with the elbows at ~90 deg. In both the feet
come down where they left (no travel); the first lift is lower and the last a little lower (a smooth start
and stop), and the clip starts and ends standing.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.ndimage import gaussian_filter1d

from t2lm_jax.corpus.body import FPS, SIDES, ActionSample, Body, smoothstep
from t2lm_jax.corpus.gait import (
    MAX_FRAMES, SIGN, STAND_KNEE, Leg, Plan, Stance, Swing, apply, arm_swing, build, rx, scale, skew_bump, trunk,
)
from t2lm_jax.corpus.phrasing import Phrasings, choice, pick

FAMILY = "march"
# Lemmas of which every caption of the family contains at least one.
KEYWORDS = frozenset({"march", "knee", "jog", "run"})
# Words of these captions that t2lm_jax/corpus/lexicon.txt lacks.
LEXICON = """
doing do VERB
pumping pump VERB
exercise = NOUN
"""

STYLES = ("march", "high_knees")
OTHER = {"left": "right", "right": "left"}


@dataclasses.dataclass(frozen=True)
class _Style:
    """The numbers of one style."""

    cadence: tuple          # steps/min
    hip: tuple              # peak hip flexion (deg)
    knee_extra: tuple       # knee flexion beyond the hip's at the peak (deg): the heel under or behind the knee
    duty: tuple             # stance share of the cycle
    foot_pitch: float       # swing foot pitch (rad, toes down)
    land: tuple             # (frames, pitch) of the landing rocker (pitch > 0: forefoot first)
    push: tuple             # (frames, pitch) of the push-off rocker
    knee_load: float        # stance knee bend after landing (rad) ...
    knee_frames: float      # ... over about this many frames (a Gaussian's sigma)
    lean: float             # trunk lean (rad, forward)
    arm_gain: float         # arm swing per hip flexion
    elbow: tuple            # elbow bend (rad)
    min_steps: int          # fewest foot lifts


_STYLES = {
    "march": _Style(cadence=(100, 130), hip=(60, 78), knee_extra=(28, 38), duty=(0.56, 0.62), foot_pitch=0.35,
                    land=(2, 0.2), push=(0, 0.0), knee_load=0.1, knee_frames=1.5, lean=0.0, arm_gain=0.9,
                    elbow=(1.0, 1.4), min_steps=10),
    "high_knees": _Style(cadence=(150, 180), hip=(88, 100), knee_extra=(38, 46), duty=(0.34, 0.40),
                         foot_pitch=0.45, land=(2, 0.4), push=(2, 0.5), knee_load=0.55, knee_frames=2.0, lean=0.08,
                         arm_gain=1.1, elbow=(1.35, 1.6), min_steps=14),
}
FIRST_LIFT, LAST_LIFT = 0.75, 0.85   # the first and last lifts are this share of the others (smooth start, stop)
SWAY_M = 0.02                        # pelvis shift over the stance foot (m, reference body)
HIP_HITCH = 0.03                     # pelvic obliquity (rad): the lifted side's hip rises


def generate(rng: np.random.Generator, body: Body) -> ActionSample:
    """Marching in place or high knees (running in place), from standing to standing.

    params: style {"march","high_knees"}; _steps (foot lifts, not judged), _cadence (steps/min),
    _hip_deg (peak hip flexion of the full lifts).
    """
    style = str(rng.choice(STYLES))
    return march_with(rng, body, style)


def march_with(rng: np.random.Generator, body: Body, style: str) -> ActionSample:
    """A march of the given style; everything else drawn from `rng`."""
    s = _STYLES[style]
    body_scale = scale(body)
    cadence = rng.uniform(*s.cadence)
    step = 60.0 / cadence * FPS
    swing_frames = 2 * step * (1 - rng.uniform(*s.duty))
    hip_peak = np.deg2rad(rng.uniform(*s.hip))
    knee_peak = hip_peak + np.deg2rad(rng.uniform(*s.knee_extra))
    start_rest, end_rest = int(rng.integers(8, 13)), int(rng.integers(8, 13))
    most = int((MAX_FRAMES - start_rest - end_rest - swing_frames - 2) / step)
    num_steps = int(rng.integers(min(s.min_steps, most), min(most, 24) + 1))
    lead = str(rng.choice(SIDES))
    half_width, ankle_back = 0.085 * body_scale, 0.03 * body_scale
    offs = start_rest + step * np.arange(num_steps)
    lands = offs + swing_frames
    num_frames = int(np.ceil(lands[-1])) + end_rest + 1
    t = np.arange(num_frames, dtype=np.float64)

    stances = {side: [Stance(0, 0, SIGN[side] * half_width, -ankle_back, SIGN[side] * 0.06)] for side in SIDES}
    legs = {side: Leg(body, side) for side in SIDES}
    hold = {side: np.zeros((num_frames, 3)) for side in SIDES}
    weight = {side: np.zeros(num_frames) for side in SIDES}
    pitch = {side: np.zeros(num_frames) for side in SIDES}
    amplitude = np.ones(num_steps)
    amplitude[0], amplitude[-1] = FIRST_LIFT, LAST_LIFT
    for k in range(num_steps):
        side = lead if k % 2 == 0 else OTHER[lead]
        previous = stances[side][-1]
        off, land = int(round(offs[k])), int(round(lands[k]))
        previous.off = off
        previous.push_frames, previous.push_pitch = s.push
        # the lifted foot: from the floor up to the knee-up pose and back down (a body-relative hold)
        leg = legs[side]
        hip, knee = amplitude[k] * hip_peak, amplitude[k] * knee_peak
        frames = slice(off, land + 1)
        hold[side][frames] = leg.hip + apply(rx(-hip), leg.thigh + apply(rx(knee), leg.shin))
        weight[side][frames] = skew_bump((t[frames] - off) / (land - off), 0.45)
        pitch[side][frames] = s.foot_pitch

        def stance_knee(f, land=land):  # a knee bend just after landing
            return STAND_KNEE + s.knee_load * np.exp(-0.5 * ((f - land - 1.5) / s.knee_frames) ** 2)

        stances[side].append(Stance(land, 0, previous.x, previous.z, previous.yaw, land_frames=s.land[0],
                                    land_pitch=s.land[1], knee=stance_knee))
    for side in SIDES:
        stances[side][-1].off = num_frames - 1

    support = np.zeros(num_frames)  # +1 on the left foot alone, -1 on the right alone
    for side in SIDES:
        for st in stances[side]:
            support[st.land: st.off + 1] += SIGN[side]
    support = gaussian_filter1d(support, 0.25 * step, mode="nearest")
    root_xz = np.stack([SWAY_M * body_scale * support, np.zeros(num_frames)], -1)
    pelvis = np.zeros((num_frames, 3))
    pelvis[:, 2] = -HIP_HITCH * support
    swing = {side: Swing(height=0.02 * body_scale, peak=0.45, clearance=0.02 * body_scale, hold_rel=hold[side],
                         hold_weight=weight[side], hold_pitch=pitch[side]) for side in SIDES}
    plan = Plan(root_xz=root_xz, heading=np.zeros(num_frames), stances=stances, pelvis_angles=pelvis, swing=swing,
                gap_fill="ballistic" if style == "high_knees" else "linear", smooth=1.0)
    track, _ = build(plan, body)
    active = smoothstep((t - start_rest + 2) / step) * smoothstep((lands[-1] + 2 - t) / step)
    trunk(track, lean=s.lean * active)
    elbow = rng.uniform(*s.elbow)
    arm_swing(track, gain=s.arm_gain, elbow=0.2 + (elbow - 0.2) * active, elbow_gain=0.2)
    params = dict(style=style, _steps=int(num_steps), _cadence=round(float(cadence), 1),
                  _hip_deg=round(float(np.rad2deg(hip_peak)), 1))
    return ActionSample(FAMILY, params, track)


# --- captions --------------------------------------------------------------------------------------

def _where(r):
    return pick(r, ["in place", "in place", "on the spot"])


def phrasings(p: dict, r: np.random.Generator) -> Phrasings:
    """Candidate caption templates true of a march motion with params `p`."""
    style = choice(p, "style", STYLES)
    if style == "march":
        sentences = [f"marches {_where(r)}", f"marches {_where(r)}", f"lifts the knees high, marching {_where(r)}",
                     f"marches {_where(r)}, lifting {{poss}} knees high",
                     f"marches {_where(r)}, moving {{poss}} arms back and forth",
                     f"steps/VERB {_where(r)}, raising {{poss}} knees high",
                     f"marches {_where(r)} without moving forward",
                     f"stays {_where(r)} and marches, lifting one knee after the other",
                     f"raises {{poss}} knees one after the other, marching {_where(r)}",
                     f"staying {_where(r)}, {{subj}} marches, lifting one knee and then the other",
                     f"marches {_where(r)}, bringing each knee up in turn"]
        phrases = [f"marching {_where(r)}", f"a march/NOUN {_where(r)}", f"marching {_where(r)}, knee after knee",
                   f"marching {_where(r)}, lifting the knees"]
    else:
        sentences = [f"jogs {_where(r)} with high/ADJ knees", "does high/ADJ knees", f"does high/ADJ knees {_where(r)}",
                     f"runs {_where(r)}, bringing {{poss}} knees up high",
                     f"jogs {_where(r)}, lifting {{poss}} knees high",
                     f"runs {_where(r)} with high/ADJ knees",
                     f"brings {{poss}} knees up high while jogging {_where(r)}",
                     f"does a high/ADJ knees/NOUN exercise {_where(r)}",
                     f"jogs {_where(r)}, pumping {{poss}} arms and lifting the knees high",
                     f"quickly lifts {{poss}} knees to hip/NOUN height, running {_where(r)}",
                     f"staying {_where(r)}, {{subj}} runs with high/ADJ knees"]
        phrases = ["high/ADJ knees", f"high/ADJ knees {_where(r)}", f"jogging {_where(r)} with high/ADJ knees",
                   f"running {_where(r)} with high/ADJ knees", f"a high/ADJ knees/NOUN exercise {_where(r)}"]
    return Phrasings(sentences, phrases)


def gerunds(p: dict, r: np.random.Generator) -> list[str]:
    """Participle phrases of a march motion ("marching in place", "jogging in place with high knees")."""
    style = choice(p, "style", STYLES)
    if style == "march":
        return [f"marching {_where(r)}", f"marching {_where(r)}, lifting the knees high",
                f"marching {_where(r)}, raising one knee after the other"]
    return ["doing high/ADJ knees", f"jogging {_where(r)} with high/ADJ knees",
            f"running {_where(r)} with high/ADJ knees"]
