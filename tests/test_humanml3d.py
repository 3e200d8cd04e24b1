"""Tests of t2lm_jax.data.humanml3d against a folder written here in the raw HumanML3D layout."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from t2lm_jax.data import humanml3d as hml
from t2lm_jax.data.captions import MIRROR_WORD_PAIRS
from t2lm_jax.errors import T2LMError
from t2lm_jax.files import MANIFEST
from t2lm_jax.motion.representation import FeatureLayout
from t2lm_jax.motion.skeleton import KIT_SKELETON, T2M_SKELETON

KICK = ("a man kicks something with his left leg.#a/DET man/NOUN kick/VERB something/PRON with/ADP "
        "his/DET left/ADJ leg/NOUN#0.0#0.0")
KICK_TOKENS = ("a/DET", "man/NOUN", "kick/VERB", "something/PRON", "with/ADP", "his/DET", "left/ADJ", "leg/NOUN")

# Raw text files, exactly as HumanML3D stores them.
TEXTS = {
    # 120 frames: two whole-clip captions + a NaN one (= whole clip), one usable crop, one too-short crop.
    "000001": [
        KICK,
        "a person kicks with the left foot#a/DET person/NOUN kick/VERB with/ADP the/DET left/ADJ foot/NOUN#0.0#0.0",
        "someone kicks#someone/PRON kick/VERB#nan#nan",
        "the man then walks forward.#the/DET man/NOUN then/ADV walk/VERB forward/ADV#1.5#4.0",
        "he lifts his leg#he/PRON lift/VERB his/DET leg/NOUN#1.0#2.5",
    ],
    # 30 frames: shorter than 40, filtered.
    "000002": ["a person jumps#a/DET person/NOUN jump/VERB#0.0#0.0"],
    # 199 frames: used, cropped to 196 at fetch.
    "000003": ["a person walks in a circle#a/DET person/NOUN walk/VERB in/ADP a/DET circle/NOUN#0.0#0.0"],
    # 200 frames: too long (max_motion_len is exclusive), filtered.
    "000004": ["a person runs#a/DET person/NOUN run/VERB#0.0#0.0"],
    # 100 frames: crops only (no whole-clip entry); the second runs past the end and is clipped to it.
    "000005": [
        "a person waves#a/DET person/NOUN wave/VERB#0.0#2.5",
        "a person bows#a/DET person/NOUN bow/VERB#3.0#9.0",
    ],
}
LENGTHS = {"000001": 120, "000002": 30, "000003": 199, "000004": 200, "000005": 100}
D22 = 263


def _raw_motion(motion_id: str, length: int, dim: int = D22, joints_num: int = 22):
    rng = np.random.default_rng(int(motion_id[-3:]) + 7 * dim)
    features = rng.normal(size=(length, dim)).astype(np.float32) * np.linspace(0.5, 2.0, dim, dtype=np.float32)
    joints = rng.normal(size=(length, joints_num, 3)).astype(np.float32)
    return features, joints


def make_raw_folder(root: Path, texts=TEXTS, lengths=LENGTHS, dim=D22, joints_num=22) -> dict:
    """Writes the fixture folder file by file (np.save and raw text) and returns the stored features."""
    (root / "new_joint_vecs").mkdir(parents=True)
    (root / "new_joints").mkdir()
    (root / "texts").mkdir()
    stored = {}
    for motion_id, length in lengths.items():
        features, joints = _raw_motion(motion_id, length, dim, joints_num)
        np.save(root / "new_joint_vecs" / f"{motion_id}.npy", features)
        np.save(root / "new_joints" / f"{motion_id}.npy", joints)
        (root / "texts" / f"{motion_id}.txt").write_text("\n".join(texts[motion_id]) + "\n")
        stored[motion_id] = features
    (root / "train.txt").write_text("\n".join(lengths) + "\n")
    (root / "test.txt").write_text("000003\n000001\n")
    all_frames = np.concatenate(list(stored.values()))
    mean = all_frames.mean(axis=0).astype(np.float32)
    std = (all_frames.std(axis=0) + 0.1).astype(np.float32)
    np.save(root / "Mean.npy", mean)
    np.save(root / "Std.npy", std)
    return stored


@pytest.fixture()
def folder(tmp_path):
    root = tmp_path / "HumanML3D"
    stored = make_raw_folder(root)
    return root, stored


# ---------------------------------------------------------------------------------------------------
# Captions
# ---------------------------------------------------------------------------------------------------


def test_parse_text_line_reference_example():
    caption = hml.parse_text_line(KICK, "texts/x.txt", 1)
    assert caption.caption == "a man kicks something with his left leg."
    assert caption.tokens == KICK_TOKENS
    assert caption.words == ["a", "man", "kick", "something", "with", "his", "left", "leg"]
    assert caption.pos_tags == ["DET", "NOUN", "VERB", "PRON", "ADP", "DET", "ADJ", "NOUN"]
    assert caption.is_whole_clip and caption.frame_range() is None
    assert caption.to_line() == KICK
    cropped = hml.parse_text_line("x#a/DET#1.5#4.0\n", "f", 2)
    assert (cropped.start_s, cropped.end_s) == (1.5, 4.0)
    assert cropped.frame_range() == (30, 80)
    nan = hml.parse_text_line("x#a/DET#nan#nan", "f", 3)
    assert nan.is_whole_clip
    assert hml.split_token("and/or/CCONJ") == ("and/or", "CCONJ")


@pytest.mark.parametrize(
    "line",
    [
        "a man walks#a/DET man/NOUN walk/VERB#0.0",  # missing field
        "a man walks#a/DET man/NOUN#0.0#0.0#extra",  # extra field
        "a man walks#a/DET man/NOUN walk/VERB#zero#0.0",  # non-numeric start
        "a man walks#a/DET man/NOUN walk/VERB#0.0#end",  # non-numeric end
        "a man walks#a/DET man walk/VERB#0.0#0.0",  # token without '/'
        "#a/DET#0.0#0.0",  # empty caption
        "a man walks#a/DET#-1.0#2.0",  # negative time
    ],
)
def test_bad_text_lines_name_file_and_line(tmp_path, line):
    path = tmp_path / "texts" / "000009.txt"
    path.parent.mkdir()
    path.write_text(KICK + "\n" + line + "\n")
    with pytest.raises(T2LMError, match=r"000009\.txt:2"):
        hml.read_texts(path)


def test_texts_round_trip(tmp_path):
    captions = [hml.parse_text_line(line, "f", i) for i, line in enumerate(TEXTS["000001"], 1)]
    path = tmp_path / "texts" / "a.txt"
    hml.write_texts(path, captions)
    assert hml.read_texts(path) == captions
    lines = path.read_text().splitlines()
    assert lines[0] == KICK
    assert lines[3].endswith("#1.5#4.0")
    with pytest.raises(T2LMError, match="b.txt"):
        hml.write_texts(tmp_path / "b.txt", [hml.Caption("a # b", ("a/DET",))])
    with pytest.raises(T2LMError, match="b.txt"):
        hml.write_texts(tmp_path / "b.txt", [hml.Caption("a man", ("a", "man/NOUN"))])
    assert not (tmp_path / "b.txt").exists()


def test_mirrored_captions_swap_every_side_word():
    kick = hml.parse_text_line(KICK)
    mirrored = kick.mirrored()
    assert mirrored.caption == "a man kicks something with his right leg."
    assert mirrored.tokens == tuple(t.replace("left/", "right/") for t in KICK_TOKENS)
    assert mirrored.mirrored() == kick
    crop = hml.Caption("Left, RIGHT and right-handed, then leftwards", ("left/ADV", "right/ADV", "and/CCONJ",
                       "righthanded/ADJ", "then/ADV", "leftwards/ADV"), 1.5, 4.0)
    assert crop.mirrored() == hml.Caption("Right, LEFT and left-handed, then rightwards", (
        "right/ADV", "left/ADV", "and/CCONJ", "lefthanded/ADJ", "then/ADV", "rightwards/ADV"), 1.5, 4.0)
    turn = hml.Caption("someone turns clockwise, then Counterclockwise, moving rightward",
                       ("someone/PRON", "turn/VERB", "clockwise/ADV", "then/ADV", "Counterclockwise/ADV", "move/VERB",
                        "rightward/ADV"))
    assert turn.mirrored().caption == "someone turns counterclockwise, then Clockwise, moving leftward"
    assert turn.mirrored().tokens[2] == "counterclockwise/ADV" and turn.mirrored().tokens[4] == "Clockwise/ADV"
    assert turn.mirrored().mirrored() == turn
    # Other spellings of counterclockwise mirror to "clockwise" (whole words: no "counter-counterclockwise").
    other = hml.Caption("spins counter-clockwise, anticlockwise or counter clockwise",
                        ("spin/VERB", "counterclockwise/ADV", "anticlockwise/ADV", "or/CCONJ", "counter/ADV",
                         "clockwise/ADV"))
    assert other.mirrored() == hml.Caption("spins clockwise, clockwise or clockwise",
                                           ("spin/VERB", "clockwise/ADV", "clockwise/ADV", "or/CCONJ", "clockwise/ADV"))
    # Words that merely contain a side word are left alone; so are captions without one.
    plain = hml.Caption("a person writes brightly and cleftly", ("a/DET", "person/NOUN", "write/VERB", "brightly/ADV"))
    assert plain.mirrored() == plain
    pairs = dict(MIRROR_WORD_PAIRS)
    assert pairs["left"] == "right" and pairs["clockwise"] == "counterclockwise" and pairs["leftward"] == "rightward"


def test_read_texts_missing_file(tmp_path):
    with pytest.raises(T2LMError, match="nothere.txt"):
        hml.read_texts(tmp_path / "nothere.txt")


# ---------------------------------------------------------------------------------------------------
# Splits and motions
# ---------------------------------------------------------------------------------------------------


def test_splits(folder, tmp_path):
    root, _ = folder
    assert hml.read_split(root, "train") == list(LENGTHS)
    assert hml.read_split(root, "test") == ["000003", "000001"]
    hml.write_split(root, "my_split", ["000005", "000001"])
    assert hml.read_split(root, "my_split") == ["000005", "000001"]
    with pytest.raises(T2LMError, match="val.txt"):
        hml.read_split(root, "val")
    (root / "dup.txt").write_text("000001\n000001\n")
    with pytest.raises(T2LMError, match=r"dup\.txt:2"):
        hml.read_split(root, "dup")
    with pytest.raises(T2LMError):
        hml.write_split(root, "../escape", ["000001"])


def test_read_write_motion(folder, tmp_path):
    root, stored = folder
    np.testing.assert_array_equal(hml.read_motion(root, "000001"), stored["000001"])
    assert hml.read_joints(root, "000001").shape == (120, 22, 3)
    features, joints = _raw_motion("000777", 50)
    out = tmp_path / "out"
    hml.write_motion(out, "000777", features, joints)
    np.testing.assert_array_equal(hml.read_motion(out, "000777"), features)
    np.testing.assert_array_equal(hml.read_joints(out, "000777"), joints)
    assert not (out / "texts").exists()
    with pytest.raises(T2LMError, match="000778.npy"):
        hml.write_motion(out, "000778", features[:, :-1])
    with pytest.raises(T2LMError, match="000778.npy"):
        hml.write_motion(out, "000778", features, joints[:-1])
    bad = features.copy()
    bad[3, 5] = np.inf
    with pytest.raises(T2LMError, match="000778.npy"):
        hml.write_motion(out, "000778", bad)
    assert sorted(os.listdir(out / "new_joint_vecs")) == ["000777.npy"]


def test_feature_dim_matches_skeletons():
    assert FeatureLayout(22).dim == T2M_SKELETON.feature_dim == 263
    assert FeatureLayout(21).dim == KIT_SKELETON.feature_dim == 251


# ---------------------------------------------------------------------------------------------------
# The dataset
# ---------------------------------------------------------------------------------------------------


def test_entries_follow_reference_rules(folder):
    root, stored = folder
    data = hml.HumanML3DDataset(root, "train")
    got = [(e.motion_id, e.start, e.end, [c.caption for c in e.captions]) for e in data.entries]
    assert got == [
        ("000001", 0, 120, ["a man kicks something with his left leg.", "a person kicks with the left foot",
                            "someone kicks"]),
        ("000001", 30, 80, ["the man then walks forward."]),
        ("000003", 0, 199, ["a person walks in a circle"]),
        ("000005", 0, 50, ["a person waves"]),
        ("000005", 60, 100, ["a person bows"]),
    ]
    assert data.entries[0].captions[0].tokens == KICK_TOKENS
    assert set(data.motions) == {"000001", "000003", "000005"}
    for index, entry in enumerate(data.entries):
        view = data.entry_motion(index)
        np.testing.assert_array_equal(view, stored[entry.motion_id][entry.start:entry.end])
        assert np.shares_memory(view, data.motions[entry.motion_id])
    assert len(data) == 5
    assert data.summary() == {
        "root": str(root), "split": "train", "joints_num": 22, "feature_dim": 263,
        "motions": 3, "entries": 5, "captions": 7, "frames": 120 + 199 + 100,
        "hours": (120 + 199 + 100) / 20 / 3600, "entry_frames": 120 + 50 + 199 + 50 + 40,
        "skipped_motions": 2, "skipped_crops": 1,
    }


def test_each_motion_file_loaded_once(folder, monkeypatch):
    root, _ = folder
    loads = []
    real_load = np.load

    def counting_load(path, *args, **kwargs):
        loads.append(Path(path).name)
        return real_load(path, *args, **kwargs)

    monkeypatch.setattr(hml.np, "load", counting_load)
    data = hml.HumanML3DDataset(root, "train", progress=True)
    assert sorted(loads) == sorted(["Mean.npy", "Std.npy"] + [f"{i}.npy" for i in LENGTHS])
    assert len(data.entries) == 5


def test_get_crops_normalises_and_is_deterministic(folder):
    root, stored = folder
    data = hml.HumanML3DDataset(root, "train")
    mean = np.load(root / "Mean.npy")
    std = np.load(root / "Std.npy")
    starts = set()
    for seed in range(12):
        record = data.get(2, np.random.default_rng(seed))  # 199 frames -> 196
        assert record.length == 196 and record.motion.shape == (196, 263)
        assert record.motion.dtype == np.float32
        assert 0 <= record.start_frame <= 3
        starts.add(record.start_frame)
        raw = stored["000003"][record.start_frame:record.start_frame + 196]
        np.testing.assert_allclose(record.motion, (raw - mean) / std, rtol=1e-6, atol=1e-6)
        assert record.caption == "a person walks in a circle"
    assert len(starts) > 1
    # A 50-frame crop comes back as 48 frames (multiple of unit_length) inside frames [30, 80).
    record = data.get(1, np.random.default_rng(0))
    assert record.length == 48 and 30 <= record.start_frame <= 32
    raw = stored["000001"][record.start_frame:record.start_frame + 48]
    np.testing.assert_allclose(record.motion, (raw - mean) / std, rtol=1e-6, atol=1e-6)
    # Same seed, same record; captions drawn among the entry's captions.
    a = data.get(0, np.random.default_rng(123))
    b = data.get(0, np.random.default_rng(123))
    assert a.caption == b.caption and a.start_frame == b.start_frame
    np.testing.assert_array_equal(a.motion, b.motion)
    seen = {data.get(0, np.random.default_rng(s)).caption for s in range(40)}
    assert seen == {c.caption for c in data.entries[0].captions}


def test_parameters_and_unnormalised(folder):
    root, stored = folder
    data = hml.HumanML3DDataset(root, "train", normalize=False, max_motion_length=64, unit_length=1,
                                min_motion_len=10, max_motion_len=300)
    ids = [e.motion_id for e in data.entries]
    assert "000002" in ids and "000004" in ids  # now within [10, 300)
    record = data.get(ids.index("000004"), np.random.default_rng(5))
    assert record.length == 64
    np.testing.assert_array_equal(record.motion, stored["000004"][record.start_frame:record.start_frame + 64])


def test_evaluator_normalisation(folder):
    root, stored = folder
    data = hml.HumanML3DDataset(root, "test", normalize="evaluator")
    std = np.load(root / "Std.npy")
    expected_std = std.copy()
    expected_std[[0, 1, 2, 3, 259, 260, 261, 262]] /= 5.0
    np.testing.assert_allclose(data.std, expected_std, rtol=1e-7)
    record = data.get(0, np.random.default_rng(1))
    raw = stored["000003"][record.start_frame:record.start_frame + record.length]
    np.testing.assert_allclose(record.motion, (raw - np.load(root / "Mean.npy")) / expected_std,
                               rtol=1e-5, atol=1e-5)


def test_iter_items_is_a_deterministic_full_pass(folder):
    root, _ = folder
    data = hml.HumanML3DDataset(root, "train")
    first = list(data.iter_items())
    second = list(data)
    assert len(first) == data.num_captions == 7
    assert [r.caption for r in first] == [r.caption for r in second]
    for a, b in zip(first, second):
        np.testing.assert_array_equal(a.motion, b.motion)
        assert a.length % 4 == 0 and a.length <= 196
    assert len(list(data.iter_items(all_captions=False))) == 5


def test_kit_folder(tmp_path):
    lengths = {"000001": 30, "000002": 20}
    texts = {"000001": [KICK, "x#a/DET#0.5#1.5"], "000002": [KICK]}
    root = tmp_path / "kit"
    make_raw_folder(root, texts, lengths, dim=251, joints_num=21)
    data = hml.HumanML3DDataset(root, "train", joints_num=21)  # min_motion_len 24 for KIT
    assert [(e.motion_id, e.start, e.end) for e in data.entries] == [("000001", 0, 30)]
    assert data.summary()["skipped_crops"] == 1 and data.summary()["skipped_motions"] == 1
    with pytest.raises(T2LMError, match=r"Mean\.npy.*263"):
        hml.HumanML3DDataset(root, "train", joints_num=22)
    with pytest.raises(T2LMError, match=r"000001\.npy.*width 251"):
        hml.HumanML3DDataset(root, "train", joints_num=22, normalize=False)


# ---------------------------------------------------------------------------------------------------
# Statistics
# ---------------------------------------------------------------------------------------------------


def _reference_mean_std(motions, bounds):
    data = np.concatenate(motions, axis=0).astype(np.float64)
    mean = data.mean(axis=0)
    std = data.std(axis=0)
    for lo, hi in zip(bounds[:-1], bounds[1:]):
        std[lo:hi] = std[lo:hi].mean()
    return mean, std


@pytest.mark.parametrize(
    "joints_num,bounds",
    [(22, [0, 1, 3, 4, 67, 193, 259, 263]), (21, [0, 1, 3, 4, 64, 184, 247, 251])],
)
def test_compute_mean_std_matches_restatement(joints_num, bounds):
    rng = np.random.default_rng(0)
    dim = bounds[-1]
    motions = [(rng.normal(size=(n, dim)) * rng.uniform(0.1, 3.0, dim) + 2).astype(np.float32)
               for n in (40, 77, 150)]
    mean, std = hml.compute_mean_std(motions, joints_num)
    ref_mean, ref_std = _reference_mean_std(motions, bounds)
    assert mean.dtype == np.float32 and std.shape == (dim,)
    np.testing.assert_allclose(mean, ref_mean, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(std, ref_std, rtol=1e-5)
    for lo, hi in zip(bounds[:-1], bounds[1:]):
        assert np.all(std[lo:hi] == std[lo])
    with pytest.raises(T2LMError):
        hml.compute_mean_std([motions[0][:, :-1]], joints_num)


@pytest.mark.parametrize(
    "joints_num,divided",
    [(22, [0, 1, 2, 3, 259, 260, 261, 262]), (21, [0, 1, 2, 3, 247, 248, 249, 250])],
)
def test_evaluator_std_slices(joints_num, divided):
    dim = FeatureLayout(joints_num).dim
    std = np.arange(1, dim + 1, dtype=np.float32)
    out = hml.evaluator_std(std, joints_num)
    expected = std.copy()
    expected[divided] = expected[divided] / 5.0
    np.testing.assert_array_equal(out, expected)
    np.testing.assert_array_equal(std, np.arange(1, dim + 1, dtype=np.float32))  # input untouched
    np.testing.assert_array_equal(hml.evaluator_std(std, joints_num, feat_bias=2.0)[divided], std[divided] / 2)


# ---------------------------------------------------------------------------------------------------
# Error cases of a folder
# ---------------------------------------------------------------------------------------------------


def test_wrong_width_motion(folder):
    root, _ = folder
    np.save(root / "new_joint_vecs" / "000003.npy", np.zeros((100, 262), np.float32))
    with pytest.raises(T2LMError, match=r"000003\.npy.*width 262"):
        hml.HumanML3DDataset(root, "train")
    with pytest.raises(T2LMError, match=r"000003\.npy"):
        hml.read_motion(root, "000003")


def test_not_2d_motion(folder):
    root, _ = folder
    np.save(root / "new_joint_vecs" / "000005.npy", np.zeros((100, 22, 3), np.float32))
    with pytest.raises(T2LMError, match=r"000005\.npy.*2-D"):
        hml.HumanML3DDataset(root, "train")


def test_nan_motion(folder):
    root, stored = folder
    bad = stored["000001"].copy()
    bad[10, 7] = np.nan
    np.save(root / "new_joint_vecs" / "000001.npy", bad)
    with pytest.raises(T2LMError, match=r"000001\.npy.*NaN"):
        hml.HumanML3DDataset(root, "train")


@pytest.mark.parametrize("missing", ["new_joint_vecs/000005.npy", "texts/000005.txt"])
def test_split_names_missing_file(folder, missing):
    root, _ = folder
    (root / missing).unlink()
    with pytest.raises(T2LMError, match=r"train\.txt.*000005") as info:
        hml.HumanML3DDataset(root, "train")
    assert missing.split("/")[-1] in str(info.value)


@pytest.mark.parametrize("name", ["Mean.npy", "Std.npy"])
def test_missing_or_wrong_stats(folder, name):
    root, _ = folder
    (root / name).unlink()
    with pytest.raises(T2LMError, match=name):
        hml.HumanML3DDataset(root, "train")
    hml.HumanML3DDataset(root, "train", normalize=False)  # not needed without normalisation
    np.save(root / name, np.ones(251, np.float32))
    with pytest.raises(T2LMError, match=f"{name}.*263"):
        hml.HumanML3DDataset(root, "train")


def test_bad_caption_in_folder(folder):
    root, _ = folder
    path = root / "texts" / "000003.txt"
    path.write_text(path.read_text() + "broken line#a/DET\n")
    with pytest.raises(T2LMError, match=r"000003\.txt:2"):
        hml.HumanML3DDataset(root, "test")


# ---------------------------------------------------------------------------------------------------
# Writing whole folders
# ---------------------------------------------------------------------------------------------------


def _folder_items():
    items = {}
    for motion_id in ("000001", "000003", "000005"):
        features, joints = _raw_motion(motion_id, LENGTHS[motion_id])
        items[motion_id] = (features, joints, TEXTS[motion_id])
    items["000005"] = (items["000005"][0], None,
                       [hml.parse_text_line(line, "f", 1) for line in TEXTS["000005"]])
    return items


def test_write_folder_round_trip(tmp_path, folder):
    raw_root, _ = folder
    items = _folder_items()
    root = hml.write_folder(tmp_path / "new", items, {"train": ["000001", "000003", "000005"],
                                                       "val": ["000005"]})
    assert sorted(os.listdir(root)) == [MANIFEST, "Mean.npy", "Std.npy", "new_joint_vecs", "new_joints", "texts",
                                        "train.txt", "val.txt"]
    assert sorted(os.listdir(root / "new_joints")) == ["000001.npy", "000003.npy"]
    assert (root / "texts" / "000001.txt").read_text() == "\n".join(TEXTS["000001"]).replace(
        "#nan#nan", "#0.0#0.0") + "\n"
    mean, std = hml.read_mean_std(root)
    ref_mean, ref_std = hml.compute_mean_std([v[0] for v in items.values()])
    np.testing.assert_array_equal(mean, ref_mean)
    np.testing.assert_array_equal(std, ref_std)
    new = hml.HumanML3DDataset(root, "train")
    old = hml.HumanML3DDataset(raw_root, "train")
    assert [(e.motion_id, e.start, e.end, e.captions) for e in new.entries] == [
        (e.motion_id, e.start, e.end, e.captions) for e in old.entries]
    np.testing.assert_array_equal(new.motions["000003"], items["000003"][0])
    assert hml.read_split(root, "val") == ["000005"]


def _assert_nothing_written(parent: Path, name: str):
    assert not (parent / name).exists()
    assert [p for p in os.listdir(parent) if name in p] == []


def test_write_folder_validates_before_writing(tmp_path):
    items = _folder_items()
    with pytest.raises(T2LMError, match=r"train\.txt.*000009"):
        hml.write_folder(tmp_path / "a", items, {"train": ["000001", "000009"]})
    _assert_nothing_written(tmp_path, "a")
    bad = dict(items)
    bad["000003"] = (items["000003"][0][:, :200], None, TEXTS["000003"])
    with pytest.raises(T2LMError, match=r"000003\.npy"):
        hml.write_folder(tmp_path / "a", bad, {"train": ["000001"]})
    _assert_nothing_written(tmp_path, "a")
    bad["000003"] = (items["000003"][0], None, ["no fields here"])
    with pytest.raises(T2LMError, match=r"000003\.txt:1"):
        hml.write_folder(tmp_path / "a", bad, {"train": ["000001"]})
    _assert_nothing_written(tmp_path, "a")
    with pytest.raises(T2LMError, match="Std.npy"):
        hml.write_folder(tmp_path / "a", items, {"train": ["000001"]},
                         mean_std=(np.zeros(263, np.float32), np.ones(251, np.float32)))
    _assert_nothing_written(tmp_path, "a")


def test_write_folder_overwrite(tmp_path):
    items = _folder_items()
    root = tmp_path / "b"
    hml.write_folder(root, items, {"train": ["000001"]})
    with pytest.raises(T2LMError, match="not empty"):
        hml.write_folder(root, items, {"train": ["000003"]})
    assert hml.read_split(root, "train") == ["000001"]
    hml.write_folder(root, {"000003": items["000003"]}, {"test": ["000003"]}, overwrite=True)
    assert sorted(os.listdir(root / "new_joint_vecs")) == ["000003.npy"]
    assert not (root / "train.txt").exists()
    assert sorted(os.listdir(tmp_path)) == ["b"]
