"""The reconstruction pipeline as the CLI and the GUI's worker run it: project in, model and report out.

`run(request)` works from an immutable `RebuildRequest` (a project snapshot plus settings), reports
each stage through `progress(stage, fraction)`, and stops early with `Cancelled` when `cancelled()`
turns true, so a newer edit in the GUI can supersede an older job.

For the GUI's interactive rebuilds two things are remembered between runs: the base reconstruction
(hull, sections, parts) of the last inputs, and the refined models of the last stroke lists, so a
stroke added to the end is the only one solved (`RebuildRequest.report=False` also leaves the
per-view IoU and the strokes' conflict check to `complete_report`, run after the model is on
screen). `run(request, preview=...)` also hands out the model after each solve round of the last
stroke, for a first look while a large stroke's later rounds run.
"""
from __future__ import annotations

import hashlib
import json
import math
import threading
import time
from collections import OrderedDict
from dataclasses import asdict, dataclass, field, replace
from functools import lru_cache
from pathlib import Path
from typing import Callable

import cv2
import numpy as np

from toonstudio import __version__
from toonstudio.core.atomic import OutputFolder
from toonstudio.core.files import describe_unusable
from toonstudio.core.frame import ViewFrame
from toonstudio.reconstruction.images import ImageError, decode_image, read_image_bytes
from toonstudio.core.mesh import model_meshes
from toonstudio.core.model import Model, ModelView, part_colors
from toonstudio.reconstruction.raster import ModelRaster, iou
from toonstudio.reconstruction.build import ReconstructionSettings, reconstruct_parts
from toonstudio.reconstruction.silhouette import silhouette_mask
from toonstudio.reconstruction.part_edits import LoftGrid, apply_part_edits, part_edits_of
from toonstudio.reconstruction.calibration import PARAMETERS, CalibrationBounds, calibrate_frames, propose_angles
from toonstudio.reconstruction.consistency import consistency_report, unexplained_total, view_consistency
from toonstudio.reconstruction.symmetry import detect_front_angle, with_mirrored_views
from toonstudio.refinement.strokes import RefineSettings, refine_settings_of, strokes_of
from toonstudio.io.gltf import glb_bytes
from toonstudio.io.model_json import model_json
from toonstudio.io.obj import mtl_text, obj_text
from toonstudio.io.project import Project

Progress = Callable[[str, float], None]


class Cancelled(Exception):
    """The job was superseded; its result would be stale."""


class ViewError(ValueError):
    """A view's drawing cannot be used. The message names the view and its file."""


class BudgetError(ValueError):
    """The work a run would take is over the budget; the message names what and how to go on."""


#: the work a run may take unless it is asked to go over (#17.4): estimated seconds, estimated bytes
BUDGET_S = 60.0
BUDGET_BYTES = 2 << 30


def work_estimate(settings: ReconstructionSettings, view0_rows: int, strokes=()) -> list[tuple[str, float, float]]:
    """(what, seconds, bytes): rough estimates of the steps whose cost the settings and strokes set,
    fitted to runs on the bundled sample (2 shared cores; docs/reliability.md). The sections take
    0.1 s for 512 slices of 400 samples and grow as slices x samples^1.3 (20000 samples: 17 s,
    1.8 GB); a curve stroke's solve grows as n_ctrl^2 (160: 83 s)."""
    slices = view0_rows / settings.slice_step_px
    samples = settings.section_samples
    out = [(f"the sections (slice_step_px {settings.slice_step_px:g}, section_samples {samples}, "
            f"section_ctrl {settings.section_ctrl})",
            0.1 * slices / 512 * (samples / 400) ** 1.3, 180.0 * slices * samples)]
    for s in strokes:
        if getattr(s, "kind", "") == "curve" and s.enabled and s.n_ctrl is not None:
            out.append((f"curve stroke {s.id} (n_ctrl {s.n_ctrl})", 3.3e-3 * s.n_ctrl ** 2, 0.0))
    return out


