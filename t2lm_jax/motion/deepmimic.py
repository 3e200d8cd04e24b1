"""Reader for the DeepMimic humanoid motion clips shipped in `pybullet_data`.

A clip (`data/motions/humanoid3d_*.txt`, `data/motions/walker/*.txt`) is JSON with "Frames": one row per
frame, 44 numbers: [duration (s), root position xyz (m), root quaternion, then per joint in the order
chest, neck, right_hip, right_knee, right_ankle, right_shoulder, right_elbow, left_hip, left_knee,
left_ankle, left_shoulder, left_elbow: a quaternion (spherical joints) or one angle in radians
(revolute knees and elbows)]. Quaternions are stored w, x, y, z and are normalised on reading (some
shipped frames are not unit, as DeepMimic itself normalises). The last frame's duration is unused.

The skeleton is `humanoid/humanoid.urdf`, whose lengths are 4x metres: pybullet's DeepMimic env
loads it with globalScaling=0.25, and the scaled leg (hip-knee-ankle plus foot) matches the clips'
standing root height. DeepMimic's world is Y up with the floor at y = 0; the character's rest pose
faces +x with its right side at +z.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Sequence, Union

import numpy as np

from t2lm_jax.errors import T2LMError
from t2lm_jax.motion.mocap import Mocap, check_finite

PathOrName = Union[str, Path]

# pybullet's DeepMimic env: loadURDF("humanoid/humanoid.urdf", globalScaling=0.25).
URDF_SCALE = 0.25

# Joint order of a frame after the root; spherical joints carry 4 numbers, revolute ones 1.
_FRAME_JOINTS = (
    ("chest", "spherical"), ("neck", "spherical"),
    ("right_hip", "spherical"), ("right_knee", "revolute"), ("right_ankle", "spherical"),
    ("right_shoulder", "spherical"), ("right_elbow", "revolute"),
    ("left_hip", "spherical"), ("left_knee", "revolute"), ("left_ankle", "spherical"),
    ("left_shoulder", "spherical"), ("left_elbow", "revolute"),
)
FRAME_WIDTH = 1 + 3 + 4 + sum(4 if kind == "spherical" else 1 for _, kind in _FRAME_JOINTS)  # 44

# The humanoid's joints (URDF joint names; "root" is the pelvis) plus three end sites.
DEEPMIMIC_JOINT_NAMES = (
    "root", "chest", "neck", "right_hip", "right_knee", "right_ankle", "right_shoulder", "right_elbow",
    "right_wrist", "left_hip", "left_knee", "left_ankle", "left_shoulder", "left_elbow", "left_wrist",
    "head", "right_toe", "left_toe",
)

_INSTALL_HINT = "install pybullet (`pip install pybullet`, or the project's extra: `pip install -e '.[mocap]'`)"


# ----------------------------------------------------------------------------------------------
# Files


def _data_path() -> Path:
    try:
        import pybullet_data  # noqa: PLC0415
    except ImportError as error:
        raise T2LMError(f"the DeepMimic clips ship with the pybullet package: {_INSTALL_HINT}") from error
    return Path(pybullet_data.getDataPath())


def list_deepmimic_clips() -> dict[str, Path]:
    """Action name -> file of the DeepMimic humanoid clips in pybullet_data.

    `humanoid3d_<action>.txt` gives "<action>" ("walk", "run", "backflip", ...); the clips of
    `walker/` give "walker_<stem>" ("walker_walk_forward", "walker_turn_left0", ...).
    """
    motions = _data_path() / "data" / "motions"
    clips = {path.stem[len("humanoid3d_"):]: path for path in sorted(motions.glob("humanoid3d_*.txt"))}
    for path in sorted((motions / "walker").glob("*.txt")):
        clips["walker_" + path.stem.lstrip("0123456789")] = path
    if not clips:
        raise T2LMError(f"no DeepMimic clips under {motions}: reinstall pybullet ({_INSTALL_HINT})")
    return clips


def _resolve(path_or_name: PathOrName) -> Path:
    """A clip name from `list_deepmimic_clips` or an existing file -> its path."""
    if not isinstance(path_or_name, (str, Path)):
        raise T2LMError(f"expected a DeepMimic clip path or name, got {type(path_or_name).__name__}")
    path = Path(path_or_name)
    if path.is_file():
        return path
    if isinstance(path_or_name, str) and "/" not in path_or_name and not path.suffix:
        clips = list_deepmimic_clips()
        if path_or_name in clips:
            return clips[path_or_name]
        raise T2LMError(f"unknown DeepMimic clip {path_or_name!r}; known clips: {', '.join(clips)}")
    raise T2LMError(f"{path}: no such DeepMimic motion file")


# ----------------------------------------------------------------------------------------------
# Skeleton (URDF)


@dataclasses.dataclass(frozen=True)
class _Joint:
    name: str
    kind: str  # "fixed", "spherical" or "revolute"
    parent: int  # index into the joint list (-1: the base)
    origin: np.ndarray  # [3] metres, in the parent link frame
    origin_rotation: np.ndarray  # [3, 3] from the origin's rpy
    axis: np.ndarray  # [3] unit, revolute joints only


@dataclasses.dataclass(frozen=True)
class _Humanoid:
    joints: tuple[_Joint, ...]  # URDF order; joint i moves link i
    sites: dict  # name -> (joint index of the link, [3] offset in metres)

    def index(self, name: str) -> int:
        return [joint.name for joint in self.joints].index(name)


def _floats(text: str | None, count: int, what: str, path: Path) -> np.ndarray:
    try:
        values = np.array([float(v) for v in (text or "").split()], np.float64)
    except ValueError as error:
        raise T2LMError(f"{path}: bad {what} {text!r}") from error
    if values.shape != (count,):
        raise T2LMError(f"{path}: {what} needs {count} numbers, got {text!r}")
    return values


def _rpy_matrix(rpy: np.ndarray) -> np.ndarray:
    """URDF fixed-axis roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    (cr, cp, cy), (sr, sp, sy) = np.cos(rpy), np.sin(rpy)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


