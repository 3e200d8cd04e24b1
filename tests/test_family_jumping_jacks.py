"""The jumping_jacks family: its generator, captions and detector (t2lm_jax/corpus/FAMILIES.md)."""

import functools
import importlib

import numpy as np
import reference_humanml3d

from t2lm_jax.corpus.actions import jumping_jacks as action
from t2lm_jax.corpus.body import FOOT_POINTS, HEAD, L_ANKLE, L_WRIST, R_ANKLE, R_WRIST, SIDES, Body, realize
from t2lm_jax.corpus.captions import captions_for
from t2lm_jax.corpus.phrasing import number_words, render, tag
from t2lm_jax.eval.detectors import jumping_jacks as detector
from t2lm_jax.eval.kinematics import Kinematics, find_peaks, runs
from t2lm_jax.families import family_names, spec
from t2lm_jax.motion import T2M_SKELETON

FAMILY = "jumping_jacks"
SEEDS = range(60)
OTHER_SEEDS = range(4)
# Families whose detectors would be wrong to fire on jumping jacks (feet together, arms down or planted).
MUST_NOT_FIRE = ("clap", "stretch", "side_step", "walk_sideways", "wave", "hop", "walk", "run", "sit", "bow")


@functools.lru_cache(maxsize=None)
def generated(family, seed):
    """(sample, joints) of one seed of a family (its body from its own stream)."""
    module = importlib.import_module(f"t2lm_jax.corpus.actions.{family}")
    body = Body.sample(np.random.default_rng([31, seed]))
    sample = module.generate(np.random.default_rng([17, seed]), body)
    return sample, realize(sample.track, body)


def other_families():
    """Every other family whose corpus and detector modules are there (others may be in progress)."""
    names = []
    for name in family_names():
        try:
            importlib.import_module(f"t2lm_jax.corpus.actions.{name}")
            importlib.import_module(f"t2lm_jax.eval.detectors.{name}")
        except ModuleNotFoundError:
            continue
        if name != FAMILY:
            names.append(name)
    return names


def spread(joints):
    """[T] ankles apart across the body (m; the clips face +z, x is the body's left)."""
    return np.abs(joints[:, L_ANKLE, 0] - joints[:, R_ANKLE, 0])


def lowest_foot(joints):
    """[T] the lowest foot point above the floor (m)."""
    return joints[:, [p for side in SIDES for p in FOOT_POINTS[side]], 1].min(axis=1)


def states_count(lemmas, words, count):
    """The caption says `count`: its number (words or digits) or a count phrase that is true of it."""
    text = " ".join(words)
    vague = {2: ("twice", "couple"), 3: ("few",)}.get(count, ("several",) if 4 <= count <= 6 else ())
    return (number_words(count) in text or str(count) in words or any(v in lemmas for v in vague))


def test_deterministic_lengths_and_params():
    attributes = spec(FAMILY).attributes
    counts = set()
    for seed in range(30):
        sample, joints = generated(FAMILY, seed)
        if seed < 6:
            again = action.generate(np.random.default_rng([17, seed]), Body.sample(np.random.default_rng([31, seed])))
            np.testing.assert_array_equal(sample.track.angles, again.track.angles)
            assert sample.params == again.params
        assert 41 <= len(joints) <= 196
        assert {k for k in sample.params if not k.startswith("_")} == set(attributes)
        assert 2 <= sample.params["count"] <= 8
        assert 0.8 <= sample.params["_cycle_s"] <= 1.3
        counts.add(sample.params["count"])
    assert len(counts) >= 6


