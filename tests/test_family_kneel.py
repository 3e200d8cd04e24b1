"""The kneel family beyond the contract of tests/test_family_contract.py: the named knee goes down and the body
gets back up, left and right kneel on that knee, a foot always holds the floor, the captions and gerunds state
the knee, the detector needs the knees on the floor."""

import numpy as np
from family_samples import generated, gerund_lemmas, lemmas_of

from t2lm_jax.corpus.body import FOOT_POINTS, L_KNEE, PELVIS, R_KNEE, SIDES
from t2lm_jax.corpus.captions import captions_for
from t2lm_jax.eval.detectors import kneel as detector
from t2lm_jax.eval.kinematics import Kinematics, runs

FAMILY = "kneel"
KNEE = {"left": L_KNEE, "right": R_KNEE}
OTHER = {"left": "right", "right": "left"}


def foot_points(joints, side):
    return joints[:, list(FOOT_POINTS[side])]


def lowest_foot(joints):
    """[T] the lowest foot point above the floor (m)."""
    return joints[:, [p for side in SIDES for p in FOOT_POINTS[side]], 1].min(axis=1)


def knee_down(joints, side, height=0.09):
    """[T] that knee joint on the floor."""
    return joints[:, KNEE[side], 1] < height


def test_one_knee_names_its_leg_and_both_knees_none():
    seen = set()
    for seed in range(30):
        sample, _ = generated(FAMILY, seed)
        knees, leg = sample.params["knees"], sample.params["leg"]
        assert (leg in ("left", "right")) if knees == "one" else leg is None
        seen.add((knees, leg))
    assert seen == {("one", "left"), ("one", "right"), ("both", None)}


def test_the_named_knee_goes_down_and_the_body_gets_back_up():
    for seed in range(30):
        sample, joints = generated(FAMILY, seed)
        knees, first = sample.params["knees"], sample.params["_first"]
        scale = np.linalg.norm(joints[0, 4] - joints[0, 1]) / 0.39  # thigh length / the standard one
        down = {side: knee_down(joints, side) for side in SIDES}
        hold = max(b - a for a, b in runs(down[first]))
        assert hold >= 20  # at least 1 s on the floor
        pelvis = joints[:, PELVIS, 1]
        if knees == "one":
            assert sample.params["leg"] == first
            assert not down[OTHER[first]].any()
            assert joints[:, KNEE[OTHER[first]], 1].min() > 0.35 * scale  # the front knee stays up, bent
            front = foot_points(joints, OTHER[first])
            assert np.abs(front - front[:1]).max() < 1e-6  # the front foot never moves
            assert 0.42 * scale < pelvis.min() < 0.62 * scale
        else:
            both = down["left"] & down["right"]
            assert max(b - a for a, b in runs(both)) >= 20
            one_knee = down[first] & ~down[OTHER[first]]
            assert pelvis.min() < np.median(pelvis[one_knee]) - 0.015  # lower on both knees
            assert 0.36 * scale < pelvis.min() < 0.58 * scale
        # the kneeling knee rests at the height of the toes' contact plus its radius, never in the floor
        assert 0.04 < joints[:, [L_KNEE, R_KNEE], 1].min() < 0.075
        # standing at both ends: the pelvis high and both feet flat, still
        for end in (joints[:3], joints[-3:]):
            assert end[:, PELVIS, 1].min() > 0.85 * scale
            assert np.abs(np.diff(end, axis=0)).max() < 2e-3


def test_left_and_right_kneel_the_left_and_the_right_knee():
    lows = {"left": [], "right": []}
    for seed in range(30):
        sample, joints = generated(FAMILY, seed)
        if sample.params["knees"] == "one":
            leg = sample.params["leg"]
            lows[leg].append(joints[:, L_KNEE, 1].min() - joints[:, R_KNEE, 1].min())
    assert lows["left"] and lows["right"]
    assert max(lows["left"]) < -0.3 and min(lows["right"]) > 0.3


def test_a_foot_always_holds_the_floor_and_nothing_jumps():
    for seed in range(20):
        sample, joints = generated(FAMILY, seed)
        assert lowest_foot(joints).max() < 1e-6  # some foot point (sole or toes) is always on the floor
        assert sample.track.planted.max(axis=1).min() == 1.0  # and some foot always holds still
        speed = np.linalg.norm(np.diff(joints, axis=0), axis=-1) * 20
        assert speed.max() < 3.2  # no jumps (a stepping foot peaks near 3 m/s)


def test_captions_and_gerunds_state_the_knee():
    for seed in range(20):
        sample, _ = generated(FAMILY, seed)
        leg = sample.params["leg"]
        for caption in captions_for(sample, np.random.default_rng(seed)):
            lemmas = lemmas_of(caption)
            if leg is None:
                assert "left" not in lemmas and "right" not in lemmas
                assert {"both", "other"} & set(lemmas) or "knees" in caption.caption, caption.caption
            else:
                assert leg in lemmas and OTHER[leg] not in lemmas, caption.caption
        for lemmas in gerund_lemmas(FAMILY, sample.params, seed):
            assert (leg in lemmas) if leg else "both" in lemmas


def test_detector_rejects_knees_off_the_floor():
    sample, joints = generated(FAMILY, 1)
    lifted = joints.copy()
    lifted[:, [L_KNEE, R_KNEE], 1] = np.maximum(lifted[:, [L_KNEE, R_KNEE], 1], 0.2)  # a low lunge or squat
    assert not detector.detect(Kinematics.of(lifted)).present
