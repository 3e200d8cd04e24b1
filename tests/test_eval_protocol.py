"""The single-action and long-term evaluation protocols, wired with a randomly initialised model, a hashing
text backbone and a linear stand-in evaluator: result structure, determinism, the ground-truth row against a
model that knows nothing, the long-term windows and the report files."""

import dataclasses
import hashlib
import json

import jax
import numpy as np
import pytest

from t2lm_jax.data.humanml3d import HumanML3DDataset
from t2lm_jax.corpus.build import build_starter_corpus
from t2lm_jax.errors import T2LMError
from t2lm_jax.eval import metrics as m
from t2lm_jax.eval.protocol import GroundTruthWindows, long_term_protocol, long_term_scores, markdown_report, \
    protocol_key, protocol_prompts, single_action_protocol, write_report
from t2lm_jax.generate import Generator, Prompt
from t2lm_jax.models.bundle import T2LMModel
from t2lm_jax.models.quantizer import QuantizerConfig
from t2lm_jax.configs import t2m as t2m_configs
from t2lm_jax.configs import vqvae as vqvae_configs
from t2lm_jax.models.text2code import init_text2code, text2code_config
from t2lm_jax.models.vqvae import VQVAE, VQVAEConfig

# The corpora's families: fixed lists, so that the corpora do not grow as families are added; the bundled
# starter evaluator was trained on the 16 families of STARTER_EVALUATOR_FAMILIES.
CORPUS_FAMILIES = ("walk", "run", "jump", "turn", "squat", "sit", "wave", "clap")
STARTER_EVALUATOR_FAMILIES = ("bow", "clap", "hop", "jump", "kick", "punch", "raise_arms", "run", "side_step",
                              "sit", "squat", "stretch", "turn", "walk", "walk_sideways", "wave")


class HashingBackbone:
    """Deterministic unit vectors per text (no model)."""

    name, weights_hash, dim = "hashing", "0", 24

    def embed(self, texts, batch_size=64):
        rows = []
        for text in texts:
            seed = int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], "little")
            vector = np.random.default_rng(seed).normal(size=self.dim)
            rows.append(vector / np.linalg.norm(vector))
        return np.stack(rows).astype(np.float32)


class LinearEvaluator:
    """Motion embedding: a fixed projection of the mean and std over frames of the raw features; caption
    embedding: hashed words averaged. Enough structure for FID / diversity to separate real from random."""

    def __init__(self, dim=263, width=16):
        rng = np.random.default_rng(0)
        self.projection = rng.normal(size=(2 * dim, width)) / np.sqrt(dim)
        self.width = width

    def embed_motions(self, features, lengths):
        rows = []
        for f, n in zip(features, lengths):
            part = f[:n]
            rows.append(np.concatenate([part.mean(0), part.std(0)]) @ self.projection)
        return np.stack(rows)

    def embed_captions(self, tokens):
        out = []
        for sentence in tokens:
            words = [HashingBackbone().embed([t.split("/")[0]])[0, :self.width] for t in sentence]
            out.append(np.mean(words, axis=0))
        return np.stack(out)


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    root = tmp_path_factory.mktemp("protocol") / "starter"
    build_starter_corpus(root, seed=9, per_family=6, per_pair=0, transitions=0, deepmimic=False, progress=False,
                         families=CORPUS_FAMILIES)  # 54 motions, 42 in train
    dataset = HumanML3DDataset(root, split="train", normalize=False)
    raw = HumanML3DDataset(root, split="train", normalize=True)
    section = {**vqvae_configs.get_config("tiny").model, "width": 32, "code_dim": 32}
    vqvae = VQVAE(VQVAEConfig.from_mapping(section), QuantizerConfig(num_books=2, codebook_size=16, code_dim=32))
    params, extra = vqvae.init(jax.random.PRNGKey(0))
    cfg = text2code_config(t2m_configs.get_config("tiny").model, text_dim=24, num_books=2, codebook_size=16,
                           max_code_len=49)
    t2c = init_text2code(cfg, jax.random.PRNGKey(1))["params"]
    model = T2LMModel.of(vqvae, params, extra, raw.mean, raw.std, cfg, t2c, "hashing", 40, 196)
    return {"dataset": dataset, "generator": Generator(model, backbone=HashingBackbone()), "batch_size": 16,
            "evaluator": LinearEvaluator()}


