"""The Animation panel (issue 16, item 4): the timeline strip of key poses (the project's
`poses`, rest first), Register Keyframe and the player's Play/Pause; and the dialog that asks for
a keyframe drawing, its angle and the pose's name; and the joint editor of the rig (a joint's pivot,
parent, locked axes and limits). The window does the work (ui/pose_tools.py)."""
from __future__ import annotations

from PySide6.QtCore import QItemSelectionModel, Signal
from PySide6.QtWidgets import (QCheckBox, QComboBox, QDialog, QDialogButtonBox, QDoubleSpinBox,
                               QFileDialog, QFormLayout, QFrame, QGridLayout, QHBoxLayout, QLabel, QLineEdit,
                               QListView, QListWidget, QListWidgetItem, QPushButton, QScrollArea, QSizePolicy,
                               QVBoxLayout, QWidget)

AXES = "xyz"


class AnimationPanel(QWidget):
    #: a key pose was chosen on the timeline (its name)
    poseChosen = Signal(str)
    registerRequested = Signal()
    #: Play (True) or Pause (False)
    playToggled = Signal(bool)

    def __init__(self, parent=None):
        super().__init__(parent)
        self.timeline = QListWidget()
        self.timeline.setObjectName("poseTimeline")
        self.timeline.setFlow(QListView.Flow.LeftToRight)
        self.timeline.setWrapping(False)
        self.timeline.setSpacing(3)
        self.timeline.setSelectionMode(QListWidget.SelectionMode.ExtendedSelection)
        self.timeline.setToolTip("Key poses: click one to see it on the Model tab; select two or more "
                                 "(Ctrl+click) to play the in-betweens through them")
        self.timeline.setFixedHeight(self.timeline.fontMetrics().height() * 3)
        self.timeline.setMinimumWidth(40)            # under the canvas only: a small window still fits
        self.timeline.itemClicked.connect(lambda item: self.poseChosen.emit(item.text()))
        self.timeline.itemSelectionChanged.connect(self._update_buttons)
        self._project_open = False
        self.register_button = QPushButton("Register…")
        self.register_button.setObjectName("registerKeyframe")
        self.register_button.setToolTip("Find the pose that matches a drawing of the character; one undo step")
        self.register_button.clicked.connect(self.registerRequested)
        self.play_button = QPushButton("Play")
        self.play_button.setObjectName("playPoses")
        self.play_button.setCheckable(True)
        self.play_button.setToolTip("Play the in-betweens through the selected keys (one: from rest), 25 fps")
        self.play_button.toggled.connect(self.playToggled)
        buttons = QVBoxLayout()
        buttons.addWidget(self.register_button)
        buttons.addWidget(self.play_button)
        lay = QHBoxLayout(self)
        lay.setContentsMargins(4, 4, 4, 4)
        lay.addWidget(self.timeline, 1)
        lay.addLayout(buttons)
        self.joint_editor = JointEditor()
        rig = QScrollArea()                          # a small window still fits: the editor scrolls
        rig.setObjectName("jointEditorScroll")
        rig.setWidget(self.joint_editor)
        rig.setWidgetResizable(True)
        rig.setFrameShape(QFrame.Shape.NoFrame)
        rig.setMinimumWidth(40)
        # its width follows the window, not the editor's: the side panels keep theirs
        rig.setSizePolicy(QSizePolicy.Policy.Ignored, rig.sizePolicy().verticalPolicy())
        rig.setFixedHeight(self.joint_editor.sizeHint().height() + rig.horizontalScrollBar().sizeHint().height())
        lay.addWidget(rig, 4)

    def set_poses(self, names: list[str], current: str) -> None:
        """The timeline's keys (rest first), `current` selected (a selection of several is kept)."""
        selected = set(self.selected_names())
        if names != self.names():
            self.timeline.clear()
            for name in names:
                QListWidgetItem(name, self.timeline)
        if current not in selected or len(selected) < 2:
            selected = {current}
        for i in range(self.timeline.count()):
            item = self.timeline.item(i)
            item.setSelected(item.text() in selected)
            if item.text() == current:
                self.timeline.setCurrentItem(item, QItemSelectionModel.SelectionFlag.NoUpdate)

    def names(self) -> list[str]:
        return [self.timeline.item(i).text() for i in range(self.timeline.count())]

    def selected_names(self) -> list[str]:
        """The selected keys in timeline order."""
        return [item.text() for item in (self.timeline.item(i) for i in range(self.timeline.count()))
                if item.isSelected()]

    def set_playing(self, on: bool) -> None:
        self.play_button.blockSignals(True)
        self.play_button.setChecked(on)
        self.play_button.setText("Pause" if on else "Play")
        self.play_button.blockSignals(False)
        self._update_buttons()

    def set_project_open(self, on: bool) -> None:
        self._project_open = on
        self._update_buttons()

    def _update_buttons(self) -> None:
        """Register with a project open; Play when the keys selected make an animation (rest alone
        does not), and Pause while it plays."""
        playable = self.selected_names() not in ([], ["rest"])
        self.register_button.setEnabled(self._project_open)
        self.play_button.setEnabled(self._project_open and (playable or self.play_button.isChecked()))


