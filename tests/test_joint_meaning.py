"""Joint mapping by meaning (t2lm_jax.motion.joint_meaning): BVH skeletons of seven conventions, written by the
test in their own names, units, channel orders and up axes, import onto T2M joints that sit where the source
joints they map to are (checked against an independent forward kinematics), with constant bone lengths and a
human height; the CMU / Mixamo / T2M tables are reproduced; `t2lm info --bvh` prints the mapping."""

from __future__ import annotations

import numpy as np
import pytest

from t2lm_jax import cli
from t2lm_jax.motion.bvh import read_bvh, write_bvh
from t2lm_jax.motion.joint_meaning import map_by_meaning, mapping_report
from t2lm_jax.motion.retarget import map_joints_to_t2m, retarget_to_t2m, up_axis_rotation
from t2lm_jax.motion.skeleton import T2M_JOINT_NAMES, T2M_SKELETON
from test_retarget import CMU_SPEC, CMU_UNIT, motion, mixamo_spec, reference_fk, tree

T2M = {name: i for i, name in enumerate(T2M_JOINT_NAMES)}


def body(names: dict, scale: float = 1.0, collar: bool = True, toe: bool = True, spine: int = 2,
         neck_on_chest: bool = False) -> list:
    """A standing T-pose skeleton spec in metres × `scale`, y up, facing +z, named by `names` (a dict from
    our slot names to the convention's; sides by format strings with {s} = side word, {x} = +-1)."""
    spec = [(names["pelvis"], None, [0, 0, 0])]
    parent = names["pelvis"]
    for k in range(spine):
        spec.append((names["spine"][k], parent, [0, 0.12, 0.005]))
        parent = names["spine"][k]
    chest = names["chest"]
    spec.append((chest, parent, [0, 0.13, 0]))
    spec.append((names["neck"], chest, [0, 0.14, 0.01]))
    spec.append((names["head"], names["neck"], [0, 0.12, 0.02]))
    spec.append((names["head"] + "_end", names["head"], [0, 0.18, 0]))
    for side in ("left", "right"):
        x = 1.0 if side == "left" else -1.0
        fill = {"s": names["sides"][side]}
        arm_parent = chest
        if collar:
            spec.append((names["collar"].format(**fill), chest, [x * 0.06, 0.09, 0]))
            arm_parent = names["collar"].format(**fill)
        spec += [(names["upper_arm"].format(**fill), arm_parent, [x * 0.13, 0, 0]),
                 (names["forearm"].format(**fill), names["upper_arm"].format(**fill), [x * 0.27, 0, 0]),
                 (names["hand"].format(**fill), names["forearm"].format(**fill), [x * 0.26, 0, 0]),
                 (names["hand"].format(**fill) + "_end", names["hand"].format(**fill), [x * 0.08, 0, 0])]
        spec += [(names["thigh"].format(**fill), names["pelvis"], [x * 0.09, -0.07, 0]),
                 (names["shin"].format(**fill), names["thigh"].format(**fill), [0, -0.43, 0]),
                 (names["foot"].format(**fill), names["shin"].format(**fill), [0, -0.42, 0])]
        if toe:
            spec += [(names["toe"].format(**fill), names["foot"].format(**fill), [0, -0.05, 0.13]),
                     (names["toe"].format(**fill) + "_end", names["toe"].format(**fill), [0, 0, 0.05])]
        else:
            spec.append((names["foot"].format(**fill) + "_end", names["foot"].format(**fill), [0, -0.05, 0.15]))
    return [(n, p, list(np.asarray(o) * scale)) for n, p, o in spec]


