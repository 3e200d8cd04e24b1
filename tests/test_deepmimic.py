"""Tests of the DeepMimic clip reader (pybullet_data's humanoid3d clips)."""

import json
import math
import sys

import numpy as np
import pytest

from t2lm_jax.errors import T2LMError
from t2lm_jax.motion import deepmimic as dm
from t2lm_jax.motion.mocap import Mocap
from t2lm_jax.motion.skeleton import T2M_JOINT_NAMES, T2M_SKELETON

import pybullet_data  # noqa: E402  (the test extra installs pybullet)

CLIPS = dm.list_deepmimic_clips()
# Clips in which the feet stay near the floor and the body stays upright throughout.
UPRIGHT = ("walk", "run", "walker_walk_forward", "walker_turn_left0", "walker_turn_left1",
           "walker_turn_right0", "walker_turn_right1", "punch", "dance_a", "dance_b")
J = {name: index for index, name in enumerate(T2M_JOINT_NAMES)}
# Frame columns: duration, root xyz, root quaternion (w, x, y, z), then the joints in this order.
FRAME_LAYOUT = (("chest", 4), ("neck", 4), ("right_hip", 4), ("right_knee", 1), ("right_ankle", 4),
                ("right_shoulder", 4), ("right_elbow", 1), ("left_hip", 4), ("left_knee", 1),
                ("left_ankle", 4), ("left_shoulder", 4), ("left_elbow", 1))


def frames_of(name):
    return np.array(json.loads(CLIPS[name].read_text())["Frames"], np.float64)


def rodrigues(axis, angle):
    """Rotation matrix about `axis` by `angle` (numpy, independent of the module)."""
    axis = np.asarray(axis, np.float64) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


def identity_frame(duration=0.1, root=(0.0, 0.9, 0.0), root_quat=(1.0, 0.0, 0.0, 0.0), **angles):
    frame = [duration, *root, *root_quat]
    for name, width in FRAME_LAYOUT:
        frame += [1.0, 0.0, 0.0, 0.0] if width == 4 else [angles.get(name, 0.0)]
    return frame


def write_clip(tmp_path, frames, name="clip.txt", **extra):
    path = tmp_path / name
    path.write_text(json.dumps({"Loop": "none", "Frames": frames, **extra}))
    return path


def test_list_clips():
    for name in ("walk", "run", "backflip", "spinkick", "cartwheel", "walker_walk_forward"):
        assert name in CLIPS
    assert len([n for n in CLIPS if not n.startswith("walker_")]) == 15
    assert all(path.is_file() and path.suffix == ".txt" for path in CLIPS.values())


def test_missing_pybullet_gives_install_hint(monkeypatch):
    monkeypatch.setitem(sys.modules, "pybullet_data", None)  # makes `import pybullet_data` fail
    with pytest.raises(T2LMError, match="pip install pybullet"):
        dm.list_deepmimic_clips()


@pytest.mark.parametrize("name", sorted(CLIPS))
def test_clip_loads(name):
    frames = frames_of(name)
    assert frames.shape[1] == dm.FRAME_WIDTH == 44
    duration = frames[:-1, 0].sum()  # the last frame's duration is unused

    mocap = dm.read_deepmimic(name)
    assert isinstance(mocap, Mocap) and mocap.names == dm.DEEPMIMIC_JOINT_NAMES
    assert mocap.joints.dtype == np.float32 and np.all(np.isfinite(mocap.joints))
    assert mocap.fps == round(1.0 / np.median(frames[:-1, 0]))
    assert abs((mocap.num_frames - 1) / mocap.fps - duration) <= 1.0 / mocap.fps
    if np.ptp(frames[:-1, 0]) < 1e-6:
        assert mocap.num_frames == len(frames)
    assert all(parent < child for child, parent in enumerate(mocap.parents))

    joints = dm.deepmimic_to_t2m(name)
    assert joints.dtype == np.float32 and joints.ndim == 3 and joints.shape[1:] == (22, 3)
    assert joints.shape[0] == math.floor(duration * 20 + 1e-9) + 1
    assert np.all(np.isfinite(joints))
    # Rigid FK: every bone keeps its length over time (float32 rounding only).
    lengths = T2M_SKELETON.bone_lengths(joints)
    assert np.ptp(lengths, axis=0).max() < 1e-5
    lengths = np.linalg.norm(mocap.joints[:, 1:] - mocap.joints[:, list(mocap.parents[1:])], axis=-1)
    assert np.ptp(lengths, axis=0).max() < 1e-5
    # Nothing sinks far below the floor (y = 0); each clip touches it.
    assert joints[..., 1].min() > -0.05
    assert joints[:, [J["left_foot"], J["right_foot"], J["left_ankle"], J["right_ankle"]], 1].min() < 0.05


