"""Caption phrasing of the procedural starter corpus: every template renders, every caption says its
parameters (read back from the text the way a person would), the forms come in their fixed proportions
with verb agreement, and mirroring (left-right swapped motions) swaps every side word so that the
captions of a mirrored sample are those of the sample with its sides swapped.
"""

import re

import numpy as np
import pytest

from t2lm_jax.data import humanml3d as hml
from t2lm_jax.corpus import build as sc
from t2lm_jax.corpus import captions as caps
from t2lm_jax.corpus import phrasing
from t2lm_jax.corpus.actions import registry
from t2lm_jax.corpus.body import ActionSample, Body
from test_starter_corpus import COUNT_WORDS, GRID, SIDE_WORDS, expected_words, grid_params, parse_angle  # noqa: F401

SIDE_KEYS = ("side", "hand", "foot", "leg", "arms", "turn_side")
SIDED_FAMILIES = ("walk", "walk_sideways", "run", "turn", "side_step", "hop", "wave", "raise_arms", "punch", "kick",
                  "stretch")
# Families whose count the captions must state (key of the count), and the others that may state one.
COUNT_KEY = {"jump": "count", "hop": "count", "squat": "count", "clap": "count", "punch": "count", "kick": "count",
             "wave": "count", "bow": "count", "raise_arms": "count", "side_step": "steps"}
OPTIONAL_COUNT_KEY = {"walk": "steps", "walk_sideways": "steps"}


def random_params(family, r):
    """Parameters drawn from the domains of FAMILIES.md."""
    def c(options):
        return options[int(r.integers(len(options)))]

    side = c(["left", "right"])
    if family == "walk":
        path = c(["straight", "circle", "turn"])
        deg = {"straight": 0, "turn": c([45, 90, 135, 180]), "circle": int(r.integers(27, 37)) * 10}[path]
        return dict(direction=c(["forward", "backward"]), speed=c(["slow", "normal", "fast"]), path=path,
                    turn_side=None if path == "straight" else side, turn_deg=deg, steps=int(r.integers(3, 19)))
    if family == "walk_sideways":
        return dict(side=side, speed=c(["slow", "normal", "fast"]), steps=2 * int(r.integers(2, 8)))
    if family == "run":
        path = c(["straight", "turn"])
        return dict(speed=c(["jog", "run", "sprint"]), path=path, turn_side=side if path == "turn" else None,
                    turn_deg=c([45, 90, 135, 180]) if path == "turn" else 0)
    if family == "jump":
        kind = c(["in_place", "forward"])
        return dict(kind=kind, count=int(r.integers(1, 4)), height=c(["low", "high"]),
                    distance_m=0.0 if kind == "in_place" else round(float(r.uniform(0.4, 3.0)), 2))
    if family == "turn":
        return dict(side=side, angle_deg=c([45, 90, 135, 180, 270, 360]))
    if family == "side_step":
        return dict(side=side, steps=int(r.integers(1, 5)))
    if family == "hop":
        return dict(foot=side, count=int(r.integers(2, 7)), direction=c(["in_place", "forward"]))
    if family == "squat":
        return dict(count=int(r.integers(1, 4)), depth=c(["shallow", "deep"]), arms=c(["forward", "down"]))
    if family == "sit":
        return dict(kind=c(["sit_down", "stand_up", "sit_down_and_stand_up"]))
    if family == "wave":
        return dict(hand=c(["left", "right", "both"]), count=int(r.integers(2, 6)))
    if family == "raise_arms":
        return dict(arms=c(["left", "right", "both"]), direction=c(["up", "forward", "sideways"]),
                    count=int(r.integers(1, 3)))
    if family == "clap":
        return dict(count=int(r.integers(2, 9)), position=c(["front", "overhead"]))
    if family == "punch":
        hand = c(["left", "right", "alternate"])
        return dict(hand=hand, count=int(r.integers(2 if hand == "alternate" else 1, 7)))
    if family == "kick":
        return dict(leg=side, count=int(r.integers(1, 4)), height=c(["low", "high"]), direction=c(["forward", "side"]))
    if family == "bow":
        return dict(depth=c(["slight", "deep"]), count=int(r.integers(1, 3)))
    if family == "stretch":
        kind = c(["arms_up", "side_bend", "toe_touch"])
        return dict(kind=kind, side=side if kind == "side_bend" else None)
    raise KeyError(family)


