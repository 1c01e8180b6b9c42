"""A 3D curve from its drawings in several views (paper §3.2, eqs. 8 to 10).

Each drawing is a 2D polyline in the pixel frame of a view at some angle. In world units a view
at angle t sees a point P as (P.e_t, P.z) with e_t = (cos t, sin t, 0): the 2x3 projection
Pi_t = [[cos t, sin t, 0], [0, 0, 1]]. A 3D NURBS curve C(t) = sum_i N_i(t) P_i then projects to
the 2D NURBS curve sum_i N_i(t) (Pi_t P_i) with the same basis, so once the drawings share a
parametrisation the 3D control points solve one linear least-squares problem over all views
(eq. 10): minimise sum_j sum_s |Pi_j C(t_s) - c_j(t_s)|^2.

1. Every drawing is fitted with a 2D NURBS curve by the kernel's open-curve fit (chord length,
   ends fixed), so a rough hand-drawn line becomes a smooth curve c_j on [0, 1].
2. The 3D curve (clamped, uniform knots) is solved from the fitted curves sampled at common
   parameters: eqs. 8 to 10, with both ends of every drawing held (they mark the same features).
3. Chord-length parameters differ from view to view (a projection shortens the curve unevenly),
   so the fit is then refined against the drawn points themselves: Levenberg-Marquardt over the
   control points and every drawn point's parameter (started at its foot point on the projected
   curve), the parameters eliminated in closed form, until the reprojection error stops falling.
   With exact drawings of a curve of the same knots this recovers it to rounding.
4. The views turn about the vertical axis, so a point has the same height in every view: the
   drawings pair up by height. Where they run along an image row (a belt, a hem), any pairing
   reprojects perfectly, and 2. pairs them by arc length, which is usually wrong: two drawings
   of a belt round the belly and the flank make a chord through the body, and the stroke then
   pulls the surface in onto it (issue #5). Given the surface being refined (`surface`, a
   SurfacePrior), the surface settles that freedom. The refinement of 3. is run again with two
   more terms: every sample of the curve must project onto each drawing (the drawn points alone
   only ask that the curve pass them, so it could wander past their ends), and, weighted
   `prior_weight` against the drawings, lie on the surface (distance to the tangent plane of the
   nearest surface sample, found again at every step). It starts both from 3. and from a pairing
   of two drawings by dynamic programming, that follows the surface where the heights do not
   decide (_paired); the cheaper result wins. Where the drawings fix the curve they win (it
   moves by about prior_weight times its distance off the surface); where they do not, the
   curve lies on the surface.

Drawings in views 180 degrees apart see the same thing; if all views are parallel the depth is
undetermined and the minimum-norm solution (depth 0 through the axis) is returned with a warning,
and `parallel` is set.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from toonstudio.core.frame import ViewFrame
from toonstudio.nurbs import NurbsCurve, basis_matrices, fit_open_curve
from toonstudio.nurbs import knots as kn

__all__ = ["CurveDrawing", "Curve3D", "SurfacePrior", "curve_from_drawings", "projection"]


@dataclass(frozen=True)
class CurveDrawing:
    """One drawing of the curve: a view frame (at the drawing's angle) and its pixel points (m, 2)."""

    frame: ViewFrame
    points: np.ndarray


@dataclass
class Curve3D:
    """The rebuilt curve and how well it reprojects onto each drawing."""

    curve: NurbsCurve                          # 3D, clamped, world units
    fits: tuple[NurbsCurve, ...]               # each drawing's 2D fit, world units in its view plane
    residual_px: tuple[float, ...]             # RMS distance of each drawing's points to the reprojection
    max_residual_px: tuple[float, ...]
    iterations: int
    warnings: list[str] = field(default_factory=list)
    parallel: bool = False                     # all views parallel: the depth is a guess

    def sample(self, n: int) -> np.ndarray:
        """n points (n, 3) at uniform parameters."""
        return self.curve.evaluate(np.linspace(*self.curve.domain, n))


class SurfacePrior:
    """Tangent planes of the surfaces a curve is drawn on, for step 4 of the module docstring.

    The surfaces are sampled at `per_span` points per control span in u and v (points and unit
    normals, NurbsSurface.normals_grid: never NaN, poles included) into one k-d tree. With
    `heights` = (low, high), only the v range that control rows between those heights influence
    is sampled (rows are the reconstruction's horizontal sections): a short curve costs little.
    Only samples on the outside are kept (_seen): parts overlap, and a part's cap inside another
    is no surface that a drawing shows (on the sample, a flat cap 11 px under a belt made a chord
    through the body look as near the surface as the belt).
    """

    def __init__(self, surfaces, heights: tuple[float, float] | None = None, per_span: int = 2):
        pts, nrm, owner, steps = [], [], [], []
        for k, s in enumerate(surfaces):
            (u0, u1), (v0, v1) = s.domain_u, s.domain_v
            nu, nv = s.shape
            if heights is not None and not s.periodic_v:
                z = s.control_points[..., 2]
                rows = np.flatnonzero((z.max(0) >= heights[0]) & (z.min(0) <= heights[1]))
                if rows.size == 0:
                    continue
                kv, q = s.knots_v, s.degree_v
                v0, v1 = max(v0, kv[rows[0]]), min(v1, kv[rows[-1] + q + 1])   # the rows' support
            m = max(2, int(round(per_span * nv * (v1 - v0) / (s.domain_v[1] - s.domain_v[0]))))
            us = u0 + (u1 - u0) * (np.arange(per_span * nu) + 0.5) / (per_span * nu)
            vs = np.linspace(v0, v1, m)
            grid = s.evaluate_grid(us, vs)
            steps.append(np.median(np.linalg.norm(np.diff(grid, axis=0), axis=-1)))   # along the sections
            pts.append(grid.reshape(-1, 3))
            nrm.append(s.normals_grid(us, vs).reshape(-1, 3))
            owner.append(np.full(len(pts[-1]), k))
        self.empty = not pts
        if not self.empty:
            P = np.vstack(pts)
            outer = _seen(P, 1.2 * max(steps))
            self._points, self._normals = P[outer], np.vstack(nrm)[outer]
            self._owner = np.concatenate(owner)[outer]
            self.empty = not outer.any()
            from scipy.spatial import cKDTree      # here: contour strokes do not need scipy.spatial

            self._tree = cKDTree(self._points)

    def near(self, points, radius: float) -> np.ndarray:
        """Indices (sorted, into `surfaces`) of the surfaces with a sample within radius of a point (k, 3)."""
        if self.empty:
            return np.zeros(0, int)
        hits = self._tree.query_ball_point(np.asarray(points, float).reshape(-1, 3), radius)
        return np.unique(self._owner[np.concatenate([np.asarray(h, int) for h in hits])])

    def planes(self, points) -> tuple[np.ndarray, np.ndarray]:
        """For points (k, 3): a point (k, 3) and the unit normal (k, 3) of the tangent plane at the
        nearest surface sample."""
        _, i = self._tree.query(np.asarray(points, float).reshape(-1, 3))
        return self._points[i], self._normals[i]


def _seen(points: np.ndarray, cell: float, directions: int = 8) -> np.ndarray:
    """Which points (k, 3) of a dense surface sample are seen from outside: nearest the viewer (to
    within a cell) in a z-buffer of `cell`-wide cells, larger than the sample's steps so that a
    surface leaves no holes, from any of `directions` horizontal directions (the drawings' own; not
    from above, where the sample may be cut off by its height band). (k,) bool."""
    seen = np.zeros(len(points), bool)
    x, y = points[:, 0], points[:, 1]
    row = np.floor(points[:, 2] / cell).astype(np.int64)
    row -= row.min()
    rows = int(row.max()) + 1
    for a in np.linspace(0.0, 2 * np.pi, directions, endpoint=False):
        col = np.floor((np.cos(a) * y - np.sin(a) * x) / cell).astype(np.int64)
        key = (col - col.min()) * rows + row
        depth = np.cos(a) * x + np.sin(a) * y
        front = np.full(int(key.max()) + 1, np.inf)
        np.minimum.at(front, key, depth)
        seen |= depth <= front[key] + cell
    return seen


def projection(angle_deg: float) -> np.ndarray:
    """Pi_t (2, 3): world point -> (coordinate along the image right, height), world units."""
    t = np.radians(angle_deg)
    return np.array([[np.cos(t), np.sin(t), 0.0], [0.0, 0.0, 1.0]])


def _plane_points(d: CurveDrawing) -> np.ndarray:
    """Pixel points -> world units in the drawing's view plane (along e_t, height); repeats dropped."""
    p = np.asarray(d.points, float).reshape(-1, 2)
    f = d.frame
    w = np.column_stack([(p[:, 0] - f.axis_x) / f.scale, (f.baseline_y - p[:, 1]) / f.scale])
    keep = np.concatenate([[True], np.linalg.norm(np.diff(w, axis=0), axis=1) > 1e-12])
    return w[keep]


def _default_n_ctrl(drawings, planes, degree) -> int:
    length_px = max(float(np.linalg.norm(np.diff(w, axis=0), axis=1).sum()) * d.frame.scale
                    for d, w in zip(drawings, planes))
    return int(np.clip(round(length_px / 12.0), degree + 1, 40))


def curve_from_drawings(drawings, n_ctrl: int | None = None, degree: int = 3,
                        iterations: int = 100, surface: SurfacePrior | None = None,
                        prior_weight: float = 1e-3) -> Curve3D:
    """Rebuild a 3D curve from two or more drawings (see the module docstring); with `surface`,
    step 4."""
    drawings = list(drawings)
    if len(drawings) < 2:
        raise ValueError("a 3D curve needs drawings in at least 2 views")
    planes = [_plane_points(d) for d in drawings]
    for i, w in enumerate(planes):
        if len(w) < 2:
            raise ValueError(f"drawings[{i}]: needs at least 2 distinct points")
    warnings: list[str] = []
    # drawings run the same way: a drawing whose height runs against the first one's is reversed
    rise0 = planes[0][-1, 1] - planes[0][0, 1]
    for i, w in enumerate(planes[1:], 1):
        rise = w[-1, 1] - w[0, 1]
        span = max(np.ptp(w[:, 1]), np.ptp(planes[0][:, 1]), 1e-12)
        if rise * rise0 < 0 and min(abs(rise), abs(rise0)) > 0.2 * span:
            planes[i] = w[::-1].copy()
            warnings.append(f"drawings[{i}] was drawn the other way round; it was reversed")
    angles = [d.frame.angle_deg for d in drawings]
    a = np.radians(angles)
    parallel = bool(np.all(np.abs(np.sin(a - a[0])) < np.sin(np.radians(1.0))))
    if parallel:
        warnings.append("all drawings are in parallel views: the curve's depth is undetermined "
                        "(it is put through the axis); draw it in a view at another angle too")
    n = n_ctrl or _default_n_ctrl(drawings, planes, degree)
    if n < degree + 1:
        raise ValueError(f"n_ctrl must be at least degree + 1 = {degree + 1}, got {n}")
    knots = kn.clamped_uniform(n, degree)
    Pi = [projection(t) for t in angles]

    fits = []
    for w in planes:
        m = len(w)
        nf = int(np.clip(min(n, m), 2, None))
        fits.append(fit_open_curve(w, nf, min(degree, nf - 1), "chord"))
    # eqs. 8 to 10 on the fitted curves, sampled at common parameters
    ts = np.linspace(0.0, 1.0, max(4 * n, 32))
    samples = [(ts, f.evaluate(ts)) for f in fits]
    ctrl = _solve(knots, degree, n, Pi, samples, ends=planes)

    scales = [d.frame.scale for d in drawings]
    ctrl, done, _ = _refine(knots, degree, n, Pi, planes, ctrl, iterations)
    if surface is not None and not surface.empty and not parallel:
        drawn = sum(min(len(w), _MAX_POINTS) for w in planes)
        starts = [ctrl, _paired(planes, Pi, surface, prior_weight, knots, degree, n)]
        best = None
        for start in starts:
            c, more, cost = _refine(knots, degree, n, Pi, planes, start, iterations, fits, surface,
                                    prior_weight * drawn)
            done += more
            if best is None or cost < best[1]:
                best = (c, cost)
        ctrl = best[0]
    curve = NurbsCurve(degree, knots, ctrl)
    rms, worst = [], []
    for P2, w, s in zip(Pi, planes, scales):
        _, _, d = NurbsCurve(degree, knots, ctrl @ P2.T).closest_point(w)
        rms.append(float(np.sqrt(np.mean(d ** 2)) * s))
        worst.append(float(d.max() * s))
    return Curve3D(curve, tuple(fits), tuple(rms), tuple(worst), done, warnings, parallel)


def _paired(planes, Pi, surface: SurfacePrior, weight: float, knots, degree, n, m: int = 80):
    """A start for step 4: the first drawing and the one most across it paired point by point by
    dynamic programming (a monotone path from both starts to both ends, as in dynamic time
    warping). A pair (a_i, b_k) makes the 3D point with both horizontal coordinates and the mean
    height; a path costs the integral along it of (height mismatch)^2 + weight (distance to the
    nearest surface sample)^2: drawings that rise and fall pair by height, and where they run
    along a row the surface decides. (Not the tangent plane here: far from the surface a flat
    cap's plane passes through the body's inside.) Returns control points (n, 3) fitted to the
    path."""
    j = int(np.argmax([abs(np.linalg.det(np.vstack([Pi[0][0, :2], P2[0, :2]]))) for P2 in Pi]))
    A, B = (w[np.unique(np.round(np.linspace(0, len(w) - 1, min(len(w), m))).astype(int))]
            for w in (planes[0], planes[j]))
    inv = np.linalg.inv(np.vstack([Pi[0][0, :2], Pi[j][0, :2]]))
    xy = np.einsum("ij,abj->abi", inv, np.stack(np.broadcast_arrays(A[:, None, 0], B[None, :, 0]), -1))
    P = np.concatenate([xy, 0.5 * (A[:, None, 1:] + B[None, :, 1:])], -1)        # (a, b, 3)
    foot, _ = surface.planes(P.reshape(-1, 3))
    cost = ((A[:, None, 1] - B[None, :, 1]) ** 2
            + weight * ((P.reshape(-1, 3) - foot) ** 2).sum(1).reshape(P.shape[:2]))
    D = np.full(cost.shape, np.inf)
    come = np.zeros(cost.shape + (2,), int)
    D[0, 0] = 0.0

    def step(i0, k0, i, k):
        return D[i0, k0] + 0.5 * (cost[i0, k0] + cost[i, k]) * np.linalg.norm(P[i, k] - P[i0, k0], axis=-1)
    for i in range(len(A)):
        if i:
            ks = np.arange(len(B))
            up = step(i - 1, ks, i, ks)
            diag = np.full(len(B), np.inf)
            diag[1:] = step(i - 1, ks[:-1], i, ks[1:])
            D[i] = np.minimum(up, diag)
            come[i] = np.where((diag < up)[:, None], np.column_stack([np.full(len(B), i - 1), ks - 1]),
                               np.column_stack([np.full(len(B), i - 1), ks]))
        for k in range(1, len(B)):
            left = step(i, k - 1, i, k)
            if left < D[i, k]:
                D[i, k], come[i, k] = left, (i, k - 1)
    path = [(len(A) - 1, len(B) - 1)]
    while path[-1] != (0, 0):
        path.append(tuple(come[path[-1]]))
    q = np.array([P[i, k] for i, k in path[::-1]])
    t = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(q, axis=0), axis=1))])
    t = t / t[-1] if t[-1] > 0 else np.linspace(0.0, 1.0, len(q))
    return np.linalg.lstsq(_basis(knots, degree, n, t), q, rcond=None)[0]


