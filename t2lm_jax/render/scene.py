"""The scene of a stick-figure picture: one orthographic camera over joints [T, J, 3] (metres, Y up, floor at
y = 0), the window each frame shows ("fixed", "follow" or "auto"), colours per limb and per sentence, the floor
grid, the root's trace and the body's shadow.

`Scene` projects the 3-D points onto the screen once; `t2lm_jax.render.stick` draws it with matplotlib (the PNG
strip) and `t2lm_jax.render.raster` paints it with Pillow (GIF and MP4 frames): both read the same geometry.
"""

from __future__ import annotations

import math
from typing import Optional, Sequence

import numpy as np

from t2lm_jax.errors import T2LMError
from t2lm_jax.motion.skeleton import Skeleton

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

def camera(elevation: float, azimuth: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(screen right, screen up, towards camera) unit vectors; azimuth about +y from +z towards +x."""
    el, az = math.radians(elevation), math.radians(azimuth)
    towards = np.array([math.sin(az) * math.cos(el), math.sin(el), math.cos(az) * math.cos(el)])
    right = np.cross([0.0, 1.0, 0.0], towards)
    right /= np.linalg.norm(right)
    up = np.cross(towards, right)
    return right, up, towards


def shade(colour: str, amount: float) -> tuple[float, float, float]:
    """amount < 0 darkens towards black, > 0 lightens towards white."""
    from PIL import ImageColor

    rgb = np.array(ImageColor.getrgb(colour)[:3]) / 255.0
    rgb = rgb * (1 + amount) if amount < 0 else rgb + (1 - rgb) * amount
    return tuple(float(c) for c in np.clip(rgb, 0, 1))


def chain_side(skeleton: Skeleton, chain: Sequence[int]) -> str:
    name = skeleton.joint_names[chain[-1]]
    return "left" if name.startswith("left") else "right" if name.startswith("right") else "centre"


def chain_colours(skeleton: Skeleton, base: Optional[str]) -> list:
    colours = []
    for chain in skeleton.kinematic_chains:
        side = chain_side(skeleton, chain)
        if base is None:
            colours.append({"left": LEFT_COLOUR, "right": RIGHT_COLOUR, "centre": CENTRE_COLOUR}[side])
        else:
            colours.append({"left": shade(base, -0.45), "right": shade(base, 0.45), "centre": base}[side])
    return colours


def head_joint(skeleton: Skeleton) -> int:
    for chain in skeleton.kinematic_chains:
        if chain[0] == 0 and chain_side(skeleton, chain) == "centre":
            return chain[-1]
    return skeleton.kinematic_chains[0][-1]


def moving_average(values: np.ndarray, width: int) -> np.ndarray:
    if width <= 1 or len(values) <= 2:
        return values
    half = width // 2
    padded = np.concatenate([np.repeat(values[:1], half, 0), values, np.repeat(values[-1:], half, 0)])
    kernel = np.ones(2 * half + 1) / (2 * half + 1)
    return np.stack([np.convolve(padded[:, k], kernel, mode="valid") for k in range(values.shape[1])], -1)


class Scene:
    """Projected geometry of one motion and the artists that draw it on a 2-D axes."""

    def __init__(self, joints: np.ndarray, skeleton: Skeleton, segments, view: str, elevation: float,
                 azimuth: float, fps: float, floor_margin: float = 0.4):
        if view not in ("auto", "fixed", "follow"):
            raise T2LMError(f"view must be 'auto', 'fixed' or 'follow', got {view!r}")
        self.joints, self.skeleton, self.segments, self.fps = joints, skeleton, segments, fps
        self.num_frames = joints.shape[0]
        right, up, towards = camera(elevation, azimuth)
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
            self.centre = moving_average(floor_root, width)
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
        self._head = head_joint(skeleton)
        self._centre_chain = [chain_side(skeleton, c) for c in skeleton.kinematic_chains].index("centre")
        self._colour_sets = [chain_colours(skeleton, None)] + [
            chain_colours(skeleton, SEGMENT_COLOURS[i % len(SEGMENT_COLOURS)]) for i in range(len(segments))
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
