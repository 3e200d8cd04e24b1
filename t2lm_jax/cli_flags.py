"""The flags of `t2lm`'s commands: each flag defined once (`FLAG_DEFINITIONS`), the ones each command takes
(`COMMAND_FLAGS`), the help a command gives a shared flag its own way (`COMMAND_FLAG_HELP`), a fresh absl
FlagValues per command line (`command_flags`), and the one-line messages for what parsing refuses: a flag of
another command or of none (with the closest spelling), a single-value flag given twice, a `--config.FIELD`
override that names no field or has a value of the wrong kind.

`t2lm_jax.cli` runs the commands; this module knows no command's work.
"""

from __future__ import annotations

import difflib
import math
from functools import partial
from typing import Callable, Sequence

from absl import flags
from ml_collections import config_flags

from t2lm_jax.errors import T2LMError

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
    "seed": partial(flags.DEFINE_integer, "seed", 0, "Random seed."),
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
    "split": partial(flags.DEFINE_string, "split", None, "Split name (a SPLIT.txt of --data)."),
    "min_motion_len": partial(flags.DEFINE_integer, "min_motion_len", None, "Shortest motion the reader keeps; "
                              "default 40 for 22 joints."),
    "workdir": partial(flags.DEFINE_string, "workdir", None, "Checkpoints, config and logs of a training run."),
    "coordinator_address": partial(flags.DEFINE_string, "coordinator_address", None, "Multi-process training: "
                                   "HOST:PORT of process 0, which every process connects to."),
    "num_processes": partial(flags.DEFINE_integer, "num_processes", None, "Multi-process training: how many "
                             "processes take part."),
    "process_id": partial(flags.DEFINE_integer, "process_id", None, "Multi-process training: this process's "
                          "index, 0..num_processes-1 (0 writes the logs)."),
    "text": partial(flags.DEFINE_multi_string, "text", [], "A sentence of the stream, in order (repeat --text "
                    "and --length once per sentence)."),
    "length": partial(flags.DEFINE_multi_integer, "length", [], "Frames (20 fps) of each --text, in the same "
                      "order, within the model's trained range (36..188 for the bundled model), rounded to a "
                      "multiple of 4."),
    "prompts": partial(flags.DEFINE_string, "prompts", None, "A file of sentences instead of --text/--length: "
                       "one 'text#frames' per line (UTF-8; the last '#' separates the frames, an integer, so a "
                       "text cannot contain '#'; blank lines and lines starting with '#' are skipped, but '#60' "
                       "alone is a sentence without a text and refused), or a .json list of {\"text\": ..., "
                       "\"frames\": N}. Errors name the file and line."),
    "model": partial(flags.DEFINE_string, "model", None, "Model folder (`t2lm export` writes one); default: the "
                     "bundled demo model."),
    "method": partial(flags.DEFINE_enum, "method", "concat", ["concat", "independent", "blend", "transition"],
                      "How the sentences' codes become one motion: concat (T2LM: all codes decoded at once; the "
                      "only method `t2lm edit` can edit), independent (each sentence decoded alone), blend "
                      "(independent with --blend_frames cross-fades), transition (the VQ-VAE's learned "
                      "transition latents between sentences)."),
    "blend_frames": partial(flags.DEFINE_integer, "blend_frames", 8, "--method=blend only: frames of the "
                            "cross-fade at each junction between two sentences (the motion gets that many frames "
                            "shorter per junction; recorded in segments.json); refused with another method."),
    "temperature": partial(flags.DEFINE_float, "temperature", 1.0, "Sampling temperature."),
    "top_k": partial(flags.DEFINE_integer, "top_k", 0, "Keep the k most likely codes per step (0: all)."),
    "top_p": partial(flags.DEFINE_float, "top_p", 1.0, "Nucleus sampling mass (1: off)."),
    "greedy": partial(flags.DEFINE_bool, "greedy", False, "Take the most likely code at every step."),
    "strict": partial(flags.DEFINE_bool, "strict", False, "Refuse (exit 2, nothing written) a sentence that is "
                      "outside what the model learned (the 'understood as' verdict of its caption index)."),
    "json": partial(flags.DEFINE_bool, "json", False, "Print the description as one JSON object (for tools)."),
    "formats": partial(flags.DEFINE_list, "formats", "npy,gif,bvh,html", "Files to write: npy (joints.npy, "
                       "features.npy), gif, mp4, bvh (T2M skeleton, metres), html (self-contained viewer); "
                       "segments.json and codes.npz (what `t2lm edit` reads) are always written."),
    "in": partial(flags.DEFINE_alias, "in", "input"),
    "input": partial(flags.DEFINE_string, "input", None, "The input (each command says what it reads)."),
    "fps": partial(flags.DEFINE_float, "fps", 20.0, "Frame rate of an .npy --input."),
    "replace": partial(flags.DEFINE_integer, "replace", None, "Sentence K (from 1) re-sampled with --text "
                       "and --length (each defaulting to its own)."),
    "insert": partial(flags.DEFINE_integer, "insert", None, "A new sentence (--text, --length) placed at "
                      "position K (from 1; one past the last appends)."),
    "delete": partial(flags.DEFINE_integer, "delete", None, "Sentence K (from 1) removed."),
    "move": partial(flags.DEFINE_string, "move", None, "K:J moves sentence K to position J (from 1)."),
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
    "host": partial(flags.DEFINE_string, "host", "127.0.0.1", "serve: the address to listen on; anything but a "
                    "loopback address (127.0.0.1, ::1, localhost) makes the server reachable from the network, "
                    "without authentication."),
    "port": partial(flags.DEFINE_integer, "port", 8000, "serve: the TCP port to listen on (1..65535)."),
    "max_motions": partial(flags.DEFINE_integer, "max_motions", 64, "serve: motions kept in the store; the "
                           "oldest is removed (its id then answers 404) when a new one would exceed it."),
    "max_frames": partial(flags.DEFINE_integer, "max_frames", 6000, "serve: frames (20 fps, all sentences "
                          "together) one request may generate; a longer request is refused."),
    "max_sentences": partial(flags.DEFINE_integer, "max_sentences", 64, "serve: sentences one request may "
                             "hold; more are refused."),
    "store": partial(flags.DEFINE_string, "store", None, "serve: the folder the motions are written to, one "
                     "folder per motion id (kept at exit; motions of an earlier run are served again); default: a "
                     "fresh temporary folder, removed at exit."),
}
SAMPLING_FLAGS = ("temperature", "top_k", "top_p", "greedy")