def check_budget(estimates: list[tuple[str, float, float]]) -> None:
    """Raise BudgetError if the estimated work is over BUDGET_S seconds or BUDGET_BYTES in all."""
    seconds, size = sum(e[1] for e in estimates), max(e[2] for e in estimates)
    if seconds <= BUDGET_S and size <= BUDGET_BYTES:
        return
    what, s, b = max(estimates, key=lambda e: max(e[1] / BUDGET_S, e[2] / BUDGET_BYTES))
    memory = f" and {b / 2 ** 30:.1f} GB" if b else ""
    raise BudgetError(f"{what} would take about {s:.0f} s{memory}, over the budget of "
                      f"{BUDGET_S:g} s and {BUDGET_BYTES / 2 ** 30:g} GB; use smaller settings, or run with "
                      "--no-budget to go ahead")


def check_point_drags(strokes, silhouettes, scale: float) -> None:
    """Raise ViewError for a point stroke dragged farther than its view's diagonal, or a 3D point
    stroke moved farther than that of views[0] (scale: its pixels per world unit): the surface
    would be pulled off the picture (a drag of 1e6 px wrote a 166 MB OBJ)."""
    for s in strokes:
        kind = getattr(s, "kind", "")
        if kind in ("point", "point3d") and s.enabled:
            view = s.frame_of_view if kind == "point" else 0
            h, w = silhouettes[view].shape
            drag = math.dist(s.from_, s.to) if kind == "point" else math.dist(s.source, s.target) * scale
            diagonal = math.hypot(w, h)
            if drag > diagonal:
                raise ViewError(f"strokes: {s.id}: drags the surface {drag:.0f} px, farther than the diagonal of "
                                f"views[{view}] ({diagonal:.0f} px)")


@dataclass(frozen=True)
class RebuildRequest:
    project: Project
    settings: ReconstructionSettings = field(default_factory=ReconstructionSettings)
    refine: RefineSettings | None = None      # strokes and correction; None: the project's own
    #: True: the whole report now (the CLI). False (the GUI): the model as soon as it is made,
    #: starting from the remembered model of the longest known prefix of the stroke list; the
    #: per-view IoU is left to `complete_report`
    report: bool = True
    #: False: no work_estimate check (reconstruct --no-budget)
    budget: bool = True


@dataclass(frozen=True)
class Reconstruction:
    model: Model
    report: dict
    silhouettes: tuple[np.ndarray, ...]
    curves: dict = field(default_factory=dict)    # curve strokes' 3D curves (refinement.curve3d.Curve3D) by id
    strokes: tuple = ()                           # the strokes (refinement.strokes) the model was refined by
    refine: RefineSettings | None = None          # and their settings, for complete_report's conflict check
    contours_key: tuple | None = None             # where the refinement left its contour solver state (_CONTOURS)
    consistency: tuple = ()                       # per view, what the other views carve away (complete_report)


@lru_cache(maxsize=64)
def _cached_silhouette(path: str, mtime_ns: int, size: int, gap_px: float) -> tuple[np.ndarray, str]:
    data = read_image_bytes(path)
    mask = silhouette_mask(decode_image(path, data), gap_px=gap_px)
    mask.setflags(write=False)
    return mask, hashlib.sha256(data).hexdigest()


def check_views(project: Project) -> None:
    """Raise ViewError unless the project has the views a reconstruction needs: two or more,
    not all parallel."""
    if len(project.views) < 2:
        raise ViewError(f"views: at least 2 views are needed, the project has {len(project.views)}")
    problem = parallel_views_problem(frames_of(project))
    if problem:
        raise ViewError(f"views: {problem}")


