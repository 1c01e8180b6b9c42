"""Applying refinement strokes to a model (paper §3): the solvers behind refinement/strokes.py's data.

`apply_strokes(model, strokes)` applies the enabled strokes in order and returns the new model with
a report per stroke (residual in pixels); it is pure and thread-safe, for the GUI's worker.
`stroke_conflicts(model, strokes, reports)` finds the strokes a later one undid, on the final model
over the whole stroke list (the pipeline runs it in its report step, after incremental solves).
`correct_model(model, silhouettes)` is the model correction of the paper's Fig. 11: every input
view's silhouette outline, as contour strokes solved together.
"""
from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field, replace
from typing import Callable, Sequence

import cv2
import numpy as np

from toonstudio.refinement.contour_deform import (ContourSettings, ContourTarget, ModelContours,
                                            deform_to_contours)
from toonstudio.refinement.curve3d import Curve3D, CurveDrawing, SurfacePrior, curve_from_drawings
from toonstudio.refinement.deform import MINIMAL, Energy, closest_points, move_points
from toonstudio.core.frame import ViewFrame
from toonstudio.core.mirror import mirrored_angle, reflected, symmetrize
from toonstudio.core.model import Model
from toonstudio.refinement.stroke_curve import StrokeCurve, StrokeWeights
from toonstudio.refinement.strokes import (ContourStroke, CurveStroke, Point3DStroke, PointStroke,
                                     RefineSettings, Stroke, gesture_problem)

__all__ = ["StrokeReport", "Applied", "Conflict", "apply_strokes", "stroke_conflicts", "correct_model", "outline_loops",
           "pick_surface_point", "view_outline_targets", "contour_settings"]

CORRECTION_ROUNDS = 1      # match-and-solve rounds of the model correction (measured in docs/accuracy.md)
#: Tikhonov weight of the smooth energies' KKT solve for point and curve strokes. Targets one per
#: knot span can still be nearly dependent where a section's control points crowd a corner that
#: the hull keeps; undamped (1e-9), a stroke that no surface curve meets then threw the sample's
#: torso control points 260 px. The refinement against the undamped system still meets
#: consistent targets; the paper's minimal energy keeps its own (tiny) damping.
SMOOTH_DAMPING = 1e-4
#: The energy of an artist's contour strokes. The minimal displacement moves only the control rows
#: of the sections matched; where matches skip sections (a stroke that pulls a leg out against a
#: drawing recalibrated by 11 px), neighbouring sections moved apart and the leg grew saw-tooth
#: fins, the displacement's second difference across sections as large as the displacement itself
#: (issue 14.1). The membrane term spreads the move over the sections between (0.4 of it).
CONTOUR_ENERGY = Energy("membrane", alpha=10.0, ring=6, damping=0.1)
#: a contour stroke is flagged when the outline is still this far off somewhere along it (px),
#: or less than this share of it is on the outline
POOR_MAX_PX = 8.0
POOR_COVERAGE = 0.5
CURVE_ROUNDS = 3           # closest-point rounds of a curve stroke (one target per knot span cell each)


def contour_settings(st: RefineSettings) -> ContourSettings:
    """The contour solver's settings for refinement settings `st`: the membrane energy
    (CONTOUR_ENERGY) over the minimal one that the model correction keeps."""
    return ContourSettings(capture_px=st.capture_px, max_iterations=st.max_iterations, energy=CONTOUR_ENERGY)



@dataclass
class StrokeReport:
    """What applying one stroke did. residual_px: how far the model still is from the stroke, in
    pixels of the stroke's view (world distances in view 0's pixels for point3d)."""

    id: str
    kind: str
    status: str                          # applied, skipped, disabled
    residual_px: float | None = None
    max_residual_px: float | None = None
    initial_px: float | None = None
    seconds: float = 0.0
    details: dict = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        r = lambda x: None if x is None or not np.isfinite(x) else round(float(x), 4)   # noqa: E731
        d = {"id": self.id, "kind": self.kind, "status": self.status,
             "residual_px": r(self.residual_px), "max_residual_px": r(self.max_residual_px),
             "initial_px": r(self.initial_px), "seconds": round(self.seconds, 4)}
        d.update(self.details)
        d["warnings"] = list(self.warnings)
        return d


