"""In-place / upper-body procedural families (t2lm_jax/corpus/actions/<name>.py on the poses of
t2lm_jax/corpus/poses.py, contract FAMILIES.md)."""

import functools

import numpy as np
import pytest
from scipy.signal import find_peaks

from t2lm_jax.corpus.body import (
    FPS, HEAD, L_ANKLE, L_FOOT, L_SHOULDER, L_WRIST, NECK, PELVIS, R_ANKLE, R_FOOT, R_SHOULDER, R_WRIST,
    SPINE3, Body, realize,
)
from t2lm_jax.corpus.actions import registry
from t2lm_jax.motion import canonical_joints, features_to_joints, joints_to_features

CONTRACT = {
    "squat": {"count": {1, 2, 3}, "depth": {"shallow", "deep"}, "arms": {"forward", "down"}},
    "sit": {"kind": {"sit_down", "stand_up", "sit_down_and_stand_up"}},
    "wave": {"hand": {"left", "right", "both"}, "count": {2, 3, 4, 5}},
    "raise_arms": {"arms": {"left", "right", "both"}, "direction": {"up", "forward", "sideways"}, "count": {1, 2}},
    "clap": {"count": set(range(2, 9)), "position": {"front", "overhead"}},
    "punch": {"hand": {"left", "right", "alternate"}, "count": set(range(1, 7))},
    "kick": {"leg": {"left", "right"}, "count": {1, 2, 3}, "height": {"low", "high"}, "direction": {"forward", "side"}},
    "bow": {"depth": {"slight", "deep"}, "count": {1, 2}},
    "stretch": {"kind": {"arms_up", "side_bend", "toe_touch"}, "side": {"left", "right", None}},
}
FAMILIES = {name: registry()[name].generate for name in CONTRACT}
SEEDS = range(6)
FEET = {"left": (L_ANKLE, L_FOOT), "right": (R_ANKLE, R_FOOT)}
WRIST = {"left": L_WRIST, "right": R_WRIST}
SHOULDER = {"left": L_SHOULDER, "right": R_SHOULDER}
PAD = 196  # every clip is padded to this length for the HumanML3D functions (one compilation)


@functools.lru_cache(maxsize=None)
def generate(family, seed):
    """(params, body, joints [T, 22, 3]) for one seed; the body is drawn from its own stream."""
    body = Body.sample(np.random.default_rng(10_000 + seed))
    sample = FAMILIES[family](np.random.default_rng(seed), body)
    return sample, body, realize(sample.track, body)


def find(family, count=3, limit=400, **want):
    """The first `count` seeds whose params match `want`."""
    seeds = []
    for seed in range(limit):
        if all(generate(family, seed)[0].params[k] == v for k, v in want.items()):
            seeds.append(seed)
            if len(seeds) == count:
                return seeds
    raise AssertionError(f"fewer than {count} seeds give {family} {want}")


def path_length(points):
    return float(np.linalg.norm(np.diff(points, axis=0), axis=-1).sum())


def entries(signal, threshold):
    """How many times `signal` goes from >= threshold to below it."""
    below = signal < threshold
    return int(below[0]) + int(np.sum(below[1:] & ~below[:-1]))


@functools.lru_cache(maxsize=None)
def features(family, seed):
    joints = generate(family, seed)[2]
    padded = np.concatenate([joints, np.repeat(joints[-1:], PAD - len(joints), axis=0)]).astype(np.float32)
    return np.asarray(joints_to_features(padded))[: len(joints) - 1], padded


def kicking_leg(sample):
    return sample.params["leg"] if sample.family == "kick" else None


# --- contract and general motion quality ----------------------------------------------------------


def test_family_names_and_params_follow_the_contract():
    assert set(FAMILIES) == set(CONTRACT)
    for family, allowed in CONTRACT.items():
        for seed in range(30):
            sample = generate(family, seed)[0]
            assert sample.family == family
            public = {k: v for k, v in sample.params.items() if not k.startswith("_")}
            assert set(public) == set(allowed), family
            for key, value in public.items():
                assert value in allowed[key], (family, key, value)
                assert type(value) in (str, int, type(None)), (family, key, type(value))
    # Every value of every key turns up.
    for family, allowed in CONTRACT.items():
        for key, values in allowed.items():
            seen = {generate(family, s)[0].params[key] for s in range(40)}
            assert seen == values, (family, key, seen)
    assert all(generate("stretch", s)[0].params["side"] is None
               for s in range(30) if generate("stretch", s)[0].params["kind"] != "side_bend")


