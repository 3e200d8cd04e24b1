"""The evaluation protocols behind `t2lm evaluate`: Guo et al.'s single-action protocol and T2LM's long-term one.

Both score motions through an evaluator (any object with `embed_motions(features [B, T, D] raw, lengths [B])
-> [B, E]` and `embed_captions(tokens: list of 'word/POS' tuples) -> [B, E]`, e.g. the folder written by the
evaluator stage or the converted official checkpoint) and a `t2lm_jax.generate.Generator` (a model folder with
how to sample and decode).

Single action (per replication r of R, seed [seed, r]): every entry of the split contributes one random caption
and one random window (the reference loader's `get`), in a shuffled order; the model generates one motion per
caption at the window's length. Rows: ground truth and the model, each with R-precision top-1/2/3 (pools of
32), FID against ground-truth statistics computed once from a separate draw, MM-dist, Diversity (300 pairs),
and for the model MultiModality (`mm_texts` captions × 30 samples, 10 pairs) when mm_texts > 0.

Long term: `num_streams` streams of 2-4 random captions of the split with their window lengths; each stream's
codes are sampled once (seed [seed, stream]) and decoded by every method (`concat`, `independent`, `blend`), so
the methods differ only in decoding. SS-FID/SS-Div: 80-frame windows, stride 40, of the generated streams
against 80-frame windows of the ground-truth motions; TS-FID/TS-Div: 80-frame windows centred on each
transition against the same ground-truth windows; Peak Jerk and AUJ (FlowMDM) over 60-frame windows centred
on the transitions, AUJ measured against the mean jerk of 60-frame windows of the ground-truth motions.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Protocol, Sequence

import jax
import numpy as np
from tqdm.auto import tqdm

from t2lm_jax.data.humanml3d import HumanML3DDataset
from t2lm_jax.errors import T2LMError
from t2lm_jax.eval import metrics as m
from t2lm_jax.decode import junction_frames
from t2lm_jax.generate import Generator, Prompt
from t2lm_jax.motion.representation import features_to_joints

DEFAULT_METHODS = ("concat", "independent", "blend")  # compared by default (transition needs its own VQ-VAE)


class MotionEvaluator(Protocol):
    def embed_motions(self, features: np.ndarray, lengths: np.ndarray) -> np.ndarray: ...

    def embed_captions(self, tokens: Sequence[Sequence[str]]) -> np.ndarray: ...


# ----------------------------------------------------------------------------------------------------------
# generation


def protocol_key(seed) -> jax.Array:
    """The sampling key of a protocol draw: PRNGKey(0) folded with each value of `seed` (an int or a list)."""
    key = jax.random.PRNGKey(0)
    for value in np.atleast_1d(seed):
        key = jax.random.fold_in(key, int(value))
    return key


def protocol_prompts(generator: Generator, records) -> list[Prompt]:
    """One prompt per dataset record (caption, window length). A window outside the model's trained range is
    asked at the nearest trained length (the protocol's choice; the Generator refuses such lengths)."""
    model = generator.model
    return [Prompt(r.caption, int(np.clip(r.length, model.min_frames, model.max_frames))) for r in records]


# ----------------------------------------------------------------------------------------------------------
# single action


def _draw(dataset: HumanML3DDataset, rng: np.random.Generator, pool: int) -> list:
    """One record per entry (random caption and window), shuffled, cut to a multiple of `pool`."""
    order = rng.permutation(len(dataset))
    records = [dataset.get(int(index), rng) for index in order]
    usable = len(records) // pool * pool
    if usable == 0:
        raise T2LMError(f"{dataset.root}: split {dataset.split!r} has {len(records)} usable entries, fewer than "
                        f"one R-precision pool of {pool}")
    return records[:usable]


def _embed_records(evaluator: MotionEvaluator, features: Sequence[np.ndarray]) -> np.ndarray:
    lengths = np.array([len(f) for f in features], np.int32)
    padded = np.zeros((len(features), int(lengths.max()), features[0].shape[-1]), np.float32)
    for row, f in enumerate(features):
        padded[row, :len(f)] = f
    return np.asarray(evaluator.embed_motions(padded, lengths))


def _row(text_emb, motion_emb, gt_stats, rng) -> dict:
    precision = m.r_precision(text_emb, motion_emb, top_k=3)
    mu, cov = m.activation_statistics(motion_emb)
    return {
        "R@1": float(precision.accuracy[0]), "R@2": float(precision.accuracy[1]),
        "R@3": float(precision.accuracy[2]),
        "FID": m.frechet_distance_from_stats(mu, cov, *gt_stats),
        "MM-dist": float(precision.matching_distance),
        "Diversity": m.diversity(motion_emb, min(m.DIVERSITY_PAIRS, len(motion_emb)), rng=rng),
    }


def single_action_protocol(generator: Generator, evaluator: MotionEvaluator, dataset: HumanML3DDataset,
                           replications: int = 20, seed: int = 0, mm_texts: int = 0, batch_size: int = 64,
                           progress: bool = True) -> dict:
    """{"ground_truth": {metric: (mean, conf)}, "model": {...}, "replications": R, "items": N}."""
    if dataset.normalize:
        raise T2LMError("single_action_protocol needs a dataset with normalize=False (raw features)")
    pool = m.R_PRECISION_POOL_SIZE
    reference = _draw(dataset, np.random.default_rng([seed, 1_000_003]), pool)
    gt_stats = m.activation_statistics(_embed_records(evaluator, [r.motion for r in reference]))
    gt_rows, model_rows = [], []
    for rep in tqdm(range(replications), desc="single-action", disable=not progress):
        rng = np.random.default_rng([seed, rep])
        records = _draw(dataset, rng, pool)
        text_emb = np.asarray(evaluator.embed_captions([r.tokens for r in records]))
        gt_emb = _embed_records(evaluator, [r.motion for r in records])
        generated = generator.sentence_features(protocol_prompts(generator, records), protocol_key([seed, rep]),
                                                batch_size)
        gen_emb = _embed_records(evaluator, generated)
        gt_rows.append(_row(text_emb, gt_emb, gt_stats, rng))
        row = _row(text_emb, gen_emb, gt_stats, rng)
        if mm_texts:
            chosen = records[:mm_texts]
            samples = [generator.sentence_features(protocol_prompts(generator, [r] * m.MULTIMODALITY_SAMPLES),
                                                   protocol_key([seed, rep, 7, i]), batch_size)
                       for i, r in enumerate(chosen)]
            mm_emb = np.stack([_embed_records(evaluator, s) for s in samples])
            row["MultiModality"] = m.multimodality(mm_emb, m.MULTIMODALITY_PAIRS, rng=rng)
        model_rows.append(row)
    summarize = lambda rows: {k: tuple(float(x) for x in v) for k, v in m.summarize_replications(rows).items()}
    return {"ground_truth": summarize(gt_rows), "model": summarize(model_rows), "replications": replications,
            "items": len(reference)}


# ----------------------------------------------------------------------------------------------------------
# long term


def decode_stream(decoder, codes: list[np.ndarray], method: str):
    """(raw features [T, D], transition frames) of one stream's per-sentence codes decoded by `method`
    through `decoder.decode(codes, method)` (a `Generator`, or a `MotionDecoder` of a VQ-VAE alone);
    transitions are `decode.junction_frames`."""
    features, spans = decoder.decode(codes, method)
    return features, junction_frames(spans)


@dataclasses.dataclass(frozen=True)
class GroundTruthWindows:
    """What long-term scores are measured against: evaluator embeddings of the split's 80-frame windows
    (stride 40) and the mean jerk of its 60-frame windows (m/frame^3)."""

    embeddings: np.ndarray
    jerk_level: float

    @classmethod
    def of(cls, evaluator: MotionEvaluator, dataset: HumanML3DDataset) -> "GroundTruthWindows":
        if dataset.normalize:
            raise T2LMError("long-term scores need a dataset with normalize=False (raw features)")
        window, stride, jerk_window = m.LONG_TERM_WINDOW, m.LONG_TERM_STRIDE, m.JERK_TRANSITION_WINDOW
        features = [dataset.entry_motion(i) for i in range(len(dataset))]
        windows = [f[s:s + window] for f in features for s in m.sliding_window_starts(len(f), window, stride)]
        if len(windows) < 2:
            raise T2LMError(f"{dataset.root}: split {dataset.split!r} has fewer than 2 windows of {window} frames")
        joints = [np.asarray(features_to_joints(f)) for f in features if len(f) >= jerk_window]
        jerk_windows = np.stack([j[s:s + jerk_window] for j in joints
                                 for s in m.sliding_window_starts(len(j), jerk_window, jerk_window)])
        return cls(_embed_records(evaluator, windows), float(np.mean(np.asarray(m.jerk_curve(jerk_windows)))))


def long_term_scores(evaluator: MotionEvaluator, decoded: Sequence[tuple[np.ndarray, Sequence[int]]],
                     ground_truth: GroundTruthWindows, rng: np.random.Generator) -> dict:
    """SS-FID/SS-Div, TS-FID/TS-Div, Peak Jerk and AUJ of decoded streams [(raw features [T, D], transition
    frames)], plus the window counts."""
    window, stride = m.LONG_TERM_WINDOW, m.LONG_TERM_STRIDE
    ss = [f[s:s + window] for f, _ in decoded for s in m.sliding_window_starts(len(f), window, stride)]
    ts = [f[s:s + window] for f, t in decoded for s in m.transition_window_starts(len(f), t, window)]
    for kind, windows in (("sliding", ss), ("transition", ts)):
        if len(windows) < 2:  # a Frechet distance needs two
            raise T2LMError(f"long-term scores need at least 2 {kind} windows of {window} frames; {len(decoded)} "
                            f"streams gave {len(windows)} (more streams: --streams, num_streams)")
    ss_metrics = m.window_embeddings_metrics(_embed_records(evaluator, ss), ground_truth.embeddings, rng=rng)
    ts_metrics = m.window_embeddings_metrics(_embed_records(evaluator, ts), ground_truth.embeddings, rng=rng)
    joints = [np.asarray(features_to_joints(f)) for f, _ in decoded]
    jerk = m.transition_jerk(joints, [t for _, t in decoded], gt_level=ground_truth.jerk_level,
                             window=m.JERK_TRANSITION_WINDOW)
    return {
        "SS-FID": ss_metrics.fid, "SS-Div": ss_metrics.diversity, "TS-FID": ts_metrics.fid,
        "TS-Div": ts_metrics.diversity, "Peak Jerk": float(jerk.peak_jerk), "AUJ": float(jerk.area_under_jerk),
        "ss_windows": ss_metrics.num_generated, "ts_windows": ts_metrics.num_generated,
        "jerk_windows": jerk.num_windows,
    }


def draw_streams(dataset: HumanML3DDataset, num_streams: int, rng: np.random.Generator, min_sentences: int = 2,
                 max_sentences: int = 4) -> list[list]:
    """Streams of min..max distinct random records (caption, window) of the split."""
    if len(dataset) < max_sentences:
        raise T2LMError(f"{dataset.root}: split {dataset.split!r} has {len(dataset)} entries, fewer than "
                        f"{max_sentences} sentences per stream")
    streams = []
    for _ in range(num_streams):
        count = int(rng.integers(min_sentences, max_sentences + 1))
        streams.append([dataset.get(int(i), rng) for i in rng.choice(len(dataset), size=count, replace=False)])
    return streams


def long_term_protocol(generator: Generator, evaluator: MotionEvaluator, dataset: HumanML3DDataset,
                       num_streams: int = 64, methods: Sequence[str] = DEFAULT_METHODS, seed: int = 0,
                       min_sentences: int = 2, max_sentences: int = 4, batch_size: int = 64,
                       progress: bool = True) -> dict:
    """{method: `long_term_scores`, "ground_truth": {"jerk_level", "windows"}, "streams": S}."""
    ground_truth = GroundTruthWindows.of(evaluator, dataset)
    rng = np.random.default_rng([seed, 2_000_003])
    streams = draw_streams(dataset, num_streams, rng, min_sentences, max_sentences)
    flat_codes = generator.sentence_codes(protocol_prompts(generator, [r for s in streams for r in s]),
                                          protocol_key([seed, 3]), batch_size)
    stream_codes, position = [], 0
    for stream in streams:
        stream_codes.append(flat_codes[position:position + len(stream)])
        position += len(stream)
    results = {}
    for method in methods:
        decoded = [decode_stream(generator, codes, method)
                   for codes in tqdm(stream_codes, desc=f"long-term {method}", disable=not progress)]
        results[method] = long_term_scores(evaluator, decoded, ground_truth, rng)
    results["ground_truth"] = {"jerk_level": ground_truth.jerk_level, "windows": len(ground_truth.embeddings)}
    results["streams"] = num_streams
    return results


# ----------------------------------------------------------------------------------------------------------
# reports


def _fmt(value) -> str:
    if isinstance(value, (tuple, list)):
        mean, conf = value
        return f"{mean:.3f} ± {conf:.3f}"
    if isinstance(value, float):
        return f"{value:.4f}" if math.isfinite(value) else str(value)
    return str(value)


def markdown_report(results: dict, title: str = "Evaluation") -> str:
    """Markdown tables of `single_action_protocol` / `long_term_protocol` results (keys "single", "long")."""
    lines = [f"# {title}", ""]
    single = results.get("single")
    if single:
        names = list(single["model"])
        lines += [f"## Single action ({single['replications']} replications of {single['items']} captions; "
                  "mean ± 1.96·std/√R)", "", "| | " + " | ".join(names) + " |",
                  "|---|" + "---|" * len(names)]
        for row in ("ground_truth", "model"):
            lines.append(f"| {row.replace('_', ' ')} | "
                         + " | ".join(_fmt(single[row].get(n, "–")) for n in names) + " |")
        gt, gen = single["ground_truth"]["R@3"][0], single["model"]["R@3"][0]
        lines += ["", f"R@3 generated / ground truth: {gen / gt:.3f}" if gt else "", ""]
    long = results.get("long")
    if long:
        names = ["SS-FID", "SS-Div", "TS-FID", "TS-Div", "Peak Jerk", "AUJ"]
        methods = [k for k in long if k not in ("ground_truth", "streams")]
        lines += [f"## Long term ({long['streams']} streams of 2-4 sentences)", "",
                  "| method | " + " | ".join(names) + " | windows SS / TS / jerk |",
                  "|---|" + "---|" * (len(names) + 1)]
        for method in methods:
            row = long[method]
            lines.append(f"| {method} | " + " | ".join(_fmt(row[n]) for n in names)
                         + f" | {row['ss_windows']} / {row['ts_windows']} / {row['jerk_windows']} |")
        lines += ["", f"Ground-truth jerk level (mean over 60-frame windows of the split's motions, m/frame³): "
                  f"{long['ground_truth']['jerk_level']:.5f}; ground-truth windows: {long['ground_truth']['windows']}",
                  ""]
    return "\n".join(lines) + "\n"


def write_report(results: dict, out: str | Path, title: str = "Evaluation", overwrite: bool = False) -> Path:
    """OUT/results.json and OUT/results.md, written together (`files.staged_folder`)."""
    from t2lm_jax.files import staged_folder

    with staged_folder(out, overwrite, what="--out") as staging:
        (staging / "results.json").write_text(json.dumps(results, indent=2, sort_keys=True) + "\n")
        (staging / "results.md").write_text(markdown_report(results, title))
    return Path(out)


__all__ = ["DEFAULT_METHODS", "GroundTruthWindows", "MotionEvaluator", "decode_stream",
           "draw_streams", "long_term_protocol", "protocol_key", "protocol_prompts", "long_term_scores", "markdown_report", "single_action_protocol",
           "write_report"]