@dataclass
class Applied:
    """The refined model, one report per stroke (in order), and the 3D curves of curve strokes
    (by stroke id), for the renderer and the GUI."""

    model: Model
    reports: list[StrokeReport]
    curves: dict[str, Curve3D] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    #: the contour solver's state, at `model` (None if no contour stroke ran): pass it to the next
    #: apply_strokes on this model to reuse its section grids and contour generators
    contours: ModelContours | None = None


# ------------------------------------------------------------------ helpers
def _frame(model: Model, frame_of_view: int, angle_deg: float) -> tuple[ViewFrame, int, int]:
    if not 0 <= frame_of_view < len(model.views):
        raise ValueError(f"frame_of_view {frame_of_view}: the model has views 0 to {len(model.views) - 1}")
    v = model.views[frame_of_view]
    return replace(v.frame, angle_deg=float(angle_deg)), v.width, v.height


def outline_loops(mask: np.ndarray, min_length_px: float = 8.0) -> list[np.ndarray]:
    """Closed outlines (k, 2) of a silhouette mask (H, W) in continuous pixel coordinates: the
    boundary between inside and outside pixel centres (outer outlines and holes alike)."""
    m = (np.asarray(mask) > 0).astype(np.uint8)
    contours, _ = cv2.findContours(m, cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
    h, w = m.shape
    out = []
    for c in contours:
        p = c[:, 0, :].astype(float) + 0.5                     # centres of boundary pixels
        if len(p) < 4:
            continue
        t = np.roll(p, -1, 0) - np.roll(p, 1, 0)
        n = np.column_stack([t[:, 1], -t[:, 0]])
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-9)
        q = np.floor(p + n).astype(int)
        q[:, 0] = np.clip(q[:, 0], 0, w - 1)
        q[:, 1] = np.clip(q[:, 1], 0, h - 1)
        sign = -1.0 if m[q[:, 1], q[:, 0]].mean() > 0.5 else 1.0   # turn n to the outside
        loop = p + 0.5 * sign * n
        length = float(np.linalg.norm(np.diff(np.vstack([loop, loop[:1]]), axis=0), axis=1).sum())
        if length >= min_length_px:
            out.append(loop)
    return out


def pick_surface_point(model: Model, frame: ViewFrame, pixel) -> tuple[int, float, float, np.ndarray] | None:
    """The visible surface point under continuous pixel `pixel` in `frame` (at frame.angle_deg):
    (part, u, v, xyz), or None if the pixel is off the model. The nearest front-facing grid samples
    seed a Newton solve of proj(S(u, v)) = pixel; the hit nearest the viewer wins."""
    px = np.asarray(pixel, float)
    d = frame.view_dir
    e = frame.direction
    best = None
    for i, part in enumerate(model.parts):
        s = part.surface
        (u0, u1), (v0, v1) = s.domain_u, s.domain_v
        nu, nv = s.shape
        us = u0 + (u1 - u0) * (np.arange(4 * nu) + 0.5) / (4 * nu)
        vs = np.linspace(v0, v1, 4 * nv)
        S = s.evaluate_grid(us, vs)
        pr = np.stack([frame.axis_x + frame.scale * (S[..., 0] * e[0] + S[..., 1] * e[1]),
                       frame.baseline_y - frame.scale * S[..., 2]], -1)
        dist = np.linalg.norm(pr - px, axis=-1)
        spacing = max(float(np.linalg.norm(np.diff(pr, axis=0), axis=-1).max(initial=0.0)),
                      float(np.linalg.norm(np.diff(pr, axis=1), axis=-1).max(initial=0.0)), 1.0)
        cand = np.argwhere(dist <= spacing)
        if cand.size == 0:
            continue
        depth = S[cand[:, 0], cand[:, 1]] @ d
        for k in np.argsort(depth)[:6]:
            u, v = us[cand[k, 0]], vs[cand[k, 1]]
            for _ in range(20):                           # Newton on the 2x2 projection
                der = s.derivatives([u], [v], 1)
                p3, su, sv = der["S"][0], der["Su"][0], der["Sv"][0]
                f = np.array([frame.axis_x + frame.scale * (p3[0] * e[0] + p3[1] * e[1]),
                              frame.baseline_y - frame.scale * p3[2]]) - px
                J = frame.scale * np.array([[su[0] * e[0] + su[1] * e[1], sv[0] * e[0] + sv[1] * e[1]],
                                            [-su[2], -sv[2]]])
                try:
                    step = np.linalg.solve(J, f)
                except np.linalg.LinAlgError:
                    break
                u = u0 + np.mod(u - step[0] - u0, u1 - u0) if s.periodic_u else float(np.clip(u - step[0], u0, u1))
                v = float(np.clip(v - step[1], v0, v1))
                if np.abs(f).max() < 1e-9:
                    break
            p3 = s.evaluate([u], [v])[0]
            err = np.linalg.norm(frame.project(p3[None])[0] - px)
            if err < 1e-6:
                dep = float(p3 @ d)
                if best is None or dep < best[0]:
                    best = (dep, i, float(u), float(v), p3)
                break
    return None if best is None else best[1:]


