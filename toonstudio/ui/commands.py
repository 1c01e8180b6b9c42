"""Undoable edits. A project is an immutable value, so every edit is "before -> after" of a snapshot.

Commands that carry the same `merge_key` merge when pushed back to back: one axis drag (all its
mouse moves share a drag id) becomes one undo step, or none if it ends where it began.
"""
from __future__ import annotations

from PySide6.QtGui import QUndoCommand

MERGEABLE = 1


class ProjectCommand(QUndoCommand):
    def __init__(self, document, before, after, text: str, merge_key=None):
        super().__init__(text)
        self.document = document
        self.before, self.after = before, after
        self.merge_key = merge_key

    def id(self) -> int:  # noqa: A003 - Qt's name
        return MERGEABLE if self.merge_key is not None else -1

    def mergeWith(self, other) -> bool:  # noqa: N802 - Qt's name
        from toonstudio.ui.document import same_project     # (document imports this module)

        if not isinstance(other, ProjectCommand) or other.merge_key != self.merge_key:
            return False
        self.after = other.after
        # a drag that ends where it began is no edit: QUndoStack drops an obsolete command
        self.setObsolete(same_project(self.after, self.before))
        return True

    def redo(self) -> None:
        self.document.apply(self.after)

    def undo(self) -> None:
        self.document.apply(self.before)
