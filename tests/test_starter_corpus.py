"""The starter corpus: caption lexicon and phrasing, and a small real build checked file by file.

Caption/motion agreement is measured on the stored joints with numpy (root path, wrist motion,
facing direction), from what the caption text says.
"""

import itertools
import json
import re

import numpy as np
import pytest

from t2lm_jax.data import humanml3d as hml
from t2lm_jax.corpus import build as sc
from t2lm_jax.corpus import captions as caps
from t2lm_jax.corpus import phrasing
from t2lm_jax.corpus.actions import registry
from t2lm_jax.corpus.body import ActionSample
from t2lm_jax.errors import T2LMError
from t2lm_jax.families import specs
from t2lm_jax.families.compositions import composition_name
from t2lm_jax.motion import canonical_joints, features_to_joints

PER_FAMILY, TRANSITIONS = 3, 6
L_HIP, R_HIP, L_FOOT_JOINTS, R_FOOT_JOINTS = 1, 2, (7, 10), (8, 11)
L_SHOULDER, R_SHOULDER, L_WRIST, R_WRIST = 16, 17, 20, 21

# Parameter values per family (FAMILIES.md), expanded to every combination.
GRID = {
    "walk": dict(direction=["forward", "backward"], speed=["slow", "normal", "fast"],
                 path=[("straight", None, 0), ("circle", "left", 300), ("circle", "right", 360),
                       ("turn", "left", 45), ("turn", "right", 90), ("turn", "left", 135), ("turn", "right", 180)],
                 steps=[1, 6, 30]),
    "walk_sideways": dict(side=["left", "right"], speed=["slow", "normal", "fast"], steps=[1, 4, 30]),
    "run": dict(speed=["jog", "run", "sprint"],
                path=[("straight", None, 0), ("turn", "left", 90), ("turn", "right", 180), ("turn", "left", 73)]),
    "jump": dict(kind=["in_place", "forward"], count=[1, 2, 3], height=["low", "high"], distance_m=[0.0]),
    "turn": dict(side=["left", "right"], angle_deg=[45, 90, 135, 180, 270, 360]),
    "side_step": dict(side=["left", "right"], steps=[1, 2, 3, 4]),
    "hop": dict(foot=["left", "right"], count=[2, 3, 6], direction=["in_place", "forward"]),
    "squat": dict(count=[1, 2, 3], depth=["shallow", "deep"], arms=["forward", "down"]),
    "sit": dict(kind=["sit_down", "stand_up", "sit_down_and_stand_up"]),
    "wave": dict(hand=["left", "right", "both"], count=[2, 3, 4, 5]),
    "raise_arms": dict(arms=["left", "right", "both"], direction=["up", "forward", "sideways"], count=[1, 2]),
    "clap": dict(count=[2, 5, 8], position=["front", "overhead"]),
    "punch": dict(hand=["left", "right", "alternate"], count=[1, 2, 6]),
    "kick": dict(leg=["left", "right"], count=[1, 2, 3], height=["low", "high"], direction=["forward", "side"]),
    "bow": dict(depth=["slight", "deep"], count=[1, 2]),
    "stretch": dict(kind=[("arms_up", None), ("side_bend", "left"), ("side_bend", "right"), ("toe_touch", None)]),
}

# The families of the module's corpus: a fixed list (those this file was written with), so that the corpus
# does not grow as families are added (each new family brings its own tests/test_family_<name>.py and is
# covered by tests/test_family_contract.py).
FAMILIES = tuple(GRID)


def grid_params(family):
    keys = list(GRID[family])
    for combo in itertools.product(*GRID[family].values()):
        params = {}
        for key, value in zip(keys, combo):
            if family in ("walk", "run") and key == "path":
                params["path"], params["turn_side"], params["turn_deg"] = value
            elif family == "stretch":
                params["kind"], params["side"] = value
            else:
                params[key] = value
        params["_extra"] = 1.5  # underscore keys are ignored
        yield params


COUNT_WORDS = {1: ("once", "a", "an", "one", "single"), 2: ("twice", "two", "2", "couple"), 3: ("three", "3", "few"),
               4: ("four", "4", "several"), 5: ("five", "5", "several"), 6: ("six", "6", "several"),
               7: ("seven", "7"), 8: ("eight", "8")}
# Words that name a side: a right turn is clockwise seen from above.
SIDE_WORDS = {"left": {"left", "leftward", "counterclockwise"}, "right": {"right", "rightward", "clockwise"}}