@functools.lru_cache(maxsize=4)
def _load_humanoid(urdf_path: Path | None = None, scale: float = URDF_SCALE) -> _Humanoid:
    path = urdf_path or (_data_path() / "humanoid" / "humanoid.urdf")
    try:  # the shipped file ends in a NUL byte, which XML parsers reject
        robot = ET.fromstring(Path(path).read_bytes().rstrip(b"\0 \t\r\n"))
    except (OSError, ET.ParseError) as error:
        raise T2LMError(f"{path}: cannot read the DeepMimic humanoid URDF ({error})") from error
    links = {link.get("name"): link for link in robot.findall("link")}
    child_of: dict[str, int] = {}
    joints: list[_Joint] = []
    for element in robot.findall("joint"):
        parent_link = element.find("parent").get("link")
        child_link = element.find("child").get("link")
        origin = element.find("origin")
        xyz = _floats(origin.get("xyz") if origin is not None else "0 0 0", 3, "joint origin xyz", path)
        rpy = _floats(origin.get("rpy") if origin is not None else "0 0 0", 3, "joint origin rpy", path)
        axis_element = element.find("axis")
        axis = _floats(axis_element.get("xyz") if axis_element is not None else "1 0 0", 3, "axis", path)
        parent = child_of.get(parent_link, -1)
        if parent == -1 and joints:
            raise T2LMError(f"{path}: joint {element.get('name')!r} comes before its parent link {parent_link!r}")
        joints.append(_Joint(element.get("name"), element.get("type"), parent, xyz * scale, _rpy_matrix(rpy),
                             axis / np.linalg.norm(axis)))
        child_of[child_link] = len(joints) - 1
        if element.get("name") != child_link:
            raise T2LMError(f"{path}: joint {element.get('name')!r} moves link {child_link!r}; expected same names")
    names = tuple(joint.name for joint in joints)
    if names != DEEPMIMIC_JOINT_NAMES[:15]:
        raise T2LMError(f"{path}: unexpected humanoid joints {names}")
    for name, kind in _FRAME_JOINTS:
        if joints[names.index(name)].kind != kind:
            raise T2LMError(f"{path}: joint {name!r} is {joints[names.index(name)].kind}, expected {kind}")

    def collision(link: str) -> tuple[np.ndarray, ET.Element]:
        element = links[link].find("collision")
        return _floats(element.find("origin").get("xyz"), 3, "collision origin", path) * scale, element

    def origin(name: str) -> np.ndarray:
        return joints[names.index(name)].origin

    # Points the humanoid lacks, rigidly attached to its links, placed from the URDF geometry.
    head_centre, _ = collision("neck")  # the head sphere
    foot_centre, foot = collision("right_ankle")  # the foot box; the left one is identical
    foot_size = _floats(foot.find("geometry/box").get("size"), 3, "foot box size", path) * scale
    toe = np.array([foot_centre[0] + foot_size[0] / 2 - 0.015, foot_centre[1] - foot_size[1] / 2 + 0.01, 0.0])
    sites = {
        "spine1": ("root", 0.47 * origin("chest")),
        "spine2": ("chest", np.zeros(3)),
        "spine3": ("chest", 0.2 * origin("neck")),
        "right_collar": ("chest", 0.55 * origin("neck") + 0.45 * origin("right_shoulder") - [0, 0.03, 0]),
        "left_collar": ("chest", 0.55 * origin("neck") + 0.45 * origin("left_shoulder") - [0, 0.03, 0]),
        "head": ("neck", 0.5 * head_centre),
        "right_toe": ("right_ankle", toe),
        "left_toe": ("left_ankle", toe),
    }
    return _Humanoid(tuple(joints), {key: (names.index(link), offset) for key, (link, offset) in sites.items()})


