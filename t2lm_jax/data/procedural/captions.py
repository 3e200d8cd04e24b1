"""Captions for procedural actions, with HumanML3D-style word/POS tokens.

`captions_for(sample, rng)` gives three differently phrased sentences per `ActionSample` that state
its parameters (FAMILIES.md): "a person slowly walks backward.", "someone waves with the left hand
twice.", "the man turns to the right by ninety degrees.". `chain_caption(samples, rng)` joins the
predicates of several actions ("..., then ..."). Tokens are lemma/coarse-POS as spaCy writes them in
HumanML3D's texts (`a/DET person/NOUN walk/VERB slowly/ADV backward/ADV`), punctuation dropped.

Templates are plain strings: words separated by spaces, optional trailing punctuation, `{subj}` and
`{poss}` placeholders, and a `/POS` suffix where a word's part of speech is not its lexicon default
("turns left/ADV" but "the left/ADJ hand", "to the left/NOUN"). Every word must be in `LEXICON` with
that POS allowed; anything else raises `CaptionError` (no silent tagging).
"""

from __future__ import annotations

import re
from typing import Callable, Iterable, Sequence

import numpy as np

from t2lm_jax.data.humanml3d import Caption
from t2lm_jax.errors import T2LMError

POS_TAGS = ("ADJ", "ADP", "ADV", "AUX", "CCONJ", "DET", "NOUN", "NUM", "PART", "PRON", "SCONJ", "VERB")


class CaptionError(T2LMError):
    """A template word that is not in the lexicon, a POS the lexicon does not allow, or bad params."""


# word -> lemma and allowed coarse POS tags (first = default). "=" means the lemma is the word itself.
_LEXICON_TABLE = """
a = DET
an a DET
the = DET
both = DET
each = DET
his = DET
her = DET
their = DET
one = NUM
two = NUM
three = NUM
four = NUM
five = NUM
six = NUM
seven = NUM
eight = NUM
nine = NUM
ten = NUM
eleven = NUM
twelve = NUM
thirteen = NUM
fourteen = NUM
fifteen = NUM
sixteen = NUM
seventeen = NUM
eighteen = NUM
nineteen = NUM
twenty = NUM
thirty = NUM
forty = NUM
fifty = NUM
sixty = NUM
seventy = NUM
eighty = NUM
ninety = NUM
hundred = NUM
45 = NUM
90 = NUM
135 = NUM
180 = NUM
270 = NUM
360 = NUM
person = NOUN
someone = PRON
man = NOUN
woman = NOUN
figure = NOUN
it = PRON
them = PRON
once = ADV
twice = ADV
time = NOUN
times time NOUN
degree = NOUN
degrees degree NOUN
and = CCONJ
or = CCONJ
then = ADV
first = ADV
finally = ADV
after = ADP
that = PRON
before = ADP
while = SCONJ
with = ADP
to = ADP,PART
in = ADP
on = ADP
of = ADP
at = ADP
by = ADP
from = ADP
for = ADP
over = ADP
above = ADP
around = ADV,ADP
toward = ADP
into = ADP
up = ADP,ADV
down = ADP,ADV
out = ADV
back = ADV,NOUN
away = ADV
again = ADV
forward = ADV,ADJ
forwards forward ADV
ahead = ADV
backward = ADV
backwards = ADV
sideways = ADV,ADJ
left = ADV,ADJ,NOUN
right = ADV,ADJ,NOUN
straight = ADV,ADJ
slowly = ADV
quickly = ADV
briskly = ADV
fast = ADV,ADJ
steadily = ADV
normally = ADV
slightly = ADV
deeply = ADV
lightly = ADV
high = ADV,ADJ
low = ADV,ADJ
little = ADJ
few = ADJ
halfway = ADV
almost = ADV
all = DET
way = NOUN
full = ADJ
whole = ADJ
quarter = NOUN
quarters quarter NOUN
half = NOUN,ADJ
sharply = ADV
gently = ADV
very = ADV
easy = ADJ
steady = ADJ
normal = ADJ
slow = ADJ
quick = ADJ
brisk = ADJ
small = ADJ
big = ADJ
deep = ADJ
shallow = ADJ
slight = ADJ
opposite = ADJ
alternating alternate VERB
other = ADJ
single = ADJ
same = ADJ
hand = NOUN
hands hand NOUN
arm = NOUN
arms arm NOUN
fist = NOUN
fists fist NOUN
leg = NOUN
legs leg NOUN
foot = NOUN
feet foot NOUN
toes toe NOUN
knees knee NOUN
head = NOUN
chest = NOUN
body = NOUN
waist = NOUN
side = NOUN
sides side NOUN
front = NOUN
place = NOUN
spot = NOUN
line = NOUN
circle = NOUN,VERB
circles circle VERB
direction = NOUN
chair = NOUN
seat = NOUN
position = NOUN
pace = NOUN
speed = NOUN
step = NOUN
steps step NOUN,VERB
turn = NOUN
jump = NOUN
jog = NOUN
overhead = ADV
jumps jump VERB,NOUN
hop = NOUN
hops hop VERB,NOUN
squat = NOUN
squats squat VERB,NOUN
clap = NOUN
claps clap VERB,NOUN
punch = NOUN
punches punch VERB,NOUN
kick = NOUN
kicks kick VERB,NOUN
bow = NOUN
bows bow VERB,NOUN
stretch = NOUN,VERB
wave = NOUN
waves wave VERB,NOUN
walks walk VERB
walking walk VERB
turns turn VERB
turning turn VERB
rotates rotate VERB
pivots pivot VERB
runs run VERB
running run VERB
jogs jog VERB
jogging jog VERB
sprints sprint VERB
dashes dash VERB
strolls stroll VERB
moves move VERB
backs back VERB
takes take VERB
makes make VERB
does do VERB
goes go VERB
throws throw VERB
leaps leap VERB
jumping jump VERB
hopping hop VERB
stepping step VERB
sidesteps sidestep VERB
shuffles shuffle VERB
raises raise VERB
raising raise VERB
lifts lift VERB
lowers lower VERB
lowering lower VERB
puts put VERB
holds hold VERB
held hold VERB
extended extend VERB
stretched stretch VERB
stretches stretch VERB
stretching stretch VERB
reaches reach VERB
reaching reach VERB
touches touch VERB
touch = VERB
bends bend VERB
bending bend VERB
leans lean VERB
leaning lean VERB
sits sit VERB
sitting sit VERB
seated = ADJ
stands stand VERB
standing stand VERB
gets get VERB
rises rise VERB
lowers lower VERB
crouches crouch VERB
keeping keep VERB
staying stay VERB
balances balance VERB
face = VERB
facing face VERB
hanging hang VERB
is be AUX
"""