def expected_words(family, params):
    """Word groups each caption must contain one of (the parameters said in words)."""
    groups = []
    for key in ("side", "hand", "foot", "leg", "arms", "turn_side"):
        value = params.get(key)
        if value in ("left", "right"):
            groups.append(SIDE_WORDS[value])
        elif value == "both":
            groups.append({"both"})
    if family in ("jump", "hop", "squat", "clap", "punch", "kick", "wave", "bow"):
        groups.append(set(COUNT_WORDS[params["count"]]))
    if family == "raise_arms" and params["count"] == 2:
        groups.append({"twice", "two", "2", "couple"})
    if family == "side_step":
        groups.append(set(COUNT_WORDS[params["steps"]]))
    speed = {"slow": {"slowly", "slow", "leisurely", "strolls", "stroll", "ambles", "amble"},
             "fast": {"quickly", "fast", "briskly", "quick", "brisk", "strides", "stride", "hurries", "hurry"},
             "jog": {"jog", "jogs", "jogging", "slowly", "slow", "trots", "trot", "easy", "light", "lightly"},
             "sprint": {"sprints", "sprint", "sprinting", "dashes", "dash", "races", "race", "racing", "fast", "full",
                        "top"}}
    if family in ("walk", "walk_sideways", "run") and params["speed"] in speed:
        groups.append(speed[params["speed"]])
    if params.get("direction") == "backward":
        groups.append({"backward", "backwards", "backs", "back"})
    if family in ("jump", "hop"):
        forward = params.get("kind", params.get("direction")) == "forward"
        groups.append({"forward", "forwards", "ahead"} if forward else {"place", "spot", "up"})
    if family == "jump":
        groups.append({"high", "big"} if params["height"] == "high" else {"small", "low", "little", "lightly"})
    if family == "squat":
        groups.append({"deep", "deeply", "low", "all", "full"} if params["depth"] == "deep"
                      else {"shallow", "half", "slightly", "little", "halfway", "slight"})
    if family == "bow":
        groups.append({"deep", "deeply", "low"} if params["depth"] == "deep" else {"slight", "slightly", "small", "little"})
    if family == "punch" and params["hand"] == "alternate":
        groups.append({"alternating", "each"})
    if family == "kick":
        groups.append({"side", "sideways"} if params["direction"] == "side" else {"forward", "front"})
        groups.append({"high", "big"} if params["height"] == "high" else {"low", "small"})
    if family == "clap":
        groups.append({"overhead", "head"} if params["position"] == "overhead" else {"front", "chest"})
    if family == "raise_arms":
        groups.append({"up": {"up", "above", "overhead", "upward"}, "forward": {"forward", "front"},
                       "sideways": {"sideways", "side", "sides", "laterally"}}[params["direction"]])
    return groups


def caption_words(caption):
    return set(re.findall(r"[a-z0-9]+", caption.caption.lower()))


def lemmas(caption):
    return {token.rpartition("/")[0] for token in caption.tokens}


# ----------------------------------------------------------------------------------------------------
# Captions
# ----------------------------------------------------------------------------------------------------


def test_every_template_word_is_in_the_lexicon():
    for text in caps.template_texts():
        for word in phrasing.words_of(text):
            assert word in phrasing.lexicon(), (word, text)
    # Every template of every family in every form, for every parameter combination and many random
    # synonym picks (tests/test_captions.py renders random parameters too).
    for family in GRID:
        for params in grid_params(family):
            for seed in range(6):
                phrasings = registry()[family].phrasings(dict(params), np.random.default_rng(seed))
                assert len(phrasings.sentences) >= 7 and len(phrasings.phrases) >= 2, (family, params)
                rendered = [(template, form) for template in phrasings.sentences
                            for form in ("subject", "pronoun", "imperative")]
                rendered += [(template, "phrase") for template in phrasings.phrases]
                for template, form in rendered:
                    caption = phrasing.tag(phrasing.render(template, form, np.random.default_rng(seed)))
                    assert all(t.rpartition("/")[2] in phrasing.POS_TAGS for t in caption.tokens)
                    assert len(caption.tokens) == len(caption.caption.split())


def test_unknown_words_and_values_raise():
    with pytest.raises(phrasing.CaptionError, match="moonwalks"):
        phrasing.tag("a person moonwalks")
    with pytest.raises(phrasing.CaptionError, match="VERB"):
        phrasing.tag("a person turns left/VERB")
    with pytest.raises(phrasing.CaptionError, match="breakdance"):
        caps.captions_for(ActionSample("breakdance", {}, None), np.random.default_rng(0))
    with pytest.raises(phrasing.CaptionError, match="hand"):
        caps.captions_for(ActionSample("wave", {"hand": "middle", "count": 2}, None), np.random.default_rng(0))
    with pytest.raises(phrasing.CaptionError, match="count"):
        caps.captions_for(ActionSample("wave", {"hand": "left"}, None), np.random.default_rng(0))