def _replace_part(model: Model, i: int, surface) -> Model:
    parts = list(model.parts)
    parts[i] = replace(parts[i], surface=surface)
    return replace(model, parts=tuple(parts))


def _nearest_on_model(model: Model, points: np.ndarray):
    """For points (k, 3): (part (k,), u, v, xyz, distance) of the nearest surface point."""
    best = None
    for i, part in enumerate(model.parts):
        u, v, xyz, dist = closest_points(part.surface, points)
        if best is None:
            best = [np.full(len(points), i), u, v, xyz, dist]
            continue
        b = dist < best[4]
        best[0][b], best[1][b], best[2][b], best[3][b], best[4][b] = i, u[b], v[b], xyz[b], dist[b]
    return best


# ------------------------------------------------------------------ appliers
def _apply_point(model, stroke: PointStroke, energy: Energy, rep: StrokeReport) -> Model:
    frame, _, _ = _frame(model, stroke.frame_of_view, stroke.angle_deg)
    hit = pick_surface_point(model, frame, stroke.from_)
    if hit is None:
        rep.status = "skipped"
        rep.warnings.append(f"{stroke.id}: no surface under {list(stroke.from_)} at {stroke.angle_deg:g} "
                            "degrees; it was skipped")
        return model
    i, u, v, xyz = hit
    delta = np.asarray(stroke.to, float) - np.asarray(stroke.from_, float)
    e = frame.direction
    target = xyz + delta[0] / frame.scale * np.array([e[0], e[1], 0.0]) - delta[1] / frame.scale * np.array([0, 0, 1.0])
    surface, _ = move_points(model.parts[i].surface, [u], [v], [target], energy)
    model = _replace_part(model, i, surface)
    got = frame.project(surface.evaluate([u], [v]))[0]
    rep.initial_px = float(np.linalg.norm(delta))
    rep.residual_px = rep.max_residual_px = float(np.linalg.norm(got - np.asarray(stroke.to)))
    rep.details.update(part=model.parts[i].name, u=float(u), v=float(v))
    return model


def _apply_point3d(model, stroke: Point3DStroke, energy: Energy, rep: StrokeReport, capture_px: float) -> Model:
    scale = model.views[0].frame.scale
    src = np.asarray(stroke.source, float)[None]
    part, u, v, xyz, dist = _nearest_on_model(model, src)
    off_px = float(dist[0] * scale)
    if off_px > capture_px:
        rep.status = "skipped"
        rep.warnings.append(f"{stroke.id}: the source is {off_px:.1f} px from the surface (more than "
                            f"{capture_px:g}); it was skipped")
        return model
    if off_px > 2.0:
        rep.warnings.append(f"{stroke.id}: the source is {off_px:.1f} px from the surface; its nearest "
                            "surface point was moved")
    i = int(part[0])
    surface, _ = move_points(model.parts[i].surface, u, v, [stroke.target], energy)
    model = _replace_part(model, i, surface)
    rep.initial_px = float(np.linalg.norm(xyz[0] - np.asarray(stroke.target)) * scale)
    rep.residual_px = rep.max_residual_px = float(
        np.linalg.norm(surface.evaluate(u, v)[0] - np.asarray(stroke.target)) * scale)
    rep.details.update(part=model.parts[i].name, source_off_px=round(off_px, 4))
    return model


