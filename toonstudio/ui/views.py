"""What the canvas and the panels show: the project's views and the Model tab (the tabs, the
angle, the mode, the overlay), the strokes drawn on them, the calibration panel's values, and
where the drawings disagree (the report's consistency: each view's pixels the other views carve
away in red over its drawing, a warning badge on its tab). A mixin of MainWindow
(ui/main_window.py), like FileActions and StrokeTools."""
from __future__ import annotations

import numpy as np
from PySide6.QtGui import QImage, QTransform

from toonstudio.reconstruction.build import ReconstructionSettings
from toonstudio.reconstruction.images import load_image
from toonstudio.refinement.strokes import RefineSettings, refine_settings_of
from toonstudio.io.project import Project
from toonstudio.render.model_views import camera_for
from toonstudio.ui import strokes as stroke_data
from toonstudio.ui import symmetry
from toonstudio.ui.canvas import DISAGREEMENT_COLOR, SILHOUETTE_COLOR, CanvasStroke
from toonstudio.ui.panels import nearest_angle, onion_name, snap
from toonstudio.ui.qimages import rgb_of, tinted_mask, to_qimage
from toonstudio.ui.scheduling import for_artist


class ViewsAndTabs:
    """MainWindow's views: which one the canvas shows, and the widgets brought up to date with the
    project and the model."""

    # ---- project -> widgets ----------------------------------------------------------------
    def _project_changed(self, project: Project | None) -> None:
        n = 0 if project is None else len(project.views)
        if project is not None:
            self.current_view = min(self.current_view, n - 1)
        self.viewbar.set_views(project.views if project else [])
        self.viewbar.set_tab(n if self.showing_model else self.current_view)
        for i, a in enumerate(self.view_actions):
            a.setEnabled(i < n)
        self._refresh_calibration()
        self._refresh_strokes()
        self._refresh_canvas()
        self._update_title()
        if project is None:
            self.canvas.set_message("Open a project (Ctrl+O), drop drawings here, or open the sample "
                                    "from the Help menu.")
            return
        self._schedule_rebuild()

    def _settings(self) -> ReconstructionSettings:
        """The project's settings (the defaults without a project, or with a bad setting: the
        rebuild reports it)."""
        try:
            return self.doc.project.settings
        except (ValueError, AttributeError):
            return ReconstructionSettings()

    def _refresh_calibration(self) -> None:
        p = self.doc.project
        view = p.views[self.current_view] if p is not None else None
        self.calibration.show_view(self.current_view, view, self._settings(),
                                   model_angle=self.model_angle if self.showing_model else None)
        self.calibration.dial.set_state([v.angle_deg for v in p.views] if p else [], self.current_view,
                                        self.model_angle if self.showing_model else None)
        self._refresh_symmetry()
        self._refresh_consistency()

    def _refresh_symmetry(self) -> None:
        """The mirror control: the setting, and the plane the last rebuild found and used."""
        p, report = self.doc.project, self.result.report if self.result else None
        setting, front_view = self._symmetry_setting(), p.views[0].angle_deg if p else 0.0
        found = symmetry.in_use("auto", report)
        self.calibration.symmetry.show_setting(setting, None if found is None else symmetry.facing_front(found, front_view),
                                               symmetry.describe(setting, report, front_view) if p else "")
        self.calibration.symmetry.setEnabled(p is not None)

    def _symmetry_setting(self):
        """The project's settings.symmetry (None, "auto" or a front angle; None when unreadable)."""
        try:
            return self.doc.project.settings.symmetry if self.doc.project else None
        except (ValueError, AttributeError):         # a bad setting: the rebuild reports it
            return None

    def mirror_front(self) -> float | None:
        """The front angle of the mirror plane in use (None: no symmetry)."""
        return symmetry.in_use(self._symmetry_setting(), self.result.report if self.result else None)

    def _refresh_strokes(self) -> None:
        strokes = stroke_data.get_strokes(self.doc.project)
        self.strokes_panel.set_strokes(strokes, self.hidden_strokes, self.result.report if self.result else None)
        try:
            self.strokes_panel.set_energy(refine_settings_of(self.doc.project).energy if self.doc.project
                                          else RefineSettings().energy)
        except ValueError:                       # a bad settings.energy: the rebuild reports it
            pass

    def canvas_frame(self) -> tuple[int, float]:
        """(frame_of_view, angle) of what the canvas shows: strokes drawn now get these."""
        p = self.doc.project
        if self.showing_model or p is None:
            return 0, self.model_angle
        return self.current_view, p.views[self.current_view].angle_deg

    def _drawing(self, index: int) -> QImage | None:
        p = self.doc.project
        path = p.image_path(index)
        try:
            st = path.stat()
        except OSError:
            return None
        key = (str(path), st.st_mtime_ns, st.st_size)
        if key not in self._drawings:
            try:
                self._drawings[key] = to_qimage(rgb_of(load_image(path)))
            except (OSError, ValueError):
                return None
            if len(self._drawings) > 24:
                self._drawings.pop(next(iter(self._drawings)))
        return self._drawings[key]

    def _refresh_canvas(self) -> None:
        p = self.doc.project
        c = self.canvas
        if self.reference_height is None and self.result is not None:
            self.reference_height = _figure_height(self.result)
        if p is None:
            c.set_picture(None)
            c.set_calibration(None)
            c.set_contours([])
            c.set_strokes([])
            self._refresh_overlay()
            c.set_layers([])
            return
        model = self.shown_model()
        if self.showing_model:
            c.set_calibration(None)
            c.set_layers([])
            v0 = model.views[0] if model else None
            if v0 is not None:
                c.set_frame(v0.width, v0.height)
            if self._last_canvas is not None and getattr(self._last_canvas, "model", None) is model \
                    and self._last_canvas.camera.angle_deg == self.model_angle and self._last_canvas.mode == self.mode \
                    and not self._keeps_preview():
                c.set_picture(self._last_canvas.image)
            self._refresh_overlay()
            c.set_message("" if model else (self.error or "Building the model…"))
        else:
            i = self.current_view
            v = p.views[i]
            image = self._drawing(i)
            c.set_picture(image)
            self._refresh_overlay()
            c.set_message("" if image is not None else f"Cannot show {v.image}")
            height = None
            if self.reference_height:
                height = v.baseline_y - v.scale * self.reference_height
            c.set_calibration(v.axis_x, v.baseline_y, height)
            layers = [self._silhouette_layer(i) if self.show_silhouette else None,
                      self._disagreement_layer(i) if self.show_disagreement else None,
                      self._regions_layer(i) if self.canvas.tool == "regions" else None]
            c.set_layers([layer for layer in layers if layer is not None])
        c.set_strokes(self._canvas_strokes())
        c.set_plane(self._plane_lines())
        self._request_canvas()
        self._show_model_state()

    def _plane_lines(self) -> list[np.ndarray]:
        """The mirror plane's centre line in the view shown (ui/symmetry.py), once there is a model."""
        front, r = self.mirror_front(), self.result
        frame, angle = self.canvas_frame()
        if front is None or r is None or frame >= len(r.model.views):
            return []
        if self._centre[0] is not r.model or self._centre[1] != front:
            self._centre = (r.model, front, symmetry.centre_line(r.model, front))
        return symmetry.plane_lines(self._centre[2], camera_for(r.model, angle, frame), front)

    def _silhouette_layer(self, i: int) -> QImage | None:
        r = self.result
        if not _of_view(r, self.doc.project, i):
            return None
        return self._mask_layer("silhouette", r, i, r.silhouettes[i], SILHOUETTE_COLOR)

    def _disagreement_layer(self, i: int) -> QImage | None:
        """View i's pixels the other views carve away, in red (None when there are none)."""
        c = self._consistency_of(i)
        if c is None or not c.unexplained.any():
            return None
        return self._mask_layer("disagreement", self.reported, i, c.unexplained, DISAGREEMENT_COLOR)

    def _mask_layer(self, kind: str, result, i: int, mask: np.ndarray, color) -> QImage:
        """A mask (H, W) bool of `result`'s view i as a translucent layer, made once per result."""
        made = self._mask_images.get((kind, i))
        if made is None or made[0] is not result:
            made = self._mask_images[(kind, i)] = (result, tinted_mask(mask, color.getRgb()))
        return made[1]

    # ---- consistency -----------------------------------------------------------------------
    def _consistency_of(self, i: int):
        """View i's consistency (reconstruction.consistency.ViewConsistency) from the last report,
        which stays while a newer model's report is on its way; None when there is none of the
        drawing the project now has."""
        r = self.reported
        return r.consistency[i] if _of_view(r, self.doc.project, i) and i < len(r.consistency) else None

    def _take_report(self, result) -> None:
        """The result shown: its consistency is shown from now on if its report is done (a new
        model's comes a moment later, `_report_done`: until then the last one stays)."""
        if result.consistency:
            self.reported = result

    def _refresh_consistency(self) -> None:
        """The warning badges on the tabs of the views the report warns about, and the
        Disagreement toggle's share for the view shown."""
        warnings = self.reported.report["consistency"]["warnings"] if self.reported else []
        n = len(self.doc.project.views) if self.doc.project else 0
        self.viewbar.set_warnings({i: for_artist(w) for i in range(n) for w in warnings
                                   if w.startswith(f"views[{i}] ") and self._consistency_of(i) is not None})
        c = None if self.showing_model else self._consistency_of(self.current_view)
        self.calibration.show_disagreement(c.fraction if c is not None and c.unexplained.any() else None)

    def onion_view(self) -> int | None:
        """The input view whose drawing the onion skin shows at the model's angle: the one chosen
        in the view bar, or the one nearest the angle (None: none, e.g. the nearest model view is
        a mirror image, which has no drawing of its own)."""
        model = self.result.model if self.result else None
        p = self.doc.project
        if model is None or p is None:
            return None
        chosen = self.viewbar.onion_view
        if 0 <= chosen < min(len(p.views), len(model.views)):
            return chosen
        j, _ = nearest_angle(self.model_angle, [v.frame.angle_deg for v in model.views])
        return j if 0 <= j < len(p.views) else None

    def _refresh_overlay(self) -> None:
        model = self.result.model if self.result else None
        on, opacity = self.overlay
        j = self.onion_view() if self.showing_model and on and model is not None else None
        self.onion_drawing = j
        if j is None:
            self.viewbar.set_onion_label("")
            self.canvas.set_overlay(None)
            return
        self.viewbar.set_onion_label(f"Onion: {onion_name(j, self.doc.project.views[j])}")
        image = self._drawing(j)
        f0, fj = model.views[0].frame, model.views[j].frame
        k = f0.scale / fj.scale       # view j's pixels -> view 0's frame (the model view's frame)
        self.canvas.set_overlay(image, QTransform(k, 0, 0, k, f0.axis_x - k * fj.axis_x,
                                                  f0.baseline_y - k * fj.baseline_y), opacity)

    def _canvas_strokes(self) -> list[CanvasStroke]:
        frame, angle = self.canvas_frame()
        front = self.mirror_front()
        out = []
        for s in stroke_data.get_strokes(self.doc.project):
            sid = str(s.get("id"))
            if sid in self.hidden_strokes:
                continue
            look = (sid in self.selected_strokes, bool(s.get("enabled", True)))
            for d in stroke_data.drawings_of(s):
                if d.get("frame_of_view", 0) == frame and stroke_data.same_angle(float(d["angle_deg"]), angle):
                    out.append(CanvasStroke(sid, s["kind"], tuple(map(tuple, d["points"])), *look,
                                            arrow=s["kind"] == "point"))
            if front is not None:
                for points in symmetry.mirrored_drawings(s, front, frame, angle, self.doc.project.views):
                    out.append(CanvasStroke(f"{sid}:mirror", s["kind"], tuple(map(tuple, points)), *look,
                                            arrow=s["kind"] == "point", mirrored=True))
        for d in self.pending_curve:
            if d["frame_of_view"] == frame and stroke_data.same_angle(d["angle_deg"], angle):
                out.append(CanvasStroke("pending", "curve", tuple(map(tuple, d["points"])), True))
        out += self._reprojected_curves(frame, angle)
        return out

    def _reprojected_curves(self, frame: int, angle: float) -> list[CanvasStroke]:
        """The 3D curves the pipeline made of multiview curve strokes, seen in this view."""
        r = self.result
        curves = getattr(r, "curves", None) if r is not None else None
        if not curves or frame >= len(r.model.views):
            return []
        cam = camera_for(r.model, angle, frame)
        out = []
        for sid, curve in curves.items():
            if sid in self.hidden_strokes or not hasattr(curve, "sample"):
                continue
            xy = cam.project(curve.sample(160))
            out.append(CanvasStroke(f"{sid}:3d", "curve", tuple(map(tuple, xy)), reprojected=True))
        return out

    # ---- navigation ------------------------------------------------------------------------
    def _tab_chosen(self, index: int) -> None:
        p = self.doc.project
        if p is None:
            return
        if index >= len(p.views):
            self.show_model_view()
        else:
            self.show_input_view(index)

    def show_input_view(self, index: int) -> None:
        p = self.doc.project
        if p is None or not 0 <= index < len(p.views):
            return
        if self._play_timer.isActive():              # the player plays on the Model tab only
            self.play(False)
        self.current_view, self.showing_model = index, False
        self.viewbar.set_tab(index)
        self.canvas.set_frame(*self._view_size(index))
        self._refresh_calibration()
        self._refresh_canvas()
        self._update_title()                        # the view's own actions come back

    def _view_size(self, index: int) -> tuple[int, int]:
        image = self._drawing(index)
        return (image.width(), image.height()) if image is not None else (512, 512)

    def show_model_view(self) -> None:
        p = self.doc.project
        if p is None:
            return
        self.showing_model = True
        self.viewbar.set_tab(len(p.views))
        self.viewbar.set_angle(self.model_angle, emit=False)
        self._refresh_calibration()
        self._refresh_canvas()
        self._update_title()                        # no view: Remove View and Replace Drawing off

    def set_model_angle(self, angle: float) -> None:
        self.model_angle = float(angle) % 360.0
        self.viewbar.set_angle(self.model_angle, emit=False)
        if not self.showing_model:
            self.show_model_view()
        else:
            self._refresh_calibration()
            self._refresh_canvas()

    def _input_angles(self) -> list[float]:
        return [v.angle_deg % 360.0 for v in self.doc.project.views] if self.doc.project else []

    def step_angle(self, direction: int, step: float = 5.0) -> None:
        target = (self.model_angle + direction * step) % 360.0
        self.set_model_angle(snap(target, self._input_angles()))

    def jump_angle(self, direction: int) -> None:
        angles = sorted(set(self._input_angles()))
        if not angles:
            return
        a = self.model_angle
        if direction > 0:
            nxt = [x for x in angles if x > a + 1e-6]
            self.set_model_angle(nxt[0] if nxt else angles[0])
        else:
            prv = [x for x in angles if x < a - 1e-6]
            self.set_model_angle(prv[-1] if prv else angles[-1])

    def set_mode(self, mode: str) -> None:
        self.mode = mode
        i = self.viewbar.mode.findText(mode)
        if i >= 0 and self.viewbar.mode.currentIndex() != i:
            self.viewbar.mode.setCurrentIndex(i)
        if self.showing_model:
            self._refresh_canvas()

    def _overlay_changed(self, on: bool, opacity: float) -> None:
        self.overlay = (on, opacity)
        self._refresh_overlay()

    def _zoom(self, factor: float) -> None:
        c = self.canvas
        c.zoom_at(c.rect().center().toPointF(), factor)

    def zoom_view(self, factor: float) -> None:
        """Zoom the canvas about its centre and ask for the sharp picture at once (the QA hook)."""
        self._zoom(factor)
        self._detail_timer.stop()
        self._request_detail()

    def set_tool(self, tool: str) -> None:
        self.tool_actions[tool].setChecked(True)
        self.canvas.set_tool(tool)
        self._refresh_canvas()


def _of_view(result, project: Project | None, i: int) -> bool:
    """Whether `result` was made from view i's drawing as the project has it now."""
    return result is not None and project is not None and i < min(len(result.model.views), len(project.views)) \
        and result.model.views[i].image == project.views[i].image


def _figure_height(result) -> float | None:
    """View 0's figure height in world units (the height handle's reference), from its silhouette."""
    mask = result.silhouettes[0]
    rows = np.flatnonzero(mask.any(1))
    if len(rows) == 0:
        return None
    f = result.model.views[0].frame
    h = (f.baseline_y - rows[0]) / f.scale
    return float(h) if h > 0 else None
