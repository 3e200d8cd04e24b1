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
from pathlib import Path
from typing import Sequence

import jax
import numpy as np

from t2lm_jax.errors import T2LMError
from t2lm_jax.files import staged_folder
from t2lm_jax.decode import LONG_TERM_METHODS, junction_frames
from t2lm_jax.models.bundle import T2LMModel, load_model
from t2lm_jax.motion.representation import features_to_joints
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
    frames what was generated (rounded to a multiple of l)."""

    text: str
    start: int
    end: int
    requested_frames: int
    frames: int


@dataclasses.dataclass(frozen=True)
class GeneratedMotion:
    """features float32 [T, D] (HumanML3D features, de-normalised), joints float32 [T, J, 3] (metres, Y up),
    codes int32 per sentence [Tz_i, K], segments, and how it was made (method, seed, sampling, the model's
    `T2LMModel.fingerprint`); boundaries: the quality of each transition (`sentence_boundaries`)."""

    features: np.ndarray
    joints: np.ndarray
    codes: list[np.ndarray]
    segments: list[Segment]
    method: str
    seed: int
    sampling: SamplingConfig
    model_fingerprint: str = ""
    boundaries: tuple = ()  # motion.quality.boundary_report of the sentence boundaries

    @property
    def num_frames(self) -> int:
        return int(self.features.shape[0])


def load_demo_model() -> T2LMModel:
    """The demo model shipped inside the package (trained on the starter corpus; see experiments/)."""
    if not DEMO_MODEL_DIR.is_dir():
        raise T2LMError(f"the bundled demo model is missing ({DEMO_MODEL_DIR}); reinstall the package")
    return load_model(DEMO_MODEL_DIR)


def parse_prompts_file(path: str | os.PathLike) -> list[Prompt]:
    """Prompts from a file: JSON (a list of {"text": ..., "frames": N}) when it ends in .json, otherwise one
    sentence per line as `text#frames` (blank lines and lines starting with '#' are skipped)."""
    from t2lm_jax.files import check_input_file

    path = check_input_file(path, "--prompts")
    try:
        content = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as error:
        raise T2LMError(f"--prompts: {path} is not UTF-8 text ({error.reason} at byte {error.start})") from None
    except OSError as error:
        raise T2LMError(f"--prompts: {path} cannot be read: {error.strerror or error}") from None
    prompts = []
    if path.suffix.lower() == ".json":
        try:
            items = json.loads(content)
        except json.JSONDecodeError as error:
            raise T2LMError(f"{path}: not valid JSON ({error})") from None
        if not isinstance(items, list):
            raise T2LMError(f"{path}: expected a JSON list of {{\"text\": ..., \"frames\": N}} objects")
        for index, item in enumerate(items):
            if not isinstance(item, dict) or set(item) != {"text", "frames"}:
                raise T2LMError(f"{path}: item {index} must be an object with exactly 'text' and 'frames'")
            if not isinstance(item["text"], str):
                raise T2LMError(f"{path}: item {index}: 'text' must be a string")
            if isinstance(item["frames"], bool) or not isinstance(item["frames"], int):
                raise T2LMError(f"{path}: item {index}: 'frames' must be an integer, got {item['frames']!r}")
            prompts.append(Prompt(item["text"], item["frames"]))
    else:
        for lineno, line in enumerate(content.splitlines(), start=1):
            stripped = line.strip()
            if not stripped or stripped.startswith("#"):
                continue
            text, sep, frames = stripped.rpartition("#")
            if not sep:
                raise T2LMError(f"{path}:{lineno}: expected 'text#frames', got {stripped!r}")
            try:
                prompts.append(Prompt(text.strip(), int(frames)))
            except ValueError:
                raise T2LMError(f"{path}:{lineno}: frames must be an integer, got {frames.strip()!r}") from None
    if not prompts:
        raise T2LMError(f"{path}: no prompts")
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

    def frames(self, prompts: Sequence[Prompt]) -> list[int]:
        """The length policy: each prompt's length rounded to the nearest multiple of l (halves up);
        T2LMError for empty text, non-integer lengths or lengths outside the model's trained range
        [min_frames, max_frames]."""
        if not prompts:
            raise T2LMError("no sentences given")
        model = self.model
        step = model.frames_per_code
        out = []
        for index, prompt in enumerate(prompts):
            where = f"sentence {index + 1}"
            if not isinstance(prompt.text, str) or not prompt.text.strip():
                raise T2LMError(f"{where}: empty text")
            if isinstance(prompt.frames, bool) or not isinstance(prompt.frames, (int, np.integer)):
                raise T2LMError(f"{where} ({prompt.text!r}): length must be an integer number of frames, "
                                f"got {prompt.frames!r}")
            frames = int(prompt.frames + step // 2) // step * step
            if not model.min_frames <= frames <= model.max_frames:
                raise T2LMError(f"{where} ({prompt.text!r}): length {prompt.frames} frames is outside the "
                                f"trained range {model.min_frames}..{model.max_frames} frames (20 fps)")
            out.append(frames)
        return out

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
        segments = [Segment(prompt.text.strip(), int(start), int(end), int(prompt.frames), int(n))
                    for prompt, (start, end), n in zip(prompts, spans, frames)]
        return GeneratedMotion(features, joints, code_segments, segments, self.method, int(seed), self.sampling,
                               self.model.fingerprint, sentence_boundaries(joints, segments, self.model))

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
                  formats: Sequence[str] | None = None, fps: int = FPS, extra: dict | None = None) -> Path:
    """Writes OUT/segments.json (text, start, end, requested and generated frames of each sentence; fps, method,
    seed, sampling, the model's fingerprint, the quality of every boundary; `extra` entries), OUT/codes.npz (every sentence's codes: `codes`
    int32 [sum Tz_i, K] and `lengths` [N], what `t2lm edit` re-decodes from) and the motion in `formats`
    (`t2lm_jax.render.formats`: npy → joints.npy T×J×3 float32, metres, Y up, and features.npy T×D; gif; mp4;
    bvh; html; default npy, gif, bvh, html). The folder appears complete or not at all (written into a
    temporary sibling, then renamed)."""
    from t2lm_jax.render.formats import DEFAULT_FORMATS, check_formats, write_motion_files

    formats = check_formats(DEFAULT_FORMATS if formats is None else formats)
    out = Path(out)
    with staged_folder(out, overwrite, what="--out") as staging:
        summary = {
            "fps": fps, "frames": motion.num_frames, "method": motion.method, "seed": motion.seed,
            "sampling": dataclasses.asdict(motion.sampling), "model_fingerprint": motion.model_fingerprint,
            "segments": [dataclasses.asdict(segment) for segment in motion.segments],
            "boundaries": list(motion.boundaries), **(extra or {}),
        }
        (staging / "segments.json").write_text(json.dumps(summary, indent=2) + "\n")
        np.savez(staging / CODES_FILE, codes=np.concatenate(motion.codes, axis=0).astype(np.int32),
                 lengths=np.array([len(c) for c in motion.codes], np.int64))
        write_motion_files(staging, motion.joints, fps, [(s.text, s.start, s.end) for s in motion.segments],
                           formats, features=motion.features, boundaries=motion.boundaries)
    return out


def read_outputs(folder: str | os.PathLike, generator: "Generator | None" = None) -> GeneratedMotion:
    """The GeneratedMotion of a folder `write_outputs` wrote (segments.json, codes.npz, features.npy). Without
    features.npy (another --formats) the features are decoded again from the codes by `generator`'s decoder
    (method concat); T2LMError naming the file for anything missing or inconsistent."""
    from t2lm_jax.files import read_json

    folder = Path(folder)
    summary_path, codes_path = folder / "segments.json", folder / CODES_FILE
    for path in (summary_path, codes_path):
        if not path.is_file():
            raise T2LMError(f"{folder}: {path.name} is missing (a folder written by `t2lm generate`?)")
    summary = read_json(summary_path, "segments file")
    try:
        segments = [Segment(str(s["text"]), int(s["start"]), int(s["end"]), int(s["requested_frames"]),
                            int(s["frames"])) for s in summary["segments"]]
        sampling = SamplingConfig(**summary["sampling"])
        method, seed = str(summary["method"]), int(summary["seed"])
    except (KeyError, TypeError, ValueError) as error:
        raise T2LMError(f"{summary_path}: not a generate summary ({type(error).__name__}: {error})") from None
    try:
        with np.load(codes_path) as stored:
            joined, lengths = np.asarray(stored["codes"], np.int32), np.asarray(stored["lengths"], np.int64)
    except (OSError, ValueError, KeyError) as error:
        raise T2LMError(f"{codes_path}: cannot be read ({error})") from None
    if len(lengths) != len(segments) or int(lengths.sum()) != len(joined) or joined.ndim != 2:
        raise T2LMError(f"{codes_path}: {len(lengths)} code sequences of {int(lengths.sum())} steps "
                        f"({tuple(joined.shape)}) do not match the {len(segments)} sentences of {summary_path}")
    codes = np.split(joined, np.cumsum(lengths)[:-1])
    features_path = folder / "features.npy"
    if features_path.is_file():
        features = np.load(features_path).astype(np.float32, copy=False)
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
                           str(summary.get("model_fingerprint", "")), tuple(summary.get("boundaries", ())))