def _apply_curve(model, stroke: CurveStroke, energy: Energy, rep: StrokeReport, capture_px: float,
                 curves: dict) -> Model:
    """§3.2: the 3D curve from the drawings (its depth settled by the surface where the drawings
    leave it open, refinement/curve3d.py step 4), then every ~2 px of it targets its closest surface
    point: up to CURVE_ROUNDS §3.1 solves per part, each on one target per knot span cell
    (_one_per_span), closest points found again between them. Skipped with a warning when the
    drawings give no depth (parallel views) or do not meet (no 3D curve reprojects within 3 px
    RMS onto all of them)."""
    drawings = []
    for d in stroke.drawings:
        frame, _, _ = _frame(model, d.frame_of_view, d.angle_deg)
        drawings.append(CurveDrawing(frame, np.asarray(d.points, float)))
    scale = model.views[0].frame.scale
    z = [(d.frame.baseline_y - p[1]) / d.frame.scale for d in drawings for p in d.points]
    margin = 2 * capture_px / scale
    prior = SurfacePrior([p.surface for p in model.parts], (min(z) - margin, max(z) + margin))
    c3 = curve_from_drawings(drawings, n_ctrl=stroke.n_ctrl, surface=prior)
    curves[stroke.id] = c3
    rep.warnings.extend(f"{stroke.id}: {w}" for w in c3.warnings)
    rep.details["reprojection_px"] = [round(x, 4) for x in c3.residual_px]
    if c3.parallel:
        rep.status = "skipped"
        rep.warnings.append(f"{stroke.id}: with no second direction of view the curve has no depth; "
                            "it was skipped")
        return model
    if max(c3.residual_px) > 3.0:
        rep.status = "skipped"
        rep.warnings.append(f"{stroke.id}: the drawings do not show one curve: the best 3D curve is still "
                            f"{max(c3.residual_px):.1f} px (RMS) off a drawing (a point has the same height "
                            "in every view); it was skipped")
        return model
    if max(c3.max_residual_px) > 3.0:
        rep.warnings.append(f"{stroke.id}: the drawings disagree by up to {max(c3.max_residual_px):.1f} px; "
                            "the 3D curve is their least-squares compromise")
    length_px = float(np.linalg.norm(np.diff(c3.sample(400), axis=0), axis=1).sum() * scale)
    n = int(np.clip(np.ceil(length_px / 2.0), 8, 2000))          # a target every ~2 px
    targets = c3.sample(n)
    # only the parts within reach (the prior's samples tell, to ~1 px) get exact closest points,
    # kept per part so that a round recomputes only the parts it moved
    reach = prior.near(targets, (capture_px + 2.0) / scale)
    per_part = {int(i): closest_points(model.parts[int(i)].surface, targets) for i in reach}

    def nearest():
        """(part (n,), u, v, distance) of the closest point over the reached parts."""
        if not per_part:
            return np.zeros(n, int), np.zeros(n), np.zeros(n), np.full(n, np.inf)
        keys = np.array(list(per_part))
        uu, vv, _, dd = (np.array(a) for a in zip(*(per_part[i] for i in keys)))   # (parts, n) each
        k, cols = np.argmin(dd, axis=0), np.arange(n)
        return keys[k], uu[k, cols], vv[k, cols], dd[k, cols]
    part, u, v, dist = nearest()
    near = dist * scale <= capture_px
    reached = np.minimum(dist, capture_px / scale)             # samples out of reach count as capture_px
    rep.initial_px = float(np.sqrt(np.mean((reached * scale) ** 2)))
    if not near.any():
        rep.status = "skipped"
        rep.warnings.append(f"{stroke.id}: the 3D curve is more than {capture_px:g} px from the surface; "
                            "it was skipped")
        return model
    if not near.all():
        rep.warnings.append(f"{stroke.id}: {int((~near).sum())} of {n} curve samples are more than "
                            f"{capture_px:g} px from the surface and were left out")
    first = part[near], u[near], v[near]
    for _ in range(CURVE_ROUNDS):                # one target per knot span cell a round, farthest first
        pulled = _one_per_span(model, part, u, v, near, dist)
        for i in np.unique(part[pulled]):
            sel = pulled & (part == i)
            surface, _ = move_points(model.parts[int(i)].surface, u[sel], v[sel], targets[sel], energy)
            model = _replace_part(model, int(i), surface)
            per_part[int(i)] = closest_points(surface, targets)
        part, u, v, dist = nearest()
        if dist[near].max() * scale < 0.1:
            break
    at_param = np.array([np.linalg.norm(model.parts[int(i)].surface.evaluate([uu], [vv])[0] - q)
                         for i, uu, vv, q in zip(*first, targets[near])])
    after = np.minimum(dist[near], at_param)     # the grid search can miss a thin new ridge
    rep.residual_px = float(np.sqrt(np.mean((after * scale) ** 2)))
    rep.max_residual_px = float(after.max() * scale)
    rep.details.update(samples=int(near.sum()), parts=[model.parts[i].name for i in sorted(per_part)])
    return model


