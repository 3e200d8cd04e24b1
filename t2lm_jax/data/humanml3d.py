"""Reading and writing dataset folders in the HumanML3D layout (20 fps).

A folder holds:
  new_joint_vecs/ID.npy   [T, D] features, D = 4 + 9(J-1) + 3J + 4 (263 for J=22, 251 for KIT's 21)
  new_joints/ID.npy       [T, J, 3] joint positions (optional for reading)
  texts/ID.txt            one caption per line: ``caption#word/POS word/POS ...#start#end`` (seconds;
                          ``0.0#0.0`` is the whole clip, else frames [int(start*20), int(end*20)))
  SPLIT.txt               one ID per line (train, val, test, train_val, all, or any other name)
  Mean.npy, Std.npy       [D] feature statistics (HumanML3D's cal_mean_variance)

`HumanML3DDataset` keeps the entry rules of Guo et al.'s Text2MotionDataset (also T2M-GPT's): a motion is
used if min_motion_len <= T < max_motion_len; a caption with a non-zero start/end makes its own entry
from that frame range (same length rule); whole-clip captions share the motion's entry. Fetching picks a
caption at random and a random window of min(T, max_motion_length) frames rounded down to a multiple of
unit_length. Randomness comes only from the numpy Generator passed in.
"""

from __future__ import annotations

import dataclasses
import os
import re
from pathlib import Path
from typing import Iterable, Iterator, Mapping, Optional, Sequence, Union

import numpy as np

from t2lm_jax.data.captions import (FPS, Caption, check_captions, parse_text_line, read_texts, split_token,
                                     token_pos_tags, token_words, write_texts)
from t2lm_jax.errors import T2LMError
from t2lm_jax.files import atomic_write, check_output_folder, load_npy, staged_folder, write_bytes_atomic
from t2lm_jax.motion.mocap import check_finite
from t2lm_jax.motion.representation import FeatureLayout

MOTION_DIR = "new_joint_vecs"
JOINTS_DIR = "new_joints"
TEXT_DIR = "texts"
MEAN_FILE = "Mean.npy"
STD_FILE = "Std.npy"
STANDARD_SPLITS = ("train", "val", "test", "train_val", "all")

PathLike = Union[str, os.PathLike]

_ID_RE = re.compile(r"^[A-Za-z0-9_\-][A-Za-z0-9_.\-]*$")


def _feature_dim(joints_num: int) -> int:
    joints_num = int(joints_num)
    if joints_num < 2:
        raise T2LMError(f"joints_num must be at least 2, got {joints_num}")
    return FeatureLayout(joints_num).dim


def default_min_motion_len(joints_num: int) -> int:
    """40 frames for HumanML3D (22 joints), 24 for KIT-ML (21 joints), as in the reference loader."""
    return 40 if int(joints_num) == 22 else 24


# ----------------------------------------------------------------------------------------------------
# Paths, splits, motions, statistics
# ----------------------------------------------------------------------------------------------------


def motion_path(root: PathLike, motion_id: str) -> Path:
    return Path(root) / MOTION_DIR / f"{motion_id}.npy"


def joints_path(root: PathLike, motion_id: str) -> Path:
    return Path(root) / JOINTS_DIR / f"{motion_id}.npy"


def text_path(root: PathLike, motion_id: str) -> Path:
    return Path(root) / TEXT_DIR / f"{motion_id}.txt"


def split_path(root: PathLike, split: str) -> Path:
    if not split or not _ID_RE.match(split):
        raise T2LMError(f"split name {split!r} must be a plain name such as 'train'")
    return Path(root) / f"{split}.txt"


def _check_id(motion_id: str, where: str) -> None:
    if not isinstance(motion_id, str) or not _ID_RE.match(motion_id):
        raise T2LMError(
            f"{where}: motion ID {motion_id!r} must be letters, digits, '_', '-' or '.' (not first)"
        )


def split_or_all_ids(root: PathLike, split: str) -> list[str]:
    """IDs of `split`; split "all" without an all.txt means every motion in new_joints/."""
    root = Path(root)
    if not root.is_dir():
        raise T2LMError(f"{root}: no such dataset folder")
    if split_path(root, split).is_file():
        return read_split(root, split)
    if split == "all":
        ids = sorted(p.stem for p in (root / JOINTS_DIR).glob("*.npy"))
        if not ids:
            raise T2LMError(f"{root / JOINTS_DIR}: no joint files (.npy)")
        return ids
    raise T2LMError(f"{split_path(root, split)}: split file not found")


