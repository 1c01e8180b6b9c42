"""The side panel for one view's calibration (and the project's gap, robust hull and mirror
symmetry) and the
bar under the canvas (views, angle, mode, the onion skin's drawing; a warning badge on the tab
of a view the others disagree with)."""
from __future__ import annotations

from pathlib import PurePath

from PySide6.QtCore import Qt, Signal
from PySide6.QtGui import QIcon, QValidator
from PySide6.QtWidgets import (QCheckBox, QComboBox, QDoubleSpinBox, QFormLayout, QHBoxLayout,
                               QLabel, QSizePolicy, QSlider, QStyle, QTabBar, QVBoxLayout, QWidget)

from toonstudio.ui.widgets import AngleDial

SNAP_DEG = 3.0


def nearest_angle(angle: float, angles) -> tuple[int, float]:
    """(index, circular distance in degrees) of the input angle nearest to `angle`."""
    best = (-1, 360.0)
    for i, a in enumerate(angles):
        d = abs((angle - a + 180.0) % 360.0 - 180.0)
        if d < best[1]:
            best = (i, d)
    return best


def snap(angle: float, angles, within: float = SNAP_DEG) -> float:
    i, d = nearest_angle(angle, angles)
    return float(angles[i]) % 360.0 if i >= 0 and d <= within else angle % 360.0


def onion_name(index: int, view) -> str:
    """A view as the onion skin names it: 'view 3 (45°) v3.png' (index 0-based, shown from 1;
    the drawing's file name, without its folder)."""
    return f"view {index + 1} ({view.angle_deg % 360:g}°) {PurePath(str(view.image)).name}"


class ValueSpin(QDoubleSpinBox):
    """A number field whose typed value counts only when entered: Enter (or an arrow step)
    commits it; Esc, or leaving the field (a click on the canvas), puts back the value it had,
    so that a half-typed "3" never reaches the model."""

    def keyPressEvent(self, event) -> None:  # noqa: N802 - Qt's name
        if event.key() == Qt.Key.Key_Escape and self.lineEdit().isModified():
            self.revert()
            return
        super().keyPressEvent(event)

    def focusOutEvent(self, event) -> None:  # noqa: N802
        self.revert()
        super().focusOutEvent(event)

    #: True while an arrow step (key, wheel, button) changes the value: steps and a typed value
    #: are separate undo steps
    stepping = False

    def stepBy(self, steps: int) -> None:  # noqa: N802
        self.stepping = True
        try:
            super().stepBy(steps)
        finally:
            self.stepping = False

    def revert(self) -> None:
        """Show the value again (the typed text is dropped)."""
        self.lineEdit().setText(self.textFromValue(self.value()) + self.suffix())
        self.lineEdit().setModified(False)
        self.selectAll()


class AngleSpin(ValueSpin):
    """Degrees, any number typed: 720 is 0, -30 is 330, 360 is 0 (the wrapped range [0, 360))."""

    def validate(self, text: str, pos: int):
        number = text.removesuffix(self.suffix()).strip()
        try:
            float(number)
        except ValueError:
            return QValidator.State.Intermediate, text, pos
        return QValidator.State.Acceptable, text, pos

    def valueFromText(self, text: str) -> float:  # noqa: N802
        try:
            return float(text.removesuffix(self.suffix()).strip()) % 360.0
        except ValueError:
            return self.value()

    def textFromValue(self, value: float) -> str:  # noqa: N802
        return super().textFromValue(round(value, self.decimals()) % 360.0)


def _spin(minimum, maximum, decimals, step, suffix, tip, kind=ValueSpin) -> QDoubleSpinBox:
    s = kind()
    s.setRange(minimum, maximum)
    s.setDecimals(decimals)
    s.setSingleStep(step)
    s.setSuffix(suffix)
    s.setToolTip(tip)
    s.setKeyboardTracking(False)
    s.setAccelerated(True)
    return s


class EditNumbers:
    """Numbers a panel's edits for undo: the changes that carry one number merge into one undo
    step. An edit ends with Enter or leaving the field (`_next_edit`, on editingFinished)."""

    _edit_number, _last_change = 0, None

    def _next_edit(self) -> None:
        self._edit_number, self._last_change = self._edit_number + 1, None

    def _edit_of(self, name: str, spin) -> int:
        """The number of the edit a change belongs to, which one undo step holds: a new one when
        the field, or the way it changes (arrow steps, a typed value), is not the last change's.
        A choice (spin None) is an edit of its own."""
        change = (name, spin is not None and spin.stepping)
        if change != self._last_change or spin is None:
            self._next_edit()
            self._last_change = change
        return self._edit_number


