"""Export: the model (GLB, OBJ), the current view (PNG, SVG lines), a turntable, a contact sheet."""
from __future__ import annotations

from pathlib import Path

from PySide6.QtCore import Signal
from PySide6.QtWidgets import (QCheckBox, QComboBox, QDialog, QDialogButtonBox, QFileDialog,
                               QFormLayout, QHBoxLayout, QLabel, QLineEdit, QPushButton, QSpinBox)

#: kind -> (label, file suffix, uses a render mode)
KINDS = {
    "glb": ("Model, glTF binary (.glb)", ".glb", False),
    "obj": ("Model, Wavefront (.obj)", ".obj", False),
    "png": ("Current view, image (.png)", ".png", True),
    "svg": ("Current view, line drawing (.svg)", ".svg", False),
    "turntable": ("Turntable, animation (.gif)", ".gif", True),
    "contact_sheet": ("Contact sheet, 8 angles (.png)", ".png", True),
}


class ExportDialog(QDialog):
    #: kind, path, mode, transparent, frames
    exportChosen = Signal(str, str, str, bool, int)

    def __init__(self, parent, modes, mode: str, folder: str):
        super().__init__(parent)
        self.setObjectName("exportDialog")
        self.setWindowTitle("Export")
        self.folder = folder
        self.kind = QComboBox()
        for key, (label, _, _) in KINDS.items():
            self.kind.addItem(label, key)
        self.mode = QComboBox()
        self.mode.addItems(list(modes))
        self.mode.setCurrentText(mode)
        self.mode.setToolTip("The renderer's mode for images")
        self.transparent = QCheckBox("Transparent background")
        self.frames = QSpinBox()
        self.frames.setRange(4, 360)
        self.frames.setValue(36)
        self.frames.setToolTip("Frames in one turn")
        self.path = QLineEdit()
        browse = QPushButton("Browse…")
        row = QHBoxLayout()
        row.addWidget(self.path, 1)
        row.addWidget(browse)
        form = QFormLayout(self)
        form.addRow("Export", self.kind)
        form.addRow("Mode", self.mode)
        form.addRow("", self.transparent)
        form.addRow("Frames", self.frames)
        form.addRow("File", row)
        self.problem = QLabel("")
        self.problem.setObjectName("exportProblem")
        self.problem.setStyleSheet("color: #d33;")
        self.problem.setWordWrap(True)
        self.problem.hide()
        form.addRow(self.problem)
        buttons = QDialogButtonBox(QDialogButtonBox.StandardButton.Ok | QDialogButtonBox.StandardButton.Cancel)
        buttons.button(QDialogButtonBox.StandardButton.Ok).setText("Export")
        form.addRow(buttons)
        self.kind.currentIndexChanged.connect(self._kind_changed)
        browse.clicked.connect(self._browse)
        self.path.textChanged.connect(self.problem.hide)
        buttons.accepted.connect(self._accept)
        buttons.rejected.connect(self.reject)
        self._kind_changed()

    def _kind_changed(self) -> None:
        key = self.kind.currentData()
        _, suffix, uses_mode = KINDS[key]
        self.mode.setEnabled(uses_mode)
        self.transparent.setEnabled(key == "png")
        self.frames.setEnabled(key == "turntable")
        current = self.path.text().strip()
        stem = Path(current).stem if current else "export"
        base = Path(current).parent if current else Path(self.folder)
        self.path.setText(str(base / f"{stem}{suffix}"))

    def _browse(self) -> None:
        path, _ = QFileDialog.getSaveFileName(self, "Export to", self.path.text())
        if path:
            self.path.setText(path)

    def _accept(self) -> None:
        """Export, unless the file's folder does not exist: then say so and stay open."""
        text = self.path.text().strip()
        if not text:
            return
        folder = Path(text).expanduser().parent
        if not folder.is_dir():
            self.problem.setText(f"The folder {folder} does not exist")
            self.problem.show()
            return
        self.exportChosen.emit(self.kind.currentData(), str(Path(text).expanduser()), self.mode.currentText(),
                               self.transparent.isChecked(), self.frames.value())
        self.accept()
