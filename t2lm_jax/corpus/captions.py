"""Captions for procedural actions, with HumanML3D-style word/POS tokens.

`captions_for(sample, rng)` gives six differently phrased captions per `ActionSample`, each true to its
parameters (FAMILIES.md): side, count, direction, angle, depth, speed. They come in fixed proportions of
forms (`CAPTION_FORMS`), so that a model trained on them meets the ways people write a request:

* third person with a noun subject, as most of HumanML3D: "a person slowly walks backward.",
  "with the left hand, someone waves twice.", "the man turns to the right by ninety degrees.";
* a pronoun subject: "he pivots a quarter of the way around to the left.", "they wave their right hand twice."
  (plural verb forms for "they");
* the imperative, with "your": "wave your right hand twice.", "turn left ninety degrees.";
* a long sentence in a frame that is true of every clip of the family (clips start and end calm):
  "from a standing position, a woman jumps high forward twice, and then stands still.";
* a short noun or gerund phrase: "a quarter turn to the right.", "two high jumps forward.", "a deep squat.".

Within a form, templates vary the words (stroll / walk / march by speed, pivot / rotate / spin by angle,
"a quarter turn" for 90 degrees, "clockwise" for a right turn, ...) and the word order (adverbials
before or after the verb). `chain_caption(samples, rng)` joins the predicates (or phrases) of several
actions ("..., then ..."). Tokens are lemma/coarse-POS as HumanML3D's script writes them with spaCy
(`a/DET person/NOUN walk/VERB slowly/ADV backward/ADV`: the lemma for nouns and verbs, the word itself
otherwise; "his/DET"), punctuation dropped.

Templates are plain strings: words separated by spaces, optional trailing punctuation, `{subj}`,
`{poss}` and `{own}` placeholders (the subject, prepended when absent, and its possessive), and a
`/POS` suffix where a word's part of speech is not its lexicon default ("turns left/ADV" but "the
left/ADJ hand", "to the left/NOUN"). Finite verbs are written in the third person singular ("walks"); `render` turns every
such verb (a word tagged VERB that is the -s form of its lemma, `THIRD_PERSON`) into its base form for
"they" and the imperative. Every word must be in `LEXICON` with that POS allowed; anything else raises
`CaptionError` (no silent tagging). Side words are the ones `Caption.mirrored` swaps (left/right,
leftward/rightward, clockwise/counterclockwise), so a mirrored motion's captions stay true.
"""

from __future__ import annotations

import re
from typing import Callable, Iterable, NamedTuple, Sequence

import numpy as np

from t2lm_jax.data.humanml3d import Caption
from t2lm_jax.errors import T2LMError

POS_TAGS = ("ADJ", "ADP", "ADV", "AUX", "CCONJ", "DET", "INTJ", "NOUN", "NUM", "PART", "PRON", "SCONJ", "VERB")


class CaptionError(T2LMError):
    """A template word that is not in the lexicon, a POS the lexicon does not allow, or bad params."""


# word -> lemma and allowed coarse POS tags (first = default). "=" means the lemma is the word itself.
# HumanML3D's script keeps the lemma only for nouns and verbs (and never for "left"): "forwards/ADV".
_LEXICON_TABLE = """
a = DET
an = DET
the = DET
both = DET
each = DET
all = DET
his = DET
its = DET
her = DET
their = DET
your = DET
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
2 = NUM
3 = NUM
4 = NUM
5 = NUM
6 = NUM
7 = NUM
8 = NUM
9 = NUM
10 = NUM
11 = NUM
12 = NUM
13 = NUM
14 = NUM
45 = NUM
90 = NUM
135 = NUM
180 = NUM
270 = NUM
360 = NUM
person = NOUN
someone = PRON
somebody = PRON
man = NOUN
woman = NOUN
human = NOUN
figure = NOUN
he = PRON
she = PRON
they = PRON
it = PRON
them = PRON
once = ADV
twice = ADV
time = NOUN
times time NOUN
couple = NOUN
several = ADJ
few = ADJ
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
without = ADP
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
towards = ADP
into = ADP
up = ADP,ADV
down = ADP,ADV
out = ADV
back = ADV,NOUN,VERB
away = ADV
again = ADV
only = ADV
there = ADV
together = ADV
still = ADV
forth = ADV
forward = ADV,ADJ
forwards = ADV
ahead = ADV
backward = ADV,ADJ
backwards = ADV
sideways = ADV,ADJ
laterally = ADV
upward = ADV
left = ADV,ADJ,NOUN
right = ADV,ADJ,NOUN
leftward = ADV
rightward = ADV
clockwise = ADV,ADJ
counterclockwise = ADV,ADJ
straight = ADV,ADJ
slowly = ADV
quickly = ADV
briskly = ADV
fast = ADV,ADJ
steadily = ADV
continuously = ADV
continuous = ADJ
movement = NOUN
normally = ADV
slightly = ADV
deeply = ADV
lightly = ADV
gently = ADV
sharply = ADV
very = ADV
halfway = ADV
almost = ADV
high = ADV,ADJ
low = ADV,ADJ
overhead = ADV,ADJ
little = ADJ
way = NOUN
full = ADJ
whole = ADJ
complete = ADJ
quarter = NOUN
quarters quarter NOUN
half = NOUN,ADJ
easy = ADJ
light = ADJ
steady = ADJ
separate = ADJ
normal = ADJ
regular = ADJ
moderate = ADJ
slow = ADJ
leisurely = ADJ
quick = ADJ
brisk = ADJ
top = ADJ
small = ADJ
big = ADJ
deep = ADJ
shallow = ADJ
slight = ADJ
sharp = ADJ
opposite = ADJ
other = ADJ
single = ADJ
same = ADJ
hello = INTJ
goodbye = INTJ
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
toe = NOUN
toes toe NOUN
knee = NOUN
knees knee NOUN
head = NOUN
chest = NOUN
body = NOUN
waist = NOUN
hip = NOUN
hips hip NOUN
side = NOUN
sides side NOUN
front = NOUN
place = NOUN
spot = NOUN
line = NOUN
air = NOUN
circle = NOUN,VERB
circles circle VERB
direction = NOUN
chair = NOUN
seat = NOUN
position = NOUN
guard = NOUN
standstill = NOUN
moment = NOUN
pace = NOUN
speed = NOUN
height = NOUN
rotation = NOUN
stroll = NOUN,VERB
strolls stroll VERB
strolling stroll VERB
amble = VERB
ambles amble VERB
march = VERB,NOUN
marches march VERB
marching march VERB
stride = VERB
strides stride VERB,NOUN
hurry = VERB
hurries hurry VERB
walk = NOUN,VERB
walks walk VERB
walking walk VERB
step = NOUN,VERB
steps step NOUN,VERB
stepping step VERB
sidestep = NOUN,VERB
sidesteps sidestep VERB,NOUN
sidestepping sidestep VERB
shuffle = VERB
shuffles shuffle VERB
shuffling shuffle VERB
move = VERB
moves move VERB
moving move VERB
backs back VERB
run = VERB,NOUN
runs run VERB
running run VERB
jog = NOUN,VERB
jogs jog VERB
jogging jog VERB
trot = VERB
trots trot VERB
sprint = NOUN,VERB
sprints sprint VERB
sprinting sprint VERB
dash = NOUN,VERB
dashes dash VERB
race = VERB
races race VERB
racing race VERB
pick = VERB
picks pick VERB
break = VERB
breaks break VERB
jump = NOUN,VERB
jumps jump VERB,NOUN
jumping jump VERB
leap = NOUN,VERB
leaps leap VERB,NOUN
leaping leap VERB
bound = VERB
bounds bound VERB
spring = VERB
springs spring VERB
hop = NOUN,VERB
hops hop VERB,NOUN
hopping hop VERB
bounce = VERB
bounces bounce VERB
bouncing bounce VERB
balance = VERB
balances balance VERB
turn = NOUN,VERB
turns turn VERB
turning turn VERB
rotate = VERB
rotates rotate VERB
rotating rotate VERB
pivot = VERB
pivots pivot VERB
pivoting pivot VERB
spin = NOUN,VERB
spins spin VERB
spinning spin VERB
face = VERB
faces face VERB
facing face VERB
squat = NOUN,VERB
squats squat VERB,NOUN
squatting squat VERB
crouch = VERB
crouches crouch VERB
bend = VERB,NOUN
bends bend VERB,NOUN
bending bend VERB
sit = VERB
sits sit VERB
sitting sit VERB
seated = ADJ
start = VERB
starting start VERB
stand = VERB
stands stand VERB
standing stand VERB
get = VERB
gets get VERB
getting get VERB
rise = VERB
rises rise VERB
rising rise VERB
take = VERB
takes take VERB
taking take VERB
make = VERB
makes make VERB
making make VERB
do = VERB
does do VERB
go = VERB
goes go VERB
perform = VERB
performs perform VERB
give = VERB
gives give VERB
bring = VERB
brings bring VERB
bringing bring VERB
use = VERB
uses use VERB
using use VERB
keep = VERB
keeps keep VERB
keeping keep VERB
aim = VERB
aiming aim VERB
stay = VERB
stays stay VERB
staying stay VERB
remain = VERB
remains remain VERB
stop = VERB
stops stop VERB
stopping stop VERB
pause = VERB,NOUN
pauses pause VERB,NOUN
pausing pause VERB
come = VERB
comes come VERB
coming come VERB
wave = NOUN,VERB
waves wave VERB,NOUN
waving wave VERB
greet = VERB
greets greet VERB
raise = VERB
raises raise VERB
raising raise VERB
raised raise VERB
lift = VERB
lifts lift VERB
lifting lift VERB
lower = VERB
lowers lower VERB
lowering lower VERB
put = VERB
puts put VERB
hold = VERB
holds hold VERB
holding hold VERB
held hold VERB
extend = VERB
extends extend VERB
extended extend VERB
reach = VERB
reaches reach VERB
reaching reach VERB
stretch = NOUN,VERB
stretches stretch VERB
stretching stretch VERB
stretched stretch VERB
clap = NOUN,VERB
claps clap VERB,NOUN
clapping clap VERB
applaud = VERB
applauds applaud VERB
punch = NOUN,VERB
punches punch VERB,NOUN
punching punch VERB
jab = VERB
jabs jab VERB,NOUN
strike = VERB
box = VERB
hit = VERB
hits hit VERB
boxes box VERB
strikes strike VERB
throw = VERB
throws throw VERB
throwing throw VERB
alternating alternate VERB
kick = NOUN,VERB
kicks kick VERB,NOUN
kicking kick VERB
bow = NOUN,VERB
bows bow VERB,NOUN
bowing bow VERB
touch = VERB,NOUN
touches touch VERB
touching touch VERB
lean = VERB
leans lean VERB
leaning lean VERB
hanging hang VERB
be = AUX
is be AUX
are be AUX
"""


