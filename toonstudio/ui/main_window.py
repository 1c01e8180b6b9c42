"""The main window: canvas, panels, menus, and the wiring of edits -> rebuild -> render. Its
concerns are mixins, a module each: the views and tabs (ui/views.py), rebuild and render
scheduling (ui/scheduling.py), calibration edits (ui/calibration_edits.py), files
(ui/file_actions.py), stroke tools (ui/stroke_tools.py), part edits (ui/part_tools.py) and key
poses (ui/pose_tools.py).

Data flow. Every edit goes through `Document.edit` (an undo command) and ends in
`_project_changed`, which updates the widgets at once and schedules a rebuild (debounced). The
rebuild runs `pipeline.run` on the snapshot in `RebuildWorker`; its result is shown only if it is
still the newest, and it is cached by snapshot, so undo brings back the previous model itself.
The model is shown as soon as it is made; the report's per-view IoU follows (`_report_done`).
Renders go to `RenderService`, the one thread with a GL context. The GUI thread only paints.
"""
from __future__ import annotations

import math
from collections import OrderedDict
from pathlib import Path

from PySide6.QtCore import QSettings, QSize, Qt, QTimer, Signal
from PySide6.QtGui import QAction, QActionGroup, QCloseEvent, QImage, QKeySequence
from PySide6.QtWidgets import (QDockWidget, QLabel, QMainWindow, QMenu, QMessageBox,
                               QProgressBar, QVBoxLayout, QWidget)

from toonstudio import pipeline
from toonstudio.render.model_views import camera_for
from toonstudio.ui import preferences
from toonstudio.ui.animation_panel import AnimationPanel
from toonstudio.ui.autosave import Autosave
from toonstudio.ui.canvas import Canvas
from toonstudio.ui.document import Document, snapshot_key
from toonstudio.ui.panels import CalibrationPanel, ViewBar
from toonstudio.ui.part_tools import PartTools
from toonstudio.ui.region_tools import RegionTools
from toonstudio.ui.parts_panel import PartsPanel
from toonstudio.ui.pose_tools import PoseTools
from toonstudio.ui.calibration_edits import CalibrationEdits
from toonstudio.ui.file_actions import FileActions
from toonstudio.ui.render_jobs import ViewRender, available_modes
from toonstudio.ui.render_service import RenderService
from toonstudio.ui.scheduling import DETAIL_MS, RESULTS, RebuildAndRender
from toonstudio.ui.shortcuts_dialog import ShortcutsDialog
from toonstudio.ui.stroke_tools import StrokeTools
from toonstudio.ui.strokes_panel import StrokesPanel
from toonstudio.ui.views import ViewsAndTabs
from toonstudio.ui.widgets import OrbitPreview
from toonstudio.ui.worker import RebuildWorker

ROTATE_STEP = 15.0          # degrees a Rotate Canvas step turns the display


