"""The kick family: kicks with one leg, forward or to the side, low or high.

`generate` draws a motion (the poses of t2lm_jax/corpus/poses.py), `phrasings` the candidate
templates of its captions (the contract: t2lm_jax/corpus/FAMILIES.md).
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.corpus.body import ActionSample, Body, PoseTrack
from t2lm_jax.corpus.phrasing import Phrasings, checked_side, choice, count_noun, count_param, count_times, pick
from t2lm_jax.corpus.poses import (
    DEG, OTHER, SIGN, apply_arm, apply_legs, checked_length, frames, keys, plateau, rest_arm, shift_hips,
)

FAMILY = "kick"
# Lemmas of which every caption of the family contains at least one.
KEYWORDS = frozenset({"kick"})


def generate(rng: np.random.Generator, body: Body) -> ActionSample:
    """Kicks with one leg: weight onto the stance leg, chamber (knee up), snap the knee out, back.

    params: leg {"left","right"} (the kicking leg), count int 1..3, height {"low","high"},
    direction {"forward","side"} (side kicks lift the leg out sideways, the trunk leans away).
    """
    leg = str(rng.choice(["left", "right"]))
    count = int(rng.integers(1, 4))
    height = str(rng.choice(["low", "high"]))
    direction = str(rng.choice(["forward", "side"]))
    stance = OTHER[leg]
    d = {"start": frames(rng, 0.3, 0.6), "shift": frames(rng, 0.4, 0.6)}
    kicks = []
    for i in range(count):
        kicks.append((frames(rng, 0.25, 0.35), frames(rng, 0.2, 0.3), frames(rng, 0.2, 0.3),
                      frames(rng, 0.25, 0.35), frames(rng, 0.15, 0.35)))
        d[f"kick{i}"] = sum(kicks[-1])
    d["unshift"] = frames(rng, 0.4, 0.6)
    d["end"] = frames(rng, 0.3, 0.6)
    num_frames = checked_length(sum(d.values()))
    k0 = d["start"] + d["shift"]
    k1 = k0 + sum(d[f"kick{i}"] for i in range(count))
    ready = plateau(num_frames, d["start"], k0, k1, k1 + d["unshift"])

    if direction == "forward":
        flex = (rng.uniform(45, 55) if height == "low" else rng.uniform(75, 90)) * DEG
        abduct = rng.uniform(0, 5) * DEG
        chamber = np.array([0.8 * flex, abduct, rng.uniform(85, 100) * DEG])
        extended = np.array([flex, abduct, rng.uniform(5, 15) * DEG])
    else:
        abduct = (rng.uniform(40, 48) if height == "low" else rng.uniform(60, 72)) * DEG
        flex = rng.uniform(10, 20) * DEG
        # Chamber: knee up and out, the foot tucked under it (lower for a low kick).
        tuck = rng.uniform(0.6, 0.7) if height == "low" else rng.uniform(0.9, 1.05)
        chamber = np.array([rng.uniform(40, 50) * DEG * tuck, 0.6 * abduct, rng.uniform(85, 95) * DEG * tuck])
        extended = np.array([flex, abduct, rng.uniform(5, 15) * DEG])
    # (hip flex, hip abduct, knee flex) of the kicking leg, 0 on the floor.
    leg_pose = np.zeros((num_frames, 3))
    air = np.zeros(num_frames)
    point = np.zeros(num_frames)
    cursor = k0
    flat_keys = [(0, 1.0)]  # 1 where the kicking foot is near the floor: kept flat, no toe dip
    for lift, snap, back, down, pause in kicks:
        a, b, c, e = cursor, cursor + lift, cursor + lift + snap, cursor + lift + snap + back
        f = e + down
        leg_pose += keys(num_frames, [(a, np.zeros(3)), (b, chamber), (c, extended), (e, chamber), (f, np.zeros(3))])
        point += keys(num_frames, [(a + 0.5 * lift, 0.0), (c, 1.0), (e, 0.5), (f - 0.5 * down, 0.0)])
        air[a + 1:f] = 1.0
        flat_keys += [(a, 1.0), (a + 0.6 * lift, 0.0), (f - 0.6 * down, 0.0), (f, 1.0)]
        cursor = f + pause

    track = PoseTrack.standing(num_frames)
    # Weight shift: both legs tilt so that the pelvis comes over the stance foot; knees soft.
    shift_hips(track, SIGN[stance] * rng.uniform(5, 7) * DEG * ready)
    bend = rng.uniform(8, 14) * DEG * ready
    apply_legs(track, 0.5 * bend, bend)
    track.hip_flex(leg, leg_pose[:, 0])
    track.hip_abduct(leg, leg_pose[:, 1])
    track.knee_flex(leg, leg_pose[:, 2])
    track.ankle_flex(leg, -rng.uniform(15, 30) * DEG * point)
    track.ankle_flex(leg, (leg_pose[:, 2] - leg_pose[:, 0]) * keys(num_frames, flat_keys))
    track.planted[:, 0 if leg == "left" else 1] = 1.0 - air
    effort = np.clip(leg_pose[:, 0] / max(flex, 1e-6), 0, 1) if direction == "forward" else \
        np.clip(leg_pose[:, 1] / abduct, 0, 1)
    if direction == "forward":
        track.spine_flex(-rng.uniform(5, 12) * DEG * effort * (1.0 if height == "high" else 0.5))
    else:
        track.spine_side(SIGN[stance] * rng.uniform(15, 25) * DEG * effort)
    # Arms in a loose guard for balance.
    rest = rest_arm(rng)
    guard = np.array([rng.uniform(20, 35), rng.uniform(15, 25), 0, rng.uniform(60, 90)]) * DEG
    for side in ("left", "right"):
        balance = np.array([0, 15 * DEG, 0, 0]) if (direction == "side" and side == stance) else np.zeros(4)
        apply_arm(track, side, rest + (guard - rest) * ready[:, None] + balance * effort[:, None])
    params = {"leg": leg, "count": count, "height": height, "direction": direction}
    return ActionSample(FAMILY, params, track)


# --- captions --------------------------------------------------------------------------------------

def phrasings(p: dict, r: np.random.Generator) -> Phrasings:
    """Candidate caption templates true of a kick motion with params `p`."""
    leg = checked_side(choice(p, "leg", ("left", "right")))
    count = count_param(p, "count", 1, 9)
    height = choice(p, "height", ("low", "high"))
    direction = choice(p, "direction", ("forward", "side"))

    def where():
        return pick(r, {"forward": ["forward", "to the front", "out in front"],
                        "side": ["to the side", "sideways", "out to the side"]}[direction])

    def h_adj():
        return pick(r, {"low": ["low", "small"], "high": ["high", "big"]}[height])

    def times():
        return count_times(count, r)

    def limb():
        return f"{pick(r, ['the', '{poss}'])} {leg}/ADJ {pick(r, ['leg', 'foot'])}"

    h_adv = {"low": "low", "high": "high"}[height]
    kind = {"forward": "front", "side": "side"}[direction]
    kicks = lambda adjective: count_noun(count, "kick", "kicks", adjective, r)  # noqa: E731
    sentences = [f"kicks {h_adv} {where()} with {limb()} {times()}", f"does {kicks(h_adj())} {where()} with {limb()}",
                 f"kicks {limb()} {h_adv} {where()} {times()}", f"lifts {limb()} and kicks {h_adv} {where()} {times()}",
                 f"does {kicks(h_adj())} with {limb()}, kicking {where()}",
                 f"kicks {where()} with {limb()} {times()}, {'aiming high' if height == 'high' else 'keeping it low'}",
                 f"with {limb()}, {{subj}} kicks {h_adv} {where()} {times()}",
                 f"balances on one leg and kicks {h_adv} {where()} with {limb()} {times()}",
                 f"performs {count_noun(count, f'{kind}/NOUN kick', f'{kind}/NOUN kicks', h_adj(), r)} with {limb()}"]
    phrases = [f"{kicks(h_adj())} {where()} with {limb()}",
               f"{count_noun(count, f'{kind}/NOUN kick', f'{kind}/NOUN kicks', h_adj(), r)} with {limb()}",
               f"kicking {h_adv} {where()} with {limb()} {times()}"]
    return Phrasings(sentences, phrases)
