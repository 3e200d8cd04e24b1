"""The "understood as" verdict end to end: a copy of the bundled model given a small caption index (real MiniLM
embeddings of a few captions, a threshold set by hand), then `t2lm generate` (the line for the flagged sentence
only; segments.json's understood_as / known), --strict (exit 2, nothing written), `t2lm edit`, `t2lm info
--input` and `t2lm info --model [--json]`, the Python API, and a model without an index (as before)."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from t2lm_jax import cli
from t2lm_jax.generate import DEMO_MODEL_DIR, Generator, Prompt
from t2lm_jax.models.bundle import load_model, model_fingerprint
from t2lm_jax.models.caption_index import INDEX_FILE, CaptionIndex, build_caption_index
from t2lm_jax.text.select import load_text_backbone

CAPTIONS = {
    "a person waves with the right hand.": ("wave", {"hand": "right"}),
    "someone waves the left hand twice.": ("wave", {"hand": "left", "count": 2}),
    "a person walks forward slowly.": ("walk", {"direction": "forward", "speed": "slow"}),
    "a man jumps high two times.": ("jump", {"count": 2, "height": "high"}),
    "a woman sits down on a chair.": ("sit", {"kind": "sit_down"}),
    "a person does three squats.": ("squat", {"count": 3}),
}
KNOWN = "a person waves with the right hand several times."
OUTSIDE = "a person swims freestyle across the pool."


@pytest.fixture(scope="module")
def model_folder(tmp_path_factory):
    folder = tmp_path_factory.mktemp("understanding") / "model"
    shutil.copytree(DEMO_MODEL_DIR, folder)
    (folder / INDEX_FILE).unlink(missing_ok=True)
    before = model_fingerprint(folder)
    model = load_model(folder)
    backbone = load_text_backbone(model.text_backbone, use_cache=False)
    texts = list(CAPTIONS)
    index = build_caption_index(texts, np.asarray(backbone.embed(texts)), CAPTIONS, model.text_backbone,
                                model.info.get("text_weights_sha256", ""))
    index.with_calibration(0.6, {"threshold": 0.6, "known_rate": 1.0, "outside_rate": 1.0, "known": 1,
                                 "outside": 1}).save(folder / INDEX_FILE)
    assert model_fingerprint(folder) == before  # the index is not part of the model's fingerprint
    return folder


@pytest.fixture(autouse=True)
def _text_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("T2LM_TEXT_CACHE", str(tmp_path / "text_cache"))


def test_the_index_is_read_on_first_use_only(model_folder, monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("the caption index was read")

    monkeypatch.setattr(CaptionIndex, "load", refuse)
    model = load_model(model_folder)
    codes = Generator(model).sentence_codes([Prompt(KNOWN, 40)], __import__("jax").random.PRNGKey(0))
    assert codes[0].shape[0] == 10
    with pytest.raises(AssertionError, match="was read"):
        _ = model.caption_index


def test_the_python_api_says_what_it_understood(model_folder):
    generator = Generator.load(model_folder)
    motion = generator.generate([Prompt(KNOWN, 60), Prompt(OUTSIDE, 60)], seed=0)
    known, outside = (segment.understanding for segment in motion.segments)
    assert known.known is True and known.family == "wave" and known.nearest[0].caption == \
        "a person waves with the right hand."
    assert known.nearest[0].attributes == {"hand": "right"} and known.score > 0.8
    assert outside.known is False and outside.score < 0.6 and len(outside.nearest) == 3
    assert [u.known for u in generator.understand([KNOWN, OUTSIDE])] == [True, False]


def test_generate_prints_the_line_for_the_flagged_sentence_only(model_folder, tmp_path, capsys):
    out = tmp_path / "out"
    code = cli.main(["t2lm", "generate", f"--model={model_folder}", f"--text={KNOWN}", "--length=60",
                     f"--text={OUTSIDE}", "--length=60", f"--out={out}", "--formats=npy,html"])
    printed = capsys.readouterr().out
    assert code == 0
    flagged = [line for line in printed.splitlines() if "outside what this model learned" in line]
    assert len(flagged) == 1 and flagged[0].startswith(f"sentence 2 '{OUTSIDE}' is outside what this model "
                                                        f"learned; nearest: '")
    summary = json.loads((out / "segments.json").read_text())
    first, second = summary["segments"]
    assert first["known"] is True and first["understood_as"][0] == {
        "caption": "a person waves with the right hand.", "similarity": pytest.approx(first["understood_as"][0][
            "similarity"]), "family": "wave", "attributes": {"hand": "right"}}
    assert second["known"] is False and len(second["understood_as"]) == 3
    assert all(set(n) == {"caption", "similarity", "family", "attributes"} for n in second["understood_as"])
    page = (out / "motion.html").read_text()
    assert "outside what this model learned; nearest:" in page  # the viewer's note of sentence 2

    code = cli.main(["t2lm", "info", f"--input={out}"])
    printed = capsys.readouterr().out
    assert code == 0 and "sentence 1 understood as wave (known)" in printed
    assert "sentence 2 understood as" in printed and "(outside what this model learned)" in printed

    rendered = tmp_path / "rendered"  # t2lm render of the folder keeps the viewer's note of sentence 2
    assert cli.main(["t2lm", "render", f"--input={out}", f"--out={rendered}", "--formats=html"]) == 0
    capsys.readouterr()
    assert (rendered / "motion.html").read_text().count("outside what this model learned; nearest:") == 1

    edited = tmp_path / "edited"
    code = cli.main(["t2lm", "edit", f"--model={model_folder}", f"--input={out}", "--replace=1",
                     f"--text={OUTSIDE}", f"--out={edited}", "--formats=npy"])
    printed = capsys.readouterr().out
    assert code == 0
    assert [line.split(" '")[0] for line in printed.splitlines() if "outside what this model" in line] == [
        "sentence 1", "sentence 2"]
    summary = json.loads((edited / "segments.json").read_text())
    assert [s["known"] for s in summary["segments"]] == [False, False]


def test_strict_refuses_a_sentence_outside_what_the_model_learned(model_folder, tmp_path, capsys):
    out = tmp_path / "strict"
    code = cli.main(["t2lm", "generate", f"--model={model_folder}", f"--text={KNOWN}", "--length=60",
                     f"--text={OUTSIDE}", "--length=60", f"--out={out}", "--strict"])
    error = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and not out.exists()
    assert len(error) == 1 and error[0].startswith(f"t2lm generate: error: sentence 2 '{OUTSIDE}' is outside what "
                                                   f"this model learned; nearest: '")
    assert error[0].endswith("(--strict)")
    code = cli.main(["t2lm", "generate", f"--model={model_folder}", f"--text={KNOWN}", "--length=60",
                     f"--out={out}", "--strict", "--formats=npy"])
    assert code == 0 and (out / "segments.json").is_file()


def test_a_model_without_an_index_generates_as_before(model_folder, tmp_path, capsys):
    folder = tmp_path / "no_index"
    shutil.copytree(model_folder, folder)
    (folder / INDEX_FILE).unlink()
    out = tmp_path / "out"
    code = cli.main(["t2lm", "generate", f"--model={folder}", f"--text={OUTSIDE}", "--length=60", f"--out={out}",
                     "--formats=npy"])
    assert code == 0 and "outside what" not in capsys.readouterr().out
    entry = json.loads((out / "segments.json").read_text())["segments"][0]
    assert "understood_as" not in entry and "known" not in entry
    code = cli.main(["t2lm", "generate", f"--model={folder}", f"--text={KNOWN}", "--length=60",
                     f"--out={tmp_path / 'strict'}", "--strict"])
    error = capsys.readouterr().err
    assert code == 2 and "--strict: the model has no caption index" in error and not (tmp_path / "strict").exists()


def test_info_lists_what_the_model_knows(model_folder, capsys):
    code = cli.main(["t2lm", "info", f"--model={model_folder}"])
    printed = capsys.readouterr().out
    assert code == 0
    assert "trained on 6 captions" in printed and "sentences of 36..188 frames" in printed
    for family in ("wave", "walk", "jump", "sit", "squat"):
        assert f"  {family} " in printed
    assert "hand: left/right/both" in printed and "e.g. 'a person waves with the right hand.'" in printed
    assert "a sentence is known when its nearest caption scores >= 0.600" in printed
    code = cli.main(["t2lm", "info", f"--model={model_folder}", "--json"])
    description = json.loads(capsys.readouterr().out)
    assert code == 0 and description["captions"] == 6 and description["threshold"] == 0.6
    assert description["families"]["wave"]["attributes"]["hand"] == ["left", "right", "both"]
    assert description["families"]["sit"]["example"] == "a woman sits down on a chair."
    assert description["sampling_defaults"]["method"] == "sample" and description["frames"]["max"] == 188
    code = cli.main(["t2lm", "info", "--data=somewhere", "--json"])
    assert code == 2 and "--json applies to --model only" in capsys.readouterr().err
