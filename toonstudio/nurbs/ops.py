"""Knot insertion, refinement and reversal on homogeneous control arrays.

Every function works on ``cw`` of shape ``(n, ...)``: axis 0 runs over the
control points of one parametric direction, trailing axes (surface rows,
homogeneous coordinates) are carried along, so curves and surfaces share the
same kernels.  Periodic arrays hold the ``n`` unique control points and the
periodic knot vector of length ``n + 2p + 1``.
"""

from __future__ import annotations

import numpy as np

from .basis import find_span, prepare_params

__all__ = ["insert_knot", "refine_knots", "reverse"]


def insert_knot(knots, degree: int, cw: np.ndarray, u: float, times: int = 1, periodic: bool = False):
    """Insert ``u`` ``times`` times.  Clamped: A5.1 (Boehm).  Periodic: as a
    refinement (the knot must be inserted in every period, see
    :func:`refine_knots`).  Returns ``(knots, cw)``."""
    if times < 1:
        raise ValueError("times must be >= 1")
    if periodic:
        return refine_knots(knots, degree, cw, np.full(times, u), periodic=True)
    U = np.asarray(knots, dtype=float)
    p, n = degree, cw.shape[0]
    u = float(prepare_params(U, p, u, False)[0])
    k = int(find_span(U, p, np.array([u]), n)[0])
    s = int(np.count_nonzero(U == u))
    if s + times > p:
        raise ValueError(f"inserting u={u} {times} times would exceed multiplicity {p}")
    r = times
    Q = np.empty((n + r,) + cw.shape[1:])
    Q[:k - p + 1] = cw[:k - p + 1]
    Q[k - s + r:] = cw[k - s:]
    R = cw[k - p:k - s + 1].copy()                       # p - s + 1 points
    trail = (slice(None),) + (None,) * (cw.ndim - 1)
    for j in range(1, r + 1):
        L = k - p + j
        i = np.arange(p - j - s + 1)
        alpha = ((u - U[L + i]) / (U[i + k + 1] - U[L + i]))[trail]
        R[:p - j - s + 1] = alpha * R[1:p - j - s + 2] + (1.0 - alpha) * R[:p - j - s + 1]
        Q[L] = R[0]
        Q[k + r - j - s] = R[p - j - s]
    L = k - p + r
    Q[L + 1:k - s] = R[1:k - s - L]
    new_knots = np.concatenate([U[:k + 1], np.full(r, u), U[k + 1:]])
    return new_knots, Q


def refine_knots(knots, degree: int, cw: np.ndarray, new_knots, periodic: bool = False):
    """Insert all of ``new_knots`` at once (NURBS Book A5.4).  Returns ``(knots, cw)``.

    Periodic arrays are unrolled over three periods, the knots are inserted
    with their images one period to the left and right, and one period of the
    result is cut out starting at the (unchanged) domain start.
    """
    U = np.asarray(knots, dtype=float)
    X = np.sort(prepare_params(U, degree, new_knots, periodic)) if np.size(new_knots) else np.empty(0)
    if X.size == 0:
        return U.copy(), cw.copy()
    if not periodic:
        return _refine_a54(U, degree, cw, X)
    p, n = degree, cw.shape[0]
    T = U[n + p] - U[p]
    window_knots = np.concatenate([U[:n] - T, U, U[2 * p + 1:] + T])
    window_cw = cw[np.arange(-n, 2 * n + p) % n]
    Xall = np.concatenate([X - T, X, X + T])
    Ub, Qb = _refine_a54(window_knots, p, window_cw, Xall)
    n_new = n + X.size
    s = n + p + int(np.count_nonzero(Xall < U[p]))      # index of the domain start
    return Ub[s - p:s + n_new + p + 1].copy(), Qb[s - p:s - p + n_new].copy()


def _refine_a54(U: np.ndarray, p: int, Pw: np.ndarray, X: np.ndarray):
    """A5.4 (RefineKnotVectCurve) for an unclamped or clamped knot vector; the
    inner loop over ``l`` only reads values it has not yet written, so it is
    vectorised."""
    n = Pw.shape[0] - 1
    m = n + p + 1
    r = X.size - 1
    a = int(find_span(U, p, X[:1], n + 1)[0])
    b = int(find_span(U, p, X[-1:], n + 1)[0]) + 1
    Q = np.empty((n + r + 2,) + Pw.shape[1:])
    Ub = np.empty(m + r + 2)
    Q[:a - p + 1] = Pw[:a - p + 1]
    Q[b + r:] = Pw[b - 1:]
    Ub[:a + 1] = U[:a + 1]
    Ub[b + p + r + 1:] = U[b + p:]
    trail = (slice(None),) + (None,) * (Pw.ndim - 1)
    ls = np.arange(1, p + 1)
    i, k = b + p - 1, b + p + r
    for j in range(r, -1, -1):
        while X[j] <= U[i] and i > a:
            Q[k - p - 1] = Pw[i - p - 1]
            Ub[k] = U[i]
            k -= 1
            i -= 1
        Q[k - p - 1] = Q[k - p]
        num = Ub[k + ls] - X[j]
        den = Ub[k + ls] - U[i - p + ls]
        alpha = np.divide(num, den, out=np.zeros(p), where=num != 0)[trail]
        ind = k - p + ls
        Q[ind - 1] = alpha * Q[ind - 1] + (1.0 - alpha) * Q[ind]
        Ub[k] = X[j]
        k -= 1
    return Ub, Q


def reverse(knots, degree: int, cw: np.ndarray, periodic: bool = False):
    """Reverse the parametric direction, keeping the domain.  Returns ``(knots, cw)``.

    ``U'[i] = U[p] + U[-p-1] - U[-1-i]``; for periodic arrays the wrapped
    control points are reversed and the first ``n`` kept (the rest repeat)."""
    U = np.asarray(knots, dtype=float)
    new_knots = U[degree] + U[-degree - 1] - U[::-1]
    n = cw.shape[0]
    if periodic:
        wrapped = cw[np.arange(n + degree) % n]
        return new_knots, wrapped[::-1][:n].copy()
    return new_knots, cw[::-1].copy()
