"""The one entry point: `t2lm <command> --flags`; `t2lm --help` lists the commands, `t2lm CMD --help` the
flags of one, `t2lm --version` prints the version.

A command is a function of its parsed flags (`COMMANDS`, the first line of its docstring is its line in
`t2lm --help`). The flags it accepts are named in `COMMAND_FLAGS` and each flag is defined once in
`FLAG_DEFINITIONS`, so a flag several commands share (--out, --overwrite, --seed, --model, the sampling
flags) has one definition and one help text. Every call of `main` parses the command's flags into a fresh
absl FlagValues; `t2lm train --config=FILE:ARG` is an ml_collections config flag that reads its
`--config.field=value` overrides from that same argv. A flag of another command, or of none, is refused.

Errors the user can cause (bad flags, files or values) print one line on stderr and exit with code 2.
"""

from __future__ import annotations

import inspect
import math
import sys
from functools import partial
from pathlib import Path
from typing import Callable, Optional, Sequence

from absl import flags
from ml_collections import config_flags

from t2lm_jax.errors import NonFiniteError, T2LMError, TrainingStopped
from t2lm_jax.files import check_output_folder, staged_folder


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


def define_config_flag(flag_values: flags.FlagValues, argv: Sequence[str]) -> None:
    """`--config=FILE:ARG` on `flag_values`; its `--config.field=value` overrides are read from `argv`."""
    config_flags.DEFINE_config_file("config", None, "Config file and argument, FILE:ARG: FILE a packaged config "
                                    "(vqvae, t2m, evaluator) or a path, ARG e.g. paper, tiny or demo; any field "
                                    "is overridable after it: --config.model.width=128.", flag_values=flag_values,
                                    lock_config=True, sys_argv=list(argv))
    flag_values["config"].parser = ConfigFileParser(flag_values["config"].parser)


