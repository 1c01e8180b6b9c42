"""Export: the model (NURBS: 3dm, STEP, IGES; meshes: GLB, OBJ, STL; its model.json), the current
view (PNG, SVG lines), a turntable, a contact sheet."""
from __future__ import annotations

from pathlib import Path

from PySide6.QtCore import Signal
from PySide6.QtWidgets import (QCheckBox, QComboBox, QDialog, QDialogButtonBox, QDoubleSpinBox, QFileDialog,
                               QFormLayout, QHBoxLayout, QLabel, QLineEdit, QPushButton, QSpinBox)

from toonstudio.core.atomic import check_replaceable
from toonstudio.io.export import DEFAULT_UP, MESH_FORMATS

#: kind -> (label, file suffix, uses a render mode)
KINDS = {
    "3dm": ("Model, Rhino NURBS surfaces (.3dm)", ".3dm", False),
    "step": ("Model, STEP NURBS solids for CAD (.step)", ".step", False),
    "iges": ("Model, IGES NURBS surfaces (.igs)", ".igs", False),
    "glb": ("Model, glTF binary with materials (.glb)", ".glb", False),
    "obj": ("Model, Wavefront with materials (.obj, .mtl)", ".obj", False),
    "stl": ("Model, STL mesh (.stl)", ".stl", False),
    "json": ("Model, toonstudio model (.json)", ".json", False),
    "png": ("Current view, image (.png)", ".png", True),
    "svg": ("Current view, line drawing (.svg)", ".svg", False),
    "turntable": ("Turntable, animation (.gif)", ".gif", True),
    "contact_sheet": ("Contact sheet, 8 angles (.png)", ".png", True),
}


#: the file suffixes a kind is written under, where there is more than its own
SUFFIXES = {"turntable": (".gif", ".mp4"), "iges": (".igs", ".iges"), "step": (".step", ".stp")}


class ExportDialog(QDialog):
    #: kind, path, mode, transparent, frames, mesh: (chord tolerance in px of view 0, up axis),
    #: each None where the kind has none
    exportChosen = Signal(str, str, str, bool, int, object)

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
        self.tolerance = QDoubleSpinBox()
        self.tolerance.setRange(0.01, 10.0)
        self.tolerance.setSingleStep(0.05)
        self.tolerance.setValue(0.25)
        self.tolerance.setSuffix(" px")
        self.tolerance.setToolTip("Mesh detail: how far a triangle may be off the surface, in pixels of the first "
                                  "drawing (smaller: more triangles)")
        self.up = QComboBox()
        self.up.addItems(["y", "z"])
        self.up.setToolTip("The up axis: y for Blender, Maya and game engines; z keeps toonstudio's world")
        self._confirmed = ""                    # the existing file the user chose to replace
        self.path = QLineEdit()
        self.path.setMinimumWidth(self.path.fontMetrics().averageCharWidth() * 64)     # a whole path shows
        browse = QPushButton("Browse…")
        row = QHBoxLayout()
        row.addWidget(self.path, 1)
        row.addWidget(browse)
        form = QFormLayout(self)
        form.addRow("Export", self.kind)
        form.addRow("Mode", self.mode)
        form.addRow("", self.transparent)
        form.addRow("Frames", self.frames)
        form.addRow("Mesh tolerance", self.tolerance)
        form.addRow("Up axis", self.up)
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
        self.tolerance.setEnabled(key in MESH_FORMATS)
        self.up.setEnabled(key in ("obj", "stl"))
        if key in DEFAULT_UP:
            self.up.setCurrentText(DEFAULT_UP[key])
        current = self.path.text().strip()
        stem = Path(current).stem if current else "export"
        base = Path(current).parent if current else Path(self.folder)
        self.path.setText(str(base / f"{stem}{suffix}"))

    def _browse(self) -> None:
        path, _ = QFileDialog.getSaveFileName(self, "Export to", self.path.text())
        if path:
            self.path.setText(path)

    def _accept(self) -> None:
        """Export, unless the file cannot be written (its folder missing, a folder or a device in
        its place, a suffix its kind is not written under), or exists and this is the first press:
        then say so and stay open (a second press replaces the file)."""
        text = self.path.text().strip()
        if not text:
            return
        key = self.kind.currentData()
        try:
            path = Path(text).expanduser()
        except RuntimeError:                        # ~name of no user here
            self._say(f"{text.split('/')[0]}: there is no such home folder")
            return
        allowed = SUFFIXES.get(key, (KINDS[key][1],))
        if not path.parent.is_dir():
            self._say(f"The folder {path.parent} does not exist")
            return
        try:
            check_replaceable(path)
        except OSError as exc:
            self._say(str(exc))
            return
        if path.suffix.lower() not in allowed:
            self._say(f"{path.name}: this export is written as {' or '.join(allowed)}")
            return
        if path.exists() and self._confirmed != str(path):
            self._confirmed = str(path)
            self._say(f"{path.name} exists: press Export again to replace it")
            return
        mesh = (self.tolerance.value() if key in MESH_FORMATS else None,
                self.up.currentText() if key in ("obj", "stl") else None)
        self.exportChosen.emit(key, str(path), self.mode.currentText(), self.transparent.isChecked(),
                               self.frames.value(), mesh)
        self.accept()

    def _say(self, text: str) -> None:
        self.problem.setText(text)
        self.problem.show()
