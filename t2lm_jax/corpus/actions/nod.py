"""nod: nodding yes (the head pitches forward and back) or shaking the head no (it turns side to side).

The movement, at 20 fps, with the body standing still:

* nod: the head pitches forward 15-25 deg at the neck and comes back up, 2-4 times at 1.7-2.5 nods per
  second, each nod a little smaller than the one before (~10 % less); the chin lifts 2-4 deg just before
  the first nod (the head "gathers" for it).
* shake: the head turns left and right about the neck, 20-35 deg to each side, 2-4 cycles (one cycle: to
  one side and to the other) at 1.8-2.6 cycles per second (peak angular speed ~250-450 deg/s, as in
  conversational head shakes), easing in over the first quarter cycle and out over the last one.

The neck alone moves (no trunk movement): the feet stay planted, the legs at rest and the arms hang
relaxed; in compositions the legs and the path belong to the lower-body action. Clips have 0.3-0.7 s of calm
standing before and after (stretched to the corpus's shortest clip where the action is short).
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.corpus.body import FPS, SIDES, ActionSample, Body, PoseTrack
from t2lm_jax.corpus.phrasing import Phrasings, choice, count_noun, count_param, count_times
from t2lm_jax.corpus.poses import DEG, MIN_FRAMES, SIGN, apply_arm, checked_length, frames, plateau, rest_arm

FAMILY = "nod"
KINDS = ("nod", "shake")
COUNTS = (2, 4)
# Lemmas of which every caption of the family contains at least one.
KEYWORDS = frozenset({"nod", "shake"})
LEXICON = """
nod = VERB,NOUN
nods nod VERB,NOUN
nodding nod VERB
shake = VERB,NOUN
shakes shake VERB,NOUN
shaking shake VERB
yes = INTJ
no = INTJ
agreement = NOUN
disagreement = NOUN
say = VERB
says say VERB
saying say VERB
"""

NOD_DEG = (15.0, 25.0)           # forward pitch of the head at a nod
NOD_RATE = (1.7, 2.5)            # nods per second
NOD_DECAY = 0.1                  # each nod this share smaller than the one before
CHIN_LIFT_DEG = (2.0, 4.0)       # the chin lifts this much just before the first nod
SHAKE_DEG = (20.0, 35.0)         # head turn to each side
SHAKE_RATE = (1.8, 2.6)          # side-to-side cycles per second


def generate(rng: np.random.Generator, body: Body) -> ActionSample:
    """Nodding or shaking the head.

    params: kind {"nod","shake"}, count int 2..4 (nods, or side-to-side cycles of a shake); _first
    {"left","right"} (shake: the side the head turns to first; None for a nod), _amplitude_deg (the first
    nod's pitch, or the turn to each side), _rate_hz (nods or cycles per second).
    """
    kind = str(rng.choice(KINDS))
    count = int(rng.integers(COUNTS[0], COUNTS[1] + 1))
    first = str(rng.choice(SIDES)) if kind == "shake" else None
    rate = rng.uniform(*(NOD_RATE if kind == "nod" else SHAKE_RATE))
    amplitude = rng.uniform(*(NOD_DEG if kind == "nod" else SHAKE_DEG))
    period = FPS / rate
    action = int(np.ceil(count * period))
    start, end = frames(rng, 0.3, 0.7), frames(rng, 0.3, 0.7)
    short = MIN_FRAMES - (start + action + end)
    if short > 0:  # a short action: more calm standing around it
        start, end = start + short // 2, end + short - short // 2
    num_frames = checked_length(start + action + end)
    t = np.arange(num_frames, dtype=np.float64)
    phase = np.clip((t - start) / period, 0.0, count)  # 0 .. count over the action
    track = PoseTrack.standing(num_frames)
    if kind == "nod":
        size = amplitude * (1.0 - NOD_DECAY) ** np.floor(np.minimum(phase, count - 1e-9))
        pitch = size * 0.5 * (1.0 - np.cos(2 * np.pi * phase))  # down and back up, once per nod
        lift = rng.uniform(*CHIN_LIFT_DEG) * plateau(num_frames, start - 0.3 * period, start, start,
                                                     start + 0.5 * period)
        track.neck_flex((pitch - lift) * DEG)
    else:
        fade = plateau(num_frames, start, start + 0.25 * period, start + action - 0.25 * period, start + action)
        yaw = SIGN[first] * amplitude * np.sin(2 * np.pi * phase) * fade
        track.neck_twist(yaw * DEG)
    rest = rest_arm(rng)
    for side in SIDES:
        apply_arm(track, side, np.broadcast_to(rest, (num_frames, 4)))
    params = {"kind": kind, "count": count, "_first": first, "_amplitude_deg": round(float(amplitude), 1),
              "_rate_hz": round(float(rate), 2)}
    return ActionSample(FAMILY, params, track)


def parts(params: dict) -> frozenset:
    """What the action moves: the head."""
    return frozenset({"head"})


# --- captions --------------------------------------------------------------------------------------


def _read(p: dict) -> tuple[str, int]:
    return choice(p, "kind", KINDS), count_param(p, "count", 1, 9)


def phrasings(p: dict, r: np.random.Generator) -> Phrasings:
    """Candidate caption templates true of a nod (or head shake) with params `p`. Sentences whose predicate ends
    in a comma clause start with {subj}, which keeps them out of compositions (they join bare predicates)."""
    kind, count = _read(p)

    def times():
        return count_times(count, r)

    if kind == "nod":
        nods = lambda: count_noun(count, "nod", "nods", "", r)  # noqa: E731
        sentences = [f"nods {times()}", f"nods {{poss}} head {times()}", f"nods yes {times()}",
                     f"nods in agreement {times()}", f"nods {{poss}} head yes {times()}",
                     f"{{subj}} nods, moving {{poss}} head up/ADV and down/ADV {times()}", f"gives {nods()}",
                     f"gives {nods()} of the head", f"says yes by nodding {times()}",
                     f"nods {{poss}} head up/ADV and down/ADV {times()}", f"standing still, {{subj}} nods {times()}"]
        phrases = [f"{nods()} of the head", f"nodding {times()}", f"nodding the head yes {times()}", nods()]
        return Phrasings(sentences, phrases)
    shakes = lambda: count_noun(count, "shake", "shakes", "", r)  # noqa: E731
    sentences = [f"shakes {{poss}} head {times()}", f"shakes {{poss}} head no {times()}",
                 f"shakes {{poss}} head from side/NOUN to side/NOUN {times()}",
                 f"shakes {{poss}} head in disagreement {times()}", f"says no by shaking {{poss}} head {times()}",
                 f"shakes {{poss}} head {times()} to/PART say/VERB no", f"gives {shakes()} of the head",
                 f"{{subj}} turns {{poss}} head from side/NOUN to side/NOUN {times()}, shaking it",
                 f"standing still, {{subj}} shakes {{poss}} head {times()}"]
    phrases = [f"{shakes()} of the head", f"shaking the head {times()}", f"shaking the head no {times()}",
               count_noun(count, "head shake", "head shakes", "", r)]
    return Phrasings(sentences, phrases)


def gerunds(p: dict, r: np.random.Generator) -> list[str]:
    """Participle phrases of the nod or shake, for compositions ("nodding twice", "shaking his head no")."""
    kind, count = _read(p)
    times = count_times(count, r)
    if kind == "nod":
        return [f"nodding {times}", f"nodding {{poss}} head {times}", f"nodding yes {times}",
                f"nodding in agreement {times}"]
    return [f"shaking {{poss}} head {times}", f"shaking {{poss}} head no {times}",
            f"shaking {{poss}} head from side/NOUN to side/NOUN {times}"]
