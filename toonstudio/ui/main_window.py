"""The main window: canvas, panels, menus, and the wiring of edits -> rebuild -> render.

Data flow. Every edit goes through `Document.edit` (an undo command) and ends in
`_project_changed`, which updates the widgets at once and schedules a rebuild (debounced). The
rebuild runs `pipeline.run` on the snapshot in `RebuildWorker`; its result is shown only if it is
still the newest, and it is cached by snapshot, so undo brings back the previous model itself.
The model is shown as soon as it is made; the report's per-view IoU follows (`_report_done`).
Renders go to `RenderService`, the one thread with a GL context. The GUI thread only paints.
"""
from __future__ import annotations

import math
import re
from collections import OrderedDict
from dataclasses import replace
from pathlib import Path

import numpy as np
from PySide6.QtCore import QRectF, QSettings, QSize, Qt, QTimer, Signal
from PySide6.QtGui import QAction, QActionGroup, QCloseEvent, QImage, QKeySequence, QTransform
from PySide6.QtWidgets import (QDockWidget, QLabel, QMainWindow, QMenu, QMessageBox,
                               QProgressBar, QVBoxLayout, QWidget)

from toonstudio import pipeline
from toonstudio.reconstruction.images import load_image
from toonstudio.refinement.strokes import RefineSettings, refine_settings_of
from toonstudio.io.project import Project
from toonstudio.render.model_views import camera_for
from toonstudio.ui import strokes as stroke_data
from toonstudio.ui import symmetry
from toonstudio.ui.autosave import Autosave
from toonstudio.ui.canvas import Canvas, CanvasStroke
from toonstudio.ui.document import Document, snapshot_key
from toonstudio.ui.panels import CalibrationPanel, ViewBar, nearest_angle, snap
from toonstudio.ui.qimages import rgb_of, tinted_mask, to_qimage
from toonstudio.ui.render_jobs import (MIN_HOLE_FRACTION, OrbitRender, ViewRender, available_modes,
                                      detail_camera, detail_rect)
from toonstudio.ui.render_service import RenderService
from toonstudio.ui.strokes_panel import StrokesPanel
from toonstudio.ui.file_actions import FileActions
from toonstudio.ui.stroke_tools import StrokeTools
from toonstudio.ui.widgets import OrbitPreview
from toonstudio.ui.worker import RebuildWorker

DEBOUNCE_MS = 150
FRAMES_KEPT = 8             # canvas frames remembered: undo shows the earlier model's frame at once
DETAIL_MS = 120             # zoom or pan pause before the zoomed-in view is rendered sharp
MAX_DETAIL_PX = 4096        # a side
DETAIL_MARGIN = 0.1         # of the visible region, on each side
DETAIL_FROM = 1.5           # display pixels per frame pixel from which the view is rendered again
CACHE_SIZE = 12

#: Rebuild results by snapshot (`snapshot_key`), shared by the application's windows: undo, or
#: a second window on the same files, gets the very model it had, without a rebuild.
RESULTS: OrderedDict[str, pipeline.Reconstruction] = OrderedDict()

#: rough share of the whole rebuild each pipeline stage takes, for the progress bar
STAGES = {"silhouettes": (0, 8), "visual hull": (8, 14), "parts": (14, 18), "sections": (18, 32), "surfaces": (32, 55),
          "correction": (55, 65), "strokes": (65, 92), "report": (92, 100)}


def project_settings(project: Project):
    """The project's reconstruction settings (raises ValueError naming the bad field)."""
    s = getattr(type(project), "settings", None)
    if s is not None:
        return project.settings
    return pipeline.settings_of(project)  # pragma: no cover - older pipeline API


def with_setting(project: Project, name: str, value) -> Project:
    """The project with settings[name] = value (None removes the setting)."""
    extra = dict(project.extra)
    settings = dict(extra.get("settings") or {})
    if value is None:
        settings.pop(name, None)
    else:
        settings[name] = value
    extra["settings"] = settings
    return replace(project, extra=extra)


