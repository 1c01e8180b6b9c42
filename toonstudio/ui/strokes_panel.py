"""The stroke list: select, hide, enable or delete strokes; each row shows the stroke's residual."""
from __future__ import annotations

from PySide6.QtCore import Qt, QTimer, Signal
from PySide6.QtWidgets import (QAbstractItemView, QHBoxLayout, QPushButton, QTreeWidget,
                               QTreeWidgetItem, QVBoxLayout, QWidget)

from toonstudio.ui.strokes import describe, residual_of

COL_ENABLED, COL_SHOWN, COL_ID, COL_WHERE, COL_RESIDUAL = range(5)


class StrokesPanel(QWidget):
    #: stroke id, enabled
    enabledToggled = Signal(str, bool)
    #: stroke id, shown
    visibilityToggled = Signal(str, bool)
    #: stroke ids
    deleteRequested = Signal(list)
    #: stroke ids
    selectionChangedIds = Signal(list)
    #: stroke id (double-click: show the view it was drawn in)
    activated = Signal(str)

    def __init__(self, parent=None):
        super().__init__(parent)
        self.tree = QTreeWidget(self)
        self.tree.setObjectName("strokeList")
        self.tree.setHeaderLabels(["On", "Show", "Stroke", "Drawn in", "Residual"])
        self.tree.setRootIsDecorated(False)
        self.tree.setSelectionMode(QAbstractItemView.SelectionMode.ExtendedSelection)
        self.tree.setToolTip("Strokes refine the model. 'On' applies a stroke, 'Shown' draws it on the "
                             "canvas. The residual is how far the model still is from the stroke, in pixels.")
        for col, width in ((COL_ENABLED, 34), (COL_SHOWN, 44), (COL_ID, 84), (COL_WHERE, 72),
                           (COL_RESIDUAL, 60)):
            self.tree.setColumnWidth(col, width)
        self.delete_button = QPushButton("Delete", self)
        self.delete_button.setToolTip("Delete the selected strokes (Del)")
        self.delete_button.setEnabled(False)
        buttons = QHBoxLayout()
        buttons.addStretch(1)
        buttons.addWidget(self.delete_button)
        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.addWidget(self.tree)
        layout.addLayout(buttons)
        self._updating = False
        self.tree.itemChanged.connect(self._item_changed)
        self.tree.itemSelectionChanged.connect(self._selection_changed)
        self.tree.itemDoubleClicked.connect(lambda item, _col: self.activated.emit(item.data(COL_ID, Qt.ItemDataRole.UserRole)))
        self.delete_button.clicked.connect(lambda: self.deleteRequested.emit(self.selected_ids()))

    def set_strokes(self, strokes: list[dict], hidden: set[str], report: dict | None) -> None:
        selected = set(self.selected_ids())
        self._updating = True
        try:
            self.tree.clear()
            for s in strokes:
                sid = str(s.get("id"))
                residual = residual_of(report, sid)
                item = QTreeWidgetItem(["", "", f"{sid} {s.get('kind', '?')}", describe(s),
                                        "—" if residual is None else f"{residual:.2f} px"])
                item.setData(COL_ID, Qt.ItemDataRole.UserRole, sid)
                item.setFlags(item.flags() | Qt.ItemFlag.ItemIsUserCheckable)
                item.setCheckState(COL_ENABLED, Qt.CheckState.Checked if s.get("enabled", True) else Qt.CheckState.Unchecked)
                item.setCheckState(COL_SHOWN, Qt.CheckState.Unchecked if sid in hidden else Qt.CheckState.Checked)
                item.setTextAlignment(COL_RESIDUAL, Qt.AlignmentFlag.AlignRight | Qt.AlignmentFlag.AlignVCenter)
                self.tree.addTopLevelItem(item)
                item.setSelected(sid in selected)
        finally:
            self._updating = False
        self.delete_button.setEnabled(bool(self.selected_ids()))

    def selected_ids(self) -> list[str]:
        return [i.data(COL_ID, Qt.ItemDataRole.UserRole) for i in self.tree.selectedItems()]

    def select(self, ids) -> None:
        ids = set(ids)
        for k in range(self.tree.topLevelItemCount()):
            item = self.tree.topLevelItem(k)
            item.setSelected(item.data(COL_ID, Qt.ItemDataRole.UserRole) in ids)

    def _item_changed(self, item: QTreeWidgetItem, column: int) -> None:
        if self._updating:
            return
        sid = item.data(COL_ID, Qt.ItemDataRole.UserRole)
        on = item.checkState(column) == Qt.CheckState.Checked
        # Emitted after this handler returns: the receivers refill the tree, which must not
        # delete the item Qt is still notifying about.
        if column == COL_ENABLED:
            QTimer.singleShot(0, lambda: self.enabledToggled.emit(sid, on))
        elif column == COL_SHOWN:
            QTimer.singleShot(0, lambda: self.visibilityToggled.emit(sid, on))

    def _selection_changed(self) -> None:
        ids = self.selected_ids()
        self.delete_button.setEnabled(bool(ids))
        if not self._updating:
            self.selectionChangedIds.emit(ids)
