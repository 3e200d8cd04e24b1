"""Reading and writing Biovision Hierarchy (BVH) motion capture files.

Conventions (those of the Biovision format as commonly documented):
  * The HIERARCHY is a tree of ROOT / JOINT blocks, each with an OFFSET (x y z, the joint's rest position
    in its parent's frame) and CHANNELS (0-6 of Xposition Yposition Zposition Xrotation Yrotation
    Zrotation, in any order). "End Site" blocks carry only an OFFSET.
  * Rotation channels are Euler angles in degrees, composed in the order they are listed:
    for channels c1 c2 c3, R = R_c1 @ R_c2 @ R_c3 (intrinsic rotations; column vectors).
  * A joint's local translation is OFFSET plus its position channels (if any), so a root with
    OFFSET 0 and position channels sits at the channel values; rotation-only joints sit at OFFSET.
  * World positions: p_j = p_parent + G_parent @ (offset_j + t_j), G_j = G_parent @ R_j.
  * fps = 1 / Frame Time (snapped to an integer when within 0.01%, see `BvhFile.fps`).

Joints are returned in the order they are declared (depth first), which is also the order of the
channel columns. End sites are included by default as joints named `<parent>_end` (made unique
with a number if that name is taken); `read_bvh(..., end_sites=False)` drops them.

Units: `read_bvh(units=None)` detects the length unit from the rest-pose size `h`, the largest
extent along x, y or z of all rest-pose joint positions (end sites included), in file units,
taking the unit that makes a person plausible (about 1.6 m of joint-to-joint extent):

    h < 7          -> "m"     (1 unit = 1 m)
    7 <= h < 42    -> "cmu"   (CMU ASF length units, 1 unit = 0.0254 / 0.45 m = 5.644 cm; the
                               common CMU BVH conversions stand about 25-30 units tall)
    42 <= h < 100  -> "inch"  (1 unit = 2.54 cm)
    100 <= h < 500 -> "cm"
    h >= 500       -> "mm"

(the boundaries are the rounded geometric midpoints between the sizes a 1.6 m person has in each
unit). The result carries the unit as `.unit` and the scale as `.metres_per_unit`, and the
choice is logged at INFO level. Pass `units=` to override.
"""

from __future__ import annotations

import dataclasses
import io
import logging
import math
import os
import re
import warnings
from typing import Optional, Sequence, Union

import numpy as np

from t2lm_jax.errors import T2LMError
from t2lm_jax.motion.mocap import Mocap, check_finite

_LOG = logging.getLogger(__name__)

CHANNEL_NAMES = ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")
_CHANNEL_BY_LOWER = {name.lower(): name for name in CHANNEL_NAMES}

# Metres per file unit.
UNIT_SCALES = {
    "m": 1.0,
    "cm": 0.01,
    "mm": 0.001,
    "inch": 0.0254,
    "in": 0.0254,
    "cmu": 0.0254 / 0.45,
}

# (upper bound of the rest-pose extent in file units, unit), checked in order; see the module doc.
_UNIT_DETECTION = ((7.0, "m"), (42.0, "cmu"), (100.0, "inch"), (500.0, "cm"), (math.inf, "mm"))


class BvhWarning(UserWarning):
    """Something a BVH exporter got wrong that the reader works around (named with the file and line)."""


@dataclasses.dataclass(frozen=True)
class BvhSkeleton:
    """The HIERARCHY section of a BVH file, in file units.

    Attributes:
      names: joint names in declaration order (end sites named `<parent>_end`).
      parents: parent index per joint (-1 for a root).
      offsets: [J, 3] float64 OFFSET of each joint in its parent's frame.
      channels: per joint, its channel names in file order (() for end sites).
      end_site: per joint, whether it is an End Site.
    """

    names: tuple[str, ...]
    parents: tuple[int, ...]
    offsets: np.ndarray
    channels: tuple[tuple[str, ...], ...]
    end_site: tuple[bool, ...]

    @property
    def num_joints(self) -> int:
        return len(self.names)

    @property
    def num_channels(self) -> int:
        return sum(len(c) for c in self.channels)

    def channel_starts(self) -> tuple[int, ...]:
        """The first motion column of each joint's channels."""
        starts, column = [], 0
        for joint_channels in self.channels:
            starts.append(column)
            column += len(joint_channels)
        return tuple(starts)

    def rest_positions(self) -> np.ndarray:
        """[J, 3] world positions with all channels zero (offsets only), file units."""
        positions = np.zeros((self.num_joints, 3))
        for joint, parent in enumerate(self.parents):
            positions[joint] = self.offsets[joint] + (positions[parent] if parent >= 0 else 0.0)
        return positions


