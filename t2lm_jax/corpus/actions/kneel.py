"""kneel: kneeling down on one knee or both and getting back up (the generator and the phrasings of its
captions).

How a person kneels on one knee without using the hands (numbers for an adult, 20 fps): the kneeling leg
steps back 0.5-0.8 s (the foot lands on the ball, heel up, ~0.85 m behind the front foot), the body
lowers 0.7-1.1 s over the front foot, which stays flat, until the kneeling knee rests on the floor (knee
joint ~5.5 cm up) below the hip (thigh within a few degrees of vertical), its shin along the floor
behind, the toes tucked under (the foot 55-70 deg from the floor); the front shin is about vertical, the
front knee bent 85-100 deg, the pelvis 0.47-0.58 m above the floor (by body size), the trunk upright (a
10-15 deg lean on the way down). The pose is held 1-3 s. Standing up reverses it with more trunk lean (15-25 deg, the
weight forward over the front foot), and the back foot steps forward beside the front one. On both
knees, the front leg follows: the weight shifts back onto the kneeling knee, the front foot lifts and
its knee comes down beside the other (0.8-1.2 s) while the hips settle back behind the knees (thighs
20-40 deg from vertical), which lowers the pelvis by 2-9 cm; getting up brings that foot forward again
first. Every foot point is at or above the floor and the lowest is on it: the toes of a
kneeling leg touch the floor with the front foot, and a kneeling knee rests at the height of the toes'
floor contact plus the knee's own radius.
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.corpus.body import (
    FPS, L_ANKLE, L_HIP, L_KNEE, R_ANKLE, R_HIP, R_KNEE, SIDES, ActionSample, Body, PoseTrack, smoothstep,
)
from t2lm_jax.corpus.gait import Leg, hermite, rx, ry, scale, set_root_motion, skew_bump, spline, standing_height
from t2lm_jax.corpus.phrasing import CaptionError, Phrasings, checked_side, choice, pick
from t2lm_jax.corpus.poses import DEG, OTHER, SIGN, apply_arm, checked_length, fit_length, frames, keys, rest_arm

FAMILY = "kneel"
# Lemmas of which every caption of the family contains at least one.
KEYWORDS = frozenset({"kneel", "knee"})
LEXICON = """
kneel = VERB,NOUN
kneels kneel VERB
kneeling kneel VERB
drop = VERB
drops drop VERB
floor = NOUN
"""

LEG_JOINTS = {"left": (L_HIP, L_KNEE, L_ANKLE), "right": (R_HIP, R_KNEE, R_ANKLE)}
KNEE_ON_FLOOR = 0.055            # kneeling knee joint above the floor (m, x body scale)
FOOT_OUT = 0.015                 # feet and knees this far outside the hip joints (m, x body scale)
FRONT_KNEE_DEG = (85, 100)       # front knee on one knee
THIGH_BACK_DEG = (-3, 8)         # kneeling thigh from vertical, the hip ahead of the knee (one knee)
SIT_BACK_DEG = (20, 40)          # both knees: thighs from vertical, the hips behind the knees
TOES_TUCKED = (0.55, 0.8)        # rad of heel rise of a kneeling foot on its toes (flat: 0)
LUNGE_PITCH = (0.35, 0.5)        # rad of heel rise of the back foot before the knee goes down
LUNGE_KNEE = 0.35                # rad: the straightest knees of the lunge before going down
LUNGE_AHEAD = 0.04               # the pelvis in the lunge: this far ahead of the middle of the feet (m, x scale),
LUNGE_BELOW = 0.01               # ... this far below its highest, ...
LUNGE_TOWARD_FRONT = (0.0, 0.02)  # ... and this far over toward the front foot
THROUGH_SPEED = 0.6              # the pelvis passes the lunge at this share of its mean speed down (or up)
LEAN_DOWN_DEG = (10, 15)         # trunk lean going down ...
LEAN_UP_DEG = (15, 25)           # ... and getting up (the weight forward over the front foot) ...
LEAN_UP_EARLY = 3                # ... which starts this many frames before the hips rise
BALANCE_ARM = ((15, 30), (4, 10), (10, 25))  # arms forward while moving: shoulder flexion, abduction, elbow (deg)
STEP_LIFT = (0.04, 0.06)         # the stepping foot's ankle rises this much mid-step (m, x body scale)
SECOND_LIFT = (0.05, 0.08)       # both knees: the second foot's ankle rises this much on its way back (m, x scale) ...
SECOND_LIFT_PEAK = 0.35          # ... highest at this share of the way (it lifts off, then sweeps back low)


def _tucked_ankle(leg: Leg, toe, yaw: float, pitch) -> np.ndarray:
    """[T, 3] ankle positions of a foot standing on its toe joint `toe` [3] (on the floor) with this heel
    rise (pitch [T], rad) and yaw."""
    pitch = np.atleast_1d(np.asarray(pitch, np.float64))
    foot = ry(np.full_like(pitch, yaw)) @ rx(pitch)
    return np.asarray(toe)[None] - np.einsum("tij,j->ti", foot, leg.toe)


def _lunge_height(legs, feet, root_xz) -> float:
    """The highest pelvis over these ankles [side -> 3] with both knees bent at least LUNGE_KNEE."""
    heights = []
    for side in SIDES:
        leg, ankle = legs[side], feet[side]
        hip_xz = np.array([root_xz[0] + leg.hip[0], root_xz[1] + leg.hip[2]])
        horizontal = np.hypot(*(hip_xz - ankle[[0, 2]]))
        heights.append(ankle[1] + np.sqrt(leg.reach(LUNGE_KNEE) ** 2 - horizontal ** 2) - leg.hip[1])
    return float(min(heights))


def generate(rng: np.random.Generator, body: Body) -> ActionSample:
    """Kneeling down on one knee (the `leg` knee; the other foot stays planted in front) or on both knees,
    holding 1-3 s and standing back up.

    params: knees {"one","both"}, leg {"left","right"} (the knee that goes down; one knee) or None (both
    knees); _first ("left"/"right": the knee that goes down first, both knees), _pelvis_m (lowest
    pelvis height above the floor), _hold_s.
    """
    knees = str(rng.choice(["one", "both"]))
    down = str(rng.choice(SIDES))  # the first knee down
    front = OTHER[down]
    both = knees == "both"
    body_scale = scale(body)
    legs = {side: Leg(body, side) for side in SIDES}
    ankle_back = 0.03 * body_scale
    x_of = {side: legs[side].hip[0] + SIGN[side] * FOOT_OUT * body_scale for side in SIDES}
    stand = standing_height(body, abs(x_of["left"]), ankle_back)
    knee_y = KNEE_ON_FLOOR * body_scale
    kneel_leg, front_leg = legs[down], legs[front]

    # Standing: the pelvis over the feet.
    root_stand = np.array([0.0, stand, 0.0])
    ankles_stand = {side: np.array([x_of[side], legs[side].ankle_height, -ankle_back]) for side in SIDES}
    # One knee: the front foot where it stood; the front knee sets how far back the hips are, the
    # kneeling thigh how far back its knee is, the tucked toes where the kneeling foot is.
    beta = rng.uniform(*THIGH_BACK_DEG) * DEG
    tucked = rng.uniform(*TOES_TUCKED)
    hip_y = knee_y + kneel_leg.l1 * np.cos(beta)
    root_y = hip_y - kneel_leg.hip[1]
    front_hip = np.array([front_leg.hip[0], root_y + front_leg.hip[1], 0.0])
    rise = front_hip[1] - ankles_stand[front][1]
    across = front_hip[0] - ankles_stand[front][0]
    ahead = np.sqrt(front_leg.reach(rng.uniform(*FRONT_KNEE_DEG) * DEG) ** 2 - rise ** 2 - across ** 2)
    root_kneel = np.array([0.0, root_y, ankles_stand[front][2] - ahead - front_leg.hip[2]])
    knee_point = np.array([x_of[down], knee_y, root_kneel[2] + kneel_leg.hip[2] - kneel_leg.l1 * np.sin(beta)])
    toe_rise = -(rx(tucked) @ kneel_leg.toe)  # ankle minus toe joint of the tucked foot
    ankle_kneel = knee_point.copy()
    ankle_kneel[1] = toe_rise[1]
    ankle_kneel[2] = knee_point[2] - np.sqrt(kneel_leg.l2 ** 2 - (toe_rise[1] - knee_y) ** 2)
    toe_point = ankle_kneel - toe_rise
    # The lunge before the knee goes down: the back foot on its toes, the pelvis between the feet.
    lunge_pitch = rng.uniform(*LUNGE_PITCH)
    ankle_lunge = _tucked_ankle(kneel_leg, toe_point, 0.0, lunge_pitch)[0]
    lunge_xz = np.array([SIGN[front] * rng.uniform(*LUNGE_TOWARD_FRONT) * body_scale,
                         0.5 * (ankles_stand[front][2] + ankle_lunge[2]) + LUNGE_AHEAD * body_scale])
    lunge_y = (_lunge_height(legs, {front: ankles_stand[front], down: ankle_lunge}, lunge_xz)
               - LUNGE_BELOW * body_scale)
    root_lunge = np.array([lunge_xz[0], lunge_y, lunge_xz[1]])
    # Both knees: the hips settle back behind the kneeling knee, the other knee comes down beside it.
    gamma = rng.uniform(*SIT_BACK_DEG) * DEG
    root_both = knee_point + kneel_leg.l1 * np.array([0.0, np.cos(gamma), -np.sin(gamma)]) - kneel_leg.hip
    root_both[0] = 0.0

    # Timing (frames).
    d = {"start": frames(rng, 0.3, 0.6), "step": frames(rng, 0.5, 0.8), "lower": frames(rng, 0.7, 1.1)}
    if both:
        d["second"] = frames(rng, 0.8, 1.2)
    d["hold"] = frames(rng, 1.0, 3.0)
    if both:
        d["second_up"] = frames(rng, 0.8, 1.2)
    d.update({"rise": frames(rng, 0.8, 1.2), "step_in": frames(rng, 0.5, 0.8), "end": frames(rng, 0.3, 0.6)})
    d = fit_length(d, fixed=("start", "end"))
    num_frames = checked_length(sum(d.values()))
    edges = np.cumsum([0] + list(d.values()))
    at = dict(zip(list(d) + ["stop"], edges))  # the frame each phase starts at
    t = np.arange(num_frames, dtype=np.float64)

    # Pelvis path: standing -> lunge -> one knee (-> both knees) and back, through the lunge without stopping.
    def through(start, stop, frames_in, frames_out):  # the pelvis velocity (per frame) at the lunge
        return THROUGH_SPEED * (stop - start) / (frames_in + frames_out)

    v_down = through(root_stand, root_kneel, d["step"], d["lower"])
    v_up = through(root_kneel, root_stand, d["rise"], d["step_in"])
    low = root_both if both else root_kneel
    knots = [(0, root_stand, 0 * root_stand), (at["step"], root_stand, 0 * root_stand),
             (at["lower"], root_lunge, v_down), (at["lower"] + d["lower"], root_kneel, 0 * root_stand)]
    if both:
        knots += [(at["second"] + d["second"], root_both, 0 * root_stand), (at["second_up"], root_both, 0 * root_stand)]
    knots += [(at["rise"], root_kneel, 0 * root_stand), (at["step_in"], root_lunge, -v_up),
              (at["end"], root_stand, 0 * root_stand)]
    root = np.stack([spline(num_frames, [(f, p[k], v[k]) for f, p, v in knots]) for k in range(3)], -1)
    if both:  # while the second knee goes down (and up), the hips pivot about the kneeling knee
        for a, b, flip in ((at["second"], at["hold"], False), (at["second_up"], at["rise"], True)):
            s = keys(num_frames, [(a, 0.0), (b, 1.0)])[a:b]
            s = 1 - s if flip else s
            angle = beta + (-gamma - beta) * s
            hip = knee_point[None] + kneel_leg.l1 * np.stack([0 * s, np.cos(angle), np.sin(angle)], -1)
            root[a:b] = hip - kneel_leg.hip[None]
            root[a:b, 0] = 0.0

    # The kneeling leg's foot: a step back onto the toes, heel rise to the tucked toes, and back.
    pitch = spline(num_frames, [(at["lower"], lunge_pitch, 0.0), (at["lower"] + d["lower"], tucked, 0.0),
                                (at["rise"], tucked, 0.0), (at["step_in"], lunge_pitch, 0.0)])
    ankle_k = _tucked_ankle(kneel_leg, toe_point, 0.0, pitch)
    for a, b, start, stop in ((at["step"], at["lower"], ankles_stand[down], ankle_lunge),
                              (at["step_in"], at["end"], ankle_lunge, ankles_stand[down])):
        tau = (t[a:b + 1] - a) / max(b - a, 1)
        path = hermite(tau, start, np.zeros(3), stop, np.zeros(3), 1.0)
        path[:, 1] += rng.uniform(*STEP_LIFT) * body_scale * np.sin(np.pi * tau)
        ankle_k[a:b + 1] = path
        ramp = keys(b - a + 1, [(0, 0.0), (b - a, 1.0)])
        pitch[a:b + 1] = (lunge_pitch * ramp) if start is ankles_stand[down] else lunge_pitch * (1 - ramp)
    pitch[: at["step"]] = 0.0
    pitch[at["end"]:] = 0.0
    ankle_k[: at["step"]] = ankles_stand[down]
    ankle_k[at["end"]:] = ankles_stand[down]

    # The front foot: flat where it stood; on both knees it swings back, lifted, to the tucked kneel
    # beside the other knee (and forward again before getting up).
    ankle_f = np.repeat(ankles_stand[front][None], num_frames, axis=0)
    pitch_f = np.zeros(num_frames)
    if both:
        ankle_both = ankle_kneel * np.array([-1.0, 1.0, 1.0])
        lift = rng.uniform(*SECOND_LIFT) * body_scale
        for a, b, flip in ((at["second"], at["hold"], False), (at["second_up"], at["rise"], True)):
            tau = (t[a:b] - a) / (b - a)
            s = 1 - tau if flip else tau
            ankle_f[a:b] = hermite(s, ankles_stand[front], np.zeros(3), ankle_both, np.zeros(3), 1.0)
            ankle_f[a:b, 1] += lift * skew_bump(s, SECOND_LIFT_PEAK)
            pitch_f[a:b] = tucked * smoothstep(s)
        ankle_f[at["hold"]: at["second_up"]] = ankle_both
        pitch_f[at["hold"]: at["second_up"]] = tucked

    track = PoseTrack.standing(num_frames)
    pelvis_rot = np.broadcast_to(np.eye(3), (num_frames, 3, 3))
    targets = {down: (ankle_k, rx(pitch)), front: (ankle_f, rx(pitch_f))}
    solved = {side: legs[side].solve(pelvis_rot, root + legs[side].hip[None], targets[side][0], targets[side][1],
                                     np.zeros(num_frames)) for side in SIDES}
    for side in SIDES:
        hip_j, knee_j, ankle_j = LEG_JOINTS[side]
        hip_a, knee_a, ankle_a = solved[side]
        track.angles[:, hip_j] = hip_a
        track.angles[:, knee_j, 0] = knee_a
        track.angles[:, ankle_j] = ankle_a
    # Planted feet: the front foot while flat on the floor, the kneeling foot standing and while it rests.
    planted = {side: np.ones(num_frames) for side in SIDES}
    planted[down][at["step"]: at["end"]] = 0.0
    planted[down][at["lower"] + d["lower"]: at["rise"]] = 1.0
    if both:
        planted[front][at["second"]: at["rise"]] = 0.0
        planted[front][at["hold"]: at["second_up"]] = 1.0
    track.planted = np.stack([planted["left"], planted["right"]], -1)
    set_root_motion(track, body, root)

    # Upper body: upright, leaning forward a little on the way down and more to get up; arms hang and
    # come forward a little for balance while moving.
    going_down = keys(num_frames, [(at["step"], 0.0), (at["lower"] + 0.5 * d["lower"], 1.0), (at["hold"], 0.0)])
    getting_up = keys(num_frames, [(at["rise"] - LEAN_UP_EARLY, 0.0), (at["rise"] + 0.45 * d["rise"], 1.0),
                                   (at["end"], 0.0)])
    lean = rng.uniform(*LEAN_DOWN_DEG) * DEG * going_down + rng.uniform(*LEAN_UP_DEG) * DEG * getting_up
    track.spine_flex(lean)
    track.neck_flex(-0.5 * lean)  # the eyes stay ahead
    rest = rest_arm(rng)
    flex, abduct, elbow = (rng.uniform(*limits) * DEG for limits in BALANCE_ARM)
    balance = np.maximum(going_down, getting_up)[:, None]
    for side in SIDES:  # the arms also take back half the trunk lean, so they hang about vertical
        pose = rest + np.array([flex, abduct, 0.0, elbow]) * balance
        pose[:, 0] += 0.5 * lean
        apply_arm(track, side, pose)
    params = {"knees": knees, "leg": None if both else down, "_first": down,
              "_pelvis_m": round(float(low[1]), 3), "_hold_s": round(d["hold"] / FPS, 2)}
    return ActionSample(FAMILY, params, track)


# --- captions --------------------------------------------------------------------------------------

def _side_of(p: dict) -> tuple[str, str | None]:
    """(knees, leg) of the params: the leg is the side of the kneeling knee on one knee, None on both."""
    knees = choice(p, "knees", ("one", "both"))
    if knees == "both":
        if p.get("leg") is not None:
            raise CaptionError(f"params[{'leg'!r}] = {p['leg']!r}: a kneel on both knees has no side")
        return knees, None
    return knees, checked_side(p.get("leg"))


def phrasings(p: dict, r: np.random.Generator) -> Phrasings:
    knees, leg = _side_of(p)
    if knees == "one":
        def knee():
            return pick(r, [f"the {leg}/ADJ knee", f"{{poss}} {leg}/ADJ knee"])

        def up():
            return pick(r, ["stands back up", "gets back up", "stands up again", "gets up again", "rises again"])

        sentences = [f"kneels down on {knee()} and {up()}", f"goes down on {knee()}, then {up()}",
                     f"drops to {knee()} and {up()}", f"kneels on {knee()} for a moment/NOUN, then {up()}",
                     f"lowers {{poss}} body and kneels on {knee()}, then {up()}",
                     f"steps/VERB back and kneels on {knee()}, then {up()}",
                     f"goes down on one knee, {knee()}, and {up()}",
                     f"kneels on {knee()}, holds the position, and {up()}",
                     f"puts {knee()} down on the floor, then {up()}",
                     f"kneels on one knee, {knee()}, before getting back up"]
        phrases = [f"kneeling on {knee()}", f"a kneel on {knee()}", f"going down on {knee()} and standing back up",
                   f"kneeling down on {knee()}, then getting up"]
    else:
        def up():
            return pick(r, ["stands back up", "gets back up", "gets up", "stands up again", "rises again"])

        sentences = [f"kneels on both knees, then {up()}", f"kneels down on both knees and {up()}",
                     f"goes down on both knees, then {up()}", f"drops to {{poss}} knees and {up()}",
                     f"gets down on {{poss}} knees, then {up()}",
                     f"kneels down, first one knee and then the other, and {up()}",
                     f"lowers {{poss}} body and kneels on both knees, then {up()}",
                     f"kneels on the floor on both knees for a moment/NOUN, then {up()}",
                     f"goes down on one knee, then both, and {up()}"]
        phrases = ["kneeling on both knees", "a kneel on both knees", "going down on both knees and getting back up",
                   "kneeling down on both knees, then standing up"]
    return Phrasings(sentences, phrases)


def gerunds(p: dict, r: np.random.Generator) -> list[str]:
    """Participle phrases: 'kneeling on the left knee', 'going down on both knees and getting back up'."""
    knees, leg = _side_of(p)
    where = f"the {leg}/ADJ knee" if knees == "one" else "both knees"
    return [f"kneeling on {where}", f"going down on {where} and getting back up",
            f"kneeling down on {where}, then standing up"]