def test_tagging_follows_humanml3d_token_style():
    caption = phrasing.tag("a person slowly walks backward, then turns to the left/NOUN by ninety degrees")
    assert caption.caption == "a person slowly walks backward, then turns to the left by ninety degrees."
    assert " ".join(caption.tokens) == ("a/DET person/NOUN slowly/ADV walk/VERB backward/ADV then/ADV turn/VERB "
                                        "to/ADP the/DET left/NOUN by/ADP ninety/NUM degree/NOUN")
    assert phrasing.number_words(135) == "one hundred and thirty five"
    assert phrasing.number_words(40) == "forty"


def test_six_phrasings_that_say_the_parameters():
    for family in GRID:
        for index, params in enumerate(grid_params(family)):
            rng = np.random.default_rng(index)
            captions = caps.captions_for(ActionSample(family, params, None), rng)
            assert len(captions) == caps.CAPTIONS_PER_MOTION == 6 and len({c.caption for c in captions}) == 6
            for caption in captions:
                assert lemmas(caption) & registry()[family].KEYWORDS, (family, caption.caption)
                words = caption_words(caption)
                for group in expected_words(family, params):
                    assert words & group, (family, params, caption.caption, group)
                if family in ("turn",) or params.get("path") == "turn":
                    assert parse_angle(caption.caption) == (params.get("angle_deg") or params["turn_deg"]) or \
                        params.get("turn_deg") == 73, caption.caption


def test_subjects_and_structures_vary():
    sample = ActionSample("walk", {"direction": "backward", "speed": "slow", "path": "straight", "turn_side": None,
                                   "turn_deg": 0, "steps": 6}, None)
    texts = [c.caption for seed in range(30) for c in caps.captions_for(sample, np.random.default_rng(seed))]
    subjects = {s for s in phrasing.SUBJECTS for t in texts if t.startswith(s + " ")}
    assert len(subjects) >= 5
    assert len(set(texts)) >= 15
    assert any(t.startswith("a person slowly walks backward") or "slowly walks backward" in t for t in texts)


def test_chain_captions_name_every_action_in_order():
    walk = ActionSample("walk", {"direction": "forward", "speed": "fast", "path": "straight", "turn_side": None,
                                 "turn_deg": 0, "steps": 8}, None)
    turn = ActionSample("turn", {"side": "left", "angle_deg": 180}, None)
    wave = ActionSample("wave", {"hand": "right", "count": 3}, None)
    for samples in ([walk, turn], [walk, turn, wave]):
        for seed in range(10):
            captions = caps.chain_caption(samples, np.random.default_rng(seed))
            assert len(captions) == caps.CAPTIONS_PER_MOTION and len({c.caption for c in captions}) == len(captions)
            for caption in captions:
                text, lemmas_in_order = caption.caption, [t.rpartition("/")[0] for t in caption.tokens]

                def first(family):
                    return min(i for i, lemma in enumerate(lemmas_in_order) if lemma in registry()[family].KEYWORDS)

                assert first("walk") < first("turn"), text
                assert SIDE_WORDS["left"] & caption_words(caption) and ("then" in text or "after that" in text)
                if len(samples) == 3:
                    assert first("turn") < first("wave") and SIDE_WORDS["right"] & caption_words(caption), text


# ----------------------------------------------------------------------------------------------------
# A small build
# ----------------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    root = tmp_path_factory.mktemp("starter") / "corpus"
    summary = sc.build_starter_corpus(root, seed=0, per_family=PER_FAMILY, per_pair=0, transitions=TRANSITIONS,
                                      families=FAMILIES, progress=False)
    return root, summary


def load(root, motion_id):
    return hml.read_motion(root, motion_id), hml.read_joints(root, motion_id), hml.read_texts(hml.text_path(root, motion_id))


def metadata(root):
    return json.loads((root / sc.METADATA_FILE).read_text())["motions"]


def weight(family):
    return specs()[family].weight


def family_and_k(motion_id):
    """("walk_sideways", 3) of "sp_walk_sideways_0003"."""
    assert motion_id.startswith("sp_"), motion_id
    family, _, k = motion_id[3:].rpartition("_")
    return family, int(k)