def mirror_params(params):
    swap = {"left": "right", "right": "left"}
    return {k: swap.get(v, v) if k in SIDE_KEYS else v for k, v in params.items()}


def sample_params():
    """(family, params) over the test grid and random draws."""
    r = np.random.default_rng(7)
    for family in GRID:
        for params in grid_params(family):
            yield family, params
        for _ in range(30):
            yield family, random_params(family, r)


# ----------------------------------------------------------------------------------------------------
# Reading a caption back
# ----------------------------------------------------------------------------------------------------

NUMBERS = {w: i for i, w in enumerate(phrasing.ONES) if i} | {w: 10 * i for i, w in enumerate(phrasing.TENS) if w != "_"}
ACTION_NOUNS = {"jump", "jumps", "leap", "leaps", "hop", "hops", "squat", "squats", "bend", "bends", "clap", "claps",
                "punch", "punches", "kick", "kicks", "bow", "bows", "wave", "waves", "step", "steps", "sidestep",
                "sidesteps"}
MODIFIERS = {"small", "low", "little", "high", "big", "deep", "shallow", "half", "slight", "full", "quick", "fast",
             "brisk", "slow", "leisurely", "steady", "normal", "sideways", "side", "front", "alternating", "hand", "knee",
             "left", "right", "single", "separate"}


def words(text):
    return re.findall(r"[a-z0-9]+", text.lower())


def number_value(word):
    return int(word) if word.isdigit() else NUMBERS.get(word)


def stated_counts(text):
    """The counts a caption states, each as the set of values it allows ('several' -> {4, 5, 6})."""
    ws, joined, found = words(text), " ".join(words(text)), []
    for phrase, values in (("a couple of times", {2}), ("a few times", {3}), ("several times", {4, 5, 6}),
                           ("one time", {1})):
        found += [values] * joined.count(phrase)
    found += [{1}] * ws.count("once") + [{2}] * ws.count("twice")
    skip = set()
    for i, w in enumerate(ws):
        if i in skip:
            continue
        if w == "one" and ws[i + 1:i + 2] == ["time"]:
            continue  # "one time", counted above
        value = 1 if w in ("a", "an") else number_value(w)
        if value is None:
            continue
        j = i + 1  # a number phrase of an angle ("one hundred and thirty five degrees") is no count
        while j < len(ws) and (ws[j] in NUMBERS or ws[j] in ("hundred", "and") or ws[j].isdigit()):
            j += 1
        if j < len(ws) and ws[j] in ("degree", "degrees"):
            skip.update(range(i, j))
            continue
        k = i + 1
        while k < len(ws) and ws[k] in MODIFIERS:
            k += 1
        if k < len(ws) and (ws[k] in ACTION_NOUNS or (ws[k] == "times" and w not in ("a", "an"))):
            found.append({value})
    return found


def side_words(text):
    """{'left', 'right'}: the sides a caption names ('counterclockwise' is a left turn)."""
    present = set(words(text))
    return {side for side, names in SIDE_WORDS.items() if present & names}


def check_states_params(family, params, caption):
    """What a reader takes from `caption` agrees with `params` (and says the parameters that matter)."""
    text = caption.caption
    message = (family, params, text)
    assert {t.rpartition("/")[0] for t in caption.tokens} & registry()[family].KEYWORDS, message
    present = set(words(text))
    for group in expected_words(family, params):
        assert present & group, message + (group,)
    sides = [params.get(k) for k in SIDE_KEYS if params.get(k) is not None]
    if any(s in ("left", "right") for s in sides):
        assert side_words(text) == {s for s in sides if s in ("left", "right")}, message
    elif "alternate" in sides:
        assert side_words(text) in (set(), {"left", "right"}), message
    else:
        assert not side_words(text), message  # "both", or no side at all
    counts = stated_counts(text)
    key = COUNT_KEY.get(family) or OPTIONAL_COUNT_KEY.get(family)
    if key:
        for values in counts:
            assert params[key] in values, message + (counts,)
        if family in COUNT_KEY and not (family == "raise_arms" and params["count"] == 1):
            assert counts, message
    if family == "turn" or params.get("path") == "turn":
        deg = params.get("angle_deg") or params["turn_deg"]
        if deg in (45, 90, 135, 180, 270, 360):
            assert parse_angle(text) == deg, message
    if params.get("path") == "circle":
        assert "full" not in present or params["turn_deg"] >= 340, message  # "a full circle" only if it is one
    assert len(caption.tokens) <= phrasing.MAX_CAPTION_WORDS, message


