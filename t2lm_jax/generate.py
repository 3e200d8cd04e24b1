"""Sentences with lengths in, one continuous motion out: the `Generator` behind `t2lm generate`, the
evaluation protocols and the experiments.

    from t2lm_jax.generate import Generator, Prompt, write_outputs
    generator = Generator.load()              # the bundled demo model; Generator.load("DIR") for a model folder
    motion = generator.generate([Prompt("a person waves with the right hand", 80),
                                 Prompt("a person walks forward", 120)], seed=0)
    write_outputs(motion, "out/demo")

Every sentence is embedded by the model's frozen text backbone, all sentences' codes are sampled in one
batch (`CodeSampler.sample`), and the code sequences are decoded by `method` (`MotionDecoder.decode`):
  concat      (default, T2LM) concatenate the codes in order and decode once
  independent decode each sentence alone, concatenate the frames
  blend       independent + a linear cross-fade of `blend_frames` frames at each junction
  transition  the VQ-VAE's learned transition latents inserted between the sentences (needs a VQ-VAE
              trained with random substitution)
One length policy (`Generator.frames`): lengths are frames at 20 fps, each rounded to the nearest multiple
of l = 4 frames (one code step, halves up), and a length outside the model's trained range is an error; the
rounding is reported in `Segment.requested_frames` / `Segment.frames`.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import os
import re
from pathlib import Path
from typing import Sequence

import jax
import numpy as np

from t2lm_jax.errors import T2LMError
from t2lm_jax.files import json_kind, json_shown, staged_folder
from t2lm_jax.decode import LONG_TERM_METHODS, junction_frames
from t2lm_jax.models.bundle import T2LMModel, load_model
from t2lm_jax.models.caption_index import Understanding
from t2lm_jax.motion.mocap import finite_float32
from t2lm_jax.motion.representation import features_to_joints
from t2lm_jax.programs import for_model
from t2lm_jax.sampler import SamplingConfig
from t2lm_jax.text.features import pad_rows, select_rows, text_features

METHODS = LONG_TERM_METHODS
FPS = 20
DEMO_MODEL_DIR = Path(__file__).parent / "assets" / "demo_model"


@dataclasses.dataclass(frozen=True)
class Prompt:
    """One sentence of a stream and its requested length in frames (20 fps)."""

    text: str
    frames: int


@dataclasses.dataclass(frozen=True)
class Segment:
    """Where sentence `text` lies in the output: frames [start, end). requested_frames is what was asked,
    frames what was generated (rounded to a multiple of l). understanding: how the model understood the text
    (its nearest training captions and the known / outside verdict; None for a model without a caption
    index)."""

    text: str
    start: int
    end: int
    requested_frames: int
    frames: int
    understanding: Understanding | None = None

    def to_json(self) -> dict:
        """The sentence's entry of segments.json: text, start, end, requested_frames, frames, and
        understood_as / known where the model has a caption index."""
        entry = {"text": self.text, "start": self.start, "end": self.end, "requested_frames": self.requested_frames,
                 "frames": self.frames}
        return {**entry, **(self.understanding.to_json() if self.understanding is not None else {})}


@dataclasses.dataclass(frozen=True)
class GeneratedMotion:
    """features float32 [T, D] (HumanML3D features, de-normalised), joints float32 [T, J, 3] (metres, Y up),
    codes int32 per sentence [Tz_i, K], segments, and how it was made (method, seed, sampling, the model's
    `T2LMModel.fingerprint`, blend_frames for the blend method); boundaries: the quality of each transition
    (`sentence_boundaries`)."""

    features: np.ndarray
    joints: np.ndarray
    codes: list[np.ndarray]
    segments: list[Segment]
    method: str
    seed: int
    sampling: SamplingConfig
    model_fingerprint: str = ""
    boundaries: tuple = ()  # motion.quality.boundary_report of the sentence boundaries
    blend_frames: int | None = None  # the cross-fade of the blend method (None for the other methods)

    @property
    def num_frames(self) -> int:
        return int(self.features.shape[0])


def load_demo_model() -> T2LMModel:
    """The demo model shipped inside the package (trained on the starter corpus; see experiments/)."""
    if not DEMO_MODEL_DIR.is_dir():
        raise T2LMError(f"the bundled demo model is missing ({DEMO_MODEL_DIR}); reinstall the package")
    return load_model(DEMO_MODEL_DIR)


PROMPTS_GRAMMAR = """A prompts file is UTF-8 text (a leading byte-order mark is ignored) with one sentence per line as
`text#frames`: the last '#' separates the frames, an integer (ASCII digits), so a text cannot contain '#'; spaces
and tabs around the text and the frames are ignored; blank lines are skipped, and so is a line whose first
non-space character is '#' (a comment) unless all that follows that '#' is a number (`#60` is a sentence without
a text, refused). A file ending in .json is instead a list of {"text": STRING, "frames": INTEGER} objects.
Sentences are numbered from 1; an error names the file and the line (or the sentence of the JSON list)."""


def read_prompts_file(path: str | os.PathLike) -> list[tuple[str, Prompt]]:
    """(where, prompt) of every sentence of a prompts file (`PROMPTS_GRAMMAR`), where = "PATH:LINE" for a
    text line, "PATH: sentence N" for an item of a .json list; T2LMError naming the file and the line (or
    sentence) for anything else. What `t2lm generate --prompts=FILE` reads."""
    from t2lm_jax.files import check_input_file

    path = check_input_file(path, "--prompts")
    try:
        content = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as error:
        raise T2LMError(f"--prompts: {path} is not UTF-8 text ({error.reason} at byte {error.start})") from None
    except OSError as error:
        raise T2LMError(f"--prompts: {path} cannot be read: {error.strerror or error}") from None
    content = content.removeprefix("\ufeff")
    if path.suffix.lower() == ".json":
        prompts = _json_prompts(path, content)
    else:
        prompts = _line_prompts(path, content)
    if not prompts:
        raise T2LMError(f"--prompts: {path} has no sentences (lines 'text#frames'"
                        f"{', or a non-empty JSON list' if path.suffix.lower() == '.json' else ''})")
    return prompts


def parse_prompts_file(path: str | os.PathLike) -> list[Prompt]:
    """The sentences of a prompts file (`PROMPTS_GRAMMAR`): one `text#frames` per line, or a .json list of
    {"text": ..., "frames": N}; T2LMError naming the file and the line (or sentence) otherwise."""
    return [prompt for _, prompt in read_prompts_file(path)]


def _shown(text: str, limit: int = 60) -> str:
    """repr(text), cut to about `limit` characters: what a one-line message quotes of a user's line."""
    return repr(text) if len(text) <= limit else repr(text[:limit]) + f"... ({len(text)} characters)"


