"""How well a VQ-VAE reconstructs each action family: encode → decode whole motions of a split, joint errors.

    from t2lm_jax.eval.reconstruction import family_reconstruction, reconstruction_markdown
    rows = family_reconstruction(load_model("DIR"), "data/starter", split="val")  # or load_vqvae_run("W")

Per motion (its first floor(T / l) * l frames, whole, no cropping), with joints recovered from the features by
`features_to_joints` for both the ground truth and the reconstruction:
  mpjpe_mm          mean Euclidean joint error over frames and joints, global positions (root trajectory included)
  aligned_mm        the same with the root joint subtracted from both (the body pose alone)
  wrist_mm          root-aligned error of the two wrists, averaged
  worst_wrist_mm    root-aligned error of the worse of the two wrists (a one-arm motion's moving arm)
  ankle_mm / worst_ankle_mm   the same for the ankles
  detected          with judge=True, for procedural motions: the share whose reconstruction the family detectors
                    (`t2lm_jax.eval.families.judge`) pass with every attribute of the true params, i.e. what the
                    best text-to-code model could reach through this VQ-VAE
Rows are the mean over the motions of each family (metadata.json's "family"; motions without one are
grouped by their "source"), plus "all".
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Mapping

import jax
import jax.numpy as jnp
import numpy as np

from t2lm_jax.errors import T2LMError
from t2lm_jax.motion.representation import features_to_joints

__all__ = ["FAMILY_ERROR_KEYS", "joint_errors", "family_reconstruction", "reconstruction_markdown"]

FAMILY_ERROR_KEYS = ("mpjpe_mm", "aligned_mm", "wrist_mm", "worst_wrist_mm", "ankle_mm", "worst_ankle_mm")
_WRISTS, _ANKLES = (20, 21), (7, 8)  # left, right (T2M skeleton)


def joint_errors(target: np.ndarray, recon: np.ndarray) -> dict:
    """The errors of FAMILY_ERROR_KEYS (millimetres) between joints [T, J, 3] (metres)."""
    target, recon = np.asarray(target, np.float64), np.asarray(recon, np.float64)
    if target.shape != recon.shape or target.ndim != 3:
        raise T2LMError(f"joint_errors: shapes {target.shape} and {recon.shape} must be equal [T, J, 3]")
    distance = np.linalg.norm(target - recon, axis=-1)  # [T, J]
    aligned = np.linalg.norm((target - target[:, :1]) - (recon - recon[:, :1]), axis=-1)
    per_joint = 1000.0 * aligned.mean(axis=0)  # [J]
    wrists, ankles = per_joint[list(_WRISTS)], per_joint[list(_ANKLES)]
    return {"mpjpe_mm": 1000.0 * distance.mean(), "aligned_mm": 1000.0 * aligned.mean(),
            "wrist_mm": wrists.mean(), "worst_wrist_mm": wrists.max(),
            "ankle_mm": ankles.mean(), "worst_ankle_mm": ankles.max()}


def family_reconstruction(autoencoder, data_root: str | Path, split: str = "val", judge: bool = False) -> dict:
    """{family: {"motions": n, <FAMILY_ERROR_KEYS>: mean[, "detected": share]}} over the motions of `split`
    (see the module docstring), plus "all"; with judge, also "failures": [(motion id, family, reason)].

    autoencoder: a model folder's `T2LMModel` or a training run's `VQVAERun`: anything with frames_per_code,
    the feature normalisation mean / std [D] and `reconstruct(normalised [B, T, D]) -> normalised [B, T, D]`."""
    from t2lm_jax.eval import families as detectors
    from t2lm_jax.families import family_names

    root = Path(data_root)
    split_file = root / f"{split}.txt"
    if not split_file.is_file():
        raise T2LMError(f"{split_file}: no such split file")
    metadata_file = root / "metadata.json"
    metadata = json.loads(metadata_file.read_text()).get("motions", {}) if metadata_file.is_file() else {}
    frames_per_code = autoencoder.frames_per_code
    mean, std = np.asarray(autoencoder.mean, np.float32), np.asarray(autoencoder.std, np.float32)
    reconstruct = jax.jit(autoencoder.reconstruct)
    per_family: dict[str, list[dict]] = {}
    failures: list[tuple[str, str, str]] = []
    for motion_id in split_file.read_text().split():
        path = root / "new_joint_vecs" / f"{motion_id}.npy"
        if not path.is_file():
            raise T2LMError(f"{path}: listed in {split_file} but missing")
        raw = np.load(path).astype(np.float32)
        frames = len(raw) // frames_per_code * frames_per_code
        if frames < frames_per_code:
            continue
        raw = raw[:frames]
        normalized = jnp.asarray(((raw - mean) / std)[None])
        recon = np.asarray(reconstruct(normalized))[0] * std + mean
        recon_joints = np.asarray(features_to_joints(recon))
        errors = joint_errors(np.asarray(features_to_joints(raw)), recon_joints)
        info = metadata.get(motion_id, {})
        family = info.get("family") or info.get("source") or "unlabelled"
        if judge and info.get("source") == "procedural" and family in family_names():
            verdict = detectors.judge(recon_joints, family, detectors.expected_from_params(family, info["params"]))
            errors["detected"] = float(verdict.passed)
            if not verdict.passed:
                failures.append((motion_id, family, verdict.reason))
        per_family.setdefault(family, []).append(errors)
    if not per_family:
        raise T2LMError(f"{split_file}: no motion of at least {frames_per_code} frames")
    rows = {}
    everything = [errors for family in per_family.values() for errors in family]
    for family, items in sorted(per_family.items()) + [("all", everything)]:
        rows[family] = {"motions": len(items), **{key: float(np.mean([e[key] for e in items]))
                                                   for key in FAMILY_ERROR_KEYS}}
        judged = [e["detected"] for e in items if "detected" in e]
        if judge and judged:
            rows[family]["detected"] = float(np.mean(judged))
    if judge:
        rows["failures"] = failures
    return rows


def reconstruction_markdown(rows: Mapping[str, Mapping[str, float]]) -> str:
    """A markdown table of `family_reconstruction` rows (millimetres; with judge, the detectors' pass rate on the
    reconstructions and the failures below the table)."""
    judged = any("detected" in row for name, row in rows.items() if name != "failures")
    header = ("| family | motions | MPJPE | root-aligned | wrists | worse wrist | ankles | worse ankle |"
              + (" detectors pass |" if judged else "") + "\n|---|---|---|---|---|---|---|---|"
              + ("---|" if judged else ""))
    lines = [header]
    for family, row in rows.items():
        if family == "failures":
            continue
        values = " | ".join(f"{row[key]:.1f}" for key in FAMILY_ERROR_KEYS)
        if judged:
            values += f" | {100 * row['detected']:.0f} %" if "detected" in row else " | –"
        lines.append(f"| {family} | {row['motions']} | {values} |")
    failures = rows.get("failures") or []
    if failures:
        lines += ["", "Reconstructions the detectors fail:", ""]
        lines += [f"- {motion_id} ({family}): {reason}" for motion_id, family, reason in failures]
    return "\n".join(lines)