# Every flag but --config, once; a command takes the ones COMMAND_FLAGS names (called with flag_values=...).
# List defaults are strings, parsed into a fresh list for every FlagValues.
FLAG_DEFINITIONS: dict[str, Callable[..., object]] = {
    "out": partial(flags.DEFINE_string, "out", None, "Output folder (a non-empty one needs --overwrite)."),
    "overwrite": partial(flags.DEFINE_bool, "overwrite", False, "Replace a non-empty --out folder."),
    "seed": partial(flags.DEFINE_integer, "seed", 0, "Random seed (prepare: the starter corpus; generate, "
                    "evaluate: the code sampler)."),
    "source": partial(flags.DEFINE_enum, "source", "starter", ["starter", "deepmimic", "bvh"],
                      "What to build: the starter corpus, the DeepMimic clips only, or a folder of BVH files "
                      "(--input, --captions)."),
    "captions": partial(flags.DEFINE_string, "captions", None, "prepare --source=bvh: a file of 'ID#caption' "
                        "lines (ID: a BVH file's name without .bvh) or a HumanML3D texts/ folder."),
    "per_family": partial(flags.DEFINE_integer, "per_family", None, "Starter corpus: motions of each family per "
                          "unit of its weight (walk counts twice); default 150."),
    "per_pair": partial(flags.DEFINE_integer, "per_pair", None, "Starter corpus: composed motions of each "
                        "(lower-body, upper-body) pair, 0 for none; default 16 (a held-out pair gets 10, in the split "
                        "heldout_pairs only)."),
    "families": partial(flags.DEFINE_list, "families", None, "Starter corpus: only these families (and the "
                        "compositions of their pairs); default all."),
    "transitions": partial(flags.DEFINE_integer, "transitions", None, "Multi-action reference sequences in the "
                           "starter corpus; default 32."),
    "clips": partial(flags.DEFINE_list, "clips", "", "Only these clips (--source=deepmimic); default all."),
    "mirror": partial(flags.DEFINE_bool, "mirror", True, "Also write left-right mirrored copies "
                      "(--source=deepmimic)."),
    "data": partial(flags.DEFINE_string, "data", None, "A HumanML3D-layout folder."),
    "bvh": partial(flags.DEFINE_string, "bvh", None, "info: a BVH file whose mapping onto the T2M skeleton to print."),
    "split": partial(flags.DEFINE_string, "split", None, "Split name; default train (info) or test (evaluate)."),
    "min_motion_len": partial(flags.DEFINE_integer, "min_motion_len", None, "Shortest motion the reader keeps; "
                              "default 40 for 22 joints."),
    "workdir": partial(flags.DEFINE_string, "workdir", None, "Checkpoints, config and logs of a training run."),
    "coordinator_address": partial(flags.DEFINE_string, "coordinator_address", None, "Multi-process training: "
                                   "HOST:PORT of process 0, which every process connects to."),
    "num_processes": partial(flags.DEFINE_integer, "num_processes", None, "Multi-process training: how many "
                             "processes take part."),
    "process_id": partial(flags.DEFINE_integer, "process_id", None, "Multi-process training: this process's "
                          "index, 0..num_processes-1 (0 writes the logs)."),
    "text": partial(flags.DEFINE_multi_string, "text", [], "A sentence of the stream, in order"),
    "length": partial(flags.DEFINE_multi_integer, "length", [], "Frames (20 fps) of each --text, in the same "
                      "order"),
    "prompts": partial(flags.DEFINE_string, "prompts", None, "generate: a file of sentences instead of "
                       "--text/--length, lines 'text#frames', or a .json list of {\"text\": ..., \"frames\": N}; "
                       "evaluate --protocol=families: a JSON file of prompt streams with expectations (see "
                       "experiments/text_following/heldout.json)."),
    "model": partial(flags.DEFINE_string, "model", None, "Model folder (`t2lm export` writes one); default: the "
                     "bundled demo model."),
    "method": partial(flags.DEFINE_enum, "method", "concat", ["concat", "independent", "blend", "transition"],
                      "How the sentences' codes become one motion (evaluate: "
                      "--protocol=families only)."),
    "blend_frames": partial(flags.DEFINE_integer, "blend_frames", 8, "Cross-fade frames of the blend decoding."),
    "temperature": partial(flags.DEFINE_float, "temperature", 1.0, "Sampling temperature."),
    "top_k": partial(flags.DEFINE_integer, "top_k", 0, "Keep the k most likely codes per step (0: all)."),
    "top_p": partial(flags.DEFINE_float, "top_p", 1.0, "Nucleus sampling mass (1: off)."),
    "greedy": partial(flags.DEFINE_bool, "greedy", False, "Take the most likely code at every step."),
    "formats": partial(flags.DEFINE_list, "formats", "npy,gif,bvh,html", "Files to write: npy (joints.npy, "
                       "features.npy), gif, mp4, bvh (T2M skeleton, metres), html (self-contained viewer)."),
    "in": partial(flags.DEFINE_alias, "in", "input"),
    "input": partial(flags.DEFINE_string, "input", None, "The motion to render: joints.npy [T, 22|21, 3], "
                     "features.npy [T, 263|251], DATA/new_joints/ID.npy or DATA/new_joint_vecs/ID.npy (captioned "
                     "by DATA/texts/ID.txt), a `t2lm generate` output folder, or a .bvh file."),
    "fps": partial(flags.DEFINE_float, "fps", 20.0, "Frame rate of an .npy --input."),
    "replace": partial(flags.DEFINE_integer, "replace", None, "edit: sentence K (from 1) re-sampled with --text "
                       "and --length (each defaulting to its own)."),
    "insert": partial(flags.DEFINE_integer, "insert", None, "edit: a new sentence (--text, --length) placed at "
                      "position K (from 1; one past the last appends)."),
    "delete": partial(flags.DEFINE_integer, "delete", None, "edit: sentence K (from 1) removed."),
    "move": partial(flags.DEFINE_string, "move", None, "edit: K:J moves sentence K to position J (from 1)."),
    "t2mgpt_vq": partial(flags.DEFINE_string, "t2mgpt_vq", None, "A T2M-GPT VQ-VAE checkpoint (net_last.pth: "
                         "{'net': state_dict}) to import as a VQ-VAE run (needs torch)."),
    "evaluator": partial(flags.DEFINE_string, "evaluator", None, "Evaluator folder (from `t2lm train "
                         "--config=evaluator`); 'starter': the bundled evaluator trained on the starter corpus."),
    "evaluator_checkpoint": partial(flags.DEFINE_string, "evaluator_checkpoint", None, "The official evaluator "
                                    "checkpoint, e.g. checkpoints/t2m/text_mot_match/model/finest.tar (with "
                                    "--glove and --evaluator_meta)."),
    "glove": partial(flags.DEFINE_string, "glove", None, "Folder of the official our_vab_* word-vector files."),
    "evaluator_meta": partial(flags.DEFINE_string, "evaluator_meta", None, "Folder with the official evaluator's "
                              "mean.npy / std.npy."),
    "protocol": partial(flags.DEFINE_list, "protocol", "single,long", "Protocols to run: single, long; or "
                        "families alone (text following by action family, with --prompts)."),
    "seeds": partial(flags.DEFINE_list, "seeds", "0,1", "Sampling seeds of the families protocol."),
    "replications": partial(flags.DEFINE_integer, "replications", 20, "Replications of the single-action "
                            "protocol."),
    "mm_texts": partial(flags.DEFINE_integer, "mm_texts", 0, "Captions sampled 30 times for MultiModality "
                        "(0: skip)."),
    "streams": partial(flags.DEFINE_integer, "streams", 64, "Streams of 2-4 sentences in the long-term protocol."),
    "methods": partial(flags.DEFINE_list, "methods", "concat,independent,blend", "Long-term decodings to "
                       "compare ('transition' for a VQ-VAE with transition latents)."),
}
SAMPLING_FLAGS = ("temperature", "top_k", "top_p", "greedy")


def _require(flag_values: flags.FlagValues, name: str) -> str:
    value = flag_values[name].value
    if not value:
        raise T2LMError(f"--{name} is required")
    return value


def _only_for(flag_values: flags.FlagValues, source: str, names: Sequence[str]) -> None:
    for name in names:
        if flag_values[name].present:
            raise T2LMError(f"--{name} applies to --source={source} only (got --source={flag_values.source})")


STARTER_FLAGS = ["seed", "per_family", "per_pair", "families", "transitions"]


