"""Representation round trip on every DeepMimic clip shipped with pybullet, and conversion time.

    python3 experiments/deepmimic_roundtrip.py [--out experiments/results/deepmimic_roundtrip.md]

For each clip: 22-joint positions at 20 fps (`deepmimic_to_t2m`), HumanML3D features
(`joints_to_features`), recovery (`features_to_joints`), error against the canonical positions
(target skeleton, floor, origin, facing +Z) in millimetres, with HumanML3D's exact numerics and
with the opt-in heading-wrap fix. Conversion time covers reading + features for all clips, with and
without compilation.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import jax
import numpy as np

from t2lm_jax.motion import canonical_joints, deepmimic_to_t2m, features_to_joints, joints_to_features
from t2lm_jax.motion import list_deepmimic_clips


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("experiments/results/deepmimic_roundtrip.md"))
    args = parser.parse_args()
    clips = list_deepmimic_clips()

    # First pass: includes compilation (one per 64-frame length bucket).
    start = time.perf_counter()
    joints_by_clip = {name: deepmimic_to_t2m(name) for name in clips}
    for joints in joints_by_clip.values():
        joints_to_features(joints).block_until_ready()
    cold_seconds = time.perf_counter() - start

    start = time.perf_counter()
    for name in clips:
        joints_to_features(deepmimic_to_t2m(name)).block_until_ready()
    convert_seconds = time.perf_counter() - start

    rows = []
    for name, joints in joints_by_clip.items():
        canonical = np.asarray(canonical_joints(joints))[:-1]
        errors = {}
        for label, fix in (("exact", False), ("wrap_fix", True)):
            recovered = np.asarray(features_to_joints(joints_to_features(joints, fix_heading_wrap=fix)))
            err_mm = 1000.0 * np.linalg.norm(recovered - canonical, axis=-1)
            errors[label] = (float(err_mm.max()), float(err_mm.mean()))
        rows.append((name, joints.shape[0], *errors["exact"], *errors["wrap_fix"]))

    lines = [
        "# DeepMimic clips: HumanML3D representation round trip",
        "",
        f"jax {jax.__version__}, {jax.devices()[0].platform}, float32. Command: `python3 experiments/deepmimic_roundtrip.py`",
        "",
        "| clip | frames @20fps | max mm (exact) | mean mm (exact) | max mm (wrap fix) | mean mm (wrap fix) |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    lines += [f"| {n} | {t} | {a:.4f} | {b:.4f} | {c:.4f} | {d:.4f} |" for n, t, a, b, c, d in rows]
    total_frames = sum(r[1] for r in rows)
    lines += [
        "",
        f"Conversion of all {len(rows)} clips ({total_frames} frames at 20 fps) to features, "
        f"reading included: {cold_seconds:.3f} s on the first pass (compilation included), "
        f"{convert_seconds:.3f} s on the second.",
    ]
    text = "\n".join(lines) + "\n"
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
