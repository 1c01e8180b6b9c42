"""A drawn 2D stroke as a smooth NURBS curve, and the closest-point match onto it (paper eqs. 15-17).

A stroke arrives as a polyline in pixels. It is resampled at 1 px, fitted by least squares with a
cubic B-spline of one control point per `spacing_px` (clamped with its ends held for an open
stroke, periodic for a closed one; a tiny bending penalty keeps sparse strokes well posed), and
sampled at 0.5 px for the nearest-sample search (`NearestSample`). A point p is matched to the
stroke by Newton on the tangent condition f(s) = (C(s) - p) . C'(s) = 0,
f'(s) = |C'|^2 + (C - p) . C'' (eqs. 15 to 17), started at the nearest sample. The fit uses
sparse normal equations, so a long outline (thousands of pixels) costs milliseconds; the Newton
steps evaluate the curve in its power-basis form (`nurbs.power.PowerPieces`), which every round of a
contour stroke repeats for hundreds of points.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from toonstudio.nurbs import NurbsCurve
from toonstudio.nurbs import knots as kn
from toonstudio.nurbs.basis import basis_matrix
from toonstudio.nurbs.power import PowerPieces

__all__ = ["StrokeCurve", "StrokeWeights", "Match", "NearestSample", "row_crossing"]


class NearestSample:
    """Exact nearest neighbours among a stroke's samples (n, 2), in the samples' own order cut
    into runs of BLOCK: a run lies within its radius of its middle sample, so a point's distance
    to the run is at least its distance to the middle less the radius. A point is measured
    against the run of the lowest such bound and its neighbours (NEAR runs in all), and against
    every sample when another run's bound is not beyond the best distance found. The bounds are
    float32 (a 0.01 px margin in the radii covers their rounding: a bound never exceeds the true
    distance), the distances float64. (Not cKDTree: it costs the contour path scipy.spatial's
    import, about 70 ms of CPU; nor a distance matrix over all samples: 3 million entries for a
    whole outline's 650 matched points.)"""

    BLOCK = 32
    NEAR = 3

    def __init__(self, samples: np.ndarray):
        self.samples = np.asarray(samples, float).reshape(-1, 2)
        n, b = len(self.samples), self.BLOCK
        starts = np.arange(0, n, b)
        middle = np.minimum(starts + b // 2, n - 1)
        self._members = np.minimum(starts[:, None] + np.arange(b), n - 1)       # the last run repeats its end
        self._x, self._y = self.samples[:, 0].copy(), self.samples[:, 1].copy()
        spread = _squared_distances(self._x[self._members], self._y[self._members], self.samples[middle])
        self._radius = (np.sqrt(spread).max(1) + 0.01).astype(np.float32)
        self._middle = self.samples[middle].astype(np.float32)

    def query(self, points) -> tuple[np.ndarray, np.ndarray]:
        """(distance (k,), index (k,)) of the nearest sample to each point (k, 2); of equally near
        samples, the first."""
        p = np.asarray(points, float).reshape(-1, 2)
        k, runs = len(p), len(self._members)
        if k == 0:
            return np.zeros(0), np.zeros(0, np.int64)
        rows = np.arange(k)
        bound = _squared_distances(self._middle[:, 0][None], self._middle[:, 1][None], p.astype(np.float32))
        np.sqrt(bound, out=bound)
        bound -= self._radius                                            # (k, runs)
        if runs > self.NEAR:                   # the lowest bound's run and its neighbours
            first = np.clip(np.argmin(bound, axis=1) - self.NEAR // 2, 0, runs - self.NEAR)
            near = first[:, None] + np.arange(self.NEAR)
        else:
            near = np.broadcast_to(np.arange(runs), (k, runs))
        cand = self._members[near].reshape(k, -1)                        # consecutive runs: sorted
        d2 = _squared_distances(self._x[cand], self._y[cand], p)
        pick = np.argmin(d2, axis=1)
        index, dist = cand[rows, pick], np.sqrt(d2[rows, pick])
        if runs > self.NEAR:
            bound[rows[:, None], near] = np.inf
            unsure = np.flatnonzero(bound.min(axis=1) <= dist)
            for chunk in np.array_split(unsure, unsure.size // 256 + 1) if unsure.size else ():
                d2 = _squared_distances(self._x[None], self._y[None], p[chunk])
                index[chunk] = np.argmin(d2, axis=1)
                dist[chunk] = np.sqrt(d2[np.arange(chunk.size), index[chunk]])
        return dist, index


def _squared_distances(x: np.ndarray, y: np.ndarray, points: np.ndarray) -> np.ndarray:
    """|(x, y) - p|^2 (k, m) for coordinates x, y (k or 1, m) and points p (k, 2), in their
    dtype: per coordinate and in place (numpy 2.4 reduces a length-2 last axis ten times slower,
    and a new array for every step costs as much as the arithmetic)."""
    d2 = x - points[:, :1]
    d2 *= d2
    dy = y - points[:, 1:]
    dy *= dy
    d2 += dy
    return d2


@dataclass(frozen=True)
class Match:
    """Closest stroke points for k query points."""

    s: np.ndarray          # (k,) curve parameters
    foot: np.ndarray       # (k, 2) closest stroke points, px
    distance: np.ndarray   # (k,) px
    tangent: np.ndarray    # (k, 2) unit tangents at the foot points
    at_end: np.ndarray     # (k,) bool: an open stroke's end is the closest point (p lies beyond it)


def _resample(points: np.ndarray, closed: bool, step: float = 1.0) -> np.ndarray:
    ring = np.vstack([points, points[:1]]) if closed else points
    seg = np.linalg.norm(np.diff(ring, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(int(np.ceil(cum[-1] / step)), 1)
    s = np.linspace(0.0, cum[-1], n, endpoint=not closed) if closed else np.linspace(0.0, cum[-1], n + 1)
    return np.column_stack([np.interp(s, cum, ring[:, 0]), np.interp(s, cum, ring[:, 1])])


class StrokeCurve:
    """A fitted stroke: `curve` (2D NURBS in pixels), `closed`, `length` (px), `samples` (m, 2)
    every 0.5 px or less, and `box` = (their min (2,), their max (2,))."""

    def __init__(self, points, closed: bool = False, spacing_px: float = 3.0, smoothing: float = 1e-4):
        P = np.asarray(points, float).reshape(-1, 2)
        if not np.all(np.isfinite(P)):
            raise ValueError("stroke points must be finite")
        keep = np.concatenate([[True], np.linalg.norm(np.diff(P, axis=0), axis=1) > 1e-9])
        P = P[keep]
        if closed and len(P) > 2 and np.linalg.norm(P[0] - P[-1]) <= 1e-9:
            P = P[:-1]
        if len(P) < 2:
            raise ValueError("a stroke needs at least 2 distinct points")
        if closed and len(P) < 3:
            closed = False
        self.closed = closed
        Q = _resample(P, closed)
        seg = np.linalg.norm(np.diff(np.vstack([Q, Q[:1]]) if closed else Q, axis=0), axis=1)
        self.length = float(seg.sum())
        t = np.concatenate([[0.0], np.cumsum(seg)[:-1 if closed else None]]) / self.length
        if closed:
            n = int(np.clip(round(self.length / spacing_px), 8, 5000))
            knots = kn.periodic_uniform(n, 3)
        else:
            t[-1] = 1.0
            n = int(np.clip(round(self.length / spacing_px), 4, 5000))
            knots = kn.clamped_uniform(n, 3)
        B = basis_matrix(knots, 3, t, n, periodic=closed, sparse=True).tocsr()
        D = _second_difference(n, closed)
        lam = smoothing * len(Q) / n          # relative to the data term, per control point
        A = (B.T @ B + lam * (D.T @ D)).tocsc()
        rhs = B.T @ Q
        if closed:
            ctrl = spla.splu(A).solve(rhs)
        else:                                   # the end control points are the stroke's ends
            ends = Q[[0, -1]]
            inner = np.arange(1, n - 1)
            Ai = A[inner][:, inner].tocsc()
            r = rhs[inner] - A[inner][:, [0, n - 1]] @ ends
            ctrl = np.vstack([ends[:1], spla.splu(Ai).solve(r), ends[1:]])
        self.curve = NurbsCurve(3, knots, ctrl, periodic=closed)
        self.pieces = PowerPieces(self.curve)        # the same curve for the matches' Newton steps
        m = max(int(np.ceil(2 * self.length)), 8)
        self._grid = np.linspace(0.0, 1.0, m, endpoint=not closed)
        self.samples = self.curve.evaluate(self._grid)
        self._nearest = NearestSample(self.samples)
        self.box = (self.samples.min(0), self.samples.max(0))      # the samples' bounding box, px
        self._inside = None
        self._rows = None

    def inside(self, points) -> np.ndarray:
        """Which points (k, 2) lie inside a closed stroke (all False for an open one). The stroke's
        polygon is rasterised once at 1/8 px precision, over the points' bounding box."""
        p = np.asarray(points, float).reshape(-1, 2)
        out = np.zeros(len(p), bool)
        if not self.closed or len(p) == 0:
            return out
        if self._inside is None:
            lo = np.floor(self.samples.min(0)) - 2
            hi = np.ceil(self.samples.max(0)) + 2
            size = (hi - lo).astype(int) + 1
            mask = np.zeros((size[1], size[0]), np.uint8)
            poly = np.round((self.samples - lo - 0.5) * 8).astype(np.int32)   # pixel centres
            cv2.fillPoly(mask, [poly], 1, lineType=cv2.LINE_8, shift=3)
            self._inside = (lo, mask)
        lo, mask = self._inside
        c = np.floor(p - lo).astype(int)
        ok = (c[:, 0] >= 0) & (c[:, 1] >= 0) & (c[:, 0] < mask.shape[1]) & (c[:, 1] < mask.shape[0])
        out[ok] = mask[c[ok, 1], c[ok, 0]] > 0
        return out

    def row_crossing_towards(self, points, direction, limit: float):
        """For each point (k, 2) the stroke's nearest crossing of the point's row on the side
        `direction` (k,) (+1: larger columns, -1: smaller), no further than `limit` px: (column
        (k,), parameter (k,)), NaN where there is none. Samples within half a row seed Newton."""
        p = np.asarray(points, float).reshape(-1, 2)
        direction = np.asarray(direction, float)
        col = np.full(len(p), np.nan)
        par = np.full(len(p), np.nan)
        if self._rows is None:                 # samples sorted by half-pixel row, then column
            b = np.round(2.0 * self.samples[:, 1]).astype(np.int64)
            key = b * 1e6 + self.samples[:, 0]
            order = np.argsort(key, kind="stable")
            self._rows = (key[order], order)
        keys, order = self._rows
        seeds = np.full(len(p), -1)
        best = np.full(len(p), np.inf)
        b0 = np.round(2.0 * p[:, 1]).astype(np.int64)
        for db in (-1, 0, 1):                  # the half-pixel rows within 0.75 px
            base = (b0 + db) * 1e6
            fwd = np.searchsorted(keys, base + p[:, 0] - 0.5, side="left")
            bwd = np.searchsorted(keys, base + p[:, 0] + 0.5, side="right") - 1
            idx = np.where(direction > 0, fwd, bwd)
            ok = (idx >= 0) & (idx < len(keys))
            idx = np.clip(idx, 0, len(keys) - 1)
            ok &= (keys[idx] >= base) & (keys[idx] < base + 1e6 - 1)
            cand = order[idx]
            gap = direction * (self.samples[cand, 0] - p[:, 0])
            ok &= (gap >= -0.5) & (gap <= limit + 1.0) & (np.abs(self.samples[cand, 1] - p[:, 1]) <= 0.75)
            better = ok & (gap < best)
            seeds[better], best[better] = cand[better], gap[better]
        use = np.flatnonzero(seeds >= 0)
        if use.size:
            s, c, ok = row_crossing(self.pieces, self._grid[seeds[use]], p[use, 1], self.closed, 3)
            gap = direction[use] * (c - p[use, 0])
            ok &= (gap >= -0.5) & (gap <= limit)
            col[use[ok]], par[use[ok]] = c[ok], s[ok]
        return col, par

    def nearest(self, points) -> tuple[np.ndarray, np.ndarray]:
        """(distance (k,) px, index (k,)) of the nearest stroke sample to each point (k, 2): the
        distance to the stroke within the samples' 0.5 px spacing."""
        return self._nearest.query(points)

    def match(self, points, iterations: int = 4, nearest: np.ndarray | None = None) -> Match:
        """Closest stroke points to `points` (k, 2) by Newton on the tangent (eqs. 15 to 17),
        started at the nearest samples (`nearest` (k,): their indices, when already known)."""
        p = np.asarray(points, float).reshape(-1, 2)
        if len(p) == 0:
            e = np.empty(0)
            return Match(e, np.empty((0, 2)), e, np.empty((0, 2)), np.empty(0, bool))
        i = self._nearest.query(p)[1] if nearest is None else nearest
        s = self._grid[i].copy()
        h = 1.0 / len(self._grid)
        for _ in range(iterations):
            d = self.pieces.derivatives(s, 2)
            diff = d[0] - p
            f = (diff * d[1]).sum(1)
            df = (d[1] ** 2).sum(1) + (diff * d[2]).sum(1)
            step = np.where(df > 0, -f / np.where(df > 0, df, 1.0), 0.0)
            s = s + np.clip(step, -4 * h, 4 * h)
            s = np.mod(s, 1.0) if self.closed else np.clip(s, 0.0, 1.0)
        d = self.pieces.derivatives(s, 1)
        foot = d[0]
        dist = np.linalg.norm(foot - p, axis=1)
        base = np.linalg.norm(self.samples[i] - p, axis=1)
        worse = dist > base                     # Newton strayed: keep the sample
        if worse.any():
            s[worse], foot[worse], dist[worse] = self._grid[i[worse]], self.samples[i[worse]], base[worse]
            d[1][worse] = self.pieces.derivatives(s[worse], 1)[1]
        tang = d[1] / np.maximum(np.linalg.norm(d[1], axis=1, keepdims=True), 1e-300)
        at_end = np.zeros(len(p), bool)
        if not self.closed:
            at_end = (s <= 1e-9) | (s >= 1 - 1e-9)
        return Match(s, foot, dist, tang, at_end)


class StrokeWeights:
    """A weight per drawn point of a stroke (a pen's pressure), as a function of image position.

    The polyline is resampled at 0.5 px with the weights interpolated linearly along its length;
    `at(p)` is the weight of the resampled point nearest p. Weights are clipped to [floor, 1], so
    that a point drawn at no pressure at all (the pen's last event often has none) still counts
    a little.
    """

    def __init__(self, points, weights, closed: bool = False, floor: float = 0.1):
        P = np.asarray(points, float).reshape(-1, 2)
        w = np.clip(np.asarray(weights, float).ravel(), floor, 1.0)
        if len(w) != len(P) or len(P) < 2:
            raise ValueError("one weight per stroke point, and at least 2 points")
        if closed:
            P, w = np.vstack([P, P[:1]]), np.concatenate([w, w[:1]])
        cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))])
        s = np.linspace(0.0, cum[-1], max(int(np.ceil(2 * cum[-1])), 1) + 1)
        self.samples = np.column_stack([np.interp(s, cum, P[:, 0]), np.interp(s, cum, P[:, 1])])
        self.weights = np.interp(s, cum, w)
        self._nearest = NearestSample(self.samples)

    def at(self, points) -> np.ndarray:
        """Weights (k,) at image points (k, 2): those of the nearest resampled stroke points."""
        p = np.asarray(points, float).reshape(-1, 2)
        if len(p) == 0:
            return np.zeros(0)
        return self.weights[self._nearest.query(p)[1]]


def row_crossing(curve: NurbsCurve | PowerPieces, s0, rows, closed: bool, iterations: int = 6):
    """Where the stroke crosses image rows `rows` (k,) near parameters s0 (k,): Newton on
    C_row(s) = row. Returns (s (k,), column (k,), ok (k,) converged within the domain)."""
    s = np.asarray(s0, float).copy()
    rows = np.asarray(rows, float)
    ok = np.ones(s.size, bool)
    for _ in range(iterations):
        d = curve.derivatives(s, 1)
        f = d[0][:, 1] - rows
        df = d[1][:, 1]
        good = np.abs(df) > 1e-9
        s = s - np.where(good, f / np.where(good, df, 1.0), 0.0)
        ok &= good
        if closed:
            s = np.mod(s, 1.0)
        else:
            ok &= (s >= -1e-9) & (s <= 1 + 1e-9)
            s = np.clip(s, 0.0, 1.0)
    p = curve.evaluate(s)
    ok &= np.abs(p[:, 1] - rows) < 1e-3
    return s, p[:, 0], ok


def _second_difference(n: int, closed: bool) -> sp.csr_matrix:
    rows = n if closed else n - 2
    r = np.arange(rows)
    off = -1 if closed else 0
    return sp.csr_matrix((np.concatenate([np.ones(rows), -2 * np.ones(rows), np.ones(rows)]),
                          (np.tile(r, 3), np.concatenate([(r + off) % n, (r + off + 1) % n, (r + off + 2) % n]))),
                         shape=(rows, n))