CONVENTIONS = {
    # The Biovision-style file: Hips, Chest, Chest2, Neck, Head, LeftCollar, LeftShoulder (the upper
    # arm), LeftElbow, LeftWrist, LeftHip, LeftKnee, LeftAnkle; centimetres, no toes.
    "biovision": (dict(pelvis="Hips", spine=["Chest"], chest="Chest2", neck="Neck", head="Head",
                       sides={"left": "Left", "right": "Right"}, collar="{s}Collar", upper_arm="{s}Shoulder",
                       forearm="{s}Elbow", hand="{s}Wrist", thigh="{s}Hip", shin="{s}Knee", foot="{s}Ankle",
                       toe=""), dict(scale=100.0, toe=False, spine=1), "cm", "ZXY"),
    "unreal": (dict(pelvis="pelvis", spine=["spine_01", "spine_02"], chest="spine_03", neck="neck_01",
                    head="head", sides={"left": "l", "right": "r"}, collar="clavicle_{s}",
                    upper_arm="upperarm_{s}", forearm="lowerarm_{s}", hand="hand_{s}", thigh="thigh_{s}",
                    shin="calf_{s}", foot="foot_{s}", toe="ball_{s}"), dict(scale=100.0), "cm", "XYZ"),
    "blender": (dict(pelvis="hips", spine=["spine", "spine.001"], chest="chest", neck="neck", head="head",
                     sides={"left": "L", "right": "R"}, collar="shoulder.{s}", upper_arm="upper_arm.{s}",
                     forearm="forearm.{s}", hand="hand.{s}", thigh="thigh.{s}", shin="shin.{s}", foot="foot.{s}",
                     toe="toe.{s}"), dict(), "m", "XZY"),
    "daz": (dict(pelvis="hip", spine=["abdomen"], chest="chest", neck="neck", head="head",
                 sides={"left": "l", "right": "r"}, collar="{s}Collar", upper_arm="{s}Shldr", forearm="{s}ForeArm",
                 hand="{s}Hand", thigh="{s}Thigh", shin="{s}Shin", foot="{s}Foot", toe="{s}Toe"),
            dict(scale=100.0, spine=1), "cm", "ZYX"),
    "rokoko": (dict(pelvis="Hips", spine=["Spine1", "Spine2", "Spine3"], chest="Spine4", neck="Neck", head="Head",
                    sides={"left": "Left", "right": "Right"}, collar="{s}Shoulder", upper_arm="{s}Arm",
                    forearm="{s}ForeArm", hand="{s}Hand", thigh="{s}Thigh", shin="{s}Shin", foot="{s}Foot",
                    toe="{s}Toe"), dict(spine=3), "m", "ZXY"),
    "motive": (dict(pelvis="Skeleton_Hip", spine=["Skeleton_Ab"], chest="Skeleton_Chest", neck="Skeleton_Neck",
                    head="Skeleton_Head", sides={"left": "L", "right": "R"}, collar="Skeleton_{s}Shoulder",
                    upper_arm="Skeleton_{s}UArm", forearm="Skeleton_{s}FArm", hand="Skeleton_{s}Hand",
                    thigh="Skeleton_{s}Thigh", shin="Skeleton_{s}Shin", foot="Skeleton_{s}Foot",
                    toe="Skeleton_{s}Toe"), dict(spine=1, scale=1 / 0.0254), "inch", "YXZ"),
    "xsens": (dict(pelvis="Pelvis", spine=["L5", "L3", "T12"], chest="T8", neck="Neck", head="Head",
                   sides={"left": "Left", "right": "Right"}, collar="{s}Shoulder", upper_arm="{s}UpperArm",
                   forearm="{s}ForeArm", hand="{s}Hand", thigh="{s}UpperLeg", shin="{s}LowerLeg",
                   foot="{s}Foot", toe="{s}Toe"), dict(spine=3, scale=100.0), "cm", "ZXY"),
}
# What each T2M joint must come from (None: interpolated), per convention, by our slot names.
EXPECTED_SLOTS = {
    "pelvis": "pelvis", "spine1": ("spine", 0), "spine3": "chest", "neck": "neck", "head": "head",
    "left_collar": "collar", "left_shoulder": "upper_arm", "left_elbow": "forearm", "left_wrist": "hand",
    "left_hip": "thigh", "left_knee": "shin", "left_ankle": "foot", "left_foot": "toe",
}


def write_convention(tmp_path, convention: str, z_up: bool, frames: int = 12, header_frames=None):
    names_spec, options, unit, order = CONVENTIONS[convention]
    names, parents, offsets = tree(body(names_spec, **options))
    rotations, root = motion(frames, len(names), seed=len(convention))
    root = root * options.get("scale", 1.0)
    if z_up:  # the same body lying in a Z-up world: y -> z
        swap = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])
        offsets, root = offsets @ swap.T, root @ swap.T
    path = tmp_path / f"{convention}{'_zup' if z_up else ''}.bvh"
    end_sites = [name.endswith("_end") for name in names]
    write_bvh(str(path), names, parents, offsets, rotations, root, fps=30, channel_order=order,
              end_sites=end_sites)
    if header_frames is not None:
        text = path.read_text().replace(f"Frames: {frames}", f"Frames: {header_frames}")
        path.write_text(text)
    expected = reference_fk(parents, offsets, rotations, root, order=order)
    return path, names, parents, expected, unit


