"""The swing family (a right-handed golf swing, tennis forehand or baseball bat swing): generator, captions and
detector (fixed seeds; the numbers measured are in the docstrings)."""

import functools

import numpy as np
import pytest

from t2lm_jax.corpus.actions import registry, swing
from t2lm_jax.corpus.body import ActionSample, Body, realize
from t2lm_jax.corpus.captions import captions_for
from t2lm_jax.corpus.phrasing import CaptionError, render, tag
from t2lm_jax.eval.detectors import detector
from t2lm_jax.eval.kinematics import Kinematics
from t2lm_jax.families import spec

FAMILY = "swing"
FEET = {"left": (7, 10), "right": (8, 11)}  # ankle, toe joints
PELVIS, L_HIP, R_HIP, L_KNEE, R_KNEE = 0, 1, 2, 4, 5
L_SHOULDER, R_SHOULDER, L_WRIST, R_WRIST = 16, 17, 20, 21
FPS = 20
SPORT_LEMMAS = {"golf": {"golf", "club", "golfer"}, "tennis": {"tennis", "forehand", "racket"},
                "baseball": {"baseball", "bat", "batter"}}
TWO_WORDS = {"twice", "two", "2", "couple"}


def body_for(seed):
    return Body.sample(np.random.default_rng([1000, seed]))


@functools.lru_cache(maxsize=None)
def sample(seed):
    body = body_for(seed)
    action = swing.generate(np.random.default_rng([7, seed]), body)
    return action, realize(action.track, body)


def samples_where(number, **wanted):
    found, seed = [], 0
    while len(found) < number:
        action, joints = sample(seed)
        if all(action.params[key] == value for key, value in wanted.items()):
            found.append((action, joints))
        seed += 1
    return found


@functools.lru_cache(maxsize=None)
def other_samples(per_family=3):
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


def facing(joints, left, right):
    """[T] degrees: where the line from the `right` to the `left` joint faces, seen from above (0: +z)."""
    across = joints[:, left] - joints[:, right]
    return np.degrees(np.unwrap(np.arctan2(-across[:, 2], across[:, 0])))


def test_deterministic_for_a_seed():
    body = body_for(3)
    a = swing.generate(np.random.default_rng(11), body)
    b = swing.generate(np.random.default_rng(11), body)
    assert a.params == b.params
    np.testing.assert_array_equal(realize(a.track, body), realize(b.track, body))
    c = swing.generate(np.random.default_rng(12), body)
    assert a.track.num_frames != c.track.num_frames or not np.array_equal(a.track.angles, c.track.angles)


def test_lengths_and_params_follow_the_spec():
    attributes = spec(FAMILY).attributes
    seen = set()
    for seed in range(40):
        action, joints = sample(seed)
        assert action.family == FAMILY and 41 <= len(joints) <= 196 and np.isfinite(joints).all()
        assert set(attributes) <= set(action.params)
        assert all(key in attributes or key.startswith("_") for key in action.params)
        assert action.params["sport"] in attributes["sport"]
        assert isinstance(action.params["count"], int) and 1 <= action.params["count"] <= 2
        assert len(action.params["_contact"]) == action.params["count"]
        seen.add((action.params["sport"], action.params["count"]))
    assert len(seen) == 6


def test_feet_stay_planted_while_the_pelvis_turns():
    """Both feet flat and fixed for the whole clip (the legs are solved around the turning pelvis)."""
    for seed in range(10):
        action, joints = sample(seed)
        assert joints[..., 1].min() >= -1e-6 and action.track.planted.min() == 1.0
        for side in ("left", "right"):
            moved = np.linalg.norm(np.diff(joints[:, FEET[side]], axis=0), axis=-1)
            assert moved.max() < 1e-3, (seed, side)  # no sliding, no lifting
        speed = np.linalg.norm(np.diff(joints, axis=0), axis=-1) * FPS
        assert speed[:2].max() < 0.1 and speed[-2:].max() < 0.1, seed
        assert speed.max() < 16.0  # the hands peak at 7.5-14 m/s (a bat's or club's grip moves that fast)


def test_the_shoulders_turn_past_the_hips_and_fast():
    """Measured on 30 seeds: the hips turn over 61-78 deg, the shoulders over 121-179 deg (shoulders against hips
    over 61-105 deg), the shoulders turning at 430-740 deg/s at the fastest; the body ends facing forward."""
    for seed in range(20):
        action, joints = sample(seed)
        hips, shoulders = facing(joints, L_HIP, R_HIP), facing(joints, L_SHOULDER, R_SHOULDER)
        assert 45 < np.ptp(hips) < 100, (action.params, np.ptp(hips))
        assert np.ptp(shoulders - hips) > 55, (action.params, np.ptp(shoulders - hips))
        assert np.abs(np.diff(shoulders)).max() * FPS > 350
        assert abs(shoulders[-1] - shoulders[0]) < 5 and abs(hips[-1] - hips[0]) < 5
        # right-handed: the fastest turn is to the left (toward the target)
        assert np.diff(shoulders).max() > -np.diff(shoulders).min()


