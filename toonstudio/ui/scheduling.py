"""Rebuild and render scheduling for MainWindow: every edit schedules a rebuild (debounced); its
result is shown only if it is still the newest, and is cached by snapshot, so undo brings back the
previous model itself. The model is shown as soon as it is made; the report's per-view IoU
follows (`_report_done`). Renders go to `RenderService`, the one thread with a GL context: the
canvas frame (a large one with a half-resolution draft first), the zoomed-in detail, the orbit preview, exports.
The canvas says when its model is stale (a failed rebuild) or on its way; a model still being refined
(a large stroke's first solve rounds, `_rebuild_previewed`) is shown like a draft meanwhile. A mixin
of MainWindow."""
from __future__ import annotations

import math
import re
from collections import OrderedDict
from dataclasses import replace
from typing import NamedTuple

from PySide6.QtCore import QRectF, QTimer

from toonstudio import pipeline
from toonstudio.render.model_views import camera_for
from toonstudio.ui.document import snapshot_key, strokes_added
from toonstudio.ui.qimages import to_qimage
from toonstudio.ui.render_jobs import MIN_HOLE_FRACTION, OrbitRender, ViewRender, detail_camera, detail_rect

DEBOUNCE_MS = 150
AFTER_FRAME_MS = 100        # the latest a new frame's waiting UI work runs when no paint comes first
FRAMES_KEPT = 8             # canvas frames remembered: undo shows the earlier model's frame at once
DETAIL_MS = 120             # zoom or pan pause before the zoomed-in view is rendered sharp
MAX_DETAIL_PX = 4096        # a side
DETAIL_MARGIN = 0.1         # of the visible region, on each side
DETAIL_FROM = 1.5           # display pixels per frame pixel from which the view is rendered again
CACHE_SIZE = 12
#: canvas frames of more pixels than this show a half-resolution draft first (`ViewRender.drafted`);
#: below it the draft costs more time than it saves: the full frame is sharp 0.1 s sooner without it
DRAFT_FROM_PX = 1_000_000

#: Rebuild results by snapshot (`snapshot_key`), shared by the application's windows: undo, or
#: a second window on the same files, gets the very model it had, without a rebuild.
RESULTS: OrderedDict[str, pipeline.Reconstruction] = OrderedDict()

#: rough share of the whole rebuild each pipeline stage takes, for the progress bar
STAGES = {"silhouettes": (0, 8), "visual hull": (8, 14), "parts": (14, 18), "sections": (18, 32), "surfaces": (32, 55),
          "correction": (55, 65), "strokes": (65, 92), "report": (92, 100)}


