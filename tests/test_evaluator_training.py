"""The evaluator stage: MiniLM static word vectors, Guo et al.'s contrastive loss against a numpy statement,
the batches, a tiny two-phase run through `t2lm train` (loss falls, validation logged, the evaluator folder
loads and embeds, the movement encoder stays frozen, resumption), and the official-checkpoint evaluator."""

import importlib
import json
import pickle
from pathlib import Path

import jax
import numpy as np
import pytest

from t2lm_jax import cli
from t2lm_jax.data.humanml3d import HumanML3DDataset, evaluator_std, read_mean_std
from t2lm_jax.corpus.build import build_starter_corpus
from t2lm_jax.errors import T2LMError
from t2lm_jax.evaluator.model import EvaluatorConfig
from t2lm_jax.evaluator.pretrained import Evaluator, load_evaluator
from t2lm_jax.evaluator.static_vectors import (
    caption_vocabulary,
    default_minilm_encoder,
    load_word_vectors,
    minilm_static_vectors,
    minilm_word_vectorizer,
    save_word_vectors,
    word_vectorizer_for,
)
from t2lm_jax.evaluator.word_vectors import WordVectorizer
from t2lm_jax.evaluator import training as stage
from t2lm_jax.train.checkpoint import read_checkpoint

CONFIG = "evaluator.py:tiny"  # the packaged config file, found from any working directory
# The corpus' families: a fixed list, so that the corpus does not grow as families are added (these 16, 3 motions
# each, walk 6: with 8 families of 5 the 20 autoencoder steps of the tiny run did not lower the loss).
CORPUS_FAMILIES = ("bow", "clap", "hop", "jump", "kick", "punch", "raise_arms", "run", "side_step", "sit", "squat",
                   "stretch", "turn", "walk", "walk_sideways", "wave")


def numpy_contrastive(text, motion, negative_index, weight, margin):
    """Guo et al.'s ContrastiveLoss (label 0: d², label 1: max(margin - d, 0)², batch means) with torch's
    pairwise_distance ||a - b + 1e-6||, positives plus shifted negatives; weighted mean for the negatives."""
    text, motion = np.asarray(text, np.float64), np.asarray(motion, np.float64)
    pos = np.sqrt(((text - motion + 1e-6) ** 2).sum(-1))
    neg = np.sqrt(((text - motion[negative_index] + 1e-6) ** 2).sum(-1))
    loss_pos = np.mean(pos ** 2)
    loss_neg = np.sum(weight * np.maximum(margin - neg, 0.0) ** 2) / max(weight.sum(), 1.0)
    return loss_pos + loss_neg, loss_pos, loss_neg


# ----------------------------------------------------------------------------------------------------------
# word vectors


def test_static_vectors_are_the_mean_of_the_word_piece_rows(tmp_path):
    encoder = default_minilm_encoder()
    table = np.asarray(encoder.params["embeddings"]["word_embeddings"]["embedding"])
    words = ["walk", "counterclockwise", "sos", "cartwheel"]
    vectors = minilm_static_vectors(words, encoder)
    assert vectors.shape == (4, 384) and vectors.dtype == np.float32
    for word, vector in zip(words, vectors):
        ids = encoder.tokenizer.encode(word, add_special_tokens=False).ids
        assert ids, word
        np.testing.assert_allclose(vector, table[ids].mean(axis=0), rtol=1e-6, atol=1e-7)
    multi_piece = [w for w in words if len(encoder.tokenizer.encode(w, add_special_tokens=False).ids) > 1]
    assert multi_piece  # the mean really averages several rows for some word

    vocabulary = caption_vocabulary([("a/DET", "man/NOUN", "walk/VERB"), ("walk/VERB", "left/ADV")])
    assert vocabulary == ["a", "eos", "left", "man", "sos", "unk", "walk"]
    vectorizer = minilm_word_vectorizer(vocabulary, encoder)
    assert vectorizer.dim == 384 and len(vectorizer) == 7
    np.testing.assert_array_equal(vectorizer.vector("walk"), vectors[0])
    word_embs, pos_onehot, sent_len = vectorizer.encode_caption(["man/NOUN", "jog/VERB"])
    assert word_embs.shape == (22, 384) and sent_len == 4
    np.testing.assert_array_equal(word_embs[2], vectorizer.vector("unk"))  # out of vocabulary

    restored = load_word_vectors(save_word_vectors(tmp_path / "words", vectorizer))
    assert list(restored.word_to_row) == list(vectorizer.word_to_row)
    np.testing.assert_array_equal(restored.encode_caption(["man/NOUN"])[0], vectorizer.encode_caption(["man/NOUN"])[0])
    with pytest.raises(T2LMError, match="--config.words.source"):
        word_vectorizer_for(str(tmp_path / "no_such_folder"))