def _parse_lexicon(table: str) -> dict[str, tuple[str, tuple[str, ...]]]:
    lexicon: dict[str, tuple[str, tuple[str, ...]]] = {}
    for line in table.strip().splitlines():
        word, lemma, tags = line.split()
        tags = tuple(tags.split(","))
        for tag in tags:
            if tag not in POS_TAGS:
                raise ValueError(f"lexicon: {word!r} has unknown POS {tag!r}")
        lexicon[word] = (word if lemma == "=" else lemma, tags)
    return lexicon


LEXICON: dict[str, tuple[str, tuple[str, ...]]] = _parse_lexicon(_LEXICON_TABLE)

_TRAILING_PUNCT = ",.;:"


def tag(text: str) -> Caption:
    """A Caption from a template text with all placeholders filled.

    Words are looked up in `LEXICON` (lower case); `word/POS` picks one of the word's allowed tags.
    Spaces are normalised and a final period added. Raises `CaptionError` for an unknown word or a
    POS the lexicon does not allow for it.
    """
    words, tokens = [], []
    for piece in text.split():
        core = piece.rstrip(_TRAILING_PUNCT)
        punct = piece[len(core):]
        word, sep, forced = core.partition("/")
        if not word:
            raise CaptionError(f"caption {text!r}: empty word in {piece!r}")
        key = word.lower()
        if key not in LEXICON:
            raise CaptionError(f"caption {text!r}: word {word!r} is not in the caption lexicon")
        lemma, allowed = LEXICON[key]
        pos = allowed[0]
        if sep:
            if forced not in allowed:
                raise CaptionError(f"caption {text!r}: {word!r} cannot be {forced!r} (allowed: {allowed})")
            pos = forced
        words.append(word + punct)
        tokens.append(f"{lemma}/{pos}")
    if not words:
        raise CaptionError("empty caption")
    sentence = " ".join(words).rstrip(_TRAILING_PUNCT) + "."
    return Caption(sentence, tuple(tokens))


# ----------------------------------------------------------------------------------------------------
# Shared phrases
# ----------------------------------------------------------------------------------------------------