class MainWindow(FileActions, StrokeTools, QMainWindow):
    #: a rebuild's result is now on screen (the Reconstruction)
    resultShown = Signal(object)
    #: a rebuild failed; the message
    rebuildFailed = Signal(str)
    #: the canvas got a fresh render (RenderedView; .draft: a first half-resolution frame of a new model)
    canvasRendered = Signal(object)
    #: the zoomed-in canvas got its sharp picture (RenderedView)
    detailRendered = Signal(object)
    #: an export finished (the path)
    exported = Signal(object)

    def __init__(self, settings: QSettings, data_dir: Path, autosave: bool = True,
                 remember_geometry: bool = True):
        super().__init__()
        self.setObjectName("mainWindow")
        self.settings = settings
        self.data_dir = Path(data_dir)
        self.setAcceptDrops(True)
        self.doc = Document(self)
        self.worker = RebuildWorker(self)
        self.renderer = RenderService(self)
        self.result: pipeline.Reconstruction | None = None
        self.error: str | None = None
        self._result_key: str | None = None
        self._cache = RESULTS
        self._jobs: dict[int, str] = {}            # generation -> snapshot key, until its model arrives
        self._reporting: dict[int, str] = {}       # ... then until its report does
        self._tickets: dict[str, int] = {}
        self._drawings: dict[tuple, QImage] = {}
        self._silhouette_images: dict[tuple, QImage] = {}
        self.current_view = 0
        self.showing_model = False
        self.model_angle = 0.0
        self.mode = available_modes()[0]
        self.show_silhouette = False
        self.show_contours = True
        self.overlay = (False, 0.35)
        self.hidden_strokes: set[str] = set()
        self.selected_strokes: set[str] = set()
        self.pending_curve: list[dict] = []
        self.reference_height: float | None = None
        self.error_dialog: QMessageBox | None = None
        self.recovery_prompt: QMessageBox | None = None
        self._close_confirmed = False
        self._remember_geometry = remember_geometry
        self._last_canvas: object = None
        self._canvas_job: ViewRender | None = None
        self._detail_job: ViewRender | None = None     # the last asked for
        self._frames: OrderedDict = OrderedDict()      # _frame_key(job) -> its RenderedView (QImage)
        self._shown_gen = -1                           # the worker generation of the model shown
        self._detail_pending = False
        self._centre: tuple = (None, None, None)       # model, front angle, its centre line (ui/symmetry.py)

        self._debounce = QTimer(self)
        self._debounce.setSingleShot(True)
        self._debounce.timeout.connect(self._start_rebuild)
        self._detail_timer = QTimer(self)
        self._detail_timer.setSingleShot(True)
        self._detail_timer.timeout.connect(self._request_detail)

        self._build_widgets()
        self._build_actions()
        self._connect()
        self.autosave = Autosave(self.doc, self.data_dir) if autosave else None
        if self.autosave is not None:
            self.autosave.failed.connect(self._autosave_failed)
            self.autosave.recovered.connect(self._autosave_recovered)
        self.worker.start()
        self.renderer.start()
        self._restore_geometry()
        if self.settings.value("window/state") is None or not remember_geometry:
            self.resizeDocks([self.calibration.parentWidget(), self.orbit.parentWidget()], [240, 300],
                             Qt.Orientation.Horizontal)
        self._update_title()
        self._project_changed(None)

    # ---- construction ----------------------------------------------------------------------
    def _build_widgets(self) -> None:
        self.canvas = Canvas()
        self.viewbar = ViewBar(available_modes())
        central = QWidget()
        lay = QVBoxLayout(central)
        lay.setContentsMargins(0, 0, 0, 0)
        lay.setSpacing(0)
        lay.addWidget(self.viewbar)
        lay.addWidget(self.canvas, 1)
        self.setCentralWidget(central)

        self.docks: list[QDockWidget] = []
        self.calibration = CalibrationPanel()
        self.orbit = OrbitPreview()
        self.strokes_panel = StrokesPanel()
        for title, name, widget, area in (
                ("View", "calibrationDock", self.calibration, Qt.DockWidgetArea.LeftDockWidgetArea),
                ("Model", "orbitDock", self.orbit, Qt.DockWidgetArea.RightDockWidgetArea),
                ("Strokes", "strokesDock", self.strokes_panel, Qt.DockWidgetArea.RightDockWidgetArea)):
            dock = QDockWidget(title, self)
            dock.setObjectName(name)
            dock.setWidget(widget)
            dock.setFeatures(QDockWidget.DockWidgetFeature.DockWidgetMovable |
                             QDockWidget.DockWidgetFeature.DockWidgetFloatable |
                             QDockWidget.DockWidgetFeature.DockWidgetClosable)
            self.addDockWidget(area, dock)
            self.docks.append(dock)

        self.stage_label = QLabel("")
        self.progress = QProgressBar()
        self.progress.setRange(0, 100)
        self.progress.setMaximumWidth(160)
        self.progress.setTextVisible(False)
        self.progress.hide()
        self.error_label = QLabel("")
        self.error_label.setObjectName("errorLabel")
        self.error_label.setStyleSheet("color: #d33;")
        self.error_label.setWordWrap(False)
        self.autosave_label = QLabel("")            # shown while autosave fails: the work is not protected
        self.autosave_label.setObjectName("autosaveLabel")
        self.autosave_label.setStyleSheet("color: #d33; font-weight: bold;")
        self.autosave_label.hide()
        sb = self.statusBar()        # messages on the left; rebuild state on the right, always shown
        sb.addPermanentWidget(self.autosave_label)
        sb.addPermanentWidget(self.error_label)     # no stretch: it would leave messages no room
        sb.addPermanentWidget(self.stage_label)
        sb.addPermanentWidget(self.progress)

    def _action(self, text, slot, shortcut=None, tip=None, checkable=False, name=None) -> QAction:
        a = QAction(text, self)
        if shortcut is not None:
            if isinstance(shortcut, (list, tuple)):
                a.setShortcuts([QKeySequence(s) for s in shortcut])
            else:
                a.setShortcut(QKeySequence(shortcut))
        if tip:
            a.setToolTip(tip)
            a.setStatusTip(tip)
        a.setCheckable(checkable)
        if name:
            a.setObjectName(name)
        if slot is not None:
            (a.toggled if checkable else a.triggered).connect(slot)
        self.addAction(a)         # shortcuts work even when the menu bar is hidden
        return a

    def _build_actions(self) -> None:
        K = QKeySequence.StandardKey
        mb = self.menuBar()
        f = mb.addMenu("&File")
        self.act_new = self._action("&New from Drawings…", self.new_from_drawings_dialog, K.New,
                                    "Start a project from one drawing per view")
        self.act_sheet = self._action("New from Model &Sheet…", self.new_from_sheet_dialog, None,
                                      "Cut one model-sheet image into views")
        self.act_open = self._action("&Open…", self.open_dialog, K.Open, "Open a project file")
        self.recent_menu = QMenu("Open &Recent", self)
        self.act_save = self._action("&Save", self.save, K.Save, "Save the project")
        self.act_save_as = self._action("Save &As…", self.save_as_dialog, K.SaveAs,
                                        "Save under a new name; the drawings are copied beside it")
        self.act_add = self._action("&Add Drawing…", self.add_drawing_dialog, None, "Add a view from a drawing")
        self.act_replace = self._action("Re&place Drawing…", self.replace_drawing_dialog, None,
                                        "Use another drawing for the current view")
        self.act_remove = self._action("Remove View", self.remove_view, None, "Remove the current view")
        self.act_export = self._action("&Export…", self.export_dialog, "Ctrl+E",
                                       "GLB, OBJ, SVG, PNG, turntable or contact sheet")
        self.act_quit = self._action("&Quit", self.close, K.Quit)
        for a in (self.act_new, self.act_sheet, self.act_open):
            f.addAction(a)
        f.addMenu(self.recent_menu)
        for a in (None, self.act_save, self.act_save_as, None, self.act_add, self.act_replace,
                  self.act_remove, None, self.act_export, None, self.act_quit):
            f.addSeparator() if a is None else f.addAction(a)

        e = mb.addMenu("&Edit")
        self.act_undo = self.doc.undo_stack.createUndoAction(self, "&Undo")
        self.act_undo.setShortcut(QKeySequence(K.Undo))
        self.act_redo = self.doc.undo_stack.createRedoAction(self, "&Redo")
        self.act_redo.setShortcuts([QKeySequence("Ctrl+Shift+Z"), QKeySequence("Ctrl+Y")])
        self.addAction(self.act_undo)
        self.addAction(self.act_redo)
        self.act_delete = self._action("&Delete Stroke", self.delete_selected_strokes, K.Delete,
                                       "Delete the selected strokes")
        for a in (self.act_undo, self.act_redo, None, self.act_delete):
            e.addSeparator() if a is None else e.addAction(a)

        v = mb.addMenu("&View")
        self.act_fit = self._action("&Fit to Window", self.canvas.fit, "F", "Show the whole image")
        self.act_zoom_in = self._action("Zoom &In", lambda: self._zoom(1.25), K.ZoomIn)
        self.act_zoom_out = self._action("Zoom &Out", lambda: self._zoom(0.8), K.ZoomOut)
        self.act_model = self._action("&Model View", self.show_model_view, "0", "The reprojected model")
        self.act_prev = self._action("Previous Angle", lambda: self.step_angle(-1), "Left",
                                     "Turn the reprojected view back (Shift: previous input view)")
        self.act_next = self._action("Next Angle", lambda: self.step_angle(1), "Right",
                                     "Turn the reprojected view on (Shift: next input view)")
        self.act_prev_view = self._action("Previous Input Angle", lambda: self.jump_angle(-1), "Shift+Left")
        self.act_next_view = self._action("Next Input Angle", lambda: self.jump_angle(1), "Shift+Right")
        for a in (self.act_fit, self.act_zoom_in, self.act_zoom_out, None, self.act_model,
                  self.act_prev, self.act_next, self.act_prev_view, self.act_next_view):
            v.addSeparator() if a is None else v.addAction(a)
        panels = v.addMenu("&Panels")
        for dock in self.docks:               # small screens: hide what is not needed
            panels.addAction(dock.toggleViewAction())
        self.views_menu = v.addMenu("Input &Views")
        self.view_actions = []
        for i in range(8):
            a = self._action(f"View {i + 1}", lambda _=False, k=i: self.show_input_view(k), str(i + 1))
            self.views_menu.addAction(a)
            self.view_actions.append(a)

        t = mb.addMenu("&Tools")
        self.tool_group = QActionGroup(self)
        self.tool_actions = {}
        for tool, text, key, tip in (
                ("calibrate", "&Calibrate", "V", "Drag the axis, the baseline and the height handle"),
                ("contour", "C&ontour Stroke", "C", "Draw where the outline should be; the nearest contour follows"),
                ("curve", "Multiview C&urve", "U", "Draw one curve in two or more views, then press Enter"),
                ("point", "&Point Stroke", "P", "Drag a surface point from where it is to where it should be")):
            a = self._action(text, None, key, tip, checkable=True, name=f"tool_{tool}")
            a.triggered.connect(lambda _=False, name=tool: self.set_tool(name))
            self.tool_group.addAction(a)
            t.addAction(a)
            self.tool_actions[tool] = a
        self.tool_actions["calibrate"].setChecked(True)
        t.addSeparator()
        self.act_finish_curve = self._action("&Finish Curve", self.finish_curve, ["Return", "Enter"],
                                             "Make the multiview curve from its drawings")
        self.act_cancel = self._action("Cancel Stroke", self.cancel_stroke, "Escape")
        for a in (self.act_finish_curve, self.act_cancel):      # Enter in a spin box stays the spin box's
            self.removeAction(a)
            self.canvas.addAction(a)
            a.setShortcutContext(Qt.ShortcutContext.WidgetWithChildrenShortcut)
        t.addAction(self.act_finish_curve)
        t.addAction(self.act_cancel)
        tb = self.addToolBar("Tools")
        tb.setObjectName("toolsToolbar")
        for a in self.tool_actions.values():
            tb.addAction(a)
        tb.addSeparator()
        tb.addWidget(self.viewbar.display_controls)

        h = mb.addMenu("&Help")
        self.act_sample = self._action("Open &Sample Project", self.open_sample, None,
                                       "Open the bundled turn-around of Bruno the bear")
        self.act_about = self._action("&About toonstudio", self.about)
        h.addAction(self.act_sample)
        h.addAction(self.act_about)
        self._refresh_recent_menu()

    def _connect(self) -> None:
        self.doc.changed.connect(self._follow_views)         # before the canvas shows the pending curve
        self.doc.changed.connect(self._project_changed)
        self.doc.dirtyChanged.connect(self._update_title)
        self.doc.pathChanged.connect(self._update_title)
        self.worker.progressed.connect(self._rebuild_progress)
        self.worker.succeeded.connect(self._rebuild_done)
        self.worker.reported.connect(self._report_done)
        self.worker.failed.connect(self._rebuild_failed)
        self.worker.cancelled.connect(self._rebuild_cancelled)
        self.renderer.done.connect(self._render_done)
        self.renderer.failed.connect(self._render_failed)
        self.canvas.handleDragged.connect(self._handle_dragged)
        self.canvas.handleCancelled.connect(lambda which, serial: self.doc.discard((which, self.current_view, serial)))
        self.canvas.strokeDrawn.connect(self._stroke_drawn)
        self.canvas.viewChanged.connect(lambda: self._detail_timer.start(DETAIL_MS) if self.showing_model else None)
        self.viewbar.tabChosen.connect(self._tab_chosen)
        self.viewbar.angleChosen.connect(self.set_model_angle)
        self.viewbar.modeChosen.connect(self.set_mode)
        self.viewbar.overlayChanged.connect(self._overlay_changed)
        self.calibration.fieldEdited.connect(self._field_edited)
        self.calibration.gapEdited.connect(self._gap_edited)
        self.calibration.silhouetteToggled.connect(self._silhouette_toggled)
        self.calibration.contoursToggled.connect(self._contours_toggled)
        self.calibration.symmetry.edited.connect(self._symmetry_edited)
        self.calibration.dial.angleDragged.connect(
            lambda a, serial: self._edit_view(self.current_view, "angle_deg", a, ("dial", self.current_view, serial)))
        self.orbit.orbitChanged.connect(lambda *_: self._request_orbit())
        self.strokes_panel.enabledToggled.connect(self._stroke_enabled)
        self.strokes_panel.visibilityToggled.connect(self._stroke_visibility)
        self.strokes_panel.deleteRequested.connect(self.delete_strokes)
        self.strokes_panel.selectionChangedIds.connect(self._stroke_selection)
        self.strokes_panel.activated.connect(self._stroke_activated)
        self.strokes_panel.energyChosen.connect(self._energy_chosen)
        self.strokes_panel.oneSideToggled.connect(self._strokes_one_side)

    # ---- title, geometry -------------------------------------------------------------------
    def _update_title(self, *_unused) -> None:
        p = self.doc.project
        name = "no project" if p is None else (self.doc.path.name if self.doc.path else f"{p.name} (unsaved)")
        self.setWindowTitle(f"{name}[*] — toonstudio")
        self.setWindowModified(self.doc.dirty)
        has = p is not None
        for a in (self.act_save, self.act_save_as, self.act_add, self.act_replace, self.act_export):
            a.setEnabled(has)
        self.act_remove.setEnabled(has and len(p.views) > 1)       # a project keeps one view at least

    def _restore_geometry(self) -> None:
        geometry = self.settings.value("window/geometry") if self._remember_geometry else None
        if geometry is not None:
            self.restoreGeometry(geometry)
        else:
            self.resize(1280, 820)
        state = self.settings.value("window/state") if self._remember_geometry else None
        if state is not None:
            self.restoreState(state)

    def _save_geometry(self) -> None:
        if not self._remember_geometry:
            return
        self.settings.setValue("window/geometry", self.saveGeometry())
        self.settings.setValue("window/state", self.saveState())
        self.settings.sync()

    # ---- messages --------------------------------------------------------------------------
    def show_error(self, title: str, text: str) -> QMessageBox:
        """A non-blocking error dialog (window-modal); kept in `error_dialog`."""
        box = QMessageBox(QMessageBox.Icon.Critical, title, text, QMessageBox.StandardButton.Ok, self)
        box.setObjectName("errorDialog")
        box.setWindowModality(Qt.WindowModality.WindowModal)
        box.open()
        self.error_dialog = box
        return box

    def _status(self, text: str, timeout: int = 5000) -> None:
        self.statusBar().showMessage(text, timeout)

    def _autosave_failed(self, message: str) -> None:
        self.autosave_label.setText("Autosave failing")
        self.autosave_label.setToolTip(f"{message}\nRetried every few seconds; save the project to keep your work.")
        self.autosave_label.show()
        self._status(message[:1].upper() + message[1:] + ": save your work", 0)

    def _autosave_recovered(self) -> None:
        self.autosave_label.hide()
        self._status("Autosave works again")

    def _new_session_state(self) -> None:
        """A project was opened, created or restored: reset what belongs to the last one."""
        self.reference_height = None
        self.hidden_strokes.clear()
        self.selected_strokes.clear()
        self.pending_curve = []
        self.current_view = 0
        self.showing_model = False
        self.viewbar.set_tab(0)
        self.canvas.fit()
        self._project_changed(self.doc.project)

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

    def _gap(self) -> float:
        try:
            return project_settings(self.doc.project).gap_px
        except (ValueError, AttributeError):
            return 2.0

    def _refresh_calibration(self) -> None:
        p = self.doc.project
        view = p.views[self.current_view] if p is not None else None
        self.calibration.show_view(self.current_view, view, self._gap() if p else 2.0,
                                   model_angle=self.model_angle if self.showing_model else None)
        self.calibration.dial.set_state([v.angle_deg for v in p.views] if p else [], self.current_view,
                                        self.model_angle if self.showing_model else None)
        self._refresh_symmetry()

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
            return project_settings(self.doc.project).symmetry if self.doc.project else None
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
            c.set_overlay(None)
            c.set_silhouette(None)
            return
        model = self.result.model if self.result else None
        if self.showing_model:
            c.set_calibration(None)
            c.set_silhouette(None)
            v0 = model.views[0] if model else None
            if v0 is not None:
                c.set_frame(v0.width, v0.height)
            if self._last_canvas is not None and getattr(self._last_canvas, "model", None) is model \
                    and self._last_canvas.camera.angle_deg == self.model_angle and self._last_canvas.mode == self.mode:
                c.set_picture(self._last_canvas.image)
            self._refresh_overlay()
            c.set_message("" if model else (self.error or "Building the model…"))
        else:
            i = self.current_view
            v = p.views[i]
            image = self._drawing(i)
            c.set_picture(image)
            c.set_overlay(None)
            c.set_message("" if image is not None else f"Cannot show {v.image}")
            height = None
            if self.reference_height:
                height = v.baseline_y - v.scale * self.reference_height
            c.set_calibration(v.axis_x, v.baseline_y, height)
            c.set_silhouette(self._silhouette_layer(i) if self.show_silhouette else None)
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
        if r is None or i >= len(r.silhouettes) or r.model.views[i].image != self.doc.project.views[i].image:
            return None
        key = (id(r), i)
        if key not in self._silhouette_images:
            self._silhouette_images = {k: v for k, v in self._silhouette_images.items() if k[0] == id(r)}
            self._silhouette_images[key] = tinted_mask(r.silhouettes[i])
        return self._silhouette_images[key]

    def _refresh_overlay(self) -> None:
        model = self.result.model if self.result else None
        on, opacity = self.overlay
        if not (self.showing_model and on and model is not None):
            self.canvas.set_overlay(None)
            return
        j, _ = nearest_angle(self.model_angle, [v.frame.angle_deg for v in model.views])
        if j < 0 or j >= len(self.doc.project.views):
            self.canvas.set_overlay(None)
            return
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
            request = pipeline.RebuildRequest(p, project_settings(p), report=False)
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
            return                                  # stale: a newer edit is on its way
        self._show_result(result, key, seconds)
        self._shown_gen = gen
        if self._canvas_job is None or self._canvas_job.model is not result.model:
            self.worker.model_shown(gen)            # no render to wait for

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
            self._show_warnings(result)             # the report's own: views the model does not match
            self._announce_stroke_warnings(result.report)
            self._refresh_strokes()
            self.stage_label.setText(f"{self._summary()} ({self.last_rebuild_seconds or 0:.2f} s)")

    def _announce_stroke_warnings(self, report: dict) -> None:
        """Strokes skipped or flagged: the first warning in the status bar (all in the list)."""
        warned = [w for e in report.get("strokes", []) for w in e.get("warnings", [])]
        if warned:
            more = f" (and {len(warned) - 1} more in the stroke list)" if len(warned) > 1 else ""
            self._status(f"Stroke {warned[0]}{more}", 15000)

    def _show_warnings(self, result) -> None:
        warning = " ".join(f"Warning: {w}" for w in result.report.get("warnings", []))
        self.error_label.setText(warning)
        self.error_label.setToolTip(warning)

    def _rebuild_failed(self, gen: int, message: str, own: bool = False) -> None:
        self._jobs.pop(gen, None)
        self._reporting.pop(gen, None)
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
        self.rebuildFailed.emit(message)

    def _rebuild_cancelled(self, gen: int) -> None:
        self._jobs.pop(gen, None)
        self._reporting.pop(gen, None)

    def _idle(self) -> None:
        if self.error is None:
            self.stage_label.setText(self._summary())
        self._show_model_state()

    def _frame_due(self) -> bool:
        """Whether the model shown still waits for its full canvas frame."""
        job = self._canvas_job
        return self.result is not None and job is not None and job.model is self.result.model and \
            (self._last_canvas is None or self._last_canvas.model is not job.model)

    def _show_model_state(self) -> None:
        """The canvas's marks: stale (dimmed, with the error) while the project's model failed,
        rebuilding from an edit until its full frame is on screen; the progress bar likewise."""
        due = self._frame_due() or self.worker.generation in self._jobs or self._debounce.isActive()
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

    def _request_canvas(self) -> None:
        """Ask for the canvas's render, unless exactly that one was asked for last (a drag that
        moves only a handle must not re-render an unchanged model)."""
        r = self.result
        if r is None:
            return
        model = r.model
        if self.showing_model:
            job = ViewRender(model, camera_for(model, self.model_angle, 0), self.mode,
                             contours=self._want_contours(), draft=True)
        elif self.current_view < len(model.views) and self._want_contours():
            cam = camera_for(model, model.views[self.current_view].frame.angle_deg, self.current_view)
            job = ViewRender(model, cam, "mask", contours=True, image=False)
        else:
            self._canvas_job = None
            self.canvas.set_contours([])
            return
        last = self._canvas_job
        if last is not None and last.model is model and (last.camera, last.mode, last.contours, last.image) == \
                (job.camera, job.mode, job.contours, job.image):
            return
        if last is not None and (last.camera, last.image) != (job.camera, job.image):
            self.canvas.set_contours([])       # another frame: the old outline would be misplaced
        self._canvas_job = job
        known = self._frames.get(_frame_key(job))
        if known is not None and known.model is model:       # e.g. undo: that model's frame, at once
            self._frames.move_to_end(_frame_key(job))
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
        if (not self.showing_model or self.result is None or last is None or last.image is None
                or last.model is not self.result.model or last.camera.angle_deg != self.model_angle
                or last.mode != self.mode):
            return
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
        self._request("orbit", OrbitRender(self.result.model, self.orbit.yaw, self.orbit.elevation, w, h))

    def _render_done(self, slot: str, ticket: int, out) -> None:
        if not self.renderer.is_current(slot, ticket):
            return
        if slot == "canvas":
            job = self._canvas_job
            if self.result is None or out.model is not self.result.model or job is None \
                    or out.model is not job.model or out.camera not in (job.camera, job.drafted().camera):
                return                                  # not what the canvas asked for last
            if out.image is not None:
                out = replace(out, image=to_qimage(out.image))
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
                    or last.model is not out.model or not self.showing_model or out.mode != self.mode:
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
        if slot == "detail":
            self._detail_job, self._detail_pending = None, False
        if slot == "export":
            self._status(f"Export failed: {message}", 8000)     # in place of "Exporting…"
            self.show_error("Export failed", message)
        elif self.renderer.is_current(slot, ticket):
            self.error_label.setText(f"Render failed: {message}")
            self.orbit.message = "Rendering is unavailable"
            self.orbit.update()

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
        self.current_view, self.showing_model = index, False
        self.viewbar.set_tab(index)
        self.canvas.set_frame(*self._view_size(index))
        self._refresh_calibration()
        self._refresh_canvas()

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

    # ---- edits -----------------------------------------------------------------------------
    def _edit_view(self, index: int, name: str, value: float, merge_key=None) -> bool:
        p = self.doc.project
        if p is None or not 0 <= index < len(p.views):
            return False
        if name == "angle_deg":
            value = float(value) % 360.0
            for j, v in enumerate(p.views):
                if j != index and abs((v.angle_deg - value + 180) % 360 - 180) < 1e-6:
                    self._status(f"View {j + 1} is already at {value:g}°; two views cannot share an angle")
                    self._refresh_calibration()
                    return False
        if name == "scale" and not value > 0:
            return False
        label = {"angle_deg": "angle", "axis_x": "axis", "baseline_y": "baseline", "scale": "scale"}[name]
        return self.doc.edit(stroke_data.with_view(p, index, **{name: float(value)}),
                             f"Change {label} of view {index + 1}", merge_key)

    def _field_edited(self, name: str, value: float, edit_number: int) -> None:
        if self.showing_model:                  # the Model tab's angle field turns the model
            self.set_model_angle(value)
            return
        self._edit_view(self.current_view, name, value, ("spin", name, self.current_view, edit_number))

    def _handle_dragged(self, which: str, value: float, serial: int) -> None:
        p = self.doc.project
        if p is None or self.showing_model:
            return
        i = self.current_view
        key = (which, i, serial)
        if which == "axis":
            self._edit_view(i, "axis_x", value, key)
        elif which == "baseline":
            self._edit_view(i, "baseline_y", value, key)
        elif which == "height" and self.reference_height:
            scale = (p.views[i].baseline_y - value) / self.reference_height
            if scale > 1e-3:
                self._edit_view(i, "scale", scale, key)

    def _gap_edited(self, value: float) -> None:
        p = self.doc.project
        if p is not None:
            self.doc.edit(with_setting(p, "gap_px", float(value)), "Change gap", ("gap",))

    def _symmetry_edited(self, value, edit_number: int) -> None:
        p = self.doc.project
        if p is not None:
            setting = {"front_angle_deg": float(value) % 360.0} if isinstance(value, float) else value
            self.doc.edit(with_setting(p, "symmetry", setting), "Change mirror symmetry", ("symmetry", edit_number))

    def _energy_chosen(self, energy: str) -> None:
        p = self.doc.project
        if p is not None:
            self.doc.edit(with_setting(p, "energy", energy), "Change stroke smoothness")

    def _silhouette_toggled(self, on: bool) -> None:
        self.show_silhouette = on
        self._refresh_canvas()

    def _contours_toggled(self, on: bool) -> None:
        self.show_contours = on
        self._refresh_canvas()

    # ---- export ----------------------------------------------------------------------------
    def export_dialog(self) -> None:
        if self.result is None:
            self.show_error("Nothing to export", self.error or "The model is not built yet.")
            return
        from toonstudio.ui.export_dialog import ExportDialog
        dlg = ExportDialog(self, available_modes(), self.mode,
                           str(self.doc.path.parent if self.doc.path else Path.home()))
        dlg.exportChosen.connect(self.export)
        dlg.open()
        self.export_window = dlg

    def current_camera(self, size=None):
        """The camera of what the canvas shows (the reprojected view, or the current input view)."""
        model = self.result.model
        if self.showing_model or self.current_view >= len(model.views):
            return camera_for(model, self.model_angle, 0, size)
        return camera_for(model, model.views[self.current_view].frame.angle_deg, self.current_view, size)

    def export(self, kind: str, path, mode: str | None = None, transparent: bool = False, frames: int = 36,
               mesh: tuple[float | None, str | None] = (None, None), size=None) -> int:
        """Export in the background. mesh: (chord tolerance in pixels of view 0, up axis) for the
        mesh formats, None for the defaults; a model file is replaced (the dialog asked)."""
        from toonstudio.io.export import ExportOptions
        from toonstudio.ui.render_jobs import Export
        model = self.result.model
        tolerance_px, up = mesh
        options = ExportOptions(None if tolerance_px is None else tolerance_px / model.views[0].frame.scale,
                                up=up, force=True)
        job = Export(kind, model, Path(path), self.current_camera(size), mode or self.mode, transparent,
                     frames, 0, size, tuple(v.frame.angle_deg for v in model.views), options)
        self._status(f"Exporting {Path(path).name}…", 0)
        return self._request("export", job)

    # ---- help ------------------------------------------------------------------------------
    def about(self) -> None:
        from toonstudio import __version__
        box = QMessageBox(QMessageBox.Icon.Information, "About toonstudio",
                          f"toonstudio {__version__}\n\nTurn-around drawings in, an editable NURBS "
                          "character out, refined by drawing in 2D.", QMessageBox.StandardButton.Ok, self)
        box.open()
        self.about_box = box

    # ---- closing ---------------------------------------------------------------------------
    def resizeEvent(self, event) -> None:  # noqa: N802 - Qt's name
        super().resizeEvent(event)
        QTimer.singleShot(0, self._fit_docks)          # once the docks have their new widths

    def _fit_docks(self) -> None:
        """Keep half the window for the canvas: docks wider than that together shrink in
        proportion, down to their contents' minimum (a small window; a large one is left alone)."""
        docks = [d for d in self.docks if d.isVisible() and not d.isFloating()
                 and self.dockWidgetArea(d) in (Qt.DockWidgetArea.LeftDockWidgetArea,
                                                Qt.DockWidgetArea.RightDockWidgetArea)]
        columns = {self.dockWidgetArea(d): d for d in docks}          # one dock per side sets its width
        total = sum(d.width() for d in columns.values())
        room = self.width() // 2
        if total > room:
            k = room / total
            self.resizeDocks(list(columns.values()), [int(d.width() * k) for d in columns.values()],
                             Qt.Orientation.Horizontal)

    def closeEvent(self, event: QCloseEvent) -> None:  # noqa: N802
        if self.doc.dirty and not self._close_confirmed:
            event.ignore()

            def go() -> None:
                self._close_confirmed = True
                self.close()
            self._confirm_discard(go)
            return
        self._save_geometry()
        self.shutdown()
        if self.autosave is not None:
            self.autosave.discard()
        event.accept()

    def shutdown(self) -> None:
        """Stop the threads (idempotent). The worker stops at its next stage."""
        self._debounce.stop()
        if self.autosave is not None:
            self.autosave.timer.stop()
        if self.worker.isRunning():
            self.worker.stop()
        if self.renderer.isRunning():
            self.renderer.stop()

    def sizeHint(self) -> QSize:  # noqa: N802
        return QSize(1280, 820)


def for_artist(message: str) -> str:
    """An error message with the views counted from 1, as the tabs count them ("views[3].axis_x"
    of the project file is "view 4's axis_x")."""
    return re.sub(r"views\[(\d+)\](\.(\w+))?", lambda m: f"view {int(m[1]) + 1}" + (f"'s {m[3]}" if m[3] else ""),
                  message)


def _frame_key(job: ViewRender) -> tuple:
    """What a canvas frame depends on (the model by identity: the frame remembered holds it)."""
    return id(job.model), job.camera, job.mode, job.contours, job.image


def _figure_height(result) -> float | None:
    """View 0's figure height in world units (the height handle's reference), from its silhouette."""
    mask = result.silhouettes[0]
    rows = np.flatnonzero(mask.any(1))
    if len(rows) == 0:
        return None
    f = result.model.views[0].frame
    h = (f.baseline_y - rows[0]) / f.scale
    return float(h) if h > 0 else None