def read_split(root: PathLike, split: str) -> list[str]:
    """The IDs listed in ROOT/SPLIT.txt, in file order (blank lines skipped)."""
    path = split_path(root, split)
    try:
        lines = path.read_text(encoding="utf-8-sig").splitlines()  # a byte-order mark is not part of an ID
    except FileNotFoundError:
        raise T2LMError(f"{path}: split file not found") from None
    except (OSError, UnicodeDecodeError) as error:
        raise T2LMError(f"{path}: cannot read split file ({error})") from None
    ids, seen = [], set()
    for lineno, line in enumerate(lines, start=1):
        motion_id = line.strip()
        if not motion_id:
            continue
        _check_id(motion_id, f"{path}:{lineno}")
        if motion_id in seen:
            raise T2LMError(f"{path}:{lineno}: motion ID {motion_id!r} is listed twice")
        seen.add(motion_id)
        ids.append(motion_id)
    return ids


def write_split(root: PathLike, split: str, ids: Sequence[str]) -> None:
    """Writes ROOT/SPLIT.txt, one ID per line (atomically)."""
    path = split_path(root, split)
    _check_split_ids(ids, str(path))
    write_bytes_atomic(path, "".join(f"{i}\n" for i in ids).encode("utf-8"))


def _check_split_ids(ids: Sequence[str], where: str) -> None:
    if isinstance(ids, str):
        raise T2LMError(f"{where}: expected a list of motion IDs, got a string")
    seen = set()
    for motion_id in ids:
        _check_id(motion_id, where)
        if motion_id in seen:
            raise T2LMError(f"{where}: motion ID {motion_id!r} is listed twice")
        seen.add(motion_id)


def _load_npy(path: Path, what: str) -> np.ndarray:
    try:
        return load_npy(path)
    except FileNotFoundError:
        raise T2LMError(f"{path}: {what} file not found") from None
    except (OSError, ValueError, EOFError) as error:
        raise T2LMError(f"{path}: cannot read {what} ({error})") from None


def _check_float32_range(array: np.ndarray, where: str) -> None:
    """Raises T2LMError naming `where` if a (finite) value of `array` would be Inf as float32 (1e300 in a
    float64 file)."""
    if array.dtype.itemsize > 4:
        beyond = np.abs(array) > np.finfo(np.float32).max
        if beyond.any():
            bad = tuple(int(i) for i in np.argwhere(beyond)[0])
            raise T2LMError(f"{where}: value {float(array[bad]):g} at index {bad} is beyond float32's range")


def check_features(features: np.ndarray, joints_num: int, where: str) -> np.ndarray:
    """Returns `features` as an array after checking [T, D] shape, D for `joints_num`, and finiteness."""
    features = np.asarray(features)
    dim = _feature_dim(joints_num)
    if features.ndim != 2:
        raise T2LMError(f"{where}: features must be 2-D [T, {dim}], got shape {features.shape}")
    if features.shape[1] != dim:
        raise T2LMError(
            f"{where}: features have width {features.shape[1]}, expected {dim} for {joints_num} joints"
        )
    if features.shape[0] == 0:
        raise T2LMError(f"{where}: motion has no frames")
    if not np.issubdtype(features.dtype, np.floating):
        raise T2LMError(f"{where}: features must be floating point, got {features.dtype}")
    check_finite(features, where)
    _check_float32_range(features, where)
    return features


def check_joints(joints: np.ndarray, joints_num: int, where: str, num_frames: Optional[int] = None) -> np.ndarray:
    """Returns `joints` after checking [T, J, 3] shape (T = num_frames if given) and finiteness."""
    joints = np.asarray(joints)
    if joints.ndim != 3 or joints.shape[1:] != (joints_num, 3):
        raise T2LMError(f"{where}: joints must be [T, {joints_num}, 3], got shape {joints.shape}")
    if num_frames is not None and joints.shape[0] != num_frames:
        raise T2LMError(f"{where}: joints have {joints.shape[0]} frames, features have {num_frames}")
    if not np.issubdtype(joints.dtype, np.floating):
        raise T2LMError(f"{where}: joints must be floating point, got {joints.dtype}")
    check_finite(joints, where)
    return joints


