"""stand's action detector (`t2lm_jax.eval.detectors.stand.detect_action`): the legs-and-pelvis part of standing
still, for compositions ("stands still and waves"), without the arm and head conditions of `detect`."""

import functools

import numpy as np

from t2lm_jax.corpus import compose
from t2lm_jax.corpus.actions import registry
from t2lm_jax.corpus.body import Body, realize
from t2lm_jax.eval.detectors import stand
from t2lm_jax.eval.kinematics import Kinematics

SEEDS = range(20)


@functools.lru_cache(maxsize=None)
def sample(family, seed):
    """(sample, body) of one seed of a family."""
    body = Body.sample(np.random.default_rng([seed, 1]))
    return registry()[family].generate(np.random.default_rng([seed]), body), body


def kinematics(track, body):
    return Kinematics.of(realize(track, body))


def stand_and_wave(seed):
    """A stand + wave composition: stand sample `seed` and the first wave (seeds 100 + seed, ...) that fits."""
    standing, body = sample("stand", seed)
    for k in range(10):
        wave, _ = sample("wave", 100 + seed + 1000 * k)
        composed = compose.compose(standing, wave, registry()["wave"].parts(wave.params),
                                   np.random.default_rng([seed, k]))
        if composed is not None:
            return composed, body
    raise AssertionError(f"no wave fits stand sample {seed}")


def test_both_fire_on_standing_still_and_read_the_same_posture():
    for seed in SEEDS:
        standing, body = sample("stand", seed)
        kin = kinematics(standing.track, body)
        action, whole = stand.detect_action(kin), stand.detect(kin)
        assert action.present, (seed, action.summary)
        assert whole.present, (seed, whole.summary)
        assert action.attributes == whole.attributes, seed
        for name, value in action.measurements.items():
            assert whole.measurements[name] == value, (seed, name)


def test_the_action_fires_on_standing_and_waving_and_detect_does_not():
    for seed in SEEDS:
        composed, body = stand_and_wave(seed)
        kin = kinematics(composed.track, body)
        action = stand.detect_action(kin)
        assert action.present, (seed, composed.params, action.summary)
        assert not stand.detect(kin).present, (seed, composed.params)  # the waving arm is up and fast


def test_neither_fires_on_walking():
    for seed in SEEDS:
        walk, body = sample("walk", seed)
        kin = kinematics(walk.track, body)
        action = stand.detect_action(kin)
        assert not action.present, (seed, walk.params, action.summary)
        assert not stand.detect(kin).present, (seed, walk.params)
        assert action.summary.startswith("legs not standing still")