def test_folder_layout_splits_and_summary(corpus):
    root, summary = corpus
    # Each family has weight x per_family motions sp_<family>_<k> (walk twice as many), k = 0, 1, ...
    procedural = sorted(sc.motion_id(f, k) for f in FAMILIES for k in range(weight(f) * PER_FAMILY))
    assert weight("walk") == 2 and sc.motion_id("walk_sideways", 3) == "sp_walk_sideways_0003"
    train, val, test = (hml.read_split(root, s) for s in ("train", "val", "test"))
    assert sorted(train + val + test) == procedural and val and test
    assert not set(train) & set(val) and not set(train) & set(test) and not set(val) & set(test)
    # The split of a motion is a function of its family and k alone: 8 / 1 / 1 of every 10 consecutive k.
    for split, ids in (("train", train), ("val", val), ("test", test)):
        assert all(sc.split_of(*family_and_k(m)) == split for m in ids), split
    for family in FAMILIES:
        pattern = [sc.split_of(family, k) for k in range(20)]
        for start in range(0, 11):
            window = pattern[start:start + 10]
            assert (window.count("train"), window.count("val"), window.count("test")) == (8, 1, 1), family
    assert not (root / f"{sc.HELD_OUT_SPLIT}.txt").exists()  # per_pair=0: no compositions
    deepmimic = hml.read_split(root, "deepmimic")
    transitions = hml.read_split(root, "transitions")
    assert all(re.match(r"^(M_)?dm_[a-z_0-9]+(_c\d)?$", m) for m in deepmimic)
    assert {"M_dm_spin", "dm_spin_c0", "M_dm_spin_c0", "dm_walk"} <= set(deepmimic)
    assert transitions == [f"tr_{i:03d}" for i in range(TRANSITIONS)]
    assert sorted(hml.read_split(root, "all")) == sorted(procedural + deepmimic + transitions)
    mean, std = hml.read_mean_std(root)
    assert mean.shape == std.shape == (263,) and np.all(std > 0)
    rows = {row[0]: row for row in summary.rows}
    assert set(FAMILIES) | {"deepmimic", "transitions"} == set(rows)
    assert rows["transitions"][1] == TRANSITIONS and rows["deepmimic"][1] == len(deepmimic)
    for family in FAMILIES:
        assert rows[family][1] == weight(family) * PER_FAMILY, family
        assert rows[family][4:] == tuple(sum(sc.split_of(family, k) == s for k in range(rows[family][1]))
                                         for s in ("train", "val", "test")), family
    assert summary.motions == len(procedural) + len(deepmimic) + TRANSITIONS
    table = summary.table()
    assert "walk" in table and "deepmimic" in table and "transitions" in table and "hours" in table
    meta = json.loads((root / sc.METADATA_FILE).read_text())
    assert meta["seed"] == 0 and meta["per_family"] == PER_FAMILY and meta["per_pair"] == 0 and "size" not in meta
    assert "run+clap" in meta["held_out_pairs"]
    families = [m["family"] for k, m in meta["motions"].items() if k.startswith("sp_")]
    assert {f: families.count(f) for f in FAMILIES} == {f: weight(f) * PER_FAMILY for f in FAMILIES}
    assert all(m["source"] == "procedural" and family_and_k(k)[0] == m["family"]
               for k, m in meta["motions"].items() if k.startswith("sp_"))


def test_round_trip_of_every_motion(corpus):
    root, _ = corpus
    for motion_id in hml.read_split(root, "all"):
        features, joints, _ = load(root, motion_id)
        frames = features.shape[0]
        assert joints.shape == (frames, 22, 3)
        recovered = np.asarray(features_to_joints(features, length_bucket=256))
        np.testing.assert_allclose(recovered, joints, atol=1e-5, err_msg=motion_id)
    # Every procedural motion against the canonical form of its generated joints (repeating the last
    # frame up to one length keeps one compilation and changes nothing). The corpus' features use
    # fix_heading_wrap, so turns and circles of any angle come back too.
    procedural = [m for m in hml.read_split(root, "all") if m.startswith("sp_")]
    for motion_id in procedural:
        generated = sc.generate_procedural(0, *family_and_k(motion_id))
        assert generated.motion_id == motion_id and generated.split in ("train", "val", "test")
        assert motion_id in hml.read_split(root, generated.split)
        _, joints, captions = load(root, motion_id)
        assert [c.caption for c in captions] == [c.caption for c in generated.captions]
        padded = np.concatenate([generated.joints, np.repeat(generated.joints[-1:], 256 - len(generated.joints), 0)])
        canonical = np.asarray(canonical_joints(padded.astype(np.float32)))[: len(generated.joints) - 1]
        np.testing.assert_allclose(joints, canonical, atol=1e-4, err_msg=motion_id)


def test_feet_on_the_floor(corpus):
    root, _ = corpus
    for motion_id in hml.read_split(root, "all"):
        if motion_id.startswith(("dm_", "M_dm_")):
            continue  # mocap: getups and rolls have hands or the back on the floor
        _, joints, _ = load(root, motion_id)
        feet = joints[:, list(L_FOOT_JOINTS + R_FOOT_JOINTS), 1]
        assert feet.min() > -0.01, motion_id
        assert feet.min() < 0.02, motion_id
        # The lower foot touches the floor on almost every frame (no floating), except flights.
        assert np.median(feet.min(axis=1)) < 0.03, motion_id