# ----------------------------------------------------------------------------------------------
# Clips


@dataclasses.dataclass(frozen=True)
class _Clip:
    times: np.ndarray  # [T] seconds from the first frame
    durations: np.ndarray  # the frame durations that count (all but the last frame's; a lone frame's own)
    root_position: np.ndarray  # [T, 3]
    rotations: dict  # joint name -> [T, 4] unit quaternions (w, x, y, z) or [T] angles; "root" included
    source: str


def _read_clip(path: Path) -> _Clip:
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as error:
        raise T2LMError(f"{path}: not a readable DeepMimic motion (JSON: {error})") from error
    frames = data.get("Frames") if isinstance(data, dict) else None
    if not isinstance(frames, list) or not frames:
        raise T2LMError(f"{path}: no \"Frames\" list of a DeepMimic motion")
    for index, frame in enumerate(frames):
        if not isinstance(frame, list) or len(frame) != FRAME_WIDTH:
            width = len(frame) if isinstance(frame, list) else type(frame).__name__
            raise T2LMError(f"{path}: frame {index} has {width} values, expected {FRAME_WIDTH}")
    try:
        values = np.array(frames, np.float64)
    except (TypeError, ValueError) as error:
        raise T2LMError(f"{path}: frames must hold numbers ({error})") from error
    check_finite(values, f"{path}: Frames")
    durations = values[:-1, 0] if len(values) > 1 else values[:, 0]
    if np.any(durations <= 0):
        bad = int(np.argmax(durations <= 0))
        raise T2LMError(f"{path}: frame {bad} has non-positive duration {durations[bad]}")
    rotations = {}
    column = 4
    for name, kind in (("root", "spherical"),) + _FRAME_JOINTS:
        if kind == "spherical":
            quaternion = values[:, column:column + 4]
            norm = np.linalg.norm(quaternion, axis=-1, keepdims=True)
            if np.any(norm < 1e-6):
                bad = int(np.argmax(norm[:, 0] < 1e-6))
                raise T2LMError(f"{path}: frame {bad} has a zero quaternion for joint {name!r}")
            rotations[name] = quaternion / norm
            column += 4
        else:
            rotations[name] = values[:, column]
            column += 1
    times = np.concatenate([[0.0], np.cumsum(values[:-1, 0])])
    return _Clip(times, durations, values[:, 1:4], rotations, str(path))


def _native_fps(clip: _Clip) -> float:
    """1 / the median frame duration, rounded to a whole number when within 0.1% of one."""
    fps = 1.0 / float(np.median(clip.durations))
    return float(round(fps)) if abs(fps - round(fps)) < 1e-3 * fps else fps


