"""Trains the bundled demo model on the starter corpus on a CPU and exports it into the package.

    python3 -m t2lm_jax.cli prepare --out=data/starter --overwrite     # the starter corpus (~3-6 min)
    python3 experiments/train_demo.py --data=data/starter --workdir=runs/demo

Trains (`t2lm_jax.train.stages.train_and_evaluate`, what `t2lm train` runs) t2lm_jax/configs/vqvae.py:demo,
then t2lm_jax/configs/t2m.py:demo on the VQ-VAE's codes, then exports (`t2lm export`) into
t2lm_jax/assets/demo_model (what `t2lm generate` uses without --model), and writes
experiments/results/demo_model.md with the wall times, the final validation metrics, the size of the model
folder, the calibration of its caption index's known / outside verdict (experiments/understanding.py), the
per-family reconstruction of the exported VQ-VAE on the validation split
(`t2lm_jax.eval.reconstruction`) and the text-following pass rates on the held-out prompts
(`t2lm_jax.eval.text_following`, experiments/text_following/heldout.json; the full report goes to
experiments/results/text_following.md). Both runs resume from their workdirs if interrupted.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from t2lm_jax.configs import t2m as t2m_configs  # noqa: E402
from t2lm_jax.configs import vqvae as vqvae_configs  # noqa: E402
from t2lm_jax.errors import T2LMError, TrainingStopped  # noqa: E402
from t2lm_jax.eval.text_following import (  # noqa: E402
    corpus_caption_clashes,
    load_prompt_streams,
    text_following,
    text_following_markdown,
    text_following_summary,
    to_json_text,
)
from t2lm_jax.eval.reconstruction import family_reconstruction, reconstruction_markdown  # noqa: E402
from t2lm_jax.files import write_text_atomic  # noqa: E402
from t2lm_jax.generate import Generator  # noqa: E402
from t2lm_jax.train.stages import train_and_evaluate  # noqa: E402
from t2lm_jax.train.text2code import export_model  # noqa: E402

DEMO_DIR = REPO / "t2lm_jax" / "assets" / "demo_model"
# The held-out text-following sets: the first 16 families, the 15 later ones, and compositions.
HELDOUT_SETS = tuple(REPO / "experiments" / "text_following" / name
                     for name in ("heldout.json", "heldout_new_families.json", "heldout_compositions.json"))


def _last_eval(workdir: Path) -> dict:
    entries = [json.loads(line) for line in (workdir / "metrics.jsonl").read_text().splitlines()]
    evals = [entry for entry in entries if entry.get("split") == "eval"]
    return evals[-1] if evals else {}


def _training_wall_time(workdir: Path) -> tuple[float, int]:
    """(seconds, sessions): the wall time the run trained, summed over its sessions (from each "starting at
    step" line of metrics.jsonl to the last line before the next one), and how many sessions trained."""
    entries = [json.loads(line) for line in (workdir / "metrics.jsonl").read_text().splitlines() if line.strip()]
    total, sessions, start, last = 0.0, 0, None, None
    for entry in entries:
        message = str(entry.get("message", ""))
        if message.startswith(("starting at step", "restored step")) or "nothing to train" in message:
            if start is not None:  # a later session begins: the one that trained ended at its last line
                total += last - start
                start = None
            if message.startswith("starting at step"):
                start, sessions = entry["wall_time"], sessions + 1
        last = entry["wall_time"]
    if start is not None:
        total += last - start
    return total, sessions


def _replace_bundled_model(out: Path) -> None:
    """The model folder shipped in git carries no write manifest (`t2lm_jax.files`), so `--overwrite` would refuse
    it as foreign; when `out` holds exactly a model folder's files, they are removed here first."""
    from t2lm_jax.files import written_entries
    from t2lm_jax.models.bundle import MODEL_FILE, TEXT2CODE_FILE, VQVAE_FILE

    if out.is_dir() and written_entries(out) is None:
        names = {path.name for path in out.iterdir()}
        if names and names <= {MODEL_FILE, TEXT2CODE_FILE, VQVAE_FILE}:
            for name in names:
                (out / name).unlink()


def _wall(workdir: Path, call_seconds: float) -> str:
    seconds, sessions = _training_wall_time(workdir)
    return (f"trained for {seconds:.0f} s wall in {sessions} session{'s' if sessions != 1 else ''} "
            f"({call_seconds:.1f} s in this call)")


def _timed(function, *args, **kwargs) -> float:
    started = time.perf_counter()
    function(*args, **kwargs)
    return time.perf_counter() - started


def _experiment(name: str):
    """The module experiments/NAME.py (experiments/ is not a package)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(name, REPO / "experiments" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", default="data/starter", help="HumanML3D-layout folder (t2lm prepare)")
    parser.add_argument("--workdir", default="runs/demo", help="where the two training runs live")
    parser.add_argument("--out", default=str(DEMO_DIR), help="model folder to write")
    parser.add_argument("--report", default=str(REPO / "experiments" / "results" / "demo_model.md"))
    parser.add_argument("--following", default=str(REPO / "experiments" / "results" / "text_following.md"),
                        help="where the full text-following report of the exported model goes")
    args = parser.parse_args()
    workdir = Path(args.workdir)
    vqvae_dir, t2m_dir = workdir / "vqvae", workdir / "t2m"
    vqvae_config = vqvae_configs.get_config("demo")
    vqvae_config.data.root = args.data
    print(f"+ training {vqvae_dir} (vqvae:demo)", flush=True)
    vqvae_time = _timed(train_and_evaluate, vqvae_config, vqvae_dir)
    t2m_config = t2m_configs.get_config("demo")
    t2m_config.data.root, t2m_config.vqvae_workdir = args.data, str(vqvae_dir)
    print(f"+ training {t2m_dir} (t2m:demo)", flush=True)
    t2m_time = _timed(train_and_evaluate, t2m_config, t2m_dir)
    _replace_bundled_model(Path(args.out))
    export_model(t2m_dir, args.out, overwrite=True)
    out = Path(args.out)
    sizes = {path.name: path.stat().st_size for path in sorted(out.iterdir())}
    vqvae_eval, t2m_eval = _last_eval(vqvae_dir), _last_eval(t2m_dir)
    lines = [
        "# The bundled demo model",
        "",
        f"Command: `python3 experiments/train_demo.py --data={args.data} --workdir={args.workdir}`",
        "",
        f"- VQ-VAE (`t2lm_jax/configs/vqvae.py:demo`): {_wall(vqvae_dir, vqvae_time)}; validation at "
        f"step {vqvae_eval.get('step')}: MPJPE {vqvae_eval.get('mpjpe_mm', float('nan')):.2f} mm, code usage "
        f"{vqvae_eval.get('usage_book0', float('nan')):.3f} / {vqvae_eval.get('usage_book1', float('nan')):.3f}",
        f"- Text-to-code (`t2lm_jax/configs/t2m.py:demo`): {_wall(t2m_dir, t2m_time)}; validation at "
        f"step {t2m_eval.get('step')}: loss {t2m_eval.get('loss', float('nan')):.4f}, teacher-forced code "
        f"accuracy {t2m_eval.get('accuracy', float('nan')):.4f}",
        f"- Model folder `{out.relative_to(REPO) if out.is_relative_to(REPO) else out}`: "
        + ", ".join(f"{name} {size / 2**20:.2f} MiB" for name, size in sizes.items())
        + f"; total {sum(sizes.values()) / 2**20:.2f} MiB",
        "",
        "(Training time: from each session's first to its last line of metrics.jsonl, summed, on a 2-core CPU "
        "that may have been running other jobs at the same time.)",
        "",
    ]
    calibrate = _experiment("understanding")  # the known / outside verdict's threshold, into the caption index
    calibrate.main(["--model", str(out), "--corpus", str(args.data)])
    calibration = Generator.load(out).model.caption_index.calibration
    after = next(number for number, line in enumerate(lines) if line.startswith("- Model folder")) + 1
    lines[after:after] = [f"- Caption index (`captions.safetensors`): verdict threshold {calibration['threshold']:.4f}, "
                    f"{100 * calibration['known_rate']:.1f} % of {calibration['known']} held-out sentences known, "
                    f"{100 * calibration['outside_rate']:.1f} % of {calibration['outside']} sentences of other "
                    f"actions outside (experiments/results/understanding.md)"]
    generator = Generator.load(out)
    rows = family_reconstruction(generator.model, args.data, "val")
    lines += ["## Per-family reconstruction (VQ-VAE, validation split, whole motions, mm)", "",
              reconstruction_markdown(rows), ""]
    streams = []
    for path in HELDOUT_SETS:
        these = load_prompt_streams(path)
        clashes = corpus_caption_clashes(these, args.data)
        if clashes:
            raise SystemExit(f"{path}: prompts identical to captions of {args.data}: {clashes[:5]}")
        streams += these
    results = text_following(generator, streams, seeds=(0, 1))
    results.update(model=str(out), prompts=", ".join(str(path.relative_to(REPO)) for path in HELDOUT_SETS))
    report = text_following_markdown(results, title="Text following by family")
    write_text_atomic(Path(args.following), report)
    write_text_atomic(Path(args.following).with_suffix(".json"), to_json_text(results))
    summary = text_following_summary(results)
    lines += ["## Text following (held-out prompts, seeds 0 and 1)", "",
              f"{sum(len(s.items) for s in streams)} sentences in {len(streams)} streams of "
              f"{', '.join(f'`{path.name}`' for path in HELDOUT_SETS)} in experiments/text_following/ (none "
              f"repeats a corpus caption); full report with every failure in `{Path(args.following).name}`.", "",
              "| family | " + " | ".join(f"seed {seed}" for seed in summary["overall"]) + " |",
              "|---|" + "---:|" * len(summary["overall"])]
    extra = [("compositions (both parts)", summary["compositions"]), ("held-out pairs", summary["held_out_pairs"]),
             ("counts up to 4, exact", summary["exact_counts"]), ("angles within +-20 deg", summary["angles"])]
    for family, counts in ([("all sentences", summary["overall"])] + [row for row in extra if row[1]]
                           + sorted(summary["families"].items()) + sorted(summary["pairs"].items())):
        lines.append(f"| {family} | " + " | ".join(f"{p}/{t} ({100 * p / t:.0f} %)" for p, t in counts.values())
                     + " |")
    Path(args.report).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    try:
        main()
    except T2LMError as error:
        print(f"error: {error}", file=sys.stderr)
        sys.exit(2)
    except TrainingStopped as stop:  # SIGTERM / Ctrl-C: the step is saved, the same command resumes
        print(f"{stop}; run the same command again to resume", file=sys.stderr)
        sys.exit(stop.exit_code)
