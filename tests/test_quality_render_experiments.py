"""Smoke tests of experiments/foot_skating.py and experiments/render_examples.py on a tiny folder."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from t2lm_jax.data import humanml3d as hml
from t2lm_jax.errors import T2LMError
from t2lm_jax.motion import T2M_SKELETON

REPO = Path(__file__).resolve().parents[1]


def load(name: str):
    spec = importlib.util.spec_from_file_location(f"experiment_{name}", REPO / "experiments" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def standing_pose() -> np.ndarray:
    offsets = T2M_SKELETON.target_offsets()
    pose = np.zeros((22, 3))
    for joint, parent in enumerate(T2M_SKELETON.parents):
        if parent >= 0:
            pose[joint] = pose[parent] + offsets[joint]
    pose[:, 1] -= pose[:, 1].min()
    return pose


def motion(frames: int, speed: float, rng) -> tuple:
    """(features, joints, captions-less) of the rest pose gliding along +z at `speed` m/s."""
    joints = standing_pose()[None] + (np.arange(frames) / 20 * speed)[:, None, None] * np.array([0, 0, 1.0])
    joints[:, 21, 0] += 0.1 * np.sin(np.arange(frames) / 3)  # every frame differs
    features = rng.normal(size=(frames, 263)).astype(np.float32)
    return features, joints.astype(np.float32)


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    rng = np.random.default_rng(0)
    captions = {
        "walk_000": "a person walks forward#a/DET person/NOUN walk/VERB forward/ADV#0.0#0.0",
        "walk_001": "someone walks slowly#someone/PRON walk/VERB slowly/ADV#0.0#0.0",
        "wave_000": "a person waves#a/DET person/NOUN wave/VERB#0.0#0.0",
        "kick_000": "a man kicks#a/DET man/NOUN kick/VERB#0.0#0.0",
    }
    speeds = {"walk_000": 0.5, "walk_001": 0.25, "wave_000": 0.0, "kick_000": 0.0}
    motions = {}
    for motion_id, caption in captions.items():
        features, joints = motion(24, speeds[motion_id], rng)
        motions[motion_id] = (features, joints, [caption, "it moves#it/PRON move/VERB#0.2#1.0"])
    root = tmp_path_factory.mktemp("data") / "tiny"
    hml.write_folder(root, motions, {"train": list(captions), "test": ["wave_000"]})
    return root


def test_foot_skating_command(folder, tmp_path, capsys):
    out = tmp_path / "results" / "fs.md"
    text = load("foot_skating").main(["--data", str(folder), "--out", str(out), "--no-deepmimic"])
    assert out.read_text() == text and text in capsys.readouterr().out
    rows = {line.split("|")[1].strip(): line for line in text.splitlines() if line.startswith("| ")}
    # Every step of a glide under 0.89 m/s is a contact; the skating speed is the glide speed.
    assert "| 24 | 100.0 | 0.500 | 0.500 | 0.500 |" in rows["walk_000"]
    assert "| 0.250 |" in rows["walk_001"] and "| 0.000 |" in rows["wave_000"]
    pooled = rows[f"{folder} (all)"]  # no all.txt: every file of new_joints/
    assert "| 4 | 96 | 100.0 | 0.188 |" in pooled
    test_only = load("foot_skating").main(["--data", str(folder), "--split", "test", "--out", str(out),
                                           "--no-deepmimic"])
    assert "wave_000" in test_only and "walk_000" not in test_only


def test_foot_skating_with_deepmimic(folder, tmp_path):
    pytest.importorskip("pybullet_data")
    text = load("foot_skating").main(["--data", str(folder), "--out", str(tmp_path / "fs.md")])
    assert "| DeepMimic (pybullet_data) | 20 |" in text and "| walk | 26 |" in text


def test_foot_skating_errors(folder, tmp_path):
    module = load("foot_skating")
    with pytest.raises(T2LMError, match="nowhere: no such dataset folder"):
        module.main(["--data", str(tmp_path / "nowhere"), "--out", str(tmp_path / "fs.md")])
    with pytest.raises(T2LMError, match=r"val\.txt: split file not found"):
        module.main(["--data", str(folder), "--split", "val", "--out", str(tmp_path / "fs.md")])
    result = subprocess.run([sys.executable, str(REPO / "experiments" / "foot_skating.py"), "--data",
                             str(tmp_path / "nowhere"), "--out", str(tmp_path / "fs.md")],
                            capture_output=True, text=True, cwd=tmp_path)
    assert result.returncode == 2 and result.stderr.count("\n") == 1 and "nowhere" in result.stderr
    assert not (tmp_path / "fs.md").exists()


def test_render_examples_defaults_to_three_families(folder, tmp_path, capsys):
    module = load("render_examples")
    assert module.default_ids(folder, "train") == ["walk_000", "wave_000", "kick_000"]
    written = module.main(["--data", str(folder), "--split", "train", "--out", str(tmp_path), "--frames", "3"])
    names = [path.name for path in written]
    assert names == ["example_walk_000.png", "example_walk_000.gif", "example_wave_000.png", "example_kick_000.png"]
    assert capsys.readouterr().out.split() == [str(path) for path in written]
    with Image.open(tmp_path / "example_walk_000.gif") as image:
        assert image.n_frames == 24
    assert module.caption_title("walk_000", hml.read_texts(hml.text_path(folder, "walk_000"))) == (
        "walk_000: a person walks forward\nit moves [0.2–1 s]")


def test_render_examples_ids_and_errors(folder, tmp_path):
    module = load("render_examples")
    written = module.main(["--data", str(folder), "--ids", "kick_000,walk_001", "--out", str(tmp_path / "o"),
                           "--gif", "none"])
    assert [p.name for p in written] == ["example_kick_000.png", "example_walk_001.png"]
    with pytest.raises(T2LMError, match=r"new_joints/run_000\.npy: no joints for motion 'run_000'"):
        module.main(["--data", str(folder), "--ids", "run_000", "--out", str(tmp_path / "o")])
    assert module.family_of("jump_0012", []) == "jump"
