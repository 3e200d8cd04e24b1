"""Per-family VQ-VAE reconstruction (MPJPE, root-aligned, wrist and ankle errors) of VQ-VAE runs or model folders.

    python3 experiments/vqvae_families.py --data=data/starter --split=val runs/vq_a runs/vq_b t2lm_jax/assets/demo_model
        [--out=experiments/results/vqvae_families.md]

Each positional argument is a `t2lm train --config=vqvae` workdir (newest checkpoint, or
DIR@STEP) or a model folder (`t2lm export`); one table per argument (`t2lm_jax.eval.reconstruction`). With
--judge the family detectors also judge every reconstruction against its true params.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from t2lm_jax.eval.reconstruction import family_reconstruction, reconstruction_markdown  # noqa: E402


def load(source: str):
    """(auto-encoder, description) of a workdir[@step] (its `VQVAERun`) or a model folder (its `T2LMModel`)."""
    path, _, step = source.partition("@")
    if (Path(path) / "model.json").is_file():
        from t2lm_jax.models.bundle import load_model

        return load_model(path), f"model folder {path}"
    from t2lm_jax.train.text2code import load_vqvae_run

    run = load_vqvae_run(path, int(step) if step else None)
    return run, f"VQ-VAE run {path}, step {run.step}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("sources", nargs="+", help="VQ-VAE workdirs (DIR or DIR@STEP) or model folders")
    parser.add_argument("--data", default="data/starter")
    parser.add_argument("--split", default="val")
    parser.add_argument("--out", default=None, help="also write the tables to this markdown file")
    parser.add_argument("--judge", action="store_true",
                        help="also run the family detectors on the reconstructions (t2lm_jax.eval.families)")
    args = parser.parse_args()
    sections = []
    for source in args.sources:
        started = time.perf_counter()
        autoencoder, description = load(source)
        rows = family_reconstruction(autoencoder, args.data, args.split, judge=args.judge)
        table = reconstruction_markdown(rows)
        section = (f"### {description}\n\nsplit `{args.split}` of `{args.data}`, whole motions, errors in mm "
                   f"({time.perf_counter() - started:.1f} s)\n\n{table}\n")
        print(section, flush=True)
        sections.append(section)
    if args.out:
        command = "python3 experiments/vqvae_families.py " + " ".join(sys.argv[1:])
        Path(args.out).write_text(f"# Per-family VQ-VAE reconstruction\n\nCommand: `{command}`\n\n"
                                  + "\n".join(sections))


if __name__ == "__main__":
    main()