def test_t2m_rest_proportions():
    joints = dm.deepmimic_to_t2m("walk")
    lengths = T2M_SKELETON.bone_lengths(joints[0])[1:]
    target = T2M_SKELETON.target_bone_lengths[1:]
    # Same human proportions as HumanML3D's target skeleton, within a factor of two per bone.
    assert np.all((lengths > 0.5 * target) & (lengths < 2.0 * target)), lengths / target
    height = joints[0, J["head"], 1] - joints[0, :, 1].min()
    assert 1.3 < height < 1.5


@pytest.mark.parametrize("name", UPRIGHT)
def test_upright_and_sided(name):
    joints = dm.deepmimic_to_t2m(name).astype(np.float64)
    y = joints[..., 1]
    assert np.all(y[:, J["head"]] > y[:, J["neck"]])
    assert np.all(y[:, J["neck"]] > y[:, J["spine3"]])
    assert np.all(y[:, J["spine3"]] > y[:, J["pelvis"]])
    assert np.all(y[:, J["pelvis"]] > y[:, [J["left_knee"], J["right_knee"]]].max(1))
    assert np.all(y[:, J["pelvis"]] > y[:, [J["left_ankle"], J["right_ankle"]]].max(1))
    feet = y[:, [J["left_foot"], J["right_foot"], J["left_ankle"], J["right_ankle"]]]
    assert -0.05 < feet.min() < 0.05  # the lowest foot point touches the floor (dance_b dips 3 cm below)
    # Forward from the feet (ankle -> toe, horizontal), independent of the hips.
    toes = joints[:, [J["left_foot"], J["right_foot"]]] - joints[:, [J["left_ankle"], J["right_ankle"]]]
    forward = toes.mean(1) * [1, 0, 1]
    left = np.cross([0.0, 1.0, 0.0], forward)  # for Y up, left = up x forward
    for l_name, r_name in (("left_hip", "right_hip"), ("left_shoulder", "right_shoulder"),
                           ("left_collar", "right_collar")):
        assert np.all(np.sum((joints[:, J[l_name]] - joints[:, J[r_name]]) * left, -1) > 0), l_name
    # HumanML3D's facing rule: forward = up x (right - left) of hips and shoulders.
    across = (joints[:, J["right_hip"]] - joints[:, J["left_hip"]]
              + joints[:, J["right_shoulder"]] - joints[:, J["left_shoulder"]])
    assert np.all(np.sum(np.cross([0.0, 1.0, 0.0], across) * forward, -1) > 0)


def test_walk_start_faces_t2m_forward():
    # The walk clip starts with a nearly identity root: in T2M axes it faces +z with its left at +x.
    pose = dm.deepmimic_to_t2m("walk")[0]
    assert pose[J["left_hip"], 0] > 0.05 > -0.05 > pose[J["right_hip"], 0]
    assert pose[J["left_foot"], 2] > pose[J["left_ankle"], 2] + 0.08


@pytest.mark.parametrize("name", ("walk", "walker_walk_forward", "walker_turn_left0", "walker_turn_right1"))
def test_scale_from_standing_height(name):
    """The URDF scale 0.25 follows from the clips: root height = scale x (root-to-sole, URDF units).

    Walking keeps a foot on the floor in every frame; the box corners of the foot dip a few mm below
    it, so the smallest ratio over the clip sits just under the scale.
    """
    humanoid = dm._load_humanoid(None, 1.0)
    clip = dm._read_clip(CLIPS[name])
    at_origin = dm._Clip(clip.times, clip.durations, np.zeros_like(clip.root_position), clip.rotations,
                         clip.source)
    rotations, origins = dm._link_frames(at_origin, humanoid)
    corners = np.array([[x, -0.2, z] for x in (0.18 - 0.354, 0.18 + 0.354) for z in (-0.18, 0.18)])  # foot box
    soles = [origins[:, humanoid.index(a), None] + np.einsum("tij,cj->tci", rotations[:, humanoid.index(a)], corners)
             for a in ("left_ankle", "right_ankle")]
    depth = -np.minimum(soles[0][..., 1].min(1), soles[1][..., 1].min(1))
    scale = (clip.root_position[:, 1] / depth).min()  # the frame with a foot on the floor
    assert abs(scale - dm.URDF_SCALE) < 0.005, scale
    # And the straight standing leg (hip, knee, ankle, sole) is the height pybullet's env spawns at.
    leg = dm.URDF_SCALE * (1.686184 + 1.639480 + 0.2)
    assert abs(leg - 0.8895) < 0.01 and clip.root_position[:, 1].max() < leg + 0.01


