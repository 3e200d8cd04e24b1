"""The skip family (skipping forward, slow or fast): generator, captions and detector (fixed seeds; the
numbers measured are in the comments)."""

import functools

import numpy as np
import pytest

from t2lm_jax.corpus.actions import registry, skip
from t2lm_jax.corpus.body import Body, realize
from t2lm_jax.corpus.captions import captions_for
from t2lm_jax.corpus.phrasing import render, tag
from t2lm_jax.eval.detectors import detector
from t2lm_jax.eval.kinematics import Kinematics
from t2lm_jax.families import spec

FAMILY = "skip"
FEET = {"left": (7, 10), "right": (8, 11)}  # ankle, toe joints
FPS = 20


def body_for(seed):
    return Body.sample(np.random.default_rng([1000, seed]))


@functools.lru_cache(maxsize=None)
def sample(seed, speed=None):
    body = body_for(seed)
    rng = np.random.default_rng([7, seed])
    action = skip.generate(rng, body) if speed is None else skip.skip_with(rng, body, speed)
    return action, realize(action.track, body)


@functools.lru_cache(maxsize=None)
def other_samples(per_family=4):
    """A few motions of every other family."""
    out = {}
    for name, module in registry().items():
        if name == FAMILY:
            continue
        items = []
        for k in range(per_family):
            body = Body.sample(np.random.default_rng([77, k]))
            action = module.generate(np.random.default_rng([5, k]), body)
            items.append((action, realize(action.track, body)))
        out[name] = items
    return out


def foot_height(joints, side):
    return joints[:, list(FEET[side]), 1].min(axis=1)


def contact_order(track):
    """The feet of the planted runs of the track, in the order they start (the standing feet at the start:
    the one that leaves first comes first)."""
    events = []
    for index, side in enumerate(("left", "right")):
        edges = np.flatnonzero(np.diff(np.concatenate([[0], (track.planted[:, index] > 0.5).astype(int), [0]])))
        events += [(int(a), int(b), side) for a, b in zip(edges[::2], edges[1::2])]
    return [side for _, _, side in sorted(events)]


def test_deterministic_for_a_seed():
    body = body_for(3)
    a = skip.generate(np.random.default_rng(11), body)
    b = skip.generate(np.random.default_rng(11), body)
    assert a.params == b.params
    np.testing.assert_array_equal(a.track.angles, b.track.angles)
    np.testing.assert_array_equal(realize(a.track, body), realize(b.track, body))


def test_lengths_and_params_follow_the_spec():
    attributes = spec(FAMILY).attributes
    speeds = set()
    for seed in range(20):
        action, joints = sample(seed)
        assert action.family == FAMILY
        assert 41 <= joints.shape[0] <= 196 and np.isfinite(joints).all()
        assert set(attributes) <= set(action.params)
        assert all(key in attributes or key.startswith("_") for key in action.params)
        assert action.params["speed"] in attributes["speed"]
        assert all(value is None or isinstance(value, (str, int, float, bool)) for value in action.params.values())
        speeds.add(action.params["speed"])
    assert speeds == {"slow", "fast"}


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


def test_each_foot_steps_then_hops():
    """Contacts come in pairs per foot (step, hop): L L R R ... after the leading step, never three in a row,
    with flights (both feet up) between a step and its hop."""
    for seed in range(10):
        action, joints = sample(seed)
        order = contact_order(action.track)
        pairs = sum(a == b for a, b in zip(order[:-1], order[1:]))
        triples = sum(a == b == c for a, b, c in zip(order[:-2], order[1:-1], order[2:]))
        assert pairs >= action.params["_skips"] and triples == 0, (seed, order)
        airborne = np.minimum(foot_height(joints, "left"), foot_height(joints, "right")) > 0.02
        flights = np.sum(np.diff(airborne.astype(int)) == 1)
        assert flights >= action.params["_skips"], seed