def _parse_lexicon(table: str) -> dict[str, tuple[str, tuple[str, ...]]]:
    lexicon: dict[str, tuple[str, tuple[str, ...]]] = {}
    for line in table.strip().splitlines():
        word, lemma, tags = line.split()
        tags = tuple(tags.split(","))
        for tag_ in tags:
            if tag_ not in POS_TAGS:
                raise ValueError(f"lexicon: {word!r} has unknown POS {tag_!r}")
        if word in lexicon:
            raise ValueError(f"lexicon: {word!r} is listed twice")
        lexicon[word] = (word if lemma == "=" else lemma, tags)
    return lexicon


LEXICON: dict[str, tuple[str, tuple[str, ...]]] = _parse_lexicon(_LEXICON_TABLE)


def _is_third_person(word: str, lemma: str) -> bool:
    forms = {lemma + "s", lemma + "es"} | ({lemma[:-1] + "ies"} if lemma.endswith("y") else set())
    return word != lemma and word in forms


# Third-person singular verb forms and their base forms ("walks" -> "walk", "does" -> "do").
THIRD_PERSON: dict[str, str] = {word: lemma for word, (lemma, tags) in LEXICON.items()
                                if "VERB" in tags and _is_third_person(word, lemma)}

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
# Subjects, forms and rendering
# ----------------------------------------------------------------------------------------------------

# Noun subjects and the possessives that go with each ("the" is always allowed).
SUBJECTS = {
    "a person": ("their", "the"),
    "someone": ("their", "the"),
    "somebody": ("their", "the"),
    "the person": ("their", "the"),
    "a man": ("his", "the"),
    "the man": ("his", "the"),
    "a woman": ("her", "the"),
    "the woman": ("her", "the"),
    "a human": ("their", "the"),
    "a figure": ("the",),
}
# Pronoun subjects (drawn 2 : 2 : 1) and their possessives; "they" takes plural verb forms.
PRONOUNS = {"he": ("his", "the"), "she": ("her", "the"), "they": ("their", "the")}
_PRONOUN_DRAW = ("he", "he", "she", "she", "they")
PLURAL_SUBJECTS = frozenset({"they"})
IMPERATIVE_POSSESSIVES = ("your", "the")

FORMS = ("subject", "pronoun", "imperative", "phrase")
# The form of caption k of a motion is CAPTION_FORMS[k % 6]: two in six have a noun subject, one in six
# a pronoun, one is an imperative, one a short phrase, and one ("long") is a sentence in a frame (its
# subject drawn as `_LONG_FORM_DRAW`: a noun 3/5, a pronoun 1/5, none 1/5). Third person stays the
# majority (about 63%), as in HumanML3D.
CAPTION_FORMS = ("subject", "subject", "imperative", "pronoun", "long", "phrase")
_LONG_FORM_DRAW = ("subject", "subject", "subject", "pronoun", "imperative")
CAPTIONS_PER_MOTION = 6
# Guo et al.'s text encoder reads at most 20 tokens: single-action captions stay within that.
MAX_CAPTION_WORDS = 20


def _normalise(text: str) -> str:
    return re.sub(r"\s+([,.;:])", r"\1", " ".join(text.split())).lstrip(_TRAILING_PUNCT + " ")


def _base_verbs(text: str, imperative: bool) -> str:
    """Every finite third-person verb of `text` in its base form ("walks" -> "walk/VERB")."""
    pieces = []
    for piece in text.split():
        core = piece.rstrip(_TRAILING_PUNCT)
        punct = piece[len(core):]
        word, sep, forced = core.partition("/")
        key = word.lower()
        if key in THIRD_PERSON and (forced if sep else LEXICON[key][1][0]) == "VERB":
            core = f"{THIRD_PERSON[key]}/VERB"
        elif key == "is" and (not sep or forced == "AUX"):
            core = "be/AUX" if imperative else "are/AUX"
        pieces.append(core + punct)
    return " ".join(pieces)


def render(template: str, form: str, rng: np.random.Generator) -> str:
    """The text of one template in one form (`FORMS`), ready for `tag`.

    "subject" and "pronoun" draw a subject and its possessive (`{poss}`: the subject's or "the";
    `{own}`: always the subject's, "its" for "a figure"); "imperative" drops the subject and uses "your"
    or "the" and base verb forms; "phrase" takes a template without `{subj}` as it is, with "the" for
    `{poss}`. A template without `{subj}` gets the subject in front.
    """
    if form == "phrase":
        if "{subj}" in template or "{own}" in template:
            raise CaptionError(f"phrase template {template!r} has a subject or its possessive")
        return _normalise(template.replace("{poss}", "the"))
    if form == "subject":
        subject = _pick(rng, list(SUBJECTS))
        possessives = SUBJECTS[subject]
    elif form == "pronoun":
        subject = _pick(rng, _PRONOUN_DRAW)
        possessives = PRONOUNS[subject]
    elif form == "imperative":
        subject, possessives = "", IMPERATIVE_POSSESSIVES
    else:
        raise CaptionError(f"unknown caption form {form!r} (known: {FORMS})")
    possessive = _pick(rng, possessives)
    own = possessives[0] if possessives[0] != "the" else "its"
    if "{subj}" not in template:
        template = "{subj} " + template
    text = _normalise(template.replace("{subj}", subject).replace("{poss}", possessive).replace("{own}", own))
    if form == "imperative" or subject in PLURAL_SUBJECTS:
        text = _base_verbs(text, imperative=form == "imperative")
    return text


