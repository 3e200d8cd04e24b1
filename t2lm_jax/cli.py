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

if __name__ == "__main__":  # python3 -m t2lm_jax.cli: a stop signal during the imports below ends quietly
    from t2lm_jax.interrupts import exit_on_stop_signals

    exit_on_stop_signals()

import inspect
import math
import sys
from pathlib import Path
from typing import Callable, Optional, Sequence

from absl import flags

from t2lm_jax.cli_flags import (COMMAND_FLAGS, HELP_ARGS, check_config_overrides, command_flags, config_field_error,
                                not_a_flag_of, parse_error, repeated_flag, sampling_config, times)
from t2lm_jax.errors import NonFiniteError, T2LMError, TrainingStopped
from t2lm_jax.files import check_output_folder, staged_folder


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
    """Print what a dataset folder, a BVH file or a generated motion holds.

    --model=DIR (no flag: the bundled demo model) [--json]: what a model knows — its families with their
    attributes and an example caption each, its captions, trained lengths and sampling defaults; --data=DIR
    [--split=train]: the summary of a HumanML3D-layout folder; --bvh=FILE: how a BVH file maps onto the T2M
    skeleton (its units, frames, and which source joint each T2M joint comes from); --input=DIR: the sentences
    of a `t2lm generate` or `t2lm edit` output folder, numbered from 1 as `t2lm edit` counts them, with their
    frames, how the model understood each, and the method, seed, sampling and model that made it.
    """
    given = [name for name in ("model", "data", "bvh", "input") if flag_values[name].present]
    if len(given) > 1:
        raise T2LMError(f"give one of --model, --data, --bvh, --input, not "
                        f"{' and '.join('--' + name for name in given)}")
    if flag_values.json and given and given[0] != "model":
        raise T2LMError(f"--json applies to --model only (got --{given[0]})")
    if not given or given[0] == "model":
        _model_info(flag_values.model, flag_values.json)
        return
    if given[0] != "data":
        for name in ("split", "min_motion_len"):
            if flag_values[name].present:
                raise T2LMError(f"--{name} applies to --data only (got --{given[0]})")
    if given[0] == "bvh":
        _bvh_info(_require(flag_values, "bvh"))
        return
    if given[0] == "input":
        _motion_info(Path(_require(flag_values, "input")))
        return
    from t2lm_jax.data.humanml3d import HumanML3DDataset

    split = "train" if flag_values.split is None else flag_values.split
    dataset = HumanML3DDataset(_require(flag_values, "data"), split=split,
                               min_motion_len=flag_values.min_motion_len)
    for key, value in dataset.summary().items():
        print(f"{key:>16}: {value:.4f}" if isinstance(value, float) else f"{key:>16}: {value}")


def _model_info(folder: str | None, as_json: bool) -> None:
    """`t2lm info --model=DIR`: what the model knows (`t2lm_jax.models.describe`)."""
    import json

    from t2lm_jax.generate import load_demo_model
    from t2lm_jax.models.bundle import load_model
    from t2lm_jax.models.describe import describe_model, description_lines

    if folder is not None and not folder.strip():
        raise T2LMError("--model is empty: give a model folder (or leave --model out for the bundled demo model)")
    description = describe_model(load_demo_model() if folder is None else load_model(folder))
    if as_json:
        print(json.dumps(description, indent=2, ensure_ascii=False))
        return
    for line in description_lines(description):
        print(line)


def _print_understanding(segments, where: Sequence[str] | None = None) -> None:
    """One line per sentence the model flagged as outside what it learned (`Understanding.flag_line`)."""
    for number, segment in enumerate(segments, start=1):
        understanding = segment.understanding
        name = where[number - 1] if where is not None else f"sentence {number}"
        line = understanding.flag_line(name, segment.text) if understanding is not None else None
        if line:
            print(line)


