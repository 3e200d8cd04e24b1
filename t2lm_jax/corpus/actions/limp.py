"""The limp family: walking forward with a limp, one leg hurt.

`generate` draws a motion (the gait planner of t2lm_jax/corpus/gait.py), `phrasings` the candidate
templates of its captions (the contract: t2lm_jax/corpus/FAMILIES.md).

Biomechanics used (an antalgic gait, adult, 20 fps): the person walks slowly, 0.45-0.75 m/s at 78-96
steps/min, and keeps the weight off the hurt leg: its stance is short (the sound foot swings through
quickly: the step from the hurt foot to the sound foot takes 18-26 % less time than an even step, the step
onto the hurt foot as much more), the weight is taken onto it carefully (a longer double support onto the hurt
leg, ~20-26 % of a step, than off it, ~8-14 %) and it rolls over it with little knee bend, a flatter landing
and a weak push-off; the sound leg's step is short (the hurt foot lands 6-9 cm further ahead, the sound foot
less far ahead of it), the hurt leg swings with less foot clearance, and while the hurt leg bears the weight
alone the trunk leans 12-17 deg toward it and dips forward (shifting the body's weight over the painful hip
and knee), the arm on that side drifting out a little. The clip starts and ends standing.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d

from t2lm_jax.corpus.body import FPS, SIDES, ActionSample, Body
from t2lm_jax.corpus.gait import MAX_FRAMES, SIGN, Plan, Swing, arm_swing, build, gait_plan, pelvis_gait, scale, trunk
from t2lm_jax.corpus.phrasing import END_STOP, START_STANDING, Phrasings, checked_side, choice, pick

FAMILY = "limp"
# Lemmas of which every caption of the family contains at least one.
KEYWORDS = frozenset({"limp", "hobble", "favor"})
# Words of these captions that t2lm_jax/corpus/lexicon.txt lacks.
LEXICON = """
limp = VERB,NOUN
limps limp VERB
limping limp VERB
hobble = VERB
hobbles hobble VERB
hobbling hobble VERB
favoring favor VERB
sparing spare VERB
injured = ADJ
sore = ADJ
bad = ADJ
hurt = ADJ
unevenly = ADV
barely = ADV
"""

OTHER = {"left": "right", "right": "left"}
SPEED_MPS = (0.45, 0.75)        # walking speed (reference body)
CADENCE = (78, 96)              # steps/min
SKEW = (0.18, 0.26)             # the step onto the sound foot is this share shorter in time, onto the hurt one longer
ONTO_HURT = (0.2, 0.26)         # double support taking the weight onto the hurt leg (share of a step) ...
ONTO_SOUND = (0.08, 0.14)       # ... and taking it off
AHEAD_M = (0.06, 0.09)          # the hurt foot lands this much further ahead (the sound step is short)
LEAN_DEG = (12.0, 17.0)         # trunk lean toward the hurt leg while it bears the weight alone
DIP_RAD = 0.08                  # ... and forward dip


def generate(rng: np.random.Generator, body: Body) -> ActionSample:
    """Walking forward with a limp from standing to standing.

    params: leg {"left","right"} (the hurt leg, the one favoured); _speed_mps, _steps (foot steps, the last
    one closing beside the other foot).
    """
    leg = str(rng.choice(SIDES))
    return limp_with(rng, body, leg)


def limp_with(rng: np.random.Generator, body: Body, leg: str) -> ActionSample:
    """A limp on the given (hurt) leg; everything else drawn from `rng`."""
    hurt, sound = leg, OTHER[leg]
    body_scale = scale(body)
    speed = rng.uniform(*SPEED_MPS) * body_scale
    step = 60.0 / rng.uniform(*CADENCE) * FPS
    skew = rng.uniform(*SKEW)
    onto_hurt, onto_sound = rng.uniform(*ONTO_HURT) * step, rng.uniform(*ONTO_SOUND) * step
    start_rest, end_rest = int(rng.integers(6, 12)), int(rng.integers(6, 12))
    budget = int((MAX_FRAMES - start_rest - end_rest - 8) / step)
    num_steps = int(rng.integers(min(6, budget), min(budget, 12) + 1))
    lead = str(rng.choice(SIDES))
    sides = [lead if k % 2 == 0 else OTHER[lead] for k in range(num_steps)]
    frames = np.array([step * (1 - skew if side == sound else 1 + skew) for side in sides])
    # the stance of the foot that landed at step k - 1 ends this long after the landing at step k
    double = np.array([onto_sound if side == sound else onto_hurt for side in sides])
    duty = (frames + double) / (2 * frames)
    frames[0] = 0.8 * step
    land = [(2, -0.12 if side == hurt else -0.25) for side in sides]
    # push[k] is the push-off of the foot that landed at k - 1 (before the landing at k)
    push = [(int(round(0.4 * step)), 0.35 if sides[max(k - 1, 0)] == hurt else 0.8) for k in range(num_steps)]
    knee_load = np.array([0.06 if side == hurt else 0.2 for side in sides])
    knee_load[-1] = 0.06
    g = gait_plan(rng, body, step_frames=frames, duty=duty, speeds=np.full(num_steps, speed), lead=lead,
                  half_width=0.08 * body_scale, start_rest=start_rest, end_rest=end_rest, land=land, push=push,
                  knee_load=knee_load, mid_frac=0.46, ankle_back=0.035 * body_scale)
    ahead = rng.uniform(*AHEAD_M) * body_scale
    for st in g["stances"][hurt][1:-1]:
        st.z += ahead
    pelvis, root_xz = pelvis_gait(g, yaw_amp=0.05, roll_amp=0.04, sway_amp=0.03 * body_scale, tilt=0.03)
    swing = {side: Swing(height=(0.02 if side == hurt else 0.03) * body_scale, peak=0.3,
                         clearance=0.02 * body_scale) for side in SIDES}
    plan = Plan(root_xz=root_xz, heading=g["heading"], stances=g["stances"], pelvis_angles=pelvis, swing=swing,
                smooth=2.0)
    track, _ = build(plan, body)

    alone = np.zeros(track.num_frames)  # 1 while the hurt leg bears the weight alone
    for st in g["stances"][hurt][1:-1]:
        alone[st.land: st.off + 1] = 1.0
    for st in g["stances"][sound]:
        alone[st.land: st.off + 1] *= 0.3
    alone = gaussian_filter1d(alone, 1.5)
    trunk(track, lean=0.05 * g["envelope"] + DIP_RAD * alone)
    track.spine_side(SIGN[hurt] * np.deg2rad(rng.uniform(*LEAN_DEG)) * alone)
    arm_swing(track, gain=0.6, elbow=0.25, elbow_gain=0.3)
    track.shoulder_abduct(hurt, 0.15 * alone)
    params = dict(leg=hurt, _speed_mps=round(float(speed), 3), _steps=int(num_steps))
    return ActionSample(FAMILY, params, track)


# --- captions --------------------------------------------------------------------------------------

def caption_frames(params: dict) -> tuple[list, list]:
    """Start and end frames of long captions: from standing, and the walk comes to a stop."""
    return list(START_STANDING), list(END_STOP)


def phrasings(p: dict, r: np.random.Generator) -> Phrasings:
    """Candidate caption templates true of a limp motion with params `p` (every one names the hurt leg)."""
    side = checked_side(choice(p, "leg", SIDES))

    def leg():
        return f"{pick(r, ['the', '{poss}'])} {side}/ADJ leg"

    def hurt_leg():
        return f"{pick(r, ['an injured', 'a sore', 'a hurt', 'a bad'])} {side}/ADJ leg"

    def way():
        return pick(r, ["forward", "forward", "ahead", "forwards"])

    sentences = [f"limps {way()} on {leg()}", f"walks with a limp/NOUN on {leg()}", f"limps, favoring {leg()}",
                 f"hobbles {way()} on {hurt_leg()}", f"limps {way()}, favoring {leg()}",
                 f"walks {way()} with a limp/NOUN, sparing {leg()}", f"limps slowly {way()} on {hurt_leg()}",
                 f"walks unevenly, favoring {leg()}", f"with {hurt_leg()}, {{subj}} limps {way()}",
                 f"limps slowly {way()}, barely stepping on {leg()}",
                 f"hobbles along on {hurt_leg()}", f"walks {way()} with a limp/NOUN in {leg()}"]
    phrases = [f"a limping walk favoring the {side}/ADJ leg", f"limping {way()} on the {side}/ADJ leg",
               f"a limp/NOUN on the {side}/ADJ leg", f"hobbling {way()} on {hurt_leg()}"]
    return Phrasings(sentences, phrases)


def gerunds(p: dict, r: np.random.Generator) -> list[str]:
    """Participle phrases of a limp motion ("limping on the left leg")."""
    side = checked_side(choice(p, "leg", SIDES))
    return [f"limping on {pick(r, ['the', '{poss}'])} {side}/ADJ leg", f"limping forward, favoring the {side}/ADJ leg",
            f"hobbling on {pick(r, ['an injured', 'a sore'])} {side}/ADJ leg"]