# Subjects and the possessive that goes with each ("the" is always allowed).
SUBJECTS = {
    "a person": ("their", "the"),
    "someone": ("their", "the"),
    "the person": ("their", "the"),
    "a man": ("his", "the"),
    "the man": ("his", "the"),
    "a woman": ("her", "the"),
    "the woman": ("her", "the"),
    "a figure": ("the",),
}

_ONES = ("zero one two three four five six seven eight nine ten eleven twelve thirteen fourteen fifteen "
         "sixteen seventeen eighteen nineteen").split()
_TENS = "_ _ twenty thirty forty fifty sixty seventy eighty ninety".split()


def number_words(n: int) -> str:
    """0..999 in words, HumanML3D style without hyphens: 135 -> 'one hundred and thirty five'."""
    n = int(n)
    if not 0 <= n < 1000:
        raise CaptionError(f"number {n} out of range for words")
    if n < 20:
        return _ONES[n]
    if n < 100:
        tens, ones = divmod(n, 10)
        return _TENS[tens] + ("" if ones == 0 else " " + _ONES[ones])
    hundreds, rest = divmod(n, 100)
    return f"{_ONES[hundreds]} hundred" + ("" if rest == 0 else " and " + number_words(rest))


def count_times(n: int, r: np.random.Generator) -> str:
    """'once' / 'twice' or 'two times' / 'three times' ..."""
    n = int(n)
    if n == 1:
        return "once"
    if n == 2:
        return _pick(r, ["twice", "two times"])
    return f"{number_words(n)} times"


def count_noun(n: int, singular: str, plural: str, adjective: str = "") -> str:
    """'a small jump' / 'three small jumps' (adjective optional), tagged as ADJ + NOUN."""
    n = int(n)
    words = f"{adjective}/ADJ " if adjective else ""
    if n == 1:
        article = "an" if (adjective or singular)[0] in "aeiou" else "a"
        return f"{article} {words}{singular}/NOUN"
    return f"{number_words(n)} {words}{plural}/NOUN"


def _pick(r: np.random.Generator, options: Sequence[str]) -> str:
    return options[int(r.integers(len(options)))]


def _angle_words(deg: int, r: np.random.Generator) -> str:
    """'ninety degrees' or '90 degrees' (digits for the angles in the lexicon)."""
    deg = int(deg)
    if str(deg) in LEXICON and r.random() < 0.3:
        return f"{deg} degrees"
    return f"{number_words(deg)} degrees"


def turn_phrases(side: str, deg: int, r: np.random.Generator) -> list[str]:
    """Ways to finish 'turns ...' that name the side and the angle: 'to the left by ninety degrees'."""
    side = _side(side)
    angle = _angle_words(deg, r)
    phrases = [f"to the {side}/NOUN by {angle}", f"{angle} to the {side}/NOUN", f"{side}/ADV by {angle}"]
    named = {
        45: [f"slightly to the {side}/NOUN", f"a little to the {side}/NOUN", f"slightly {side}/ADV"],
        90: [f"{side}/ADV", f"to the {side}/NOUN", f"a quarter of the way around to the {side}/NOUN"],
        135: [f"sharply to the {side}/NOUN", f"sharply {side}/ADV"],
        180: [f"around to the {side}/NOUN", f"around, turning {side}/ADV", f"halfway around to the {side}/NOUN"],
        270: [f"three quarters of the way around to the {side}/NOUN"],
        360: [f"all the way around to the {side}/NOUN", f"a full circle to the {side}/NOUN",
              f"in a full circle to the {side}/NOUN"],
    }
    return named.get(int(deg), []) + phrases


def _side(side) -> str:
    if side not in ("left", "right"):
        raise CaptionError(f"side must be 'left' or 'right', got {side!r}")
    return side


def _choice(params: dict, key: str, allowed: Iterable):
    if key not in params:
        raise CaptionError(f"params lack {key!r} (have {sorted(params)})")
    value = params[key]
    allowed = tuple(allowed)
    if value not in allowed:
        raise CaptionError(f"params[{key!r}] = {value!r}, expected one of {allowed}")
    return value


def _count(params: dict, key: str, low: int, high: int) -> int:
    if key not in params:
        raise CaptionError(f"params lack {key!r} (have {sorted(params)})")
    value = params[key]
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not low <= value <= high:
        raise CaptionError(f"params[{key!r}] = {value!r}, expected an int in {low}..{high}")
    return int(value)


