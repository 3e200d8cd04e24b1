"""The output formats (t2lm_jax.render.formats) and `t2lm render`: every input kind, every format, bad input as one
line with exit code 2 and nothing written."""

from __future__ import annotations

import json

import numpy as np
import pytest

from t2lm_jax import cli
from t2lm_jax.errors import T2LMError
from t2lm_jax.files import MANIFEST
from t2lm_jax.motion import read_bvh, retarget_to_t2m
from t2lm_jax.motion.bvh_export import T2M_BVH_NAMES
from t2lm_jax.motion.representation import features_to_joints
from t2lm_jax.render.formats import check_formats, read_motion_input
from test_bvh_export import rigid_motion


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    """A `t2lm generate` folder with every format (the bundled model, two sentences)."""
    out = tmp_path_factory.mktemp("gen") / "out"
    code = cli.main(["t2lm", "generate", "--text=a person walks forward.", "--length=60",
                     "--text=a person waves with the right hand.", "--length=48", f"--out={out}",
                     "--formats=npy,gif,mp4,bvh,html"])
    assert code == 0
    return out


def test_check_formats_orders_and_refuses():
    assert check_formats(["html", "npy", "npy"]) == ("npy", "html")
    assert check_formats("bvh,gif") == ("gif", "bvh")
    for bad in ([], ["png"], "npy,,gif"):
        with pytest.raises(T2LMError, match="--formats must list some of npy,gif,mp4,bvh,html"):
            check_formats(bad)


def test_generate_writes_every_format(generated):
    names = sorted(p.name for p in generated.iterdir())
    assert names == [MANIFEST, "codes.npz", "features.npy", "joints.npy", "motion.bvh", "motion.gif",
                     "motion.html", "motion.mp4", "segments.json"]
    joints = np.load(generated / "joints.npy")
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")
    reader = imageio_ffmpeg.read_frames(str(generated / "motion.mp4"))
    meta = next(reader)
    frames = [np.frombuffer(frame, np.uint8) for frame in reader]
    assert meta["fps"] == 20 and meta["codec"] == "h264" and len(frames) == len(joints) == 108
    width, height = meta["size"]
    assert width % 16 == 0 and height % 16 == 0
    first, last = frames[0].reshape(height, width, 3), frames[-1].reshape(height, width, 3)
    assert (first < 128).any() and not np.array_equal(first, last)  # drawn, and it moves
    mocap = read_bvh(generated / "motion.bvh")
    assert mocap.fps == 20 and len(mocap.joints) == len(joints)


def test_render_reads_every_input_kind(generated, tmp_path):
    joints = np.load(generated / "joints.npy")
    features = np.load(generated / "features.npy")
    # A generate folder: its joints and captions.
    motion = read_motion_input(generated)
    np.testing.assert_array_equal(motion.joints, joints)
    assert [s[0] for s in motion.segments] == ["a person walks forward.", "a person waves with the right hand."]
    # joints.npy and features.npy alone.
    np.testing.assert_array_equal(read_motion_input(generated / "joints.npy").joints, joints)
    np.testing.assert_allclose(read_motion_input(generated / "features.npy").joints,
                               np.asarray(features_to_joints(features)), atol=1e-6)
    # A BVH: read and retargeted to T2M; our own export comes back within the export's error.
    from_bvh = read_motion_input(generated / "motion.bvh")
    np.testing.assert_allclose(from_bvh.joints, retarget_to_t2m(read_bvh(generated / "motion.bvh"), fps=20))
    mocap = read_bvh(generated / "motion.bvh")
    named = mocap.joints[:, [list(mocap.names).index(name) for name in T2M_BVH_NAMES]]
    np.testing.assert_allclose(from_bvh.joints, named, atol=1e-5)  # the T2M names map one to one
    # A HumanML3D item with its caption.
    root = tmp_path / "hml"
    for folder in ("new_joints", "new_joint_vecs", "texts"):
        (root / folder).mkdir(parents=True)
    np.save(root / "new_joints" / "000001.npy", joints)
    np.save(root / "new_joint_vecs" / "000001.npy", features)
    (root / "texts" / "000001.txt").write_text("a man walks.#a/DET man/NOUN walk/VERB#0.0#0.0\n")
    for sub in ("new_joints", "new_joint_vecs"):
        item = read_motion_input(root / sub / "000001.npy")
        assert item.segments == (("a man walks.", 0, len(joints)),) and item.joints.shape == joints.shape


def test_render_command_writes_what_it_is_asked(generated, tmp_path, capsys):
    out = tmp_path / "r"
    assert cli.main(["t2lm", "render", f"--input={generated / 'motion.bvh'}", f"--out={out}",
                     "--formats=html,npy"]) == 0
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST, "joints.npy", "motion.html"]
    assert "108 frames (5.4 s at 20 fps), 22 joints: joints.npy, motion.html in" in capsys.readouterr().out
    kit = tmp_path / "kit.npy"
    np.save(kit, rigid_motion(np.random.default_rng(0), 30, 0)[:, :21])
    out2 = tmp_path / "k"
    assert cli.main(["t2lm", "render", f"--input={kit}", f"--out={out2}", "--fps=12.5"]) == 0  # no bvh for 21
    assert sorted(p.name for p in out2.iterdir()) == [MANIFEST, "joints.npy", "motion.gif", "motion.html"]
    page = (out2 / "motion.html").read_text()
    assert json.loads(page.split('id="motion">')[1].split("</script>")[0])["fps"] == 12.5


@pytest.mark.parametrize("flags,message", [
    (["--input=NOWHERE"], "no such file or folder"),
    (["--input=TEXT"], "--input must be a .npy"),
    (["--input=BADSHAPE"], "joints must be [T, 22, 3]"),
    (["--input=FEATURES", "--formats=png"], "--formats must list some of"),
    (["--input=KIT", "--formats=bvh"], "--formats=bvh writes the 22-joint T2M skeleton"),
    (["--input=FEATURES", "--fps=0"], "--fps must be a positive number"),
    (["--input=FEATURES", "--text=a"], "--text"),
    ([], "--input is required"),
])
def test_render_bad_input_exits_2_and_writes_nothing(generated, tmp_path, capsys, flags, message):
    (tmp_path / "motion.txt").write_text("x")
    np.save(tmp_path / "bad.npy", np.zeros((5, 7, 3), np.float32))
    np.save(tmp_path / "kit.npy", np.zeros((5, 21, 3), np.float32))
    replace = {"NOWHERE": tmp_path / "nowhere.npy", "TEXT": tmp_path / "motion.txt", "BADSHAPE": tmp_path / "bad.npy",
               "FEATURES": generated / "features.npy", "KIT": tmp_path / "kit.npy"}
    flags = [f.split("=")[0] + "=" + str(replace[f.split("=")[1]]) if f.split("=")[1] in replace else f
             for f in flags]
    out = tmp_path / "never"
    assert cli.main(["t2lm", "render", f"--out={out}", *flags]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1, err
    assert not out.exists() and not [p for p in tmp_path.iterdir() if p.name.startswith(".never")]
