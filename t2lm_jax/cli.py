"""The one entry point: `t2lm <command> --flags`.

Commands:
  prepare   write a HumanML3D-layout dataset folder and print its summary
            (`--source=starter`, the default: the starter corpus of procedural motions, DeepMimic clips
            and multi-action transition references, `--size=N --seed=S --transitions=N`;
            `--source=deepmimic`: only the DeepMimic clips shipped with pybullet, `--clips --mirror`)
  info      print the summary of an existing HumanML3D-layout folder (`--data=DIR --split=train`)
  train     train a stage from an ml_collections config (`--config=vqvae:tiny --workdir=DIR`: a config shipped
            in t2lm_jax/configs, vqvae, t2m or evaluator, or the path of a config file; any field
            overridable: `--config.model.width=128`); resumes from the latest checkpoint in the workdir
  export    write the model folder of a finished text-to-code run (`--workdir=T2M_RUN --out=DIR`)
  generate  one continuous motion from sentences and lengths (`--text=... --length=FRAMES`, repeated, or
            `--prompts=FILE`; `--out=DIR`, `--seed`, `--method=concat|independent|blend|transition`,
            `--model=DIR`, default the bundled demo model): joints.npy, features.npy, segments.json,
            motion.gif
  evaluate  the single-action (Guo et al.) and long-term (T2LM) protocols for a model folder
            (`--model=DIR`, default the demo model) with an evaluator folder (`--evaluator=DIR`, from
            `t2lm train --config=evaluator`) or the official one
            (`--evaluator_checkpoint=finest.tar --glove=DIR --evaluator_meta=DIR`) on `--data=DIR
            --split=test`; writes `--out=DIR`/results.md and results.json.
            `--protocol=families --prompts=FILE [--seeds=0,1]`: the text-following protocol
            (`t2lm_jax.eval.families`: every prompt stream generated per seed, each sentence judged by the
            family detectors); with `--data=DIR` also the detectors' calibration on its `--split`

Errors the user can cause (bad flags, files or values) print one line on stderr and exit with code 2.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Callable, Optional, Sequence

from absl import flags
from ml_collections import config_flags

from t2lm_jax.errors import NonFiniteError, T2LMError, TrainingStopped
from t2lm_jax.files import check_output_folder


class ConfigFileParser(flags.ArgumentParser):
    """ml_collections' FILE:ARG parser (`parser`) with FILE a path or the name of a packaged config (`vqvae`,
    `t2m.py`; `t2lm_jax.train.config_files`)."""

    def __init__(self, parser: flags.ArgumentParser):
        self.parser = parser

    def parse(self, value):
        from t2lm_jax.train.config_files import resolve_config_argument

        return self.parser.parse(resolve_config_argument(value))

    def flag_type(self):
        return self.parser.flag_type()


def define_flags() -> flags.FlagValues:
    """A fresh set of the CLI's flags (config overrides are defined on it while it parses)."""
    FLAGS = flags.FlagValues()
    flags.DEFINE_string("out", None, "Output folder (prepare, export, generate).", flag_values=FLAGS)
    flags.DEFINE_enum("source", "starter", ["starter", "deepmimic"],
                      "What prepare builds: the starter corpus, or the DeepMimic clips only.", flag_values=FLAGS)
    flags.DEFINE_integer("seed", 0, "Random seed (prepare: the starter corpus; generate: the code sampler).",
                         flag_values=FLAGS)
    flags.DEFINE_integer("size", None, "Procedural motions in the starter corpus (prepare); default 3000.",
                         flag_values=FLAGS)
    flags.DEFINE_integer("transitions", None, "Multi-action reference sequences in the starter corpus (prepare); "
                         "default 32.", flag_values=FLAGS)
    flags.DEFINE_list("clips", [], "Only these clips (prepare --source=deepmimic); default all.", flag_values=FLAGS)
    flags.DEFINE_bool("mirror", True, "Also write left-right mirrored copies (prepare).", flag_values=FLAGS)
    flags.DEFINE_bool("overwrite", False, "Replace a non-empty --out folder.", flag_values=FLAGS)
    flags.DEFINE_string("data", None, "A HumanML3D-layout folder (info, evaluate).", flag_values=FLAGS)
    flags.DEFINE_string("split", "train", "Split name (info; evaluate defaults to test).", flag_values=FLAGS)
    config_flags.DEFINE_config_file("config", None, "Config file and argument, FILE:ARG (train): FILE a packaged "
                                    "config (vqvae, t2m, evaluator) or a path.", flag_values=FLAGS,
                                    lock_config=True)
    FLAGS["config"].parser = ConfigFileParser(FLAGS["config"].parser)
    flags.DEFINE_string("workdir", None, "Checkpoints, config and logs of a training run (train, export).",
                        flag_values=FLAGS)
    flags.DEFINE_multi_string("text", [], "A sentence of the stream, in order (generate; repeat the flag).",
                              flag_values=FLAGS)
    flags.DEFINE_multi_integer("length", [], "Frames (20 fps) of each --text, in the same order (generate).",
                               flag_values=FLAGS)
    flags.DEFINE_string("prompts", None, "File of sentences instead of --text/--length (generate): lines "
                        "'text#frames', or a .json list of {\"text\": ..., \"frames\": N}; evaluate "
                        "--protocol=families: a JSON file of prompt streams with expectations (see "
                        "experiments/text_following/heldout.json).", flag_values=FLAGS)
    flags.DEFINE_string("model", None, "Model folder (generate; `t2lm export` writes one); default: the bundled "
                        "demo model.", flag_values=FLAGS)
    flags.DEFINE_enum("method", "concat", ["concat", "independent", "blend", "transition"],
                      "How the sentences' codes become one motion (generate).", flag_values=FLAGS)
    flags.DEFINE_integer("blend_frames", 8, "Cross-fade frames of --method=blend.", flag_values=FLAGS)
    flags.DEFINE_float("temperature", 1.0, "Sampling temperature (generate).", flag_values=FLAGS)
    flags.DEFINE_integer("top_k", 0, "Keep the k most likely codes per step (generate; 0: all).", flag_values=FLAGS)
    flags.DEFINE_float("top_p", 1.0, "Nucleus sampling mass (generate; 1: off).", flag_values=FLAGS)
    flags.DEFINE_bool("greedy", False, "Take the most likely code at every step (generate).", flag_values=FLAGS)
    flags.DEFINE_bool("gif", True, "Also write motion.gif (generate).", flag_values=FLAGS)
    flags.DEFINE_string("evaluator", None, "Evaluator folder (evaluate); 'starter': the bundled evaluator trained "
                        "on the starter corpus.", flag_values=FLAGS)
    flags.DEFINE_string("evaluator_checkpoint", None, "The official evaluator checkpoint, e.g. "
                        "checkpoints/t2m/text_mot_match/model/finest.tar (evaluate; with --glove and "
                        "--evaluator_meta).", flag_values=FLAGS)
    flags.DEFINE_string("glove", None, "Folder of the official our_vab_* word-vector files (evaluate).",
                        flag_values=FLAGS)
    flags.DEFINE_string("evaluator_meta", None, "Folder with the official evaluator's mean.npy / std.npy "
                        "(evaluate).", flag_values=FLAGS)
    flags.DEFINE_list("protocol", ["single", "long"], "Protocols to run (evaluate): single, long; or families "
                      "alone (text following by action family, with --prompts).", flag_values=FLAGS)
    flags.DEFINE_list("seeds", ["0", "1"], "Sampling seeds of the families protocol (evaluate).", flag_values=FLAGS)
    flags.DEFINE_integer("replications", 20, "Replications of the single-action protocol (evaluate).",
                         flag_values=FLAGS)
    flags.DEFINE_integer("mm_texts", 0, "Captions sampled 30 times for MultiModality (evaluate; 0: skip).",
                         flag_values=FLAGS)
    flags.DEFINE_integer("streams", 64, "Streams of 2-4 sentences in the long-term protocol (evaluate).",
                         flag_values=FLAGS)
    flags.DEFINE_list("methods", ["concat", "independent", "blend"], "Long-term decodings to compare "
                      "(evaluate; 'transition' for a VQ-VAE with transition latents).", flag_values=FLAGS)
    flags.DEFINE_integer("min_motion_len", None, "Shortest motion the reader keeps (info); default 40 for 22 joints.",
                         flag_values=FLAGS)
    return FLAGS