def _slerp(q0: np.ndarray, q1: np.ndarray, frac: np.ndarray) -> np.ndarray:
    """Shortest-path spherical interpolation of unit quaternions [N, 4] with weights [N]."""
    dot = np.sum(q0 * q1, axis=-1)
    q1 = np.where(dot[:, None] < 0, -q1, q1)
    dot = np.clip(np.abs(dot), -1.0, 1.0)
    angle = np.arccos(dot)
    sin = np.sin(angle)
    small = sin < 1e-8
    safe = np.where(small, 1.0, sin)
    w0 = np.where(small, 1.0 - frac, np.sin((1.0 - frac) * angle) / safe)
    w1 = np.where(small, frac, np.sin(frac * angle) / safe)
    out = w0[:, None] * q0 + w1[:, None] * q1
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def _resample_clip(clip: _Clip, fps: float) -> _Clip:
    """The clip at frame times k / fps (within its length): slerp for quaternions, linear otherwise."""
    if not fps > 0:
        raise T2LMError(f"fps must be positive, got {fps}")
    end = clip.times[-1]
    times = np.arange(int(np.floor(end * fps + 1e-9)) + 1) / fps
    upper = np.clip(np.searchsorted(clip.times, times, side="right"), 1, max(len(clip.times) - 1, 1))
    lower = upper - 1
    if len(clip.times) == 1:
        upper = lower
        frac = np.zeros_like(times)
    else:
        frac = np.clip((times - clip.times[lower]) / (clip.times[upper] - clip.times[lower]), 0.0, 1.0)
    rotations = {}
    for name, value in clip.rotations.items():
        if value.ndim == 2:
            rotations[name] = _slerp(value[lower], value[upper], frac)
        else:
            rotations[name] = value[lower] * (1 - frac) + value[upper] * frac
    position = clip.root_position[lower] * (1 - frac[:, None]) + clip.root_position[upper] * frac[:, None]
    return _Clip(times, np.full(max(len(times) - 1, 1), 1.0 / fps), position, rotations, clip.source)


# ----------------------------------------------------------------------------------------------
# Forward kinematics


