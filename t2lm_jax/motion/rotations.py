"""Rotations in jax.numpy: quaternions (w, x, y, z), rotation matrices and the continuous 6-D form.

Every function takes jax or numpy arrays with any leading batch shape, is jit/vmap/grad friendly
and returns jax arrays in the input's floating dtype. Conventions follow HumanML3D's
`common/quaternion.py` (Hamilton product, w first, `qinv` is the conjugate of a unit quaternion),
so features built on them match the dataset numerically. The continuous 6-D form is the first
two columns of the rotation matrix, concatenated (Zhou et al. 2019, as in HumanML3D).
"""

from __future__ import annotations

import jax.numpy as jnp

_EPS = 1e-12


def _float(x):
    x = jnp.asarray(x)
    return x if jnp.issubdtype(x.dtype, jnp.floating) else x.astype(jnp.float32)


def qnormalize(q):
    """Unit quaternion(s) [..., 4]."""
    q = _float(q)
    return q / jnp.linalg.norm(q, axis=-1, keepdims=True)


def qmul(a, b):
    """Hamilton product a * b of quaternions [..., 4] (broadcasting)."""
    a, b = _float(a), _float(b)
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return jnp.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def qinv(q):
    """Conjugate (the inverse of a unit quaternion)."""
    q = _float(q)
    return q * jnp.array([1.0, -1.0, -1.0, -1.0], q.dtype)


def qrot(q, v):
    """Rotates vectors v [..., 3] by unit quaternions q [..., 4] (broadcasting)."""
    q, v = _float(q), _float(v)
    qvec = q[..., 1:]
    uv = jnp.cross(qvec, v)
    uuv = jnp.cross(qvec, uv)
    return v + 2.0 * (q[..., :1] * uv + uuv)


def qbetween(v0, v1):
    """The shortest-arc unit quaternion rotating direction v0 onto v1 ([..., 3] each).

    Same formula as HumanML3D's `qbetween` (w = |v0||v1| + v0.v1, xyz = v0 x v1, normalised).
    Where the vectors are opposite that formula is 0/0; here a 180 degree turn is returned instead,
    about the axis v0 x e, e being the first coordinate axis least aligned with v0 (for v0 = -z
    that is a turn about y).
    """
    v0, v1 = _float(v0), _float(v1)
    v0, v1 = jnp.broadcast_arrays(v0, v1)
    xyz = jnp.cross(v0, v1)
    w = jnp.sqrt(jnp.sum(v0 * v0, -1, keepdims=True) * jnp.sum(v1 * v1, -1, keepdims=True))
    w = w + jnp.sum(v0 * v1, -1, keepdims=True)
    q = jnp.concatenate([w, xyz], axis=-1)
    norm = jnp.linalg.norm(q, axis=-1, keepdims=True)
    scale = jnp.sqrt(jnp.sum(v0 * v0, -1, keepdims=True) * jnp.sum(v1 * v1, -1, keepdims=True))
    degenerate = norm <= 1e-7 * jnp.maximum(scale, _EPS)
    # Fallback for opposite vectors: a half turn about an axis orthogonal to v0.
    basis = jnp.eye(3, dtype=v0.dtype)[jnp.argmin(jnp.abs(v0), axis=-1)]
    axis = jnp.cross(v0, basis)
    axis = axis / jnp.maximum(jnp.linalg.norm(axis, axis=-1, keepdims=True), _EPS)
    half_turn = jnp.concatenate([jnp.zeros_like(w), axis], axis=-1)
    safe_norm = jnp.where(degenerate, 1.0, norm)
    return jnp.where(degenerate, half_turn, q / safe_norm)


def qfix(q, axis: int = 0):
    """Flips signs along the time axis of [..., 4] quaternions so consecutive ones have dot >= 0.

    HumanML3D's `qfix` (time on axis 0 there): the same rotations, with a continuous sign.
    """
    q = jnp.moveaxis(_float(q), axis, 0)
    dots = jnp.sum(q[1:] * q[:-1], axis=-1)
    flips = jnp.cumsum((dots < 0).astype(jnp.int32), axis=0) % 2
    signs = jnp.concatenate([jnp.ones_like(flips[:1]), 1 - 2 * flips], axis=0)
    fixed = q * signs[..., None].astype(q.dtype)
    return jnp.moveaxis(fixed, 0, axis)


def quat_about_y(angle):
    """Unit quaternions [..., 4] of rotations by `angle` (radians) about +y."""
    angle = _float(angle)
    zero = jnp.zeros_like(angle)
    return jnp.stack([jnp.cos(angle / 2), zero, jnp.sin(angle / 2), zero], axis=-1)


def axis_angle_to_quat(axis_angle):
    """Rotation vectors [..., 3] (axis * angle, radians) to unit quaternions."""
    axis_angle = _float(axis_angle)
    sq_angle = jnp.sum(axis_angle * axis_angle, axis=-1, keepdims=True)
    small = sq_angle < 1e-12
    # Double `where` so neither branch produces NaN gradients at zero.
    angle = jnp.sqrt(jnp.where(small, 1.0, sq_angle))
    sinc_half = jnp.where(small, 0.5 - sq_angle / 48.0, jnp.sin(angle / 2) / angle)
    cos_half = jnp.where(small, 1.0 - sq_angle / 8.0, jnp.cos(angle / 2))
    return jnp.concatenate([cos_half, axis_angle * sinc_half], axis=-1)