def _one_per_span(model: Model, part, u, v, use, dist) -> np.ndarray:
    """Which targets (of those where `use`) to pull this round: in each knot span cell (u span,
    v span) of a part the one farthest (dist (k,)) from the surface. A target every 2 px along a
    row of the torso puts two or three on one u span, more than the net has control points there
    (at one v its rows act as one curve): the minimum-norm system is then singular, and its
    solution threw control points 22 000 px away (issue #5). One per span keeps it regular; the
    next round takes the ones still off."""
    key = np.full((len(part), 3), -1, np.int64)
    for i in np.unique(part[use]):
        s = model.parts[int(i)].surface
        sel = use & (part == i)
        key[sel] = np.column_stack([np.full(sel.sum(), i), np.searchsorted(s.knots_u, u[sel], side="right"),
                                    np.searchsorted(s.knots_v, v[sel], side="right")])
    idx = np.flatnonzero(use)
    idx = idx[np.argsort(-dist[idx], kind="stable")]
    keep = np.zeros(len(part), bool)
    keep[idx[np.unique(key[idx], axis=0, return_index=True)[1]]] = True
    return keep


def _drawings(stroke: Stroke) -> tuple:
    """The drawn lines of a stroke whose shape is checked (gesture_problem): a contour stroke
    itself, a curve's drawings; point strokes are drags, not lines."""
    return (stroke,) if isinstance(stroke, ContourStroke) else stroke.drawings if isinstance(stroke, CurveStroke) else ()


@functools.lru_cache(maxsize=64)
def _stroke_curve(points: tuple, closed: bool) -> StrokeCurve:
    """A drawn line's fitted curve, fitted once: the conflict check measures every stroke again,
    a mirrored stroke is the same line, and the GUI's runs see the earlier strokes again (the
    arcs' 20 fits cost 35 ms). A StrokeCurve is not changed once made, but for its own caches."""
    return StrokeCurve(points, closed=closed)


def _contour_target(model, stroke: ContourStroke) -> ContourTarget:
    """The stroke in its view; its matches weighed by the pen's pressure where it has one (a
    mouse stroke, without, weighs 1 everywhere as before)."""
    frame, w, h = _frame(model, stroke.frame_of_view, stroke.angle_deg)
    pressure = stroke.extra.get("pressure")
    weights = StrokeWeights(stroke.points, pressure, stroke.is_closed) \
        if pressure is not None and len(pressure) == len(stroke.points) else None
    return ContourTarget(frame, w, h, _stroke_curve(stroke.points, stroke.is_closed),
                         stroke.capture_px, stroke.id, weights)