def _quaternion_matrix(q: np.ndarray) -> np.ndarray:
    """[..., 4] unit quaternions (w, x, y, z) -> [..., 3, 3] rotation matrices.

    numpy float64, like the rest of this reader: `rotations.quat_to_matrix` computes the same in
    jax, but eager jax calls on many small per-clip shapes cost a compilation each.
    """
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def _axis_angle_matrix(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotation by `angle` [T] about the unit `axis` [3] -> [T, 3, 3]."""
    half = 0.5 * np.asarray(angle)[:, None]
    return _quaternion_matrix(np.concatenate([np.cos(half), np.sin(half) * axis], axis=-1))


def _link_frames(clip: _Clip, humanoid: _Humanoid) -> tuple[np.ndarray, np.ndarray]:
    """World rotations [T, L, 3, 3] and origins [T, L, 3] of the humanoid's links (URDF joint order)."""
    count = len(clip.times)
    rotations = np.zeros((count, len(humanoid.joints), 3, 3))
    origins = np.zeros((count, len(humanoid.joints), 3))
    for index, joint in enumerate(humanoid.joints):
        if joint.parent < 0:  # the base carries the root position and orientation
            parent_rotation = _quaternion_matrix(clip.rotations["root"])
            parent_origin = clip.root_position
        else:
            parent_rotation, parent_origin = rotations[:, joint.parent], origins[:, joint.parent]
        local = np.broadcast_to(joint.origin_rotation, (count, 3, 3))
        if joint.kind == "spherical" and joint.name != "root":
            local = local @ _quaternion_matrix(clip.rotations[joint.name])
        elif joint.kind == "revolute":
            local = local @ _axis_angle_matrix(joint.axis, clip.rotations[joint.name])
        elif joint.kind != "fixed":
            raise T2LMError(f"{clip.source}: URDF joint {joint.name!r} of type {joint.kind!r} is not supported")
        origins[:, index] = parent_origin + np.einsum("tij,j->ti", parent_rotation, joint.origin)
        rotations[:, index] = parent_rotation @ local
    return rotations, origins


def _site(name: str, rotations: np.ndarray, origins: np.ndarray, humanoid: _Humanoid) -> np.ndarray:
    link, offset = humanoid.sites[name]
    return origins[:, link] + np.einsum("tij,j->ti", rotations[:, link], offset)


def _clip_at(path_or_name: PathOrName, fps: float | None) -> _Clip:
    clip = _read_clip(_resolve(path_or_name))
    if fps is None:
        if np.ptp(clip.durations) < 1e-6:
            return clip
        fps = _native_fps(clip)
    return _resample_clip(clip, fps)


# ----------------------------------------------------------------------------------------------
# Public readers


def read_deepmimic(path_or_name: PathOrName, fps: float | None = None) -> Mocap:
    """Joint positions of a DeepMimic clip (a file path or a `list_deepmimic_clips` name).

    Joints are `DEEPMIMIC_JOINT_NAMES`: the URDF joints (link origins from forward kinematics) plus
    end sites "head", "right_toe", "left_toe". Metres, DeepMimic's axes (Y up, rest pose facing +x,
    right side +z). `fps=None` keeps the file's frames (fps = 1 / frame duration; a clip with uneven
    durations is slerp-resampled to 1 / the median one); otherwise the rotations are slerp-resampled
    to `fps` before forward kinematics.
    """
    clip = _clip_at(path_or_name, fps)
    humanoid = _load_humanoid()
    rotations, origins = _link_frames(clip, humanoid)
    sites = [_site(name, rotations, origins, humanoid) for name in ("head", "right_toe", "left_toe")]
    joints = np.concatenate([origins, np.stack(sites, axis=1)], axis=1).astype(np.float32)
    parents = tuple(joint.parent for joint in humanoid.joints) + (2, 5, 11)
    check_finite(joints, f"{clip.source}: joints")
    return Mocap(joints, DEEPMIMIC_JOINT_NAMES, parents, fps or _native_fps(clip), clip.source)


# T2M joint -> ("joint", DeepMimic joint) or ("site", synthesised point).
_T2M_SOURCES = (
    ("joint", "root"), ("joint", "left_hip"), ("joint", "right_hip"), ("site", "spine1"),
    ("joint", "left_knee"), ("joint", "right_knee"), ("site", "spine2"), ("joint", "left_ankle"),
    ("joint", "right_ankle"), ("site", "spine3"), ("site", "left_toe"), ("site", "right_toe"),
    ("joint", "neck"), ("site", "left_collar"), ("site", "right_collar"), ("site", "head"),
    ("joint", "left_shoulder"), ("joint", "right_shoulder"), ("joint", "left_elbow"),
    ("joint", "right_elbow"), ("joint", "left_wrist"), ("joint", "right_wrist"),
)

# DeepMimic (forward +x, right +z) -> T2M (forward +z, left +x): a -90 degree turn about +y.
DEEPMIMIC_TO_T2M_AXES = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])


def deepmimic_to_t2m(path_or_name: PathOrName, fps: float = 20.0) -> np.ndarray:
    """A DeepMimic clip as T2M's 22 joints: float32 [T, 22, 3], metres, Y up, floor at y = 0.

    The rotations are slerp-resampled to `fps` (frame k at k / fps), then forward kinematics places
    the humanoid's joints and the points it lacks (spines, collars, head, toes; see `_load_humanoid`),
    so bone lengths are exactly constant. Axes are turned about +y so that the rest pose faces +z
    with its left at +x, as in T2M.
    """
    if isinstance(path_or_name, Mocap):
        raise T2LMError("deepmimic_to_t2m needs the clip's rotations: pass its path or clip name, not a Mocap")
    clip = _clip_at(path_or_name, fps)
    humanoid = _load_humanoid()
    rotations, origins = _link_frames(clip, humanoid)
    joints = np.stack([
        origins[:, humanoid.index(name)] if kind == "joint" else _site(name, rotations, origins, humanoid)
        for kind, name in _T2M_SOURCES
    ], axis=1)
    joints = np.einsum("ij,tkj->tki", DEEPMIMIC_TO_T2M_AXES, joints).astype(np.float32)
    check_finite(joints, f"{clip.source}: T2M joints")
    return joints


__all__: Sequence[str] = (
    "DEEPMIMIC_JOINT_NAMES", "list_deepmimic_clips", "read_deepmimic", "deepmimic_to_t2m",
)
