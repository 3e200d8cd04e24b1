"""Stick-figure pictures of joint positions [T, J, 3] (metres, Y up, floor at y = 0).

`render_strip` writes a PNG of evenly spaced frames side by side; `render_gif` an animated GIF;
`render_mp4` an H.264 video of every frame.
All three share one orthographic camera and scene computed here (`_Scene`): the 3-D points are projected
onto the screen once. The strip draws it with matplotlib's Agg canvas (no pyplot, no global state); the
animations are painted with Pillow by `t2lm_jax.render.raster`, a few milliseconds a frame. Drawn: a floor
grid (0.5 m squares), the root's trajectory on the floor (dashed in full, solid up to the current frame),
a grey shadow of the body on the floor, and the kinematic chains, far ones behind near ones. Colours: left
limbs blue, right limbs red, spine dark grey; with `segments` every sentence gets its own hue (spine in the
hue, left limbs a dark shade of it, right limbs a light shade), and its caption is shown while it plays.

View: "fixed" keeps one window over the whole motion for every frame; "follow" keeps a window of one
size centred on the (1 s moving-average) root; "auto" picks "fixed" when the root stays within a
3 m square and "follow" otherwise.

Units are metres (grid, margins, the 3 m rule): scale KIT-ML's millimetre joints by 1/1000 first.

Files are written to a temporary file in the destination folder and renamed into place
(`t2lm_jax.files.atomic_path`), so an error never leaves a partial file. User errors raise `T2LMError` naming
the value or file.
"""

from __future__ import annotations

import math
import os
import textwrap
import warnings
from pathlib import Path
from typing import Optional, Sequence, Union

import numpy as np

from t2lm_jax.errors import T2LMError
from t2lm_jax.files import atomic_path
from t2lm_jax.motion.skeleton import KIT_SKELETON, T2M_SKELETON, Skeleton

PathLike = Union[str, os.PathLike]
Segment = tuple  # (text, start frame, end frame), frames [start, end)

LEFT_COLOUR = "#1f66c4"
RIGHT_COLOUR = "#d62728"
CENTRE_COLOUR = "#333333"
SEGMENT_COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf",
                   "#bcbd22", "#7f7f7f")
FLOOR_COLOUR = "#eeeeee"
GRID_COLOUR = "#c8c8c8"
SHADOW_COLOUR = "#b0b0b0"
GRID_STEP = 0.5  # metres
AUTO_FIXED_EXTENT = 3.0  # metres: "auto" follows the root beyond this
FOLLOW_SMOOTHING_S = 1.0
MAX_GIF_DELAY_FPS = 50.0  # GIF delays under 20 ms are slowed down by viewers


# ----------------------------------------------------------------------------------------------
# Input checks


def _skeleton(joints: np.ndarray, skeleton: Optional[Skeleton]) -> Skeleton:
    if skeleton is None:
        for known in (T2M_SKELETON, KIT_SKELETON):
            if joints.shape[1] == known.num_joints:
                return known
        raise T2LMError(
            f"joints have {joints.shape[1]} joints; no built-in skeleton has that many (22: t2m, 21: kit)"
        )
    if joints.shape[1] != skeleton.num_joints:
        raise T2LMError(
            f"joints have {joints.shape[1]} joints, skeleton {skeleton.name!r} has {skeleton.num_joints}"
        )
    return skeleton


def _check_joints(joints) -> np.ndarray:
    try:
        array = np.asarray(joints)
    except Exception as error:  # noqa: BLE001 - anything unconvertible is a user error here
        raise T2LMError(f"joints: cannot be read as an array ({error})") from None
    if array.ndim != 3 or array.shape[-1] != 3:
        raise T2LMError(f"joints must be [T, J, 3], got shape {array.shape}")
    if array.shape[0] < 1:
        raise T2LMError("joints have no frames")
    if not (np.issubdtype(array.dtype, np.floating) or np.issubdtype(array.dtype, np.integer)):
        raise T2LMError(f"joints must be numbers, got dtype {array.dtype}")
    array = array.astype(np.float64)
    if not np.all(np.isfinite(array)):
        bad = np.argwhere(~np.isfinite(array))[0]
        raise T2LMError(f"joints contain NaN or Inf (first at index {tuple(int(i) for i in bad)})")
    return array