def test_the_reader_reads_counts_and_angles():
    assert stated_counts("a person waves the left hand three times.") == [{3}]
    assert stated_counts("someone turns left by one hundred and thirty five degrees, twice.") == [{2}]
    assert stated_counts("two small side kicks with the left leg") == [{2}]
    assert stated_counts("a deep squat") == [{1}] and stated_counts("hops a few times") == [{3}]
    assert stated_counts("takes a seat on a chair") == [] and stated_counts("claps 4 times") == [{4}]
    assert parse_angle("makes a 90 degree turn to the right") == 90
    assert parse_angle("a half turn clockwise") == 180 and parse_angle("turns three quarters of the way around") == 270
    assert parse_angle("turns left ninety degrees") == 90 and parse_angle("a full rotation to the left") == 360
    assert side_words("turns clockwise") == {"right"} and side_words("moves leftward") == {"left"}


# ----------------------------------------------------------------------------------------------------
# Templates, truth, forms
# ----------------------------------------------------------------------------------------------------


def test_every_template_renders_in_every_form_for_random_params():
    for family, params in sample_params():
        for seed in range(4):
            phrasings = registry()[family].phrasings(dict(params), np.random.default_rng(seed))
            for template in phrasings.sentences:
                for form in ("subject", "pronoun", "imperative"):
                    caption = phrasing.tag(phrasing.render(template, form, np.random.default_rng(seed)))
                    assert len(caption.tokens) == len(caption.caption.split())
            for template in phrasings.phrases:
                phrasing.tag(phrasing.render(template, "phrase", np.random.default_rng(seed)))
            starts, ends = caps.frames_for(family, params)
            for frame in starts + ends:
                phrasing.tag(frame)


def test_every_caption_states_its_params():
    for family, params in sample_params():
        for seed in range(3):
            sample = ActionSample(family, params, None)
            captions = caps.captions_for(sample, np.random.default_rng(seed))
            assert len(captions) == caps.CAPTIONS_PER_MOTION and len({c.caption for c in captions}) == 6
            for caption in captions:
                check_states_params(family, params, caption)


def test_a_wrong_caption_is_caught():
    # The check can fail: a left wave read as right, a wrong count, a wrong angle, a missing side.
    wave = {"hand": "left", "count": 3}
    for text in ("a person waves the right hand three times", "a person waves the left hand twice",
                 "a person waves three times", "a person waves the left hand several times"):
        with pytest.raises(AssertionError):
            check_states_params("wave", wave, phrasing.tag(text))
    check_states_params("wave", wave, phrasing.tag("a person waves the left hand three times"))
    with pytest.raises(AssertionError):
        check_states_params("turn", {"side": "right", "angle_deg": 180}, phrasing.tag("someone makes a quarter turn clockwise"))
    with pytest.raises(AssertionError):
        check_states_params("turn", {"side": "right", "angle_deg": 90}, phrasing.tag("someone turns counterclockwise"))


def subject_of(caption):
    """The subject a caption starts with (or has after its first comma), or None."""
    text = caption.caption
    subjects = sorted(list(phrasing.SUBJECTS) + list(phrasing.PRONOUNS), key=len, reverse=True)
    for start in [0] + [m.end() + 1 for m in re.finditer(",", text)][:1]:
        for subject in subjects:
            if text[start:].startswith(subject + " "):
                return subject
    return None


def finite_third_person(caption):
    return [t for t, w in zip(caption.tokens, caption.caption.rstrip(".").replace(",", "").split())
            if w.lower() in phrasing.third_person() and t.endswith("/VERB")]


