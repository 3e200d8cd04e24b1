"""The `t2lm` entry point: prepare the starter corpus or a real-mocap folder, read it back, clear errors
(exit 2, one line, nothing written), the help of the commands and of each command, and per-command flags."""

import json
import shlex
from pathlib import Path

import numpy as np
import pytest

import t2lm_jax
from t2lm_jax import cli, cli_flags
from t2lm_jax.data import humanml3d as hml
from t2lm_jax.motion import features_to_joints


def test_prepare_starter_corpus_by_default(tmp_path, capsys):
    out = tmp_path / "starter"
    assert cli.main(["t2lm", "prepare", f"--out={out}", "--per_family=2", "--per_pair=1", "--families=walk,wave,clap",
                     "--transitions=2", "--seed=3"]) == 0
    table = capsys.readouterr().out
    for row in ("walk", "wave", "clap", "compositions", "deepmimic", "transitions", "total", "hours"):
        assert row in table
    assert "jump" not in table and "held-out pairs" not in table
    procedural = sorted(hml.read_split(out, "train") + hml.read_split(out, "val") + hml.read_split(out, "test"))
    # weight x per_family motions of each family (walk: weight 2) and per_pair of each pair of them (none held out).
    assert procedural == sorted(["sp_clap_0000", "sp_clap_0001", "sp_walk_0000", "sp_walk_0001", "sp_walk_0002",
                                 "sp_walk_0003", "sp_wave_0000", "sp_wave_0001", "cp_walk-wave_0000",
                                 "cp_walk-clap_0000"])
    assert not (out / "heldout_pairs.txt").exists()
    assert hml.read_split(out, "val") and hml.read_split(out, "test")
    assert hml.read_split(out, "transitions") == ["tr_000", "tr_001"]
    assert (out / "transitions.json").exists() and hml.read_split(out, "deepmimic")
    metadata = json.loads((out / "metadata.json").read_text())
    assert (metadata["seed"], metadata["per_family"], metadata["per_pair"]) == (3, 2, 1)
    assert metadata["motions"]["cp_walk-wave_0000"]["family"] == "walk+wave"
    assert cli.main(["t2lm", "info", f"--data={out}", "--split=train"]) == 0
    assert "motions:" in capsys.readouterr().out
    # A second run needs --overwrite.
    assert cli.main(["t2lm", "prepare", f"--out={out}", "--per_family=1", "--families=wave"]) == 2
    assert "--overwrite" in capsys.readouterr().err


