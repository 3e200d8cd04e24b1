"""A ready-to-use text-motion evaluator: weights, its motion normalisation and its word vectors together.

An evaluator folder (written by `save_evaluator`, e.g. WORKDIR/evaluator/ of a `t2lm train` run of the
evaluator stage) holds:

  evaluator.safetensors, evaluator_config.json   the three encoders (`t2lm_jax.evaluator.convert.save_flax_evaluator`)
  mean.npy, std.npy                              [dim_pose] float32: the evaluator normalisation
                                                 (the dataset's Mean and `evaluator_std(Std)`)
  words.json, vectors.npy                        the word vectors (`t2lm_jax.evaluator.static_vectors`)
  info.json                                      what it was trained on (free-form JSON object)

`load_evaluator(folder)` returns an `Evaluator`; `Evaluator.from_official(...)` builds one from the official
PyTorch checkpoint, GloVe folder and meta folder instead.
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path
from typing import Any, Mapping, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from t2lm_jax.errors import T2LMError
from t2lm_jax.files import read_json, read_npy
from t2lm_jax.evaluator.convert import load_flax_evaluator, load_official_evaluator, save_flax_evaluator
from t2lm_jax.evaluator.model import EvaluatorConfig, embed_motions, embed_texts
from t2lm_jax.evaluator.static_vectors import load_word_vectors, save_word_vectors
from t2lm_jax.evaluator.word_vectors import WordVectorizer

MEAN_FILE = "mean.npy"
STD_FILE = "std.npy"
INFO_FILE = "info.json"
MAX_MOTION_LENGTH = 196  # frames; the official pipelines zero-pad every motion to this length
DEFAULT_BATCH = 32  # rows per compiled call (the R-precision pool size)

__all__ = ["Evaluator", "load_evaluator", "save_evaluator", "MEAN_FILE", "STD_FILE", "INFO_FILE"]


# The evaluator trained on the starter corpus (`t2lm train --config=evaluator:demo`),
# shipped with the package: its word vectors cover the starter corpus' vocabulary only.
STARTER_EVALUATOR_DIR = Path(__file__).resolve().parents[1] / "assets" / "starter_evaluator"


def _check_stat(array: np.ndarray, dim: int, what: str) -> np.ndarray:
    array = np.asarray(array)
    if array.shape != (dim,) or not np.issubdtype(array.dtype, np.floating):
        raise T2LMError(f"{what}: expected a float array of shape ({dim},), got {array.dtype} {array.shape}")
    if not np.all(np.isfinite(array)):
        raise T2LMError(f"{what}: contains NaN or infinite values")
    return array.astype(np.float32)


@dataclasses.dataclass(frozen=True, eq=False)
class Evaluator:
    """Guo et al.'s evaluator with everything needed to embed raw motions and caption tokens.

    config: the widths. params: {"text_encoder", "motion_encoder", "movement_encoder"} (device arrays).
    mean, std: [dim_pose] evaluator normalisation. vectorizer: the word vectors (dim = config.dim_word).
    info: what it was trained on. batch_size: rows per compiled call (inputs are padded to a multiple of it,
    so any number of rows costs one compilation per motion length bucket). max_motion_length: motions are
    zero-padded (after normalisation) to at least this many frames, as the official pipelines do.
    """

    config: EvaluatorConfig
    params: Mapping[str, Any]
    mean: np.ndarray
    std: np.ndarray
    vectorizer: WordVectorizer
    info: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    batch_size: int = DEFAULT_BATCH
    max_motion_length: int = MAX_MOTION_LENGTH

    def __post_init__(self):
        dim = self.config.dim_pose
        object.__setattr__(self, "mean", _check_stat(self.mean, dim, "evaluator mean"))
        std = _check_stat(self.std, dim, "evaluator std")
        if np.any(std <= 0):
            raise T2LMError(f"evaluator std: entry {int(np.argmax(std <= 0))} is not > 0")
        object.__setattr__(self, "std", std)
        if self.vectorizer.dim != self.config.dim_word:
            raise T2LMError(f"evaluator: word vectors are {self.vectorizer.dim}-d, the text encoder expects "
                            f"dim_word={self.config.dim_word}")
        if int(self.batch_size) < 1 or int(self.max_motion_length) < self.config.unit_length:
            raise T2LMError(f"evaluator: batch_size={self.batch_size} must be >= 1 and max_motion_length="
                            f"{self.max_motion_length} >= unit_length={self.config.unit_length}")
        object.__setattr__(self, "params", jax.tree.map(jnp.asarray, dict(self.params)))
        object.__setattr__(self, "info", dict(self.info))

    @property
    def dim(self) -> int:
        """Size of the embeddings (dim_coemb_hidden, 512 officially)."""
        return self.config.dim_coemb_hidden

    def normalize(self, raw_features: np.ndarray) -> np.ndarray:
        """(raw - mean) / std, float32, any leading shape [..., dim_pose]."""
        return ((np.asarray(raw_features, np.float32) - self.mean) / self.std).astype(np.float32)

    def embed_motions(self, raw_features: np.ndarray, lengths: Sequence[int] | np.ndarray) -> np.ndarray:
        """Motion embeddings [B, dim] of raw (unnormalised) features [B, T, dim_pose] with valid lengths [B].

        Frames past a length are ignored (zeroed after normalisation, as the reference zero-pads); motions are
        padded to max(T, max_motion_length) frames; the motion encoder runs length // unit_length steps.
        """
        raw_features = np.asarray(raw_features)
        lengths = np.asarray(lengths)
        if raw_features.ndim != 3 or raw_features.shape[-1] != self.config.dim_pose:
            raise T2LMError(f"evaluator: motions must be [B, T, {self.config.dim_pose}], got {raw_features.shape}")
        batch, frames, _ = raw_features.shape
        if lengths.shape != (batch,) or not np.issubdtype(lengths.dtype, np.integer):
            raise T2LMError(f"evaluator: lengths must be {batch} integers, got {lengths.dtype} {lengths.shape}")
        if batch and (lengths.min() < self.config.unit_length or lengths.max() > frames):
            raise T2LMError(f"evaluator: motion lengths must lie in [{self.config.unit_length}, {frames}] frames, "
                            f"got {lengths.tolist()}")
        if batch == 0:
            return np.zeros((0, self.dim), np.float32)
        padded_frames = max(frames, self.max_motion_length)
        motions = np.zeros((batch, padded_frames, self.config.dim_pose), np.float32)
        motions[:, :frames] = self.normalize(raw_features)
        motions[np.arange(padded_frames)[None, :] >= lengths[:, None]] = 0.0
        return self._chunked(lambda part_m, part_l: embed_motions(self.config, self.params, part_m, part_l),
                             motions, lengths.astype(np.int32))

    def embed_captions(self, captions: Sequence[Sequence[str]]) -> np.ndarray:
        """Text embeddings [B, dim] of captions given as ``word/POS`` token sequences (HumanML3D's tokens)."""
        if isinstance(captions, str) or any(isinstance(tokens, str) for tokens in captions):
            raise T2LMError("evaluator: captions must be a list of token sequences ('word/POS' strings)")
        if not len(captions):
            return np.zeros((0, self.dim), np.float32)
        word_embs, pos_onehot, sent_lens = self.vectorizer.encode_captions(captions, self.config.max_text_len)
        return self._chunked(lambda w, p, s: embed_texts(self.config, self.params, w, p, s),
                             word_embs, pos_onehot, sent_lens)

    def _chunked(self, fn, *arrays) -> np.ndarray:
        """fn over rows in chunks of batch_size (the last chunk padded by repeating its last row)."""
        size = int(self.batch_size)
        total = arrays[0].shape[0]
        outputs = []
        for start in range(0, total, size):
            parts = [array[start:start + size] for array in arrays]
            count = parts[0].shape[0]
            if count < size:
                parts = [np.concatenate([part, np.repeat(part[-1:], size - count, axis=0)]) for part in parts]
            outputs.append(np.asarray(fn(*parts))[:count])
        return np.concatenate(outputs).astype(np.float32)

    def save(self, folder: str | os.PathLike) -> Path:
        """Writes this evaluator as an evaluator folder (see the module docstring); returns the folder."""
        return save_evaluator(folder, self.config, self.params, self.mean, self.std, self.vectorizer, self.info)

    @classmethod
    def from_official(cls, checkpoint_path: str | os.PathLike, glove_folder: str | os.PathLike,
                      meta_folder: str | os.PathLike, *, allow_pickle: bool = False, **kwargs) -> "Evaluator":
        """The official evaluator: its torch checkpoint (`load_official_evaluator`), the GloVe ``our_vab_*``
        folder (`WordVectorizer.from_folder`) and the meta folder with its mean.npy / std.npy (already the
        evaluator normalisation, e.g. checkpoints/t2m/Comp_v6_KLD01/meta)."""
        config, params = load_official_evaluator(checkpoint_path, allow_pickle=allow_pickle)
        vectorizer = WordVectorizer.from_folder(glove_folder)
        mean, std = _read_stats(Path(meta_folder), config.dim_pose)
        info = {"source": "official", "checkpoint": str(Path(checkpoint_path).absolute()),
                "glove_folder": str(Path(glove_folder).absolute()),
                "meta_folder": str(Path(meta_folder).absolute())}
        return cls(config, params, mean, std, vectorizer, info, **kwargs)


def _read_stats(folder: Path, dim: int) -> tuple[np.ndarray, np.ndarray]:
    stats = []
    for name in (MEAN_FILE, STD_FILE):
        path = folder / name
        if not path.is_file():
            raise T2LMError(f"evaluator normalisation {path} does not exist")
        array = read_npy(path, "evaluator normalisation")
        stats.append(_check_stat(array, dim, str(path)))
    return stats[0], stats[1]


def save_evaluator(folder: str | os.PathLike, config: EvaluatorConfig, params: Mapping[str, Any],
                   mean: np.ndarray, std: np.ndarray, vectorizer: WordVectorizer,
                   info: Mapping[str, Any] | None = None) -> Path:
    """Writes an evaluator folder at `folder` (created if missing; files in it are replaced). Returns it."""
    folder = Path(folder)
    mean = _check_stat(mean, config.dim_pose, "evaluator mean")
    std = _check_stat(std, config.dim_pose, "evaluator std")
    if vectorizer.dim != config.dim_word:
        raise T2LMError(f"evaluator folder {folder}: word vectors are {vectorizer.dim}-d, the config has "
                        f"dim_word={config.dim_word}")
    save_flax_evaluator(folder, config, jax.device_get(params))
    np.save(folder / MEAN_FILE, mean, allow_pickle=False)
    np.save(folder / STD_FILE, std, allow_pickle=False)
    save_word_vectors(folder, vectorizer)
    (folder / INFO_FILE).write_text(json.dumps(dict(info or {}), indent=2, sort_keys=True, default=str) + "\n")
    return folder


def load_evaluator(folder: str | os.PathLike, **kwargs) -> Evaluator:
    """The `Evaluator` stored in an evaluator folder; keyword arguments go to `Evaluator` (batch_size, ...)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise T2LMError(f"evaluator folder {folder} does not exist")
    config, params = load_flax_evaluator(folder)
    mean, std = _read_stats(folder, config.dim_pose)
    vectorizer = load_word_vectors(folder)
    info_path = folder / INFO_FILE
    info: dict = {}
    if info_path.is_file():
        info = read_json(info_path, "evaluator info")
    return Evaluator(config, params, mean, std, vectorizer, info, **kwargs)
