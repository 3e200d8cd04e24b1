"""The balance family: standing on one leg, the other foot lifted and held, then put down again.

How it moves. From standing the pelvis first travels over the stance foot (0.5-0.8 s, most of the
half stance width: the centre of mass has to be above the one foot before the other can leave the
floor), then the free foot comes up (0.4-0.7 s) into a held pose: either the knee raised in front
(hip flexed 45-65 degrees, knee 75-100 degrees, the foot tucked under the knee) or the lower leg
folded back (hip -5..15 degrees, knee 70-100 degrees, the foot behind). It is held 2-5 s while the
body balances over the stance foot: small, faster corrections of the pelvis than in quiet standing
(0.4-1 cm at 0.4-1 Hz), the stance knee soft (5-10 degrees more bend), the pelvis level (the free
side 1-3 degrees up), and, with arms "out", the arms held out to the sides (abducted 60-85 degrees)
making small see-saw corrections. Then the foot comes down toe first where it left and the pelvis
moves back between the feet. No bouncing, no flight and no fast leg swing: this is neither a hop
nor a kick.

`generate` builds the legs with the gait planner (t2lm_jax/corpus/gait.py: the stance foot flat for
the whole clip, the free foot's swing held at its pose relative to the pelvis), `phrasings` gives
the captions. `foot` is the foot stood ON; the captions say "on the left leg" / "lifts the right
foot" accordingly.
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.corpus.body import FPS, SIDES, ActionSample, Body
from t2lm_jax.corpus.gait import SIGN, STAND_KNEE, Leg, Plan, Stance, Swing, apply, build, rx, scale, trunk
from t2lm_jax.corpus.phrasing import Phrasings, checked_side, choice, pick
from t2lm_jax.corpus.poses import DEG, OTHER, apply_arm, checked_length, fit_length, frames, plateau, rest_arm

FAMILY = "balance"
# Lemmas of which every caption of the family contains at least one.
KEYWORDS = frozenset({"balance", "stand"})
LEXICON = """
balancing balance VERB
lifted lift VERB
bent bend VERB
"""

ARMS = ("out", "down")
LIFTS = ("front", "back")
WOBBLE_M = (0.004, 0.009)           # balance corrections of the pelvis during the hold (m) ...
WOBBLE_HZ = (0.4, 1.0)              # ... at these frequencies
ARMS_OUT_DEG = (60.0, 85.0)         # arm abduction of arms held out to the sides


def _held_pose(rng: np.random.Generator, lift: str) -> tuple[float, float, float]:
    """(hip flexion, knee flexion, foot pitch) of the held free leg, radians; the pitch lifts the heel
    (the toes point down) relative to a flat foot."""
    if lift == "front":
        flex = rng.uniform(45, 65) * DEG
        knee = flex + rng.uniform(28, 38) * DEG  # the foot tucked under the knee, not thrown out in front
        pitch = (knee - flex) + rng.uniform(10, 25) * DEG  # a relaxed ankle, toes down a little
    else:
        flex = rng.uniform(-5, 15) * DEG
        knee = rng.uniform(70, 100) * DEG
        pitch = (knee - flex) + rng.uniform(-5, 10) * DEG
    return flex, knee, pitch


def _wobble(rng: np.random.Generator, num_frames: int, amplitude: float) -> np.ndarray:
    """[T] balance corrections: two sinusoids of random frequency and phase, peak about `amplitude`."""
    t = np.arange(num_frames) / FPS
    total = sum(weight * np.sin(2 * np.pi * rng.uniform(*WOBBLE_HZ) * t + rng.uniform(0, 2 * np.pi))
                for weight in (1.0, rng.uniform(0.3, 0.6)))
    return amplitude * total / max(float(np.abs(total).max()), 1e-9)


def generate(rng: np.random.Generator, body: Body) -> ActionSample:
    """Standing on one leg: weight over `foot`, the other foot lifted, held 2-5 s, put down again.

    params: foot {"left","right"} (the foot stood ON; the other one is lifted), arms {"out","down"}
    (held out to the sides for balance, or hanging at the sides); _lift {"front","back"} (the knee
    raised in front, or the lower leg folded back), _hold_s (seconds the foot is held up).
    """
    foot = str(rng.choice(SIDES))
    arms = str(rng.choice(ARMS))
    lift = str(rng.choice(LIFTS))
    free = OTHER[foot]
    body_scale = scale(body)
    d = {"start": frames(rng, 0.4, 0.8), "shift": frames(rng, 0.5, 0.8), "lift": frames(rng, 0.4, 0.7),
         "hold": frames(rng, 2.0, 5.0), "lower": frames(rng, 0.4, 0.7), "unshift": frames(rng, 0.5, 0.8),
         "end": frames(rng, 0.3, 0.6)}
    d = fit_length(d, fixed=("start", "shift", "lift", "lower", "unshift", "end"))
    num_frames = checked_length(sum(d.values()))
    lift_at = d["start"] + d["shift"]        # the free foot leaves the floor
    up_at = lift_at + d["lift"]              # ... is fully up
    lower_at = up_at + d["hold"]             # ... starts down
    down_at = lower_at + d["lower"]          # ... is down again
    t = np.arange(num_frames, dtype=np.float64)
    over = plateau(num_frames, d["start"], lift_at, down_at, down_at + d["unshift"])  # pelvis over the foot
    held = plateau(num_frames, lift_at, up_at, lower_at, down_at)  # the free foot held at its pose

    half_width = rng.uniform(0.075, 0.09) * body_scale
    ankle_back = 0.03 * body_scale
    sign = SIGN[foot]
    wobble_x = _wobble(rng, num_frames, rng.uniform(*WOBBLE_M) * body_scale)
    wobble_z = _wobble(rng, num_frames, rng.uniform(*WOBBLE_M) * body_scale)
    root_x = sign * (half_width - rng.uniform(0.008, 0.015) * body_scale) * over + wobble_x * held
    root_z = wobble_z * held
    pelvis = np.zeros((num_frames, 3))
    pelvis[:, 2] = SIGN[free] * rng.uniform(1, 3) * DEG * over  # Rz +: the right hip drops; the free side is up
    soft = rng.uniform(5, 10) * DEG
    stances = {
        foot: [Stance(0, num_frames - 1, sign * half_width, -ankle_back, sign * rng.uniform(0.05, 0.1),
                      knee=lambda f: STAND_KNEE + soft * np.interp(f, t, over))],
        free: [Stance(0, lift_at, -sign * half_width, -ankle_back, -sign * 0.07, push_frames=3, push_pitch=0.25),
               Stance(down_at, num_frames - 1, -sign * half_width, -ankle_back, -sign * 0.07, land_frames=2,
                      land_pitch=0.12)],
    }
    flex, knee, pitch = _held_pose(rng, lift)
    leg = Leg(body, free)
    hold = leg.hip + apply(rx(-flex), leg.thigh + apply(rx(knee), leg.shin))
    swing = {foot: Swing(),
             free: Swing(height=0.03 * body_scale, peak=0.5, clearance=0.02,
                         hold_rel=np.broadcast_to(hold, (num_frames, 3)).copy(), hold_weight=held,
                         hold_pitch=np.full(num_frames, pitch))}
    plan = Plan(root_xz=np.stack([root_x, root_z], -1), heading=np.zeros(num_frames), stances=stances,
                pelvis_angles=pelvis, swing=swing, smooth=1.0)
    track, _ = build(plan, body)
    trunk(track, lean=rng.uniform(0.0, 0.04) * over)
    track.spine_side(sign * rng.uniform(1, 3) * DEG * over)  # the trunk stays over the stance foot
    track.neck_flex(rng.uniform(0, 8) * DEG * held)  # eyes on a point on the floor ahead

    arms_on = plateau(num_frames, lift_at - d["shift"] // 2, up_at, lower_at, down_at + d["unshift"] // 2)
    correction = wobble_x / max(float(np.abs(wobble_x).max()), 1e-9) * held  # see-saw with the pelvis
    for side in SIDES:
        rest = rest_arm(rng)
        if arms == "out":
            out = np.array([rng.uniform(0, 20), rng.uniform(*ARMS_OUT_DEG), rng.uniform(0, 20),
                            rng.uniform(10, 30)]) * DEG
            pose = rest + (out - rest) * arms_on[:, None]
            pose[:, 1] += SIGN[side] * rng.uniform(3, 6) * DEG * correction
        else:  # arms hang, a little away from the body
            pose = rest + np.array([0.0, rng.uniform(3, 8) * DEG, 0.0, rng.uniform(0, 8) * DEG]) * arms_on[:, None]
        apply_arm(track, side, pose)
    params = {"foot": foot, "arms": arms, "_lift": lift, "_hold_s": round(float(d["hold"]) / FPS, 2)}
    return ActionSample(FAMILY, params, track)


# --- captions --------------------------------------------------------------------------------------


def phrasings(p: dict, r: np.random.Generator) -> Phrasings:
    """Candidate caption templates true of a one-leg balance with params `p` (`foot`: the foot stood on)."""
    foot = checked_side(choice(p, "foot", SIDES))
    arms = choice(p, "arms", ARMS)
    lift = p.get("_lift")
    up = OTHER[foot]

    def with_arms():
        return pick(r, {"out": ["with {poss} arms out to the sides", "with the arms stretched out to the sides",
                                "holding {poss} arms out to the sides", "with {poss} arms extended to the sides",
                                "with the arms held out to the sides"],
                        "down": ["with {poss} arms at {poss} sides", "with the arms down",
                                 "keeping {poss} arms down", "with {poss} hands by {poss} sides",
                                 "with the arms hanging at the sides"]}[arms])

    def leg():
        return pick(r, ["leg", "foot"])

    sentences = [f"stands on the {foot}/ADJ {leg()}, {with_arms()}",
                 f"balances on {{poss}} {foot}/ADJ {leg()}, {with_arms()}",
                 f"lifts the {up}/ADJ foot and balances on the {foot}/ADJ leg, {with_arms()}",
                 f"{with_arms()}, {{subj}} balances on the {foot}/ADJ {leg()}",
                 f"holds {{poss}} {up}/ADJ foot up and stands on the {foot}/ADJ {leg()}, {with_arms()}",
                 f"stands on one leg, the {foot}/ADJ one, {with_arms()}",
                 f"raises the {up}/ADJ foot and stands on {{poss}} {foot}/ADJ leg for a few seconds",
                 f"balances on the {foot}/ADJ foot for a few seconds, then puts the {up}/ADJ foot down",
                 f"stands on {{poss}} {foot}/ADJ leg only, {with_arms()}",
                 f"lifts {{poss}} {up}/ADJ leg and balances on the {foot}/ADJ {leg()}"]
    if lift == "front":
        sentences += [f"raises {{poss}} {up}/ADJ knee and balances on the {foot}/ADJ leg, {with_arms()}",
                      f"stands on the {foot}/ADJ leg with the {up}/ADJ knee raised/VERB"]
    elif lift == "back":
        sentences += [f"bends the {up}/ADJ leg back and balances on the {foot}/ADJ foot",
                      f"stands on the {foot}/ADJ leg with the {up}/ADJ knee bent, {with_arms()}"]
    phrases = [f"balancing on the {foot}/ADJ {leg()}, {with_arms()}",
               f"standing on the {foot}/ADJ {leg()} with the {up}/ADJ foot lifted",
               f"standing on one leg, the {foot}/ADJ one",
               f"balancing on the {foot}/ADJ foot with the {up}/ADJ foot lifted"]
    return Phrasings(sentences, phrases)


def gerunds(p: dict, r: np.random.Generator) -> list[str]:
    """Participle phrases of the motion, for compositions ("... while balancing on the left leg")."""
    foot = checked_side(choice(p, "foot", SIDES))
    up = OTHER[foot]
    arms = choice(p, "arms", ARMS)
    out = " with {poss} arms out to the sides" if arms == "out" else ""
    return [f"balancing on the {foot}/ADJ leg{out}", f"standing on the {foot}/ADJ foot{out}",
            f"standing on {{poss}} {foot}/ADJ leg with the {up}/ADJ foot lifted"]