_NUMBER = re.compile(r"[+-]?[0-9]+(\.[0-9]*)?([eE][+-]?[0-9]+)?")


def _frames_value(where: str, frames: str) -> int:
    """The frames of a `text#frames` line: ASCII digits, a positive integer; T2LMError naming `where`."""
    shown = frames.strip()
    if re.fullmatch(r"[0-9]+", shown):
        if len(shown) > 9:
            raise T2LMError(f"{where}: frames {shown[:12]}... ({len(shown)} digits) is far beyond a sentence's length "
                            f"(frames at 20 fps)")
        if int(shown) < 1:
            raise T2LMError(f"{where}: frames must be a positive whole number of frames (20 fps), got {shown!r}")
        return int(shown)
    if _NUMBER.fullmatch(shown):
        raise T2LMError(f"{where}: frames must be a positive whole number of frames (20 fps), got {shown!r}")
    raise T2LMError(f"{where}: frames must be an integer, got {_shown(shown)}")


def _line_prompts(path: Path, content: str) -> list[tuple[str, Prompt]]:
    prompts = []
    for lineno, line in enumerate(content.replace("\r\n", "\n").replace("\r", "\n").split("\n"), start=1):
        stripped = line.strip()
        where = f"{path}:{lineno}"
        if not stripped:
            continue
        text, sep, frames = stripped.rpartition("#")
        if stripped.startswith("#") and not (text == "" and _NUMBER.fullmatch(frames.strip())):
            continue  # a comment; '#60' alone is a sentence without a text (refused below)
        if not sep:
            raise T2LMError(f"{where}: expected 'text#frames' (e.g. 'a person walks forward#80'), got {_shown(stripped)}")
        if "#" in text:
            raise T2LMError(f"{where}: a sentence line has one '#', before its frames; this one has "
                            f"{stripped.count('#')} in {_shown(stripped)} (a text cannot contain '#'; a comment is a "
                            f"line of its own starting with '#')")
        if not text.strip():
            raise T2LMError(f"{where}: empty text before '#{_shown(frames.strip())[1:-1]}' (lines are 'text#frames')")
        prompts.append((where, Prompt(text.strip(), _frames_value(where, frames))))
    return prompts


