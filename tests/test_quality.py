"""t2lm_jax.motion.quality against explicit-loop numpy references and motions of known speed."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from t2lm_jax.errors import T2LMError
from t2lm_jax.motion import KIT_SKELETON, T2M_SKELETON, canonical_joints, joints_to_features
from t2lm_jax.motion import quality

FEET = (7, 10, 8, 11)  # left ankle, left toe, right ankle, right toe
FPS = 20.0


# ------------------------------------------------------------------------------------------------
# References, written with loops


def ref_contacts(joints, threshold=0.002, feet=FEET):
    steps = joints.shape[0] - 1
    out = np.zeros((steps, 4), bool)
    for t in range(steps):
        for k, j in enumerate(feet):
            d = [joints[t + 1, j, c] - joints[t, j, c] for c in range(3)]
            out[t, k] = d[0] ** 2 + d[1] ** 2 + d[2] ** 2 < threshold
    return out


def ref_skating(joints, contacts, fps=FPS, feet=FEET):
    sums = {"mean": 0.0, "left": 0.0, "right": 0.0}
    counts = {"mean": 0, "left": 0, "right": 0}
    for t in range(joints.shape[0] - 1):
        for k, j in enumerate(feet):
            if not contacts[t, k]:
                continue
            dx = joints[t + 1, j, 0] - joints[t, j, 0]
            dz = joints[t + 1, j, 2] - joints[t, j, 2]
            speed = (dx * dx + dz * dz) ** 0.5 * fps
            for key in ("mean", "left" if k < 2 else "right"):
                sums[key] += speed
                counts[key] += 1
    return {k: (sums[k] / counts[k] if counts[k] else float("nan")) for k in sums}


def ref_penetration(joints, floor=0.0, tolerance=0.01):
    deepest, below = 0.0, 0
    for t in range(joints.shape[0]):
        lowest = min(joints[t, j, 1] for j in range(joints.shape[1]))
        deepest = max(deepest, floor - lowest)
        below += lowest < floor - tolerance
    return deepest, below / joints.shape[0]


# ------------------------------------------------------------------------------------------------
# Motions


def standing_pose(skeleton=T2M_SKELETON) -> np.ndarray:
    """[J, 3] rest pose from the target offsets, lowest joint on the floor."""
    offsets = skeleton.target_offsets()
    pose = np.zeros((skeleton.num_joints, 3))
    for joint, parent in enumerate(skeleton.parents):
        if parent >= 0:
            pose[joint] = pose[parent] + offsets[joint]
    pose[:, 1] -= pose[:, 1].min()
    return pose


def wiggly_motion(seed=0, frames=50) -> np.ndarray:
    """Random small per-frame steps: some foot steps under the threshold, some over."""
    rng = np.random.default_rng(seed)
    steps = rng.normal(scale=0.03, size=(frames, 22, 3))
    steps[rng.random(frames) < 0.4] *= 0.2
    return standing_pose() + np.cumsum(steps, axis=0) - np.array([0, 0.05, 0])


def test_contacts_and_skating_match_loop_references():
    joints = wiggly_motion()
    contacts = np.asarray(quality.foot_contacts(joints))
    expected = ref_contacts(joints)
    assert 0.1 < expected.mean() < 0.9  # both kinds of steps occur
    np.testing.assert_array_equal(contacts, expected)
    skating = quality.foot_skating_speed(joints, fps=FPS)
    reference = ref_skating(joints, expected)
    for key in ("mean", "left", "right"):
        np.testing.assert_allclose(getattr(skating, key), reference[key], rtol=1e-10)
    np.testing.assert_allclose(skating.contact_fraction, expected.mean())
    # Other thresholds and fps are passed through.
    np.testing.assert_array_equal(quality.foot_contacts(joints, threshold=0.0005), ref_contacts(joints, 0.0005))
    np.testing.assert_allclose(quality.foot_skating_speed(joints, fps=30).mean, ref_skating(joints, expected, 30)["mean"])


def test_jax_inputs_jit_and_batches_agree_with_numpy():
    motions = np.stack([wiggly_motion(1), wiggly_motion(2)]).astype(np.float32)
    jitted = jax.jit(lambda j: quality.foot_skating_speed(j))
    batched = jitted(jnp.asarray(motions))
    assert isinstance(batched.mean, jax.Array) and batched.mean.shape == (2,)
    for index in range(2):
        single = quality.foot_skating_speed(motions[index])
        assert isinstance(single.mean, np.floating | np.ndarray)
        np.testing.assert_allclose(batched.mean[index], single.mean, rtol=1e-5)
        np.testing.assert_allclose(batched.left[index], single.left, rtol=1e-5)
        np.testing.assert_array_equal(np.asarray(quality.foot_contacts(jnp.asarray(motions)))[index],
                                      ref_contacts(motions[index]))
        pen = jax.jit(quality.ground_penetration)(jnp.asarray(motions))
        np.testing.assert_allclose(pen.max_depth[index], ref_penetration(motions[index])[0], rtol=1e-5)


def test_contacts_match_the_feature_channels():
    joints = wiggly_motion(3, frames=30).astype(np.float32)
    features = np.asarray(joints_to_features(joints))
    canonical = np.asarray(canonical_joints(joints))
    np.testing.assert_array_equal(quality.foot_contacts(canonical).astype(np.float32), features[:, -4:])


def test_stationary_feet_do_not_skate():
    joints = np.repeat(standing_pose()[None], 40, axis=0)
    skating = quality.foot_skating_speed(joints)
    assert skating.contact_fraction == 1.0
    assert skating.mean == 0.0 and skating.left == 0.0 and skating.right == 0.0


@pytest.mark.parametrize("speed", [0.1, 0.5, 0.85])
def test_sliding_body_skates_at_its_speed(speed):
    frames = 40
    direction = np.array([0.6, 0.0, 0.8])
    joints = standing_pose()[None] + (np.arange(frames) / FPS * speed)[:, None, None] * direction
    joints[:, :, 1] += 0.001 * np.sin(np.arange(frames))[:, None]  # vertical jitter is not skating
    skating = quality.foot_skating_speed(joints)
    assert skating.contact_fraction == 1.0  # under 0.89 m/s every step counts as contact
    np.testing.assert_allclose([skating.mean, skating.left, skating.right], speed, rtol=1e-9)


def test_one_sliding_foot_and_given_contacts():
    frames = 30
    joints = np.repeat(standing_pose()[None], frames, axis=0)
    joints[:, [7, 10], 0] += np.arange(frames)[:, None] * (0.3 / FPS)  # left foot slides at 0.3 m/s
    skating = quality.foot_skating_speed(joints)
    np.testing.assert_allclose([skating.left, skating.right, skating.mean], [0.3, 0.0, 0.15], atol=1e-12)
    # Faster than the rule allows: not flagged by default, measured when contacts are given.
    joints[:, [7, 10], 0] *= 10  # 3 m/s
    assert np.isnan(quality.foot_skating_speed(joints).left)
    given = np.zeros((frames - 1, 4), np.float32)
    given[:10, 0] = 1.0
    given[:, 2:] = 1.0
    skating = quality.foot_skating_speed(joints, contacts=given)
    np.testing.assert_allclose([skating.left, skating.right], [ref_skating(joints, given > 0.5)["left"], 0.0])
    np.testing.assert_allclose(skating.left, 3.0, rtol=1e-9)
    np.testing.assert_allclose(skating.contact_fraction, (10 + 2 * (frames - 1)) / (4 * (frames - 1)))


def test_ground_penetration_and_floor_height():
    frames = 10
    joints = np.repeat(standing_pose()[None], frames, axis=0)
    joints[2:5, 10, 1] = -0.03
    joints[6, 11, 1] = -0.005  # within the 1 cm tolerance
    penetration = quality.ground_penetration(joints)
    np.testing.assert_allclose(penetration.max_depth, 0.03)
    np.testing.assert_allclose(penetration.frame_fraction, 0.3)
    np.testing.assert_allclose([penetration.max_depth, penetration.frame_fraction], ref_penetration(joints))
    np.testing.assert_allclose(quality.ground_penetration(joints, tolerance=0.001).frame_fraction, 0.4)
    np.testing.assert_allclose(quality.floor_height(joints), -0.03)
    lifted = joints + np.array([0, 0.2, 0])
    assert quality.ground_penetration(lifted).max_depth == 0.0
    np.testing.assert_allclose(quality.floor_height(lifted), 0.17)
    random = wiggly_motion(4)
    np.testing.assert_allclose(quality.ground_penetration(random), ref_penetration(random))


def test_kit_skeleton_uses_its_feet():
    pose = standing_pose(T2M_SKELETON)[:21]  # any 21 points; KIT's feet are joints 19, 20, 14, 15
    joints = np.repeat(pose[None], 12, axis=0)
    joints[:, [19, 20], 2] += np.arange(12)[:, None] * (0.4 / FPS)
    skating = quality.foot_skating_speed(joints)  # 21 joints: KIT inferred
    np.testing.assert_allclose([skating.left, skating.right], [0.4, 0.0], atol=1e-12)
    np.testing.assert_array_equal(quality.foot_contacts(joints, skeleton=KIT_SKELETON),
                                  ref_contacts(joints, feet=(19, 20, 14, 15)))


def test_errors_name_the_problem():
    joints = wiggly_motion()
    with pytest.raises(T2LMError, match=r"\[\.\.\., T, J, 3\].*\(50, 22\)"):
        quality.foot_skating_speed(joints[..., 0])
    with pytest.raises(T2LMError, match="20 joints"):
        quality.foot_contacts(joints[:, :20])
    with pytest.raises(T2LMError, match="at least 2 frames"):
        quality.foot_skating_speed(joints[:1])
    bad = joints.copy()
    bad[3, 5, 1] = np.nan
    with pytest.raises(T2LMError, match=r"NaN.*\(3, 5, 1\)"):
        quality.ground_penetration(bad)
    with pytest.raises(T2LMError, match=r"contacts must have shape \(49, 4\)"):
        quality.foot_skating_speed(joints, contacts=np.ones((50, 4)))
    with pytest.raises(T2LMError, match="fps"):
        quality.foot_skating_speed(joints, fps=0)
    with pytest.raises(T2LMError, match="skeleton 't2m' has 22"):
        quality.floor_height(joints[:, :21], skeleton=T2M_SKELETON)


def test_jerk_per_frame_is_the_third_difference_l1_max_over_joints():
    rng = np.random.default_rng(7)
    joints = rng.normal(size=(2, 12, 22, 3))
    expected = np.zeros((2, 9))
    for b in range(2):
        for t in range(9):
            third = joints[b, t + 3] - 3 * joints[b, t + 2] + 3 * joints[b, t + 1] - joints[b, t]
            expected[b, t] = max(np.abs(third[j]).sum() for j in range(22))
    np.testing.assert_allclose(quality.jerk_per_frame(joints), expected, rtol=1e-12)
    np.testing.assert_allclose(np.asarray(quality.jerk_per_frame(jnp.asarray(joints, jnp.float32))), expected,
                               rtol=1e-5, atol=1e-5)


def test_boundary_measures_report_a_root_speed_jump_and_flag_what_the_data_never_does():
    # The rest pose sliding along +x at 1 m/s, then at 3 m/s from frame 40 on; feet lifted 5 cm.
    t = np.arange(200)
    x = np.where(t < 40, t / 20.0, 2.0 + (t - 40) * 3 / 20.0)
    pose = np.zeros((22, 3))
    pose[:, 1] = np.linspace(0.05, 1.7, 22)
    joints = pose[None] + np.stack([x, 0 * t, 0 * t], -1)[:, None, :]
    measures = quality.boundary_measures(joints, 40)
    assert abs(measures["root_speed_jump"] - 2.0) < 1e-9
    assert measures["penetration"] == 0.0 and measures["foot_skating"] == 0.0  # no foot is still: no contact
    # Third difference at the kink: (3 - 1) m/s / 20 fps on every joint along x.
    assert abs(measures["peak_jerk"] - 0.1) < 1e-9
    noise = np.random.default_rng(0)  # training data: steady 1 m/s walks with 0.5 mm of jitter
    steady = [pose[None] + np.stack([t / 20.0, 0 * t, 0 * t], -1)[:, None, :]
              + noise.normal(scale=5e-4, size=(200, 22, 3)) for _ in range(3)]
    reference = quality.reference_levels(steady, per_motion=2)
    assert reference["windows"] == 6 and reference["root_speed_jump"]["p99"] < 0.1
    assert 0.001 < reference["peak_jerk"]["p99"] < 0.05
    report = quality.boundary_report(joints, [40, 150], reference=reference)  # 150: 60 frames of steady 3 m/s
    assert report[0]["flags"] == ["peak_jerk", "root_speed_jump"] and report[1]["flags"] == []
    assert "OUTSIDE the training data: peak_jerk, root_speed_jump" in quality.describe_boundary(report[0], reference)
    assert quality.boundary_report(joints, [40])[0]["flags"] == []  # no reference, no verdict
