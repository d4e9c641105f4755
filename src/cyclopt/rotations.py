"""Rotations: elementary matrices, yaw-pitch-roll, quaternions (scalar-first).

Conventions (``../shared/MODEL.md``): quaternions are ``(w, x, y, z)``; an
orientation from yaw ψ, pitch φ, roll ρ is ``R = R_z(ψ) R_y(φ) R_x(ρ)``.
Every function is batched over leading axes.

Examples
--------
>>> import numpy as np
>>> R = matrix_from_yaw_pitch_roll(np.array([0.1, 0.2, 0.3]))
>>> np.allclose(yaw_pitch_roll_from_matrix(R), [0.1, 0.2, 0.3])
True
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "rot_x",
    "rot_y",
    "rot_z",
    "matrix_from_yaw_pitch_roll",
    "yaw_pitch_roll_from_matrix",
    "matrix_from_quaternion",
    "quaternion_from_matrix",
    "quaternion_multiply",
    "quaternion_slerp",
    "random_rotations",
    "check_rotations",
    "rotation_deviation",
    "nearest_rotations",
]


def _elementary(angle, i: int, j: int) -> np.ndarray:
    angle = np.asarray(angle, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    R = np.zeros(angle.shape + (3, 3))
    k = 3 - i - j
    R[..., k, k] = 1.0
    R[..., i, i] = c
    R[..., j, j] = c
    R[..., i, j] = -s
    R[..., j, i] = s
    return R


def rot_x(angle) -> np.ndarray:
    """Rotation about x. ``angle : (...)`` rad → ``(..., 3, 3)``."""
    return _elementary(angle, 1, 2)


def rot_y(angle) -> np.ndarray:
    """Rotation about y. ``angle : (...)`` rad → ``(..., 3, 3)``."""
    return _elementary(angle, 2, 0)


def rot_z(angle) -> np.ndarray:
    """Rotation about z. ``angle : (...)`` rad → ``(..., 3, 3)``."""
    return _elementary(angle, 0, 1)


def matrix_from_yaw_pitch_roll(ypr) -> np.ndarray:
    """``R = R_z(yaw) R_y(pitch) R_x(roll)``.

    Parameters
    ----------
    ypr : (..., 3)
        Yaw, pitch, roll in radians.

    Returns
    -------
    R : (..., 3, 3)
    """
    ypr = np.asarray(ypr, dtype=float)
    return rot_z(ypr[..., 0]) @ rot_y(ypr[..., 1]) @ rot_x(ypr[..., 2])


def yaw_pitch_roll_from_matrix(R) -> np.ndarray:
    """Inverse of :func:`matrix_from_yaw_pitch_roll`, pitch in [-π/2, π/2].

    ``R : (..., 3, 3)`` → ``(..., 3)``. At pitch = ±π/2 (gimbal lock) roll is
    set to 0 and yaw absorbs the remaining rotation.
    """
    R = np.asarray(R, dtype=float)
    pitch = np.arcsin(np.clip(-R[..., 2, 0], -1.0, 1.0))
    yaw = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    roll = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    lock = np.abs(R[..., 2, 0]) > 1.0 - 1e-12
    if np.any(lock):
        yaw = np.where(lock, np.arctan2(-R[..., 0, 1], R[..., 1, 1]), yaw)
        roll = np.where(lock, 0.0, roll)
    return np.stack([yaw, pitch, roll], axis=-1)


def matrix_from_quaternion(q) -> np.ndarray:
    """Scalar-first unit quaternion ``q : (..., 4)`` → ``R : (..., 3, 3)``.

    The quaternion is normalised first; a zero quaternion gives NaN.
    """
    q = np.asarray(q, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - w * z)
    R[..., 0, 2] = 2 * (x * z + w * y)
    R[..., 1, 0] = 2 * (x * y + w * z)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - w * x)
    R[..., 2, 0] = 2 * (x * z - w * y)
    R[..., 2, 1] = 2 * (y * z + w * x)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def quaternion_from_matrix(R) -> np.ndarray:
    """``R : (..., 3, 3)`` → scalar-first unit quaternion ``(..., 4)``, w ≥ 0.

    Shepperd's method: picks the best-conditioned of four formulas.
    """
    R = np.asarray(R, dtype=float)
    shape = R.shape[:-2]
    R = R.reshape(-1, 3, 3)
    tr = np.trace(R, axis1=1, axis2=2)
    diag = np.stack([R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]], axis=1)
    choice = np.argmax(np.concatenate([tr[:, None], diag], axis=1), axis=1)
    q = np.empty((R.shape[0], 4))
    for c in range(4):
        m = choice == c
        if not np.any(m):
            continue
        r = R[m]
        if c == 0:
            s = 2.0 * np.sqrt(1.0 + tr[m])
            q[m] = np.stack([0.25 * s, (r[:, 2, 1] - r[:, 1, 2]) / s,
                             (r[:, 0, 2] - r[:, 2, 0]) / s, (r[:, 1, 0] - r[:, 0, 1]) / s], axis=1)
        else:
            i = c - 1
            j, k = (i + 1) % 3, (i + 2) % 3
            s = 2.0 * np.sqrt(1.0 + r[:, i, i] - r[:, j, j] - r[:, k, k])
            out = np.empty((r.shape[0], 4))
            out[:, 0] = (r[:, k, j] - r[:, j, k]) / s
            out[:, 1 + i] = 0.25 * s
            out[:, 1 + j] = (r[:, j, i] + r[:, i, j]) / s
            out[:, 1 + k] = (r[:, k, i] + r[:, i, k]) / s
            q[m] = out
    q *= np.where(q[:, :1] < 0, -1.0, 1.0)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return q.reshape(shape + (4,))


def quaternion_multiply(q1, q2) -> np.ndarray:
    """Hamilton product of scalar-first quaternions, ``(..., 4)``."""
    q1 = np.asarray(q1, dtype=float)
    q2 = np.asarray(q2, dtype=float)
    w1, x1, y1, z1 = np.moveaxis(q1, -1, 0)
    w2, x2, y2, z2 = np.moveaxis(q2, -1, 0)
    return np.stack([
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    ], axis=-1)


def quaternion_slerp(q0, q1, t) -> np.ndarray:
    """Spherical linear interpolation, shortest arc.

    Parameters
    ----------
    q0, q1 : (..., 4)
        Scalar-first unit quaternions.
    t : (...)
        Interpolation parameter, 0 gives q0 and 1 gives q1.
    """
    q0 = np.asarray(q0, dtype=float)
    q1 = np.asarray(q1, dtype=float)
    t = np.asarray(t, dtype=float)[..., None]
    dot = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(dot < 0, -q1, q1)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin_t = np.sin(theta)
    small = sin_t < 1e-9
    with np.errstate(invalid="ignore", divide="ignore"):
        a = np.where(small, 1.0 - t, np.sin((1.0 - t) * theta) / sin_t)
        b = np.where(small, t, np.sin(t * theta) / sin_t)
    q = a * q0 + b * q1
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def random_rotations(rng, n: int) -> np.ndarray:
    """``n`` rotations uniform on SO(3) → ``(n, 3, 3)``."""
    rng = np.random.default_rng(rng)
    q = rng.standard_normal((n, 4))
    return matrix_from_quaternion(q)


def check_rotations(R, name: str = "rotations", atol: float = 1e-6) -> np.ndarray:
    """Validate ``R : (..., 3, 3)`` as proper rotations; return it as float64.

    Raises ``ValueError`` naming ``name`` and the first bad index.
    """
    R = np.asarray(R, dtype=float)
    if R.shape[-2:] != (3, 3):
        raise ValueError(f"{name}: expected shape (..., 3, 3), got {R.shape}")
    flat = R.reshape(-1, 3, 3)
    finite = np.all(np.isfinite(flat), axis=(1, 2))
    err = np.abs(flat @ np.swapaxes(flat, 1, 2) - np.eye(3)).max(axis=(1, 2))
    det = np.linalg.det(np.where(finite[:, None, None], flat, np.eye(3)))
    bad = finite & ((err > atol) | (det < 0))
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"{name}[{i}] is not a rotation matrix (orthogonality error {err[i]:.2e}, det {det[i]:.3f})")
    return R


def rotation_deviation(R) -> tuple[np.ndarray, np.ndarray]:
    """How far each of ``R : (N, 3, 3)`` is from a rotation: ``(error (N,), det (N,))``.

    ``error`` is ``max |R Rᵀ − I|`` (0 for an orthonormal matrix; 3 for a rotation
    scaled by 2), ``det`` the determinant (−1 for a reflection). Non-finite
    matrices give ``nan`` in both.
    """
    flat = np.asarray(R, dtype=float).reshape(-1, 3, 3)
    finite = np.all(np.isfinite(flat), axis=(1, 2))
    safe = np.where(finite[:, None, None], flat, np.eye(3))
    err = np.abs(safe @ np.swapaxes(safe, 1, 2) - np.eye(3)).max(axis=(1, 2))
    det = np.linalg.det(safe)
    return np.where(finite, err, np.nan), np.where(finite, det, np.nan)


def nearest_rotations(R) -> np.ndarray:
    """The proper rotation nearest (Frobenius) to each of ``R : (N, 3, 3)`` (SVD projection) → ``(N, 3, 3)``.

    A matrix with a negative determinant maps to a proper rotation too (the
    smallest singular direction flipped): refuse reflections before calling this
    if they must not be repaired.
    """
    U, _, Vt = np.linalg.svd(np.asarray(R, dtype=float))
    D = np.ones((len(U), 3))
    D[:, 2] = np.sign(np.linalg.det(U @ Vt))
    return (U * D[:, None, :]) @ Vt
