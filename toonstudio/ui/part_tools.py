"""Part edits, as a part of the main window: the Parts panel's rename, merge and split become
edits of the project's `part_edits` list (reconstruction/part_edits.py), one undo step each; the
rebuild applies them as `toonstudio reconstruct` does, so the app adds no logic of its own."""
from __future__ import annotations

from dataclasses import replace

from toonstudio.reconstruction.part_edits import FIELD


def with_part_edit(project, edit: dict):
    """The project with `edit` appended to its part_edits."""
    edits = list(project.extra.get(FIELD, [])) + [edit]
    return replace(project, extra=dict(project.extra, **{FIELD: edits}))


class PartTools:
    """Mixed into MainWindow (which provides doc, parts_panel, result, resultShown...)."""

    def _setup_parts(self) -> None:
        panel = self.parts_panel
        panel.renameRequested.connect(self.rename_part)
        panel.mergeRequested.connect(self.merge_parts)
        panel.splitRequested.connect(self.split_part)
        self.resultShown.connect(self._refresh_parts)
        self.doc.changed.connect(lambda p: None if p is not None else panel.set_parts([]))

    def _refresh_parts(self, result=None) -> None:
        result = result if result is not None else self.result
        self.parts_panel.set_parts(result.model.parts if result is not None else [],
                                   result.report if result is not None else None)

    def _part_edit(self, edit: dict, text: str) -> bool:
        p = self.doc.project
        if p is None:
            return False
        done = self.doc.edit(with_part_edit(p, edit), text)
        if done:
            self._schedule_rebuild(0)           # one discrete edit: no need to wait for more
        return done

    def rename_part(self, old: str, new: str) -> bool:
        return self._part_edit({"op": "rename", "part": old, "to": new}, f"Rename part {old} to {new}")

    def merge_parts(self, part: str, other: str) -> bool:
        return self._part_edit({"op": "merge", "part": part, "with": other}, f"Merge part {other} into {part}")

    def split_part(self, part: str, height: float) -> bool:
        return self._part_edit({"op": "split", "part": part, "height": round(float(height), 4)},
                               f"Split part {part} at {height:.3f}")