FLAGS = define_flags()

def _require(name: str) -> str:
    value = FLAGS[name].value
    if not value:
        raise T2LMError(f"--{name} is required")
    return value


def _only_for(source: str, names: Sequence[str]) -> None:
    for name in names:
        if FLAGS[name].present:
            raise T2LMError(f"--{name} applies to --source={source} only (got --source={FLAGS.source})")


def cmd_prepare() -> None:
    out = Path(_require("out"))
    if FLAGS.source == "deepmimic":
        _only_for("starter", ["seed", "size", "transitions"])
        from t2lm_jax.data.mocap_folder import build_deepmimic_folder

        summary = build_deepmimic_folder(out, clips=FLAGS.clips or None, mirror=FLAGS.mirror,
                                         overwrite=FLAGS.overwrite)
        print(summary.table())
        return
    _only_for("deepmimic", ["clips", "mirror"])
    from t2lm_jax.data import starter_corpus

    size = starter_corpus.DEFAULT_SIZE if FLAGS.size is None else FLAGS.size
    transitions = starter_corpus.DEFAULT_TRANSITIONS if FLAGS.transitions is None else FLAGS.transitions
    summary = starter_corpus.build_starter_corpus(out, seed=FLAGS.seed, size=size, transitions=transitions,
                                                  overwrite=FLAGS.overwrite)
    print(summary.table())


