"""push: pushing something heavy away with both hands, or pulling it in (the generator and the phrasings).

The movement, at 20 fps:

* push: both hands come up to the chest (0.5-0.8 s: wrists 0.1-0.15 m below the shoulders, 0.12-0.2 m in
  front of them, shoulder width apart, elbows down and back), then press forward slowly against the load
  (0.8-1.3 s) until the arms are nearly straight (the wrists at 95-98 % of the arm's length ahead of the
  shoulders, at chest height), the trunk leaning 8-14 deg into the push; the hands hold there (0.3-0.8 s)
  and come back to the chest (0.5-0.8 s) before the next push. After the last push the hands come back and
  down to the sides.
* pull: both hands reach forward and grasp (0.6-0.9 s: arms nearly straight at chest height, the hands
  0.18-0.24 m apart as on a rope or a handle bar), then draw back toward the body (0.6-1.0 s) until the
  wrists are at the lower chest, the elbows behind the trunk, the trunk leaning back 8-14 deg; a short hold (0.2-0.6 s), and
  for the next pull the hands reach forward again (0.5-0.8 s). After the last pull the hands drop to the
  sides.

A stroke takes the wrists 0.27-0.41 m out or in, the elbows opening or closing by 70-110 deg; effort strokes
are slow (peak wrist speed 0.4-1.1 m/s, several times slower than a punch). The feet stay planted and the
legs at rest (in compositions the legs belong to the lower-body action); the lean is the spine's, and the
head stays level. The arm poses are solved by a batched damped least-squares inverse kinematics on the given
body (`poses.solve_arms`, a few milliseconds for all poses of a clip) at five points of the straight line from the
chest to arms' length (a blend of the two end poses would swing the hands off that line, toward each other).
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.corpus.body import ActionSample, Body, PoseTrack, body_frame_joints
from t2lm_jax.corpus.phrasing import Phrasings, choice, count_noun, count_param, count_times, pick
from t2lm_jax.corpus.poses import (
    DEG, SHOULDER_JOINT, SIGN, WRIST, apply_arm, checked_length, fit_length, frames, keys, rest_arm, rest_joints,
    solve_arms,
)

FAMILY = "push"
KINDS = ("push", "pull")
MAX_COUNT = 3
# Lemmas of which every caption of the family contains at least one.
KEYWORDS = frozenset({"push", "pull", "shove", "press", "drag", "haul", "heave"})
LEXICON = """
push = VERB,NOUN
pushes push VERB,NOUN
pushing push VERB
pull = VERB,NOUN
pulls pull VERB,NOUN
pulling pull VERB
shove = VERB,NOUN
shoves shove VERB
shoving shove VERB
press = VERB
presses press VERB
pressing press VERB
drag = VERB
drags drag VERB
dragging drag VERB
haul = VERB
hauls haul VERB
hauling haul VERB
heave = VERB
heaves heave VERB
rope = NOUN
heavy = ADJ
load = NOUN
door = NOUN
wall = NOUN
cart = NOUN
handle = NOUN
firmly = ADV
grab = VERB
grabs grab VERB
against = ADP
something = PRON
"""

# Arm limits of the inverse kinematics (shoulder flex, abduct, outward twist, elbow; radians).
ARM_LOWER = np.array([-70, -30, -90, 0]) * DEG
ARM_UPPER = np.array([170, 100, 90, 150]) * DEG
IK_ITERATIONS = 8
IK_STEP = 1e-4          # finite-difference step of the Jacobian (rad)
IK_REGULARISE = 0.03    # pull toward the guess (metres of wrist error per radian)
KNOTS = np.linspace(0.0, 1.0, 5)  # reach fractions (chest .. arms' length) where the arm poses are solved


def _lean(value: float) -> np.ndarray:
    """The angles [22, 3] of standing with the trunk bent forward by `value` (radians, back if negative)."""
    track = PoseTrack.standing(1)
    track.spine_flex(value)
    return track.angles[0]


def _hand_poses(rng: np.random.Generator, body: Body, kind: str) -> tuple[dict, float]:
    """{side: arm poses [len(KNOTS), 4]} of both arms with the hands on the straight line from the chest (reach 0)
    to arms' length (reach 1) at the KNOTS, and the trunk lean of the effort position (forward for a push at
    arms' length, back for a pull at the chest; in between in proportion)."""
    standing = rest_joints(body)
    arm = float(np.linalg.norm(standing[SHOULDER_JOINT["left"]] - standing[WRIST["left"]]))
    if kind == "push":
        lean = rng.uniform(8, 14) * DEG
        near_lean, far_lean = 0.0, lean
        width = rng.uniform(0.15, 0.2)  # hands shoulder width apart, flat on the load
        near_offset = (width, -rng.uniform(0.08, 0.15), rng.uniform(0.12, 0.2))
        far_drop, far_width = rng.uniform(0.03, 0.1), width - rng.uniform(0.0, 0.03)
        near_guess, far_guess = np.array([25, 20, -10, 110]) * DEG, np.array([80, 10, 0, 15]) * DEG
    else:
        lean = -rng.uniform(8, 14) * DEG
        near_lean, far_lean = lean, 0.0
        width = rng.uniform(0.09, 0.12)  # both hands on a rope or a handle
        near_offset = (width + rng.uniform(0.03, 0.06), -rng.uniform(0.2, 0.28), rng.uniform(0.1, 0.18))
        far_drop, far_width = rng.uniform(0.05, 0.15), width
        near_guess, far_guess = np.array([-10, 25, -10, 110]) * DEG, np.array([80, 5, 0, 10]) * DEG
    reach = rng.uniform(0.95, 0.98) * arm  # nearly straight arms (elbows 20-35 deg)
    tasks = []
    for side in ("left", "right"):
        near_posture, far_posture = _lean(near_lean), _lean(far_lean)
        track = PoseTrack.standing(2)
        track.angles[:] = np.stack([near_posture, far_posture])
        shoulders = body_frame_joints(track, body)[:, SHOULDER_JOINT[side]]
        near_target = np.array([SIGN[side] * near_offset[0], shoulders[0, 1] + near_offset[1],
                                shoulders[0, 2] + near_offset[2]])
        sideways = SIGN[side] * far_width - shoulders[1, 0]
        ahead = np.sqrt(max(reach ** 2 - sideways ** 2 - far_drop ** 2, 0.01))
        far_target = shoulders[1] + np.array([sideways, -far_drop, ahead])
        for f in KNOTS:  # a blended pose would swing the hands off the line: solve along it
            tasks.append((side, near_target + f * (far_target - near_target), near_guess + f * (far_guess - near_guess),
                          _lean(near_lean + f * (far_lean - near_lean))))
    solved = np.array(solve_arms(body, tasks, ARM_LOWER, ARM_UPPER, IK_ITERATIONS, IK_STEP, IK_REGULARISE))
    solved = solved.reshape(2, len(KNOTS), 4)
    return {"left": solved[0], "right": solved[1]}, lean


