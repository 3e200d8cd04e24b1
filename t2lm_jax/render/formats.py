"""The files a motion can leave the project as, written by `t2lm generate --formats` and `t2lm render --formats`.

    npy   joints.npy (T x J x 3 float32, metres, Y up) and, when features are known, features.npy (T x D)
    gif   motion.gif: stick figure, one colour per sentence, the sentence playing as caption (`render_gif`)
    mp4   motion.mp4: the same, every frame at the motion's fps, H.264 (`render_mp4`, imageio-ffmpeg)
    bvh   motion.bvh: the T2M skeleton for Blender and other BVH readers (`t2lm_jax.motion.bvh_export`;
          T2M joints only)
    html  motion.html: the self-contained viewer (`t2lm_jax.render.viewer`)

`read_motion_input(path)` reads what `t2lm render --input` takes: joints.npy [T, 22 or 21, 3] (metres),
features.npy [T, 263 or 251] (HumanML3D features), a HumanML3D item (DATA/new_joints/ID.npy or
DATA/new_joint_vecs/ID.npy, captioned by DATA/texts/ID.txt's first caption), a folder written by `t2lm
generate` (its joints.npy and segments.json), or a .bvh file (`read_bvh`, then `retarget_to_t2m` at 20 fps).
"""

from __future__ import annotations

import dataclasses
import math
import os
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from t2lm_jax.errors import T2LMError
from t2lm_jax.motion.mocap import check_finite, finite_float32

FORMATS = ("npy", "gif", "mp4", "bvh", "html")
DEFAULT_FORMATS = ("npy", "gif", "bvh", "html")
FORMAT_FILES = {"npy": ("joints.npy", "features.npy"), "gif": ("motion.gif",), "mp4": ("motion.mp4",),
                "bvh": ("motion.bvh",), "html": ("motion.html",)}


def check_formats(formats: Sequence[str], flag: str = "--formats") -> tuple[str, ...]:
    """The formats in `formats` (each once, in FORMATS order); T2LMError naming `flag` for an unknown or empty
    list."""
    if isinstance(formats, str):
        formats = [part for part in formats.split(",")]
    formats = [str(name).strip().lower() for name in formats]
    unknown = [name for name in formats if name not in FORMATS]
    if unknown or not formats:
        raise T2LMError(f"{flag} must list some of {','.join(FORMATS)}, got {','.join(formats) or 'nothing'}")
    return tuple(name for name in FORMATS if name in formats)


def write_motion_files(folder: Path, joints: np.ndarray, fps: float, segments: Sequence[tuple] = (),
                       formats: Sequence[str] = DEFAULT_FORMATS, features: Optional[np.ndarray] = None,
                       title: Optional[str] = None, boundaries: Sequence[dict] = (),
                       notes: Sequence[Optional[str]] = ()) -> list[str]:
    """Writes `joints` [T, J, 3] (and `features` [T, D]) in `formats` into `folder` (an existing, fresh folder:
    `files.staged_folder`'s staging); `segments` [(text, start, end)] caption the pictures. Returns the names of
    the files written. `boundaries` (`motion.quality.boundary_report`): flagged ones are marked in the viewer;
    `notes` (one per segment, None for none): sentences the model flagged, marked in the viewer."""
    formats = check_formats(formats)
    folder = Path(folder)
    joints = np.asarray(joints, np.float32)
    segments = list(segments or [])
    written = []
    if "bvh" in formats and joints.shape[1:] != (22, 3):
        raise T2LMError(f"--formats=bvh writes the 22-joint T2M skeleton; these joints are {joints.shape[1:]}")
    if "npy" in formats:
        np.save(folder / "joints.npy", joints)
        written.append("joints.npy")
        if features is not None:
            np.save(folder / "features.npy", np.asarray(features, np.float32))
            written.append("features.npy")
    if "bvh" in formats:
        from t2lm_jax.motion.bvh_export import write_t2m_bvh

        write_t2m_bvh(folder / "motion.bvh", joints, fps=fps)
        written.append("motion.bvh")
    if "html" in formats:
        from t2lm_jax.render.viewer import write_viewer

        write_viewer(joints, folder / "motion.html", fps, segments, title=title or "t2lm motion",
                     boundaries=boundaries, notes=notes)
        written.append("motion.html")
    if "gif" in formats:
        from t2lm_jax.render.stick import render_gif

        render_gif(joints, folder / "motion.gif", fps=fps, segments=segments, title=title)
        written.append("motion.gif")
    if "mp4" in formats:
        from t2lm_jax.render.stick import render_mp4

        render_mp4(joints, folder / "motion.mp4", fps=fps, segments=segments, title=title)
        written.append("motion.mp4")
    return written


@dataclasses.dataclass(frozen=True)
class MotionInput:
    """A motion read by `read_motion_input`: joints [T, J, 3] metres, features [T, D] or None, fps, segments
    [(text, start, end)], notes: per segment the viewer's note of a sentence its model flagged as outside what it
    learned (None for the others; () when the input records no verdicts)."""

    joints: np.ndarray
    features: Optional[np.ndarray]
    fps: float
    segments: tuple
    notes: tuple = ()


