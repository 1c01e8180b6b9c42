"""The Animation panel (issue 16, item 4): the timeline strip of key poses (the project's
`poses`, rest first), Register Keyframe and the player's Play/Pause; and the dialog that asks for
a keyframe drawing, its angle and the pose's name. The window does the work (ui/pose_tools.py)."""
from __future__ import annotations

from PySide6.QtCore import QItemSelectionModel, Signal
from PySide6.QtWidgets import (QDialog, QDialogButtonBox, QDoubleSpinBox, QFileDialog, QFormLayout,
                               QHBoxLayout, QLineEdit, QListView, QListWidget, QListWidgetItem,
                               QPushButton, QVBoxLayout, QWidget)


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
