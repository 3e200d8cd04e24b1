"""The hop family: hopping on one foot, the other held up behind.

`generate` draws a motion (the gait planner of t2lm_jax/corpus/gait.py), `phrasings` the candidate
templates of its captions (the contract: t2lm_jax/corpus/FAMILIES.md).
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d

from t2lm_jax.corpus.body import SIDES, ActionSample, Body, smoothstep
from t2lm_jax.corpus.gait import SIGN, STAND_KNEE, Leg, Plan, Stance, Swing, apply, build, rx, scale, trunk
from t2lm_jax.corpus.phrasing import Phrasings, checked_side, choice, count_noun, count_param, count_times, pick

FAMILY = "hop"
# Lemmas of which every caption of the family contains at least one.
KEYWORDS = frozenset({"hop", "bounce"})


def generate(rng: np.random.Generator, body: Body) -> ActionSample:
    """Hopping on one foot: the weight shifts over `foot`, the other foot is lifted behind (knee bent
    ~75 deg) and held, `count` hops (crouch, push-off on the toes, flight, toe landing), then the
    foot comes down.

    params: foot {"left","right"} (the hopping foot), count 2..6, direction {"in_place","forward"}; _hop_m.
    """
    foot = str(rng.choice(SIDES))
    count = int(rng.integers(2, 7))
    direction = str(rng.choice(["in_place", "forward"]))
    body_scale = scale(body)
    free = "right" if foot == "left" else "left"
    half_width = 0.085 * body_scale
    ankle_back = 0.03 * body_scale
    hop_length = rng.uniform(0.25, 0.4) * body_scale if direction == "forward" else 0.0
    stance_frames = int(rng.integers(6, 8))
    flight_frames = int(rng.integers(4, 6))
    start_rest = int(rng.integers(6, 10))
    lift_at = start_rest + 8
    first_hop = lift_at + 10
    period = stance_frames + flight_frames
    last_land = first_hop + (count - 1) * period + flight_frames
    down_at = last_land + 10
    num_frames = down_at + 10 + int(rng.integers(6, 10))
    sign = SIGN[foot]
    hop_knee = lambda f, land=0: 0.3 + 0.35 * np.sin(np.pi * np.clip((f - land) / stance_frames, 0, 1))  # noqa
    stances = {foot: [], free: []}
    z = -ankle_back
    stances[foot].append(Stance(0, first_hop - flight_frames, sign * half_width, z, sign * 0.06,
                                push_frames=3, push_pitch=0.7,
                                knee=lambda f: np.where(f < lift_at, STAND_KNEE, 0.12 + 0.35 * np.clip((f - (first_hop - flight_frames - 6)) / 6, 0, 1))))
    for i in range(count):
        land = first_hop + i * period
        z += hop_length
        off = land + stance_frames if i < count - 1 else num_frames - 1
        knee = (lambda f, land=land: hop_knee(f, land)) if i < count - 1 else \
            (lambda f, land=land: np.where(f < land + stance_frames, hop_knee(f, land),
                                           0.12 + 0.35 * np.exp(-0.5 * ((f - land - stance_frames) / 3) ** 2)))
        stances[foot].append(Stance(land, off, sign * half_width, z, sign * 0.06, land_frames=2, land_pitch=0.35,
                                    push_frames=3 if i < count - 1 else 0, push_pitch=0.7, knee=knee))
    stances[free].append(Stance(0, lift_at, -sign * half_width, -ankle_back, -sign * 0.06, push_frames=2,
                                push_pitch=0.4))
    stances[free].append(Stance(down_at, num_frames - 1, -sign * half_width, z, -sign * 0.06, land_frames=1,
                                land_pitch=0.15, knee=lambda f: np.full(np.shape(f), 0.1)))
    t = np.arange(num_frames, dtype=np.float64)
    # pelvis over the hopping foot, forward with the hops
    shift = smoothstep((t - start_rest) / 8) * smoothstep((num_frames - 8 - t) / 8)
    root_x = sign * (half_width - 0.015 * body_scale) * shift
    centres = [(0.0, -ankle_back), (first_hop - flight_frames - 3.0, -ankle_back)]
    for i in range(count):
        centres.append((first_hop + i * period + 0.5 * stance_frames, -ankle_back + (i + 1) * hop_length))
    centres.append((num_frames - 1.0, z))
    times, values = zip(*centres)
    root_z = gaussian_filter1d(np.interp(t, times, values), 2.0, mode="nearest") + ankle_back
    root_xz = np.stack([root_x, root_z], -1)
    pelvis = np.zeros((num_frames, 3))
    pelvis[:, 2] = sign * 0.03 * shift  # pelvic obliquity: the free side hip drops a little
    # the free foot held behind: hip flexed ~15 deg, knee ~75 deg
    leg = Leg(body, free)
    hold = leg.hip + apply(rx(-0.25), leg.thigh + apply(rx(1.3), leg.shin))
    hold_rel = np.broadcast_to(hold, (num_frames, 3)).copy()
    weight = smoothstep((t - lift_at) / 7) * smoothstep((down_at - t) / 7)
    swing = {foot: Swing(height=0.04 * body_scale, peak=0.5, clearance=0.015),
             free: Swing(height=0.05, peak=0.5, clearance=0.03, hold_rel=hold_rel, hold_weight=weight,
                         hold_pitch=np.full(num_frames, 0.9))}
    plan = Plan(root_xz=root_xz, heading=np.zeros(num_frames), stances=stances, pelvis_angles=pelvis, swing=swing,
                gap_fill="ballistic", smooth=1.0)
    track, _ = build(plan, body)
    trunk(track, lean=0.08 * shift)
    for arm in SIDES:  # arms out a little for balance, pumping with the hops
        track.shoulder_abduct(arm, 0.1 + 0.25 * shift)
        track.elbow_flex(arm, 0.3 + 0.5 * shift)
        track.shoulder_flex(arm, 0.15 * shift)
    return ActionSample(FAMILY, dict(foot=foot, count=count, direction=direction, _hop_m=round(float(hop_length), 3)),
                        track)


# --- captions --------------------------------------------------------------------------------------

def phrasings(p: dict, r: np.random.Generator) -> Phrasings:
    """Candidate caption templates true of a hop motion with params `p`."""
    foot = checked_side(choice(p, "foot", ("left", "right")))
    count = count_param(p, "count", 1, 20)
    direction = choice(p, "direction", ("in_place", "forward"))

    def where():
        return pick(r, {"in_place": ["in place", "on the spot"], "forward": ["forward", "ahead", "forwards"]}[direction])

    def times():
        return count_times(count, r)

    def limb():
        return pick(r, ["foot", "leg"])

    hops = lambda: count_noun(count, "hop", "hops", "", r)  # noqa: E731
    sentences = [f"hops on the {foot}/ADJ {limb()} {where()} {times()}",
                 f"hops {where()} on {{poss}} {foot}/ADJ foot {times()}",
                 f"balances on the {foot}/ADJ leg and hops {where()} {times()}",
                 f"does {hops()} {where()} on the {foot}/ADJ {limb()}",
                 f"bounces {where()} on the {foot}/ADJ leg {times()}",
                 f"on the {foot}/ADJ {limb()}, {{subj}} hops {where()} {times()}",
                 f"hops {where()} {times()} on {{poss}} {foot}/ADJ leg",
                 f"stands on the {foot}/ADJ leg and hops {where()} {times()}",
                 f"makes {hops()} {where()} on the {foot}/ADJ leg only"]
    phrases = [f"{hops()} on the {foot}/ADJ {limb()} {where()}", f"hopping on the {foot}/ADJ {limb()} {where()} {times()}",
               f"bouncing {where()} on the {foot}/ADJ leg {times()}"]
    return Phrasings(sentences, phrases)