def test_protocol_prompts_clip_lengths_and_sampling_is_deterministic(setup):
    generator = setup["generator"]
    records = [setup["dataset"].get(0, np.random.default_rng(0))] * 4
    records = [dataclasses.replace(r, length=n) for r, n in zip(records, [10, 40, 100, 300])]
    assert [p.frames for p in protocol_prompts(generator, records)] == [40, 40, 100, 196]
    prompts = [Prompt("a person walks", 48), Prompt("a person waves", 60)]
    first = generator.sentence_codes(prompts, protocol_key([0, 1]), batch_size=16)
    again = generator.sentence_codes(prompts, protocol_key([0, 1]), batch_size=16)
    other = generator.sentence_codes(prompts, protocol_key([0, 2]), batch_size=16)
    assert [c.shape for c in first] == [(12, 2), (15, 2)]
    assert all(np.array_equal(a, b) for a, b in zip(first, again))
    assert not all(np.array_equal(a, b) for a, b in zip(first, other))
    assert generator.decode([first[0]])[0].shape == (48, 263)
    # Batches of 16 rows are independent of what else is in the batch (padding repeats the last row).
    alone = generator.sentence_codes(prompts[:1], protocol_key([0, 1]), batch_size=16)
    np.testing.assert_array_equal(alone[0], first[0])


def test_single_action_protocol(setup):
    results = single_action_protocol(setup["generator"], setup["evaluator"], setup["dataset"], replications=2,
                                     seed=0, mm_texts=2, batch_size=setup["batch_size"], progress=False)
    assert results["replications"] == 2 and results["items"] % 32 == 0 and results["items"] >= 32
    gt, model = results["ground_truth"], results["model"]
    assert set(gt) == {"R@1", "R@2", "R@3", "FID", "MM-dist", "Diversity"}
    assert set(model) == set(gt) | {"MultiModality"}
    for row in (gt, model):
        assert 0 <= row["R@1"][0] <= row["R@2"][0] <= row["R@3"][0] <= 1
        assert all(conf >= 0 for _, conf in row.values())
    # Ground-truth windows match the reference statistics far better than an untrained model's motions.
    assert gt["FID"][0] < 0.1 * model["FID"][0], (gt["FID"], model["FID"])
    again = single_action_protocol(setup["generator"], setup["evaluator"], setup["dataset"], replications=2,
                                   seed=0, mm_texts=2, batch_size=setup["batch_size"], progress=False)
    assert again == results
    text = markdown_report({"single": results})
    assert "| ground truth |" in text and "R@3 generated / ground truth" in text