@dataclasses.dataclass(frozen=True)
class BvhFile:
    """A parsed BVH file: skeleton, raw channel values [T, C] (file order) and frame time (s)."""

    skeleton: BvhSkeleton
    motion: np.ndarray
    frame_time: float
    path: str = ""

    @property
    def fps(self) -> float:
        """1 / Frame Time, snapped to the nearest integer when within 0.01% of it.

        Frame Time is usually written rounded (0.0333333, 0.008333), which would otherwise give
        30.00003 or 120.0048 fps; 29.97 fps (0.0333667) stays 29.97.
        """
        fps = 1.0 / self.frame_time
        nearest = round(fps)
        return float(nearest) if nearest > 0 and abs(fps - nearest) <= 1e-4 * fps else fps

    @property
    def num_frames(self) -> int:
        return int(self.motion.shape[0])

    def world_positions(self) -> np.ndarray:
        """[T, J, 3] float64 world joint positions in file units."""
        return forward_kinematics(self.skeleton, self.motion)


@dataclasses.dataclass(frozen=True)
class BvhMocap(Mocap):
    """A `Mocap` read from BVH, with the unit it was read in.

    Attributes (beyond Mocap's):
      unit: the unit name ("m", "cm", "mm", "inch", "cmu") or "custom" for a numeric scale.
      metres_per_unit: the scale applied to the file's lengths.
      end_site: per joint, whether it is an End Site.
    """

    unit: str = "m"
    metres_per_unit: float = 1.0
    end_site: tuple[bool, ...] = ()


# --------------------------------------------------------------------------- parsing

_TOKEN_RE = re.compile(r"[{}]|[^\s{}]+")


class _Tokens:
    """Hierarchy tokens with their 1-based line numbers."""

    def __init__(self, lines: Sequence[tuple[int, str]], path: str, end_line: int):
        self.items: list[tuple[str, int]] = []
        self.line_text: dict[int, list[str]] = {}
        for lineno, text in lines:
            tokens = _TOKEN_RE.findall(text)
            self.line_text[lineno] = tokens
            self.items.extend((tok, lineno) for tok in tokens)
        self.pos = 0
        self.path = path
        self.end_line = end_line  # the MOTION line (or last line + 1)

    def peek(self) -> Optional[tuple[str, int]]:
        return self.items[self.pos] if self.pos < len(self.items) else None

    def next(self, what: str) -> tuple[str, int]:
        item = self.peek()
        if item is None:
            raise T2LMError(f"{self.path}: line {self.end_line}: hierarchy ended while expecting {what}")
        self.pos += 1
        return item

    def rest_of_line(self, lineno: int) -> list[str]:
        """Consumes the remaining non-brace tokens on line `lineno`."""
        taken = []
        while self.pos < len(self.items) and self.items[self.pos][1] == lineno:
            token = self.items[self.pos][0]
            if token in "{}":
                break
            taken.append(token)
            self.pos += 1
        return taken

    def error(self, lineno: int, message: str) -> T2LMError:
        return T2LMError(f"{self.path}: line {lineno}: {message}")


def _parse_float(tokens: _Tokens, what: str) -> float:
    token, lineno = tokens.next(what)
    try:
        value = float(token)
    except ValueError:
        raise tokens.error(lineno, f"{what}: {token!r} is not a number") from None
    if not math.isfinite(value):
        raise tokens.error(lineno, f"{what}: {token!r} is not finite")
    return value


# Frame Times outside [MIN_FRAME_TIME, MAX_FRAME_TIME] seconds are refused: 10000 to 1 frames per second covers
# every capture rate (24-480 fps) with room to spare; beyond them fps overflows (a denormal Frame Time) or a
# resampling to 20 fps would allocate 20 frames per second of a clip whose frames are hours apart.
MIN_FRAME_TIME, MAX_FRAME_TIME = 1e-4, 1.0

