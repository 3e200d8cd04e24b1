"""The push family (pushing something heavy away with both hands, or pulling it in): generator, captions and
detector (fixed seeds; the numbers measured are in the docstrings)."""

import functools

import numpy as np
import pytest

from t2lm_jax.corpus.actions import push, registry
from t2lm_jax.corpus.body import ActionSample, Body, realize
from t2lm_jax.corpus.captions import captions_for
from t2lm_jax.corpus.compose import compose
from t2lm_jax.corpus.phrasing import CaptionError, render, tag
from t2lm_jax.eval.detectors import detector
from t2lm_jax.eval.kinematics import Kinematics
from t2lm_jax.families import spec

FAMILY = "push"
FEET = {"left": (7, 10), "right": (8, 11)}  # ankle, toe joints
LEG_JOINTS = [1, 2, 4, 5, 7, 8, 10, 11]
PELVIS, NECK = 0, 12
SHOULDER = {"left": 16, "right": 17}
ELBOW = {"left": 18, "right": 19}
WRIST = {"left": 20, "right": 21}
FPS = 20
COUNT_WORDS = {1: set(), 2: {"twice", "two", "2", "couple"}, 3: {"three", "3", "few"}}
PUSH_LEMMAS = {"push", "shove", "press"}
PULL_LEMMAS = {"pull", "drag", "haul", "heave"}


def body_for(seed):
    return Body.sample(np.random.default_rng([1000, seed]))


@functools.lru_cache(maxsize=None)
def sample(seed):
    body = body_for(seed)
    action = push.generate(np.random.default_rng([7, seed]), body)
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


def reach(joints, side):
    """[T] how far the wrist is ahead of its shoulder (m; the clip faces +z)."""
    return joints[:, WRIST[side], 2] - joints[:, SHOULDER[side], 2]


def height(joints, side):
    return joints[:, WRIST[side], 1] - joints[:, SHOULDER[side], 1]


def elbow_angle(joints, side):
    upper = joints[:, SHOULDER[side]] - joints[:, ELBOW[side]]
    lower = joints[:, WRIST[side]] - joints[:, ELBOW[side]]
    cos = np.sum(upper * lower, -1) / np.linalg.norm(upper, axis=-1) / np.linalg.norm(lower, axis=-1)
    return 180.0 - np.degrees(np.arccos(np.clip(cos, -1, 1)))


def test_deterministic_for_a_seed():
    body = body_for(3)
    a = push.generate(np.random.default_rng(11), body)
    b = push.generate(np.random.default_rng(11), body)
    assert a.params == b.params
    np.testing.assert_array_equal(realize(a.track, body), realize(b.track, body))
    c = push.generate(np.random.default_rng(12), body)
    assert a.track.num_frames != c.track.num_frames or not np.array_equal(a.track.angles, c.track.angles)


def test_lengths_and_params_follow_the_spec():
    attributes = spec(FAMILY).attributes
    seen = set()
    for seed in range(40):
        action, joints = sample(seed)
        assert action.family == FAMILY and 41 <= len(joints) <= 196 and np.isfinite(joints).all()
        assert set(attributes) <= set(action.params)
        assert all(key in attributes or key.startswith("_") for key in action.params)
        assert action.params["kind"] in attributes["kind"]
        assert isinstance(action.params["count"], int) and 1 <= action.params["count"] <= 3
        assert len(action.params["_strokes"]) == action.params["count"]
        seen.add((action.params["kind"], action.params["count"]))
    assert len(seen) == 6


def test_feet_planted_legs_at_rest_calm_ends():
    for seed in range(10):
        action, joints = sample(seed)
        assert joints[..., 1].min() >= -1e-6 and action.track.planted.min() == 1.0
        for side in ("left", "right"):
            moved = np.linalg.norm(np.diff(joints[:, FEET[side]][:, :, [0, 2]], axis=0), axis=-1)
            assert moved.max() < 1e-3, (seed, side)
        assert np.abs(action.track.angles[:, LEG_JOINTS]).max() == 0.0
        speed = np.linalg.norm(np.diff(joints, axis=0), axis=-1) * FPS
        assert speed[:2].max() < 0.1 and speed[-2:].max() < 0.1, seed
        assert speed[:, [WRIST["left"], WRIST["right"]]].max() < 2.0  # effort strokes are slow