def _fill_contour_report(rep: StrokeReport, o) -> None:
    rep.status = o.status
    rep.residual_px, rep.max_residual_px, rep.initial_px = o.residual_px, o.max_residual_px, o.initial_px
    rep.details.update(matched=o.matched, iterations=o.iterations, coverage=round(o.coverage, 4))
    if o.status == "applied" and (o.max_residual_px > POOR_MAX_PX or o.coverage < POOR_COVERAGE):
        rep.warnings.append(f"{rep.id}: the model does not follow the stroke: parts of it are up to "
                            f"{o.max_residual_px:.0f} px off, {100 * o.coverage:.0f} % of it is on the outline "
                            "(redraw it, or check the view's calibration)")
    rep.warnings.extend(f"{rep.id}: {w}" for w in o.warnings)


# ------------------------------------------------------------------ entry points
def view_outline_targets(model: Model, silhouettes: Sequence[np.ndarray], capture_px: float = 16.0,
                         skip_angles: Sequence[float] = ()) -> list[ContourTarget]:
    """The input views' silhouette outlines as closed contour targets (the correction of Fig. 11).
    Views at an angle in skip_angles (or 180 degrees from one) are left out."""
    out = []
    for k, (view, mask) in enumerate(zip(model.views, silhouettes)):
        a = view.frame.angle_deg
        if any(abs((a - s + 90.0) % 180.0 - 90.0) < 1e-6 for s in skip_angles):
            continue
        for j, loop in enumerate(outline_loops(mask)):
            out.append(ContourTarget(view.frame, view.width, view.height, StrokeCurve(loop, closed=True),
                                     capture_px, f"view{k}.{j}"))
    return out


#: a deformed part and its partner's mirror agree to this share of the model's size
MIRROR_TOL = 0.2


def mirrored_stroke(stroke: Stroke, front_deg: float) -> Stroke:
    """The stroke on the other side of the mirror plane facing `front_deg`: the same drawing at
    the mirrored angle (a symmetric model's view there is the same image), or the mirrored
    points of a 3D point stroke."""
    if isinstance(stroke, CurveStroke):
        return replace(stroke, drawings=tuple(replace(d, angle_deg=mirrored_angle(d.angle_deg, front_deg))
                                              for d in stroke.drawings))
    if isinstance(stroke, Point3DStroke):
        return replace(stroke, source=reflected(stroke.source, front_deg), target=reflected(stroke.target, front_deg))
    return replace(stroke, angle_deg=mirrored_angle(stroke.angle_deg, front_deg))


def correct_model(model: Model, silhouettes: Sequence[np.ndarray], settings: RefineSettings | None = None,
                  cancelled: Callable[[], bool] | None = None) -> tuple[Model, dict]:
    """Model correction (paper Fig. 11): every input view's silhouette outline, as contour strokes
    solved together, so that the model projects onto the drawings and not just inside them.
    Returns (model, report) with the outline residual per view."""
    t0 = time.perf_counter()
    st = settings or RefineSettings()
    targets = view_outline_targets(model, silhouettes)
    cs = ContourSettings(capture_px=16.0, max_iterations=min(st.max_iterations, CORRECTION_ROUNDS))
    model2, outcomes = deform_to_contours(model, targets, cs, cancelled=cancelled)
    per_view: dict[str, list] = {}
    for t, o in zip(targets, outcomes):
        per_view.setdefault(t.label.split(".")[0], []).append(o)
    report = {"seconds": round(time.perf_counter() - t0, 4), "views": []}
    for k, (name, outs) in enumerate(per_view.items()):
        vals = [o.residual_px for o in outs if np.isfinite(o.residual_px)]
        report["views"].append({"view": int(name[4:]), "outlines": len(outs),
                                "residual_px": round(float(np.mean(vals)), 4) if vals else None,
                                "initial_px": round(float(np.mean([o.initial_px for o in outs])), 4)})
    return model2, report


