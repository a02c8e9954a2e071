"""Quaternion helpers (x, y, z, w order, as ROS writes them).

All functions are vectorised over a leading axis and never mutate their input.
"""

from __future__ import annotations

import numpy as np


def normalize(q: np.ndarray) -> np.ndarray:
    """Unit quaternions. ``q``: (..., 4); zero norm is the caller's problem."""
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def conjugate(q: np.ndarray) -> np.ndarray:
    """q^-1 for unit quaternions. ``q``: (..., 4)."""
    return q * np.array([-1.0, -1.0, -1.0, 1.0])


def multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a * b. ``a``, ``b``: (..., 4) broadcastable."""
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ],
        axis=-1,
    )


def to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of a unit quaternion. ``q``: (4,) -> (3, 3)."""
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def canonical(q: np.ndarray) -> np.ndarray:
    """The sign of each quaternion chosen so that w >= 0. ``q``: (..., 4)."""
    sign = np.where(q[..., 3:4] < 0.0, -1.0, 1.0)
    return q * sign


def align_hemispheres(q: np.ndarray) -> np.ndarray:
    """Flip signs along a sequence so that consecutive quaternions have <q_i, q_i+1> >= 0.

    Logged quaternions flip sign between samples (q and -q are one rotation);
    interpolating across a flip passes near zero norm. ``q``: (n, 4).
    """
    if len(q) == 0:
        return q.copy()
    dots = np.einsum("ij,ij->i", q[1:], q[:-1])
    flips = np.concatenate([[1.0], np.cumprod(np.where(dots < 0.0, -1.0, 1.0))])
    return q * flips[:, None]


def slerp(t_src: np.ndarray, q_src: np.ndarray, t_dst: np.ndarray) -> np.ndarray:
    """Spherical linear interpolation of a quaternion series.

    Args:
        t_src: (n,) increasing sample times.
        q_src: (n, 4) unit quaternions at ``t_src``.
        t_dst: (m,) query times, clipped to [t_src[0], t_src[-1]].

    Returns:
        (m, 4) unit quaternions, hemisphere-aligned with their neighbours.
    """
    q = align_hemispheres(normalize(q_src))
    if len(t_src) == 1:
        return np.repeat(q[:1], len(t_dst), axis=0)
    t = np.clip(t_dst, t_src[0], t_src[-1])
    i = np.clip(np.searchsorted(t_src, t, side="right") - 1, 0, len(t_src) - 2)
    span = t_src[i + 1] - t_src[i]
    u = np.where(span > 0, (t - t_src[i]) / np.where(span > 0, span, 1.0), 0.0)
    q0, q1 = q[i], q[i + 1]
    dot = np.clip(np.einsum("ij,ij->i", q0, q1), -1.0, 1.0)
    omega = np.arccos(dot)
    sin_omega = np.sin(omega)
    small = sin_omega < 1e-9
    safe = np.where(small, 1.0, sin_omega)
    w0 = np.where(small, 1.0 - u, np.sin((1.0 - u) * omega) / safe)
    w1 = np.where(small, u, np.sin(u * omega) / safe)
    return normalize(w0[:, None] * q0 + w1[:, None] * q1)