# ----------------------------------------------------------------------------------------------------------
# the loss


def test_contrastive_loss_matches_numpy_and_torch():
    rng = np.random.default_rng(0)
    text = rng.normal(size=(8, 6)).astype(np.float32) * 2.0
    motion = rng.normal(size=(8, 6)).astype(np.float32) * 2.0
    negative_index = (np.arange(8) + 3) % 8
    for weight in (np.ones(8, np.float32), np.array([1, 0, 1, 1, 0, 1, 1, 1], np.float32)):
        loss, metrics = jax.jit(stage.contrastive_loss, static_argnums=4)(text, motion, negative_index, weight, 10.0)
        expected, pos, neg = numpy_contrastive(text, motion, negative_index, weight, 10.0)
        np.testing.assert_allclose(float(loss), expected, rtol=1e-5)
        np.testing.assert_allclose([float(metrics["loss_pos"]), float(metrics["loss_neg"])], [pos, neg], rtol=1e-5)
    # A small margin: negatives already far away contribute nothing.
    loss, metrics = stage.contrastive_loss(text, motion, negative_index, None, 0.5)
    assert float(metrics["loss_neg"]) == pytest.approx(numpy_contrastive(text, motion, negative_index,
                                                                         np.ones(8), 0.5)[2], abs=1e-6)

    torch = pytest.importorskip("torch")
    distance = torch.nn.functional.pairwise_distance(torch.tensor(text), torch.tensor(motion[negative_index]),
                                                     keepdim=True)
    torch_neg = torch.mean(torch.clamp(10.0 - distance, min=0.0) ** 2)
    _, metrics = stage.contrastive_loss(text, motion, negative_index, None, 10.0)
    np.testing.assert_allclose(float(metrics["loss_neg"]), float(torch_neg), rtol=1e-5)


# ----------------------------------------------------------------------------------------------------------
# a tiny corpus and a tiny run through the command line


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    root = tmp_path_factory.mktemp("corpus") / "starter"
    build_starter_corpus(root, seed=3, per_family=3, per_pair=0, transitions=0, deepmimic=False, progress=False,
                         families=CORPUS_FAMILIES)  # 51 motions
    return root


def test_matching_batch_is_a_pure_function_of_seed_and_step(corpus):
    dataset = HumanML3DDataset(corpus, "train", normalize="evaluator")
    vectorizer = minilm_word_vectorizer(caption_vocabulary(
        c.tokens for e in dataset.entries for c in e.captions))
    first = stage.matching_batch(dataset, vectorizer, 7, 3, 8, exclude_same_text=True)
    again = stage.matching_batch(dataset, vectorizer, 7, 3, 8, exclude_same_text=True)
    other = stage.matching_batch(dataset, vectorizer, 7, 4, 8, exclude_same_text=True)
    for key in first:
        np.testing.assert_array_equal(first[key], again[key])
    assert not np.array_equal(first["motion"], other["motion"])
    assert first["motion"].shape == (8, 196, 263) and first["word_embs"].shape == (8, 22, 384)
    lengths = first["length"]
    assert np.all(lengths % 4 == 0) and np.all(lengths >= 36)
    past = np.arange(196)[None, :] >= lengths[:, None]
    assert np.all(first["motion"][past] == 0.0) and np.all(np.abs(first["motion"][~past]).sum(-1) > 0)
    shift = (first["negative_index"] - np.arange(8)) % 8
    assert np.all(shift == shift[0]) and 1 <= shift[0] <= 7
    assert set(np.unique(first["negative_weight"])) <= {0.0, 1.0}
    with pytest.raises(T2LMError, match="batch_size"):
        stage.matching_batch(dataset, vectorizer, 7, 3, 1)


