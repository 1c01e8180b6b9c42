"""Direct deformation from 2D: apparent-contour strokes (paper §3.3, Figs. 11 and 12).

An artist draws where the outline should be, in any view. At the stroke's angle the contour
generator of every part (the points where the unit normal is perpendicular to the view direction,
found section by section: sign changes of n.d along u refined by Newton) is projected into the
view. The generator points that lie on the model's silhouette outline (not hidden inside the
silhouette of another part) and within the capture radius of the stroke are matched to the
stroke by Newton on the stroke's tangent (eqs. 15 to 17). Each match gives two linear equations,
the column and the row of the point's projection, and the minimal-displacement solve of §3.1
moves the control nets so that the projections hit their targets. The contour generator then
sits elsewhere on the moved surface, so matching and solving alternate until the residual stops
falling. A stroke outside the silhouette pulls the nearest outline out to it; as the outline
comes nearer, more of it is captured, which is how a single front view can add an ear.

Several strokes, at several angles, can be solved together (`deform_to_contours` with a list):
that is the model correction of Fig. 11, where every input view's silhouette outline is a stroke.

The silhouette used for visibility is made from the same section samples: per section, the
extent of its projection, interpolated between sections for every image row; a generator point
is on the outline when it is within `visible_px` of the outside.
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass, field

import cv2
import numpy as np

from toonstudio.core.deform import Energy, SurfaceDeformer
from toonstudio.core.frame import ViewFrame
from toonstudio.core.model import Model
from toonstudio.core.stroke_curve import StrokeCurve, row_crossing

__all__ = ["ContourTarget", "ContourOutcome", "ContourSettings", "deform_to_contours",
           "silhouette_mask", "ModelContours"]


@dataclass(frozen=True)
class ContourSettings:
    """How contour strokes are matched and solved.

    capture_px: generator points farther than this from a stroke are not matched.
    max_iterations: match-and-solve rounds at most; they stop when the residual stops falling.
    damping: Tikhonov weight of the solves (relative); larger is smoother and slower to converge.
    sections_per_row: contour sections per control row of a part.
    samples_per_span: u samples per knot span where sign changes of n.d are looked for.
    flat_tol: |n.d| below this is "edge-on" (hull facets seen exactly along their plane).
    max_slope: generator points whose |n_z| exceeds this (surface nearly horizontal, where the
      generator along sections is ill-defined) are not used.
    """

    capture_px: float = 32.0
    max_iterations: int = 8
    damping: float = 1e-4
    sections_per_row: int = 1
    samples_per_span: int = 3
    flat_tol: float = 1e-3
    max_slope: float = 0.95
    visible_px: float = 1.5
    energy: Energy = field(default_factory=lambda: Energy(damping=1e-4))
    steep: float = 0.35
    companions: int = 24


@dataclass(frozen=True)
class ContourTarget:
    """A contour stroke ready to apply: the view (frame at the stroke's angle, image size) and the
    fitted stroke curve."""

    frame: ViewFrame
    width: int
    height: int
    curve: StrokeCurve
    capture_px: float | None = None
    label: str = ""

    def inside(self, points) -> np.ndarray:
        """For a closed stroke: which points (k, 2) lie inside it."""
        return self.curve.inside(points)


@dataclass
class ContourOutcome:
    """What happened to one stroke."""

    label: str
    status: str                        # "applied" or "skipped"
    matched: int = 0                   # generator points matched in the last round
    iterations: int = 0
    residual_px: float = float("nan")  # RMS distance of the matched outline points to the stroke, after
    max_residual_px: float = float("nan")
    initial_px: float = float("nan")   # the same, before the first solve
    coverage: float = 0.0              # stroke samples within 1 px of the outline after
    warnings: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        r = lambda x: None if not np.isfinite(x) else round(float(x), 4)   # noqa: E731
        return {"status": self.status, "matched": self.matched, "iterations": self.iterations,
                "residual_px": r(self.residual_px), "max_residual_px": r(self.max_residual_px),
                "initial_px": r(self.initial_px), "coverage": round(self.coverage, 4),
                "warnings": list(self.warnings)}


# ------------------------------------------------------------------ per-part state
class _Part:
    """One part's section grid: u samples x sections, points and unit normals."""

    def __init__(self, surface, settings: ContourSettings):
        self.set_surface(surface, settings)

    def set_surface(self, surface, settings: ContourSettings):
        self.surface = surface
        self.deformer = SurfaceDeformer(surface)
        nu, nv = surface.shape
        (u0, u1), (v0, v1) = surface.domain_u, surface.domain_v
        k = surface.knots_u
        brk = np.unique(k[(k >= u0) & (k <= u1)])
        t = np.arange(settings.samples_per_span) / settings.samples_per_span
        self.us = (brk[:-1, None] + np.diff(brk)[:, None] * t[None, :]).ravel()
        if not surface.periodic_u:
            self.us = np.append(self.us, u1)
        n = max(4, settings.sections_per_row * nv)
        eps = 1e-4 * (v1 - v0)
        self.vs = np.linspace(v0 + eps, v1 - eps, n)
        self.refresh()

    def refresh(self, surface=None):
        if surface is not None:
            self.surface = surface
            self.deformer = SurfaceDeformer(surface)
        d = self.surface.derivatives_grid(self.us, self.vs, 1)
        self.S = d["S"]
        c = np.cross(d["Su"], d["Sv"])
        length = np.linalg.norm(c, axis=-1, keepdims=True)
        self.N = np.where(length > 0, c / np.where(length > 0, length, 1.0), 0.0)
        # +1 when Su x Sv points out of the closed part (divergence theorem on the grid)
        centre = self.S.reshape(-1, 3).mean(0)
        self.sign = 1.0 if np.einsum("ijk,ijk->", self.S - centre, c) >= 0 else -1.0

    def contour(self, d: np.ndarray, flat_tol: float):
        """Roots of n.d along every section: (u (k,), v (k,), section (k,)), Newton-refined."""
        g = self.N @ d                                        # (Nu, Nv)
        nu_s, nv_s = g.shape
        sgn = np.where(g > flat_tol, 1, np.where(g < -flat_tol, -1, 0)).astype(np.int8)
        periodic = self.surface.periodic_u
        us = self.us
        if periodic:
            period = self.surface.domain_u[1] - self.surface.domain_u[0]
            sg = np.concatenate([sgn, sgn], 0)
            uu = np.concatenate([us, us + period])
        else:
            sg, uu = sgn, us
        idx = np.where(sg != 0, np.arange(sg.shape[0])[:, None], -1)
        last = np.maximum.accumulate(idx, axis=0)             # last non-zero sample at or before r
        prev = np.vstack([np.full((1, nv_s), -1), last[:-1]])
        r0 = nu_s if periodic else 1
        rr, jj = np.nonzero(sg[r0:] != 0)
        rr = rr + r0
        pv = prev[rr, jj]
        ok = pv >= 0
        rr, jj, pv = rr[ok], jj[ok], pv[ok]
        cross = sg[pv, jj] != sg[rr, jj]
        rr, jj, pv = rr[cross], jj[cross], pv[cross]
        if rr.size == 0:
            return np.empty(0), np.empty(0), np.empty(0, int)
        gg = np.concatenate([g, g], 0) if periodic else g
        ga, gb = gg[pv, jj], gg[rr, jj]
        a, b = uu[pv], uu[rr]
        u = a + (b - a) * ga / (ga - gb)                      # regula falsi start
        v = self.vs[jj]
        for _ in range(2):                                    # Newton on (Su x Sv).d
            der = self.surface.derivatives(u, v, 2)
            c = np.cross(der["Su"], der["Sv"])
            dc = np.cross(der["Suu"], der["Sv"]) + np.cross(der["Su"], der["Suv"])
            f, df = c @ d, dc @ d
            step = np.where(np.abs(df) > 1e-300, -f / np.where(np.abs(df) > 1e-300, df, 1.0), 0.0)
            new = u + step
            inside = (new - a) * (new - b) <= 0
            u = np.where(inside, new, u)
        if periodic:
            u0 = self.surface.domain_u[0]
            u = u0 + np.mod(u - u0, period)
        return u, v, jj


class ModelContours:
    """Section grids of every part of a model, kept up to date as parts are deformed."""

    def __init__(self, model: Model, settings: ContourSettings | None = None):
        self.settings = settings or ContourSettings()
        self.parts = [_Part(p.surface, self.settings) for p in model.parts]

    def set_surface(self, i: int, surface) -> None:
        self.parts[i].refresh(surface)

    def surfaces(self):
        return [p.surface for p in self.parts]

    # ----------------------------------------------------------- silhouette
    def mask(self, frame: ViewFrame, width: int, height: int) -> np.ndarray:
        """The silhouette (height, width) bool at frame.angle_deg: per section, the extent of its
        projection, interpolated between sections for each image row (pixel centres)."""
        e = frame.direction
        acc = np.zeros((height, width + 1), np.int32)
        centres = np.arange(height) + 0.5
        for p in self.parts:
            cols = frame.axis_x + frame.scale * (p.S[..., 0] * e[0] + p.S[..., 1] * e[1])   # (Nu, Nv)
            rows = frame.baseline_y - frame.scale * p.S[..., 2].mean(0)
            lo, hi = cols.min(0), cols.max(0)
            order = np.argsort(rows, kind="stable")
            rows, lo, hi = rows[order], lo[order], hi[order]
            r = np.flatnonzero((centres >= rows[0]) & (centres <= rows[-1]))
            if r.size == 0:
                continue
            L = np.interp(centres[r], rows, lo)
            H = np.interp(centres[r], rows, hi)
            c0 = np.clip(np.ceil(L - 0.5), 0, width).astype(int)          # first centre >= L
            c1 = np.clip(np.floor(H - 0.5) + 1, 0, width).astype(int)     # one past the last <= H
            good = c1 > c0
            np.add.at(acc, (r[good], c0[good]), 1)
            np.add.at(acc, (r[good], c1[good]), -1)
        return np.cumsum(acc, axis=1)[:, :width] > 0

    def outline_points(self, frame: ViewFrame, width: int, height: int):
        """Visible contour generator points at frame's angle: dict of arrays part, u, v, xyz,
        normal, proj (k, 2), and the silhouette mask used for visibility."""
        st = self.settings
        d = frame.view_dir
        e = frame.direction
        out = {k: [] for k in ("part", "u", "v", "section")}
        for i, p in enumerate(self.parts):
            u, v, sec = p.contour(d, st.flat_tol)
            out["part"].append(np.full(u.size, i))
            out["u"].append(u)
            out["v"].append(v)
            out["section"].append(sec)
        part = np.concatenate(out["part"]).astype(int)
        u = np.concatenate(out["u"])
        v = np.concatenate(out["v"])
        section = np.concatenate(out["section"]).astype(int)
        xyz = np.zeros((u.size, 3))
        nrm = np.zeros((u.size, 3))
        for i, p in enumerate(self.parts):
            sel = part == i
            if sel.any():
                der = p.surface.derivatives(u[sel], v[sel], 1)
                c = np.cross(der["Su"], der["Sv"])
                nrm[sel] = p.sign * c / np.maximum(np.linalg.norm(c, axis=1, keepdims=True), 1e-300)
                xyz[sel] = der["S"]
        proj = frame.project(xyz) if len(xyz) else np.zeros((0, 2))
        mask = self.mask(frame, width, height)
        # rows where one part ends and the next begins can miss a pixel row: close such slits so
        # that what lies behind them does not count as outline
        closed = cv2.morphologyEx(mask.astype(np.uint8), cv2.MORPH_CLOSE, np.ones((5, 1), np.uint8))
        inside = cv2.distanceTransform(closed, cv2.DIST_L2, 3)
        c = np.floor(proj[:, 0]).astype(int)
        r = np.floor(proj[:, 1]).astype(int)
        inb = (c >= 0) & (c < width) & (r >= 0) & (r < height)
        depth_in = np.zeros(len(u))
        depth_in[inb] = inside[r[inb], c[inb]]
        keep = (depth_in <= st.visible_px) & (np.abs(nrm[:, 2]) <= st.max_slope)
        # A section projects onto its row as an interval: only its two extreme roots can be on the
        # outline. (Hull facets seen edge-on give many roots at one column; one is enough.)
        if keep.any():
            ids = np.flatnonzero(keep)
            key = part[ids] * 1_000_003 + section[ids]
            col = proj[ids, 0]
            order = np.lexsort((col, key))
            k_sorted = key[order]
            first = np.r_[True, k_sorted[1:] != k_sorted[:-1]]
            last = np.r_[k_sorted[1:] != k_sorted[:-1], True]
            keep = np.zeros_like(keep)
            keep[ids[order[first | last]]] = True
        img_n = np.column_stack([nrm @ np.array([e[0], e[1], 0.0]), -nrm[:, 2]])
        img_n /= np.maximum(np.linalg.norm(img_n, axis=1, keepdims=True), 1e-300)
        return {"part": part[keep], "u": u[keep], "v": v[keep], "xyz": xyz[keep], "normal": nrm[keep],
                "proj": proj[keep], "img_normal": img_n[keep], "section": section[keep], "mask": mask}

    def companions(self, frame: ViewFrame, pts: dict, roots: np.ndarray, cols: np.ndarray, reach: int):
        """Section samples next to matched generator points that stick out beyond the stroke.

        A generator point p (outward image normal n) is to move along its row to the stroke's
        crossing there, column c. The samples of p's section on either side of p, as far as they
        run contiguously beyond c (by more than 0.25 px, at most `reach` samples), would still
        stick out once p is there: each is moved to c too (one equation, the column). Pulling
        outwards, the neighbours lie inside and get none. Without them, pulling a hull corner in
        leaves a dent whose sides become the new outline, and the next round dents those.
        Returns (part, u, v, wanted column change) per companion.
        """
        e = frame.direction
        out = []
        for i in np.unique(pts["part"][roots]):
            p = self.parts[i]
            mine = pts["part"][roots] == i
            sel, c = roots[mine], cols[mine]
            side = np.sign(pts["img_normal"][sel, 0])                        # +1 right, -1 left
            sec = pts["section"][sel]
            i0 = np.searchsorted(p.us, pts["u"][sel]) - 1
            offs = np.arange(-reach, reach + 2)
            ii = i0[:, None] + offs[None, :]
            ii = ii % p.us.size if p.surface.periodic_u else np.clip(ii, 0, p.us.size - 1)
            q3 = p.S[ii, sec[:, None]]                                        # (k, m, 3)
            qc = frame.axis_x + frame.scale * (q3[..., 0] * e[0] + q3[..., 1] * e[1])
            beyond = side[:, None] * (qc - c[:, None]) > 0.25
            right = np.cumprod(beyond[:, reach + 1:], axis=1).astype(bool)
            left = np.cumprod(beyond[:, :reach + 1][:, ::-1], axis=1)[:, ::-1].astype(bool)
            run = np.concatenate([left, right], axis=1)
            a, b = np.nonzero(run)
            if a.size == 0:
                continue
            out.append((np.full(a.size, i), p.us[ii[a, b]], p.vs[sec[a]], c[a] - qc[a, b]))
        if not out:
            return np.empty(0, int), np.empty(0), np.empty(0), np.empty(0)
        return tuple(np.concatenate([o[k] for o in out]) for k in range(4))


# ------------------------------------------------------------------ matching
@dataclass
class _Matches:
    """Equations of one stroke in one round: per generator point (and companion) its part, (u, v),
    and the image displacement wanted, in pixels."""

    part: np.ndarray
    u: np.ndarray
    v: np.ndarray
    delta: np.ndarray          # (k, 2) wanted change of (column, row)
    rows: np.ndarray           # (k,) 2: column and row equations; 1: column only (companions)
    distance: np.ndarray       # (k_roots,) distance of the matched generator points to the stroke
    roots: int


def _match(state: "ModelContours", pts: dict, target: ContourTarget, st: ContourSettings) -> _Matches:
    """Match visible generator points to the stroke (see deform_to_contours)."""
    capture = target.capture_px or st.capture_px
    proj = pts["proj"]
    empty = _Matches(np.empty(0, int), np.empty(0), np.empty(0), np.zeros((0, 2)), np.empty(0, int),
                     np.empty(0), 0)
    if len(proj) == 0:
        return empty
    near = np.flatnonzero(target.curve.distance(proj) <= capture + 1.0)
    if near.size == 0:
        return empty
    m = target.curve.match(proj[near])
    n_out = pts["img_normal"][near]
    ok = (m.distance <= capture) & ~m.at_end
    # Along a steep stroke the target is the stroke's crossing with the point's own image row, so
    # that sections stay horizontal; along a flat one (tops and bottoms) it is the nearest point.
    steep = np.abs(m.tangent[:, 1]) >= st.steep
    s, col, crossed = row_crossing(target.curve.curve, m.s, proj[near, 1], target.curve.closed)
    # the crossing must be the one next to the nearest point: for a stroke at least
    # asin(steep) off the horizontal it lies within distance / steep of the point
    ds = np.abs(s - m.s)
    if target.curve.closed:
        ds = np.minimum(ds, 1.0 - ds)
    reach = 1.5 * m.distance / np.maximum(np.abs(m.tangent[:, 1]), st.steep) + 1.0
    row_mode = (steep & crossed & (np.abs(col - proj[near, 0]) <= np.minimum(capture, reach))
                & (ds * target.curve.length <= reach) & (np.abs(n_out[:, 0]) >= 0.3))
    delta = np.where(row_mode[:, None], np.column_stack([col - proj[near, 0], np.zeros(near.size)]),
                     m.foot - proj[near])
    # a nearest-point match must pull along the outline's normal, not along it
    along = np.abs((delta * n_out).sum(1))
    length = np.linalg.norm(delta, axis=1)
    ok &= row_mode | (~steep & ((length <= 1.0) | (along >= 0.5 * length)))
    if target.curve.closed:
        # a closed stroke has an inside: points inside it move out, points outside move in
        inside = target.inside(proj[near])
        ok &= np.where(inside, (delta * n_out).sum(1) >= -0.5, (delta * n_out).sum(1) <= 0.5)
    sel = near[ok]
    delta, row_mode, col = delta[ok], row_mode[ok], col[ok]
    dist = m.distance[ok]
    parts, us, vs, deltas, rows = [pts["part"][sel]], [pts["u"][sel]], [pts["v"][sel]], [delta], \
        [np.full(sel.size, 2)]
    if st.companions and row_mode.any():
        cp, cu, cv, cd = state.companions(target.frame, pts, sel[row_mode], col[row_mode], st.companions)
        parts.append(cp), us.append(cu), vs.append(cv), rows.append(np.ones(cp.size, int))
        deltas.append(np.column_stack([cd, np.zeros(cd.size)]))
    return _Matches(np.concatenate(parts).astype(int), np.concatenate(us), np.concatenate(vs),
                    np.concatenate(deltas), np.concatenate(rows), dist, int(sel.size))


def _stroke_distance(mask: np.ndarray, target: ContourTarget) -> np.ndarray:
    """Distance (k,) of the stroke's samples to the silhouette's boundary, px (to half a pixel)."""
    m = mask.astype(np.uint8)
    d_in = cv2.distanceTransform(m, cv2.DIST_L2, 3)
    d_out = cv2.distanceTransform(1 - m, cv2.DIST_L2, 3)
    s = target.curve.samples
    c = np.clip(np.floor(s[:, 0]).astype(int), 0, m.shape[1] - 1)
    r = np.clip(np.floor(s[:, 1]).astype(int), 0, m.shape[0] - 1)
    return np.maximum(np.maximum(d_in[r, c], d_out[r, c]) - 0.5, 0.0)


def silhouette_mask(model: Model, frame: ViewFrame, width: int, height: int,
                    settings: ContourSettings | None = None) -> np.ndarray:
    """A CPU silhouette (height, width) uint8 (255 inside) of a model, deformed or not, seen in
    `frame` at frame.angle_deg, from the extents of its sections."""
    return ModelContours(model, settings).mask(frame, width, height).astype(np.uint8) * 255


# ------------------------------------------------------------------ the solve
def _round(state: "ModelContours", targets, st: ContourSettings):
    """Match every stroke once: (matches per stroke, metric per stroke (RMS px), masks)."""
    out = []
    for t in targets:
        pts = state.outline_points(t.frame, t.width, t.height)
        mt = _match(state, pts, t, st)
        capture = t.capture_px or st.capture_px
        sd = _stroke_distance(pts["mask"], t)
        both = np.concatenate([sd[sd <= capture], mt.distance])
        # robust: far, unreachable bits of a stroke (a hole the model has not got) count 4 px at most
        out.append((mt, float(np.mean(np.minimum(both, 4.0))) if both.size else np.inf, sd))
    return out


def _solve_round(state: "ModelContours", targets, matches, st: ContourSettings) -> None:
    """One minimal-displacement solve per part over every stroke's equations."""
    per_part: dict[int, list] = {}
    for t, mt in zip(targets, matches):
        if mt.part.size == 0:
            continue
        e = t.frame.direction
        c_col = t.frame.scale * np.array([e[0], e[1], 0.0])
        c_row = np.array([0.0, 0.0, -t.frame.scale])
        for i in np.unique(mt.part):
            sel = mt.part == i
            per_part.setdefault(int(i), []).append((mt.u[sel], mt.v[sel], mt.delta[sel], mt.rows[sel],
                                                    c_col, c_row))
    for i, items in per_part.items():
        u, v, point, dirs, rhs = [], [], [], [], []
        base = 0
        for uu, vv, dd, rr, c_col, c_row in items:
            k = uu.size
            u.append(uu), v.append(vv)
            point.append(base + np.arange(k)), dirs.append(np.repeat(c_col[None], k, 0)), rhs.append(dd[:, 0])
            two = np.flatnonzero(rr == 2)
            point.append(base + two), dirs.append(np.repeat(c_row[None], two.size, 0)), rhs.append(dd[two, 1])
            base += k
        part = state.parts[i]
        sol = part.deformer.solve(np.concatenate(u), np.concatenate(v), np.concatenate(point),
                                  np.concatenate(dirs), np.concatenate(rhs), st.energy)
        state.set_surface(i, part.deformer.apply(sol.displacement))


def deform_to_contours(model: Model, targets, settings: ContourSettings | None = None,
                       state: "ModelContours | None" = None, cancelled=None):
    """Apply contour strokes (a ContourTarget, or a list solved together). Returns (model, outcomes).

    Each round matches every stroke (generator points on the outline within the capture radius;
    along a steep stroke the target is the stroke's crossing with the point's image row, along a
    flat one the nearest stroke point, by Newton on the tangent), adds the companions of inward
    pulls, and solves. Rounds stop when the residual (RMS, over the stroke's samples and the
    matched points, of their distance to the outline resp. the stroke) no longer falls by 2 %;
    the best round is kept. `state` (a ModelContours of `model`) can be passed in to reuse its
    section grids; it is left at the returned model.
    """
    from dataclasses import replace

    st = settings or ContourSettings()
    targets = list(targets) if isinstance(targets, (list, tuple)) else [targets]
    state = state or ModelContours(model, st)
    outcomes = [ContourOutcome(t.label, "applied") for t in targets]
    saved = state.surfaces()
    first = _round(state, targets, st)
    for o, (mt, metric, _) in zip(outcomes, first):
        o.initial_px = metric
    if all(mt.roots == 0 for mt, _, _ in first):
        for o, t in zip(outcomes, targets):
            o.status = "skipped"
            o.warnings.append(f"no apparent contour within {t.capture_px or st.capture_px:g} px of the "
                              f"stroke at {t.frame.angle_deg:g} degrees; it was skipped")
        return model, outcomes
    current = first
    total = lambda r: float(np.mean([m for _, m, _ in r]))                     # noqa: E731
    best = (total(first), saved, first)
    iterations = 0
    for it in range(st.max_iterations):
        if cancelled is not None and cancelled():
            break
        _solve_round(state, targets, [mt for mt, _, _ in current], st)
        iterations = it + 1
        current = _round(state, targets, st)
        score = total(current)
        improved = score < best[0] * 0.99
        if score < best[0]:
            best = (score, state.surfaces(), current)
        if not improved or score <= 0.05:
            break
    _, surfaces, final = best
    for i, s in enumerate(surfaces):
        if s is not state.parts[i].surface:
            state.set_surface(i, s)
    for o, t, (mt, metric, sd) in zip(outcomes, targets, final):
        o.iterations = iterations
        o.matched = mt.roots
        o.residual_px = metric
        o.max_residual_px = float(sd.max()) if sd.size else float("nan")
        o.coverage = float(np.mean(sd <= 1.0)) if sd.size else 0.0      # of the stroke
        if mt.roots == 0 and first[targets.index(t)][0].roots == 0:
            o.status = "skipped"
            o.warnings.append(f"no apparent contour within {t.capture_px or st.capture_px:g} px of the "
                              f"stroke at {t.frame.angle_deg:g} degrees; it was skipped")
    parts = tuple(replace(p, surface=s) if s is not p.surface else p
                  for p, s in zip(model.parts, state.surfaces()))
    return replace(model, parts=parts), outcomes
