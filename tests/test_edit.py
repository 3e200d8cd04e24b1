"""t2lm_jax.edit: replacing, inserting, deleting or moving a sentence re-samples that sentence only, copies every
frame the change cannot reach bit for bit, and re-decodes exactly the others, which equal a full decode of the
edited codes; `t2lm edit` does it on a generate folder."""

from __future__ import annotations

import json

import numpy as np
import pytest

from t2lm_jax import cli
from t2lm_jax.edit import MotionSession
from t2lm_jax.generate import Generator, Prompt, read_outputs, write_outputs
from t2lm_jax.models.vqvae import decoder_code_dependency

PROMPTS = [Prompt("a person raises both arms up high.", 60), Prompt("the person walks forward.", 100),
           Prompt("a person does two deep squats.", 80), Prompt("a person waves with the right hand.", 64)]
TOLERANCE = 1e-5  # the bar for re-decoded frames against a full decode of the edited codes


@pytest.fixture(scope="module")
def generator():
    return Generator.load()


@pytest.fixture(scope="module")
def motion(generator):
    return generator.generate(PROMPTS, seed=0)


def brute_force_kept(config, old_ids: list, new_ids: list) -> np.ndarray:
    """Frames of the new sequence whose whole input window (codes, and the zero padding past the ends) is the
    input window of some old frame of the same phase: written independently of `edit.affected_frames`."""
    step = config.frames_per_code
    kept = np.zeros(len(new_ids) * step, bool)

    def window(ids, t, lo, hi):
        return tuple(ids[j] if 0 <= j < len(ids) else None for j in range(t + lo, t + hi + 1))

    for phase in range(step):
        lo, hi = decoder_code_dependency(config, phase)
        old_windows = {window(old_ids, u, lo, hi) for u in range(len(old_ids))}
        for t in range(len(new_ids)):
            kept[t * step + phase] = window(new_ids, t, lo, hi) in old_windows
    return kept


EDITS = {
    "replace middle": (lambda s: s.replace(1, "a person jumps twice.", 80), [0, None, 2, 3]),
    "replace first, same text": (lambda s: s.replace(0), [None, 1, 2, 3]),
    "replace last, shorter": (lambda s: s.replace(3, frames=40), [0, 1, 2, None]),
    "insert first": (lambda s: s.insert(0, "a person kicks.", 48), [None, 0, 1, 2, 3]),
    "insert middle": (lambda s: s.insert(2, "a person kicks.", 48), [0, 1, None, 2, 3]),
    "insert at the end": (lambda s: s.insert(4, "a person kicks.", 48), [0, 1, 2, 3, None]),
    "delete first": (lambda s: s.delete(0), [1, 2, 3]),
    "delete middle": (lambda s: s.delete(1), [0, 2, 3]),
    "delete last": (lambda s: s.delete(3), [0, 1, 2]),
    "move first to last": (lambda s: s.move(0, 3), [1, 2, 3, 0]),
    "move last to first": (lambda s: s.move(3, 0), [3, 0, 1, 2]),
    "move middle": (lambda s: s.move(1, 2), [0, 2, 1, 3]),
}