def cmd_prepare(flag_values: flags.FlagValues) -> None:
    """Write a HumanML3D-layout dataset folder and print its summary.

    --source=starter (the default): the starter corpus of procedural motions, DeepMimic clips and multi-action
    transition references (--per_family, --per_pair, --families, --seed, --transitions); --source=deepmimic: only the DeepMimic clips shipped
    with pybullet (--clips, --mirror); --source=bvh --input=DIR --captions=FILE: the BVH files of DIR (any
    humanoid convention; files that cannot be read are listed with the reason) with their captions.
    """
    out = Path(_require(flag_values, "out"))
    if flag_values.source != "bvh":
        _only_for(flag_values, "bvh", ["input", "captions"])
    if flag_values.source == "bvh":
        _only_for(flag_values, "starter", STARTER_FLAGS)
        _only_for(flag_values, "deepmimic", ["clips"])
        from t2lm_jax.data.mocap_folder import build_bvh_folder

        summary = build_bvh_folder(Path(_require(flag_values, "input")), Path(_require(flag_values, "captions")),
                                   out, mirror=flag_values.mirror, overwrite=flag_values.overwrite)
        print(summary.table())
        return
    if flag_values.source == "deepmimic":
        _only_for(flag_values, "starter", STARTER_FLAGS)
        from t2lm_jax.data.mocap_folder import build_deepmimic_folder

        summary = build_deepmimic_folder(out, clips=flag_values.clips or None, mirror=flag_values.mirror,
                                         overwrite=flag_values.overwrite)
        print(summary.table())
        return
    _only_for(flag_values, "deepmimic", ["clips", "mirror"])
    from t2lm_jax import corpus

    per_family = corpus.DEFAULT_PER_FAMILY if flag_values.per_family is None else flag_values.per_family
    per_pair = corpus.DEFAULT_PER_PAIR if flag_values.per_pair is None else flag_values.per_pair
    transitions = corpus.DEFAULT_TRANSITIONS if flag_values.transitions is None else flag_values.transitions
    summary = corpus.build_starter_corpus(out, seed=flag_values.seed, per_family=per_family, per_pair=per_pair,
                                          transitions=transitions, overwrite=flag_values.overwrite,
                                          families=flag_values.families)
    print(summary.table())


def cmd_info(flag_values: flags.FlagValues) -> None:
    """Print the summary of an existing HumanML3D-layout folder (--data), or how a BVH file maps onto the T2M
    skeleton (--bvh=FILE: its units, frames, and which source joint each T2M joint comes from)."""
    if flag_values.bvh:
        if flag_values["data"].present:
            raise T2LMError("give either --data or --bvh, not both")
        _bvh_info(flag_values.bvh)
        return
    from t2lm_jax.data.humanml3d import HumanML3DDataset

    split = "train" if flag_values.split is None else flag_values.split
    dataset = HumanML3DDataset(_require(flag_values, "data"), split=split,
                               min_motion_len=flag_values.min_motion_len)
    for key, value in dataset.summary().items():
        print(f"{key:>16}: {value:.4f}" if isinstance(value, float) else f"{key:>16}: {value}")


def _bvh_info(path: str) -> None:
    from t2lm_jax.motion.bvh import read_bvh
    from t2lm_jax.motion.joint_meaning import mapping_report
    from t2lm_jax.motion.retarget import map_joints_to_t2m

    mocap = read_bvh(path)
    chosen, found = map_joints_to_t2m(mocap.names, parents=mocap.parents, joints=mocap.joints, source=path)
    how = "mapped by meaning (names and hierarchy)" if chosen == "meaning" else f"mapped by the {chosen!r} table"
    print(f"{path}: {len(mocap.names)} joints (end sites included), {len(mocap.joints)} frames at "
          f"{mocap.fps:g} fps, unit {mocap.unit}; {how}:")
    for t2m, source in mapping_report(mocap.names, found):
        print(f"  {t2m:>15} <- {source}")


def _one_line(error: BaseException) -> str:
    """First and last non-empty lines of an error message (config errors carry tracebacks)."""
    lines = [line.strip() for line in str(error).splitlines() if line.strip()] or [type(error).__name__]
    return lines[0] if len(lines) == 1 else f"{lines[0]} {lines[-1]}"


def cmd_train(flag_values: flags.FlagValues) -> None:
    """Train a stage (VQ-VAE, text-to-code or evaluator) from an ml_collections config.

    --config=vqvae:tiny: a config shipped in t2lm_jax/configs (vqvae, t2m or evaluator) or the path of a config
    file, every field overridable (--config.model.width=128); resumes from the latest checkpoint in --workdir.
    Several processes (hosts): the same command on each with --coordinator_address=HOST:PORT --num_processes=N
    --process_id=I, or none of them under a launcher JAX reads (Slurm, MPI, a Cloud TPU slice).
    """
    if not flag_values["config"].present:
        raise T2LMError("--config is required (e.g. --config=vqvae:tiny)")
    try:
        config = flag_values.config
        config.get("stage")  # the file is loaded here
    except OSError as error:  # ml_collections reports a config file it could not load lazily
        last_line = [line for line in str(error).splitlines() if line.strip()][-1].strip()
        raise T2LMError(f"--config: {last_line}") from None
    workdir = _require(flag_values, "workdir")
    from t2lm_jax.train.distributed import initialize

    initialize(flag_values.coordinator_address, flag_values.num_processes, flag_values.process_id)
    from t2lm_jax.train.stages import train_and_evaluate

    train_and_evaluate(config, workdir)


