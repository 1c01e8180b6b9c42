"""Piecewise power-basis forms, for evaluating B-splines many times: of a non-rational curve
(`PowerPieces`), and of a knot vector's basis functions (`power_basis`).

On each knot span a B-spline of degree p is a polynomial; in powers of (u - u_i) from the span's
start u_i its coefficients are its derivatives there over k! (NURBS Book §6.6, the conversion from
B-spline to piecewise power basis form by derivatives). A value and its derivatives then cost a
span search and Horner's rule (A1.1), in place of the basis functions' recurrence (A2.3): on a
cubic, a quarter (a curve's points) to a half (basis functions) of the time, the same values to
rounding.
"""
from __future__ import annotations

from math import factorial

import numpy as np

from .basis import ders_basis_funs, find_span, prepare_params

__all__ = ["PowerPieces", "PowerBasis", "power_basis", "local_basis"]


def _power_coefficients(ders: np.ndarray) -> np.ndarray:
    """Derivatives (p+1, S, d) at the spans' starts -> power coefficients (S, p+1, d): C^(k) / k!."""
    return np.stack([ders[k] / factorial(k) for k in range(len(ders))], axis=1)


def _derivative_table(coef: np.ndarray) -> np.ndarray:
    """Power coefficients (S, p+1, d) -> (S, p+1, p+1, d): [s, j, k] = the coefficient of x^k in the
    j-th derivative, coef[s, k + j] (k + j)! / k! (zero past degree p - j)."""
    p = coef.shape[1] - 1
    table = np.zeros(coef.shape[:1] + (p + 1,) + coef.shape[1:])
    for j in range(p + 1):
        for k in range(p + 1 - j):
            table[:, j, k] = coef[:, k + j] * (factorial(k + j) // factorial(k))
    return table


def _horner(table: np.ndarray, rows: np.ndarray, x: np.ndarray, order: int) -> np.ndarray:
    """Derivatives 0..order (order+1, m, d) at x (m,) of the polynomials in rows `rows` (m,) of a
    `_derivative_table`, all orders in one Horner pass (A1.1)."""
    p = table.shape[2] - 1
    j = min(order, p) + 1
    t = table[rows, :j]                                                 # (m, j, p+1, d)
    x = x[:, None, None]
    acc = t[:, :, p]
    for k in range(p - 1, -1, -1):
        acc = acc * x + t[:, :, k]
    out = np.zeros((order + 1,) + acc.shape[:1] + acc.shape[2:])
    out[:j] = acc.transpose(1, 0, 2)
    return out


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
        self.coef = _power_coefficients(ders)
        self._table = _derivative_table(self.coef)

    def derivatives(self, u, order: int = 1) -> np.ndarray:
        """[C, C', ...] up to `order` at parameters u (m,): shape (order+1, m, d)."""
        p = self.degree
        t = prepare_params(self.knots, p, u, self.periodic)
        s = np.clip(np.searchsorted(self.starts, t, side="right") - 1, 0, self.starts.size - 1)
        return _horner(self._table, s, t - self.starts[s], order)

    def evaluate(self, u) -> np.ndarray:
        """Points C(u), (m, d)."""
        return self.derivatives(u, 0)[0]


class PowerBasis:
    """The non-zero basis functions of a knot vector (degree p, n_funcs functions) on each of its
    spans, in powers of (u - U[span]): `ders` gives what `basis.ders_basis_funs` gives."""

    def __init__(self, knots: np.ndarray, degree: int, n_funcs: int):
        self.knots, self.degree = np.asarray(knots, float), degree
        spans = np.arange(degree, n_funcs)                             # every span find_span gives
        full = np.flatnonzero(self.knots[spans + 1] > self.knots[spans])  # it never gives an empty one
        d = ders_basis_funs(self.knots, degree, spans[full], self.knots[spans[full]], degree)
        coef = np.zeros((spans.size, degree + 1, degree + 1))          # (span - p, power, function)
        coef[full] = _power_coefficients(d)
        self._table = _derivative_table(coef)

    def ders(self, span: np.ndarray, u: np.ndarray, order: int) -> np.ndarray:
        """(order+1, m, p+1): the functions N_{span-p .. span} and their derivatives at u (m,),
        spans (m,) from `basis.find_span`."""
        return _horner(self._table, span - self.degree, u - self.knots[span], order)


_BASES: dict = {}       # by knot vector; threads may race on it: at worst a basis is made twice


def power_basis(knots: np.ndarray, degree: int, n_funcs: int) -> PowerBasis:
    """The PowerBasis of a knot vector, made once (a model's parts share their u knots)."""
    key = (np.asarray(knots, float).tobytes(), degree, n_funcs)
    hit = _BASES.get(key)
    if hit is None:
        if len(_BASES) >= 64:
            _BASES.clear()
        hit = _BASES[key] = PowerBasis(knots, degree, n_funcs)
    return hit


def local_basis(knots: np.ndarray, degree: int, n_ctrl: int, periodic: bool, params, order: int = 0):
    """The non-zero basis functions at params (m,), wrapped (periodic) or clamped into the domain,
    in power form: (values (order+1, m, p+1) and their derivatives, the control indices they
    weigh (m, p+1), periodic ones wrapped onto the n_ctrl unique points)."""
    t = prepare_params(knots, degree, params, periodic)
    n_funcs = n_ctrl + degree if periodic else n_ctrl
    span = find_span(knots, degree, t, n_funcs)
    cols = (span[:, None] - degree + np.arange(degree + 1)) % n_ctrl
    return power_basis(knots, degree, n_funcs).ders(span, t, order), cols