@pytest.fixture(scope="module")
def run(corpus, tmp_path_factory):
    """40 matching steps (after 20 autoencoder steps) through `t2lm train`."""
    workdir = tmp_path_factory.mktemp("evaluator_run") / "w"
    argv = ["t2lm", "train", f"--config={CONFIG}", f"--workdir={workdir}", f"--config.data.root={corpus}",
            "--config.data.val_split=all", "--config.train.progress=False"]
    assert cli.main(argv) == 0
    return {"workdir": workdir, "argv": argv, "root": corpus}


def read_log(path):
    return [json.loads(line) for line in Path(path).read_text().splitlines()]


def test_tiny_run_lowers_the_loss_and_logs_r_precision(run):
    workdir = run["workdir"]
    decomp = [e for e in read_log(workdir / "decomp" / "metrics.jsonl") if e.get("split") == "train"]
    assert [e["step"] for e in decomp] == [10, 20] and decomp[-1]["loss_rec"] < decomp[0]["loss_rec"]
    log = read_log(workdir / "metrics.jsonl")
    train = [e for e in log if e.get("split") == "train"]
    assert [e["step"] for e in train] == [10, 20, 30, 40]
    assert train[-1]["loss"] < train[0]["loss"], [e["loss"] for e in train]
    evals = [e for e in log if e.get("split") == "eval"]
    assert [e["step"] for e in evals] == [20, 40]
    for entry in evals:
        for k in (1, 2, 3):
            assert 0.0 <= entry[f"r_precision_top{k}"] <= 1.0
        assert entry["r_precision_top1"] <= entry["r_precision_top2"] <= entry["r_precision_top3"]
        assert np.isfinite(entry["matching_score"]) and entry["matching_score"] > 0