@pytest.mark.parametrize("family", sorted(CONTRACT))
def test_clips_are_finite_on_the_floor_and_start_and_stop_calmly(family):
    for seed in SEEDS:
        sample, _, joints = generate(family, seed)
        assert joints.shape[1:] == (22, 3) and 40 <= len(joints) <= 196
        assert np.all(np.isfinite(joints))
        assert joints[..., 1].min() >= -1e-6  # nothing under the floor
        feet_y = joints[:, [L_ANKLE, L_FOOT, R_ANKLE, R_FOOT], 1].min(axis=1)
        assert feet_y.max() < 0.01  # some foot on the floor on every frame
        speed = np.linalg.norm(np.diff(joints, axis=0), axis=-1) * FPS
        assert speed[:2].max() < 0.3 and speed[-2:].max() < 0.3, (family, seed)
        # No jumps anywhere: joints move less than 12 m/s (a punch peaks at ~4-5 m/s).
        assert speed.max() < 12.0


@pytest.mark.parametrize("family", sorted(CONTRACT))
def test_planted_feet_stay_put_and_have_contact_flags(family):
    for seed in SEEDS[:4]:
        sample, _, joints = generate(family, seed)
        planted = sample.track.planted > 0.5
        kicking = kicking_leg(sample)
        for index, side in enumerate(("left", "right")):
            both = planted[1:, index] & planted[:-1, index]
            if side != kicking:
                assert both.all()
            step = np.linalg.norm(np.diff(joints[:, list(FEET[side])][..., [0, 2]], axis=0), axis=-1)
            assert step[both].max() < 1e-3, (family, seed, side)
            # Planted feet stay flat on the floor (the toe joint on the ground).
            assert joints[1:, FEET[side][1], 1][both].max() < 0.01
        contacts, _ = features(family, seed)
        flags = {"left": contacts[:, -4:-2], "right": contacts[:, -2:]}
        for side in ("left", "right"):
            if side != kicking:
                assert flags[side].mean() > 0.95, (family, seed, side)
        if kicking:
            assert 0.2 < flags[kicking].mean() < 0.95


@pytest.mark.parametrize("family", sorted(CONTRACT))
def test_humanml3d_round_trip(family):
    for seed in SEEDS[:2]:
        joints = generate(family, seed)[2]
        feats, padded = features(family, seed)
        recovered = np.asarray(features_to_joints(np.asarray(joints_to_features(padded))))[: len(joints) - 1]
        canonical = np.asarray(canonical_joints(padded))[: len(joints) - 1]
        assert np.linalg.norm(recovered - canonical, axis=-1).max() < 1e-4


@pytest.mark.parametrize("family", sorted(CONTRACT))
def test_deterministic_for_a_seed(family):
    body = Body.sample(np.random.default_rng(3))
    a = FAMILIES[family](np.random.default_rng(7), body)
    b = FAMILIES[family](np.random.default_rng(7), body)
    assert a.params == b.params
    np.testing.assert_array_equal(realize(a.track, body), realize(b.track, body))
    c = FAMILIES[family](np.random.default_rng(8), body)
    assert a.track.num_frames != c.track.num_frames or not np.array_equal(a.track.angles, c.track.angles)


# --- parameters change the motion -------------------------------------------------------------------


def wrist_paths(joints, window=slice(None)):
    return {side: path_length(joints[window, WRIST[side]] - joints[window, PELVIS]) for side in ("left", "right")}