def _json_prompts(path: Path, content: str) -> list[tuple[str, Prompt]]:
    try:
        items = json.loads(content)
    except json.JSONDecodeError as error:
        raise T2LMError(f"--prompts: {path} is not valid JSON ({error})") from None
    except (ValueError, RecursionError) as error:  # a number of > 4300 digits; nesting deeper than Python's stack
        reason = "nested too deeply" if isinstance(error, RecursionError) else str(error).split(";")[0]
        raise T2LMError(f"--prompts: {path} is not a prompts file ({reason})") from None
    if not isinstance(items, list):
        raise T2LMError(f"--prompts: {path} must hold a JSON list of {{\"text\": ..., \"frames\": N}} objects, got "
                        f"a JSON {json_kind(items)}")
    prompts = []
    for number, item in enumerate(items, start=1):
        where = f"{path}: sentence {number}"
        if not isinstance(item, dict):
            raise T2LMError(f"{where} must be an object {{\"text\": ..., \"frames\": N}}, got a JSON {json_kind(item)}")
        if set(item) != {"text", "frames"}:
            missing, extra = sorted({"text", "frames"} - set(item)), sorted(set(item) - {"text", "frames"})
            detail = "; ".join(part for part in (f"missing {', '.join(map(repr, missing))}" if missing else "",
                                                 f"unknown {', '.join(map(repr, extra[:3]))}" if extra else "") if part)
            raise T2LMError(f"{where} must have exactly the keys 'text' and 'frames' ({detail})")
        text, frames = item["text"], item["frames"]
        if not isinstance(text, str):
            raise T2LMError(f"{where}: 'text' must be a string, got a JSON {json_kind(text)}")
        if not text.strip():
            raise T2LMError(f"{where}: 'text' is empty")
        try:
            text.encode("utf-8")
        except UnicodeEncodeError as error:  # a JSON escape of half a surrogate pair, e.g. "\ud800"
            raise T2LMError(f"{where}: 'text' is not valid Unicode ({error.reason} at character {error.start})") from None
        if isinstance(frames, bool) or not isinstance(frames, int):
            raise T2LMError(f"{where}: 'frames' must be an integer, got {json_shown(frames)}")
        if not 1 <= frames < 10**9:
            shown = str(frames) if abs(frames) < 10**9 else f"a number of {len(str(abs(frames)))} digits"
            raise T2LMError(f"{where}: 'frames' must be a positive whole number of frames (20 fps), got {shown}")
        prompts.append((where, Prompt(text.strip(), frames)))
    return prompts


MAX_SEED = 2**63 - 1


def check_seed(seed, name: str = "--seed") -> int:
    """`seed` as an int in 0..2**63 - 1 (what a JAX PRNG key and numpy's generators take); T2LMError otherwise."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= int(seed) <= MAX_SEED:
        raise T2LMError(f"{name} must be an integer in 0..2**63-1, got {seed!r}")
    return int(seed)


@functools.lru_cache(maxsize=4)
def _text_backbone(spec: str):
    """The (cached-embedding) backbone of a spec, loaded once per process."""
    from t2lm_jax.text.select import load_text_backbone

    return load_text_backbone(spec)


def _sentence_spans(num_frames: int, spans, method: str):
    """Per-sentence frame ranges for the output: a blend's cross-faded frames are split between its two
    sentences at the middle of each cross-fade; other methods' segments are kept."""
    if method != "blend":
        return spans
    cuts = [0, *junction_frames(spans), num_frames]
    return [(cuts[i], cuts[i + 1]) for i in range(len(spans))]


