"""NURBS curves (clamped or periodic), stored with homogeneous control points."""

from __future__ import annotations

import numpy as np

from . import knots as kn
from . import ops
from .basis import basis_matrices, ders_basis_funs, find_span, prepare_params
from .rational import from_homogeneous, rational_derivatives, to_homogeneous

__all__ = ["NurbsCurve"]

SCHEMA = "toonstudio-nurbs-curve"


class NurbsCurve:
    """A NURBS curve in 2-D or 3-D.

    Parameters
    ----------
    degree : int
    knots : (n + p + 1,) clamped, or (n + 2p + 1,) periodic knot vector
        (conventions in :mod:`toonstudio.nurbs.knots`).
    control_points : (n, d), d = 2 or 3.  For ``periodic=True`` these are the
        ``n`` UNIQUE control points; the curve is the B-spline over the
        wrapped points ``P_0 .. P_{n-1}, P_0 .. P_{p-1}`` and is C^{p-1}
        across the seam.  Parameters are wrapped modulo the domain (periodic)
        or clipped into it (clamped).
    weights : (n,) positive, default all ones.
    periodic : bool

    Internally the curve keeps ``cw`` (n, d+1) homogeneous points ``[w P, w]``
    (plus the Cartesian input, so that JSON round trips are exact).
    Instances are immutable apart from the ``control_points``/``weights``
    setters, which keep the knots (and therefore any cached basis matrix).
    """

    def __init__(self, degree, knots, control_points, weights=None, periodic=False):
        pts = np.asarray(control_points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] not in (2, 3):
            raise ValueError(f"control_points must have shape (n, 2) or (n, 3), got {pts.shape}")
        self._degree = int(degree)
        self._periodic = bool(periodic)
        self._knots = kn.validate(knots, self._degree, pts.shape[0], self._periodic).copy()
        self._knots.flags.writeable = False
        self._set_cw(pts, weights)

    # ------------------------------------------------------------ construction
    @classmethod
    def closed_uniform(cls, control_points, degree: int = 3, weights=None) -> "NurbsCurve":
        """Periodic curve on the uniform knots ``knots.periodic_uniform(n, degree)``, domain [0, 1]."""
        n = np.shape(control_points)[0]
        return cls(degree, kn.periodic_uniform(n, degree), control_points, weights, periodic=True)

    @classmethod
    def _from_cw(cls, degree, knots, cw, periodic) -> "NurbsCurve":
        pts, w = from_homogeneous(cw)
        return cls(degree, knots, pts, w, periodic)

    def _set_cw(self, pts, weights):
        w = np.ones(pts.shape[0]) if weights is None else np.asarray(weights, dtype=float)
        if w.shape != (pts.shape[0],):
            raise ValueError(f"weights must have shape ({pts.shape[0]},), got {w.shape}")
        if not np.all(np.isfinite(pts)) or not np.all(np.isfinite(w)):
            raise ValueError("control points and weights must be finite")
        if np.any(w <= 0):
            raise ValueError("weights must be positive")
        self._pts, self._w = pts.copy(), w.copy()
        self._cw = to_homogeneous(pts, w)

    # -------------------------------------------------------------- properties
    degree = property(lambda self: self._degree)
    knots = property(lambda self: self._knots)
    periodic = property(lambda self: self._periodic)
    dimension = property(lambda self: self._cw.shape[1] - 1)
    n_ctrl = property(lambda self: self._cw.shape[0])

    @property
    def domain(self) -> tuple[float, float]:
        return kn.domain(self._knots, self._degree)

    @property
    def control_points(self) -> np.ndarray:
        """(n, d) copy of the (unique) control points."""
        return self._pts.copy()

    @control_points.setter
    def control_points(self, pts):
        pts = np.asarray(pts, dtype=float)
        if pts.shape != (self.n_ctrl, self.dimension):
            raise ValueError(f"control_points must keep shape {(self.n_ctrl, self.dimension)}")
        self._set_cw(pts, self._w)

    @property
    def weights(self) -> np.ndarray:
        return self._w.copy()

    @weights.setter
    def weights(self, w):
        self._set_cw(self._pts, w)

    @property
    def homogeneous_control_points(self) -> np.ndarray:
        """(n, d+1) copy of ``[w P, w]``."""
        return self._cw.copy()

    # -------------------------------------------------------------- evaluation
    def _homogeneous_ders(self, u, order: int) -> np.ndarray:
        """(order+1, m, d+1) derivatives of the homogeneous curve Cw."""
        p = self._degree
        t = prepare_params(self._knots, p, u, self._periodic)
        n_funcs = self.n_ctrl + p if self._periodic else self.n_ctrl
        span = find_span(self._knots, p, t, n_funcs)
        ders = ders_basis_funs(self._knots, p, span, t, order)          # (k, m, p+1)
        idx = (span[:, None] - p + np.arange(p + 1)) % self.n_ctrl     # (m, p+1)
        return np.einsum("kmr,mrd->kmd", ders, self._cw[idx])

    def evaluate(self, u) -> np.ndarray:
        """Points C(u), shape (m, d) (m = 1 for a scalar ``u``).  Rational, A4.1."""
        cw = self._homogeneous_ders(u, 0)[0]
        return cw[:, :-1] / cw[:, -1:]

    def derivatives(self, u, order: int = 1) -> np.ndarray:
        """``[C, C', C'', ...]`` up to ``order`` (<= 2 is what callers need; any
        order works), shape (order+1, m, d).  Rational derivatives by A4.2."""
        aw = self._homogeneous_ders(u, order)
        return rational_derivatives(aw[:, None], order)[:, 0]

    def basis_matrix(self, u, deriv: int = 0, sparse: bool = False):
        """(m, n) matrix ``B`` with ``Cw^(deriv)(u) = B @ cw`` (columns wrapped
        for periodic curves); for unit weights ``C^(deriv)(u) = B @ P``."""
        return basis_matrices(self._knots, self._degree, u, self.n_ctrl, deriv, self._periodic, sparse)[deriv]

    # ------------------------------------------------------- knot operations
    def insert_knot(self, u: float, times: int = 1) -> "NurbsCurve":
        """New curve with ``u`` inserted ``times`` times (A5.1; periodic curves
        get the knot in every period).  The shape is unchanged."""
        k, cw = ops.insert_knot(self._knots, self._degree, self._cw, u, times, self._periodic)
        return self._from_cw(self._degree, k, cw, self._periodic)

    def refine_knots(self, new_knots) -> "NurbsCurve":
        """New curve with all ``new_knots`` (any order, repeats allowed) inserted (A5.4)."""
        k, cw = ops.refine_knots(self._knots, self._degree, self._cw, new_knots, self._periodic)
        return self._from_cw(self._degree, k, cw, self._periodic)

    def reverse(self) -> "NurbsCurve":
        """Same curve traversed backwards on the same domain: ``C'(u) = C(u0 + u1 - u)``."""
        k, cw = ops.reverse(self._knots, self._degree, self._cw, self._periodic)
        return self._from_cw(self._degree, k, cw, self._periodic)

    # --------------------------------------------------------- closest point
    def closest_point(self, points, samples_per_span: int = 16, starts: int = 3, iterations: int = 30):
        """Closest curve point to each of ``points`` (k, d).

        Robust start: a dense sampling (``samples_per_span`` per non-empty knot
        span); the ``starts`` best local minima of the sampled distance are all
        refined and the best result kept.  Refinement is safeguarded Newton on
        ``f(u) = C'(u)·(C(u) - P)`` (NURBS Book §6.1): steps are limited to the
        local sample spacing, a step that increases the distance (beyond
        rounding) is halved, and ``u`` is clamped (open) or wrapped (periodic).
        Returns ``(u (k,), point (k, d), distance (k,))``.
        """
        P = np.asarray(points, dtype=float).reshape(-1, self.dimension)
        breaks = np.unique(self._knots[self._degree:-self._degree])
        widths = np.repeat(np.diff(breaks) / samples_per_span, samples_per_span)
        grid = np.repeat(breaks[:-1], samples_per_span) + widths * np.tile(np.arange(samples_per_span), breaks.size - 1)
        if not self._periodic:
            grid, widths = np.append(grid, breaks[-1]), np.append(widths, widths[-1])
        pts = self.evaluate(grid)
        starts = min(starts, grid.size)
        first = np.empty((P.shape[0], starts), dtype=int)
        chunk = max(1, 2_000_000 // grid.size)
        for s in range(0, P.shape[0], chunk):
            d2 = ((P[s:s + chunk, None, :] - pts[None]) ** 2).sum(-1)
            prev, nxt = np.roll(d2, 1, axis=1), np.roll(d2, -1, axis=1)
            if not self._periodic:
                prev[:, 0] = nxt[:, -1] = np.inf
            score = np.where((d2 <= prev) & (d2 <= nxt), d2, np.inf)
            idx = np.argpartition(score, starts - 1, axis=1)[:, :starts]
            missing = np.isinf(np.take_along_axis(score, idx, axis=1))
            first[s:s + chunk] = np.where(missing, np.argmin(d2, axis=1)[:, None], idx)
        u, c, dist2 = self._newton_closest(np.repeat(P, starts, axis=0), grid[first].ravel(),
                                           pts[first].reshape(-1, self.dimension), grid, widths, iterations)
        pick = np.arange(P.shape[0]) * starts + np.argmin(dist2.reshape(-1, starts), axis=1)
        return u[pick], c[pick], np.sqrt(dist2[pick])

    def _newton_closest(self, P, u, c, grid, widths, iterations):
        """Safeguarded Newton iterations for :meth:`closest_point` from starts ``u``;
        the step limit is the sample spacing ``widths`` of the ``grid`` cell at ``u``."""
        dist2 = ((c - P) ** 2).sum(-1)
        active = np.ones(u.size, dtype=bool)
        for _ in range(iterations):
            if not active.any():
                break
            ua, Pa = u[active], P[active]
            ha = widths[np.clip(np.searchsorted(grid, ua, side="right") - 1, 0, grid.size - 1)]
            d = self.derivatives(ua, 2)
            diff = d[0] - Pa
            f = (d[1] * diff).sum(-1)
            df = (d[2] * diff).sum(-1) + (d[1] ** 2).sum(-1)
            newton = np.where(df > 0, -f / np.where(df > 0, df, 1.0), -np.sign(f) * ha)
            step = np.clip(newton, -ha, ha)
            cand = np.empty_like(ua)
            cp = np.empty_like(Pa)
            cd2 = np.empty_like(ua)
            worse = np.ones(ua.size, dtype=bool)
            for _ in range(24):                      # halve the steps that do not descend
                cand[worse] = prepare_params(self._knots, self._degree, ua[worse] + step[worse], self._periodic)
                cp[worse] = self.evaluate(cand[worse])
                cd2[worse] = ((cp[worse] - Pa[worse]) ** 2).sum(-1)
                worse &= cd2 > dist2[active] * (1.0 + 1e-12)    # tolerate rounding near the minimum
                if not worse.any():
                    break
                step[worse] *= 0.5
            ids = np.flatnonzero(active)
            good = ~worse
            u[ids[good]], c[ids[good]], dist2[ids[good]] = cand[good], cp[good], cd2[good]
            moved = np.abs(cand - ua) > 1e-15 * (1.0 + np.abs(ua))
            active[ids[~(good & moved)]] = False
        return u, c, dist2

    # --------------------------------------------------------------- JSON I/O
    def to_dict(self) -> dict:
        """Plain-JSON representation (lists and scalars only)."""
        return {
            "schema": SCHEMA,
            "version": 1,
            "degree": self._degree,
            "periodic": self._periodic,
            "knots": self._knots.tolist(),
            "control_points": self.control_points.tolist(),
            "weights": self.weights.tolist(),
        }

    @classmethod
    def from_dict(cls, data: dict) -> "NurbsCurve":
        if data.get("schema") != SCHEMA or data.get("version") != 1:
            raise ValueError(f"not a {SCHEMA} version 1 document")
        if not isinstance(data["periodic"], bool):
            raise ValueError(f"periodic: expected true or false, got {data['periodic']!r}")
        return cls(data["degree"], data["knots"], data["control_points"], data["weights"], data["periodic"])

    def __repr__(self) -> str:
        kind = "periodic" if self._periodic else "clamped"
        return f"NurbsCurve(degree={self._degree}, n_ctrl={self.n_ctrl}, dim={self.dimension}, {kind})"