def cmd_export(flag_values: flags.FlagValues) -> None:
    """Write the model folder of a finished text-to-code run.

    --workdir=T2M_RUN: the workdir of `t2lm train --config=t2m:...`; --out=DIR: the model folder, what
    `t2lm generate --model=DIR` and `t2lm evaluate --model=DIR` load.
    """
    from t2lm_jax.train.text2code import export_model

    out = check_output_folder(_require(flag_values, "out"), flag_values.overwrite, "--out")
    folder = export_model(_require(flag_values, "workdir"), out, overwrite=flag_values.overwrite)
    print(f"wrote model folder {folder}")


def cmd_import(flag_values: flags.FlagValues) -> None:
    """A VQ-VAE trained elsewhere as a project VQ-VAE run.

    --t2mgpt_vq=net_last.pth (T2M-GPT's checkpoint) --data=DIR (the HumanML3D folder whose Mean/Std it was
    trained with) --out=WORKDIR: a run that `t2lm train --config=t2m:ARG --config.vqvae_workdir=WORKDIR` trains a
    text-to-code model on (one book of its codebook size). Needs torch for reading the checkpoint.
    """
    from t2lm_jax.train.t2mgpt import import_t2mgpt_vqvae

    checkpoint = _require(flag_values, "t2mgpt_vq")
    out = import_t2mgpt_vqvae(checkpoint, _require(flag_values, "data"), _require(flag_values, "out"),
                              overwrite=flag_values.overwrite)
    print(f"wrote the VQ-VAE run {out} from {checkpoint}")


def _prompts(flag_values: flags.FlagValues):
    from t2lm_jax.generate import Prompt, parse_prompts_file

    texts, lengths = flag_values.text, flag_values.length
    if flag_values.prompts:
        if texts or lengths:
            raise T2LMError("give either --prompts or --text/--length, not both")
        return parse_prompts_file(flag_values.prompts)
    if not texts:
        raise T2LMError("give the sentences: --text=... --length=FRAMES (repeated, in order) or --prompts=FILE")
    if len(texts) != len(lengths):
        raise T2LMError(f"--text was given {len(texts)} times but --length {len(lengths)} times; "
                        f"every sentence needs its length")
    return [Prompt(text, frames) for text, frames in zip(texts, lengths)]


def cmd_generate(flag_values: flags.FlagValues) -> None:
    """One continuous motion from sentences and lengths.

    --text=... --length=FRAMES, repeated, or --prompts=FILE; writes segments.json and --formats (default
    npy,gif,bvh,html: joints.npy, features.npy, motion.gif, motion.bvh, motion.html; also mp4) to --out.
    --model=DIR: a model folder, default the bundled demo model.
    """
    import time

    from t2lm_jax.generate import Generator, check_seed, write_outputs
    from t2lm_jax.render.formats import FORMAT_FILES, check_formats

    out = check_output_folder(_require(flag_values, "out"), flag_values.overwrite, "--out")  # before any work
    check_seed(flag_values.seed)
    formats = check_formats(flag_values.formats)
    prompts = _prompts(flag_values)
    sampling = _sampling(flag_values)
    started = time.perf_counter()
    generator = Generator.load(flag_values.model, sampling=sampling, method=flag_values.method,
                               blend_frames=flag_values.blend_frames)
    motion = generator.generate(prompts, seed=flag_values.seed)
    generated = time.perf_counter()
    folder = write_outputs(motion, out, overwrite=flag_values.overwrite, formats=formats)
    for index, segment in enumerate(motion.segments, start=1):
        rounding = "" if segment.frames == segment.requested_frames else (
            f" (asked {segment.requested_frames}, rounded to a multiple of {generator.model.frames_per_code})")
        print(f"{index}. frames {segment.start:4d}-{segment.end:4d}  {segment.frames} frames{rounding}  "
              f"{segment.text}")
    _print_boundaries(motion.boundaries, generator.model.quality_reference)
    files = ", ".join(["segments.json", "codes.npz"] + [name for f in formats for name in FORMAT_FILES[f]])
    print(f"{motion.num_frames} frames ({motion.num_frames / 20:.1f} s at 20 fps), method {motion.method}, "
          f"seed {motion.seed}: {files} in {folder} (model + sampling + decoding {generated - started:.1f} s, "
          f"writing {time.perf_counter() - generated:.1f} s)")