def check_transition_latents(model: T2LMModel) -> None:
    """T2LMError unless `model`'s VQ-VAE has transition latents (what the transition decode needs)."""
    if model.decoder.transition is None:
        raise T2LMError("the transition method needs a VQ-VAE trained with transition latents "
                        "(--config.transition.num_latents > 0); this model has none: use concat")


class Generator:
    """A model (`T2LMModel`: its `CodeSampler` and `MotionDecoder`) with how to sample and decode: texts and
    lengths in, motion and segments out.

    sampling: `SamplingConfig`. method / blend_frames: the long-term decode of `generate`. backbone: the text
    backbone to embed with (default: the model's, with the on-disk embedding cache), loaded on first use.
    """

    def __init__(self, model: T2LMModel, sampling: SamplingConfig = SamplingConfig(), method: str = "concat",
                 blend_frames: int = 8, backbone=None):
        if method not in METHODS:
            raise T2LMError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
        if not isinstance(sampling, SamplingConfig):
            raise T2LMError(f"sampling must be a SamplingConfig, got {type(sampling).__name__}")
        if isinstance(blend_frames, bool) or not isinstance(blend_frames, (int, np.integer)) or blend_frames < 0:
            raise T2LMError(f"blend_frames must be a non-negative integer, got {blend_frames!r}")
        if method == "transition":
            check_transition_latents(model)
        self.model = model
        self.sampling = sampling
        self.method = method
        self.blend_frames = blend_frames
        self._backbone = backbone

    @classmethod
    def load(cls, model_dir: str | os.PathLike | None = None, **options) -> "Generator":
        """A Generator over the model folder `model_dir` (default: the bundled demo model)."""
        return cls(load_demo_model() if model_dir is None else load_model(model_dir), **options)

    @property
    def backbone(self):
        if self._backbone is None:
            self._backbone = _text_backbone(self.model.text_backbone)
        return self._backbone

    def understand(self, texts: Sequence[str]) -> list[Understanding] | None:
        """How the model understands each text: its nearest training captions and the verdict, known or
        outside what this model learned (`t2lm_jax.models.caption_index`); None for a model without a caption
        index."""
        index = self.model.caption_index
        if index is None:
            return None
        return index.understand(np.asarray(self.backbone.embed([text.strip() for text in texts]), np.float32))

    def check_known(self, prompts: Sequence[Prompt], where: Sequence[str] | None = None,
                    flag: str = "strict") -> list[Understanding]:
        """T2LMError unless every prompt is known to the model (what --strict asks): for the first sentence
        outside what it learned, for a model without a caption index, or one whose index has no threshold."""
        names = [f"sentence {index + 1}" for index in range(len(prompts))] if where is None else list(where)
        understood = self.understand([prompt.text for prompt in prompts])
        if understood is None:
            raise T2LMError(f"{flag}: the model has no caption index ({self.model.folder or 'a model in memory'}), "
                            f"so it cannot tell which sentences it knows; write one with `t2lm export`")
        for name, prompt, understanding in zip(names, prompts, understood):
            if understanding.known is None:
                raise T2LMError(f"{flag}: the model's caption index has no calibrated threshold (run "
                                f"experiments/understanding.py on the model folder)")
            if understanding.known is False:
                raise T2LMError(f"{understanding.flag_line(name, prompt.text.strip())} ({flag})")
        return understood

    def frames(self, prompts: Sequence[Prompt], where: Sequence[str] | None = None,
               blend_flag: str = "blend_frames") -> list[int]:
        """The length policy: each prompt's length, which must lie in the model's trained range [min_frames,
        max_frames] (multiples of l), rounded to the nearest multiple of l (halves up); T2LMError for empty
        text, non-integer lengths, lengths outside that range, and a blend whose cross-fades do not fit
        (`check_blend`). `where`: how a message names each prompt (default "sentence N", from 1; the CLI
        gives "PATH:LINE" for a prompts file); `blend_flag`: how it names blend_frames ("--blend_frames")."""
        if not prompts:
            raise T2LMError("no sentences given")
        model = self.model
        step = model.frames_per_code
        names = [f"sentence {index + 1}" for index in range(len(prompts))] if where is None else list(where)
        out = []
        for name, prompt in zip(names, prompts):
            if not isinstance(prompt.text, str) or not prompt.text.strip():
                raise T2LMError(f"{name}: empty text")
            try:
                prompt.text.encode("utf-8")
            except UnicodeEncodeError as error:  # half a surrogate pair; undecodable bytes of a command line
                raise T2LMError(f"{name}: the text is not valid UTF-8 ({error.reason} at character "
                                f"{error.start})") from None
            if isinstance(prompt.frames, bool) or not isinstance(prompt.frames, (int, np.integer)):
                raise T2LMError(f"{name} ({_shown(prompt.text, 40)}): length must be an integer number of frames, "
                                f"got {prompt.frames!r}")
            if not model.min_frames <= prompt.frames <= model.max_frames:
                raise T2LMError(f"{name} ({_shown(prompt.text, 40)}): length {prompt.frames} frames is outside the "
                                f"trained range {model.min_frames}..{model.max_frames} frames (20 fps) of the model")
            out.append(int(prompt.frames + step // 2) // step * step)
        self.check_blend(out, names, blend_flag)
        return out

    def check_blend(self, frames: Sequence[int], where: Sequence[str] | None = None,
                    flag: str = "blend_frames") -> None:
        """T2LMError unless every sentence of `frames` (generated lengths) is long enough for the cross-fades of
        the blend method (n = blend_frames at each of its junctions: n for the first and last, 2n between);
        nothing to check for the other methods. Checked before any sampling."""
        if self.method != "blend" or not self.blend_frames:
            return
        names = [f"sentence {index + 1}" for index in range(len(frames))] if where is None else list(where)
        for index, (name, length) in enumerate(zip(names, frames)):
            ends = (index > 0) + (index < len(frames) - 1)
            if length < ends * self.blend_frames:
                raise T2LMError(f"{flag}={self.blend_frames}: {name} has {length} frames, fewer than the {ends} x "
                                f"{self.blend_frames} frames of its cross-fade{'s' if ends > 1 else ''} (lower "
                                f"{flag} or lengthen the sentence)")

    def sentence_codes(self, prompts: Sequence[Prompt], rng: jax.Array,
                       batch_size: int | None = None) -> list[np.ndarray]:
        """Codes [frames_i / l, K] per sentence, each sampled independently of the others.

        batch_size None: one batch of all sentences with the key `rng` and the sampler's step bucket;
        otherwise batches of exactly batch_size rows (the last one padded by repeating its last row) over
        max_code_len steps, batch b drawing with fold_in(rng, b): one compilation for any sentence count.
        """
        frames = self.frames(prompts)
        sampler = self.model.sampler
        steps = np.array([f // self.model.frames_per_code for f in frames], np.int32)
        text = text_features(self.backbone, [prompt.text.strip() for prompt in prompts], sampler.config.text_tokens)
        with for_model(self.model.fingerprint):
            return self._sampled_codes(prompts, text, steps, rng, batch_size)

    def _sampled_codes(self, prompts: Sequence[Prompt], text, steps: np.ndarray, rng: jax.Array,
                       batch_size: int | None) -> list[np.ndarray]:
        sampler = self.model.sampler
        if batch_size is None:
            codes = np.asarray(sampler.sample(text, steps, rng, self.sampling))
            return [codes[i, :steps[i]] for i in range(len(prompts))]
        batch_size = int(batch_size)
        out = []
        for batch, start in enumerate(range(0, len(prompts), batch_size)):
            part = slice(start, start + batch_size)
            rows = len(steps[part])
            padded_text = pad_rows(select_rows(text, np.arange(len(prompts))[part]), batch_size)
            padded_steps = np.concatenate([steps[part], np.repeat(steps[part][-1:], batch_size - rows)])
            codes = np.asarray(sampler.sample(padded_text, padded_steps, jax.random.fold_in(rng, batch),
                                              self.sampling, num_steps=sampler.config.max_code_len))
            out.extend(codes[i, :steps[part][i]] for i in range(rows))
        return out

    def decode(self, code_segments: Sequence[np.ndarray], method: str | None = None) -> tuple[np.ndarray, list]:
        """(raw features [T, D], per-segment (start, end)) of per-sentence codes decoded by `method` (default:
        this generator's): `MotionDecoder.decode`."""
        with for_model(self.model.fingerprint):
            return self.model.decoder.decode(code_segments, method or self.method, self.blend_frames)

    def generate(self, prompts: Sequence[Prompt], seed: int = 0) -> GeneratedMotion:
        """One continuous motion for a stream of prompts (see the module docstring). Deterministic for a seed
        (the sampler's key is PRNGKey(seed))."""
        check_seed(seed)
        frames = self.frames(prompts)
        code_segments = self.sentence_codes(prompts, jax.random.PRNGKey(seed))
        features, spans = self.decode(code_segments)
        spans = _sentence_spans(len(features), spans, self.method)
        joints = np.asarray(features_to_joints(features, joints_num=self.model.joints_num), np.float32)
        understood = self.understand([prompt.text for prompt in prompts]) or [None] * len(prompts)
        segments = [Segment(prompt.text.strip(), int(start), int(end), int(prompt.frames), int(n), understanding)
                    for prompt, (start, end), n, understanding in zip(prompts, spans, frames, understood)]
        return GeneratedMotion(features, joints, code_segments, segments, self.method, int(seed), self.sampling,
                               self.model.fingerprint, sentence_boundaries(joints, segments, self.model),
                               int(self.blend_frames) if self.method == "blend" else None)

    def sentence_features(self, prompts: Sequence[Prompt], rng: jax.Array, batch_size: int = 64) -> list[np.ndarray]:
        """Raw features [frames_i, D] of each sentence generated on its own (codes by `sentence_codes` in
        batches, each sequence decoded alone): what the single-action protocol scores."""
        return [self.decode([codes], "concat")[0] for codes in self.sentence_codes(prompts, rng, batch_size)]


CODES_FILE = "codes.npz"


def sentence_boundaries(joints: np.ndarray, segments: Sequence[Segment], model: T2LMModel) -> tuple:
    """`motion.quality.boundary_report` at the start of every sentence but the first, against the model's
    quality reference (no flags when it has none)."""
    from t2lm_jax.motion.quality import boundary_report

    if len(joints) < 8:
        return ()
    return tuple(boundary_report(joints, [segment.start for segment in segments[1:]], FPS,
                                 model.quality_reference))


def write_outputs(motion: GeneratedMotion, out: str | os.PathLike, overwrite: bool = False,
                  formats: Sequence[str] | None = None, fps: int = FPS, extra: dict | None = None,
                  what: str = "out") -> Path:
    """Writes OUT/segments.json (text, start, end, requested and generated frames of each sentence, and how the
    model understood it where it has a caption index: understood_as, known; fps, method,
    seed, sampling, the model's fingerprint, the quality of every boundary, blend_frames for a blend; `extra`
    entries), OUT/codes.npz (every sentence's codes: `codes`
    int32 [sum Tz_i, K] and `lengths` [N], what `t2lm edit` re-decodes from) and the motion in `formats`
    (`t2lm_jax.render.formats`: npy → joints.npy T×J×3 float32, metres, Y up, and features.npy T×D; gif; mp4;
    bvh; html; default npy, gif, bvh, html). The folder appears complete or not at all (written into a
    temporary sibling, then renamed). `what` names `out` in a message (the CLI: "--out")."""
    from t2lm_jax.render.formats import DEFAULT_FORMATS, check_formats, write_motion_files

    formats = check_formats(DEFAULT_FORMATS if formats is None else formats)
    out = Path(out)
    with staged_folder(out, overwrite, what=what) as staging:
        summary = {
            "fps": fps, "frames": motion.num_frames, "method": motion.method, "seed": motion.seed,
            "sampling": dataclasses.asdict(motion.sampling), "model_fingerprint": motion.model_fingerprint,
            "segments": [segment.to_json() for segment in motion.segments],
            "boundaries": list(motion.boundaries),
            **({"blend_frames": motion.blend_frames} if motion.blend_frames is not None else {}), **(extra or {}),
        }
        (staging / "segments.json").write_text(json.dumps(summary, indent=2) + "\n")
        np.savez(staging / CODES_FILE, codes=np.concatenate(motion.codes, axis=0).astype(np.int32),
                 lengths=np.array([len(c) for c in motion.codes], np.int64))
        write_motion_files(staging, motion.joints, fps, [(s.text, s.start, s.end) for s in motion.segments],
                           formats, features=motion.features, boundaries=motion.boundaries,
                           notes=[s.understanding.note() if s.understanding else None for s in motion.segments])
    return out


def check_stored_codes(codes: Sequence[np.ndarray], decoder, path: str | os.PathLike) -> None:
    """T2LMError naming `path` and the sentence (from 1) unless every sentence's codes [Tz_i, K] fit `decoder`
    (its K books of C codes: integers in [0, C)) and have at least one step."""
    books, size = decoder.num_books, decoder.codebook_size
    for number, sentence in enumerate(codes, start=1):
        sentence = np.asarray(sentence)
        if sentence.ndim != 2 or sentence.shape[1] != books:
            raise T2LMError(f"{path}: sentence {number}: codes of shape {tuple(sentence.shape)}, the model's decoder "
                            f"takes [steps, {books}] (another model's codes?)")
        if len(sentence) == 0:
            raise T2LMError(f"{path}: sentence {number} has no code steps")
        outside = np.argwhere((sentence < 0) | (sentence >= size))
        if len(outside):
            step, book = (int(i) for i in outside[0])
            raise T2LMError(f"{path}: sentence {number}: code {int(sentence[step, book])} (step {step + 1}, book "
                            f"{book + 1}) is not one of the model's codes 0..{size - 1} (another model's codes, or a "
                            f"damaged file?)")


def read_outputs(folder: str | os.PathLike, generator: "Generator | None" = None) -> GeneratedMotion:
    """The GeneratedMotion of a folder `write_outputs` wrote (segments.json, codes.npz, features.npy). Without
    features.npy (another --formats) the features are decoded again from the codes by `generator`'s decoder
    (method concat); T2LMError naming the file for anything missing or inconsistent."""
    from t2lm_jax.errors import first_line
    from t2lm_jax.files import read_json, read_npy, stored_text

    folder = Path(folder)
    summary_path, codes_path = folder / "segments.json", folder / CODES_FILE
    for path in (summary_path, codes_path):
        if not path.is_file():
            raise T2LMError(f"{folder}: {path.name} is missing (a folder written by `t2lm generate`?)")
    summary = read_json(summary_path, "segments file")
    try:
        segments = [Segment(stored_text(s["text"]), int(s["start"]), int(s["end"]), int(s["requested_frames"]),
                            int(s["frames"]), Understanding.from_json(s, f"{summary_path}: sentence {number}"))
                    for number, s in enumerate(summary["segments"], start=1)]
        unknown = sorted(set(summary["sampling"]) - set(SamplingConfig.__dataclass_fields__))
        if unknown:
            raise TypeError(f"unknown sampling keys {unknown}")
        sampling = SamplingConfig(**summary["sampling"])
        method, seed = str(summary["method"]), int(summary["seed"])
        boundaries = summary.get("boundaries", [])
        if not isinstance(boundaries, list):
            raise TypeError(f"boundaries must be a list, got a JSON {json_kind(boundaries)}")
    except (KeyError, TypeError, ValueError, OverflowError) as error:
        raise T2LMError(f"{summary_path}: not a generate summary ({type(error).__name__}: {error})") from None
    if not segments:
        raise T2LMError(f"{summary_path}: no sentences")
    for number, segment in enumerate(segments, start=1):
        if segment.frames < 1:
            raise T2LMError(f"{summary_path}: sentence {number} has {segment.frames} frames")
    try:
        stored = np.load(codes_path, allow_pickle=False)
        if not isinstance(stored, np.lib.npyio.NpzFile):
            raise ValueError("an .npy array, not an .npz archive of `codes` and `lengths`")
        with stored:
            joined, lengths = stored["codes"], stored["lengths"]
    except Exception as error:  # a damaged archive fails in numpy or zipfile (BadZipFile, EOFError, ...)
        raise T2LMError(f"{codes_path}: cannot be read ({first_line(error)})") from None
    if joined.dtype.kind not in "iu" or lengths.dtype.kind not in "iu":
        raise T2LMError(f"{codes_path}: codes and lengths must be integer arrays, got {joined.dtype} and "
                        f"{lengths.dtype}")
    if joined.ndim != 2 or lengths.ndim != 1:
        raise T2LMError(f"{codes_path}: codes must be [steps, books] and lengths [sentences], got shapes "
                        f"{tuple(joined.shape)} and {tuple(lengths.shape)}")
    steps = [int(n) for n in lengths]
    if len(steps) != len(segments) or sum(steps) != len(joined):
        raise T2LMError(f"{codes_path}: {len(steps)} code sequences of {sum(steps)} steps "
                        f"({tuple(joined.shape)}) do not match the {len(segments)} sentences of {summary_path}")
    if min(steps) < 1:
        raise T2LMError(f"{codes_path}: sentence {steps.index(min(steps)) + 1} has {min(steps)} code steps")
    codes = np.split(joined, np.cumsum(steps)[:-1])
    if generator is not None:
        check_stored_codes(codes, generator.model.decoder, codes_path)
        step = generator.model.frames_per_code
        for number, (segment, sentence) in enumerate(zip(segments, codes), start=1):
            if segment.frames != len(sentence) * step:
                raise T2LMError(f"{summary_path}: sentence {number} has {segment.frames} frames, its "
                                f"{len(sentence)} code steps in {codes_path} make {len(sentence) * step}")
    elif joined.size and not (0 <= joined.min() and joined.max() <= np.iinfo(np.int32).max):
        raise T2LMError(f"{codes_path}: codes must be integers in 0..{np.iinfo(np.int32).max}")
    codes = [sentence.astype(np.int32) for sentence in codes]
    features_path = folder / "features.npy"
    if features_path.is_file():
        features = read_npy(features_path, "features file")
        dims = (generator.model.decoder.config.input_dim,) if generator is not None else (263, 251)
        if not np.issubdtype(features.dtype, np.floating) or features.ndim != 2 or features.shape[1] not in dims:
            raise T2LMError(f"{features_path}: HumanML3D features must be float [frames, "
                            f"{' or '.join(map(str, dims))}], got {features.dtype} {tuple(features.shape)}")
        features = finite_float32(features, str(features_path))
    elif generator is not None:
        features, _ = generator.model.decoder.decode(codes, "concat")
    else:
        raise T2LMError(f"{folder}: features.npy is missing (write --formats with npy, or pass a generator)")
    frames = sum(segment.frames for segment in segments)
    if features.shape[0] != frames:
        raise T2LMError(f"{features_path}: {features.shape[0]} frames, the sentences of {summary_path} {frames}")
    joints_num = (features.shape[1] + 1) // 12
    joints = np.asarray(features_to_joints(features, joints_num=joints_num), np.float32)
    return GeneratedMotion(features, joints, codes, segments, method, seed, sampling,
                           str(summary.get("model_fingerprint", "")), tuple(boundaries))