def heading_change_deg(joints):
    """Total change of the facing direction (degrees, left positive) from hips and shoulders."""
    across = (joints[:, L_HIP] - joints[:, R_HIP]) + (joints[:, L_SHOULDER] - joints[:, R_SHOULDER])
    forward = np.cross(across, np.array([0.0, 1.0, 0.0]))
    angle = np.unwrap(np.arctan2(forward[:, 0], forward[:, 2]))
    settle = slice(-5, None)
    return np.degrees(np.mean(angle[settle]) - np.mean(angle[:5]))


NUMBER = {w: i for i, w in enumerate(phrasing.ONES)} | {w: 10 * i for i, w in enumerate(phrasing.TENS) if w != "_"}


def parse_angle(text):
    """The turn angle a caption names (degrees), read the way a person would."""
    words = re.findall(r"[a-z0-9]+", text.lower())
    joined = " ".join(words)
    if "degrees" in words or "degree" in words:
        end = words.index("degrees" if "degrees" in words else "degree")
        start = end
        while start > 0 and (words[start - 1] in NUMBER or words[start - 1] in ("hundred", "and") or words[start - 1].isdigit()):
            start -= 1
        phrase = [w for w in words[start:end] if w != "and"]
        if len(phrase) == 1 and phrase[0].isdigit():
            return int(phrase[0])
        total, current = 0, 0
        for w in phrase:
            if w == "hundred":
                current *= 100
            else:
                current += NUMBER[w]
        return total + current
    if any(phrase in joined for phrase in ("all the way around", "full circle", "full turn", "full rotation",
                                           "full spin", "complete turn", "complete circle")) or {"spin", "spins"} & set(words):
        return 360
    if "three quarter" in joined:
        return 270
    if "quarter" in words:
        return 90
    if any(phrase in joined for phrase in ("half turn", "opposite direction", "other way")) or "around" in words:
        return 180
    if any(phrase in joined for phrase in ("a little", "slight turn", "small turn")) or "slightly" in words:
        return 45
    if "sharply" in words or "sharp" in words:
        return 135
    return 90


def side_of(text):
    words = set(re.findall(r"[a-z]+", text.lower()))
    return bool(words & SIDE_WORDS["left"]) - bool(words & SIDE_WORDS["right"])


def root_path(joints):
    return np.linalg.norm(np.diff(joints[:, 0, [0, 2]], axis=0), axis=1).sum()


def wrist_motion(joints, wrist):
    relative = joints[:, wrist] - joints[:, 0]
    return np.linalg.norm(np.diff(relative, axis=0), axis=1).sum()


def check_agreement(family, joints, texts):
    """What every caption says, measured on joints [T, 22, 3] (canonical: first frame faces +Z)."""
    for text in texts:
        words = set(re.findall(r"[a-z]+", text))
        circle = bool(words & {"circle", "circles"})
        turning = bool(words & {"turn", "turns", "turning", "pivot", "pivots", "pivoting", "rotate", "rotates",
                                "rotating", "spin", "spins", "spinning"})
        if family == "walk":
            assert root_path(joints) > 0.5, text
            if not circle and not turning:
                net = joints[-1, 0, 2] - joints[0, 0, 2]
                assert (net < -0.3) if words & {"backward", "backwards", "back", "backs"} else (net > 0.3), (text, net)
        if family == "turn" or (family in ("walk", "run") and turning and not circle):
            change = heading_change_deg(joints)
            named = parse_angle(text) * side_of(text)
            assert abs(change - named) < 30, (text, change)
        if family == "walk" and circle:
            assert abs(heading_change_deg(joints)) > 240 and np.sign(heading_change_deg(joints)) == side_of(text), text
        if family == "wave":
            left, right = wrist_motion(joints, L_WRIST), wrist_motion(joints, R_WRIST)
            if "both" in words:
                assert min(left, right) > 0.5, (text, left, right)
            elif "left" in words:
                assert left > 0.5 and right < 0.25 * left, (text, left, right)
            else:
                assert right > 0.5 and left < 0.25 * right, (text, left, right)
        if family == "walk_sideways" or family == "side_step":
            lateral = joints[-1, 0, 0] - joints[0, 0, 0]  # +x is the body's left in the first frame
            assert lateral * side_of(text) > 0.15, (text, lateral)


def test_captions_agree_with_the_stored_motions(corpus):
    root, _ = corpus
    for motion_id, meta in metadata(root).items():
        if meta["source"] != "procedural":
            continue
        _, joints, captions = load(root, motion_id)
        check_agreement(meta["family"], joints.astype(np.float64), [c.caption for c in captions])