def slot_name(names_spec, slot, side="left"):
    if isinstance(slot, tuple):
        return names_spec[slot[0]][slot[1]]
    value = names_spec[slot]
    return value.format(s=names_spec["sides"][side]) if "{s}" in value else value


@pytest.mark.parametrize("z_up", [False, True], ids=["y_up", "z_up"])
@pytest.mark.parametrize("convention", sorted(CONVENTIONS))
def test_a_convention_imports_onto_the_joints_it_names(tmp_path, convention, z_up):
    path, names, parents, expected, unit = write_convention(tmp_path, convention, z_up)
    names_spec, options, _, _ = CONVENTIONS[convention]
    mocap = read_bvh(str(path))
    assert mocap.unit == unit
    chosen, found = map_joints_to_t2m(mocap.names, parents=mocap.parents, joints=mocap.joints)
    assert chosen == "meaning"
    for t2m, slot in EXPECTED_SLOTS.items():
        for side in ("left", "right"):
            t2m_name = t2m.replace("left", side)
            if (slot == "toe" and not options.get("toe", True)):
                assert found[t2m_name] is None, t2m_name
                continue
            want = slot_name(names_spec, slot, side)
            assert found[t2m_name] is not None and mocap.names[found[t2m_name]] == want, (t2m_name, want)
    joints = retarget_to_t2m(mocap, fps=None)
    scale = {"m": 1.0, "cm": 0.01, "inch": 0.0254}[unit]
    rotation = up_axis_rotation("z" if z_up else "y")
    source = expected * scale @ rotation.T  # independent FK, in metres, Y up
    for t2m, index in found.items():
        if index is not None:  # T2M joints within 1 cm of the source joints they map to
            error = np.abs(joints[:, T2M[t2m]] - source[:, names.index(mocap.names[index])]).max()
            assert error < 0.01, (t2m, error)
    # Rigid: a T2M bone that is one source bone keeps its length (one that spans several source joints, as
    # spine2 -> spine3 over a four-joint spine, bends with them).
    for joint, parent in enumerate(T2M_SKELETON.parents):
        a, b = found[T2M_JOINT_NAMES[joint]], found[T2M_JOINT_NAMES[parent]] if parent >= 0 else None
        if a is not None and b is not None and mocap.parents[a] == b:
            bone = np.linalg.norm(joints[:, joint] - joints[:, parent], axis=-1)
            assert np.ptp(bone) < 1e-4, T2M_JOINT_NAMES[joint]
    height = joints[:, T2M["head"], 1] - joints[:, [T2M["left_ankle"], T2M["right_ankle"]], 1].mean(-1)
    assert 1.3 < height[0] < 1.9 and np.all(height > 0.9), height  # frame 0 stands in the rest pose


def test_the_tables_are_reproduced_by_meaning(tmp_path):
    for spec, table, unit in ((CMU_SPEC, "cmu", CMU_UNIT), (mixamo_spec(), "mixamo", 1.0)):
        names, parents, offsets = tree(spec)
        rotations, root = motion(6, len(names), seed=3)
        path = str(tmp_path / f"{table}.bvh")
        write_bvh(path, names, parents, offsets, rotations, root / unit if table == "cmu" else root, fps=30)
        mocap = read_bvh(path)
        _, by_table = map_joints_to_t2m(mocap.names, table)
        by_meaning = map_by_meaning(mocap.names, mocap.parents, mocap.joints)
        assert by_meaning == by_table, [(k, by_table[k], by_meaning[k]) for k in by_table
                                        if by_table[k] != by_meaning[k]]
    t2m_named = [(name, T2M_JOINT_NAMES[p] if p >= 0 else None, offset) for name, p, offset in zip(
        T2M_JOINT_NAMES, T2M_SKELETON.parents, T2M_SKELETON.target_offsets())]
    names, parents, offsets = tree(t2m_named)
    joints = reference_fk(parents, offsets, np.zeros((2, 22, 3)), np.zeros((2, 3)))
    assert map_by_meaning(names, parents, joints) == {name: i for i, name in enumerate(T2M_JOINT_NAMES)}