def test_evaluator_folder_loads_and_embeds(run):
    folder = run["workdir"] / "evaluator"
    evaluator = load_evaluator(folder)
    assert evaluator.info["step"] == 40 and evaluator.info["words_source"] == "minilm"
    assert evaluator.info["val"]["r_precision_top3"] >= 0.0
    assert evaluator.config.dim_word == 384 and evaluator.dim == 32
    mean, std = read_mean_std(run["root"])
    np.testing.assert_array_equal(evaluator.mean, mean)
    np.testing.assert_allclose(evaluator.std, evaluator_std(std))

    dataset = HumanML3DDataset(run["root"], "val", normalize=False)
    rng = np.random.default_rng(1)
    records = [dataset.get(i, rng) for i in range(len(dataset))]
    frames = max(r.length for r in records)
    raw = np.zeros((len(records), frames, 263), np.float32)
    for row, record in enumerate(records):
        raw[row, :record.length] = record.motion
        raw[row, record.length:] = 123.0  # garbage past the length is ignored
    lengths = np.array([r.length for r in records])
    motion_emb = evaluator.embed_motions(raw, lengths)
    text_emb = evaluator.embed_captions([r.tokens for r in records])
    assert motion_emb.shape == text_emb.shape == (len(records), 32)
    assert np.all(np.isfinite(motion_emb)) and np.all(np.isfinite(text_emb))
    alone = evaluator.embed_motions(np.asarray(records[0].motion)[None], [records[0].length])
    np.testing.assert_allclose(alone[0], motion_emb[0], rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(evaluator.embed_captions([records[0].tokens])[0], text_emb[0], rtol=1e-5, atol=1e-5)
    with pytest.raises(T2LMError, match="lengths"):
        evaluator.embed_motions(raw, lengths + frames)
    with pytest.raises(T2LMError, match="does not exist"):
        load_evaluator(run["workdir"] / "missing")


def test_movement_encoder_is_the_frozen_autoencoder_one(run):
    _, decomp = read_checkpoint(run["workdir"] / "decomp")
    _, match = read_checkpoint(run["workdir"])
    assert jax.tree.all(jax.tree.map(np.array_equal, decomp["params"]["movement_encoder"],
                                     match["params"]["movement_encoder"]))


def test_resuming_continues_from_the_checkpoint(run):
    workdir = run["workdir"]
    _, before = read_checkpoint(workdir)
    assert cli.main(run["argv"] + ["--config.train.total_steps=60"]) == 0
    log = read_log(workdir / "metrics.jsonl")
    messages = [e["message"] for e in log if "message" in e]
    assert any(m.startswith("restored step 40") for m in messages)
    assert [e["step"] for e in log if e.get("split") == "train"] == [10, 20, 30, 40, 50, 60]
    assert not any("restored" in m for m in messages[:2])
    decomp_messages = [e["message"] for e in read_log(workdir / "decomp" / "metrics.jsonl") if "message" in e]
    assert any("nothing to train" in m for m in decomp_messages)
    step, after = read_checkpoint(workdir)
    assert step == 60
    assert not np.array_equal(before["params"]["text_encoder"]["input_emb"]["kernel"],
                              after["params"]["text_encoder"]["input_emb"]["kernel"])
    assert load_evaluator(workdir / "evaluator").info["step"] == 60


# ----------------------------------------------------------------------------------------------------------
# the official evaluator


def test_from_official_matches_the_torch_reference(tmp_path):
    torch = pytest.importorskip("torch")
    reference = importlib.import_module("torch_evaluator_reference")
    config = EvaluatorConfig(dim_movement_enc_hidden=16, dim_movement_latent=12, dim_motion_hidden=20,
                             dim_coemb_hidden=8, dim_text_hidden=12, dim_word=6)
    modules = reference.build_torch_evaluator(config, seed=0)
    reference.save_official_layout(modules, tmp_path / "finest.tar")
    words = ["sos", "eos", "unk", "man", "walk"]
    glove, meta = tmp_path / "glove", tmp_path / "meta"
    glove.mkdir(), meta.mkdir()
    np.save(glove / "our_vab_data.npy", np.random.default_rng(0).normal(size=(5, 6)).astype(np.float32))
    (glove / "our_vab_words.pkl").write_bytes(pickle.dumps(words))
    (glove / "our_vab_idx.pkl").write_bytes(pickle.dumps({w: i for i, w in enumerate(words)}))
    rng = np.random.default_rng(2)
    mean, std = rng.normal(size=263).astype(np.float32), rng.uniform(0.5, 2.0, 263).astype(np.float32)
    np.save(meta / "mean.npy", mean), np.save(meta / "std.npy", std)

    evaluator = Evaluator.from_official(tmp_path / "finest.tar", glove, meta)
    raw = rng.normal(size=(3, 60, 263)).astype(np.float32)
    lengths = np.array([60, 44, 40])
    normalized = (raw - mean) / std
    padded = np.zeros((3, 196, 263), np.float32)
    for row, length in enumerate(lengths):
        padded[row, :length] = normalized[row, :length]
    expected = reference.torch_motion_embeddings(modules, torch.tensor(padded), torch.tensor(lengths)).numpy()
    np.testing.assert_allclose(evaluator.embed_motions(raw, lengths), expected, rtol=1e-4, atol=1e-5)
    captions = [["man/NOUN", "walk/VERB"], ["walk/VERB"]]
    word_embs, pos_onehot, sent_lens = WordVectorizer.from_folder(glove).encode_captions(captions)
    expected_text = reference.torch_text_embeddings(modules, torch.tensor(word_embs), torch.tensor(pos_onehot),
                                                    torch.tensor(sent_lens)).numpy()
    np.testing.assert_allclose(evaluator.embed_captions(captions), expected_text, rtol=1e-4, atol=1e-5)

    saved = load_evaluator(evaluator.save(tmp_path / "folder"))
    np.testing.assert_allclose(saved.embed_captions(captions), expected_text, rtol=1e-4, atol=1e-5)
    with pytest.raises(T2LMError, match="std.npy"):
        (meta / "std.npy").unlink()
        Evaluator.from_official(tmp_path / "finest.tar", glove, meta)
