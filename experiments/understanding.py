"""Calibrates the "understood as" verdict of a model folder: the score threshold between sentences it knows and
sentences outside what it learned, written into the folder's caption index (captions.safetensors).

    python3 experiments/understanding.py [--model=t2lm_jax/assets/demo_model] [--corpus=data/starter]
        [--known=experiments/text_following/heldout.json,...] [--outside=experiments/understanding/outside.json]
        [--out=experiments/results/understanding.md] [--dry-run]

Known sentences: every sentence of the held-out text-following sets (the family protocol's: sentences of the
trained families, compositions and newer families, none a corpus caption). Outside sentences: the set in
experiments/understanding/outside.json (actions no family covers and no motion-capture clip shows). Before
anything is measured, both sets are checked against --corpus's captions (none may be one, case and
punctuation ignored).

The threshold is `calibrate_threshold`'s on all sentences (the most sentences right, among the thresholds with
>= 95 % known and >= 90 % outside); the table also gives the rates of a two-fold split (calibrated on one half
of each set, measured on the other; both ways), the alternatives measured (mean of the top-3 / top-10 scores),
and every sentence on the wrong side with its nearest caption. Writes the report to --out (and the figures to
the .json beside it) and prints it; --dry-run leaves the model folder as it is.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from t2lm_jax.errors import T2LMError
from t2lm_jax.eval.text_following import corpus_text_clashes, load_prompt_streams
from t2lm_jax.files import read_json, write_text_atomic
from t2lm_jax.generate import DEMO_MODEL_DIR, Generator
from t2lm_jax.models.caption_index import INDEX_FILE, calibrate_threshold

SETS = Path("experiments/text_following")
DEFAULT_KNOWN = ",".join(str(SETS / f"{name}.json") for name in ("heldout", "heldout_compositions",
                                                                     "heldout_new_families"))
DEFAULT_OUTSIDE = Path("experiments/understanding/outside.json")
DEFAULT_OUT = Path("experiments/results/understanding.md")


def known_sentences(paths: Sequence[Path]) -> list[tuple[str, str]]:
    """(text, family) of every distinct sentence of the prompt-stream files."""
    out = {}
    for path in paths:
        for stream in load_prompt_streams(path):
            for item in stream.items:
                out.setdefault(item.text, item.family)
    return list(out.items())


def outside_sentences(path: Path) -> list[tuple[str, str]]:
    """(text, action) of the outside set."""
    document = read_json(path, "outside sentences")
    try:
        items = [(str(entry["text"]), str(entry["action"])) for entry in document["sentences"]]
    except (KeyError, TypeError) as error:
        raise T2LMError(f"{path}: expected {{'sentences': [{{'text', 'action'}}]}} ({error})") from None
    return list(dict.fromkeys(items))


def _rates(known: np.ndarray, outside: np.ndarray, threshold: float) -> tuple[float, float]:
    return float((known >= threshold).mean()), float((outside < threshold).mean())


def two_fold(known: np.ndarray, outside: np.ndarray, seed: int = 0) -> list[dict]:
    """Calibrated on one half of each set, measured on the other, both ways."""
    rng = np.random.default_rng(seed)
    known_half = rng.permutation(len(known)) < len(known) // 2
    outside_half = rng.permutation(len(outside)) < len(outside) // 2
    folds = []
    for fit in (True, False):
        chosen = calibrate_threshold(known[known_half == fit], outside[outside_half == fit])
        known_rate, outside_rate = _rates(known[known_half != fit], outside[outside_half != fit], chosen["threshold"])
        folds.append({"threshold": chosen["threshold"], "known_rate": known_rate, "outside_rate": outside_rate,
                      "known": int((known_half != fit).sum()), "outside": int((outside_half != fit).sum())})
    return folds


def main(argv: Optional[Sequence[str]] = None) -> str:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", type=Path, default=DEMO_MODEL_DIR, help="model folder with a caption index")
    parser.add_argument("--corpus", type=Path, default=Path("data/starter"),
                        help="corpus folder whose captions neither set may repeat")
    parser.add_argument("--known", default=DEFAULT_KNOWN, help="comma-separated prompt-stream files (known)")
    parser.add_argument("--outside", type=Path, default=DEFAULT_OUTSIDE, help="outside sentences (JSON)")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="markdown report (a .json beside it)")
    parser.add_argument("--dry-run", action="store_true", help="measure only; do not write the threshold")
    args = parser.parse_args(argv)
    known_paths = [Path(part) for part in args.known.split(",") if part.strip()]
    known_items, outside_items = known_sentences(known_paths), outside_sentences(args.outside)
    if len(outside_items) < 80:
        raise T2LMError(f"{args.outside}: {len(outside_items)} sentences; the calibration needs at least 80")
    clashes = sorted({text for text, _ in corpus_text_clashes([t for t, _ in known_items + outside_items],
                                                                args.corpus)})
    if clashes:
        raise T2LMError(f"{len(clashes)} sentences are captions of {args.corpus}: {clashes[:5]}")
    generator = Generator.load(args.model)
    index = generator.model.caption_index
    if index is None:
        raise T2LMError(f"{args.model}: no caption index ({INDEX_FILE}); export the model again")
    embed = lambda texts: np.asarray(generator.backbone.embed(list(texts)), np.float32)  # noqa: E731
    known_emb, outside_emb = embed(t for t, _ in known_items), embed(t for t, _ in outside_items)
    known_sorted = np.sort(index.scores(known_emb), axis=1)[:, ::-1]
    outside_sorted = np.sort(index.scores(outside_emb), axis=1)[:, ::-1]
    alternatives = []
    for name, k in (("nearest caption (used)", 1), ("mean of the 3 nearest", 3), ("mean of the 10 nearest", 10)):
        known_score, outside_score = known_sorted[:, :k].mean(axis=1), outside_sorted[:, :k].mean(axis=1)
        chosen = calibrate_threshold(known_score, outside_score)
        area = float((known_score[:, None] > outside_score[None, :]).mean()
                     + 0.5 * (known_score[:, None] == outside_score[None, :]).mean())
        alternatives.append({"score": name, "auc": area, **chosen})
    known_score, outside_score = known_sorted[:, 0], outside_sorted[:, 0]
    chosen = calibrate_threshold(known_score, outside_score)
    folds = two_fold(known_score, outside_score)
    threshold = chosen["threshold"]
    calibration = {**chosen, "known_sets": [str(p) for p in known_paths], "outside_set": str(args.outside),
                   "two_fold": folds}
    if not args.dry_run:
        index.with_calibration(threshold, calibration).save(args.model / INDEX_FILE)
    nearest_known = index.understand(known_emb)
    nearest_outside = index.understand(outside_emb)
    lines = [
        "# The \"understood as\" verdict: calibration", "",
        f"Model `{args.model}` (caption index: {index.captions_total} training captions, {len(index.texts)} kept after "
        f"merging those within {index.merge_above} cosine; text backbone {index.backbone}). Known: "
        f"{len(known_items)} distinct sentences of {', '.join(f'`{p}`' for p in known_paths)}; outside: "
        f"{len(outside_items)} sentences of `{args.outside}` ({len({a for _, a in outside_items})} actions). None "
        f"is a caption of `{args.corpus}`.", "",
        "Command: `python3 experiments/understanding.py " + " ".join(argv if argv is not None else sys.argv[1:])
        + "`", "",
        "## Scores compared", "",
        "| score | AUC (known above outside) | threshold | known | outside | both rates met |",
        "|---|---|---|---|---|---|",
        *[f"| {a['score']} | {a['auc']:.4f} | {a['threshold']:.4f} | {100 * a['known_rate']:.1f} % | "
          f"{100 * a['outside_rate']:.1f} % | {'yes' if a['met'] else 'no'} |" for a in alternatives], "",
        f"## The verdict recorded{' (dry run: not written)' if args.dry_run else ''}", "",
        f"Threshold **{threshold:.4f}** on the nearest caption's score: **{100 * chosen['known_rate']:.1f} %** of the "
        f"{chosen['known']} known sentences are known (target >= 95 %), **{100 * chosen['outside_rate']:.1f} %** of the "
        f"{chosen['outside']} outside sentences are outside (target >= 90 %).", "",
        "Two-fold check (threshold calibrated on one half of each set, rates on the other half):", "",
        "| fold | threshold | known | outside |", "|---|---|---|---|",
        *[f"| {number} | {fold['threshold']:.4f} | {100 * fold['known_rate']:.1f} % of {fold['known']} | "
          f"{100 * fold['outside_rate']:.1f} % of {fold['outside']} |" for number, fold in enumerate(folds, start=1)],
        "", "## On the wrong side", "",
        "| sentence | set | score | nearest caption (family) |", "|---|---|---|---|",
    ]
    wrong = [(text, f"known ({family})", u) for (text, family), u in zip(known_items, nearest_known)
             if u.score < threshold]
    wrong += [(text, f"outside ({action})", u) for (text, action), u in zip(outside_items, nearest_outside)
              if u.score >= threshold]
    for text, where, u in wrong:
        lines.append(f"| {text} | {where} | {u.score:.3f} | {u.nearest[0].caption} ({u.family or 'no family'}) |")
    report = "\n".join(lines) + "\n"
    write_text_atomic(args.out, report)
    figures = {"threshold": threshold, "calibration": calibration, "alternatives": alternatives,
               "known": [{"text": t, "family": f, "score": round(float(s), 4)}
                         for (t, f), s in zip(known_items, known_score)],
               "outside": [{"text": t, "action": a, "score": round(float(s), 4)}
                           for (t, a), s in zip(outside_items, outside_score)]}
    write_text_atomic(args.out.with_suffix(".json"), json.dumps(figures, indent=1) + "\n")
    print(report)
    return report


if __name__ == "__main__":
    try:
        main()
    except T2LMError as error:
        print(f"understanding: error: {error}", file=sys.stderr)
        sys.exit(2)