def test_a_biovision_file_with_one_frame_line_too_many_imports_and_the_info_command_reports_it(tmp_path, capsys):
    path, *_ = write_convention(tmp_path, "biovision", z_up=False, header_frames=11)
    with pytest.warns(UserWarning, match="Frames: 11 but 12 frame lines"):
        mocap = read_bvh(str(path))
    assert len(mocap.joints) == 12
    assert cli.main(["t2lm", "info", f"--bvh={path}"]) == 0
    printed = capsys.readouterr().out
    assert "mapped by meaning" in printed
    for line in ("left_shoulder <- LeftShoulder", "left_collar <- LeftCollar", "left_elbow <- LeftElbow",
                 "left_hip <- LeftHip", "spine3 <- Chest2", "spine2 <- interpolated", "left_foot <- interpolated"):
        assert line in " ".join(printed.split()), line
    report = dict(mapping_report(mocap.names, map_by_meaning(mocap.names, mocap.parents, mocap.joints)))
    assert report["left_wrist"] == "LeftWrist" and report["neck"] == "Neck"


def test_prepare_builds_a_folder_that_trains_from_bvh_files_of_any_convention(tmp_path, capsys):
    from t2lm_jax.configs import vqvae as vqvae_configs
    from t2lm_jax.data.humanml3d import HumanML3DDataset
    from t2lm_jax.train.vqvae import train_and_evaluate

    captures = tmp_path / "captures"
    captures.mkdir()
    for convention in ("biovision", "unreal", "daz", "xsens"):
        path, *_ = write_convention(captures, convention, z_up=convention == "unreal", frames=120)
    (captures / "broken.bvh").write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0\n")
    path, *_ = write_convention(tmp_path, "blender", z_up=False, frames=120)
    path.rename(captures / "uncaptioned.bvh")
    lines = ["# our captures", "biovision#a person walks forward.", "biovision#someone takes a few steps.",
             "unreal_zup#a person waves with the right hand.", "daz#a person does a squat.", "xsens#a person jumps.",
             "broken#a person falls."]
    (tmp_path / "captions.txt").write_text("\n".join(lines) + "\n")
    out = tmp_path / "hml"
    assert cli.main(["t2lm", "prepare", "--source=bvh", f"--input={captures}", f"--captions={tmp_path / 'captions.txt'}",
                     f"--out={out}"]) == 0
    printed = capsys.readouterr().out
    assert "not written: broken.bvh:" in printed and "not written: uncaptioned.bvh: no caption" in printed
    dataset = HumanML3DDataset(out, split="train", normalize=True)
    assert sorted(dataset.motions) == sorted(["biovision", "daz", "unreal_zup", "xsens", "M_biovision", "M_daz",
                                              "M_unreal_zup", "M_xsens"])
    # 120 frames at 30 fps are 80 at 20; HumanML3D features have one frame fewer than their joints.
    assert all(len(m) == 79 for m in dataset.motions.values()), [len(m) for m in dataset.motions.values()]
    captions = {entry.motion_id: [c.caption for c in entry.captions] for entry in dataset.entries}
    assert captions["biovision"] == ["a person walks forward.", "someone takes a few steps."]
    assert captions["M_unreal_zup"] == ["a person waves with the left hand."]  # mirrored with its motion
    tokens = {entry.motion_id: entry.captions[0].tokens for entry in dataset.entries}
    assert tokens["biovision"] == ("a/DET", "person/NOUN", "walk/VERB", "forward/ADV")
    config = vqvae_configs.get_config("tiny")
    config.data.root = str(out)
    config.data.update(batch_size=4, val_items=4)
    config.model.update(width=16, code_dim=16)
    config.quantizer.codebook_size = 16
    config.train.update(total_steps=3, log_every=1, eval_every=3, checkpoint_every=1000, progress=False)
    state = train_and_evaluate(config, tmp_path / "run")
    assert int(state.step) == 3