# Deeper nesting than this is refused (real skeletons are a few dozen joints deep; the parser recurses per level).
MAX_HIERARCHY_DEPTH = 256


class _HierarchyBuilder:
    def __init__(self, tokens: _Tokens):
        self.tokens = tokens
        self.names: list[str] = []
        self.parents: list[int] = []
        self.offsets: list[Optional[tuple[float, float, float]]] = []
        self.channels: list[Optional[tuple[str, ...]]] = []
        self.end_site: list[bool] = []
        self.lines: list[int] = []

    def parse_block(self, kind: str, name: str, lineno: int, parent: int, depth: int = 0) -> None:
        """Parses `{ ... }` of a ROOT, JOINT or End Site whose keyword was on `lineno` (`depth` joints deep)."""
        tokens = self.tokens
        if depth > MAX_HIERARCHY_DEPTH:
            raise tokens.error(lineno, f"the hierarchy is nested more than {MAX_HIERARCHY_DEPTH} joints deep "
                                       f"(no body skeleton is); is this a BVH file?")
        index = len(self.names)
        self.names.append(name)
        self.parents.append(parent)
        self.offsets.append(None)
        self.channels.append(None)
        self.end_site.append(kind == "End Site")
        self.lines.append(lineno)
        label = f"{kind} {name}" if kind != "End Site" else f"End Site of {self.names[parent]}"

        token, tok_line = tokens.next(f"'{{' after {label} (line {lineno})")
        if token != "{":
            raise tokens.error(tok_line, f"expected '{{' after {label}, got {token!r}")
        while True:
            item = tokens.peek()
            if item is None:
                raise tokens.error(
                    tokens.end_line,
                    f"unbalanced braces: {label} opened at line {lineno} is not closed before the "
                    "end of the hierarchy",
                )
            token, tok_line = tokens.next("a hierarchy keyword")
            keyword = token.upper()
            if token == "}":
                break
            if keyword == "OFFSET":
                if self.offsets[index] is not None:
                    raise tokens.error(tok_line, f"second OFFSET in {label}")
                self.offsets[index] = tuple(
                    _parse_float(tokens, f"OFFSET of {label}") for _ in range(3))
            elif keyword == "CHANNELS":
                if kind == "End Site":
                    raise tokens.error(tok_line, f"{label} cannot have CHANNELS")
                if self.channels[index] is not None:
                    raise tokens.error(tok_line, f"second CHANNELS in {label}")
                count_token, count_line = tokens.next(f"the channel count of {label}")
                if not re.fullmatch(r"\d+", count_token) or int(count_token) > 6:
                    raise tokens.error(count_line, f"bad channel count {count_token!r} in {label} (0-6)")
                names = []
                for _ in range(int(count_token)):
                    channel, channel_line = tokens.next(f"a channel name of {label}")
                    canonical = _CHANNEL_BY_LOWER.get(channel.lower())
                    if canonical is None:
                        raise tokens.error(
                            channel_line,
                            f"unknown channel {channel!r} in {label} (expected one of "
                            f"{', '.join(CHANNEL_NAMES)})",
                        )
                    if canonical in names:
                        raise tokens.error(channel_line, f"channel {canonical} listed twice in {label}")
                    names.append(canonical)
                self.channels[index] = tuple(names)
            elif keyword == "JOINT":
                if kind == "End Site":
                    raise tokens.error(tok_line, f"{label} cannot have child joints")
                self._child("JOINT", tok_line, index, depth + 1)
            elif keyword == "END":
                if kind == "End Site":
                    raise tokens.error(tok_line, f"{label} cannot have child joints")
                site, site_line = tokens.next("'Site' after 'End'")
                if site.upper() != "SITE":
                    raise tokens.error(site_line, f"expected 'End Site', got 'End {site}'")
                self.parse_block("End Site", self._end_name(self.names[index]), tok_line, index, depth + 1)
            elif keyword == "ROOT":
                raise tokens.error(tok_line, f"ROOT inside {label} (opened at line {lineno}); "
                                             "unbalanced braces?")
            else:
                raise tokens.error(tok_line, f"unexpected {token!r} in {label}")

        if self.offsets[index] is None:
            raise tokens.error(lineno, f"{label} has no OFFSET")
        if self.channels[index] is None:
            if kind == "End Site":
                self.channels[index] = ()
            else:
                raise tokens.error(lineno, f"{label} has no CHANNELS")

    def _child(self, kind: str, lineno: int, parent: int, depth: int = 0) -> None:
        name_tokens = self.tokens.rest_of_line(lineno)
        if not name_tokens:
            raise self.tokens.error(lineno, f"{kind} without a name")
        name = " ".join(name_tokens)
        if any(n == name and not e for n, e in zip(self.names, self.end_site)):
            raise self.tokens.error(lineno, f"joint name {name!r} used twice")
        self.parse_block(kind, name, lineno, parent, depth)

    def _end_name(self, parent_name: str) -> str:
        name, number = f"{parent_name}_end", 1
        while name in self.names:
            name, number = f"{parent_name}_end{number}", number + 1
        return name

    def parse(self) -> BvhSkeleton:
        tokens = self.tokens
        token, lineno = tokens.next("HIERARCHY")
        if token.upper() != "HIERARCHY":
            raise tokens.error(lineno, f"expected HIERARCHY, got {token!r}")
        while tokens.peek() is not None:
            token, lineno = tokens.next("ROOT")
            if token.upper() == "ROOT":
                self._child("ROOT", lineno, -1)
            elif token == "}":
                raise tokens.error(lineno, "unbalanced braces: '}' without a matching '{'")
            else:
                raise tokens.error(lineno, f"expected ROOT, got {token!r}")
        if not self.names:
            raise tokens.error(tokens.end_line, "no ROOT joint in HIERARCHY")
        # End sites may share a name with a later-declared joint; make them unique afterwards.
        names = list(self.names)
        for index, is_end in enumerate(self.end_site):
            if is_end and names.count(names[index]) > 1:
                base, number = names[index], 1
                while f"{base}{number}" in names:
                    number += 1
                names[index] = f"{base}{number}"
        return BvhSkeleton(
            names=tuple(names),
            parents=tuple(self.parents),
            offsets=np.asarray(self.offsets, np.float64).reshape(-1, 3),
            channels=tuple(self.channels),
            end_site=tuple(self.end_site),
        )


