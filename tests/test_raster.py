"""t2lm_jax.render.raster: the Pillow frames of GIFs and MP4s put each joint where the camera projects it, keep the
body in the window of the follow view, and paint the same picture whether the floor is one canvas or per frame."""

from __future__ import annotations

import math

import numpy as np
import pytest
from PIL import Image

from t2lm_jax.motion import T2M_SKELETON
from t2lm_jax.render import raster
from t2lm_jax.render.scene import LEFT_COLOUR, RIGHT_COLOUR, Scene
from test_render import colour_pixels, standing_pose, walking

SIZE, TOP, DPI = (4.0, 4.0), 0.75, 60


def paint(joints, frames, segments=(), view="auto", legend=None):
    scene = Scene(joints, T2M_SKELETON, list(segments), view, 15.0, -60.0, 20.0)
    painter = raster.FramePainter(scene, frames, size=SIZE, top=TOP, dpi=DPI, title="",
                                  legend=not segments if legend is None else legend)
    return scene, [painter.paint(frame, "", "#333333", "", 0.08) for frame in frames]


def expected_pixel(point: np.ndarray, window, elevation=15.0, azimuth=-60.0) -> tuple[float, float]:
    """Output pixel of a 3-D point: the orthographic camera restated (screen right = up x towards, screen up =
    towards x right), then the window's linear map onto the axes below the band."""
    el, az = math.radians(elevation), math.radians(azimuth)
    towards = np.array([math.sin(az) * math.cos(el), math.sin(el), math.cos(az) * math.cos(el)])
    right = np.cross([0.0, 1.0, 0.0], towards)
    right /= np.linalg.norm(right)
    up = np.cross(towards, right)
    (x0, x1), (y0, y1) = window
    width, height = SIZE[0] * DPI, (SIZE[1] - TOP) * DPI
    sx, sy = point @ right, point @ up
    return (sx - x0) / (x1 - x0) * width, TOP * DPI + (y1 - sy) / (y1 - y0) * height


def test_head_and_feet_land_where_the_camera_projects_them():
    pose = standing_pose()[None]
    scene, (image,) = paint(pose, [0])
    rgb = np.asarray(image).astype(int)
    window = scene.limits(0, SIZE[0] / (SIZE[1] - TOP))
    head = T2M_SKELETON.joint_names.index("head")
    x, y = expected_pixel(pose[0, head], window)
    patch = rgb[int(y) - 1:int(y) + 2, int(x) - 1:int(x) + 2]
    centre = np.array([0x33, 0x33, 0x33])
    assert np.abs(patch - centre).sum(-1).min() < 40, patch  # the head disc, in the spine's colour
    for name, colour in (("left_foot", LEFT_COLOUR), ("right_foot", RIGHT_COLOUR)):
        x, y = expected_pixel(pose[0, T2M_SKELETON.joint_names.index(name)], window)
        near = Image.fromarray(rgb[int(y) - 3:int(y) + 4, int(x) - 3:int(x) + 4].astype(np.uint8))
        assert colour_pixels(near, colour, tolerance=90) >= 1, name


def test_follow_view_keeps_the_body_in_the_window_while_the_floor_moves():
    joints = walking(100, speed=2.0)  # 10 m along +z: beyond the fixed window
    scene, (first, last) = paint(joints, [0, 99])
    assert scene.follow
    for image, frame in ((first, 0), (last, 99)):
        x, y = expected_pixel(joints[frame, 15], scene.limits(frame, SIZE[0] / (SIZE[1] - TOP)))
        assert 0.2 * SIZE[0] * DPI < x < 0.8 * SIZE[0] * DPI and TOP * DPI < y < SIZE[1] * DPI
        assert np.abs(np.asarray(image)[int(y), int(x)].astype(int) - 0x33).sum() < 60
    floor_first = np.asarray(first)[-40:].astype(int)
    floor_last = np.asarray(last)[-40:].astype(int)
    assert np.mean(np.abs(floor_first - floor_last).sum(-1) > 30) > 0.01  # the grid slid by


@pytest.mark.parametrize("joints", [walking(100, speed=2.0), walking(30)], ids=["follow", "fixed"])
def test_one_floor_canvas_paints_what_a_floor_per_frame_paints(joints, monkeypatch):
    frames = [0, 17, len(joints) - 1]
    _, canvas = paint(joints, frames, segments=[("walk", 0, len(joints))])
    monkeypatch.setattr(raster, "FLOOR_CANVAS_PIXELS", 0)
    _, per_frame = paint(joints, frames, segments=[("walk", 0, len(joints))])
    for a, b in zip(canvas, per_frame):
        difference = np.abs(np.asarray(a).astype(int) - np.asarray(b).astype(int)).sum(-1)
        assert np.mean(difference > 30) < 0.002, np.mean(difference > 30)


def test_legend_only_without_sentences():
    joints = walking(10)
    _, (plain,) = paint(joints, [0])
    _, (with_sentence,) = paint(joints, [0], segments=[("walk", 0, 10)])
    corner = (slice(int((SIZE[1] - 0.3) * DPI), None), slice(0, int(0.25 * SIZE[0] * DPI)))
    plain_corner = Image.fromarray(np.asarray(plain)[corner])
    assert colour_pixels(plain_corner, LEFT_COLOUR) > 5
    assert colour_pixels(plain_corner, RIGHT_COLOUR) > 5
    assert colour_pixels(Image.fromarray(np.asarray(with_sentence)[corner]), RIGHT_COLOUR) == 0