@pytest.mark.parametrize("family", ["walk", "turn", "wave", "walk_sideways", "side_step"])
def test_captions_agree_with_more_generated_motions(family):
    # More samples of the families whose captions are checked against the motion (no features needed:
    # the generated world joints face +Z at the start like the stored ones).
    for k in range(18):
        generated = sc.generate_procedural(0, family, k)
        assert generated.family == family and generated.motion_id == sc.motion_id(family, k)
        joints = generated.joints - generated.joints[:1, :1] * np.array([1.0, 0.0, 1.0])
        check_agreement(family, joints, [c.caption for c in generated.captions])


def test_tokens_and_family_words(corpus):
    root, _ = corpus
    meta = metadata(root)
    for motion_id in hml.read_split(root, "all"):
        captions = hml.read_texts(hml.text_path(root, motion_id))
        assert captions
        for caption in captions:
            assert caption.tokens and all(pos in phrasing.POS_TAGS for pos in caption.pos_tags), caption
            assert all(word == word.lower() for word in caption.words)
        if meta[motion_id]["source"] == "procedural":
            assert len(captions) == 6 and len({c.caption for c in captions}) == 6
            for caption in captions:
                assert caption.is_whole_clip
                assert lemmas(caption) & registry()[meta[motion_id]["family"]].KEYWORDS, caption.caption


def test_the_folder_loads_for_each_split(corpus):
    root, _ = corpus
    for split in ("train", "val", "test", "deepmimic"):
        dataset = hml.HumanML3DDataset(root, split=split)
        assert len(dataset) > 0, split
        record = dataset.get(0, np.random.default_rng(0))
        assert record.motion.shape == (record.length, 263) and np.all(np.isfinite(record.motion))
    train = hml.HumanML3DDataset(root, split="train")
    assert train.summary()["motions"] == len(hml.read_split(root, "train")) - train.skipped_motions
    assert train.skipped_motions <= 2  # generators aim for 40..196 frames
    # Long transition sequences load with a larger limit; their segment lines become crops.
    transitions = hml.HumanML3DDataset(root, split="transitions", max_motion_len=2000)
    assert transitions.summary()["motions"] == TRANSITIONS
    assert any(not entry.is_whole_clip for entry in transitions.entries)


def test_transitions_json_matches_the_stored_motions(corpus):
    root, _ = corpus
    references = json.loads((root / sc.TRANSITIONS_FILE).read_text())
    assert references["fps"] == 20 and references["blend_frames"] == sc.BLEND_FRAMES
    assert sorted(references["sequences"]) == hml.read_split(root, "transitions")
    for motion_id, reference in references["sequences"].items():
        features, joints, captions = load(root, motion_id)
        segments = reference["segments"]
        assert reference["num_frames"] == features.shape[0]
        assert 2 <= len(segments) <= 3 and len({s["family"] for s in segments}) == len(segments)
        assert segments[0]["start"] == 0 and segments[-1]["end"] == features.shape[0]
        for previous, following in zip(segments, segments[1:]):
            assert previous["end"] == following["start"]
        for segment, blend in zip(segments[1:], reference["blends"]):
            assert blend[0] == segment["start"] and blend[1] - blend[0] == sc.BLEND_FRAMES
        for segment in segments:
            assert segment["end"] - segment["start"] >= 30
            assert len(segment["captions"]) == 6
            for text in segment["captions"]:
                assert lemmas(phrasing.tag(text.rstrip("."))) & registry()[segment["family"]].KEYWORDS, text
        whole = [c for c in captions if c.is_whole_clip]
        crops = [c for c in captions if not c.is_whole_clip]
        assert [c.caption for c in whole] == reference["captions"] and len(whole) == 6
        assert [c.frame_range() for c in crops] == [(s["start"], s["end"]) for s in segments]
        assert [c.caption for c in crops] == [s["captions"][0] for s in segments]
        # Natural transitions: no joint jumps faster at a junction than anywhere inside the segments.
        speed = np.linalg.norm(np.diff(joints, axis=0), axis=-1).max(axis=1)
        inside = np.ones(len(speed), bool)
        for start, end in reference["blends"]:
            inside[max(start - 3, 0):end + 3] = False
        for start, end in reference["blends"]:
            assert speed[max(start - 3, 0):end + 3].max() <= max(0.08, 1.25 * speed[inside].max()), motion_id


