"""The dance family (step touches from side to side, a spin with the arms out): generator, captions and
detector (fixed seeds; the numbers measured are in the docstrings)."""

import functools
import importlib.util

import numpy as np
import pytest

from t2lm_jax.corpus.actions import dance, registry
from t2lm_jax.corpus.body import ActionSample, Body, realize
from t2lm_jax.corpus.captions import captions_for
from t2lm_jax.corpus.phrasing import CaptionError, render, tag
from t2lm_jax.eval.detectors import detector
from t2lm_jax.eval.kinematics import Kinematics, count_peaks
from t2lm_jax.families import spec

FAMILY = "dance"
FEET = {"left": (7, 10), "right": (8, 11)}  # ankle, toe joints
PELVIS, L_HIP, R_HIP, HEAD, L_SHOULDER, R_SHOULDER, L_WRIST, R_WRIST = 0, 1, 2, 15, 16, 17, 20, 21
FPS = 20


def body_for(seed):
    return Body.sample(np.random.default_rng([1000, seed]))


@functools.lru_cache(maxsize=None)
def sample(seed):
    body = body_for(seed)
    action = dance.generate(np.random.default_rng([7, seed]), body)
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


def foot_height(joints, side):
    return joints[:, list(FEET[side]), 1].min(axis=1)


def hip_heading_deg(joints):
    """[T] degrees the hip line has turned to the left (unwrapped)."""
    hips = joints[:, L_HIP] - joints[:, R_HIP]
    return np.degrees(np.unwrap(np.arctan2(-hips[:, 2], hips[:, 0])))


def test_deterministic_for_a_seed():
    body = body_for(3)
    a = dance.generate(np.random.default_rng(11), body)
    b = dance.generate(np.random.default_rng(11), body)
    assert a.params == b.params
    np.testing.assert_array_equal(a.track.angles, b.track.angles)
    np.testing.assert_array_equal(realize(a.track, body), realize(b.track, body))


def test_lengths_and_params_follow_the_spec():
    attributes = spec(FAMILY).attributes
    seen = set()
    for seed in range(30):
        action, joints = sample(seed)
        assert action.family == FAMILY
        assert 41 <= joints.shape[0] <= 196 and np.isfinite(joints).all()
        assert set(attributes) <= set(action.params)
        assert all(key in attributes or key.startswith("_") for key in action.params)
        assert action.params["style"] in attributes["style"]
        if action.params["style"] == "step_touch":
            assert action.params["_arms"] in ("swing", "raised") and 4 <= action.params["_moves"] <= 8
            assert 100 <= action.params["_bpm"] <= 130
        else:
            assert action.params["_arms"] == "out"
        assert all(value is None or isinstance(value, (str, int, float, bool)) for value in action.params.values())
        seen.add((action.params["style"], action.params["_arms"]))
    assert seen == {("step_touch", "swing"), ("step_touch", "raised"), ("spin", "out")}


def test_feet_stay_planted_and_above_the_floor():
    for seed in range(12):
        action, joints = sample(seed)
        assert joints[..., 1].min() >= -1e-6  # no ground penetration
        planted = action.track.planted
        for index, side in enumerate(("left", "right")):
            both = (planted[1:, index] > 0.5) & (planted[:-1, index] > 0.5)
            moved = np.linalg.norm(np.diff(joints[:, FEET[side]][:, :, [0, 2]], axis=0), axis=-1)
            assert moved[both].max(initial=0.0) < 1e-3, (seed, side)  # no sliding
            assert foot_height(joints, side)[planted[:, index] > 0.5].max() < 0.01  # a planted foot is down
        speed = np.linalg.norm(np.diff(joints, axis=0), axis=-1) * FPS
        assert speed[:2].max() < 0.3 and speed[-2:].max() < 0.3, seed  # calm start and end


def test_step_touches_sway_from_side_to_side_to_the_beat():
    """The pelvis sways 0.4-0.6 m from side to side, turning back once per move after the first, starting to
    the `_first` side; each foot lifts once per move (one steps out, the other closes to touch), 4-10 cm; the
    body ends facing forward and the wrists move."""
    for action, joints in samples_where(8, style="step_touch"):
        sideways = joints[:, PELVIS, 0] - joints[0, PELVIS, 0]
        assert 0.35 < np.ptp(sideways) < 0.7, np.ptp(sideways)
        turns = count_peaks(sideways, 0.15, 4) + count_peaks(-sideways, 0.15, 4)
        assert turns == action.params["_moves"] - 1, (action.params, turns)
        moved = np.flatnonzero(np.abs(sideways) > 0.05)[0]
        assert (sideways[moved] > 0) == (action.params["_first"] == "left")
        for side in ("left", "right"):
            height = foot_height(joints, side)
            assert 0.04 < height.max() < 0.1
            assert count_peaks(height, 0.02, 3) == action.params["_moves"], (side, action.params)
        assert abs(hip_heading_deg(joints)[-1]) < 5
        wrist = joints[:, L_WRIST] - joints[:, L_SHOULDER]
        assert np.linalg.norm(np.ptp(wrist, axis=0)) > 0.25