def test_forms_come_in_fixed_proportions_with_verb_agreement():
    counts = {"subject": 0, "pronoun": 0, "imperative": 0, "phrase": 0}
    they = 0
    for family, params in sample_params():
        captions = caps.captions_for(ActionSample(family, params, None), np.random.default_rng(3))
        for slot, caption in enumerate(captions):
            subject = subject_of(caption)
            form = caps.CAPTION_FORMS[slot]
            if form in ("subject", "pronoun"):
                assert subject in (phrasing.SUBJECTS if form == "subject" else phrasing.PRONOUNS), caption
            elif form == "imperative":
                assert subject is None, caption
            elif form == "phrase":
                assert subject is None and not finite_third_person(caption), caption
                counts["phrase"] += 1
                continue
            if form != "long":
                counts[form] += 1
            if subject is None:  # imperative: base verb forms
                assert caption.tokens and not finite_third_person(caption), caption
                assert any(t.endswith("/VERB") for t in caption.tokens), caption
                assert not re.search(r"\b(his|her|their)\b", caption.caption), caption
            elif subject == "they":
                they += 1
                assert not finite_third_person(caption), caption
            else:  # "he waves", "a person waves"
                assert finite_third_person(caption), caption
    total = sum(counts.values())
    assert counts["subject"] == 2 * counts["imperative"] == 2 * counts["pronoun"] == 2 * counts["phrase"], counts
    assert counts["subject"] / total == 0.4 and they > 0


def test_imperatives_and_plural_subjects_agree():
    walk = ActionSample("walk", {"direction": "backward", "speed": "slow", "path": "straight", "turn_side": None,
                                 "turn_deg": 0, "steps": 6}, None)
    texts = {c.caption for seed in range(40) for c in caps.captions_for(walk, np.random.default_rng(seed))}
    assert any(t.startswith(("walk backward", "slowly walk", "back ")) for t in texts), sorted(texts)
    wave = ActionSample("wave", {"hand": "right", "count": 2}, None)
    texts = {c.caption for seed in range(60) for c in caps.captions_for(wave, np.random.default_rng(seed))}
    assert any(t.startswith("they wave") for t in texts) and any(t.startswith("wave your right hand") for t in texts)
    assert any(t.startswith(("he waves", "she waves")) for t in texts)
    caption = phrasing.tag(phrasing.render("{subj} waves {poss} right/ADJ hand twice, then turns left/ADV", "imperative",
                                   np.random.default_rng(0)))
    assert caption.caption in ("wave your right hand twice, then turn left.", "wave the right hand twice, then turn left.")
    assert caption.tokens[0] == "wave/VERB" and "turn/VERB" in caption.tokens


def test_paraphrases_cover_synonyms_word_orders_and_lengths():
    texts = []
    for seed in (5, 6, 7):
        for family, params in sample_params():
            texts += [c.caption for c in caps.captions_for(ActionSample(family, params, None), np.random.default_rng(seed))]
    vocabulary = {w for t in texts for w in words(t)}
    for word in ("stroll", "strolls", "march", "jogs", "sprints", "dashes", "races", "leaps", "bounds", "pivots", "rotates",
                 "spins", "quarter", "half", "clockwise", "counterclockwise", "sidesteps", "shuffles", "bounces",
                 "crouches", "takes", "seat", "rises", "greets", "hello", "goodbye", "lifts", "holds", "applauds",
                 "jabs", "strikes", "hits", "boxes", "kicks", "bows", "touches", "leftward", "rightward", "he", "she", "they",
                 "your", "ninety", "90", "twice", "couple", "few", "several"):
        assert word in vocabulary, word
    assert any(t.startswith("with the left") for t in texts)  # adverbials before the verb
    assert any(t.startswith("from a standing position") for t in texts)  # long frames
    assert any(len(t.split()) <= 4 for t in texts) and any(len(t.split()) >= 16 for t in texts)


def test_long_frames_are_true_for_the_family():
    starts, ends = caps.frames_for("sit", {"kind": "stand_up"})
    assert all("seated" in s for s in starts) and all("seated" not in e for e in ends)
    starts, ends = caps.frames_for("sit", {"kind": "sit_down"})
    assert all("standing" in s for s in starts) and all("seated" in e for e in ends)
    assert all("stop" in e for e in caps.frames_for("walk", {})[1])
    assert all("still" in e for e in caps.frames_for("wave", {})[1])
    sit = ActionSample("sit", {"kind": "stand_up"}, None)
    for seed in range(30):
        for caption in caps.captions_for(sit, np.random.default_rng(seed)):
            assert "from a standing" not in caption.caption and "from standing" not in caption.caption


def test_captions_are_deterministic_for_a_seed():
    for family, params in list(sample_params())[::7]:
        sample = ActionSample(family, params, None)
        first = caps.captions_for(sample, np.random.default_rng([4, 2, 1]))
        assert first == caps.captions_for(sample, np.random.default_rng([4, 2, 1]))
        assert caps.captions_for(sample, np.random.default_rng(1), count=3) == caps.captions_for(
            sample, np.random.default_rng(1))[:3]
    generated = sc.generate_procedural(3, "clap", 11)
    assert generated.captions == sc.generate_procedural(3, "clap", 11).captions
    assert generated.captions != sc.generate_procedural(4, "clap", 11).captions
    assert generated.captions != sc.generate_procedural(3, "clap", 12).captions