def view_silhouette(project: Project, index: int, gap_px: float, part: str | None = None) -> tuple[np.ndarray, str]:
    """(silhouette (H, W) bool, sha256 of the file) of view `index`, or of its drawing of `part`;
    cached while the file is unchanged."""
    path = project.image_path(index, part)
    label = f"views[{index}]{'' if part is None else '.parts.' + part} ({path})"
    try:
        stat = path.stat()
    except OSError:
        raise ViewError(f"{label}: {describe_unusable(path) or 'cannot read'}: {path}") from None
    try:
        return _cached_silhouette(str(path), stat.st_mtime_ns, stat.st_size, float(gap_px))
    except ImageError as exc:
        raise ViewError(f"{label}: {exc.reason}") from None
    except ValueError as exc:
        raise ViewError(f"{label}: {exc}") from None
    except OSError as exc:                      # unreadable, or a name too long for the system
        raise ViewError(f"{label}: cannot read the image: {exc.strerror or exc}") from None


def frames_of(project: Project) -> list[ViewFrame]:
    return [ViewFrame(v.angle_deg, v.axis_x, v.baseline_y, v.scale) for v in project.views]


def opposite_view_notes(frames: list[ViewFrame]) -> list[str]:
    """Notes on views 180 degrees apart: their silhouettes are mirror images, so the second
    narrows the hull no further (it only checks the drawings against each other)."""
    notes = []
    for i, a in enumerate(frames):
        for j in range(i + 1, len(frames)):
            gap = (frames[j].angle_deg - a.angle_deg) % 360.0
            if abs(gap - 180.0) < 0.5:
                notes.append(f"views[{i}] ({a.angle_deg:g} deg) and views[{j}] ({frames[j].angle_deg:g} deg) "
                             "are 180 degrees apart: they carry the same silhouette information, mirrored.")
    return notes


def parallel_views_problem(frames: list[ViewFrame]) -> str | None:
    """Why views that all look along the same line (angles only 0 or 180 degrees apart) are
    refused: their silhouettes bound the hull across that line only, so the model would have no
    depth (the sample at 0 and 180 degrees: 30 s, a 370 MB OBJ 131 units deep)."""
    angles = [f.angle_deg for f in frames]
    gaps = [(a - angles[0]) % 180.0 for a in angles[1:]]
    if any(min(g, 180.0 - g) >= 0.5 for g in gaps):
        return None
    listed = ", ".join(f"{a:g}" for a in angles)
    return (f"all views ({listed} deg) are parallel, so nothing bounds the model along their line of sight "
            "and it would have no depth; set one view to another angle (e.g. 90 deg)")


_BASE_CACHE: OrderedDict = OrderedDict()
_BASE_LOCK = threading.Lock()


def _base_parts(key, silhouettes, frames, settings, stage, part_drawings=None):
    """build_parts, remembered for the last 4 inputs (key: frames, drawings, settings): an edit that
    only changes the strokes, as the GUI's stroke tools make, reuses the hull, sections and parts.
    Parts are values (apply_strokes returns new ones; nothing may modify a cached part)."""
    with _BASE_LOCK:
        hit = _BASE_CACHE.get(key)
        if hit is not None:
            _BASE_CACHE.move_to_end(key)
    if hit is not None:
        stage("surfaces", 1.0)
        return list(hit), {"base_cached": 0.0}
    parts, timings = reconstruct_parts(silhouettes, frames, settings, stage, part_drawings)
    with _BASE_LOCK:
        _BASE_CACHE[key] = tuple(parts)
        while len(_BASE_CACHE) > 4:
            _BASE_CACHE.popitem(last=False)
    return parts, timings


def resolve_symmetry(settings: ReconstructionSettings, silhouettes, frames) -> tuple[ReconstructionSettings, dict]:
    """Settings with `symmetry` "auto" replaced by the front angle the drawings agree with (or
    None when they are not symmetric: `symmetry.detect_front_angle`), and what the report says
    of it ({} when symmetry is off)."""
    if settings.symmetry is None:
        return settings, {}
    if settings.symmetry != "auto":
        return settings, {"source": "setting", "front_angle_deg": settings.symmetry, "used": True}
    found = detect_front_angle(silhouettes, frames)
    front = found.front_deg if found.accepted else None
    return replace(settings, symmetry=front), {"source": "auto", "front_angle_deg": round(found.front_deg, 2),
                                               "misfit": round(found.misfit, 4), "used": found.accepted,
                                               "found": found.describe()}


