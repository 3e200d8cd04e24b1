"""Stick-figure pictures of joint positions [T, J, 3] (metres, Y up, floor at y = 0).

`render_strip` writes a PNG of evenly spaced frames side by side; `render_gif` an animated GIF;
`render_mp4` an H.264 video of every frame.
All three share one orthographic camera and scene (`t2lm_jax.render.scene.Scene`): the 3-D points are projected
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
from t2lm_jax.render.raster import paint_frames
from t2lm_jax.render.scene import CENTRE_COLOUR, LEFT_COLOUR, RIGHT_COLOUR, SEGMENT_COLOURS, Scene

PathLike = Union[str, os.PathLike]
Segment = tuple  # (text, start frame, end frame), frames [start, end)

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
    scene = Scene(joints, skeleton, segments, view, elevation, azimuth, fps)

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
    num_frames = joints.shape[0]
    scene = Scene(joints, skeleton, segments, view, elevation, azimuth, fps)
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