def cmd_edit(flag_values: flags.FlagValues) -> None:
    """Change one sentence of a generated motion and keep the rest.

    --input=DIR (or --in=DIR): a `t2lm generate` (or `t2lm edit`) folder; one of --replace=K [--text=... --length=N],
    --insert=K --text=... --length=N, --delete=K, --move=K:J (sentences numbered from 1, as generate prints
    them); writes the edited motion to --out (--out=DIR --overwrite may be --input itself). Only the edited
    sentence is sampled (--seed, default derived from the motion's seed) and only the frames whose decoder
    receptive field reaches a changed code are decoded again; every other frame is copied. --model: the model
    that made the motion (default the bundled demo model; checked against segments.json's fingerprint).
    """
    import time

    from t2lm_jax.edit import MotionSession
    from t2lm_jax.generate import Generator, read_outputs, write_outputs
    from t2lm_jax.render.formats import check_formats

    source = Path(_require(flag_values, "input"))
    out = Path(_require(flag_values, "out"))
    if out.resolve() != source.resolve():
        out = check_output_folder(out, flag_values.overwrite, "--out")
    elif not flag_values.overwrite:
        raise T2LMError(f"--out={out} is --input: add --overwrite to replace it by the edited motion")
    formats = check_formats(flag_values.formats)
    operations = [name for name in ("replace", "insert", "delete", "move") if flag_values[name].present]
    if len(operations) != 1:
        raise T2LMError("give exactly one of --replace=K, --insert=K, --delete=K, --move=K:J"
                        + (f" (got {', '.join('--' + name for name in operations)})" if operations else ""))
    operation = operations[0]
    texts, lengths = flag_values.text, flag_values.length
    if operation in ("delete", "move") and (texts or lengths):
        raise T2LMError(f"--{operation} takes no --text / --length")
    if len(texts) > 1 or len(lengths) > 1:
        raise T2LMError("an edit changes one sentence: give --text and --length at most once each")
    if operation == "insert" and not (texts and lengths):
        raise T2LMError("--insert needs the new sentence's --text and --length")
    seed = flag_values.seed if flag_values["seed"].present else None
    started = time.perf_counter()
    generator = Generator.load(flag_values.model)
    motion = read_outputs(source, generator)
    if motion.model_fingerprint and generator.model.fingerprint and \
            motion.model_fingerprint != generator.model.fingerprint:
        raise T2LMError(f"{source / 'segments.json'} was made by another model (fingerprint "
                        f"{motion.model_fingerprint[:12]}…, --model's {generator.model.fingerprint[:12]}…): edit it "
                        f"with --model=the folder that generated it")
    generator = Generator(generator.model, sampling=motion.sampling, method="concat")
    previous = _previous_edits(source)
    session = MotionSession(generator, motion, edits_done=len(previous))
    count = len(motion.segments)

    def sentence(value, flag: str, allow_end: bool = False) -> int:
        top = count + 1 if allow_end else count
        if not 1 <= value <= top:
            raise T2LMError(f"--{flag}={value}: the motion has {count} sentences (1..{top})")
        return value - 1

    if operation == "replace":
        report = session.replace(sentence(flag_values.replace, "replace"), texts[0] if texts else None,
                                 lengths[0] if lengths else None, seed=seed)
    elif operation == "insert":
        report = session.insert(sentence(flag_values.insert, "insert", True), texts[0], lengths[0], seed=seed)
    elif operation == "delete":
        report = session.delete(sentence(flag_values.delete, "delete"))
    else:
        first, colon, second = flag_values.move.partition(":")
        if not (colon and first.strip().isdigit() and second.strip().isdigit()):
            raise T2LMError(f"--move={flag_values.move!r}: expected K:J (sentence numbers from 1)")
        report = session.move(sentence(int(first), "move"), sentence(int(second), "move"))
    edited = session.motion
    folder = write_outputs(edited, out, overwrite=flag_values.overwrite, formats=formats,
                           extra={"edits": [*previous, report.describe()]})
    for index, segment in enumerate(edited.segments, start=1):
        print(f"{index}. frames {segment.start:4d}-{segment.end:4d}  {segment.frames} frames  {segment.text}")
    print(report.describe())
    _print_boundaries(edited.boundaries, generator.model.quality_reference)
    print(f"{edited.num_frames} frames ({edited.num_frames / 20:.1f} s at 20 fps) in {folder} "
          f"({time.perf_counter() - started:.1f} s)")


def _print_boundaries(boundaries, reference) -> None:
    from t2lm_jax.motion.quality import describe_boundary

    for entry in boundaries:
        print(describe_boundary(entry, reference))


def _previous_edits(folder: Path) -> list[str]:
    from t2lm_jax.files import read_json

    edits = read_json(folder / "segments.json", "segments file").get("edits", [])
    return [str(edit) for edit in edits] if isinstance(edits, list) else []


def cmd_render(flag_values: flags.FlagValues) -> None:
    """Pictures and files of an existing motion.

    --input=PATH: joints.npy, features.npy, a HumanML3D item (DATA/new_joints/ID.npy, DATA/new_joint_vecs/ID.npy),
    a `t2lm generate` output folder or a .bvh file; writes --formats (default npy,gif,bvh,html; also mp4; bvh
    needs the 22 T2M joints) to --out. --fps: the frame rate of an .npy input (default 20).
    """
    from t2lm_jax.render.formats import DEFAULT_FORMATS, FORMAT_FILES, check_formats, read_motion_input, \
        write_motion_files

    out = check_output_folder(_require(flag_values, "out"), flag_values.overwrite, "--out")  # before any work
    formats = check_formats(flag_values.formats)
    if not (flag_values.fps > 0 and math.isfinite(flag_values.fps)):
        raise T2LMError(f"--fps must be a positive number, got {flag_values.fps}")
    motion = read_motion_input(_require(flag_values, "input"), fps=flag_values.fps)
    if not flag_values["formats"].present and motion.joints.shape[1] != 22:
        formats = tuple(f for f in DEFAULT_FORMATS if f != "bvh")  # BVH is written for the T2M skeleton only
    with staged_folder(out, flag_values.overwrite, what="--out") as staging:
        written = write_motion_files(staging, motion.joints, motion.fps, motion.segments, formats,
                                     features=motion.features, title=None)
    names = [name for f in formats for name in FORMAT_FILES[f] if name in written]
    print(f"{len(motion.joints)} frames ({len(motion.joints) / motion.fps:.1f} s at {motion.fps:g} fps), "
          f"{motion.joints.shape[1]} joints: {', '.join(names)} in {out}")