def _check_path(path: PathLike, suffix: str) -> Path:
    if not isinstance(path, (str, os.PathLike)):
        raise T2LMError(f"output path must be a str or path, got {type(path).__name__}")
    path = Path(path)
    if path.suffix.lower() != suffix:
        raise T2LMError(f"{path}: output file must end in {suffix}")
    if path.is_dir():
        raise T2LMError(f"{path}: is a folder, expected a {suffix} file path")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise T2LMError(f"{path}: cannot create its folder ({error.strerror or error})") from None
    return path


def _check_segments(segments, num_frames: int) -> list[tuple[str, int, int]]:
    if segments is None:
        return []
    if isinstance(segments, (str, bytes)):
        raise T2LMError("segments must be a list of (text, start, end), got a string")
    checked, previous_end = [], 0
    for index, segment in enumerate(segments):
        try:
            text, start, end = segment
        except (TypeError, ValueError):
            raise T2LMError(f"segments[{index}]: expected (text, start, end), got {segment!r}") from None
        if not isinstance(text, str):
            raise T2LMError(f"segments[{index}]: text must be a string, got {type(text).__name__}")
        if not all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in (start, end)):
            raise T2LMError(f"segments[{index}]: start and end must be frame integers, got {start!r}, {end!r}")
        start, end = int(start), int(end)
        if not 0 <= start < end <= num_frames:
            raise T2LMError(
                f"segments[{index}] ({text!r}): frames [{start}, {end}) must satisfy 0 <= start < end <= {num_frames}"
            )
        if start < previous_end:
            raise T2LMError(f"segments[{index}] ({text!r}): starts at {start}, before the previous one ends")
        checked.append((text, start, end))
        previous_end = end
    return checked


def _atomic_write(path: Path, write) -> Path:
    """Calls write(temporary path) and renames it onto `path` (`files.atomic_path`); T2LMError naming `path`
    for an error of the file system."""
    try:
        with atomic_path(path) as tmp:
            write(str(tmp))
    except OSError as error:
        raise T2LMError(f"{path}: cannot write ({error.strerror or error})") from None
    return path


# ----------------------------------------------------------------------------------------------
# Geometry and colours