def apply_strokes(model: Model, strokes: Sequence[Stroke], settings: RefineSettings | None = None,
                  silhouettes: Sequence[np.ndarray] | None = None,
                  progress: Callable[[str, float], None] | None = None,
                  cancelled: Callable[[], bool] | None = None, conflicts: bool = True,
                  contours: ModelContours | None = None,
                  preview: Callable[[Model], None] | None = None) -> Applied:
    """Apply the enabled strokes in order. Pure: the model is not modified, a new one is returned.

    silhouettes (the input views' masks, optional) let contour strokes hold the other views'
    outlines (RefineSettings.hold_views). A stroke that cannot be applied is reported and
    skipped; nothing raises for geometric reasons, and no NaN is ever produced. After all strokes
    (unless conflicts=False: the pipeline checks the whole stroke list itself), stroke_conflicts
    measures each one's residual again on the final model: one that a later stroke undid by more
    than a pixel gets a warning naming the conflict (and details["final_residual_px"]).
    contours: the Applied.contours of an earlier call on a model with the same parts (used only if
    made with these settings): its grids and generators of the parts whose surfaces are the
    model's are reused. It is changed: do not share it between calls running at the same time.
    preview(model), if given, is called after each solve round of the last stroke when that is a
    contour stroke, with the whole model as the round left it (deform_to_contours' on_round).
    """
    st = settings or RefineSettings()
    energy = Energy(st.energy, damping=SMOOTH_DAMPING if st.energy != "minimal" else MINIMAL.damping)
    reports: list[StrokeReport] = []
    curves: dict[str, Curve3D] = {}
    state = contours if contours is not None and contours.settings == contour_settings(st) \
        and len(contours.grids) == len(model.parts) else None
    for n, stroke in enumerate(strokes):
        if cancelled is not None and cancelled():
            break
        if progress is not None:
            progress("strokes", n / max(len(strokes), 1))
        rep = StrokeReport(stroke.id, stroke.kind, "applied")
        reports.append(rep)
        if not stroke.enabled:
            rep.status = "disabled"
            continue
        t0 = time.perf_counter()
        problem = next(filter(None, (gesture_problem(d.points) for d in _drawings(stroke))), None)
        if problem is not None:
            rep.status = "skipped"
            rep.warnings.append(f"{stroke.id}: {problem}; it was skipped")
            continue
        try:
            mirror = st.mirror_front_deg is not None and stroke.extra.get("mirror", True) is not False
            if isinstance(stroke, ContourStroke):                # both sides in one solve
                group = [_contour_target(model, stroke)]
                if mirror:
                    group.append(_contour_target(model, mirrored_stroke(stroke, st.mirror_front_deg)))
                own = len(group)
                if st.hold_views and silhouettes is not None:
                    group += view_outline_targets(model, silhouettes, 16.0, [stroke.angle_deg])
                state = state or ModelContours(model, contour_settings(st))
                model, outs = deform_to_contours(model, group, contour_settings(st), state=state,
                                                 cancelled=cancelled, hold=len(group) - own,
                                                 on_round=preview if n == len(strokes) - 1 else None)
                _fill_contour_report(rep, outs[0])
            else:
                for one in [stroke] + ([mirrored_stroke(stroke, st.mirror_front_deg)] if mirror else []):
                    report = rep if one is stroke else StrokeReport(stroke.id, stroke.kind, "applied")
                    if isinstance(one, CurveStroke):
                        model = _apply_curve(model, one, energy, report, max(st.capture_px, 48.0),
                                             curves if one is stroke else {})
                    elif isinstance(one, PointStroke):
                        model = _apply_point(model, one, energy, report)
                    else:
                        model = _apply_point3d(model, one, energy, report, max(st.capture_px, 48.0))
                    rep.warnings += report.warnings if one is not stroke else []
            if mirror:
                model = replace(model, parts=tuple(symmetrize(list(model.parts), st.mirror_front_deg,
                                                              st.mirror_samples, MIRROR_TOL)[0]))
                if state is not None:
                    state.sync(model)
        except ValueError as exc:                      # a degenerate stroke: report, keep going
            rep.status = "skipped"
            rep.warnings.append(f"{stroke.id}: {exc}")
        rep.seconds = time.perf_counter() - t0
    warnings = [w for r in reports for w in r.warnings]
    if conflicts:
        for c in stroke_conflicts(model, strokes, [r.to_dict() for r in reports], st, curves, state):
            rep = next(r for r in reports if r.id == c.id)
            rep.warnings.append(c.message)
            rep.details["final_residual_px"] = round(c.final_px, 4)
            warnings.append(c.message)
    if state is not None:
        state.sync(model)                     # a curve or point stroke after the last contour one
    return Applied(model, reports, curves, warnings, state)


