"""The text-to-code stage end to end on a small starter corpus (VQ-VAE run → precomputed augmented codes →
H1/H2 training → export → generate), the model folder round trip, prompt parsing and length rounding, and
`t2lm generate` / `t2lm export` on the command line."""

import json

import jax
import numpy as np
import pytest

from t2lm_jax import cli
from t2lm_jax.configs import t2m as t2m_configs
from t2lm_jax.configs import vqvae as vqvae_configs
from t2lm_jax.data.codes import CodeSet, encode_windows
from t2lm_jax.data.humanml3d import HumanML3DDataset
from t2lm_jax.corpus.build import build_starter_corpus
from t2lm_jax.errors import T2LMError
from t2lm_jax.files import MANIFEST, staged_folder
from t2lm_jax.generate import Generator, Prompt, parse_prompts_file, write_outputs
from t2lm_jax.models.bundle import load_model, model_fingerprint
from t2lm_jax.motion.representation import mirror_features
from t2lm_jax.sampler import SamplingConfig
from t2lm_jax.text.select import load_text_backbone
from t2lm_jax.train.checkpoint import read_checkpoint
from t2lm_jax.train import text2code as stage
from t2lm_jax.train.vqvae import train_and_evaluate as train_vqvae

MAX_FRAMES = 64  # few distinct window lengths: few encoder compilations
TEXT_TOKENS = 12  # the text-to-code model attends to this many MiniLM token states (the demo model's design)
# The corpus' families: a fixed list, so that the corpus does not grow as families are added.
CORPUS_FAMILIES = ("walk", "run", "jump", "turn", "squat", "sit", "wave", "clap")


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A tiny VQ-VAE run, then a tiny text-to-code run on its codes (text cache in a temporary folder)."""
    base = tmp_path_factory.mktemp("t2m")
    root = base / "starter"
    build_starter_corpus(root, seed=5, per_family=4, per_pair=0, transitions=0, deepmimic=False, progress=False,
                         families=CORPUS_FAMILIES)
    vqvae_config = vqvae_configs.get_config("tiny")
    vqvae_config.data.root = str(root)
    vqvae_config.data.batch_size = 8
    vqvae_config.data.val_items = 8
    vqvae_config.model.update(width=32, code_dim=32)
    vqvae_config.quantizer.codebook_size = 32
    vqvae_config.train.update(total_steps=10, log_every=5, eval_every=0, checkpoint_every=1000, progress=False)
    train_vqvae(vqvae_config, base / "vqvae")

    config = t2m_configs.get_config("tiny")
    config.vqvae_workdir = str(base / "vqvae")
    config.data.root = str(root)
    config.data.max_frames = MAX_FRAMES
    config.data.batch_size = 16
    config.data.val_items = 32
    config.codes.offsets = (0, 2)
    config.text.cache_dir = str(base / "text_cache")
    config.text.tokens = TEXT_TOKENS
    config.train.update(total_steps=60, log_every=10, eval_every=30, checkpoint_every=30, progress=False)
    t2m = base / "t2m"
    stage.train_and_evaluate(config, t2m)
    return {"base": base, "root": root, "vqvae": base / "vqvae", "t2m": t2m, "config": config}


def read_log(workdir):
    return [json.loads(line) for line in (workdir / "metrics.jsonl").read_text().splitlines()]


def test_training_lowers_the_loss_and_validates(runs):
    log = read_log(runs["t2m"])
    train = [entry["loss"] for entry in log if entry.get("split") == "train"]
    assert len(train) == 6 and train[-1] < train[0], train
    evals = [entry for entry in log if entry.get("split") == "eval"]
    assert [entry["step"] for entry in evals] == [30, 60]
    assert all(0.0 <= entry["accuracy"] <= 1.0 and np.isfinite(entry["loss"]) for entry in evals)


def test_codes_equal_one_window_at_a_time_encoding_with_mirrored_captions(runs):
    run = stage.load_vqvae_run(runs["vqvae"])
    dataset = HumanML3DDataset(runs["root"], split="train", normalize=False)
    codes, lengths, captions = encode_windows(dataset, run, offsets=(0, 2), mirror=True, max_frames=MAX_FRAMES,
                                              progress=False)
    # The documented window order: entries, then (plain, mirrored), then offsets.
    expected_windows = []
    for index, entry in enumerate(dataset.entries):
        for mirrored in (False, True):
            for offset in (0, 2):
                frames = min((entry.length - offset) // 4 * 4, MAX_FRAMES)
                expected_windows.append((index, mirrored, offset, frames))
    assert len(codes) == len(expected_windows) == len(captions)
    rng = np.random.default_rng(0)
    for row in rng.choice(len(codes), size=6, replace=False):
        index, mirrored, offset, frames = expected_windows[row]
        raw = dataset.entry_motion(index)[offset:offset + frames]
        raw = np.asarray(mirror_features(raw)) if mirrored else raw
        direct = np.asarray(run.vqvae.encode(run.params, run.extra, ((raw - run.mean) / run.std)[None]))[0]
        assert lengths[row] == frames // 4
        np.testing.assert_array_equal(codes[row, :frames // 4], direct)
        assert not codes[row, frames // 4:].any()
        entry = dataset.entries[index]
        want = [(c.mirrored() if mirrored else c).caption for c in entry.captions]
        assert captions[row] == want
    # Mirroring swaps the side words of the captions.
    mirrored_rows = [r for r, w in enumerate(expected_windows) if w[1] and "left" in " ".join(captions[r - 2])]
    if mirrored_rows:
        assert any("right" in text for text in captions[mirrored_rows[0]])


def test_code_set_is_reused_and_batches_are_pure_functions_of_seed_and_step(runs, caplog):
    path = runs["t2m"] / "codes_train.npz"
    code_set = CodeSet.load(path)
    assert code_set.meta["offsets"] == [0, 2] and code_set.meta["mirror"] is True
    assert code_set.text_emb.shape == (len(code_set.texts), 384)
    np.testing.assert_allclose(np.linalg.norm(code_set.text_emb, axis=1), 1.0, atol=1e-5)  # MiniLM is L2-normed
    # Token states: MiniLM's last hidden layer of each caption, first TEXT_TOKENS tokens, stored as float16.
    assert code_set.token_states.shape == (len(code_set.texts), TEXT_TOKENS, 384)
    assert code_set.token_states.dtype == np.float16 and code_set.meta["text_tokens"] == TEXT_TOKENS
    backbone = load_text_backbone("minilm", use_cache=False)
    sample = [0, len(code_set.texts) // 2, len(code_set.texts) - 1]
    direct = backbone.encode_tokens([code_set.texts[i] for i in sample])
    width = min(TEXT_TOKENS, direct.hidden_states.shape[1])
    np.testing.assert_array_equal(code_set.token_mask[sample][:, :width], direct.attention_mask[:, :width] > 0)
    np.testing.assert_allclose(code_set.token_states[sample][:, :width].astype(np.float32),
                               direct.hidden_states[:, :width], atol=2e-3, rtol=2e-3)
    assert code_set.token_mask[:, 0].all() and not code_set.token_states[~code_set.token_mask].any()
    first = stage._train_batch(code_set, 0, 8, 3)
    again = stage._train_batch(code_set, 0, 8, 3)
    other = stage._train_batch(code_set, 0, 8, 4)
    # One process's rows of a multi-process run: the same rows of the whole batch.
    part = stage._train_batch(code_set, 0, 8, 3, rows=slice(4, 8))
    for leaf, leaf_whole in zip(jax.tree_util.tree_leaves(part), jax.tree_util.tree_leaves(first)):
        np.testing.assert_array_equal(leaf, leaf_whole[4:8])
    for leaf, leaf_again in zip(jax.tree_util.tree_leaves(first), jax.tree_util.tree_leaves(again)):
        np.testing.assert_array_equal(leaf, leaf_again)
    assert first["text"].tokens.shape == (8, TEXT_TOKENS, 384) and first["text"].token_mask.dtype == bool
    assert not np.array_equal(first["codes"], other["codes"])
    assert first["codes"].shape == (8, MAX_FRAMES // 4, 2) and first["codes"].dtype == np.int32
    # Resuming: the stored codes are reused (same sources), training continues from step 60.
    mtime = path.stat().st_mtime_ns
    config = runs["config"]
    config.train.total_steps = 70
    with caplog.at_level("INFO", logger="t2lm_jax"):
        state = stage.train_and_evaluate(config, runs["t2m"])
    assert int(state.step) == 70 and path.stat().st_mtime_ns == mtime
    assert any("reusing" in message for message in caplog.messages)
    assert any("restored step 60" in message for message in caplog.messages)


@pytest.fixture(scope="module")
def model_dir(runs):
    return stage.export_model(runs["t2m"], runs["base"] / "model")


def test_export_round_trips_the_checkpoint_arrays(runs, model_dir):
    model = load_model(model_dir)
    _, tree = read_checkpoint(runs["t2m"])
    flat_saved = jax.tree_util.tree_leaves_with_path(tree["params"])
    flat_loaded = dict(jax.tree_util.tree_leaves_with_path(model.sampler.params))
    assert len(flat_saved) == len(flat_loaded)
    for path, value in flat_saved:
        np.testing.assert_array_equal(np.asarray(flat_loaded[path]), np.asarray(value))
    run = stage.load_vqvae_run(runs["vqvae"])
    np.testing.assert_array_equal(np.asarray(model.decoder.codebooks),
                                  np.asarray(run.vqvae.codebooks(run.params, run.extra)))
    loaded_decoder = dict(jax.tree_util.tree_leaves_with_path(model.decoder.params))
    for name, run_leaf in jax.tree_util.tree_leaves_with_path(run.params["decoder"]):
        np.testing.assert_array_equal(np.asarray(loaded_decoder[name]), np.asarray(run_leaf))
    np.testing.assert_array_equal(model.mean, run.mean)
    assert model.sampler.config.max_code_len == MAX_FRAMES // 4
    assert model.sampler.config.text_tokens == TEXT_TOKENS and model.sampler.config.token_width == 384
    assert model.min_frames == 40 and model.max_frames == MAX_FRAMES
    # The training data's transition levels come with the model (what generated boundaries are flagged by).
    reference = model.quality_reference
    assert reference["split"] == "train" and reference["windows"] > 0
    assert all(reference[name]["median"] <= reference[name]["p99"] for name in
               ("peak_jerk", "foot_skating", "penetration", "root_speed_jump"))
    # The caption index of the training captions (uncalibrated), by the same backbone as the code set.
    code_set = CodeSet.load(runs["t2m"] / "codes_train.npz")
    index = model.caption_index
    assert index is not None and index.threshold is None and index.captions_total == len(code_set.texts)
    assert set(index.texts) <= set(code_set.texts) and index.backbone == "minilm"
    rows = [code_set.texts.index(text) for text in index.texts[:5]]
    np.testing.assert_allclose(index.scores(code_set.text_emb[rows]).max(axis=1), 1.0, atol=0.03)
    assert model_fingerprint(model_dir) == model.fingerprint
    with pytest.raises(T2LMError, match="exists and is not empty"):
        stage.export_model(runs["t2m"], model_dir)


def test_generate_is_deterministic_and_lays_out_the_segments(runs, model_dir, tmp_path, monkeypatch):
    monkeypatch.setenv("T2LM_TEXT_CACHE", str(runs["base"] / "text_cache"))
    model = load_model(model_dir)
    prompts = [Prompt("a person waves with the left hand", 41), Prompt("a person jumps forward", 62)]
    generator = Generator(model)
    motion = generator.generate(prompts, seed=3)
    again = generator.generate(prompts, seed=3)
    other = generator.generate(prompts, seed=4)
    assert motion.features.shape == (40 + 64, 263) and motion.joints.shape == (104, 22, 3)
    assert motion.features.dtype == np.float32 and motion.joints.dtype == np.float32
    np.testing.assert_array_equal(motion.features, again.features)
    assert not all(np.array_equal(a, b) for a, b in zip(motion.codes, other.codes))
    assert [(s.start, s.end, s.requested_frames, s.frames) for s in motion.segments] == [(0, 40, 41, 40),
                                                                                         (40, 104, 62, 64)]
    greedy = Generator(model, sampling=SamplingConfig(method="greedy")).generate(prompts, seed=0)
    for method in ("independent", "blend"):
        result = Generator(model, method=method, blend_frames=8).generate(prompts, seed=3)
        for a, b in zip(result.codes, motion.codes):
            np.testing.assert_array_equal(a, b)  # same codes, another decode
        expected = 104 if method == "independent" else 96
        assert result.num_frames == expected and result.segments[-1].end == expected
    assert greedy.num_frames == 104
    out = write_outputs(motion, tmp_path / "out")
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST, "codes.npz", "features.npy", "joints.npy",
                                                     "motion.bvh", "motion.gif", "motion.html", "segments.json"]
    np.testing.assert_array_equal(np.load(out / "joints.npy"), motion.joints)
    summary = json.loads((out / "segments.json").read_text())
    assert summary["frames"] == 104 and summary["segments"][1]["text"] == "a person jumps forward"
    with pytest.raises(T2LMError, match="not empty"):
        write_outputs(motion, out)


def test_lengths_round_to_code_steps_and_bad_prompts_are_errors(model_dir):
    frames = Generator(load_model(model_dir)).frames
    assert frames([Prompt("a", 41), Prompt("b", 42), Prompt("c", 43), Prompt("d", 64)]) == [
        40, 44, 44, 64]
    with pytest.raises(T2LMError, match="sentence 2: empty text"):
        frames([Prompt("a", 48), Prompt("  ", 48)])
    with pytest.raises(T2LMError, match=r"length 20 frames is outside the trained range 40\.\.64"):
        frames([Prompt("a", 20)])
    with pytest.raises(T2LMError, match="outside the trained range"):
        frames([Prompt("a", 67)])
    with pytest.raises(T2LMError, match="no sentences"):
        frames([])
    with pytest.raises(T2LMError, match="must be an integer"):
        frames([Prompt("a", 48.0)])


def test_prompts_files(tmp_path):
    lines = tmp_path / "stream.txt"
    lines.write_text("# a stream\na person waves#80\n\nwalk in a circle # 120\n")
    assert parse_prompts_file(lines) == [Prompt("a person waves", 80), Prompt("walk in a circle", 120)]
    as_json = tmp_path / "stream.json"
    as_json.write_text(json.dumps([{"text": "run forward", "frames": 60}]))
    assert parse_prompts_file(as_json) == [Prompt("run forward", 60)]
    bad = tmp_path / "bad.txt"
    bad.write_text("no length here\n")
    with pytest.raises(T2LMError, match=r"bad.txt:1: expected 'text#frames'"):
        parse_prompts_file(bad)
    bad.write_text("waves#eighty\n")
    with pytest.raises(T2LMError, match="frames must be an integer"):
        parse_prompts_file(bad)
    as_json.write_text(json.dumps([{"text": "run", "seconds": 3}]))
    with pytest.raises(T2LMError, match="sentence 1 must have exactly the keys"):
        parse_prompts_file(as_json)
    with pytest.raises(T2LMError, match="does not exist"):
        parse_prompts_file(tmp_path / "missing.txt")


def test_staged_folder_leaves_nothing_on_failure(tmp_path):
    target = tmp_path / "out"
    with pytest.raises(RuntimeError):
        with staged_folder(target) as staging:
            (staging / "half.npy").write_bytes(b"x")
            raise RuntimeError("boom")
    assert not target.exists() and list(tmp_path.iterdir()) == []
    with staged_folder(target) as staging:
        (staging / "a.txt").write_text("a")
    assert (target / "a.txt").read_text() == "a" and (target.stat().st_mode & 0o777) != 0o700
    with staged_folder(target, overwrite=True) as staging:
        (staging / "b.txt").write_text("b")
    assert sorted(p.name for p in target.iterdir()) == [MANIFEST, "b.txt"]


def test_cli_generate_and_export(runs, model_dir, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("T2LM_TEXT_CACHE", str(runs["base"] / "text_cache"))
    out = tmp_path / "motion"
    code = cli.main(["t2lm", "generate", f"--model={model_dir}", "--text=a person waves", "--length=45",
                     "--text=a person walks forward", "--length=60", f"--out={out}", "--seed=1"])
    printed = capsys.readouterr().out
    assert code == 0, printed
    assert "asked 45, rounded to a multiple of 4" in printed and "104 frames" in printed
    assert np.load(out / "joints.npy").shape == (104, 22, 3)
    assert np.load(out / "features.npy").shape == (104, 263)
    bad = [
        (["--text=a person waves", "--length=45", "--text=walks"], "every sentence needs its length"),
        (["--text=a person waves", "--length=400"], "outside the trained range"),
        (["--text=", "--length=48"], "empty text"),
        ([], "give the sentences"),
        (["--text=a", "--length=48", "--method=sideways"], "method"),
    ]
    for flags, message in bad:
        target = tmp_path / "never"
        code = cli.main(["t2lm", "generate", f"--model={model_dir}", f"--out={target}", *flags])
        err = capsys.readouterr().err
        assert code == 2 and message in err and len(err.strip().splitlines()) == 1, (flags, err)
        assert not target.exists()
    code = cli.main(["t2lm", "generate", f"--model={tmp_path}", "--text=a", "--length=48", f"--out={tmp_path / 'x'}"])
    assert code == 2 and "not a model folder" in capsys.readouterr().err
    code = cli.main(["t2lm", "export", f"--workdir={runs['t2m']}", f"--out={tmp_path / 'exported'}"])
    assert code == 0 and (tmp_path / "exported" / "model.json").is_file()
    code = cli.main(["t2lm", "export", f"--workdir={runs['vqvae']}", f"--out={tmp_path / 'wrong'}"])
    assert code == 2 and "not 't2m'" in capsys.readouterr().err