# ----------------------------------------------------------------------------------------------------
# Families: each returns candidate templates (predicates, or sentences containing {subj}).
# ----------------------------------------------------------------------------------------------------

_SPEED_PRE = {"slow": ["slowly"], "normal": ["", "steadily"], "fast": ["quickly", "briskly"]}
_SPEED_ADV = {"slow": ["slowly", "at a slow pace"], "normal": ["", "steadily", "at a normal pace", "at a steady pace"],
              "fast": ["quickly", "fast", "briskly", "at a fast/ADJ pace"]}
_SPEED_ADJ = {"slow": ["slow"], "normal": ["", "steady", "normal"], "fast": ["quick", "fast/ADJ", "brisk"]}
_DIRECTION = {"forward": ["forward", "ahead", "forwards"], "backward": ["backward", "backwards"]}


def _walk(p: dict, r) -> list[str]:
    direction = _choice(p, "direction", ("forward", "backward"))
    speed = _choice(p, "speed", ("slow", "normal", "fast"))
    path = _choice(p, "path", ("straight", "circle", "turn"))
    steps = _count(p, "steps", 0, 999)

    def adv():
        return _pick(r, _SPEED_ADV[speed])

    def pre():
        return _pick(r, _SPEED_PRE[speed])

    def adj():
        return _pick(r, _SPEED_ADJ[speed])

    def way():
        return _pick(r, _DIRECTION[direction])

    if path == "straight":
        out = [f"{pre()} walks {way()}", f"walks {way()} {adv()}", f"walks {way()} in a straight/ADJ line {adv()}"]
        if 2 <= steps <= 20:
            out.append(f"takes {number_words(steps)} {adj()} steps/NOUN {way()}")
        if direction == "backward":
            out.append(f"{pre()} backs up, walking {way()}")
        elif speed == "slow":
            out.append(f"strolls slowly {way()}")
        else:
            out.append(f"walks straight {way()} {adv()}")
        return out
    side = _side(p.get("turn_side"))
    deg = _count(p, "turn_deg", 0, 1080)
    back = f" {way()}" if direction == "backward" else ""
    if path == "circle":
        shape = "a full circle" if deg >= 340 else "a circle"
        return [
            f"walks{back} in {shape} to the {side}/NOUN {adv()}",
            f"{pre()} walks{back} around in {shape}, turning {side}/ADV",
            f"walks{back} {adv()} in {shape}, turning to the {side}/NOUN",
            f"circles to the {side}/NOUN while walking{back} {adv()}",
        ]
    turns = turn_phrases(side, deg, r)
    picks = [turns[i] for i in r.permutation(len(turns))]
    return [
        f"walks {way()} {adv()} and turns {picks[0]}",
        f"{pre()} walks {way()}, then turns {picks[1]}",
        f"walks {way()} {adv()} while turning {picks[2 % len(picks)]}",
        f"walks {way()} {adv()}, turning {picks[3 % len(picks)]}",
    ]


def _walk_sideways(p: dict, r) -> list[str]:
    side = _side(_choice(p, "side", ("left", "right")))
    speed = _choice(p, "speed", ("slow", "normal", "fast"))
    steps = _count(p, "steps", 0, 999)

    def adv():
        return _pick(r, _SPEED_ADV[speed])

    out = [f"walks sideways to the {side}/NOUN {adv()}", f"{_pick(r, _SPEED_PRE[speed])} moves sideways to the {side}/NOUN",
           f"walks to the {side}/NOUN {adv()}, stepping sideways", f"shuffles sideways toward the {side}/NOUN {adv()}"]
    if 2 <= steps <= 20:
        adj = _pick(r, _SPEED_ADJ[speed])
        out.append(f"takes {number_words(steps)} {adj} sideways/ADJ steps/NOUN to the {side}/NOUN")
    return out


_RUN_VERB = {"jog": ["jogs", "runs slowly", "jogs at an easy pace"], "run": ["runs", "runs steadily"],
             "sprint": ["sprints", "runs very fast", "dashes"]}


