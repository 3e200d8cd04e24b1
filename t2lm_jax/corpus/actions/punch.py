"""The punch family: straight punches from a guard.

`generate` draws a motion (the poses of t2lm_jax/corpus/poses.py), `phrasings` the candidate
templates of its captions (the contract: t2lm_jax/corpus/FAMILIES.md).
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.corpus.body import L_SHOULDER, L_WRIST, NECK, ActionSample, Body, PoseTrack, body_frame_joints
from t2lm_jax.corpus.phrasing import (
    Phrasings, choice, count_noun, count_param, count_times, fitting, pick, with_limb,
)
from t2lm_jax.corpus.poses import (
    DEG, OTHER, SHOULDER_JOINT, SIGN, apply_arm, apply_legs, checked_length, frames, keys, plateau, rest_arm,
    rest_joints, solve_arm,
)

FAMILY = "punch"
# Lemmas of which every caption of the family contains at least one.
KEYWORDS = frozenset({"punch", "jab", "strike", "hit", "box"})
# Words of the gerunds that t2lm_jax/corpus/lexicon.txt lacks.
LEXICON = """
jabbing jab VERB
striking strike VERB
hitting hit VERB
"""


def generate(rng: np.random.Generator, body: Body) -> ActionSample:
    """Straight punches from a guard: fast extension (0.15-0.25 s) with the trunk turning into it.

    params: hand {"left","right","alternate"} (alternate starts with a random hand), count int 1..6
    (2..6 for alternate).
    Extra: _strike_start, _strike_end (frames of the first extension start / last retraction end).
    """
    hand = str(rng.choice(["left", "right", "alternate"]))
    count = int(rng.integers(2 if hand == "alternate" else 1, 7))
    first = str(rng.choice(["left", "right"])) if hand == "alternate" else hand
    standing_joints = rest_joints(body)
    arm = np.linalg.norm(standing_joints[L_SHOULDER] - standing_joints[L_WRIST])
    shoulder = standing_joints[L_SHOULDER]
    guard_target = np.array([rng.uniform(0.1, 0.14), standing_joints[NECK, 1] - rng.uniform(0.0, 0.05),
                             shoulder[2] + rng.uniform(0.2, 0.26)])
    # The trunk turns into the punch (a right punch turns the upper body to the left); the fist
    # goes straight out to the centre line in front of the chest, the arm nearly straight.
    twist = rng.uniform(10, 18) * DEG
    across = rng.uniform(0.0, 0.06)
    drop = rng.uniform(-0.04, 0.04)
    lower = np.array([-10, -10, -90, 0]) * DEG
    upper = np.array([170, 90, 90, 150]) * DEG
    poses = {}
    for side in ("left", "right"):
        mirror = np.array([SIGN[side], 1.0, 1.0])
        guard = solve_arm(body, side, guard_target * mirror, np.array([40, 20, -20, 120]) * DEG, lower, upper)
        turned = PoseTrack.standing(1)
        turned.spine_twist(-SIGN[side] * twist)
        shoulder = body_frame_joints(turned, body)[0, SHOULDER_JOINT[side]]
        sideways = SIGN[side] * across - shoulder[0]
        ahead = np.sqrt((0.96 * arm) ** 2 - sideways ** 2 - drop ** 2)
        target = shoulder + np.array([sideways, drop, ahead])
        strike = solve_arm(body, side, target, np.array([85, 8, -10, 5]) * DEG, lower, upper,
                           base=turned.angles[0])
        poses[side] = (guard, strike)
    d = {"start": frames(rng, 0.3, 0.6), "guard": frames(rng, 0.5, 0.7)}
    strikes = []
    for i in range(count):
        extend, hold, retract = int(rng.integers(3, 6)), int(rng.integers(0, 2)), int(rng.integers(5, 8))
        pause = frames(rng, 0.1, 0.35) if i < count - 1 else frames(rng, 0.2, 0.4)
        strikes.append((extend, hold, retract, pause))
        d[f"strike{i}"] = extend + hold + retract + pause
    d["lower"] = frames(rng, 0.5, 0.7)
    d["end"] = frames(rng, 0.3, 0.6)
    num_frames = checked_length(sum(d.values()))
    g0 = d["start"]
    s0 = g0 + d["guard"]
    s1 = s0 + sum(d[f"strike{i}"] for i in range(count))
    guard = plateau(num_frames, g0, s0, s1, s1 + d["lower"])
    extension = {"left": np.zeros(num_frames), "right": np.zeros(num_frames)}
    cursor = s0
    strike_end = s0
    for i, (extend, hold, retract, pause) in enumerate(strikes):
        side = first if (hand != "alternate" or i % 2 == 0) else OTHER[first]
        extension[side] += keys(num_frames, [(cursor, 0.0), (cursor + extend, 1.0),
                                             (cursor + extend + hold, 1.0), (cursor + extend + hold + retract, 0.0)])
        strike_end = cursor + extend + hold + retract
        cursor += extend + hold + retract + pause
    rest = rest_arm(rng)
    track = PoseTrack.standing(num_frames)
    for side in ("left", "right"):
        g, strike = poses[side]
        fist = g + (strike - g) * extension[side][:, None]
        apply_arm(track, side, rest + (fist - rest) * guard[:, None])
    track.spine_twist(twist * (extension["right"] - extension["left"]))
    track.collar_raise("left", rng.uniform(3, 8) * DEG * guard)
    track.collar_raise("right", rng.uniform(3, 8) * DEG * guard)
    # A ready stance: knees softly bent, chin down a little.
    bend = rng.uniform(8, 15) * DEG * guard
    apply_legs(track, 0.4 * bend, bend, 0.3 * bend)
    track.neck_flex(rng.uniform(5, 10) * DEG * guard)
    params = {"hand": hand, "count": count, "_strike_start": int(s0), "_strike_end": int(strike_end)}
    return ActionSample(FAMILY, params, track)


# --- captions --------------------------------------------------------------------------------------

def phrasings(p: dict, r: np.random.Generator) -> Phrasings:
    """Candidate caption templates true of a punch motion with params `p`."""
    hand = choice(p, "hand", ("left", "right", "alternate"))
    count = count_param(p, "count", 1, 20)

    def times():
        return count_times(count, r)

    punches = lambda adjective="": count_noun(count, "punch", "punches", adjective, r)  # noqa: E731
    alternating = lambda: count_noun(count, "alternating punch", "alternating punches", "", r)  # noqa: E731
    if hand == "alternate":
        alt = lambda: pick(r, ["alternating hands", "alternating left/ADJ and right/ADJ hands",  # noqa: E731
                               "alternating left/NOUN and right/NOUN", "each hand in turn", "alternating fists"])
        sentences = [f"punches forward {times()} with {alt()}", f"throws {punches()} with {alt()}",
                     f"punches {times()}, alternating left/NOUN and right/NOUN", f"throws {punches()} forward, {alt()}",
                     f"jabs {times()} with {alt()}", f"punches the air {times()} with {alt()}",
                     f"boxes, throwing {alternating()}", f"strikes forward {times()} with {alt()}"]
        phrases = [alternating(), f"{punches()} with {alt()}", f"punching forward {times()} with {alt()}"]
        return Phrasings(sentences, phrases)

    def fist():
        return with_limb(hand, r, pick(r, ["hand", "fist", "arm"]), "")

    sentences = [f"punches {times()} {fist()}", f"throws {punches()} {fist()}", f"punches forward {fist()} {times()}",
                 f"throws {punches()} forward {fist()}", f"jabs {times()} {fist()}", f"strikes forward {fist()} {times()}",
                 f"punches the air {fist()} {times()}", f"throws {punches(hand)}", f"hits the air {fist()} {times()}",
                 f"with {{poss}} fists up, {{subj}} punches {times()} with the {hand}/ADJ {pick(r, ['hand', 'fist'])}",
                 f"raises {{poss}} fists and punches {times()} {fist()}"]
    phrases = [f"{punches()} {fist()}", punches(hand), f"punching forward {times()} {fist()}"]
    return Phrasings(sentences, phrases)


def parts(params: dict) -> frozenset:
    """What the action moves: both arms. Alternating punches use both fists; a one-handed punch brings both
    fists up into the guard too (the other fist stays there: "raises {poss} fists and punches ...")."""
    choice(params, "hand", ("left", "right", "alternate"))
    return frozenset({"left_arm", "right_arm"})


def gerunds(p: dict, r: np.random.Generator) -> list[str]:
    """Participle phrases of a punch with params `p`, for compositions ("punching forward with the right fist
    twice", "throwing three punches with alternating hands")."""
    hand = choice(p, "hand", ("left", "right", "alternate"))
    count = count_param(p, "count", 1, 20)

    def times():
        return count_times(count, r)

    punches = lambda adjective="": count_noun(count, "punch", "punches", adjective, r)  # noqa: E731
    if hand == "alternate":
        alternating = lambda: count_noun(count, "alternating punch", "alternating punches", "", r)  # noqa: E731
        alt = lambda: pick(r, ["alternating hands", "alternating left/ADJ and right/ADJ hands",  # noqa: E731
                               "alternating left/NOUN and right/NOUN", "each hand in turn", "alternating fists"])
        return fitting([lambda: f"punching forward {times()} with {alt()}",
                        lambda: f"throwing {punches()} with {alt()}",
                        lambda: f"punching {times()}, alternating left/NOUN and right/NOUN",
                        lambda: f"throwing {alternating()}", lambda: f"jabbing {times()} with {alt()}",
                        lambda: f"striking forward {times()} with {alt()}",
                        lambda: f"punching the air {times()} with {alt()}"])

    def fist():
        return with_limb(hand, r, pick(r, ["hand", "fist", "arm"]), "")

    return fitting([lambda: f"punching {times()} {fist()}", lambda: f"throwing {punches()} {fist()}",
                    lambda: f"punching forward {fist()} {times()}", lambda: f"jabbing {times()} {fist()}",
                    lambda: f"striking forward {fist()} {times()}", lambda: f"throwing {punches(hand)}",
                    lambda: f"punching the air {fist()} {times()}", lambda: f"hitting the air {fist()} {times()}"])