def _camera(elevation: float, azimuth: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(screen right, screen up, towards camera) unit vectors; azimuth about +y from +z towards +x."""
    el, az = math.radians(elevation), math.radians(azimuth)
    towards = np.array([math.sin(az) * math.cos(el), math.sin(el), math.cos(az) * math.cos(el)])
    right = np.cross([0.0, 1.0, 0.0], towards)
    right /= np.linalg.norm(right)
    up = np.cross(towards, right)
    return right, up, towards


def _shade(colour: str, amount: float) -> tuple[float, float, float]:
    """amount < 0 darkens towards black, > 0 lightens towards white."""
    from PIL import ImageColor

    rgb = np.array(ImageColor.getrgb(colour)[:3]) / 255.0
    rgb = rgb * (1 + amount) if amount < 0 else rgb + (1 - rgb) * amount
    return tuple(float(c) for c in np.clip(rgb, 0, 1))


def _side(skeleton: Skeleton, chain: Sequence[int]) -> str:
    name = skeleton.joint_names[chain[-1]]
    return "left" if name.startswith("left") else "right" if name.startswith("right") else "centre"


def _chain_colours(skeleton: Skeleton, base: Optional[str]) -> list:
    colours = []
    for chain in skeleton.kinematic_chains:
        side = _side(skeleton, chain)
        if base is None:
            colours.append({"left": LEFT_COLOUR, "right": RIGHT_COLOUR, "centre": CENTRE_COLOUR}[side])
        else:
            colours.append({"left": _shade(base, -0.45), "right": _shade(base, 0.45), "centre": base}[side])
    return colours


def _head_joint(skeleton: Skeleton) -> int:
    for chain in skeleton.kinematic_chains:
        if chain[0] == 0 and _side(skeleton, chain) == "centre":
            return chain[-1]
    return skeleton.kinematic_chains[0][-1]


def _moving_average(values: np.ndarray, width: int) -> np.ndarray:
    if width <= 1 or len(values) <= 2:
        return values
    half = width // 2
    padded = np.concatenate([np.repeat(values[:1], half, 0), values, np.repeat(values[-1:], half, 0)])
    kernel = np.ones(2 * half + 1) / (2 * half + 1)
    return np.stack([np.convolve(padded[:, k], kernel, mode="valid") for k in range(values.shape[1])], -1)


class _Scene:
    """Projected geometry of one motion and the artists that draw it on a 2-D axes."""

    def __init__(self, joints: np.ndarray, skeleton: Skeleton, segments, view: str, elevation: float,
                 azimuth: float, fps: float, floor_margin: float = 0.4):
        if view not in ("auto", "fixed", "follow"):
            raise T2LMError(f"view must be 'auto', 'fixed' or 'follow', got {view!r}")
        self.joints, self.skeleton, self.segments, self.fps = joints, skeleton, segments, fps
        self.num_frames = joints.shape[0]
        right, up, towards = _camera(elevation, azimuth)
        self.basis = np.stack([right, up], axis=1)  # [3, 2]
        self.towards = towards
        self.screen = joints @ self.basis  # [T, J, 2]
        self.depth = joints @ towards  # [T, J]
        root = joints[:, 0]
        floor_root = root * np.array([1.0, 0.0, 1.0])
        self.trace = floor_root @ self.basis  # [T, 2]
        self.shadow = (joints * np.array([1.0, 0.0, 1.0])) @ self.basis

        extent = np.ptp(root[:, [0, 2]], axis=0).max() if self.num_frames > 1 else 0.0
        self.follow = view == "follow" or (view == "auto" and extent > AUTO_FIXED_EXTENT)

        lo = joints[..., [0, 2]].reshape(-1, 2).min(0) - floor_margin
        hi = joints[..., [0, 2]].reshape(-1, 2).max(0) + floor_margin
        if self.follow:
            width = max(int(round(FOLLOW_SMOOTHING_S * fps)), 1)
            self.centre = _moving_average(floor_root, width)
            relative = joints - self.centre[:, None, :]
            body_lo = relative[..., [0, 2]].reshape(-1, 2).min(0) - floor_margin
            body_hi = relative[..., [0, 2]].reshape(-1, 2).max(0) + floor_margin
            half = np.maximum(np.maximum(-body_lo, body_hi), 1.0)
            window = np.concatenate([relative.reshape(-1, 3), self._floor_corners(-half, half)])
            lo, hi = lo - half, hi + half
        else:
            self.centre = np.zeros((self.num_frames, 3))
            window = np.concatenate([joints.reshape(-1, 3), self._floor_corners(lo, hi)])
        self.floor_lo, self.floor_hi = lo, hi
        projected = window @ self.basis
        self.window_lo, self.window_hi = projected.min(0), projected.max(0)
        self.centre_screen = self.centre @ self.basis
        self.artists = None
        self._head = _head_joint(skeleton)
        self._centre_chain = [_side(skeleton, c) for c in skeleton.kinematic_chains].index("centre")
        self._colour_sets = [_chain_colours(skeleton, None)] + [
            _chain_colours(skeleton, SEGMENT_COLOURS[i % len(SEGMENT_COLOURS)]) for i in range(len(segments))
        ]

    @staticmethod
    def _floor_corners(lo, hi) -> np.ndarray:
        return np.array([[lo[0], 0, lo[1]], [hi[0], 0, lo[1]], [hi[0], 0, hi[1]], [lo[0], 0, hi[1]]], float)

    def segment_at(self, frame: int) -> Optional[int]:
        for index, (_, start, end) in enumerate(self.segments):
            if start <= frame < end:
                return index
        return None

    def window_aspect(self, low: float, high: float) -> float:
        """Height / width of the screen window, clipped to [low, high]."""
        size = self.window_hi - self.window_lo
        return float(np.clip(size[1] / max(size[0], 1e-6), low, high))

    def limits(self, frame: int, aspect: float) -> tuple[tuple[float, float], tuple[float, float]]:
        """Screen limits for `frame` matching the axes' width/height `aspect`, 4 % padding."""
        lo = self.window_lo + self.centre_screen[frame]
        hi = self.window_hi + self.centre_screen[frame]
        size = (hi - lo) * 1.08
        mid = (hi + lo) / 2
        if size[0] / size[1] < aspect:
            size[0] = size[1] * aspect
        else:
            size[1] = size[0] / aspect
        return (mid[0] - size[0] / 2, mid[0] + size[0] / 2), (mid[1] - size[1] / 2, mid[1] + size[1] / 2)

    def floor_geometry(self) -> tuple[np.ndarray, np.ndarray]:
        """(corners [4, 2], grid lines [N, 2, 2]) of the floor in screen coordinates; grid squares of
        GRID_STEP metres, doubled until there are at most 120 lines each way."""
        lo, hi = self.floor_lo, self.floor_hi
        step = GRID_STEP
        while max((hi - lo) / step) > 120:
            step *= 2
        lines = []
        for x in np.arange(math.ceil(lo[0] / step) * step, hi[0] + 1e-9, step):
            lines.append(np.array([[x, 0, lo[1]], [x, 0, hi[1]]]) @ self.basis)
        for z in np.arange(math.ceil(lo[1] / step) * step, hi[1] + 1e-9, step):
            lines.append(np.array([[lo[0], 0, z], [hi[0], 0, z]]) @ self.basis)
        return self._floor_corners(lo, hi) @ self.basis, np.array(lines).reshape(-1, 2, 2)

    def _colours(self, frame: int) -> list:
        segment = self.segment_at(frame)
        return self._colour_sets[0 if segment is None else segment + 1]

    def chains_far_to_near(self, frame: int) -> list[tuple[np.ndarray, object]]:
        """[(screen points [n, 2], colour)] of the kinematic chains at `frame`, farthest from the camera first
        (the order to paint them in)."""
        colours = self._colours(frame)
        chains = self.skeleton.kinematic_chains
        order = np.argsort([self.depth[frame, list(chain)].mean() for chain in chains], kind="stable")
        return [(self.screen[frame, list(chains[i])], colours[i]) for i in order]

    def head(self, frame: int) -> tuple[np.ndarray, object]:
        """(screen point [2], colour) of the head disc: the spine's colour."""
        colours = self._colours(frame)
        return self.screen[frame, self._head], colours[self._centre_chain]

    def shadow_pieces(self, frame: int) -> list[np.ndarray]:
        """The body's shadow on the floor at `frame`: screen points [n, 2] per chain."""
        return [self.shadow[frame, list(chain)] for chain in self.skeleton.kinematic_chains]

    def past_traces(self, frame: int) -> list[tuple[np.ndarray, object]]:
        """[(screen points [n, 2], colour)]: the root's floor path up to `frame`, per sentence in its hue."""
        if not self.segments:
            return [(self.trace[: frame + 1], "#555555")]
        pieces = []
        for index, (_, start, end) in enumerate(self.segments):
            stop = min(frame + 1, end)
            pieces.append((self.trace[start:stop] if stop > start else self.trace[:0],
                           SEGMENT_COLOURS[index % len(SEGMENT_COLOURS)]))
        return pieces

    def build(self, ax, line_width: float = 2.6):
        """Creates matplotlib artists on `ax` (floor, grid, trace, shadow, chains, head); `update` moves them."""
        from matplotlib.collections import LineCollection
        from matplotlib.patches import Polygon

        ax.set_axis_off()
        ax.set_aspect("auto")
        corners, grid = self.floor_geometry()
        ax.add_patch(Polygon(corners, closed=True, facecolor=FLOOR_COLOUR, edgecolor="none", zorder=0))
        ax.add_collection(LineCollection(list(grid), colors=GRID_COLOUR, linewidths=0.6, zorder=1))
        ax.plot(self.trace[:, 0], self.trace[:, 1], color="#999999", lw=0.8, ls=(0, (2, 2)), zorder=2)
        past = [ax.plot([], [], color=colour, lw=1.6, zorder=3)[0] for _, colour in self.past_traces(0)]
        shadow = ax.plot([], [], color=SHADOW_COLOUR, lw=line_width * 0.9, solid_capstyle="round", zorder=4)[0]
        chains = [
            ax.plot([], [], lw=line_width, marker="o", markersize=line_width * 0.9, solid_capstyle="round",
                    solid_joinstyle="round", zorder=10)[0]
            for _ in self.skeleton.kinematic_chains
        ]
        head = ax.plot([], [], marker="o", markersize=line_width * 2.6, ls="none", zorder=10)[0]
        self.artists = dict(past=past, shadow=shadow, chains=chains, head=head)

    def update(self, frame: int) -> None:
        """Sets the matplotlib artists' data to `frame`."""
        art = self.artists
        for rank, (points, colour) in enumerate(self.chains_far_to_near(frame)):
            line = art["chains"][rank]
            line.set_data(points[:, 0], points[:, 1])
            line.set_color(colour)
            line.set_markerfacecolor(colour)
            line.set_markeredgecolor(colour)
            line.set_zorder(10 + rank)
        head, colour = self.head(frame)
        art["head"].set_data([head[0]], [head[1]])
        art["head"].set_color(colour)
        art["head"].set_zorder(10 + len(art["chains"]))
        shadow = np.concatenate([np.concatenate([piece, np.full((1, 2), np.nan)]) for piece in self.shadow_pieces(frame)])
        art["shadow"].set_data(shadow[:, 0], shadow[:, 1])
        for line, (points, _) in zip(art["past"], self.past_traces(frame)):
            line.set_data(points[:, 0], points[:, 1])

    def caption(self, frame: int) -> tuple[str, str]:
        """(text, colour) of the segment playing at `frame` ("" if none)."""
        segment = self.segment_at(frame)
        if segment is None:
            return "", CENTRE_COLOUR
        return self.segments[segment][0], SEGMENT_COLOURS[segment % len(SEGMENT_COLOURS)]


def _wrap(text: str, width_in: float, fontsize: float, max_lines: int = 3) -> str:
    chars = max(int(width_in * 72 / (fontsize * 0.55)), 8)
    lines = []
    for paragraph in text.splitlines() or [""]:
        lines.extend(textwrap.wrap(paragraph, chars) or [""])
    if len(lines) > max_lines:
        lines = lines[:max_lines]
        lines[-1] = lines[-1][: max(chars - 1, 1)] + "…"
    return "\n".join(lines)


def _side_legend(fig, x: float, y: float, fontsize: float) -> None:
    fig.text(x, y, "left", color=LEFT_COLOUR, fontsize=fontsize, ha="left", va="bottom", weight="bold")
    fig.text(x + 0.25 / fig.get_figwidth(), y, "right", color=RIGHT_COLOUR, fontsize=fontsize,
             ha="left", va="bottom", weight="bold")


# ----------------------------------------------------------------------------------------------
# Public API


def render_strip(
    joints,
    path: PathLike,
    frames: int = 8,
    captions: Union[str, Sequence[str], None] = None,
    *,
    title: Optional[str] = None,
    segments: Optional[Sequence[Segment]] = None,
    skeleton: Optional[Skeleton] = None,
    fps: float = 20.0,
    view: str = "auto",
    elevation: float = 15.0,
    azimuth: float = -60.0,
    panel_width: float = 2.4,
    dpi: int = 100,
) -> Path:
    """Writes a PNG strip of `frames` evenly spaced frames (first and last included) of joints [T, J, 3].

    Frame k of n is round(k * (T - 1) / (n - 1)); n is capped at T. `captions`: one string per panel
    (its title), or a single string used as `title`; by default each panel is titled with its time
    and, with `segments` = [(text, start, end), ...], the sentence playing. All panels share one scale
    (and, in the "fixed" view, one window); the panel height follows the window's shape.
    Returns the path.
    """
    joints = _check_joints(joints)
    skeleton = _skeleton(joints, skeleton)
    path = _check_path(path, ".png")
    if isinstance(frames, bool) or not isinstance(frames, (int, np.integer)) or frames < 1:
        raise T2LMError(f"frames must be a positive integer, got {frames!r}")
    if fps <= 0:
        raise T2LMError(f"fps must be positive, got {fps!r}")
    num_frames = joints.shape[0]
    count = min(int(frames), num_frames)
    picks = [0] if count == 1 else [int(round(k * (num_frames - 1) / (count - 1))) for k in range(count)]
    if isinstance(captions, str):
        title, captions = (captions if title is None else f"{title}\n{captions}"), None
    if captions is not None:
        captions = list(captions)
        if len(captions) != count or not all(isinstance(c, str) for c in captions):
            raise T2LMError(f"captions must be {count} strings (one per panel), got {len(captions)} items")
    segments = _check_segments(segments, num_frames)
    scene = _Scene(joints, skeleton, segments, view, elevation, azimuth, fps)

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    pw = float(panel_width)
    title_fs, panel_fs = 10.0, 8.0
    caption_h = 0.5
    ph = caption_h + 0.02 + pw * 0.98 * scene.window_aspect(low=0.45, high=2.2)
    title_text = _wrap(title, pw * count - 0.2, title_fs, max_lines=4) if title else ""
    title_h = (0.2 + 0.19 * (title_text.count("\n") + 1)) if title_text else 0.0
    fig = Figure(figsize=(pw * count, ph + title_h), dpi=dpi, facecolor="white")
    FigureCanvasAgg(fig)
    height = ph + title_h
    if title_text:
        fig.text(0.5, 1 - 0.1 / height, title_text, ha="center", va="top", fontsize=title_fs)
    axes_h = (ph - caption_h) / height
    for panel, frame in enumerate(picks):
        ax = fig.add_axes([panel / count + 0.01 / count, 0.02 / height, 0.98 / count, axes_h])
        scene.build(ax, line_width=2.2)
        scene.update(frame)
        xlim, ylim = scene.limits(frame, (pw * 0.98) / (ph - caption_h - 0.02))
        ax.set_xlim(*xlim)
        ax.set_ylim(*ylim)
        label = f"{frame / fps:.2f} s"
        colour = CENTRE_COLOUR
        if captions is not None:
            label = captions[panel]
        elif segments:
            text, colour = scene.caption(frame)
            label = f"{label}: {text}" if text else label
        fig.text((panel + 0.5) / count, (ph - 0.04) / height, _wrap(label, pw - 0.1, panel_fs, 3), ha="center",
                 va="top", fontsize=panel_fs, color=colour)
    if not segments:
        _side_legend(fig, 0.01 / count + 0.005, 0.02 / height, 7)

    return _atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=dpi, facecolor="white"))


