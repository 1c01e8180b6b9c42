"""Unit quaternions (w, x, y, z), arrays of shape (..., 4), and dual quaternions for rigid blends.

Slerp follows Shoemake, *Animating rotation with quaternion curves* (SIGGRAPH 1985); the dual
quaternion blend Kavan, Collins, Zara and O'Sullivan, *Geometric skinning with approximate dual
quaternion blending* (ACM TOG 27(4), 2008), §4: blend the dual quaternions linearly, with every
one's sign put on the side of the first, and normalise.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def from_matrix(R: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices -> (..., 4) unit quaternions with w >= 0."""
    R = np.asarray(R, float)
    if R.shape[:-2] and R.reshape(-1, 3, 3).shape[0] > 16:
        xyzw = Rotation.from_matrix(R.reshape(-1, 3, 3)).as_quat()
        q = np.concatenate([xyzw[:, 3:], xyzw[:, :3]], axis=1)
    else:                                   # a few: Shepperd's method without scipy's overhead
        q = np.array([_shepperd(m) for m in R.reshape(-1, 3, 3)]).reshape(-1, 4)
    q *= np.where(q[:, :1] < 0, -1.0, 1.0)
    return q.reshape(R.shape[:-2] + (4,))


def _shepperd(m: np.ndarray) -> list[float]:
    """One rotation matrix's quaternion from its largest diagonal term (Shepperd, J. Guidance
    and Control 1(3), 1978): stable for every rotation."""
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    k = int(np.argmax([tr, m[0, 0], m[1, 1], m[2, 2]]))
    if k == 0:
        s = 2.0 * np.sqrt(1.0 + tr)
        return [s / 4, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    i, j, l = (k - 1, k % 3, (k + 1) % 3)
    s = 2.0 * np.sqrt(1.0 + m[i, i] - m[j, j] - m[l, l])
    q = [0.0] * 4
    q[0], q[1 + i], q[1 + j], q[1 + l] = (m[l, j] - m[j, l]) / s, s / 4, (m[j, i] + m[i, j]) / s, (m[l, i] + m[i, l]) / s
    return q


def to_matrix(q: np.ndarray) -> np.ndarray:
    """(..., 4) quaternions (normalised here) -> (..., 3, 3) rotation matrices."""
    q = np.asarray(q, float)
    w, x, y, z = np.moveaxis(q / np.linalg.norm(q, axis=-1, keepdims=True), -1, 0)
    return np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
                     2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
                     2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1).reshape(q.shape[:-1] + (3, 3))


def multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The Hamilton product a b, broadcast over (..., 4)."""
    aw, ax, ay, az = np.moveaxis(np.asarray(a, float), -1, 0)
    bw, bx, by, bz = np.moveaxis(np.asarray(b, float), -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw], -1)


def conjugate(q: np.ndarray) -> np.ndarray:
    return np.asarray(q, float) * np.array([1.0, -1.0, -1.0, -1.0])


def slerp(q0: np.ndarray, q1: np.ndarray, t: float, shortest: bool = True) -> np.ndarray:
    """Shoemake's spherical interpolation from q0 (t = 0) to q1 (t = 1), (..., 4): constant
    angular speed about one axis. shortest: on the shorter arc (q1 negated where q0 . q1 < 0);
    False keeps the arc the signs give (squad's inner curves need it)."""
    q0, q1 = np.asarray(q0, float), np.asarray(q1, float)
    d = np.sum(q0 * q1, axis=-1, keepdims=True)
    if shortest:
        q1 = np.where(d < 0, -q1, q1)
        d = np.abs(d)
    theta = np.arccos(np.clip(d, -1.0, 1.0))
    s = np.sin(theta)
    near = s < 1e-8                                          # the same rotation: lerp is exact enough
    a = np.where(near, 1 - t, np.sin((1 - t) * theta) / np.where(near, 1, s))
    b = np.where(near, t, np.sin(t * theta) / np.where(near, 1, s))
    q = a * q0 + b * q1
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def log(q: np.ndarray) -> np.ndarray:
    """(..., 4) unit quaternion -> (..., 3) rotation vector / 2 (the quaternion logarithm)."""
    q = np.asarray(q, float)
    v = q[..., 1:]
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    angle = np.arctan2(n, q[..., :1])
    return np.where(n > 1e-12, v / np.where(n > 1e-12, n, 1) * angle, v)


def exp(v: np.ndarray) -> np.ndarray:
    """The inverse of `log`: (..., 3) -> (..., 4)."""
    v = np.asarray(v, float)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    s = np.where(n > 1e-12, np.sin(n) / np.where(n > 1e-12, n, 1), 1.0)
    return np.concatenate([np.cos(n), v * s], axis=-1)


def dual_from_transform(T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(..., 4, 4) rigid transforms -> dual quaternions (real (..., 4), dual (..., 4)):
    the dual part is t q / 2 with t the pure quaternion of the translation."""
    q = from_matrix(T[..., :3, :3])
    t = np.concatenate([np.zeros(T.shape[:-2] + (1,)), T[..., :3, 3]], axis=-1)
    return q, 0.5 * multiply(t, q)


def blend_dual(real: np.ndarray, dual: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Kavan et al.'s DLB: transforms (K, 4) and (K, 4), weights (N, K) -> the N blended rigid
    transforms as rotation matrices (N, 3, 3) and translations (N, 3)."""
    sign = np.where(real @ real[0] < 0, -1.0, 1.0)            # the antipodal side of the first
    br, bd = weights @ (real * sign[:, None]), weights @ (dual * sign[:, None])
    n = np.linalg.norm(br, axis=1, keepdims=True)
    br, bd = br / n, bd / n
    t = 2.0 * multiply(bd, conjugate(br))[:, 1:]
    return to_matrix(br), t