def test_both_hands_go_out_in_a_push_and_come_in_in_a_pull_at_chest_height():
    """Measured on 15 seeds each: in each effort stroke both wrists travel 0.27-0.41 m (out for a push, in for
    a pull), stay 0.04-0.26 m below the shoulders, and both elbows open (push) or close (pull) by 73-108 deg."""
    for kind, sign in (("push", 1.0), ("pull", -1.0)):
        for action, joints in samples_where(10, kind=kind):
            for start, end in action.params["_strokes"]:
                for side in ("left", "right"):
                    travel = sign * (reach(joints, side)[end] - reach(joints, side)[start])
                    assert 0.2 < travel < 0.45, (action.params, side, travel)
                    assert -0.35 < height(joints, side)[start: end + 1].min()
                    assert height(joints, side)[start: end + 1].max() < 0.05
                    opened = sign * (elbow_angle(joints, side)[start] - elbow_angle(joints, side)[end])
                    assert opened > 50, (action.params, side, opened)


def test_the_trunk_leans_into_a_push_and_back_from_a_pull():
    """The neck moves 0.04-0.08 m forward (relative to the pelvis) by the end of a push, back by the end of a
    pull (measured on 15 seeds each)."""
    for kind, sign in (("push", 1.0), ("pull", -1.0)):
        for action, joints in samples_where(6, kind=kind):
            lean = joints[:, NECK, 2] - joints[:, PELVIS, 2]
            start, end = action.params["_strokes"][0]
            assert sign * (lean[end] - lean[0]) > 0.03, (action.params, lean[end] - lean[0])


def test_count_is_the_number_of_effort_strokes():
    """While both hands are at chest height, their mean reach crosses halfway between the chest and arms' length
    outward once per push (inward once per pull), with a hysteresis of 0.05 m."""
    for count in (1, 2, 3):
        for action, joints in samples_where(4, count=count):
            sign = 1.0 if action.params["kind"] == "push" else -1.0
            at_chest = (height(joints, "left") > -0.35) & (height(joints, "right") > -0.35)
            signal = sign * 0.5 * (reach(joints, "left") + reach(joints, "right"))[at_chest]
            middle = 0.5 * (signal.min() + signal.max())
            strokes, high = 0, signal[0] > middle
            for value in signal:
                if not high and value > middle + 0.05:
                    strokes, high = strokes + 1, True
                elif high and value < middle - 0.05:
                    high = False
            assert strokes == count, (action.params, strokes)


def test_captions_are_valid_and_state_kind_and_count():
    for seed in range(20):
        action, _ = sample(seed)
        captions = captions_for(action, np.random.default_rng(seed))
        assert len(captions) == 6 and len({c.caption for c in captions}) == 6
        kind, count = action.params["kind"], action.params["count"]
        for caption in captions:
            lemmas = {token.split("/")[0] for token in caption.tokens}
            assert lemmas & push.KEYWORDS, caption.caption
            words = set(caption.caption.rstrip(".").replace(",", "").split())
            assert lemmas & (PUSH_LEMMAS if kind == "push" else PULL_LEMMAS), caption.caption
            assert not lemmas & (PULL_LEMMAS if kind == "push" else PUSH_LEMMAS), caption.caption
            for other, spoken in COUNT_WORDS.items():
                if other != count:
                    assert not words & spoken, caption.caption
            assert count == 1 or words & COUNT_WORDS[count], caption.caption
            assert not words & {"left", "right"}, caption.caption


