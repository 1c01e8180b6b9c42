"""The parts list: every part of the model shown, with its colour and heights. A part is renamed
in place (double-click, F2 or Rename), merged with another (Merge…) or split at a height
(Split…); the window makes each an edit of the project's `part_edits` (ui/part_tools.py),
one undo step. Edits the model could not take (their part is gone) are named under it in orange,
with the reasons in the tooltip."""
from __future__ import annotations

from PySide6.QtCore import Qt, QTimer, Signal
from PySide6.QtGui import QColor, QIcon, QPainter, QPixmap
from PySide6.QtWidgets import (QAbstractItemView, QGridLayout, QHeaderView, QInputDialog, QLabel, QPushButton,
                               QTreeWidget, QTreeWidgetItem, QVBoxLayout, QWidget)

from toonstudio.core.model import part_colors
from toonstudio.reconstruction.part_edits import PART_NAME, merge_problem

WARNING_COLOR = QColor(230, 120, 0)
COL_NAME, COL_HEIGHTS = range(2)
SWATCH_PX = 14


def swatch(rgb) -> QIcon:
    """A square of the part's colour (RGB 0..1) with a thin dark edge."""
    pix = QPixmap(SWATCH_PX, SWATCH_PX)
    pix.fill(QColor(60, 60, 60))
    inner = QPixmap(SWATCH_PX - 2, SWATCH_PX - 2)
    inner.fill(QColor.fromRgbF(*rgb))
    p = QPainter(pix)
    p.drawPixmap(1, 1, inner)
    p.end()
    return QIcon(pix)