class JointEditor(QWidget):
    """The rig's joints, one at a time: its pivot (world units, at rest), the part it hangs from,
    and per axis a lock and the [min, max] limits in degrees. Every change is sent as
    `jointEdited(part, field, value)` (field "pivot": [x, y, z]; "parent": a part; "limits_deg":
    three [lo, hi] pairs) for the window to make one undo step of, or refuse."""

    jointEdited = Signal(str, str, object)

    def __init__(self, parent=None):
        super().__init__(parent)
        self.setObjectName("jointEditor")
        self._rig = None
        self.joint = QComboBox()
        self.joint.setObjectName("rigJoint")
        self.joint.setToolTip("The joint to edit: the part it moves (dragging a part with the pose tool chooses its joint)")
        self.joint.currentTextChanged.connect(self._show_joint)
        self.parent_part = QComboBox()
        self.parent_part.setObjectName("rigParent")
        self.parent_part.setToolTip("The part this joint hangs from (not itself or a part hanging from it)")
        self.parent_part.activated.connect(lambda _: self._send("parent", self.parent_part.currentText()))
        self.pivot = [self._spin(-1e4, 1e4, 3, 0.01, f"rigPivot{a.upper()}", f"The pivot's {a}, world units at rest")
                      for a in AXES]
        for spin in self.pivot:
            spin.valueChanged.connect(lambda _: self._send("pivot", [s.value() for s in self.pivot]))
        self.lock, self.lo, self.hi = [], [], []
        for a in AXES:
            box = QCheckBox()
            box.setObjectName(f"rigLock{a.upper()}")
            box.setAccessibleName(f"Lock {a}")
            box.setToolTip(f"Lock the turn about {a}: limits [0, 0]")
            box.toggled.connect(self._limits_changed)
            self.lock.append(box)
            for side, lst in (("Min", self.lo), ("Max", self.hi)):
                spin = self._spin(-180.0, 180.0, 1, 5.0, f"rig{side}{a.upper()}", f"{side}imum turn about {a}, degrees",
                                  widest="-180.0°")
                spin.setSuffix("°")
                spin.valueChanged.connect(self._limits_changed)
                lst.append(spin)
        # a table of the axes beside the joint and its parent: narrow enough for the dock under
        # the canvas of a 1280-pixel window
        grid = QGridLayout(self)
        grid.setContentsMargins(0, 0, 0, 0)
        grid.setHorizontalSpacing(4)
        grid.setVerticalSpacing(2)
        grid.addWidget(QLabel("Joint"), 1, 0)
        grid.addWidget(self.joint, 1, 1)
        grid.addWidget(QLabel("Parent"), 2, 0)
        grid.addWidget(self.parent_part, 2, 1)
        grid.setColumnMinimumWidth(2, 8)
        for col, title in enumerate(("Pivot", "Lock", "Min", "Max"), start=4):
            grid.addWidget(QLabel(title), 0, col)
        for k, a in enumerate(AXES):
            grid.addWidget(QLabel(a), 1 + k, 3)
            for col, widget in enumerate((self.pivot[k], self.lock[k], self.lo[k], self.hi[k]), start=4):
                grid.addWidget(widget, 1 + k, col)
        for combo in (self.joint, self.parent_part):   # part names in the room left, up to a long one's
            combo.setMaximumWidth(combo.fontMetrics().horizontalAdvance("part_h10_right_front") + 40)
        grid.setColumnStretch(1, 10)                 # the combo boxes take the room first,
        grid.setColumnStretch(8, 1)                  # and on a wide window the rest is packed to the left
        self.setEnabled(False)

    @staticmethod
    def _spin(lo, hi, decimals, step, name, tip, widest="-1500.000") -> QDoubleSpinBox:
        spin = QDoubleSpinBox()
        spin.setObjectName(name)
        spin.setRange(lo, hi)
        spin.setDecimals(decimals)
        spin.setSingleStep(step)
        spin.setKeyboardTracking(False)           # a typed number is one change, on Enter
        spin.setToolTip(tip)
        spin.setMaximumWidth(spin.fontMetrics().horizontalAdvance(widest) + 28)
        return spin

    def set_rig(self, rig, current: str | None = None) -> None:
        """Show `rig` (a Rig, or None: nothing to edit), the joint of part `current` chosen (else
        the one shown, else the first)."""
        self._rig = rig
        parts = [j.part for j in rig.joints] if rig is not None else []
        current = current if current in parts else self.joint.currentText() if self.joint.currentText() in parts \
            else (parts[0] if parts else "")
        self.joint.blockSignals(True)
        if [self.joint.itemText(i) for i in range(self.joint.count())] != parts:
            self.joint.clear()
            self.joint.addItems(parts)
        self.joint.setCurrentText(current)
        self.joint.blockSignals(False)
        self.setEnabled(bool(parts))
        self._show_joint(current)

    def current(self) -> str:
        return self.joint.currentText()

    def _show_joint(self, part: str) -> None:
        widgets = [self.parent_part, *self.pivot, *self.lock, *self.lo, *self.hi]
        for wdg in widgets:
            wdg.blockSignals(True)
        try:
            if self._rig is None or part not in [j.part for j in self._rig.joints]:
                return
            j = self._rig.joint(part)
            self.parent_part.clear()
            self.parent_part.addItems([self._rig.root, *(k.part for k in self._rig.joints)])
            self.parent_part.setCurrentText(j.parent)
            for k in range(3):
                self.pivot[k].setValue(j.pivot[k])
                lo, hi = j.limits_deg[k]
                locked = lo == hi == 0
                self.lock[k].setChecked(locked)
                self.lo[k].setValue(lo)
                self.hi[k].setValue(hi)
                self.lo[k].setEnabled(not locked)
                self.hi[k].setEnabled(not locked)
        finally:
            for wdg in widgets:
                wdg.blockSignals(False)

    def _limits_changed(self, _=None) -> None:
        from toonstudio.animation.rig import LIMIT_DEG
        if self._rig is None or not self.current():
            return
        old = self._rig.joint(self.current()).limits_deg
        limits = []
        for k in range(3):
            if self.lock[k].isChecked():
                limits.append([0.0, 0.0])
            elif old[k][0] == old[k][1] == 0 and self.lo[k].value() == self.hi[k].value() == 0:
                limits.append([-LIMIT_DEG, LIMIT_DEG])       # unlocked: the default limits again
            else:
                limits.append([self.lo[k].value(), self.hi[k].value()])
        self._send("limits_deg", limits)

    def _send(self, field: str, value) -> None:
        if self._rig is not None and self.current():
            self.jointEdited.emit(self.current(), field, value)