def _motion_info(folder: Path) -> None:
    """`t2lm info --input=DIR`: the sentences of a generate / edit folder and how it was made."""
    import json

    from t2lm_jax.files import read_json
    from t2lm_jax.generate import DEMO_MODEL_DIR
    from t2lm_jax.models.bundle import model_fingerprint

    if not folder.is_dir():
        raise T2LMError(f"--input={folder}: {'is a file' if folder.exists() else 'does not exist'}; give a "
                        f"`t2lm generate` output folder")
    path = folder / "segments.json"
    if not path.is_file():
        raise T2LMError(f"--input={folder}: no segments.json (a folder written by `t2lm generate`?)")
    summary = read_json(path, "segments file")
    try:  # what is printed must be text a console takes: JSON's \u escapes can write lone surrogates
        json.dumps(summary, ensure_ascii=False).encode("utf-8")
    except UnicodeEncodeError as error:
        raise T2LMError(f"{path}: not valid Unicode ({error.reason})") from None
    try:
        segments = [(str(s["text"]), int(s["start"]), int(s["end"]), int(s["requested_frames"]), int(s["frames"]))
                    for s in summary["segments"]]
        method, seed, frames = str(summary["method"]), int(summary["seed"]), int(summary["frames"])
        fps = float(summary.get("fps", 20))
        sampling = dict(summary.get("sampling") or {})
        fingerprint = str(summary.get("model_fingerprint", ""))
    except (KeyError, TypeError, ValueError, AttributeError, OverflowError) as error:
        raise T2LMError(f"{path}: not a generate summary ({type(error).__name__}: {error})") from None
    if not fps > 0:
        raise T2LMError(f"{path}: fps must be positive, got {fps:g}")
    if not fingerprint:
        model = "model unknown (no fingerprint recorded)"
    elif DEMO_MODEL_DIR.is_dir() and model_fingerprint(DEMO_MODEL_DIR) == fingerprint:
        model = f"the bundled demo model (fingerprint {fingerprint[:12]}...)"
    else:
        model = f"model fingerprint {fingerprint[:12]}... (not the bundled demo model)"
    blend = f" ({summary['blend_frames']}-frame cross-fades)" if "blend_frames" in summary else ""
    how = "greedy" if sampling.get("method") == "greedy" else ", ".join(
        f"{key} {sampling[key]}" for key in ("temperature", "top_k", "top_p") if key in sampling) or "unknown"
    print(f"{folder}: {len(segments)} sentence{'s' if len(segments) != 1 else ''}, {frames} frames "
          f"({frames / fps:.1f} s at {fps:g} fps), method {method}{blend}, seed {seed}, sampling {how}, {model}")
    _print_segments(segments, method, blend_frames=summary.get("blend_frames"))
    from t2lm_jax.models.caption_index import Understanding

    for number, entry in enumerate(summary["segments"], start=1):
        understanding = Understanding.from_json(entry, f"{path}: sentence {number}") if isinstance(entry, dict) \
            else None
        if understanding is not None and understanding.nearest:
            verdict = {True: "known", False: "outside what this model learned", None: "no verdict"}[understanding.known]
            family = understanding.family or "no family"
            print(f"   sentence {number} understood as {family} ({verdict}); nearest: "
                  + ", ".join(neighbour.describe() for neighbour in understanding.nearest))
    edits = summary.get("edits")
    if isinstance(edits, list) and edits:
        print(f"edits ({len(edits)}):")
        for edit in edits:
            print(f"  {edit}")


def _print_segments(segments, method: str, frames_per_code: int | None = None,
                    blend_frames: int | None = None) -> None:
    """One line per sentence (text, start, end, requested, generated), numbered from 1: its frames [start, end)
    of the motion and how many, then what was asked when rounding changed it (to a multiple of
    `frames_per_code`) and, for a blend, how many were generated (neighbours share each cross-fade, split at
    its middle)."""
    for number, (text, start, end, requested, generated) in enumerate(segments, start=1):
        notes = []
        if requested != generated:
            step = f"a multiple of {frames_per_code}" if frames_per_code else "whole code steps"
            notes.append(f"asked {requested}, rounded to {step}")
        if method == "blend" and generated != end - start:
            fade = f"the {blend_frames}-frame cross-fades" if blend_frames else "the cross-fades"
            notes.append(f"{generated} generated, sharing {fade} with its neighbours")
        note = f" ({'; '.join(notes)})" if notes else ""
        print(f"{number}. frames {start:4d}-{end:4d}  {end - start} frames{note}  {text}")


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
    check_config_overrides(flag_values)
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