def read_motion(root: PathLike, motion_id: str, joints_num: int = 22) -> np.ndarray:
    """new_joint_vecs/ID.npy as stored, checked to be a finite [T, D] float array."""
    path = motion_path(root, motion_id)
    return check_features(_load_npy(path, "motion"), joints_num, str(path))


def read_joints(root: PathLike, motion_id: str, joints_num: int = 22) -> np.ndarray:
    """new_joints/ID.npy as stored, checked to be a finite [T, J, 3] float array."""
    path = joints_path(root, motion_id)
    return check_joints(_load_npy(path, "joints"), joints_num, str(path))


def write_motion(
    root: PathLike,
    motion_id: str,
    features: np.ndarray,
    joints: Optional[np.ndarray] = None,
    joints_num: int = 22,
) -> None:
    """Writes new_joint_vecs/ID.npy (float32) and, if given, new_joints/ID.npy ([T, J, 3] float32)."""
    path = motion_path(root, motion_id)
    _check_id(motion_id, str(path))
    features = check_features(features, joints_num, str(path))
    if joints is not None:
        joints = check_joints(joints, joints_num, str(joints_path(root, motion_id)), features.shape[0])
    _atomic_save_npy(path, features.astype(np.float32))
    if joints is not None:
        _atomic_save_npy(joints_path(root, motion_id), joints.astype(np.float32))


# A std group whose average is below this never varies in the data (a capture without root rotation, a motion
# that never leaves the floor): it is written as 1.0 (`compute_mean_std`).
STD_FLOOR = 1e-6


class ConstantFeatureWarning(UserWarning):
    """`compute_mean_std` wrote 1.0 for the std of feature groups that never vary in the data."""


def compute_mean_std(motions: Iterable[np.ndarray], joints_num: int = 22) -> tuple[np.ndarray, np.ndarray]:
    """HumanML3D's cal_mean_variance: mean and std over all frames of all motions, each std group
    (`FeatureLayout.groups`) then replaced by its average. Returns float32 [D] arrays.

    A group whose std is below STD_FLOOR (the feature is constant in every motion: HumanML3D's own data has none)
    gets std 1.0 instead, with one `ConstantFeatureWarning` naming the groups: normalised, a constant feature is
    0 whatever it is divided by, and 1.0 keeps a motion that does vary it (a generated one) finite, where 0
    would divide by zero and a tiny std would blow it up. The training and evaluation readers refuse a Std.npy
    entry <= 0."""
    dim = _feature_dim(joints_num)
    count = 0
    total = np.zeros(dim, np.float64)
    chunks = []
    for index, motion in enumerate(motions):
        motion = check_features(motion, joints_num, f"motion {index}")
        chunks.append(motion)
        total += motion.sum(axis=0, dtype=np.float64)
        count += motion.shape[0]
    if count == 0:
        raise T2LMError("compute_mean_std: no motions given")
    mean = total / count
    sq = np.zeros(dim, np.float64)
    for motion in chunks:
        sq += np.square(motion.astype(np.float64) - mean).sum(axis=0)
    std = np.sqrt(sq / count)
    constant = []
    for name, group in FeatureLayout(joints_num).groups().items():
        std[group] = std[group].mean()
        if not std[group][0] >= STD_FLOOR:
            std[group] = 1.0
            constant.append(name)
    if constant:
        import warnings

        warnings.warn(f"Std.npy: the feature group{'s' if len(constant) > 1 else ''} {', '.join(constant)} never "
                      f"var{'y' if len(constant) > 1 else 'ies'} in these motions (std < {STD_FLOOR:g}); written as "
                      f"1.0", ConstantFeatureWarning, stacklevel=2)
    return mean.astype(np.float32), std.astype(np.float32)


def evaluator_std(std: np.ndarray, joints_num: int = 22, feat_bias: float = 5.0) -> np.ndarray:
    """The std Guo et al.'s evaluator normalises with (their data/dataset.py, opt.feat_bias = 5).

    Root rotation velocity, root linear velocity, root height and the foot contacts are divided by
    `feat_bias`; ric, rotations and local velocities are kept (that code divides them by 1.0).
    Returns a new array.
    """
    std = np.array(std, copy=True)
    dim = _feature_dim(joints_num)
    if std.shape != (dim,):
        raise T2LMError(f"std must have shape ({dim},) for {joints_num} joints, got {std.shape}")
    if not feat_bias > 0:
        raise T2LMError(f"feat_bias must be positive, got {feat_bias}")
    groups = FeatureLayout(joints_num).groups()
    for name in ("root_rot_velocity", "root_linear_velocity", "root_height", "foot_contacts"):
        std[groups[name]] = std[groups[name]] / feat_bias
    return std