class MainWindow(FileActions, StrokeTools, PoseTools, PartTools, RegionTools, ViewsAndTabs, RebuildAndRender, CalibrationEdits, QMainWindow):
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
    #: the drawings' key and their regions (or the error), found in a background thread (region_tools.py)
    regionsFound = Signal(str, object)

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
        self._mask_images: dict[tuple, tuple] = {}   # (kind, view) -> (result, its layer; ui/views.py)
        self.reported: pipeline.Reconstruction | None = None   # the last result with its report
        self.current_view = 0
        self.showing_model = False
        self.model_angle = 0.0
        self.mode = available_modes()[0]
        self.show_silhouette = False
        self.show_contours = True
        self.show_disagreement = True
        self.align_job = self.align_dialog = None      # Auto-align while it runs (ui/calibration_edits.py)
        self.overlay = (False, 0.35)
        self.onion_drawing: int | None = None          # the view whose drawing the onion skin shows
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
        self._after_frame_work: dict = {}              # name -> UI work waiting for the frame (_after_frame)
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
        self._setup_poses()
        self._setup_parts()
        self._setup_regions()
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
        preferences.apply(self, preferences.stored(self.settings))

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
        self.parts_panel = PartsPanel()
        self.animation_panel = AnimationPanel()
        for title, name, widget, area in (
                ("View", "calibrationDock", self.calibration, Qt.DockWidgetArea.LeftDockWidgetArea),
                ("Model", "orbitDock", self.orbit, Qt.DockWidgetArea.RightDockWidgetArea),
                ("Strokes", "strokesDock", self.strokes_panel, Qt.DockWidgetArea.RightDockWidgetArea),
                ("Parts", "partsDock", self.parts_panel, Qt.DockWidgetArea.RightDockWidgetArea),
                ("Animation", "animationDock", self.animation_panel, Qt.DockWidgetArea.BottomDockWidgetArea)):
            dock = QDockWidget(title, self)
            dock.setObjectName(name)
            dock.setWidget(widget)
            dock.setFeatures(QDockWidget.DockWidgetFeature.DockWidgetMovable |
                             QDockWidget.DockWidgetFeature.DockWidgetFloatable |
                             QDockWidget.DockWidgetFeature.DockWidgetClosable)
            self.addDockWidget(area, dock)
            self.docks.append(dock)
        strokes, parts = (next(d for d in self.docks if d.objectName() == n) for n in ("strokesDock", "partsDock"))
        self.tabifyDockWidget(strokes, parts)     # tabs, so the side panels fit a small window's height
        strokes.raise_()
        for corner, area in ((Qt.Corner.BottomLeftCorner, Qt.DockWidgetArea.LeftDockWidgetArea),
                             (Qt.Corner.BottomRightCorner, Qt.DockWidgetArea.RightDockWidgetArea)):
            self.setCorner(corner, area)          # the timeline under the canvas only: the side panels keep their height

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
        self.cursor_label = QLabel("")          # where the pointer is, in the view's pixels
        self.cursor_label.setObjectName("cursorLabel")
        self.cursor_label.setMinimumWidth(self.cursor_label.fontMetrics().horizontalAdvance("x 0000, y 0000 px"))
        sb.addPermanentWidget(self.cursor_label)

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
        self.act_preferences = self._action(self.tr("&Preferences…"), self.show_preferences, K.Preferences,
                                            self.tr("Autosave interval, theme, default render mode, onion-skin opacity, stroke stabiliser"))
        self.act_preferences.setMenuRole(QAction.MenuRole.PreferencesRole)
        for a in (self.act_undo, self.act_redo, None, self.act_delete, None, self.act_preferences):
            e.addSeparator() if a is None else e.addAction(a)

        v = mb.addMenu("&View")
        self.act_fit = self._action("&Fit to Window", self.canvas.fit, "F", "Show the whole image")
        self.act_zoom_in = self._action("Zoom &In", lambda: self._zoom(1.25), K.ZoomIn)
        self.act_zoom_out = self._action("Zoom &Out", lambda: self._zoom(0.8), K.ZoomOut)
        self.act_actual = self._action(self.tr("&Actual Pixels (100 %)"), lambda: self._zoom(1.0 / self.canvas.zoom),
                                       "Ctrl+1", self.tr("One drawing pixel to one screen pixel"))
        self.act_mirror = self._action(self.tr("&Mirror Canvas"), self.canvas.set_mirrored, "M",
                                       self.tr("Flip the display left to right to check the drawing; "
                                               "the project is not changed"), checkable=True)
        self.act_rotate_left = self._action(
            self.tr("Rotate Canvas &Left"), lambda: self.canvas.rotate_by(-ROTATE_STEP), "Ctrl+[",
            self.tr("Turn the display 15° anticlockwise; the project is not changed"))
        self.act_rotate_right = self._action(
            self.tr("Rotate Canvas &Right"), lambda: self.canvas.rotate_by(ROTATE_STEP), "Ctrl+]",
            self.tr("Turn the display 15° clockwise; the project is not changed"))
        self.act_rotate_reset = self._action(self.tr("Reset Canvas Rotation"), lambda: self.canvas.set_rotation(0.0),
                                             "Ctrl+\\", self.tr("Show the drawing upright again"))
        self.act_model = self._action("&Model View", self.show_model_view, "0", "The reprojected model")
        self.act_prev = self._action("Previous Angle", lambda: self.step_angle(-1), "Left",
                                     "Turn the reprojected view back (Shift: previous input view)")
        self.act_next = self._action("Next Angle", lambda: self.step_angle(1), "Right",
                                     "Turn the reprojected view on (Shift: next input view)")
        self.act_prev_view = self._action("Previous Input Angle", lambda: self.jump_angle(-1), "Shift+Left")
        self.act_next_view = self._action("Next Input Angle", lambda: self.jump_angle(1), "Shift+Right")
        for a in (self.act_fit, self.act_zoom_in, self.act_zoom_out, self.act_actual, self.act_mirror,
                  self.act_rotate_left, self.act_rotate_right, self.act_rotate_reset, None, self.act_model,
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
                ("point", "&Point Stroke", "P", "Drag a surface point from where it is to where it should be"),
                ("pose", "Pose by &Dragging", "O", "On the Model tab, drag a part to turn it about its joint; "
                                                   "one undo step a drag"),
                ("regions", "&Regions", "R", "On a view's tab, the regions the lines close inside the outline; "
                                             "click one to make it a part (Shift+click: another part); "
                                             "one undo step a click")):
            a = self._action(text, None, key, tip, checkable=True, name=f"tool_{tool}")
            a.triggered.connect(lambda _=False, name=tool: self.set_tool(name))
            self.tool_group.addAction(a)
            t.addAction(a)
            self.tool_actions[tool] = a
        self.tool_actions["calibrate"].setChecked(True)
        self.act_regions_across = self._action("Regions in &All Views", None, None,
                                               "A click of the Regions tool also assigns the region's matches "
                                               "in the other views (where they show the part whole)",
                                               checkable=True, name="regionsAcross")
        self.act_regions_across.setChecked(True)
        self.act_regions_across.toggled.connect(lambda on: setattr(self, "regions_across", on))
        t.addAction(self.act_regions_across)
        self.act_regions_rest = self._action("Assign the Rest to a &Part…", lambda: self.assign_rest(), None,
                                             "Every view's regions that have no part yet become one part (the "
                                             "body); a figure with part drawings is made of its parts alone",
                                             name="regionsRest")
        t.addAction(self.act_regions_rest)
        t.addSeparator()
        self.act_align = self._action("&Auto-align Views", self.auto_align, None,
                                      "Move every view's angle, axis, baseline and scale (view 1's stay) "
                                      "until the drawings agree; one undo step", name="autoAlign")
        t.addAction(self.act_align)
        self.act_propose = self._action("&Propose Angles", lambda: self.auto_align(propose=True), None,
                                        "Give the views the angles their drawings agree on, in their order "
                                        "(for drawings that came without angles); one undo step", name="proposeAngles")
        t.addAction(self.act_propose)
        self.act_register = self._action("&Register Keyframe…", self.register_keyframe_dialog, None,
                                         "Find the pose that matches a drawing of the character; one undo step",
                                         name="registerKeyframeAction")
        t.addAction(self.act_register)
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
        for a in (*self.tool_actions.values(), self.act_align):
            tb.addAction(a)
        tb.addSeparator()
        tb.addWidget(self.viewbar.display_controls)

        h = mb.addMenu("&Help")
        self.act_sample = self._action("Open &Sample Project", self.open_sample, None,
                                       "Open the bundled turn-around of Bruno the bear")
        self.act_about = self._action("&About toonstudio", self.about)
        self.act_shortcuts = self._action(self.tr("&Keyboard Shortcuts"), self.show_shortcuts, None,
                                          self.tr("Every action's keys"))
        h.addAction(self.act_sample)
        h.addAction(self.act_shortcuts)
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
        self.worker.previewed.connect(self._rebuild_previewed)
        self.worker.failed.connect(self._rebuild_failed)
        self.worker.cancelled.connect(self._rebuild_cancelled)
        self.renderer.done.connect(self._render_done)
        self.renderer.failed.connect(self._render_failed)
        self.canvas.handleDragged.connect(self._handle_dragged)
        self.canvas.handleCancelled.connect(lambda which, serial: self.doc.discard((which, self.current_view, serial)))
        self.canvas.strokeDrawn.connect(self._stroke_drawn)
        self.canvas.erased.connect(self._erase_at)
        self.canvas.hovered.connect(lambda x, y: self.cursor_label.setText(
            self.tr("x {x}, y {y} px").format(x=math.floor(x), y=math.floor(y))))
        self.canvas.viewChanged.connect(lambda: self._detail_timer.start(DETAIL_MS) if self.showing_model else None)
        # queued: after the paint that put a new frame on screen (its flush included)
        self.canvas.painted.connect(self._run_after_frame, Qt.ConnectionType.QueuedConnection)
        self.viewbar.tabChosen.connect(self._tab_chosen)
        self.viewbar.angleChosen.connect(self.set_model_angle)
        self.viewbar.modeChosen.connect(self.set_mode)
        self.viewbar.overlayChanged.connect(self._overlay_changed)
        self.viewbar.onionChosen.connect(lambda _: self._refresh_overlay())
        self.calibration.fieldEdited.connect(self._field_edited)
        self.calibration.settingEdited.connect(self._setting_edited)
        self.calibration.displayToggled.connect(self._display_toggled)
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
        for a in (self.act_save, self.act_save_as, self.act_add, self.act_export, *self.tool_actions.values(),
                  self.act_regions_rest):
            a.setEnabled(has)                       # nothing to draw on or act upon without a project
        self._update_stroke_actions()
        self.animation_panel.set_project_open(has)
        # the current view's: not on the Model tab, which shows none; a project keeps one view at least
        self.act_replace.setEnabled(has and not self.showing_model)
        self.act_remove.setEnabled(has and len(p.views) > 1 and not self.showing_model)
        for a in (self.act_align, self.act_propose):
            a.setEnabled(has and len(p.views) > 1 and self.align_job is None)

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
        self.reported = None
        self.hidden_strokes.clear()
        self.selected_strokes.clear()
        self.pending_curve = []
        self.current_view = 0
        self.showing_model = False
        self.viewbar.set_tab(0)
        self.canvas.fit()
        self._project_changed(self.doc.project)

    # ---- export ----------------------------------------------------------------------------
    def _export_refused(self) -> bool:
        """Whether there is no model of the project as it is now to export (said in a dialog):
        none yet, its rebuild still running, or failed (the model shown is of an earlier edit)."""
        if self.result is None:
            self.show_error("Nothing to export", self.error or "The model is not built yet.")
        elif self._result_key != snapshot_key(self.doc.project):
            self.show_error("The model is out of date", f"The last edit's model could not be made: {self.error}"
                            if self.error else "The model of the last edit is still being built: export once "
                            "it is shown (the status bar says when).")
        else:
            return False
        return True

    def export_dialog(self) -> None:
        if self._export_refused():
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
        if self._export_refused():
            return 0
        model = self.result.model
        tolerance_px, up = mesh
        options = ExportOptions(None if tolerance_px is None else tolerance_px / model.views[0].frame.scale,
                                up=up, force=True)
        job = Export(kind, model, Path(path), self.current_camera(size), mode or self.mode, transparent,
                     frames, 0, size, tuple(v.frame.angle_deg for v in model.views), options)
        self._status(f"Exporting {Path(path).name}…", 0)
        return self._request("export", job)

    # ---- help ------------------------------------------------------------------------------
    def show_preferences(self) -> None:
        self.preferences_dialog = preferences.PreferencesDialog(self)
        self.preferences_dialog.open()

    def show_shortcuts(self) -> None:
        self.shortcuts_window = ShortcutsDialog(self)
        self.shortcuts_window.open()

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
        """Keep half the window, and at least the view tabs' width, for the canvas: docks that
        leave it less give up the shortfall in proportion to what they have over their contents'
        minimum (a small window; a large one is left alone)."""
        docks = [d for d in self.docks if d.isVisible() and not d.isFloating()
                 and self.dockWidgetArea(d) in (Qt.DockWidgetArea.LeftDockWidgetArea,
                                                Qt.DockWidgetArea.RightDockWidgetArea)]
        columns = list({self.dockWidgetArea(d): d for d in docks}.values())     # one dock per side sets its width
        short = max(self.width() // 2, self.viewbar.tabs.sizeHint().width()) - self.centralWidget().width()
        spare = [max(0, d.width() - d.minimumSizeHint().width()) for d in columns]
        if short > 0 and sum(spare) > 0:
            k = min(1.0, short / sum(spare))
            self.resizeDocks(columns, [d.width() - math.ceil(s * k) for d, s in zip(columns, spare)],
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
        """Stop the threads (idempotent). The worker and Auto-align stop at their next stage."""
        self._debounce.stop()
        for job in (self.align_job, self.register_job):
            if job is not None:
                job.cancel()
                job.wait(10000)
        self._play_timer.stop()
        if self.autosave is not None:
            self.autosave.timer.stop()
        if self.worker.isRunning():
            self.worker.stop()
        if self.renderer.isRunning():
            self.renderer.stop()

    def sizeHint(self) -> QSize:  # noqa: N802
        return QSize(1280, 820)