def generate(rng: np.random.Generator, body: Body) -> ActionSample:
    """Pushing something heavy away with both hands at chest height, or pulling it toward the body.

    params: kind {"push","pull"}, count int 1..3 (pushes or pulls).
    Extra: _strokes (frames [start, end] of each effort stroke: hands going out for a push, in for a pull).
    """
    kind = str(rng.choice(KINDS))
    count = int(rng.integers(1, MAX_COUNT + 1))
    hands, lean = _hand_poses(rng, body, kind)
    d = {"start": frames(rng, 0.3, 0.6), "raise": frames(rng, 0.5, 0.8) if kind == "push" else frames(rng, 0.6, 0.9)}
    for i in range(count):
        if kind == "push":
            d[f"effort{i}"], d[f"hold{i}"] = frames(rng, 0.8, 1.3), frames(rng, 0.3, 0.8)
            d[f"back{i}"] = frames(rng, 0.5, 0.8)
            d[f"pause{i}"] = frames(rng, 0.1, 0.3) if i < count - 1 else 0
        else:
            d[f"effort{i}"], d[f"hold{i}"] = frames(rng, 0.6, 1.0), frames(rng, 0.2, 0.6)
            d[f"back{i}"] = frames(rng, 0.5, 0.8) if i < count - 1 else 0
            d[f"pause{i}"] = frames(rng, 0.1, 0.25) if i < count - 1 else 0
    d["lower"] = frames(rng, 0.5, 0.8)
    d["end"] = frames(rng, 0.3, 0.6)
    d = fit_length(d, fixed=("start", "end"))
    num_frames = checked_length(sum(d.values()))

    # reach: 0 hands at the chest, 1 arms extended; ready: 0 at rest, 1 hands up on the load.
    start_reach = 0.0 if kind == "push" else 1.0
    effort_reach = 1.0 if kind == "push" else 0.0
    cursor = d["start"] + d["raise"]
    reach_keys = [(0, start_reach)]
    strokes = []
    for i in range(count):
        end = cursor + d[f"effort{i}"]
        reach_keys += [(cursor, start_reach), (end, effort_reach)]
        strokes.append([int(cursor), int(end)])
        cursor = end + d[f"hold{i}"]
        reach_keys += [(cursor, effort_reach)]
        if d[f"back{i}"]:
            reach_keys += [(cursor + d[f"back{i}"], start_reach)]
            cursor += d[f"back{i}"]
        cursor += d[f"pause{i}"]
    # Both end with the hands at the chest, from where they drop to the sides.
    reach = keys(num_frames, reach_keys)
    ready = keys(num_frames, [(d["start"], 0.0), (d["start"] + d["raise"], 1.0), (cursor, 1.0),
                              (cursor + d["lower"], 0.0)])

    rest = {side: rest_arm(rng) for side in ("left", "right")}
    track = PoseTrack.standing(num_frames)
    for side in ("left", "right"):
        on_load = np.stack([np.interp(reach, KNOTS, hands[side][:, c]) for c in range(4)], -1)
        apply_arm(track, side, rest[side] + (on_load - rest[side]) * ready[:, None])
    # The lean follows the effort: into a push as the arms extend, back into a pull as the hands come in.
    effort = reach if kind == "push" else (1.0 - reach) * ready
    track.spine_flex(lean * effort)
    track.neck_flex(-0.6 * lean * effort)  # the head stays level
    track.collar_raise("left", rng.uniform(2, 6) * DEG * ready)
    track.collar_raise("right", rng.uniform(2, 6) * DEG * ready)
    return ActionSample(FAMILY, {"kind": kind, "count": count, "_strokes": strokes}, track)