class SymmetryControl(QWidget, EditNumbers):
    """The project's mirror symmetry (settings.symmetry): off, auto (the plane found from the
    drawings) or a plane facing a front angle; below it, what the last rebuild used."""

    #: the setting chosen (None: off, "auto", or a front angle in degrees) and the number of the
    #: edit: a choice, or one typed angle, or a run of arrow steps, is one undo step
    edited = Signal(object, int)
    CHOICES = (("Off", None), ("Auto", "auto"), ("Facing", "angle"))

    def __init__(self, parent=None):
        super().__init__(parent)
        self.choice = QComboBox()
        self.choice.setObjectName("symmetryChoice")
        for label, value in self.CHOICES:
            self.choice.addItem(label, value)
        self.choice.setToolTip("Mirror symmetry: every drawing also gives its mirrored view, the model "
                               "comes out exactly symmetric and strokes apply to both sides")
        self.angle = _spin(0.0, 360.0, 2, 1.0, "°", "The angle of the view the mirror plane faces (the front view's)",
                           AngleSpin)
        self.angle.setWrapping(True)
        self.status = QLabel("")
        self.status.setObjectName("symmetryStatus")
        self.status.setWordWrap(True)
        row = QHBoxLayout()
        row.setContentsMargins(0, 0, 0, 0)
        row.addWidget(QLabel("Mirror"))
        row.addWidget(self.choice)
        row.addWidget(self.angle, 1)
        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.addLayout(row)
        layout.addWidget(self.status)
        self.choice.activated.connect(self._chosen)
        self.angle.valueChanged.connect(lambda value: self.edited.emit(float(value), self._edit_number))
        self.angle.editingFinished.connect(self._next_edit)

    def _chosen(self, index: int) -> None:
        self._next_edit()                           # Facing and the angle typed after it: one step
        value = self.choice.itemData(index)
        self.edited.emit(float(self.angle.value()) if value == "angle" else value, self._edit_number)

    def show_setting(self, setting, plane: float | None, text: str) -> None:
        """Show the setting (None, "auto" or an angle) without emitting edits; plane: the angle to
        offer when the choice turns to Facing (the plane found), text: what the rebuild used."""
        self.choice.blockSignals(True)
        self.angle.blockSignals(True)
        try:
            self.choice.setCurrentIndex(self.choice.findData("angle" if isinstance(setting, float) else setting))
            if isinstance(setting, float) or plane is not None:
                self.angle.setValue(setting if isinstance(setting, float) else plane)
        finally:
            self.choice.blockSignals(False)
            self.angle.blockSignals(False)
        self.angle.setEnabled(isinstance(setting, float))
        self.status.setText(text)