# ----------------------------------------------------------------------------------------------------
# Shared phrases
# ----------------------------------------------------------------------------------------------------

_ONES = ("zero one two three four five six seven eight nine ten eleven twelve thirteen fourteen fifteen "
         "sixteen seventeen eighteen nineteen").split()
_TENS = "_ _ twenty thirty forty fifty sixty seventy eighty ninety".split()
# Counts written in digits now and then ("3 times"), as people type them.
_DIGIT_SHARE = 0.1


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


def _number(n: int, r: np.random.Generator) -> str:
    """A count of 2 or more in words, or now and then in digits."""
    n = int(n)
    if str(n) in LEXICON and r.random() < _DIGIT_SHARE:
        return str(n)
    return number_words(n)


def count_times(n: int, r: np.random.Generator) -> str:
    """'once' / 'twice' / 'three times' ..., and now and then a true vaguer count: 'a couple of times'
    only for 2, 'a few times' only for 3, 'several times' only for 4..6."""
    n = int(n)
    if n == 1:
        return _pick(r, ["once", "once", "one time"])
    vague = {2: "a couple of times", 3: "a few times"}.get(n, "several times" if 4 <= n <= 6 else "")
    exact = [f"{_number(n, r)} times"] + (["twice", "twice"] if n == 2 else [f"{number_words(n)} times"])
    return _pick(r, exact + exact + ([vague] if vague else []))


def count_noun(n: int, singular: str, plural: str, adjective: str = "", r: np.random.Generator = None) -> str:
    """'a small jump' / 'three small jumps' (adjective optional), tagged as ADJ + NOUN; with `r`, also
    'one jump', 'a single jump' and digits now and then."""
    n = int(n)
    words = f"{adjective}/ADJ " if adjective else ""
    if n == 1:
        article = "an" if (adjective or singular)[0] in "aeiou" else "a"
        if r is not None:
            article = _pick(r, [article, article, "one", "a single"])
        return f"{article} {words}{singular}/NOUN"
    return f"{_number(n, r) if r is not None else number_words(n)} {words}{plural}/NOUN"


def _pick(r: np.random.Generator, options: Sequence[str]) -> str:
    return options[int(r.integers(len(options)))]


def _angle_words(deg: int, r: np.random.Generator) -> str:
    """'ninety degrees' or '90 degrees' (digits for the angles in the lexicon)."""
    deg = int(deg)
    if str(deg) in LEXICON and r.random() < 0.3:
        return f"{deg} degrees"
    return f"{number_words(deg)} degrees"


def _angle_adjective(deg: int, r: np.random.Generator) -> str:
    """'ninety degree' or '90 degree', as in 'a ninety degree turn'."""
    return _angle_words(deg, r)[: -len("s")]


# The direction of a turn seen from above: a left turn is counterclockwise.
CLOCKWISE = {"left": "counterclockwise", "right": "clockwise"}


def turn_phrases(side: str, deg: int, r: np.random.Generator) -> list[str]:
    """Ways to finish 'turns ...' that name the side and the angle: 'to the left by ninety degrees',
    'left ninety degrees', 'a quarter of the way around to the left', 'clockwise by 90 degrees'."""
    side = _side(side)
    clock = CLOCKWISE[side]
    angle = lambda: _angle_words(deg, r)  # noqa: E731
    phrases = [f"to the {side}/NOUN by {angle()}", f"{angle()} to the {side}/NOUN", f"{side}/ADV by {angle()}",
               f"{side}/ADV {angle()}", f"{angle()} toward the {side}/NOUN", f"{angle()} {clock}",
               f"{clock} by {angle()}"]
    named = {
        45: [f"slightly to the {side}/NOUN", f"a little to the {side}/NOUN", f"slightly {side}/ADV"],
        90: [f"{side}/ADV", f"to the {side}/NOUN", f"a quarter of the way around to the {side}/NOUN",
             f"to face the {side}/NOUN"],
        135: [f"sharply to the {side}/NOUN", f"sharply {side}/ADV"],
        180: [f"around to the {side}/NOUN", f"around, turning {side}/ADV", f"halfway around to the {side}/NOUN",
              f"around {clock}", f"{side}/ADV to face the opposite direction", f"{side}/ADV to face the other way"],
        270: [f"three quarters of the way around to the {side}/NOUN",
              f"three quarters of the way around {clock}"],
        360: [f"all the way around to the {side}/NOUN", f"a full circle to the {side}/NOUN",
              f"in a full circle to the {side}/NOUN", f"all the way around {clock}",
              f"in a complete circle {clock}"],
    }
    return named.get(int(deg), []) + phrases


def turn_nouns(side: str, deg: int, r: np.random.Generator) -> list[str]:
    """Noun phrases of a turn that name the side and the angle: 'a quarter turn to the left', 'a ninety
    degree turn clockwise', 'a left turn of ninety degrees', 'a full rotation to the right'."""
    side = _side(side)
    clock = CLOCKWISE[side]
    phrases = [f"a {_angle_adjective(deg, r)} turn to the {side}/NOUN",
               f"a turn of {_angle_words(deg, r)} to the {side}/NOUN",
               f"a {side}/ADJ turn of {_angle_words(deg, r)}", f"a {_angle_adjective(deg, r)} turn {clock}"]
    named = {
        45: [f"a slight turn to the {side}/NOUN", f"a small turn to the {side}/NOUN"],
        90: [f"a quarter turn to the {side}/NOUN", f"a quarter turn {clock}", f"a {side}/ADJ quarter turn"],
        135: [f"a sharp turn to the {side}/NOUN", f"a sharp {side}/ADJ turn"],
        180: [f"a half turn to the {side}/NOUN", f"a half turn {clock}", f"a {side}/ADJ half turn"],
        270: [f"a three quarter turn to the {side}/NOUN", f"three quarters of a turn to the {side}/NOUN"],
        360: [f"a full turn to the {side}/NOUN", f"a full rotation to the {side}/NOUN", f"a complete turn {clock}",
              f"one full turn to the {side}/NOUN", f"a full spin to the {side}/NOUN"],
    }
    return named.get(int(deg), []) + phrases


def _shuffled(r: np.random.Generator, options: Sequence[str]) -> list[str]:
    return [options[i] for i in r.permutation(len(options))]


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


def _limb(side: str, r, singular: str, plural: str) -> str:
    """'the left hand', '{poss} left arm', 'both hands', 'both of {poss} arms'."""
    if side == "both":
        return _pick(r, [f"both {plural}", f"both {plural}", f"both of {{poss}} {plural}"])
    return f"{_pick(r, ['the', '{poss}'])} {side}/ADJ {singular}"


def _with_limb(side: str, r, singular: str, plural: str) -> str:
    """'with the left hand', 'using {poss} left arm', 'with the left' (one side), 'with both hands'."""
    options = [f"with {_limb(side, r, singular, plural)}", f"with {_limb(side, r, singular, plural)}",
               f"using {_limb(side, r, singular, plural)}"]
    if side != "both":
        options.append(f"with the {side}/NOUN")
    return _pick(r, options)


class Phrasings(NamedTuple):
    """A family's candidate templates for one set of params: sentences (predicates, or sentences
    with `{subj}`, finite verbs in the third person singular) and short phrases (no placeholders)."""

    sentences: list
    phrases: list


# ----------------------------------------------------------------------------------------------------
# Families: each returns its Phrasings for one set of params. Side words come in only through the
# side value itself (and `CLOCKWISE`), with the same random draws for either side, so the captions of a
# sample with the sides swapped are those of the sample mirrored (tests/test_captions.py checks it).
# ----------------------------------------------------------------------------------------------------

