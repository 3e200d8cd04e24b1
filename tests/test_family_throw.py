"""The throw family (a ball thrown overarm or underarm with one hand): generator, captions and detector (fixed
seeds; the numbers measured are in the docstrings)."""

import functools

import numpy as np
import pytest

from t2lm_jax.corpus.actions import registry, throw
from t2lm_jax.corpus.body import ActionSample, Body, realize
from t2lm_jax.corpus.captions import captions_for
from t2lm_jax.corpus.compose import compose
from t2lm_jax.corpus.phrasing import CaptionError, render, tag
from t2lm_jax.eval.detectors import detector
from t2lm_jax.eval.kinematics import Kinematics, find_peaks
from t2lm_jax.families import spec

FAMILY = "throw"
FEET = {"left": (7, 10), "right": (8, 11)}  # ankle, toe joints
LEG_JOINTS = [1, 2, 4, 5, 7, 8, 10, 11]
SHOULDER = {"left": 16, "right": 17}
WRIST = {"left": 20, "right": 21}
OTHER = {"left": "right", "right": "left"}
FPS = 20
TWO_WORDS = {"twice", "two", "2", "couple"}
OVERARM_WORDS = {"overarm", "overhand", "hurls", "hurl", "hurling", "flings", "fling", "head", "hard"}
UNDERARM_WORDS = {"underarm", "underhand", "lobs", "lob", "hip", "gently"}


def body_for(seed):
    return Body.sample(np.random.default_rng([1000, seed]))


@functools.lru_cache(maxsize=None)
def sample(seed):
    body = body_for(seed)
    action = throw.generate(np.random.default_rng([7, seed]), body)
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


def wrist_from_shoulder(joints, side):
    """[T, 3] (outward, up, forward) of the wrist from its shoulder; the clip faces +z (x is the left)."""
    vector = joints[:, WRIST[side]] - joints[:, SHOULDER[side]]
    return vector * np.array([1.0 if side == "left" else -1.0, 1.0, 1.0])


def test_deterministic_for_a_seed():
    body = body_for(3)
    a = throw.generate(np.random.default_rng(11), body)
    b = throw.generate(np.random.default_rng(11), body)
    assert a.params == b.params
    np.testing.assert_array_equal(realize(a.track, body), realize(b.track, body))
    c = throw.generate(np.random.default_rng(12), body)
    assert a.track.num_frames != c.track.num_frames or not np.array_equal(a.track.angles, c.track.angles)


def test_lengths_and_params_follow_the_spec():
    attributes = spec(FAMILY).attributes
    seen = set()
    for seed in range(40):
        action, joints = sample(seed)
        assert action.family == FAMILY and 41 <= len(joints) <= 196 and np.isfinite(joints).all()
        assert set(attributes) <= set(action.params)
        assert all(key in attributes or key.startswith("_") for key in action.params)
        assert action.params["hand"] in attributes["hand"] and action.params["style"] in attributes["style"]
        assert isinstance(action.params["count"], int) and 1 <= action.params["count"] <= 2
        assert len(action.params["_release"]) == action.params["count"]
        seen.add((action.params["hand"], action.params["style"], action.params["count"]))
    assert len(seen) == 8  # every combination turns up


def test_feet_planted_legs_at_rest_calm_ends():
    for seed in range(10):
        action, joints = sample(seed)
        assert joints[..., 1].min() >= -1e-6 and action.track.planted.min() == 1.0
        for side in ("left", "right"):
            moved = np.linalg.norm(np.diff(joints[:, FEET[side]][:, :, [0, 2]], axis=0), axis=-1)
            assert moved.max() < 1e-3, (seed, side)  # no sliding
        assert np.abs(action.track.angles[:, LEG_JOINTS]).max() == 0.0  # the legs are the lower action's
        speed = np.linalg.norm(np.diff(joints, axis=0), axis=-1) * FPS
        assert speed[:2].max() < 0.1 and speed[-2:].max() < 0.1, seed
        assert speed.max() < 14.0  # a casual throw's hand peaks at ~8-11 m/s


def test_the_throwing_hand_winds_up_behind_and_whips_forward_fast():
    """Measured on 12 seeds per hand: the throwing wrist peaks at 4-9.5 m/s (raw joints; underarm tosses are the
    slower ones), at least twice as fast as the other wrist (which the trunk's turn carries along at up to ~4
    m/s); it is 0.25-0.46 m behind the shoulder in the wind-up and 0.44-0.58 m ahead of it after the release."""
    for hand in ("left", "right"):
        for action, joints in samples_where(12, hand=hand):
            speed = {side: np.linalg.norm(np.diff(joints[:, WRIST[side]], axis=0), axis=-1).max() * FPS
                     for side in ("left", "right")}
            assert speed[hand] > 3.5 and speed[hand] > 1.8 * speed[OTHER[hand]], (action.params, speed)
            forward = wrist_from_shoulder(joints, hand)[:, 2]
            release = action.params["_release"][0]
            assert forward[max(release - 25, 0): release].min() < -0.2, action.params
            assert forward[release: release + 8].max() > 0.38, action.params


def test_overarm_releases_above_the_shoulder_and_underarm_below():
    """Wrist height over the shoulder at the release (measured on 20 seeds each): overarm +0.20..+0.34 m (head
    height), underarm -0.36..-0.15 m (hip to chest height)."""
    for style, low, high in (("overarm", 0.12, 0.45), ("underarm", -0.45, -0.12)):
        for action, joints in samples_where(10, style=style):
            hand = action.params["hand"]
            for release in action.params["_release"]:
                height = wrist_from_shoulder(joints, hand)[release, 1]
                assert low < height < high, (action.params, height)