def _run(p: dict, r) -> list[str]:
    speed = _choice(p, "speed", ("jog", "run", "sprint"))
    path = _choice(p, "path", ("straight", "turn"))

    def verb():
        return _pick(r, _RUN_VERB[speed])

    if path == "straight":
        out = [f"{verb()} forward", f"{verb()} straight ahead", f"{verb()} forward in a straight/ADJ line"]
        out.append({"jog": "goes for a slow jog forward", "run": "runs forward at a steady pace",
                    "sprint": "sprints ahead at full speed"}[speed])
        return out
    side = _side(p.get("turn_side"))
    deg = _count(p, "turn_deg", 1, 1080)
    turns = turn_phrases(side, deg, r)
    picks = [turns[i] for i in r.permutation(len(turns))]
    gerund = {"jog": "jogging", "run": "running", "sprint": "running fast"}[speed]
    return [
        f"{verb()} forward and turns {picks[0]}",
        f"{verb()} forward, then turns {picks[1]}",
        f"turns {picks[2 % len(picks)]} while {gerund}",
    ]


def _jump(p: dict, r) -> list[str]:
    kind = _choice(p, "kind", ("in_place", "forward"))
    count = _count(p, "count", 1, 9)
    height = _choice(p, "height", ("low", "high"))
    h_adj = _pick(r, {"low": ["small", "low", "little"], "high": ["high", "big"]}[height])
    h_adv = _pick(r, {"low": ["lightly", "a little"], "high": ["high", "up high"]}[height])
    where = _pick(r, {"in_place": ["in place", "on the spot", "straight up"], "forward": ["forward", "ahead"]}[kind])
    times = count_times(count, r)
    out = [f"does {count_noun(count, 'jump', 'jumps', h_adj)} {where}", f"jumps {h_adv} {where} {times}"]
    if kind == "in_place":
        out.append(f"jumps up/ADV and down/ADV {times}, {'jumping high' if height == 'high' else 'staying low'}")
    else:
        out.append(f"leaps forward {times}, {'jumping high' if height == 'high' else 'staying low'}")
    out.append(f"makes {count_noun(count, 'jump', 'jumps', h_adj)} {where}")
    return out


def _turn(p: dict, r) -> list[str]:
    side = _side(_choice(p, "side", ("left", "right")))
    deg = int(_choice(p, "angle_deg", (45, 90, 135, 180, 270, 360)))
    turns = turn_phrases(side, deg, r)
    picks = [turns[i] for i in r.permutation(len(turns))]
    return [f"turns {picks[0]}", f"turns in place {picks[1]}", f"stands and turns {picks[2]}",
            f"turns on the spot {picks[3 % len(picks)]}", f"rotates {picks[4 % len(picks)]} while standing"]


def _side_step(p: dict, r) -> list[str]:
    side = _side(_choice(p, "side", ("left", "right")))
    steps = _count(p, "steps", 1, 9)
    times = count_times(steps, r)
    if steps == 1:
        return [f"takes a step to the {side}/NOUN", f"steps/VERB to the {side}/NOUN once", f"sidesteps once to the {side}/NOUN",
                f"takes a single step to the {side}/NOUN and stands"]
    return [f"takes {number_words(steps)} steps to the {side}/NOUN", f"steps/VERB to the {side}/NOUN {times}",
            f"sidesteps {times} to the {side}/NOUN", f"takes {number_words(steps)} side steps/NOUN to the {side}/NOUN"]


def _hop(p: dict, r) -> list[str]:
    foot = _side(_choice(p, "foot", ("left", "right")))
    count = _count(p, "count", 1, 20)
    direction = _choice(p, "direction", ("in_place", "forward"))
    where = _pick(r, {"in_place": ["in place", "on the spot"], "forward": ["forward", "ahead"]}[direction])
    times = count_times(count, r)
    limb = _pick(r, ["foot", "leg"])
    return [f"hops on the {foot}/ADJ {limb} {times} {where}", f"hops {where} on {{poss}} {foot}/ADJ foot {times}",
            f"balances on the {foot}/ADJ leg and hops {where} {times}",
            f"does {count_noun(count, 'hop', 'hops')} {where} on the {foot}/ADJ {limb}"]


def _squat(p: dict, r) -> list[str]:
    count = _count(p, "count", 1, 9)
    depth = _choice(p, "depth", ("shallow", "deep"))
    arms = _choice(p, "arms", ("forward", "down"))
    d_adv = _pick(r, {"shallow": ["slightly", "a little", "halfway"], "deep": ["deeply", "down low", "all the way down"]}[depth])
    d_adj = _pick(r, {"shallow": ["shallow", "half"], "deep": ["deep", "low"]}[depth])
    with_arms = _pick(r, {"forward": ["with {poss} arms stretched forward", "with the arms held out in front",
                                      "with {poss} arms extended forward"],
                          "down": ["with {poss} arms at {poss} sides", "with the arms hanging down",
                                   "keeping the arms down"]}[arms])
    times = count_times(count, r)
    return [f"squats {d_adv} {times} {with_arms}", f"does {count_noun(count, 'squat', 'squats', d_adj)} {with_arms}",
            f"bends the knees and squats {d_adv} {times}, {with_arms}",
            f"{with_arms}, {{subj}} squats {d_adv} {times}"]