def _prompts(flag_values: flags.FlagValues) -> tuple[list, list[str]]:
    """The sentences of --text/--length or --prompts, and how a message names each ("sentence N", or
    "PATH:LINE" for a prompts file)."""
    from t2lm_jax.generate import Prompt, read_prompts_file

    texts, lengths = flag_values.text, flag_values.length
    if flag_values.prompts:
        if texts or lengths:
            raise T2LMError("give either --prompts or --text/--length, not both")
        located = read_prompts_file(flag_values.prompts)
        return [prompt for _, prompt in located], [where for where, _ in located]
    if flag_values["prompts"].present:
        raise T2LMError("--prompts is empty: give a prompts file (or --text/--length)")
    if not texts:
        raise T2LMError("give the sentences: --text=... --length=FRAMES (repeated, in order) or --prompts=FILE")
    if len(texts) != len(lengths):
        raise T2LMError(f"--text was given {times(len(texts))} but --length {times(len(lengths))}; "
                        f"every sentence needs its length")
    return [Prompt(text, frames) for text, frames in zip(texts, lengths)], [
        f"sentence {number}" for number in range(1, len(texts) + 1)]


def cmd_generate(flag_values: flags.FlagValues) -> None:
    """One continuous motion from sentences and lengths.

    --text=... --length=FRAMES, repeated, or --prompts=FILE; writes segments.json, codes.npz and --formats
    (default npy,gif,bvh,html: joints.npy, features.npy, motion.gif, motion.bvh, motion.html; also mp4) to
    --out. --model=DIR: a model folder, default the bundled demo model. Sentences are numbered from 1 in what
    it prints, as `t2lm edit` and `t2lm info --input` number them.
    """
    import time

    from t2lm_jax.generate import Generator, check_seed, write_outputs
    from t2lm_jax.render.formats import FORMAT_FILES, check_formats

    out = check_output_folder(_require(flag_values, "out"), flag_values.overwrite, "--out")  # before any work
    check_seed(flag_values.seed)
    formats = check_formats(flag_values.formats)
    _check_blend_frames(flag_values, flag_values.method == "blend", "--method=blend")
    prompts, where = _prompts(flag_values)
    sampling = _sampling(flag_values)
    started = time.perf_counter()
    generator = Generator.load(flag_values.model, sampling=sampling, method=flag_values.method,
                               blend_frames=flag_values.blend_frames)
    generator.frames(prompts, where, "--blend_frames")  # lengths and cross-fades, before any sampling
    if flag_values.strict:
        generator.check_known(prompts, where, "--strict")
    motion = generator.generate(prompts, seed=flag_values.seed)
    generated = time.perf_counter()
    folder = write_outputs(motion, out, overwrite=flag_values.overwrite, formats=formats, what="--out")
    _print_segments([(s.text, s.start, s.end, s.requested_frames, s.frames) for s in motion.segments],
                    motion.method, generator.model.frames_per_code, motion.blend_frames)
    _print_understanding(motion.segments, where)
    _print_boundaries(motion.boundaries, generator.model.quality_reference)
    files = ", ".join(["segments.json", "codes.npz"] + [name for f in formats for name in FORMAT_FILES[f]])
    blend = f" ({motion.blend_frames}-frame cross-fades)" if motion.blend_frames is not None else ""
    print(f"{motion.num_frames} frames ({motion.num_frames / 20:.1f} s at 20 fps), method {motion.method}{blend}, "
          f"seed {motion.seed}: {files} in {folder} (model + sampling + decoding {generated - started:.1f} s, "
          f"writing {time.perf_counter() - generated:.1f} s)")


def _check_blend_frames(flag_values: flags.FlagValues, applies: bool, where: str) -> None:
    """--blend_frames: refused when the blend method is not used (it would change nothing), >= 0."""
    if not flag_values["blend_frames"].present:
        return
    if not applies:
        raise T2LMError(f"--blend_frames applies to {where} only (got --blend_frames={flag_values.blend_frames})")
    if flag_values.blend_frames < 0:
        raise T2LMError(f"--blend_frames must be >= 0 frames, got {flag_values.blend_frames}")