def _joints_of_features(features: np.ndarray, where: str) -> np.ndarray:
    from t2lm_jax.motion.representation import features_to_joints

    dims = {263: 22, 251: 21}
    if features.ndim != 2 or features.shape[1] not in dims:
        raise T2LMError(f"{where}: HumanML3D features must be [T, 263] or [T, 251], got {features.shape}")
    return np.asarray(features_to_joints(features.astype(np.float32), joints_num=dims[features.shape[1]]))


def read_motion_input(path: str | os.PathLike, fps: float = 20.0) -> MotionInput:
    """The motion at `path` (see the module doc); `fps` is that of an .npy input. T2LMError naming the file for
    anything it cannot read."""
    from t2lm_jax.files import read_json, read_npy, stored_text
    from t2lm_jax.models.caption_index import Understanding

    path = Path(path)
    if path.is_dir():
        if not (path / "joints.npy").is_file():
            raise T2LMError(f"{path}: a folder to render must hold joints.npy (a `t2lm generate` output)")
        segments, rate, notes = (), fps, ()
        if (path / "segments.json").is_file():
            summary = read_json(path / "segments.json", "segments file")
            try:
                segments = tuple((stored_text(s["text"]), int(s["start"]), int(s["end"])) for s in summary["segments"])
                rate = float(summary.get("fps", fps))
            except (KeyError, TypeError, ValueError, OverflowError):
                raise T2LMError(f"{path / 'segments.json'}: expected {{'fps', 'segments': [{{text, start, end}}]}}") \
                    from None
            understood = [Understanding.from_json(entry, f"{path / 'segments.json'}: sentence {number}")
                          for number, entry in enumerate(summary["segments"], start=1)]
            if any(understanding is not None for understanding in understood):
                notes = tuple(understanding.note() if understanding else None for understanding in understood)
            if not (math.isfinite(rate) and rate > 0):
                raise T2LMError(f"{path / 'segments.json'}: fps must be a positive number, got {rate:g}")
        joints = _checked_joints(read_npy(path / "joints.npy", "joints file"), path / "joints.npy")
        previous_end = 0  # the captions' rules (render.stick): in order, each a non-empty range of the frames
        for number, (_, start, end) in enumerate(segments, start=1):
            if not previous_end <= start < end <= len(joints):
                raise T2LMError(f"{path / 'segments.json'}: sentence {number}: frames {start}-{end} must be a range "
                                f"within the {len(joints)} frames of {path / 'joints.npy'}, from the previous "
                                f"sentence's end ({previous_end}) on")
            previous_end = end
        features = None
        if (path / "features.npy").is_file():
            features = read_npy(path / "features.npy", "features file")
            dims = {22: 263, 21: 251}[joints.shape[1]]
            if not np.issubdtype(features.dtype, np.floating) or features.shape != (len(joints), dims):
                raise T2LMError(f"{path / 'features.npy'}: expected float features [{len(joints)}, {dims}] (the frames "
                                f"of joints.npy), got {features.dtype} {features.shape}")
            features = finite_float32(features, str(path / "features.npy"))
        return MotionInput(joints, features, rate, segments, notes)
    if not path.is_file():
        raise T2LMError(f"{path}: no such file or folder")
    if path.suffix.lower() == ".bvh":
        from t2lm_jax.motion import read_bvh, retarget_to_t2m

        return MotionInput(retarget_to_t2m(read_bvh(path), fps=20), None, 20.0, ())
    if path.suffix.lower() != ".npy":
        raise T2LMError(f"{path}: --input must be a .npy (joints or HumanML3D features), a .bvh or a folder")
    array = read_npy(path, "motion file")
    if not np.issubdtype(array.dtype, np.floating):
        raise T2LMError(f"{path}: expected a float array, got {array.dtype}")
    check_finite(array, str(path))
    segments = ()
    if path.parent.name in ("new_joints", "new_joint_vecs"):  # a HumanML3D item: captioned by texts/ID.txt
        texts = path.parent.parent / "texts" / f"{path.stem}.txt"
        if texts.is_file():
            from t2lm_jax.data.humanml3d import read_texts

            captions = read_texts(texts)
            if captions:
                segments = ((captions[0].caption, 0, len(array)),)
    if array.ndim == 2:
        joints = _joints_of_features(array, str(path))
        return MotionInput(joints, array, float(fps), segments)
    return MotionInput(_checked_joints(array, path), None, float(fps), segments)


def _checked_joints(joints: np.ndarray, path) -> np.ndarray:
    joints = np.asarray(joints)
    if not np.issubdtype(joints.dtype, np.floating):
        raise T2LMError(f"{path}: expected a float array, got {joints.dtype}")
    if joints.ndim != 3 or joints.shape[2] != 3 or joints.shape[1] not in (21, 22) or len(joints) < 1:
        raise T2LMError(f"{path}: joints must be [T, 22, 3] (T2M) or [T, 21, 3] (KIT), got {joints.shape}")
    return finite_float32(joints, str(path))


__all__ = ["DEFAULT_FORMATS", "MotionInput", "read_motion_input", "FORMATS", "FORMAT_FILES", "check_formats", "write_motion_files"]
