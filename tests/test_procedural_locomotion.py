"""Locomotion families of the starter corpus: shape, floor, foot contacts, parameters, smoothness,
the HumanML3D round trip and determinism (fixed seeds; numbers measured are in the comments)."""

import functools

import numpy as np
import pytest

from t2lm_jax.corpus.actions import registry
from t2lm_jax.corpus.actions import walk as walk_family
from t2lm_jax.corpus.body import Body, realize
from t2lm_jax.motion import canonical_joints, features_to_joints, joints_to_features

LOCOMOTION = {name: registry()[name].generate
              for name in ("walk", "walk_sideways", "run", "jump", "turn", "side_step", "hop")}
FAMILIES = sorted(LOCOMOTION)
SEEDS = range(6)
FEET = {"left": (7, 10), "right": (8, 11)}  # ankle, toe joints
FPS = 20


def body_for(seed):
    return Body.sample(np.random.default_rng(1000 + seed))


@functools.lru_cache(maxsize=None)
def sample(family, seed):
    body = body_for(seed)
    action = LOCOMOTION[family](np.random.default_rng(seed), body)
    return action, realize(action.track, body)


def all_samples():
    return [(family, seed) + sample(family, seed) for family in FAMILIES for seed in SEEDS]


def facing(joints):
    """[T] heading (rad, left positive) from hips and shoulders: forward = across x up, across = left - right."""
    across = joints[:, 1] - joints[:, 2] + joints[:, 16] - joints[:, 17]
    forward = np.cross(across, [0.0, 1.0, 0.0])
    return np.unwrap(np.arctan2(forward[:, 0], forward[:, 2]))


def heading_change_deg(joints):
    psi = facing(joints)
    return np.rad2deg(psi[-3:].mean() - psi[:3].mean())


def initial_frame(joints):
    """Unit forward and left (horizontal) of the first frame."""
    psi = facing(joints)[:3].mean()
    forward = np.array([np.sin(psi), 0.0, np.cos(psi)])
    return forward, np.cross([0.0, 1.0, 0.0], forward)


def middle_speed(joints):
    """Mean horizontal root speed (m/s) over the middle half of the clip."""
    speed = np.linalg.norm(np.diff(joints[:, 0, [0, 2]], axis=0), axis=-1) * FPS
    quarter = len(speed) // 4
    return speed[quarter: len(speed) - quarter].mean()


def test_registry_has_the_contract_names():
    assert set(LOCOMOTION) == {"walk", "walk_sideways", "run", "jump", "turn", "side_step", "hop"}


@pytest.mark.parametrize("family", FAMILIES)
def test_shape_floor_and_params(family):
    for seed in SEEDS:
        action, joints = sample(family, seed)
        assert action.family == family
        assert joints.shape[1:] == (22, 3) and 40 <= joints.shape[0] <= 196
        assert np.isfinite(joints).all()
        assert joints[..., 1].min() >= -1e-6  # no ground penetration
        stance = action.track.planted.max(axis=1) > 0.5
        feet_y = joints[:, [7, 8, 10, 11], 1].min(axis=1)
        assert feet_y[stance].max() < 0.01  # a planted foot touches the floor
        for key, value in action.params.items():
            assert value is None or isinstance(value, (str, int, float, bool)), (key, value)


def test_param_values_follow_the_contract():
    allowed = {
        "walk": dict(direction={"forward", "backward"}, speed={"slow", "normal", "fast"},
                     path={"straight", "circle", "turn"}, turn_side={"left", "right", None}),
        "walk_sideways": dict(side={"left", "right"}, speed={"slow", "normal", "fast"}),
        "run": dict(speed={"jog", "run", "sprint"}, path={"straight", "turn"}, turn_side={"left", "right", None}),
        "jump": dict(kind={"in_place", "forward"}, height={"low", "high"}),
        "turn": dict(side={"left", "right"}, angle_deg={45, 90, 135, 180, 270, 360}),
        "side_step": dict(side={"left", "right"}),
        "hop": dict(foot={"left", "right"}, direction={"in_place", "forward"}),
    }
    for family in FAMILIES:
        for seed in range(12):
            params = LOCOMOTION[family](np.random.default_rng(seed), body_for(seed)).params
            for key, values in allowed[family].items():
                assert params[key] in values, (family, key, params[key])
            if family == "walk":
                if params["path"] == "turn":
                    assert params["turn_deg"] in (45, 90, 135, 180) and params["turn_side"] is not None
                elif params["path"] == "circle":
                    assert 270 <= params["turn_deg"] <= 360
                else:
                    assert params["turn_deg"] == 0 and params["turn_side"] is None
                assert isinstance(params["steps"], int)
            if family == "jump":
                assert 1 <= params["count"] <= 3
                assert (params["distance_m"] == 0.0) == (params["kind"] == "in_place")
            if family == "side_step":
                assert 1 <= params["steps"] <= 4
            if family == "hop":
                assert 2 <= params["count"] <= 6


