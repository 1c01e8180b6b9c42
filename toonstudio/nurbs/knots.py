"""Knot vectors: construction and validation.

Conventions
-----------
* A clamped (open) curve of degree ``p`` with ``n`` control points has a knot
  vector of length ``n + p + 1`` whose first and last ``p + 1`` knots are
  equal.  Its domain is ``[U[p], U[n]]``.
* A periodic (closed) curve with ``n`` *unique* control points uses an
  unclamped knot vector of length ``n + 2p + 1`` that is periodic with period
  ``T = U[n + p] - U[p]``: ``U[i + n] = U[i] + T`` for every valid ``i``.  The
  curve is the ordinary B-spline over the ``n + p`` wrapped control points
  ``P_0 .. P_{n-1}, P_0 .. P_{p-1}``; its domain is ``[U[p], U[n + p]]``.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "clamped_uniform",
    "clamped_from_params",
    "periodic_uniform",
    "periodic_extend",
    "domain",
    "validate",
    "c0_joins",
]


def clamped_uniform(n_ctrl: int, degree: int) -> np.ndarray:
    """Clamped knot vector with uniform interior knots on [0, 1].

    Returns shape ``(n_ctrl + degree + 1,)``.
    """
    _check_counts(n_ctrl, degree)
    interior = np.linspace(0.0, 1.0, n_ctrl - degree + 1)
    return np.concatenate([np.zeros(degree), interior, np.ones(degree)])


def clamped_from_params(params, n_ctrl: int, degree: int) -> np.ndarray:
    """Clamped knot vector adapted to increasing parameters ``params`` (m,).

    * ``n_ctrl == m`` (interpolation): knot averaging, NURBS Book eq. 9.8.
    * ``n_ctrl < m`` (approximation): NURBS Book eqs. 9.68-9.69, which puts
      at least one parameter in every knot span.

    Returns shape ``(n_ctrl + degree + 1,)`` on ``[params[0], params[-1]]``.
    """
    t = np.asarray(params, dtype=float)
    m = t.size
    _check_counts(n_ctrl, degree)
    if n_ctrl > m:
        raise ValueError(f"n_ctrl={n_ctrl} exceeds the number of parameters {m}")
    if n_ctrl == m == degree + 1:
        interior = np.empty(0)                        # a Bezier segment: no interior knots
    elif n_ctrl == m:
        interior = np.lib.stride_tricks.sliding_window_view(t[1:-1], degree).mean(axis=1)  # eq. 9.8
    else:
        d = m / (n_ctrl - degree)                     # eq. 9.68
        j = np.arange(1, n_ctrl - degree)
        i = np.floor(j * d).astype(int)
        alpha = j * d - i
        interior = (1.0 - alpha) * t[i - 1] + alpha * t[i]   # eq. 9.69
    return np.concatenate([np.full(degree + 1, t[0]), interior, np.full(degree + 1, t[-1])])


def periodic_extend(domain_knots, degree: int) -> np.ndarray:
    """Periodic knot vector from the knots of one period.

    ``domain_knots`` (n + 1,) are ``U[p] .. U[n + p]`` (non-decreasing, first <
    last).  Returns the full periodic vector (n + 2p + 1,) by copying the
    first/last ``p`` knot intervals across the seam.
    """
    k = np.asarray(domain_knots, dtype=float)
    n = k.size - 1
    if n < 1 or not k[-1] > k[0]:
        raise ValueError("a period needs at least one knot interval of positive length")
    if degree > n:
        raise ValueError(f"degree {degree} needs at least {degree} knot intervals per period, got {n}")
    period = k[-1] - k[0]
    return np.concatenate([k[n - degree:n] - period, k, k[1:degree + 1] + period])


def periodic_uniform(n_ctrl: int, degree: int) -> np.ndarray:
    """Uniform periodic knot vector for ``n_ctrl`` unique control points.

    Returns shape ``(n_ctrl + 2 * degree + 1,)``: ``U[i] = (i - degree) / n_ctrl``,
    domain ``[0, 1]``.
    """
    _check_counts(n_ctrl, degree)
    return (np.arange(n_ctrl + 2 * degree + 1) - degree) / n_ctrl


def domain(knots, degree: int) -> tuple[float, float]:
    """Parameter domain ``(u0, u1)`` of a knot vector (see module conventions)."""
    k = np.asarray(knots, dtype=float)
    return float(k[degree]), float(k[-degree - 1])


def validate(knots, degree: int, n_ctrl: int, periodic: bool = False) -> np.ndarray:
    """Check a knot vector, returning it as a float array.

    Raises ``ValueError`` naming the first violated rule: degree/count,
    finiteness, length, monotonicity, multiplicity, empty domain and (periodic)
    periodicity of the knot intervals.
    """
    _check_counts(n_ctrl, degree)
    k = np.asarray(knots, dtype=float)
    if k.ndim != 1:
        raise ValueError(f"knot vector must be 1-D, got shape {k.shape}")
    if not np.all(np.isfinite(k)):
        raise ValueError("knot vector contains NaN or infinite values")
    expected = n_ctrl + (2 * degree + 1 if periodic else degree + 1)
    if k.size != expected:
        kind = "periodic: n_ctrl + 2*degree + 1" if periodic else "n_ctrl + degree + 1"
        raise ValueError(f"knot vector has length {k.size}, expected {expected} ({kind})")
    steps = np.diff(k)
    if np.any(steps < 0):
        i = int(np.argmax(steps < 0))
        raise ValueError(f"knot vector must be non-decreasing (U[{i}]={k[i]} > U[{i + 1}]={k[i + 1]})")
    _, counts = np.unique(k, return_counts=True)
    if counts.max() > degree + 1:
        raise ValueError(f"knot multiplicity {counts.max()} exceeds degree + 1 = {degree + 1}")
    u0, u1 = domain(k, degree)
    if not u1 > u0:
        raise ValueError("knot vector has an empty domain (U[p] == U[-p-1])")
    if periodic:
        shifted = k[n_ctrl:] - k[:-n_ctrl]
        if not np.allclose(shifted, u1 - u0, rtol=0.0, atol=1e-12 * max(1.0, abs(u1) + abs(u0))):
            raise ValueError("periodic knot vector must satisfy U[i + n] - U[i] == period for all i")
        period = k[degree + 1:n_ctrl + degree + 1]                 # one period, (u0, u1]
        inner = period[(period > u0) & (period < u1)]
        seam = period.size - inner.size                             # u0 and u1 are one knot
        if max(seam, np.unique(inner, return_counts=True)[1].max(initial=0)) > degree:
            raise ValueError(f"periodic knot multiplicity must not exceed degree = {degree}")
    elif np.unique(k[degree + 1:-degree - 1], return_counts=True)[1].max(initial=0) > degree:
        raise ValueError(f"interior knot multiplicity exceeds degree = {degree}")
    return k


def c0_joins(knots: np.ndarray, degree: int) -> tuple[np.ndarray, np.ndarray]:
    """The C0 joins of a clamped B-spline: the control rows (k,) it passes through at its inner
    knots of multiplicity `degree`, increasing, and those knots' values (k,)."""
    values, first, counts = np.unique(np.asarray(knots), return_index=True, return_counts=True)
    inner = (counts >= degree) & (values > values[0]) & (values < values[-1])
    return first[inner] - 1, values[inner]


def _check_counts(n_ctrl: int, degree: int) -> None:
    if int(degree) != degree or degree < 1:
        raise ValueError(f"degree must be a positive integer, got {degree}")
    if int(n_ctrl) != n_ctrl or n_ctrl < degree + 1:
        raise ValueError(f"need at least degree + 1 = {degree + 1} control points, got {n_ctrl}")