def test_builds_are_deterministic(corpus, tmp_path):
    root, _ = corpus
    again = tmp_path / "again"
    sc.build_starter_corpus(again, seed=0, per_family=PER_FAMILY, per_pair=0, transitions=TRANSITIONS,
                            families=FAMILIES, progress=False)
    files = sorted(p.relative_to(root) for p in root.rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(again) for p in again.rglob("*") if p.is_file())
    for name in files:
        assert (root / name).read_bytes() == (again / name).read_bytes(), name
    # Another seed gives other motions and captions; a smaller per_family gives the same first motions of
    # each family (k < per_family), in the same splits.
    other = tmp_path / "other"
    sc.build_starter_corpus(other, seed=1, per_family=1, per_pair=0, transitions=1, families=["walk", "wave"],
                            progress=False, deepmimic=False)
    assert (other / "new_joint_vecs/sp_walk_0001.npy").read_bytes() != (root / "new_joint_vecs/sp_walk_0001.npy").read_bytes()
    assert (other / "texts/sp_wave_0000.txt").read_text() != (root / "texts/sp_wave_0000.txt").read_text()
    assert not (other / "new_joint_vecs/dm_walk.npy").exists()
    small = tmp_path / "small"
    sc.build_starter_corpus(small, seed=0, per_family=1, per_pair=0, transitions=1, progress=False,
                            families=["walk", "wave", "squat"], deepmimic=False)
    small_ids = [m for m in hml.read_split(small, "all") if m.startswith("sp_")]
    assert sorted(small_ids) == ["sp_squat_0000", "sp_walk_0000", "sp_walk_0001", "sp_wave_0000"]
    for motion_id in small_ids:
        for name in (f"new_joint_vecs/{motion_id}.npy", f"new_joints/{motion_id}.npy"):
            assert (small / name).read_bytes() == (root / name).read_bytes(), name
        assert (small / f"texts/{motion_id}.txt").read_text() == (root / f"texts/{motion_id}.txt").read_text()
        assert split_membership(small, motion_id) == split_membership(root, motion_id), motion_id


def split_membership(root, motion_id):
    return [s for s in ("train", "val", "test", sc.HELD_OUT_SPLIT) if (root / f"{s}.txt").exists()
            and motion_id in hml.read_split(root, s)]


def test_adding_a_family_leaves_the_other_families_files_and_splits_as_they_were(tmp_path):
    first, second = tmp_path / "three", tmp_path / "four"
    options = dict(seed=0, per_family=3, per_pair=0, transitions=0, deepmimic=False, progress=False)
    sc.build_starter_corpus(first, families=["walk", "wave", "squat"], **options)
    sc.build_starter_corpus(second, families=["walk", "wave", "squat", "jump"], **options)
    ids = hml.read_split(first, "all")
    assert len(ids) == 12 and not any("jump" in m for m in ids)
    assert len(hml.read_split(second, "all")) == 15 and "sp_jump_0002" in hml.read_split(second, "all")
    for folder in ("new_joint_vecs", "new_joints", "texts"):
        files = sorted(p.name for p in (first / folder).iterdir())
        assert len(files) == len(ids), folder
        for name in files:
            assert (first / folder / name).read_bytes() == (second / folder / name).read_bytes(), (folder, name)
    for split in ("train", "val", "test"):
        assert hml.read_split(first, split) == [m for m in hml.read_split(second, split) if m in set(ids)], split


def test_compositions_in_a_small_corpus(tmp_path):
    root = tmp_path / "composed"
    families = ["walk", "wave", "run", "clap"]
    actions = registry()
    summary = sc.build_starter_corpus(root, seed=0, per_family=2, per_pair=2, transitions=0, deepmimic=False,
                                      families=families, progress=False)
    train, val, test = (set(hml.read_split(root, s)) for s in ("train", "val", "test"))
    held_out = hml.read_split(root, sc.HELD_OUT_SPLIT)
    meta = json.loads((root / sc.METADATA_FILE).read_text())
    assert meta["per_pair"] == 2 and "run+clap" in meta["held_out_pairs"]
    # Motion IDs cp_<lower>-<upper>_<k> (dataset IDs take no "+"), per_pair of each pair of these families,
    # HELD_OUT_PER_PAIR of the held-out pair run+clap.
    counts = {("walk", "wave"): 2, ("walk", "clap"): 2, ("run", "wave"): 2, ("run", "clap"): sc.HELD_OUT_PER_PAIR}
    expected = {sc.motion_id(composition_name(lower, upper), k): (lower, upper, k)
                for (lower, upper), count in counts.items() for k in range(count)}
    assert sc.motion_id("walk+wave", 3) == "cp_walk-wave_0003"
    composed = sorted(m for m in hml.read_split(root, "all") if m.startswith("cp_"))
    assert composed == sorted(expected)
    # A held-out pair: in its own split only, never in train / val / test.
    assert held_out == [sc.motion_id("run+clap", k) for k in range(sc.HELD_OUT_PER_PAIR)]
    assert not set(held_out) & (train | val | test)
    for motion_id, (lower, upper, k) in expected.items():
        pair = composition_name(lower, upper)
        info = meta["motions"][motion_id]
        assert info["source"] == "composition" and info["family"] == pair, info
        assert set(info["params"]) == {lower, upper} and info["held_out"] == (pair == "run+clap"), info
        if pair != "run+clap":
            assert motion_id in {"train": train, "val": val, "test": test}[sc.split_of(pair, k)]
        features, joints, captions = load(root, motion_id)
        assert joints.shape == (features.shape[0], 22, 3) and np.all(np.isfinite(features))
        assert len(captions) == 6 and len({c.caption for c in captions}) == 6
        for caption in captions:
            assert caption.is_whole_clip
            for family in (lower, upper):
                assert lemmas(caption) & actions[family].KEYWORDS, (family, caption.caption)
    generated = sc.generate_composition(0, "walk", "wave", 1)
    assert generated.motion_id == sc.motion_id("walk+wave", 1) and generated.family == "walk+wave"
    stored = load(root, generated.motion_id)[2]
    assert [c.caption for c in generated.captions] == [c.caption for c in stored]
    rows = {row[0]: row for row in summary.rows}
    assert rows["compositions"][1] == 6 and rows["held-out pairs"][1] == sc.HELD_OUT_PER_PAIR
    # The single-family motions are those of a corpus without compositions.
    plain = tmp_path / "plain"
    sc.build_starter_corpus(plain, seed=0, per_family=2, per_pair=0, transitions=0, deepmimic=False,
                            families=families, progress=False)
    assert hml.read_split(plain, "all") == [m for m in hml.read_split(root, "all") if m.startswith("sp_")]
    for motion_id in hml.read_split(plain, "all"):
        assert (plain / f"new_joint_vecs/{motion_id}.npy").read_bytes() == (
            root / f"new_joint_vecs/{motion_id}.npy").read_bytes()