def test_prepare_passes_the_starter_flags_to_the_build(tmp_path, monkeypatch, capsys):
    """--per_family, --per_pair, --families, --seed, --transitions reach build_starter_corpus; left out, the
    build's defaults (compositions included: t2lm_jax.corpus.build covers them)."""
    from t2lm_jax import corpus

    calls = []

    class Summary:
        def table(self):
            return "the table"

    def build(out, **kwargs):
        calls.append((out, kwargs))
        return Summary()

    monkeypatch.setattr(corpus, "build_starter_corpus", build)
    out = tmp_path / "starter"
    assert cli.main(["t2lm", "prepare", f"--out={out}"]) == 0
    assert cli.main(["t2lm", "prepare", f"--out={out}", "--per_family=7", "--per_pair=2", "--families=walk,wave",
                     "--seed=5", "--transitions=0", "--overwrite"]) == 0
    assert capsys.readouterr().out.splitlines() == ["the table", "the table"]
    (first_out, first), (second_out, second) = calls
    assert first_out == second_out == out
    assert first == dict(seed=0, per_family=corpus.DEFAULT_PER_FAMILY, per_pair=corpus.DEFAULT_PER_PAIR,
                         transitions=corpus.DEFAULT_TRANSITIONS, overwrite=False, families=None)
    assert (corpus.DEFAULT_PER_FAMILY, corpus.DEFAULT_PER_PAIR) == (150, 16)
    assert second == dict(seed=5, per_family=7, per_pair=2, transitions=0, overwrite=True, families=["walk", "wave"])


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
        (["t2lm", "bogus"], "expected one command"),
        (["t2lm", "--out=OUT/moonwalk", "prepare"], "expected one command (prepare, info, train, export, import, "
                                                    "generate, edit, render, evaluate, serve) before the flags"),
        (["t2lm", "prepare", "--out=OUT/moonwalk", "extra"], "unexpected argument extra"),
        (["t2lm", "train", "--config.model.width=8"], "give --config=FILE:ARG before its overrides"),
        (["t2lm", "train"], "--config is required"),
        (["t2lm", "prepare"], "--out is required"),
        (["t2lm", "prepare", "--no-such-flag"], "no-such-flag"),
        (["t2lm", "prepare", "--source=deepmimic", "--out=OUT/moonwalk", "--clips=moonwalk"], "moonwalk"),
        (["t2lm", "prepare", "--out=OUT/moonwalk", "--per_family=0"], "--per_family"),
        (["t2lm", "prepare", "--out=OUT/moonwalk", "--per_family=-4"], "--per_family"),
        (["t2lm", "prepare", "--out=OUT/moonwalk", "--per_family=many"], "per_family"),
        (["t2lm", "prepare", "--out=OUT/moonwalk", "--per_pair=-1"], "--per_pair"),
        (["t2lm", "prepare", "--out=OUT/moonwalk", "--families=walk,moonwalk"], "unknown family 'moonwalk'"),
        (["t2lm", "prepare", "--out=OUT/moonwalk", "--size=20"], "unknown flag --size"),
        (["t2lm", "prepare", "--out=OUT/moonwalk", "--seed=-1"], "--seed"),
        (["t2lm", "prepare", "--out=OUT/moonwalk", "--transitions=-2"], "--transitions"),
        (["t2lm", "prepare", "--out=OUT/moonwalk", "--source=fbx"], "source"),
        (["t2lm", "prepare", "--out=OUT/moonwalk", "--source=bvh"], "--input is required"),
        (["t2lm", "prepare", "--out=OUT/moonwalk", "--captions=c.txt"], "--captions applies to --source=bvh only"),
        (["t2lm", "prepare", "--out=OUT/moonwalk", "--clips=walk"], "--clips applies to --source=deepmimic"),
        (["t2lm", "prepare", "--out=OUT/moonwalk", "--source=deepmimic", "--per_family=10"],
         "--per_family applies to --source=starter"),
        (["t2lm", "prepare", "--out=OUT/moonwalk", "--source=deepmimic", "--per_pair=2"],
         "--per_pair applies to --source=starter"),
        (["t2lm", "prepare", "--out=OUT/moonwalk", "--source=bvh", "--families=walk"],
         "--families applies to --source=starter"),
        (["t2lm", "info", "--data=OUT/missing"], "missing"),
    ],
)
def test_user_errors_exit_2_with_one_line(tmp_path, capsys, argv, message):
    argv = [a.replace("OUT", str(tmp_path)) for a in argv]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1, err
    assert not (tmp_path / "moonwalk").exists()


@pytest.mark.parametrize("source_flags", [["--source=deepmimic", "--clips=walk"], ["--per_family=1", "--families=wave"]])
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
    from t2lm_jax.configs import evaluator, t2m, vqvae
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
    # The repository's experiments/configs/NAME.py are the packaged configs by path.
    repo = Path(__file__).resolve().parents[1]
    for name, module in (("vqvae", vqvae), ("t2m", t2m), ("evaluator", evaluator)):
        for arg in ("paper", "tiny", "demo"):
            assert load_config(repo / "experiments" / "configs" / f"{name}.py", arg) == module.get_config(arg)


def test_help_lists_the_commands_and_no_command_prints_it_on_stderr(capsys):
    assert cli.main(["t2lm", "--help"]) == 0
    printed = capsys.readouterr()
    assert printed.out.startswith("usage: t2lm COMMAND") and not printed.err
    for line in ("  prepare   Write a HumanML3D-layout dataset folder and print its summary.",
                 "  train     Train a stage (VQ-VAE, text-to-code or evaluator) from an ml_collections config.",
                 "  generate  One continuous motion from sentences and lengths.",
                 "  render    Pictures and files of an existing motion.",
                 "  import    A VQ-VAE trained elsewhere as a project VQ-VAE run."):
        assert line in printed.out.splitlines()
    assert "t2lm COMMAND --help" in printed.out
    assert cli.main(["t2lm"]) == 2
    assert capsys.readouterr().err == printed.out
    assert cli.main(["t2lm", "-h"]) == 0 and capsys.readouterr().out == printed.out