# A shared flag's help (and default) where one command reads it its own way: (command, flag) -> text.
COMMAND_FLAG_HELP: dict[tuple[str, str], str] = {
    ("prepare", "seed"): "Seed of the starter corpus (its motions, phrasings and splits).",
    ("prepare", "input"): "--source=bvh: the folder of .bvh files to read.",
    ("generate", "seed"): "Seed of the code sampler: the same sentences, model, sampling flags and seed give "
                          "the same motion.",
    ("evaluate", "seed"): "Seed of the code sampler and of the protocols' draws (--seeds for "
                          "--protocol=families).",
    ("evaluate", "prompts"): "--protocol=families: a JSON file of prompt streams with expectations (see "
                             "experiments/text_following/heldout.json).",
    ("evaluate", "method"): "--protocol=families: how each stream's codes become one motion (concat, "
                            "independent, blend, transition); the other protocols compare --methods.",
    ("evaluate", "blend_frames"): "Frames of the blend method's cross-fades (with blend in --methods, or "
                                  "--method=blend for --protocol=families); refused otherwise.",
    ("edit", "input"): "The motion to edit: a `t2lm generate` (or `t2lm edit`) output folder made by "
                       "--method=concat, the default (segments.json, codes.npz and, when written, features.npy); "
                       "folders of the independent, blend and transition methods cannot be edited.",
    ("edit", "out"): "Output folder for the edited motion (a non-empty one needs --overwrite; --out equal to "
                     "--input with --overwrite edits in place).",
    ("edit", "text"): "--replace / --insert: the new sentence's text (--replace: default the sentence's own); "
                      "at most once.",
    ("edit", "length"): "--replace / --insert: the new sentence's frames (20 fps, within the model's trained "
                        "range, 36..188 for the bundled model; --replace: default the sentence's own); at most "
                        "once.",
    ("edit", "seed"): "Seed of the edited sentence's sampling; default: derived from the motion's (seed + "
                      "1,000,003 x the edit's number, counting the edits segments.json records, mod 2**63), so "
                      "the same edit of the same folder gives the same motion.",
    ("edit", "model"): "The model folder that made the motion (checked against segments.json's fingerprint); "
                       "default: the bundled demo model.",
    ("render", "input"): "The motion to render: joints.npy [T, 22|21, 3], features.npy [T, 263|251], "
                         "DATA/new_joints/ID.npy or DATA/new_joint_vecs/ID.npy (captioned by DATA/texts/ID.txt), a "
                         "`t2lm generate` output folder, or a .bvh file.",
    ("render", "formats"): "Files to write: npy, gif, mp4, bvh (T2M skeleton, metres), html (self-contained "
                           "viewer). npy writes joints.npy, and features.npy when the input has features "
                           "(features.npy, DATA/new_joint_vecs/ID.npy, a generate folder): joints.npy and .bvh "
                           "inputs have none (`t2lm prepare --source=bvh` computes a BVH's HumanML3D features). "
                           "Default: npy,gif,bvh,html (without bvh for a 21-joint input).",
    ("info", "split"): "The split of --data to summarise (a SPLIT.txt of the folder); default train.",
    ("evaluate", "split"): "The split of --data to evaluate on (a SPLIT.txt of the folder); default test.",
    ("info", "input"): "A `t2lm generate` (or `t2lm edit`) output folder: print its sentences, numbered from 1, "
                       "with their frames, how the model understood each, and the method, seed, sampling and model "
                       "that made it.",
    ("serve", "model"): "The model folder to serve (loaded once, kept in memory); default: the bundled demo "
                        "model.",
    ("info", "model"): "A model folder: print what it knows (its families with their attributes and an example "
                       "caption each, its captions, trained lengths, sampling defaults). `t2lm info` with no flag "
                       "describes the bundled demo model.",
}
COMMAND_FLAG_DEFAULTS: dict[tuple[str, str], object] = {("edit", "seed"): None}  # None: derived (see help)


