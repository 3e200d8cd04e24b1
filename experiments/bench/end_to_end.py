"""End to end: frames/s of sampling + decoding one stream, and the peak memory, against the number of sentences.

    python3 experiments/bench/end_to_end.py [--counts 1,32,1000] [--frames 100] [--sizes demo,paper]
        [--out experiments/results/end_to_end.md]

Each (size, count) runs in its own process (so that its peak RSS is its own): `Generator.generate` of `count`
sentences of `--frames` frames each, decoded as one motion (concat), twice; the second call is timed (the first
compiles). "demo" is the bundled model; "paper" is the paper's sizes (VQ-VAE width 512, K=2 books of 256;
text-to-code width 512, H1/H2 3 layers x 16 heads) with random weights. Sentences cycle through a fixed list and
are embedded by MiniLM (its on-disk cache makes the embedding a lookup after the first run). Writes a markdown
table and a figure (time and peak RSS against the sentence count) beside --out.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

SENTENCES = ["a person walks forward.", "the person waves with the right hand.", "someone jumps twice.",
             "a person turns around to the left.", "the person does a deep squat.", "a man runs forward quickly.",
             "the person raises both arms.", "someone kicks with the left leg."]


def paper_model():
    import jax
    import numpy as np

    from t2lm_jax.configs import t2m as t2m_configs
    from t2lm_jax.configs import vqvae as vqvae_configs
    from t2lm_jax.models.bundle import T2LMModel
    from t2lm_jax.models.text2code import init_text2code, text2code_config
    from t2lm_jax.train.vqvae import build_vqvae

    vqvae = build_vqvae(vqvae_configs.get_config("paper"))
    params, extra = vqvae.init(jax.random.PRNGKey(0))
    cfg = text2code_config(t2m_configs.get_config("paper").model, text_dim=384, num_books=2, codebook_size=256,
                           max_code_len=49)
    t2c = init_text2code(cfg, jax.random.PRNGKey(1))["params"]
    dim = vqvae.model.input_dim
    return T2LMModel.of(vqvae, params, extra, np.zeros(dim, np.float32), np.ones(dim, np.float32), cfg, t2c,
                        "minilm", 40, 196)


def own_peak_rss_mb() -> float:
    """This process's peak resident set in MB: VmHWM of /proc/self/status, not getrusage's ru_maxrss, which on
    Linux a process started by fork + exec carries over from its parent (the parent's peak when it was larger);
    ru_maxrss where there is no /proc."""
    try:
        lines = Path("/proc/self/status").read_text().splitlines()
    except OSError:
        lines = []
    vm_hwm = next((int(line.split()[1]) / 1024 for line in lines if line.startswith("VmHWM:")), None)
    return vm_hwm if vm_hwm is not None else resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def one(size: str, count: int, frames: int) -> dict:
    from t2lm_jax.generate import Generator, Prompt, load_demo_model

    model = load_demo_model() if size == "demo" else paper_model()
    generator = Generator(model)
    prompts = [Prompt(SENTENCES[i % len(SENTENCES)], frames) for i in range(count)]
    start = time.perf_counter()
    generator.generate(prompts, seed=0)
    first = time.perf_counter() - start
    start = time.perf_counter()
    motion = generator.generate(prompts, seed=1)
    seconds = time.perf_counter() - start
    return {"size": size, "sentences": count, "frames": int(motion.num_frames), "first_s": first,
            "seconds": seconds, "frames_per_s": motion.num_frames / seconds,
            "peak_rss_mb": own_peak_rss_mb()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--counts", default="1,32,1000")
    parser.add_argument("--frames", type=int, default=100)
    parser.add_argument("--sizes", default="demo,paper")
    parser.add_argument("--out", default="experiments/results/end_to_end.md")
    parser.add_argument("--one", nargs=2, metavar=("SIZE", "COUNT"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        print(json.dumps(one(args.one[0], int(args.one[1]), args.frames)))
        return
    rows = []
    for size in args.sizes.split(","):
        for count in map(int, args.counts.split(",")):
            done = subprocess.run([sys.executable, __file__, "--one", size, str(count), f"--frames={args.frames}"],
                                  capture_output=True, text=True)
            if done.returncode:
                sys.exit(f"{size} x {count} failed:\n{done.stderr[-3000:]}")
            rows.append(json.loads(done.stdout.strip().splitlines()[-1]))
            print(rows[-1], flush=True)
    out = Path(args.out)
    lines = ["# End to end: sampling + decoding one stream", "",
             f"`python3 experiments/bench/end_to_end.py --counts {args.counts} --frames {args.frames} --sizes "
             f"{args.sizes}` ({args.frames} frames per sentence, concat decoding, the second of two calls timed, "
             "each row its own process):", "",
             "| size | sentences | frames | first call s | s | frames/s | peak RSS MB |",
             "|---|---:|---:|---:|---:|---:|---:|"]
    for row in rows:
        lines.append(f"| {row['size']} | {row['sentences']} | {row['frames']} | {row['first_s']:.2f} | "
                     f"{row['seconds']:.2f} | {row['frames_per_s']:.0f} | {row['peak_rss_mb']:.0f} |")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, (left, right) = plt.subplots(1, 2, figsize=(9, 3.5))
    for size in args.sizes.split(","):
        picked = [row for row in rows if row["size"] == size]
        counts = [row["sentences"] for row in picked]
        left.loglog(counts, [row["seconds"] for row in picked], "o-", label=size)
        right.semilogx(counts, [row["peak_rss_mb"] for row in picked], "o-", label=size)
    left.set(xlabel="sentences", ylabel="seconds (second call)", title="time")
    right.set(xlabel="sentences", ylabel="peak RSS (MB)", title="memory")
    left.legend()
    figure.tight_layout()
    figure.savefig(out.with_suffix(".png"), dpi=100)
    lines += ["", f"![time and memory against sentences]({out.with_suffix('.png').name})"]
    out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