def _read_text(path: Union[str, os.PathLike]) -> str:
    path = os.fspath(path)
    if not os.path.exists(path):
        raise T2LMError(f"{path}: no such BVH file")
    if os.path.isdir(path):
        raise T2LMError(f"{path}: is a directory, not a BVH file")
    try:
        with open(path, "r", encoding="utf-8-sig", errors="replace") as handle:  # a BOM (Windows tools) is dropped
            return handle.read()
    except OSError as err:
        raise T2LMError(f"{path}: cannot read BVH file ({err.strerror})") from None


def parse_bvh(path: Union[str, os.PathLike]) -> BvhFile:
    """Parses a BVH file into its skeleton, raw motion values and frame time.

    Raises T2LMError (naming the file and line) for a missing file, a broken hierarchy, a missing
    or malformed MOTION header, a frame line with the wrong number of values or a non-numeric
    value, or a Frame Time outside [MIN_FRAME_TIME, MAX_FRAME_TIME] seconds. A `Frames:` count that
    differs from the frame lines present (real exporters write one too many or too few) is a
    `BvhWarning` naming the file and line, given once the file has been read; the lines are used (the
    count is never allocated). CRLF line ends, tabs, blank lines and OFFSET values over several lines
    are read as such.
    """
    path = os.fspath(path)
    lines = _read_text(path).splitlines()

    motion_line = None
    for index, text in enumerate(lines):
        stripped = text.strip()
        if stripped.split()[:1] == ["MOTION"]:
            motion_line = index
            break
    hierarchy_end = motion_line if motion_line is not None else len(lines)
    tokens = _Tokens([(i + 1, lines[i]) for i in range(hierarchy_end)], path, hierarchy_end + 1)
    if not tokens.items:
        raise T2LMError(f"{path}: empty file or no HIERARCHY section")
    skeleton = _HierarchyBuilder(tokens).parse()
    if motion_line is None:
        raise T2LMError(f"{path}: missing MOTION section after the HIERARCHY (end of file at line "
                        f"{len(lines)})")

    # MOTION header: "Frames: N" and "Frame Time: t" on the next non-blank lines.
    cursor = motion_line + 1

    def next_header(label: str, pattern: str) -> tuple[str, int]:
        nonlocal cursor
        while cursor < len(lines) and not lines[cursor].strip():
            cursor += 1
        if cursor >= len(lines):
            raise T2LMError(f"{path}: line {cursor + 1}: missing '{label}' line in MOTION section")
        match = re.fullmatch(pattern, lines[cursor].strip(), flags=re.IGNORECASE)
        if match is None:
            raise T2LMError(f"{path}: line {cursor + 1}: expected '{label} ...', got "
                            f"{lines[cursor].strip()[:60]!r}")
        cursor += 1
        return match.group(1), cursor

    frames_text, frames_line = next_header("Frames:", r"Frames\s*:\s*(\S+)")
    if not re.fullmatch(r"\d+", frames_text):
        raise T2LMError(f"{path}: line {frames_line}: bad frame count {frames_text!r}")
    declared_frames = frames_text.lstrip("0") or "0"  # compared as text: int() refuses 4301+ digits
    time_text, time_line = next_header("Frame Time:", r"Frame\s+Time\s*:\s*(\S+)")
    try:
        frame_time = float(time_text)
    except ValueError:
        raise T2LMError(f"{path}: line {time_line}: Frame Time {time_text!r} is not a number") from None
    if not (math.isfinite(frame_time) and frame_time > 0):
        raise T2LMError(f"{path}: line {time_line}: Frame Time must be positive, got {time_text}")
    if not MIN_FRAME_TIME <= frame_time <= MAX_FRAME_TIME:
        raise T2LMError(f"{path}: line {time_line}: Frame Time {time_text} s is not that of motion capture "
                        f"(between {MIN_FRAME_TIME:g} s and {MAX_FRAME_TIME:g} s: 1 to 10000 frames per second)")

    num_channels = skeleton.num_channels
    frame_lines = [(i + 1, lines[i]) for i in range(cursor, len(lines)) if lines[i].strip()]
    rows = [text.split() for _, text in frame_lines]
    for (lineno, _), row in zip(frame_lines, rows):
        if len(row) != num_channels:
            raise T2LMError(f"{path}: line {lineno}: frame has {len(row)} values, the hierarchy "
                            f"declares {num_channels} channels")
    num_frames = len(rows)
    try:
        motion = np.array(rows, dtype=np.float64).reshape(num_frames, num_channels)
    except ValueError:
        for (lineno, _), row in zip(frame_lines, rows):
            for column, token in enumerate(row):
                try:
                    float(token)
                except ValueError:
                    raise T2LMError(f"{path}: line {lineno}: value {column + 1} ({token!r}) is not a "
                                    "number") from None
        raise  # not reached: some token failed above
    if not np.all(np.isfinite(motion)):
        frame, column = np.argwhere(~np.isfinite(motion))[0]
        raise T2LMError(f"{path}: line {frame_lines[frame][0]}: value {column + 1} is not finite")
    if declared_frames != str(num_frames) and num_frames:  # warned once the file is read (no frames: an error)
        shown = declared_frames if len(declared_frames) <= 20 else f"a {len(declared_frames)}-digit number"
        warnings.warn(f"{path}: line {frames_line}: header says Frames: {shown} but {num_frames} frame "
                      f"lines follow; using the {num_frames} lines", BvhWarning, stacklevel=2)
    return BvhFile(skeleton=skeleton, motion=motion, frame_time=frame_time, path=path)