def cmd_edit(flag_values: flags.FlagValues) -> None:
    """Change one sentence of a generated motion and keep the rest.

    --input=DIR (or --in=DIR): a `t2lm generate` (or `t2lm edit`) folder made by --method=concat, the default
    (folders of the independent, blend and transition methods cannot be edited: their frames are not one
    decode of their codes); one of --replace=K [--text=... --length=N], --insert=K --text=... --length=N,
    --delete=K, --move=K:J (sentences numbered from 1, as generate and `t2lm info --input=DIR` print them);
    writes the edited motion to --out (--out=DIR --overwrite may be --input itself). Only the edited sentence is
    sampled (--seed, default derived from the motion's seed) and only the frames whose decoder receptive field
    reaches a changed code are decoded again; every other frame is copied. --model: the model that made the
    motion (default the bundled demo model; checked against segments.json's fingerprint).
    """
    import re
    import time

    from t2lm_jax.edit import edit_folder
    from t2lm_jax.generate import check_seed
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
    move = None
    if operation == "move":
        move = re.fullmatch(r"\s*([0-9]+)\s*:\s*([0-9]+)\s*", flag_values.move)
        if move is None:
            raise T2LMError(f"--move={flag_values.move!r}: expected K:J (sentence numbers from 1)")
    seed = None if flag_values.seed is None else check_seed(flag_values.seed)
    positions = [int(move.group(1)), int(move.group(2))] if move else [flag_values[operation].value]
    started = time.perf_counter()
    done = edit_folder(source, out, operation, positions, texts[0] if texts else None,
                       lengths[0] if lengths else None, seed, model_dir=flag_values.model, formats=formats,
                       overwrite=flag_values.overwrite, strict=flag_values.strict,
                       where=f"--{operation}={flag_values[operation].value}")
    edited, report, folder, generator = done.motion, done.report, done.folder, done.generator
    _print_segments([(s.text, s.start, s.end, s.requested_frames, s.frames) for s in edited.segments], "concat",
                    generator.model.frames_per_code)
    print(report.describe())
    _print_understanding(edited.segments)
    _print_boundaries(edited.boundaries, generator.model.quality_reference)
    print(f"{edited.num_frames} frames ({edited.num_frames / 20:.1f} s at 20 fps) in {folder} "
          f"({time.perf_counter() - started:.1f} s)")


def _print_boundaries(boundaries, reference) -> None:
    from t2lm_jax.motion.quality import describe_boundary

    for entry in boundaries:
        print(describe_boundary(entry, reference))