def test_count_is_the_number_of_whips():
    """Peaks of the wrist's forward speed (relative to the shoulder) above 3 m/s: one per throw."""
    for count in (1, 2):
        for action, joints in samples_where(6, count=count):
            forward = np.diff(wrist_from_shoulder(joints, action.params["hand"])[:, 2]) * FPS
            peaks = [t for t in find_peaks(forward, 1.0, 10) if forward[t] > 3.0]
            assert len(peaks) == count, (action.params, peaks)


def test_captions_are_valid_and_state_hand_style_and_count():
    for seed in range(20):
        action, _ = sample(seed)
        captions = captions_for(action, np.random.default_rng(seed))
        assert len(captions) == 6 and len({c.caption for c in captions}) == 6
        hand, style, count = action.params["hand"], action.params["style"], action.params["count"]
        for caption in captions:
            lemmas = {token.split("/")[0] for token in caption.tokens}
            assert lemmas & throw.KEYWORDS, caption.caption
            words = set(caption.caption.rstrip(".").replace(",", "").split())
            assert hand in words and OTHER[hand] not in words, caption.caption
            assert (count == 2) == bool(words & TWO_WORDS), caption.caption
            wrong = UNDERARM_WORDS if style == "overarm" else OVERARM_WORDS
            assert not words & wrong, caption.caption


def test_every_template_and_gerund_tags_in_every_form():
    for hand in ("left", "right"):
        for style in ("overarm", "underarm"):
            for count in (1, 2):
                params = {"hand": hand, "style": style, "count": count}
                for seed in range(3):
                    rng = np.random.default_rng(seed)
                    templates = throw.phrasings(params, rng)
                    assert len(templates.sentences) >= 6 and templates.phrases
                    for template in templates.sentences:
                        for form in ("subject", "pronoun", "imperative"):
                            tag(render(template, form, rng))
                    for template in templates.phrases:
                        tag(render(template, "phrase", rng))
                    for gerund in throw.gerunds(params, rng):
                        tag(render(f"walks forward while {gerund}", "subject", rng))
                        tag(render(f"walking forward while {gerund}", "phrase", rng))


def test_mirrored_params_give_mirrored_captions():
    for seed in range(10):
        action, _ = sample(seed)
        mirrored = dict(action.params, hand=OTHER[action.params["hand"]])
        original = captions_for(action, np.random.default_rng(seed))
        flipped = captions_for(ActionSample(FAMILY, mirrored, None), np.random.default_rng(seed))
        assert [c.mirrored() for c in original] == flipped


def test_bad_params_are_rejected_by_the_phrasings():
    for params in ({"hand": "both", "style": "overarm", "count": 1}, {"hand": "left", "style": "sidearm", "count": 1},
                   {"hand": "left", "style": "overarm", "count": 3}, {"hand": "left", "style": "overarm"}):
        with pytest.raises(CaptionError):
            captions_for(ActionSample(FAMILY, params, None), np.random.default_rng(0))


def test_parts_are_both_arms():
    assert throw.parts(sample(0)[0].params) == frozenset({"left_arm", "right_arm"})


def _judged(detection, params):
    return detection.present and detection.attributes == {key: params[key] for key in ("hand", "style", "count")}


def test_the_detector_finds_the_family_with_its_attributes():
    """Measured on 60 seeds: 60/60 with the right hand, style and count, raw and after the HumanML3D feature
    round trip."""
    module = detector(FAMILY)
    results = [(sample(seed)[0].params, module.detect(Kinematics.of(sample(seed)[1]))) for seed in range(60)]
    hits = [_judged(d, params) for params, d in results]
    assert np.mean(hits) >= 0.95, [(p, d.summary) for (p, d), hit in zip(results, hits) if not hit]


def test_the_detector_does_not_fire_on_other_families():
    """Measured: none of 10 motions of any other family (a punch never winds up behind the shoulder, a jump's
    arms swing together, a running arm stays bent and low)."""
    module = detector(FAMILY)
    fired = {name: sum(module.detect(Kinematics.of(joints)).present
                       or module.detect_action(Kinematics.of(joints)).present for _, joints in items)
             for name, items in other_samples().items()}
    assert max(fired.values()) <= 1, fired
    assert sum(fired.values()) <= 0.03 * sum(len(items) for items in other_samples().values()), fired


@pytest.mark.parametrize("lower", ["walk", "run", "squat"])
def test_the_action_detector_finds_throws_during_other_actions(lower):
    """Composed with the lower-body action: measured 20/20 each with walk, run, squat, sit, stand,
    walk_sideways, side_step and turn; the plain lower action is a throw in none of those 20."""
    lower_module = registry()[lower]
    module = detector(FAMILY)
    hits = total = plain = 0
    for k in range(8):
        rng = np.random.default_rng([9, k])
        body = Body.sample(rng)
        base, upper = lower_module.generate(rng, body), throw.generate(rng, body)
        composed = compose(base, upper, throw.parts(upper.params), rng)
        if composed is None:
            continue
        hits += _judged(module.detect_action(Kinematics.of(realize(composed.track, body))), upper.params)
        plain += module.detect_action(Kinematics.of(realize(base.track, body))).present
        total += 1
    assert total >= 5 and hits >= total - 1 and plain == 0, (hits, plain, total)