_SPEED_PRE = {"slow": ["slowly"], "normal": ["", "steadily"], "fast": ["quickly", "briskly"]}
_SPEED_ADV = {"slow": ["slowly", "at a slow pace", "at a leisurely pace", "with slow steps"],
              "normal": ["", "steadily", "at a normal pace", "at a steady pace", "at a regular pace"],
              "fast": ["quickly", "fast", "briskly", "at a fast/ADJ pace", "at a brisk pace", "with quick steps"]}
_SPEED_FRONT = {"slow": ["slowly", "at a slow pace", "at a leisurely pace", "with slow steps"],
                "normal": ["at a steady pace", "at a normal pace", "steadily"],
                "fast": ["quickly", "at a brisk pace", "with quick steps", "at a fast/ADJ pace"]}
_SPEED_ADJ = {"slow": ["slow", "leisurely"], "normal": ["", "steady", "normal"], "fast": ["quick", "fast/ADJ", "brisk"]}
_DIRECTION = {"forward": ["forward", "ahead", "forwards"], "backward": ["backward", "backwards"]}
# Walking verb phrases by direction and speed ({way}: a direction word, {adv}/{pre}: speed adverbs).
_WALK_VERBS = {
    ("forward", "slow"): ["{pre} walks {way}", "walks {way} {adv}", "strolls {way}", "strolls {way} {adv}",
                          "ambles {way}", "slowly ambles {way}"],
    ("forward", "normal"): ["walks {way}", "walks {way} {adv}", "{pre} walks {way}", "marches {way}",
                            "marches {way} {adv}"],
    ("forward", "fast"): ["{pre} walks {way}", "walks {way} {adv}", "strides {way} {adv}", "hurries {way}",
                          "marches {way} briskly", "quickly strides {way}"],
    ("backward", "slow"): ["{pre} walks {way}", "walks {way} {adv}", "slowly backs up", "backs away slowly",
                           "slowly steps/VERB {way}", "moves {way} {adv}"],
    ("backward", "normal"): ["walks {way}", "walks {way} {adv}", "backs up", "backs away", "steps/VERB {way}",
                             "moves {way}"],
    ("backward", "fast"): ["{pre} walks {way}", "walks {way} {adv}", "backs up quickly", "hurries {way}",
                           "quickly steps/VERB {way}", "moves {way} {adv}"],
}


def _walk(p: dict, r) -> Phrasings:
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

    def front():
        return _pick(r, _SPEED_FRONT[speed])

    def way():
        return _pick(r, _DIRECTION[direction])

    def walks():
        return _pick(r, _WALK_VERBS[direction, speed]).format(pre=pre(), way=way(), adv=adv())

    def walk_noun():
        noun = "stroll" if (direction, speed) == ("forward", "slow") and r.random() < 0.3 else "walk"
        return f"a {adj()} {noun}/NOUN {way()}"

    if path == "straight":
        sentences = [walks(), walks(), f"{walks()} in a straight/ADJ line", f"{front()}, {{subj}} walks {way()}",
                     f"walks straight {way()} {adv()}", f"{walks()}, moving in a straight/ADJ line",
                     f"goes {way()} {adv()}, walking in a straight/ADJ line"]
        phrases = [walk_noun(), f"walking {way()} {adv()}", f"{pre()} walking {way()}"]
        if 2 <= steps <= 14:
            number = _number(steps, r)
            sentences += [f"takes {number} {adj()} steps/NOUN {way()}", f"{walks()} for {number} steps/NOUN"]
            phrases.append(f"{number} {adj()} steps/NOUN {way()}")
        return Phrasings(sentences, phrases)
    side = _side(p.get("turn_side"))
    deg = _count(p, "turn_deg", 0, 1080)
    back = f" {way()}" if direction == "backward" else ""
    if path == "circle":
        shape = "a full circle" if deg >= 340 else "a circle"
        clock = CLOCKWISE[side]
        sentences = [
            f"walks{back} in {shape} to the {side}/NOUN {adv()}",
            f"{pre()} walks{back} around in {shape}, turning {side}/ADV",
            f"walks{back} {adv()} in {shape}, turning to the {side}/NOUN",
            f"circles to the {side}/NOUN while walking{back} {adv()}",
            f"walks{back} in {shape} {clock} {adv()}",
            f"{front()}, {{subj}} walks{back} in {shape} to the {side}/NOUN",
            f"goes around in {shape} to the {side}/NOUN, walking{back} {adv()}",
            f"walks{back} around {shape} {clock} {adv()}",
        ]
        phrases = [f"a {adj()} walk{back} in {shape} to the {side}/NOUN", f"walking{back} in {shape} {clock} {adv()}",
                   f"walking{back} {adv()} around {shape} to the {side}/NOUN"]
        return Phrasings(sentences, phrases)
    turns = _shuffled(r, turn_phrases(side, deg, r))
    nouns = _shuffled(r, turn_nouns(side, deg, r))
    sentences = [
        f"{walks()} and turns {turns[0]}",
        f"{walks()}, then turns {turns[1 % len(turns)]}",
        f"{walks()} while turning {turns[2 % len(turns)]}",
        f"{walks()}, turning {turns[3 % len(turns)]}",
        f"{walks()} and makes {nouns[0]}",
        f"makes {nouns[1 % len(nouns)]} while walking {way()} {adv()}",
        f"while walking {way()} {adv()}, {{subj}} turns {turns[4 % len(turns)]}",
        f"walks {way()} {adv()}, making {nouns[2 % len(nouns)]}",
    ]
    phrases = [f"{walk_noun()} with {nouns[3 % len(nouns)]}", f"walking {way()} {adv()} and turning {turns[5 % len(turns)]}",
               f"{nouns[4 % len(nouns)]} while walking {way()} {adv()}"]
    return Phrasings(sentences, phrases)


def _walk_sideways(p: dict, r) -> Phrasings:
    side = _side(_choice(p, "side", ("left", "right")))
    speed = _choice(p, "speed", ("slow", "normal", "fast"))
    steps = _count(p, "steps", 0, 999)

    def adv():  # not "with quick steps": these captions say "steps" already
        return _pick(r, [a for a in _SPEED_ADV[speed] if "steps" not in a])

    def adj():
        return _pick(r, _SPEED_ADJ[speed])

    def to_side():
        return _pick(r, [f"to the {side}/NOUN", f"to the {side}/NOUN", f"toward the {side}/NOUN", f"{side}ward"])

    sentences = [f"walks sideways {to_side()} {adv()}", f"{_pick(r, _SPEED_PRE[speed])} moves sideways {to_side()}",
                 f"walks {to_side()} {adv()}, stepping sideways", f"shuffles sideways {to_side()} {adv()}",
                 f"steps/VERB sideways {to_side()} {adv()}", f"sidesteps {to_side()} {adv()}",
                 f"moves {side}ward {adv()}, walking sideways",
                 f"facing forward, {{subj}} walks sideways {to_side()} {adv()}",
                 f"{_pick(r, _SPEED_FRONT[speed])}, {{subj}} walks sideways {to_side()}",
                 f"keeps walking sideways {to_side()} {adv()} without pausing",
                 f"moves sideways {to_side()} continuously, {adv()}", f"shuffles {to_side()} {adv()}"]
    phrases = [f"a {adj()} sideways/ADJ walk {to_side()}", f"walking sideways {to_side()} {adv()}",
               f"sidestepping {to_side()} {adv()}",
               f"shuffling sideways {to_side()} {adv()}, in one continuous movement"]
    if 2 <= steps <= 14:
        number = _number(steps, r)
        sentences.append(f"takes {number} {adj()} sideways/ADJ steps/NOUN {to_side()}")
        phrases.append(f"{number} {adj()} sideways/ADJ steps/NOUN {to_side()}")
    return Phrasings(sentences, phrases)


# Running verb phrases by speed ({dir}: where to).
_RUN_VERB = {"jog": ["jogs {dir}", "runs {dir} slowly", "jogs {dir} at an easy pace", "trots {dir}", "jogs lightly {dir}"],
             "run": ["runs {dir}", "runs {dir} steadily", "runs {dir} at a steady pace", "runs {dir} at a moderate pace"],
             "sprint": ["sprints {dir}", "runs {dir} very fast", "dashes {dir}", "races {dir}", "runs {dir} at full speed",
                        "sprints {dir} at top speed"]}
