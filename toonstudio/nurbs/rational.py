"""Homogeneous coordinates and rational derivatives (NURBS Book A4.2 / A4.4)."""

from __future__ import annotations

from math import comb

import numpy as np

__all__ = ["to_homogeneous", "from_homogeneous", "rational_derivatives"]


def to_homogeneous(points: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """``(..., d)`` points and ``(...)`` weights -> ``(..., d+1)`` ``[w*P, w]``."""
    w = np.asarray(weights, dtype=float)[..., None]
    return np.concatenate([np.asarray(points, dtype=float) * w, w], axis=-1)


def from_homogeneous(pw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(..., d+1)`` -> points ``(..., d)`` and weights ``(...)``."""
    return pw[..., :-1] / pw[..., -1:], pw[..., -1].copy()


def rational_derivatives(aw: np.ndarray, order: int) -> np.ndarray:
    """Rational derivatives from homogeneous ones (A4.4; A4.2 when ``L == 0``).

    ``aw`` (K+1, L+1, ..., d+1) holds ``d^{k+l} Sw / du^k dv^l``.  Returns
    (K+1, L+1, ..., d) with entries for ``k + l <= order`` (others zero).
    """
    a, w = aw[..., :-1], aw[..., -1:]
    n_k, n_l = aw.shape[:2]
    s = np.zeros(a.shape)
    for k in range(n_k):
        for l in range(min(n_l, order - k + 1)):
            v = a[k, l].copy()
            for j in range(1, l + 1):
                v -= comb(l, j) * w[0, j] * s[k, l - j]
            for i in range(1, k + 1):
                v -= comb(k, i) * w[i, 0] * s[k - i, l]
                for j in range(1, l + 1):
                    v -= comb(k, i) * comb(l, j) * w[i, j] * s[k - i, l - j]
            s[k, l] = v / w[0, 0]
    return s
