"""Animation frames painted with Pillow: the picture `render_gif` and `render_mp4` show, one RGB image per frame.

The geometry (camera, projection, window, colours per sentence) is `t2lm_jax.render.scene.Scene`'s, the same one the PNG strip
draws with matplotlib; this module only paints it, about 2 ms a frame where a matplotlib canvas takes ~18 ms
(most of it laying out text).

Layout, in inches as a matplotlib figure would have it: the picture is `size` x `dpi` pixels; the axes fill the
width and the height below a band of `top` inches for the title and the caption; the clock sits at the bottom
right, the left/right colour legend at the bottom left when there are no sentences. Line widths, disc
diameters and font sizes are in points (1/72 inch), as in matplotlib.

Layers: the floor (floor, grid, the dashed full trajectory) is painted once on one canvas covering every
frame's window — in the "fixed" view that is one window, in the "follow" view the window only translates, so
each frame is a crop of it (whole output pixels; when that canvas would be larger than FLOOR_CANVAS_PIXELS the
floor is painted per frame instead). The moving parts (the trajectory so far, shadow, chains far to near, head)
are painted at SUPERSAMPLE times the resolution on a copy of the floor's pixels inside their own bounding box
only, box-filtered down and pasted: smooth edges at the cost of that box. Text is drawn at the output
resolution (Pillow anti-aliases text itself).
"""

from __future__ import annotations

import importlib.util
from functools import lru_cache
from pathlib import Path
from typing import Sequence

import numpy as np
from PIL import Image, ImageColor, ImageDraw, ImageFont

from t2lm_jax.render.scene import FLOOR_COLOUR, GRID_COLOUR, LEFT_COLOUR, RIGHT_COLOUR, SHADOW_COLOUR

SUPERSAMPLE = 2
POINTS_PER_INCH = 72.0
FLOOR_CANVAS_PIXELS = 40_000_000  # supersampled pixels of the floor canvas; beyond it the floor is per frame
TRACE_COLOUR = "#999999"
CLOCK_COLOUR = "#555555"


@lru_cache(maxsize=None)
def _font(bold: bool, pixels: int) -> ImageFont.FreeTypeFont:
    """DejaVu Sans (matplotlib's default face, in its package data: found without importing matplotlib) at
    `pixels` em size."""
    package = importlib.util.find_spec("matplotlib")
    folder = Path(next(iter(package.submodule_search_locations))) / "mpl-data" / "fonts" / "ttf"
    name = "DejaVuSans-Bold.ttf" if bold else "DejaVuSans.ttf"
    return ImageFont.truetype(str(folder / name), max(pixels, 1))


@lru_cache(maxsize=None)
def _rgb(colour) -> tuple[int, int, int]:
    """(r, g, b) 0..255 of a colour name, "#rrggbb" or a (r, g, b) of floats 0..1."""
    if isinstance(colour, str):
        return ImageColor.getrgb(colour)[:3]
    return tuple(int(round(255 * c)) for c in colour[:3])


def _even_floor(value: float) -> int:
    return int(np.floor(value / SUPERSAMPLE)) * SUPERSAMPLE


