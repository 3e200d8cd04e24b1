"""The shared machinery of captions: the lexicon, templates, rendering, tagging and shared phrases.

Templates are plain strings: words separated by spaces, optional trailing punctuation, `{subj}`,
`{poss}` and `{own}` placeholders (the subject, prepended when absent, and its possessive), and a
`/POS` suffix where a word's part of speech is not its lexicon default ("turns left/ADV" but "the
left/ADJ hand", "to the left/NOUN"). Finite verbs are written in the third person singular ("walks");
`render` puts a template in one form (`FORMS`: a noun subject, a pronoun subject, the imperative, a
short phrase) and turns every such verb (a word tagged VERB that is the -s form of its lemma,
`third_person()`) into its base form for "they" and the imperative. `tag` gives the HumanML3D-style
tokens: lemma/coarse-POS as HumanML3D's script writes them with spaCy (`a/DET person/NOUN walk/VERB
slowly/ADV backward/ADV`: the lemma for nouns and verbs, the word itself otherwise; "his/DET"),
punctuation dropped.

Every word must be in the lexicon (`lexicon()`: t2lm_jax/corpus/lexicon.txt plus the `LEXICON`
lines of every action module) with that POS allowed; anything else raises `CaptionError` (no silent
tagging). Side words are the ones `Caption.mirrored` swaps (left/right, leftward/rightward,
clockwise/counterclockwise), so a mirrored motion's captions stay true.

A family's `phrasings(params, rng)` returns `Phrasings(sentences, phrases)`; the helpers here check
params (`choice`, `count_param`, `checked_side`), draw synonyms (`pick`, `shuffled`) and write counts
("three times", "a couple of times", "two small jumps"), angles and turns ("a quarter turn to the
left", "clockwise by 90 degrees") and limbs ("with the left hand", "both of {poss} arms").
"""

from __future__ import annotations

import functools
import re
from importlib import resources
from typing import Iterable, NamedTuple, Sequence

import numpy as np

from t2lm_jax.data.humanml3d import Caption
from t2lm_jax.errors import T2LMError

POS_TAGS = ("ADJ", "ADP", "ADV", "AUX", "CCONJ", "DET", "INTJ", "NOUN", "NUM", "PART", "PRON", "SCONJ", "VERB")
LEXICON_FILE = "lexicon.txt"

Lexicon = dict  # word -> (lemma, allowed coarse POS tags, the first the default)


class CaptionError(T2LMError):
    """A template word that is not in the lexicon, a POS the lexicon does not allow, or bad params."""


# ----------------------------------------------------------------------------------------------------
# The lexicon
# ----------------------------------------------------------------------------------------------------


