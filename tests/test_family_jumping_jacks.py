"""The jumping_jacks family beyond the contract of tests/test_family_contract.py: each jack spreads the feet with
the arms overhead and flies, the count sets the length, no jumps between frames, the captions and gerunds state
the count, unrelated detectors do not fire on it, the detector needs the arms and the spreading."""

import importlib

import numpy as np
from family_samples import generated

from t2lm_jax.corpus.actions import jumping_jacks as action
from t2lm_jax.corpus.body import FOOT_POINTS, HEAD, L_ANKLE, L_WRIST, R_ANKLE, R_WRIST, SIDES
from t2lm_jax.corpus.captions import captions_for
from t2lm_jax.corpus.phrasing import number_words, render, tag
from t2lm_jax.eval.detectors import jumping_jacks as detector
from t2lm_jax.eval.kinematics import Kinematics, find_peaks, runs

FAMILY = "jumping_jacks"
# Families whose detectors would be wrong to fire on jumping jacks (feet together, arms down or planted).
MUST_NOT_FIRE = ("clap", "stretch", "side_step", "walk_sideways", "wave", "hop", "walk", "run", "sit", "bow")


def spread(joints):
    """[T] ankles apart across the body (m; the clips face +z, x is the body's left)."""
    return np.abs(joints[:, L_ANKLE, 0] - joints[:, R_ANKLE, 0])


def lowest_foot(joints):
    """[T] the lowest foot point above the floor (m)."""
    return joints[:, [p for side in SIDES for p in FOOT_POINTS[side]], 1].min(axis=1)


def states_count(lemmas, words, count):
    """The caption says `count`: its number (words or digits) or a count phrase that is true of it."""
    text = " ".join(words)
    vague = {2: ("twice", "couple"), 3: ("few",)}.get(count, ("several",) if 4 <= count <= 6 else ())
    return (number_words(count) in text or str(count) in words or any(v in lemmas for v in vague))


def test_counts_and_cycles_are_in_range():
    counts = set()
    for seed in range(30):
        sample, _ = generated(FAMILY, seed)
        assert 2 <= sample.params["count"] <= 8
        assert 0.8 <= sample.params["_cycle_s"] <= 1.3
        counts.add(sample.params["count"])
    assert len(counts) >= 6


def test_each_jack_spreads_the_feet_with_the_arms_overhead_and_flies():
    for seed in range(20):
        sample, joints = generated(FAMILY, seed)
        count = sample.params["count"]
        apart = spread(joints)
        stances = runs(apart > 0.4, 3)
        assert len(stances) == count  # the count is visible: one wide stance per jack
        wide = [(a + b) // 2 for a, b in stances]
        assert apart[:3].max() < 0.22 and apart[-3:].max() < 0.22  # feet together at both ends
        wrists = np.minimum(joints[:, L_WRIST, 1], joints[:, R_WRIST, 1]) - joints[:, HEAD, 1]
        for t in wide:
            assert wrists[t - 3: t + 4].max() > 0.15  # hands above the head at each wide stance
            hands = np.linalg.norm(joints[t, L_WRIST] - joints[t, R_WRIST])
            assert 0.1 < hands < 0.35  # nearly meeting, not clapping
        # the arms are down (hands below the shoulders) between jacks and at both ends
        assert wrists[:3].max() < -0.5 and wrists[-3:].max() < -0.5
        # two small flights per jack: both feet 4-12 cm off the floor
        low = lowest_foot(joints)
        flights = [t for t in find_peaks(low, 0.02, 4) if low[t] > 0.03]
        assert len(flights) == 2 * count
        assert 0.035 < low.max() < 0.13
        # about one jack per second
        assert 0.75 < np.mean(np.diff(wide)) / 20 < 1.35 if count > 1 else True


def test_counts_change_the_length_of_the_clip():
    by_count = {}
    for seed in range(40):
        sample, joints = generated(FAMILY, seed)
        by_count.setdefault(sample.params["count"], []).append(len(joints))
    means = [np.mean(by_count[c]) for c in sorted(by_count)]
    assert all(b > a for a, b in zip(means[:-1], means[1:]))


def test_a_foot_is_on_the_floor_while_planted_and_nothing_jumps_between_frames():
    for seed in range(20):
        sample, joints = generated(FAMILY, seed)
        low = lowest_foot(joints)
        assert np.all(low[sample.track.planted.max(axis=1) > 0.5] < 1e-6)  # a planted foot is on the floor
        # no jumps between frames: the hands swing half a circle in half a second (peak ~6 m/s), the rest less
        speed = np.linalg.norm(np.diff(joints, axis=0), axis=-1) * 20
        assert speed[:, [L_WRIST, R_WRIST]].max() < 6.5
        assert np.delete(speed, [18, 19, L_WRIST, R_WRIST], axis=1).max() < 3.0


def test_captions_and_gerunds_state_the_count():
    for seed in range(20):
        sample, _ = generated(FAMILY, seed)
        for caption in captions_for(sample, np.random.default_rng(seed)):
            lemmas = {token.split("/")[0] for token in caption.tokens}
            words = caption.caption.rstrip(".").replace(",", "").split()
            assert states_count(lemmas, words, sample.params["count"]), caption.caption
        for gerund in action.gerunds(sample.params, np.random.default_rng(seed)):
            caption = tag(render(gerund, "phrase", np.random.default_rng(0)))
            lemmas = {token.split("/")[0] for token in caption.tokens}
            assert states_count(lemmas, caption.caption.rstrip(".").replace(",", "").split(), sample.params["count"])


def test_unrelated_detectors_do_not_fire_on_jumping_jacks():
    fired = {}
    for seed in range(12):
        kin = Kinematics.of(generated(FAMILY, seed)[1])
        for name in MUST_NOT_FIRE:
            if importlib.import_module(f"t2lm_jax.eval.detectors.{name}").detect(kin).present:
                fired[name] = fired.get(name, 0) + 1
    assert not fired, fired


def test_detector_rejects_jacks_without_arms_or_without_spreading():
    _, joints = generated(FAMILY, 3)
    arms_down = joints.copy()
    for wrist, elbow, shoulder in ((L_WRIST, 18, 16), (R_WRIST, 19, 17)):  # arms hang along the body
        for joint, drop in ((elbow, 0.26), (wrist, 0.52)):
            arms_down[:, joint] = arms_down[:, shoulder] - np.array([0.0, drop, 0.0])
    assert not detector.detect(Kinematics.of(arms_down)).present
    feet_together = joints.copy()
    for ankle, foot, sign in ((L_ANKLE, 10, 1.0), (R_ANKLE, 11, -1.0)):
        shift = (feet_together[:, ankle, 0] - sign * 0.08)[:, None]
        feet_together[:, [ankle, foot], 0] -= shift
    assert not detector.detect(Kinematics.of(feet_together)).present