# --- captions --------------------------------------------------------------------------------------

LOADS = {"push": ["something heavy", "something heavy", "a heavy door", "a wall", "a heavy cart", "a heavy load"],
         "pull": ["a rope", "a rope", "something heavy", "a heavy load", "a heavy cart", "a rope with both hands",
                  "a heavy door"]}


def _times(count: int, r: np.random.Generator) -> str:
    """'twice', 'three times', ...; for one push or pull now and then nothing (the verb says it once)."""
    return pick(r, ["", "once"]) if count == 1 else count_times(count, r)


def phrasings(p: dict, r: np.random.Generator) -> Phrasings:
    kind = choice(p, "kind", KINDS)
    count = count_param(p, "count", 1, MAX_COUNT)

    def times():
        return _times(count, r)

    def load():
        return pick(r, LOADS[kind])

    def hands():
        return pick(r, ["with both hands", "with both hands", "with both arms", "using both hands",
                        "with both of {poss} hands"])

    def strokes(noun: str, plural: str):
        return count_noun(count, noun, plural, "", r)

    if kind == "push":
        sentences = [f"pushes {load()} {hands()} {times()}", f"pushes forward {hands()} {times()}",
                     f"pushes {load()} {times()}, leaning into it", f"pushes {load()} away {hands()} {times()}",
                     f"presses {{poss}} hands forward against {load()} {times()}",
                     f"shoves {load()} forward {hands()} {times()}", f"leans forward and pushes {load()} {times()}",
                     f"gives {load()} {strokes('push', 'pushes')} {hands()}",
                     f"puts both hands on {load()} and pushes {times()}",
                     f"{hands()}, {{subj}} pushes {load()} forward {times()}",
                     f"pushes {{poss}} arms out in front against {load()} {times()}"]
        phrases = [f"pushing {hands()} {times()}", f"{strokes('push', 'pushes')} {hands()}",
                   f"pushing {load()} forward {times()}", f"pushing {load()} away {hands()} {times()}"]
    else:
        sentences = [f"pulls {load()} toward {{poss}} body {times()}",
                     f"pulls {load()} toward {{poss}} chest {times()}",
                     f"grabs {load()} and pulls it in {times()}", f"reaches forward and pulls {load()} back {times()}",
                     f"drags {load()} toward {{poss}} body {times()}", f"hauls in {load()} {hands()} {times()}",
                     f"leans back and pulls {load()} {times()}", f"pulls back {hands()} {times()}",
                     f"pulls {load()} in {hands()}, leaning back, {times()}",
                     f"{hands()}, {{subj}} pulls {load()} toward {{poss}} body {times()}",
                     f"gives {load()} {strokes('pull', 'pulls')} {hands()}"]
        phrases = [f"pulling {load()} toward the body {times()}", f"{strokes('pull', 'pulls')} on a rope",
                   f"pulling {hands()} {times()}", f"pulling {load()} in {hands()} {times()}"]
    return Phrasings(sentences, phrases)


def gerunds(p: dict, r: np.random.Generator) -> list[str]:
    """Participle phrases for compositions: "pushing something heavy with both hands twice"."""
    kind = choice(p, "kind", KINDS)
    count = count_param(p, "count", 1, MAX_COUNT)
    times = _times(count, r)
    if kind == "push":
        return [f"pushing {pick(r, LOADS['push'])} with both hands {times}", f"pushing forward with both arms {times}",
                f"pushing {pick(r, LOADS['push'])} away {times}"]
    return [f"pulling {pick(r, LOADS['pull'])} toward {{poss}} body {times}", f"pulling back with both arms {times}",
            f"hauling in {pick(r, LOADS['pull'])} {times}"]


def parts(params: dict) -> frozenset:
    """Both arms."""
    return frozenset({"left_arm", "right_arm"})