def test_each_jack_spreads_the_feet_with_the_arms_overhead_and_flies():
    for seed in range(20):
        sample, joints = generated(FAMILY, seed)
        count = sample.params["count"]
        apart = spread(joints)
        stances = runs(apart > 0.4, 3)
        assert len(stances) == count  # the count is visible: one wide stance per jack
        wide = [(a + b) // 2 for a, b in stances]
        assert apart[:3].max() < 0.22 and apart[-3:].max() < 0.22  # feet together at both ends
        wrists = np.minimum(joints[:, L_WRIST, 1], joints[:, R_WRIST, 1]) - joints[:, HEAD, 1]
        for t in wide:
            assert wrists[t - 3: t + 4].max() > 0.15  # hands above the head at each wide stance
            hands = np.linalg.norm(joints[t, L_WRIST] - joints[t, R_WRIST])
            assert 0.1 < hands < 0.35  # nearly meeting, not clapping
        # the arms are down (hands below the shoulders) between jacks and at both ends
        assert wrists[:3].max() < -0.5 and wrists[-3:].max() < -0.5
        # two small flights per jack: both feet 4-12 cm off the floor
        low = lowest_foot(joints)
        flights = [t for t in find_peaks(low, 0.02, 4) if low[t] > 0.03]
        assert len(flights) == 2 * count
        assert 0.035 < low.max() < 0.13
        # about one jack per second
        assert 0.75 < np.mean(np.diff(wide)) / 20 < 1.35 if count > 1 else True


def test_counts_change_the_length_of_the_clip():
    by_count = {}
    for seed in range(40):
        sample, joints = generated(FAMILY, seed)
        by_count.setdefault(sample.params["count"], []).append(len(joints))
    means = [np.mean(by_count[c]) for c in sorted(by_count)]
    assert all(b > a for a, b in zip(means[:-1], means[1:]))


def test_feet_do_not_slide_while_planted_and_stay_above_the_floor():
    for seed in range(20):
        sample, joints = generated(FAMILY, seed)
        for index, side in enumerate(SIDES):
            planted = sample.track.planted[:, index] > 0.5
            both = planted[1:] & planted[:-1]
            points = joints[:, list(FOOT_POINTS[side])][:, :, [0, 2]]
            step = np.linalg.norm(np.diff(points, axis=0), axis=-1).max(axis=1)
            assert step[both].max() < 1e-6
        low = lowest_foot(joints)
        assert low.min() > -1e-6
        assert np.all(low[sample.track.planted.max(axis=1) > 0.5] < 1e-6)  # a planted foot is on the floor
        # no jumps between frames: the hands swing half a circle in half a second (peak ~6 m/s), the rest less
        speed = np.linalg.norm(np.diff(joints, axis=0), axis=-1) * 20
        assert speed[:, [L_WRIST, R_WRIST]].max() < 6.5
        assert np.delete(speed, [18, 19, L_WRIST, R_WRIST], axis=1).max() < 3.0


def test_captions_are_tagged_contain_a_keyword_and_state_the_count():
    for seed in range(20):
        sample, _ = generated(FAMILY, seed)
        captions = captions_for(sample, np.random.default_rng(seed))
        assert len({c.caption for c in captions}) == 6
        for caption in captions:
            lemmas = {token.split("/")[0] for token in caption.tokens}
            words = caption.caption.rstrip(".").replace(",", "").split()
            assert lemmas & action.KEYWORDS, caption.caption
            assert states_count(lemmas, words, sample.params["count"]), caption.caption
            assert caption.mirrored() == caption  # no side
        for gerund in action.gerunds(sample.params, np.random.default_rng(seed)):
            caption = tag(render(gerund, "phrase", np.random.default_rng(0)))
            lemmas = {token.split("/")[0] for token in caption.tokens}
            assert lemmas & action.KEYWORDS
            assert states_count(lemmas, caption.caption.rstrip(".").replace(",", "").split(), sample.params["count"])


def test_detector_finds_the_family_and_counts_the_jacks():
    found = 0
    for seed in SEEDS:
        sample, joints = generated(FAMILY, seed)
        detection = detector.detect(Kinematics.of(joints))
        found += detection.present and abs(detection.attributes["count"] - sample.params["count"]) <= 1
    assert found >= 0.95 * len(SEEDS)


def test_detector_does_not_fire_on_other_families():
    others = other_families()
    assert len(others) >= 10
    fired = {}
    for name in others:
        hits = sum(detector.detect(Kinematics.of(generated(name, seed)[1])).present for seed in OTHER_SEEDS)
        if hits:
            fired[name] = hits
    assert sum(fired.values()) <= 0.03 * len(OTHER_SEEDS) * len(others), fired
    assert all(hits <= 1 for hits in fired.values()), fired


def test_unrelated_detectors_do_not_fire_on_jumping_jacks():
    fired = {}
    names = [name for name in MUST_NOT_FIRE if name in other_families()]
    for seed in range(12):
        kin = Kinematics.of(generated(FAMILY, seed)[1])
        for name in names:
            if importlib.import_module(f"t2lm_jax.eval.detectors.{name}").detect(kin).present:
                fired[name] = fired.get(name, 0) + 1
    assert not fired, fired


def test_detector_rejects_jacks_without_arms_or_without_spreading():
    _, joints = generated(FAMILY, 3)
    arms_down = joints.copy()
    for wrist, elbow, shoulder in ((L_WRIST, 18, 16), (R_WRIST, 19, 17)):  # arms hang along the body
        for joint, drop in ((elbow, 0.26), (wrist, 0.52)):
            arms_down[:, joint] = arms_down[:, shoulder] - np.array([0.0, drop, 0.0])
    assert not detector.detect(Kinematics.of(arms_down)).present
    feet_together = joints.copy()
    for ankle, foot, sign in ((L_ANKLE, 10, 1.0), (R_ANKLE, 11, -1.0)):
        shift = (feet_together[:, ankle, 0] - sign * 0.08)[:, None]
        feet_together[:, [ankle, foot], 0] -= shift
    assert not detector.detect(Kinematics.of(feet_together)).present


def round_trip(joints):
    """Joints after HumanML3D's features and back (the numpy reference of `features_and_joints`, which
    agrees with it to 1e-6 m here and needs no compilation)."""
    skeleton = T2M_SKELETON
    features, _ = reference_humanml3d.process_file(
        joints, skeleton.raw_offsets, skeleton.kinematic_chains, skeleton.face_joints, skeleton.foot_left,
        skeleton.foot_right, skeleton.lower_legs, skeleton.target_offsets(), skeleton.contact_threshold)
    return reference_humanml3d.recover_from_ric(features, 22)


def test_detector_after_the_feature_round_trip():
    for seed in range(12):
        sample, joints = generated(FAMILY, seed)
        detection = detector.detect(Kinematics.of(round_trip(joints)))
        assert detection.present and abs(detection.attributes["count"] - sample.params["count"]) <= 1
