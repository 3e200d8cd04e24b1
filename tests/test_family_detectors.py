"""The family detectors of the text-following protocol (t2lm_jax.eval.detectors, judged by
t2lm_jax.eval.families): on motions made directly by the corpus generators (positive on their own family with
the params' attributes, negative on the others, sides swapped by mirroring), the helpers of
t2lm_jax.eval.kinematics against independent numpy math, the judge and its tolerances, the prompt files
(t2lm_jax.eval.text_following), the calibration tables, and `t2lm evaluate --protocol=families` (bad flags,
one tiny real run)."""

import json
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
import scipy.signal

from t2lm_jax import cli
from t2lm_jax.corpus.build import generate_procedural
from t2lm_jax.errors import T2LMError
from t2lm_jax.eval import families as F
from t2lm_jax.eval import kinematics as K
from t2lm_jax.eval.text_following import (
    ExpectedPrompt,
    corpus_caption_clashes,
    judged_span,
    load_prompt_streams,
    normalize_text,
)
from t2lm_jax.families import spec
from t2lm_jax.motion.skeleton import T2M_SKELETON

REPO = Path(__file__).resolve().parents[1]
HELDOUT = REPO / "experiments" / "text_following" / "heldout.json"
PER_FAMILY = 3
# The families whose detectors this file was written with (a new family brings its own
# tests/test_family_<name>.py and is covered by tests/test_family_contract.py).
FAMILIES = ("bow", "clap", "hop", "jump", "kick", "punch", "raise_arms", "run", "side_step", "sit", "squat",
            "stretch", "turn", "walk", "walk_sideways", "wave")
# Detectors that may also fire on another family's motions (the same movement): raising both arms up is
# part of stretching them up.
OVERLAPS = {"stretch": {"raise_arms"}}


@lru_cache(maxsize=None)
def corpus_motion(index: tuple[str, int]):
    """Motion k of a family in the corpus of seed 0, for index (family, k)."""
    return generate_procedural(0, *index)


def indices_of(family: str, count: int = PER_FAMILY, offset: int = 7000) -> list[tuple[str, int]]:
    """(family, k) of `count` motions of `family`, from k = offset: motions beyond any default-size corpus
    (its k < weight x 150), which the detectors were not calibrated on."""
    return [(family, k) for k in range(offset, offset + count)]


def mirrored(joints: np.ndarray) -> np.ndarray:
    """Left-right mirror (x negated, left and right joints swapped), written independently of the library."""
    out = np.asarray(joints, np.float64) * np.array([-1.0, 1.0, 1.0])
    return out[:, list(T2M_SKELETON.mirror_map)]


# ----------------------------------------------------------------------------------------------------------
# detectors on generator output


@pytest.mark.parametrize("family", FAMILIES)
def test_detectors_find_their_family_with_the_params_attributes(family):
    for index in indices_of(family):
        motion = corpus_motion(index)
        assert motion.family == family
        expected = F.expected_from_params(family, motion.params)
        verdict = F.judge(motion.joints, family, expected)
        assert verdict.passed, (index, motion.params, verdict.reason)
        assert verdict.detection.present and verdict.detection.summary
        kin = K.Kinematics.of(motion.joints)
        fired = {name for name in FAMILIES if F.detect(kin, name).present}
        assert fired - {family} <= OVERLAPS.get(family, set()), (index, motion.params, fired)


SIDED = [("wave", "hand", [0, 1, 2, 3, 4, 5]), ("kick", "leg", [0, 1]), ("turn", "side", [0, 1]),
         ("hop", "foot", [0, 1]), ("punch", "hand", [0, 1, 2, 3]), ("walk_sideways", "side", [0, 1]),
         ("side_step", "side", [0, 1]), ("raise_arms", "arms", [0, 1, 2, 3])]


@pytest.mark.parametrize("family,key,ks", SIDED)
def test_mirroring_a_motion_swaps_the_measured_side(family, key, ks):
    swap = {"left": "right", "right": "left", "both": "both", "alternate": "alternate"}
    for index in indices_of(family, count=len(ks), offset=9000):
        motion = corpus_motion(index)
        side = motion.params[key]
        detection = F.detect(mirrored(motion.joints), family)
        assert detection.present, (index, detection.summary)
        assert detection.attributes[key] == swap[side], (index, motion.params, detection.summary)
        if side in ("left", "right"):
            wrong = F.judge(mirrored(motion.joints), family, {key: side})
            assert not wrong.passed and f"expected {side}, measured {swap[side]}" in wrong.reason


