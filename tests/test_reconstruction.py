"""Per-family VQ-VAE reconstruction errors (`t2lm_jax.eval.reconstruction`): the error definitions against
per-joint numpy loops, and the family table on a small folder with stand-in auto-encoders whose errors are
known (identity: zero; a shifted wrist: the shift)."""

import dataclasses
import json

import numpy as np
import pytest

from t2lm_jax.corpus.build import generate_procedural
from t2lm_jax.errors import T2LMError
from t2lm_jax.eval.reconstruction import FAMILY_ERROR_KEYS, family_reconstruction, joint_errors, reconstruction_markdown
from t2lm_jax.motion.representation import FeatureLayout, features_to_joints, joints_to_features


def test_joint_errors_against_loops():
    rng = np.random.default_rng(0)
    target = rng.standard_normal((7, 22, 3))
    recon = target + 0.05 * rng.standard_normal((7, 22, 3))
    errors = joint_errors(target, recon)
    per_frame_joint = [[np.sqrt(sum((target[t, j, c] - recon[t, j, c]) ** 2 for c in range(3)))
                        for j in range(22)] for t in range(7)]
    aligned = [[np.sqrt(sum(((target[t, j, c] - target[t, 0, c]) - (recon[t, j, c] - recon[t, 0, c])) ** 2
                            for c in range(3))) for j in range(22)] for t in range(7)]
    aligned = np.array(aligned)
    assert errors["mpjpe_mm"] == pytest.approx(1000 * np.mean(per_frame_joint))
    assert errors["aligned_mm"] == pytest.approx(1000 * aligned.mean())
    left_wrist, right_wrist = 1000 * aligned[:, 20].mean(), 1000 * aligned[:, 21].mean()
    assert errors["wrist_mm"] == pytest.approx((left_wrist + right_wrist) / 2)
    assert errors["worst_wrist_mm"] == pytest.approx(max(left_wrist, right_wrist))
    left_ankle, right_ankle = 1000 * aligned[:, 7].mean(), 1000 * aligned[:, 8].mean()
    assert errors["worst_ankle_mm"] == pytest.approx(max(left_ankle, right_ankle))
    with pytest.raises(T2LMError, match="shapes"):
        joint_errors(target, recon[:3])


@dataclasses.dataclass(frozen=True)
class _StandIn:
    """An 'auto-encoder' on normalised features: identity, plus `shift` (normalised units) added to the left
    wrist's root-relative x channel; normalisation mean 0, std 0.5."""

    shift: float = 0.0
    frames_per_code: int = 4
    mean: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(263, np.float32))
    std: np.ndarray = dataclasses.field(default_factory=lambda: np.full(263, 0.5, np.float32))

    def reconstruct(self, normalized):
        channel = FeatureLayout(22).ric.start + 3 * 19  # ric holds joints 1..21: the left wrist (20) is row 19
        return normalized.at[..., channel].add(self.shift)


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    root = tmp_path_factory.mktemp("recon")
    (root / "new_joint_vecs").mkdir()
    metadata, ids = {}, []
    for family in ("walk", "wave", "kick"):  # three families, motion 0 of each
        motion = generate_procedural(0, family, 0)
        features = np.asarray(joints_to_features(motion.joints, fix_heading_wrap=True), np.float32)
        np.save(root / "new_joint_vecs" / f"{motion.motion_id}.npy", features)
        metadata[motion.motion_id] = {"source": "procedural", "family": motion.family, "params": motion.params}
        ids.append(motion.motion_id)
    (root / "metadata.json").write_text(json.dumps({"motions": metadata}))
    (root / "val.txt").write_text("\n".join(ids) + "\n")
    return root, ids, [metadata[i]["family"] for i in ids]


def test_identity_has_no_error_and_a_shifted_wrist_has_exactly_its_shift(folder):
    root, ids, families = folder
    rows = family_reconstruction(_StandIn(), root, "val")
    assert set(rows) == set(families) | {"all"} and rows["all"]["motions"] == 3
    for row in rows.values():
        assert all(row[key] < 1e-3 for key in FAMILY_ERROR_KEYS)
    shifted = family_reconstruction(_StandIn(shift=0.2), root, "val")  # 0.1 m in x
    for family in families:
        row = shifted[family]
        assert row["worst_wrist_mm"] == pytest.approx(100.0, abs=0.05)
        assert row["wrist_mm"] == pytest.approx(50.0, abs=0.05)
        assert row["aligned_mm"] == pytest.approx(100.0 / 22, abs=0.05)
        assert row["ankle_mm"] < 1e-3
    table = reconstruction_markdown(shifted)
    assert table.count("\n") == len(shifted) + 1 and "| all | 3 |" in table


def test_missing_split_and_motion_files_are_named(folder, tmp_path):
    root, ids, _ = folder
    with pytest.raises(T2LMError, match="test.txt"):
        family_reconstruction(_StandIn(), root, "test")
    (tmp_path / "val.txt").write_text("nope\n")
    with pytest.raises(T2LMError, match="nope.npy"):
        family_reconstruction(_StandIn(), tmp_path, "val")


def test_the_detectors_judge_reconstructions_against_the_true_params(folder):
    root, ids, families = folder
    rows = family_reconstruction(_StandIn(std=np.ones(263, np.float32)), root, "val", judge=True)
    assert rows["failures"] == [] and rows["all"]["detected"] == 1.0  # an exact reconstruction passes

    class Frozen(_StandIn):
        def reconstruct(self, normalized):  # every frame the first one: nothing happens
            return normalized[:, :1].repeat(normalized.shape[1], axis=1)

    frozen = family_reconstruction(Frozen(std=np.ones(263, np.float32)), root, "val", judge=True)
    assert frozen["all"]["detected"] == 0.0 and len(frozen["failures"]) == 3
    table = reconstruction_markdown(frozen)
    assert "detectors pass" in table and "Reconstructions the detectors fail" in table
