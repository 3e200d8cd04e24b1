"""Every training stage run as 2 processes x 2 CPU devices against 1 process x 4 devices, and a run written
by 2 processes continued by 1: the eval rows of metrics.jsonl compared.

    python3 experiments/multiprocess_equivalence.py [--out experiments/results/multiprocess_equivalence.md]

On a starter corpus of 45 motions (8 families, 5 motions each, walk 10; built in a temporary folder): the
VQ-VAE (tiny, width 32, 12 steps), the text-to-code model on that VQ-VAE (tiny, 12 steps) and the evaluator
(tiny: autoencoder and matching phases).
For each stage: the same command as 1 process and as 2 processes (t2lm_jax.train.distributed.launch_local);
then the 2-process workdir continued to 18 steps by 1 process against 1 process run straight to 18 steps. The
table gives the largest relative difference over every eval metric and row.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

from t2lm_jax.corpus.build import build_starter_corpus
from t2lm_jax.train.distributed import launch_local

# The corpus' families: a fixed list, so that the corpus does not grow as families are added.
CORPUS_FAMILIES = ("walk", "run", "jump", "turn", "squat", "sit", "wave", "clap")

COMMON = ["--config.train.progress=False", "--config.train.log_every=6", "--config.train.eval_every=6",
          "--config.train.checkpoint_every=6"]


def stage_args(stage: str, corpus: Path, workdir: Path, steps: int, vqvae: Path) -> list[str]:
    if stage == "vqvae":
        return ["train", "--config=vqvae:tiny", f"--workdir={workdir}", f"--config.data.root={corpus}",
                "--config.data.batch_size=16", "--config.data.val_items=32", "--config.model.width=32",
                "--config.model.code_dim=32", "--config.quantizer.codebook_size=32",
                f"--config.train.total_steps={steps}", *COMMON]
    if stage == "t2m":
        return ["train", "--config=t2m:tiny", f"--workdir={workdir}", f"--config.data.root={corpus}",
                f"--config.vqvae_workdir={vqvae}", "--config.data.batch_size=16", "--config.data.val_items=32",
                "--config.data.val_split=all", f"--config.train.total_steps={steps}", *COMMON]
    return ["train", "--config=evaluator:tiny", f"--workdir={workdir}", f"--config.data.root={corpus}",
            "--config.data.val_split=all", "--config.data.batch_size=16", "--config.decomp.batch_size=16",
            "--config.decomp.steps=8", f"--config.train.total_steps={steps}", *COMMON]


def eval_rows(workdir: Path) -> dict[int, dict]:
    rows = {}
    for line in (workdir / "metrics.jsonl").read_text().splitlines():
        row = json.loads(line)
        if row.get("split") == "eval":
            rows[row["step"]] = {k: v for k, v in row.items() if k not in ("step", "wall_time", "split")}
    return rows


def largest_difference(expected: dict, got: dict) -> tuple[float, str]:
    if sorted(expected) != sorted(got):
        raise SystemExit(f"eval steps differ: {sorted(expected)} vs {sorted(got)}")
    worst, where = 0.0, ""
    for step, row in expected.items():
        for key, value in row.items():
            difference = abs(got[step][key] - value) / max(abs(value), 1e-6)
            if difference >= worst:
                worst, where = difference, f"{key} at step {step}"
    return worst, where


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="experiments/results/multiprocess_equivalence.md")
    args = parser.parse_args()
    lines = ["# Multi-process training: 2 processes x 2 devices against 1 process x 4", "",
             "`python3 experiments/multiprocess_equivalence.py` (2 CPU cores; processes on localhost, Gloo "
             "collectives):", "",
             "| stage | eval rows (steps) | 2 x 2 vs 1 x 4: largest relative difference | 2 processes → 1 process "
             "resume vs 1 process straight |", "|---|---|---|---|"]
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        corpus = tmp / "corpus"
        build_starter_corpus(corpus, seed=3, per_family=5, per_pair=0, transitions=0, deepmimic=False,
                             families=CORPUS_FAMILIES, progress=False)
        vqvae = tmp / "vqvae_one"
        for stage in ("vqvae", "t2m", "evaluator"):
            one, two = tmp / f"{stage}_one", tmp / f"{stage}_two"
            launch_local(stage_args(stage, corpus, one, 18, vqvae), 1, 4)
            launch_local(stage_args(stage, corpus, two, 12, vqvae), 2, 2)
            straight = eval_rows(one)
            first = {step: row for step, row in straight.items() if step <= 12}
            same, where = largest_difference(first, eval_rows(two))
            errors = launch_local(stage_args(stage, corpus, two, 18, vqvae), 1, 4)
            if "restored step 12" not in errors[0]:
                raise SystemExit(f"{stage}: the 1-process run did not restore step 12:\n{errors[0][-2000:]}")
            resumed, resumed_where = largest_difference(straight, eval_rows(two))
            print(f"{stage}: {same:.2e} ({where}); resume {resumed:.2e} ({resumed_where})", flush=True)
            lines.append(f"| {stage} | {len(straight)} ({', '.join(map(str, sorted(straight)))}) | {same:.2e} "
                         f"({where}) | {resumed:.2e} ({resumed_where}) |")
    text = "\n".join(lines) + "\n"
    print(text)
    Path(args.out).write_text(text)


if __name__ == "__main__":
    main()
