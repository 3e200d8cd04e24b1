"""The limp family (walking with a limp on the left or right leg): generator, captions and detector (fixed
seeds; the numbers measured are in the comments)."""

import functools

import numpy as np
import pytest

from t2lm_jax.corpus.actions import limp, registry
from t2lm_jax.corpus.body import ActionSample, Body, realize
from t2lm_jax.corpus.captions import captions_for
from t2lm_jax.corpus.phrasing import render, tag
from t2lm_jax.eval.detectors import detector
from t2lm_jax.eval.kinematics import Kinematics
from t2lm_jax.families import spec

FAMILY = "limp"
FEET = {"left": (7, 10), "right": (8, 11)}  # ankle, toe joints
OTHER = {"left": "right", "right": "left"}
FPS = 20


def body_for(seed):
    return Body.sample(np.random.default_rng([1000, seed]))


@functools.lru_cache(maxsize=None)
def sample(seed, leg=None):
    body = body_for(seed)
    rng = np.random.default_rng([7, seed])
    action = limp.generate(rng, body) if leg is None else limp.limp_with(rng, body, leg)
    return action, realize(action.track, body)


@functools.lru_cache(maxsize=None)
def other_samples(per_family=4):
    """A few motions of every other family (and more walks: a limp is a walk)."""
    out = {}
    for name, module in registry().items():
        if name == FAMILY:
            continue
        items = []
        for k in range(3 * per_family if name == "walk" else per_family):
            body = Body.sample(np.random.default_rng([77, k]))
            action = module.generate(np.random.default_rng([5, k]), body)
            items.append((action, realize(action.track, body)))
        out[name] = items
    return out


def foot_height(joints, side):
    return joints[:, list(FEET[side]), 1].min(axis=1)


def inner_stances(track, side):
    """Frames of each planted run of one foot that starts and ends inside the clip."""
    planted = (track.planted[:, ("left", "right").index(side)] > 0.5).astype(int)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], planted, [0]])))
    return [b - a for a, b in zip(edges[::2], edges[1::2]) if a > 0 and b < track.num_frames]


def test_deterministic_for_a_seed():
    body = body_for(3)
    a = limp.generate(np.random.default_rng(11), body)
    b = limp.generate(np.random.default_rng(11), body)
    assert a.params == b.params
    np.testing.assert_array_equal(a.track.angles, b.track.angles)
    np.testing.assert_array_equal(realize(a.track, body), realize(b.track, body))


def test_lengths_and_params_follow_the_spec():
    attributes = spec(FAMILY).attributes
    legs = set()
    for seed in range(20):
        action, joints = sample(seed)
        assert action.family == FAMILY
        assert 41 <= joints.shape[0] <= 196 and np.isfinite(joints).all()
        assert set(attributes) <= set(action.params)
        assert all(key in attributes or key.startswith("_") for key in action.params)
        assert action.params["leg"] in attributes["leg"] and spec(FAMILY).side_attribute == "leg"
        assert all(value is None or isinstance(value, (str, int, float, bool)) for value in action.params.values())
        legs.add(action.params["leg"])
    assert legs == {"left", "right"}


def test_feet_stay_planted_and_above_the_floor():
    for seed in range(10):
        action, joints = sample(seed)
        assert joints[..., 1].min() >= -1e-6  # no ground penetration
        planted = action.track.planted
        for index, side in enumerate(("left", "right")):
            both = (planted[1:, index] > 0.5) & (planted[:-1, index] > 0.5)
            moved = np.linalg.norm(np.diff(joints[:, FEET[side]][:, :, [0, 2]], axis=0), axis=-1)
            assert moved[both].max(initial=0.0) < 1e-3, (seed, side)  # no sliding
            assert foot_height(joints, side)[planted[:, index] > 0.5].max() < 0.01  # a planted foot is down


def test_a_slow_forward_walk_that_stops_smoothly():
    """Measured (10 seeds): 0.49-0.72 m/s over the middle half of the clip."""
    for seed in range(10):
        _, joints = sample(seed)
        displacement = joints[-1, 0, [0, 2]] - joints[0, 0, [0, 2]]
        assert displacement[1] > 1.0 and abs(displacement[0]) < 0.15, seed
        speed = np.linalg.norm(np.diff(joints[:, 0, [0, 2]], axis=0), axis=-1) * FPS
        quarter = len(speed) // 4
        assert 0.3 < speed[quarter: len(speed) - quarter].mean() < 0.9, seed
        joint_speed = np.linalg.norm(np.diff(joints, axis=0), axis=-1) * FPS
        assert joint_speed[:2].max() < 0.3 and joint_speed[-2:].max() < 0.3, seed


def planted_starts(track, side):
    """First frames of the planted runs of one foot."""
    planted = (track.planted[:, ("left", "right").index(side)] > 0.5).astype(int)
    return [int(t) for t in np.flatnonzero(np.diff(np.concatenate([[0], planted])) == 1)]


def trunk_lean_left(joints):
    """[T] sideways lean of the pelvis->neck line toward the person's left (degrees)."""
    across = joints[:, 1] - joints[:, 2]
    left = across / np.linalg.norm(across, axis=-1, keepdims=True)
    up = joints[:, 12] - joints[:, 0]
    return np.degrees(np.arctan2(np.sum(up * left, axis=-1), up[:, 1]))


