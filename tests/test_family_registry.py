"""The family registries: the specs (t2lm_jax/families/) and the corpus action modules
(t2lm_jax/corpus/actions/) hold the same names, every action module follows the contract of
t2lm_jax/corpus/FAMILIES.md, and the merged caption lexicon lists every word once."""

from importlib import resources

import numpy as np
import pytest

from t2lm_jax import corpus
from t2lm_jax.corpus import phrasing
from t2lm_jax.corpus.actions import REQUIRED, check_registry, module_names, registry
from t2lm_jax.corpus.body import Body
from t2lm_jax.errors import T2LMError
from t2lm_jax.families import family_names, specs


def test_the_corpus_registry_follows_the_specs():
    assert list(registry()) == list(specs()) == list(family_names()) == sorted(specs())
    assert set(family_names()) <= set(module_names())
    assert list(corpus.families()) == list(specs())
    assert all(corpus.families()[name] is module.generate for name, module in registry().items())


@pytest.mark.parametrize("name", list(family_names()))
def test_every_action_module_defines_the_contract(name):
    module = registry()[name]
    assert all(hasattr(module, attribute) for attribute in REQUIRED)
    assert module.FAMILY == name
    assert callable(module.generate) and callable(module.phrasings)
    assert isinstance(module.KEYWORDS, frozenset) and module.KEYWORDS
    assert all(isinstance(word, str) for word in module.KEYWORDS)
    assert isinstance(getattr(module, "LEXICON", ""), str)
    # A generator's params carry the spec's attributes; its captions come from its phrasings.
    body = Body.sample(np.random.default_rng(1))
    sample = module.generate(np.random.default_rng(0), body)
    assert sample.family == name
    assert set(specs()[name].attributes) <= set(sample.params)
    phrasings = module.phrasings(dict(sample.params), np.random.default_rng(0))
    assert isinstance(phrasings, phrasing.Phrasings) and phrasings.sentences and phrasings.phrases
    if hasattr(module, "caption_frames"):
        starts, ends = module.caption_frames(dict(sample.params))
        assert starts and ends


def test_a_spec_without_a_module_is_named(monkeypatch):
    import t2lm_jax.corpus.actions as actions

    monkeypatch.setattr("t2lm_jax.families.family_names", lambda: ("walk", "moonwalk"))
    actions._registry.cache_clear()
    try:
        with pytest.raises(T2LMError, match="moonwalk"):
            actions.registry()
    finally:
        monkeypatch.undo()
        actions._registry.cache_clear()
    assert "walk" in actions.registry()


def test_a_word_listed_twice_raises_naming_the_word_and_both_places():
    # Two sources may agree on a word (families are written independently); they may not disagree.
    agreed = phrasing.merge_lexicons([("one.txt", "happily = ADV\n"), ("two.txt", "happily = ADV\n")])
    assert agreed == {"happily": ("happily", ("ADV",))}
    with pytest.raises(ValueError, match=r"'wave'.*lexicon\.txt:2.*actions/wave\.py LEXICON:1"):
        phrasing.merge_lexicons([("t2lm_jax/corpus/lexicon.txt", "a = DET\nwave = NOUN,VERB\n"),
                                 ("t2lm_jax/corpus/actions/wave.py LEXICON", "wave = VERB\n")])
    with pytest.raises(ValueError, match=r"'hop'.*one\.txt:1.*one\.txt:3"):
        phrasing.merge_lexicons([("one.txt", "hop = VERB\n# a comment\nhop = NOUN\n")])
    with pytest.raises(ValueError, match="MOVE"):
        phrasing.merge_lexicons([("one.txt", "hop = MOVE\n")])
    merged = phrasing.merge_lexicons([("one.txt", "hops hop VERB,NOUN\n\n# comment\n"), ("two", "")])
    assert merged == {"hops": ("hop", ("VERB", "NOUN"))}


def test_the_lexicon_merges_the_package_file_and_every_action_module():
    places = [place for place, _ in phrasing.lexicon_sources()]
    assert places[0] == "t2lm_jax/corpus/lexicon.txt"
    assert places[1:] == [f"t2lm_jax/corpus/actions/{name}.py LEXICON" for name in registry()]
    assert resources.files("t2lm_jax.corpus").joinpath("lexicon.txt").is_file()
    table = phrasing.lexicon()  # no word listed twice in one source or with two meanings
    assert table == phrasing.merge_lexicons(phrasing.lexicon_sources())
    assert table["walks"] == ("walk", ("VERB",)) and table["left"] == ("left", ("ADV", "ADJ", "NOUN"))
    assert phrasing.third_person()["walks"] == "walk" and "walking" not in phrasing.third_person()


def test_every_action_module_has_a_spec():
    # Strict: a module of t2lm_jax/corpus/actions/ without a spec (or the other way round) is named.
    check_registry()
