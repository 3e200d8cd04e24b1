"""throw: throwing a ball overarm or underarm with one hand (the generator and the phrasings of its captions).

The movement, for a right-handed throw (a left one is its mirror image), at 20 fps:

* overarm: a wind-up of 0.5-0.8 s takes the throwing arm back and up into the cocked position (upper arm
  out to the side at shoulder height and a little behind it, elbow bent 85-100 deg, forearm turned back
  behind the head: the wrist 0.25-0.35 m behind the shoulder) while the trunk turns 25-35 deg away from the
  throw and leans a little back; the other arm points forward at the target, elbow half bent. After a brief
  hold (0.05-0.15 s) the trunk turns forward (leading the arm by two frames) and the arm whips through: the
  hand passes over the shoulder and releases 0.15 s later ahead of it, 0.2-0.3 m above the shoulder (head
  height), the elbow 20-30 deg short of straight, the wrist at 7-10.5 m/s; the follow-through (0.3 s) carries
  the hand down and across the body to the opposite hip, the elbow bending again, while the trunk turns 30-40
  deg toward the throw and bends 8-13 deg forward (a standing throw: no step, so little bend); the other arm
  pulls in to the chest. Then the arm drops back relaxed (0.6-0.9 s) and the body stands still.
* underarm (a toss, a bowling swing): the straight arm swings back behind the hip (shoulder extension 40-55
  deg, 0.4-0.6 s) with the trunk turning 8-15 deg away and bending forward, then swings forward past the hip
  and releases in front at hip to chest height (0.15-0.35 m below the shoulder, wrist at 4-7 m/s), following
  through up to about shoulder height as the elbow bends; the other arm hangs a little forward and out.

The feet stay planted and the legs at rest (in compositions the legs belong to the lower-body action); the
trunk turns, bends and tilts, and the head turns back against the trunk to keep looking at the target. The
whip is one stroke through three poses (cocked, release, end of follow-through): per joint angle a monotone
cubic curve, so that the angles still moving at the release (the elbow extending, the arm turning in) keep
their speed through it and nothing overshoots.
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.corpus.body import ActionSample, Body, PoseTrack
from t2lm_jax.corpus.phrasing import Phrasings, checked_side, choice, count_param, count_times, limb, pick, with_limb
from t2lm_jax.corpus.poses import (
    DEG, OTHER, SIGN, apply_arm, checked_length, fit_length, frames, keys, monotone_curve, rest_arm,
)

FAMILY = "throw"
HANDS = ("left", "right")
STYLES = ("overarm", "underarm")
MAX_COUNT = 2
# Lemmas of which every caption of the family contains at least one.
KEYWORDS = frozenset({"throw", "toss", "pitch", "hurl", "lob", "fling"})
LEXICON = """
ball = NOUN
balls ball NOUN
object = NOUN
something = PRON
shoulder = NOUN
toss = VERB,NOUN
tosses toss VERB,NOUN
tossing toss VERB
pitch = VERB,NOUN
pitches pitch VERB,NOUN
pitching pitch VERB
hurl = VERB
hurls hurl VERB
hurling hurl VERB
lob = VERB
lobs lob VERB
lobbing lob VERB
fling = VERB
flings fling VERB
flinging fling VERB
overarm = ADV,ADJ
underarm = ADV,ADJ
overhand = ADV,ADJ
underhand = ADV,ADJ
behind = ADP,ADV
across = ADP
target = NOUN
"""

# When the ball leaves the hand, as a share of the whip (cocked -> end of follow-through).
RELEASE_AT = {"overarm": 0.3, "underarm": 0.45}
DROP_AT = 0.4  # share of the recovery where the relaxed arm is halfway down


def _through(times, poses) -> tuple[np.ndarray, np.ndarray]:
    """A stroke through poses [K, D] at frames `times` [K] (increasing), per coordinate a monotone cubic curve
    (`poses.monotone_curve`: nothing overshoots, and the coordinates still moving at an inner pose keep their
    speed through it). Returns (the frames inside the stroke [N], their poses [N, D])."""
    inside = np.arange(int(np.ceil(times[0])), int(np.floor(times[-1])) + 1)
    return inside, monotone_curve(times, poses)(inside)


def _arm_poses(rng: np.random.Generator, style: str) -> dict:
    """The throwing arm's key poses (shoulder flex, abduct, outward twist, elbow; radians) and the trunk
    posture at each (twist to the thrower's left, forward bend, bend to the left; degrees for a right hand,
    the twist and the side bend flip for a left hand): wind-up ("cocked"), release, end of follow-through.

    Overarm: at the release the upper arm is raised above shoulder height (abduction 125-135 deg, brought
    forward 35-45 deg), the forearm forward and up, the elbow 20-30 deg short of straight: the wrist 0.2-0.3 m
    above the shoulder and ~0.45 m ahead of it; the follow-through ends with the arm turned in and down across
    the body, the elbow bent 45-55 deg, the hand in front of the opposite hip. Underarm: the arm swings in the
    sagittal plane from 40-55 deg behind the body to 50-65 deg in front (release, the hand at hip to chest
    height) and up to 90-110 deg with the elbow bending to 45-60 deg."""
    if style == "overarm":
        trunk = {"back": (-rng.uniform(25, 35), -rng.uniform(3, 8), -rng.uniform(3, 7)),
                 "release": (rng.uniform(15, 22), rng.uniform(8, 14), rng.uniform(10, 15)),
                 "follow": (rng.uniform(30, 40), rng.uniform(8, 13), rng.uniform(6, 12))}
        cocked = [rng.uniform(-30, -18), rng.uniform(88, 100), rng.uniform(100, 120), rng.uniform(85, 100)]
        release = [rng.uniform(35, 45), rng.uniform(125, 135), rng.uniform(50, 65), rng.uniform(20, 30)]
        follow = [rng.uniform(28, 40), rng.uniform(-15, 0), rng.uniform(-55, -40), rng.uniform(45, 55)]
    else:
        trunk = {"back": (-rng.uniform(8, 15), rng.uniform(8, 14), 0.0),
                 "release": (rng.uniform(4, 8), rng.uniform(5, 10), 0.0),
                 "follow": (rng.uniform(8, 14), rng.uniform(0, 4), 0.0)}
        cocked = [rng.uniform(-55, -40), rng.uniform(6, 12), rng.uniform(0, 10), rng.uniform(10, 25)]
        release = [rng.uniform(50, 65), rng.uniform(6, 10), rng.uniform(0, 5), rng.uniform(10, 20)]
        follow = [rng.uniform(90, 110), rng.uniform(8, 14), 0.0, rng.uniform(45, 60)]
    return {"cocked": np.array(cocked) * DEG, "release": np.array(release) * DEG, "follow": np.array(follow) * DEG,
            "trunk": {k: np.array(v) * DEG for k, v in trunk.items()}}


def generate(rng: np.random.Generator, body: Body) -> ActionSample:
    """Throwing a ball overarm (over the shoulder) or underarm (a toss) with one hand, feet planted.

    params: hand {"left","right"} (the throwing hand), style {"overarm","underarm"}, count int 1..2 (throws).
    Extra: _release (frames where each throw releases the ball).
    """
    hand = str(rng.choice(HANDS))
    style = str(rng.choice(STYLES))
    count = int(rng.integers(1, MAX_COUNT + 1))
    other = OTHER[hand]
    overarm = style == "overarm"
    poses = _arm_poses(rng, style)
    d = {"start": frames(rng, 0.3, 0.6)}
    for i in range(count):
        d[f"windup{i}"] = frames(rng, 0.5, 0.8) if overarm else frames(rng, 0.4, 0.6)
        d[f"cock{i}"] = frames(rng, 0.05, 0.15) if overarm else frames(rng, 0.0, 0.1)
        d[f"whip{i}"] = frames(rng, 0.45, 0.6) if overarm else frames(rng, 0.5, 0.65)
        d[f"settle{i}"] = frames(rng, 0.1, 0.3) if overarm else frames(rng, 0.05, 0.2)
        d[f"recover{i}"] = frames(rng, 0.6, 0.9)
        d[f"pause{i}"] = frames(rng, 0.2, 0.5) if i < count - 1 else 0
    d["end"] = frames(rng, 0.3, 0.6)
    d = fit_length(d, fixed=("start", "end"))
    num_frames = checked_length(sum(d.values()))

    rest = rest_arm(rng)
    other_rest = rest_arm(rng)
    # The arm drops back relaxed, the elbow bending on the way down.
    drop = poses["follow"] * np.array([DROP_AT, 0.5, 0.5, 0.0]) + np.array([0, 0, 0, rng.uniform(45, 60) * DEG])
    if overarm:  # the other arm points at the target, then pulls in to the chest
        aim = np.array([rng.uniform(70, 90), rng.uniform(15, 30), 0.0, rng.uniform(45, 65)]) * DEG
        tuck = np.array([rng.uniform(20, 35), rng.uniform(15, 25), -rng.uniform(10, 30), rng.uniform(90, 110)]) * DEG
    else:  # a little forward and out for balance
        aim = np.array([rng.uniform(25, 40), rng.uniform(15, 25), 0.0, rng.uniform(30, 45)]) * DEG
        tuck = np.array([rng.uniform(5, 15), rng.uniform(12, 20), 0.0, rng.uniform(25, 40)]) * DEG
    # A left-handed throw turns and tilts the trunk the other way.
    mirror = np.array([-SIGN[hand], 1.0, -SIGN[hand]])
    trunk = {k: v * mirror for k, v in poses["trunk"].items()}
    upright = np.zeros(3)
    arm_keys, other_keys, trunk_keys = [(0, rest)], [(0, other_rest)], [(0, upright)]
    whips, releases = [], []
    cursor = d["start"]
    for i in range(count):
        a = cursor
        cocked_at = a + d[f"windup{i}"]
        whip_start = cocked_at + d[f"cock{i}"]
        whip_end = whip_start + d[f"whip{i}"]
        settled = whip_end + d[f"settle{i}"]
        recovered = settled + d[f"recover{i}"]
        arm_keys += [(a, rest), (cocked_at, poses["cocked"]), (whip_start, poses["cocked"]),
                     (whip_end, poses["follow"]), (settled, poses["follow"]),
                     (settled + DROP_AT * d[f"recover{i}"], drop), (recovered, rest)]
        other_keys += [(a, other_rest), (cocked_at, aim), (whip_start, aim), (whip_end, tuck), (settled, tuck),
                       (recovered, other_rest)]
        # The trunk leads the arm: it starts turning forward two frames before the arm whips through.
        lead = min(2, d[f"cock{i}"] + 1)
        trunk_keys += [(a, upright), (cocked_at, trunk["back"]), (whip_start - lead, trunk["back"]),
                       (whip_start + 0.45 * d[f"whip{i}"], trunk["release"]), (whip_end, trunk["follow"]),
                       (settled, trunk["follow"]), (recovered, upright)]
        whips.append((whip_start, whip_start + RELEASE_AT[style] * d[f"whip{i}"], whip_end))
        cursor = recovered + d[f"pause{i}"]

    # Wind-up, settling and recovery through keys; each whip one stroke through the release.
    pose = keys(num_frames, arm_keys)
    for whip_start, release, whip_end in whips:
        inside, stroke = _through([whip_start, release, whip_end],
                                  [poses["cocked"], poses["release"], poses["follow"]])
        pose[inside] = stroke
        releases.append(int(round(release)))
    other_pose = keys(num_frames, other_keys)
    spine = keys(num_frames, trunk_keys)

    track = PoseTrack.standing(num_frames)
    apply_arm(track, hand, pose)
    apply_arm(track, other, other_pose)
    track.spine_twist(spine[:, 0])
    track.spine_flex(spine[:, 1])
    track.spine_side(spine[:, 2])
    # Eyes on the target: the head turns back against most of the trunk's turn and bend.
    track.neck_twist(-0.7 * spine[:, 0])
    track.neck_flex(-0.5 * spine[:, 1])
    params = {"hand": hand, "style": style, "count": count, "_release": releases}
    return ActionSample(FAMILY, params, track)


# --- captions --------------------------------------------------------------------------------------

STYLE_ADV = {"overarm": ["overarm", "overhand", "overhand", "overarm"],
             "underarm": ["underarm", "underhand", "underhand"]}
STYLE_ADJ = {"overarm": ["overarm/ADJ", "overhand/ADJ"], "underarm": ["underarm/ADJ", "underhand/ADJ"]}
# How the arm goes back before the throw (predicates of the thrower, "{arm}" the throwing arm).
WIND_UP = {"overarm": ["draws {arm} back behind {poss} head", "brings {arm} back over {poss} shoulder",
                       "winds up with {arm} behind {poss} head", "cocks {arm} back behind the head"],
           "underarm": ["brings {arm} back", "brings {arm} back behind {poss} hip", "draws {arm} down and back"]}
LEXICON += """wind = VERB
winds wind VERB
cock = VERB
cocks cock VERB
draw = VERB
draws draw VERB
hard = ADV,ADJ
"""
# The gerund of each verb of a throw by style ("throwing", "tossing", ...).
GERUNDS = {"overarm": ["throwing", "throwing", "pitching", "hurling"], "underarm": ["throwing", "tossing", "lobbing"]}


def _balls(count: int, r: np.random.Generator) -> str:
    """What is thrown: 'a ball' / 'something' / 'an object' for one throw, 'two balls' for two."""
    if count == 1:
        return pick(r, ["a ball", "a ball", "a ball", "something", "an object"])
    return pick(r, ["two balls", "two balls", "2 balls"])


def phrasings(p: dict, r: np.random.Generator) -> Phrasings:
    hand = checked_side(choice(p, "hand", HANDS))
    style = choice(p, "style", STYLES)
    count = count_param(p, "count", 1, MAX_COUNT)

    def adv():
        return pick(r, STYLE_ADV[style])

    def adj():
        return pick(r, STYLE_ADJ[style])

    def with_hand():
        return with_limb(hand, r, pick(r, ["hand", "hand", "arm"]), "")

    def arm():
        return limb(hand, r, "arm", "")

    def balls():
        return _balls(count, r)

    def one():  # "a ball twice" or "two balls"
        if count == 1:
            return balls()
        return pick(r, [f"a ball {count_times(count, r)}", "two balls"])

    def tosses():  # noun phrases: "an overhand pitch", "two underhand tosses"
        noun = pick(r, ["pitch", "toss"] if style == "overarm" else ["toss", "toss", "pitch"])
        plural = {"pitch": "pitches/NOUN", "toss": "tosses/NOUN"}[noun]
        adjective = adj()
        if count == 1:
            return f"{'an' if adjective[0] in 'ou' else 'a'} {adjective} {noun}/NOUN"
        return f"two {adjective} {plural}"

    wind = pick(r, WIND_UP[style]).format(arm=arm(), poss="{poss}")
    sentences = [f"throws {one()} {adv()} {with_hand()}", f"throws {one()} {with_hand()}, {adv()}",
                 f"{with_hand()}, {{subj}} throws {one()} {adv()}", f"throws {one()} forward {adv()} {with_hand()}",
                 f"pitches {one()} {adv()} {with_hand()}", f"{wind} and throws {one()} forward",
                 f"throws {one()} {adv()} toward a target {with_hand()}", f"makes {tosses()} {with_hand()}"]
    if style == "overarm":
        sentences += [f"hurls {one()} forward {with_hand()}", f"throws {one()} hard {with_hand()}",
                      f"flings {one()} forward overhand {with_hand()}"]
        phrases = [f"throwing {one()} overarm {with_hand()}", f"{tosses()} {with_hand()}",
                   f"{tosses()} {with_hand()} at a target"]
    else:
        sentences += [f"tosses {one()} {adv()} {with_hand()}", f"lobs {one()} forward {adv()} {with_hand()}",
                      f"gently tosses {one()} forward {with_hand()}"]
        phrases = [f"tossing {one()} {adv()} {with_hand()}", f"{tosses()} {with_hand()}"]
    phrases.append(f"{pick(r, GERUNDS[style])} {one()} {adv()} {with_hand()}")
    return Phrasings(sentences, phrases)


def gerunds(p: dict, r: np.random.Generator) -> list[str]:
    """Participle phrases for compositions: "throwing a ball overarm with {poss} right hand"."""
    hand = checked_side(choice(p, "hand", HANDS))
    style = choice(p, "style", STYLES)
    count = count_param(p, "count", 1, MAX_COUNT)
    what = _balls(count, r) if count == 1 else pick(r, ["two balls", f"a ball {count_times(count, r)}"])
    adverb = pick(r, STYLE_ADV[style])
    return [f"{verb} {what} {adverb} {with_limb(hand, r, pick(r, ['hand', 'arm']), '')}" for verb in GERUNDS[style]]


def parts(params: dict) -> frozenset:
    """Both arms: the throwing arm, and the other arm that aims and pulls in (overarm) or balances."""
    return frozenset({"left_arm", "right_arm"})