@dataclass(frozen=True)
class Conflict:
    """A stroke that a later one undid: its residual right after it was applied, and on the final
    model (pixels of the stroke's view)."""

    id: str
    residual_px: float
    final_px: float

    @property
    def message(self) -> str:
        return (f"{self.id}: a later stroke conflicts with it: its residual went from "
                f"{self.residual_px:.2f} px to {self.final_px:.2f} px")


def stroke_conflicts(model: Model, strokes: Sequence[Stroke], reports: Sequence[dict],
                     settings: RefineSettings | None = None, curves: dict | None = None,
                     state: ModelContours | None = None) -> list[Conflict]:
    """The strokes that the final `model` no longer meets: each applied stroke's residual measured
    again on it, more than 1 px worse than right after the stroke was applied (a later stroke
    undid it). strokes: all of them, in order; reports: one per stroke, the StrokeReport.to_dict()
    made when it was applied (its status, residual_px and details); curves: the curve strokes' 3D
    curves by id (Applied.curves). The GUI, which solves only the strokes added since its
    remembered model, and the CLI, which solves them all, check the same list, so they warn alike.
    A lone applied stroke cannot be undone: nothing is measured. Never raises, never NaN."""
    by_id = {r["id"]: r for r in reports}
    applied = [(s, by_id[s.id]) for s in strokes if s.id in by_id and by_id[s.id]["status"] == "applied"
               and by_id[s.id].get("residual_px") is not None]
    if len(applied) < 2:
        return []
    st = settings or RefineSettings()
    scale = model.views[0].frame.scale
    names = [p.name for p in model.parts]
    contour = [s for s, _ in applied if isinstance(s, ContourStroke)]
    if contour:
        # one match round for all of them (no solve): strokes in one view share its outline points;
        # a stroke that no outline point reaches now is not measured
        state = state or ModelContours(model, contour_settings(st))
        _, outs = deform_to_contours(model, [_contour_target(model, s) for s in contour],
                                     replace(contour_settings(st), max_iterations=0), state=state)
        contour_now = {s.id: o.residual_px if o.matched else None for s, o in zip(contour, outs)}
    out = []
    for s, rep in applied:
        now = None
        if isinstance(s, Point3DStroke):
            # the same surface point: the one nearest where the target is now expected
            now = float(_nearest_on_model(model, np.asarray(s.target, float)[None])[4][0] * scale)
        elif isinstance(s, PointStroke):
            frame, _, _ = _frame(model, s.frame_of_view, s.angle_deg)
            surface = model.parts[names.index(rep["part"])].surface
            got = frame.project(surface.evaluate([rep["u"]], [rep["v"]]))[0]
            now = float(np.linalg.norm(got - np.asarray(s.to)))
        elif isinstance(s, CurveStroke) and curves and s.id in curves:
            targets = curves[s.id].sample(max(rep.get("samples", 8), 8))
            dist = np.min([closest_points(model.parts[names.index(n)].surface, targets)[3]
                           for n in rep.get("parts", names)], axis=0)
            near = dist * scale <= 2 * max(st.capture_px, 48.0)
            now = float(np.sqrt(np.mean((dist[near] * scale) ** 2))) if near.any() else None
        elif isinstance(s, ContourStroke):
            now = contour_now[s.id]
        if now is not None and np.isfinite(now) and now > rep["residual_px"] + 1.0:
            out.append(Conflict(s.id, float(rep["residual_px"]), now))
    return out
