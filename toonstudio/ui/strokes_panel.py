"""The stroke list: select, hide, enable or delete strokes; each row shows the stroke's residual
(in orange, with the warnings as the row's tooltip, when the rebuild warned about it: skipped, or
undone by a later stroke). Its context menu applies the selected strokes to one side only
(their "mirror": false, for mirror symmetry). Below it, the energy that point and curve strokes
minimise (the project's settings.energy)."""
from __future__ import annotations

from PySide6.QtCore import QEvent, Qt, QTimer, Signal
from PySide6.QtGui import QAction, QBrush, QColor
from PySide6.QtWidgets import (QAbstractItemView, QComboBox, QHBoxLayout, QHeaderView, QLabel, QPushButton,
                               QTreeWidget, QTreeWidgetItem, QVBoxLayout, QWidget)

from toonstudio.ui.strokes import describe, residual_of, skipped, warnings_of

WARNING_COLOR = QColor(230, 120, 0)      # readable on the light and the dark palette
#: (label, settings.energy) of the energy choice
ENERGY_CHOICES = (("Thin plate", "thin_plate"), ("Membrane", "membrane"), ("Minimal", "minimal"))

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
    #: settings.energy chosen (thin_plate, membrane, minimal)
    energyChosen = Signal(str)
    #: stroke ids, one side only (True: "mirror": false)
    oneSideToggled = Signal(list, bool)

    def __init__(self, parent=None):
        super().__init__(parent)
        self.tree = QTreeWidget(self)
        self.tree.setObjectName("strokeList")
        self.tree.setHeaderLabels(["On", "Show", "Stroke", "Drawn in", "Residual"])
        self.tree.setRootIsDecorated(False)
        self.tree.setSelectionMode(QAbstractItemView.SelectionMode.ExtendedSelection)
        self.tree.setToolTip("Strokes refine the model. 'On' applies a stroke, 'Shown' draws it on the "
                             "canvas. The residual is how far the model still is from the stroke, in pixels; "
                             "orange: the rebuild warned about the stroke (hover over it to see why).")
        self.tree.header().setSectionResizeMode(QHeaderView.ResizeMode.ResizeToContents)    # no title cut
        self.tree.installEventFilter(self)       # the arrow keys move in the list, not the model's angle
        self.one_side = QAction("Apply to One Side Only", self.tree)
        self.one_side.setCheckable(True)
        self.one_side.setToolTip("With mirror symmetry on, apply the selected strokes to their own side "
                                 "only, not mirrored to the other")
        self.one_side.triggered.connect(lambda on: self.oneSideToggled.emit(self.selected_ids(), on))
        self.tree.addAction(self.one_side)
        self.tree.setContextMenuPolicy(Qt.ContextMenuPolicy.ActionsContextMenu)
        self.delete_button = QPushButton("Delete", self)
        self.delete_button.setToolTip("Delete the selected strokes (Del)")
        self.delete_button.setEnabled(False)
        self.energy = QComboBox(self)
        for label, value in ENERGY_CHOICES:
            self.energy.addItem(label, value)
        self.energy.setToolTip("What point and curve strokes minimise: thin plate pulls smooth bumps; "
                               "minimal (the paper's least displacement) moves the fewest control points "
                               "and can leave ribs and spikes")
        energy = QHBoxLayout()
        energy.addWidget(QLabel("Smoothness"))
        energy.addWidget(self.energy)
        energy.addStretch(1)
        layout = QVBoxLayout(self)          # the button under the choice: a narrow panel at 900 x 600
        layout.setContentsMargins(0, 0, 0, 0)
        layout.addWidget(self.tree)
        layout.addLayout(energy)
        layout.addWidget(self.delete_button, 0, Qt.AlignmentFlag.AlignRight)
        self._updating = False
        self.tree.itemChanged.connect(self._item_changed)
        self.tree.itemSelectionChanged.connect(self._selection_changed)
        self.tree.itemDoubleClicked.connect(lambda item, _col: self.activated.emit(item.data(COL_ID, Qt.ItemDataRole.UserRole)))
        self.delete_button.clicked.connect(lambda: self.deleteRequested.emit(self.selected_ids()))
        self.energy.activated.connect(lambda k: self.energyChosen.emit(self.energy.itemData(k)))

    def eventFilter(self, watched, event) -> bool:  # noqa: N802 - Qt's name
        if watched is self.tree and event.type() == QEvent.Type.ShortcutOverride and \
                event.key() in (Qt.Key.Key_Left, Qt.Key.Key_Right, Qt.Key.Key_Up, Qt.Key.Key_Down):
            event.accept()                       # the list's own key, before the window's shortcut
        return super().eventFilter(watched, event)

    def set_energy(self, energy: str) -> None:
        """Show the project's energy (without emitting energyChosen: that is for the user's choice)."""
        self.energy.setCurrentIndex(max(self.energy.findData(energy), 0))

    def set_strokes(self, strokes: list[dict], hidden: set[str], report: dict | None) -> None:
        selected = set(self.selected_ids())
        self._updating = True
        try:
            self.tree.clear()
            for s in strokes:
                sid = str(s.get("id"))
                residual = residual_of(report, sid)
                warned = warnings_of(report, sid)
                shown = "skipped" if skipped(report, sid) else "—" if residual is None else f"{residual:.2f} px"
                item = QTreeWidgetItem(["", "", f"{sid} {s.get('kind', '?')}", describe(s), shown])
                if warned:
                    for col in (COL_ID, COL_RESIDUAL):
                        item.setForeground(col, QBrush(WARNING_COLOR))
                    for col in range(COL_RESIDUAL + 1):
                        item.setToolTip(col, "\n".join(warned))
                item.setData(COL_ID, Qt.ItemDataRole.UserRole, sid)
                item.setData(COL_WHERE, Qt.ItemDataRole.UserRole, s.get("mirror", True) is False)
                item.setFlags(item.flags() | Qt.ItemFlag.ItemIsUserCheckable)
                item.setCheckState(COL_ENABLED, Qt.CheckState.Checked if s.get("enabled", True) else Qt.CheckState.Unchecked)
                item.setCheckState(COL_SHOWN, Qt.CheckState.Unchecked if sid in hidden else Qt.CheckState.Checked)
                item.setTextAlignment(COL_RESIDUAL, Qt.AlignmentFlag.AlignRight | Qt.AlignmentFlag.AlignVCenter)
                self.tree.addTopLevelItem(item)
                item.setSelected(sid in selected)
        finally:
            self._updating = False
        self._update_actions()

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

    def _update_actions(self) -> None:
        """Delete and one side for the selection (one side checked when all of it is)."""
        items = self.tree.selectedItems()
        self.delete_button.setEnabled(bool(items))
        self.one_side.setEnabled(bool(items))
        self.one_side.setChecked(bool(items) and all(i.data(COL_WHERE, Qt.ItemDataRole.UserRole) for i in items))

    def _selection_changed(self) -> None:
        ids = self.selected_ids()
        self._update_actions()
        if not self._updating:
            self.selectionChangedIds.emit(ids)