def test_vocabulary_over_400_motions(capsys):
    # The families this file was written with (GRID), 24 per unit of weight: 408 motions, walk twice as many.
    actions = {name: registry()[name] for name in GRID}
    jobs = sc.procedural_jobs(actions, per_family=24, per_pair=0)
    assert len(jobs) == 17 * 24
    vocabulary, lemmas, texts = set(), set(), set()
    for _, family, k in jobs:  # generate_procedural's streams, without realising the joints
        rng = np.random.default_rng([0, sc.stream_of(family), k])
        body = Body.sample(rng)
        sample = actions[family].generate(rng, body)
        for caption in caps.captions_for(sample, np.random.default_rng([0, sc.stream_of(family), k, 1])):
            vocabulary.update(words(caption.caption))
            lemmas.update(t.rpartition("/")[0] for t in caption.tokens)
            texts.add(caption.caption)
    with capsys.disabled():
        print(f"\n{len(jobs)} procedural motions: {len(vocabulary)} distinct caption words, {len(lemmas)} distinct "
              f"lemmas, {len(texts)} distinct captions (before the paraphrases: 205 words, 174 lemmas, 1133)")
    assert len(vocabulary) >= 330 and len(lemmas) >= 240 and len(texts) >= 2200


# ----------------------------------------------------------------------------------------------------
# Mirroring
# ----------------------------------------------------------------------------------------------------


def has_side(params):
    return any(params.get(k) in ("left", "right") for k in SIDE_KEYS)


def test_mirrored_captions_are_the_captions_of_the_mirrored_sample():
    checked = 0
    for family, params in sample_params():
        if not has_side(params):
            continue
        assert family in SIDED_FAMILIES
        mirrored_params = mirror_params(params)
        for seed in range(4):
            captions = caps.captions_for(ActionSample(family, params, None), np.random.default_rng(seed))
            mirrored = [c.mirrored() for c in captions]
            # Same random draws with the sides swapped: the very same captions, text and tokens.
            assert mirrored == caps.captions_for(ActionSample(family, mirrored_params, None), np.random.default_rng(seed))
            for before, after in zip(captions, mirrored):
                check_states_params(family, mirrored_params, after)
                with pytest.raises(AssertionError):
                    check_states_params(family, params, after)  # the sides did change
                assert after.mirrored() == before
            checked += 1
    assert checked > 500


def test_captions_without_a_side_mirror_to_true_captions():
    for family, params in sample_params():
        if has_side(params):
            continue
        captions = caps.captions_for(ActionSample(family, params, None), np.random.default_rng(2))
        for caption in captions:
            mirrored = caption.mirrored()
            check_states_params(family, params, mirrored)
            if params.get("hand") != "alternate":
                assert mirrored == caption


def test_chain_captions_mirror_with_their_samples():
    samples = [ActionSample("walk", {"direction": "forward", "speed": "slow", "path": "turn", "turn_side": "left",
                                     "turn_deg": 90, "steps": 9}, None),
               ActionSample("kick", {"leg": "right", "count": 2, "height": "high", "direction": "side"}, None),
               ActionSample("wave", {"hand": "left", "count": 3}, None)]
    mirrored = [ActionSample(s.family, mirror_params(s.params), None) for s in samples]
    for seed in range(10):
        captions = caps.chain_caption(samples, np.random.default_rng(seed))
        assert [c.mirrored() for c in captions] == caps.chain_caption(mirrored, np.random.default_rng(seed))


def test_mirrored_text_and_tokens_stay_in_step():
    for family, params in sample_params():
        for caption in caps.captions_for(ActionSample(family, params, None), np.random.default_rng(6)):
            mirrored = caption.mirrored()
            assert mirrored.mirrored() == caption
            text_words = mirrored.caption.rstrip(".").replace(",", "").split()
            assert len(text_words) == len(mirrored.tokens)
            for word, token in zip(text_words, mirrored.tokens):
                lemma, allowed = phrasing.lexicon()[word.lower()]
                assert token.rpartition("/")[0] == lemma and token.rpartition("/")[2] in allowed, (mirrored, word)