def _evaluator(flag_values: flags.FlagValues):
    from t2lm_jax.evaluator.pretrained import Evaluator, load_evaluator

    official = [flag_values.evaluator_checkpoint, flag_values.glove, flag_values.evaluator_meta]
    if flag_values.evaluator and any(official):
        raise T2LMError("give either --evaluator or --evaluator_checkpoint/--glove/--evaluator_meta, not both")
    if flag_values.evaluator == "starter":
        from t2lm_jax.evaluator.pretrained import STARTER_EVALUATOR_DIR

        return load_evaluator(STARTER_EVALUATOR_DIR)
    if flag_values.evaluator:
        return load_evaluator(flag_values.evaluator)
    if not all(official):
        raise T2LMError("--evaluator=DIR is required (or all of --evaluator_checkpoint, --glove, --evaluator_meta)")
    return Evaluator.from_official(*official)


def _seeds(flag_values: flags.FlagValues) -> list[int]:
    from t2lm_jax.generate import check_seed

    try:
        seeds = [check_seed(int(seed), "--seeds") for seed in flag_values.seeds]
    except ValueError:
        raise T2LMError(f"--seeds must be comma-separated integers, got {','.join(flag_values.seeds)}") from None
    if not seeds:
        raise T2LMError("--seeds: give at least one seed")
    return seeds


def _sampling(flag_values: flags.FlagValues):
    from t2lm_jax.sampler import SamplingConfig

    return SamplingConfig(method="greedy" if flag_values.greedy else "sample", temperature=flag_values.temperature,
                          top_k=flag_values.top_k, top_p=flag_values.top_p)


def cmd_evaluate_families(flag_values: flags.FlagValues) -> None:
    """--protocol=families: text following of --prompts and/or, with --data, the detectors' calibration."""
    from t2lm_jax.eval import families
    from t2lm_jax.eval.text_following import (check_stream_lengths, load_prompt_streams, text_following,
                                               text_following_markdown, text_following_summary, to_json_text)

    out = check_output_folder(_require(flag_values, "out"), flag_values.overwrite, "--out")
    for name in ("evaluator", "evaluator_checkpoint", "glove", "evaluator_meta"):
        if flag_values[name].present:
            raise T2LMError(f"--{name} does not apply to --protocol=families")
    data, prompts = flag_values.data, flag_values.prompts
    if flag_values["split"].present and not data:
        raise T2LMError("--split applies to the calibration table, which needs --data")
    if not prompts:
        if not data:
            raise T2LMError("--prompts is required (or --data alone for the detectors' calibration table)")
        for name in ("model", "seeds"):
            if flag_values[name].present:
                raise T2LMError(f"--{name} applies to the text-following run, which needs --prompts")
    streams = load_prompt_streams(prompts) if prompts else None
    seeds = _seeds(flag_values)
    sampling = _sampling(flag_values)
    generator = None
    if streams is not None:
        from t2lm_jax.generate import Generator

        generator = Generator.load(flag_values.model, sampling=sampling, method=flag_values.method,
                                   blend_frames=flag_values.blend_frames)
        check_stream_lengths(generator, streams)
    split = flag_values.split if flag_values["split"].present else "test"
    sources = families.split_sources(data, split) if data else set()
    if data and not sources & {"procedural", "composition"}:
        raise T2LMError(f"--split={split}: {data} has no procedural or composed motions in that split")
    calibration = families.calibrate(data, split) if "procedural" in sources else None
    compositions = families.calibrate_compositions(data, split) if "composition" in sources else None
    results, parts = None, []
    if streams is not None:
        results = text_following(generator, streams, seeds=seeds)
        results.update(model=flag_values.model or "bundled demo model", prompts=prompts)
        parts.append(text_following_markdown(
            results, title=f"Text following of {results['model']} on {prompts}"))
    if calibration is not None:
        parts.append(families.calibration_markdown(calibration))
    if compositions is not None:
        parts.append(families.composition_calibration_markdown(compositions))
    with staged_folder(out, flag_values.overwrite, what="--out") as staging:
        payload = {"text_following": results, "calibration": calibration, "compositions": compositions}
        (staging / "results.json").write_text(to_json_text(payload))
        (staging / "results.md").write_text("\n".join(parts))
    if results is not None:
        summary = text_following_summary(results)
        for seed in seeds:
            passed, total = summary["overall"][str(seed)]
            print(f"seed {seed}: {passed}/{total} sentences followed ({100 * passed / total:.0f} %)")
    if calibration is not None:
        rows = calibration["families"]
        recalls = [rows[f]["recall"] for f in rows if rows[f]["motions"]]
        print(f"calibration on {data} ({split}): {calibration['motions']} motions, lowest family recall "
              f"{100 * min(recalls):.1f} %")
    if compositions is not None:
        both = sum(row["both"] for row in compositions["pairs"].values())
        print(f"compositions of {data} ({split}): {compositions['motions']} motions, both parts detected with their "
              f"attributes in {both} ({100 * both / compositions['motions']:.1f} %)")
    print(f"wrote {out / 'results.md'} and {out / 'results.json'}")


