"""The swing family (a right-handed golf swing, tennis forehand or baseball bat swing) beyond the contract of
tests/test_family_contract.py: the feet stay flat while the pelvis turns, the shoulders turn past the hips and
fast, the sport sets the grip and the height of the sweep, golf bends over the ball, the count is the number of
swings, the captions state sport and count (fixed seeds; the numbers measured are in the docstrings)."""

import functools

import family_samples
import numpy as np
import pytest
from family_samples import FPS, seeded

from t2lm_jax.corpus.body import ActionSample
from t2lm_jax.corpus.captions import captions_for
from t2lm_jax.corpus.phrasing import CaptionError

FAMILY = "swing"
PELVIS, L_HIP, R_HIP, L_KNEE, R_KNEE = 0, 1, 2, 4, 5
L_SHOULDER, R_SHOULDER, L_WRIST, R_WRIST = 16, 17, 20, 21
SPORT_LEMMAS = {"golf": {"golf", "club", "golfer"}, "tennis": {"tennis", "forehand", "racket"},
                "baseball": {"baseball", "bat", "batter"}}
TWO_WORDS = {"twice", "two", "2", "couple"}

sample = functools.partial(seeded, FAMILY)  # (sample, joints) of a seed
samples_where = functools.partial(family_samples.samples_where, FAMILY)  # the first samples with these params


def facing(joints, left, right):
    """[T] degrees: where the line from the `right` to the `left` joint faces, seen from above (0: +z)."""
    across = joints[:, left] - joints[:, right]
    return np.degrees(np.unwrap(np.arctan2(-across[:, 2], across[:, 0])))


def test_one_or_two_swings_and_every_combination_turns_up():
    seen = set()
    for seed in range(40):
        action, _ = sample(seed)
        assert 1 <= action.params["count"] <= 2
        assert len(action.params["_contact"]) == action.params["count"]
        seen.add((action.params["sport"], action.params["count"]))
    assert len(seen) == 6


def test_feet_stay_planted_while_the_pelvis_turns():
    """Both feet planted for the whole clip (the legs are solved around the turning pelvis; a foot planted the
    whole clip never moves: the contract), calm ends, the hands fast but not too fast."""
    for seed in range(10):
        action, joints = sample(seed)
        assert action.track.planted.min() == 1.0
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


def test_captions_state_sport_and_count():
    for seed in range(20):
        action, _ = sample(seed)
        sport, count = action.params["sport"], action.params["count"]
        for caption in captions_for(action, np.random.default_rng(seed)):
            lemmas = {token.split("/")[0] for token in caption.tokens}
            assert lemmas & SPORT_LEMMAS[sport], caption.caption
            assert not any(lemmas & SPORT_LEMMAS[other] for other in SPORT_LEMMAS if other != sport), caption.caption
            words = set(caption.caption.rstrip(".").replace(",", "").split())
            assert (count == 2) == bool(words & TWO_WORDS), caption.caption


def test_bad_params_are_rejected_by_the_phrasings():
    for params in ({"sport": "cricket", "count": 1}, {"sport": "golf", "count": 0}, {"sport": "golf", "count": 3},
                   {"count": 1}):
        with pytest.raises(CaptionError):
            captions_for(ActionSample(FAMILY, params, None), np.random.default_rng(0))