def run(request: RebuildRequest, progress: Progress | None = None,
        cancelled: Callable[[], bool] | None = None,
        preview: Callable[[Model], None] | None = None) -> Reconstruction:
    """Reconstruct the project's character. Raises ViewError, HullError or Cancelled.
    preview(model): called after each solve round of the last stroke, when it is a contour
    stroke that this run solves (apply_strokes' preview)."""
    project, settings = request.project, request.settings
    report_progress = progress or (lambda stage, fraction: None)
    timings: dict[str, float] = {}

    def stage(name: str, fraction: float) -> None:
        if cancelled is not None and cancelled():
            raise Cancelled()
        report_progress(name, fraction)

    check_views(project)
    t0 = time.perf_counter()
    silhouettes, hashes = [], []
    for i in range(len(project.views)):
        stage("silhouettes", i / len(project.views))
        mask, digest = view_silhouette(project, i, settings.gap_px)
        silhouettes.append(mask)
        hashes.append(digest)
    part_drawings = {}
    for name in project.part_names:             # a view without the part bounds it by the figure
        masks = [view_silhouette(project, i, settings.gap_px, name) if name in v.parts else (silhouettes[i], "")
                 for i, v in enumerate(project.views)]
        part_drawings[name] = [m for m, _ in masks]
        hashes += [h for _, h in masks]
    timings["silhouettes"] = time.perf_counter() - t0
    strokes = strokes_of(project)                # parsed once a run (the arcs' 8000 points: 20 ms)
    check_point_drags(strokes, silhouettes, project.views[0].scale)
    if request.budget:
        check_budget(work_estimate(settings, silhouettes[0].shape[0], strokes))

    frames = frames_of(project)
    settings, symmetry = resolve_symmetry(settings, silhouettes, frames)
    base_key = (tuple(frames), tuple(hashes), tuple(m.shape for m in silhouettes), settings)
    parts, part_timings = _base_parts(base_key, silhouettes, frames, settings, stage, part_drawings)
    timings.update(part_timings)
    edits = part_edits_of(project)              # the artist's renames, merges and splits, in order
    edited = []
    if edits:
        t = time.perf_counter()
        parts, edited = apply_part_edits(parts, edits, LoftGrid.of(settings, frames[0].scale))
        timings["part_edits"] = time.perf_counter() - t
    edit_warnings = [e["warning"] for e in edited if "warning" in e]

    stage("report", 0.0)
    views = tuple(ModelView(f, m.shape[1], m.shape[0], v.image, h)
                  for f, m, v, h in zip(frames, silhouettes, project.views, hashes))
    provenance = {"toonstudio": __version__, "settings": asdict(settings),
                  "inputs": [{"image": v.image, "sha256": h} for v, h in zip(project.views, hashes)]}
    if edits:                                   # also keys the refined models (_refine's root)
        provenance["part_edits"] = [e.to_dict() for e in edits]
    model = Model(project.name, tuple(parts), views, provenance)
    model, refined = _refine(model, base_key, project, strokes, request, silhouettes, stage, report_progress,
                             cancelled, timings, preview)
    report = {
        "toonstudio": __version__,
        "project": project.name,
        "timings_s": {k: round(v, 4) for k, v in timings.items()},
        "total_s": round(sum(timings.values()), 4),
        "parts": len(parts),
        "surfaces": len(parts),
        "control_points": model.control_point_count,
        "warnings": list(edit_warnings),   # problems with the model as a whole, shown by the GUI
        "notes": opposite_view_notes(frames) + edit_warnings + refined.get("warnings", []),
    }
    if edited:
        report["part_edits"] = edited
    if symmetry:
        report["symmetry"] = symmetry
        if symmetry["source"] == "auto":
            report["notes"].append("symmetry auto: " + symmetry["found"])
    for key in ("correction", "strokes", "strokes_reused"):
        if key in refined:
            report[key] = refined[key]
    result = Reconstruction(model, report, tuple(silhouettes), refined.get("curves", {}),
                            refined.get("stroke_list", ()), refined.get("refine"), refined.get("contours_key"))
    return complete_report(result, cancelled) if request.report else result