def cmd_evaluate(flag_values: flags.FlagValues) -> None:
    """The single-action (Guo et al.), long-term (T2LM) or text-following protocol for a model folder.

    --model=DIR (default the demo model) with an evaluator folder (--evaluator=DIR, from `t2lm train
    --config=evaluator`, or 'starter') or the official one (--evaluator_checkpoint=finest.tar --glove=DIR
    --evaluator_meta=DIR) on --data=DIR --split=test; writes --out=DIR/results.md and results.json.
    --protocol=families --prompts=FILE [--seeds=0,1]: the text-following protocol (t2lm_jax.eval.text_following:
    every prompt stream generated per seed, each sentence judged by the family detectors); with --data=DIR
    also the detectors' calibration on its --split.
    """
    protocols = set(flag_values.protocol)
    if "families" in protocols:
        if protocols != {"families"}:
            raise T2LMError(f"--protocol=families runs alone, got {','.join(flag_values.protocol)}")
        cmd_evaluate_families(flag_values)
        return
    if flag_values["seeds"].present:
        raise T2LMError("--seeds applies to --protocol=families only (the other protocols use --seed)")
    for name, instead in (("method", "--methods"), ("prompts", "--data")):
        if flag_values[name].present:
            raise T2LMError(f"--{name} applies to --protocol=families only (the other protocols use {instead})")
    from t2lm_jax.data.humanml3d import HumanML3DDataset
    from t2lm_jax.decode import LONG_TERM_METHODS
    from t2lm_jax.eval.protocol import long_term_protocol, single_action_protocol, write_report
    from t2lm_jax.generate import Generator, check_seed, check_transition_latents

    out = check_output_folder(_require(flag_values, "out"), flag_values.overwrite, "--out")  # before minutes of work
    check_seed(flag_values.seed)
    if not protocols or protocols - {"single", "long"}:
        raise T2LMError(f"--protocol must list single and/or long, or be families alone, got "
                        f"{','.join(flag_values.protocol)}")
    methods = flag_values.methods
    if set(methods) - set(LONG_TERM_METHODS) or not methods:
        raise T2LMError(f"--methods must list some of {','.join(LONG_TERM_METHODS)}, got {','.join(methods)}")
    for name in ("replications", "streams"):
        if flag_values[name].value < 1:
            raise T2LMError(f"--{name} must be >= 1, got {flag_values[name].value}")
    if flag_values.mm_texts < 0:
        raise T2LMError(f"--mm_texts must be >= 0, got {flag_values.mm_texts}")
    split = flag_values.split if flag_values["split"].present else "test"
    dataset = HumanML3DDataset(_require(flag_values, "data"), split=split, normalize=False)
    evaluator = _evaluator(flag_values)
    generator = Generator.load(flag_values.model, sampling=_sampling(flag_values),
                               blend_frames=flag_values.blend_frames)
    if "long" in protocols and "transition" in methods:
        check_transition_latents(generator.model)  # before the single-action protocol's minutes
    seed = flag_values.seed
    results = {"data": str(dataset.root), "split": split, "model": flag_values.model or "bundled demo model",
               "evaluator": flag_values.evaluator or flag_values.evaluator_checkpoint, "seed": seed}
    if "single" in protocols:
        results["single"] = single_action_protocol(generator, evaluator, dataset,
                                                   replications=flag_values.replications, seed=seed,
                                                   mm_texts=flag_values.mm_texts)
    if "long" in protocols:
        results["long"] = long_term_protocol(generator, evaluator, dataset, num_streams=flag_values.streams,
                                             methods=methods, seed=seed)
    folder = write_report(results, out, title=f"Evaluation of {results['model']} on {dataset.root} ({split})",
                          overwrite=flag_values.overwrite)
    print((folder / "results.md").read_text())


COMMANDS: dict[str, Callable[[flags.FlagValues], None]] = {"prepare": cmd_prepare, "info": cmd_info,
                                                           "train": cmd_train, "export": cmd_export,
                                                           "import": cmd_import, "generate": cmd_generate,
                                                           "edit": cmd_edit, "render": cmd_render,
                                                           "evaluate": cmd_evaluate}
COMMAND_FLAGS: dict[str, tuple[str, ...]] = {
    "prepare": ("out", "overwrite", "source", "seed", "per_family", "per_pair", "families", "transitions", "clips", "mirror", "input", "in",
                "captions"),
    "info": ("data", "split", "min_motion_len", "bvh"),
    "train": ("config", "workdir", "coordinator_address", "num_processes", "process_id"),
    "export": ("workdir", "out", "overwrite"),
    "generate": ("text", "length", "prompts", "out", "overwrite", "model", "seed", "method", "blend_frames",
                 *SAMPLING_FLAGS, "formats"),
    "edit": ("input", "in", "out", "overwrite", "model", "replace", "insert", "delete", "move", "text", "length",
             "seed", "formats"),
    "render": ("input", "out", "overwrite", "formats", "fps"),
    "import": ("t2mgpt_vq", "data", "out", "overwrite"),
    "evaluate": ("data", "split", "out", "overwrite", "model", "evaluator", "evaluator_checkpoint", "glove",
                 "evaluator_meta", "protocol", "seed", "replications", "mm_texts", "streams", "methods",
                 "blend_frames", *SAMPLING_FLAGS, "prompts", "seeds", "method"),
}
HELP_ARGS = ("--help", "-help", "-h")


