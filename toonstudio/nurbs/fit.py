"""Curve fitting: least-squares approximation (NURBS Book §9.4) and global
interpolation (A9.1), for open (clamped) and closed (periodic) curves.

Smoothing
---------
``smoothing`` weights a penalty on second differences of the control points,
scaled by the knot spacing ``h`` so that ``Δ²P / h²`` approximates ``C''``::

    minimise  mean_i |C(t_i) - Q_i|^2  +  smoothing * mean_j |Δ²P_j / h^2|^2

(the second term ~ ``∫ |C''(u)|² du`` over the unit domain).  ``0`` is a
plain least-squares fit.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from . import knots as kn
from .basis import basis_matrix
from .curve import NurbsCurve

__all__ = [
    "parametrize",
    "fit_closed_curve",
    "fit_closed_curves_uniform",
    "fit_open_curve",
    "approximate_fixed_ends",
    "interpolate_curve",
    "interpolate_closed_curve",
    "solve_banded_system",
]


def parametrize(points, closed: bool = False, kind: str = "chord") -> np.ndarray:
    """Parameters (m,) for points (m, d) on [0, 1] (eq. 9.5 chord, 9.6 centripetal).

    Open: ``t_0 = 0, t_{m-1} = 1``.  Closed: the closing segment
    ``Q_{m-1} -> Q_0`` is included, so ``t`` covers ``[0, 1)``.
    """
    Q = np.asarray(points, dtype=float)
    exponent = {"chord": 1.0, "centripetal": 0.5}.get(kind)
    if exponent is None:
        raise ValueError(f"parametrization must be 'chord' or 'centripetal', got {kind!r}")
    seg = np.diff(np.concatenate([Q, Q[:1]]) if closed else Q, axis=0)
    lengths = np.linalg.norm(seg, axis=1) ** exponent
    total = lengths.sum()
    if not total > 0:
        raise ValueError("points are all coincident")
    t = np.concatenate([[0.0], np.cumsum(lengths)[:-1 if closed else None]]) / total
    if not closed:
        t[-1] = 1.0
    return t


def _points(points, closed: bool) -> np.ndarray:
    """(m, d) float array; for closed loops a repeated first point at the end is dropped."""
    Q = np.asarray(points, dtype=float)
    if Q.ndim != 2 or Q.shape[1] not in (2, 3):
        raise ValueError(f"points must have shape (m, 2) or (m, 3), got {Q.shape}")
    if closed and Q.shape[0] > 1 and np.array_equal(Q[0], Q[-1]):
        Q = Q[:-1]
    return Q


def _second_difference(n: int, closed: bool, h: float) -> np.ndarray:
    """Second-difference operator ``Δ² / h²``: (n, n) cyclic or (n-2, n)."""
    rows = n if closed else n - 2
    D = np.zeros((rows, n))
    r = np.arange(rows)
    for offset, c in enumerate((1.0, -2.0, 1.0)):
        D[r, (r + offset - (1 if closed else 0)) % n] = c
    return D / h**2


def _penalised_system(B: np.ndarray, D: np.ndarray, smoothing: float) -> tuple[np.ndarray, float, float]:
    """Stacked matrix ``[B / sqrt(m); sqrt(smoothing / r) D]`` and the two row scales."""
    if smoothing < 0:
        raise ValueError("smoothing must be >= 0")
    if smoothing == 0 and B.shape[0] < B.shape[1]:
        raise ValueError(f"{B.shape[0]} points cannot determine {B.shape[1]} control points without smoothing")
    a, b = 1.0 / np.sqrt(B.shape[0]), np.sqrt(smoothing / max(D.shape[0], 1))
    return np.vstack([a * B, b * D]), a, b


def _penalised_solve(B, rhs, D, d_rhs, smoothing: float) -> np.ndarray:
    """argmin_P mean|B P - rhs|² + smoothing * mean|D P - d_rhs|².

    Solved by the normal equations: B-spline bases are well conditioned (every data point has
    p+1 non-zero basis functions summing to one), and this is several times faster than an
    orthogonal factorisation when a whole control net's columns are fitted at once.
    """
    A, a, b = _penalised_system(B, D, smoothing)
    normal = A.T @ A
    return np.linalg.solve(normal, A.T @ np.vstack([a * rhs, b * d_rhs]))


def fit_closed_curve(points, n_ctrl: int = 100, degree: int = 3, parametrization: str = "chord",
                     smoothing: float = 0.0) -> NurbsCurve:
    """Least-squares periodic curve through a closed loop ``points`` (m, d).

    Uniform periodic knots (domain [0, 1]), parameters by ``parametrization``
    on the closed polygon (point 0 at u = 0), periodic basis matrix built with
    wrapped columns, penalised LSQ (see module doc).  Returns a periodic
    ``NurbsCurve`` with ``n_ctrl`` unique control points.
    """
    Q = _points(points, closed=True)
    knots = kn.periodic_uniform(n_ctrl, degree)
    B = basis_matrix(knots, degree, parametrize(Q, True, parametrization), n_ctrl, periodic=True)
    D = _second_difference(n_ctrl, True, 1.0 / n_ctrl)
    ctrl = _penalised_solve(B, Q, D, np.zeros((n_ctrl, Q.shape[1])), smoothing)
    return NurbsCurve(degree, knots, ctrl, periodic=True)


@lru_cache(maxsize=32)
def _closed_uniform_operator(m: int, n_ctrl: int, degree: int, smoothing: float) -> np.ndarray:
    """(n_ctrl, m) matrix mapping m uniformly spaced loop points to control points.

    The least-squares solution of the stacked system ``A P = [a Q; 0]`` is ``(AᵀA)⁻¹ Aᵀ``'s
    first m columns times ``a``, i.e. ``(AᵀA)⁻¹ a² Bᵀ``: solved from the (n_ctrl, n_ctrl)
    normal equations as in :func:`_penalised_solve`, in about 1 ms. ``AᵀA`` is positive
    definite: ``B`` has full column rank for ``m >= n_ctrl`` (uniform samples, Schoenberg-
    Whitney), and with smoothing the null space of ``D`` (constants) is not in ``B``'s (partition
    of unity). The former ``pinv(A)`` (an SVD of (m + n_ctrl, n_ctrl)) gives the same matrix to
    rounding but took 1.5 s of threaded-BLAS spinning when the other core was busy (issue 19.1).
    """
    knots = kn.periodic_uniform(n_ctrl, degree)
    B = basis_matrix(knots, degree, np.arange(m) / m, n_ctrl, periodic=True)
    A, a, _ = _penalised_system(B, _second_difference(n_ctrl, True, 1.0 / n_ctrl), smoothing)
    op = np.linalg.solve(A.T @ A, A[:m].T * a)
    op.flags.writeable = False
    return op


def fit_closed_curves_uniform(loops, n_ctrl: int = 100, degree: int = 3, smoothing: float = 0.0,
                              return_knots: bool = False):
    """Batch periodic fit of ``k`` loops (k, m, d) sampled at uniform arc length.

    Point ``i`` of every loop is taken at ``u = i / m`` (the first point is the
    seam; do not repeat it at the end).  All loops share one cached
    least-squares operator, so the fit is a single matrix product.

    Returns control points (k, n_ctrl, d); with ``return_knots=True`` also the
    shared knot vector ``knots.periodic_uniform(n_ctrl, degree)``.  Build a
    curve with ``NurbsCurve.closed_uniform(ctrl[i], degree)``.
    """
    L = np.asarray(loops, dtype=float)
    if L.ndim != 3:
        raise ValueError(f"loops must have shape (k, m, d), got {L.shape}")
    k, m, d = L.shape
    op = _closed_uniform_operator(m, int(n_ctrl), int(degree), float(smoothing))
    ctrl = (op @ L.transpose(1, 0, 2).reshape(m, k * d)).reshape(n_ctrl, k, d).transpose(1, 0, 2)
    return (ctrl, kn.periodic_uniform(n_ctrl, degree)) if return_knots else ctrl


def fit_open_curve(points, n_ctrl: int, degree: int = 3, parametrization: str = "chord",
                   smoothing: float = 0.0) -> NurbsCurve:
    """Least-squares clamped curve through ``points`` (m, d) with the end points
    fixed exactly (NURBS Book §9.4.1, eqs. 9.63-9.67: the end control points are
    the end data points, the interior ones solve the LSQ of the remainder).

    Knots by eqs. 9.68-9.69 (``knots.clamped_from_params``).
    """
    Q = _points(points, closed=False)
    knots, ctrl = approximate_fixed_ends(parametrize(Q, False, parametrization), Q, n_ctrl, degree, smoothing)
    return NurbsCurve(degree, knots, ctrl)


def approximate_fixed_ends(params, data, n_ctrl: int, degree: int = 3, smoothing: float = 0.0):
    """The least-squares core of :func:`fit_open_curve` for data of any width.

    params (m,) increasing, data (m, D): rows to approximate (D may be, e.g., a whole row of
    a control net). Returns (knots (n_ctrl+degree+1,), control points (n_ctrl, D)); the first
    and last control points equal the first and last data rows (NURBS Book §9.4.1).
    """
    t, Q = np.asarray(params, dtype=float), np.asarray(data, dtype=float)
    knots = kn.clamped_from_params(t, n_ctrl, degree)
    B = basis_matrix(knots, degree, t, n_ctrl)
    ends = Q[[0, -1]]
    D = _second_difference(n_ctrl, False, 1.0 / (n_ctrl - degree))
    inner = _penalised_solve(B[:, 1:-1], Q - B[:, [0, -1]] @ ends, D[:, 1:-1], -D[:, [0, -1]] @ ends, smoothing)
    return knots, np.vstack([Q[:1], inner, Q[-1:]])


DENSE_MAX = 512


def solve_banded_system(A: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Solve a square banded system given densely (band found from the non-zeros)
    with LAPACK gbsv; ``rhs`` (m, ...) may carry many right-hand sides.

    Systems up to DENSE_MAX rows are solved densely with numpy: at 512 rows and 300 right-hand
    sides that takes 28 ms (banded: 9 ms), far less than importing scipy.linalg (0.25-0.3 s),
    which a cold reconstruct then never needs (spot's longest loft has 117 sections; issue 19.2).
    """
    if A.shape[0] <= DENSE_MAX:
        return np.linalg.solve(A, rhs.reshape(A.shape[0], -1)).reshape(rhs.shape)
    from scipy.linalg import solve_banded

    rows, cols = np.nonzero(A)
    lower, upper = int(max(0, (rows - cols).max())), int(max(0, (cols - rows).max()))
    m = A.shape[0]
    ab = np.zeros((lower + upper + 1, m))
    ab[upper + rows - cols, cols] = A[rows, cols]
    out = solve_banded((lower, upper), ab, rhs.reshape(m, -1), check_finite=False)
    return out.reshape(rhs.shape)