class RebuildAndRender:
    """MainWindow's rebuilds (worker generations, the result cache) and renders (tickets, frames)."""

    #: a project was just opened and no model of it has been shown yet: if its first rebuild
    #: fails (a corrupt drawing, views that do not intersect), say so in a dialog, not only in
    #: the status bar
    _opened_unbuilt = False
    #: the first look of a model still being refined, asked for or on the canvas until its
    #: rebuild's own frame
    _preview: "FirstLook | None" = None

    # ---- rebuild ---------------------------------------------------------------------------
    def _remember(self, key: str, result) -> None:
        self._cache[key] = result
        self._cache.move_to_end(key)
        while len(self._cache) > CACHE_SIZE:
            self._cache.popitem(last=False)

    def _schedule_rebuild(self, delay_ms: int = DEBOUNCE_MS) -> None:
        p = self.doc.project
        if p is None:
            return
        key = snapshot_key(p)
        if key == self._result_key and self.error is None:
            self._debounce.stop()
            self.worker.cancel_all()
            self._idle()
            return
        cached = self._cache.get(key)
        if cached is not None:          # e.g. undo: the earlier model comes back as it was
            self._cache.move_to_end(key)            # the model on screen is the last one to let go
            self._debounce.stop()
            self.worker.cancel_all()
            self._show_result(cached, key)
            return
        self._debounce.start(delay_ms)
        self.stage_label.setText("Edit queued…")
        self._show_model_state()

    def _start_rebuild(self) -> None:
        p = self.doc.project
        if p is None:
            return
        try:
            request = pipeline.RebuildRequest(p, p.settings, report=False)
        except ValueError as exc:
            self._rebuild_failed(self.worker.generation, str(exc), own=True)
            return
        gen = self.worker.submit(request)
        self._jobs = {g: k for g, k in self._jobs.items() if g >= gen - 4}
        self._jobs[gen] = snapshot_key(p)
        self.progress.setValue(0)
        self.progress.show()
        self.stage_label.setText("Rebuilding…")
        self._show_model_state()

    @property
    def rebuilding(self) -> bool:
        """True while an edit waits for its model (debounce, queue or worker)."""
        return self._debounce.isActive() or self.worker.busy

    def _rebuild_progress(self, gen: int, stage: str, fraction: float) -> None:
        if not self.worker.is_current(gen):
            return
        lo, hi = STAGES.get(stage, (self.progress.value(), self.progress.value()))
        self.progress.setValue(int(lo + (hi - lo) * max(0.0, min(1.0, fraction))))
        self.stage_label.setText(f"Rebuilding: {stage}…")

    def _rebuild_done(self, gen: int, result, seconds: float) -> None:
        key = self._jobs.pop(gen, None)
        if key is not None:
            self._remember(key, result)
            self._reporting = {g: k for g, k in self._reporting.items() if g >= gen - 4}
            self._reporting[gen] = key
        if not self.worker.is_current(gen) or key is None:
            self._drop_preview(gen)
            return                                  # stale: a newer edit is on its way
        self._show_result(result, key, seconds)
        self._shown_gen = gen
        if self._canvas_job is None or self._canvas_job.model is not self.shown_model():
            self.worker.model_shown(gen)            # no render to wait for

    def _rebuild_previewed(self, gen: int, model) -> None:
        """The model of a rebuild still running (a stroke's solve round): its frame in place of the
        canvas's, shown like a draft (still marked as on its way) until the rebuild's own. Only
        where the canvas shows the model at rest, as the stroke was drawn on it."""
        job = self._canvas_job
        if not self.worker.is_current(gen) or not self.showing_model or self.result is None \
                or job is None or job.model is not self.result.model or self.shown_model() is not job.model:
            return
        self._preview = FirstLook(gen, replace(job.drafted(), model=model), self._jobs.get(gen), self.result)
        self._request("canvas", self._preview.job)

    def _report_done(self, gen: int, result) -> None:
        """The report of a model already shown (or cached): swap it in without a new render."""
        key = self._reporting.pop(gen, None)
        if key is None:
            return
        cached = self._cache.get(key)
        if cached is not None and cached.model is result.model:
            self._cache[key] = result
        if self.result is not None and self.result.model is result.model:
            self.result = result
            self._take_report(result)
            self._refresh_consistency()
            self._refresh_canvas()                  # the views' disagreement layers
            self._show_warnings(result)             # the report's own: views the model does not match
            self._announce_stroke_warnings(result.report)
            self._refresh_strokes()
            self.stage_label.setText(f"{self._summary()} ({self.last_rebuild_seconds or 0:.2f} s)")

    def _announce_stroke_warnings(self, report: dict) -> None:
        """Strokes skipped or flagged: the newest stroke's first warning in the status bar (the one
        just drawn, most likely; all are in the list)."""
        warned = [w for e in reversed(report.get("strokes", [])) for w in e.get("warnings", [])]
        if warned:
            more = f" (and {len(warned) - 1} more in the stroke list)" if len(warned) > 1 else ""
            self._status(f"Stroke {warned[0]}{more}", 15000)

    def _show_warnings(self, result) -> None:
        warning = " ".join(f"Warning: {w}" for w in result.report.get("warnings", []))
        self.error_label.setText(warning)
        self.error_label.setToolTip(warning)

    def _drop_preview(self, gen: int) -> None:
        """The rebuild `gen` ended without its model shown (failed, cancelled, or superseded): if
        it showed a first look (or asked for one), the canvas goes back to the model it has;
        unless a newer rebuild of what the first look was made for, or of that with strokes drawn
        on since, has superseded it: the first look then stands until that one's."""
        if self._preview is None or self._preview.generation != gen:
            return
        newest = self.worker.generation
        if newest != gen and self._keeps_preview():
            self._preview = self._preview._replace(generation=newest)
            return
        self._request_canvas(keep_preview=False)

    def _keeps_preview(self) -> bool:
        """Whether the first look on the canvas still stands: no model has been shown since it was
        made, the canvas would show it from the same angle and in the same mode, and the project
        is the one it was made for, or that with strokes drawn on since (`strokes_added`)."""
        p, job = self._preview, self._canvas_job
        if p is None or p.key is None or p.over is not self.result or job is None or self.doc.project is None \
                or not self.showing_model or job.model is not self.shown_model():
            return False
        if p.job.camera.angle_deg != self.model_angle or (p.job.mode, p.job.contours) != (self.mode, self._want_contours()):
            return False
        key = snapshot_key(self.doc.project)
        return key == p.key or strokes_added(p.key, key)

    def _rebuild_failed(self, gen: int, message: str, own: bool = False) -> None:
        self._jobs.pop(gen, None)
        self._reporting.pop(gen, None)
        self._drop_preview(gen)
        if not own and not self.worker.is_current(gen):
            return
        self.error = message = for_artist(message)
        self._result_key = None
        self.progress.hide()
        self.stage_label.setText("")
        self.error_label.setText(f"Rebuild failed: {message}")
        self.error_label.setToolTip(message)
        if self.showing_model and self.result is None:
            self.canvas.set_message(message)
        self._show_model_state()
        if self._opened_unbuilt:
            self._opened_unbuilt = False
            self.show_error("No model can be made from this project", message)
        self.rebuildFailed.emit(message)

    def _rebuild_cancelled(self, gen: int) -> None:
        self._jobs.pop(gen, None)
        self._reporting.pop(gen, None)
        self._drop_preview(gen)

    def _idle(self) -> None:
        if self.error is None:
            self.stage_label.setText(self._summary())
        self._show_model_state()

    def _frame_due(self) -> bool:
        """Whether the model shown still waits for its full canvas frame."""
        job = self._canvas_job
        return self.result is not None and job is not None and job.model is self.shown_model() and \
            (self._last_canvas is None or self._last_canvas.model is not job.model)

    def _after_frame(self, name: str, work) -> None:
        """Run work() once the model shown has its full canvas frame on screen (the canvas's next
        paint after it, queued; at once when no frame is due), only the newest under each name: UI
        refreshes that can wait (the joint editor's rig) leave the cores to the render the artist
        waits for after a stroke, and do not hold back the frame's paint."""
        if self._frame_due():
            self._after_frame_work[name] = work
        else:
            work()

    def _run_after_frame(self) -> None:
        if not self._after_frame_work or self._frame_due():
            return
        work, self._after_frame_work = self._after_frame_work, {}
        for w in work.values():
            w()

    def _show_model_state(self) -> None:
        """The canvas's marks: stale (dimmed, with the error) while the project's model failed,
        rebuilding from an edit until its full frame is on screen; the progress bar likewise."""
        due = (self._frame_due() and self._play_frame is None) or self.worker.generation in self._jobs \
            or self._debounce.isActive()            # (a player's frame on its way is no rebuild)
        self.canvas.set_model_state(self.error if self.result is not None else None, due and self.error is None)
        self.progress.setVisible(self.error is None and due and not self._debounce.isActive())

    def _summary(self) -> str:
        if self.result is None:
            return ""
        r = self.result.report
        ious = [v["iou"] for v in r.get("views", [])]
        worst = f", worst view IoU {min(ious):.3f}" if ious else ""
        return f"Model: {r.get('parts', '?')} parts{worst}"

    def _show_result(self, result, key: str, seconds: float | None = None) -> None:
        first = self.result is None
        self.last_rebuild_seconds = seconds
        self.result, self._result_key, self.error = result, key, None
        self._opened_unbuilt = False                # (a cached model too: no rebuild ran)
        self._take_report(result)
        self._show_warnings(result)
        self._announce_stroke_warnings(result.report)
        self._idle()
        if seconds is not None:
            self.stage_label.setText(f"{self._summary()} ({seconds:.2f} s)")
        self._refresh_calibration()
        self._refresh_strokes()
        self._refresh_canvas()
        self._request_orbit()
        if first:
            self.canvas.fit()
        self.resultShown.emit(result)

    # ---- rendering -------------------------------------------------------------------------
    def _request(self, slot: str, job) -> int:
        ticket = self.renderer.request(slot, job)
        self._tickets[slot] = ticket
        return ticket

    def _request_canvas(self, keep_preview: bool = True) -> None:
        """Ask for the canvas's render, unless exactly that one was asked for last (a drag that
        moves only a handle must not re-render an unchanged model) and no first look of a model
        still being refined has taken the canvas since, or a first look that still stands is on
        it (`_keeps_preview`; unless keep_preview is False)."""
        if self.result is None or (keep_preview and self._keeps_preview()):
            return
        previewing, self._preview = self._preview is not None, None
        model = self.shown_model()           # on the Model tab, posed (ui/pose_tools.py)
        if self.showing_model:
            cam = camera_for(model, self.model_angle, 0)
            # a half-resolution draft first only where the full frame takes long; a player's frame: sharp at once
            job = ViewRender(model, cam, self.mode, contours=self._want_contours(),
                             draft=self._play_frame is None and cam.width * cam.height > DRAFT_FROM_PX)
        elif self.current_view < len(model.views) and self._want_contours():
            cam = camera_for(model, model.views[self.current_view].frame.angle_deg, self.current_view)
            job = ViewRender(model, cam, "mask", contours=True, image=False)
        else:
            self._canvas_job = None
            self.canvas.set_contours([])
            self._run_after_frame()
            return
        last = self._canvas_job
        if last is not None and last.model is model and (last.camera, last.mode, last.contours, last.image) == \
                (job.camera, job.mode, job.contours, job.image) and not previewing:
            return
        if last is not None and (last.camera, last.image) != (job.camera, job.image):
            self.canvas.set_contours([])       # another frame: the old outline would be misplaced
        self._canvas_job = job
        known = self._frames.get(_frame_key(job))
        if known is not None and known.model is model:       # e.g. undo: that model's frame, at once
            self._frames.move_to_end(_frame_key(job))
            self.renderer.withdraw("canvas")                  # a frame still on its way is not this one
            self._show_canvas(known)
            return
        self._request("canvas", job)

    def _request_detail(self) -> None:
        """Zoomed in on the reprojected view: render the visible region (and a margin to pan into)
        at the display's resolution (at most MAX_DETAIL_PX a side), so that lines stay crisp; the
        frame's picture, scaled, shows until it arrives. The density goes up in steps of sqrt(2),
        so zooming within a step reuses the tessellation, and a region already shown at this
        density is not rendered again."""
        c, last = self.canvas, self._last_canvas
        if (not self.showing_model or self.result is None or last is None or last.image is None or self._preview
                or last.model is not self.shown_model() or last.camera.angle_deg != self.model_angle
                or last.mode != self.mode):
            return                      # (over a first look: the old model's region would show through it)
        density = c.zoom * c.devicePixelRatioF()
        visible = c.visible_rect()
        if density < DETAIL_FROM or visible.isEmpty():
            self._detail_job = None
            c.set_detail(None)
            return
        density = 2.0 ** (math.ceil(2 * math.log2(density) - 1e-6) / 2)
        mx, my = DETAIL_MARGIN * visible.width(), DETAIL_MARGIN * visible.height()   # room to pan
        fw, fh = last.camera.width, last.camera.height
        x0, y0 = max(0, math.floor(visible.left() - mx)), max(0, math.floor(visible.top() - my))
        x1, y1 = min(fw, math.ceil(visible.right() + mx)), min(fh, math.ceil(visible.bottom() + my))
        density = min(density, MAX_DETAIL_PX / max(x1 - x0, y1 - y0))
        cam = detail_camera(last.camera, x0, y0, round((x1 - x0) * density), round((y1 - y0) * density), density)
        job = self._detail_job
        if job is not None and job.model is last.model and (job.mode, job.contours) == (self.mode, self._want_contours()) \
                and (job.camera.scale, job.camera.angle_deg) == (cam.scale, cam.angle_deg):
            rect = QRectF(*detail_rect(last.camera, job.camera))
            if rect.contains(visible) and (self._detail_pending or c.detail_rect == rect):
                return                          # on its way, or on screen
        hole = MIN_HOLE_FRACTION * last.camera.width * last.camera.height * density ** 2   # as in the frame
        self._detail_job = ViewRender(last.model, cam, self.mode, contours=self._want_contours(), cull=True,
                                      min_hole_px=hole)
        self._detail_pending = True
        self._request("detail", self._detail_job)

    def _want_contours(self) -> bool:
        return self.show_contours or self.canvas.tool in ("contour", "point")

    def _request_orbit(self) -> None:
        if self.result is None or not self.orbit.isVisible():
            return
        w, h = self.orbit.render_size()
        self._request("orbit", OrbitRender(self.key_model(), self.orbit.yaw, self.orbit.elevation, w, h))

    def _render_done(self, slot: str, ticket: int, out) -> None:
        if not self.renderer.is_current(slot, ticket):
            return
        if slot == "canvas":
            job, preview = self._canvas_job, self._preview
            if preview is not None and out.model is preview.job.model:
                if self.worker.is_current(preview.generation) and out.camera == preview.job.camera:
                    self._show_draft(_with_qimage(out))
                return
            if self.result is None or out.model is not self.shown_model() or job is None \
                    or out.model is not job.model or out.camera not in (job.camera, job.drafted().camera):
                return                                  # not what the canvas asked for last
            out = _with_qimage(out)
            if out.draft:
                self._show_draft(out)
                return
            self._frames[_frame_key(job)] = out
            while len(self._frames) > FRAMES_KEPT:
                self._frames.popitem(last=False)
            self._show_canvas(out)
        elif slot == "detail":
            self._detail_pending = False
            job, last = self._detail_job, self._last_canvas
            if job is None or out.camera != job.camera or out.model is not job.model or last is None \
                    or last.model is not out.model or not self.showing_model or out.mode != self.mode \
                    or self._preview:
                return
            x0, y0, w, _ = detail_rect(last.camera, out.camera)
            k = w / out.camera.width                    # frame pixels per detail pixel
            self.canvas.set_detail(to_qimage(out.image), QRectF(*detail_rect(last.camera, out.camera)),
                                   [c * k + (x0, y0) for c in out.contours], margin=1.5 * k)
            self.detailRendered.emit(out)
        elif slot == "orbit":
            self.orbit.set_image(to_qimage(out))
        elif slot == "export":
            self._status(f"Exported {out}", 8000)
            self.exported.emit(out)

    def _show_canvas(self, out) -> None:
        """Put a canvas frame (RenderedView with a QImage) on the canvas."""
        self._last_canvas = out
        self.worker.model_shown(self._shown_gen)    # its report may start now
        self._show_model_state()
        if self.showing_model:
            if out.camera.angle_deg != self.model_angle or out.mode != self.mode:
                return
            self.canvas.set_picture(out.image)
        self.canvas.set_contours(out.contours if self._want_contours() else [])
        self.canvasRendered.emit(out)
        self._request_detail()
        QTimer.singleShot(AFTER_FRAME_MS, self._run_after_frame)   # if no paint comes (canvas.painted)

    def _show_draft(self, out) -> None:
        """A first frame of a new model at half the resolution, shown scaled until the full one."""
        if not self.showing_model or out.camera.angle_deg != self.model_angle or out.mode != self.mode:
            return
        w, h = out.model.views[0].width, out.model.views[0].height     # the reprojected view's frame
        k = w / out.camera.width
        self.canvas.set_picture(out.image, (w, h))
        self.canvas.set_contours([c * k for c in out.contours] if self._want_contours() else [])
        self.canvasRendered.emit(out)

    def _render_failed(self, slot: str, ticket: int, message: str) -> None:
        if slot == "canvas":
            self._canvas_job = None            # ask again next time
            self.worker.model_shown(self._shown_gen)
            self._show_model_state()
            self._run_after_frame()
        if slot == "detail":
            self._detail_job, self._detail_pending = None, False
        if slot == "export":
            self._status(f"Export failed: {message}", 8000)     # in place of "Exporting…"
            self.show_error("Export failed", message)
        elif self.renderer.is_current(slot, ticket):
            self.error_label.setText(f"Render failed: {message}")
            self.orbit.message = "Rendering is unavailable"
            self.orbit.update()


class FirstLook(NamedTuple):
    """A rebuild's first look (`_rebuild_previewed`): its generation, the render of it, the
    snapshot key it was made for, and the Reconstruction shown when it came."""

    generation: int
    job: ViewRender
    key: str | None
    over: object


def for_artist(message: str) -> str:
    """An error message with the views counted from 1, as the tabs count them ("views[3].axis_x"
    of the project file is "view 4's axis_x")."""
    return re.sub(r"views\[(\d+)\](\.(\w+))?", lambda m: f"view {int(m[1]) + 1}" + (f"'s {m[3]}" if m[3] else ""),
                  message)

def _with_qimage(out):
    """A canvas frame (RenderedView) with its picture as a QImage."""
    return out if out.image is None else replace(out, image=to_qimage(out.image))


def _frame_key(job: ViewRender) -> tuple:
    """What a canvas frame depends on (the model by identity: the frame remembered holds it)."""
    return id(job.model), job.camera, job.mode, job.contours, job.image