def parse_lexicon(table: str, where: str) -> dict[str, tuple[str, tuple[str, ...], str]]:
    """word -> (lemma, tags, place) of lexicon lines "word lemma POS[,POS]" ("=": the lemma is the word;
    blank lines and lines starting with "#" are skipped); `where` names the source in errors."""
    entries: dict[str, tuple[str, tuple[str, ...], str]] = {}
    for number_, line in enumerate(table.splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        place = f"{where}:{number_}"
        fields = line.split()
        if len(fields) != 3:
            raise ValueError(f"lexicon {place}: expected 'word lemma POS[,POS]', got {line!r}")
        word, lemma, tags = fields
        tags = tuple(tags.split(","))
        for tag_ in tags:
            if tag_ not in POS_TAGS:
                raise ValueError(f"lexicon {place}: {word!r} has unknown POS {tag_!r}")
        if word in entries:
            raise ValueError(f"lexicon: {word!r} is listed twice ({entries[word][2]} and {place})")
        entries[word] = (word if lemma == "=" else lemma, tags, place)
    return entries


def merge_lexicons(sources: Iterable[tuple[str, str]]) -> Lexicon:
    """The lexicon of several (place, table) sources. Families are written independently, so two sources may
    list the same word with the same lemma and tags; a word listed twice in one source, or with another
    lemma or other tags in two, raises ValueError naming the word and both places."""
    merged: dict[str, tuple[str, tuple[str, ...], str]] = {}
    for where, table in sources:
        for word, entry in parse_lexicon(table or "", where).items():
            if word in merged and merged[word][:2] != entry[:2]:
                raise ValueError(f"lexicon: {word!r} is listed twice with different lemmas or tags "
                                 f"({merged[word][2]}: {merged[word][0]} {','.join(merged[word][1])}; "
                                 f"{entry[2]}: {entry[0]} {','.join(entry[1])})")
            merged.setdefault(word, entry)
    return {word: (lemma, tags) for word, (lemma, tags, _) in merged.items()}


def lexicon_sources() -> list[tuple[str, str]]:
    """(place, table) of t2lm_jax/corpus/lexicon.txt and of every action module's `LEXICON`."""
    from t2lm_jax.corpus.actions import registry

    text = resources.files("t2lm_jax.corpus").joinpath(LEXICON_FILE).read_text(encoding="utf-8")
    sources = [(f"t2lm_jax/corpus/{LEXICON_FILE}", text)]
    for name, module in registry().items():
        sources.append((f"t2lm_jax/corpus/actions/{name}.py LEXICON", getattr(module, "LEXICON", "")))
    return sources


@functools.lru_cache(maxsize=None)
def lexicon() -> Lexicon:
    """The merged lexicon: word -> (lemma, allowed coarse POS tags, the first the default)."""
    return merge_lexicons(lexicon_sources())


def _is_third_person(word: str, lemma: str) -> bool:
    forms = {lemma + "s", lemma + "es"} | ({lemma[:-1] + "ies"} if lemma.endswith("y") else set())
    return word != lemma and word in forms


@functools.lru_cache(maxsize=None)
def third_person() -> dict[str, str]:
    """Third-person singular verb forms of the lexicon and their base forms ("walks" -> "walk")."""
    return {word: lemma for word, (lemma, tags) in lexicon().items()
            if "VERB" in tags and _is_third_person(word, lemma)}


# ----------------------------------------------------------------------------------------------------
# Tagging
# ----------------------------------------------------------------------------------------------------

_TRAILING_PUNCT = ",.;:"


def tag(text: str) -> Caption:
    """A Caption from a template text with all placeholders filled.

    Words are looked up in `lexicon()` (lower case); `word/POS` picks one of the word's allowed tags.
    Spaces are normalised and a final period added. Raises `CaptionError` for an unknown word or a
    POS the lexicon does not allow for it.
    """
    table = lexicon()
    words, tokens = [], []
    for piece in text.split():
        core = piece.rstrip(_TRAILING_PUNCT)
        punct = piece[len(core):]
        word, sep, forced = core.partition("/")
        if not word:
            raise CaptionError(f"caption {text!r}: empty word in {piece!r}")
        key = word.lower()
        if key not in table:
            raise CaptionError(f"caption {text!r}: word {word!r} is not in the caption lexicon")
        lemma, allowed = table[key]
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
# Guo et al.'s text encoder reads at most 20 tokens: single-action captions stay within that.
MAX_CAPTION_WORDS = 20


def _normalise(text: str) -> str:
    return re.sub(r"\s+([,.;:])", r"\1", " ".join(text.split())).lstrip(_TRAILING_PUNCT + " ")


def _base_verbs(text: str, imperative: bool) -> str:
    """Every finite third-person verb of `text` in its base form ("walks" -> "walk/VERB")."""
    table, verbs = lexicon(), third_person()
    pieces = []
    for piece in text.split():
        core = piece.rstrip(_TRAILING_PUNCT)
        punct = piece[len(core):]
        word, sep, forced = core.partition("/")
        key = word.lower()
        if key in verbs and (forced if sep else table[key][1][0]) == "VERB":
            core = f"{verbs[key]}/VERB"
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
        subject = pick(rng, list(SUBJECTS))
        possessives = SUBJECTS[subject]
    elif form == "pronoun":
        subject = pick(rng, _PRONOUN_DRAW)
        possessives = PRONOUNS[subject]
    elif form == "imperative":
        subject, possessives = "", IMPERATIVE_POSSESSIVES
    else:
        raise CaptionError(f"unknown caption form {form!r} (known: {FORMS})")
    possessive = pick(rng, possessives)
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

ONES = ("zero one two three four five six seven eight nine ten eleven twelve thirteen fourteen fifteen "
        "sixteen seventeen eighteen nineteen").split()
TENS = "_ _ twenty thirty forty fifty sixty seventy eighty ninety".split()
# Counts written in digits now and then ("3 times"), as people type them.
_DIGIT_SHARE = 0.1


def number_words(n: int) -> str:
    """0..999 in words, HumanML3D style without hyphens: 135 -> 'one hundred and thirty five'."""
    n = int(n)
    if not 0 <= n < 1000:
        raise CaptionError(f"number {n} out of range for words")
    if n < 20:
        return ONES[n]
    if n < 100:
        tens, ones = divmod(n, 10)
        return TENS[tens] + ("" if ones == 0 else " " + ONES[ones])
    hundreds, rest = divmod(n, 100)
    return f"{ONES[hundreds]} hundred" + ("" if rest == 0 else " and " + number_words(rest))


def number(n: int, r: np.random.Generator) -> str:
    """A count of 2 or more in words, or now and then in digits."""
    n = int(n)
    if str(n) in lexicon() and r.random() < _DIGIT_SHARE:
        return str(n)
    return number_words(n)


def count_times(n: int, r: np.random.Generator) -> str:
    """'once' / 'twice' / 'three times' ..., and now and then a true vaguer count: 'a couple of times'
    only for 2, 'a few times' only for 3, 'several times' only for 4..6."""
    n = int(n)
    if n == 1:
        return pick(r, ["once", "once", "one time"])
    vague = {2: "a couple of times", 3: "a few times"}.get(n, "several times" if 4 <= n <= 6 else "")
    exact = [f"{number(n, r)} times"] + (["twice", "twice"] if n == 2 else [f"{number_words(n)} times"])
    return pick(r, exact + exact + ([vague] if vague else []))


def count_noun(n: int, singular: str, plural: str, adjective: str = "", r: np.random.Generator = None) -> str:
    """'a small jump' / 'three small jumps' (adjective optional), tagged as ADJ + NOUN; with `r`, also
    'one jump', 'a single jump' and digits now and then."""
    n = int(n)
    words = f"{adjective}/ADJ " if adjective else ""
    if n == 1:
        article = "an" if (adjective or singular)[0] in "aeiou" else "a"
        if r is not None:
            article = pick(r, [article, article, "one", "a single"])
        return f"{article} {words}{singular}/NOUN"
    return f"{number(n, r) if r is not None else number_words(n)} {words}{plural}/NOUN"


def pick(r: np.random.Generator, options: Sequence[str]) -> str:
    return options[int(r.integers(len(options)))]


def angle_words(deg: int, r: np.random.Generator) -> str:
    """'ninety degrees' or '90 degrees' (digits for the angles in the lexicon)."""
    deg = int(deg)
    if str(deg) in lexicon() and r.random() < 0.3:
        return f"{deg} degrees"
    return f"{number_words(deg)} degrees"


def angle_adjective(deg: int, r: np.random.Generator) -> str:
    """'ninety degree' or '90 degree', as in 'a ninety degree turn'."""
    return angle_words(deg, r)[: -len("s")]


# The direction of a turn seen from above: a left turn is counterclockwise.
CLOCKWISE = {"left": "counterclockwise", "right": "clockwise"}


def turn_phrases(side: str, deg: int, r: np.random.Generator) -> list[str]:
    """Ways to finish 'turns ...' that name the side and the angle: 'to the left by ninety degrees',
    'left ninety degrees', 'a quarter of the way around to the left', 'clockwise by 90 degrees'."""
    side = checked_side(side)
    clock = CLOCKWISE[side]
    angle = lambda: angle_words(deg, r)  # noqa: E731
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
    side = checked_side(side)
    clock = CLOCKWISE[side]
    phrases = [f"a {angle_adjective(deg, r)} turn to the {side}/NOUN",
               f"a turn of {angle_words(deg, r)} to the {side}/NOUN",
               f"a {side}/ADJ turn of {angle_words(deg, r)}", f"a {angle_adjective(deg, r)} turn {clock}"]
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


def shuffled(r: np.random.Generator, options: Sequence[str]) -> list[str]:
    return [options[i] for i in r.permutation(len(options))]


def checked_side(side) -> str:
    if side not in ("left", "right"):
        raise CaptionError(f"side must be 'left' or 'right', got {side!r}")
    return side


def choice(params: dict, key: str, allowed: Iterable):
    if key not in params:
        raise CaptionError(f"params lack {key!r} (have {sorted(params)})")
    value = params[key]
    allowed = tuple(allowed)
    if value not in allowed:
        raise CaptionError(f"params[{key!r}] = {value!r}, expected one of {allowed}")
    return value


def count_param(params: dict, key: str, low: int, high: int) -> int:
    if key not in params:
        raise CaptionError(f"params lack {key!r} (have {sorted(params)})")
    value = params[key]
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not low <= value <= high:
        raise CaptionError(f"params[{key!r}] = {value!r}, expected an int in {low}..{high}")
    return int(value)


def limb(side: str, r, singular: str, plural: str) -> str:
    """'the left hand', '{poss} left arm', 'both hands', 'both of {poss} arms'."""
    if side == "both":
        return pick(r, [f"both {plural}", f"both {plural}", f"both of {{poss}} {plural}"])
    return f"{pick(r, ['the', '{poss}'])} {side}/ADJ {singular}"


def with_limb(side: str, r, singular: str, plural: str) -> str:
    """'with the left hand', 'using {poss} left arm', 'with the left' (one side), 'with both hands'."""
    options = [f"with {limb(side, r, singular, plural)}", f"with {limb(side, r, singular, plural)}",
               f"using {limb(side, r, singular, plural)}"]
    if side != "both":
        options.append(f"with the {side}/NOUN")
    return pick(r, options)


# Gerunds stay short: a composition joins two actions in one caption of at most MAX_CAPTION_WORDS words.
GERUND_WORDS = 8


def fitting(templates, tries: int = 8, limit: int = GERUND_WORDS) -> list[str]:
    """One text of at most `limit` words from each template (a function drawing a text: it draws again, up
    to `tries` times, while the text is longer), without repeats. Word counts are the same for either side,
    so the draws of mirrored params stay in step."""
    texts = []
    for template in templates:
        for _ in range(tries):
            text = " ".join(template().split())
            if len(text.split()) <= limit:
                texts.append(text)
                break
    return list(dict.fromkeys(texts))


def short(texts, limit: int = GERUND_WORDS) -> list[str]:
    """The distinct texts of at most `limit` words, in order, spaces normalised (word counts are the same
    for either side, so the gerunds of mirrored params stay in step)."""
    return list(dict.fromkeys(" ".join(t.split()) for t in texts if len(t.split()) <= limit))


def short_turns(side: str, deg: int, r: np.random.Generator) -> tuple[list[str], list[str]]:
    """(turn phrases of at most 4 words without "turning", turn nouns of at most 6 words), each shuffled:
    the turns of a walk's or a run's gerunds (word counts are the same for either side)."""
    turns = [t for t in shuffled(r, turn_phrases(side, deg, r)) if len(t.split()) <= 4 and "turning" not in t]
    nouns = [n for n in shuffled(r, turn_nouns(side, deg, r)) if len(n.split()) <= 6]
    return turns, nouns


def turning_gerunds(gaits: Sequence[str], frames: Sequence[str], turns: Sequence[str],
                    nouns: Sequence[str]) -> list[str]:
    """Gerunds of a gait that turns: for gait k, every frame ("{g} and turning {t}") with the next turn
    phrases in turn, then "{gait} and making {noun k}" (while there are nouns)."""
    candidates = []
    for k, gait in enumerate(gaits):
        candidates += [frame.format(g=gait, t=turns[(k * len(frames) + f) % len(turns)])
                       for f, frame in enumerate(frames)]
        candidates += [f"{gait} and making {n}" for n in nouns[k:k + 1]]
    return candidates


class Phrasings(NamedTuple):
    """A family's candidate templates for one set of params: sentences (predicates, or sentences
    with `{subj}`, finite verbs in the third person singular) and short phrases (no placeholders)."""

    sentences: list
    phrases: list


# Speed and direction words of the locomotion families.
SPEED_PRE = {"slow": ["slowly"], "normal": ["", "steadily"], "fast": ["quickly", "briskly"]}
SPEED_ADV = {"slow": ["slowly", "at a slow pace", "at a leisurely pace", "with slow steps"],
             "normal": ["", "steadily", "at a normal pace", "at a steady pace", "at a regular pace"],
             "fast": ["quickly", "fast", "briskly", "at a fast/ADJ pace", "at a brisk pace", "with quick steps"]}
SPEED_FRONT = {"slow": ["slowly", "at a slow pace", "at a leisurely pace", "with slow steps"],
               "normal": ["at a steady pace", "at a normal pace", "steadily"],
               "fast": ["quickly", "at a brisk pace", "with quick steps", "at a fast/ADJ pace"]}
SPEED_ADJ = {"slow": ["slow", "leisurely"], "normal": ["", "steady", "normal"], "fast": ["quick", "fast/ADJ", "brisk"]}
DIRECTION = {"forward": ["forward", "ahead", "forwards"], "backward": ["backward", "backwards"]}

# Frames for long sentences, true of every clip of most families: clips start and end calm, standing;
# locomotion comes to a stop (families with other frames define `caption_frames`).
START_STANDING = ["from a standing position,", "starting from a standing position,", "from standing,"]
END_STOP = ["and then comes to a stop", "before coming to a stop", "and then stops"]
END_STILL = ["and then stands still", "before standing still again", "and then stands still again"]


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
    "CLOCKWISE", "DIRECTION", "END_STILL", "END_STOP", "FORMS", "GERUND_WORDS", "IMPERATIVE_POSSESSIVES",
    "MAX_CAPTION_WORDS", "ONES", "PLURAL_SUBJECTS", "POS_TAGS", "PRONOUNS", "SPEED_ADJ", "SPEED_ADV", "SPEED_FRONT",
    "SPEED_PRE", "START_STANDING", "SUBJECTS", "TENS", "CaptionError", "Phrasings", "angle_adjective", "angle_words",
    "checked_side", "choice", "count_noun", "count_param", "count_times", "fitting", "lexicon", "lexicon_sources",
    "limb", "merge_lexicons", "number", "number_words", "parse_lexicon", "pick", "render", "short", "short_turns",
    "shuffled", "tag", "third_person", "turn_nouns", "turn_phrases", "turning_gerunds", "with_limb", "words_of",
]
