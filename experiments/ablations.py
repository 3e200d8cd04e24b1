"""The paper's two VQ-VAE ablations at tiny scale on the starter corpus: transition latents and codebooks.

    python3 experiments/ablations.py --data=data/starter --workdir=runs/ablations [--steps=1000]

Every variant is a VQ-VAE trained with `t2lm train --config=vqvae:tiny` (width 64,
d 64, `--steps` updates, resumable) and these overrides:
  transition latents: K=2, C=256, n = 0, 2, 4, 6 learned transition vectors (`--config.transition.num_latents`)
  codebooks:          (K, C) in (1, 256), (1, 512), (2, 256), (2, 512), (4, 256)
Scores, on the test split, with the bundled starter-corpus evaluator (`t2lm evaluate --evaluator=starter`):
  reconstruction  MPJPE (mm, recovered global joints) and FID_VQ (evaluator embeddings of the
                  reconstructions against the originals) on the first 64 frames of every test motion;
  long term       streams of 2-4 such test windows: each window encoded by the VQ-VAE (oracle codes, so the
                  text-to-code model plays no part and only the decoding differs), the streams decoded by
                  concatenation (n = 0) or with the transition latents between segments (n > 0); SS-FID,
                  TS-FID, Peak Jerk and AUJ against the test motions' windows (`eval.protocol.long_term_scores`).
Writes experiments/results/ablations.md and .json.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from t2lm_jax.configs import vqvae as vqvae_configs  # noqa: E402
from t2lm_jax.data.humanml3d import HumanML3DDataset  # noqa: E402
from t2lm_jax.eval import metrics as m  # noqa: E402
from t2lm_jax.evaluator.pretrained import STARTER_EVALUATOR_DIR, load_evaluator  # noqa: E402
from t2lm_jax.eval.protocol import GroundTruthWindows, decode_stream, long_term_scores  # noqa: E402
from t2lm_jax.motion.representation import features_to_joints  # noqa: E402
from t2lm_jax.train.stages import train_and_evaluate  # noqa: E402
from t2lm_jax.train.text2code import load_vqvae_run  # noqa: E402

WINDOW = 64
TRANSITION_VARIANTS = [0, 2, 4, 6]
CODEBOOK_VARIANTS = [(1, 256), (1, 512), (2, 256), (2, 512), (4, 256)]


def _train(workdir: Path, data: str, steps: int, books: int, size: int, transition: int) -> float:
    started = time.perf_counter()
    config = vqvae_configs.get_config("tiny")
    config.data.root = data
    config.train.total_steps = steps
    config.optim.decay_steps = (int(steps * 0.8),)
    config.quantizer.num_books, config.quantizer.codebook_size = books, size
    config.transition.num_latents = transition
    config.train.progress = False
    train_and_evaluate(config, workdir)
    return time.perf_counter() - started


def _score(run, evaluator, windows: np.ndarray, streams: list[list[int]], ground_truth, seed: int) -> dict:
    vqvae = run.vqvae
    normalized = (windows - run.mean) / run.std
    encode, decode = jax.jit(vqvae.encode), jax.jit(vqvae.decode)
    codes = np.concatenate([np.asarray(encode(run.params, run.extra, jnp.asarray(normalized[i:i + 64])))
                            for i in range(0, len(windows), 64)])
    recon = np.concatenate([np.asarray(decode(run.params, run.extra, jnp.asarray(codes[i:i + 64])))
                            for i in range(0, len(codes), 64)]) * run.std + run.mean
    lengths = np.full(len(windows), WINDOW)
    fid_vq = m.frechet_distance(evaluator.embed_motions(recon, lengths), evaluator.embed_motions(windows, lengths))
    error = float(m.mpjpe(features_to_joints(recon.astype(np.float32)), features_to_joints(windows)))
    method = "transition" if vqvae.transition_latents else "concat"
    decoder = run.decoder
    decoded = [decode_stream(decoder, [codes[i] for i in stream], method) for stream in streams]
    scores = long_term_scores(evaluator, decoded, ground_truth, np.random.default_rng(seed))
    return {"MPJPE": error, "FID_VQ": fid_vq, **scores}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", default="data/starter")
    parser.add_argument("--workdir", default="runs/ablations")
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--streams", type=int, default=128)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=str(REPO / "experiments" / "results" / "ablations"))
    args = parser.parse_args()
    workdir = Path(args.workdir)
    variants = {f"n={n}": (2, 256, n) for n in TRANSITION_VARIANTS}
    variants.update({f"K={k} C={c}": (k, c, 0) for k, c in CODEBOOK_VARIANTS})
    folders = {"n=0": "k2_c256_n0"}
    times = {}
    for name, (books, size, transition) in variants.items():
        folder = workdir / folders.get(name, f"k{books}_c{size}_n{transition}")
        folders[name] = folder.name
        if name == "K=2 C=256":
            continue  # the same run as n=0
        times[name] = _train(folder, args.data, args.steps, books, size, transition)
    times["K=2 C=256"] = times["n=0"]

    evaluator = load_evaluator(STARTER_EVALUATOR_DIR)
    test = HumanML3DDataset(args.data, split="test", normalize=False)
    windows = np.stack([test.entry_motion(i)[:WINDOW] for i in range(len(test)) if test.entries[i].length >= WINDOW])
    rng = np.random.default_rng([args.seed, 5])
    streams = [list(rng.choice(len(windows), size=int(rng.integers(2, 5)), replace=False))
               for _ in range(args.streams)]
    ground_truth = GroundTruthWindows.of(evaluator, test)
    results = {}
    for name in variants:
        run = load_vqvae_run(workdir / folders[name])
        results[name] = _score(run, evaluator, windows, streams, ground_truth, args.seed)
        results[name]["train_seconds"] = times[name]
        print(name, json.dumps({k: round(v, 4) if isinstance(v, float) else v for k, v in results[name].items()}))

    columns = ["MPJPE", "FID_VQ", "SS-FID", "TS-FID", "Peak Jerk", "AUJ"]
    lines = ["# VQ-VAE ablations at tiny scale (starter corpus)", "",
             f"Command: `python3 experiments/ablations.py --data={args.data} --workdir={args.workdir} "
             f"--steps={args.steps} --streams={args.streams} --seed={args.seed}`", "",
             f"Each VQ-VAE: `t2lm_jax/configs/vqvae.py:tiny` (width 64, d 64), {args.steps} steps. Test split: "
             f"{len(windows)} windows of {WINDOW} frames; {args.streams} streams of 2-4 windows decoded from the "
             "VQ-VAE's own codes of each window (no text model). Evaluator: the bundled starter-corpus "
             "evaluator. Ground-truth jerk level "
             f"{ground_truth.jerk_level:.5f} m/frame³ over {len(ground_truth.embeddings)} GT windows.", ""]
    for title, names in (("Transition latents (K=2, C=256; n = 0 is plain concatenation)",
                          [f"n={n}" for n in TRANSITION_VARIANTS]),
                         ("Codebooks (n = 0)", [f"K={k} C={c}" for k, c in CODEBOOK_VARIANTS])):
        lines += [f"## {title}", "", "| variant | " + " | ".join(columns) + " | train s |",
                  "|---|" + "---|" * (len(columns) + 1)]
        for name in names:
            row = results[name]
            lines.append(f"| {name} | " + " | ".join(f"{row[c]:.4f}" for c in columns)
                         + f" | {row['train_seconds']:.0f} |")
        lines.append("")
    out = Path(args.out)
    out.with_suffix(".json").write_text(json.dumps(results, indent=2) + "\n")
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