def _sit(p: dict, r) -> list[str]:
    kind = _choice(p, "kind", ("sit_down", "stand_up", "sit_down_and_stand_up"))
    return {
        "sit_down": ["sits down", "sits down on a chair", "lowers {poss} body and sits down on a seat",
                     "bends the knees and sits down"],
        "stand_up": ["stands up from a chair", "stands up from a seated position", "gets up from sitting on a chair",
                     "rises from a chair and stands"],
        "sit_down_and_stand_up": ["sits down and stands back up", "sits down on a chair, then gets up again",
                                  "sits on a chair and then stands up", "lowers into a seat and rises again"],
    }[kind]


def _hands(side: str, r, hand: str = "hand", hands: str = "hands") -> str:
    if side == "both":
        return f"both {hands}"
    return f"{_pick(r, ['the', '{poss}'])} {side}/ADJ {hand}"


def _wave(p: dict, r) -> list[str]:
    hand = _choice(p, "hand", ("left", "right", "both"))
    count = _count(p, "count", 1, 20)
    times = count_times(count, r)
    h1, h2, h3 = _hands(hand, r), _hands(hand, r), _hands(hand, r, "arm", "arms")
    return [f"waves with {h1} {times}", f"waves {h2} {times}", f"raises {h3} and waves {times}",
            f"waves {times} with {_hands(hand, r)}"]


def _raise_arms(p: dict, r) -> list[str]:
    arms = _choice(p, "arms", ("left", "right", "both"))
    direction = _choice(p, "direction", ("up", "forward", "sideways"))
    count = _count(p, "count", 1, 9)
    it = "them" if arms == "both" else "it"
    sides = "sides" if arms == "both" else "side"
    where = lambda: _pick(r, {"up": ["up", "above {poss} head", "overhead", "up high"],  # noqa: E731
                              "forward": ["forward", "out in front", "to the front"],
                              "sideways": ["sideways", f"out to the {sides}", f"to the {sides}"]}[direction])
    times = "" if count == 1 else count_times(count, r)
    again = "once" if count == 1 else count_times(count, r)
    return [f"raises {_hands(arms, r, 'arm', 'arms')} {where()} {times}",
            f"lifts {_hands(arms, r, 'arm', 'arms')} {where()} {times}",
            f"raises {_hands(arms, r, 'arm', 'arms')} {where()} and lowers {it} {again}",
            f"puts {_hands(arms, r, 'arm', 'arms')} {where()} {times} and lowers {it} again"]


def _clap(p: dict, r) -> list[str]:
    count = _count(p, "count", 1, 20)
    position = _choice(p, "position", ("front", "overhead"))
    where = lambda: _pick(r, {"front": ["in front of {poss} chest", "in front of the body", "in front of {poss} body"],  # noqa: E731
                              "overhead": ["above {poss} head", "over the head", "overhead"]}[position])
    times = count_times(count, r)
    lead = {"front": "holds the hands in front and claps", "overhead": "raises the hands over the head and claps"}
    return [f"claps {times} {where()}", f"claps {{poss}} hands {where()} {times}",
            f"does {count_noun(count, 'clap', 'claps')} {where()}", f"{lead[position]} {times}"]


def _punch(p: dict, r) -> list[str]:
    hand = _choice(p, "hand", ("left", "right", "alternate"))
    count = _count(p, "count", 1, 20)
    times = count_times(count, r)
    punches = count_noun(count, "punch", "punches")
    if hand == "alternate":
        alt = lambda: _pick(r, ["alternating hands", "alternating left/ADJ and right/ADJ hands",  # noqa: E731
                                "alternating left/NOUN and right/NOUN", "each hand in turn"])
        return [f"punches forward {times} with {alt()}", f"throws {punches} with {alt()}",
                f"punches {times}, alternating left/NOUN and right/NOUN", f"throws {punches} forward, {alt()}"]
    fist = lambda: _hands(hand, r, _pick(r, ["hand", "fist", "arm"]))  # noqa: E731
    return [f"punches {times} with {fist()}", f"throws {punches} with {fist()}",
            f"punches forward with {fist()} {times}", f"throws {punches} forward with {fist()}"]