COMMAND_FLAGS: dict[str, tuple[str, ...]] = {
    "prepare": ("out", "overwrite", "source", "seed", "per_family", "per_pair", "families", "transitions", "clips", "mirror", "input", "in",
                "captions"),
    "info": ("data", "split", "min_motion_len", "bvh", "input", "model", "json"),
    "train": ("config", "workdir", "coordinator_address", "num_processes", "process_id"),
    "export": ("workdir", "out", "overwrite"),
    "generate": ("text", "length", "prompts", "out", "overwrite", "model", "seed", "method", "blend_frames",
                 *SAMPLING_FLAGS, "formats", "strict"),
    "edit": ("input", "in", "out", "overwrite", "model", "replace", "insert", "delete", "move", "text", "length",
             "seed", "formats", "strict"),
    "render": ("input", "out", "overwrite", "formats", "fps"),
    "serve": ("model", "host", "port", "max_motions", "max_frames", "max_sentences", "store"),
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
        if (command, name) in COMMAND_FLAG_HELP:
            flag_values[name].help = COMMAND_FLAG_HELP[command, name]
        if (command, name) in COMMAND_FLAG_DEFAULTS:
            flag_values.set_default(name, COMMAND_FLAG_DEFAULTS[command, name])
    return flag_values


def sampling_config(temperature: float, top_k: int, top_p: float, greedy: bool,
                    name: Callable[[str], str] = lambda flag: f"--{flag}"):
    """The `SamplingConfig` of the sampling flags' values (`SAMPLING_FLAGS`); T2LMError naming the value out
    of range, each named by `name` (the flag "--temperature"; the server's field "temperature")."""
    from t2lm_jax.sampler import SamplingConfig

    if not (math.isfinite(temperature) and temperature > 0):
        raise T2LMError(f"{name('temperature')} must be a finite number > 0, got {temperature:g} (for the most "
                        f"likely code at every step, use {name('greedy')})")
    if top_k < 0:
        raise T2LMError(f"{name('top_k')} must be >= 0 (0 keeps every code), got {top_k}")
    if not 0.0 < top_p <= 1.0:
        raise T2LMError(f"{name('top_p')} must be in (0, 1] (1 turns it off), got {top_p:g}")
    return SamplingConfig(method="greedy" if greedy else "sample", temperature=temperature, top_k=top_k,
                          top_p=top_p)


def one_line(error: BaseException) -> str:
    """First and last non-empty lines of an error message (config errors carry tracebacks)."""
    lines = [line.strip() for line in str(error).splitlines() if line.strip()] or [type(error).__name__]
    return lines[0] if len(lines) == 1 else f"{lines[0]} {lines[-1]}"


def times(count: int) -> str:
    return {1: "once", 2: "twice"}.get(count, f"{count} times")


def not_a_flag_of(command: str, name: str) -> str:
    """The message for a flag `command` does not take: whose flag it is, or that it is nobody's."""
    if name.startswith("config.") and "config" in COMMAND_FLAGS[command]:
        return f"--{name}: give --config=FILE:ARG before its overrides"
    for candidate in (name.split(".", 1)[0], name[2:] if name.startswith("no") else None):  # --noFLAG: a bool
        owners = [other for other, names in COMMAND_FLAGS.items() if candidate in names]
        if owners and command not in owners:
            return f"--{name} is a flag of {', '.join(owners)}, not of {command} (t2lm {command} --help)"
    close = difflib.get_close_matches(name, _flag_spellings(command), n=1, cutoff=0.6)
    hint = f"did you mean --{close[0]}? " if close else ""
    return f"unknown flag --{name} for {command} ({hint}t2lm {command} --help lists its flags)"


def _flag_spellings(command: str) -> list[str]:
    """Every name a flag of `command` is given by on the command line (--noFLAG for a boolean)."""
    flag_values = command_flags(command)
    names = [name for name in COMMAND_FLAGS[command] if name != "config"] + (
        ["config"] if "config" in COMMAND_FLAGS[command] else [])
    return names + [f"no{name}" for name in names if name != "config" and flag_values[name].boolean]


def _arg_flag_name(arg: str) -> str | None:
    """The flag an argument sets (`--name=value`, `-name value`, `--noname`), None for a value."""
    if not arg.startswith("-") or arg in ("-", "--"):
        return None
    return arg.lstrip("-").split("=", 1)[0]


def repeated_flag(command: str, flag_values: flags.FlagValues, args: Sequence[str]) -> str | None:
    """The message for a single-value flag given more than once (absl would keep the last silently), None if
    there is none; the multi flags (--text, --length) repeat by design."""
    for name in flag_values:
        flag = flag_values[name]
        definition = FLAG_DEFINITIONS.get(name)
        if flag.present < 2 or isinstance(flag, flags.MultiFlag) or (
                definition is not None and definition.func is flags.DEFINE_alias):
            continue
        spellings = {name, *(alias for alias in COMMAND_FLAGS[command] if FLAG_DEFINITIONS.get(alias) is not None
                             and FLAG_DEFINITIONS[alias].func is flags.DEFINE_alias
                             and FLAG_DEFINITIONS[alias].args[1] == name)}
        if flag.boolean:
            spellings |= {f"no{spelling}" for spelling in spellings}
        given = [arg for arg in args if _arg_flag_name(arg) in spellings]
        multi = [f"--{other}" for other in COMMAND_FLAGS[command]
                 if other != "config" and isinstance(flag_values[other], flags.MultiFlag)]
        repeatable = f" (only {' and '.join(multi)} may be repeated)" if multi else ""
        return (f"--{name} was given {times(flag.present)} ({' '.join(given)}); it takes one value: give it "
                f"once{repeatable}")
    return None


def _config_arguments(args: Sequence[str]) -> tuple[str | None, list[str]]:
    """(the FILE:ARG of --config, the --config.FIELD names) of a train command line."""
    value, overrides = None, []
    for index, arg in enumerate(args):
        name = _arg_flag_name(arg)
        if name == "config":
            value = arg.split("=", 1)[1] if "=" in arg else (args[index + 1] if index + 1 < len(args) else None)
        elif name is not None and name.startswith("config."):
            overrides.append(name)
    return value, overrides


def config_field_error(args: Sequence[str], error: BaseException) -> str:
    """The message for a --config.FIELD override that names no field: which part of the path is unknown, the
    fields there and the closest one."""
    from ml_collections import ConfigDict

    value, overrides = _config_arguments(args)
    try:
        from t2lm_jax.train.config_files import load_config

        file, colon, arg = (value or "").partition(":")
        config = load_config(file, arg if colon else None)
    except Exception:  # the overrides cannot be checked against the file: say what ml_collections said
        return f"{' '.join('--' + name for name in overrides) or 'a --config override'}: no such config field ({error})"
    for override in overrides:
        parts = override.split(".")[1:]
        node = config
        for depth, part in enumerate(parts):
            where = "the config" if depth == 0 else f"config.{'.'.join(parts[:depth])}"
            if not isinstance(node, ConfigDict):
                return (f"--{override}: {where} is a value ({type(node).__name__}), not a group of fields "
                        f"(override --{'.'.join(['config', *parts[:depth]])}=VALUE)")
            if part not in node:
                fields = sorted(node.keys())
                lowered = {field.lower(): field for field in fields}
                close = [lowered[match] for match in difflib.get_close_matches(part.lower(), lowered, n=1, cutoff=0.6)]
                hint = f"did you mean --{'.'.join(['config', *parts[:depth], close[0]])}? " if close else ""
                shown = ", ".join(fields[:12]) + (", ..." if len(fields) > 12 else "")
                return f"--{override}: {where} has no field {part!r} ({hint}its fields: {shown})"
            node = node[part]
    return f"{' '.join('--' + name for name in overrides) or 'a --config override'}: no such config field ({error})"


def parse_error(args: Sequence[str], error: BaseException) -> str:
    """One line for a flag-parsing error, naming the --config overrides when the library's message names no flag."""
    message = one_line(error)
    _, overrides = _config_arguments(args)
    if overrides and "--" not in message:
        malformed = [name for name in overrides if "" in name.split(".")[1:]]
        if malformed:
            return (f"--{malformed[0]}: not a config field path (overrides are --config.GROUP.FIELD=VALUE, e.g. "
                    f"--config.model.width=128)")
        return f"{' '.join('--' + name for name in overrides)}: {message}"
    return message


def check_config_overrides(flag_values: flags.FlagValues) -> None:
    """T2LMError naming the override for a --config.FIELD value of the wrong kind that ml_collections lets
    through: a float that is not finite, a tuple whose items are not of the default's item type."""
    for name in flag_values:
        if not name.startswith("config.") or not flag_values[name].present:
            continue
        flag = flag_values[name]
        value, default = flag.value, flag.default
        if isinstance(value, float) and not math.isfinite(value):
            raise T2LMError(f"--{name}={value}: must be a finite number")
        if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= 2**63:
            raise T2LMError(f"--{name}: {len(str(abs(value)))} digits do not fit a 64-bit integer")
        if isinstance(default, (list, tuple)) and isinstance(value, (list, tuple)) and default:
            kinds = {type(item) for item in default}
            if len(kinds) != 1 or kinds == {bool}:
                continue
            kind = kinds.pop()
            wanted = (int, float) if kind is float else (kind,)
            for item in value:
                if isinstance(item, bool) or not isinstance(item, wanted) or (
                        isinstance(item, float) and not math.isfinite(item)):
                    noun = {int: "integers", float: "numbers", str: "strings"}.get(kind, kind.__name__)
                    raise T2LMError(f"--{name}: expects a tuple of {noun} like {tuple(default)}, got {tuple(value)!r}")