SIDE_PATTERN = re.compile(r"left|right|clockwise")


def test_every_side_word_of_the_lexicon_is_swapped():
    side_words_ = [w for w in phrasing.lexicon() if SIDE_PATTERN.search(w)]
    assert {"left", "right", "leftward", "rightward", "clockwise", "counterclockwise"} <= set(side_words_)
    for word, (lemma, tags) in phrasing.lexicon().items():
        caption = hml.Caption(word, tuple(f"{lemma}/{tag}" for tag in tags))
        mirrored = caption.mirrored()
        if word in side_words_:
            partner = mirrored.caption
            assert partner != word and partner in phrasing.lexicon(), word
            assert phrasing.lexicon()[partner][1] == tags, word
            assert mirrored.tokens == tuple(f"{phrasing.lexicon()[partner][0]}/{tag}" for tag in tags), word
        else:
            assert mirrored == caption, word
    # Every word a caption uses that names a side is one of those.
    used = set()
    for family, params in sample_params():
        for caption in caps.captions_for(ActionSample(family, params, None), np.random.default_rng(1)):
            used.update(w for w in words(caption.caption) if SIDE_PATTERN.search(w))
    assert used <= set(side_words_) and {"leftward", "counterclockwise"} <= used


# ----------------------------------------------------------------------------------------------------
# Gerunds and parts (compositions: t2lm_jax/corpus/compose.py)
# ----------------------------------------------------------------------------------------------------

GERUND_FAMILIES = ("walk", "run", "walk_sideways", "side_step", "turn", "squat", "sit", "wave", "clap", "raise_arms",
                   "punch")
COMPOSED_LOWER = ("walk", "run", "walk_sideways", "side_step", "turn", "squat", "sit")
COMPOSED_UPPER = ("wave", "clap", "raise_arms", "punch")
MAX_GERUND_WORDS = 8


def seeded_sample(family, seed):
    return registry()[family].generate(np.random.default_rng([seed]), Body.sample(np.random.default_rng([seed, 1])))


def check_gerund_states_params(family, params, caption):
    """A gerund says what the captions say (`check_states_params`, with words or lemmas: "strolling" is a slow
    walk, "sprinting" a sprint), in at most MAX_GERUND_WORDS words."""
    text = caption.caption
    message = (family, params, text)
    lemmas_ = {t.rpartition("/")[0] for t in caption.tokens}
    assert lemmas_ & registry()[family].KEYWORDS, message
    present = set(words(text)) | lemmas_
    for group in expected_words(family, params):
        assert present & group, message + (group,)
    sides = [params.get(k) for k in SIDE_KEYS if params.get(k) is not None]
    if any(s in ("left", "right") for s in sides):
        assert side_words(text) == {s for s in sides if s in ("left", "right")}, message
    elif "alternate" in sides:
        assert side_words(text) in (set(), {"left", "right"}), message
    else:
        assert not side_words(text), message
    counts = stated_counts(text)
    key = COUNT_KEY.get(family) or OPTIONAL_COUNT_KEY.get(family)
    if key:
        for values in counts:
            assert params[key] in values, message + (counts,)
        if family in COUNT_KEY and not (family == "raise_arms" and params["count"] == 1):
            assert counts, message
    if family == "turn" or params.get("path") == "turn":
        assert parse_angle(text) == (params.get("angle_deg") or params["turn_deg"]), message
    if params.get("path") == "circle":
        assert "full" not in present or params["turn_deg"] >= 340, message
    assert len(caption.tokens) <= MAX_GERUND_WORDS, message


def test_gerunds_render_and_state_their_params():
    for family in GERUND_FAMILIES:
        module = registry()[family]
        for seed in range(30):
            params = seeded_sample(family, seed).params
            gerunds = module.gerunds(dict(params), np.random.default_rng(seed))
            assert len(set(gerunds)) >= 4, (family, params, gerunds)
            for gerund in gerunds:
                assert "{subj}" not in gerund and "{own}" not in gerund, (family, gerund)
                caption = phrasing.tag(phrasing.render(gerund, "phrase", np.random.default_rng(seed)))
                check_gerund_states_params(family, params, caption)
                for form in ("subject", "pronoun", "imperative"):
                    phrasing.tag(phrasing.render(gerund, form, np.random.default_rng(seed)))


