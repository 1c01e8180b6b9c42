"""Contour generators of NURBS surfaces: where the surface normal is perpendicular to the view.

For an orthographic view along the unit direction d, the contour generator (rim) of a surface
S(u, v) is the set of surface points where the unit normal n = Su x Sv / |Su x Sv| satisfies
n . d = 0; its projection is the apparent contour: the silhouette and the interior fold lines a
draughtsman draws. Following the paper's §3.3 (the apparent contour is computed section by
section), every section S(., v_j) at fixed v is scanned along u for the knot spans where
g(u) = n . d changes sign, and each root is refined by a safeguarded Newton iteration (bisection
whenever a step leaves the bracket) on h(u) = (Su x Sv) . d, which has the same roots and no
square root:

    h'(u) = (Suu x Sv + Su x Suv) . d.

Derivatives are the rational surface derivatives of the NURBS Book (eq. 4.20 on the homogeneous
derivatives of §3.4 / A3.6), evaluated from the section curves' control points (the net
contracted with the v basis at each section), so each Newton step costs one u basis evaluation
per point (the basis functions' power form on each span, §6.6, by Horner's rule: nurbs.power).
Convergence is tested on the unit normal: |n . d| <= 1e-9 (TOL = 1e-13 in practice).

`contour_curves` chains the generator into polylines with marching squares on the grid
(u samples x sections) of the sign of g: a cell between two sections connects the roots on its
section edges, or a root to a crossing of a constant-u edge (refined by Newton along v), so
that folds (where the generator runs along a section) turn around properly.

The model's parts are closed surfaces (periodic u, a pole at each v end; `outward_sign` tells
whether Su x Sv points out). At a pole end, the chains that stop on the last section are joined
across the cap, through the pole when the pole's normal is itself perpendicular to d.

Surfaces from a visual hull have flat facets exactly parallel to the input view directions; at
those angles g is ~0 with noise over whole facets, so its sign flips many times. `flat_tol` > 0
ignores such nearly edge-on stretches: `contour_points` then keeps one exact root per sign change
between |g| > flat_tol samples, and `contour_curves` chains the level set n . d = -flat_tol (the
boundary of the clearly front-facing region), which in projection lies within about
R flat_tol^2 / 2 of the outline for a radius of curvature R.

`ContourGrid.extreme_points` is the search the apparent-contour strokes (refinement/contour_deform.py)
use: several view directions at once, and on every section only the two roots next to the
section's extreme samples across the view (a section projects onto its image row as the interval
between them, so no other root can be on the outline); it works on each section's own nets,
centred on that section, so that a section's roots depend on its own control columns only.
`ContourGrid.moved` re-samples the same grid on a surface whose control points moved, as a
deformation makes them: only the sections whose v basis spans a moved column, the others kept bit
for bit (`moved_sections` says which), so the solver keeps their roots too.

Pure numpy: no GL, no Qt. Shapes: (k,) for k points, (k, 3) for 3-D points.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from toonstudio.nurbs.arrays import cross, nonzero2, norms
from toonstudio.nurbs.power import local_basis

__all__ = ["ContourPoints", "ContourCurve", "ContourGrid", "contour_points", "contour_curves", "default_sections",
           "extreme_points_many",
           "sample_params_u", "outward_sign", "ACCEPT"]

#: Newton stops when |n . d| (or |n . d + flat_tol|) is below this.
TOL = 1e-13
#: The contract: converged points satisfy |n . d| <= ACCEPT.
ACCEPT = 1e-9
_MAX_ITER = 30
#: how many view directions' `ContourGrid.curves` a grid remembers
CURVES_KEPT = 4


@dataclass(frozen=True)
class ContourPoints:
    """Roots of g = n . d on sections at fixed v.

    u, v (k,): surface parameters; xyz (k, 3): surface points; normal (k, 3): unit normals
    Su x Sv / |Su x Sv| (outward when `outward_sign(surface)` is +1); residual (k,): |n . d| at
    the root (<= ACCEPT = 1e-9 when converged); section (k,) int: index into vs (Nv,), the
    section parameters used.
    """

    u: np.ndarray
    v: np.ndarray
    xyz: np.ndarray
    normal: np.ndarray
    residual: np.ndarray
    section: np.ndarray
    vs: np.ndarray

    def __len__(self) -> int:
        return int(self.u.shape[0])


@dataclass(frozen=True)
class ContourCurve:
    """One chained piece of the contour generator: a polyline on the surface.

    u, v (m,): parameters; xyz (m, 3): points; normal (m, 3): unit normals (Su x Sv direction);
    residual (m,): |n . d + flat_tol| (<= 1e-9 but at an inserted pole point); closed: the last
    point connects back to the first.
    """

    u: np.ndarray
    v: np.ndarray
    xyz: np.ndarray
    normal: np.ndarray
    residual: np.ndarray
    closed: bool = False

    def __len__(self) -> int:
        return int(self.u.shape[0])


def _unit(d) -> np.ndarray:
    d = np.asarray(d, dtype=float).reshape(3)
    n = float(np.linalg.norm(d))
    if not np.isfinite(n) or n == 0:
        raise ValueError(f"view_dir must be a non-zero finite 3-vector, got {d}")
    return d / n


def default_sections(surface, per_row: int = 2, count: int | None = None) -> np.ndarray:
    """Section parameters (Nv,): `per_row` per control row (or `count`) evenly over the v-domain.

    For an open v the ends are pulled in by 2e-3 of the domain: at a pole row Su = 0 and the
    normal is only a limit, so the first and last sections sit just inside the surface.
    """
    v0, v1 = surface.domain_v
    n = max(int(count) if count is not None else int(per_row) * int(surface.shape[1]), 4)
    if surface.periodic_v:
        return v0 + (v1 - v0) * np.arange(n) / n
    vs = np.linspace(v0, v1, n)
    eps = 2e-3 * (v1 - v0)
    vs[0], vs[-1] = v0 + eps, v1 - eps
    return vs


def sample_params_u(surface, per_span: int = 4) -> np.ndarray:
    """u samples (Nu,): `per_span` equally spaced samples in every non-empty knot span of the domain.

    For a periodic u they cover [u0, u1) once (the grid wraps); otherwise u1 is included. The
    sign of n . d is compared between consecutive samples, so several samples per span find both
    roots of a span that the contour crosses twice.
    """
    k = np.asarray(surface.knots_u, float)
    u0, u1 = surface.domain_u
    brk = np.unique(k[(k >= u0) & (k <= u1)])
    t = np.arange(max(int(per_span), 1)) / max(int(per_span), 1)
    us = (brk[:-1, None] + np.diff(brk)[:, None] * t[None, :]).ravel()
    return us if surface.periodic_u else np.append(us, u1)


class _Evaluator:
    """Surface derivatives along sections (fixed v = vs[j]) or along constant-u lines (u = us[i]).

    Homogeneous section nets Q0[j] = sum_k N_k(v_j) Pw[:, k] and Q1[j] (with N_k') turn each
    evaluation into one basis evaluation in the free direction (A2.3) and small contractions;
    rational derivatives follow NURBS Book eq. 4.20.
    """

    def __init__(self, surface, us, vs):
        self.s = surface
        pts, w = surface.control_points, surface.weights
        # centred coordinates: derivatives are sums of large basis derivatives times points, so
        # small sections far from the origin (near a pole) lose digits without this
        self.origin = np.array([pts[..., c].mean() for c in range(3)])   # per column: see nurbs.arrays
        self.pw = np.concatenate([(pts - self.origin) * w[..., None], w[..., None]], -1)   # (nu, nv, 4)
        self.us, self.vs = us, vs
        self._q = self._r = self._bu = None

    def offset(self, j):
        """What to add to a centred point of line(s) j: the origin the net was centred on."""
        return self.origin

    def _basis(self, direction, t, order):
        s = self.s
        # in power form (the Newton steps ask for hundreds of points at a time, on shared knots)
        return local_basis((s.knots_u, s.knots_v)[direction], (s.degree_u, s.degree_v)[direction],
                           s.shape[direction], (s.periodic_u, s.periodic_v)[direction], t, order)

    def _nets(self, direction):
        """(2, N, n_other, 4): the net contracted with the basis (and its derivative) of the
        fixed direction at every section (direction 1: vs) or u sample (direction 0: us)."""
        params = self.vs if direction == 1 else self.us
        b = self.s.basis(direction, params, 1, sparse=True)                  # 2 x banded (N, n)
        nu, nv, _ = self.pw.shape
        if direction == 1:
            net = self.pw.transpose(1, 0, 2).reshape(nv, nu * 4)
            return np.stack([(m @ net).reshape(-1, nu, 4) for m in b])
        net = self.pw.reshape(nu, nv * 4)
        return np.stack([(m @ net).reshape(-1, nv, 4) for m in b])

    def along_u(self, j, t):
        """Derivatives at (t (m,), vs[j] (m,)): dict S, Su, Sv, Suu, Suv (m, 3)."""
        if self._q is None:
            self._q = self._nets(1)
        n, cols = self._basis(0, t, 2)
        q0, q1 = self._q[0][j[:, None], cols], self._q[1][j[:, None], cols]       # (m, p+1, 4)
        a = np.einsum("mi,mic->mc", n[0], q0)
        au = np.einsum("mi,mic->mc", n[1], q0)
        auu = np.einsum("mi,mic->mc", n[2], q0)
        av = np.einsum("mi,mic->mc", n[0], q1)
        auv = np.einsum("mi,mic->mc", n[1], q1)
        return _rational(a, au, av, auu, auv, None)

    def at_samples_u(self, j, i):
        """Derivatives at (us[i] (m,), vs[j] (m,)), grid samples: dict S, Su, Sv, Suv (m, 3). The
        u basis at the samples is found once."""
        if self._q is None:
            self._q = self._nets(1)
        if self._bu is None:
            self._bu = self._basis(0, self.us, 1)
        (n, cols), q = self._bu, self._q
        c = cols[i]
        q0, q1 = q[0][j[:, None], c], q[1][j[:, None], c]                       # (m, p+1, 4)
        n0, n1 = n[0][i], n[1][i]
        return _rational(np.einsum("mi,mic->mc", n0, q0), np.einsum("mi,mic->mc", n1, q0),
                         np.einsum("mi,mic->mc", n0, q1), None, np.einsum("mi,mic->mc", n1, q1), None)

    def along_v(self, i, t):
        """Derivatives at (us[i] (m,), t (m,)): dict S, Su, Sv, Svv, Suv (m, 3)."""
        if self._r is None:
            self._r = self._nets(0)
        n, cols = self._basis(1, t, 2)
        r0, r1 = self._r[0][i[:, None], cols], self._r[1][i[:, None], cols]
        a = np.einsum("mj,mjc->mc", n[0], r0)
        av = np.einsum("mj,mjc->mc", n[1], r0)
        avv = np.einsum("mj,mjc->mc", n[2], r0)
        au = np.einsum("mj,mjc->mc", n[0], r1)
        auv = np.einsum("mj,mjc->mc", n[1], r1)
        return _rational(a, au, av, None, auv, avv)


class _SectionNets:
    """Every section's own homogeneous nets Q0[j] = sum_r N_r(v_j) Pw_r and Q1[j] (with N_r'),
    over the p+1 control columns r its v basis spans, centred on the box centre of those
    columns' points (a section near a pole is small and far from the part's middle: centred on
    itself it keeps its digits). A section's nets then depend on its own columns only, so a grid
    whose control points moved elsewhere keeps them bit for bit (`ContourGrid.moved`); they are
    made when first asked for. q (2, Nv, nu, 4), origin (Nv, 3), made (Nv,) bool."""

    def __init__(self, surface, vs, columns, basis):
        self.s, self.columns, self.basis = surface, columns, basis       # (Nv, p+1), (2, Nv, p+1)
        nu = surface.shape[0]
        self.q = np.zeros((2, vs.size, nu, 4))
        self.origin = np.zeros((vs.size, 3))
        self.made = np.zeros(vs.size, bool)

    def carried(self, surface, keep) -> "_SectionNets":
        """The same sections on `surface` (control points moved under the others: `keep` (Nv,)
        marks the sections whose columns did not move)."""
        new = _SectionNets.__new__(_SectionNets)
        new.s, new.columns, new.basis = surface, self.columns, self.basis
        new.q, new.origin = self.q.copy(), self.origin.copy()
        new.made = self.made & keep
        return new

    def ensure(self, sections: np.ndarray) -> None:
        todo = sections[~self.made[sections]]
        if todo.size == 0:
            return
        pts, w = self.s.control_points, self.s.weights
        (nu, nv, _), k = pts.shape, todo.size
        cols = self.columns[todo]                                       # (k, p+1)
        # the box of the section's columns, per coordinate: exact (min and max have no order)
        o = np.column_stack([0.5 * (pts[..., c].min(0)[cols].min(1) + pts[..., c].max(0)[cols].max(1))
                             for c in range(3)])                        # (k, 3)
        # flat rows (a column's nu points after another), so that every product runs along them
        P = np.ascontiguousarray(pts.transpose(1, 0, 2)).reshape(nv, nu * 3)
        O = np.tile(o, nu)                                              # (k, nu * 3)
        W = np.ascontiguousarray(w.T) if self.s.rational else None
        q3 = np.zeros((2, k, nu * 3))
        qw = np.zeros((2, k, nu if W is not None else 1))             # unit weights: one a section
        for r in range(cols.shape[1]):                                  # a fixed order of terms
            term = P[cols[:, r]] - O                                    # (k, nu * 3)
            wr = W[cols[:, r]] if W is not None else 1.0
            if W is not None:
                term *= np.repeat(wr, 3, axis=1)
            for d in range(2):
                b = self.basis[d][todo, r][:, None]
                q3[d] += b * term
                qw[d] += b * wr
        for d in range(2):
            self.q[d][todo, :, :3] = q3[d].reshape(k, nu, 3)
            self.q[d][todo, :, 3] = qw[d]
        self.origin[todo] = o
        self.made[todo] = True


class _SectionEvaluator(_Evaluator):
    """An _Evaluator along the sections `rows` (indices into the grid's vs; line j is rows[j])
    on their own nets (_SectionNets): derivatives and points are centred per section (`offset`)."""

    def __init__(self, surface, us, vs, nets: _SectionNets, rows: np.ndarray):
        self.s, self.us, self.vs, self.rows = surface, us, vs, rows
        nets.ensure(rows)
        self.nets, self._q = nets, nets.q
        self.origin = None
        self._r = self._bu = None

    def offset(self, j):
        return self.nets.origin[self.rows[j]]

    def along_u(self, j, t):
        return super().along_u(self.rows[j], t)

    def at_samples_u(self, j, i):
        return super().at_samples_u(self.rows[j], i)

    def along_v(self, i, t):
        raise NotImplementedError("a section evaluator has the sections' nets only")


class _StackedEvaluator(_Evaluator):
    """Section evaluators of grids with the same u basis, one after the other: line j is the
    j-th of all their sections (their nets copied into one array)."""

    def __init__(self, evs):
        first = evs[0]
        self.s, self.us = first.s, first.us
        self.vs = np.concatenate([e.vs for e in evs])
        self._q = np.concatenate([e.nets.q[:, e.rows] for e in evs], axis=1)
        self.origins = np.concatenate([e.nets.origin[e.rows] for e in evs])
        self.origin = None
        self._r = self._bu = None

    def offset(self, j):
        return self.origins[j]

    def along_v(self, i, t):
        raise NotImplementedError("a section evaluator has the sections' nets only")


def _rational(a, au, av, auu, auv, avv) -> dict:
    """Cartesian derivatives from homogeneous ones (NURBS Book eq. 4.20), each (m, 3)."""
    w = a[:, 3:]
    s = a[:, :3] / w
    su = (au[:, :3] - au[:, 3:] * s) / w
    sv = (av[:, :3] - av[:, 3:] * s) / w
    out = {"S": s, "Su": su, "Sv": sv,
           "Suv": (auv[:, :3] - au[:, 3:] * sv - av[:, 3:] * su - auv[:, 3:] * s) / w}
    if auu is not None:
        out["Suu"] = (auu[:, :3] - 2 * au[:, 3:] * su - auu[:, 3:] * s) / w
    if avv is not None:
        out["Svv"] = (avv[:, :3] - 2 * av[:, 3:] * sv - avv[:, 3:] * s) / w
    return out


def _newton(ev: _Evaluator, along: int, line, lo, hi, d, level: float = 0.0, tol: float = TOL, ends=None):
    """Safeguarded Newton for n . d = -level on brackets [lo, hi] (k,) of line indices `line` (k,).

    along = 0: t is u on section vs[line]; along = 1: t is v on the u-line us[line]. d: the unit
    view direction (3,), or one per bracket (k, 3). The root function is
    F = (Su x Sv) . (d + level n) = |Su x Sv| (n . d + level). The brackets must have opposite
    signs of F at their ends. Iterates until |n . d + level| <= tol. ends: the values (g(lo),
    g(hi)) of g = n . d + level, (k,) each, when known (from grid samples, of strictly opposite
    signs): the two evaluations at the bracket ends are then skipped. Returns t (k,), normals
    (k, 3), points (k, 3) and residuals |n . d + level| (k,).
    """
    lo, hi = np.array(lo, float), np.array(hi, float)
    k = lo.size
    d = np.broadcast_to(np.asarray(d, float), (k, 3))
    t = np.empty(k)
    res, nrm, pts = np.full(k, np.inf), np.zeros((k, 3)), np.zeros((k, 3))
    evaluate = ev.along_u if along == 0 else ev.along_v
    key = "Suu" if along == 0 else "Svv"

    def f_and_df(idx, tt):
        der = evaluate(line[idx], tt)
        su, sv = der["Su"], der["Sv"]
        c = cross(su, sv)
        cl = np.linalg.norm(c, axis=1)
        n = c / np.where(cl > 0, cl, 1.0)[:, None]
        dc = cross(der[key], sv) + cross(su, der["Suv"]) if along == 0 else \
            cross(der["Suv"], sv) + cross(su, der[key])
        di = d[idx]
        f = np.einsum("ij,ij->i", c, di) + level * cl
        df = np.einsum("ij,ij->i", dc, di) + level * np.einsum("ij,ij->i", n, dc)
        return f, df, n, cl, der["S"] + ev.offset(line[idx])

    if k == 0:
        return t, nrm, pts, res
    if ends is None:
        everything = np.arange(k)
        flo, _, nlo, clo, slo = f_and_df(everything, lo)
        fhi, _, nhi, chi, shi = f_and_df(everything, hi)
    else:
        flo, fhi = np.array(ends[0], float), np.array(ends[1], float)
    with np.errstate(invalid="ignore", divide="ignore"):       # regula falsi start
        t[:] = np.where(fhi != flo, lo - flo * (hi - lo) / (fhi - flo), 0.5 * (lo + hi))
    bad = ~np.isfinite(t) | ((t - lo) * (t - hi) > 0)
    t[bad] = 0.5 * (lo[bad] + hi[bad])
    width = np.abs(hi - lo)
    # a root at a bracket end can leave both ends with one sign after rounding: take that end
    at_end = (np.sign(flo) == np.sign(fhi)) | (flo == 0) | (fhi == 0)
    if ends is not None and at_end.any():
        raise ValueError("_newton: the given end values must have strictly opposite signs")
    if at_end.any():
        with np.errstate(invalid="ignore", divide="ignore"):
            use_lo = np.abs(flo) / clo <= np.abs(fhi) / chi
        for arr, a, b in ((t, lo, hi), (nrm, nlo, nhi), (pts, slo, shi)):
            pick = np.where(use_lo[:, None], a, b) if arr.ndim == 2 else np.where(use_lo, a, b)
            arr[at_end] = pick[at_end]
        res[at_end] = np.where(use_lo, np.abs(flo) / clo, np.abs(fhi) / chi)[at_end]
    active = np.flatnonzero(~at_end)
    for _ in range(_MAX_ITER):
        if active.size == 0:
            break
        ta = t[active]
        f, df, n, cl, s = f_and_df(active, ta)
        r = np.abs(f) / np.where(cl > 0, cl, np.inf)
        res[active], nrm[active], pts[active] = r, n, s
        same = np.sign(f) == np.sign(flo[active])
        lo[active] = np.where(same, ta, lo[active])
        flo[active] = np.where(same, f, flo[active])
        hi[active] = np.where(same, hi[active], ta)
        a, b = lo[active], hi[active]
        with np.errstate(divide="ignore", invalid="ignore"):
            step = ta - f / df
        inside = np.isfinite(step) & ((step - a) * (step - b) < 0)
        done = (r <= tol) | (np.abs(b - a) <= 1e-14 * width[active]) | (f == 0)
        t[active] = np.where(done, ta, np.where(inside, step, 0.5 * (a + b)))
        active = active[~done]
    return t, nrm, pts, res


def _wrap_u(surface, t):
    if not surface.periodic_u:
        return t
    u0, u1 = surface.domain_u
    w = u0 + np.mod(t - u0, u1 - u0)
    return np.where(w >= u1, u0, w)


def _next_u(surface, us):
    """Index of the next u sample (wrapping when periodic) and its parameter, unwrapped."""
    if surface.periodic_u:
        nxt = np.roll(np.arange(us.size), -1)
        hi = np.roll(us, -1)
        hi[-1] += surface.domain_u[1] - surface.domain_u[0]
    else:
        nxt = np.minimum(np.arange(us.size) + 1, us.size - 1)
        hi = us[nxt]
    return nxt, hi


class ContourGrid:
    """A surface sampled once for repeated contour searches (one per view direction).

    us (Nu,) increasing (default `sample_params_u(surface, per_span)`; for a periodic u within
    one period), vs (Nv,) increasing (default `default_sections`),
    S (Nu, Nv, 3) points and N (Nu, Nv, 3) unit normals on the grid (zero where Su x Sv
    vanishes), both found when first needed. The grid is a snapshot: after changing the surface's
    control points, take `moved(new_surface)`. A view then costs g = N . d and array work only
    (plus Newton when refining). `outward` may be given when known (see `outward_sign`).
    """

    def __init__(self, surface, vs=None, per_span: int = 4, us=None, outward: float | None = None):
        self.surface = surface
        self.us = sample_params_u(surface, per_span) if us is None else np.asarray(us, float).ravel()
        self.vs = default_sections(surface) if vs is None else np.asarray(vs, float).ravel()
        self._S = None
        self._outward = outward
        self._N = None
        self._poles = None
        self._ev = None
        self._section_evs: dict = {}             # evaluators on subsets of the sections
        self._section_nets: _SectionNets | None = None
        self._curves: dict = {}                  # the last CURVES_KEPT `curves` results
        self._nxt, self._hi_u = _next_u(surface, self.us)
        #: after `moved`: (Nv,) bool, the sections whose samples (and nets) may differ from the
        #: grid this one was moved from; None for a new grid
        self.moved_sections: np.ndarray | None = None

    def moved(self, surface) -> "ContourGrid":
        """This grid's samples (us, vs) on `surface`, the same surface with moved control points
        (same knots, degrees and net shape: the kernel's cached bases are reused). The outward
        sign is kept: moving control points does not turn a closed part inside out."""
        old = self.surface
        same = (surface.shape == old.shape and surface.degree_u == old.degree_u
                and surface.degree_v == old.degree_v and surface.periodic_u == old.periodic_u
                and surface.periodic_v == old.periodic_v and np.array_equal(surface.knots_u, old.knots_u)
                and np.array_equal(surface.knots_v, old.knots_v))
        if not same:
            raise ValueError("ContourGrid.moved: the surface's knots, degrees or net shape differ")
        new = ContourGrid(surface, self.vs, us=self.us, outward=self._outward)
        # Only the sections whose v basis spans a control column that moved change: the others
        # keep their samples and nets, which are what a new grid would compute, bit for bit
        # (a column of evaluate_grid, and a section's own nets, depend on those columns only).
        nu, nv = surface.shape
        # which control columns moved: reduced along the rows of 2-D views (numpy 2.4 reduces
        # over several axes, or along a short last one, 15 times slower)
        moved = (surface.control_points != old.control_points).reshape(nu, nv * 3).any(0).reshape(nv, 3).any(1)
        if surface.rational or old.rational:
            moved |= (surface.weights != old.weights).any(0)
        changed = moved[self._columns()].any(axis=1)
        new.moved_sections = changed
        new._section_columns = self._section_columns
        if self._S is not None and not changed.all():
            S = self._S.copy()
            if changed.any():
                S[:, changed] = surface.evaluate_grid_columns(self.us, self.vs, np.flatnonzero(changed))
            new._S = S
        if self._section_nets is not None and not changed.all():
            new._section_nets = self._section_nets.carried(surface, ~changed)
        return new

    _section_columns = None

    def _columns(self) -> np.ndarray:
        """(Nv, p+1): the control columns each section's v basis spans."""
        if self._section_columns is None:
            self._section_columns = self._v_basis()[1]
        return self._section_columns

    def _v_basis(self):
        ev = _Evaluator.__new__(_Evaluator)
        ev.s = self.surface
        return ev._basis(1, self.vs, 1)

    def _section_evaluator(self, rows: np.ndarray) -> _SectionEvaluator:
        if self._section_nets is None:
            basis, cols = self._v_basis()
            self._section_columns = cols
            self._section_nets = _SectionNets(self.surface, self.vs, cols, basis)
        return _SectionEvaluator(self.surface, self.us, self.vs, self._section_nets, rows)

    @property
    def outward(self) -> float:
        """+1 if Su x Sv points out of the (closed) surface, else -1 (on its own uniform grid: the
        volume integral needs even weights, which adaptive samples do not have)."""
        if self._outward is None:
            self._outward = outward_sign(self.surface)
        return self._outward

    @property
    def S(self) -> np.ndarray:
        """Points on the grid (Nu, Nv, 3)."""
        if self._S is None:
            self._S = self.surface.evaluate_grid(self.us, self.vs)
        return self._S

    @property
    def N(self) -> np.ndarray:
        """Unit normals Su x Sv / |Su x Sv| on the grid (Nu, Nv, 3), zero where degenerate. The
        derivatives come with the points: S is kept from them when not found yet (the same
        products on the same bases as evaluate_grid's, bit for bit)."""
        if self._N is None:
            der = self.surface.derivatives_grid(self.us, self.vs, 1)
            if self._S is None:
                self._S = der["S"]
            c = cross(der["Su"], der["Sv"])
            c /= np.maximum(norms(c), np.finfo(float).tiny)[..., None]   # c is 0 where its norm is
            self._N = c
        return self._N

    @property
    def poles(self) -> list:
        """Pole ends: (section index, v at the pole, pole point (3,), pole normal (3,))."""
        if self._poles is None:
            self._poles = []
            pts = self.surface.control_points
            for end in self.surface.pole_rows():
                j = 0 if end == 0 else self.vs.size - 1
                m = self.N[:, j].mean(0)
                self._poles.append((j, self.surface.domain_v[0 if end == 0 else 1], pts[0, end],
                                    m / (np.linalg.norm(m) or 1.0)))
        return self._poles

    @property
    def evaluator(self) -> "_Evaluator":
        if self._ev is None:
            self._ev = _Evaluator(self.surface, self.us, self.vs)
        return self._ev

    def extreme_points(self, view_dirs, flat_tol: float = 0.0, sections=None,
                       tol: float = TOL) -> list[ContourPoints]:
        """The roots of g = n . d that can lie on the outline, for several view directions.

        view_dirs (V, 3). On every section (or only those with indices `sections`), the section's
        samples are projected across each view; the section projects onto its image row as the
        interval between the extreme samples, so only the root next to each extreme can be on
        the outline (the others project inside; a hull facet seen edge-on gives dozens). For each
        extreme, the sign change of g (ignoring |g| <= flat_tol) nearest to it within two samples
        is refined by safeguarded Newton until |n . d| <= tol; without one (an edge-on stretch)
        the extreme sample itself is returned, its residual |g| telling it apart. Returns one
        ContourPoints per view, at most 2 per section, sorted by section then u.
        `extreme_points_many` does several grids in one Newton solve, with the same results.
        """
        return extreme_points_many([self], [view_dirs], [sections], flat_tol, tol)[0]

    def _extremes(self, view_dirs, sections) -> dict:
        """extreme_points' first step on this grid: each section's extreme samples across each
        view (mins, then maxes), their 5 samples' indices and unwrapped u, the evaluator."""
        ds = np.atleast_2d(np.asarray(view_dirs, float))
        ds = ds / np.linalg.norm(ds, axis=1, keepdims=True)
        surface, us = self.surface, self.us
        cols = np.arange(self.vs.size) if sections is None else np.asarray(sections, np.int64)
        # a run of sections (what a solve moves) as a view of the grid: gathered, the copy costs
        # twice what the product below does
        run = cols.size > 0 and bool(np.all(np.diff(cols) == 1))
        S = self.S[:, cols[0]:cols[-1] + 1] if run else self.S[:, cols]
        nu, ns, nview = us.size, cols.size, len(ds)
        across = np.column_stack([ds[:, 1], -ds[:, 0], np.zeros(nview)])
        x = np.moveaxis(S @ across.T, -1, 0)                       # (V, Nu, Ns) across each view
        period = surface.domain_u[1] - surface.domain_u[0]
        kv, jv = (a.ravel() for a in np.meshgrid(np.arange(nview), np.arange(ns), indexing="ij"))
        i0 = np.stack([np.argmin(x, axis=1).ravel(), np.argmax(x, axis=1).ravel()])   # (2, V Ns)
        ii = i0[..., None] + np.arange(-2, 3)                      # the extreme's 5 samples
        if surface.periodic_u:
            uw = us[ii % nu] + period * np.floor_divide(ii, nu)
            ii = ii % nu
        else:
            ii = np.clip(ii, 0, nu - 1)
            uw = us[ii]
        # the normals there only (not the whole grid's): on the sections' own nets
        key = cols.tobytes()
        ev = self._section_evs.get(key)
        if ev is None:
            ev = self._section_evs[key] = self._section_evaluator(cols)
        return {"ds": ds, "cols": cols, "S": S, "kk": kv, "jj": jv, "i0": i0, "ii": ii, "uw": uw, "ev": ev}

    def g(self, view_dir) -> np.ndarray:
        """n . d on the grid, (Nu, Nv)."""
        return self.N @ _unit(view_dir)

    def points(self, view_dir, flat_tol: float = 0.0) -> ContourPoints:
        """See `contour_points`."""
        surface, us, vs = self.surface, self.us, self.vs
        d = _unit(view_dir)
        g = self.N @ d
        period = surface.domain_u[1] - surface.domain_u[0]
        lo_l, hi_l, sec_l = [], [], []
        sgn = np.where(g > flat_tol, 1, np.where(g < -flat_tol, -1, 0))
        sgn[np.all(self.N == 0, axis=-1)] = 0
        for j in range(g.shape[1]):
            idx = np.flatnonzero(sgn[:, j])
            if idx.size < 2:
                continue
            sj = sgn[idx, j]
            if surface.periodic_u:
                nxt = np.roll(np.arange(idx.size), -1)
                ch = np.flatnonzero(sj != sj[nxt])
                a, b = us[idx[ch]], us[idx[nxt[ch]]]
                b = np.where(b <= a, b + period, b)
            else:
                ch = np.flatnonzero(sj[:-1] != sj[1:])
                a, b = us[idx[ch]], us[idx[ch + 1]]
            lo_l.append(a), hi_l.append(b), sec_l.append(np.full(a.size, j))
        if not lo_l:
            e = np.empty(0)
            return ContourPoints(e, e, np.empty((0, 3)), np.empty((0, 3)), e, np.empty(0, np.int64), vs)
        lo, hi, sec = np.concatenate(lo_l), np.concatenate(hi_l), np.concatenate(sec_l)
        t, nrm, pts, res = _newton(self.evaluator, 0, sec, lo, hi, d)
        return ContourPoints(_wrap_u(surface, t), vs[sec].copy(), pts, nrm, res, sec.astype(np.int64), vs)

    def curves(self, view_dir, flat_tol: float = 0.0, refine: bool = True) -> list[ContourCurve]:
        """See `contour_curves`. The last CURVES_KEPT results are remembered (a renderer asks
        again for the parts that did not move when another part changes): a new list of the
        same read-only ContourCurves."""
        d = _unit(view_dir)
        key = (d.tobytes(), float(flat_tol), bool(refine))
        hit = self._curves.pop(key, None)
        if hit is None:
            hit = self._curves_of(d, float(flat_tol), refine)
            for c in hit:
                for a in (c.u, c.v, c.xyz, c.normal, c.residual):
                    a.setflags(write=False)
        self._curves[key] = hit
        while len(self._curves) > CURVES_KEPT:
            self._curves.pop(next(iter(self._curves)))
        return list(hit)

    def _curves_of(self, d, flat_tol: float, refine: bool) -> list[ContourCurve]:
        surface, us, vs = self.surface, self.us, self.vs
        f = self.N @ d + flat_tol
        nu, nv = f.shape
        pos = f >= 0
        nxt, hi_u = self._nxt, self._hi_u
        hcross = pos != pos[nxt]
        if not surface.periodic_u:
            hcross[-1] = False
        hj, hi = nonzero2(hcross.T)                    # section crossings sorted by section, u
        vi, vj = nonzero2(pos[:, :-1] != pos[:, 1:])   # constant-u crossings
        nh = hi.size
        if nh + vi.size == 0:
            return []
        fa, fb = f[hi, hj], f[nxt[hi], hj]
        wu = fa / (fa - fb)                              # linear interpolation along each edge
        fa2, fb2 = f[vi, vj], f[vi, vj + 1]
        wv = fa2 / (fa2 - fb2)
        if refine:
            ev = self.evaluator
            tu, nu_n, nu_p, nu_r = _newton(ev, 0, hj, us[hi], hi_u[hi], d, flat_tol)
            tv, nv_n, nv_p, nv_r = _newton(ev, 1, vi, vs[vj], vs[vj + 1], d, flat_tol)
            node_u = np.concatenate([_wrap_u(surface, tu), us[vi]])
            node_v = np.concatenate([vs[hj], tv])
            node_x = np.concatenate([nu_p, nv_p])
            node_n = np.concatenate([nu_n, nv_n])
            node_r = np.concatenate([nu_r, nv_r])
        else:
            node_u = np.concatenate([_wrap_u(surface, us[hi] + (hi_u[hi] - us[hi]) * wu), us[vi]])
            node_v = np.concatenate([vs[hj], vs[vj] + (vs[vj + 1] - vs[vj]) * wv])
            # both ends of every crossed edge, as flat indices into the (Nu Nv, 3) grids (np.take
            # gathers rows four times faster than indexing with (i, j) pairs)
            a = np.concatenate([hi * nv + hj, vi * nv + vj])
            b = np.concatenate([nxt[hi] * nv + hj, vi * nv + vj + 1])
            w = np.concatenate([wu, wv])[:, None]
            S, N = self.S.reshape(-1, 3), self.N.reshape(-1, 3)
            x = np.take(S, a, axis=0) + w * (np.take(S, b, axis=0) - np.take(S, a, axis=0))
            n = np.take(N, a, axis=0) + w * (np.take(N, b, axis=0) - np.take(N, a, axis=0))
            n /= np.maximum(np.linalg.norm(n, axis=1), 1e-300)[:, None]
            node_x, node_n = x, n
            node_r = np.abs(node_n @ d + flat_tol)
        hid = np.full((nu, nv), -1, np.int32)
        hid[hi, hj] = np.arange(nh)
        vid = np.full((nu, max(nv - 1, 0)), -1, np.int32)
        vid[vi, vj] = nh + np.arange(vi.size)
        # cells (i, j): corners a (i,j), b (i+1,j), c (i+1,j+1), e (i,j+1); edges bottom right top
        # left. Only the cells next to a crossing matter.
        cell = np.zeros((nu, max(nv - 1, 0)), bool)
        low = hj < nv - 1
        cell[hi[low], hj[low]] = True
        cell[hi[hj > 0], hj[hj > 0] - 1] = True
        cell[vi, vj] = True
        prev = np.roll(np.arange(nu), 1)
        ok = vi > 0 if not surface.periodic_u else np.ones(vi.size, bool)
        cell[prev[vi[ok]], vj[ok]] = True
        if not surface.periodic_u:
            cell[-1] = False
        I, J = nonzero2(cell)
        I1 = nxt[I]
        edges = np.stack([hid[I, J], vid[I1, J], hid[I, J + 1], vid[I, J]], -1).astype(np.int64)
        count = (edges >= 0).sum(1)
        segs = [-np.sort(-edges[count == 2], axis=1)[:, :2]]
        four = np.flatnonzero(count == 4)
        if four.size:
            fi, fj = I[four], J[four]
            corner = np.stack([f[fi, fj], f[nxt[fi], fj], f[nxt[fi], fj + 1], f[fi, fj + 1]], -1)
            like_a = ((corner.mean(1) >= 0) == (corner[:, 0] >= 0))[:, None]
            e = edges[four]
            # a and c joined through the centre: cut off b (bottom + right) and e (top + left)
            segs += [np.where(like_a, e[:, [0, 1]], e[:, [0, 3]]), np.where(like_a, e[:, [2, 3]], e[:, [2, 1]])]
        segs = np.concatenate(segs)
        extra = []
        for j, vpole, pole_xyz, pole_n in self.poles:
            ends = np.flatnonzero(hj == j)                # already sorted by u
            if ends.size < 2:
                continue
            g_pole = float(pole_n @ d) + flat_tol
            if abs(g_pole) <= 1e-6:
                if ends.size == 2:
                    pid = nh + vi.size + len(extra)
                    extra.append((surface.domain_u[0], vpole, pole_xyz, pole_n, abs(g_pole)))
                    segs = np.concatenate([segs, [[ends[0], pid], [pid, ends[1]]]])
                continue
            # the cap has the sign of g at the pole: join the ends that bound arcs of the other sign
            after = pos[nxt[hi[ends]], j]                 # sign just after each crossing
            other = np.flatnonzero(after != (g_pole >= 0))
            start = int(other[0]) if other.size else 0
            k = ends.size - ends.size % 2
            segs = np.concatenate([segs, np.roll(ends, -start)[:k].reshape(-1, 2)])
        if extra:
            node_u = np.concatenate([node_u, [e[0] for e in extra]])
            node_v = np.concatenate([node_v, [e[1] for e in extra]])
            node_x = np.concatenate([node_x, [e[2] for e in extra]])
            node_n = np.concatenate([node_n, [e[3] for e in extra]])
            node_r = np.concatenate([node_r, [e[4] for e in extra]])
        return [ContourCurve(node_u[c], node_v[c], node_x[c], node_n[c], node_r[c], closed)
                for c, closed in _chains(segs, node_u.size)]


def extreme_points_many(grids, view_dirs, sections, flat_tol: float = 0.0,
                        tol: float = TOL) -> list[list[ContourPoints]]:
    """ContourGrid.extreme_points of several grids: grids (G,), view_dirs and sections one per
    grid (as extreme_points takes them). Grids with the same u samples and u basis (a model's
    parts share their u knots) are searched in one Newton solve: a Newton step costs about the
    same for 5 roots as for 500, and each root is refined on its own section's nets, so every
    grid's points are those of its own extreme_points, bit for bit. Returns, per grid, its list
    of ContourPoints (one per view)."""
    out: list = [None] * len(grids)
    groups: dict = {}
    for g, grid in enumerate(grids):
        s = grid.surface
        key = (grid.us.tobytes(), np.asarray(s.knots_u).tobytes(), s.degree_u, s.periodic_u, s.shape[0],
               s.domain_u)
        groups.setdefault(key, []).append(g)
    for members in groups.values():
        found = _extremes_of([grids[g]._extremes(view_dirs[g], sections[g]) for g in members],
                             [grids[g] for g in members], flat_tol, tol)
        for g, points in zip(members, found):
            out[g] = points
    return out


def _extremes_of(setups, grids, flat_tol: float, tol: float):
    """extreme_points' search on grids sharing their u samples and basis (`_extremes` setups):
    the extremes of all grids and views as rows of one array (mins first, then maxes, so that
    a section's two extremes are half the rows apart), one stacked evaluator."""
    surface, us = grids[0].surface, grids[0].us
    ev = setups[0]["ev"] if len(setups) == 1 else _StackedEvaluator([st["ev"] for st in setups])
    offsets = np.cumsum([0] + [st["cols"].size for st in setups])
    # per row: grid, view, section (local and stacked)
    half = [np.concatenate([np.full(st["kk"].size, g) for g, st in enumerate(setups)])]
    gid = np.concatenate(half * 2)
    kk = np.concatenate([st["kk"] for st in setups] * 2)
    jl = np.concatenate([st["jj"] for st in setups] * 2)
    jj = jl + offsets[gid]
    D = np.concatenate([st["ds"][st["kk"]] for st in setups] * 2)          # (rows, 3) the view
    i0 = np.concatenate([st["i0"][h] for h in range(2) for st in setups])
    ii = np.concatenate([st["ii"][h] for h in range(2) for st in setups])
    uw = np.concatenate([st["uw"][h] for h in range(2) for st in setups])
    der = ev.at_samples_u(np.repeat(jj, 5), ii.ravel())
    c = cross(der["Su"], der["Sv"])
    length = np.linalg.norm(c, axis=1, keepdims=True)
    n5 = np.where(length > 0, c / np.where(length > 0, length, 1.0), 0.0).reshape(-1, 5, 3)
    g5 = np.einsum("mic,mc->mi", n5, D)
    sg = np.where(g5 > flat_tol, 1, np.where(g5 < -flat_tol, -1, 0))
    rank = np.where(sg[:, :-1] * sg[:, 1:] < 0, np.abs(np.arange(4) - 1.5), np.inf)
    k = np.argmin(rank, axis=1)                                # the sign change nearest the extreme
    has = np.isfinite(rank.min(axis=1))
    rows = np.arange(k.size)
    a, b, ga, gb = uw[rows, k], uw[rows, k + 1], g5[rows, k], g5[rows, k + 1]
    # the min and max coincide for a degenerate (point-like) section: keep one
    start = np.round(np.where(has, a, us[i0]), 12)
    n_half = start.size // 2
    first = np.concatenate([np.arange(n_half), n_half + np.flatnonzero(start[n_half:] != start[:n_half])])
    gid, kk, jl, jj, D, i0, has, a, b, ga, gb = (z[first] for z in (gid, kk, jl, jj, D, i0, has, a, b, ga, gb))
    u = us[i0].copy()
    xyz = np.empty((u.size, 3))
    for g, st in enumerate(setups):
        mine = gid == g
        xyz[mine] = st["S"][i0[mine], jl[mine]]
    nrm = n5[first, 2].copy()
    res = np.abs(np.einsum("ij,ij->i", nrm, D))
    todo = np.flatnonzero(has)
    if todo.size:
        t, n_t, x_t, r_t = _newton(ev, 0, jj[todo], a[todo], b[todo], D[todo], tol=tol,
                                   ends=(ga[todo], gb[todo]))
        u[todo], nrm[todo], xyz[todo], res[todo] = _wrap_u(surface, t), n_t, x_t, r_t
    out = []
    for g, (st, grid) in enumerate(zip(setups, grids)):
        cols, mine = st["cols"], []
        for view in range(len(st["ds"])):
            sel = np.flatnonzero((gid == g) & (kk == view))
            sel = sel[np.lexsort((u[sel], jl[sel]))]
            mine.append(ContourPoints(u[sel], grid.vs[cols[jl[sel]]], xyz[sel], nrm[sel], res[sel],
                                      cols[jl[sel]], grid.vs))
        out.append(mine)
    return out


def contour_points(surface, view_dir, vs=None, per_span: int = 4, flat_tol: float = 0.0) -> ContourPoints:
    """The contour generator of `surface` for the view direction `view_dir` (3,), on sections.

    vs (Nv,): section parameters (default `default_sections`: 2 per control row). Along every
    section, u is sampled `per_span` times per knot span; where g = n . d changes sign between
    samples (ignoring samples with |g| <= flat_tol, see the module notes), the root is refined
    by safeguarded Newton (paper §3.3; NURBS Book eq. 4.20 derivatives). Returns ContourPoints
    with k roots sorted by section, then u: u, v (k,), xyz (k, 3), normal (k, 3), residual (k,)
    = |n . d| (<= 1e-9 at convergence), section (k,).
    """
    return ContourGrid(surface, vs, per_span).points(view_dir, flat_tol)


def contour_curves(surface, view_dir, vs=None, per_span: int = 4, flat_tol: float = 0.0,
                   refine: bool = True) -> list[ContourCurve]:
    """The contour generator as chained polylines on the surface.

    Marching squares on the grid (u samples x sections vs) of the sign of g + flat_tol
    (g = n . d): crossings of section edges are roots along u, crossings of constant-u edges
    between two sections are roots along v, both refined by safeguarded Newton; a saddle cell is
    split by the sign at its centre. Chains stopping on the first or last section of a pole end
    are joined in pairs across the cap (through the pole point when |n_pole . d| <= 1e-6).
    Returns a list of ContourCurve: u, v (m,), xyz, normal (m, 3), residual (m,), closed.

    refine=False places every crossing by linear interpolation along its grid edge (of g, and
    of the sampled points and normals) instead of Newton: no surface evaluation at all. The
    points are then off the generator by a fraction of a sample step along the surface, but as
    the projection of a surface curve crossing the rim is stationary there, their image is off
    the outline by only about step^2 / (2 R) for a radius of curvature R: what a renderer needs.
    Use `ContourGrid` to search one surface in many views.
    """
    return ContourGrid(surface, vs, per_span).curves(view_dir, flat_tol, refine)


def _chains(segs: np.ndarray, n: int) -> list[tuple[np.ndarray, bool]]:
    """Walk a graph of degree <= 2 given by edges (E, 2) into chains: [(node ids, closed)]."""
    nbr = np.full((n, 2), -1, np.int64)
    if len(segs):
        a, b = segs.ravel(), segs[:, ::-1].ravel()
        order = np.argsort(a, kind="stable")
        a, b = a[order], b[order]
        first = np.r_[True, a[1:] != a[:-1]]
        slot = np.arange(a.size) - np.maximum.accumulate(np.where(first, np.arange(a.size), 0))
        ok = slot < 2
        nbr[a[ok], slot[ok]] = b[ok]
    deg = (nbr >= 0).sum(1)
    nb = nbr.tolist()
    seen = bytearray(n)
    out = []

    def walk(start):
        path, prev, cur = [start], -1, start
        seen[start] = 1
        while True:
            x, y = nb[cur]
            nxt = y if x == prev else x
            if nxt < 0 or seen[nxt]:
                return path, nxt == start
            prev, cur = cur, nxt
            seen[cur] = 1
            path.append(cur)

    for s in np.flatnonzero(deg == 1).tolist():
        if not seen[s]:
            out.append((np.array(walk(s)[0]), False))
    for s in np.flatnonzero(deg == 2).tolist():
        if not seen[s]:
            p, closed = walk(s)
            out.append((np.array(p), closed and len(p) > 2))
    return out


def outward_sign(surface, n: int = 48) -> float:
    """+1 if Su x Sv points out of the closed surface (positive enclosed volume), else -1.

    The volume is that of the closed triangle mesh through an n x n grid of surface points (both
    v-ends included), oriented like Su x Sv: the sum of (a . (b x c)) / 6 over its triangles
    (a, b, c), exact for the mesh, whose volume has the surface's sign even when coarse. (The
    divergence theorem on derivatives by the midpoint rule is fragile here: next to a pole row
    the integrand is large and under-sampled, and its sign can come out wrong.) The model's parts
    are closed surfaces (periodic u, poles at both v ends).
    """
    (u0, u1), (v0, v1) = surface.domain_u, surface.domain_v
    us = u0 + (u1 - u0) * np.arange(n + (0 if surface.periodic_u else 1)) / n
    vs = np.linspace(v0, v1, n)
    p = surface.evaluate_grid(us, vs)
    p = p - p.reshape(-1, 3).mean(0)
    if surface.periodic_u:
        p = np.concatenate([p, p[:1]], axis=0)                 # close the u-loop
    a, b, c, d = p[:-1, :-1], p[1:, :-1], p[1:, 1:], p[:-1, 1:]     # quads, +u then +v
    vol = (np.einsum("ijk,ijk->", a, cross(b, c)) + np.einsum("ijk,ijk->", a, cross(c, d))) / 6.0
    return 1.0 if vol >= 0 else -1.0