class PartsPanel(QWidget):
    #: old name, new name
    renameRequested = Signal(str, str)
    #: part, the part it merges with
    mergeRequested = Signal(str, str)
    #: part, height (world units)
    splitRequested = Signal(str, float)

    def __init__(self, parent=None):
        super().__init__(parent)
        self.tree = QTreeWidget(self)
        self.tree.setObjectName("partList")
        self.tree.setHeaderLabels(["Part", "Heights"])
        self.tree.setRootIsDecorated(False)
        self.tree.setSelectionMode(QAbstractItemView.SelectionMode.SingleSelection)
        self.tree.setEditTriggers(QAbstractItemView.EditTrigger.DoubleClicked |
                                  QAbstractItemView.EditTrigger.EditKeyPressed)
        self.tree.setToolTip("The model's parts in their colours. Double-click a name to rename it; "
                             "the heights are in world units, ground at 0.")
        self.tree.header().setSectionResizeMode(QHeaderView.ResizeMode.ResizeToContents)
        self.rename_button = QPushButton("Rename", self)
        self.rename_button.setToolTip("Rename the selected part (F2); one undo step")
        self.merge_button = QPushButton("Merge…", self)
        self.merge_button.setToolTip("Merge with…: make the selected part and one above or below it one part; one undo step")
        self.split_button = QPushButton("Split…", self)
        self.split_button.setToolTip("Split at height…: cut the selected part in two at a height; one undo step")
        self.warnings = QLabel("", self)
        self.warnings.setObjectName("partEditWarnings")
        self.warnings.setWordWrap(True)
        self.warnings.setStyleSheet(f"color: {WARNING_COLOR.name()};")
        self.warnings.hide()
        buttons = QGridLayout()             # two rows: the panel as narrow as the stroke list at 900 x 600
        buttons.addWidget(self.rename_button, 0, 0)
        buttons.addWidget(self.merge_button, 0, 1)
        buttons.addWidget(self.split_button, 1, 0)
        buttons.setColumnStretch(2, 1)
        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.addWidget(self.tree)
        layout.addWidget(self.warnings)
        layout.addLayout(buttons)
        self.dialog: QInputDialog | None = None      # the open Merge or Split dialog
        self._parts: list = []
        self._grid = None
        self._updating = False
        self.tree.itemChanged.connect(self._item_changed)
        self.tree.itemSelectionChanged.connect(self._update_actions)
        self.rename_button.clicked.connect(self.start_rename)
        self.merge_button.clicked.connect(self.merge_dialog)
        self.split_button.clicked.connect(self.split_dialog)
        self._update_actions()

    # ---- showing -----------------------------------------------------------------------------
    def set_parts(self, parts, report: dict | None = None, grid=None) -> None:
        """Show a model's parts (core.model.Part) and the report's skipped part edits; grid: how
        they were sliced (part_edits.LoftGrid), which says which pairs can merge."""
        selected = self.selected_name()
        self._parts, self._grid = list(parts), grid
        self._updating = True
        try:
            self.tree.clear()
            colours = part_colors(self._parts)
            for part in self._parts:
                lo, hi = part.z_range
                item = QTreeWidgetItem([part.name, f"{lo:.2f} to {hi:.2f}"])
                item.setIcon(COL_NAME, swatch(colours[part.name]))
                item.setData(COL_NAME, Qt.ItemDataRole.UserRole, part.name)
                item.setFlags(item.flags() | Qt.ItemFlag.ItemIsEditable)
                item.setTextAlignment(COL_HEIGHTS, Qt.AlignmentFlag.AlignRight | Qt.AlignmentFlag.AlignVCenter)
                self.tree.addTopLevelItem(item)
                item.setSelected(part.name == selected)
        finally:
            self._updating = False
        skipped = [e for e in (report or {}).get("part_edits", []) if e.get("warning")]
        self.warnings.setText("Not applied: " + ", ".join(f"part_edits[{e['edit']}] ({e['op']} {e['part']})"
                                                         for e in skipped) + " — hover for why" if skipped else "")
        self.warnings.setToolTip("\n".join(e["warning"] for e in skipped))
        self.warnings.setVisible(bool(skipped))
        self._update_actions()

    def names(self) -> list[str]:
        return [p.name for p in self._parts]

    def selected_name(self) -> str | None:
        items = self.tree.selectedItems()
        return items[0].data(COL_NAME, Qt.ItemDataRole.UserRole) if items else None

    def select(self, name: str) -> None:
        for k in range(self.tree.topLevelItemCount()):
            item = self.tree.topLevelItem(k)
            item.setSelected(item.data(COL_NAME, Qt.ItemDataRole.UserRole) == name)
            if item.isSelected():
                self.tree.setCurrentItem(item)

    def _part(self, name):
        return next((p for p in self._parts if p.name == name), None)

    def _update_actions(self) -> None:
        one = self.selected_name() is not None
        self.rename_button.setEnabled(one)
        self.merge_button.setEnabled(one and bool(self.merge_candidates(self.selected_name())))
        self.split_button.setEnabled(one)

    # ---- rename ------------------------------------------------------------------------------
    def start_rename(self) -> None:
        items = self.tree.selectedItems()
        if items:
            self.tree.editItem(items[0], COL_NAME)

    def _item_changed(self, item: QTreeWidgetItem, column: int) -> None:
        if self._updating or column != COL_NAME:
            return
        old, new = item.data(COL_NAME, Qt.ItemDataRole.UserRole), item.text(COL_NAME).strip()
        if new == old:
            return
        if not PART_NAME.fullmatch(new) or new in self.names():
            why = "is taken" if new in self.names() else "is not a part name (letters, digits, _ and -)"
            self._updating = True
            item.setText(COL_NAME, old)
            item.setToolTip(COL_NAME, f"{new!r} {why}")
            self._updating = False
            self.warnings.setText(f"Not renamed: {new!r} {why}")
            self.warnings.show()
            return
        # after this handler returns: the receivers refill the tree, which must not delete the
        # item Qt is still notifying about
        QTimer.singleShot(0, lambda: self.renameRequested.emit(old, new))

    # ---- merge and split ---------------------------------------------------------------------
    def merge_candidates(self, name: str) -> list[str]:
        """The parts this one can merge with (part_edits.merge_problem: one above the other, with
        the same sections), those that touch it first."""
        part = self._part(name)
        if part is None or self._grid is None:
            return []

        def joins(i: int) -> bool:
            lower, upper = sorted((self._parts.index(part), i), key=lambda k: self._parts[k].z_range[0])
            return merge_problem(self._parts[lower], self._parts[upper], upper in self._parts[lower].above,
                                 self._grid) is None

        others = [i for i, p in enumerate(self._parts) if p is not part and joins(i)]
        touching = [i for i in others if i in (*part.below, *part.above)]
        return [self._parts[i].name for i in dict.fromkeys(touching + others)]

    def merge_dialog(self) -> QInputDialog | None:
        name = self.selected_name()
        if name is None or not self.merge_candidates(name):
            return None
        dlg = QInputDialog(self)
        dlg.setObjectName("mergeDialog")
        dlg.setWindowTitle("Merge Parts")
        dlg.setLabelText(f"Merge {name} with (a part above or below it):")
        dlg.setComboBoxItems(self.merge_candidates(name))
        dlg.setComboBoxEditable(False)
        dlg.textValueSelected.connect(lambda other: self.mergeRequested.emit(name, other))
        dlg.open()
        self.dialog = dlg
        return dlg

    def split_dialog(self) -> QInputDialog | None:
        name = self.selected_name()
        part = self._part(name)
        if part is None:
            return None
        lo, hi = part.z_range
        dlg = QInputDialog(self)
        dlg.setObjectName("splitDialog")
        dlg.setWindowTitle("Split Part")
        dlg.setInputMode(QInputDialog.InputMode.DoubleInput)
        dlg.setLabelText(f"Split {name} at the height (world units, {lo:.3f} to {hi:.3f}):")
        dlg.setDoubleDecimals(3)
        dlg.setDoubleRange(lo, hi)
        dlg.setDoubleStep(0.01)
        dlg.setDoubleValue(round((lo + hi) / 2, 3))
        dlg.doubleValueSelected.connect(lambda h: self.splitRequested.emit(name, float(h)))
        dlg.open()
        self.dialog = dlg
        return dlg