_RUN_GERUND = {"jog": ["jogging", "running slowly", "jogging lightly"], "run": ["running", "running steadily"],
               "sprint": ["sprinting", "running fast", "running at full speed", "racing"]}
_RUN_NOUN = {"jog": ["a slow jog", "a light jog", "an easy jog", "a jog"], "run": ["a run", "a steady run"],
             "sprint": ["a sprint", "a fast/ADJ sprint", "a dash"]}
_RUN_FRONT = {"jog": ["at an easy pace, {subj} jogs", "slowly, {subj} jogs", "at a slow pace, {subj} runs"],
              "run": ["at a steady pace, {subj} runs", "at a moderate pace, {subj} runs"],
              "sprint": ["at full speed, {subj} runs", "at top speed, {subj} sprints", "very fast, {subj} runs"]}


def _run(p: dict, r) -> Phrasings:
    speed = _choice(p, "speed", ("jog", "run", "sprint"))
    path = _choice(p, "path", ("straight", "turn"))

    def verb(where="forward"):
        return _pick(r, _RUN_VERB[speed]).format(dir=where)

    def gerund():
        return _pick(r, _RUN_GERUND[speed])

    def noun():
        return _pick(r, _RUN_NOUN[speed])

    if path == "straight":
        sentences = [verb(), verb("straight ahead"), f"{verb()} in a straight/ADJ line",
                     {"jog": "goes for a slow jog forward", "run": "runs forward at a steady pace",
                      "sprint": "sprints ahead at full speed"}[speed],
                     f"{_pick(r, _RUN_FRONT[speed])} forward", f"picks up speed and {verb()}",
                     f"breaks into {noun()}, moving forward", verb("ahead")]
        phrases = [f"{noun()} forward", f"{gerund()} forward", f"{gerund()} straight ahead"]
        return Phrasings(sentences, phrases)
    side = _side(p.get("turn_side"))
    deg = _count(p, "turn_deg", 1, 1080)
    turns = _shuffled(r, turn_phrases(side, deg, r))
    nouns = _shuffled(r, turn_nouns(side, deg, r))
    sentences = [
        f"{verb()} and turns {turns[0]}",
        f"{verb()}, then turns {turns[1 % len(turns)]}",
        f"turns {turns[2 % len(turns)]} while {gerund()}",
        f"{verb()} and makes {nouns[0]}",
        f"{verb('ahead')}, turning {turns[3 % len(turns)]}",
        f"while {gerund()} forward, {{subj}} turns {turns[4 % len(turns)]}",
        f"makes {nouns[1 % len(nouns)]} while {gerund()}",
    ]
    phrases = [f"{noun()} forward with {nouns[2 % len(nouns)]}", f"{gerund()} forward and turning {turns[5 % len(turns)]}",
               f"{nouns[3 % len(nouns)]} while {gerund()}"]
    return Phrasings(sentences, phrases)


def _jump(p: dict, r) -> Phrasings:
    kind = _choice(p, "kind", ("in_place", "forward"))
    count = _count(p, "count", 1, 9)
    height = _choice(p, "height", ("low", "high"))

    def h_adj():
        return _pick(r, {"low": ["small", "low", "little"], "high": ["high", "big"]}[height])

    def h_adv():
        high = ["high", "up high" if kind == "in_place" else "high"]
        return _pick(r, {"low": ["lightly", "a little", "low"], "high": high}[height])

    def where():
        return _pick(r, {"in_place": ["in place", "on the spot"] + (["straight up"] if height == "high" else []),
                         "forward": ["forward", "ahead", "forwards"]}[kind])

    def times():
        return count_times(count, r)

    def jumps(adjective=True):
        return count_noun(count, "jump", "jumps", h_adj() if adjective else "", r)

    manner = "jumping high" if height == "high" else "staying low"
    sentences = [f"does {jumps()} {where()}", f"jumps {h_adv()} {where()} {times()}", f"makes {jumps()} {where()}",
                 f"jumps {h_adv()} {where()} {times()} with both feet", f"crouches and jumps {h_adv()} {where()} {times()}",
                 f"with both feet, {{subj}} jumps {h_adv()} {where()} {times()}"]
    phrases = [f"{jumps()} {where()}", f"jumping {h_adv()} {where()} {times()}"]
    if kind == "in_place":
        sentences += [f"jumps up/ADV and down/ADV {times()}, {manner}", f"springs up {times()}, {manner}",
                      f"leaps {h_adv()} {where()} {times()}" if height == "high"
                      else f"springs {_pick(r, ['lightly', 'a little'])} {where()} {times()}"]
    else:
        sentences += [f"leaps forward {times()}, {manner}", f"bounds forward {times()}, {manner}",
                      f"leaps {h_adv()} {where()} {times()}"]
        phrases.append(f"{count_noun(count, 'leap', 'leaps', h_adj(), r)} forward")
    return Phrasings(sentences, phrases)


def _turn(p: dict, r) -> Phrasings:
    side = _side(_choice(p, "side", ("left", "right")))
    deg = int(_choice(p, "angle_deg", (45, 90, 135, 180, 270, 360)))
    turns = _shuffled(r, turn_phrases(side, deg, r))
    nouns = _shuffled(r, turn_nouns(side, deg, r))

    def tp(k):
        return turns[k % len(turns)]

    def tn(k):
        return nouns[k % len(nouns)]

    sentences = [f"turns {tp(0)}", f"turns in place {tp(1)}", f"pivots {tp(2)}", f"turns on the spot {tp(3)}",
                 f"rotates {tp(4)} while standing", f"makes {tn(0)} in place", f"does {tn(1)}",
                 f"staying in place, {{subj}} turns {tp(5)}", f"steps/VERB in place, turning {tp(6)}",
                 f"rotates {{poss}} body {tp(7)}", f"performs {tn(2)}", f"pivots in place, making {tn(3)}"]
    phrases = [tn(4), f"{tn(5)} in place", f"turning {tp(8)}", f"pivoting {tp(9)}"]
    if deg == 360:
        sentences += [f"spins all the way around to the {side}/NOUN", f"spins around once {CLOCKWISE[side]}"]
        phrases.append(f"a full spin {CLOCKWISE[side]}")
    return Phrasings(sentences, phrases)


def _side_step(p: dict, r) -> Phrasings:
    side = _side(_choice(p, "side", ("left", "right")))
    steps = _count(p, "steps", 1, 9)

    def to_side():
        return _pick(r, [f"to the {side}/NOUN", f"to the {side}/NOUN", f"toward the {side}/NOUN"])

    def times():
        return count_times(steps, r)

    if steps == 1:
        sentences = [f"takes a step {to_side()}", f"steps/VERB {to_side()} once", f"sidesteps once {to_side()}",
                     f"takes a single step {to_side()} and stands", f"steps/VERB sideways {to_side()} one time",
                     f"makes one sidestep/NOUN {to_side()}", f"steps/VERB {side}ward once",
                     f"moves one step {to_side()}"]
        phrases = [f"a step {to_side()}", f"a single sidestep/NOUN {to_side()}", f"one side step/NOUN {side}ward"]
        return Phrasings(sentences, phrases)
    number = lambda: _number(steps, r)  # noqa: E731
    sentences = [f"takes {number()} steps/NOUN {to_side()}", f"steps/VERB {to_side()} {times()}",
                 f"sidesteps {times()} {to_side()}", f"takes {number()} side steps/NOUN {to_side()}",
                 f"steps/VERB sideways {times()} {to_side()}",
                 f"takes {number()} steps/NOUN {to_side()}, pausing after each one",
                 f"moves {number()} steps/NOUN {side}ward", f"{to_side()}, {{subj}} takes {number()} sidesteps/NOUN",
                 f"makes {number()} sidesteps/NOUN {to_side()}"]
    phrases = [f"{number()} steps/NOUN {to_side()}", f"{number()} sidesteps/NOUN {to_side()}",
               f"{number()} side steps/NOUN {side}ward", f"stepping sideways {to_side()} {times()}",
               f"{number()} separate steps/NOUN {to_side()}"]
    return Phrasings(sentences, phrases)