# --------------------------------------------------------------------------- kinematics

_AXIS = {"X": 0, "Y": 1, "Z": 2}


def _axis_rotations(axis: int, radians: np.ndarray) -> np.ndarray:
    """[..., 3, 3] rotations by `radians` about coordinate axis `axis` (right-handed)."""
    cos, sin = np.cos(radians), np.sin(radians)
    matrices = np.zeros(radians.shape + (3, 3))
    i, j = ((1, 2), (2, 0), (0, 1))[axis]
    matrices[..., axis, axis] = 1.0
    matrices[..., i, i] = cos
    matrices[..., j, j] = cos
    matrices[..., i, j] = -sin
    matrices[..., j, i] = sin
    return matrices


def forward_kinematics(skeleton: BvhSkeleton, motion: np.ndarray) -> np.ndarray:
    """[T, J, 3] float64 world positions (file units) from raw channel values [T, C]."""
    motion = np.asarray(motion, np.float64)
    num_frames = motion.shape[0]
    starts = skeleton.channel_starts()
    positions = np.zeros((num_frames, skeleton.num_joints, 3))
    globals_ = np.zeros((num_frames, skeleton.num_joints, 3, 3))
    for joint, parent in enumerate(skeleton.parents):
        translation = np.broadcast_to(skeleton.offsets[joint], (num_frames, 3)).copy()
        rotation = np.broadcast_to(np.eye(3), (num_frames, 3, 3))
        for k, channel in enumerate(skeleton.channels[joint]):
            values = motion[:, starts[joint] + k]
            axis = _AXIS[channel[0]]
            if channel.endswith("position"):
                translation[:, axis] += values
            else:
                rotation = rotation @ _axis_rotations(axis, np.deg2rad(values))
        if parent < 0:
            positions[:, joint] = translation
            globals_[:, joint] = rotation
        else:
            parent_rotation = globals_[:, parent]
            positions[:, joint] = positions[:, parent] + np.einsum("tij,tj->ti", parent_rotation,
                                                                   translation)
            globals_[:, joint] = parent_rotation @ rotation
    return positions