def _check_stat(array: np.ndarray, joints_num: int, where: str) -> np.ndarray:
    array = np.asarray(array)
    dim = _feature_dim(joints_num)
    if array.shape != (dim,):
        raise T2LMError(f"{where}: expected shape ({dim},) for {joints_num} joints, got {array.shape}")
    if not np.issubdtype(array.dtype, np.floating):
        raise T2LMError(f"{where}: must be floating point, got {array.dtype}")
    check_finite(array, where)
    _check_float32_range(array, where)
    return array


def read_mean_std(root: PathLike, joints_num: int = 22) -> tuple[np.ndarray, np.ndarray]:
    """ROOT/Mean.npy and ROOT/Std.npy as float32 [D] arrays (Std checked to be > 0)."""
    root = Path(root)
    mean = _check_stat(_load_npy(root / MEAN_FILE, "mean"), joints_num, str(root / MEAN_FILE))
    std = _check_stat(_load_npy(root / STD_FILE, "std"), joints_num, str(root / STD_FILE))
    if np.any(std <= 0):
        bad = int(np.argmax(std <= 0))
        raise T2LMError(f"{root / STD_FILE}: entry {bad} is {std[bad]}, every std must be > 0")
    return mean.astype(np.float32), std.astype(np.float32)


def write_mean_std(root: PathLike, mean: np.ndarray, std: np.ndarray, joints_num: int = 22) -> None:
    """Writes ROOT/Mean.npy and ROOT/Std.npy (float32, atomically per file)."""
    root = Path(root)
    mean = _check_stat(mean, joints_num, str(root / MEAN_FILE))
    std = _check_stat(std, joints_num, str(root / STD_FILE))
    _atomic_save_npy(root / MEAN_FILE, mean.astype(np.float32))
    _atomic_save_npy(root / STD_FILE, std.astype(np.float32))


# ----------------------------------------------------------------------------------------------------
# Atomic writes
# ----------------------------------------------------------------------------------------------------


def _atomic_save_npy(path: Path, array: np.ndarray) -> None:
    with atomic_write(path) as handle:
        np.save(handle, array, allow_pickle=False)


# ----------------------------------------------------------------------------------------------------
# Whole folders
# ----------------------------------------------------------------------------------------------------

MotionItem = tuple  # (features [T, D], joints [T, J, 3] or None, captions: Sequence[Caption | str])