class CalibrationPanel(QWidget, EditNumbers):
    #: field ('angle_deg', 'axis_x', 'baseline_y', 'scale'), value, and the number of the edit: one
    #: typed value (Enter or leaving the field ends it), or a run of arrow steps, is one undo step
    fieldEdited = Signal(str, float, int)
    #: a project setting ('gap_px', 'hull_tolerance_px', 'hull_vote'), its new value and the
    #: number of the edit, as for fieldEdited
    settingEdited = Signal(str, object, int)
    #: what the canvas shows ('silhouette', 'contours', 'disagreement'), on
    displayToggled = Signal(str, bool)

    def __init__(self, parent=None):
        super().__init__(parent)
        self.title = QLabel("No project")
        self.title.setWordWrap(True)
        self.title.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        self.angle = _spin(0.0, 360.0, 2, 1.0, "°", "The view's rotation about the vertical axis", AngleSpin)
        self.angle.setWrapping(True)
        self.dial = AngleDial()
        self.axis = _spin(-1e5, 1e5, 2, 1.0, " px", "Image column of the rotation axis (drag the red line)")
        self.baseline = _spin(-1e5, 1e5, 2, 1.0, " px", "Image row of the ground, height 0 (drag the green line)")
        self.scale = _spin(1e-3, 1e6, 3, 1.0, " px/unit",
                           "Pixels per world unit. Drag the purple height handle so that the views line up")
        self.silhouette = QCheckBox("Silhouette")
        self.silhouette.setToolTip("Tint the silhouette the model is built from")
        self.gap = _spin(0.0, 50.0, 1, 0.5, " px", "Close outline gaps up to this wide before filling")
        self.contours = QCheckBox("Outline")
        self.contours.setChecked(True)
        self.contours.setToolTip("Draw the model's outline in orange: what a contour stroke pulls on "
                                 "(the lines mode draws the inner contours too)")
        self.disagreement = QCheckBox("Disagreement")
        self.disagreement.setObjectName("disagreementToggle")
        self.disagreement.setChecked(True)
        self.disagreement.setToolTip("Tint in red what this view drew that the other views carve away "
                                     "(a pose, an angle or an axis that is off)")
        self.tolerance = _spin(0, 50, 0, 1, " px", "Robust hull tolerance: widen every view's silhouette by this "
                               "much before carving, so that an axis or an angle that far off carves nothing (the "
                               "model is as much wider in every view)")
        self.vote = QComboBox()
        self.vote.setObjectName("hullVote")
        for label, k in (("all views", 0), ("all but 1", 1), ("all but 2", 2)):
            self.vote.addItem(label, k)
        self.vote.setToolTip("Robust hull vote: keep what all the views, or all but 1 or 2 of them, contain, so "
                             "that a drawing in another pose no longer carves the others away (slower)")
        self.symmetry = SymmetryControl()

        form = QFormLayout()
        form.addRow("Angle", self.angle)
        form.addRow(self.dial)
        form.addRow("Axis", self.axis)
        form.addRow("Baseline", self.baseline)
        form.addRow("Scale", self.scale)
        row = QHBoxLayout()
        row.addWidget(self.silhouette)
        row.addWidget(QLabel("Gap"))
        row.addWidget(self.gap, 1)
        layout = QVBoxLayout(self)
        layout.addWidget(self.title)
        layout.addLayout(form)
        layout.addLayout(row)
        shown = QHBoxLayout()
        shown.addWidget(self.contours)
        shown.addWidget(self.disagreement, 1)
        layout.addLayout(shown)
        hull = QHBoxLayout()                   # "Hull 3 px in all but 1"
        for widget in (QLabel("Hull"), self.tolerance, QLabel("in"), self.vote):
            hull.addWidget(widget)
        layout.addLayout(hull)
        layout.addWidget(self.symmetry)
        layout.addStretch(1)

        for name, spin in (("angle_deg", self.angle), ("axis_x", self.axis), ("baseline_y", self.baseline),
                           ("scale", self.scale)):
            spin.valueChanged.connect(lambda value, n=name, s=spin: self.fieldEdited.emit(
                n, float(value), self._edit_of(n, s)))
            spin.editingFinished.connect(self._next_edit)
        for name, spin, cast in (("gap_px", self.gap, float), ("hull_tolerance_px", self.tolerance, round)):
            spin.valueChanged.connect(lambda value, n=name, s=spin, c=cast: self.settingEdited.emit(
                n, c(value), self._edit_of(n, s)))
            spin.editingFinished.connect(self._next_edit)
        self.vote.activated.connect(lambda i: self.settingEdited.emit("hull_vote", self.vote.itemData(i),
                                                                      self._edit_of("hull_vote", None)))
        for name, box in (("silhouette", self.silhouette), ("contours", self.contours),
                          ("disagreement", self.disagreement)):
            box.toggled.connect(lambda on, n=name: self.displayToggled.emit(n, on))

    def show_view(self, index: int, view, settings, enabled: bool = True,
                  model_angle: float | None = None) -> None:
        """Show a view's values and the project's settings (ReconstructionSettings) without
        emitting edits; with model_angle, the Model tab's: that reprojection angle in the angle
        field, which then turns the model (the view's frame is not edited there)."""
        spins = (self.angle, self.axis, self.baseline, self.scale, self.gap, self.tolerance)
        for s in spins:
            s.blockSignals(True)
        try:
            if view is None:
                self.title.setText("No project")
            elif model_angle is not None:
                self.title.setText("<b>Model</b> · the reprojected view")
                self.angle.setValue(model_angle % 360.0)
            else:
                self.title.setText(f"<b>View {index + 1}</b> · {view.image}")
                self.angle.setValue(view.angle_deg % 360.0)
                self.axis.setValue(view.axis_x)
                self.baseline.setValue(view.baseline_y)
                self.scale.setValue(view.scale)
            self.gap.setValue(settings.gap_px)
            self.tolerance.setValue(settings.hull_tolerance_px)
            self.vote.setCurrentIndex(self.vote.findData(settings.hull_vote))
        finally:
            for s in spins:
                s.blockSignals(False)
        for s in (self.angle, self.axis, self.baseline, self.scale, self.dial):
            s.setEnabled(enabled and view is not None and (model_angle is None or s is self.angle))

    def show_disagreement(self, fraction: float | None) -> None:
        """The share of the view's drawing the other views carve away (None: nothing to show)."""
        self.disagreement.setEnabled(fraction is not None)
        self.disagreement.setText("Disagreement" if fraction is None else f"Disagreement {100 * fraction:.1f} %")