def test_the_sport_sets_the_grip_and_the_height_of_the_sweep():
    """At contact (measured on 30 seeds): golf and baseball hands together (wrists 0.02-0.09 m apart), tennis
    apart (0.58-0.67 m); the lowest wrist is below the standing pelvis height in golf (0.77-0.85 of it) and above
    it in baseball (1.18-1.31) and tennis (1.06-1.11)."""
    for sport in ("golf", "tennis", "baseball"):
        for action, joints in samples_where(6, sport=sport):
            pelvis = joints[0, PELVIS, 1]
            for contact in action.params["_contact"]:
                apart = np.linalg.norm(joints[contact, L_WRIST] - joints[contact, R_WRIST])
                low = min(joints[contact, L_WRIST, 1], joints[contact, R_WRIST, 1]) / pelvis
                assert (apart > 0.35) == (sport == "tennis"), (action.params, apart)
                assert (low < 1.0) == (sport == "golf"), (action.params, low)


def test_golf_bends_over_the_ball_and_stands_up_at_the_finish():
    for action, joints in samples_where(4, sport="golf"):
        lean = joints[:, 12, 2] - joints[:, PELVIS, 2]  # neck ahead of the pelvis
        contact = action.params["_contact"][0]
        assert lean[contact] > 0.25 and lean[0] < 0.1 and lean[-1] < 0.1, action.params


def test_count_is_the_number_of_swings():
    for count in (1, 2):
        for action, joints in samples_where(4, count=count):
            turning = np.diff(facing(joints, L_SHOULDER, R_SHOULDER)) * FPS
            fast = turning > 300
            assert int(np.sum(fast[1:] & ~fast[:-1]) + fast[0]) == count, action.params


def test_captions_are_valid_and_state_sport_and_count():
    for seed in range(20):
        action, _ = sample(seed)
        captions = captions_for(action, np.random.default_rng(seed))
        assert len(captions) == 6 and len({c.caption for c in captions}) == 6
        sport, count = action.params["sport"], action.params["count"]
        for caption in captions:
            lemmas = {token.split("/")[0] for token in caption.tokens}
            assert lemmas & swing.KEYWORDS, caption.caption
            assert lemmas & SPORT_LEMMAS[sport], caption.caption
            assert not any(lemmas & SPORT_LEMMAS[other] for other in SPORT_LEMMAS if other != sport), caption.caption
            words = set(caption.caption.rstrip(".").replace(",", "").split())
            assert (count == 2) == bool(words & TWO_WORDS), caption.caption


def test_every_template_and_gerund_tags_in_every_form():
    for sport in ("golf", "tennis", "baseball"):
        for count in (1, 2):
            params = {"sport": sport, "count": count}
            for seed in range(3):
                rng = np.random.default_rng(seed)
                templates = swing.phrasings(params, rng)
                assert len(templates.sentences) >= 6 and templates.phrases
                for template in templates.sentences:
                    for form in ("subject", "pronoun", "imperative"):
                        tag(render(template, form, rng))
                for template in templates.phrases:
                    tag(render(template, "phrase", rng))
                for gerund in swing.gerunds(params, rng):
                    tag(render(gerund, "phrase", rng))


def test_bad_params_are_rejected_by_the_phrasings():
    for params in ({"sport": "cricket", "count": 1}, {"sport": "golf", "count": 0}, {"sport": "golf", "count": 3},
                   {"count": 1}):
        with pytest.raises(CaptionError):
            captions_for(ActionSample(FAMILY, params, None), np.random.default_rng(0))


def test_the_detector_finds_the_family_with_its_attributes():
    """Measured on 60 seeds: 60/60 with the right sport and count, raw and after the HumanML3D feature round
    trip."""
    module = detector(FAMILY)
    results = [(sample(seed)[0].params, module.detect(Kinematics.of(sample(seed)[1]))) for seed in range(60)]
    hits = [d.present and d.attributes == {"sport": p["sport"], "count": p["count"]} for p, d in results]
    assert np.mean(hits) >= 0.95, [(p, d.summary) for (p, d), hit in zip(results, hits) if not hit]


def test_the_detector_does_not_fire_on_other_families():
    """Measured: none of 10 motions of any other family (a throw or a punch turns the trunk on still hips, a turn
    in place turns hips and shoulders together, stepping)."""
    module = detector(FAMILY)
    fired = {name: sum(module.detect(Kinematics.of(joints)).present for _, joints in items)
             for name, items in other_samples().items()}
    assert max(fired.values()) <= 1, fired
    assert sum(fired.values()) <= 0.03 * sum(len(items) for items in other_samples().values()), fired