def cmd_info() -> None:
    from t2lm_jax.data.humanml3d import HumanML3DDataset

    dataset = HumanML3DDataset(_require("data"), split=FLAGS.split, min_motion_len=FLAGS.min_motion_len)
    for key, value in dataset.summary().items():
        print(f"{key:>16}: {value:.4f}" if isinstance(value, float) else f"{key:>16}: {value}")


def _one_line(error: BaseException) -> str:
    """First and last non-empty lines of an error message (config errors carry tracebacks)."""
    lines = [line.strip() for line in str(error).splitlines() if line.strip()] or [type(error).__name__]
    return lines[0] if len(lines) == 1 else f"{lines[0]} {lines[-1]}"


def cmd_train() -> None:
    if not FLAGS["config"].present:
        raise T2LMError("--config is required (e.g. --config=vqvae:tiny)")
    try:
        config = FLAGS.config
        config.get("stage")  # the file is loaded here
    except OSError as error:  # ml_collections reports a config file it could not load lazily
        last_line = [line for line in str(error).splitlines() if line.strip()][-1].strip()
        raise T2LMError(f"--config: {last_line}") from None
    workdir = _require("workdir")
    from t2lm_jax.train.stages import train_and_evaluate

    train_and_evaluate(config, workdir)


def cmd_export() -> None:
    from t2lm_jax.train.text2code import export_model

    out = check_output_folder(_require("out"), FLAGS.overwrite, "--out")
    folder = export_model(_require("workdir"), out, overwrite=FLAGS.overwrite)
    print(f"wrote model folder {folder}")


def _prompts():
    from t2lm_jax.generate import Prompt, parse_prompts_file

    if FLAGS.prompts:
        if FLAGS.text or FLAGS.length:
            raise T2LMError("give either --prompts or --text/--length, not both")
        return parse_prompts_file(FLAGS.prompts)
    if not FLAGS.text:
        raise T2LMError("give the sentences: --text=... --length=FRAMES (repeated, in order) or --prompts=FILE")
    if len(FLAGS.text) != len(FLAGS.length):
        raise T2LMError(f"--text was given {len(FLAGS.text)} times but --length {len(FLAGS.length)} times; "
                        f"every sentence needs its length")
    return [Prompt(text, frames) for text, frames in zip(FLAGS.text, FLAGS.length)]


def cmd_generate() -> None:
    import time

    from t2lm_jax.generate import Generator, check_seed, write_outputs

    out = check_output_folder(_require("out"), FLAGS.overwrite, "--out")  # before any work
    check_seed(FLAGS.seed)
    prompts = _prompts()
    sampling = _sampling()
    started = time.perf_counter()
    generator = Generator.load(FLAGS.model, sampling=sampling, method=FLAGS.method, blend_frames=FLAGS.blend_frames)
    motion = generator.generate(prompts, seed=FLAGS.seed)
    generated = time.perf_counter()
    folder = write_outputs(motion, out, overwrite=FLAGS.overwrite, gif=FLAGS.gif)
    for index, segment in enumerate(motion.segments, start=1):
        rounding = "" if segment.frames == segment.requested_frames else (
            f" (asked {segment.requested_frames}, rounded to a multiple of {generator.model.frames_per_code})")
        print(f"{index}. frames {segment.start:4d}-{segment.end:4d}  {segment.frames} frames{rounding}  "
              f"{segment.text}")
    files = "joints.npy, features.npy, segments.json" + (", motion.gif" if FLAGS.gif else "")
    print(f"{motion.num_frames} frames ({motion.num_frames / 20:.1f} s at 20 fps), method {motion.method}, "
          f"seed {motion.seed}: {files} in {folder} (model + sampling + decoding {generated - started:.1f} s, "
          f"writing {time.perf_counter() - generated:.1f} s)")