@pytest.mark.parametrize("name", list(EDITS))
def test_an_edit_copies_what_it_cannot_reach_and_redecodes_the_rest_exactly(generator, motion, name):
    edit, order = EDITS[name]
    session = MotionSession(generator, motion)
    report = edit(session)
    edited = session.motion
    config = generator.model.decoder.config
    step = generator.model.frames_per_code

    # Untouched sentences keep their codes; the segments tile the new motion.
    assert len(edited.codes) == len(order)
    for codes, item in zip(edited.codes, order):
        if item is not None:
            np.testing.assert_array_equal(codes, motion.codes[item])
    assert edited.segments[0].start == 0 and edited.segments[-1].end == edited.num_frames
    assert all(a.end == b.start for a, b in zip(edited.segments, edited.segments[1:]))
    assert edited.num_frames == sum(len(c) for c in edited.codes) * step

    # Inside the re-decoded spans: a full decode of the edited codes; everywhere within float rounding.
    full, _ = generator.decode(edited.codes)
    assert np.abs(full - edited.features).max() <= TOLERANCE

    # The spans are exactly the frames no old frame had the same inputs for (brute force).
    old_ids = [("old", i, t) for i, codes in enumerate(motion.codes) for t in range(len(codes))]
    new_ids = []
    for position, (item, codes) in enumerate(zip(order, edited.codes)):
        new_ids.extend(("new", position, t) if item is None else ("old", item, t) for t in range(len(codes)))
    kept = brute_force_kept(config, old_ids, new_ids)
    redecoded = np.zeros(edited.num_frames, bool)
    for start, end in report.spans:
        redecoded[start:end] = True
    np.testing.assert_array_equal(redecoded, ~kept)
    assert report.decoded_frames == int(redecoded.sum()) and report.kept_frames == int(kept.sum())

    # Outside them: the old frames, bit for bit, at the offset the edit moved them by.
    old_start = {("old", i, t): sum(len(c) for c in motion.codes[:i]) + t
                 for i, codes in enumerate(motion.codes) for t in range(len(codes))}
    for frame in np.flatnonzero(kept):
        source = old_start[new_ids[frame // step]] * step + frame % step
        assert np.array_equal(edited.features[frame], motion.features[source]), frame


def test_edits_compose_and_refuse_bad_requests(generator, motion):
    session = MotionSession(generator, motion)
    session.insert(1, "a person kicks.", 48)
    session.delete(3)
    session.move(0, 2)
    assert [s.text for s in session.motion.segments] == [
        "a person kicks.", "the person walks forward.", "a person raises both arms up high.",
        "a person waves with the right hand."]
    full, _ = generator.decode(session.motion.codes)
    assert np.abs(full - session.motion.features).max() <= TOLERANCE
    assert len(session.history) == 3
    from t2lm_jax.errors import T2LMError

    with pytest.raises(T2LMError, match=r"0\.\.3"):
        session.replace(4)
    with pytest.raises(T2LMError, match="outside the trained range"):
        session.replace(0, frames=2000)
    blended = generator.generate(PROMPTS[:2], seed=0)
    with pytest.raises(T2LMError, match="only concat"):
        MotionSession(generator, type(blended)(**{**blended.__dict__, "method": "blend"}))


def test_the_edit_command_works_on_a_generate_folder(generator, motion, tmp_path, capsys):
    folder = write_outputs(motion, tmp_path / "gen", formats=("npy",))
    stored = read_outputs(folder)
    for a, b in zip(stored.codes, motion.codes):
        np.testing.assert_array_equal(a, b)
    assert np.array_equal(stored.features, motion.features)
    assert stored.model_fingerprint == generator.model.fingerprint != ""

    argv = ["t2lm", "edit", f"--in={folder}", f"--out={tmp_path / 'edited'}", "--replace=2",
            "--text=a person jumps twice.", "--length=80", "--formats=npy"]
    assert cli.main(argv) == 0
    printed = capsys.readouterr().out
    assert "2. frames   60- 140  80 frames  a person jumps twice." in printed and "re-decoded" in printed
    edited = read_outputs(tmp_path / "edited")
    session = MotionSession(generator, motion)
    report = session.replace(1, "a person jumps twice.", 80)  # the same default seed: the first edit's
    np.testing.assert_array_equal(np.concatenate(edited.codes), np.concatenate(session.motion.codes))
    assert report.operation == "replace sentence 2, seed 1000003"  # the CLI's --replace=2: numbered from 1
    assert np.array_equal(edited.features, session.motion.features)
    summary = json.loads((tmp_path / "edited" / "segments.json").read_text())
    assert summary["edits"] and summary["edits"][0].startswith("replace sentence 2, seed 1000003: re-decoded")
    assert "replace sentence 2, seed 1000003: re-decoded" in printed
    # The quality of every boundary, against the bundled model's training data, in the file and the console.
    assert generator.model.quality_reference is not None
    assert [entry["frame"] for entry in summary["boundaries"]] == [60, 140, 220]
    assert all(isinstance(entry["flags"], list) and entry["peak_jerk"] > 0 for entry in summary["boundaries"])
    assert printed.count("boundary at frame") == 3

    # In place, with --overwrite; bad requests are one line and write nothing.
    assert cli.main(["t2lm", "edit", f"--input={tmp_path / 'edited'}", f"--out={tmp_path / 'edited'}",
                     "--delete=1", "--overwrite", "--formats=npy"]) == 0
    assert len(read_outputs(tmp_path / "edited").segments) == 3
    for bad, message in ((["--delete=9"], "has 3 sentences"), (["--move=1-2"], "expected K:J"),
                         (["--delete=1", "--move=1:2"], "exactly one of"), (["--insert=1"], "needs the new"),
                         (["--delete=1", "--text=x"], "takes no --text"),
                         (["--move=1:9"], "--move=1:9: sentence 9 is not in 1..3 (the motion has 3 sentences)"),
                         (["--move=9:1"], "--move=9:1: sentence 9 is not in 1..3"),
                         (["--move=1:²"], "--move='1:²': expected K:J"),
                         (["--insert=5", "--text=x", "--length=60"], "--insert=5: position 5 is not in 1..4"),
                         (["--replace=2", "--length=2000"],
                          "--replace=2 ('a person does two deep squats.'): length 2000 frames is outside the trained range"),
                         (["--insert=2", "--text=a person kicks.", "--length=20"],
                          "--insert=2 ('a person kicks.'): length 20 frames is outside the trained range"),
                         (["--replace=1", "--seed=-3"], "--seed must be an integer"),
                         (["--delete=1", "--delete=2"], "--delete was given twice")):
        code = cli.main(["t2lm", "edit", f"--input={tmp_path / 'edited'}", f"--out={tmp_path / 'bad'}",
                         "--formats=npy", *bad])
        err = capsys.readouterr().err
        assert code == 2 and message in err and len(err.strip().splitlines()) == 1, (bad, err)
        assert not (tmp_path / "bad").exists()


def test_edit_reports_number_sentences_from_one(generator, motion):
    """What a user reads of an edit (EditReport.operation, describe(), segments.json's edits) numbers sentences
    from 1 as the CLI does; the session's methods take indices from 0."""
    session = MotionSession(generator, motion)
    assert session.insert(0, "a person kicks.", 48, seed=5).operation == "insert sentence 1, seed 5"
    assert session.delete(2).operation == "delete sentence 3"
    assert session.move(0, 2).operation == "move sentence 1 to position 3"
    report = session.replace(3, seed=7)
    assert report.operation == "replace sentence 4, seed 7" and report.describe().startswith("replace sentence 4, ")
    from t2lm_jax.errors import T2LMError

    with pytest.raises(T2LMError, match=r"sentence 2 \('a person kicks\.'\): length 2000 frames"):
        session.insert(1, "a person kicks.", 2000)  # named by its place in the edited motion, not "sentence 1"


def test_edit_refuses_other_methods_and_bad_codes_naming_the_file(generator, motion, tmp_path, capsys):
    """A blend (or independent) folder is refused as such, before any work; codes.npz with codes the model's
    codebooks do not have is refused naming the file and the sentence (not a decoder-internal message)."""
    import dataclasses

    blended = dataclasses.replace(generator.generate(PROMPTS[:2], seed=0), method="blend")
    folder = write_outputs(blended, tmp_path / "blend", formats=("npy",))
    out = tmp_path / "never"
    assert cli.main(["t2lm", "edit", f"--input={folder}", f"--out={out}", "--delete=1", "--formats=npy"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"t2lm edit: error: --input={folder}: only concat motions can be edited, and "
                   f"{folder / 'segments.json'} records --method=blend (its frames are not one decode of its codes); "
                   f"generate the motion with --method=concat, the default, to edit it"), err
    good = write_outputs(motion, tmp_path / "good", formats=("npy",))
    with np.load(good / "codes.npz") as stored:
        codes, lengths = stored["codes"].copy(), stored["lengths"]
    codes[lengths[0] + 3, 1] = 300  # a code of sentence 2 beyond the 256 codes of a book
    np.savez(good / "codes.npz", codes=codes, lengths=lengths)
    for formats in ("npy", "gif"):  # with features.npy, and without it (the codes are decoded again)
        if formats == "gif":
            (good / "features.npy").unlink()
        assert cli.main(["t2lm", "edit", f"--input={good}", f"--out={out}", "--replace=1", "--formats=npy"]) == 2
        err = capsys.readouterr().err.strip()
        assert err == (f"t2lm edit: error: {good / 'codes.npz'}: sentence 2: code 300 (step 4, book 2) is not one "
                       f"of the model's codes 0..255 (another model's codes, or a damaged file?)"), err
    assert not out.exists()


def test_edit_seed_help_and_default_agree(generator, motion, tmp_path, capsys):
    """`t2lm edit --help` shows no '0' default for --seed: left out, the seed is derived from the motion's."""
    assert cli.main(["t2lm", "edit", "--help"]) == 0
    text = capsys.readouterr().out
    seed_help = " ".join(text.split("  --seed:", 1)[1].split("\n  --", 1)[0].split())
    assert "default: derived from the motion's" in seed_help and "(default: '0')" not in seed_help
    assert cli.command_flags("edit")["seed"].default is None and cli.command_flags("generate")["seed"].default == 0
