"""Part edits, as a part of the main window: the Parts panel's rename, merge and split become
edits of the project's `part_edits` list (reconstruction/part_edits.py), one undo step each; the
rebuild applies them as `toonstudio reconstruct` does, so the app adds no logic of its own."""
from __future__ import annotations

from dataclasses import replace

from toonstudio.reconstruction.part_edits import FIELD, LoftGrid


def with_part_edit(project, edit: dict):
    """The project with `edit` appended to its part_edits; a rename also renames the part where
    the rig and the key poses name it (`rig.root`, `rig.joints[i].part` and `.parent`,
    `poses.NAME.rotations_deg`), so they still fit the model."""
    extra = dict(project.extra, **{FIELD: list(project.extra.get(FIELD, [])) + [edit]})
    if edit["op"] == "rename":
        extra = renamed_in_rig(extra, edit["part"], edit["to"])
    return replace(project, extra=extra)


def renamed_in_rig(extra: dict, old: str, new: str) -> dict:
    """A project's `extra` with part `old` called `new` in its rig and poses (left as they are
    where they are not shaped as docs/project-format.md says: their checks report that)."""
    out = dict(extra)
    rig = extra.get("rig")
    if isinstance(rig, dict):
        rig = dict(rig)
        if rig.get("root") == old:
            rig["root"] = new
        if isinstance(rig.get("joints"), list):
            rig["joints"] = [{**j, **{k: new for k in ("part", "parent") if j.get(k) == old}}
                             if isinstance(j, dict) else j for j in rig["joints"]]
        out["rig"] = rig
    poses = extra.get("poses")
    if isinstance(poses, dict):
        out["poses"] = {name: {**pose, "rotations_deg": {new if k == old else k: v
                                                          for k, v in pose["rotations_deg"].items()}}
                        if isinstance(pose, dict) and isinstance(pose.get("rotations_deg"), dict) else pose
                        for name, pose in poses.items()}
    return out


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
        if result is None:
            self.parts_panel.set_parts([])
            return
        grid = LoftGrid.of(self.doc.project.settings, result.model.views[0].frame.scale)
        self.parts_panel.set_parts(result.model.parts, result.report, grid)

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
