"""look_around: turning the head (and a little of the upper trunk) to look to one side, or around both ways.

The movement, at 20 fps. From standing with the head to the front, the head turns toward one side: the
neck takes most of the turn (30-70 deg of axial rotation, inside the ~70-80 deg a neck allows each way)
and the upper trunk follows a couple of frames later with 10-20 deg, so that the head ends 50-80 deg
off the body's front. A turn from the front takes 0.45-0.7 s (peak angular speed ~110-280 deg/s, as in
voluntary head turns), from one side to the other 0.7-1.0 s (up to ~350 deg/s); each look is held 0.5-1.5 s,
and the head comes back to the front in 0.45-0.7 s. The chin may lift or drop a little (-6..+4 deg) while
looking. "around" looks to one side and then to the other, once or twice per side (left, right, left,
right). The feet stay planted, the legs at rest and the arms hang relaxed: in compositions the legs and
the path belong to the lower-body action, and the head (the neck) comes from here.
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.corpus.body import SIDES, ActionSample, Body, PoseTrack
from t2lm_jax.corpus.phrasing import CaptionError, Phrasings, checked_side, choice, count_param, count_times, pick
from t2lm_jax.corpus.poses import DEG, OTHER, SIGN, apply_arm, checked_length, fit_length, frames, keys, rest_arm

FAMILY = "look_around"
DIRECTIONS = ("left", "right", "around")
MAX_COUNT = 2                    # looks per side of "around"
# Lemmas of which every caption of the family contains at least one.
KEYWORDS = frozenset({"look", "glance", "turn"})
LEXICON = """
look = VERB,NOUN
looks look VERB,NOUN
looking look VERB
glance = VERB,NOUN
glances glance VERB,NOUN
glancing glance VERB
shoulder = NOUN
shoulders shoulder NOUN
ways way NOUN
directions direction NOUN
"""

HEAD_YAW_DEG = (50.0, 80.0)      # the head's turn from the body's front at a look (neck + upper trunk)
LOOK_VARIATION = (0.92, 1.05)    # each look of a clip turns this share of the clip's head turn
MAX_HEAD_YAW_DEG = 84.0
TRUNK_YAW_DEG = (10.0, 20.0)     # the upper trunk's share of the head turn
TRUNK_DELAY = 2                  # frames the trunk lags the head
CHIN_DEG = (-6.0, 4.0)           # neck flexion while looking (+ chin down)
OVER_SHOULDER_DEG = 65.0         # from this head turn on, captions may say "over the shoulder"


def generate(rng: np.random.Generator, body: Body) -> ActionSample:
    """Looking to one side and back, or around to both sides.

    params: direction {"left","right","around"}, count int (looks per side: 1..2 for "around", 1 for one
    side); _first {"left","right"} (the side looked at first; the direction itself for one side);
    _yaw_deg (the head's turn from the front at a look, degrees).
    """
    direction = str(rng.choice(DIRECTIONS))
    count = int(rng.integers(1, MAX_COUNT + 1)) if direction == "around" else 1
    first = str(rng.choice(SIDES)) if direction == "around" else direction
    sides = [first if i % 2 == 0 else OTHER[first] for i in range(2 * count)] if direction == "around" else [first]
    yaw = rng.uniform(*HEAD_YAW_DEG)
    trunk_share = rng.uniform(*TRUNK_YAW_DEG) / yaw
    chin = rng.uniform(*CHIN_DEG) * DEG
    hold_s = (0.5, 1.0) if len(sides) > 2 else (0.5, 1.5)
    d = {"start": frames(rng, 0.4, 0.8)}
    for i in range(len(sides)):
        d[f"turn{i}"] = frames(rng, 0.45, 0.7) if i == 0 else frames(rng, 0.7, 1.0)
        d[f"hold{i}"] = frames(rng, *hold_s)
    d["back"] = frames(rng, 0.45, 0.7)
    d["end"] = frames(rng, 0.4, 0.8)
    d = fit_length(d, fixed=("start", "end"))
    num_frames = checked_length(sum(d.values()))

    # The head's turn (degrees, + to the left) through held keys; the trunk follows it, delayed.
    head_keys = [(0, 0.0), (d["start"], 0.0)]
    cursor = d["start"]
    for i, side in enumerate(sides):
        target = SIGN[side] * min(yaw * rng.uniform(*LOOK_VARIATION), MAX_HEAD_YAW_DEG)
        cursor += d[f"turn{i}"]
        head_keys.append((cursor, target))
        cursor += d[f"hold{i}"]
        head_keys.append((cursor, target))
    head_keys.append((cursor + d["back"], 0.0))
    head = keys(num_frames, head_keys) * DEG
    trunk = trunk_share * np.concatenate([np.zeros(TRUNK_DELAY), head[:-TRUNK_DELAY]])
    track = PoseTrack.standing(num_frames)
    track.spine_twist(trunk)
    track.neck_twist(head - trunk)  # the neck turns the rest: the head leads, the trunk catches up
    track.neck_flex(chin * np.abs(head) / (yaw * DEG))
    rest = rest_arm(rng)
    for side in SIDES:
        apply_arm(track, side, np.broadcast_to(rest, (num_frames, 4)))
    params = {"direction": direction, "count": count, "_first": first, "_yaw_deg": round(float(yaw), 1)}
    return ActionSample(FAMILY, params, track)


def parts(params: dict) -> frozenset:
    """What the action moves: the head (the upper trunk's share is blended in as spine movement)."""
    return frozenset({"head"})


# --- captions --------------------------------------------------------------------------------------


def _read(p: dict) -> tuple[str, int, str, bool]:
    """(direction, count, first side, over the shoulder) of valid params."""
    direction = choice(p, "direction", DIRECTIONS)
    count = count_param(p, "count", 1, MAX_COUNT if direction == "around" else 1)
    first = checked_side(p.get("_first", direction if direction != "around" else None))
    if direction != "around" and first != direction:
        raise CaptionError(f"look_around params: _first {first!r} differs from direction {direction!r}")
    over = float(p.get("_yaw_deg", 0.0)) >= OVER_SHOULDER_DEG
    return direction, count, first, over


def _one_side(side: str, over: bool, r: np.random.Generator) -> Phrasings:
    def to_side():
        return pick(r, [f"to the {side}/NOUN", f"to the {side}/NOUN", f"to {{poss}} {side}/NOUN"])

    sentences = [f"looks {to_side()}", f"looks {side}/ADV", f"turns {{poss}} head {to_side()}",
                 f"turns {{poss}} head {side}/ADV", f"turns {{poss}} head to look {to_side()}",
                 f"looks {to_side()} and then back to the front", f"glances {to_side()}",
                 f"{{subj}} looks {side}/ADV for a moment, then faces forward again",
                 f"{{subj}} turns the head {side}/ADV, holds it there/ADV, and turns it back",
                 f"standing still, {{subj}} looks {to_side()}", f"turns {{poss}} head {to_side()} and back"]
    phrases = [f"a look to the {side}/NOUN", f"looking to the {side}/NOUN", f"turning the head to the {side}/NOUN",
               f"a glance to the {side}/NOUN"]
    if over:
        sentences += [f"glances over {{poss}} {side}/ADJ shoulder", f"looks over the {side}/ADJ shoulder",
                      f"looks back over {{poss}} {side}/ADJ shoulder"]
        phrases += [f"a glance over the {side}/ADJ shoulder", f"looking over the {side}/ADJ shoulder"]
    return Phrasings(sentences, phrases)


def _around(first: str, count: int, r: np.random.Generator) -> Phrasings:
    second = OTHER[first]
    if count == 1:
        sentences = ["looks around", f"looks {first}/ADV and {second}/ADV", "looks to both sides",
                     f"looks to the {first}/NOUN and then to the {second}/NOUN",
                     f"{{subj}} turns {{poss}} head to the {first}/NOUN, then to the {second}/NOUN",
                     f"{{subj}} looks around, first to the {first}/NOUN and then to the {second}/NOUN",
                     f"glances {first}/ADV and then {second}/ADV", "looks around in both directions",
                     "looks from side/NOUN to side/NOUN", "looks over one shoulder and then the other",
                     "turns {poss} head to look both ways", "standing still, {subj} looks around"]
        phrases = ["looking around", f"a look to the {first}/NOUN and then to the {second}/NOUN",
                   f"looking {first}/ADV and {second}/ADV", "looking to both sides"]
        return Phrasings(sentences, phrases)

    def times():
        return count_times(count, r)

    sentences = [f"looks around {times()}", f"looks {first}/ADV and {second}/ADV {times()}",
                 f"looks to both sides {times()}", f"looks to the {first}/NOUN and to the {second}/NOUN {times()}",
                 f"turns {{poss}} head {first}/ADV and {second}/ADV {times()}",
                 f"{{subj}} looks around, {times()} to each side", f"glances {first}/ADV and {second}/ADV {times()}",
                 f"looks from side/NOUN to side/NOUN {times()}", f"looks over each shoulder {times()}",
                 f"turns {{poss}} head to look both ways {times()}"]
    phrases = [f"looking around {times()}", f"looking {first}/ADV and {second}/ADV {times()}",
               f"looking to both sides {times()}"]
    return Phrasings(sentences, phrases)


def phrasings(p: dict, r: np.random.Generator) -> Phrasings:
    """Candidate caption templates true of a look_around motion with params `p`. Sentences whose predicate ends
    in a comma clause start with {subj}, which keeps them out of compositions (they join bare predicates)."""
    direction, count, first, over = _read(p)
    if direction == "around":
        return _around(first, count, r)
    return _one_side(direction, over, r)


def gerunds(p: dict, r: np.random.Generator) -> list[str]:
    """Participle phrases of the look, for compositions ("looking to the left", "looking around twice")."""
    direction, count, first, over = _read(p)
    if direction != "around":
        side = direction
        out = [f"looking to the {side}/NOUN", f"turning {{poss}} head to the {side}/NOUN", f"looking {side}/ADV",
               f"glancing to the {side}/NOUN"]
        if over:
            out.append(f"glancing over {{poss}} {side}/ADJ shoulder")
        return out
    second = OTHER[first]
    if count == 1:
        return ["looking around", f"looking {first}/ADV and {second}/ADV",
                f"looking to the {first}/NOUN and then to the {second}/NOUN", "turning {poss} head to both sides"]
    times = count_times(count, r)
    return [f"looking around {times}", f"looking {first}/ADV and {second}/ADV {times}",
            f"turning {{poss}} head to both sides {times}"]