def _hop(p: dict, r) -> Phrasings:
    foot = _side(_choice(p, "foot", ("left", "right")))
    count = _count(p, "count", 1, 20)
    direction = _choice(p, "direction", ("in_place", "forward"))

    def where():
        return _pick(r, {"in_place": ["in place", "on the spot"], "forward": ["forward", "ahead", "forwards"]}[direction])

    def times():
        return count_times(count, r)

    def limb():
        return _pick(r, ["foot", "leg"])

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


def _squat(p: dict, r) -> Phrasings:
    count = _count(p, "count", 1, 9)
    depth = _choice(p, "depth", ("shallow", "deep"))
    arms = _choice(p, "arms", ("forward", "down"))

    def d_adv():
        return _pick(r, {"shallow": ["slightly", "a little", "halfway"],
                         "deep": ["deeply", "down low", "all the way down"]}[depth])

    def d_adj():
        return _pick(r, {"shallow": ["shallow", "half", "slight"], "deep": ["deep", "low", "full"]}[depth])

    def with_arms():
        return _pick(r, {"forward": ["with {poss} arms stretched forward", "with the arms held out in front",
                                     "with {poss} arms extended forward", "reaching {poss} arms forward",
                                     "holding the arms out in front"],
                         "down": ["with {poss} arms at {poss} sides", "with the arms hanging down",
                                  "keeping the arms down", "with {poss} hands by {poss} sides"]}[arms])

    def times():
        return count_times(count, r)

    squats = lambda: count_noun(count, "squat", "squats", d_adj(), r)  # noqa: E731
    bends = lambda: count_noun(count, "knee bend", "knee bends", d_adj(), r)  # noqa: E731
    sentences = [f"squats {d_adv()} {times()} {with_arms()}", f"does {squats()} {with_arms()}",
                 f"bends the knees and squats {d_adv()} {times()}, {with_arms()}",
                 f"{with_arms()}, {{subj}} squats {d_adv()} {times()}", f"crouches {d_adv()} {times()} {with_arms()}",
                 f"squats down {d_adv()} and stands back up {times()}, {with_arms()}",
                 f"does {bends()} {with_arms()}", f"performs {squats()}, {with_arms()}"]
    phrases = [squats(), f"{squats()} {with_arms()}", f"squatting {d_adv()} {times()}", bends()]
    return Phrasings(sentences, phrases)


def _sit(p: dict, r) -> Phrasings:
    kind = _choice(p, "kind", ("sit_down", "stand_up", "sit_down_and_stand_up"))
    sentences = {
        "sit_down": ["sits down", "sits down on a chair", "lowers {poss} body and sits down on a seat",
                     "bends the knees and sits down", "takes a seat", "sits on a chair", "sits down in a chair",
                     "takes a seat on a chair"],
        "stand_up": ["stands up from a chair", "stands up from a seated position", "gets up from sitting on a chair",
                     "rises from a chair and stands", "gets up from a chair", "rises to {own} feet from a chair",
                     "stands up", "gets up from a seat"],
        "sit_down_and_stand_up": ["sits down and stands back up", "sits down on a chair, then gets up again",
                                  "sits on a chair and then stands up", "lowers into a seat and rises again",
                                  "takes a seat and then gets back up", "sits down, then rises to {own} feet again",
                                  "sits on a chair for a moment/NOUN and stands up again",
                                  "gets into a seated position and then stands back up"],
    }[kind]
    phrases = {"sit_down": ["sitting down on a chair", "sitting down", "taking a seat"],
               "stand_up": ["standing up from a chair", "getting up from a seat", "rising from a chair"],
               "sit_down_and_stand_up": ["sitting down and standing back up", "sitting on a chair, then getting up",
                                         "taking a seat and getting back up"]}[kind]
    return Phrasings(list(sentences), list(phrases))


def _wave(p: dict, r) -> Phrasings:
    hand = _choice(p, "hand", ("left", "right", "both"))
    count = _count(p, "count", 1, 20)

    def times():
        return count_times(count, r)

    def hand_():
        return _limb(hand, r, "hand", "hands")

    def arm_():
        return _limb(hand, r, "arm", "arms")

    def with_hand():
        return _with_limb(hand, r, "hand", "hands")

    it = "them" if hand == "both" else "it"
    waves = lambda: count_noun(count, "wave", "waves", "", r)  # noqa: E731
    sentences = [f"waves {with_hand()} {times()}", f"waves {hand_()} {times()}", f"raises {arm_()} and waves {times()}",
                 f"waves {times()} {with_hand()}", f"waves hello {with_hand()} {times()}",
                 f"waves goodbye {with_hand()}, {times()}", f"waves at someone {with_hand()} {times()}",
                 f"greets someone by waving {hand_()} {times()}", f"{with_hand()}, {{subj}} waves {times()}",
                 f"lifts {arm_()} and waves {it} from side/NOUN to side/NOUN {times()}",
                 f"waves {hand_()} back and forth {times()}", f"gives {waves()} {with_hand()}"]
    phrases = [f"{waves()} {with_hand()}", f"{waves()} of {hand_()}", f"waving {hand_()} {times()}"]
    return Phrasings(sentences, phrases)


def _raise_arms(p: dict, r) -> Phrasings:
    arms = _choice(p, "arms", ("left", "right", "both"))
    direction = _choice(p, "direction", ("up", "forward", "sideways"))
    count = _count(p, "count", 1, 9)
    it = "them" if arms == "both" else "it"
    sides = "sides" if arms == "both" else "side"

    def where():
        return _pick(r, {"up": ["up", "above {poss} head", "overhead", "up high", "upward", "straight up"],
                         "forward": ["forward", "out in front", "to the front", "straight out in front",
                                     "in front of {poss} body"],
                         "sideways": ["sideways", f"out to the {sides}", f"to the {sides}", f"straight out to the {sides}",
                                      "laterally"]}[direction])

    def arm_():
        return _limb(arms, r, "arm", "arms")

    def limb_():
        return _limb(arms, r, _pick(r, ["arm", "arm", "hand"]), _pick(r, ["arms", "arms", "hands"]))

    times = "" if count == 1 else count_times(count, r)
    again = "once" if count == 1 else count_times(count, r)
    sentences = [f"raises {limb_()} {where()} {times}", f"lifts {arm_()} {where()} {times}",
                 f"raises {arm_()} {where()} and lowers {it} {again}",
                 f"puts {arm_()} {where()} {times} and lowers {it} again",
                 f"extends {arm_()} {where()} {times} and brings {it} back down",
                 f"keeping {it} straight, {{subj}} raises {arm_()} {where()} {times}",
                 f"raises {arm_()} {where()}, holds {it} there/ADV, and lowers {it} {again}"]
    if direction == "up":
        sentences += [f"reaches {arm_()} up {times}", f"puts {limb_()} up {times}"]
    else:  # "holds ... out": places without "out"
        def out_where():
            return _pick(r, {"forward": ["in front", "to the front", "forward", "in front of {poss} body"],
                             "sideways": [f"to the {sides}", "sideways"]}[direction])

        sentences += [f"holds {arm_()} out {out_where()} {times}", f"holds out {arm_()} {out_where()} {times}"]
    phrases = [f"raising {arm_()} {where()} {times}", f"lifting {arm_()} {where()} {times}"]
    return Phrasings(sentences, phrases)