def gif_stride(num_frames: int, fps: float, max_frames: int) -> int:
    """Frame stride of `render_gif`: ceil(T / max_frames), raised so the GIF plays at <= 50 fps."""
    return max(math.ceil(num_frames / max_frames), math.ceil(fps / MAX_GIF_DELAY_FPS - 1e-9), 1)


def _check_fps(fps) -> float:
    if not isinstance(fps, (int, float, np.number)) or isinstance(fps, bool) or not fps > 0 or not math.isfinite(fps):
        raise T2LMError(f"fps must be a positive number, got {fps!r}")
    return float(fps)


def _check_animation(joints, path: PathLike, suffix: str, fps, segments, skeleton):
    """(joints, skeleton, path, fps, segments) of `render_gif` / `render_mp4`, each checked."""
    joints = _check_joints(joints)
    return (joints, _skeleton(joints, skeleton), _check_path(path, suffix), _check_fps(fps),
            _check_segments(segments, joints.shape[0]))


def _draw_frames(joints: np.ndarray, skeleton: Skeleton, segments, fps: float, picks: Sequence[int], *,
                 title, view, elevation, azimuth, size, dpi) -> list:
    """RGB PIL images of frames `picks`: the figure, the caption of the sentence playing and the
    clock (what `render_gif` and `render_mp4` show), painted by `t2lm_jax.render.raster`."""
    from t2lm_jax.render.raster import paint_frames

    num_frames = joints.shape[0]
    scene = _Scene(joints, skeleton, segments, view, elevation, azimuth, fps)
    top = 0.75 if (title or segments) else 0.3
    if title:
        top += 0.18 * (_wrap(title, (size or (4.0,))[0] - 0.2, 9).count("\n"))
    if size is None:
        size = (4.0, top + 4.0 * scene.window_aspect(low=0.6, high=1.4))
    width, _ = size
    title_text = _wrap(title, width - 0.2, 9) if title else ""
    caption_top = 0.08 + ((title_text.count("\n") + 1) * 0.18 if title_text else 0.0)

    def caption_of(frame: int):
        text, colour = scene.caption(frame)
        return _wrap(text, width - 0.2, 9, max_lines=2), colour

    return paint_frames(scene, picks, size=size, top=top, dpi=dpi, title=title_text, caption_top=caption_top,
                        legend=not segments, caption_of=caption_of,
                        clock_of=lambda frame: f"{frame / fps:5.2f} s  ({frame + 1}/{num_frames})")