def _kick(p: dict, r) -> list[str]:
    leg = _side(_choice(p, "leg", ("left", "right")))
    count = _count(p, "count", 1, 9)
    height = _choice(p, "height", ("low", "high"))
    direction = _choice(p, "direction", ("forward", "side"))
    where = lambda: _pick(r, {"forward": ["forward", "to the front"],  # noqa: E731
                              "side": ["to the side", "sideways", "out to the side"]}[direction])
    h_adv = {"low": "low", "high": "high"}[height]
    h_adj = _pick(r, {"low": ["low", "small"], "high": ["high", "big"]}[height])
    times = count_times(count, r)
    limb = lambda: f"{_pick(r, ['the', '{poss}'])} {leg}/ADJ {_pick(r, ['leg', 'foot'])}"  # noqa: E731
    return [f"kicks {h_adv} {where()} with {limb()} {times}",
            f"does {count_noun(count, 'kick', 'kicks', h_adj)} {where()} with {limb()}",
            f"kicks {limb()} {h_adv} {where()} {times}",
            f"lifts {limb()} and kicks {h_adv} {where()} {times}"]


def _bow(p: dict, r) -> list[str]:
    depth = _choice(p, "depth", ("slight", "deep"))
    count = _count(p, "count", 1, 9)
    d_adv = _pick(r, {"slight": ["slightly", "a little"], "deep": ["deeply", "low"]}[depth])
    d_adj = _pick(r, {"slight": ["slight", "small"], "deep": ["deep", "low"]}[depth])
    times = count_times(count, r)
    return [f"bows {d_adv} {times}", f"takes {count_noun(count, 'bow', 'bows', d_adj)}",
            f"bends forward at the waist in {count_noun(count, 'bow', 'bows', d_adj)}",
            f"bows forward {d_adv} {times}"]


def _stretch(p: dict, r) -> list[str]:
    kind = _choice(p, "kind", ("arms_up", "side_bend", "toe_touch"))
    if kind == "arms_up":
        return ["stretches {poss} arms up over {poss} head", "reaches both arms up high and stretches",
                "raises both arms overhead in a stretch", "stretches by reaching both hands up above the head"]
    if kind == "toe_touch":
        return ["bends down and touches {poss} toes", "reaches down to/PART touch the toes",
                "stretches by bending forward to/PART touch {poss} toes", "bends over and reaches for the toes"]
    side = _side(p.get("side"))
    return [f"bends to the {side}/ADJ side to/PART stretch/VERB", f"leans to the {side}/NOUN in a side stretch",
            f"stretches by bending the body to the {side}/NOUN",
            f"does a side stretch to the {side}/NOUN", f"stretches, leaning to the {side}/NOUN"]


FAMILY_TEMPLATES: dict[str, Callable[[dict, np.random.Generator], list[str]]] = {
    "walk": _walk,
    "walk_sideways": _walk_sideways,
    "run": _run,
    "jump": _jump,
    "turn": _turn,
    "side_step": _side_step,
    "hop": _hop,
    "squat": _squat,
    "sit": _sit,
    "wave": _wave,
    "raise_arms": _raise_arms,
    "clap": _clap,
    "punch": _punch,
    "kick": _kick,
    "bow": _bow,
    "stretch": _stretch,
}

# Lemmas of which every caption of a family contains at least one.
FAMILY_KEYWORDS: dict[str, frozenset[str]] = {
    "walk": frozenset({"walk", "stroll", "step", "back", "circle"}),
    "walk_sideways": frozenset({"walk", "sideways", "shuffle", "step"}),
    "run": frozenset({"run", "jog", "sprint", "dash"}),
    "jump": frozenset({"jump", "leap"}),
    "turn": frozenset({"turn", "rotate"}),
    "side_step": frozenset({"step", "sidestep"}),
    "hop": frozenset({"hop"}),
    "squat": frozenset({"squat"}),
    "sit": frozenset({"sit", "stand", "seat", "chair"}),
    "wave": frozenset({"wave"}),
    "raise_arms": frozenset({"raise", "lift", "put"}),
    "clap": frozenset({"clap"}),
    "punch": frozenset({"punch"}),
    "kick": frozenset({"kick"}),
    "bow": frozenset({"bow"}),
    "stretch": frozenset({"stretch", "touch", "reach"}),
}


