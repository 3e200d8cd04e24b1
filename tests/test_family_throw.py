"""The throw family (a ball thrown overarm or underarm with one hand) beyond the contract of
tests/test_family_contract.py: the legs stay at rest, the throwing hand winds up and whips forward, overarm
releases above the shoulder and underarm below, the count is the number of whips, the captions state hand, style
and count, the action detector finds throws during other actions (fixed seeds; the numbers measured are in the
docstrings)."""

import functools

import family_samples
import numpy as np
import pytest
from family_samples import FPS, found_in_compositions, seeded

from t2lm_jax.corpus.actions import throw
from t2lm_jax.corpus.body import ActionSample
from t2lm_jax.corpus.captions import captions_for
from t2lm_jax.corpus.phrasing import CaptionError
from t2lm_jax.eval.kinematics import find_peaks

FAMILY = "throw"
LEG_JOINTS = [1, 2, 4, 5, 7, 8, 10, 11]
SHOULDER = {"left": 16, "right": 17}
WRIST = {"left": 20, "right": 21}
OTHER = {"left": "right", "right": "left"}
TWO_WORDS = {"twice", "two", "2", "couple"}
OVERARM_WORDS = {"overarm", "overhand", "hurls", "hurl", "hurling", "flings", "fling", "head", "hard"}
UNDERARM_WORDS = {"underarm", "underhand", "lobs", "lob", "hip", "gently"}

sample = functools.partial(seeded, FAMILY)  # (sample, joints) of a seed
samples_where = functools.partial(family_samples.samples_where, FAMILY)  # the first samples with these params


def wrist_from_shoulder(joints, side):
    """[T, 3] (outward, up, forward) of the wrist from its shoulder; the clip faces +z (x is the left)."""
    vector = joints[:, WRIST[side]] - joints[:, SHOULDER[side]]
    return vector * np.array([1.0 if side == "left" else -1.0, 1.0, 1.0])


def test_one_or_two_throws_released_and_every_combination_turns_up():
    seen = set()
    for seed in range(40):
        action, _ = sample(seed)
        assert 1 <= action.params["count"] <= 2
        assert len(action.params["_release"]) == action.params["count"]
        seen.add((action.params["hand"], action.params["style"], action.params["count"]))
    assert len(seen) == 8  # every combination turns up


def test_feet_planted_legs_at_rest_calm_ends():
    for seed in range(10):
        action, joints = sample(seed)
        assert action.track.planted.min() == 1.0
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


def test_captions_state_hand_style_and_count():
    for seed in range(20):
        action, _ = sample(seed)
        hand, style, count = action.params["hand"], action.params["style"], action.params["count"]
        for caption in captions_for(action, np.random.default_rng(seed)):
            words = set(caption.caption.rstrip(".").replace(",", "").split())
            assert hand in words and OTHER[hand] not in words, caption.caption
            assert (count == 2) == bool(words & TWO_WORDS), caption.caption
            wrong = UNDERARM_WORDS if style == "overarm" else OVERARM_WORDS
            assert not words & wrong, caption.caption


def test_bad_params_are_rejected_by_the_phrasings():
    for params in ({"hand": "both", "style": "overarm", "count": 1}, {"hand": "left", "style": "sidearm", "count": 1},
                   {"hand": "left", "style": "overarm", "count": 3}, {"hand": "left", "style": "overarm"}):
        with pytest.raises(CaptionError):
            captions_for(ActionSample(FAMILY, params, None), np.random.default_rng(0))


def test_parts_are_both_arms():
    assert throw.parts(sample(0)[0].params) == frozenset({"left_arm", "right_arm"})


@pytest.mark.parametrize("lower", ["walk", "run", "squat"])
def test_the_action_detector_finds_throws_during_other_actions(lower):
    """Composed with the lower-body action: measured 20/20 each with walk, run, squat, sit, stand,
    walk_sideways, side_step and turn; the plain lower action is a throw in none of those 20."""
    hits, plain, total = found_in_compositions(FAMILY, lower)
    assert total >= 5 and hits >= total - 1 and plain == 0, (hits, plain, total)