def test_single_action_row_matches_the_metric_functions(setup):
    """One replication recomputed by hand from the same draws."""
    dataset, evaluator = setup["dataset"], setup["evaluator"]
    results = single_action_protocol(setup["generator"], evaluator, dataset, replications=1, seed=5,
                                     batch_size=setup["batch_size"], progress=False)
    rng = np.random.default_rng([5, 0])
    order = rng.permutation(len(dataset))
    records = [dataset.get(int(i), rng) for i in order][:len(dataset) // 32 * 32]
    text_emb = evaluator.embed_captions([r.tokens for r in records])
    gt_emb = evaluator.embed_motions([r.motion for r in records], [r.length for r in records])
    precision = m.r_precision(text_emb, gt_emb)
    assert results["ground_truth"]["R@1"][0] == pytest.approx(float(precision.accuracy[0]))
    assert results["ground_truth"]["MM-dist"][0] == pytest.approx(float(precision.matching_distance), rel=1e-6)


def test_long_term_protocol_and_report(setup, tmp_path):
    results = long_term_protocol(setup["generator"], setup["evaluator"], setup["dataset"], num_streams=6, seed=0,
                                 batch_size=setup["batch_size"], progress=False)
    assert set(results) == {"concat", "independent", "blend", "ground_truth", "streams"}
    for method in ("concat", "independent", "blend"):
        row = results[method]
        assert all(np.isfinite(row[k]) for k in ("SS-FID", "SS-Div", "TS-FID", "TS-Div", "Peak Jerk", "AUJ"))
        assert row["ts_windows"] > 0 and row["ss_windows"] >= row["ts_windows"] // 2 and row["jerk_windows"] > 0
    # Blending shortens the streams by 8 frames per junction: never more sliding windows than independent.
    assert results["blend"]["ss_windows"] <= results["independent"]["ss_windows"]
    assert results["independent"]["ss_windows"] == results["concat"]["ss_windows"]
    assert results["ground_truth"]["jerk_level"] > 0
    out = write_report({"long": results}, tmp_path / "report", title="protocol test")
    assert json.loads((out / "results.json").read_text())["long"]["streams"] == 6
    assert "| concat |" in (out / "results.md").read_text()
    with pytest.raises(T2LMError, match="not empty"):
        write_report({"long": results}, out)


def test_long_term_scores_need_two_windows_of_each_kind(setup):
    """Too few streams for a Frechet distance: one line naming the count and the flag, not a metric's error."""
    ground_truth = GroundTruthWindows.of(setup["evaluator"], setup["dataset"])
    motion = setup["dataset"].entry_motion(0)
    one_stream = [(np.concatenate([motion] * 5)[:200], [100])]  # 4 sliding windows, 1 transition window
    with pytest.raises(T2LMError, match=r"at least 2 transition windows of 80 frames; 1 streams gave 1 .*--streams"):
        long_term_scores(setup["evaluator"], one_stream, ground_truth, np.random.default_rng(0))
    two_streams = one_stream + [(one_stream[0][0][:150], [75])]
    scores = long_term_scores(setup["evaluator"], two_streams, ground_truth, np.random.default_rng(0))
    assert scores["ts_windows"] == 2 and scores["ss_windows"] == 4 + 2 and np.isfinite(scores["TS-FID"])


def test_protocols_need_raw_features(setup, tmp_path):
    normalized = HumanML3DDataset(setup["dataset"].root, split="train", normalize=True)
    with pytest.raises(T2LMError, match="normalize=False"):
        single_action_protocol(setup["generator"], setup["evaluator"], normalized, replications=1)
    with pytest.raises(T2LMError, match="normalize=False"):
        long_term_protocol(setup["generator"], setup["evaluator"], normalized, num_streams=1)


def test_cli_evaluate_with_the_bundled_model_and_evaluator(tmp_path, capsys):
    from t2lm_jax import cli

    root = tmp_path / "starter"
    # The families the bundled evaluator was trained on, 20 motions per unit of weight: 340 motions, 34 in test
    # (2 of every family, 4 walks).
    build_starter_corpus(root, seed=4, per_family=20, per_pair=0, transitions=0, deepmimic=False, progress=False,
                         families=STARTER_EVALUATOR_FAMILIES)
    out = tmp_path / "report"
    code = cli.main(["t2lm", "evaluate", f"--data={root}", "--evaluator=starter", f"--out={out}",
                     "--replications=2", "--streams=4"])
    printed = capsys.readouterr().out
    assert code == 0, printed
    results = json.loads((out / "results.json").read_text())
    assert results["split"] == "test" and results["single"]["replications"] == 2
    assert set(results["long"]) >= {"concat", "independent", "blend"}
    assert "| ground truth |" in printed and "| concat |" in printed
    # The starter evaluator ranks ground-truth captions well above chance (3/32 for R@3).
    assert results["single"]["ground_truth"]["R@3"][0] > 0.5
    for flags, message in [(["--protocol=single,sideways"], "--protocol"), (["--replications=0"], "--replications"),
                           (["--methods=concat,morph"], "--methods"),
                           (["--evaluator_checkpoint=x.tar"], "either --evaluator")]:
        target = tmp_path / "never"
        code = cli.main(["t2lm", "evaluate", f"--data={root}", "--evaluator=starter", f"--out={target}", *flags])
        err = capsys.readouterr().err
        assert code == 2 and message in err and not target.exists(), (flags, err)
    code = cli.main(["t2lm", "evaluate", f"--data={root}", f"--out={tmp_path / 'x'}"])
    assert code == 2 and "--evaluator=DIR is required" in capsys.readouterr().err
