"""A trained T2LM model as one folder: VQ-VAE + text-to-code weights, their configs, the feature normalisation
and the name of the frozen text backbone. What `t2lm generate --model=DIR` reads (the bundled demo model is
one of these).

    DIR/model.json            format, configs, text backbone, trained frame range, provenance
    DIR/vqvae.safetensors     "params/..." (encoder, decoder, ...), "codebooks" [K, C, d/K],
                              "normalization/mean", "normalization/std" [D]
    DIR/text2code.safetensors "params/..." of `Text2Code`
    DIR/captions.safetensors  optional: the caption index of what the model knows
                              (`t2lm_jax.models.caption_index`), read on first use

Weights are float32 safetensors keyed by '/'-joined pytree paths; configs are the frozen dataclasses as JSON.
A folder is written into a temporary sibling and renamed into place, so a failed save leaves nothing behind.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import os
from pathlib import Path
from typing import Any, Mapping

import jax
import numpy as np
from flax import traverse_util
from safetensors.numpy import load_file, save_file

from t2lm_jax.errors import T2LMError, first_line, warn_line
from t2lm_jax.files import json_shown, read_json, staged_folder
from t2lm_jax.models.configs import config_from_mapping
from t2lm_jax.decode import MotionDecoder
from t2lm_jax.models.quantizer import QuantizerConfig, codes_to_latents, latents_to_codes
from t2lm_jax.models.text2code import Text2CodeConfig, init_text2code
from t2lm_jax.models.vqvae import VQVAE, Decoder, VQVAEConfig
from t2lm_jax.sampler import CodeSampler

BUNDLE_FORMAT = "t2lm_jax.model/1"
MODEL_FILE = "model.json"
VQVAE_FILE = "vqvae.safetensors"
TEXT2CODE_FILE = "text2code.safetensors"
QUALITY_FILE = "quality_reference.json"  # optional: the training data's transition-quality levels


@dataclasses.dataclass(frozen=True, eq=False)
class T2LMModel:
    """Everything needed to turn sentences and lengths into motion, as bound objects that own their arrays.

    decoder: the `MotionDecoder` (VQ-VAE decoder params, codebooks, transition vectors, mean / std).
    sampler: the `CodeSampler` (text-to-code config and params). vqvae / encoder_params: the VQ-VAE's
    description (configs, what model.json records) and its encoder weights (for reconstruction checks;
    generation does not need them). text_backbone: a `t2lm_jax.text.select` spec ("minilm", "clip:FOLDER").
    min_frames / max_frames: the window lengths the text-to-code model was trained on (multiples of l).
    info: provenance (free-form JSON). fingerprint: the SHA-256 of the model folder's three files as
    `load_model` read them ("" for a model built in memory): what an edited motion checks it is edited with.
    quality_reference: `motion.quality.reference_levels` of the training data (QUALITY_FILE, optional): what
    every generated transition is compared with.
    """

    vqvae: VQVAE
    encoder_params: Any
    decoder: MotionDecoder
    sampler: CodeSampler
    text_backbone: str
    min_frames: int
    max_frames: int
    info: dict = dataclasses.field(default_factory=dict)
    fingerprint: str = ""
    quality_reference: dict | None = None
    folder: Path | None = None  # where `load_model` read it (None for a model built in memory)
    captions: Any = None  # a `CaptionIndex` held in memory (export writes it); else read from `folder`

    @functools.cached_property
    def caption_index(self):
        """The model's `CaptionIndex` (its folder's captions.safetensors, read on first use), or None."""
        if self.captions is not None or self.folder is None:
            return self.captions
        from t2lm_jax.models.caption_index import read_caption_index

        return read_caption_index(self.folder, self.text_backbone, self.info.get("text_weights_sha256"))

    @classmethod
    def of(cls, vqvae: VQVAE, params, extra, mean, std, text2code: Text2CodeConfig, text2code_params,
           text_backbone: str, min_frames: int, max_frames: int, info: dict | None = None) -> "T2LMModel":
        """A model from a training run's arrays: the VQ-VAE's (params, extra) as training keeps them (where
        the codebooks live is settled here, once) and the text-to-code params."""
        return cls(vqvae, params["encoder"], MotionDecoder.of(vqvae, params, extra, mean, std),
                   CodeSampler(text2code, text2code_params), text_backbone, int(min_frames), int(max_frames),
                   dict(info or {}))

    @property
    def frames_per_code(self) -> int:
        return self.decoder.frames_per_code

    @property
    def joints_num(self) -> int:
        return (self.decoder.config.input_dim + 1) // 12

    @property
    def mean(self) -> np.ndarray:
        return self.decoder.mean

    @property
    def std(self) -> np.ndarray:
        return self.decoder.std

    def reconstruct(self, normalized: jax.Array) -> jax.Array:
        """Normalised features [B, T, D] encoded to codes and decoded again (T a multiple of l)."""
        latents = self.vqvae.encode_latents({"encoder": self.encoder_params}, normalized)
        codes = latents_to_codes(latents, self.decoder.codebooks)
        return Decoder(self.decoder.config).apply({"params": self.decoder.params},
                                                  codes_to_latents(codes, self.decoder.codebooks))


def _flatten(tree: Mapping, prefix: str) -> dict[str, np.ndarray]:
    flat = traverse_util.flatten_dict(jax.device_get(dict(tree)), sep="/")
    return {f"{prefix}/{key}": np.ascontiguousarray(np.asarray(value, np.float32)) for key, value in flat.items()}


def _read_tensors(path: Path) -> dict[str, np.ndarray]:
    """The tensors of a safetensors file; T2LMError naming the file when it is missing, truncated or not one."""
    try:
        return load_file(str(path))
    except FileNotFoundError:
        raise T2LMError(f"{path.parent}: {path.name} is missing") from None
    except Exception as error:  # noqa: BLE001 - safetensors raises its own error types for damaged files
        raise T2LMError(f"{path} cannot be read as safetensors ({first_line(error, limit=None)}); the file is "
                        f"damaged or truncated") from None


def _check_shapes(flat: Mapping[str, np.ndarray], expected, prefix: str, path: Path, what: str) -> None:
    """T2LMError naming the tensor unless `flat` ("prefix/..." keys) holds exactly the leaves of the pytree of
    ShapeDtypeStructs `expected`, shape for shape (model.json and the weights must describe the same model)."""
    want = {f"{prefix}/{key}": tuple(leaf.shape)
            for key, leaf in traverse_util.flatten_dict(dict(expected), sep="/").items()}
    have = {key: tuple(value.shape) for key, value in flat.items() if key.startswith(prefix + "/")}
    missing, unexpected = sorted(set(want) - set(have)), sorted(set(have) - set(want))
    if missing or unexpected:
        detail = (f"missing {missing[0]}" if missing else f"unexpected {unexpected[0]}") + (
            f" ({len(missing)} missing, {len(unexpected)} unexpected tensors)")
        raise T2LMError(f"{path}: the tensors do not match the {what} that model.json describes: {detail}")
    for key, shape in sorted(want.items()):
        if have[key] != shape:
            raise T2LMError(f"{path}: tensor {key} has shape {list(have[key])} but model.json's {what} needs "
                            f"{list(shape)}")


def _unflatten(flat: Mapping[str, np.ndarray], prefix: str) -> dict:
    start = prefix + "/"
    inner = {key[len(start):]: jax.device_put(value) for key, value in flat.items() if key.startswith(start)}
    return traverse_util.unflatten_dict(inner, sep="/")


def _vqvae_to_json(vqvae: VQVAE) -> dict:
    values = {field.name: getattr(vqvae, field.name) for field in dataclasses.fields(vqvae)}
    return {name: dataclasses.asdict(value) if dataclasses.is_dataclass(value) else value
            for name, value in values.items()}


def _vqvae_from_json(values: Mapping, where: str) -> VQVAE:
    sections = {"vqvae": values}
    if isinstance(values, dict):
        sections.update({"vqvae.model": values.get("model"), "vqvae.quantizer": values.get("quantizer")})
    for key, value in sections.items():
        if not isinstance(value, dict):
            raise T2LMError(f"{where}: bad VQ-VAE config ({key} must be a JSON object, got {json_shown(value)})")
    values = dict(values)
    try:
        values["model"] = VQVAEConfig.from_mapping(values["model"])
        values["quantizer"] = config_from_mapping(QuantizerConfig, values["quantizer"], "quantizer")
        return config_from_mapping(VQVAE, values, "VQ-VAE bundle")
    except (KeyError, TypeError, ValueError, T2LMError) as error:  # T2LMError is a ValueError
        raise T2LMError(f"{where}: bad VQ-VAE config ({first_line(error)})") from None


# Loop counts a model.json may ask for: building the expected shapes traces every layer, so a count no trained
# model has (num_layers=10**9) would hang the load. Far above any model of the paper's family (3-18 layers,
# 2-3 down levels, residual stacks of depth 3).
MAX_LAYERS, MAX_DOWN_LEVELS = 64, 16


def _check_sizes(vqvae: VQVAE, text2code: Text2CodeConfig, where: str) -> None:
    counts = {"vqvae.model.depth": (vqvae.model.depth, MAX_LAYERS),
              "vqvae.model.down_levels": (vqvae.model.down_levels, MAX_DOWN_LEVELS),
              "text2code.h1.num_layers": (text2code.h1.num_layers, MAX_LAYERS),
              "text2code.h2.num_layers": (text2code.h2.num_layers, MAX_LAYERS)}
    for name, (value, limit) in counts.items():
        if value > limit:
            raise T2LMError(f"{where}: {name}={value} is more than a model folder may hold ({limit})")


@functools.lru_cache(maxsize=8)
def _expected_shapes(vqvae: VQVAE, text2code: Text2CodeConfig):
    """(VQ-VAE params, VQ-VAE extra, text-to-code params) as ShapeDtypeStructs: what the configs build."""
    from t2lm_jax.programs import output_shapes

    key = jax.ShapeDtypeStruct((2,), np.uint32)  # a PRNGKey's
    params, extra = output_shapes("bundle.vqvae_init", VQVAE.init, (vqvae, key), static_argnums=(0,))
    text2code_params = output_shapes("bundle.text2code_init", init_text2code, (text2code, key),
                                     static_argnums=(0,))["params"]
    return params, extra, text2code_params, vqvae.codebooks(params, extra).shape


# No trained weight, codebook entry or feature statistic comes near this (the demo model's largest is ~64); a
# flipped exponent bit does (0.05 becomes ~1.7e37), and decoding with it overflows to NaN motion.
MAX_ABS_VALUE = 1e6


def _check_values(arrays: Mapping[str, np.ndarray], path: Path) -> None:
    """T2LMError naming the tensor unless every tensor is float32 and finite with |value| <= MAX_ABS_VALUE (a
    bit flipped in the data shows here)."""
    for key, value in sorted(arrays.items()):
        if value.dtype != np.float32:
            raise T2LMError(f"{path}: tensor {key} is {value.dtype}; a model folder holds float32 tensors")
        bad = ~(np.abs(value) <= MAX_ABS_VALUE)  # NaN compares False
        if bad.any():
            index = tuple(int(i) for i in np.argwhere(bad)[0])
            raise T2LMError(f"{path}: tensor {key} holds {value[index]} at index {index} (NaN, infinite or beyond "
                            f"±{MAX_ABS_VALUE:g}); the file is damaged")


def _frame_range(description: dict, vqvae: VQVAE, text2code: Text2CodeConfig, where: str) -> tuple[int, int]:
    """(min_frames, max_frames) of model.json's "frames": multiples of l within what the model can sample."""
    step, longest = vqvae.model.frames_per_code, text2code.max_code_len * vqvae.model.frames_per_code
    frames = description.get("frames", {})
    if not isinstance(frames, dict):
        raise T2LMError(f"{where}: frames must be a JSON object {{min, max, per_code}}, got {json_shown(frames)}")
    values = {"min": frames.get("min", step), "max": frames.get("max", longest),
              "per_code": frames.get("per_code", step)}
    for name, value in values.items():
        if not isinstance(value, int) or isinstance(value, bool):
            raise T2LMError(f"{where}: frames.{name} must be an integer, got {json_shown(value)}")
    if values["per_code"] != step:
        raise T2LMError(f"{where}: frames.per_code={values['per_code']} but the VQ-VAE has {step} frames per code")
    low, high = values["min"], values["max"]
    if not (step <= low <= high <= longest and low % step == 0 and high % step == 0):
        raise T2LMError(f"{where}: frames min={low}, max={high} must be multiples of {step} with {step} <= min <= "
                        f"max <= {longest} (max_code_len {text2code.max_code_len} codes of {step} frames)")
    return low, high


