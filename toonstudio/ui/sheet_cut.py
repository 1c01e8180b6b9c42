"""Cutting one model-sheet image into views: drag a rectangle around each figure, in turn order."""
from __future__ import annotations

from pathlib import Path

from PySide6.QtCore import QRectF, Signal
from PySide6.QtGui import QImage
from PySide6.QtWidgets import QDialog, QDialogButtonBox, QLabel, QPushButton, QVBoxLayout

from toonstudio.ui.canvas import Canvas


class SheetCutDialog(QDialog):
    #: [(x, y, w, h)] in sheet pixels, in the order drawn
    cropsChosen = Signal(list)

    def __init__(self, sheet: Path, image: QImage, parent=None):
        super().__init__(parent)
        self.setObjectName("sheetCutDialog")
        self.setWindowTitle(f"Cut {sheet.name} into views")
        self.resize(900, 640)
        self.rects: list[QRectF] = []
        self.canvas = Canvas(self)
        self.canvas.set_picture(image)
        self.canvas.set_tool("rect")
        self.hint = QLabel()
        self.undo_button = QPushButton("Remove Last")
        self.undo_button.setToolTip("Remove the last rectangle")
        self.buttons = QDialogButtonBox(QDialogButtonBox.StandardButton.Ok | QDialogButtonBox.StandardButton.Cancel)
        self.buttons.addButton(self.undo_button, QDialogButtonBox.ButtonRole.ActionRole)
        self.buttons.button(QDialogButtonBox.StandardButton.Ok).setText("Create Views")
        layout = QVBoxLayout(self)
        layout.addWidget(self.hint)
        layout.addWidget(self.canvas, 1)
        layout.addWidget(self.buttons)
        self.canvas.rectDrawn.connect(self._added)
        self.undo_button.clicked.connect(self._remove_last)
        self.buttons.accepted.connect(self._accept)
        self.buttons.rejected.connect(self.reject)
        self._update()

    def _added(self, rect: QRectF) -> None:
        self.rects.append(rect)
        self._update()

    def _remove_last(self) -> None:
        if self.rects:
            self.rects.pop()
            self._update()

    def _update(self) -> None:
        self.canvas.set_rects(self.rects)
        n = len(self.rects)
        self.hint.setText(f"Drag a rectangle around each view, in turn-around order (front first). "
                          f"{n} view{'s' if n != 1 else ''} so far; angles are spread evenly, and can be "
                          f"set afterwards.")
        self.buttons.button(QDialogButtonBox.StandardButton.Ok).setEnabled(n >= 2)
        self.undo_button.setEnabled(n > 0)

    def _accept(self) -> None:
        self.cropsChosen.emit([(r.x(), r.y(), r.width(), r.height()) for r in self.rects])
        self.accept()
