"""Direct deformation from 2D: apparent-contour strokes (paper §3.3, Figs. 11 and 12).

An artist draws where the outline should be, in any view. At the stroke's angle the contour
generator of every part near the stroke (the points where the unit normal is perpendicular to the
view direction, found section by section: sign changes of n.d along u, refined by safeguarded
Newton) is projected into the view. A section projects onto its image row as an interval, so only
its two extreme roots can be on the outline; those that lie on the model's silhouette outline (not
hidden inside another part's silhouette) and within the capture radius of the stroke are matched
to it:

- Along a steep stroke the target is the stroke's crossing with the point's own image row (Newton
  on the stroke's row, started from the nearest point found by Newton on the stroke's tangent,
  eqs. 15 to 17), so that sections stay horizontal. For a closed stroke, which has an inside,
  it is the row's first crossing inwards from a point outside (that cuts hull corners, and copes
  with shoulders and necks where the nearest point is on another branch of the outline) or
  outwards from a point inside (only as far as the outline is from the point).
- Along a flat stroke (tops and bottoms) the target is the nearest stroke point.
- A closed stroke also says where the model must not be: its inside crosses each image row in
  runs, and the gaps between runs must stay empty. Where two parts overlap across such a gap (an
  ear and a head), the extremes that cover it are hidden inside the silhouette, yet each must go
  back to the end of the run that its section's middle lies in.

Each match gives two linear equations, the column and the row of the point's projection, and the
minimal-displacement solve of §3.1 moves the control nets so that the projections hit their
targets (damped, so that neighbouring points with slightly inconsistent targets cannot make the net
ring). Pulling an outline in, the section samples next to the matched point that would still stick
out beyond the target ("companions") get the same column target, or the dent's sides would become
the next outline. The contour generator then sits elsewhere on the moved surface, so matching and
solving alternate until the residual stops falling; the best round is kept. A stroke outside the
silhouette pulls the nearest outline out to it; as the outline comes nearer, more of it is
captured, which is how a single front view can add an ear.

Several strokes, at several angles, can be solved together (`deform_to_contours` with a list):
that is the model correction of Fig. 11, where every input view's silhouette outline is a stroke.
Views 180 degrees apart share their contour generator, which is found once.

The silhouette used for visibility is made from the same section samples: per section, the
extent of its projection, interpolated between sections for every image row; a generator point
is on the outline when it is within `visible_px` of the outside.

The generator is the renderer's, core.contours.ContourGrid (sign changes of n.d on sections,
safeguarded Newton): its `extreme_points` finds the two extreme roots of every section for all the
views of a round at once, on one section grid per part, which `ContourGrid.moved` re-samples as
the solve moves the control points.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from toonstudio.core.contours import ACCEPT, ContourGrid, extreme_points_many
from toonstudio.refinement.deform import Energy, SurfaceDeformer
from toonstudio.core.frame import ViewFrame
from toonstudio.core.model import Model
from toonstudio.refinement.stroke_curve import StrokeCurve, StrokeWeights, row_crossing
from toonstudio.nurbs.arrays import bounds

__all__ = ["ContourTarget", "ContourOutcome", "ContourSettings", "deform_to_contours",
           "silhouette_mask", "ModelContours"]


@dataclass(frozen=True)
class ContourSettings:
    """How contour strokes are matched and solved.

    capture_px: generator points farther than this from a stroke are not matched.
    max_iterations: match-and-solve rounds at most; they stop when the residual stops falling,
      or when the rounds' falls shrink so that the next one is expected to be under NEXT_FALL.
    settle_px: a part whose matches all want to move less than this (px) is not solved in a
      round (its outline is already there); a round with no such part left ends the rounds.
    energy: the solves' energy; its damping (0.1 of the mean diagonal) keeps nearby generator
      points with slightly inconsistent targets from making the net ring.
    sections_per_row: contour sections per control row of a part.
    samples_per_span: u samples per knot span where sign changes of n.d are looked for.
    flat_tol: |n.d| below this is "edge-on" (hull facets seen exactly along their plane).
    max_slope: generator points whose |n_z| exceeds this (surface nearly horizontal, where the
      generator along sections is ill-defined) are not used.
    visible_px: a generator point within this of the silhouette's outside is on the outline.
    steep: a stroke whose tangent is at least this far off the horizontal (sine) is matched
      along image rows.
    companions: how many section samples on either side of a matched point may be pulled in
      with it; companion_weight: their equations' weight.
    """

    capture_px: float = 32.0
    max_iterations: int = 8
    settle_px: float = 0.5
    sections_per_row: int = 1
    samples_per_span: int = 3
    flat_tol: float = 1e-3
    max_slope: float = 0.95
    visible_px: float = 1.5
    energy: Energy = field(default_factory=lambda: Energy(damping=0.1))
    steep: float = 0.35
    companions: int = 24
    companion_weight: float = 1.0


@dataclass(frozen=True)
class ContourTarget:
    """A contour stroke ready to apply: the view (frame at the stroke's angle, image size) and the
    fitted stroke curve. `weights` (the pen's pressure per drawn point, or None: all 1) scale the
    equations of each match by the weight of the stroke where it is pulled to, so that a part of
    the stroke drawn lightly pulls the outline less than one drawn firmly."""

    frame: ViewFrame
    width: int
    height: int
    curve: StrokeCurve
    capture_px: float | None = None
    label: str = ""
    weights: StrokeWeights | None = None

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
def _sections(surface, per_row: int) -> np.ndarray:
    """Section parameters (Nv,): per_row per control row, evenly over v within 1e-4 of the domain's
    ends (the silhouette is made of the sections' extents, so they reach nearly to the poles)."""
    v0, v1 = surface.domain_v
    eps = 1e-4 * (v1 - v0)
    return np.linspace(v0 + eps, v1 - eps, max(4, per_row * surface.shape[1]))


def _overlaps(bounds, frame: ViewFrame, box) -> bool:
    """Whether a part whose samples have the bounding box bounds = (lo (3,), hi (3,)) may project
    into the pixel box (c0, r0, c1, r1) of `frame`: whether that bounding box's projection does."""
    lo, hi = bounds
    e = np.array(frame.direction[:2], float)
    c = frame.axis_x + frame.scale * np.array([np.minimum(lo[:2] * e, hi[:2] * e).sum(),
                                               np.maximum(lo[:2] * e, hi[:2] * e).sum()])
    r = (frame.baseline_y - frame.scale * hi[2], frame.baseline_y - frame.scale * lo[2])
    return not (c[1] < box[0] or c[0] > box[2] or r[1] < box[1] or r[0] > box[3])


@dataclass(frozen=True)
class _Generator:
    """A part's contour generator in one view direction, on the sections found so far: the
    extreme roots (ContourGrid.extreme_points) of the sections marked in `found` (Nv,), sorted
    by section then u; normals outward. Each section's roots do not depend on which other
    sections were searched with it, so sections are added as strokes reach them."""

    found: np.ndarray
    u: np.ndarray
    v: np.ndarray
    section: np.ndarray
    xyz: np.ndarray
    normal: np.ndarray

    @staticmethod
    def empty(n_sections: int) -> "_Generator":
        e = np.zeros(0)
        return _Generator(np.zeros(n_sections, bool), e, e, np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 3)))

    def merged(self, cp, outward: float) -> "_Generator":
        """With the roots `cp` (ContourPoints) of sections not found before."""
        new = ~self.found[cp.section]
        found = self.found.copy()
        found[cp.section] = True
        pairs = [(a, b[new]) for a, b in ((self.u, cp.u), (self.v, cp.v), (self.section, cp.section),
                                          (self.xyz, cp.xyz), (self.normal, outward * cp.normal))]
        u, v, section, xyz, normal = (np.concatenate(pair) for pair in pairs)
        order = np.lexsort((u, section))
        return _Generator(found, u[order], v[order], section[order], xyz[order], normal[order])

    def without(self, sections: np.ndarray) -> "_Generator":
        """The roots of the sections not marked in `sections` (Nv,) bool: those that moved."""
        keep = ~sections[self.section]
        return _Generator(self.found & ~sections, self.u[keep], self.v[keep], self.section[keep],
                          self.xyz[keep], self.normal[keep])

    def rows(self, sections: np.ndarray) -> np.ndarray:
        """Indices of the roots on `sections` (all found), in order."""
        if sections.size == self.found.size:
            return np.arange(self.u.size)
        want = np.zeros(self.found.size, bool)
        want[sections] = True
        return np.flatnonzero(want[self.section])


class ModelContours:
    """Section grids of every part of a model, kept up to date as parts are deformed."""

    def __init__(self, model: Model, settings: ContourSettings | None = None):
        st = self.settings = settings or ContourSettings()
        self.grids = [ContourGrid(p.surface, _sections(p.surface, st.sections_per_row), st.samples_per_span)
                      for p in model.parts]
        self._deformers: list[SurfaceDeformer | None] = [None] * len(self.grids)
        self._generators: list[dict] = [{} for _ in self.grids]    # per part and view, while unchanged
        self._bounds = [self._bounds_of(g) for g in self.grids]
        self._heights: list[np.ndarray | None] = [None] * len(self.grids)
        self._runs: list[dict] = [{} for _ in self.grids]    # per part: its mask rows per window, while unchanged

    @staticmethod
    def _bounds_of(grid: ContourGrid):
        """(lo (3,), hi (3,)): a box around the part, its control net's (the surface lies in the
        net's convex hull), found without sampling the surface."""
        return bounds(grid.surface.control_points)

    def _height(self, i: int) -> np.ndarray:
        """(Nv,): the z of each of part i's sections (their samples' mean)."""
        if self._heights[i] is None:
            self._heights[i] = self.grids[i].S[..., 2].mean(0)
        return self._heights[i]

    def set_surface(self, i: int, surface) -> None:
        """Part i's surface is now `surface` (its control points moved). The generator roots of
        the sections under which nothing moved are kept: a section's roots depend on its own
        samples and nets only, which `ContourGrid.moved` keeps bit for bit."""
        self.grids[i] = self.grids[i].moved(surface)
        moved = self.grids[i].moved_sections
        self._deformers[i] = None
        self._generators[i] = {} if moved.all() else {k: g.without(moved) for k, g in self._generators[i].items()}
        self._bounds[i] = self._bounds_of(self.grids[i])
        self._heights[i] = None
        self._runs[i] = {}

    def deformer(self, i: int) -> SurfaceDeformer:
        if self._deformers[i] is None:
            self._deformers[i] = SurfaceDeformer(self.grids[i].surface)
        return self._deformers[i]

    def surfaces(self):
        return [g.surface for g in self.grids]

    # ----------------------------------------------------------- silhouette
    def mask(self, frame: ViewFrame, width: int, height: int, window=None) -> np.ndarray:
        """The silhouette (height, width) bool at frame.angle_deg: per section, the extent of its
        projection, interpolated between sections for each image row (pixel centres). With
        window = (c0, r0, c1, r1) (whole pixels), only that part of the image (r1-r0, c1-c0)."""
        c0w, r0w, c1w, r1w = (0, 0, width, height) if window is None else window
        w, h = c1w - c0w, r1w - r0w
        acc = np.zeros((h, w + 1), np.int32)
        for i in range(len(self.grids)):
            if not _overlaps(self._bounds[i], frame, (c0w, r0w, c1w, r1w)):
                continue         # beside, above or below the window: its runs would be clipped away
            runs = self._runs[i].get((frame, c0w, r0w, c1w, r1w))
            if runs is None:
                if len(self._runs[i]) >= 8:
                    self._runs[i].clear()
                runs = self._runs[i][frame, c0w, r0w, c1w, r1w] = self._mask_runs(i, frame, c0w, r0w, c1w, r1w)
            r, c0, c1 = runs
            acc[r, c0] += 1                             # one entry a row: no repeated indices
            acc[r, c1] -= 1
        return np.cumsum(acc, axis=1, out=acc)[:, :w] > 0

    def _mask_runs(self, i: int, frame: ViewFrame, c0w: int, r0w: int, c1w: int, r1w: int):
        """Part i's runs in the mask's window: (rows (k,), first column (k,), one past the last
        (k,)), window coordinates; remembered while the part's surface stays (a solve's rounds
        see the same window, and most parts do not move)."""
        g, w = self.grids[i], c1w - c0w
        e = frame.direction
        centres = np.arange(r0w, r1w) + 0.5
        rows = frame.baseline_y - frame.scale * self._height(i)            # (Nv,) per section
        order = np.argsort(rows, kind="stable")
        rows = rows[order]
        # the sections whose rows reach the window, and one more on either side
        a, b = np.searchsorted(rows, [r0w, r1w])
        a, b = max(a - 1, 0), min(b + 1, rows.size)
        r = np.flatnonzero((centres >= rows[a]) & (centres <= rows[b - 1]))
        if r.size == 0:
            return (np.zeros(0, int),) * 3
        # x e_x + y e_y on the two planes: a product with a length-3 vector on a gathered copy of
        # the grid costs numpy 2.4 five times as much (and this runs for every part a round moves);
        # in place: a new array a step costs as much as the step
        sections = order[a:b]
        cols = g.S[:, sections, 0] * e[0]                                  # (Nu, b - a)
        y = g.S[:, sections, 1]
        y *= e[1]
        cols += y
        cols *= frame.scale
        cols += frame.axis_x
        L = np.interp(centres[r], rows[a:b], cols.min(0))
        H = np.interp(centres[r], rows[a:b], cols.max(0))
        c0 = np.clip(np.ceil(L - 0.5) - c0w, 0, w).astype(int)          # first centre >= L
        c1 = np.clip(np.floor(H - 0.5) + 1 - c0w, 0, w).astype(int)     # one past the last <= H
        good = c1 > c0
        return r[good], c0[good], c1[good]

    def sync(self, model: Model) -> None:
        """Follow a model whose parts may have been replaced since (same parts, new surfaces)."""
        for i, part in enumerate(model.parts):
            if part.surface is not self.grids[i].surface:
                self.set_surface(i, part.surface)

    def outline_points(self, frame: ViewFrame, width: int, height: int, parts=None):
        """Contour generator points at frame's angle (each section's two extreme roots): dict of
        arrays part, u, v, xyz, normal, proj (k, 2), img_normal (k, 2) (outward, in image
        coordinates), section (k,), mid (k,) (the column of the middle of the section's
        projection), visible (k,) (on the silhouette's outline, not inside it), and the silhouette
        mask used for visibility. `parts` limits the generator to those parts (the silhouette
        always has them all)."""
        return self.outline_points_many([(frame, width, height)], parts)[0]

    def outline_points_many(self, views, parts=None, regions=None):
        """outline_points for several (frame, width, height) at once: the generator of each part
        is found for all the views in one Newton solve.

        regions: per view, a pixel box (c0, r0, c1, r1) or None; a part whose projection misses
        a view's box gets no generator points there (it still counts for the silhouette). A
        part's generator in a view is cached while its surface stays the same."""
        st = self.settings
        # The generator depends on the view direction only up to its sign: views 180 degrees
        # apart (a front and a back drawing) share it, so it is found once for both.
        keys = [round(f.angle_deg % 180.0, 9) % 180.0 for f, _, _ in views]
        per_view = [{k: [] for k in ("part", "u", "v", "section", "xyz", "normal")} for _ in views]
        searches, found_by = [], []                       # the parts' searches, done in one below
        wanted_by: dict = {}
        for i, grid in enumerate(self.grids):
            if parts is not None and i not in parts:
                continue
            cache = self._generators[i]
            every = np.arange(grid.vs.size)
            wanted: list = [None] * len(views)            # per view: the sections it needs
            missing: dict = {}                            # generator key -> sections not found yet
            for k, (f, _, _) in enumerate(views):
                box = None if regions is None else regions[k]
                if box is not None and not _overlaps(self._bounds[i], f, box):
                    continue
                secs = every
                if box is not None:                    # only the sections the box's rows reach
                    r = f.baseline_y - f.scale * self._height(i)
                    secs = np.flatnonzero((r >= box[1] - 4.0) & (r <= box[3] + 4.0))
                wanted[k] = secs
                found = cache[keys[k]].found if keys[k] in cache else np.zeros(every.size, bool)
                todo = secs[~found[secs]]
                if todo.size:
                    missing[keys[k]] = np.union1d(missing.get(keys[k], todo), todo)
            if missing:
                union = np.unique(np.concatenate(list(missing.values())))
                dirs = np.array([ViewFrame(key, 0.0, 0.0, 1.0).view_dir for key in missing])
                searches.append((grid, dirs, None if union.size == every.size else union))
                found_by.append((i, list(missing)))
            wanted_by[i] = wanted
        # every part's generator in one Newton solve (the parts share their u basis)
        results = extreme_points_many([g for g, _, _ in searches], [d for _, d, _ in searches],
                                      [c for _, _, c in searches], st.flat_tol, ACCEPT)
        for (i, missing), points in zip(found_by, results):
            cache, grid = self._generators[i], self.grids[i]
            for key, cp in zip(missing, points):
                cache[key] = cache.get(key, _Generator.empty(grid.vs.size)).merged(cp, grid.outward)
        for i, wanted in wanted_by.items():
            cache = self._generators[i]
            for k, out in enumerate(per_view):
                if wanted[k] is None:
                    continue
                gen = cache[keys[k]]
                rows = gen.rows(wanted[k])
                out["part"].append(np.full(rows.size, i))
                for key in ("u", "v", "section", "xyz", "normal"):
                    out[key].append(getattr(gen, key)[rows])
        windows = []
        for k, (f, width, height) in enumerate(views):
            box = None if regions is None else regions[k]
            if box is None:
                windows.append((0, 0, width, height))
            else:
                m = 4
                c0, r0 = max(int(np.floor(box[0])) - m, 0), max(int(np.floor(box[1])) - m, 0)
                c1, r1 = min(int(np.ceil(box[2])) + m, width), min(int(np.ceil(box[3])) + m, height)
                windows.append((c0, r0, max(c1, c0 + 1), max(r1, r0 + 1)))
        return [self._visible(out, frame, width, height, win)
                for out, (frame, width, height), win in zip(per_view, views, windows)]

    def _visible(self, out, frame: ViewFrame, width: int, height: int, window=None) -> dict:
        st = self.settings
        e = frame.direction
        if not out["part"]:
            out = {k: [np.zeros((0, 3)) if k in ("xyz", "normal") else np.zeros(0)] for k in out}
        part = np.concatenate(out["part"]).astype(int)
        u = np.concatenate(out["u"])
        v = np.concatenate(out["v"])
        section = np.concatenate(out["section"]).astype(int)
        xyz = np.concatenate(out["xyz"]).reshape(-1, 3)
        nrm = np.concatenate(out["normal"]).reshape(-1, 3)
        proj = frame.project(xyz) if len(xyz) else np.zeros((0, 2))
        window = window or (0, 0, width, height)
        mask = self.mask(frame, width, height, window)
        # rows where one part ends and the next begins can miss a pixel row: close such slits so
        # that what lies behind them does not count as outline
        closed = cv2.morphologyEx(mask.astype(np.uint8), cv2.MORPH_CLOSE, np.ones((5, 1), np.uint8))
        inside = cv2.distanceTransform(closed, cv2.DIST_L2, 3)
        c = np.floor(proj[:, 0]).astype(int) - window[0]
        r = np.floor(proj[:, 1]).astype(int) - window[1]
        inb = (c >= 0) & (c < mask.shape[1]) & (r >= 0) & (r < mask.shape[0])
        whole = window == (0, 0, width, height)
        depth_in = np.zeros(len(u)) if whole else np.full(len(u), np.inf)    # outside a window: ignored
        depth_in[inb] = inside[r[inb], c[inb]]
        # The generator has a section's two extreme roots (its row's interval) at most; `mid` is the
        # middle of that interval, which tells which run of a closed stroke's row the section is in.
        _, of_section = np.unique(part * 1_000_003 + section, return_inverse=True)
        mid = (np.bincount(of_section, proj[:, 0]) / np.bincount(of_section))[of_section] if len(u) else np.zeros(0)
        keep = np.isfinite(depth_in) & (np.abs(nrm[:, 2]) <= st.max_slope)
        img_n = np.column_stack([nrm @ np.array([e[0], e[1], 0.0]), -nrm[:, 2]])
        img_n /= np.maximum(np.linalg.norm(img_n, axis=1, keepdims=True), 1e-300)
        return {"part": part[keep], "u": u[keep], "v": v[keep], "xyz": xyz[keep], "normal": nrm[keep],
                "proj": proj[keep], "img_normal": img_n[keep], "section": section[keep], "mid": mid[keep],
                "visible": depth_in[keep] <= st.visible_px, "mask": mask, "offset": window[:2]}

    def companions(self, frame: ViewFrame, pts: dict, roots: np.ndarray, cols: np.ndarray, reach: int):
        """Section samples next to matched generator points that stick out beyond the stroke.

        A generator point p (outward image normal n) is to move along its row to the stroke's
        crossing there, column c. The samples of p's section on either side of p, as far as they
        run contiguously beyond c (by more than 0.25 px, at most `reach` samples), would still
        stick out once p is there: each is moved to c too (one equation, the column). Pulling
        outwards, the neighbours lie inside and get none. Without them, pulling a hull corner in
        leaves a dent whose sides become the new outline, and the next round dents those.
        Returns (part, u, v, wanted column change, index into `roots` of its generator point) per
        companion.
        """
        e = frame.direction
        out = []
        for i in np.unique(pts["part"][roots]):
            g = self.grids[i]
            mine = pts["part"][roots] == i
            sel, c = roots[mine], cols[mine]
            side = np.sign(pts["img_normal"][sel, 0])                        # +1 right, -1 left
            sec = pts["section"][sel]
            i0 = np.searchsorted(g.us, pts["u"][sel]) - 1
            offs = np.arange(-reach, reach + 2)
            ii = i0[:, None] + offs[None, :]
            ii = ii % g.us.size if g.surface.periodic_u else np.clip(ii, 0, g.us.size - 1)
            q3 = g.S[ii, sec[:, None]]                                        # (k, m, 3)
            qc = frame.axis_x + frame.scale * (q3[..., 0] * e[0] + q3[..., 1] * e[1])
            beyond = side[:, None] * (qc - c[:, None]) > 0.25
            right = np.cumprod(beyond[:, reach + 1:], axis=1).astype(bool)
            left = np.cumprod(beyond[:, :reach + 1][:, ::-1], axis=1)[:, ::-1].astype(bool)
            run = np.concatenate([left, right], axis=1)
            a, b = np.nonzero(run)
            if a.size == 0:
                continue
            out.append((np.full(a.size, i), g.us[ii[a, b]], g.vs[sec[a]], c[a] - qc[a, b], np.flatnonzero(mine)[a]))
        if not out:
            return np.empty(0, int), np.empty(0), np.empty(0), np.empty(0), np.empty(0, int)
        return tuple(np.concatenate([o[k] for o in out]) for k in range(5))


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
    weight: np.ndarray | None = None   # (k,) the stroke's weight where each is pulled to; None: all 1


def _match(state: "ModelContours", pts: dict, target: ContourTarget, st: ContourSettings) -> _Matches:
    """Match generator points to the stroke (see deform_to_contours): the visible ones, and for a
    closed stroke the hidden ones that stick out of their row's run of it; add the companions."""
    capture = target.capture_px or st.capture_px
    sel, delta, row_mode, col, dist = _match_visible(pts, target, st, capture)
    if target.curve.closed:
        hs, hcol = _hidden_run_ends(pts, target, capture)
        hdelta = np.column_stack([hcol - pts["proj"][hs, 0], np.zeros(hs.size)])
        sel, delta, col = np.concatenate([sel, hs]), np.concatenate([delta, hdelta]), np.concatenate([col, hcol])
        row_mode, dist = np.concatenate([row_mode, np.ones(hs.size, bool)]), np.concatenate([dist, np.abs(hdelta[:, 0])])
    parts, us, vs, deltas, rows = [pts["part"][sel]], [pts["u"][sel]], [pts["v"][sel]], [delta], \
        [np.full(sel.size, 2)]
    weight = None if target.weights is None else [target.weights.at(pts["proj"][sel] + delta)]
    if st.companions and row_mode.any():
        cp, cu, cv, cd, of = state.companions(target.frame, pts, sel[row_mode], col[row_mode], st.companions)
        parts.append(cp), us.append(cu), vs.append(cv), rows.append(np.ones(cp.size, int))
        deltas.append(np.column_stack([cd, np.zeros(cd.size)]))
        if weight is not None:                        # a companion goes where its generator point goes
            weight.append(weight[0][row_mode][of])
    return _Matches(np.concatenate(parts).astype(int), np.concatenate(us), np.concatenate(vs),
                    np.concatenate(deltas), np.concatenate(rows), dist, int(sel.size),
                    None if weight is None else np.concatenate(weight))


def _hidden_run_ends(pts: dict, target: ContourTarget, capture: float):
    """Hidden generator points (inside the model's silhouette) that a closed stroke still pulls in.

    A closed stroke's inside crosses an image row in runs, with gaps between them that must stay
    empty. A section projects onto its row as one interval; the run it belongs to is the one its
    middle lies in. An extreme of the interval reaching past that run's end covers the gap after
    it (between an ear and a head, say), hidden or not, as the neighbouring part covers the other
    side: it is pulled back to the run's end. Returns (indices (k,) into pts, target columns (k,)).
    """
    hid = np.flatnonzero(~pts["visible"])
    if hid.size == 0:
        return hid, np.zeros(0)
    p, n_x = pts["proj"][hid], pts["img_normal"][hid, 0]
    side = np.sign(n_x)                                       # outwards along the row
    middle = np.column_stack([pts["mid"][hid], p[:, 1]])
    reach = side * (p[:, 0] - middle[:, 0])                   # from the middle out to the extreme
    ok = (np.abs(n_x) >= 0.3) & (reach > 0.5) & target.inside(middle)
    if not ok.any():
        return hid[:0], np.zeros(0)
    end, _ = target.curve.row_crossing_towards(middle, side, float(reach[ok].max()))
    ok &= np.isfinite(end) & (side * (p[:, 0] - end) > 0.5) & (np.abs(p[:, 0] - end) <= capture)
    return hid[ok], end[ok]


def _match_visible(pts: dict, target: ContourTarget, st: ContourSettings, capture: float):
    """The visible generator points' matches: (indices (k,) into pts, wanted image displacement
    (k, 2), whether matched along the row (k,), target column (k,), distance to the stroke (k,))."""
    proj = pts["proj"]
    vis = np.flatnonzero(pts["visible"])
    # only points in the stroke's box grown by the reach (and a rounding margin) can be that near
    lo, hi = target.curve.box
    reach = capture + 1.0 + 1e-6
    x, y = proj[vis, 0], proj[vis, 1]
    vis = vis[(x >= lo[0] - reach) & (x <= hi[0] + reach) & (y >= lo[1] - reach) & (y <= hi[1] + reach)]
    dist, sample = target.curve.nearest(proj[vis])
    close = dist <= capture + 1.0
    near = vis[close]
    if near.size == 0:
        return near, np.zeros((0, 2)), np.zeros(0, bool), np.zeros(0), np.zeros(0)
    m = target.curve.match(proj[near], nearest=sample[close])
    n_out = pts["img_normal"][near]
    ok = (m.distance <= capture) & ~m.at_end
    # Along a steep stroke the target is the stroke's crossing with the point's own image row, so
    # that sections stay horizontal; along a flat one (tops and bottoms) it is the nearest point.
    steep = np.abs(m.tangent[:, 1]) >= st.steep
    col = np.full(near.size, np.nan)
    found = np.zeros(near.size, bool)
    if target.curve.closed:
        # A closed stroke has an inside, so the crossing to use is known: along the row, the first
        # one inwards from a point outside it, outwards from a point inside. Where the outline
        # turns (a shoulder, a neck) the nearest stroke point is on another branch, but the row
        # still has its crossing.
        inside = target.inside(proj[near])
        side = np.sign(n_out[:, 0]) * np.where(inside, 1.0, -1.0)
        c2, _ = target.curve.row_crossing_towards(proj[near], side, capture)
        found = np.isfinite(c2) & (np.abs(n_out[:, 0]) >= 0.3)
        # Pulling in (the model sticks out) may go as far as the capture radius: that cuts a hull
        # corner. Pushing out is only trusted as far as the outline is from the point, with
        # slope: a crossing much further away belongs to another limb.
        out_reach = 1.5 * m.distance / np.maximum(np.abs(m.tangent[:, 1]), st.steep) + 1.0
        found &= ~inside | (np.abs(c2 - proj[near, 0]) <= out_reach)
        col = np.where(found, c2, col)
    row_mode = found.copy()
    rest = np.flatnonzero(~found & steep)
    if rest.size:
        # the crossing next to the nearest point: for a stroke at least asin(steep) off the
        # horizontal it lies within distance / steep of the point
        s, c, crossed = row_crossing(target.curve.pieces, m.s[rest], proj[near[rest], 1], target.curve.closed)
        ds = np.abs(s - m.s[rest])
        if target.curve.closed:
            ds = np.minimum(ds, 1.0 - ds)
        reach = 1.5 * m.distance[rest] / np.maximum(np.abs(m.tangent[rest, 1]), st.steep) + 1.0
        good = (crossed & (np.abs(c - proj[near[rest], 0]) <= np.minimum(capture, reach))
                & (ds * target.curve.length <= reach) & (np.abs(n_out[rest, 0]) >= 0.3))
        col[rest[good]] = c[good]
        row_mode[rest[good]] = True
    delta = np.where(row_mode[:, None], np.column_stack([col - proj[near, 0], np.zeros(near.size)]),
                     m.foot - proj[near])
    # a nearest-point match must pull along the outline's normal, not along it
    along = np.abs((delta * n_out).sum(1))
    length = np.linalg.norm(delta, axis=1)
    ok &= row_mode | (~steep & ((length <= 1.0) | (along >= 0.5 * length)))
    if target.curve.closed:
        # points inside a closed stroke move out, points outside move in
        ok &= np.where(inside, (delta * n_out).sum(1) >= -0.5, (delta * n_out).sum(1) <= 0.5)
    return near[ok], delta[ok], row_mode[ok], col[ok], m.distance[ok]


def _stroke_distance(pts: dict, target: ContourTarget) -> np.ndarray:
    """Distance (k,) of the stroke's samples to the silhouette's boundary, px (to half a pixel);
    inf for samples outside the silhouette's window."""
    if "_dt" not in pts:
        m = pts["mask"].astype(np.uint8)
        pts["_dt"] = np.maximum(cv2.distanceTransform(m, cv2.DIST_L2, 3),
                                cv2.distanceTransform(1 - m, cv2.DIST_L2, 3))
    dt = pts["_dt"]
    s = target.curve.samples
    c = np.floor(s[:, 0]).astype(int) - pts["offset"][0]
    r = np.floor(s[:, 1]).astype(int) - pts["offset"][1]
    out = np.full(len(s), np.inf)
    ok = (c >= 0) & (r >= 0) & (c < dt.shape[1]) & (r < dt.shape[0])
    out[ok] = np.maximum(dt[r[ok], c[ok]] - 0.5, 0.0)
    return out


def silhouette_mask(model: Model, frame: ViewFrame, width: int, height: int,
                    settings: ContourSettings | None = None) -> np.ndarray:
    """A CPU silhouette (height, width) uint8 (255 inside) of a model, deformed or not, seen in
    `frame` at frame.angle_deg, from the extents of its sections."""
    return ModelContours(model, settings).mask(frame, width, height).astype(np.uint8) * 255


# ------------------------------------------------------------------ the solve
def _view_key(t: ContourTarget):
    f = t.frame
    return (f.angle_deg, f.axis_x, f.baseline_y, f.scale, t.width, t.height)


def _outlines(state: "ModelContours", targets, parts=None, capture=None) -> list[dict]:
    """Outline points for each target, computed once per distinct view, and only for the parts
    that come within the capture radius of some stroke in that view."""
    keys = [_view_key(t) for t in targets]
    uniq = list(dict.fromkeys(keys))
    first = {k: t for k, t in zip(reversed(keys), reversed(targets))}
    boxes = {}
    for k, t in zip(keys, targets):
        cap = (t.capture_px or capture or 0.0) + 2.0
        lo, hi = t.curve.samples.min(0) - cap, t.curve.samples.max(0) + cap
        b = boxes.get(k)
        boxes[k] = (lo[0], lo[1], hi[0], hi[1]) if b is None else \
            (min(b[0], lo[0]), min(b[1], lo[1]), max(b[2], hi[0]), max(b[3], hi[1]))
    pts = state.outline_points_many([(first[k].frame, first[k].width, first[k].height) for k in uniq], parts,
                                    [boxes[k] for k in uniq])
    by_key = dict(zip(uniq, pts))
    return [by_key[k] for k in keys]


def _round(state: "ModelContours", targets, st: ContourSettings, hold=()):
    """Match every stroke once: [(matches, metric (robust mean px), stroke distances)] per stroke,
    then for the held outlines `hold` only on the parts that the strokes' matches touch."""
    out = []
    for t, pts in zip(targets, _outlines(state, targets, capture=st.capture_px)):
        mt = _match(state, pts, t, st)
        capture = t.capture_px or st.capture_px
        sd = _stroke_distance(pts, t)
        # Robust: far, unreachable bits of a stroke (a hole the model has not got) count 4 px at
        # most. The matched points' offsets are exact; the stroke's distances (to half a pixel)
        # catch what no matched point sees.
        off = np.minimum(np.linalg.norm(mt.delta[:mt.roots], axis=1), 4.0)
        near = np.minimum(sd[sd <= capture], 4.0)
        metric = (float(off.mean()) if off.size else 0.0) + (float(near.mean()) if near.size else 0.0)
        out.append((mt, metric if off.size or near.size else np.inf, sd))
    touched = set(int(i) for mt, _, _ in out for i in np.unique(mt.part))
    held = []
    if touched and hold:
        for t, pts in zip(hold, _outlines(state, list(hold), parts=touched, capture=st.capture_px)):
            held.append(_match(state, pts, t, st))
    return out, held


def _solve_round(state: "ModelContours", targets, matches, st: ContourSettings, weights=None) -> int:
    """One minimal-displacement solve per part over every stroke's equations (equation rows of
    stroke k scaled by weights[k]: held outlines count less than the strokes; and each match's
    by its stroke's weight there, the pen's pressure, when it has one). A part whose matches all
    want to move by less than st.settle_px (its column and, for a generator point, its row) is
    left as it is. Returns how many parts were solved."""
    per_part: dict[int, list] = {}
    need: dict[int, float] = {}                   # per part: the largest move any match wants, px
    weights = weights if weights is not None else [1.0] * len(targets)
    for t, mt, w in zip(targets, matches, weights):
        if mt.part.size == 0:
            continue
        e = t.frame.direction
        c_col = w * t.frame.scale * np.array([e[0], e[1], 0.0])
        c_row = w * np.array([0.0, 0.0, -t.frame.scale])
        want = np.maximum(np.abs(mt.delta[:, 0]), np.where(mt.rows == 2, np.abs(mt.delta[:, 1]), 0.0))
        for i in np.unique(mt.part):
            sel = mt.part == i
            need[int(i)] = max(need.get(int(i), 0.0), float(want[sel].max()))
            per_part.setdefault(int(i), []).append((mt.u[sel], mt.v[sel], w * mt.delta[sel], mt.rows[sel],
                                                    c_col, c_row, None if mt.weight is None else mt.weight[sel]))
    solved = 0
    for i, items in per_part.items():
        if need[i] < st.settle_px:
            continue
        solved += 1
        u, v, point, dirs, rhs = [], [], [], [], []
        base = 0
        for uu, vv, dd, rr, c_col, c_row, pw in items:
            k = uu.size
            u.append(uu), v.append(vv)
            cw = np.where(rr == 1, st.companion_weight, 1.0)             # companions weigh less
            if pw is not None:
                cw = cw * pw
            point.append(base + np.arange(k)), dirs.append(cw[:, None] * c_col[None]), rhs.append(cw * dd[:, 0])
            two = np.flatnonzero(rr == 2)
            if pw is None:
                point.append(base + two), dirs.append(np.repeat(c_row[None], two.size, 0)), rhs.append(dd[two, 1])
            else:
                point.append(base + two), dirs.append(pw[two, None] * c_row[None]), rhs.append(pw[two] * dd[two, 1])
            base += k
        deformer = state.deformer(i)
        sol = deformer.solve(np.concatenate(u), np.concatenate(v), np.concatenate(point),
                             np.concatenate(dirs), np.concatenate(rhs), st.energy)
        state.set_surface(i, deformer.apply(sol.displacement))
    return solved


#: the rounds stop when the next fall is expected under this share of the residual. Near the limit
#: the falls shrink faster than geometrically: on spot's whole outline a round expected to gain
#: 3.2 % made the residual worse, and was solved and matched only to be thrown away.
NEXT_FALL = 0.04


#: once the residual is under SETTLED_PX, a round that takes off less than SLOW_FALL of it ends the
#: rounds: the outline is met to within a pixel, and further rounds polish tenths of one (spot's
#: whole outline at 22.5 degrees: 1.11 -> 0.85 px, then three more rounds to 0.72 px for +0.0009 IoU
#: at its angle, at 0.2 s of CPU a round)
SETTLED_PX, SLOW_FALL = 1.0, 0.5


def _settled(scores: list) -> bool:
    """Whether the last round left the residual under SETTLED_PX while taking off less than
    SLOW_FALL of what the round before had left."""
    return len(scores) >= 2 and scores[-1] < SETTLED_PX and scores[-2] - scores[-1] < SLOW_FALL * scores[-2]


def _next_fall_small(scores: list) -> bool:
    """Whether the rounds' scores so far (s_0, ..., s_k) fall geometrically towards a limit so
    that the next fall, (s_k-1 - s_k) times the ratio of the last two falls, is under NEXT_FALL
    of s_k. The first fall (from the drawn misfit) is not one of them: it is much larger than the
    rest."""
    if len(scores) < 4:
        return False
    before, last = scores[-3] - scores[-2], scores[-2] - scores[-1]
    return 0.0 < last < before and last * last / before < NEXT_FALL * scores[-1]


def deform_to_contours(model: Model, targets, settings: ContourSettings | None = None,
                       state: "ModelContours | None" = None, cancelled=None, hold: int = 0,
                       hold_weight: float = 0.5, on_round=None):
    """Apply contour strokes (a ContourTarget, or a list solved together). Returns (model, outcomes).

    Each round matches every stroke (generator points on the outline within the capture radius;
    along a steep stroke the target is the stroke's crossing with the point's image row, along a
    flat one the nearest stroke point, by Newton on the tangent), adds the companions of inward
    pulls, and solves the parts whose matches want to move by st.settle_px or more. Rounds stop
    when the residual (RMS, over the stroke's samples and the matched points, of their distance
    to the outline resp. the stroke) no longer falls by 3 %, or when its falls shrink so that
    the next one, the last one times the last two's ratio, would be under NEXT_FALL (they shrink
    geometrically as the outline settles), or once it is under a pixel and a round took off less
    than half of it (`_settled`), or when no part is left to solve; the best round is kept.
    `state` (a ModelContours of `model`) can be passed in to reuse its section grids; it is left
    at the returned model.

    The last `hold` targets are held outlines (the other input views while an artist's stroke is
    applied): they are matched only on the parts the strokes move, their equations weigh
    `hold_weight`, they do not decide when to stop, and their outcomes are not reported.

    on_round(model), if given, is called after each solve round with the model as that round left
    it (not yet matched again, so maybe not the one returned): a first look for the GUI while a
    large stroke's later rounds run.
    """
    st = settings or ContourSettings()
    targets = list(targets) if isinstance(targets, (list, tuple)) else [targets]
    held = targets[len(targets) - hold:] if hold else []
    targets = targets[:len(targets) - hold] if hold else targets
    state = state or ModelContours(model, st)
    state.sync(model)
    outcomes = [ContourOutcome(t.label, "applied") for t in targets]
    saved = state.surfaces()
    first, first_held = _round(state, targets, st, held)
    for o, (mt, metric, _) in zip(outcomes, first):
        o.initial_px = metric
    if all(mt.roots == 0 for mt, _, _ in first):
        for o, t in zip(outcomes, targets):
            o.status = "skipped"
            o.warnings.append(f"no apparent contour within {t.capture_px or st.capture_px:g} px of the "
                              f"stroke at {t.frame.angle_deg:g} degrees; it was skipped")
        return model, outcomes
    current, current_held = first, first_held
    total = lambda r: float(np.mean([m for _, m, _ in r]))                     # noqa: E731
    best = (total(first), saved, first)
    iterations = 0
    scores = [best[0]]
    for it in range(st.max_iterations):
        if cancelled is not None and cancelled():
            break
        if not _solve_round(state, targets + held[:len(current_held)],
                            [mt for mt, _, _ in current] + current_held, st,
                            [1.0] * len(targets) + [hold_weight] * len(current_held)):
            break
        iterations = it + 1
        if on_round is not None:
            on_round(_with_surfaces(model, state.surfaces()))
        current, current_held = _round(state, targets, st, held)
        score = total(current)
        scores.append(score)
        improved = score < best[0] * 0.97
        if score < best[0]:
            best = (score, state.surfaces(), current)
        if not improved or score <= 0.05 or _settled(scores) or _next_fall_small(scores):
            break
    _, surfaces, final = best
    for i, s in enumerate(surfaces):
        if s is not state.grids[i].surface:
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
    return _with_surfaces(model, state.surfaces()), outcomes


def _with_surfaces(model: Model, surfaces) -> Model:
    """`model` with its parts' surfaces replaced by `surfaces` (one a part)."""
    return replace(model, parts=tuple(replace(p, surface=s) if s is not p.surface else p
                                      for p, s in zip(model.parts, surfaces)))
