"""t2lm_jax.render: PNG strips and GIFs are written whole, with the right frames, sizes and colours."""

from __future__ import annotations

import os

import numpy as np
import pytest
from matplotlib.colors import to_rgb
from PIL import Image

from t2lm_jax.errors import T2LMError
from t2lm_jax.motion import KIT_SKELETON, T2M_SKELETON
from t2lm_jax.render import gif_stride, render_gif, render_strip
from t2lm_jax.render import scene


def standing_pose(skeleton=T2M_SKELETON) -> np.ndarray:
    offsets = skeleton.raw_offsets * 0.2 if skeleton.target_bone_lengths is None else skeleton.target_offsets()
    pose = np.zeros((skeleton.num_joints, 3))
    for joint, parent in enumerate(skeleton.parents):
        if parent >= 0:
            pose[joint] = pose[parent] + offsets[joint]
    pose[:, 1] -= pose[:, 1].min()
    return pose


def walking(frames=30, speed=1.2, skeleton=T2M_SKELETON) -> np.ndarray:
    """The rest pose gliding along +z with swinging wrists: every frame differs."""
    t = np.arange(frames) / 20.0
    joints = standing_pose(skeleton)[None] + (t * speed)[:, None, None] * np.array([0, 0, 1.0])
    joints[:, -2:, 2] += 0.2 * np.sin(2 * np.pi * t)[:, None]
    return joints


def colour_pixels(image: Image.Image, colour, tolerance=40) -> int:
    rgb = np.asarray(image.convert("RGB")).astype(int)
    target = np.array([round(255 * c) for c in to_rgb(colour)])
    return int(np.sum(np.abs(rgb - target).sum(-1) < tolerance))


def leftovers(folder) -> list[str]:
    return [name for name in os.listdir(folder) if name.endswith(".tmp")]


def test_strip_size_panels_and_side_colours(tmp_path):
    path = render_strip(walking(), tmp_path / "strip.png", frames=4, panel_width=2.0, dpi=50, title="a walk")
    assert path == tmp_path / "strip.png"
    with Image.open(path) as image:
        assert image.format == "PNG"
        width, height = image.size
        assert width == 4 * 2.0 * 50
        assert 0.5 * 2.0 * 50 < height < 4 * 2.0 * 50
        # Left limbs blue, right limbs red.
        assert colour_pixels(image, scene.LEFT_COLOUR) > 20
        assert colour_pixels(image, scene.RIGHT_COLOUR) > 20
    # More panels than frames: one panel per frame.
    with Image.open(render_strip(walking(3), tmp_path / "short.png", frames=8, panel_width=2.0, dpi=50)) as image:
        assert image.size[0] == 3 * 2.0 * 50
    assert leftovers(tmp_path) == []


def test_strip_captions_segments_kit_and_follow_view(tmp_path):
    render_strip(walking(), tmp_path / "c.png", frames=3, captions=["one", "two", "three"], dpi=40)
    render_strip(walking(), tmp_path / "t.png", frames=3, captions="a single title", dpi=40)
    render_strip(walking(), tmp_path / "s.png", frames=3, segments=[("walk", 0, 15), ("glide", 15, 30)], dpi=40)
    kit = walking(skeleton=KIT_SKELETON)
    render_strip(kit, tmp_path / "kit.png", frames=2, dpi=40)
    long_walk = walking(100, speed=2.0)  # 10 m: beyond the fixed window
    assert scene.Scene(long_walk, T2M_SKELETON, [], "auto", 15, -60, 20).follow
    assert not scene.Scene(walking(), T2M_SKELETON, [], "auto", 15, -60, 20).follow
    render_strip(long_walk, tmp_path / "long.png", frames=4, dpi=40)
    for name in ("c", "t", "s", "kit", "long"):
        with Image.open(tmp_path / f"{name}.png") as image:
            assert image.format == "PNG"


def test_gif_frames_timing_and_stride(tmp_path):
    path = render_gif(walking(30), tmp_path / "walk.gif", dpi=30)
    with Image.open(path) as image:
        assert image.format == "GIF" and image.n_frames == 30
        assert image.info["duration"] == 50  # 20 fps
        assert image.info.get("loop") == 0
    assert gif_stride(30, 20, 10) == 3
    with Image.open(render_gif(walking(30), tmp_path / "few.gif", max_frames=10, dpi=30)) as image:
        assert image.n_frames == 10 and image.info["duration"] == 150
    assert gif_stride(30, 100, 400) == 2  # at most 50 frames per second
    with Image.open(render_gif(walking(30), tmp_path / "fast.gif", fps=100, dpi=30)) as image:
        assert image.n_frames == 15 and image.info["duration"] == 20
    with Image.open(render_gif(walking(4), tmp_path / "big.gif", size=(3.0, 2.0), dpi=50)) as image:
        assert image.size == (150, 100)
    assert leftovers(tmp_path) == []


