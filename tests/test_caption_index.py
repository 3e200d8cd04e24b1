"""The caption index (t2lm_jax/models/caption_index.py): its scores against cosine similarity written out in
numpy, the greedy merge against a plain loop, the threshold's calibration against an exhaustive search, the
file's round trip and its damaged forms, and the corpus labels of a small starter-layout folder."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from t2lm_jax.errors import T2LMError
from t2lm_jax.models.caption_index import (INDEX_FILE, CaptionIndex, Understanding, build_caption_index,
                                           calibrate_threshold, caption_labels, merged_rows, read_caption_index)


def _unit_rows(rng, count, dim):
    rows = rng.normal(size=(count, dim)).astype(np.float32)
    return rows / np.linalg.norm(rows, axis=1, keepdims=True)


def _index(rng, count=40, dim=24, dims=24, merge_above=1.5, threshold=None):
    texts = [f"caption {number}" for number in range(count)]
    embeddings = _unit_rows(rng, count, dim)
    labels = {text: ("wave" if number % 2 else "walk", {"hand": "left"} if number % 2 else {})
              for number, text in enumerate(texts)}
    index = build_caption_index(texts, embeddings, labels, "minilm", "abc123", merge_above=merge_above, dims=dims)
    if threshold is not None:
        index = index.with_calibration(threshold, {"known_rate": 1.0})
    return index, texts, embeddings


def test_scores_in_the_full_space_are_the_cosine_similarities():
    rng = np.random.default_rng(0)
    index, texts, embeddings = _index(rng)
    queries = rng.normal(size=(5, 24)).astype(np.float32)  # not unit: the index normalises them
    unit = queries / np.linalg.norm(queries, axis=1, keepdims=True)
    reference = unit @ embeddings.T  # cosine, written out
    np.testing.assert_allclose(index.scores(queries), reference, atol=2e-3)  # float16 basis
    stored = CaptionIndex.load(index.save(_tmp(rng) / INDEX_FILE))
    np.testing.assert_allclose(stored.scores(queries), reference, atol=1.5e-2)  # + int8 rows: |error| <= 1/254 each


def _tmp(rng):
    import tempfile
    from pathlib import Path

    return Path(tempfile.mkdtemp(prefix=f"index{rng.integers(1 << 30)}"))


def test_scores_in_a_subspace_are_the_projection_formula():
    rng = np.random.default_rng(1)
    index, texts, embeddings = _index(rng, count=60, dim=32, dims=8)
    queries = _unit_rows(rng, 4, 32)
    centre = embeddings.mean(axis=0)
    _, _, directions = np.linalg.svd(embeddings - centre)
    basis = directions[:8]
    # q . c ~ q . mean + (q B^T) . ((c - mean) B^T): the caption's part outside the subspace is dropped
    reference = queries @ centre[:, None] + (queries @ basis.T) @ ((embeddings - centre) @ basis.T).T
    np.testing.assert_allclose(index.scores(queries), reference, atol=5e-3)
    assert index.basis.shape == (8, 32) and index.rows.shape == (60, 8)


def test_merging_keeps_the_rows_a_plain_loop_keeps():
    rng = np.random.default_rng(2)
    base = _unit_rows(rng, 30, 16)
    near = base[rng.integers(0, 30, 200)] + 0.05 * rng.normal(size=(200, 16)).astype(np.float32)
    rows = np.concatenate([base, near / np.linalg.norm(near, axis=1, keepdims=True)])[rng.permutation(230)]
    kept_reference = []
    for number, row in enumerate(rows):
        if all(float(rows[other] @ row) < 0.97 for other in kept_reference):
            kept_reference.append(number)
    for chunk in (7, 64, 1024):
        assert merged_rows(rows, 0.97, chunk=chunk).tolist() == kept_reference
    assert 30 <= len(kept_reference) < 230


def test_the_threshold_is_the_best_cut_found_by_trying_every_one():
    rng = np.random.default_rng(3)
    for trial in range(20):
        known = rng.normal(0.75, 0.08, size=int(rng.integers(20, 60)))
        outside = rng.normal(0.45 + 0.01 * trial, 0.1, size=int(rng.integers(20, 60)))
        chosen = calibrate_threshold(known, outside)
        candidates = np.unique(np.concatenate([known, outside]))
        best = None
        for cut in np.concatenate([[candidates[0] - 1], (candidates[1:] + candidates[:-1]) / 2, [candidates[-1] + 1]]):
            known_rate, outside_rate = (known >= cut).mean(), (outside < cut).mean()
            met = known_rate >= 0.95 and outside_rate >= 0.90
            right = (known >= cut).sum() + (outside < cut).sum()
            key = (met, right)
            if best is None or key > best:
                best = key
        assert (chosen["met"], round(chosen["known_rate"] * len(known) + chosen["outside_rate"] * len(outside))) \
            == (best[0], best[1])
        assert chosen["known_rate"] == pytest.approx((known >= chosen["threshold"]).mean())
        assert chosen["outside_rate"] == pytest.approx((outside < chosen["threshold"]).mean())


def test_separable_scores_get_a_threshold_between_them():
    chosen = calibrate_threshold([0.8, 0.9, 0.85], [0.3, 0.4, 0.5])
    assert 0.5 < chosen["threshold"] < 0.8 and chosen["met"]
    assert chosen["known_rate"] == 1.0 and chosen["outside_rate"] == 1.0
    with pytest.raises(T2LMError, match="both kinds"):
        calibrate_threshold([], [0.1])


def test_understand_gives_the_nearest_captions_and_the_verdict():
    rng = np.random.default_rng(4)
    index, texts, embeddings = _index(rng, threshold=0.9)
    queries = np.stack([embeddings[5], _unit_rows(rng, 1, 24)[0]])
    known, outside = index.understand(queries)
    assert known.nearest[0].caption == "caption 5" and known.nearest[0].similarity == pytest.approx(1.0, abs=2e-3)
    assert known.known is True and known.family == "wave" and known.nearest[0].attributes == {"hand": "left"}
    assert len(known.nearest) == 3 and known.nearest[0].similarity >= known.nearest[1].similarity
    assert outside.known is False and outside.score < 0.9
    assert known.note() is None and known.flag_line("sentence 1", "x") is None
    line = outside.flag_line("sentence 2", "a person swims.")
    assert line.startswith("sentence 2 'a person swims.' is outside what this model learned; nearest: 'caption ")
    assert Understanding.from_json(outside.to_json(), "here").nearest[0].caption == outside.nearest[0].caption
    assert Understanding.from_json({"text": "x"}, "here") is None
    with pytest.raises(T2LMError, match="here: not an understood_as entry"):
        Understanding.from_json({"understood_as": [{"similarity": 1}], "known": True}, "here")
    with pytest.raises(T2LMError, match="known must be"):
        Understanding.from_json({"understood_as": [], "known": "yes"}, "here")
    no_verdict = _index(rng)[0].understand(queries[:1])[0]
    assert no_verdict.known is None and no_verdict.flag_line("sentence 1", "x") is None


def test_the_file_round_trips_and_a_damaged_one_is_one_warning(tmp_path):
    rng = np.random.default_rng(5)
    index, texts, _ = _index(rng, threshold=0.61)
    path = index.save(tmp_path / INDEX_FILE)
    back = CaptionIndex.load(path)
    assert back.texts == index.texts and back.families == index.families and back.attributes == index.attributes
    assert back.threshold == 0.61 and back.calibration == {"known_rate": 1.0} and back.captions_total == 40
    assert read_caption_index(tmp_path, "minilm", "abc123").texts == index.texts
    assert read_caption_index(tmp_path / "missing") is None
    with pytest.warns(RuntimeWarning, match="text backbone 'minilm'"):
        assert read_caption_index(tmp_path, "clip:folder") is None
    content = path.read_bytes()
    for damaged in (b"", content[: len(content) // 2], bytes(rng.integers(0, 256, 300, dtype=np.uint8)),
                    content.replace(b"t2lm_jax.captions/1", b"t2lm_jax.captions/9")):
        path.write_bytes(damaged)
        with pytest.raises(T2LMError, match=f"{path}: not a caption index"):
            CaptionIndex.load(path)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            assert read_caption_index(tmp_path) is None
        assert len(caught) == 1 and str(path) in str(caught[0].message) and "\n" not in str(caught[0].message)


def _write_corpus(root):
    (root / "texts").mkdir(parents=True)
    motions = {
        "sp_wave_0000": {"source": "procedural", "family": "wave", "params": {"hand": "left", "count": 2, "x": 1}},
        "sp_wave_0001": {"source": "procedural", "family": "wave", "params": {"hand": "left", "count": 3}},
        "cp_walk-wave_0000": {"source": "composition", "family": "walk+wave",
                              "params": {"walk": {"speed": "fast", "direction": "forward", "steps": 8},
                                         "wave": {"hand": "right", "count": 2}}},
        "dm_roll": {"source": "deepmimic", "clip": "roll"},
    }
    captions = {"sp_wave_0000": ["a person waves with the left hand.", "someone waves twice."],
                "sp_wave_0001": ["a person waves with the left hand."],
                "cp_walk-wave_0000": ["walking fast, a person waves the right hand."],
                "dm_roll": ["a person rolls forward."]}
    for motion_id, texts in captions.items():
        (root / "texts" / f"{motion_id}.txt").write_text(
            "".join(f"{text}#a/DET#0.0#0.0\n" for text in texts))
    (root / "metadata.json").write_text(json.dumps({"motions": motions}))
    (root / "train.txt").write_text("\n".join(captions) + "\n")


def test_corpus_labels_carry_family_shared_attributes_and_mirrored_sides(tmp_path):
    _write_corpus(tmp_path)
    labels = caption_labels(tmp_path)
    # two motions share the caption: the attributes both have (count differs; "x" is not a judged attribute)
    assert labels["a person waves with the left hand."] == ("wave", {"hand": "left"})
    assert labels["a person waves with the right hand."] == ("wave", {"hand": "right"})  # its mirrored caption
    # no side word: the mirrored motion (right hand) has the same caption, so the hand is not what it says
    assert labels["someone waves twice."] == ("wave", {"count": 2})
    walk_wave = labels["walking fast, a person waves the right hand."]
    assert walk_wave == ("walk+wave", {"walk": {"direction": "forward", "speed": "fast"},
                                       "wave": {"hand": "right", "count": 2}})
    assert labels["walking fast, a person waves the left hand."][1]["wave"]["hand"] == "left"
    assert labels["a person rolls forward."] == (None, {"clip": "roll"})
    (tmp_path / "metadata.json").unlink()
    assert caption_labels(tmp_path) == {}


def test_the_nearest_columns_are_a_stable_argsort_of_the_scores_ties_included():
    from t2lm_jax.models.caption_index import _top_columns

    rng = np.random.default_rng(7)
    for _ in range(200):
        size = int(rng.integers(1, 60))
        row = np.round(rng.normal(size=size), int(rng.integers(0, 3))).astype(np.float32)  # rounding makes ties
        count = int(rng.integers(1, size + 1))
        expected = np.argsort(-row, kind="stable")[:count]
        np.testing.assert_array_equal(_top_columns(row, count), expected)