def save_model(model: T2LMModel, folder: str | os.PathLike, overwrite: bool = False) -> Path:
    """Writes `model` as a model folder (see the module docstring); returns the folder."""
    folder = Path(folder)
    decoder = model.decoder
    vqvae_params = {"encoder": model.encoder_params, "decoder": decoder.params}
    if decoder.transition is not None:
        vqvae_params["transition"] = decoder.transition
    vqvae_arrays = _flatten(vqvae_params, "params")
    vqvae_arrays["codebooks"] = np.asarray(decoder.codebooks, np.float32)
    vqvae_arrays["normalization/mean"] = np.asarray(decoder.mean, np.float32)
    vqvae_arrays["normalization/std"] = np.asarray(decoder.std, np.float32)
    description = {
        "format": BUNDLE_FORMAT,
        "vqvae": _vqvae_to_json(model.vqvae),
        "text2code": dataclasses.asdict(model.sampler.config),
        "text_backbone": model.text_backbone,
        "frames": {"min": int(model.min_frames), "max": int(model.max_frames),
                   "per_code": model.frames_per_code},
        "info": model.info,
    }
    with staged_folder(folder, overwrite, what="model folder") as staging:
        save_file(vqvae_arrays, str(staging / VQVAE_FILE))
        save_file(_flatten(model.sampler.params, "params"), str(staging / TEXT2CODE_FILE))
        (staging / MODEL_FILE).write_text(json.dumps(description, indent=2, sort_keys=True) + "\n")
        if model.quality_reference is not None:
            (staging / QUALITY_FILE).write_text(json.dumps(model.quality_reference, indent=2) + "\n")
        if model.captions is not None:
            from t2lm_jax.models.caption_index import INDEX_FILE

            model.captions.save(staging / INDEX_FILE)
    return folder