class FramePainter:
    """Paints frames `frames` of one `Scene` as RGB PIL images of `size` inches x `dpi`."""

    def __init__(self, scene, frames: Sequence[int], *, size: tuple[float, float], top: float, dpi: float, title: str, legend: bool,
                 line_width: float = 2.6):
        self.scene = scene
        self.dpi, self.line_width = float(dpi), line_width
        self.width_in, self.height_in = size
        self.size = (int(round(size[0] * dpi)), int(round(size[1] * dpi)))  # output pixels
        self.band = int(round(top * dpi))  # output pixels above the axes
        self.axes_size = (self.size[0], max(self.size[1] - self.band, 1))
        self.aspect = size[0] / (size[1] - top)
        self.title, self.legend = title, legend
        self.fine = SUPERSAMPLE * self.dpi / POINTS_PER_INCH  # supersampled pixels per point
        # Every frame's window translates only: screen → supersampled canvas pixels is one scale and a
        # per-frame offset.
        self.frames = list(frames)
        windows = np.array([np.ravel(scene.limits(frame, self.aspect)) for frame in self.frames])
        x0, x1, y0, y1 = windows[0]
        fine_w, fine_h = self.axes_size[0] * SUPERSAMPLE, self.axes_size[1] * SUPERSAMPLE
        self.scale = np.array([fine_w / (x1 - x0), -fine_h / (y1 - y0)])
        self.origin = np.array([windows[:, 0].min(), windows[:, 3].max()])  # screen (left, top) of the canvas
        offsets = (windows[:, [0, 3]] - self.origin) * self.scale  # [T, 2] fine pixels of each window's corner
        offsets = np.floor((offsets + 0.5) / SUPERSAMPLE).astype(int) * SUPERSAMPLE
        self.offsets = dict(zip(self.frames, offsets))
        canvas = (int(offsets[:, 0].max()) + fine_w, int(offsets[:, 1].max()) + fine_h)
        self.floor_fine = self.floor = None
        self._templates: dict[tuple, Image.Image] = {}
        if canvas[0] * canvas[1] <= FLOOR_CANVAS_PIXELS:
            self.floor_fine = self._paint_floor(canvas, np.zeros(2))
            self.floor = self.floor_fine.reduce(SUPERSAMPLE) if SUPERSAMPLE > 1 else self.floor_fine

    # -- geometry ---------------------------------------------------------------------------------------------

    def _points(self, points: float) -> float:
        """Supersampled pixels of `points`."""
        return points * self.fine

    def _canvas_pixels(self, points: np.ndarray) -> np.ndarray:
        """Screen coordinates [..., 2] → supersampled floor-canvas pixels."""
        return (points - self.origin) * self.scale

    # -- painting ---------------------------------------------------------------------------------------------

    def _polyline(self, draw, pixels: np.ndarray, colour, width_pt: float, caps: bool = True) -> None:
        if len(pixels) < 2:
            return
        width = max(int(round(self._points(width_pt))), 1)
        draw.line(pixels.reshape(-1).tolist(), fill=colour, width=width, joint="curve")
        if caps:  # round ends, as matplotlib's solid_capstyle="round"
            self._discs(draw, pixels[[0, -1]], colour, width / self.fine)

    def _dashed(self, draw, pixels: np.ndarray, colour, width_pt: float, dash_pt: float) -> None:
        """A polyline dashed `dash_pt` on, `dash_pt` off along its length."""
        if len(pixels) < 2:
            return
        along = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pixels, axis=0), axis=-1))])
        edges = np.arange(0.0, along[-1] + 1e-9, max(self._points(dash_pt), 1.0))
        ends = np.stack([np.interp(edges, along, pixels[:, k]) for k in range(2)], -1)
        width = max(int(round(self._points(width_pt))), 1)
        for start, stop in zip(ends[0:-1:2].tolist(), ends[1::2].tolist()):
            draw.line([*start, *stop], fill=colour, width=width)

    def _discs(self, draw, pixels: np.ndarray, colour, diameter_pt: float) -> None:
        radius = self._points(diameter_pt) / 2.0
        for x, y in pixels.tolist():
            draw.ellipse([x - radius, y - radius, x + radius, y + radius], fill=colour)

    def _paint_floor(self, canvas_size: tuple[int, int], shift: np.ndarray) -> Image.Image:
        """The floor layer, supersampled, on a canvas of `canvas_size` whose pixel (0, 0) is floor-canvas pixel
        `shift`."""
        scene = self.scene
        image = Image.new("RGB", canvas_size, (255, 255, 255))
        draw = ImageDraw.Draw(image)
        corners, grid = scene.floor_geometry()
        draw.polygon([tuple(p) for p in (self._canvas_pixels(corners) - shift).tolist()],
                     fill=_rgb(FLOOR_COLOUR))
        grid_width = max(int(round(self._points(0.6))), 1)
        for line in (self._canvas_pixels(grid) - shift).tolist():
            draw.line([*line[0], *line[1]], fill=_rgb(GRID_COLOUR), width=grid_width)
        self._dashed(draw, self._canvas_pixels(scene.trace) - shift, _rgb(TRACE_COLOUR), 0.8, dash_pt=1.6)
        return image

    def _moving_parts(self, frame: int) -> list[tuple[str, np.ndarray, tuple, float]]:
        """[(kind, canvas pixels [n, 2], colour, width or diameter in points)] of `frame`, in painting order."""
        scene = self.scene
        parts = [("trace", self._canvas_pixels(points), _rgb(colour), 1.6)
                 for points, colour in scene.past_traces(frame)]
        parts += [("line", self._canvas_pixels(piece), _rgb(SHADOW_COLOUR), self.line_width * 0.9)
                  for piece in scene.shadow_pieces(frame)]
        for points, colour in scene.chains_far_to_near(frame):
            pixels = self._canvas_pixels(points)
            parts += [("line", pixels, _rgb(colour), self.line_width),
                      ("discs", pixels, _rgb(colour), self.line_width * 0.9)]
        head, colour = scene.head(frame)
        parts.append(("discs", self._canvas_pixels(head[None]), _rgb(colour), self.line_width * 2.6))
        return parts

    def _text(self, draw, xy_in: tuple[float, float], text: str, size_pt: float, colour, anchor: str,
              bold: bool = False) -> None:
        """Text at (x, y) inches from the top-left corner, output resolution; `anchor` as Pillow's."""
        if not text:
            return
        pixels = size_pt * self.dpi / POINTS_PER_INCH
        draw.multiline_text((xy_in[0] * self.dpi, xy_in[1] * self.dpi), text, fill=colour,
                            font=_font(bold, int(round(pixels))), anchor=anchor, align="center",
                            spacing=int(round(pixels * 0.2)))

    def _template(self, caption: str, caption_colour, caption_top: float) -> Image.Image:
        """The white picture with the title and `caption` above the axes (made once per caption)."""
        key = (caption, caption_colour, caption_top)
        if key not in self._templates:
            image = Image.new("RGB", self.size, (255, 255, 255))
            draw = ImageDraw.Draw(image)
            if self.title:
                self._text(draw, (self.width_in / 2, 0.08), self.title, 9, _rgb("black"), "ma")
            self._text(draw, (self.width_in / 2, caption_top), caption, 9, _rgb(caption_colour), "ma", bold=True)
            self._templates[key] = image
        return self._templates[key]

    def paint(self, frame: int, caption: str, caption_colour, clock: str, caption_top: float) -> Image.Image:
        """The RGB image of `frame` (one of `frames`): floor, the trajectory so far, shadow, chains (far first),
        head, then the title, caption, legend and clock."""
        offset = self.offsets[frame]
        fine_w, fine_h = self.axes_size[0] * SUPERSAMPLE, self.axes_size[1] * SUPERSAMPLE
        if self.floor_fine is not None:
            fine_floor = self.floor_fine
            coarse = self.floor.crop((int(offset[0]) // SUPERSAMPLE, int(offset[1]) // SUPERSAMPLE,
                                      int(offset[0]) // SUPERSAMPLE + self.axes_size[0],
                                      int(offset[1]) // SUPERSAMPLE + self.axes_size[1]))
            fine_origin = offset
        else:
            fine_floor = self._paint_floor((fine_w, fine_h), offset)
            coarse = fine_floor.reduce(SUPERSAMPLE) if SUPERSAMPLE > 1 else fine_floor
            fine_origin = np.zeros(2)

        parts = self._moving_parts(frame)
        margin = self._points(self.line_width * 2.6) + 2 * SUPERSAMPLE
        every = np.concatenate([pixels for _, pixels, _, _ in parts]) - offset  # window pixels
        lo = np.clip(np.floor(every.min(0) - margin), 0, [fine_w, fine_h])
        hi = np.clip(np.ceil(every.max(0) + margin), 0, [fine_w, fine_h])
        lo = np.array([_even_floor(v) for v in lo])
        hi = np.minimum(np.array([_even_floor(v + SUPERSAMPLE - 1) for v in hi]), [fine_w, fine_h])
        if np.all(hi > lo):
            box = (lo + fine_origin).astype(int)
            patch = fine_floor.crop((*box, *(box + hi - lo)))
            draw = ImageDraw.Draw(patch)
            shift = offset + lo
            for kind, pixels, colour, width in parts:
                if kind == "discs":
                    self._discs(draw, pixels - shift, colour, width)
                else:
                    self._polyline(draw, pixels - shift, colour, width, caps=kind == "line")
            coarse.paste(patch.reduce(SUPERSAMPLE) if SUPERSAMPLE > 1 else patch,
                         tuple(int(v) // SUPERSAMPLE for v in lo))

        image = self._template(caption, caption_colour, caption_top).copy()
        image.paste(coarse, (0, self.band))
        draw = ImageDraw.Draw(image)
        bottom = self.height_in - 0.02
        if self.legend:  # over the axes, so after them
            self._text(draw, (0.02 * self.width_in, bottom), "left", 7, _rgb(LEFT_COLOUR), "ld", bold=True)
            self._text(draw, (0.02 * self.width_in + 0.25, bottom), "right", 7, _rgb(RIGHT_COLOUR), "ld",
                       bold=True)
        self._text(draw, (0.98 * self.width_in, bottom), clock, 7, _rgb(CLOCK_COLOUR), "rd")
        return image


def paint_frames(scene, picks: Sequence[int], *, size, top: float, dpi: float, title: str,
                 caption_top: float, legend: bool, caption_of, clock_of) -> list[Image.Image]:
    """RGB images of frames `picks` of `scene`; `caption_of(frame)` → (text, colour), `clock_of(frame)` → text."""
    painter = FramePainter(scene, picks, size=size, top=top, dpi=dpi, title=title, legend=legend)
    images = []
    for frame in picks:
        text, colour = caption_of(frame)
        images.append(painter.paint(frame, text, colour, clock_of(frame), caption_top))
    return images


__all__: Sequence[str] = ("FramePainter", "paint_frames")