def test_a_standing_person_is_no_family():
    motion = corpus_motion(indices_of("wave")[0])
    still = np.repeat(motion.joints[:1], 80, axis=0)  # the first (resting) frame held for 4 s
    kin = K.Kinematics.of(still)
    fired = [name for name in FAMILIES if F.detect(kin, name).present]
    assert fired == []


# ----------------------------------------------------------------------------------------------------------
# helpers against independent math


def _rest_pose(rng) -> np.ndarray:
    """A 22-joint pose facing +z (x = the person's left) with random limbs, pelvis at the origin."""
    pose = rng.normal(scale=0.05, size=(22, 3))
    pose[K.L_HIP], pose[K.R_HIP] = [0.09, -0.08, 0.0], [-0.09, -0.08, 0.0]
    pose[K.L_SHOULDER], pose[K.R_SHOULDER] = [0.18, 0.45, 0.0], [-0.18, 0.45, 0.0]
    pose[0] = 0.0
    return pose


def _yaw(angle: float) -> np.ndarray:
    """Rotation by `angle` about +y: counter-clockwise seen from above, +z towards +x."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def test_facing_angles_recover_the_heading_of_rotated_poses():
    rng = np.random.default_rng(11)
    pose = _rest_pose(rng)
    headings = np.cumsum(rng.uniform(-0.4, 0.4, size=60))  # wanders through several turns, unwrapped
    offsets = rng.normal(size=(60, 3))
    joints = np.stack([pose @ _yaw(h).T + o for h, o in zip(headings, offsets)])
    facing = K.facing_angles(joints)
    np.testing.assert_allclose(facing - facing[0], headings - headings[0], atol=1e-9)
    np.testing.assert_allclose(np.angle(np.exp(1j * (facing[0] - headings[0]))), 0.0, atol=1e-9)
    # forward is (sin a, 0, cos a): the rotated +z axis
    forward = np.stack([np.sin(facing), np.zeros(60), np.cos(facing)], -1)
    np.testing.assert_allclose(forward, np.stack([_yaw(h) @ [0, 0, 1.0] for h in headings]), atol=1e-9)


def test_body_frame_travel_sums_the_steps_taken_in_the_body_frame():
    rng = np.random.default_rng(5)
    pose = _rest_pose(rng)
    frames = 50
    headings = np.cumsum(rng.uniform(-0.2, 0.2, size=frames))
    steps = rng.normal(scale=0.03, size=(frames - 1, 2))  # (left, forward) metres per frame
    pelvis = np.zeros((frames, 3))
    for t, (left, forward) in enumerate(steps):
        mid = 0.5 * (headings[t] + headings[t + 1])
        left_axis, forward_axis = _yaw(mid) @ [1.0, 0, 0], _yaw(mid) @ [0, 0, 1.0]
        pelvis[t + 1] = pelvis[t] + left * left_axis + forward * forward_axis
    joints = np.stack([pose @ _yaw(h).T + p for h, p in zip(headings, pelvis)])
    travel = K.body_frame_travel(joints)
    assert travel["left"] == pytest.approx(steps[:, 0].sum(), abs=1e-9)
    assert travel["forward"] == pytest.approx(steps[:, 1].sum(), abs=1e-9)
    assert travel["path"] == pytest.approx(np.hypot(steps[:, 0], steps[:, 1]).sum(), abs=1e-9)
    assert travel["net"] == pytest.approx(np.linalg.norm(pelvis[-1, [0, 2]]), abs=1e-9)
    velocity = K.body_frame_velocity(joints)
    np.testing.assert_allclose(velocity, steps * K.FPS, atol=1e-9)


def test_find_peaks_matches_scipy_on_random_signals():
    rng = np.random.default_rng(3)
    for trial in range(40):
        signal = np.convolve(rng.normal(size=200), np.ones(7) / 7, mode="same")
        prominence = rng.uniform(0.05, 0.6)
        expected = scipy.signal.find_peaks(signal, prominence=prominence)[0]
        np.testing.assert_array_equal(K.find_peaks(signal, prominence), expected, err_msg=f"trial {trial}")


def test_count_peaks_counts_bumps_and_respects_the_minimum_distance():
    rng = np.random.default_rng(8)
    t = np.arange(300)
    for count in (1, 3, 6):
        centres = 30 + 40 * np.arange(count)
        signal = sum(np.exp(-0.5 * ((t - c) / 5.0) ** 2) for c in centres) + rng.normal(scale=0.02, size=300)
        assert K.count_peaks(signal, 0.5) == count
        np.testing.assert_allclose(K.find_peaks(signal, 0.5), centres, atol=2)
    # two tall peaks 4 frames apart with a dip between: both prominent, one kept at distance 6
    pair = np.array([0, 1, 3, 1, 0.5, 1, 2.5, 1, 0, 0.0])
    assert list(K.find_peaks(pair, 1.0)) == [2, 6]
    assert list(K.find_peaks(pair, 1.0, min_distance=6)) == [2]
    # float noise on a held plateau is one peak, not many
    plateau = np.concatenate([np.linspace(0, 1, 10), 1 + 1e-12 * rng.normal(size=20), np.linspace(1, 0, 10)])
    assert K.count_peaks(plateau, 0.5) == 1


def test_smoothing_runs_and_hysteresis_against_plain_numpy():
    rng = np.random.default_rng(2)
    x = rng.normal(size=(40, 3))
    sigma = 1.5
    radius = int(np.ceil(3 * sigma))
    kernel = np.exp(-0.5 * (np.arange(-radius, radius + 1) / sigma) ** 2)
    kernel /= kernel.sum()
    padded = np.concatenate([np.repeat(x[:1], radius, 0), x, np.repeat(x[-1:], radius, 0)])
    expected = np.stack([np.convolve(padded[:, k], kernel, mode="valid") for k in range(3)], -1)
    np.testing.assert_allclose(K.smooth(x, sigma), expected, atol=1e-12)
    mask = np.array([0, 1, 1, 0, 1, 1, 1, 0, 0, 1], bool)
    assert K.runs(mask) == [(1, 3), (4, 7), (9, 10)]
    assert K.runs(mask, min_length=3) == [(4, 7)]
    values = np.array([0, 0.6, 0.4, 0.25, 0.1, 0.6, 0.0])
    assert K.hysteresis(values, 0.5, 0.2).tolist() == [False, True, True, True, False, True, False]
    a = np.array([[1.0, 0, 0], [1.0, 1.0, 0], [0, 0, 2.0]])
    b = np.array([[0, 1.0, 0], [1.0, 0, 0], [0, 0, -1.0]])
    np.testing.assert_allclose(K.angle_between(a, b), [90.0, 45.0, 180.0], atol=1e-9)


# ----------------------------------------------------------------------------------------------------------
# the judge


def test_judge_tolerances_on_counts_and_angles():
    wave = corpus_motion(indices_of("wave")[0])
    count = wave.params["count"]
    assert F.judge(wave.joints, "wave", {"count": count + 1}).passed
    off = F.judge(wave.joints, "wave", {"count": count + 2})
    assert not off.passed and f"expected {count + 2}, measured {count}" in off.reason
    turn = corpus_motion(indices_of("turn")[0])
    angle = turn.params["angle_deg"]
    assert F.judge(turn.joints, "turn", {"angle_deg": angle + 30}).passed
    wrong = F.judge(turn.joints, "turn", {"angle_deg": angle + 40})
    assert not wrong.passed and "angle_deg" in wrong.reason and "deg" in wrong.reason
    # a family that is not there fails with the detector's measurements as the reason
    absent = F.judge(wave.joints, "squat", {})
    assert not absent.passed and absent.reason.startswith("squat not detected")
    assert absent.detection.measurements  # the numbers behind it
    record = absent.to_json()
    assert json.loads(json.dumps(record))["detection"]["present"] is False


@pytest.mark.parametrize("family,expected,message", [
    ("moonwalk", {}, "unknown family"),
    ("wave", {"foot": "left"}, "no attribute 'foot'"),
    ("wave", {"hand": "middle"}, "must be one of left, right, both"),
    ("wave", {"count": 0}, "integer >= 1"),
    ("turn", {"angle_deg": "ninety"}, "degrees"),
    ("wave", ["hand"], "must be an object"),
])
def test_judge_rejects_bad_expectations(family, expected, message):
    joints = corpus_motion(indices_of("wave")[0]).joints
    with pytest.raises(T2LMError, match=message):
        F.judge(joints, family, expected)


def test_kinematics_rejects_bad_joints():
    with pytest.raises(T2LMError, match=r"\[T, 22, 3\]"):
        K.Kinematics.of(np.zeros((30, 21, 3)))
    with pytest.raises(T2LMError, match="too short"):
        K.Kinematics.of(np.zeros((4, 22, 3)))
    bad = corpus_motion(indices_of("wave")[0]).joints.copy()
    bad[3, 5, 1] = np.nan
    with pytest.raises(T2LMError, match="NaN"):
        K.Kinematics.of(bad)


def test_judged_span_trims_only_inner_junctions():
    assert judged_span(0, 80, 200) == (0, 76)
    assert judged_span(80, 140, 200) == (84, 136)
    assert judged_span(140, 200, 200) == (144, 200)
    assert judged_span(10, 22, 200) == (13, 19)  # at most a quarter of a short segment
    assert judged_span(0, 200, 200) == (0, 200)


# ----------------------------------------------------------------------------------------------------------
# calibration on a small corpus folder


def _tiny_corpus(root: Path, per_family: int = 1) -> list[str]:
    """new_joints + metadata.json + test.txt of generator motions (what `calibrate` reads)."""
    (root / "new_joints").mkdir(parents=True)
    (root / "texts").mkdir()
    ids, meta = [], {}
    for family in FAMILIES:
        for index in indices_of(family, per_family):
            motion = corpus_motion(index)
            np.save(root / "new_joints" / f"{motion.motion_id}.npy", motion.joints.astype(np.float32))
            (root / "texts" / f"{motion.motion_id}.txt").write_text(
                "".join(f"{c.caption}#{' '.join(c.tokens)}#0.0#0.0\n" for c in motion.captions))
            meta[motion.motion_id] = {"source": "procedural", "family": family,
                                      "params": {k: v for k, v in motion.params.items() if not k.startswith("_")}}
            ids.append(motion.motion_id)
    meta["dm_walk"] = {"source": "deepmimic"}  # not procedural: skipped
    np.save(root / "new_joints" / "dm_walk.npy", corpus_motion(indices_of("walk")[0]).joints.astype(np.float32))
    (root / "test.txt").write_text("\n".join(ids + ["dm_walk"]) + "\n")
    (root / "metadata.json").write_text(json.dumps({"motions": meta}))
    return ids


def test_calibrate_tables_on_a_small_corpus(tmp_path):
    ids = _tiny_corpus(tmp_path / "corpus")
    result = F.calibrate(tmp_path / "corpus", "test")
    assert result["motions"] == len(ids) == len(FAMILIES)
    for family in FAMILIES:
        row = result["families"][family]
        assert row["motions"] == 1
        assert row["recall"] == 1.0, result["failures"]
        assert result["fires"][family][family] == row["motions"]
    assert result["failures"] == []
    text = F.calibration_markdown(result)
    assert "| wave | 1 | 100.0 % | 100.0 % |" in text and "| detector \\ true |" in text
    # a corpus whose metadata lies about a motion shows up as a failure with its reason
    meta = json.loads((tmp_path / "corpus" / "metadata.json").read_text())
    wave_id = next(i for i, m in meta["motions"].items() if m.get("family") == "wave")
    true_hand = meta["motions"][wave_id]["params"]["hand"]
    meta["motions"][wave_id]["params"]["hand"] = {"left": "right", "right": "left", "both": "left"}[true_hand]
    (tmp_path / "corpus" / "metadata.json").write_text(json.dumps(meta))
    lied = F.calibrate(tmp_path / "corpus", "test")
    assert lied["families"]["wave"]["recall"] == 0.0
    assert [f["id"] for f in lied["failures"]] == [wave_id] and "hand: expected" in lied["failures"][0]["reason"]
    with pytest.raises(T2LMError, match="split file"):
        F.calibrate(tmp_path / "corpus", "val")


# ----------------------------------------------------------------------------------------------------------
# prompt files


def _write(path: Path, value) -> Path:
    path.write_text(json.dumps(value) if not isinstance(value, str) else value)
    return path


GOOD_ITEM = {"text": "a person waves the left hand", "frames": 80, "family": "wave", "attributes": {"hand": "left"}}


@pytest.mark.parametrize("content,message", [
    ("{not json", "cannot be read"),
    ({"streams": []}, "non-empty list of streams"),
    ({"streams": [{"name": "a"}]}, "'items'"),
    ({"streams": [{"name": "a", "items": []}]}, "non-empty list"),
    ({"streams": [[{"text": "x", "frames": 80, "family": "wave"}]]}, "missing attributes"),
    ({"streams": [[dict(GOOD_ITEM, colour="red")]]}, "unknown colour"),
    ({"streams": [[dict(GOOD_ITEM, frames=80.5)]]}, "'frames' must be an integer"),
    ({"streams": [[dict(GOOD_ITEM, text="  ")]]}, "'text' must be a non-empty string"),
    ({"streams": [[dict(GOOD_ITEM, family="moonwalk")]]}, "unknown family 'moonwalk'"),
    ({"streams": [[dict(GOOD_ITEM, attributes={"hand": "middle"})]]}, "wave.hand must be one of"),
    ({"streams": [{"name": "a", "items": [GOOD_ITEM]}, {"name": "a", "items": [GOOD_ITEM]}]}, "duplicate stream name"),
])
def test_prompt_file_errors_name_the_problem(tmp_path, content, message):
    path = _write(tmp_path / "prompts.json", content)
    with pytest.raises(T2LMError, match=message):
        load_prompt_streams(path)
    with pytest.raises(T2LMError, match="does not exist"):
        load_prompt_streams(tmp_path / "missing.json")


def test_prompt_file_loads_streams_and_plain_lists(tmp_path):
    path = _write(tmp_path / "p.json", [[GOOD_ITEM, dict(GOOD_ITEM, text="then a wave of the right hand",
                                                         attributes={"hand": "right", "count": 2})]])
    streams = load_prompt_streams(path)
    assert [s.name for s in streams] == ["stream 1"]
    assert streams[0].items[1] == ExpectedPrompt("then a wave of the right hand", 80, "wave",
                                                   {"hand": "right", "count": 2})


def test_the_heldout_prompt_set_covers_every_family_and_side():
    streams = load_prompt_streams(HELDOUT)
    items = [p for s in streams for p in s.items]
    assert len(items) >= 56
    assert all(3 <= len(s.items) <= 4 for s in streams)
    assert {p.family for p in items} == set(FAMILIES)
    for family in FAMILIES:
        key = spec(family).side_attribute
        if key is None:
            continue
        sides = {p.attributes.get(key) for p in items if p.family == family} - {None}
        assert {"left", "right"} <= sides, (family, sides)
    assert all(40 <= p.frames <= 188 and p.frames % 4 == 0 for p in items)
    texts = [normalize_text(p.text) for p in items]
    assert len(set(texts)) == len(texts)


def test_caption_clash_check_and_the_script_refuses_a_repeated_caption(tmp_path):
    _tiny_corpus(tmp_path / "corpus")
    caption = corpus_motion(indices_of("bow")[0]).captions[0].caption
    prompts = _write(tmp_path / "p.json", [[GOOD_ITEM, dict(GOOD_ITEM, text=caption.upper().rstrip("."),
                                                            family="bow", attributes={})]])
    clashes = corpus_caption_clashes(load_prompt_streams(prompts), tmp_path / "corpus")
    assert [text for text, _ in clashes] == [caption.upper().rstrip(".")]
    import importlib.util

    spec = importlib.util.spec_from_file_location("text_following_script", REPO / "experiments" / "text_following.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    out = tmp_path / "report.md"
    with pytest.raises(T2LMError, match="identical to a caption"):
        script.main([f"--prompts={prompts}", f"--corpus={tmp_path / 'corpus'}", f"--out={out}"])
    assert not out.exists() and not out.with_suffix(".json").exists()
    starter = REPO / "data" / "starter"
    if (starter / "texts").is_dir():  # the real held-out set against the real corpus (read only)
        assert corpus_caption_clashes(load_prompt_streams(HELDOUT), starter) == []


# ----------------------------------------------------------------------------------------------------------
# the CLI


@pytest.fixture
def one_stream(tmp_path) -> Path:
    return _write(tmp_path / "one.json", {"streams": [{"name": "tiny", "items": [
        {"text": "someone strolls ahead", "frames": 60, "family": "walk", "attributes": {"direction": "forward"}},
        {"text": "and then pivots to the left", "frames": 48, "family": "turn", "attributes": {"side": "left"}},
    ]}]})


@pytest.mark.parametrize("flags,message", [
    (["--protocol=families"], "--prompts is required"),
    (["--protocol=families,long", "--prompts=P"], "runs alone"),
    (["--protocol=families", "--prompts=P", "--seeds=a"], "--seeds must be comma-separated integers"),
    (["--protocol=families", "--prompts=P", "--split=val"], "needs --data"),
    (["--protocol=families", "--prompts=P", "--evaluator=starter"], "does not apply"),
    (["--protocol=families", "--prompts=BAD"], "'frames'"),
    (["--protocol=families", "--prompts=LONG"], "outside the trained range"),
    (["--protocol=families", "--prompts=P", "--data=NOWHERE"], "split file not found"),
    (["--protocol=single", "--seeds=3"], "--seeds applies to --protocol=families only"),
    (["--protocol=long", "--method=blend"], "--method applies to --protocol=families only"),
    (["--protocol=single", "--prompts=P"], "--prompts applies to --protocol=families only"),
    (["--protocol=families", "--prompts=P", "--method=transition"], "needs a VQ-VAE trained with transition"),
    (["--protocol=families", "--prompts=P", "--method=blend", "--blend_frames=-1"], "--blend_frames must be >= 0 frames, got -1"),
    (["--protocol=long", "--methods=concat,transition", "--data=STARTER", "--evaluator=starter"],
     "needs a VQ-VAE trained with transition"),
])
def test_cli_families_bad_input_exits_2_and_writes_nothing(tmp_path, capsys, one_stream, flags, message):
    bad = _write(tmp_path / "bad.json", [[dict(GOOD_ITEM, frames="eighty")]])
    long = _write(tmp_path / "long.json", [[dict(GOOD_ITEM, frames=400)]])
    starter = tmp_path / "starter"  # an empty split: the model check comes before any motion is read
    starter.mkdir()
    (starter / "test.txt").write_text("")
    replace = {"P": str(one_stream), "BAD": str(bad), "LONG": str(long), "NOWHERE": str(tmp_path / "nowhere"),
               "STARTER": str(starter)}
    flags = [f.replace("=" + f.split("=", 1)[1], "=" + replace[f.split("=", 1)[1]])
             if "=" in f and f.split("=", 1)[1] in replace else f for f in flags]
    out = tmp_path / "never"
    code = cli.main(["t2lm", "evaluate", f"--out={out}", *flags])
    err = capsys.readouterr().err
    assert code == 2 and message in err, (flags, err)
    assert len(err.strip().splitlines()) == 1
    assert not out.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".never")]


def test_cli_families_real_run_with_the_bundled_model(tmp_path, capsys, one_stream):
    out = tmp_path / "report"
    code = cli.main(["t2lm", "evaluate", "--protocol=families", f"--prompts={one_stream}", f"--out={out}",
                     "--seeds=0"])
    printed = capsys.readouterr()
    assert code == 0, printed.err
    assert "seed 0:" in printed.out
    payload = json.loads((out / "results.json").read_text())
    assert payload["calibration"] is None
    results = payload["text_following"]
    assert results["seeds"] == [0] and len(results["sentences"]) == 2
    first, second = results["sentences"]
    assert first["segment"] == [0, 60] and first["judged"] == [0, 56]
    assert second["segment"] == [60, 108] and second["judged"] == [64, 108]
    for record in results["sentences"]:
        assert isinstance(record["passed"], bool) and record["reason"]
        assert record["detection"]["measurements"]
    text = (out / "results.md").read_text()
    assert "## Per family" in text and "| walk |" in text and "| turn side=left |" in text
    # a second run into the same folder needs --overwrite
    code = cli.main(["t2lm", "evaluate", "--protocol=families", f"--prompts={one_stream}", f"--out={out}"])
    assert code == 2 and "--overwrite" in capsys.readouterr().err


def test_cli_families_calibration_table_alone(tmp_path, capsys):
    _tiny_corpus(tmp_path / "corpus")
    out = tmp_path / "calibration"
    code = cli.main(["t2lm", "evaluate", "--protocol=families", f"--data={tmp_path / 'corpus'}", f"--out={out}"])
    printed = capsys.readouterr()
    assert code == 0, printed.err
    assert "lowest family recall 100.0 %" in printed.out
    payload = json.loads((out / "results.json").read_text())
    assert payload["text_following"] is None and payload["calibration"]["split"] == "test"
    assert "| detector \\ true |" in (out / "results.md").read_text()
    never = tmp_path / "never"
    code = cli.main(["t2lm", "evaluate", "--protocol=families", f"--data={tmp_path / 'corpus'}", f"--out={never}",
                     "--seeds=1"])
    assert code == 2 and "needs --prompts" in capsys.readouterr().err and not never.exists()
