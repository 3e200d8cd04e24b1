"""Rotation functions against numpy reference math (Rodrigues' formula, matrix products)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from t2lm_jax.motion import rotations as rot

ATOL = 1e-5  # float32 arithmetic on unit-scale values


def rodrigues(axis_angle):
    """Rotation matrices from rotation vectors, numpy, R = I + sin(a) K + (1 - cos(a)) K^2."""
    axis_angle = np.asarray(axis_angle, np.float64)
    out = np.empty(axis_angle.shape[:-1] + (3, 3))
    for index in np.ndindex(axis_angle.shape[:-1]):
        vec = axis_angle[index]
        angle = np.linalg.norm(vec)
        if angle < 1e-12:
            out[index] = np.eye(3)
            continue
        k = vec / angle
        cross = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        out[index] = np.eye(3) + np.sin(angle) * cross + (1 - np.cos(angle)) * cross @ cross
    return out


def quat_from_axis_angle_np(axis_angle):
    axis_angle = np.asarray(axis_angle, np.float64)
    angle = np.linalg.norm(axis_angle, axis=-1, keepdims=True)
    axis = np.divide(axis_angle, angle, out=np.zeros_like(axis_angle), where=angle > 0)
    return np.concatenate([np.cos(angle / 2), np.sin(angle / 2) * axis], axis=-1)


def random_axis_angle(rng, shape, max_angle=np.pi):
    axis = rng.normal(size=shape + (3,))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    angle = rng.uniform(0, max_angle, size=shape + (1,))
    return axis * angle


@pytest.fixture
def rng():
    return np.random.default_rng(1234)


def test_quat_to_matrix_matches_rodrigues(rng):
    aa = random_axis_angle(rng, (64,))
    q = quat_from_axis_angle_np(aa)
    np.testing.assert_allclose(rot.quat_to_matrix(q), rodrigues(aa), atol=ATOL)
    # Scale invariance: a non-unit quaternion gives the same rotation.
    np.testing.assert_allclose(rot.quat_to_matrix(3.0 * q), rodrigues(aa), atol=ATOL)


def test_axis_angle_to_quat_and_back(rng):
    aa = random_axis_angle(rng, (5, 7), max_angle=np.pi * 0.999)
    q = rot.axis_angle_to_quat(aa)
    np.testing.assert_allclose(q, quat_from_axis_angle_np(aa), atol=ATOL)
    np.testing.assert_allclose(rot.quat_to_axis_angle(q), aa, atol=1e-4)
    # Zero rotation: identity, and finite gradients there.
    np.testing.assert_allclose(rot.axis_angle_to_quat(np.zeros(3)), [1, 0, 0, 0], atol=1e-7)
    grad = jax.grad(lambda v: rot.axis_angle_to_quat(v)[1])(jnp.zeros(3))
    np.testing.assert_allclose(grad, [0.5, 0.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(rot.quat_to_axis_angle(np.array([1.0, 0, 0, 0])), np.zeros(3), atol=1e-7)


def test_qmul_composes_matrices(rng):
    a = quat_from_axis_angle_np(random_axis_angle(rng, (32,)))
    b = quat_from_axis_angle_np(random_axis_angle(rng, (32,)))
    expected = np.einsum("nij,njk->nik", rodrigues_from_quat(a), rodrigues_from_quat(b))
    np.testing.assert_allclose(rot.quat_to_matrix(rot.qmul(a, b)), expected, atol=ATOL)
    # Closed form on the basis: i * j = k, j * i = -k, i * i = -1.
    i, j, k = np.eye(4)[1], np.eye(4)[2], np.eye(4)[3]
    np.testing.assert_allclose(rot.qmul(i, j), k, atol=0)
    np.testing.assert_allclose(rot.qmul(j, i), -k, atol=0)
    np.testing.assert_allclose(rot.qmul(i, i), [-1, 0, 0, 0], atol=0)


def rodrigues_from_quat(q):
    """Matrix of unit quaternion q via its axis-angle and Rodrigues (independent of quat_to_matrix)."""
    q = np.where(q[..., :1] < 0, -q, q)
    angle = 2 * np.arctan2(np.linalg.norm(q[..., 1:], axis=-1, keepdims=True), q[..., :1])
    norm = np.linalg.norm(q[..., 1:], axis=-1, keepdims=True)
    axis = np.divide(q[..., 1:], norm, out=np.zeros_like(q[..., 1:]), where=norm > 0)
    return rodrigues(axis * angle)


def test_qinv_and_qrot(rng):
    aa = random_axis_angle(rng, (40,))
    q = quat_from_axis_angle_np(aa)
    v = rng.normal(size=(40, 3))
    np.testing.assert_allclose(rot.qrot(q, v), np.einsum("nij,nj->ni", rodrigues(aa), v), atol=ATOL)
    np.testing.assert_allclose(rot.qrot(rot.qinv(q), rot.qrot(q, v)), v, atol=ATOL)
    np.testing.assert_allclose(rot.qmul(q, rot.qinv(q)), np.tile([1.0, 0, 0, 0], (40, 1)), atol=ATOL)
    # Broadcasting one quaternion over many vectors; 180 degree turn about y.
    half_turn_y = np.array([0.0, 0.0, 1.0, 0.0])
    np.testing.assert_allclose(rot.qrot(half_turn_y, v), v * np.array([-1, 1, -1]), atol=ATOL)
    # Identity leaves vectors unchanged.
    np.testing.assert_allclose(rot.qrot(np.array([1.0, 0, 0, 0]), v), v, atol=1e-6)


def test_qbetween_rotates_and_is_shortest_arc(rng):
    u = rng.normal(size=(50, 3))
    v = rng.normal(size=(50, 3))
    q = np.asarray(rot.qbetween(u, v))
    unit_u = u / np.linalg.norm(u, axis=-1, keepdims=True)
    unit_v = v / np.linalg.norm(v, axis=-1, keepdims=True)
    np.testing.assert_allclose(rot.qrot(q, unit_u), unit_v, atol=ATOL)
    angle = np.arccos(np.clip(np.sum(unit_u * unit_v, -1), -1, 1))
    np.testing.assert_allclose(2 * np.arccos(np.clip(q[:, 0], -1, 1)), angle, atol=1e-3)
    axis = np.cross(unit_u, unit_v)
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    np.testing.assert_allclose(q[:, 1:] / np.linalg.norm(q[:, 1:], axis=-1, keepdims=True), axis, atol=1e-4)


def test_qbetween_edge_cases():
    z = np.array([0.0, 0.0, 1.0])
    # Parallel: identity.
    np.testing.assert_allclose(rot.qbetween(z, 2 * z), [1, 0, 0, 0], atol=1e-7)
    # Opposite (facing backward): a half turn about +-y that maps -z onto +z.
    q = np.asarray(rot.qbetween(-z, z))
    assert np.all(np.isfinite(q))
    np.testing.assert_allclose(np.abs(q), [0, 0, 1, 0], atol=1e-7)
    np.testing.assert_allclose(rot.qrot(q, -z), z, atol=1e-6)
    # Any opposite pair maps correctly and stays unit.
    u = np.array([0.3, -0.5, 0.8])
    q = np.asarray(rot.qbetween(u, -u))
    np.testing.assert_allclose(np.linalg.norm(q), 1.0, atol=1e-6)
    np.testing.assert_allclose(rot.qrot(q, u), -u, atol=1e-6)


def test_matrix_to_quat_round_trip_including_half_turns(rng):
    aa = random_axis_angle(rng, (100,))
    half_turns = np.concatenate([np.eye(3) * np.pi, -np.eye(3) * np.pi, random_axis_angle(rng, (5,)) * 0], 0)
    half_turns[-5:] = rng.normal(size=(5, 3))
    half_turns[-5:] *= np.pi / np.linalg.norm(half_turns[-5:], axis=-1, keepdims=True)
    aa = np.concatenate([aa, half_turns, np.zeros((1, 3))], 0)
    mats = rodrigues(aa)
    q = np.asarray(rot.matrix_to_quat(mats))
    assert np.all(q[:, 0] >= 0)
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-6)
    np.testing.assert_allclose(rot.quat_to_matrix(q), mats, atol=ATOL)
    np.testing.assert_allclose(q[-1], [1, 0, 0, 0], atol=1e-7)


def test_cont6d(rng):
    aa = random_axis_angle(rng, (30,))
    mats = rodrigues(aa)
    q = quat_from_axis_angle_np(aa)
    cont6d = np.asarray(rot.quat_to_cont6d(q))
    np.testing.assert_allclose(cont6d, np.concatenate([mats[:, :, 0], mats[:, :, 1]], -1), atol=ATOL)
    np.testing.assert_allclose(rot.cont6d_to_matrix(cont6d), mats, atol=ATOL)
    q_back = np.asarray(rot.cont6d_to_quat(cont6d))
    np.testing.assert_allclose(np.abs(np.sum(q_back * q, -1)), 1.0, atol=1e-5)
    # Non-orthonormal 6-D input: Gram-Schmidt as restated here.
    raw = rng.normal(size=(30, 6))
    x = raw[:, :3] / np.linalg.norm(raw[:, :3], axis=-1, keepdims=True)
    y = raw[:, 3:] - np.sum(raw[:, 3:] * x, -1, keepdims=True) * x
    y /= np.linalg.norm(y, axis=-1, keepdims=True)
    expected = np.stack([x, y, np.cross(x, y)], axis=-1)
    np.testing.assert_allclose(rot.cont6d_to_matrix(raw), expected, atol=ATOL)
    np.testing.assert_allclose(rot.matrix_to_cont6d(expected), np.concatenate([x, y], -1), atol=ATOL)


def test_qfix_matches_loop_reference(rng):
    q = quat_from_axis_angle_np(random_axis_angle(rng, (20, 3), max_angle=0.3))
    q = np.cumsum(q, axis=0)
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    signs = rng.choice([-1.0, 1.0], size=(20, 3, 1))
    flipped = q * signs
    expected = flipped.copy()
    for t in range(1, 20):
        for j in range(3):
            if np.dot(expected[t, j], expected[t - 1, j]) < 0:
                expected[t, j] *= -1
    fixed = np.asarray(rot.qfix(flipped))
    np.testing.assert_allclose(fixed, expected, atol=1e-7)
    assert np.all(np.sum(fixed[1:] * fixed[:-1], -1) >= 0)
    # Time on another axis.
    along_1 = np.asarray(rot.qfix(np.swapaxes(flipped, 0, 1), axis=-2))
    np.testing.assert_allclose(np.swapaxes(along_1, 0, 1), expected, atol=1e-7)


def test_quat_about_y():
    angles = np.array([0.0, np.pi / 2, np.pi, -np.pi / 3])
    q = rot.quat_about_y(angles)
    np.testing.assert_allclose(rot.quat_to_matrix(q), rodrigues(angles[:, None] * np.array([0, 1, 0])), atol=ATOL)


def test_numpy_in_jit_vmap_and_dtype():
    q = np.array([[0.9, 0.1, 0.3, 0.2]])
    v = np.array([[1.0, 2.0, 3.0]])
    eager = rot.qrot(rot.qnormalize(q), v)
    jitted = jax.jit(lambda a, b: rot.qrot(rot.qnormalize(a), b))(q, v)
    mapped = jax.vmap(lambda a, b: rot.qrot(rot.qnormalize(a), b))(q, v)
    np.testing.assert_allclose(eager, jitted, atol=1e-6)
    np.testing.assert_allclose(eager, mapped, atol=1e-6)
    assert eager.dtype == jnp.float32
    with jax.enable_x64():
        assert rot.qrot(q, v).dtype == jnp.float64