def complete_report(result: Reconstruction, cancelled: Callable[[], bool] | None = None) -> Reconstruction:
    """The result with the report's per-view IoU (report["views"]): the model's silhouette in each
    input view against that view's drawing, and the strokes' conflict warnings (refinement.apply's
    stroke_conflicts over all of them: 0.1 to 0.2 s on the sample and spot, too slow for the
    interactive model step). The same model object; raises Cancelled."""
    t = time.perf_counter()
    model, report = result.model, dict(result.report)
    if result.strokes:
        _add_conflicts(result, report)
        report["timings_s"] = dict(report["timings_s"], conflicts=round(time.perf_counter() - t, 4))
        t = time.perf_counter()
    refined = "strokes" in report or "correction" in report
    raster = _DeformedRaster(model) if refined else ModelRaster(model)
    view_iou = []
    for i, (view, m) in enumerate(zip(model.views, result.silhouettes)):
        if cancelled is not None and cancelled():
            raise Cancelled()
        rendered = raster.mask(view.frame, m.shape[1], m.shape[0])
        view_iou.append({"view": i, "image": view.image, "angle_deg": view.frame.angle_deg,
                         "iou": round(iou(rendered, m), 5)})
    timings = dict(report["timings_s"], report=round(time.perf_counter() - t, 4))
    report.update(timings_s=timings, total_s=round(sum(timings.values()), 4), views=view_iou)
    poor = mismatch_warnings(view_iou)
    t = time.perf_counter()
    consistency = _consistency(model, result.silhouettes, report.get("symmetry"))
    report["consistency"] = consistency_report(consistency, list(result.silhouettes),
                                               [v.frame for v in model.views], [v.image for v in model.views])
    poor += report["consistency"]["warnings"]
    robust = {k: model.provenance.get("settings", {}).get(k, 0) for k in ("hull_tolerance_px", "hull_vote")}
    if any(robust.values()):
        # what the robust hull changed: each drawing's share the exact hull carves away, against
        # how well the model made with the robust hull matches it
        report["robust_hull"] = dict(robust, views=[
            {"view": c.view, "carved_by_exact_hull": round(c.fraction, 5), "model_iou": v["iou"]}
            for c, v in zip(consistency, view_iou)])
    report.update(warnings=report["warnings"] + poor, notes=report["notes"] + poor,
                  timings_s=dict(report["timings_s"], consistency=round(time.perf_counter() - t, 4)))
    report["total_s"] = round(sum(report["timings_s"].values()), 4)
    return replace(result, report=report, consistency=tuple(consistency))


def _consistency(model: Model, silhouettes, symmetry: dict | None) -> list:
    """What each input view drew that the others carve away (reconstruction.consistency); with
    symmetry in use, the mirrored views carve too."""
    frames = [v.frame for v in model.views]
    extra = ([], [])
    if symmetry and symmetry["used"]:
        sils, out = with_mirrored_views(list(silhouettes), frames, symmetry["front_angle_deg"])
        extra = (sils[len(frames):], out[len(frames):])
    return view_consistency(list(silhouettes), frames, extra)


#: an input view the model matches worse than this (IoU) is reported: the model's outline normally
#: matches its drawings at 0.986 to 0.999 (docs/accuracy.md)
MISMATCH_IOU = 0.9


def mismatch_warnings(view_iou: list[dict]) -> list[str]:
    """Warnings for the input views the model matches at an IoU under MISMATCH_IOU: drawings of
    different characters or poses, a calibration (axis_x, baseline_y, scale, angle) that is off,
    or a silhouette that is not the figure (line art on a transparent ground reads as its ink)."""
    return [f"views[{v['view']}] ({v['image']}, {v['angle_deg']:g} deg): the model matches this drawing at "
            f"IoU {v['iou']:.2f} only; check that the views show the same figure, its calibration (axis_x, "
            "baseline_y, scale, angle_deg) and its silhouette" for v in view_iou if v["iou"] < MISMATCH_IOU]