def test_travels_forward_straight_and_stops_smoothly():
    for seed in range(10):
        _, joints = sample(seed)
        displacement = joints[-1, 0, [0, 2]] - joints[0, 0, [0, 2]]
        assert displacement[1] > 1.5 and abs(displacement[0]) < 0.1, seed  # forward (+z), no drift
        speed = np.linalg.norm(np.diff(joints, axis=0), axis=-1) * FPS
        assert speed[:2].max() < 0.3 and speed[-2:].max() < 0.3, seed


def middle_speed(joints):
    speed = np.linalg.norm(np.diff(joints[:, 0, [0, 2]], axis=0), axis=-1) * FPS
    quarter = len(speed) // 4
    return float(speed[quarter: len(speed) - quarter].mean())


def test_the_speed_changes_the_motion():
    """Measured (6 seeds, middle half of the clip): slow 0.96-1.18 m/s, fast 1.46-1.72 m/s (and 1.5-1.7
    against 1.8-2.0 step-hops per second)."""
    for seed in range(6):
        slow, fast = sample(seed, "slow")[1], sample(seed, "fast")[1]
        assert middle_speed(slow) * 1.15 < middle_speed(fast), seed
        assert middle_speed(fast) < 1.95 * body_for(seed).leg_length / 0.821  # below a run's speed


def test_captions_are_valid_and_state_the_speed():
    words = {"slow": ("slow", "easy", "leisurely", "gently"), "fast": ("quick", "fast", "brisk")}
    for seed in range(20):
        action, _ = sample(seed)
        captions = captions_for(action, np.random.default_rng(seed))
        assert len(captions) == 6 and len({c.caption for c in captions}) == 6
        for caption in captions:
            lemmas = {token.split("/")[0] for token in caption.tokens}
            assert lemmas & skip.KEYWORDS, caption.caption
            speed = action.params["speed"]
            other = "fast" if speed == "slow" else "slow"
            assert any(word in caption.caption for word in words[speed]), caption.caption
            assert not any(word in caption.caption for word in words[other]), caption.caption


def test_every_template_tags_in_every_form():
    for speed in ("slow", "fast"):
        for seed in range(10):
            rng = np.random.default_rng(seed)
            templates = skip.phrasings({"speed": speed}, rng)
            for template in templates.sentences:
                for form in ("subject", "pronoun", "imperative"):
                    tag(render(template, form, rng))
            for template in templates.phrases:
                tag(render(template, "phrase", rng))


def test_gerunds_tag():
    for speed in ("slow", "fast"):
        for seed in range(5):
            for gerund in skip.gerunds({"speed": speed}, np.random.default_rng(seed)):
                tag(render(f"waves while {gerund}", "subject", np.random.default_rng(seed)))
                assert "{subj}" not in gerund


@functools.lru_cache(maxsize=None)
def detections(count=60):
    module = detector(FAMILY)
    return [(sample(seed)[0].params, module.detect(Kinematics.of(sample(seed)[1]))) for seed in range(count)]


def test_the_detector_finds_the_family_and_its_speed():
    """Measured on 60 seeds: 60/60 found with the right speed (also 60/60 after the HumanML3D feature
    round trip)."""
    hits = [d.present and (d.attributes["speed"] == params["speed"] or params["speed"] in d.accepts["speed"])
            for params, d in detections()]
    assert np.mean(hits) >= 0.95, [d.summary for (_, d), hit in zip(detections(), hits) if not hit]


def test_the_detector_does_not_fire_on_other_families():
    """Measured: fires on none of 4 motions of each other family (none of 30 either)."""
    module = detector(FAMILY)
    fired = {name: sum(module.detect(Kinematics.of(joints)).present for _, joints in items)
             for name, items in other_samples().items()}
    assert max(fired.values()) <= 1, fired
    assert sum(fired.values()) <= 0.03 * sum(len(items) for items in other_samples().values()), fired


@pytest.mark.parametrize("other", ["walk", "run", "hop", "jump"])
def test_related_detectors_do_not_fire_on_skipping(other):
    """A skip is not a walk (it has flights), not a run (slower, and each foot lands twice), not a hop (both
    feet take turns) and not a jump (the feet leave one at a time)."""
    module = detector(other)
    fired = [seed for seed in range(20) if module.detect(Kinematics.of(sample(seed)[1])).present]
    assert not fired, (other, fired)