class KeyframeDialog(QDialog):
    """The keyframe drawing (drawn in view 1's frame), its view angle and the new pose's name."""

    #: path, angle in degrees, name
    chosen = Signal(str, float, str)

    def __init__(self, parent, name: str, angle_deg: float, folder: str):
        super().__init__(parent)
        self.setObjectName("keyframeDialog")
        self.setWindowTitle("Register Keyframe")
        self.folder = folder
        self.path = QLineEdit()
        browse = QPushButton("Browse…")
        browse.clicked.connect(self._browse)
        row = QHBoxLayout()
        row.addWidget(self.path, 1)
        row.addWidget(browse)
        self.angle = QDoubleSpinBox()
        self.angle.setRange(0.0, 359.9)
        self.angle.setDecimals(1)
        self.angle.setSuffix("°")
        self.angle.setValue(angle_deg % 360.0)
        self.name = QLineEdit(name)
        form = QFormLayout(self)
        form.addRow("Drawing (in view 1's frame)", row)
        form.addRow("View angle", self.angle)
        form.addRow("Pose name", self.name)
        box = QDialogButtonBox(QDialogButtonBox.StandardButton.Ok | QDialogButtonBox.StandardButton.Cancel)
        box.button(QDialogButtonBox.StandardButton.Ok).setText("Register")
        box.accepted.connect(self.accept)
        box.rejected.connect(self.reject)
        form.addRow(box)

    def _browse(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self, "Keyframe drawing", self.folder,
                                              "Drawings (*.png *.jpg *.jpeg *.tif *.tiff *.bmp *.webp *.psd *.ora *.kra)")
        if path:
            self.path.setText(path)

    def accept(self) -> None:
        if not self.path.text().strip():
            return
        super().accept()
        self.chosen.emit(self.path.text().strip(), self.angle.value(), self.name.text().strip())