def load_model(folder: str | os.PathLike) -> T2LMModel:
    """The model in a folder written by `save_model`: T2LMError (one line naming the file) for a file missing, a
    model.json that is not the format's (wrong types, missing or unknown config keys, sizes no model has, a frame
    range the model cannot sample), a tensor file that is damaged (truncated, not safetensors, a dtype other
    than float32, NaN or infinite values) or that does not match model.json, tensor for tensor."""
    folder = Path(folder)
    description_path = folder / MODEL_FILE
    where = str(description_path)
    if not description_path.is_file():
        raise T2LMError(f"{folder}: not a model folder ({description_path} does not exist)")
    description = read_json(description_path, "model description")
    if description.get("format") != BUNDLE_FORMAT:
        raise T2LMError(f"{description_path}: format {description.get('format')!r}, expected {BUNDLE_FORMAT!r}")
    for name in (VQVAE_FILE, TEXT2CODE_FILE):
        if not (folder / name).is_file():
            raise T2LMError(f"{folder}: {name} is missing")
    vqvae = _vqvae_from_json(description.get("vqvae"), where)
    if not isinstance(description.get("text2code"), dict):
        raise T2LMError(f"{where}: bad text2code config (text2code must be a JSON object, got "
                        f"{json_shown(description.get('text2code'))})")
    try:
        text2code = Text2CodeConfig.from_mapping(description["text2code"])
    except (KeyError, TypeError, ValueError) as error:  # T2LMError (a bad value) is a ValueError
        raise T2LMError(f"{where}: bad text2code config ({first_line(error)})") from None
    _check_sizes(vqvae, text2code, where)
    text_backbone = description.get("text_backbone", "minilm")
    try:
        from t2lm_jax.text.select import parse_backbone_spec

        parse_backbone_spec(text_backbone)
    except T2LMError as error:
        raise T2LMError(f"{where}: text_backbone: {error}") from None
    info = description.get("info", {})
    if not isinstance(info, dict):
        raise T2LMError(f"{where}: info must be a JSON object, got {json_shown(info)}")
    min_frames, max_frames = _frame_range(description, vqvae, text2code, where)
    try:
        expected_params, _, expected_text2code, books = _expected_shapes(vqvae, text2code)
    except Exception as error:  # noqa: BLE001 - tracing a config no model has fails in many ways (sizes overflow)
        raise T2LMError(f"{where}: the configs describe no model that can be built ({first_line(error)})") from None
    vqvae_arrays = _read_tensors(folder / VQVAE_FILE)
    for key in ("codebooks", "normalization/mean", "normalization/std"):
        if key not in vqvae_arrays:
            raise T2LMError(f"{folder / VQVAE_FILE}: has no tensor {key!r}")
    _check_shapes(vqvae_arrays, {k: v for k, v in expected_params.items() if k != "codebooks"}, "params",
                  folder / VQVAE_FILE, "VQ-VAE")
    dim = vqvae.model.input_dim
    for key, shape in (("codebooks", books), ("normalization/mean", (dim,)), ("normalization/std", (dim,))):
        if tuple(vqvae_arrays[key].shape) != tuple(shape):
            raise T2LMError(f"{folder / VQVAE_FILE}: tensor {key} has shape {list(vqvae_arrays[key].shape)} but "
                            f"model.json's VQ-VAE needs {list(shape)}")
    _check_values(vqvae_arrays, folder / VQVAE_FILE)
    if not (vqvae_arrays["normalization/std"] > 0).all():
        entry = int(np.argmax(vqvae_arrays["normalization/std"] <= 0))
        raise T2LMError(f"{folder / VQVAE_FILE}: normalization/std entry {entry} is "
                        f"{vqvae_arrays['normalization/std'][entry]}, every std must be > 0")
    text2code_arrays = _read_tensors(folder / TEXT2CODE_FILE)
    _check_shapes(text2code_arrays, expected_text2code, "params", folder / TEXT2CODE_FILE, "text-to-code model")
    _check_values(text2code_arrays, folder / TEXT2CODE_FILE)
    params = _unflatten(vqvae_arrays, "params")
    transition = params.get("transition") if vqvae.transition_latents else None
    decoder = MotionDecoder(vqvae.model, params["decoder"], jax.device_put(vqvae_arrays["codebooks"]),
                            np.asarray(vqvae_arrays["normalization/mean"], np.float32),
                            np.asarray(vqvae_arrays["normalization/std"], np.float32), transition)
    text2code_params = _unflatten(text2code_arrays, "params")
    return T2LMModel(vqvae=vqvae, encoder_params=params["encoder"], decoder=decoder,
                     sampler=CodeSampler(text2code, text2code_params), text_backbone=text_backbone,
                     min_frames=min_frames, max_frames=max_frames, info=info, fingerprint=model_fingerprint(folder),
                     quality_reference=read_quality_reference(folder), folder=folder)