def cmd_render(flag_values: flags.FlagValues) -> None:
    """Pictures and files of an existing motion.

    --input=PATH: joints.npy, features.npy, a HumanML3D item (DATA/new_joints/ID.npy, DATA/new_joint_vecs/ID.npy),
    a `t2lm generate` output folder or a .bvh file; writes --formats (default npy,gif,bvh,html; also mp4; bvh
    needs the 22 T2M joints) to --out. npy writes joints.npy, and features.npy for an input that has features
    (not a joints.npy or a .bvh). --fps: the frame rate of an .npy input (default 20).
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
                                     features=motion.features, title=None, notes=motion.notes)
    names = [name for f in formats for name in FORMAT_FILES[f] if name in written]
    note = (" (no features.npy: the input has no HumanML3D features; `t2lm prepare --source=bvh` computes a "
            "BVH's)" if "npy" in formats and "features.npy" not in written else "")
    print(f"{len(motion.joints)} frames ({len(motion.joints) / motion.fps:.1f} s at {motion.fps:g} fps), "
          f"{motion.joints.shape[1]} joints: {', '.join(names)} in {out}{note}")


def cmd_serve(flag_values: flags.FlagValues) -> None:
    """Serve the model over HTTP: generate, edit and fetch motions from a browser or a script.

    A JSON API on --host:--port (default 127.0.0.1:8000; its documentation at /docs): POST /api/generate,
    POST /api/motions/ID/edit, GET /api/motions/ID/FILE, GET /api/health, GET /api/model; the same motions
    and files as `t2lm generate` and `t2lm edit`. Caps: --max_sentences sentences (default 64) and --max_frames
    frames (default 6000) per request, texts of at most 500 characters, --max_motions motions kept (default 64;
    the oldest is removed) in --store (default a temporary folder, removed at exit). A --host other than a
    loopback address makes the server reachable from the network, without authentication. Ctrl-C or SIGTERM
    stops it. Needs the serve extra: pip install -e ".[serve]".
    """
    from t2lm_jax.serve import SERVE_EXTRA_HINT, is_loopback, listening_socket, missing_serve_extra, serve

    missing = missing_serve_extra()
    if missing:
        raise T2LMError(f"the server needs the serve extra ({missing} is not installed): {SERVE_EXTRA_HINT}")
    host = (flag_values.host or "").strip()
    if not host:
        raise T2LMError("--host is empty: give the address to listen on (default 127.0.0.1)")
    if not 1 <= flag_values.port <= 65535:
        raise T2LMError(f"--port must be in 1..65535, got {flag_values.port}")
    for name in ("max_motions", "max_frames", "max_sentences"):
        if flag_values[name].value < 1:
            raise T2LMError(f"--{name} must be >= 1, got {flag_values[name].value}")
    for name in ("model", "store"):
        if flag_values[name].value is not None and not flag_values[name].value.strip():
            raise T2LMError(f"--{name} is empty: give a folder (or leave --{name} out for the default)")
    from t2lm_jax.serve.app import create_app

    sock = listening_socket(host, flag_values.port)  # a taken port is refused before the model loads
    try:
        app = create_app(flag_values.model, store=flag_values.store, max_motions=flag_values.max_motions,
                         max_frames=flag_values.max_frames, max_sentences=flag_values.max_sentences)
    except BaseException:
        sock.close()
        raise

    def ready(url: str) -> None:
        print(f"t2lm serve: {url} (the API under {url}/api, its documentation at {url}/docs; Ctrl-C stops it)",
              flush=True)
        if not is_loopback(host):
            print(f"t2lm serve: warning: --host={host} is not a loopback address: the server is reachable from the "
                  f"network, without authentication", file=sys.stderr, flush=True)

    serve(app, host, flag_values.port, on_ready=ready, on_stop=lambda line: print(f"t2lm serve: {line}", flush=True),
          sock=sock)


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
    return sampling_config(flag_values.temperature, flag_values.top_k, flag_values.top_p, flag_values.greedy)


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
    _check_blend_frames(flag_values, flag_values.method == "blend", "--method=blend")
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
    _check_blend_frames(flag_values, "long" in protocols and "blend" in methods, "--protocol=long with blend in --methods")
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
                                                           "evaluate": cmd_evaluate, "serve": cmd_serve}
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


def main(argv: Optional[Sequence[str]] = None, compilation_cache: bool = False) -> int:
    """Parses the command's flags, runs it; returns the exit code (2 for user errors; 130 / 143 after Ctrl-C /
    SIGTERM, `t2lm_jax.interrupts`: one line, nothing half written). `compilation_cache`: turn on JAX's
    persistent compilation cache and the program store before the command runs (`t2lm_jax.compilation_cache`,
    `t2lm_jax.programs`)."""
    from t2lm_jax.interrupts import StopSignals

    args = list(sys.argv if argv is None else argv)[1:]
    name = f"t2lm {args[0]}" if args and args[0] in COMMANDS else "t2lm"
    code = 0
    with StopSignals(name) as stops:
        code = _parse_and_run(args, compilation_cache)
    return stops.exit_code or code


def _parse_and_run(args: list[str], compilation_cache: bool) -> int:
    from t2lm_jax.interrupts import nothing_to_lose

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
        print(f"{prefix} {not_a_flag_of(command, error.flagname)}", file=sys.stderr)
        return 2
    except (KeyError, AttributeError) as error:  # ml_collections: an override names no config field
        print(f"{prefix} {config_field_error(flag_args, error)}", file=sys.stderr)
        return 2
    except Exception as error:  # flag parsing is user input (absl and ml_collections config errors)
        print(f"{prefix} {parse_error(flag_args, error)}", file=sys.stderr)
        return 2
    repeated = repeated_flag(command, flag_values, flag_args)
    if repeated:
        print(f"{prefix} {repeated}", file=sys.stderr)
        return 2
    if len(rest) > 1:
        print(f"{prefix} unexpected argument {' '.join(rest[1:])} (flags are --name=value)", file=sys.stderr)
        return 2
    with nothing_to_lose():  # an exception inside jaxlib's initialisation would abort the interpreter
        import jax  # noqa: F401

        if compilation_cache:
            from t2lm_jax.compilation_cache import enable_compilation_cache
            from t2lm_jax.programs import enable_program_store

            enable_compilation_cache()
            enable_program_store()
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
    cache on (`t2lm_jax.compilation_cache`); the process ends through `t2lm_jax.interrupts.exit_process`."""
    import os

    from t2lm_jax.interrupts import exit_process

    try:
        code = main(compilation_cache=True)
    except BrokenPipeError:  # the reader of stdout left (`t2lm info | head`): stop quietly, as a pipe's writer does
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        code = 128 + 13  # what a process ended by SIGPIPE reports
    exit_process(code)


if __name__ == "__main__":
    run()