def test_fk_by_hand(tmp_path):
    root = np.array([1.0, 0.9, 2.0])
    turn = rodrigues([0, 1, 0], math.pi / 2)  # root turned 90 degrees about +y
    quat = (math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0)
    path = write_clip(tmp_path, [identity_frame(root=root, root_quat=quat, right_knee=-math.pi / 2)] * 2)
    mocap = dm.read_deepmimic(path)
    assert mocap.fps == 10.0 and mocap.num_frames == 2 and mocap.source == str(path)
    pos = {name: mocap.joints[0, i].astype(np.float64) for i, name in enumerate(mocap.names)}
    s = 0.25
    np.testing.assert_allclose(pos["root"], root, atol=1e-6)
    np.testing.assert_allclose(pos["right_hip"], root + turn @ [0, 0, 0.339548 * s], atol=1e-6)
    np.testing.assert_allclose(pos["left_hip"], root + turn @ [0, 0, -0.339548 * s], atol=1e-6)
    knee = root + turn @ [0, -1.686184 * s, 0.339548 * s]
    np.testing.assert_allclose(pos["right_knee"], knee, atol=1e-6)
    # The knee bends by -90 degrees about its z axis: the shin points backwards (-x in the root frame).
    np.testing.assert_allclose(pos["right_ankle"], knee + turn @ rodrigues([0, 0, 1], -math.pi / 2)
                               @ [0, -1.639480 * s, 0], atol=1e-6)
    np.testing.assert_allclose(pos["right_ankle"], knee + [0, 0, 1.639480 * s], atol=1e-6)
    wrist = root + turn @ (s * np.array([-0.0962, 0.944604 + 0.974 - 1.099152 - 1.035788, 0.73244]))
    np.testing.assert_allclose(pos["right_wrist"], wrist, atol=1e-6)
    # T2M axes: DeepMimic (x, y, z) -> (-z, y, x). The rest pose faces +x, turned 90 deg about +y -> -z,
    # which is +x in T2M axes.
    t2m = dm.deepmimic_to_t2m(path, fps=10)[0]
    np.testing.assert_allclose(t2m[J["pelvis"]], [-root[2], root[1], root[0]], atol=1e-6)
    left_toe = t2m[J["left_foot"]] - t2m[J["left_ankle"]]
    assert left_toe[0] > 0.1 and abs(left_toe[2]) < 1e-6


def test_slerp_resampling(tmp_path):
    quats = [(1.0, 0.0, 0.0, 0.0), (math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0)]
    frames = [identity_frame(duration=0.1, root_quat=quats[0]), identity_frame(duration=0.0, root_quat=quats[1])]
    path = write_clip(tmp_path, frames)
    mocap = dm.read_deepmimic(path, fps=20)
    assert mocap.fps == 20 and mocap.num_frames == 3
    hip = mocap.joints[:, mocap.index("right_hip")].astype(np.float64)
    offset = np.array([0, 0, 0.339548 * 0.25])
    for k, angle in enumerate((0.0, math.pi / 4, math.pi / 2)):
        np.testing.assert_allclose(hip[k], [0, 0.9, 0] + rodrigues([0, 1, 0], angle) @ offset, atol=1e-6)
    assert dm.deepmimic_to_t2m(path, fps=20).shape == (3, 22, 3)
    # Uneven durations: resampled onto the median duration's grid.
    frames = [identity_frame(0.1), identity_frame(0.2), identity_frame(0.1), identity_frame(0.0)]
    mocap = dm.read_deepmimic(write_clip(tmp_path, frames, "uneven.txt"))
    assert mocap.fps == 10 and mocap.num_frames == 5


def test_mocap_matches_t2m_output():
    mocap = dm.read_deepmimic("spinkick", fps=20)
    t2m = dm.deepmimic_to_t2m("spinkick", fps=20)
    for name in ("root", "left_hip", "right_knee", "left_wrist", "neck", "head", "right_toe"):
        t2m_name = {"root": "pelvis", "right_toe": "right_foot"}.get(name, name)
        np.testing.assert_allclose(t2m[:, J[t2m_name]], mocap.joints[:, mocap.index(name)] @ dm.DEEPMIMIC_TO_T2M_AXES.T,
                                   atol=1e-6)