def test_version(capsys):
    assert cli.main(["t2lm", "--version"]) == 0
    assert capsys.readouterr().out == f"t2lm_jax {t2lm_jax.__version__}\n"


@pytest.mark.parametrize("command", list(cli.COMMANDS))
def test_each_command_help_lists_its_own_flags(command, capsys):
    assert cli.main(["t2lm", command, "--help"]) == 0
    printed = capsys.readouterr()
    assert printed.out.startswith(f"usage: t2lm {command} --flag=value") and not printed.err
    lines = printed.out.splitlines()
    own = set(cli.COMMAND_FLAGS[command])
    listed = {line.split(":")[0].strip().replace("[no]", "")[2:] for line in lines if line.startswith("  --")}
    assert listed == own, (command, listed ^ own)
    assert {name for names in cli.COMMAND_FLAGS.values() for name in names} == set(cli_flags.FLAG_DEFINITIONS) | {"config"}


def test_command_help_shows_help_texts_and_defaults_and_wins_over_other_flags(tmp_path, capsys):
    out = tmp_path / "never"
    assert cli.main(["t2lm", "generate", "--text=a person walks.", "--length=60", f"--out={out}", "--help"]) == 0
    text = capsys.readouterr().out
    assert text.startswith("usage: t2lm generate --flag=value ...\n\nOne continuous motion from sentences and lengths.")
    assert "  --method: <concat|independent|blend|transition>: How the sentences' codes" in text
    assert "(default: 'concat')" in text and "  --formats: Files to write: npy (joints.npy, features.npy), gif, mp4" in text
    assert "--workdir" not in text and "--replications" not in text and not out.exists()
    assert cli.main(["t2lm", "train", "--help"]) == 0
    assert "--config.model.width=128" in capsys.readouterr().out