def test_gif_segments_colour_the_figure_per_sentence(tmp_path):
    segments = [("a person walks", 0, 10), ("then glides on", 10, 20)]
    path = render_gif(walking(20), tmp_path / "seg.gif", segments=segments, title="two sentences", dpi=60)
    first, second = scene.SEGMENT_COLOURS[0], scene.SEGMENT_COLOURS[1]
    with Image.open(path) as image:
        assert image.n_frames == 20
        image.seek(2)
        early = image.convert("RGB")
        image.seek(15)
        late = image.convert("RGB")
    assert colour_pixels(early, first) > 20 and colour_pixels(early, second) < 5
    assert colour_pixels(late, second) > 20 and colour_pixels(late, first) < colour_pixels(late, second)


@pytest.mark.parametrize(
    "joints, message",
    [
        (np.zeros((10, 22)), r"\[T, J, 3\].*\(10, 22\)"),
        (np.zeros((0, 22, 3)), "no frames"),
        (np.zeros((5, 20, 3)), "20 joints"),
        (np.full((5, 22, 3), np.nan), r"NaN.*\(0, 0, 0\)"),
        (np.array([[["a"] * 3] * 22]), "numbers"),
    ],
)
def test_bad_joints(tmp_path, joints, message):
    for render, name in ((render_strip, "x.png"), (render_gif, "x.gif")):
        with pytest.raises(T2LMError, match=message):
            render(joints, tmp_path / name)
    assert os.listdir(tmp_path) == []


def test_bad_paths_and_arguments(tmp_path):
    joints = walking(10)
    with pytest.raises(T2LMError, match=r"x\.jpg: output file must end in \.png"):
        render_strip(joints, tmp_path / "x.jpg")
    with pytest.raises(T2LMError, match=r"x\.png: output file must end in \.gif"):
        render_gif(joints, tmp_path / "x.png")
    (tmp_path / "folder.gif").mkdir()
    with pytest.raises(T2LMError, match="folder.gif: is a folder"):
        render_gif(joints, tmp_path / "folder.gif")
    (tmp_path / "file").write_text("not a folder")
    with pytest.raises(T2LMError, match="cannot create its folder"):
        render_strip(joints, tmp_path / "file" / "x.png")
    with pytest.raises(T2LMError, match="skeleton 't2m' has 22"):
        render_strip(joints[:, :21], tmp_path / "x.png", skeleton=T2M_SKELETON)
    with pytest.raises(T2LMError, match="frames must be a positive integer"):
        render_strip(joints, tmp_path / "x.png", frames=0)
    with pytest.raises(T2LMError, match="captions must be 2 strings"):
        render_strip(joints, tmp_path / "x.png", frames=2, captions=["one"])
    with pytest.raises(T2LMError, match="view must be"):
        render_strip(joints, tmp_path / "x.png", view="top")
    with pytest.raises(T2LMError, match="fps must be a positive number"):
        render_gif(joints, tmp_path / "x.gif", fps=0)
    for segments, message in [
        ([("walk", 0, 11)], r"segments\[0\] \('walk'\): frames \[0, 11\)"),
        ([("walk", 0, 6), ("run", 5, 10)], r"segments\[1\] \('run'\): starts at 5"),
        ([(3, 0, 5)], r"segments\[0\]: text must be a string"),
        ([("walk", 0.0, 5)], "frame integers"),
        ([("walk", 0)], r"expected \(text, start, end\)"),
        ("walk", "got a string"),
    ]:
        with pytest.raises(T2LMError, match=message):
            render_gif(joints, tmp_path / "x.gif", segments=segments)
    assert sorted(os.listdir(tmp_path)) == ["file", "folder.gif"]


def test_failed_writes_leave_no_partial_file(tmp_path, monkeypatch):
    joints = walking(10)
    old = tmp_path / "old.gif"
    old.write_bytes(b"previous contents")

    def broken_save(self, fp, *args, **kwargs):
        with open(fp, "wb") as handle:
            handle.write(b"GIF89a partial")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(Image.Image, "save", broken_save)
    with pytest.raises(T2LMError, match="old.gif: cannot write.*No space left"):
        render_gif(joints, old)
    assert old.read_bytes() == b"previous contents"
    with pytest.raises(T2LMError, match="new.gif: cannot write"):
        render_gif(joints, tmp_path / "new.gif")
    assert sorted(os.listdir(tmp_path)) == ["old.gif"]

    from matplotlib.figure import Figure

    def broken_savefig(self, fname, *args, **kwargs):
        with open(fname, "wb") as handle:
            handle.write(b"\x89PNG partial")
        raise RuntimeError("renderer crashed")

    monkeypatch.setattr(Figure, "savefig", broken_savefig)
    with pytest.raises(RuntimeError, match="renderer crashed"):
        render_strip(joints, tmp_path / "strip.png")
    assert sorted(os.listdir(tmp_path)) == ["old.gif"]
