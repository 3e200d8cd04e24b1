"""The tiptoe family beyond the contract of tests/test_family_contract.py: toes stay put on the floor, a tiptoe
walk keeps the heels up, rises count and stay in place, the captions state the count, the walk detector fires on
tiptoe walks only, the detector rejects flat feet."""

import importlib

import numpy as np
from family_samples import generated

from t2lm_jax.corpus.body import L_ANKLE, L_FOOT, PELVIS, R_ANKLE, R_FOOT, Body, realize
from t2lm_jax.corpus.captions import captions_for
from t2lm_jax.corpus.phrasing import number_words
from t2lm_jax.eval.detectors import detector
from t2lm_jax.eval.detectors import tiptoe as tiptoe_detector
from t2lm_jax.eval.kinematics import Kinematics, count_peaks

FAMILY = "tiptoe"
FEET = ((L_ANKLE, L_FOOT), (R_ANKLE, R_FOOT))


def heel_up(joints):
    """[T, 2] how far each ankle is above its toe joint, beyond where the clip's first (flat) frame has it."""
    height = np.stack([joints[:, ankle, 1] - joints[:, toe, 1] for ankle, toe in FEET], -1)
    return height - height[:1]


def seeds_of(kind, count=8):
    return [seed for seed in range(80) if generated(FAMILY, seed)[0].params["kind"] == kind][:count]


def test_a_walk_has_no_count_and_rises_count_one_to_four():
    counts = set()
    for seed in range(30):
        sample, _ = generated(FAMILY, seed)
        if sample.params["kind"] == "walk":
            assert sample.params["count"] is None
        else:
            assert 1 <= sample.params["count"] <= 4
            counts.add(sample.params["count"])
    assert counts == {1, 2, 3, 4}


def test_toes_on_the_floor_stay_put():
    for seed in range(20):
        _, joints = generated(FAMILY, seed)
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


def test_captions_state_the_count_or_the_way():
    for seed in range(20):
        sample, _ = generated(FAMILY, seed)
        count = sample.params["count"]
        for caption in captions_for(sample, np.random.default_rng(seed)):
            lemmas = {token.split("/")[0] for token in caption.tokens}
            assert "left" not in lemmas and "right" not in lemmas
            if count is not None:
                words = {1: ("once", "one"), 2: ("twice", "two", "couple", "2")}.get(
                    count, (number_words(count), str(count), "few" if count == 3 else "several"))
                assert any(f" {w} " in f" {caption.caption[:-1]} " for w in words), caption.caption
            else:
                assert "forward" in lemmas or "ahead" in lemmas


def test_the_walk_detector_fires_on_tiptoe_walks_only():
    """It reads travel and steps, not heels: a walk on tiptoe is also a walk; rising on the toes is not."""
    walk = detector("walk")
    for seed in range(20):
        sample, joints = generated(FAMILY, seed)
        assert walk.detect(Kinematics.of(joints)).present == (sample.params["kind"] == "walk"), sample.params


def test_detector_rejects_flat_feet():
    sample, joints = generated(FAMILY, seeds_of("walk", 1)[0])
    flat = joints.copy()
    rise = heel_up(joints)
    for (ankle, _), side in zip(FEET, range(2)):
        flat[:, ankle, 1] -= np.maximum(rise[:, side], 0.0)  # heels put down
    assert not tiptoe_detector.detect(Kinematics.of(flat)).present