def _add_conflicts(result: Reconstruction, report: dict) -> None:
    """Into report (a copy of result.report): each stroke undone by a later one gets the conflict's
    warning and its final_residual_px, and the warning goes into the notes (once)."""
    from toonstudio.refinement.apply import stroke_conflicts

    # the refinement's contour solver state, taken out while in use: its grids and generators of
    # the parts the last solve left alone are not made and searched again
    state = _take_contours(result.contours_key)
    found = {c.id: c for c in stroke_conflicts(result.model, result.strokes, report["strokes"],
                                               result.refine, result.curves, state)}
    _keep_contours(result.contours_key, state)
    new = [c.message for c in found.values() if c.message not in report["notes"]]
    report["notes"] = report["notes"] + new
    report["strokes"] = [r if r["id"] not in found or found[r["id"]].message in r["warnings"] else
                         dict(r, warnings=r["warnings"] + [found[r["id"]].message],
                              final_residual_px=round(found[r["id"]].final_px, 4))
                         for r in report["strokes"]]


class _DeformedRaster:
    """CPU silhouettes of a deformed model (its sections need not be horizontal any more)."""

    def __init__(self, model):
        from toonstudio.refinement.contour_deform import ModelContours, ContourSettings
        self._state = ModelContours(model, ContourSettings(sections_per_row=2))

    def mask(self, frame, width, height):
        return self._state.mask(frame, width, height).astype(np.uint8) * 255


@dataclass(frozen=True)
class _Refined:
    """A refined model and what made it: the strokes' reports (dicts), warnings, 3D curves."""

    model: Model
    reports: tuple = ()
    warnings: tuple = ()
    curves: dict = field(default_factory=dict)
    correction: dict | None = None


_REFINED_CACHE: OrderedDict = OrderedDict()
REFINED_KEPT = 8


def _refined_get(key) -> _Refined | None:
    with _BASE_LOCK:
        hit = _REFINED_CACHE.get(key)
        if hit is not None:
            _REFINED_CACHE.move_to_end(key)
        return hit


def _refined_put(key, value: _Refined) -> None:
    with _BASE_LOCK:
        _REFINED_CACHE[key] = value
        while len(_REFINED_CACHE) > REFINED_KEPT:
            _REFINED_CACHE.popitem(last=False)


_CONTOURS: OrderedDict = OrderedDict()     # refinement root -> the contour solver's last state there


def _take_contours(root):
    """The contour solver state the last run on this reconstruction left (at whichever model it
    made; `apply_strokes` syncs it to the one it starts from), taken out so that no other run
    changes it meanwhile; None if there is none."""
    with _BASE_LOCK:
        return _CONTOURS.pop(root, None)


def _keep_contours(root, state) -> None:
    if state is None:
        return
    with _BASE_LOCK:
        _CONTOURS[root] = state
        while len(_CONTOURS) > REFINED_KEPT:
            _CONTOURS.popitem(last=False)


def _stroke_key(stroke) -> tuple:
    """A stroke, exactly, as a key of the remembered models: its fields as JSON, but its drawn
    points as their float64 bytes (as text they cost 1 us a number: 20 ms for the arcs' 8000
    points, at every run)."""
    d = stroke.to_dict()
    lines = [d.pop("points")] if "points" in d else [x.pop("points") for x in d.get("drawings", ())]
    return (json.dumps(d, sort_keys=True),) + tuple(np.array(p, float).tobytes() for p in lines)


