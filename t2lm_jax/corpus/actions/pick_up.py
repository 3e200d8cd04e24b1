"""pick_up: picking something up from the floor (the generator and the phrasings of its captions).

How a person picks up a ball or a box in front of the feet (numbers for an adult, 20 fps): from standing,
the body goes down in 0.9-1.3 s, knees and hips bending together (a squatting lift: knees 100-135 deg,
shins 25-32 deg forward with the heels down) while the trunk pitches forward 45-65 deg from the hips and
the back rounds a little (the line pelvis to neck 55-75 deg from vertical). The reaching hand goes to the
object 0.2-0.3 m in front of the ankles (in front of its own foot for one hand, between the feet for
both), the wrist 0.12-0.2 m above the floor; for one hand the trunk turns and leans a little toward it
(8-14 and 6-12 deg), the reaching shoulder drops, and the other hand braces on its thigh above the knee.
A box taken with both hands is held at its sides (hands 0.28-0.4 m apart). The hand(s) grasp for
0.25-0.5 s, then the body stands up in 1.0-1.4 s, the legs leading and the trunk following (the back stays
inclined until the hips have risen), the object coming up with the hands to the waist or the chest
(wrists 0.12-0.3 m above the pelvis, 0.25-0.38 m in front of it, elbows bent 60-110 deg), where it is held
while the body stands still. The feet stay flat and planted.
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.corpus.body import (
    L_ANKLE, L_FOOT, L_KNEE, R_ANKLE, R_FOOT, R_KNEE, SIDES, ActionSample, Body, PoseTrack, body_frame_joints,
)
from t2lm_jax.corpus.gait import scale
from t2lm_jax.corpus.phrasing import Phrasings, choice, pick, with_limb
from t2lm_jax.corpus.poses import (
    DEG, OTHER, SHOULDER_JOINT, SIGN, WRIST, apply_arm, apply_legs, arm_chain, checked_length, frames, keys,
    rest_arm, rest_joints, wrist_positions,
)

FAMILY = "pick_up"
# Lemmas of which every caption of the family contains at least one.
KEYWORDS = frozenset({"pick", "lift", "take"})
LEXICON = """
picking pick VERB
something = PRON
object = NOUN
ball = NOUN
ground = NOUN
off = ADP
package = NOUN
crate = NOUN
bag = NOUN
"""

KNEE = {"left": L_KNEE, "right": R_KNEE}
TOE = {"left": L_FOOT, "right": R_FOOT}
KNEE_DEG = (100, 120)            # knee flexion at the bottom (deepened up to KNEE_MAX_DEG until the hand reaches)
KNEE_MAX_DEG = 135
KNEE_STEP_DEG = 5
SHIN_DEG = (25, 32)              # shins forward of vertical at the bottom, heels down
TILT_DEG = (42, 55)              # trunk pitched forward from the hips at the bottom ...
SPINE_DEG = (20, 30)             # ... and the back rounding
TWIST_DEG = (8, 14)              # one hand: the trunk turns toward the reaching hand ...
SIDE_BEND_DEG = (6, 12)          # ... and leans toward it
SHOULDER_DROP_DEG = (6, 12)      # ... the reaching shoulder drops (collar down)
OBJECT_AHEAD = (0.2, 0.3)        # the object in front of the ankles (m, x body scale)
OBJECT_OUT = (0.08, 0.16)        # one hand: in front of its own foot, this far out from the midline
BOX_HALF_WIDTH = (0.14, 0.2)     # both hands: wrists at the sides of a box this far from the midline
WRIST_ABOVE_FLOOR = (0.12, 0.2)  # the grasping wrist at the bottom (m)
HOLD_ABOVE_PELVIS = (0.12, 0.3)  # the carried object: wrists this far above the pelvis ...
HOLD_AHEAD = (0.25, 0.33)        # ... this far in front of it (both hands: BOX_AHEAD)
BOX_AHEAD = (0.3, 0.38)
HOLD_OUT = (0.1, 0.16)           # one hand: this far out from the midline
REACH_SHARE = 0.97               # a target at most this share of the arm's length from the shoulder is reached
BRACE_FROM_KNEE = np.array([0.0, 0.07, -0.06])  # the bracing wrist from its knee (m, x body scale): on the thigh
REACH_GUESS = np.array([100, 10, 0, 10]) * DEG  # starting arm poses (apply_arm's order) of the solves: reaching,
BRACE_GUESS = np.array([60, 10, 0, 40]) * DEG   # ... bracing on the thigh,
CARRY_GUESS = np.array([40, 10, 0, 90]) * DEG   # ... carrying
ARM_LOWER = np.array([-20, -20, -70, 0]) * DEG   # bounds of the arm solve (apply_arm's order)
ARM_UPPER = np.array([175, 70, 70, 130]) * DEG
IK_DELTA = 1e-4                  # rad: finite-difference step of the arm solve ...
IK_REGULARISE = 0.03             # ... the weight (m per rad) keeping the pose near its guess ...
IK_MAX_STEP = 0.3                # ... steps of at most this (rad), halved at most IK_HALVINGS times, ...
IK_HALVINGS = 8
IK_ITERATIONS = 40               # ... at most this many steps ...
IK_TOLERANCE = 1e-6              # ... until a step is this small (rad)


def _solve_arm(body: Body, side: str, base: np.ndarray, target, guess) -> np.ndarray:
    """Arm pose (4,) putting the wrist at `target` (pelvis at the origin) on the base angles, near `guess`
    (as close as the arm reaches): Gauss-Newton steps of at most IK_MAX_STEP within the joint bounds,
    halved until the error falls, the Jacobian by finite differences from one batched forward pass of
    `poses.wrist_positions`."""
    chain = arm_chain(body, side, base)
    guess = np.clip(np.asarray(guess, np.float64), ARM_LOWER, ARM_UPPER)
    steps = np.eye(4) * IK_DELTA

    def residual(wrist, pose):
        return np.concatenate([wrist - target, IK_REGULARISE * (pose - guess)])

    pose = guess.copy()
    for _ in range(IK_ITERATIONS):
        wrists = wrist_positions(body, side, base, np.concatenate([pose[None], pose + steps]), chain)
        error = residual(wrists[0], pose)
        jacobian = np.concatenate([((wrists[1:] - wrists[0]) / IK_DELTA).T, IK_REGULARISE * np.eye(4)])
        step = np.linalg.lstsq(jacobian, error, rcond=None)[0]
        step *= min(1.0, IK_MAX_STEP / max(np.abs(step).max(), 1e-12))
        for _ in range(IK_HALVINGS):
            trial = np.clip(pose - step, ARM_LOWER, ARM_UPPER)
            trial_error = residual(wrist_positions(body, side, base, trial[None], chain)[0], trial)
            if trial_error @ trial_error < error @ error:
                break
            step = 0.5 * step
        else:
            break  # no step lowers the error: a minimum (or the bounds) reached
        moved = np.abs(trial - pose).max()
        pose = trial
        if moved < IK_TOLERANCE:
            break
    return pose


def _bottom(body: Body, knee: float, shin: float, tilt: float, spine: float, reach_side, twist, bend, drop):
    """The pose at the bottom (a one-frame track) and its joints (pelvis at the origin)."""
    pose = PoseTrack.standing(1)
    apply_legs(pose, knee - shin, knee, tilt)
    pose.spine_flex(spine)
    if reach_side is not None:
        pose.spine_twist(-SIGN[reach_side] * twist)
        pose.spine_side(SIGN[reach_side] * bend)
        pose.collar_raise(reach_side, -drop)
    return pose, body_frame_joints(pose, body)[0]


def generate(rng: np.random.Generator, body: Body) -> ActionSample:
    """Bending down (knees, hips and back), grasping an object on the floor in front of the feet with one
    hand or both, and standing back up holding it at the waist or chest.

    params: hand {"left","right","both"}; _wrist_m (the grasping wrist above the floor at the bottom, as
    planned), _knee_deg (knee flexion at the bottom).
    """
    hand = str(rng.choice(["left", "right", "both"]))
    hands = SIDES if hand == "both" else (hand,)
    reach_side = None if hand == "both" else hand
    body_scale = scale(body)
    shin = rng.uniform(*SHIN_DEG) * DEG
    tilt, spine = rng.uniform(*TILT_DEG) * DEG, rng.uniform(*SPINE_DEG) * DEG
    twist, bend, drop = (rng.uniform(*TWIST_DEG) * DEG, rng.uniform(*SIDE_BEND_DEG) * DEG,
                         rng.uniform(*SHOULDER_DROP_DEG) * DEG)
    ahead, out = rng.uniform(*OBJECT_AHEAD) * body_scale, rng.uniform(*OBJECT_OUT) * body_scale
    half_box = rng.uniform(*BOX_HALF_WIDTH) * body_scale
    wrist_height = rng.uniform(*WRIST_ABOVE_FLOOR)
    arm = float(np.linalg.norm(rest_joints(body)[SHOULDER_JOINT["left"]] - rest_joints(body)[WRIST["left"]]))

    # The bottom pose: knees bent as deep as the hand needs to reach the object.
    knee = rng.uniform(*KNEE_DEG) * DEG
    while True:
        bottom, joints = _bottom(body, knee, shin, tilt, spine, reach_side, twist, bend, drop)
        floor = joints[[L_FOOT, R_FOOT], 1].min()
        ankles_z = joints[[L_ANKLE, R_ANKLE], 2].mean()
        targets = {}
        for side in hands:
            x = SIGN[side] * (half_box if hand == "both" else out)
            targets[side] = np.array([x, floor + wrist_height, ankles_z + ahead])
        need = max(np.linalg.norm(targets[s] - joints[SHOULDER_JOINT[s]]) / arm for s in hands)
        if need <= REACH_SHARE or knee >= KNEE_MAX_DEG * DEG:
            break
        knee = min(knee + KNEE_STEP_DEG * DEG, KNEE_MAX_DEG * DEG)
    reach = {side: _solve_arm(body, side, bottom.angles[0], targets[side], REACH_GUESS) for side in hands}
    if reach_side is not None:  # the other hand braces on its thigh, just above the knee
        free = OTHER[reach_side]
        brace = joints[KNEE[free]] + BRACE_FROM_KNEE * body_scale
        reach[free] = _solve_arm(body, free, bottom.angles[0], brace, BRACE_GUESS)
    # The carrying pose, standing: the object at the waist or chest.
    standing = PoseTrack.standing(1)
    above = rng.uniform(*HOLD_ABOVE_PELVIS) * body_scale
    carry = {}
    for side in hands:
        if hand == "both":
            target = np.array([SIGN[side] * half_box, above, rng.uniform(*BOX_AHEAD) * body_scale])
        else:
            target = np.array([SIGN[side] * rng.uniform(*HOLD_OUT) * body_scale, above,
                               rng.uniform(*HOLD_AHEAD) * body_scale])
        carry[side] = _solve_arm(body, side, standing.angles[0], target, CARRY_GUESS)

    # Timing (frames): standing, down, grasp, up, holding the object standing still.
    d = {"start": frames(rng, 0.3, 0.6), "down": frames(rng, 0.9, 1.3), "grasp": frames(rng, 0.25, 0.5),
         "up": frames(rng, 1.0, 1.4), "end": frames(rng, 0.5, 1.0)}
    num_frames = checked_length(sum(d.values()))
    a, down = d["start"], d["down"]
    g, up = a + down + d["grasp"], d["up"]
    # Legs lead on the way up (the hips rise first), the trunk follows; the arms reach as the body goes down.
    legs = keys(num_frames, [(a, 0.0), (a + down, 1.0), (g, 1.0), (g + 0.8 * up, 0.0)])
    trunk = keys(num_frames, [(a + 0.1 * down, 0.0), (a + down, 1.0), (g + 0.1 * up, 1.0), (g + up, 0.0)])
    to_floor = keys(num_frames, [(a + 0.2 * down, 0.0), (a + down, 1.0)])
    to_carry = keys(num_frames, [(g, 0.0), (g + up, 1.0)])
    track = PoseTrack.standing(num_frames)
    apply_legs(track, (knee - shin) * legs, knee * legs, tilt * trunk)
    track.spine_flex(spine * trunk)
    track.neck_flex(-0.25 * (tilt + spine) * trunk)  # eyes on the object, the head not hanging
    if reach_side is not None:
        track.spine_twist(-SIGN[reach_side] * twist * trunk)
        track.spine_side(SIGN[reach_side] * bend * trunk)
        track.collar_raise(reach_side, -drop * trunk)
    rest = rest_arm(rng)
    for side in SIDES:
        if side in hands:  # rest -> the object on the floor -> carrying it
            pose = rest + (reach[side] - rest) * to_floor[:, None]
            pose = pose + (carry[side] - reach[side]) * to_carry[:, None]
        else:  # the bracing hand: onto the thigh and back down beside the body
            pose = rest + (reach[side] - rest) * trunk[:, None]
        apply_arm(track, side, pose)
    params = {"hand": hand, "_wrist_m": round(float(wrist_height), 3), "_knee_deg": round(float(knee / DEG), 1)}
    return ActionSample(FAMILY, params, track)


# --- captions --------------------------------------------------------------------------------------

# What is picked up: anything small enough for one hand, or a bigger thing taken with both.
OBJECTS = {"one": ["something", "something", "an object", "a ball", "a small object", "a bag"],
           "both": ["something", "something", "an object", "a big object", "a crate", "a package"]}


def phrasings(p: dict, r: np.random.Generator) -> Phrasings:
    hand = choice(p, "hand", ("left", "right", "both"))
    objects = OBJECTS["both" if hand == "both" else "one"]

    def thing():
        return pick(r, objects)

    def hand_():
        return with_limb(hand, r, "hand", "hands")

    def floor():
        return pick(r, ["the floor", "the floor", "the ground"])

    sentences = [f"picks {thing()} up from {floor()} {hand_()}", f"bends down and picks up {thing()} {hand_()}",
                 f"reaches down and lifts {thing()} {hand_()}", f"picks up {thing()} from {floor()} {hand_()}",
                 f"squats down, takes {thing()} from {floor()} {hand_()} and stands up",
                 f"crouches, picks {thing()} up off {floor()} {hand_()}, and stands back up",
                 f"{hand_()}, {{subj}} picks {thing()} up off {floor()}",
                 f"bends {{poss}} knees, reaches to {floor()} {hand_()} and lifts {thing()}",
                 f"lowers {{poss}} body, takes {thing()} from {floor()} {hand_()}, and rises",
                 f"picks {thing()} up off {floor()} {hand_()} and holds it in front of {{poss}} body"]
    phrases = [f"picking {thing()} up off {floor()} {hand_()}", f"picking up {thing()} from {floor()} {hand_()}",
               f"lifting {thing()} off {floor()} {hand_()}"]
    return Phrasings(sentences, phrases)


def gerunds(p: dict, r: np.random.Generator) -> list[str]:
    """Participle phrases: 'picking something up off the floor with the right hand', 'bending down to pick
    up a crate with both hands'."""
    hand = choice(p, "hand", ("left", "right", "both"))
    objects = OBJECTS["both" if hand == "both" else "one"]
    return [f"picking {pick(r, objects)} up off the floor {with_limb(hand, r, 'hand', 'hands')}",
            f"bending down to/PART pick up {pick(r, objects)} {with_limb(hand, r, 'hand', 'hands')}",
            f"lifting {pick(r, objects)} from the ground {with_limb(hand, r, 'hand', 'hands')}"]