@pytest.mark.parametrize(
    "args,flag",
    [
        (["generate", "--text=a person walks.", "--length=60", "--out=OUT", "--workdir=x"], "--workdir"),
        (["generate", "--text=a person walks.", "--length=60", "--out=OUT", "--replications=3"], "--replications"),
        (["evaluate", "--data=OUT", "--evaluator=starter", "--out=OUT", "--text=a"], "--text"),
        (["prepare", "--out=OUT", "--model=m"], "--model"),
        (["export", "--workdir=w", "--out=OUT", "--config.model.width=8"], "--config.model.width"),
        (["train", "--config=vqvae:tiny", "--workdir=OUT", "--nooverwrite"], "--nooverwrite"),
        (["info", "--data=OUT", "--formats=gif"], "--formats"),
        (["render", "--input=x.npy", "--out=OUT", "--model=m"], "--model"),
    ],
)
def test_a_flag_of_another_command_is_refused_before_any_work(tmp_path, capsys, args, flag):
    out = tmp_path / "never"
    command = args[0]
    assert cli.main(["t2lm", *[arg.replace("OUT", str(out)) for arg in args]]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith(f"t2lm {command}: error: {flag} is a flag of "), err
    assert f"not of {command}" in err and not out.exists()


def test_a_flag_of_no_command_is_named_with_the_command(capsys):
    assert cli.main(["t2lm", "generate", "--text=a", "--length=60", "--out=x", "--outt=y"]) == 2
    assert capsys.readouterr().err == "t2lm generate: error: unknown flag --outt for generate (did you mean --out? " \
                                      "t2lm generate --help lists its flags)\n"
    assert cli.main(["t2lm", "generate", "--text=a", "--length=60", "--out=x", "--zebra=y"]) == 2
    assert capsys.readouterr().err == "t2lm generate: error: unknown flag --zebra for generate (t2lm generate --help " \
                                      "lists its flags)\n"


@pytest.mark.parametrize("args,typo,meant", [
    (["generate", "--text=a", "--length=60", "--out=x", "--overwirte"], "--overwirte", "--overwrite"),
    (["generate", "--text=a", "--length=60", "--out=x", "--noovewrite"], "--noovewrite", "--nooverwrite"),
    (["edit", "--input=x", "--out=y", "--replce=1"], "--replce", "--replace"),
    (["render", "--inptu=x", "--out=y"], "--inptu", "--input"),
    (["generate", "--text=a", "--length=60", "--out=x", "--temprature=0.5"], "--temprature", "--temperature"),
    (["train", "--config=vqvae:tiny", "--workdri=x"], "--workdri", "--workdir"),
])
def test_a_flag_typo_gets_the_closest_flag_of_the_command(capsys, args, typo, meant):
    assert cli.main(["t2lm", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"unknown flag {typo} for {args[0]} (did you mean {meant}? " in err, err


@pytest.mark.parametrize("args,flag,given", [
    (["edit", "--input=IN", "--out=OUT", "--delete=1", "--delete=2"], "--delete", "--delete=1 --delete=2"),
    (["edit", "--in=IN", "--input=IN", "--out=OUT", "--delete=1"], "--input", "--in=IN --input=IN"),
    (["generate", "--text=a", "--length=60", "--out=OUT", "--out=OUT2"], "--out", "--out=OUT --out=OUT2"),
    (["generate", "--text=a", "--length=60", "--out=OUT", "--seed=1", "-seed", "2"], "--seed", "--seed=1 -seed"),
    (["generate", "--text=a", "--length=60", "--out=OUT", "--overwrite", "--nooverwrite"], "--overwrite",
     "--overwrite --nooverwrite"),
    (["render", "--input=IN", "--out=OUT", "--formats=npy", "--formats=gif"], "--formats",
     "--formats=npy --formats=gif"),
    (["train", "--config=vqvae:tiny", "--config.model.width=8", "--config.model.width=16", "--workdir=OUT"],
     "--config.model.width", "--config.model.width=8 --config.model.width=16"),
    (["train", "--config=vqvae:tiny", "--config=t2m:tiny", "--workdir=OUT"], "--config",
     "--config=vqvae:tiny --config=t2m:tiny"),
])
def test_a_repeated_single_value_flag_is_refused_naming_it(tmp_path, capsys, args, flag, given):
    """absl keeps the last of a repeated flag silently (`--delete=1 --delete=2` would delete 2 only): every
    command refuses it before any work; --text and --length repeat by design."""
    swap = {"IN": str(tmp_path / "in"), "OUT": str(tmp_path / "out")}
    argv = [arg.replace("OUT2", swap["OUT"] + "2").replace("OUT", swap["OUT"]).replace("IN", swap["IN"]) for arg in args]
    assert cli.main(["t2lm", *argv]) == 2
    err = capsys.readouterr().err.strip()
    given = given.replace("OUT2", swap["OUT"] + "2").replace("OUT", swap["OUT"]).replace("IN", swap["IN"])
    assert err.startswith(f"t2lm {args[0]}: error: {flag} was given twice ({given}") and len(err.splitlines()) == 1, err
    assert not (tmp_path / "out").exists()


def test_repeatable_flags_still_repeat():
    argv = ["t2lm generate", "--text=a", "--length=60", "--text=b", "--length=64", "--out=x"]
    flag_values = cli.command_flags("generate", argv)
    flag_values(argv)
    assert cli_flags.repeated_flag("generate", flag_values, argv[1:]) is None
    assert flag_values.text == ["a", "b"] and flag_values.length == [60, 64]


def test_the_readme_first_command_parses():
    """The `t2lm_jax.cli generate ...` part of the README's first command parses as generate's flags."""
    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    first = [line for line in text.split("```bash", 1)[1].split("```", 1)[0].splitlines() if line.strip()][0]
    generate = shlex.split([part for part in first.split("&&") if "t2lm_jax.cli generate" in part][0])
    argv = ["t2lm generate"] + generate[generate.index("generate") + 1:]
    flag_values = cli.command_flags("generate", argv)
    assert flag_values(argv) == ["t2lm generate"]
    assert len(flag_values.text) == len(flag_values.length) == 3 and flag_values.out and flag_values.overwrite
