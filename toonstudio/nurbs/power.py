"""The piecewise power-basis form of a non-rational B-spline curve, for evaluating it many times.

Each knot span of a B-spline curve of degree p is a polynomial; in powers of (u - u_i) from the
span's start u_i its coefficients are the curve's derivatives there over k! (NURBS Book §6.6, the
conversion from B-spline to piecewise power basis form by derivatives). A point and its
derivatives then cost a span search and Horner's rule (A1.1), in place of the basis functions'
recurrence (A2.3): on a cubic, about a fifth of the time, with the same values to rounding.
"""
from __future__ import annotations

from math import factorial

import numpy as np

from .basis import prepare_params

__all__ = ["PowerPieces"]


class PowerPieces:
    """A non-rational NurbsCurve as its spans' polynomials: `derivatives` and `evaluate` take and
    give what the curve's do (parameters wrapped or clamped the same way).

    starts (S,): the spans' first knots, increasing; coef (S, p+1, d): C(u) on span s is
    sum_k coef[s, k] (u - starts[s])^k.
    """

    def __init__(self, curve):
        if not np.all(curve.weights == 1.0):
            raise ValueError("PowerPieces: the curve must be non-rational (all weights 1)")
        self.degree, self.periodic, self.knots = curve.degree, curve.periodic, curve.knots
        u0, u1 = curve.domain
        k = np.asarray(self.knots)
        self.starts = np.unique(k[(k >= u0) & (k < u1)])
        p = self.degree
        ders = curve.derivatives(self.starts, p)                        # (p+1, S, d): C^(k)(u_i)
        self.coef = np.stack([ders[j] / factorial(j) for j in range(p + 1)], axis=1)
        #: falling[k, j] = k! / (k - j)!: what the j-th derivative multiplies coefficient k by
        self._falling = np.array([[factorial(a) // factorial(a - j) if j <= a else 0 for j in range(p + 1)]
                                  for a in range(p + 1)], float)

    def derivatives(self, u, order: int = 1) -> np.ndarray:
        """[C, C', ...] up to `order` at parameters u (m,): shape (order+1, m, d)."""
        p = self.degree
        t = prepare_params(self.knots, p, u, self.periodic)
        s = np.clip(np.searchsorted(self.starts, t, side="right") - 1, 0, self.starts.size - 1)
        x = (t - self.starts[s])[:, None]
        c = self.coef[s]                                                # (m, p+1, d)
        out = np.zeros((order + 1, t.size, c.shape[2]))
        for j in range(min(order, p) + 1):                              # Horner (A1.1) on the j-th derivative
            acc = c[:, p] * self._falling[p, j]
            for k in range(p - 1, j - 1, -1):
                acc = acc * x + c[:, k] * self._falling[k, j]
            out[j] = acc
        return out

    def evaluate(self, u) -> np.ndarray:
        """Points C(u), (m, d)."""
        return self.derivatives(u, 0)[0]