# --------------------------------------------------------------------------- units


def detect_unit(rest_extent: float) -> str:
    """The unit name for a rest-pose extent (largest axis extent, file units); see the module doc."""
    for upper, unit in _UNIT_DETECTION:
        if rest_extent < upper:
            return unit
    return "mm"


def _resolve_units(units: Union[None, str, float], skeleton: BvhSkeleton, path: str
                   ) -> tuple[str, float]:
    if units is None:
        rest = skeleton.rest_positions()
        extent = float(np.max(rest.max(axis=0) - rest.min(axis=0))) if len(rest) else 0.0
        if extent <= 0.0:
            _LOG.warning("%s: rest pose has zero size; assuming metres (pass units= to override)", path)
            return "m", 1.0
        unit = detect_unit(extent)
        _LOG.info("%s: rest-pose extent %.4g file units -> unit %r (%g m per unit)", path, extent, unit,
                  UNIT_SCALES[unit])
        return unit, UNIT_SCALES[unit]
    if isinstance(units, str):
        key = units.strip().lower()
        if key not in UNIT_SCALES:
            raise T2LMError(f"{path}: unknown units {units!r}; expected one of "
                            f"{', '.join(sorted(UNIT_SCALES))} or a number of metres per unit")
        return ("inch" if key == "in" else key), UNIT_SCALES[key]
    try:
        scale = float(units)
    except (TypeError, ValueError):
        raise T2LMError(f"{path}: units must be a unit name or a number, got {units!r}") from None
    if not (math.isfinite(scale) and scale > 0):
        raise T2LMError(f"{path}: units scale must be a positive number of metres per unit, "
                        f"got {units!r}")
    return "custom", scale


def read_bvh(path: Union[str, os.PathLike], units: Union[None, str, float] = None,
             end_sites: bool = True) -> BvhMocap:
    """Reads a BVH file into world joint positions in metres.

    Args:
      path: the .bvh file.
      units: "m", "cm", "mm", "inch" ("in"), "cmu", a float (metres per file unit), or None to
        detect from the rest-pose size (see the module doc; the result's `.unit` tells which).
      end_sites: include End Sites as joints named `<parent>_end`.

    Returns:
      BvhMocap with joints [T, J, 3] float32 metres in the file's own axes, names, parents, fps
      (1 / Frame Time, see `BvhFile.fps`), source (the path), unit, metres_per_unit and end_site flags.
    """
    path = os.fspath(path)
    bvh = parse_bvh(path)
    if bvh.num_frames == 0:
        raise T2LMError(f"{path}: the MOTION section has no frames")
    unit, scale = _resolve_units(units, bvh.skeleton, path)
    positions = bvh.world_positions() * scale
    skeleton = bvh.skeleton
    keep = [j for j in range(skeleton.num_joints) if end_sites or not skeleton.end_site[j]]
    new_index = {old: new for new, old in enumerate(keep)}
    parents = tuple(new_index[skeleton.parents[j]] if skeleton.parents[j] >= 0 else -1 for j in keep)
    joints = positions[:, keep].astype(np.float32)
    check_finite(joints, f"{path}: joint positions")
    return BvhMocap(
        joints=joints,
        names=tuple(skeleton.names[j] for j in keep),
        parents=parents,
        fps=bvh.fps,
        source=path,
        unit=unit,
        metres_per_unit=scale,
        end_site=tuple(skeleton.end_site[j] for j in keep),
    )