def padded(joints, length=196):
    """Clips padded to one length by repeating the last frame (one compilation for all; exact: the
    floor is a minimum, facing/origin come from frame 0, recovery is causal)."""
    return np.concatenate([joints, np.repeat(joints[-1:], length - len(joints), axis=0)])


def features_of(joints, fix_heading_wrap=False):
    features = joints_to_features(padded(joints), fix_heading_wrap=fix_heading_wrap, length_bucket=None)
    return np.asarray(features)[: len(joints) - 1]


def test_foot_sliding_on_contact_frames():
    """Where HumanML3D's contact flag is set, the flagged joint barely moves horizontally.

    Measured (6 seeds per family), mean horizontal speed of flagged foot joints near the floor
    (within 2 cm of their standing height): 0.003-0.058 m/s; over all flagged frames, which with the
    0.002 m^2 threshold (0.89 m/s) include slow early/late swing frames: walk 0.11-0.16, turn
    0.04-0.10, others <= 0.07 m/s; hop up to 0.29 (the held-up foot moves with the body slower than
    the threshold, so it is 'in contact' by the flag). Planted feet move < 1e-12 m per frame.
    """
    near, flagged = {}, {}
    for family, seed, action, joints in all_samples():
        contacts = features_of(joints)[:, -4:] > 0.5
        points = [7, 10, 8, 11]
        step = np.linalg.norm(np.diff(joints[:, points][:, :, [0, 2]], axis=0), axis=-1) * FPS
        low = joints[:-1, points, 1] < joints[0, points, 1] + 0.02
        near[family] = max(near.get(family, 0.0), float(step[contacts & low].mean()))
        flagged[family] = max(flagged.get(family, 0.0), float(step[contacts].mean()))
        planted = action.track.planted
        for index, side in enumerate(("left", "right")):
            both = (planted[1:, index] > 0.5) & (planted[:-1, index] > 0.5)
            moved = np.linalg.norm(np.diff(joints[:, FEET[side]][:, :, [0, 2]], axis=0), axis=-1)
            assert moved[both].max(initial=0.0) < 1e-3, (family, seed, side)
    assert max(near.values()) < 0.1, near
    assert max(v for k, v in flagged.items() if k != "hop") < 0.2, flagged


def test_walk_direction_and_speed():
    forward_disp, speeds = {}, {}
    for seed in range(3):
        body = body_for(seed)
        for direction in ("forward", "backward"):
            for speed in ("slow", "normal", "fast"):
                action = walk_family.walk_with(np.random.default_rng(seed), body, direction, speed, "straight", steps=8)
                joints = realize(action.track, body)
                forward, _ = initial_frame(joints)
                displacement = (joints[-1, 0] - joints[0, 0]) @ forward
                forward_disp[seed, direction, speed] = displacement
                speeds[seed, direction, speed] = middle_speed(joints)
                assert abs(heading_change_deg(joints)) < 5
        for speed in ("slow", "normal", "fast"):
            assert forward_disp[seed, "forward", speed] > 1.0
            assert forward_disp[seed, "backward", speed] < -0.5
        for direction in ("forward", "backward"):
            # measured forward slow/normal/fast ~0.75/1.15/1.55 m/s (backward ~0.6x)
            assert speeds[seed, direction, "slow"] < speeds[seed, direction, "normal"] < speeds[seed, direction, "fast"]


def test_run_is_faster_than_walk():
    for seed in range(3):
        body = body_for(seed)
        walk = realize(walk_family.walk_with(np.random.default_rng(seed), body, "forward", "fast", "straight", steps=8).track, body)
        running = sample("run", seed)[1]
        assert middle_speed(running) > 1.3 * middle_speed(walk)


def _collect(family, predicate, count, limit=60):
    found = []
    for seed in range(limit):
        action, joints = sample(family, seed) if seed in SEEDS else _fresh(family, seed)
        if predicate(action.params):
            found.append((action, joints))
        if len(found) == count:
            break
    assert len(found) == count, family
    return found