def interpolate_curve(points, degree: int = 3, parametrization: str = "chord") -> NurbsCurve:
    """Global interpolation (NURBS Book A9.1): a clamped curve with ``m`` control
    points through all ``points`` (m, d), at chord/centripetal parameters, knots
    by averaging (eq. 9.8).  Needs ``m >= degree + 1``."""
    Q = _points(points, closed=False)
    t = parametrize(Q, False, parametrization)
    knots = kn.clamped_from_params(t, Q.shape[0], degree)
    B = basis_matrix(knots, degree, t, Q.shape[0])
    return NurbsCurve(degree, knots, solve_banded_system(B, Q))


def interpolate_closed_curve(points, degree: int = 3, parametrization: str = "chord") -> NurbsCurve:
    """Periodic interpolation of a closed loop ``points`` (m, d) with ``m``
    unique control points.

    The knots of one period are the loop parameters ``t`` (domain [0, 1]).  For
    odd degree point ``i`` is interpolated at ``u = t_i`` (a knot), for even
    degree at the interval midpoint ``(t_i + t_{i+1}) / 2`` (the classic
    well-posed choices).  The cyclic system is solved densely.
    """
    Q = _points(points, closed=True)
    t = parametrize(Q, True, parametrization)
    ends = np.append(t, 1.0)
    knots = kn.periodic_extend(ends, degree)
    u = t if degree % 2 else 0.5 * (ends[:-1] + ends[1:])
    B = basis_matrix(knots, degree, u, Q.shape[0], periodic=True)
    return NurbsCurve(degree, knots, np.linalg.solve(B, Q), periodic=True)
