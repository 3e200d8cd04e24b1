"""The `t2lm` entry point: prepare the starter corpus or a real-mocap folder, read it back, and clear
errors (exit 2, one line, nothing written)."""

import numpy as np
import pytest

from t2lm_jax import cli
from t2lm_jax.data import humanml3d as hml
from t2lm_jax.motion import features_to_joints


def test_prepare_starter_corpus_by_default(tmp_path, capsys):
    out = tmp_path / "starter"
    assert cli.main(["t2lm", "prepare", f"--out={out}", "--size=20", "--transitions=2", "--seed=3"]) == 0
    table = capsys.readouterr().out
    for row in ("walk", "wave", "deepmimic", "transitions", "total", "hours"):
        assert row in table
    procedural = sorted(hml.read_split(out, "train") + hml.read_split(out, "val") + hml.read_split(out, "test"))
    assert procedural == [f"sp_{i:06d}" for i in range(20)]
    assert hml.read_split(out, "transitions") == ["tr_000", "tr_001"]
    assert (out / "transitions.json").exists() and hml.read_split(out, "deepmimic")
    assert cli.main(["t2lm", "info", f"--data={out}", "--split=train"]) == 0
    assert "motions:" in capsys.readouterr().out
    # A second run needs --overwrite.
    assert cli.main(["t2lm", "prepare", f"--out={out}", "--size=20"]) == 2
    assert "--overwrite" in capsys.readouterr().err


def test_prepare_writes_a_readable_folder(tmp_path, capsys):
    out = tmp_path / "dm"
    assert cli.main(["t2lm", "prepare", "--source=deepmimic", f"--out={out}", "--clips=walk,getup_faceup,kick"]) == 0
    table = capsys.readouterr().out
    assert "dm_getup_faceup" in table and "M_dm_kick" in table and "total: 6 motions" in table
    assert sorted(hml.read_split(out, "deepmimic")) == sorted(
        ["dm_walk", "M_dm_walk", "dm_getup_faceup", "M_dm_getup_faceup", "dm_kick", "M_dm_kick"])
    features = hml.read_motion(out, "dm_getup_faceup")
    assert features.shape == (75, 263)
    np.testing.assert_allclose(hml.read_joints(out, "dm_getup_faceup"), features_to_joints(features), atol=1e-6)
    mirrored_caption = hml.read_texts(hml.text_path(out, "M_dm_kick"))[0]
    assert "left leg" in mirrored_caption.caption and "left/ADJ" in mirrored_caption.tokens
    mean, std = hml.read_mean_std(out)
    assert mean.shape == std.shape == (263,)
    # The reader keeps the motions of at least 40 frames (getup_faceup and its mirror).
    assert cli.main(["t2lm", "info", f"--data={out}", "--split=deepmimic"]) == 0
    info = capsys.readouterr().out
    assert "motions: 2" in info and "skipped_motions: 4" in info


@pytest.mark.parametrize(
    "argv,message",
    [
        (["t2lm"], "expected one command"),
        (["t2lm", "bogus"], "expected one command"),
        (["t2lm", "train"], "--config is required"),
        (["t2lm", "prepare"], "--out is required"),
        (["t2lm", "prepare", "--no-such-flag"], "no-such-flag"),
        (["t2lm", "prepare", "--source=deepmimic", "--out=OUT/moonwalk", "--clips=moonwalk"], "moonwalk"),
        (["t2lm", "prepare", "--out=OUT/moonwalk", "--size=0"], "--size"),
        (["t2lm", "prepare", "--out=OUT/moonwalk", "--size=-4"], "--size"),
        (["t2lm", "prepare", "--out=OUT/moonwalk", "--size=many"], "size"),
        (["t2lm", "prepare", "--out=OUT/moonwalk", "--seed=-1"], "--seed"),
        (["t2lm", "prepare", "--out=OUT/moonwalk", "--transitions=-2"], "--transitions"),
        (["t2lm", "prepare", "--out=OUT/moonwalk", "--source=bvh"], "source"),
        (["t2lm", "prepare", "--out=OUT/moonwalk", "--clips=walk"], "--clips applies to --source=deepmimic"),
        (["t2lm", "prepare", "--out=OUT/moonwalk", "--source=deepmimic", "--size=10"], "--size applies to --source=starter"),
        (["t2lm", "info", "--data=OUT/missing"], "missing"),
    ],
)
def test_user_errors_exit_2_with_one_line(tmp_path, capsys, argv, message):
    argv = [a.replace("OUT", str(tmp_path)) for a in argv]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1, err
    assert not (tmp_path / "moonwalk").exists()


@pytest.mark.parametrize("source_flags", [["--source=deepmimic", "--clips=walk"], ["--size=5"]])
def test_prepare_refuses_a_non_empty_folder(tmp_path, capsys, source_flags):
    (tmp_path / "keep.txt").write_text("mine")
    assert cli.main(["t2lm", "prepare", f"--out={tmp_path}", *source_flags]) == 2
    assert "--overwrite" in capsys.readouterr().err
    assert (tmp_path / "keep.txt").read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.txt"]


def test_train_finds_the_packaged_configs_from_any_folder_and_reads_paths(tmp_path, monkeypatch, capsys):
    """--config=NAME:ARG finds a config file of t2lm_jax/configs from any working directory (with or without
    .py); FILE:ARG with a path reads that file (an existing path wins over a packaged name); a FILE that is
    neither is one line naming it, exit 2."""
    from t2lm_jax.configs import t2m, vqvae
    from t2lm_jax.train.config_files import CONFIG_DIR, load_config

    monkeypatch.chdir(tmp_path)
    missing = tmp_path / "no_data"
    for value in ("vqvae:tiny", "vqvae.py:demo", "evaluator:tiny", f"{CONFIG_DIR / 'vqvae.py'}:tiny"):
        argv = ["t2lm", "train", f"--config={value}", f"--workdir={tmp_path / 'run'}", f"--config.data.root={missing}"]
        assert cli.main(argv) == 2, value
        err = capsys.readouterr().err.strip()
        assert str(missing) in err and len(err.splitlines()) == 1, (value, err)  # loaded, then the data is missing
    assert cli.main(["t2lm", "train", "--config=t2m.py:tiny", f"--workdir={tmp_path / 'run2'}"]) == 2
    assert "--config.vqvae_workdir is required" in capsys.readouterr().err
    # A file of one's own, named like a packaged one: the path is read.
    (tmp_path / "vqvae.py").write_text("from t2lm_jax.configs import vqvae\n\n\ndef get_config(arg):\n"
                                       "    config = vqvae.get_config(arg)\n    config.data.root = 'from_my_file'\n"
                                       "    return config\n")
    assert cli.main(["t2lm", "train", "--config=vqvae.py:tiny", f"--workdir={tmp_path / 'run3'}"]) == 2
    assert "from_my_file" in capsys.readouterr().err
    for value, message in (("nosuch.py:tiny", "nosuch.py: no such config file"),
                           ("experiments/configs/vqvae.py:tiny", "named without a folder"),
                           ("vqvae:huge", "'huge'")):
        assert cli.main(["t2lm", "train", f"--config={value}", f"--workdir={tmp_path / 'run4'}"]) == 2
        err = capsys.readouterr().err.strip()
        assert message in err and len(err.splitlines()) == 1, (value, err)
    assert not (tmp_path / "run4").exists()
    assert load_config("t2m", "tiny") == t2m.get_config("tiny")
    assert load_config(CONFIG_DIR / "vqvae.py", "paper") == vqvae.get_config("paper") == vqvae.get_config()