def test_the_arm_styles_differ():
    """Raised arms hold the wrists above the shoulders (measured: at least 0.2 m) through the middle of the
    dance; swinging arms keep them below the head and swing them across: each wrist goes from outside its
    shoulder to inside it."""
    for arms in ("raised", "swing"):
        for action, joints in samples_where(3, style="step_touch", _arms=arms):
            middle = slice(len(joints) // 3, 2 * len(joints) // 3)
            above = joints[middle][:, [L_WRIST, R_WRIST], 1] - joints[middle][:, [L_SHOULDER, R_SHOULDER], 1]
            if arms == "raised":
                assert above.min() > 0.1, above.min()
                continue
            assert (joints[middle][:, [L_WRIST, R_WRIST], 1] < joints[middle][:, [HEAD], 1]).all()
            outward = joints[middle, L_WRIST, 0] - joints[middle, L_SHOULDER, 0]
            assert outward.max() > 0.05 and outward.min() < -0.05, (outward.min(), outward.max())


def test_a_spin_turns_all_the_way_around_on_the_spot_with_the_arms_out():
    for action, joints in samples_where(6, style="spin"):
        turned = hip_heading_deg(joints)[-1]
        assert abs(abs(turned) - 360) < 10 and (turned > 0) == (action.params["_first"] == "left"), turned
        travel = np.linalg.norm(joints[:, PELVIS, [0, 2]] - joints[0, PELVIS, [0, 2]], axis=-1)
        assert travel.max() < 0.15
        spinning = np.abs(np.gradient(hip_heading_deg(joints))) * FPS > 90
        reach = np.linalg.norm((joints[:, L_WRIST] - joints[:, L_SHOULDER])[:, [0, 2]], axis=-1)
        assert spinning.sum() > 15 and reach[spinning].min() > 0.4  # the arm held out sideways
        assert max(foot_height(joints, side).max() for side in ("left", "right")) < 0.08


def test_captions_are_valid_and_state_the_style():
    for seed in range(20):
        action, _ = sample(seed)
        captions = captions_for(action, np.random.default_rng(seed))
        assert len(captions) == 6 and len({c.caption for c in captions}) == 6
        for caption in captions:
            lemmas = {token.split("/")[0] for token in caption.tokens}
            assert lemmas & dance.KEYWORDS, caption.caption
            text = caption.caption
            if action.params["style"] == "spin":
                assert lemmas & {"spin", "twirl", "circle"}, text
                assert "side to side" not in text
            else:
                assert "side to side" in text or "step touch" in text or "arms up" in text or "in the air" in text \
                    or "moving the arms" in text, text
                assert not lemmas & {"spin", "twirl"}, text
                if action.params["_arms"] == "raised":
                    assert "moving" not in text, text
            assert not {"left", "right"} & set(text.rstrip(".").split()), text


def test_every_template_and_gerund_tags_in_every_form():
    for params in ({"style": "step_touch", "_arms": "swing"}, {"style": "step_touch", "_arms": "raised"},
                   {"style": "spin", "_arms": "out"}):
        for seed in range(4):
            rng = np.random.default_rng(seed)
            templates = dance.phrasings(params, rng)
            assert len(templates.sentences) >= 6
            for template in templates.sentences:
                for form in ("subject", "pronoun", "imperative"):
                    tag(render(template, form, rng))
            for template in templates.phrases:
                tag(render(template, "phrase", rng))
            for gerund in dance.gerunds(params, rng):
                assert "{subj}" not in gerund
                tag(render(f"waves while {gerund}", "subject", rng))
                tag(render(f"waving while {gerund}", "phrase", rng))


def test_bad_params_are_rejected_by_the_phrasings():
    for params in ({"style": "tango"}, {"style": "step_touch", "_arms": "flapping"}, {}):
        with pytest.raises(CaptionError):
            captions_for(ActionSample(FAMILY, params, None), np.random.default_rng(0))


@functools.lru_cache(maxsize=None)
def detections(count=60):
    module = detector(FAMILY)
    return [(sample(seed)[0].params, module.detect(Kinematics.of(sample(seed)[1]))) for seed in range(count)]


def test_the_detector_finds_the_family_and_its_style():
    """Measured on 60 seeds: 60/60 found with the right style (also 60/60 after the HumanML3D feature round
    trip)."""
    hits = [d.present and d.attributes["style"] == params["style"] for params, d in detections()]
    assert np.mean(hits) >= 0.95, [(p, d.summary) for (p, d), hit in zip(detections(), hits) if not hit]


def test_the_detector_does_not_fire_on_other_families():
    """Measured: fires on none of 3 motions of each other family (none of 12 either): side steps and sideways
    walks go one way, turns in place keep the arms down, a walk around a circle travels."""
    module = detector(FAMILY)
    fired = {name: sum(module.detect(Kinematics.of(joints)).present for _, joints in items)
             for name, items in other_samples().items()}
    assert max(fired.values()) <= 1, fired
    assert sum(fired.values()) <= 0.03 * sum(len(items) for items in other_samples().values()), fired


@pytest.mark.skipif(importlib.util.find_spec("pybullet_data") is None, reason="needs pybullet's DeepMimic clips")
def test_the_detector_finds_the_dances_of_the_deepmimic_clips():
    """dance_a is a ~375 deg spin in 1.65 s with the arms up and out (drifting ~1.1 m); dance_b sways ~1 m to the
    right and back with the arms raised in turn. Of the other 18 clips (spin kick, cartwheel, the 2-turn spin
    with the arms in, ...) none is a dance."""
    from t2lm_jax.motion import deepmimic_to_t2m, list_deepmimic_clips

    module = detector(FAMILY)
    styles = {}
    for name in list_deepmimic_clips():
        detection = module.detect(Kinematics.of(deepmimic_to_t2m(name)))
        if detection.present:
            styles[name] = detection.attributes["style"]
    assert styles == {"dance_a": "spin", "dance_b": "step_touch"}