def test_generate_all_in_worker_processes_equals_one_process(monkeypatch):
    # 40 jobs: two chunks of the pool (32 + 8), so the chunks' order is checked too.
    jobs = [("family", family, k) for family in ("raise_arms", "squat", "sit", "wave") for k in range(10)]
    monkeypatch.setattr(sc, "PARALLEL_MIN_MOTIONS", 0)  # the pool even for a few jobs
    serial = sc.generate_all(0, jobs, workers=1)
    parallel = sc.generate_all(0, jobs, workers=2)
    assert [m.motion_id for m in serial] == [sc.motion_id(f, k) for _, f, k in jobs]
    assert [m.motion_id for m in parallel] == [m.motion_id for m in serial]
    for one, two in zip(serial, parallel):
        np.testing.assert_array_equal(one.joints, two.joints, err_msg=one.motion_id)
        assert one.joints.dtype == two.joints.dtype
        assert one.captions == two.captions and one.params == two.params and one.split == two.split


def test_refuses_bad_arguments_and_a_non_empty_folder(tmp_path):
    for kwargs, message in (({"per_family": 0}, "--per_family"), ({"per_family": -3}, "--per_family"),
                            ({"per_family": 2.5}, "--per_family"), ({"per_pair": -1}, "--per_pair"),
                            ({"seed": -1}, "--seed"), ({"transitions": -1}, "--transitions"),
                            ({"families": ["walk", "moonwalk"]}, "moonwalk"),
                            ({"families": []}, "--families: give at least one family")):
        with pytest.raises(T2LMError, match=message):
            sc.build_starter_corpus(tmp_path / "out", progress=False, **kwargs)
        assert not (tmp_path / "out").exists()
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "keep.txt").write_text("mine")
    with pytest.raises(T2LMError, match="--overwrite"):
        sc.build_starter_corpus(tmp_path / "full", per_family=1, families=["wave"], progress=False)
    assert (tmp_path / "full" / "keep.txt").read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["full"]


def test_without_pybullet_the_deepmimic_clips_are_skipped_with_a_note(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(sc, "pybullet_available", lambda: False)
    summary = sc.build_starter_corpus(tmp_path / "out", per_family=1, per_pair=0, transitions=0,
                                      families=["walk", "wave"], progress=False)
    assert "pybullet is not installed" in capsys.readouterr().out
    assert "pybullet" in summary.table() and "deepmimic" not in {row[0] for row in summary.rows}
    assert not (tmp_path / "out" / "deepmimic.txt").exists() and not (tmp_path / "out" / "transitions.txt").exists()
    assert sorted(hml.read_split(tmp_path / "out", "all")) == ["sp_walk_0000", "sp_walk_0001", "sp_wave_0000"]


def test_chained_sequences_sit_and_rise_only_at_their_ends():
    for index in range(40):
        sequence = sc.generate_transition(5, index)
        kinds = [s["params"].get("kind") if s["family"] == "sit" else None for s in sequence.segments]
        assert "stand_up" not in kinds[1:] and "sit_down" not in kinds[:-1], kinds