def test_a_wrong_gerund_is_caught():
    for family, params, text in (("wave", {"hand": "left", "count": 3}, "waving the right hand three times"),
                                 ("wave", {"hand": "left", "count": 3}, "waving the left hand twice"),
                                 ("walk", {"direction": "forward", "speed": "slow", "path": "straight",
                                           "turn_side": None, "turn_deg": 0, "steps": 5}, "walking forward quickly"),
                                 ("turn", {"side": "left", "angle_deg": 180}, "making a quarter turn to the left"),
                                 ("squat", {"count": 2, "depth": "deep", "arms": "down"},
                                  "squatting halfway twice"),
                                 ("clap", {"count": 4, "position": "front"}, "clapping above the head four times")):
        with pytest.raises(AssertionError):
            check_gerund_states_params(family, params, phrasing.tag(text))


def test_gerunds_of_mirrored_params_are_mirrored():
    checked = 0
    for family in GERUND_FAMILIES:
        module = registry()[family]
        for seed in range(30):
            params = seeded_sample(family, seed).params
            if not has_side(params):
                continue
            mirrored_params = mirror_params(params)
            gerunds = module.gerunds(dict(params), np.random.default_rng(seed))
            mirrored = module.gerunds(dict(mirrored_params), np.random.default_rng(seed))
            assert len(gerunds) == len(mirrored), (family, params)
            for before, after in zip(gerunds, mirrored):
                for form in ("phrase", "subject"):
                    caption = phrasing.tag(phrasing.render(before, form, np.random.default_rng(seed)))
                    assert caption.mirrored() == phrasing.tag(phrasing.render(after, form, np.random.default_rng(seed)))
                check_gerund_states_params(family, mirrored_params,
                                           phrasing.tag(phrasing.render(after, "phrase", np.random.default_rng(seed))))
            checked += 1
    assert checked > 150


def test_parts_of_the_upper_families():
    arms = frozenset({"left_arm", "right_arm"})
    parts = {name: registry()[name].parts for name in COMPOSED_UPPER}
    assert parts["wave"]({"hand": "left", "count": 2}) == {"left_arm"}
    assert parts["wave"]({"hand": "right", "count": 3}) == {"right_arm"}
    assert parts["wave"]({"hand": "both", "count": 2}) == arms
    assert parts["clap"]({"count": 3, "position": "front"}) == arms
    assert parts["raise_arms"]({"arms": "left", "direction": "up", "count": 1}) == {"left_arm"}
    assert parts["raise_arms"]({"arms": "right", "direction": "forward", "count": 2}) == {"right_arm"}
    assert parts["raise_arms"]({"arms": "both", "direction": "sideways", "count": 1}) == arms
    # a punch brings both fists up into the guard, whichever hand strikes
    for hand in ("left", "right", "alternate"):
        assert parts["punch"]({"hand": hand, "count": 2}) == arms
    for name in COMPOSED_UPPER:
        for seed in range(30):
            sample = seeded_sample(name, seed)
            got = parts[name](dict(sample.params))
            assert isinstance(got, frozenset) and got and got <= {"left_arm", "right_arm", "head"}
            # the parts named are the ones the motion moves, and the others stay still
            from t2lm_jax.corpus.compose import part_weight

            for part in ("left_arm", "right_arm", "head"):
                moved = part_weight(sample.track, part).max() > 0.5
                if part in got:
                    assert moved, (name, sample.params, part)
                elif part != "head":
                    assert not moved, (name, sample.params, part)


def test_composition_captions_of_every_lower_and_upper_pair():
    from t2lm_jax.corpus.compose import composition_captions

    samples = {name: [seeded_sample(name, seed) for seed in range(10)] for name in COMPOSED_LOWER + COMPOSED_UPPER}
    for lower in COMPOSED_LOWER:
        for upper in COMPOSED_UPPER:
            for k in range(10):
                captions = composition_captions(samples[lower][k], samples[upper][k], registry()[lower],
                                                registry()[upper], np.random.default_rng([k, 7]))
                assert len(captions) == 6 and len({c.caption for c in captions}) == 6, (lower, upper)
                for caption in captions:
                    assert len(caption.tokens) <= phrasing.MAX_CAPTION_WORDS
                    lemmas_ = {t.rpartition("/")[0] for t in caption.tokens}
                    assert lemmas_ & registry()[lower].KEYWORDS and lemmas_ & registry()[upper].KEYWORDS, caption
                    assert ",," not in caption.caption, caption
