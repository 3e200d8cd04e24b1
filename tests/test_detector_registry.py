"""The family detector registry (t2lm_jax/eval/detectors/, one module per family spec) and the action /
context split of the upper-region detectors: `detect_action` finds the action whatever the legs do (an arm
action composed onto a walk, built here from the corpus generators), `detect` still asks for its context,
and `detect_action` does not fire on the lower-region families' own arm movements."""

import numpy as np
import pytest

from t2lm_jax.errors import T2LMError
from t2lm_jax.eval import detectors
from t2lm_jax.eval import families as F
from t2lm_jax.eval.detectors import DETECTORS, available, check_registry, detector
from t2lm_jax.eval.kinematics import (
    L_COLLAR,
    L_ELBOW,
    L_SHOULDER,
    L_WRIST,
    R_COLLAR,
    R_ELBOW,
    R_SHOULDER,
    R_WRIST,
    SPINE3,
    Kinematics,
    facing_angles,
)
from t2lm_jax.families import family_names, spec

UPPER = ("clap", "punch", "raise_arms", "wave")
# Lower-region families and the arm movement each makes of its own (swing, counterbalance, hands on thighs).
LOWER = ("run", "side_step", "sit", "squat", "turn", "walk", "walk_sideways")
ARMS = [L_COLLAR, R_COLLAR, L_SHOULDER, R_SHOULDER, L_ELBOW, R_ELBOW, L_WRIST, R_WRIST]


# ----------------------------------------------------------------------------------------------------------
# the registry


def test_every_detector_module_has_a_spec_and_follows_the_contract():
    names = available()
    assert set(UPPER) | set(LOWER) <= set(names)
    assert list(DETECTORS) == list(names) and set(names) <= set(family_names())
    for name in names:
        module = detector(name)
        assert module.FAMILY == name and callable(module.detect)
        if spec(name).region == "upper":
            assert callable(module.detect_action), name
        assert detectors.detect_action(name) is getattr(module, "detect_action", module.detect)
        assert DETECTORS[name] is module.detect


def test_the_detector_registry_holds_the_spec_names():
    # Strict: a spec without a detector module (or the other way round) is named.
    check_registry()


def test_a_spec_without_a_detector_module_is_named_only_when_asked_for(monkeypatch):
    names = tuple(family_names()) + ("moonwalk",)
    monkeypatch.setattr("t2lm_jax.eval.detectors.family_names", lambda: names)
    monkeypatch.setattr("t2lm_jax.eval.families.family_names", lambda: names)
    assert "moonwalk" not in DETECTORS and "walk" in DETECTORS  # the others keep working
    with pytest.raises(T2LMError, match=r"'moonwalk' has a spec .* no detector module t2lm_jax/eval/detectors/"
                                        r"moonwalk\.py"):
        detector("moonwalk")
    with pytest.raises(T2LMError, match="moonwalk"):
        F.detect(np.zeros((10, 22, 3)), "moonwalk")
    with pytest.raises(T2LMError, match="moonwalk"):
        check_registry()
    with pytest.raises(T2LMError, match="unknown action family 'moonwalker'"):
        detector("moonwalker")


def test_expected_from_params_uses_the_family_rules():
    walk = {"direction": "forward", "speed": "slow", "path": "straight", "turn_side": "left", "turn_deg": 0,
            "_speed_mps": 0.9}
    assert F.expected_from_params("walk", walk) == {"direction": "forward", "speed": "slow", "path": "straight"}
    assert F.expected_from_params("run", dict(walk, speed="jog", path="turn", turn_deg=90, direction=None)) == \
        {"speed": "jog", "path": "turn", "turn_side": "left", "turn_deg": 90}
    assert F.expected_from_params("stretch", {"kind": "arms_up", "side": "left"}) == {"kind": "arms_up"}
    assert F.expected_from_params("stretch", {"kind": "side_bend", "side": "left"}) == \
        {"kind": "side_bend", "side": "left"}
    assert F.expected_from_params("squat", {"count": 2, "depth": "deep", "arms": "forward"}) == \
        {"count": 2, "depth": "deep"}  # the default: the spec's attributes the params state
    assert F.attributes("wave") == dict(spec("wave").attributes) and F.side_attribute("wave") == "hand"
    assert F.short("walk_sideways") == spec("walk_sideways").short


# ----------------------------------------------------------------------------------------------------------
# compositions built from the corpus generators


def _generators():
    try:
        from t2lm_jax.corpus import families
    except ImportError as error:  # the corpus is refactored by others: skip, never fail, while it is
        pytest.skip(f"the corpus generators cannot be imported now: {error}")
    return families()