def _evaluator():
    from t2lm_jax.eval.pretrained import Evaluator, load_evaluator

    official = [FLAGS.evaluator_checkpoint, FLAGS.glove, FLAGS.evaluator_meta]
    if FLAGS.evaluator and any(official):
        raise T2LMError("give either --evaluator or --evaluator_checkpoint/--glove/--evaluator_meta, not both")
    if FLAGS.evaluator == "starter":
        from t2lm_jax.eval.pretrained import STARTER_EVALUATOR_DIR

        return load_evaluator(STARTER_EVALUATOR_DIR)
    if FLAGS.evaluator:
        return load_evaluator(FLAGS.evaluator)
    if not all(official):
        raise T2LMError("--evaluator=DIR is required (or all of --evaluator_checkpoint, --glove, --evaluator_meta)")
    return Evaluator.from_official(*official)


def _seeds() -> list[int]:
    from t2lm_jax.generate import check_seed

    try:
        seeds = [check_seed(int(seed), "--seeds") for seed in FLAGS.seeds]
    except ValueError:
        raise T2LMError(f"--seeds must be comma-separated integers, got {','.join(FLAGS.seeds)}") from None
    if not seeds:
        raise T2LMError("--seeds: give at least one seed")
    return seeds


def _sampling():
    from t2lm_jax.sampler import SamplingConfig

    return SamplingConfig(method="greedy" if FLAGS.greedy else "sample", temperature=FLAGS.temperature,
                          top_k=FLAGS.top_k, top_p=FLAGS.top_p)


def cmd_evaluate_families() -> None:
    """--protocol=families: text following of --prompts and/or, with --data, the detectors' calibration."""
    from t2lm_jax.eval import families
    from t2lm_jax.files import staged_folder

    out = check_output_folder(_require("out"), FLAGS.overwrite, "--out")
    for name in ("evaluator", "evaluator_checkpoint", "glove", "evaluator_meta"):
        if FLAGS[name].present:
            raise T2LMError(f"--{name} does not apply to --protocol=families")
    if FLAGS["split"].present and not FLAGS.data:
        raise T2LMError("--split applies to the calibration table, which needs --data")
    if not FLAGS.prompts:
        if not FLAGS.data:
            raise T2LMError("--prompts is required (or --data alone for the detectors' calibration table)")
        for name in ("model", "seeds"):
            if FLAGS[name].present:
                raise T2LMError(f"--{name} applies to the text-following run, which needs --prompts")
    streams = families.load_prompt_streams(FLAGS.prompts) if FLAGS.prompts else None
    seeds = _seeds()
    sampling = _sampling()
    generator = None
    if streams is not None:
        from t2lm_jax.generate import Generator

        generator = Generator.load(FLAGS.model, sampling=sampling, method=FLAGS.method)
        families.check_stream_lengths(generator, streams)
    split = FLAGS.split if FLAGS["split"].present else "test"
    calibration = families.calibrate(FLAGS.data, split) if FLAGS.data else None
    results, parts = None, []
    if streams is not None:
        results = families.text_following(generator, streams, seeds=seeds)
        results.update(model=FLAGS.model or "bundled demo model", prompts=FLAGS.prompts)
        parts.append(families.text_following_markdown(
            results, title=f"Text following of {results['model']} on {FLAGS.prompts}"))
    if calibration is not None:
        parts.append(families.calibration_markdown(calibration))
    with staged_folder(out, FLAGS.overwrite, what="--out") as staging:
        payload = {"text_following": results, "calibration": calibration}
        (staging / "results.json").write_text(families.to_json_text(payload))
        (staging / "results.md").write_text("\n".join(parts))
    if results is not None:
        summary = families.text_following_summary(results)
        for seed in seeds:
            passed, total = summary["overall"][str(seed)]
            print(f"seed {seed}: {passed}/{total} sentences followed ({100 * passed / total:.0f} %)")
    if calibration is not None:
        rows = calibration["families"]
        recalls = [rows[f]["recall"] for f in rows if rows[f]["motions"]]
        print(f"calibration on {FLAGS.data} ({split}): {calibration['motions']} motions, lowest family recall "
              f"{100 * min(recalls):.1f} %")
    print(f"wrote {out / 'results.md'} and {out / 'results.json'}")