def write_folder(
    root: PathLike,
    motions: Mapping[str, MotionItem],
    splits: Mapping[str, Sequence[str]],
    joints_num: int = 22,
    mean_std: Optional[tuple[np.ndarray, np.ndarray]] = None,
    overwrite: bool = False,
    extra_files: Optional[Mapping[str, str]] = None,
) -> Path:
    """Writes a complete HumanML3D folder in one call: motions, joints, texts, splits, Mean/Std.

    `extra_files` maps a file name to its text (e.g. a metadata JSON), written into the folder too.

    `motions` maps ID -> (features, joints or None, captions); a caption is a `Caption` or a text line.
    `splits` maps split name -> IDs (each must be in `motions`). Mean/Std are `mean_std` if given,
    else `compute_mean_std` over every motion (as HumanML3D computes them over the whole folder).
    Everything is validated first, then written into a temporary sibling folder that is renamed into
    place (`t2lm_jax.files.staged_folder`), so an error never leaves a half-written folder. An existing
    non-empty `root` is an error unless `overwrite` and it is a folder t2lm wrote, in which case it is replaced.
    """
    root = check_output_folder(root, overwrite, "dataset folder")
    if not motions:
        raise T2LMError(f"{root}: no motions to write")

    prepared = {}
    for motion_id, item in motions.items():
        where = str(motion_path(root, motion_id))
        _check_id(motion_id, where)
        try:
            features, joints, captions = item
        except (TypeError, ValueError):
            raise T2LMError(f"{where}: expected (features, joints or None, captions)") from None
        features = check_features(features, joints_num, where)
        if joints is not None:
            joints = check_joints(joints, joints_num, str(joints_path(root, motion_id)), features.shape[0])
        tpath = text_path(root, motion_id)
        if isinstance(captions, (str, Caption)):
            captions = [captions]
        parsed = [
            parse_text_line(c, tpath, n) if isinstance(c, str) else c for n, c in enumerate(captions, 1)
        ]
        check_captions(parsed, str(tpath))
        prepared[motion_id] = (features.astype(np.float32), joints, parsed)

    for split, ids in splits.items():
        spath = split_path(root, split)
        _check_split_ids(ids, str(spath))
        for motion_id in ids:
            if motion_id not in prepared:
                raise T2LMError(f"{spath}: names motion {motion_id!r}, which is not among the motions")

    if mean_std is None:
        mean, std = compute_mean_std((f for f, _, _ in prepared.values()), joints_num)
    else:
        mean, std = mean_std
    mean = _check_stat(mean, joints_num, str(root / MEAN_FILE))
    std = _check_stat(std, joints_num, str(root / STD_FILE))

    with staged_folder(root, overwrite, "dataset folder") as tmp_root:
        (tmp_root / MOTION_DIR).mkdir()
        (tmp_root / TEXT_DIR).mkdir()
        for motion_id, (features, joints, captions) in prepared.items():
            np.save(motion_path(tmp_root, motion_id), features, allow_pickle=False)
            if joints is not None:
                (tmp_root / JOINTS_DIR).mkdir(exist_ok=True)
                np.save(joints_path(tmp_root, motion_id), joints.astype(np.float32), allow_pickle=False)
            text_path(tmp_root, motion_id).write_text(
                "".join(c.to_line() + "\n" for c in captions), encoding="utf-8"
            )
        for split, ids in splits.items():
            split_path(tmp_root, split).write_text("".join(f"{i}\n" for i in ids), encoding="utf-8")
        np.save(tmp_root / MEAN_FILE, mean.astype(np.float32), allow_pickle=False)
        np.save(tmp_root / STD_FILE, std.astype(np.float32), allow_pickle=False)
        for name, text in (extra_files or {}).items():
            (tmp_root / name).write_text(text, encoding="utf-8")
    return root


# ----------------------------------------------------------------------------------------------------
# The dataset
# ----------------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Entry:
    """One trainable item: frames [start, end) of a stored motion and the captions describing them."""

    motion_id: str
    start: int
    end: int
    captions: tuple[Caption, ...]

    @property
    def length(self) -> int:
        return self.end - self.start

    @property
    def is_whole_clip(self) -> bool:
        return all(c.is_whole_clip for c in self.captions)


@dataclasses.dataclass(frozen=True)
class MotionRecord:
    """What `HumanML3DDataset.get` returns.

    Attributes:
      motion: float32 [length, D], normalised as the dataset was asked to.
      caption: the sentence; tokens: its 'word/POS' tokens.
      length: number of frames in `motion`.
      motion_id: the stored motion it came from; start_frame: index of motion[0] in the stored array.
    """

    motion: np.ndarray
    caption: str
    tokens: tuple[str, ...]
    length: int
    motion_id: str
    start_frame: int