def _predicates(family: str, params: dict, rng: np.random.Generator) -> list[str]:
    if family not in FAMILY_TEMPLATES:
        raise CaptionError(f"no caption templates for action family {family!r} (known: {sorted(FAMILY_TEMPLATES)})")
    return FAMILY_TEMPLATES[family](dict(params), rng)


def _fill(template: str, subject: str, rng: np.random.Generator) -> str:
    possessive = _pick(rng, SUBJECTS[subject])
    if "{subj}" not in template:
        template = "{subj} " + template
    text = template.replace("{subj}", subject).replace("{poss}", possessive)
    return re.sub(r"\s+([,.;:])", r"\1", " ".join(text.split()))


def captions_for(sample, rng: np.random.Generator, count: int = 3) -> list[Caption]:
    """`count` (default 3) differently phrased captions of an `ActionSample`, each stating its params.

    Templates are chosen without repetition, each with its own random subject; raises
    `CaptionError` for an unknown family or a parameter value the templates do not know.
    """
    templates = _predicates(sample.family, sample.params, rng)
    if len(templates) < count:
        raise CaptionError(f"family {sample.family!r} has only {len(templates)} templates for {sample.params}")
    subjects = list(SUBJECTS)
    captions, seen = [], set()
    for index in rng.permutation(len(templates)):
        caption = tag(_fill(templates[index], _pick(rng, subjects), rng))
        if caption.caption in seen:
            continue
        seen.add(caption.caption)
        captions.append(caption)
        if len(captions) == count:
            return captions
    raise CaptionError(f"family {sample.family!r}: fewer than {count} distinct captions for {sample.params}")


_CHAIN_FORMS = {
    2: ["{0}, then {1}", "{0} and then {1}", "first {0}, then {1}", "{0}, and after that {1}"],
    3: ["{0}, then {1}, and then {2}", "first {0}, then {1}, and finally {2}", "{0}, {1}, and then {2}",
        "{0}, then {1}, and after that {2}"],
}


def chain_caption(samples: Sequence, rng: np.random.Generator, count: int = 3) -> list[Caption]:
    """`count` captions of a sequence of 2 or 3 actions in order: 'a person walks forward, then waves ...'."""
    if len(samples) not in _CHAIN_FORMS:
        raise CaptionError(f"chain_caption takes 2 or 3 actions, got {len(samples)}")
    forms = _CHAIN_FORMS[len(samples)]
    captions, seen = [], set()
    for attempt in range(20):
        parts = []
        for sample in samples:
            options = [t for t in _predicates(sample.family, sample.params, rng) if "{subj}" not in t]
            parts.append(options[int(rng.integers(len(options)))])
        form = forms[(attempt + int(rng.integers(len(forms)))) % len(forms)]
        subject = _pick(rng, list(SUBJECTS))
        caption = tag(_fill(form.format(*parts), subject, rng))
        if caption.caption not in seen:
            seen.add(caption.caption)
            captions.append(caption)
            if len(captions) == count:
                return captions
    raise CaptionError(f"fewer than {count} distinct chain captions for {[s.family for s in samples]}")


def template_texts() -> list[str]:
    """The literal text of every template and phrase table in this module (for the lexicon check)."""
    texts = []
    for table in (_SPEED_PRE, _SPEED_ADV, _SPEED_ADJ, _DIRECTION, _RUN_VERB):
        for options in table.values():
            texts.extend(options)
    texts.extend(_CHAIN_FORMS[2] + _CHAIN_FORMS[3])
    texts.extend(SUBJECTS)
    for possessives in SUBJECTS.values():
        texts.extend(possessives)
    return [t for t in texts if t]


def words_of(text: str) -> list[str]:
    """The lexicon keys a template text needs (placeholders and /POS marks removed)."""
    text = re.sub(r"\{[0-9a-z_]*\}", " ", text)
    words = []
    for piece in text.split():
        word = piece.rstrip(_TRAILING_PUNCT).partition("/")[0].lower()
        if word:
            words.append(word)
    return words


__all__ = [
    "FAMILY_KEYWORDS", "FAMILY_TEMPLATES", "LEXICON", "POS_TAGS", "SUBJECTS", "CaptionError", "captions_for",
    "chain_caption", "count_times", "number_words", "tag", "template_texts", "turn_phrases",
    "words_of",
]