def _clap(p: dict, r) -> Phrasings:
    count = _count(p, "count", 1, 20)
    position = _choice(p, "position", ("front", "overhead"))

    def where():
        return _pick(r, {"front": ["in front of {poss} chest", "in front of the body", "in front of {poss} body",
                                   "at chest height", "in front of the chest"],
                         "overhead": ["above {poss} head", "over the head", "overhead", "high above {poss} head",
                                      "above the head"]}[position])

    def times():
        return count_times(count, r)

    claps = lambda: count_noun(count, "clap", "claps", "", r)  # noqa: E731
    lead = {"front": "holds the hands in front and claps", "overhead": "raises the hands over the head and claps"}
    sentences = [f"claps {times()} {where()}", f"claps {{poss}} hands {where()} {times()}", f"does {claps()} {where()}",
                 f"{lead[position]} {times()}", f"claps {{poss}} hands together {times()} {where()}",
                 f"claps, bringing {{poss}} hands together {where()} {times()}", f"gives {claps()} {where()}",
                 f"{where()}, {{subj}} claps {times()}"]
    if count >= 3:
        sentences.append(f"applauds {where()}, clapping {times()}")
    phrases = [f"{claps()} {where()}", f"clapping {where()} {times()}",
               f"{count_noun(count, 'hand clap', 'hand claps', '', r)} {where()}"]
    return Phrasings(sentences, phrases)


def _punch(p: dict, r) -> Phrasings:
    hand = _choice(p, "hand", ("left", "right", "alternate"))
    count = _count(p, "count", 1, 20)

    def times():
        return count_times(count, r)

    punches = lambda adjective="": count_noun(count, "punch", "punches", adjective, r)  # noqa: E731
    alternating = lambda: count_noun(count, "alternating punch", "alternating punches", "", r)  # noqa: E731
    if hand == "alternate":
        alt = lambda: _pick(r, ["alternating hands", "alternating left/ADJ and right/ADJ hands",  # noqa: E731
                                "alternating left/NOUN and right/NOUN", "each hand in turn", "alternating fists"])
        sentences = [f"punches forward {times()} with {alt()}", f"throws {punches()} with {alt()}",
                     f"punches {times()}, alternating left/NOUN and right/NOUN", f"throws {punches()} forward, {alt()}",
                     f"jabs {times()} with {alt()}", f"punches the air {times()} with {alt()}",
                     f"boxes, throwing {alternating()}", f"strikes forward {times()} with {alt()}"]
        phrases = [alternating(), f"{punches()} with {alt()}", f"punching forward {times()} with {alt()}"]
        return Phrasings(sentences, phrases)

    def fist():
        return _with_limb(hand, r, _pick(r, ["hand", "fist", "arm"]), "")

    sentences = [f"punches {times()} {fist()}", f"throws {punches()} {fist()}", f"punches forward {fist()} {times()}",
                 f"throws {punches()} forward {fist()}", f"jabs {times()} {fist()}", f"strikes forward {fist()} {times()}",
                 f"punches the air {fist()} {times()}", f"throws {punches(hand)}", f"hits the air {fist()} {times()}",
                 f"with {{poss}} fists up, {{subj}} punches {times()} with the {hand}/ADJ {_pick(r, ['hand', 'fist'])}",
                 f"raises {{poss}} fists and punches {times()} {fist()}"]
    phrases = [f"{punches()} {fist()}", punches(hand), f"punching forward {times()} {fist()}"]
    return Phrasings(sentences, phrases)


def _kick(p: dict, r) -> Phrasings:
    leg = _side(_choice(p, "leg", ("left", "right")))
    count = _count(p, "count", 1, 9)
    height = _choice(p, "height", ("low", "high"))
    direction = _choice(p, "direction", ("forward", "side"))

    def where():
        return _pick(r, {"forward": ["forward", "to the front", "out in front"],
                         "side": ["to the side", "sideways", "out to the side"]}[direction])

    def h_adj():
        return _pick(r, {"low": ["low", "small"], "high": ["high", "big"]}[height])

    def times():
        return count_times(count, r)

    def limb():
        return f"{_pick(r, ['the', '{poss}'])} {leg}/ADJ {_pick(r, ['leg', 'foot'])}"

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


def _bow(p: dict, r) -> Phrasings:
    depth = _choice(p, "depth", ("slight", "deep"))
    count = _count(p, "count", 1, 9)

    def d_adv():
        return _pick(r, {"slight": ["slightly", "a little"], "deep": ["deeply", "low"]}[depth])

    def d_adj():
        return _pick(r, {"slight": ["slight", "small"], "deep": ["deep", "low"]}[depth])

    def times():
        return count_times(count, r)

    bows = lambda: count_noun(count, "bow", "bows", d_adj(), r)  # noqa: E731
    sentences = [f"bows {d_adv()} {times()}", f"takes {bows()}", f"bends forward at the waist in {bows()}",
                 f"bows forward {d_adv()} {times()}", f"bows down {d_adv()} {times()}", f"makes {bows()}",
                 f"bows {d_adv()} from the waist {times()}", f"gives {bows()}",
                 f"with the arms at {{poss}} sides, {{subj}} bows {d_adv()} {times()}",
                 f"bends forward {d_adv()} at the waist, bowing {times()}"]
    phrases = [bows(), f"bowing {d_adv()} {times()}", f"{bows()} from the waist"]
    return Phrasings(sentences, phrases)


def _stretch(p: dict, r) -> Phrasings:
    kind = _choice(p, "kind", ("arms_up", "side_bend", "toe_touch"))
    if kind == "arms_up":
        return Phrasings(["stretches {poss} arms up over {poss} head", "reaches both arms up high and stretches",
                          "raises both arms overhead in a stretch", "stretches by reaching both hands up above the head",
                          "reaches up high with both arms, stretching", "stretches upward with both arms",
                          "lifts both arms overhead to/PART stretch/VERB", "does an overhead/ADJ stretch",
                          "stretches {poss} arms above {poss} head"],
                         ["an overhead/ADJ stretch", "a stretch with both arms up", "stretching both arms up overhead",
                          "reaching both arms up high"])
    if kind == "toe_touch":
        return Phrasings(["bends down and touches {poss} toes", "reaches down to/PART touch the toes",
                          "stretches by bending forward to/PART touch {poss} toes", "bends over and reaches for the toes",
                          "touches {poss} toes", "bends over to/PART touch {poss} toes", "does a toe touch/NOUN",
                          "bends forward and reaches for {poss} toes", "stretches down to/PART touch the toes"],
                         ["a toe touch/NOUN", "touching the toes", "bending down to/PART touch the toes",
                          "a forward/ADJ bend to/PART touch the toes"])
    side = _side(p.get("side"))

    def to_side():
        return _pick(r, [f"to the {side}/NOUN", f"to the {side}/NOUN", f"toward the {side}/NOUN"])

    sentences = [f"bends to the {side}/ADJ side to/PART stretch/VERB", f"leans {to_side()} in a side stretch",
                 f"stretches by bending the body {to_side()}", f"does a side stretch {to_side()}",
                 f"stretches, leaning {to_side()}", f"does a side bend/NOUN {to_side()}",
                 f"bends sideways {to_side()} with {{poss}} arms overhead",
                 f"with both arms overhead, {{subj}} bends {to_side()}",
                 f"raises the arms and leans {side}ward in a stretch",
                 f"stretches {{poss}} arms up and bends {to_side()}"]
    phrases = [f"a side stretch {to_side()}", f"a side bend/NOUN {to_side()}", f"leaning {to_side()} in a stretch",
               f"bending sideways {to_side()} with the arms overhead"]
    return Phrasings(sentences, phrases)


FAMILY_TEMPLATES: dict[str, Callable[[dict, np.random.Generator], Phrasings]] = {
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
    "walk": frozenset({"walk", "stroll", "amble", "march", "stride", "hurry", "step", "back", "circle", "move"}),
    "walk_sideways": frozenset({"walk", "sideways", "shuffle", "step", "sidestep", "move"}),
    "run": frozenset({"run", "jog", "sprint", "dash", "race", "trot"}),
    "jump": frozenset({"jump", "leap", "bound", "spring"}),
    "turn": frozenset({"turn", "rotate", "rotation", "pivot", "spin"}),
    "side_step": frozenset({"step", "sidestep"}),
    "hop": frozenset({"hop", "bounce"}),
    "squat": frozenset({"squat", "crouch", "knee"}),
    "sit": frozenset({"sit", "stand", "seat", "chair", "rise", "get"}),
    "wave": frozenset({"wave"}),
    "raise_arms": frozenset({"raise", "lift", "put", "extend", "reach", "hold"}),
    "clap": frozenset({"clap", "applaud"}),
    "punch": frozenset({"punch", "jab", "strike", "hit", "box"}),
    "kick": frozenset({"kick"}),
    "bow": frozenset({"bow"}),
    "stretch": frozenset({"stretch", "touch", "reach", "bend"}),
}