def command_flags(command: str, argv: Sequence[str] = ()) -> flags.FlagValues:
    """A fresh FlagValues with the flags of `command` at their defaults; `argv` is the command line it will
    parse (train's --config reads its overrides there)."""
    flag_values = flags.FlagValues()
    for name in COMMAND_FLAGS[command]:
        if name == "config":
            define_config_flag(flag_values, argv)
        else:
            FLAG_DEFINITIONS[name](flag_values=flag_values)
    return flag_values


def usage() -> str:
    """`t2lm --help`: the commands, one line each."""
    lines = ["usage: t2lm COMMAND --flag=value ...", "",
             "Long-term 3-D human motion from a stream of sentences (T2LM, JAX/Flax).", "", "commands:"]
    width = max(map(len, COMMANDS))
    for name, command in COMMANDS.items():
        summary = (inspect.getdoc(command) or "").split("\n", 1)[0]
        lines.append(f"  {name:<{width}}  {summary}")
    lines += ["", "t2lm COMMAND --help lists the flags of a command; t2lm --version prints the version."]
    return "\n".join(lines) + "\n"


def command_help(command: str) -> str:
    """`t2lm CMD --help`: what the command does, then its flags with their help texts and defaults."""
    lines = [f"usage: t2lm {command} --flag=value ...", "", inspect.getdoc(COMMANDS[command]) or "", "", "flags:"]
    flag_values = command_flags(command)
    for name in COMMAND_FLAGS[command]:
        flag = flag_values[name]
        lines.append(flags.text_wrap(f"--{'[no]' if flag.boolean else ''}{name}: {flag.help}", indent="    ",
                                     firstline_indent="  "))
        if flag.default is not None:
            lines.append(flags.text_wrap(f"(default: {flag.default_as_str})", indent="    "))
    return "\n".join(lines) + "\n"


def version() -> str:
    import t2lm_jax

    return t2lm_jax.__version__


def _not_a_flag_of(command: str, name: str) -> str:
    """The message for a flag `command` does not take: whose flag it is, or that it is nobody's."""
    if name.startswith("config.") and "config" in COMMAND_FLAGS[command]:
        return f"--{name}: give --config=FILE:ARG before its overrides"
    for candidate in (name.split(".", 1)[0], name[2:] if name.startswith("no") else None):  # --noFLAG: a bool
        owners = [other for other, names in COMMAND_FLAGS.items() if candidate in names]
        if owners and command not in owners:
            return f"--{name} is a flag of {', '.join(owners)}, not of {command} (t2lm {command} --help)"
    return f"unknown flag --{name} for {command} (t2lm {command} --help lists its flags)"


def main(argv: Optional[Sequence[str]] = None, compilation_cache: bool = False) -> int:
    """Parses the command's flags, runs it; returns the exit code (2 for user errors). `compilation_cache`: turn
    on JAX's persistent compilation cache before the command runs (`t2lm_jax.compilation_cache`)."""
    args = list(sys.argv if argv is None else argv)[1:]
    commands = ", ".join(COMMANDS)
    if not args:
        print(usage(), end="", file=sys.stderr)
        return 2
    if args[0] in HELP_ARGS:
        print(usage(), end="")
        return 0
    if args[0] == "--version":
        print(f"t2lm_jax {version()}")
        return 0
    command = args[0]
    if command not in COMMANDS:
        where = " before the flags" if command.startswith("-") else ""
        print(f"t2lm: error: expected one command ({commands}){where}, got {command}", file=sys.stderr)
        return 2
    flag_args = args[1:args.index("--")] if "--" in args else args[1:]
    if any(arg in HELP_ARGS for arg in flag_args):
        print(command_help(command), end="")
        return 0
    prefix = f"t2lm {command}: error:"
    command_argv = [f"t2lm {command}", *args[1:]]
    flag_values = command_flags(command, command_argv)
    try:
        rest = flag_values(command_argv)
    except flags.UnrecognizedFlagError as error:
        print(f"{prefix} {_not_a_flag_of(command, error.flagname)}", file=sys.stderr)
        return 2
    except (KeyError, AttributeError) as error:  # ml_collections: an override names no config field
        overrides = [arg.split("=", 1)[0] for arg in command_argv if arg.startswith("--config.")]
        print(f"{prefix} {' '.join(overrides) or 'a --config override'}: no such config field ({error})",
              file=sys.stderr)
        return 2
    except Exception as error:  # flag parsing is user input (absl and ml_collections config errors)
        print(f"{prefix} {_one_line(error)}", file=sys.stderr)
        return 2
    if len(rest) > 1:
        print(f"{prefix} unexpected argument {' '.join(rest[1:])} (flags are --name=value)", file=sys.stderr)
        return 2
    if compilation_cache:
        from t2lm_jax.compilation_cache import enable_compilation_cache

        enable_compilation_cache()
    try:
        COMMANDS[command](flag_values)
    except T2LMError as error:
        print(f"{prefix} {error}", file=sys.stderr)
        return 2
    except NonFiniteError as error:
        print(f"{prefix} {error}", file=sys.stderr)
        return error.exit_code
    except TrainingStopped as stop:
        print(f"t2lm {command}: {stop}", file=sys.stderr)
        return stop.exit_code
    return 0


def run() -> None:
    """Console-script entry point (also ``python3 -m t2lm_jax.cli``): `main` with JAX's persistent compilation
    cache on (`t2lm_jax.compilation_cache`)."""
    sys.exit(main(compilation_cache=True))


if __name__ == "__main__":
    run()