class HumanML3DDataset:
    """The entries of one split of a HumanML3D folder, with reference-loader filtering.

    Args:
      root: the folder.
      split: split file name without '.txt'.
      joints_num: 22 (HumanML3D) or 21 (KIT-ML); sets the feature width.
      min_motion_len: shortest usable motion or crop (default 40 for 22 joints, 24 otherwise).
      max_motion_len: exclusive upper bound on motion and crop lengths (200).
      max_motion_length: longest window returned by `get` (196).
      unit_length: returned lengths are rounded down to a multiple of this (4; 1 disables it).
      normalize: True for (x - Mean) / Std, "evaluator" for the evaluator's std (`evaluator_std`),
        False for raw features (Mean/Std then need not exist).
      feat_bias: the evaluator's divisor.
      fps: frames per second of the stored motions (captions' seconds are converted with it).
      progress: show a tqdm bar while loading.

    Each motion file is loaded once; crop entries hold views of that array.
    """

    def __init__(
        self,
        root: PathLike,
        split: str = "train",
        joints_num: int = 22,
        min_motion_len: Optional[int] = None,
        max_motion_len: int = 200,
        max_motion_length: int = 196,
        unit_length: int = 4,
        normalize: Union[bool, str] = True,
        feat_bias: float = 5.0,
        fps: int = FPS,
        progress: bool = False,
    ):
        self.root = Path(root)
        if not self.root.is_dir():
            raise T2LMError(f"{self.root}: {'is a file, not' if self.root.exists() else 'no such'} dataset folder "
                            f"(a HumanML3D-layout folder: Mean.npy, Std.npy, SPLIT.txt, new_joint_vecs/, texts/)")
        self.split = split
        self.joints_num = int(joints_num)
        self.feature_dim = _feature_dim(self.joints_num)
        self.min_motion_len = default_min_motion_len(joints_num) if min_motion_len is None else int(min_motion_len)
        self.max_motion_len = int(max_motion_len)
        self.max_motion_length = int(max_motion_length)
        self.unit_length = int(unit_length)
        self.fps = int(fps)
        if self.unit_length < 1:
            raise T2LMError(f"unit_length must be >= 1, got {unit_length}")
        if self.min_motion_len < self.unit_length:
            raise T2LMError(f"min_motion_len ({self.min_motion_len}) must be >= unit_length ({self.unit_length})")
        if self.max_motion_len <= self.min_motion_len:
            raise T2LMError(
                f"max_motion_len ({self.max_motion_len}, exclusive) must exceed min_motion_len ({self.min_motion_len})"
            )
        if self.max_motion_length < self.unit_length:
            raise T2LMError(
                f"max_motion_length ({self.max_motion_length}) must be >= unit_length ({self.unit_length})"
            )
        if normalize not in (True, False, "evaluator"):
            raise T2LMError(f"normalize must be True, False or 'evaluator', got {normalize!r}")
        self.normalize = normalize

        self.mean: Optional[np.ndarray] = None
        self.std: Optional[np.ndarray] = None
        if normalize:
            mean, std = read_mean_std(self.root, self.joints_num)
            self.mean = mean
            self.std = evaluator_std(std, self.joints_num, feat_bias) if normalize == "evaluator" else std

        ids = read_split(self.root, split)
        split_file = split_path(self.root, split)
        for motion_id in ids:
            for path in (motion_path(self.root, motion_id), text_path(self.root, motion_id)):
                try:
                    present = path.is_file()
                except OSError as error:  # a name too long for the file system, a folder that cannot be read
                    raise T2LMError(f"{split_file}: names {motion_id!r} but {path} cannot be read "
                                    f"({error.strerror or error})") from None
                if not present:
                    raise T2LMError(f"{split_file}: names {motion_id!r} but {path} is missing")

        self.motions: dict[str, np.ndarray] = {}
        self.entries: list[Entry] = []
        self.skipped_motions = 0
        self.skipped_crops = 0
        loading = ids
        if progress:
            from tqdm import tqdm

            loading = tqdm(ids, desc=f"loading {split_file.name}", unit="motion")
        for motion_id in loading:
            captions = read_texts(text_path(self.root, motion_id))
            motion = read_motion(self.root, motion_id, self.joints_num)
            if not self._length_ok(motion.shape[0]):
                self.skipped_motions += 1
                continue
            whole = []
            entries = []
            for caption in captions:
                frames = caption.frame_range(self.fps)
                if frames is None:
                    whole.append(caption)
                    continue
                # The length a slice motion[start:end] really has, as the reference measures it.
                start, end, _ = slice(*frames).indices(motion.shape[0])
                if not self._length_ok(max(end - start, 0)):
                    self.skipped_crops += 1
                    continue
                entries.append(Entry(motion_id, start, end, (caption,)))
            if whole:
                entries.insert(0, Entry(motion_id, 0, motion.shape[0], tuple(whole)))
            if entries:
                self.motions[motion_id] = np.asarray(motion, np.float32)
                self._check_normalised(motion_id)
                self.entries.extend(entries)

    def _check_normalised(self, motion_id: str) -> None:
        """T2LMError naming the motion and Std.npy when the normalised motion is not finite (a Std.npy entry so
        small, or a feature so large, that the division overflows float32)."""
        if self.mean is None:
            return
        with np.errstate(all="ignore"):
            finite = np.isfinite(self.normalize_features(self.motions[motion_id]))
        if not finite.all():
            frame, feature = (int(i) for i in np.argwhere(~finite)[0])
            std = f"{self.root / STD_FILE}{' (as the evaluator divides it)' if self.normalize == 'evaluator' else ''}"
            raise T2LMError(f"{motion_path(self.root, motion_id)}: feature {feature} of frame {frame} is not finite "
                            f"once normalised with {self.root / MEAN_FILE} and {std}")

    def _length_ok(self, length: int) -> bool:
        return self.min_motion_len <= length < self.max_motion_len

    def __len__(self) -> int:
        return len(self.entries)

    def entry_motion(self, index: int) -> np.ndarray:
        """The raw (unnormalised) frames of entry `index`: a view of the loaded motion array."""
        entry = self.entries[index]
        return self.motions[entry.motion_id][entry.start:entry.end]

    def normalize_features(self, features: np.ndarray) -> np.ndarray:
        """(x - mean) / std with this dataset's statistics (identity when normalize=False), float32."""
        features = np.asarray(features, np.float32)
        if self.mean is None:
            return features.copy()
        return (features - self.mean) / self.std

    def denormalize_features(self, features: np.ndarray) -> np.ndarray:
        """x * std + mean (identity when normalize=False)."""
        features = np.asarray(features, np.float32)
        if self.mean is None:
            return features.copy()
        return features * self.std + self.mean

    def window_length(self, length: int) -> int:
        """min(length, max_motion_length) rounded down to a multiple of unit_length."""
        length = min(int(length), self.max_motion_length)
        return (length // self.unit_length) * self.unit_length

    def _record(self, index: int, caption: Caption, start: int, length: int) -> MotionRecord:
        entry = self.entries[index]
        frames = self.entry_motion(index)[start:start + length]
        return MotionRecord(
            motion=self.normalize_features(frames),
            caption=caption.caption,
            tokens=caption.tokens,
            length=length,
            motion_id=entry.motion_id,
            start_frame=entry.start + start,
        )

    def get(self, index: int, rng: np.random.Generator) -> MotionRecord:
        """Entry `index` with a random caption and a random window of `window_length` frames.

        Draws exactly two numbers from `rng` (caption, then window start), so a batch is a pure
        function of the generator's seed.
        """
        if not -len(self.entries) <= index < len(self.entries):
            raise IndexError(f"entry {index} out of range for {len(self.entries)} entries")
        index = index % len(self.entries)
        entry = self.entries[index]
        caption = entry.captions[int(rng.integers(len(entry.captions)))]
        length = self.window_length(entry.length)
        start = int(rng.integers(0, entry.length - length + 1))
        return self._record(index, caption, start, length)

    def iter_items(self, all_captions: bool = True) -> Iterator[MotionRecord]:
        """A deterministic full pass: each entry from its first frame (window_length frames), once
        per caption (or with its first caption only when all_captions=False)."""
        for index, entry in enumerate(self.entries):
            length = self.window_length(entry.length)
            for caption in entry.captions if all_captions else entry.captions[:1]:
                yield self._record(index, caption, 0, length)

    def __iter__(self) -> Iterator[MotionRecord]:
        return self.iter_items()

    @property
    def num_captions(self) -> int:
        return sum(len(e.captions) for e in self.entries)

    def summary(self) -> dict:
        """Counts for reports: motions, entries, captions, frames and hours (of the loaded motions)."""
        frames = int(sum(m.shape[0] for m in self.motions.values()))
        entry_frames = int(sum(e.length for e in self.entries))
        return {
            "root": str(self.root),
            "split": self.split,
            "joints_num": self.joints_num,
            "feature_dim": self.feature_dim,
            "motions": len(self.motions),
            "entries": len(self.entries),
            "captions": self.num_captions,
            "frames": frames,
            "hours": frames / self.fps / 3600.0,
            "entry_frames": entry_frames,
            "skipped_motions": self.skipped_motions,
            "skipped_crops": self.skipped_crops,
        }


__all__ = [
    "FPS",
    "STANDARD_SPLITS",
    "Caption",
    "Entry",
    "HumanML3DDataset",
    "MotionRecord",
    "check_features",
    "check_joints",
    "compute_mean_std",
    "default_min_motion_len",
    "evaluator_std",
    "joints_path",
    "motion_path",
    "parse_text_line",
    "read_joints",
    "read_mean_std",
    "read_motion",
    "read_split",
    "split_or_all_ids",
    "read_texts",
    "split_path",
    "split_token",
    "text_path",
    "token_pos_tags",
    "token_words",
    "write_folder",
    "write_mean_std",
    "write_motion",
    "write_split",
    "write_texts",
]