@pytest.mark.parametrize("name", ("walk", "backflip", "cartwheel", "kick"))
def test_fk_matches_pybullet(name):
    """Link frame origins from pybullet's own URDF loader and FK, set from the same frames."""
    import pybullet

    client = pybullet.connect(pybullet.DIRECT)
    try:
        body = pybullet.loadURDF(pybullet_data.getDataPath() + "/humanoid/humanoid.urdf",
                                 globalScaling=0.25, useFixedBase=True,
                                 flags=pybullet.URDF_MAINTAIN_LINK_ORDER, physicsClientId=client)
        names = [pybullet.getJointInfo(body, i, physicsClientId=client)[1].decode()
                 for i in range(pybullet.getNumJoints(body, physicsClientId=client))]
        assert names == list(dm.DEEPMIMIC_JOINT_NAMES[:15])
        frames = frames_of(name)
        mocap = dm.read_deepmimic(name)
        assert mocap.num_frames == len(frames)

        def xyzw(wxyz):
            wxyz = np.asarray(wxyz) / np.linalg.norm(wxyz)
            return [wxyz[1], wxyz[2], wxyz[3], wxyz[0]]

        worst = 0.0
        for t, frame in enumerate(frames):
            pybullet.resetBasePositionAndOrientation(body, frame[1:4], xyzw(frame[4:8]), physicsClientId=client)
            column = 8
            for joint_name, width in FRAME_LAYOUT:
                index = names.index(joint_name)
                if width == 4:
                    pybullet.resetJointStateMultiDof(body, index, xyzw(frame[column:column + 4]),
                                                     physicsClientId=client)
                else:
                    pybullet.resetJointState(body, index, frame[column], physicsClientId=client)
                column += width
            for index in range(len(names)):
                state = pybullet.getLinkState(body, index, computeForwardKinematics=True, physicsClientId=client)
                worst = max(worst, float(np.abs(np.array(state[4]) - mocap.joints[t, index]).max()))
        assert worst < 1e-4, worst
    finally:
        pybullet.disconnect(client)


@pytest.mark.parametrize("content, message", [
    ("{not json", "not a readable DeepMimic motion"),
    (json.dumps({"Loop": "wrap"}), "Frames"),
    (json.dumps({"Frames": []}), "Frames"),
    (json.dumps({"Frames": [identity_frame()[:-1]]}), "frame 0 has 43 values, expected 44"),
    (json.dumps({"Frames": [identity_frame(), identity_frame()[:30]]}), "frame 1 has 30 values"),
    (json.dumps({"Frames": [identity_frame(0.0), identity_frame(0.0)]}), "frame 0 has non-positive duration"),
    (json.dumps({"Frames": [identity_frame(0.1), identity_frame(-0.1), identity_frame(0.0)]}),
     "frame 1 has non-positive duration"),
    (json.dumps({"Frames": [identity_frame(root=(0.0, float("nan"), 0.0))] * 2}), "NaN"),
    (json.dumps({"Frames": [identity_frame(root_quat=(0.0, 0.0, 0.0, 0.0))] * 2}), "zero quaternion"),
    (json.dumps({"Frames": [identity_frame()[:-1] + ["x"]] * 2}), "numbers"),
])
def test_bad_files(tmp_path, content, message):
    path = tmp_path / "bad_clip.txt"
    path.write_text(content)
    for reader in (dm.read_deepmimic, dm.deepmimic_to_t2m):
        with pytest.raises(T2LMError, match=message) as error:
            reader(path)
        assert str(path) in str(error.value)


def test_bad_names_and_arguments(tmp_path):
    with pytest.raises(T2LMError, match="unknown DeepMimic clip 'moonwalk'; known clips: .*walk"):
        dm.read_deepmimic("moonwalk")
    with pytest.raises(T2LMError, match="no such DeepMimic motion file"):
        dm.read_deepmimic(tmp_path / "absent.txt")
    with pytest.raises(T2LMError, match="fps must be positive"):
        dm.deepmimic_to_t2m("walk", fps=0)
    with pytest.raises(T2LMError, match="not a Mocap"):
        dm.deepmimic_to_t2m(dm.read_deepmimic("walk"))
