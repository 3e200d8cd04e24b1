"""Sentences with lengths in, one continuous motion out: the product behind `t2lm generate`.

    from t2lm_jax.generate import Prompt, generate, load_demo_model, write_outputs
    model = load_demo_model()
    motion = generate(model, [Prompt("a person waves with the right hand", 80),
                              Prompt("a person walks forward", 120)], seed=0)
    write_outputs(motion, "out/demo")

Every sentence is embedded by the model's frozen text backbone, all sentences' codes are sampled in one
batch (`sampling.sample_codes`), and the code sequences are decoded by `method`:
  concat      (default, T2LM) concatenate the codes in order and decode once
  independent decode each sentence alone, concatenate the frames
  blend       independent + a linear cross-fade of `blend_frames` frames at each junction
  transition  the VQ-VAE's learned transition latents inserted between the sentences (needs a VQ-VAE
              trained with random substitution)
Lengths are frames at 20 fps; each is rounded to the nearest multiple of l = 4 frames (one code step) and the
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
from t2lm_jax.models.bundle import T2LMModel, load_model
from t2lm_jax.motion.representation import features_to_joints
from t2lm_jax.sampling import LONG_TERM_METHODS, SamplingConfig, junction_frames, long_term_decode, sample_codes
from t2lm_jax.text.features import text_features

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
    codes int32 per sentence [Tz_i, K], segments, and how it was made (method, seed, sampling)."""

    features: np.ndarray
    joints: np.ndarray
    codes: list[np.ndarray]
    segments: list[Segment]
    method: str
    seed: int
    sampling: SamplingConfig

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


def rounded_frames(model: T2LMModel, prompts: Sequence[Prompt]) -> list[int]:
    """Each prompt's length rounded to the nearest multiple of l (halves up); T2LMError for empty text,
    non-integer lengths or lengths outside the model's trained range [min_frames, max_frames]."""
    if not prompts:
        raise T2LMError("no sentences given")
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
            raise T2LMError(f"{where} ({prompt.text!r}): length {prompt.frames} frames is outside the trained "
                            f"range {model.min_frames}..{model.max_frames} frames (20 fps)")
        out.append(frames)
    return out


@functools.lru_cache(maxsize=4)
def _text_backbone(spec: str):
    """The (cached-embedding) backbone of a spec, loaded once per process."""
    from t2lm_jax.text.select import load_text_backbone

    return load_text_backbone(spec)


def _sentence_spans(features: np.ndarray, spans, method: str):
    """Per-sentence frame ranges for the output: a blend's cross-faded frames are split between its two
    sentences at the middle of each cross-fade; other methods' segments are kept."""
    if method != "blend":
        return spans
    cuts = [0, *junction_frames(spans), len(features)]
    return [(cuts[i], cuts[i + 1]) for i in range(len(spans))]


def generate(model: T2LMModel, prompts: Sequence[Prompt], seed: int = 0, method: str = "concat",
             sampling: SamplingConfig = SamplingConfig(), blend_frames: int = 8, backbone=None) -> GeneratedMotion:
    """One continuous motion for a stream of prompts (see the module docstring). Deterministic for a seed.
    backbone: the text backbone to embed with (default: the model's, with the on-disk embedding cache)."""
    if method not in METHODS:
        raise T2LMError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    check_seed(seed)
    frames = rounded_frames(model, prompts)
    backbone = backbone or _text_backbone(model.text_backbone)
    text = text_features(backbone, [prompt.text.strip() for prompt in prompts], model.text2code.text_tokens)
    steps = np.array([f // model.frames_per_code for f in frames], np.int32)
    codes = np.asarray(sample_codes(model.text2code, model.text2code_params, text, steps,
                                    jax.random.PRNGKey(seed), sampling))
    code_segments = [codes[i, :steps[i]] for i in range(len(prompts))]
    normalized, spans = long_term_decode(model.vqvae, model.vqvae_params, model.vqvae_extra, code_segments, method,
                                         blend_frames)
    spans = _sentence_spans(normalized, spans, method)
    features = (np.asarray(normalized, np.float32) * model.std + model.mean).astype(np.float32)
    joints = np.asarray(features_to_joints(features, joints_num=model.joints_num), np.float32)
    segments = [Segment(prompt.text.strip(), int(start), int(end), int(prompt.frames), int(n))
                for prompt, (start, end), n in zip(prompts, spans, frames)]
    return GeneratedMotion(features, joints, code_segments, segments, method, int(seed), sampling)


def write_outputs(motion: GeneratedMotion, out: str | os.PathLike, overwrite: bool = False, gif: bool = True,
                  fps: int = FPS) -> Path:
    """Writes OUT/joints.npy (T×J×3 float32, metres, Y up), features.npy (T×D float32), segments.json and
    motion.gif (stick figure, one colour per sentence, caption shown). The folder appears complete or not
    at all (written into a temporary sibling, then renamed)."""
    out = Path(out)
    with staged_folder(out, overwrite, what="--out") as staging:
        np.save(staging / "joints.npy", motion.joints)
        np.save(staging / "features.npy", motion.features)
        summary = {
            "fps": fps, "frames": motion.num_frames, "method": motion.method, "seed": motion.seed,
            "sampling": dataclasses.asdict(motion.sampling),
            "segments": [dataclasses.asdict(segment) for segment in motion.segments],
        }
        (staging / "segments.json").write_text(json.dumps(summary, indent=2) + "\n")
        if gif:
            from t2lm_jax.render import render_gif

            render_gif(motion.joints, staging / "motion.gif", fps=fps,
                       segments=[(s.text, s.start, s.end) for s in motion.segments])
    return out