def _refine(model, base_key, project, strokes, request, silhouettes, stage, progress, cancelled, timings,
            preview=None):
    """The refinement stage: the model correction (if set), then the enabled strokes in order.

    Every refined model is remembered under (its inputs, the strokes so far). An interactive
    request (report=False) starts from the longest remembered prefix of its stroke list and solves
    only the strokes after it: strokes are applied one after the other, each to the model the
    earlier ones made, so this is the model a full run makes. The conflict check (a later stroke
    undoing an earlier one) is complete_report's, on the final model over the whole stroke list,
    so the GUI and the CLI warn alike; remembered reports stay as their strokes were solved."""
    refine = request.refine or refine_settings_of(project)
    symmetry = base_key[3].symmetry                 # the resolved reconstruction settings'
    if symmetry is not None:
        refine = replace(refine, mirror_front_deg=symmetry, mirror_samples=base_key[3].section_samples)
    if not refine.correct and not strokes:
        return model, {}
    from toonstudio.refinement.apply import apply_strokes, correct_model   # the solvers need scipy (0.5 s)

    root = (base_key, refine, model.name, model.views, json.dumps(model.provenance, sort_keys=True))
    ids = [_stroke_key(s) for s in strokes]
    done, k = None, 0
    if not request.report:
        k = next((n for n in range(len(strokes), -1, -1) if _refined_get((root, tuple(ids[:n])))), 0)
        done = _refined_get((root, tuple(ids[:k])))
    if done is None:
        correction = None
        if refine.correct:
            stage("correction", 0.0)
            t = time.perf_counter()
            model, correction = correct_model(model, silhouettes, refine, cancelled)
            timings["correction"] = time.perf_counter() - t
        done = _Refined(model, correction=correction)
        _refined_put((root, ()), done)
    if k < len(strokes):
        stage("strokes", 0.0)
        t = time.perf_counter()
        # the solver's grids and generators of the parts that the last run's strokes and these
        # leave alone are not searched again
        applied = apply_strokes(done.model, strokes[k:], refine, silhouettes, progress, cancelled,
                                conflicts=False, contours=_take_contours(root), preview=preview)
        if cancelled is not None and cancelled():
            raise Cancelled()                 # the strokes after the last one it solved are missing
        _keep_contours(root, applied.contours)
        done = _Refined(applied.model, done.reports + tuple(r.to_dict() for r in applied.reports),
                        done.warnings + tuple(applied.warnings), {**done.curves, **applied.curves},
                        done.correction)
        _refined_put((root, tuple(ids)), done)
        timings["strokes"] = time.perf_counter() - t
    stage("report", 0.0)
    out: dict = {"warnings": list(done.warnings), "curves": done.curves, "stroke_list": strokes,
                 "refine": refine, "contours_key": root}
    if done.correction is not None:
        out["correction"] = done.correction
    if strokes:
        out["strokes"] = [dict(r) for r in done.reports]
    if k:
        out["strokes_reused"] = k
    return done.model, out


CALIBRATED = ("angle_deg", "axis_x", "baseline_y", "scale")


#: the share of the drawn pixels a calibration must explain more before it moves any view. Below
#: it the drawings already agree to their pixels' rounding, and the misfit is flat: spot drawn
#: exactly at -40, 0 and 40 degrees has 0.001 % unexplained, and moving views 1 and 2 by 7 to 10 px
#: explained it, but the held-out IoU fell from 0.941 to 0.916. (The sample's calibration explains
#: 0.06 % more.)
MIN_CALIBRATION_GAIN = 1e-4


