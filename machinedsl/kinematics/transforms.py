"""Homogeneous transforms, symbolic (sympy, exact) and numeric (numpy, batched over leading axes)."""

from __future__ import annotations

import numpy as np
import sympy as sp

_PRINCIPAL = {(1, 0, 0): "x", (0, 1, 0): "y", (0, 0, 1): "z"}


# ---- symbolic ------------------------------------------------------------------------------------
def translation(v) -> sp.ImmutableMatrix:
    return sp.ImmutableMatrix([[1, 0, 0, v[0]], [0, 1, 0, v[1]], [0, 0, 1, v[2]], [0, 0, 0, 1]])


def rotation(u, angle: sp.Expr) -> sp.ImmutableMatrix:
    """Rotation by ``angle`` (rad) about the unit vector ``u`` (Rodrigues; plain cos/sin for ±x, ±y, ±z)."""
    u = [sp.sympify(c) for c in u]
    key = tuple(int(abs(c)) if c in (0, 1, -1) else None for c in u)
    if key in _PRINCIPAL:
        sign = next(c for c in u if c != 0)
        a = sign * angle
        c, s = sp.cos(a), sp.sin(a)
        axis = _PRINCIPAL[key]
        if axis == "x":
            r = [[1, 0, 0], [0, c, -s], [0, s, c]]
        elif axis == "y":
            r = [[c, 0, s], [0, 1, 0], [-s, 0, c]]
        else:
            r = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    else:
        c, s = sp.cos(angle), sp.sin(angle)
        x, y, z = u
        k = sp.Matrix([[0, -z, y], [z, 0, -x], [-y, x, 0]])
        uu = sp.Matrix(u) * sp.Matrix(u).T
        r = (sp.eye(3) * c + k * s + uu * (1 - c)).tolist()
    return sp.ImmutableMatrix([[*r[0], 0], [*r[1], 0], [*r[2], 0], [0, 0, 0, 1]])


def rigid_inverse(t: sp.Matrix) -> sp.ImmutableMatrix:
    r = t[:3, :3].T
    p = -r * t[:3, 3]
    return sp.ImmutableMatrix(sp.BlockMatrix([[r, p], [sp.zeros(1, 3), sp.ones(1, 1)]]).as_explicit())


def skew(v) -> sp.ImmutableMatrix:
    return sp.ImmutableMatrix([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def differential_transform(t: sp.Matrix) -> sp.ImmutableMatrix:
    """Paul's 6×6 differential motion matrix TW[T] (seed 000 eq. 2).

    For ``t`` the pose of frame B in frame A, it maps a differential motion [d; δ] given in A to
    the same motion expressed in B: d' = Rᵀ (d + δ × p), δ' = Rᵀ δ.
    """
    r = t[:3, :3]
    p = t[:3, 3]
    rt = r.T
    top = rt.row_join(-rt * skew(p))
    bottom = sp.zeros(3, 3).row_join(rt)
    return sp.ImmutableMatrix(top.col_join(bottom))


# ---- numeric ---------------------------------------------------------------------------------------
def np_translation(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    out = np.broadcast_to(np.eye(4), v.shape[:-1] + (4, 4)).copy()
    out[..., :3, 3] = v
    return out


def np_rotation(u, angle: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 4, 4) by ``angle`` (rad, shape (...)) about the fixed unit vector ``u``."""
    angle = np.asarray(angle, dtype=float)
    return np_rotvec_matrix(np.asarray(u, dtype=float) * angle[..., None])


def np_rotvec_matrix(w: np.ndarray) -> np.ndarray:
    """Homogeneous rotation (..., 4, 4) for rotation vectors ``w`` (..., 3), rad (exact Rodrigues)."""
    w = np.asarray(w, dtype=float)
    theta = np.linalg.norm(w, axis=-1)
    small = theta < 1e-8
    safe = np.where(small, 1.0, theta)
    # sin(θ)/θ and (1 - cos θ)/θ² with their series where θ is tiny
    a = np.where(small, 1.0 - theta**2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - theta**2 / 24.0, (1.0 - np.cos(safe)) / safe**2)
    # R = I + a·K + b·K², K the skew matrix of w and K² = w·wᵀ − |w|²·I, entry by entry (no 3 × 3 products)
    x, y, z = w[..., 0], w[..., 1], w[..., 2]
    ax, ay, az = a * x, a * y, a * z
    bxy, bxz, byz = b * (x * y), b * (x * z), b * (y * z)
    out = np.zeros(w.shape[:-1] + (4, 4))
    out[..., 0, 0] = 1.0 - b * (y * y + z * z)
    out[..., 0, 1] = bxy - az
    out[..., 0, 2] = bxz + ay
    out[..., 1, 0] = bxy + az
    out[..., 1, 1] = 1.0 - b * (x * x + z * z)
    out[..., 1, 2] = byz - ax
    out[..., 2, 0] = bxz - ay
    out[..., 2, 1] = byz + ax
    out[..., 2, 2] = 1.0 - b * (x * x + y * y)
    out[..., 3, 3] = 1.0
    return out


def np_xyz_matrix(w: np.ndarray) -> np.ndarray:
    """Homogeneous Rx(a)·Ry(b)·Rz(c) for angle triples ``w`` (..., 3), rad."""
    w = np.asarray(w, dtype=float)
    out = np.broadcast_to(np.eye(4), w.shape[:-1] + (4, 4)).copy()
    for i, axis in enumerate(np.eye(3)):
        out = out @ np_rotation(axis, w[..., i])
    return out


def np_skew(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    z = np.zeros(v.shape[:-1])
    return np.stack([
        np.stack([z, -v[..., 2], v[..., 1]], -1),
        np.stack([v[..., 2], z, -v[..., 0]], -1),
        np.stack([-v[..., 1], v[..., 0], z], -1),
    ], -2)


def np_inverse(t: np.ndarray) -> np.ndarray:
    r = np.swapaxes(t[..., :3, :3], -1, -2)
    out = np.zeros_like(t)
    out[..., :3, :3] = r
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", r, t[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


def np_rotvec(r: np.ndarray) -> np.ndarray:
    """Rotation vector (..., 3), rad, of rotation matrices (..., 3, 3); accurate for small angles."""
    r = np.asarray(r, dtype=float)
    trace = np.trace(r, axis1=-2, axis2=-1)
    cos = np.clip((trace - 1.0) / 2.0, -1.0, 1.0)
    axis_times_sin = 0.5 * np.stack([r[..., 2, 1] - r[..., 1, 2], r[..., 0, 2] - r[..., 2, 0],
                                     r[..., 1, 0] - r[..., 0, 1]], -1)
    sin = np.linalg.norm(axis_times_sin, axis=-1)
    theta = np.arctan2(sin, cos)
    small = sin < 1e-12
    scale = np.where(small, 1.0 + theta**2 / 6.0, theta / np.where(small, 1.0, sin))
    return axis_times_sin * scale[..., None]