def read_quality_reference(folder: str | os.PathLike) -> dict | None:
    """The QUALITY_FILE of a model folder (`motion.quality.reference_levels`), or None without one.

    The file is derived data (the training data's levels, `experiments/quality_reference.py` writes it again): one
    that cannot be read (not UTF-8 JSON, cut short, random bytes, not an object) or lacks a finite p99 level for a
    boundary measure is treated as missing, with one warning line (a RuntimeWarning) naming the file and how to
    rebuild it; the model then reports its boundaries without the data's levels."""
    import math

    from t2lm_jax.motion.quality import BOUNDARY_MEASURES

    path = Path(folder) / QUALITY_FILE
    if not path.is_file():
        return None

    def damaged(problem: str) -> None:
        warn_line(f"{problem}; the boundaries are reported without the data's levels (rebuild it: python3 "
                  f"experiments/quality_reference.py --model {folder} --data DATA)", __name__)

    try:
        reference = read_json(path, "quality reference")
    except T2LMError as error:
        damaged(str(error))
        return None

    def level(name):
        value = reference[name].get("p99") if isinstance(reference.get(name), dict) else None
        return value if isinstance(value, (int, float)) and not isinstance(value, bool) else None

    missing = [name for name in BOUNDARY_MEASURES if level(name) is None or not math.isfinite(level(name))]
    if missing:
        damaged(f"quality reference {path} has no finite p99 level for {', '.join(missing)}")
        return None
    return reference


def model_fingerprint(folder: str | os.PathLike) -> str:
    """SHA-256 (hex) over a model folder's model.json and its two tensor files, in that order."""
    digest = hashlib.sha256()
    for name in (MODEL_FILE, VQVAE_FILE, TEXT2CODE_FILE):
        with open(Path(folder) / name, "rb") as file:
            for block in iter(lambda: file.read(1 << 20), b""):
                digest.update(block)
    return digest.hexdigest()
