"""Foot skating of a HumanML3D-layout folder's joints next to the DeepMimic mocap clips.

    python3 experiments/foot_skating.py [--data data/starter] [--split all]
        [--out experiments/results/foot_skating.md] [--threshold 0.002] [--no-deepmimic]

Foot skating = mean horizontal speed (m/s) of the foot joints (left/right ankle and toe) over the
frame steps where HumanML3D's contact rule flags them (squared displacement per frame below
`--threshold`, m^2), pooled over all flagged steps of a source; per foot and per clip too. Also:
the fraction of steps flagged, and ground penetration (deepest joint below y = 0, fraction of frames
with a joint below -1 cm). The folder's `new_joints/ID.npy` are used as stored (20 fps); the
DeepMimic clips as `deepmimic_to_t2m` gives them (their own skeleton, metres, 20 fps). Split "all"
without an all.txt means every file in new_joints/. Writes markdown to `--out` and prints it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Iterable, Optional, Sequence

import numpy as np

from t2lm_jax.data import humanml3d as hml
from t2lm_jax.errors import T2LMError
from t2lm_jax.files import write_text_atomic
from t2lm_jax.motion import quality

DEFAULT_OUT = Path("experiments/results/foot_skating.md")


def clip_measures(joints: np.ndarray, threshold: float, fps: float = hml.FPS) -> dict:
    """Skating and penetration numbers of one clip [T, 22, 3], with the sums needed for pooling."""
    contacts = np.asarray(quality.foot_contacts(joints, threshold))
    skating = quality.foot_skating_speed(joints, contacts, fps=fps)
    penetration = quality.ground_penetration(joints)
    counts = {"all": int(contacts.sum()), "left": int(contacts[:, :2].sum()), "right": int(contacts[:, 2:].sum())}
    means = {"all": float(skating.mean), "left": float(skating.left), "right": float(skating.right)}
    return {
        "frames": int(joints.shape[0]),
        "steps": 4 * (joints.shape[0] - 1),
        "counts": counts,
        "means": means,
        "sums": {k: (means[k] * counts[k] if counts[k] else 0.0) for k in counts},
        "contact_fraction": float(skating.contact_fraction),
        "max_depth": float(penetration.max_depth),
        "below_fraction": float(penetration.frame_fraction),
    }


def pooled(measures: Sequence[dict]) -> dict:
    """Source-level figures: speeds pooled over all flagged steps, penetration over all frames."""
    out = {}
    for key in ("all", "left", "right"):
        count = sum(m["counts"][key] for m in measures)
        out[key] = sum(m["sums"][key] for m in measures) / count if count else float("nan")
    clip_means = [m["means"]["all"] for m in measures if m["counts"]["all"]]
    frames = sum(m["frames"] for m in measures)
    out.update(
        clips=len(measures),
        frames=frames,
        contact_fraction=sum(m["counts"]["all"] for m in measures) / max(sum(m["steps"] for m in measures), 1),
        clip_mean=float(np.mean(clip_means)) if clip_means else float("nan"),
        max_depth=max(m["max_depth"] for m in measures),
        below_fraction=sum(m["below_fraction"] * m["frames"] for m in measures) / max(frames, 1),
    )
    return out


def folder_measures(root: Path, split: str, threshold: float) -> dict[str, dict]:
    ids = hml.split_or_all_ids(root, split)
    return {motion_id: clip_measures(hml.read_joints(root, motion_id), threshold) for motion_id in ids}


def deepmimic_measures(threshold: float) -> dict[str, dict]:
    from t2lm_jax.motion import deepmimic_to_t2m, list_deepmimic_clips

    return {name: clip_measures(deepmimic_to_t2m(name), threshold) for name in list_deepmimic_clips()}


def _f(value: float, scale: float = 1.0, digits: int = 3) -> str:
    return "–" if not np.isfinite(value) else f"{value * scale:.{digits}f}"


def summary_row(name: str, p: dict) -> str:
    return (f"| {name} | {p['clips']} | {p['frames']} | {_f(p['contact_fraction'], 100, 1)} | {_f(p['all'])} | "
            f"{_f(p['left'])} | {_f(p['right'])} | {_f(p['clip_mean'])} | {_f(p['max_depth'], 100, 2)} | "
            f"{_f(p['below_fraction'], 100, 1)} |")


def clip_table(measures: dict[str, dict], max_rows: int) -> list[str]:
    names = list(measures)
    note = []
    if len(names) > max_rows:
        names = sorted(names, key=lambda n: -np.nan_to_num(measures[n]["means"]["all"], nan=-1.0))[:max_rows]
        note = [f"({max_rows} of {len(measures)} clips shown: those with the highest skating speed.)", ""]
    lines = note + [
        "| clip | frames | contact % | skating m/s | left | right | max depth cm | frames < −1 cm % |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for name in names:
        m = measures[name]
        lines.append(
            f"| {name} | {m['frames']} | {_f(m['contact_fraction'], 100, 1)} | {_f(m['means']['all'])} | "
            f"{_f(m['means']['left'])} | {_f(m['means']['right'])} | {_f(m['max_depth'], 100, 2)} | "
            f"{_f(m['below_fraction'], 100, 1)} |"
        )
    return lines


def report(sources: dict[str, dict[str, dict]], threshold: float, command: str, max_rows: int,
           notes: Iterable[str] = ()) -> str:
    lines = [
        "# Foot skating",
        "",
        f"Command: `{command}`",
        "",
        "Skating = mean horizontal speed of foot joints (ankles, toes) over the frame steps HumanML3D's rule "
        f"flags as contact (squared displacement per frame < {threshold} m², i.e. slower than "
        f"{np.sqrt(threshold) * hml.FPS:.2f} m/s at 20 fps), pooled over all flagged steps; `clip mean` averages "
        "the per-clip figures. Penetration: deepest joint below y = 0 and frames with a joint below −1 cm.",
        "",
        "| source | clips | frames | contact % | skating m/s | left | right | clip mean | max depth cm | "
        "frames < −1 cm % |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    lines += [summary_row(name, pooled(list(measures.values()))) for name, measures in sources.items()]
    lines += [""] + list(notes)
    for name, measures in sources.items():
        lines += ["", f"## {name}: per clip", ""] + clip_table(measures, max_rows)
    return "\n".join(lines).rstrip() + "\n"


def main(argv: Optional[Sequence[str]] = None) -> str:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=Path("data/starter"), help="HumanML3D-layout folder")
    parser.add_argument("--split", default="all", help="split name (default all)")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="markdown file to write")
    parser.add_argument("--threshold", type=float, default=quality.CONTACT_THRESHOLD,
                        help="contact threshold, m^2 per frame")
    parser.add_argument("--no-deepmimic", dest="deepmimic", action="store_false",
                        help="skip the DeepMimic clips")
    parser.add_argument("--max-rows", type=int, default=60, help="longest per-clip table")
    args = parser.parse_args(argv)
    if not args.threshold > 0:
        raise T2LMError(f"--threshold must be positive, got {args.threshold}")
    sources = {f"{args.data} ({args.split})": folder_measures(args.data, args.split, args.threshold)}
    notes = []
    if args.deepmimic:
        try:
            sources["DeepMimic (pybullet_data)"] = deepmimic_measures(args.threshold)
        except T2LMError as error:
            notes.append(f"DeepMimic clips unavailable: {error}")
    command = "python3 experiments/foot_skating.py " + " ".join(argv if argv is not None else sys.argv[1:])
    text = report(sources, args.threshold, command.strip(), args.max_rows, notes)
    write_text_atomic(args.out, text)
    print(text)
    return text


if __name__ == "__main__":
    try:
        main()
    except T2LMError as error:
        print(f"error: {error}", file=sys.stderr)
        sys.exit(2)