@pytest.mark.parametrize("family,key", [("wave", "hand"), ("raise_arms", "arms"), ("punch", "hand")])
def test_one_sided_gestures_move_that_hand(family, key):
    for side in ("left", "right"):
        for seed in find(family, **{key: side}):
            sample, _, joints = generate(family, seed)
            window = slice(None)
            if family == "punch":  # both fists come up into the guard; compare the punching phase
                window = slice(sample.params["_strike_start"], sample.params["_strike_end"] + 1)
            paths = wrist_paths(joints, window)
            assert paths[side] > 3 * paths["right" if side == "left" else "left"], (family, seed, paths)
    both = "alternate" if family == "punch" else "both"
    for seed in find(family, **{key: both}):
        paths = wrist_paths(generate(family, seed)[2])
        assert min(paths.values()) > 0.5 and max(paths.values()) < 2 * min(paths.values())


def test_wave_counts_side_to_side_waves_with_the_hand_raised():
    for seed in find("wave", count=6):
        sample, _, joints = generate("wave", seed)
        sides = ("left", "right") if sample.params["hand"] == "both" else (sample.params["hand"],)
        for side in sides:
            wrist, shoulder = joints[:, WRIST[side]], joints[:, SHOULDER[side]]
            raised = wrist[:, 1] > joints[:, HEAD, 1]
            assert raised.mean() > 0.3
            # Side-to-side: peaks of the wrist's lateral position while raised.
            outward = (wrist[:, 0] - shoulder[:, 0])[raised] * (1 if side == "left" else -1)
            peaks = len(find_peaks(outward, prominence=0.06)[0])
            assert peaks == sample.params["count"], (seed, side, peaks)
            lateral = outward
            swing = np.ptp(lateral[len(lateral) // 4: -len(lateral) // 4])
            assert 0.08 < swing < 0.4


def test_raise_arms_directions():
    for direction in ("up", "forward", "sideways"):
        for seed in find("raise_arms", count=4, direction=direction):
            sample, _, joints = generate("raise_arms", seed)
            side = "left" if sample.params["arms"] in ("left", "both") else "right"
            wrist = joints[:, WRIST[side]]
            rest = wrist[0]
            top = np.argmax(np.linalg.norm(wrist - rest, axis=-1))
            pose = joints[top]
            out = (pose[WRIST[side], 0] - pose[PELVIS, 0]) * (1 if side == "left" else -1)
            height = pose[WRIST[side], 1] - pose[SHOULDER[side], 1]
            ahead = pose[WRIST[side], 2] - pose[SPINE3, 2]
            if direction == "up":
                assert pose[WRIST[side], 1] > pose[HEAD, 1] + 0.2
            elif direction == "forward":
                assert ahead > 0.35 and abs(height) < 0.12 and out < 0.3
            else:
                assert out > 0.5 and abs(height) < 0.12 and abs(ahead) < 0.15
            # count = number of raises (wrist above mid height between rest and top)
            level = (wrist[:, 1] - rest[1]) / (wrist[top, 1] - rest[1])
            assert entries(-level, -0.5) == sample.params["count"]


def test_clap_hands_meet_count_times_where_asked():
    for position in ("front", "overhead"):
        for seed in find("clap", count=5, position=position):
            sample, _, joints = generate("clap", seed)
            gap = np.linalg.norm(joints[:, L_WRIST] - joints[:, R_WRIST], axis=-1)
            assert entries(gap, 0.10) == sample.params["count"], (seed, gap.round(2))
            assert gap.min() < 0.08
            met = gap < 0.10
            hands = (joints[met, L_WRIST] + joints[met, R_WRIST]) / 2
            if position == "front":
                assert np.all(hands[:, 2] > joints[met, SPINE3, 2] + 0.2)
                assert np.all((hands[:, 1] > joints[met, PELVIS, 1] + 0.2) & (hands[:, 1] < joints[met, NECK, 1]))
            else:
                assert np.all(hands[:, 1] > joints[met, HEAD, 1] + 0.1)
            # Claps are 2-3 per second.
            times = np.flatnonzero(met[1:] & ~met[:-1])
            if len(times) > 1:
                assert 0.3 < np.diff(times).mean() / FPS < 0.55


def test_punches_are_fast_extensions_from_a_guard():
    for seed in find("punch", count=6):
        sample, body, joints = generate("punch", seed)
        arm = body.bone_lengths[[18, 20]].sum()
        # How far each fist is out in front of its shoulder, in arm lengths.
        reach = {side: (joints[:, WRIST[side], 2] - joints[:, SHOULDER[side], 2]) / arm for side in ("left", "right")}
        extended = sum(entries(-reach[side], -0.8) for side in ("left", "right"))
        assert extended == sample.params["count"]
        start = sample.params["_strike_start"]
        for side in ("left", "right"):  # fists up in the guard, elbows bent
            assert 0.2 < reach[side][start] < 0.6
            assert joints[start, WRIST[side], 1] > joints[start, SHOULDER[side], 1] - 0.1
            bent = np.linalg.norm(joints[start, WRIST[side]] - joints[start, SHOULDER[side]]) / arm
            assert bent < 0.7
        speed = np.linalg.norm(np.diff(joints[:, [L_WRIST, R_WRIST]], axis=0), axis=-1).max() * FPS
        assert 2.0 < speed < 8.0
        # A punch goes from guard to full extension in 0.15-0.25 s (3-5 frames).
        side = "left" if reach["left"].max() > reach["right"].max() else "right"
        r = reach[side]
        first_peak = np.flatnonzero(r > 0.8)[0]
        rise = first_peak - np.flatnonzero(r[:first_peak] < 0.55)[-1]
        assert 2 <= rise <= 5
        assert np.all(joints[:, [L_WRIST, R_WRIST], 2] - joints[:, [PELVIS], 2] > -0.15)


def test_kicks_lift_the_named_leg_high_or_low_forward_or_sideways():
    peaks = {}
    for leg in ("left", "right"):
        for seed in find("kick", count=8, leg=leg):
            sample, _, joints = generate("kick", seed)
            stance = "right" if leg == "left" else "left"
            foot = joints[:, FEET[leg][1]]
            assert joints[:, list(FEET[stance]), 1].min(axis=1).max() < 0.01
            top = np.argmax(np.linalg.norm(foot - foot[0], axis=-1))  # the kick at full extension
            moved = foot[top] - foot[0]
            if sample.params["direction"] == "side":
                outward = moved[0] * (1 if leg == "left" else -1)
                assert outward > abs(moved[2]) and outward > 0.3
            else:
                assert moved[2] > abs(moved[0]) and moved[2] > 0.3
            knee = joints[:, 4 if leg == "left" else 5, 1]
            lifts = entries(-knee, -(knee[0] + 0.1))  # the knee comes up once per kick
            assert lifts == sample.params["count"]
            key = (sample.params["direction"], sample.params["height"])
            peaks.setdefault(key, []).append(foot[:, 1].max())
    for direction in ("forward", "side"):
        low, high = peaks[(direction, "low")], peaks[(direction, "high")]
        assert min(high) > max(low), (direction, low, high)
    assert min(peaks[("forward", "high")]) > 0.5  # about hip height


def test_squat_depth_and_count():
    drops = {"shallow": [], "deep": []}
    for seed in find("squat", count=10):
        sample, _, joints = generate("squat", seed)
        pelvis = joints[:, PELVIS, 1]
        drop = (pelvis[0] - pelvis.min()) / pelvis[0]
        drops[sample.params["depth"]].append(drop)
        assert entries(pelvis, pelvis[0] * (1 - drop / 2)) == sample.params["count"]
        # Heels down: the ankles stay at their standing height.
        assert np.ptp(joints[:, [L_ANKLE, R_ANKLE], 1]) < 0.005
        # Trunk leans forward at the bottom.
        bottom = np.argmin(pelvis)
        assert joints[bottom, NECK, 2] - joints[bottom, PELVIS, 2] > 0.1
        if sample.params["arms"] == "forward":
            assert np.all(joints[bottom, [L_WRIST, R_WRIST], 2] - joints[bottom, NECK, 2] > 0.3)
    assert min(drops["deep"]) > max(drops["shallow"])
    assert min(drops["deep"]) > 0.3


def test_sit_goes_down_to_a_seat_and_up():
    for kind in ("sit_down", "stand_up", "sit_down_and_stand_up"):
        for seed in find("sit", count=3, kind=kind):
            joints = generate("sit", seed)[2]
            pelvis = joints[:, PELVIS, 1]
            standing = pelvis.max()
            seated = pelvis.min()
            assert seated < 0.65 * standing
            if kind == "sit_down":
                assert pelvis[0] > 0.95 * standing and pelvis[-1] < 0.65 * standing
            elif kind == "stand_up":
                assert pelvis[0] < 0.65 * standing and pelvis[-1] > 0.95 * standing
            else:
                assert pelvis[0] > 0.95 * standing and pelvis[-1] > 0.95 * standing
            # Thighs about horizontal while seated.
            low = pelvis < seated + 0.01
            thigh = joints[low][:, [4, 5]] - joints[low][:, [1, 2]]
            angle = np.degrees(np.arctan2(-thigh[..., 1], thigh[..., 2]))
            assert np.all(np.abs(angle) < 15)


def test_bow_depth_and_count():
    forward = {"slight": [], "deep": []}
    for seed in find("bow", count=10):
        sample, _, joints = generate("bow", seed)
        head = joints[:, HEAD, 2] - joints[:, PELVIS, 2]
        reach = head.max() - head[0]
        forward[sample.params["depth"]].append(reach)
        assert entries(-head, -(head[0] + reach / 2)) == sample.params["count"]
    assert min(forward["deep"]) > max(forward["slight"]) + 0.15
    assert min(forward["slight"]) > 0.1


def test_stretch_kinds():
    for side, sign in (("left", 1.0), ("right", -1.0)):
        for seed in find("stretch", kind="side_bend", side=side):
            joints = generate("stretch", seed)[2]
            lateral = sign * (joints[:, HEAD, 0] - joints[:, PELVIS, 0])
            assert lateral.max() > 0.15 and lateral.min() > -0.05
            assert np.mean(joints[:, [L_WRIST, R_WRIST], 1].min(axis=1) > joints[:, HEAD, 1]) > 0.3
    for seed in find("stretch", kind="arms_up"):
        joints = generate("stretch", seed)[2]
        assert np.mean(joints[:, [L_WRIST, R_WRIST], 1].min(axis=1) > joints[:, HEAD, 1] + 0.2) > 0.3
    for seed in find("stretch", kind="toe_touch"):
        joints = generate("stretch", seed)[2]
        assert joints[:, [L_WRIST, R_WRIST], 1].min() < 0.3  # hands down at the feet
        knee = joints[:, [1, 2]] - joints[:, [4, 5]], joints[:, [7, 8]] - joints[:, [4, 5]]
        cos = np.sum(knee[0] * knee[1], -1) / np.linalg.norm(knee[0], axis=-1) / np.linalg.norm(knee[1], axis=-1)
        assert np.degrees(np.arccos(cos)).min() > 165  # knees mostly straight


def test_solve_arm_puts_the_wrist_on_reachable_targets_by_the_full_forward_kinematics():
    # solve_arm walks only the shoulder-elbow-wrist chain from the base pose; the whole skeleton's forward
    # kinematics (body_frame_joints) of the pose it returns must put the wrist on a reachable target.
    from t2lm_jax.corpus.body import Body, PoseTrack, body_frame_joints
    from t2lm_jax.corpus.poses import WRIST, apply_arm, solve_arm

    rng = np.random.default_rng(5)
    lower, upper = np.array([-1.0, -1.0, -1.0, 0.0]), np.array([3.0, 3.0, 2.0, 2.5])
    for trial in range(8):
        body, side = Body.sample(rng), ("left", "right")[trial % 2]
        base = rng.normal(scale=0.15, size=(22, 3))
        reference = PoseTrack.standing(1)
        reference.angles[0] = base
        apply_arm(reference, side, rng.uniform([0.2, 0.1, -0.3, 0.2], [1.6, 1.2, 0.6, 1.8]))
        target = body_frame_joints(reference, body)[0, WRIST[side]]  # reachable by construction
        pose = solve_arm(body, side, target, np.array([0.9, 0.6, 0.1, 1.0]), lower, upper, base=base,
                         regularise=1e-6)
        solved = PoseTrack.standing(1)
        solved.angles[0] = base
        apply_arm(solved, side, pose)
        np.testing.assert_allclose(body_frame_joints(solved, body)[0, WRIST[side]], target, atol=1e-4)
