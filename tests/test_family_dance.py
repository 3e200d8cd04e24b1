"""The dance family (step touches from side to side, a spin with the arms out) beyond the contract of
tests/test_family_contract.py: step touches sway from side to side to the beat, the arm styles differ, a spin
turns all the way around on the spot with the arms out, the captions state the style, the detector finds the
dances of the DeepMimic clips (fixed seeds; the numbers measured are in the docstrings)."""

import functools
import importlib.util

import family_samples
import numpy as np
import pytest
from family_samples import FPS, foot_height, seeded

from t2lm_jax.corpus.body import ActionSample
from t2lm_jax.corpus.captions import captions_for
from t2lm_jax.corpus.phrasing import CaptionError
from t2lm_jax.eval.detectors import detector
from t2lm_jax.eval.kinematics import Kinematics, count_peaks

FAMILY = "dance"
PELVIS, L_HIP, R_HIP, HEAD, L_SHOULDER, R_SHOULDER, L_WRIST, R_WRIST = 0, 1, 2, 15, 16, 17, 20, 21

sample = functools.partial(seeded, FAMILY)  # (sample, joints) of a seed
samples_where = functools.partial(family_samples.samples_where, FAMILY)  # the first samples with these params


def hip_heading_deg(joints):
    """[T] degrees the hip line has turned to the left (unwrapped)."""
    hips = joints[:, L_HIP] - joints[:, R_HIP]
    return np.degrees(np.unwrap(np.arctan2(-hips[:, 2], hips[:, 0])))


def test_arms_moves_and_beat_follow_the_style_and_every_style_turns_up():
    seen = set()
    for seed in range(30):
        action, _ = sample(seed)
        if action.params["style"] == "step_touch":
            assert action.params["_arms"] in ("swing", "raised") and 4 <= action.params["_moves"] <= 8
            assert 100 <= action.params["_bpm"] <= 130
        else:
            assert action.params["_arms"] == "out"
        seen.add((action.params["style"], action.params["_arms"]))
    assert seen == {("step_touch", "swing"), ("step_touch", "raised"), ("spin", "out")}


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


def test_captions_state_the_style():
    for seed in range(20):
        action, _ = sample(seed)
        for caption in captions_for(action, np.random.default_rng(seed)):
            lemmas = {token.split("/")[0] for token in caption.tokens}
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


def test_bad_params_are_rejected_by_the_phrasings():
    for params in ({"style": "tango"}, {"style": "step_touch", "_arms": "flapping"}, {}):
        with pytest.raises(CaptionError):
            captions_for(ActionSample(FAMILY, params, None), np.random.default_rng(0))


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