def test_every_template_and_gerund_tags_in_every_form():
    for kind in ("push", "pull"):
        for count in (1, 2, 3):
            params = {"kind": kind, "count": count}
            for seed in range(3):
                rng = np.random.default_rng(seed)
                templates = push.phrasings(params, rng)
                assert len(templates.sentences) >= 6 and templates.phrases
                for template in templates.sentences:
                    for form in ("subject", "pronoun", "imperative"):
                        tag(render(template, form, rng))
                for template in templates.phrases:
                    tag(render(template, "phrase", rng))
                for gerund in push.gerunds(params, rng):
                    tag(render(f"walks forward while {gerund}", "subject", rng))
                    tag(render(f"walking forward while {gerund}", "phrase", rng))


def test_bad_params_are_rejected_by_the_phrasings():
    for params in ({"kind": "lift", "count": 1}, {"kind": "push", "count": 0}, {"kind": "pull", "count": 4},
                   {"count": 1}):
        with pytest.raises(CaptionError):
            captions_for(ActionSample(FAMILY, params, None), np.random.default_rng(0))


def test_parts_are_both_arms():
    assert push.parts(sample(0)[0].params) == frozenset({"left_arm", "right_arm"})


def _judged(detection, params):
    return detection.present and detection.attributes == {"kind": params["kind"], "count": params["count"]}


def test_the_detector_finds_the_family_with_its_attributes():
    """Measured on 60 seeds: 60/60 with the right kind and count, raw and after the HumanML3D feature round
    trip."""
    module = detector(FAMILY)
    results = [(sample(seed)[0].params, module.detect(Kinematics.of(sample(seed)[1]))) for seed in range(60)]
    hits = [_judged(d, params) for params, d in results]
    assert np.mean(hits) >= 0.95, [(p, d.summary) for (p, d), hit in zip(results, hits) if not hit]


def test_the_detector_does_not_fire_on_other_families():
    """Measured: none of 10 motions of any other family (a punch's fists come up into the guard fast, arms raised
    forward stay straight, clapping hands move sideways)."""
    module = detector(FAMILY)
    fired = {name: sum(module.detect(Kinematics.of(joints)).present
                       or module.detect_action(Kinematics.of(joints)).present for _, joints in items)
             for name, items in other_samples().items()}
    assert max(fired.values()) <= 1, fired
    assert sum(fired.values()) <= 0.03 * sum(len(items) for items in other_samples().values()), fired


def test_the_detector_does_not_fire_on_arms_raised_forward():
    """Both arms raised straight forward and held (raise_arms): measured 0 of 30."""
    module, raise_module = detector(FAMILY), registry()["raise_arms"]
    tried = 0
    for k in range(80):
        body = Body.sample(np.random.default_rng([31, k]))
        action = raise_module.generate(np.random.default_rng([32, k]), body)
        if action.params["direction"] != "forward":
            continue
        tried += 1
        assert not module.detect_action(Kinematics.of(realize(action.track, body))).present, action.params
        if tried == 12:
            break
    assert tried == 12


@pytest.mark.parametrize("lower", ["walk", "squat", "stand"])
def test_the_action_detector_finds_pushes_during_other_actions(lower):
    """Composed with the lower-body action: measured 20/20 each with walk, squat, stand, run and sit; the plain
    lower action is a push in none of those."""
    lower_module = registry()[lower]
    module = detector(FAMILY)
    hits = total = plain = 0
    for k in range(8):
        rng = np.random.default_rng([9, k])
        body = Body.sample(rng)
        base, upper = lower_module.generate(rng, body), push.generate(rng, body)
        composed = compose(base, upper, push.parts(upper.params), rng)
        if composed is None:
            continue
        hits += _judged(module.detect_action(Kinematics.of(realize(composed.track, body))), upper.params)
        plain += module.detect_action(Kinematics.of(realize(base.track, body))).present
        total += 1
    assert total >= 5 and hits >= total - 1 and plain == 0, (hits, plain, total)
