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

Drawings in views 180 degrees apart see the same thing; if all views are parallel the depth is
undetermined and the minimum-norm solution (depth 0 through the axis) is returned with a warning.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from toonstudio.core.frame import ViewFrame
from toonstudio.nurbs import NurbsCurve, fit_open_curve
from toonstudio.nurbs import knots as kn

__all__ = ["CurveDrawing", "Curve3D", "curve_from_drawings", "projection"]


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

    def sample(self, n: int) -> np.ndarray:
        """n points (n, 3) at uniform parameters."""
        return self.curve.evaluate(np.linspace(*self.curve.domain, n))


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
                        iterations: int = 100) -> Curve3D:
    """Rebuild a 3D curve from two or more drawings (see the module docstring)."""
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
    if np.all(np.abs(np.sin(a - a[0])) < np.sin(np.radians(1.0))):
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
    ctrl, done = _refine(knots, degree, n, Pi, planes, ctrl, iterations)
    curve = NurbsCurve(degree, knots, ctrl)
    rms, worst = [], []
    for P2, w, s in zip(Pi, planes, scales):
        _, _, d = NurbsCurve(degree, knots, ctrl @ P2.T).closest_point(w)
        rms.append(float(np.sqrt(np.mean(d ** 2)) * s))
        worst.append(float(d.max() * s))
    return Curve3D(curve, tuple(fits), tuple(rms), tuple(worst), done, warnings)


def _basis(knots, degree, n, t) -> np.ndarray:
    return NurbsCurve(degree, knots, np.zeros((n, 3))).basis_matrix(t)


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


def _refine(knots, degree, n, Pi, planes, ctrl, iterations: int, max_points: int = 200):
    """Levenberg-Marquardt on the reprojection error over the control points and every drawn
    point's curve parameter: minimise sum_jk |Pi_j C(t_jk) - q_jk|^2, the drawings' end points at
    t = 0 and t = 1. Each t_jk only enters its own residual, so it is eliminated in closed form
    (a Schur complement): the reduced step in the control points weighs each residual by its
    normal part, S = I - g g^T / (|g|^2 + mu), g = Pi_j C'(t_jk). Returns (control points, steps).
    """
    pts = []
    for w in planes:                                   # at most max_points a drawing, ends kept
        keep = np.unique(np.round(np.linspace(0, len(w) - 1, min(len(w), max_points))).astype(int))
        pts.append(w[keep])
    ts = []
    for P2, w in zip(Pi, pts):
        t, _, _ = NurbsCurve(degree, knots, ctrl @ P2.T).closest_point(w)
        t[0], t[-1] = 0.0, 1.0
        ts.append(t)

    def residuals(ctrl, ts):
        out = []
        for P2, w, t in zip(Pi, pts, ts):
            out.append(NurbsCurve(degree, knots, ctrl @ P2.T).evaluate(t) - w)
        return out

    res = residuals(ctrl, ts)
    cost = 0.5 * sum(float((r ** 2).sum()) for r in res)
    mu, nu, steps = None, 2.0, 0
    template = NurbsCurve(degree, knots, np.zeros((n, 3)))
    for steps in range(1, iterations + 1):
        if cost <= 1e-30 * (1 + float(np.abs(ctrl).max())) ** 2:
            break
        H = np.zeros((3 * n, 3 * n))
        b = np.zeros(3 * n)
        parts = []
        for P2, t, r in zip(Pi, ts, res):
            B = template.basis_matrix(t)                                    # (m, n)
            g = NurbsCurve(degree, knots, ctrl @ P2.T).derivatives(t, 1)[1]  # (m, 2)
            g[[0, -1]] = 0.0                                                # the ends are fixed
            parts.append((B, P2, g, r))
        if mu is None:
            mu = 1e-3 * max(float((B ** 2).sum(0).max()) for B, _, _, _ in parts)
        for B, P2, g, r in parts:
            # J_P = B (x) Pi per point, so J^T S J = (B^T B) (x) Pi^T Pi - sum_k h_k h_k^T / (|g_k|^2 + mu)
            # with h_k = B_k (x) Pi^T g_k; likewise for J^T S r.
            gg = (g * g).sum(1) + mu
            h = np.einsum("ki,kc->kic", B, g @ P2).reshape(len(g), -1)   # (m, 3n)
            H += np.kron(B.T @ B, P2.T @ P2) - (h / gg[:, None]).T @ h
            b += (B.T @ (r @ P2)).ravel() - h.T @ ((g * r).sum(1) / gg)
        H[np.diag_indices_from(H)] += mu
        dP = -np.linalg.solve(H, b)
        new_ts, predicted = [], 0.0
        dC = dP.reshape(n, 3)
        for (B, P2, g, r), t in zip(parts, ts):
            lin = r + B @ dC @ P2.T
            gg = (g * g).sum(1) + mu
            dt = -(g * lin).sum(1) / gg
            new_ts.append(np.clip(t + dt, 0.0, 1.0))
            predicted += 0.5 * float(((lin + g * dt[:, None]) ** 2).sum())
        new_ctrl = ctrl + dP.reshape(n, 3)
        new_res = residuals(new_ctrl, new_ts)
        new_cost = 0.5 * sum(float((r ** 2).sum()) for r in new_res)
        gain = (cost - new_cost) / max(cost - predicted, 1e-300)
        if new_cost < cost:
            small = (np.abs(dP).max() <= 1e-15 * (1 + np.abs(ctrl).max())
                     or new_cost > cost * (1.0 - 1e-7))
            ctrl, ts, res, cost = new_ctrl, new_ts, new_res, new_cost
            mu *= max(1.0 / 3.0, 1.0 - (2.0 * gain - 1.0) ** 3)
            nu = 2.0
            if small:
                break
        else:
            mu *= nu
            nu *= 2.0
            if mu > 1e12:
                break
    return ctrl, steps