class ViewBar(QWidget):
    """Tabs for the input views and the model, the reprojection angle and the render mode."""

    #: tab index (views 0..n-1, n = the model)
    tabChosen = Signal(int)
    #: reprojection angle, degrees
    angleChosen = Signal(float)
    modeChosen = Signal(str)
    overlayChanged = Signal(bool, float)
    #: the onion skin's drawing: a view index, or -1 for the view nearest the angle
    onionChosen = Signal(int)

    def __init__(self, modes, parent=None):
        super().__init__(parent)
        self.tabs = QTabBar()
        self.tabs.setObjectName("viewTabs")
        self.tabs.setExpanding(False)
        self.tabs.setDocumentMode(True)
        self.tabs.setToolTip("Input views (keys 1 to 8) and the reprojected model (key 0)")
        self.slider = QSlider(Qt.Orientation.Horizontal)
        self.slider.setObjectName("angleSlider")
        self.slider.setRange(0, 3600)
        self.slider.setPageStep(225)
        self.slider.setToolTip("Reprojection angle; snaps to the input views' angles (Left/Right step)")
        self.angle_label = QLabel("0.0°")
        self.angle_label.setMinimumWidth(48)
        self.mode = QComboBox()
        self.mode.setObjectName("modeCombo")
        self.mode.addItems(list(modes))
        self.mode.setToolTip("How the reprojected view is drawn")
        self.overlay = QCheckBox("Drawing")
        self.overlay.setToolTip("Overlay an input drawing on the model, semi-transparent (the onion skin)")
        self.onion = QComboBox()
        self.onion.setObjectName("onionCombo")
        self.onion.addItem("Nearest view", -1)
        self.onion.setToolTip("Which drawing the onion skin shows: the view nearest the angle, or one view")
        self.onion.setSizeAdjustPolicy(QComboBox.SizeAdjustPolicy.AdjustToMinimumContentsLengthWithIcon)
        self.onion.setMinimumContentsLength(12)        # compact; its list shows the names whole
        self.onion_label = QLabel("")
        self.onion_label.setObjectName("onionLabel")
        self.onion_label.setToolTip("The drawing the onion skin shows")
        self.onion_label.hide()
        self.opacity = QSlider(Qt.Orientation.Horizontal)
        self.opacity.setRange(5, 95)
        self.opacity.setValue(35)
        self.opacity.setMaximumWidth(80)
        self.opacity.setToolTip("Opacity of the overlaid drawing")
        self.angles: list[float] = []
        self._tips: list[str] = []
        self.warnings: dict[int, str] = {}

        bottom = QHBoxLayout()
        bottom.setContentsMargins(6, 0, 6, 0)
        bottom.addWidget(QLabel("Angle"))
        bottom.addWidget(self.slider, 1)
        bottom.addWidget(self.angle_label)
        bottom.addWidget(self.onion_label)
        bottom.addWidget(self.onion)
        # how the model is drawn: the main window puts these in its toolbar
        self.display_controls = QWidget()
        row = QHBoxLayout(self.display_controls)
        row.setContentsMargins(8, 0, 0, 0)
        row.addWidget(QLabel("Mode"))
        row.addWidget(self.mode)
        row.addWidget(self.overlay)
        row.addWidget(self.opacity)
        self.mode.setSizePolicy(QSizePolicy.Policy.Fixed, QSizePolicy.Policy.Fixed)
        self.display_controls.setSizePolicy(QSizePolicy.Policy.Maximum, QSizePolicy.Policy.Preferred)
        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.setSpacing(2)
        layout.addWidget(self.tabs)
        layout.addLayout(bottom)

        self.tabs.currentChanged.connect(self.tabChosen)
        self.slider.valueChanged.connect(self._slider_moved)
        self.mode.currentTextChanged.connect(self.modeChosen)
        self.overlay.toggled.connect(lambda on: self.overlayChanged.emit(on, self.opacity.value() / 100))
        self.opacity.valueChanged.connect(lambda v: self.overlayChanged.emit(self.overlay.isChecked(), v / 100))
        self.onion.currentIndexChanged.connect(lambda _: self.onionChosen.emit(self.onion_view))

    @property
    def onion_view(self) -> int:
        """The view the onion skin is to show, or -1: the one nearest the angle."""
        data = self.onion.currentData()
        return -1 if data is None else int(data)

    def set_onion_label(self, text: str) -> None:
        self.onion_label.setText(text)
        self.onion_label.setVisible(bool(text))

    @property
    def angle(self) -> float:
        return (self.slider.value() / 10.0) % 360.0          # the right end (3600) is 0 degrees too

    def set_views(self, views) -> None:
        """One tab per view ('1 · 45°') and a last one for the model."""
        self.angles = [v.angle_deg % 360.0 for v in views]
        labels = [f"{i + 1} · {v.angle_deg % 360:g}°" for i, v in enumerate(views)] + ["Model"]
        self.tabs.blockSignals(True)
        try:
            while self.tabs.count() > len(labels):
                self.tabs.removeTab(self.tabs.count() - 1)
            for i, text in enumerate(labels):
                if i < self.tabs.count():
                    self.tabs.setTabText(i, text)
                else:
                    self.tabs.addTab(text)
        finally:
            self.tabs.blockSignals(False)
        self._tips = [f"{v.image} (key {i + 1})" if i < 8 else v.image for i, v in enumerate(views)] + \
            ["The reprojected model (0)"]
        self._show_warnings()
        chosen = self.onion_view
        self.onion.blockSignals(True)
        try:
            while self.onion.count() > 1:
                self.onion.removeItem(1)
            for i, v in enumerate(views):
                self.onion.addItem(f"{onion_name(i, v)}", i)
            self.onion.setCurrentIndex(chosen + 1 if 0 <= chosen < len(views) else 0)
        finally:
            self.onion.blockSignals(False)
        if self.onion_view != chosen:                  # the view chosen went: back to the nearest
            self.onionChosen.emit(self.onion_view)

    def set_warnings(self, warnings: dict[int, str]) -> None:
        """A warning badge on the tabs of the views given (0-based), the warning in the tooltip."""
        self.warnings = dict(warnings)
        self._show_warnings()

    def _show_warnings(self) -> None:
        badge = self.style().standardIcon(QStyle.StandardPixmap.SP_MessageBoxWarning)
        for i, tip in enumerate(self._tips):
            warning = self.warnings.get(i)
            self.tabs.setTabIcon(i, badge if warning else QIcon())
            self.tabs.setTabToolTip(i, f"{tip}\n\n{warning}" if warning else tip)

    def set_tab(self, index: int) -> None:
        self.tabs.blockSignals(True)
        self.tabs.setCurrentIndex(index)
        self.tabs.blockSignals(False)

    def set_angle(self, angle: float, emit: bool = True) -> None:
        value = int(round((angle % 360.0) * 10)) % 3600
        if value == 0 and self.slider.value() > 1800:      # 0 degrees at the end the handle is nearer
            value = 3600
        if not emit:
            self.slider.blockSignals(True)
        self.slider.setValue(value)
        self.slider.blockSignals(False)
        self.angle_label.setText(f"{self.angle:.1f}°")

    def _slider_moved(self, value: int) -> None:
        a = snap(value / 10.0, self.angles)
        snapped = int(round(a * 10)) % 3600
        if snapped == 0 and value > 1800:      # snapped to 0 near the right end: stay at that end
            snapped = 3600
        if snapped != value:
            self.slider.blockSignals(True)
            self.slider.setValue(snapped)
            self.slider.blockSignals(False)
        self.angle_label.setText(f"{self.angle:.1f}°")
        self.angleChosen.emit(self.angle)