def _basis(knots, degree, n, t) -> np.ndarray:
    """(m, n) B-spline basis matrix at t (m,)."""
    return basis_matrices(knots, degree, t, n)[0]


def _solve(knots, degree, n, Pi, samples, ends) -> np.ndarray:
    """Least squares for the 3D control points (n, 3): sum_j |Pi_j B(t) P - c_j(t)|^2, plus the
    ends of every drawing (weight 10)."""
    blocks, rhs = [], []
    for P2, (t, c), w in zip(Pi, samples, ends):
        B = _basis(knots, degree, n, t)
        blocks.append(np.kron(B, P2))                      # rows (s, k), columns (i, xyz)
        rhs.append(c.ravel())
        Be = _basis(knots, degree, n, np.array([0.0, 1.0]))
        blocks.append(10.0 * np.kron(Be, P2))
        rhs.append(10.0 * w[[0, -1]].ravel())
    A, b = np.vstack(blocks), np.concatenate(rhs)
    return np.linalg.lstsq(A, b, rcond=None)[0].reshape(n, 3)


_MAX_POINTS = 200          # drawn points a drawing contributes to the refinement (ends kept)


def _refine(knots, degree, n, Pi, planes, ctrl, iterations: int, fits=None, surface=None,
            surface_weight: float = 0.0):
    """Levenberg-Marquardt over the control points P (n, 3) and one free parameter per residual.

    Drawn points: r = Pi_j C(t_jk) - q_jk, free t_jk, the drawings' end points at t = 0 and 1.
    With `fits` (step 4), the other way round too: r = w_j (Pi_j C(tau_s) - c_j(sigma_js)) at
    fixed curve parameters tau_s, free sigma_js on drawing j's fit c_j, w_j^2 = (drawn points of
    j) / s, so the curve may not run past its drawings. With `surface`: r = w (C(tau_s) - F_s) . N_s,
    F_s the nearest surface sample (found again at every step), w^2 = surface_weight / s, along its
    normal (point to plane).
    Each free parameter only enters its own residual, so it is eliminated in closed form (a Schur
    complement): the reduced step in P weighs each residual by its normal part,
    S = I - g g^T / (|g|^2 + mu), g = dr/dparameter. Returns (control points, steps, cost).
    """
    pts = []
    for w in planes:                                   # at most _MAX_POINTS a drawing, ends kept
        keep = np.unique(np.round(np.linspace(0, len(w) - 1, min(len(w), _MAX_POINTS))).astype(int))
        pts.append(w[keep])
    tau = np.linspace(0.0, 1.0, max(4 * n, 32))
    Bt = _basis(knots, degree, n, tau)                 # (s, n)
    terms, params = [], []                             # (P2, linearise(ctrl, param)) and the parameters

    for P2, w in zip(Pi, pts):
        def drawn(ctrl, t, P2=P2, w=w):
            B = basis_matrices(knots, degree, t, n, 1)     # the curve and its tangent (unit weights)
            c2 = ctrl @ P2.T
            g = B[1] @ c2
            g[[0, -1]] = 0.0                           # the ends are fixed
            return B[0], B[0] @ c2 - w, g
        t, _, _ = NurbsCurve(degree, knots, ctrl @ P2.T).closest_point(w)
        t[0], t[-1] = 0.0, 1.0
        terms.append((P2, drawn))
        params.append(t)
    for P2, fit, w in zip(Pi, fits or (), pts):
        wj = np.sqrt(len(w) / len(tau))

        def cover(ctrl, sigma, P2=P2, fit=fit, wj=wj):
            d = fit.derivatives(sigma, 1)
            return wj * Bt, wj * ((Bt @ ctrl) @ P2.T - d[0]), -wj * d[1]
        terms.append((P2, cover))
        params.append(fit.closest_point((Bt @ ctrl) @ P2.T)[0])
    ws = np.sqrt(surface_weight / len(tau)) if surface is not None else 0.0

    def surface_res(ctrl):
        """Point-to-plane residuals (s,) and their Jacobian (s, 3n)."""
        if surface is None:
            return np.zeros(0), np.zeros((0, 3 * n))
        C = Bt @ ctrl
        foot, normal = surface.planes(C)
        return ws * ((C - foot) * normal).sum(1), ws * np.einsum("si,sc->sic", Bt, normal).reshape(len(C), -1)

    def evaluate(ctrl, params):
        lins = [f(ctrl, p) for (_, f), p in zip(terms, params)]
        rs = surface_res(ctrl)
        return lins, rs, 0.5 * (sum(float((r ** 2).sum()) for _, r, _ in lins) + float(rs[0] @ rs[0]))

    lins, rs, cost = evaluate(ctrl, params)
    mu, nu, steps = None, 2.0, 0
    for steps in range(1, iterations + 1):
        if cost <= 1e-30 * (1 + float(np.abs(ctrl).max())) ** 2:
            break
        if mu is None:
            mu = 1e-3 * max(float((B ** 2).sum(0).max()) for B, _, _ in lins)
        H = rs[1].T @ rs[1]
        b = rs[1].T @ rs[0]
        for (P2, _), (B, r, g) in zip(terms, lins):
            # J_P = B (x) Pi per residual, so J^T S J = (B^T B) (x) Pi^T Pi - sum_k h_k h_k^T / (|g_k|^2 + mu)
            # with h_k = B_k (x) Pi^T g_k; likewise for J^T S r.
            gg = (g * g).sum(1) + mu
            h = np.einsum("ki,kc->kic", B, g @ P2).reshape(len(g), -1)   # (m, 3n)
            H += np.kron(B.T @ B, P2.T @ P2) - (h / gg[:, None]).T @ h
            b += (B.T @ (r @ P2)).ravel() - h.T @ ((g * r).sum(1) / gg)
        H[np.diag_indices_from(H)] += mu
        dC = -np.linalg.solve(H, b).reshape(n, 3)
        new_params = []
        predicted = 0.5 * float(((rs[0] + rs[1] @ dC.ravel()) ** 2).sum())
        for (P2, _), (B, r, g), p in zip(terms, lins, params):
            lin = r + B @ dC @ P2.T
            dp = -(g * lin).sum(1) / ((g * g).sum(1) + mu)
            new_params.append(np.clip(p + dp, 0.0, 1.0))
            predicted += 0.5 * float(((lin + g * dp[:, None]) ** 2).sum())
        new_ctrl = ctrl + dC
        new_lins, new_rs, new_cost = evaluate(new_ctrl, new_params)
        # gain ratio (Nielsen's damping update); above 1 it changes nothing, and unclipped it overflows
        gain = min((cost - new_cost) / max(cost - predicted, 1e-300), 1.0)
        if new_cost < cost:
            small = (np.abs(dC).max() <= 1e-15 * (1 + np.abs(ctrl).max())
                     or new_cost > cost * (1.0 - 1e-7))
            ctrl, params, lins, rs, cost = new_ctrl, new_params, new_lins, new_rs, new_cost
            mu *= max(1.0 / 3.0, 1.0 - (2.0 * gain - 1.0) ** 3)
            nu = 2.0
            if small:
                break
        else:
            mu *= nu
            nu *= 2.0
            if mu > 1e12:
                break
    return ctrl, steps, cost
