"""The tiptoe family: its generator, captions and detector (t2lm_jax/corpus/FAMILIES.md)."""

import functools
import importlib

import numpy as np

from t2lm_jax.corpus.actions import tiptoe as action
from t2lm_jax.corpus.body import L_ANKLE, L_FOOT, PELVIS, R_ANKLE, R_FOOT, Body, realize
from t2lm_jax.corpus.captions import captions_for
from t2lm_jax.corpus.phrasing import number_words
from t2lm_jax.eval.detectors import tiptoe as detector
from t2lm_jax.eval.kinematics import Kinematics, count_peaks
from t2lm_jax.families import family_names, spec

FAMILY = "tiptoe"
SEEDS = range(60)
OTHER_SEEDS = 4  # samples of each other family
# The walk detector reads travel and steps, not heels: a walk on tiptoe is also a walk.
ALSO_FIRING = {"walk": "walk"}
FEET = ((L_ANKLE, L_FOOT), (R_ANKLE, R_FOOT))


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


def heel_up(joints):
    """[T, 2] how far each ankle is above its toe joint, beyond where the clip's first (flat) frame has it."""
    height = np.stack([joints[:, ankle, 1] - joints[:, toe, 1] for ankle, toe in FEET], -1)
    return height - height[:1]


def seeds_of(kind, count=8):
    return [seed for seed in range(80) if generated(FAMILY, seed)[0].params["kind"] == kind][:count]


def test_deterministic_lengths_and_params():
    attributes = spec(FAMILY).attributes
    counts = set()
    for seed in range(30):
        sample, joints = generated(FAMILY, seed)
        if seed < 5:
            again = action.generate(np.random.default_rng([17, seed]), Body.sample(np.random.default_rng([31, seed])))
            np.testing.assert_array_equal(sample.track.angles, again.track.angles)
            assert sample.params == again.params
        assert 41 <= len(joints) <= 196
        assert {k for k in sample.params if not k.startswith("_")} == set(attributes)
        assert sample.params["kind"] in attributes["kind"]
        if sample.params["kind"] == "walk":
            assert sample.params["count"] is None
        else:
            assert 1 <= sample.params["count"] <= 4
            counts.add(sample.params["count"])
    assert counts == {1, 2, 3, 4}


def test_toes_stay_put_on_the_floor_and_nothing_goes_under_it():
    for seed in range(20):
        _, joints = generated(FAMILY, seed)
        assert joints[:, :, 1].min() > -1e-6
        for _, toe in FEET:
            down = joints[:, toe, 1] < 1e-4
            both = down[1:] & down[:-1]
            assert np.abs(np.diff(joints[:, toe], axis=0)[both]).max() < 1e-3  # the toe does not slide


def test_a_tiptoe_walk_keeps_the_heels_up_travels_forward_and_slowly():
    for seed in seeds_of("walk"):
        sample, joints = generated(FAMILY, seed)
        rise = heel_up(joints)
        t = len(joints)
        middle = slice(int(0.25 * t), int(0.7 * t))
        assert rise[middle].min() > 0.03  # both heels up the whole middle of the walk, stance and swing
        assert np.abs(rise[-1]).max() < 1e-3  # and down again at the end
        travel = joints[-1, PELVIS, 2] - joints[0, PELVIS, 2]
        assert travel > 0.6 and abs(joints[-1, PELVIS, 0] - joints[0, PELVIS, 0]) < 0.1
        assert sample.params["_speed_mps"] < 0.7
        knee = np.degrees(np.arccos(np.clip(np.sum(
            (joints[middle, 1] - joints[middle, 4]) * (joints[middle, 7] - joints[middle, 4]), -1)
            / np.linalg.norm(joints[middle, 1] - joints[middle, 4], axis=-1)
            / np.linalg.norm(joints[middle, 7] - joints[middle, 4], axis=-1), -1, 1)))
        assert np.median(180 - knee) > 12  # knees soft


def test_a_walk_puts_the_heels_down():
    walk = importlib.import_module("t2lm_jax.corpus.actions.walk")
    body = Body.sample(np.random.default_rng(5))
    sample = walk.generate(np.random.default_rng(5), body)
    rise = heel_up(realize(sample.track, body))
    t = len(rise)
    assert rise[int(0.25 * t): int(0.7 * t)].min() < 0.005


def test_rises_count_and_stay_in_place():
    for seed in seeds_of("rise"):
        sample, joints = generated(FAMILY, seed)
        rise = heel_up(joints).mean(axis=1)
        assert count_peaks(rise, 0.03, 4) == sample.params["count"]
        assert rise.max() > 0.04
        assert np.linalg.norm(joints[:, PELVIS, [0, 2]] - joints[:1, PELVIS, [0, 2]], axis=-1).max() < 0.04
        pelvis = joints[:, PELVIS, 1] - joints[0, PELVIS, 1]
        assert pelvis.max() > 0.04 and np.abs(pelvis[[0, -1]]).max() < 1e-3


def test_captions_are_tagged_contain_a_keyword_and_the_count():
    for seed in range(20):
        sample, _ = generated(FAMILY, seed)
        captions = captions_for(sample, np.random.default_rng(seed))
        assert len({c.caption for c in captions}) == 6
        count = sample.params["count"]
        for caption in captions:
            lemmas = {token.split("/")[0] for token in caption.tokens}
            assert lemmas & action.KEYWORDS, caption.caption
            assert "left" not in lemmas and "right" not in lemmas
            if count is not None:
                words = {1: ("once", "one"), 2: ("twice", "two", "couple", "2")}.get(
                    count, (number_words(count), str(count), "few" if count == 3 else "several"))
                assert any(f" {w} " in f" {caption.caption[:-1]} " for w in words), caption.caption
            else:
                assert "forward" in lemmas or "ahead" in lemmas


def test_detector_finds_the_family_with_its_kind_and_count():
    found = 0
    for seed in SEEDS:
        sample, joints = generated(FAMILY, seed)
        detection = detector.detect(Kinematics.of(joints))
        want = {k: v for k, v in sample.params.items() if k in ("kind", "count") and v is not None}
        found += detection.present and detection.attributes == want
    assert found >= 0.95 * len(SEEDS)


def test_detector_does_not_fire_on_other_families():
    others = other_families()
    assert len(others) >= 10
    fired = {}
    for name in others:
        hits = sum(detector.detect(Kinematics.of(generated(name, seed)[1])).present for seed in range(OTHER_SEEDS))
        if hits:
            fired[name] = hits
    assert sum(fired.values()) <= 0.03 * OTHER_SEEDS * len(others), fired


def test_other_detectors_on_tiptoeing():
    fired = {}
    for seed in range(20):
        sample, joints = generated(FAMILY, seed)
        kin = Kinematics.of(joints)
        for name in other_families():
            if importlib.import_module(f"t2lm_jax.eval.detectors.{name}").detect(kin).present:
                assert ALSO_FIRING.get(name) == sample.params["kind"], (name, sample.params)
                fired[name] = fired.get(name, 0) + 1
    assert set(fired) <= set(ALSO_FIRING)


def test_detector_rejects_flat_feet():
    sample, joints = generated(FAMILY, seeds_of("walk", 1)[0])
    flat = joints.copy()
    rise = heel_up(joints)
    for (ankle, _), side in zip(FEET, range(2)):
        flat[:, ankle, 1] -= np.maximum(rise[:, side], 0.0)  # heels put down
    assert not detector.detect(Kinematics.of(flat)).present
