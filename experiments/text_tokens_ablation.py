"""Ablation: H1 reading the pooled sentence embedding only (the paper's design) vs also the token states.

    python3 experiments/text_tokens_ablation.py --data=data/starter --demo=runs/demo --steps=4000 \
        --workdir=runs/tokens_ablation [--out=experiments/results/text_tokens_ablation.md]

Uses the demo model's VQ-VAE run (DEMO/vqvae) and its text-to-code run (DEMO/t2m, `t2m.py:demo`, 32 token states).
Trains the same config with `--config.text.tokens=0` for --steps steps (same seed, batches and learning-rate
schedule up to that step), exports both at that step (the demo run keeps every checkpoint) and judges both
with the text-following protocol on the held-out prompts (seeds 0 and 1), plus the MiniLM cosine between
sentences that differ only in their side word.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from t2lm_jax.configs import t2m as t2m_configs  # noqa: E402
from t2lm_jax.eval.text_following import load_prompt_streams, text_following, text_following_summary  # noqa: E402
from t2lm_jax.generate import Generator  # noqa: E402
from t2lm_jax.train.stages import train_and_evaluate  # noqa: E402
from t2lm_jax.train.text2code import export_model  # noqa: E402

HELDOUT = REPO / "experiments" / "text_following" / "heldout.json"
SIDE_PAIRS = [
    ("a person waves with the left hand.", "a person waves with the right hand."),
    ("someone hops on the left foot three times.", "someone hops on the right foot three times."),
    ("a man walks sideways to the left.", "a man walks sideways to the right."),
    ("the woman kicks forward with her left leg.", "the woman kicks forward with her right leg."),
    ("turn ninety degrees to the left.", "turn ninety degrees to the right."),
]


def _row(name: str, summary: dict) -> str:
    cells = []
    for seed, (passed, total) in summary["overall"].items():
        cells.append(f"{passed}/{total} ({100 * passed / total:.0f} %)")
    sided = {}
    for key, per_seed in summary["sides"].items():
        for seed, (passed, total) in per_seed.items():
            counts = sided.setdefault(seed, [0, 0])
            counts[0] += passed
            counts[1] += total
    cells += [f"{p}/{t} ({100 * p / t:.0f} %)" for p, t in sided.values()]
    return f"| {name} | " + " | ".join(cells) + " |"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", default="data/starter")
    parser.add_argument("--demo", default="runs/demo", help="workdir of experiments/train_demo.py")
    parser.add_argument("--steps", type=int, default=4000)
    parser.add_argument("--workdir", default="runs/tokens_ablation")
    parser.add_argument("--out", default=str(REPO / "experiments" / "results" / "text_tokens_ablation.md"))
    args = parser.parse_args()
    demo, work = Path(args.demo), Path(args.workdir)
    started = time.perf_counter()
    config = t2m_configs.get_config("demo")
    config.data.root, config.vqvae_workdir = args.data, str(demo / "vqvae")
    config.text.tokens = 0
    config.train.total_steps = args.steps
    train_and_evaluate(config, work / "t2m_pooled")
    train_seconds = time.perf_counter() - started
    streams = load_prompt_streams(HELDOUT)
    rows, details = [], []
    for name, run in (("pooled embedding only (tokens 0, the paper)", work / "t2m_pooled"),
                      ("pooled + 32 token states (the demo model)", demo / "t2m")):
        folder = export_model(run, work / f"model_{run.name}", step=args.steps, overwrite=True)
        results = text_following(Generator.load(folder), streams, seeds=(0, 1))
        summary = text_following_summary(results)
        rows.append(_row(name, summary))
        details.append((name, summary))
    from t2lm_jax.text.select import load_text_backbone

    backbone = load_text_backbone("minilm", use_cache=False)
    cosines = []
    for left, right in SIDE_PAIRS:
        vectors = backbone.embed([left, right])
        cosines.append(f"| {left} | {right} | {float(np.dot(vectors[0], vectors[1])):.4f} |")
    seeds = list(details[0][1]["overall"])
    lines = [
        "# Ablation: token states for H1", "",
        f"Command: `python3 experiments/text_tokens_ablation.py --data={args.data} --demo={args.demo} "
        f"--steps={args.steps} --workdir={args.workdir}` (the pooled-only run trained in {train_seconds:.0f} s).", "",
        f"Both text-to-code models: `t2m.py:demo` on the codes of `{demo / 'vqvae'}`, exported at step {args.steps} "
        "(same seed, batches and learning rate up to there); judged by the text-following protocol on "
        f"`experiments/text_following/heldout.json` ({sum(len(s.items) for s in streams)} sentences).", "",
        "| H1 reads | " + " | ".join(f"all sentences, seed {s}" for s in seeds) + " | "
        + " | ".join(f"sided sentences, seed {s}" for s in seeds) + " |",
        "|---|" + "---:|" * (2 * len(seeds)), *rows, "",
        "Per family (passed / total, seeds " + ", ".join(seeds) + "):", "",
        "| family | " + " | ".join(name for name, _ in details) + " |", "|---|" + "---:|" * len(details)]
    for family in sorted(details[0][1]["families"]):
        cells = [" / ".join(f"{p}/{t}" for p, t in summary["families"][family].values()) for _, summary in details]
        lines.append(f"| {family} | " + " | ".join(cells) + " |")
    lines += ["", "MiniLM sentence embeddings (L2-normalised) of sentences that differ only in the side word:", "",
              "| sentence | sentence | cosine |", "|---|---|---:|", *cosines, ""]
    Path(args.out).write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
