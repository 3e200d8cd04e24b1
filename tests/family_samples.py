"""Seeded motions of the families for the family tests (tests/test_family_contract.py and the per-family
tests/test_family_<name>.py), cached so that tests run in one process share them, the compositions of an
upper-region family with lower-region ones, and the helpers those tests read them with.

Two seed streams, as the family tests were written with: `generated(family, seed)` (body from
`Body.sample(rng([31, seed]))`, generator from `rng([17, seed])`; the contract's samples) and `seeded(family,
seed, ...)` (body `rng([1000, seed])`, generator `rng([7, seed])`, optionally through one of the family
module's `<name>_with(rng, body, value)` functions that fix one attribute).
"""

import functools

import numpy as np
import reference_humanml3d

from t2lm_jax.corpus.actions import registry
from t2lm_jax.corpus.body import FOOT_POINTS, Body, realize
from t2lm_jax.corpus.compose import compose
from t2lm_jax.corpus.phrasing import render, tag
from t2lm_jax.eval import families as F
from t2lm_jax.eval.detectors import detector
from t2lm_jax.eval.kinematics import Kinematics
from t2lm_jax.motion import T2M_SKELETON

FPS = 20
FEET = dict(FOOT_POINTS)  # side -> (ankle, toe) joints


@functools.lru_cache(maxsize=None)
def generated(family: str, seed: int):
    """(sample, joints) of one seed of a family (its body from its own stream)."""
    body = Body.sample(np.random.default_rng([31, seed]))
    sample = registry()[family].generate(np.random.default_rng([17, seed]), body)
    return sample, realize(sample.track, body)


def body_for(seed: int) -> Body:
    """The body of `seeded(family, seed)`."""
    return Body.sample(np.random.default_rng([1000, seed]))


@functools.lru_cache(maxsize=None)
def seeded(family: str, seed: int, maker: str = "generate", *args):
    """(sample, joints) of one seed of a family from the other stream: `generate(rng, body)`, or another
    function of the family's module `maker(rng, body, *args)` (march's `march_with(rng, body, style)`)."""
    body = body_for(seed)
    sample = getattr(registry()[family], maker)(np.random.default_rng([7, seed]), body, *args)
    return sample, realize(sample.track, body)


def samples_where(family: str, number: int, **wanted) -> list:
    """The first `number` (sample, joints) of `seeded(family, seed)` (seed 0, 1, ...) whose params have the
    `wanted` values."""
    found, seed = [], 0
    while len(found) < number:
        sample, joints = seeded(family, seed)
        if all(sample.params[key] == value for key, value in wanted.items()):
            found.append((sample, joints))
        seed += 1
    return found


def foot_height(joints: np.ndarray, side: str) -> np.ndarray:
    """[T] the lower of the ankle and toe joints of one foot above the floor (m)."""
    return joints[:, list(FEET[side]), 1].min(axis=1)


def elbow_flexion(joints: np.ndarray, side: str) -> np.ndarray:
    """[T] degrees the elbow of that side is bent (0 straight), from the joints."""
    shoulder, elbow, wrist = (16, 18, 20) if side == "left" else (17, 19, 21)
    upper = joints[:, shoulder] - joints[:, elbow]
    fore = joints[:, wrist] - joints[:, elbow]
    cos = np.sum(upper * fore, -1) / np.linalg.norm(upper, axis=-1) / np.linalg.norm(fore, axis=-1)
    return 180.0 - np.degrees(np.arccos(np.clip(cos, -1, 1)))


def lemmas_of(caption) -> list:
    """The lemmas of a caption's tokens, in order."""
    return [token.split("/")[0] for token in caption.tokens]


def gerund_lemmas(family: str, params: dict, seed: int) -> list:
    """[the lemmas of each gerund of the params (`gerunds(params, rng(seed))`) as a tagged phrase]."""
    gerunds = registry()[family].gerunds(dict(params), np.random.default_rng(seed))
    return [lemmas_of(tag(render(gerund, "phrase", np.random.default_rng(0)))) for gerund in gerunds]


def round_trip(joints: np.ndarray) -> np.ndarray:
    """Joints after HumanML3D's features and back (the numpy reference of `features_and_joints`, which agrees
    with it to 1e-6 m here and needs no compilation)."""
    skeleton = T2M_SKELETON
    features, _ = reference_humanml3d.process_file(
        joints, skeleton.raw_offsets, skeleton.kinematic_chains, skeleton.face_joints, skeleton.foot_left,
        skeleton.foot_right, skeleton.lower_legs, skeleton.target_offsets(), skeleton.contact_threshold)
    return reference_humanml3d.recover_from_ric(features, 22)


def action_found(family: str, detection, params: dict) -> bool:
    """The detection shows the family with every attribute its params state (`expected_from_params`), within
    the judge's tolerances (`t2lm_jax.eval.families`: counts +-1, ordinal bands with their margins)."""
    expected = F.expected_from_params(family, params)
    return detection.present and all(F._compare(family, name, want, detection) is None
                                     for name, want in expected.items())


@functools.lru_cache(maxsize=None)
def composed(lower: str, upper: str, k: int):
    """(the upper sample, the composed joints, the lower motion's own joints) of composition k of an
    upper-region family during a lower-region one (rng([9, k]) draws the body, the lower motion, the upper one
    and the composition), or None where `compose` makes none of them."""
    rng = np.random.default_rng([9, k])
    body = Body.sample(rng)
    base, action = registry()[lower].generate(rng, body), registry()[upper].generate(rng, body)
    joined = compose(base, action, registry()[upper].parts(action.params), rng)
    if joined is None:
        return None
    return action, realize(joined.track, body), realize(base.track, body)


def found_in_compositions(upper: str, lower: str, count: int = 8) -> tuple[int, int, int]:
    """(found, plain, total) of the first `count` compositions of `upper` during `lower` (`composed`): on how
    many the upper family's action detector finds it with its params' attributes (`action_found`), on how many
    plain lower motions it fires, how many compositions there are."""
    module = detector(upper)
    found = plain = total = 0
    for k in range(count):
        item = composed(lower, upper, k)
        if item is None:
            continue
        action, joints, base = item
        found += action_found(upper, module.detect_action(Kinematics.of(joints)), action.params)
        plain += module.detect_action(Kinematics.of(base)).present
        total += 1
    return found, plain, total