def quat_to_axis_angle(q):
    """Unit quaternions [..., 4] to rotation vectors [..., 3], angle in [0, pi]."""
    q = _float(q)
    q = jnp.where(q[..., :1] < 0, -q, q)
    vec_norm = jnp.linalg.norm(q[..., 1:], axis=-1, keepdims=True)
    angle = 2.0 * jnp.arctan2(vec_norm, q[..., :1])
    small = vec_norm < 1e-7
    scale = jnp.where(small, 2.0, angle / jnp.where(small, 1.0, vec_norm))
    return q[..., 1:] * scale


def quat_to_matrix(q):
    """Quaternions [..., 4] to rotation matrices [..., 3, 3] (need not be unit: s = 2/|q|^2)."""
    q = _float(q)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    two_s = 2.0 / jnp.sum(q * q, axis=-1)
    rows = [
        1 - two_s * (y * y + z * z), two_s * (x * y - z * w), two_s * (x * z + y * w),
        two_s * (x * y + z * w), 1 - two_s * (x * x + z * z), two_s * (y * z - x * w),
        two_s * (x * z - y * w), two_s * (y * z + x * w), 1 - two_s * (x * x + y * y),
    ]
    return jnp.stack(rows, axis=-1).reshape(q.shape[:-1] + (3, 3))


def matrix_to_quat(m):
    """Rotation matrices [..., 3, 3] to unit quaternions with w >= 0.

    Computes the four candidate forms (from w, x, y or z being largest) and keeps the best
    conditioned one per matrix, so it is stable for 180 degree rotations too.
    """
    m = _float(m)
    m00, m01, m02 = m[..., 0, 0], m[..., 0, 1], m[..., 0, 2]
    m10, m11, m12 = m[..., 1, 0], m[..., 1, 1], m[..., 1, 2]
    m20, m21, m22 = m[..., 2, 0], m[..., 2, 1], m[..., 2, 2]
    # 4 * component^2 for w, x, y, z.
    four_sq = jnp.stack(
        [1 + m00 + m11 + m22, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22], -1
    )
    root = jnp.sqrt(jnp.maximum(four_sq, 0.0))
    candidates = jnp.stack(
        [
            jnp.stack([root[..., 0] ** 2, m21 - m12, m02 - m20, m10 - m01], -1),
            jnp.stack([m21 - m12, root[..., 1] ** 2, m10 + m01, m02 + m20], -1),
            jnp.stack([m02 - m20, m10 + m01, root[..., 2] ** 2, m21 + m12], -1),
            jnp.stack([m10 - m01, m20 + m02, m21 + m12, root[..., 3] ** 2], -1),
        ],
        axis=-2,
    )
    denom = 2.0 * jnp.maximum(root, 0.1)[..., None]
    candidates = candidates / denom
    best = jnp.argmax(four_sq, axis=-1)
    q = jnp.take_along_axis(candidates, best[..., None, None], axis=-2)[..., 0, :]
    q = q / jnp.linalg.norm(q, axis=-1, keepdims=True)
    return jnp.where(q[..., :1] < 0, -q, q)


def matrix_to_cont6d(m):
    """Rotation matrices [..., 3, 3] to the continuous 6-D form [..., 6] (columns 0 and 1)."""
    m = _float(m)
    return jnp.concatenate([m[..., :, 0], m[..., :, 1]], axis=-1)


def quat_to_cont6d(q):
    """Quaternions [..., 4] to the continuous 6-D form [..., 6] (HumanML3D's layout)."""
    return matrix_to_cont6d(quat_to_matrix(q))


def cont6d_to_matrix(cont6d):
    """Continuous 6-D [..., 6] to rotation matrices [..., 3, 3] by Gram-Schmidt (HumanML3D's)."""
    cont6d = _float(cont6d)
    x_raw, y_raw = cont6d[..., 0:3], cont6d[..., 3:6]
    x = x_raw / jnp.linalg.norm(x_raw, axis=-1, keepdims=True)
    z = jnp.cross(x, y_raw)
    z = z / jnp.linalg.norm(z, axis=-1, keepdims=True)
    y = jnp.cross(z, x)
    return jnp.stack([x, y, z], axis=-1)


def cont6d_to_quat(cont6d):
    """Continuous 6-D [..., 6] to unit quaternions with w >= 0."""
    return matrix_to_quat(cont6d_to_matrix(cont6d))


__all__ = [
    "qnormalize", "qmul", "qinv", "qrot", "qbetween", "qfix", "quat_about_y",
    "axis_angle_to_quat", "quat_to_axis_angle", "quat_to_matrix", "matrix_to_quat",
    "matrix_to_cont6d", "quat_to_cont6d", "cont6d_to_matrix", "cont6d_to_quat",
]