def calibrate_project(project: Project, only: tuple[str, ...] = tuple(PARAMETERS),
                      bounds: CalibrationBounds = CalibrationBounds(),
                      progress: Callable[[float], None] | None = None, propose: bool = False) -> tuple[Project, dict]:
    """The project with its views' frames calibrated (reconstruction.calibration: view 0 kept),
    the old values kept in `calibration_history`, and what changed: {"views": [{view, image, old,
    new}], "unexplained_before", "unexplained_after"} (the drawn pixels the hull leaves out).
    propose: the angles proposed from the drawings in their order instead (`propose_angles`: the
    ones given are not read), for drawings that come without them."""
    if len(project.views) < 2:
        raise ViewError(f"views: at least 2 views are needed, the project has {len(project.views)}")
    history = project.extra.get("calibration_history", [])
    if not isinstance(history, list):
        raise ViewError(f"calibration_history: expected a list, got {type(history).__name__}")
    silhouettes = [view_silhouette(project, i, project.settings.gap_px)[0] for i in range(len(project.views))]
    frames = frames_of(project)
    if propose:
        angles, _ = propose_angles(silhouettes, frames, progress)
        new = [replace(f, angle_deg=a) for f, a in zip(frames, angles)]
        before, after = unexplained_total(silhouettes, frames), unexplained_total(silhouettes, new)
    else:
        check_views(project)
        new, before, after = calibrate_frames(silhouettes, frames, only, bounds, progress)
        if before - after < MIN_CALIBRATION_GAIN:   # they agree already: a flat misfit's moves are arbitrary
            new, after = frames, before
    rows, out = [], project
    for i, (v, old_f, new_f) in enumerate(zip(project.views, frames, new)):
        old_values = {k: getattr(old_f, k) for k in CALIBRATED}
        new_values = {k: (getattr(new_f, k) if getattr(new_f, k) == getattr(old_f, k)   # unmoved: as it was
                          else float(f"{getattr(new_f, k):.6g}") if k == "scale" else round(getattr(new_f, k), 2))
                      for k in CALIBRATED}                                 # 0.01 deg or px is far below the error
        rows.append({"view": i, "image": v.image, "old": old_values, "new": new_values})
        out = out.with_view(i, **new_values)
    history = history + [
        {"views": [dict(r["old"], view=r["view"]) for r in rows], "unexplained": round(before, 5)}]
    out = replace(out, extra=dict(out.extra, calibration_history=history))
    return out, {"views": rows, "unexplained_before": round(before, 5), "unexplained_after": round(after, 5)}


def consistency_png(silhouette: np.ndarray, unexplained: np.ndarray) -> bytes:
    """A view's consistency image, PNG: its silhouette in grey on white, the pixels the other
    views carve away in red."""
    grey = np.where(silhouette, np.uint8(190), np.uint8(255))
    blue_green = np.where(unexplained, np.uint8(0), grey)
    img = cv2.merge((blue_green, blue_green, np.where(unexplained, np.uint8(255), grey)))    # BGR
    # rows of flat colour need no PNG filter: spot's images encode in 3.5 ms, not 4.5, to 6 KB, not 9
    return cv2.imencode(".png", img, [cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_NONE])[1].tobytes()


def save_reconstruction(result: Reconstruction, out: OutputFolder,
                        more: dict[str, bytes] | None = None) -> dict[str, Path]:
    """Write model.json, model.glb, model.obj (and its model.mtl), report.json, each view's
    consistency_<view>.png and `more` ({name: bytes}) into `out`, an entered OutputFolder
    (core.atomic).

    Everything is encoded before the first write, and the files are swapped in as one set: an
    error or a kill leaves the old set as it was, never half a model or files of two runs.
    """
    # model.obj keeps world coordinates, z up, as the shared benchmark's normals.py reads it
    # (`toonstudio export --format obj` turns it y-up for Blender and Maya by default).
    # Exported meshes are tessellated for a third of the drawings' scale: chords within about
    # 0.75 px of the drawings (render meshes keep 0.25 px), fine enough that their vertex normals
    # measure the surface's (coarser, normals.py measured the triangles: spot 16.5 -> 16.9 deg)
    # and quick to write and open (spot: a 1.7 MB OBJ).
    meshes = model_meshes(result.model, result.model.views[0].frame.scale / 3)
    colours = part_colors(result.model.parts)
    contents = {"model.glb": glb_bytes(meshes, colours),
                "model.obj": obj_text(meshes, up="z", mtllib="model.mtl").encode(),
                "model.mtl": mtl_text(meshes, colours).encode(),
                "report.json": (json.dumps(result.report, indent=2) + "\n").encode(),
                "model.json": model_json(result.model)}
    for c in result.consistency:
        contents[f"consistency_{c.view}.png"] = consistency_png(result.silhouettes[c.view], c.unexplained)
    return out.write({**contents, **(more or {})}, owned=("consistency_*.png",))