# Frames for long sentences, true of every clip of a family: clips start and end calm, standing (or
# seated where a "sit" starts or ends seated); locomotion comes to a stop.
_START_STANDING = ["from a standing position,", "starting from a standing position,", "from standing,"]
_START_SEATED = ["from a seated position,", "starting from a seated position,"]
_END_STOP = ["and then comes to a stop", "before coming to a stop", "and then stops"]
_END_STILL = ["and then stands still", "before standing still again", "and then stands still again"]
_END_SEATED = ["and stays seated", "and remains seated"]
_LOCOMOTION = frozenset({"walk", "walk_sideways", "run"})
# A template that already says how the clip ends gets no end frame.
_END_STATE_WORDS = frozenset({"stand", "stands", "standing", "stop", "stops", "still", "seated"})


def frames_for(family: str, params: dict) -> tuple[list, list]:
    """(start frames, end frames) that are true of every clip of `family` with `params`."""
    kind = params.get("kind") if family == "sit" else None
    starts = _START_SEATED if kind == "stand_up" else _START_STANDING
    if kind == "sit_down":
        ends = _END_SEATED
    else:
        ends = _END_STOP if family in _LOCOMOTION else _END_STILL
    return list(starts), list(ends)


def _framed(template: str, frames: tuple[list, list], rng: np.random.Generator) -> str:
    """`template` with a start frame ("from a standing position, {subj} ..."), an end frame ("...,
    and then stands still") or both, where they fit."""
    starts, ends = frames
    options = []
    if "{subj}" not in template:
        options.append("start")
    if not _END_STATE_WORDS & set(words_of(template)):
        options.append("end")
    if len(options) == 2:
        options.append("both")
    if not options:
        return template
    choice = _pick(rng, options)
    if choice in ("start", "both"):
        template = f"{_pick(rng, starts)} {{subj}} {template}"
    if choice in ("end", "both"):
        template = f"{template}, {_pick(rng, ends)}"
    return template


def _phrasings(family: str, params: dict, rng: np.random.Generator) -> Phrasings:
    if family not in FAMILY_TEMPLATES:
        raise CaptionError(f"no caption templates for action family {family!r} (known: {sorted(FAMILY_TEMPLATES)})")
    return FAMILY_TEMPLATES[family](dict(params), rng)


def captions_for(sample, rng: np.random.Generator, count: int = CAPTIONS_PER_MOTION) -> list[Caption]:
    """`count` (default 6) distinct captions of an `ActionSample`, each stating its params.

    Caption k has the form `CAPTION_FORMS[k % 6]`; templates are drawn without repetition (a phrase
    slot falls back to a noun subject when the phrases run out), and no caption is longer than
    MAX_CAPTION_WORDS. Raises `CaptionError` for an unknown family or a parameter value the templates
    do not know.
    """
    templates = _phrasings(sample.family, sample.params, rng)
    frames = frames_for(sample.family, sample.params)
    sentences = _shuffled(rng, templates.sentences)
    phrases = _shuffled(rng, templates.phrases)
    captions, seen = [], set()
    for slot in range(count):
        form = CAPTION_FORMS[slot % len(CAPTION_FORMS)]
        while True:
            if form == "phrase" and not phrases:
                form = "subject"
            pool = phrases if form == "phrase" else sentences
            if not pool:
                raise CaptionError(f"family {sample.family!r}: fewer than {count} distinct captions for {sample.params}")
            template = pool.pop(0)
            caption = _caption(template, form, frames, rng)
            if caption is not None and caption.caption not in seen:
                break
        seen.add(caption.caption)
        captions.append(caption)
    return captions


def _caption(template: str, form: str, frames, rng: np.random.Generator):
    """The caption of one template in one slot form, or None if it is longer than MAX_CAPTION_WORDS."""
    if form == "long":
        caption = tag(render(_framed(template, frames, rng), _pick(rng, _LONG_FORM_DRAW), rng))
        if len(caption.tokens) <= MAX_CAPTION_WORDS:
            return caption
        form = "subject"
    caption = tag(render(template, form, rng))
    return caption if len(caption.tokens) <= MAX_CAPTION_WORDS else None


_CHAIN_FORMS = {
    2: ["{0}, then {1}", "{0} and then {1}", "first {0}, then {1}", "{0}, and after that {1}"],
    3: ["{0}, then {1}, and then {2}", "first {0}, then {1}, and finally {2}", "{0}, {1}, and then {2}",
        "{0}, then {1}, and after that {2}"],
}
# The form of chain caption k (no frames: a chain is long already).
CHAIN_CAPTION_FORMS = ("subject", "subject", "imperative", "pronoun", "subject", "phrase")


def chain_caption(samples: Sequence, rng: np.random.Generator, count: int = CAPTIONS_PER_MOTION) -> list[Caption]:
    """`count` (default 6) captions of a sequence of 2 or 3 actions in order: 'a person walks forward,
    then waves ...', 'walk forward, then wave ...', 'a slow walk forward, then two waves ...'."""
    if len(samples) not in _CHAIN_FORMS:
        raise CaptionError(f"chain_caption takes 2 or 3 actions, got {len(samples)}")
    forms = _CHAIN_FORMS[len(samples)]
    captions, seen = [], set()
    for attempt in range(12 * count):
        form = CHAIN_CAPTION_FORMS[len(captions) % len(CHAIN_CAPTION_FORMS)]
        parts = []
        for sample in samples:
            templates = _phrasings(sample.family, sample.params, rng)
            options = templates.phrases if form == "phrase" else [t for t in templates.sentences if "{subj}" not in t]
            parts.append(_pick(rng, options))
        joined = forms[(attempt + int(rng.integers(len(forms)))) % len(forms)].format(*parts)
        caption = tag(render(joined, form, rng))
        if caption.caption not in seen:
            seen.add(caption.caption)
            captions.append(caption)
            if len(captions) == count:
                return captions
    raise CaptionError(f"fewer than {count} distinct chain captions for {[s.family for s in samples]}")


def template_texts() -> list[str]:
    """The literal text of every phrase table in this module (for the lexicon check; the family
    templates are checked by rendering them)."""
    texts = []
    for table in (_SPEED_PRE, _SPEED_ADV, _SPEED_FRONT, _SPEED_ADJ, _DIRECTION, _WALK_VERBS, _RUN_VERB, _RUN_GERUND,
                  _RUN_NOUN, _RUN_FRONT):
        for options in table.values():
            texts.extend(options)
    texts.extend(_CHAIN_FORMS[2] + _CHAIN_FORMS[3])
    texts.extend(_START_STANDING + _START_SEATED + _END_STOP + _END_STILL + _END_SEATED)
    texts.extend(list(SUBJECTS) + list(PRONOUNS) + list(IMPERATIVE_POSSESSIVES) + list(CLOCKWISE.values()))
    for possessives in list(SUBJECTS.values()) + list(PRONOUNS.values()):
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
    "CAPTIONS_PER_MOTION", "CAPTION_FORMS", "CHAIN_CAPTION_FORMS", "CLOCKWISE", "FAMILY_KEYWORDS", "FAMILY_TEMPLATES",
    "FORMS", "LEXICON", "MAX_CAPTION_WORDS", "POS_TAGS", "PRONOUNS", "Phrasings", "SUBJECTS", "THIRD_PERSON",
    "CaptionError", "captions_for", "chain_caption", "count_noun", "count_times", "frames_for", "number_words",
    "render", "tag", "template_texts", "turn_nouns", "turn_phrases", "words_of",
]