def _motion(family: str, seed: int):
    """(params, world joints [T, 22, 3]) of one generator sample."""
    from t2lm_jax.corpus.body import Body, realize

    rng = np.random.default_rng([seed, 7])
    body = Body.sample(rng)
    sample = _generators()[family](rng, body)
    return dict(sample.params), realize(sample.track, body)


def _yaw(angle: np.ndarray) -> np.ndarray:
    """[..., 3, 3] rotations about +y: forward (0, 0, 1) to (sin a, 0, cos a)."""
    c, s, zero, one = np.cos(angle), np.sin(angle), np.zeros_like(angle), np.ones_like(angle)
    return np.stack([np.stack([c, zero, s], -1), np.stack([zero, one, zero], -1), np.stack([-s, zero, c], -1)], -2)


def compose(lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """The lower motion with the arm joints (collars, shoulders, elbows, wrists) of the upper one, frame by
    frame relative to spine3 and to each motion's own facing; the upper motion's last frame (at rest) is held
    when it is the shorter one."""
    lower, upper = np.array(lower, np.float64), np.asarray(upper, np.float64)[:len(lower)]
    if len(upper) < len(lower):
        upper = np.concatenate([upper, np.repeat(upper[-1:], len(lower) - len(upper), 0)])
    relative = upper[:, ARMS] - upper[:, SPINE3:SPINE3 + 1]
    local = np.einsum("tji,tkj->tki", _yaw(facing_angles(upper)), relative)  # into the upper body's frame
    out = lower.copy()
    out[:, ARMS] = lower[:, SPINE3:SPINE3 + 1] + np.einsum("tij,tkj->tki", _yaw(facing_angles(lower)), local)
    return out


def _matches(detection, expected: dict) -> list[str]:
    """The expected attributes the detection misses (counts within +-1)."""
    wrong = []
    for name, want in expected.items():
        got = detection.attributes.get(name)
        if F.attributes(detection.family)[name] == "count":
            ok = got is not None and abs(got - want) <= F.COUNT_TOLERANCE
        else:
            ok = got == want or want in detection.accepts.get(name, ())
        if not ok:
            wrong.append(f"{name}: expected {want}, measured {got}")
    return wrong


def _composed(upper: str, lower: str = "walk", seeds=range(40), count: int = 2):
    """(upper params, lower params, composed joints) for the first `count` seeds whose upper motion is no
    longer than the lower one."""
    out = []
    for seed in seeds:
        lower_params, lower_joints = _motion(lower, seed)
        upper_params, upper_joints = _motion(upper, 1000 + seed)
        if len(upper_joints) <= len(lower_joints):
            out.append((upper_params, lower_params, compose(lower_joints, upper_joints)))
        if len(out) == count:
            return out
    raise AssertionError(f"no {upper} motion short enough for a {lower}")


def test_composing_a_motion_with_itself_changes_nothing():
    _, joints = _motion("wave", 0)
    np.testing.assert_allclose(compose(joints, joints), joints, atol=1e-9)


@pytest.mark.parametrize("upper", UPPER)
def test_detect_action_finds_an_arm_action_during_a_walk_and_detect_keeps_its_context(upper):
    module = detector(upper)
    for upper_params, walk_params, joints in _composed(upper):
        kin = Kinematics.of(joints)
        action = module.detect_action(kin)
        assert action.present, (upper_params, action.summary)
        assert not _matches(action, F.expected_from_params(upper, upper_params)), (upper_params, action.summary)
        walk = F.judge(joints, "walk", F.expected_from_params("walk", walk_params))  # the legs still walk
        assert walk.passed, (walk_params, walk.reason)
        full = module.detect(kin)
        if upper in ("raise_arms", "punch"):  # upright stance / planted feet: no raise or punch while walking
            assert not full.present, (upper_params, full.summary)
        else:  # waves and claps have always been judged by the arms alone
            assert full == action


@pytest.mark.parametrize("upper", UPPER)
def test_detect_action_keeps_the_standing_action_of_detect(upper):
    module = detector(upper)
    for seed in range(3):
        params, joints = _motion(upper, seed)
        kin = Kinematics.of(joints)
        full, action = module.detect(kin), module.detect_action(kin)
        assert full.present and action.present, (params, full.summary, action.summary)
        assert action.attributes == full.attributes and not _matches(action, F.expected_from_params(upper, params))


@pytest.mark.parametrize("lower", LOWER)
def test_detect_action_does_not_fire_on_the_arms_of_lower_body_families(lower):
    for seed in range(4):
        params, joints = _motion(lower, seed)
        kin = Kinematics.of(joints)
        fired = {name: detector(name).detect_action(kin).summary for name in UPPER
                 if detector(name).detect_action(kin).present}
        assert not fired, (lower, params, fired)