def cmd_evaluate() -> None:
    protocols = set(FLAGS.protocol)
    if "families" in protocols:
        if protocols != {"families"}:
            raise T2LMError(f"--protocol=families runs alone, got {','.join(FLAGS.protocol)}")
        cmd_evaluate_families()
        return
    if FLAGS["seeds"].present:
        raise T2LMError("--seeds applies to --protocol=families only (the other protocols use --seed)")
    from t2lm_jax.data.humanml3d import HumanML3DDataset
    from t2lm_jax.decode import LONG_TERM_METHODS
    from t2lm_jax.eval.protocol import long_term_protocol, single_action_protocol, write_report
    from t2lm_jax.generate import Generator, check_seed

    out = check_output_folder(_require("out"), FLAGS.overwrite, "--out")  # before minutes of work
    check_seed(FLAGS.seed)
    if not protocols or protocols - {"single", "long"}:
        raise T2LMError(f"--protocol must list single and/or long, or be families alone, got "
                        f"{','.join(FLAGS.protocol)}")
    if set(FLAGS.methods) - set(LONG_TERM_METHODS) or not FLAGS.methods:
        raise T2LMError(f"--methods must list some of {','.join(LONG_TERM_METHODS)}, got {','.join(FLAGS.methods)}")
    for name in ("replications", "streams"):
        if FLAGS[name].value < 1:
            raise T2LMError(f"--{name} must be >= 1, got {FLAGS[name].value}")
    if FLAGS.mm_texts < 0:
        raise T2LMError(f"--mm_texts must be >= 0, got {FLAGS.mm_texts}")
    split = FLAGS.split if FLAGS["split"].present else "test"
    dataset = HumanML3DDataset(_require("data"), split=split, normalize=False)
    evaluator = _evaluator()
    generator = Generator.load(FLAGS.model, sampling=_sampling(), blend_frames=FLAGS.blend_frames)
    results = {"data": str(dataset.root), "split": split, "model": FLAGS.model or "bundled demo model",
               "evaluator": FLAGS.evaluator or FLAGS.evaluator_checkpoint, "seed": FLAGS.seed}
    if "single" in protocols:
        results["single"] = single_action_protocol(generator, evaluator, dataset, replications=FLAGS.replications,
                                                   seed=FLAGS.seed, mm_texts=FLAGS.mm_texts)
    if "long" in protocols:
        results["long"] = long_term_protocol(generator, evaluator, dataset, num_streams=FLAGS.streams,
                                             methods=FLAGS.methods, seed=FLAGS.seed)
    folder = write_report(results, out, title=f"Evaluation of {results['model']} on {dataset.root} ({split})",
                          overwrite=FLAGS.overwrite)
    print((folder / "results.md").read_text())


COMMANDS: dict[str, Callable[[], None]] = {"prepare": cmd_prepare, "info": cmd_info, "train": cmd_train,
                                           "export": cmd_export, "generate": cmd_generate,
                                           "evaluate": cmd_evaluate}


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Parses flags, runs one command; returns the exit code (2 for user errors)."""
    argv = list(sys.argv if argv is None else argv)
    global FLAGS
    FLAGS = define_flags()  # each call starts from the defaults
    saved_argv, sys.argv = sys.argv, argv  # ml_collections finds --config.* overrides in sys.argv
    try:
        rest = FLAGS(argv)
    except (KeyError, AttributeError) as error:  # ml_collections: an override names no config field
        overrides = [arg.split("=", 1)[0] for arg in argv if arg.startswith("--config.")]
        print(f"t2lm: error: {' '.join(overrides) or 'a --config override'}: no such config field ({error})",
              file=sys.stderr)
        return 2
    except Exception as error:  # flag parsing is user input (absl and ml_collections config errors)
        print(f"t2lm: error: {_one_line(error)}", file=sys.stderr)
        return 2
    finally:
        sys.argv = saved_argv
    commands = ", ".join(COMMANDS)
    if len(rest) != 2 or rest[1] not in COMMANDS:
        given = " ".join(rest[1:]) or "nothing"
        print(f"t2lm: error: expected one command ({commands}), got {given}", file=sys.stderr)
        return 2
    try:
        COMMANDS[rest[1]]()
    except T2LMError as error:
        print(f"t2lm {rest[1]}: error: {error}", file=sys.stderr)
        return 2
    except NonFiniteError as error:
        print(f"t2lm {rest[1]}: error: {error}", file=sys.stderr)
        return error.exit_code
    except TrainingStopped as stop:
        print(f"t2lm {rest[1]}: {stop}", file=sys.stderr)
        return stop.exit_code
    return 0


def run() -> None:
    """Console-script entry point."""
    sys.exit(main())


if __name__ == "__main__":
    run()