@functools.lru_cache(maxsize=None)
def _fresh(family, seed):
    body = body_for(seed)
    action = LOCOMOTION[family](np.random.default_rng(seed), body)
    return action, realize(action.track, body)


def test_heading_changes_match_the_params():
    """Turns, circles and turning in place: measured heading change within 20 deg (errors seen < 8)."""
    errors = []
    sign = {"left": 1.0, "right": -1.0}
    for action, joints in _collect("walk", lambda p: p["path"] != "straight", 6):
        expected = sign[action.params["turn_side"]] * action.params["turn_deg"]
        errors.append(heading_change_deg(joints) - expected)
    for action, joints in _collect("run", lambda p: p["path"] == "turn", 3):
        expected = sign[action.params["turn_side"]] * action.params["turn_deg"]
        errors.append(heading_change_deg(joints) - expected)
    for action, joints in _collect("turn", lambda p: True, 8):
        expected = sign[action.params["side"]] * action.params["angle_deg"]
        errors.append(heading_change_deg(joints) - expected)
    assert np.max(np.abs(errors)) < 20, errors


@pytest.mark.parametrize("family", ["walk_sideways", "side_step"])
def test_sideways_moves_to_the_named_side(family):
    for seed in SEEDS:
        action, joints = sample(family, seed)
        forward, left = initial_frame(joints)
        displacement = joints[-1, 0] - joints[0, 0]
        lateral = displacement @ left * (1 if action.params["side"] == "left" else -1)
        assert lateral > 0.2 and abs(displacement @ forward) < 0.25 * lateral
        assert abs(heading_change_deg(joints)) < 10


def test_jump_height_and_distance():
    rises = {"low": [], "high": []}
    for seed in range(12):
        action, joints = _fresh("jump", seed)
        rises[action.params["height"]].append(joints[:, 0, 1].max() - joints[0, 0, 1])
        forward, _ = initial_frame(joints)
        travelled = (joints[-1, 0] - joints[0, 0]) @ forward
        if action.params["kind"] == "forward":
            assert abs(travelled - action.params["distance_m"]) < 0.4 * action.params["distance_m"]
        else:
            assert abs(travelled) < 0.1
        airborne = joints[:, [7, 8, 10, 11], 1].min(axis=1) > 0.02
        assert airborne.any()  # a flight phase
    assert rises["low"] and rises["high"]
    assert min(rises["high"]) > max(rises["low"]), rises


def test_hop_touches_down_only_on_the_named_foot():
    for seed in range(8):
        action, joints = _fresh("hop", seed)
        index = 0 if action.params["foot"] == "left" else 1
        hop_feet = list(FEET[action.params["foot"]])
        free_feet = list(FEET["right" if index == 0 else "left"])
        track = action.track
        flights = np.flatnonzero((track.planted.max(axis=1) < 0.5) & (joints[:, hop_feet, 1].min(axis=1) > 0.005))
        first, last = flights[0], flights[-1]
        assert joints[first: last + 1, free_feet, 1].min() > 0.03  # the free foot stays up
        assert joints[first: last + 1, hop_feet, 1].min() < 0.005  # the hopping foot lands
        assert len(np.split(flights, np.flatnonzero(np.diff(flights) > 1) + 1)) == action.params["count"]


def test_smooth_start_and_stop():
    for family, seed, action, joints in all_samples():
        speed = np.linalg.norm(np.diff(joints, axis=0), axis=-1) * FPS
        assert speed[:2].max() < 0.3 and speed[-2:].max() < 0.3, (family, seed)


def test_humanml3d_round_trip():
    """features_to_joints(joints_to_features(j)) reproduces the canonical positions (< 0.1 mm).

    Clips turning through 'facing backward' need fix_heading_wrap (HumanML3D's arcsin wrap)."""
    for family, seed, action, joints in all_samples():
        psi = facing(joints)
        wraps = bool(np.abs(psi - psi[0]).max() > np.deg2rad(170))
        features = joints_to_features(padded(joints), fix_heading_wrap=wraps, length_bucket=None)
        recovered = np.asarray(features_to_joints(features))[: len(joints) - 1]
        canonical = np.asarray(canonical_joints(padded(joints)))[: len(joints) - 1]
        assert np.abs(recovered - canonical).max() < 1e-4, (family, seed)


def test_deterministic():
    for family in FAMILIES:
        body = body_for(3)
        a = LOCOMOTION[family](np.random.default_rng(11), body)
        b = LOCOMOTION[family](np.random.default_rng(11), body)
        assert a.params == b.params
        np.testing.assert_array_equal(realize(a.track, body), realize(b.track, body))