# --------------------------------------------------------------------------- writing


def _depth_first_order(parents: Sequence[int]) -> list[int]:
    children: list[list[int]] = [[] for _ in parents]
    roots = []
    for joint, parent in enumerate(parents):
        (roots if parent < 0 else children[parent]).append(joint)
    order, stack = [], list(reversed(roots))
    while stack:
        joint = stack.pop()
        order.append(joint)
        stack.extend(reversed(children[joint]))
    return order


def _check_order(order: str, what: str) -> str:
    normalized = order.upper()
    if sorted(normalized) != ["X", "Y", "Z"]:
        raise T2LMError(f"{what}: channel order must be a permutation of XYZ, got {order!r}")
    return normalized


def write_bvh(
    path: Union[str, os.PathLike],
    names: Sequence[str],
    parents: Sequence[int],
    offsets: np.ndarray,
    rotations_deg: np.ndarray,
    root_positions: np.ndarray,
    fps: float,
    channel_order: Union[str, Sequence[str]] = "ZXY",
    end_sites: Optional[Sequence[bool]] = None,
) -> tuple[int, ...]:
    """Writes a one-root skeleton and its motion as a BVH file.

    Args:
      path: the output file.
      names: J joint names (no line breaks).
      parents: J parent indices, exactly one -1.
      offsets: [J, 3] rest offsets of each joint in its parent's frame (the root's is its OFFSET),
        in the file's unit (no scaling is applied).
      rotations_deg: [T, J, 3] local Euler angles in degrees; angle k is about axis channel_order[k],
        composed R = R_1 @ R_2 @ R_3 (the BVH convention). Ignored for end sites.
      root_positions: [T, 3] root position channels (added to the root OFFSET by readers).
      fps: frames per second (Frame Time = 1 / fps).
      channel_order: "ZXY"-style rotation order, one for all joints or one per joint.
      end_sites: per joint, write it as an End Site (leaves only, not the root). None: leaves
        whose name ends in "_end" become End Sites, as `read_bvh` names them.

    Returns:
      The written joint order (depth first, children in index order): `read_bvh(path).names`
      equals `[names[j] for j in order]` except that end sites are renamed `<parent>_end`.
    """
    path = os.fspath(path)
    names = [str(n) for n in names]
    parents = [int(p) for p in parents]
    num_joints = len(names)
    offsets = np.asarray(offsets, np.float64)
    rotations_deg = np.asarray(rotations_deg, np.float64)
    root_positions = np.asarray(root_positions, np.float64)
    if len(parents) != num_joints or offsets.shape != (num_joints, 3):
        raise T2LMError(f"{path}: need {num_joints} parents and offsets [{num_joints}, 3], got "
                        f"{len(parents)} parents and offsets {offsets.shape}")
    if rotations_deg.ndim != 3 or rotations_deg.shape[1:] != (num_joints, 3):
        raise T2LMError(f"{path}: rotations_deg must be [T, {num_joints}, 3], got {rotations_deg.shape}")
    num_frames = rotations_deg.shape[0]
    if root_positions.shape != (num_frames, 3):
        raise T2LMError(f"{path}: root_positions must be [{num_frames}, 3], got {root_positions.shape}")
    try:
        fps = float(fps)
    except (TypeError, ValueError):
        raise T2LMError(f"{path}: fps must be a positive number, got {fps!r}") from None
    if not (math.isfinite(fps) and fps > 0):
        raise T2LMError(f"{path}: fps must be positive, got {fps!r}")
    for name in names:
        if not name.strip() or any(ch in name for ch in "\r\n{}"):
            raise T2LMError(f"{path}: bad joint name {name!r}")
    if len(set(names)) != num_joints:
        raise T2LMError(f"{path}: joint names must be unique")
    roots = [j for j, p in enumerate(parents) if p < 0]
    if len(roots) != 1:
        raise T2LMError(f"{path}: need exactly one root (parent -1), got {len(roots)}")
    if any(p >= num_joints for p in parents):
        raise T2LMError(f"{path}: parent index out of range in {parents}")
    order = _depth_first_order(parents)
    if len(order) != num_joints:
        raise T2LMError(f"{path}: parents {parents} contain a cycle")
    check_finite(offsets, f"{path}: offsets")
    check_finite(rotations_deg, f"{path}: rotations_deg")
    check_finite(root_positions, f"{path}: root_positions")

    if isinstance(channel_order, str):
        orders = [_check_order(channel_order, path)] * num_joints
    else:
        orders = [_check_order(o, path) for o in channel_order]
        if len(orders) != num_joints:
            raise T2LMError(f"{path}: need {num_joints} channel orders, got {len(orders)}")
    has_children = [False] * num_joints
    for parent in parents:
        if parent >= 0:
            has_children[parent] = True
    if end_sites is None:
        end_flags = [not has_children[j] and names[j].endswith("_end") and parents[j] >= 0
                     for j in range(num_joints)]
    else:
        end_flags = [bool(e) for e in end_sites]
        if len(end_flags) != num_joints:
            raise T2LMError(f"{path}: need {num_joints} end_sites flags, got {len(end_flags)}")
        for j, flag in enumerate(end_flags):
            if flag and (has_children[j] or parents[j] < 0):
                raise T2LMError(f"{path}: joint {names[j]!r} has children or is the root; it cannot be "
                                "an End Site")

    depth = [0] * num_joints
    for joint in order:
        if parents[joint] >= 0:
            depth[joint] = depth[parents[joint]] + 1

    def fmt(values) -> str:
        return " ".join(f"{v:.7f}" for v in values)

    text = ["HIERARCHY"]
    columns = []
    open_stack: list[int] = []
    for joint in order:
        while open_stack and open_stack[-1] != parents[joint]:
            closed = open_stack.pop()
            text.append("\t" * depth[closed] + "}")
        pad = "\t" * depth[joint]
        if end_flags[joint]:
            text += [pad + "End Site", pad + "{", pad + "\tOFFSET " + fmt(offsets[joint])]
        else:
            keyword = "ROOT" if parents[joint] < 0 else "JOINT"
            rotation_channels = [axis + "rotation" for axis in orders[joint]]
            channels = rotation_channels
            if parents[joint] < 0:
                channels = ["Xposition", "Yposition", "Zposition"] + rotation_channels
                columns.append(root_positions)
            columns.append(rotations_deg[:, joint])
            text += [pad + f"{keyword} {names[joint]}", pad + "{",
                     pad + "\tOFFSET " + fmt(offsets[joint]),
                     pad + f"\tCHANNELS {len(channels)} " + " ".join(channels)]
        open_stack.append(joint)
    while open_stack:
        closed = open_stack.pop()
        text.append("\t" * depth[closed] + "}")
    text += ["MOTION", f"Frames: {num_frames}", f"Frame Time: {1.0 / fps:.12g}"]

    motion = np.concatenate(columns, axis=1) if columns else np.zeros((num_frames, 0))
    buffer = io.StringIO()
    buffer.write("\n".join(text) + "\n")
    if num_frames:
        np.savetxt(buffer, motion, fmt="%.7f", delimiter=" ")
    try:
        with open(path, "w", encoding="utf-8") as handle:
            handle.write(buffer.getvalue())
    except OSError as err:
        raise T2LMError(f"{path}: cannot write BVH file ({err.strerror})") from None
    return tuple(order)


__all__: Sequence[str] = (
    "BvhFile", "BvhMocap", "BvhSkeleton", "CHANNEL_NAMES", "UNIT_SCALES", "detect_unit",
    "forward_kinematics", "parse_bvh", "read_bvh", "write_bvh",
)