def test_the_hurt_leg_changes_the_motion():
    """The hurt leg's stance is shorter than the sound one's (measured over 12 seeds: its planted frames
    0.36-0.5 of the sound leg's), the sound leg's step is shorter (by 5-23 cm, 0.6-0.9 of the hurt leg's) and
    the trunk leans toward the hurt leg while it stands alone (5.7-8.5 deg more than over the sound leg);
    swapping the leg swaps all three."""
    for seed in range(6):
        for leg in ("left", "right"):
            action, joints = sample(seed, leg)
            hurt = np.median(inner_stances(action.track, leg))
            sound = np.median(inner_stances(action.track, OTHER[leg]))
            assert hurt < 0.8 * sound, (seed, leg, hurt, sound)
            lean = trunk_lean_left(joints) * (1 if leg == "left" else -1)
            index = ("left", "right").index(leg)
            middle = np.zeros(len(joints), bool)  # away from the first and last steps
            middle[len(joints) // 4: 3 * len(joints) // 4] = True
            alone = (action.track.planted[:, index] > 0.5) & (action.track.planted[:, 1 - index] < 0.5) & middle
            other_alone = (action.track.planted[:, 1 - index] > 0.5) & (action.track.planted[:, index] < 0.5) & middle
            assert lean[alone].mean() > lean[other_alone].mean() + 3.0, (seed, leg)
            # step lengths: how far each foot lands ahead of the other (cruising: not the standing contacts,
            # the first step or the last two, which slow down to the stop)
            contacts = sorted((a, side, joints[a, FEET[side][0], 2]) for side in ("left", "right")
                              for a in planted_starts(action.track, side))[2:-2]
            ahead = {"left": [], "right": []}
            for (_, s0, z0), (_, s1, z1) in zip(contacts[:-1], contacts[1:]):
                if s0 != s1:
                    ahead[s1].append(z1 - z0)
            assert np.median(ahead[OTHER[leg]]) < np.median(ahead[leg]) - 0.03, (seed, leg, ahead)


def test_captions_are_valid_and_name_the_hurt_leg():
    for seed in range(20):
        action, _ = sample(seed)
        captions = captions_for(action, np.random.default_rng(seed))
        assert len(captions) == 6 and len({c.caption for c in captions}) == 6
        leg = action.params["leg"]
        for caption in captions:
            lemmas = {token.split("/")[0] for token in caption.tokens}
            assert lemmas & limp.KEYWORDS, caption.caption
            assert f"{leg} leg" in caption.caption and OTHER[leg] not in caption.caption, caption.caption


def test_mirrored_params_give_mirrored_captions():
    for seed in range(20):
        left = captions_for(ActionSample(FAMILY, {"leg": "left"}, None), np.random.default_rng(seed))
        right = captions_for(ActionSample(FAMILY, {"leg": "right"}, None), np.random.default_rng(seed))
        assert [caption.mirrored() for caption in left] == right


def test_every_template_tags_in_every_form():
    for leg in ("left", "right"):
        for seed in range(10):
            rng = np.random.default_rng(seed)
            templates = limp.phrasings({"leg": leg}, rng)
            for template in templates.sentences:
                for form in ("subject", "pronoun", "imperative"):
                    tag(render(template, form, rng))
            for template in templates.phrases:
                tag(render(template, "phrase", rng))


def test_gerunds_tag_and_name_the_leg():
    for leg in ("left", "right"):
        for seed in range(5):
            for gerund in limp.gerunds({"leg": leg}, np.random.default_rng(seed)):
                caption = tag(render(f"waves while {gerund}", "subject", np.random.default_rng(seed)))
                assert f"{leg} leg" in caption.caption


@functools.lru_cache(maxsize=None)
def detections(count=60):
    module = detector(FAMILY)
    return [(sample(seed)[0].params, module.detect(Kinematics.of(sample(seed)[1]))) for seed in range(count)]


def test_the_detector_finds_the_family_and_the_leg():
    """Measured on 60 seeds: 60/60 found with the right leg (also 60/60 after the HumanML3D feature round
    trip)."""
    hits = [d.present and d.attributes["leg"] == params["leg"] for params, d in detections()]
    assert np.mean(hits) >= 0.95, [d.summary for (_, d), hit in zip(detections(), hits) if not hit]
    for leg in ("left", "right"):  # per side too
        side = [hit for (params, _), hit in zip(detections(), hits) if params["leg"] == leg]
        assert side and np.mean(side) >= 0.9, leg


def test_the_detector_does_not_fire_on_other_families():
    """Measured: fires on none of 4 motions of each other family and none of 12 walks (none of 30 / 60)."""
    module = detector(FAMILY)
    fired = {name: sum(module.detect(Kinematics.of(joints)).present for _, joints in items)
             for name, items in other_samples().items()}
    assert max(fired.values()) <= 1, fired
    assert fired["walk"] == 0, fired
    assert sum(fired.values()) <= 0.03 * sum(len(items) for items in other_samples().values()), fired


def test_a_limp_is_a_walk():
    """The walk detector also finds a limp (a limp is a walk; measured 40/40), slow (below 1 m/s)."""
    module = detector("walk")
    found = [module.detect(Kinematics.of(sample(seed)[1])) for seed in range(10)]
    assert all(d.present and d.attributes["direction"] == "forward" for d in found), [d.summary for d in found]


@pytest.mark.parametrize("other", ["run", "hop", "skip", "march"])
def test_related_detectors_do_not_fire_on_limping(other):
    module = detector(other)
    fired = [seed for seed in range(20) if module.detect(Kinematics.of(sample(seed)[1])).present]
    assert not fired, (other, fired)