def render_gif(
    joints,
    path: PathLike,
    fps: float = 20.0,
    segments: Optional[Sequence[Segment]] = None,
    *,
    title: Optional[str] = None,
    skeleton: Optional[Skeleton] = None,
    view: str = "auto",
    elevation: float = 15.0,
    azimuth: float = -60.0,
    size: Optional[tuple[float, float]] = None,
    dpi: int = 100,
    max_frames: int = 400,
    loop: bool = True,
) -> Path:
    """Writes an animated GIF of joints [T, J, 3] played in real time at `fps`.

    Every s-th frame is drawn, s = `gif_stride(T, fps, max_frames)` (1 for up to 400 frames at
    20 fps), each shown for s / fps seconds (GIF delays are whole centiseconds). `segments` =
    [(text, start, end), ...] (frames [start, end), ordered, non-overlapping) colour the figure per
    sentence and show the current sentence as caption; `title` is a fixed line above it. `size`
    (inches, default 4 wide, height from the view's shape) times `dpi` gives the pixel size.
    Returns the path.
    """
    joints, skeleton, path, fps, segments = _check_animation(joints, path, ".gif", fps, segments, skeleton)
    if isinstance(max_frames, bool) or not isinstance(max_frames, (int, np.integer)) or max_frames < 1:
        raise T2LMError(f"max_frames must be a positive integer, got {max_frames!r}")
    num_frames = joints.shape[0]
    stride = gif_stride(num_frames, fps, int(max_frames))
    picks = list(range(0, num_frames, stride))

    from PIL import Image

    images = _draw_frames(joints, skeleton, segments, fps, picks, title=title, view=view, elevation=elevation,
                          azimuth=azimuth, size=size, dpi=dpi)

    # One palette for all frames, from a sample of them tiled together.
    sample = images[:: max(len(images) // 12, 1)][:12]
    tile = Image.new("RGB", (sample[0].width, sample[0].height * len(sample)))
    for index, image in enumerate(sample):
        tile.paste(image, (0, index * image.height))
    palette = tile.quantize(colors=255, method=Image.Quantize.FASTOCTREE)
    frames_p = [image.quantize(palette=palette, dither=Image.Dither.NONE) for image in images]
    delay_ms = 1000.0 * stride / float(fps)

    options = {"loop": 0} if loop else {}  # no NETSCAPE loop block: plays once

    def write(tmp: str) -> None:
        frames_p[0].save(tmp, format="GIF", save_all=True, append_images=frames_p[1:], duration=delay_ms,
                         optimize=False, disposal=1, **options)

    return _atomic_write(path, write)


MP4_BLOCK = 16  # H.264 frames padded (white) to a multiple of 16 pixels each way: no resizing by the encoder


def render_mp4(
    joints,
    path: PathLike,
    fps: float = 20.0,
    segments: Optional[Sequence[Segment]] = None,
    *,
    title: Optional[str] = None,
    skeleton: Optional[Skeleton] = None,
    view: str = "auto",
    elevation: float = 15.0,
    azimuth: float = -60.0,
    size: Optional[tuple[float, float]] = None,
    dpi: int = 100,
) -> Path:
    """Writes an H.264 MP4 of joints [T, J, 3]: all T frames at `fps`, drawn as `render_gif` draws them (the
    sentence playing as caption), through imageio-ffmpeg's ffmpeg binary (yuv420p: plays in browsers and
    slides). Returns the path."""
    joints, skeleton, path, fps, segments = _check_animation(joints, path, ".mp4", fps, segments, skeleton)
    try:
        import imageio_ffmpeg
    except ImportError:
        raise T2LMError(f"{path}: MP4 needs imageio-ffmpeg (python3 -m pip install imageio-ffmpeg)") from None
    images = [np.asarray(image) for image in _draw_frames(
        joints, skeleton, segments, fps, range(joints.shape[0]), title=title, view=view, elevation=elevation,
        azimuth=azimuth, size=size, dpi=dpi)]
    height, width = images[0].shape[:2]
    padded = (-height % MP4_BLOCK, -width % MP4_BLOCK)

    def write(tmp: str) -> None:
        writer = imageio_ffmpeg.write_frames(tmp, (width + padded[1], height + padded[0]), fps=fps,
                                             codec="libx264", pix_fmt_out="yuv420p", quality=7,
                                             macro_block_size=1, ffmpeg_log_level="error",
                                             output_params=["-f", "mp4"])
        with warnings.catch_warnings():  # JAX warns of any fork; subprocess execs ffmpeg at once, which is safe
            warnings.filterwarnings("ignore", message=r"os\.fork\(\) was called", category=RuntimeWarning)
            writer.send(None)  # start ffmpeg
        for image in images:
            writer.send(np.ascontiguousarray(np.pad(image, ((0, padded[0]), (0, padded[1]), (0, 0)),
                                                    constant_values=255)))
        writer.close()

    return _atomic_write(path, write)


__all__: Sequence[str] = ("render_strip", "render_gif", "render_mp4", "gif_stride", "LEFT_COLOUR", "RIGHT_COLOUR")
