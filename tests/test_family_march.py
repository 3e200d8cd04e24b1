"""The march family (marching in place, high knees): generator, captions and detector (fixed seeds; the
numbers measured are in the comments)."""

import functools

import numpy as np
import pytest

from t2lm_jax.corpus.actions import march, registry
from t2lm_jax.corpus.body import ActionSample, Body, realize
from t2lm_jax.corpus.captions import captions_for
from t2lm_jax.corpus.phrasing import render, tag
from t2lm_jax.eval.detectors import detector
from t2lm_jax.eval.kinematics import Kinematics
from t2lm_jax.families import spec

FAMILY = "march"
FEET = {"left": (7, 10), "right": (8, 11)}  # ankle, toe joints
FPS = 20


def body_for(seed):
    return Body.sample(np.random.default_rng([1000, seed]))


@functools.lru_cache(maxsize=None)
def sample(seed, style=None):
    body = body_for(seed)
    rng = np.random.default_rng([7, seed])
    action = march.generate(rng, body) if style is None else march.march_with(rng, body, style)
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


def test_deterministic_for_a_seed():
    body = body_for(3)
    a = march.generate(np.random.default_rng(11), body)
    b = march.generate(np.random.default_rng(11), body)
    assert a.params == b.params
    np.testing.assert_array_equal(a.track.angles, b.track.angles)
    np.testing.assert_array_equal(realize(a.track, body), realize(b.track, body))


def test_lengths_and_params_follow_the_spec():
    attributes = spec(FAMILY).attributes
    styles = set()
    for seed in range(20):
        action, joints = sample(seed)
        assert action.family == FAMILY
        assert 41 <= joints.shape[0] <= 196 and np.isfinite(joints).all()
        assert set(attributes) <= set(action.params)
        assert all(key in attributes or key.startswith("_") for key in action.params)
        assert action.params["style"] in attributes["style"]
        assert all(value is None or isinstance(value, (str, int, float, bool)) for value in action.params.values())
        styles.add(action.params["style"])
    assert styles == {"march", "high_knees"}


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


def test_in_place_with_a_smooth_start_and_stop():
    for seed in range(10):
        _, joints = sample(seed)
        assert np.linalg.norm(joints[-1, 0, [0, 2]] - joints[0, 0, [0, 2]]) < 0.05  # no travel
        assert np.abs(joints[:, 0, [0, 2]] - joints[0, 0, [0, 2]]).max() < 0.08  # sway only
        speed = np.linalg.norm(np.diff(joints, axis=0), axis=-1) * FPS
        assert speed[:2].max() < 0.3 and speed[-2:].max() < 0.3, seed


def _lift_stats(joints):
    """(highest foot lift in m, lifts per second, frames with both feet off the floor)."""
    heights = np.stack([foot_height(joints, side) for side in ("left", "right")], -1)
    up = heights > 0.05
    lifts = sum(int(np.sum(np.diff(up[:, i].astype(int)) == 1)) for i in range(2))
    active = np.flatnonzero(up.any(axis=1))
    seconds = (active[-1] - active[0]) / FPS
    return float(heights.max()), lifts / seconds, int(np.sum(heights.min(axis=1) > 0.02))


def test_the_style_changes_the_motion():
    """High knees lift the feet higher, faster and with flights; marching keeps a foot down.
    Measured (6 seeds): march lifts the feet 0.24-0.36 m at 1.8-2.3 lifts/s without flight frames; high knees
    0.42-0.51 m at 2.5-3.0 lifts/s with 6-20 flight frames."""
    for seed in range(6):
        walk_height, walk_rate, walk_flight = _lift_stats(sample(seed, "march")[1])
        run_height, run_rate, run_flight = _lift_stats(sample(seed, "high_knees")[1])
        assert 0.15 < walk_height < run_height, seed
        assert walk_rate * 1.15 < run_rate, seed
        assert walk_flight == 0 and run_flight > 0, seed


def test_both_legs_lift_in_turn():
    for seed in range(6):
        action, joints = sample(seed)
        for side in ("left", "right"):
            assert foot_height(joints, side).max() > 0.15
        # the knee comes up in front: the knee well ahead of the hip at the highest lift
        for hip, knee in ((1, 4), (2, 5)):
            ahead = joints[:, knee, 2] - joints[:, hip, 2]
            assert ahead.max() > 0.25, seed


def test_captions_are_valid_and_state_the_style():
    keywords = march.KEYWORDS
    for seed in range(20):
        action, _ = sample(seed)
        captions = captions_for(action, np.random.default_rng(seed))
        assert len(captions) == 6 and len({c.caption for c in captions}) == 6
        for caption in captions:
            lemmas = {token.split("/")[0] for token in caption.tokens}
            assert lemmas & keywords, caption.caption
            text = caption.caption
            if action.params["style"] == "march":
                assert "march" in text or "knee" in text, text
                assert not any(word in text for word in ("jog", "run", "high knees")), text
            else:
                assert "high knees" in text or ("knees" in text and ("jog" in text or "run" in text)), text
                assert "march" not in text, text


def test_every_template_tags_in_every_form():
    for style in ("march", "high_knees"):
        for seed in range(10):
            rng = np.random.default_rng(seed)
            templates = march.phrasings({"style": style}, rng)
            for template in templates.sentences:
                for form in ("subject", "pronoun", "imperative"):
                    tag(render(template, form, rng))
            for template in templates.phrases:
                tag(render(template, "phrase", rng))


def test_gerunds_tag():
    for style in ("march", "high_knees"):
        for seed in range(5):
            for gerund in march.gerunds({"style": style}, np.random.default_rng(seed)):
                tag(render(f"waves while {gerund}", "subject", np.random.default_rng(seed)))
                assert "{subj}" not in gerund


@functools.lru_cache(maxsize=None)
def detections(count=60):
    module = detector(FAMILY)
    return [(sample(seed)[0].params, module.detect(Kinematics.of(sample(seed)[1]))) for seed in range(count)]


def test_the_detector_finds_the_family_and_its_style():
    """Measured on 60 seeds: 60/60 found with the right style (also 60/60 after the HumanML3D feature
    round trip)."""
    hits = [d.present and d.attributes["style"] == params["style"] for params, d in detections()]
    assert np.mean(hits) >= 0.95, [d.summary for (_, d), hit in zip(detections(), hits) if not hit]


def test_the_detector_does_not_fire_on_other_families():
    """Measured: fires on none of 4 motions of each other family (none of 30 either)."""
    module = detector(FAMILY)
    fired = {name: sum(module.detect(Kinematics.of(joints)).present for _, joints in items)
             for name, items in other_samples().items()}
    assert max(fired.values()) <= 1, fired
    assert sum(fired.values()) <= 0.03 * sum(len(items) for items in other_samples().values()), fired


@pytest.mark.parametrize("other", ["walk", "run", "hop", "jump", "kick", "turn", "side_step"])
def test_related_detectors_do_not_fire_on_marching(other):
    """Marching in place is not a walk or a run (they travel), not a hop (both feet lift), not a jump (the feet
    leave in turn), not a kick (the foot stays under the knee) and not a turn or a side step."""
    module = detector(other)
    fired = [seed for seed in range(20) if module.detect(Kinematics.of(sample(seed)[1])).present]
    assert not fired, (other, fired)


def test_a_march_sample_without_style_is_rejected_by_the_phrasings():
    from t2lm_jax.corpus.phrasing import CaptionError

    with pytest.raises(CaptionError):
        captions_for(ActionSample(FAMILY, {"style": "shuffle"}, None), np.random.default_rng(0))
