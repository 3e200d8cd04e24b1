"""Captions of procedural actions, with HumanML3D-style word/POS tokens.

`captions_for(sample, rng)` gives six differently phrased captions per `ActionSample`, each true to its
parameters (FAMILIES.md): side, count, direction, angle, depth, speed. The candidate templates come from
the family's action module (`phrasings(params, rng)`, found by `t2lm_jax.corpus.actions.registry()`);
they are rendered and tagged by `t2lm_jax.corpus.phrasing`. Captions come in fixed proportions of forms
(`CAPTION_FORMS`), so that a model trained on them meets the ways people write a request:

* third person with a noun subject, as most of HumanML3D: "a person slowly walks backward.",
  "with the left hand, someone waves twice.", "the man turns to the right by ninety degrees.";
* a pronoun subject: "he pivots a quarter of the way around to the left.", "they wave their right hand twice."
  (plural verb forms for "they");
* the imperative, with "your": "wave your right hand twice.", "turn left ninety degrees.";
* a long sentence in a frame that is true of every clip of the family (clips start and end calm; a
  family's `caption_frames(params)` where the default, from standing to standing still, is not true):
  "from a standing position, a woman jumps high forward twice, and then stands still.";
* a short noun or gerund phrase: "a quarter turn to the right.", "two high jumps forward.", "a deep squat.".

Within a form, templates vary the words (stroll / walk / march by speed, pivot / rotate / spin by angle,
"a quarter turn" for 90 degrees, "clockwise" for a right turn, ...) and the word order (adverbials
before or after the verb). `chain_caption(samples, rng)` joins the predicates (or phrases) of several
actions ("..., then ...").
"""

from __future__ import annotations

from types import ModuleType
from typing import Sequence

import numpy as np

from t2lm_jax.corpus import phrasing
from t2lm_jax.corpus.actions import registry
from t2lm_jax.corpus.phrasing import (
    CLOCKWISE,
    END_STILL,
    END_STOP,
    IMPERATIVE_POSSESSIVES,
    MAX_CAPTION_WORDS,
    PRONOUNS,
    START_STANDING,
    SUBJECTS,
    CaptionError,
    Phrasings,
    pick,
    render,
    shuffled,
    tag,
    words_of,
)
from t2lm_jax.data.humanml3d import Caption

# The form of caption k of a motion is CAPTION_FORMS[k % 6]: two in six have a noun subject, one in six
# a pronoun, one is an imperative, one a short phrase, and one ("long") is a sentence in a frame (its
# subject drawn as `_LONG_FORM_DRAW`: a noun 3/5, a pronoun 1/5, none 1/5). Third person stays the
# majority (about 63%), as in HumanML3D.
CAPTION_FORMS = ("subject", "subject", "imperative", "pronoun", "long", "phrase")
_LONG_FORM_DRAW = ("subject", "subject", "subject", "pronoun", "imperative")
CAPTIONS_PER_MOTION = 6

# A template that already says how the clip ends gets no end frame.
_END_STATE_WORDS = frozenset({"stand", "stands", "standing", "stop", "stops", "still", "seated"})


def action_module(family: str) -> ModuleType:
    """The action module of `family` (CaptionError for a family without one)."""
    table = registry()
    if family not in table:
        raise CaptionError(f"no caption templates for action family {family!r} (known: {sorted(table)})")
    return table[family]


def frames_for(family: str, params: dict) -> tuple[list, list]:
    """(start frames, end frames) that are true of every clip of `family` with `params`: the family's
    `caption_frames(params)`, by default from a standing position to standing still."""
    module = action_module(family)
    if hasattr(module, "caption_frames"):
        return module.caption_frames(dict(params))
    return list(START_STANDING), list(END_STILL)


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
    choice = pick(rng, options)
    if choice in ("start", "both"):
        template = f"{pick(rng, starts)} {{subj}} {template}"
    if choice in ("end", "both"):
        template = f"{template}, {pick(rng, ends)}"
    return template



def _phrasings(family: str, params: dict, rng: np.random.Generator) -> Phrasings:
    return action_module(family).phrasings(dict(params), rng)


def captions_for(sample, rng: np.random.Generator, count: int = CAPTIONS_PER_MOTION) -> list[Caption]:
    """`count` (default 6) distinct captions of an `ActionSample`, each stating its params.

    Caption k has the form `CAPTION_FORMS[k % 6]`; templates are drawn without repetition (a phrase
    slot falls back to a noun subject when the phrases run out), and no caption is longer than
    MAX_CAPTION_WORDS. Raises `CaptionError` for an unknown family or a parameter value the templates
    do not know.
    """
    templates = _phrasings(sample.family, sample.params, rng)
    frames = frames_for(sample.family, sample.params)
    sentences = shuffled(rng, templates.sentences)
    phrases = shuffled(rng, templates.phrases)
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
        caption = tag(render(_framed(template, frames, rng), pick(rng, _LONG_FORM_DRAW), rng))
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
            parts.append(pick(rng, options))
        joined = forms[(attempt + int(rng.integers(len(forms)))) % len(forms)].format(*parts)
        caption = tag(render(joined, form, rng))
        if caption.caption not in seen:
            seen.add(caption.caption)
            captions.append(caption)
            if len(captions) == count:
                return captions
    raise CaptionError(f"fewer than {count} distinct chain captions for {[s.family for s in samples]}")


def _phrase_tables(module: ModuleType) -> list:
    """The phrase tables of a module: its upper-case globals that are lists of strings, or dicts of them,
    with at least one entry of several words (value tables such as ("left", "right") are not phrases)."""
    def strings(value):
        return isinstance(value, (list, tuple)) and all(isinstance(s, str) for s in value)

    tables = []
    for name, value in vars(module).items():
        if not name.lstrip("_").isupper() or getattr(phrasing, name, None) is value:
            continue  # not a table, or a shared one imported from phrasing
        if isinstance(value, dict) and value and all(strings(v) for v in value.values()):
            options = list(value.values())
        elif strings(value) and value:
            options = [value]
        else:
            continue
        if any(" " in text for texts in options for text in texts):
            tables.extend(options)
    return tables


def template_texts() -> list[str]:
    """The literal text of every phrase table (phrasing, the caption and chain frames, and the tables of
    every action module), for the lexicon check; the family templates are checked by rendering them."""
    texts = []
    for table in [phrasing.SPEED_PRE, phrasing.SPEED_ADV, phrasing.SPEED_FRONT, phrasing.SPEED_ADJ,
                  phrasing.DIRECTION]:
        for options in table.values():
            texts.extend(options)
    for module in registry().values():
        for options in _phrase_tables(module):
            texts.extend(options)
    texts.extend(_CHAIN_FORMS[2] + _CHAIN_FORMS[3])
    texts.extend(START_STANDING + END_STOP + END_STILL)
    texts.extend(list(SUBJECTS) + list(PRONOUNS) + list(IMPERATIVE_POSSESSIVES) + list(CLOCKWISE.values()))
    for possessives in list(SUBJECTS.values()) + list(PRONOUNS.values()):
        texts.extend(possessives)
    return [t for t in texts if t]


__all__ = ["CAPTIONS_PER_MOTION", "CAPTION_FORMS", "CHAIN_CAPTION_FORMS", "action_module", "captions_for",
           "chain_caption", "frames_for", "template_texts"]
