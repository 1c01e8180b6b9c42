"""The open project: the current immutable snapshot, its file, its undo stack and dirty state."""
from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

from PySide6.QtCore import QObject, Signal
from PySide6.QtGui import QUndoStack

from toonstudio.io.project import Project, load_project, save_project
from toonstudio.ui.commands import ProjectCommand
from toonstudio.ui.project_files import portable_copy


def same_project(a: Project | None, b: Project | None) -> bool:
    """Equal as files (the dataclass equality ignores `extra`, where strokes and settings live)."""
    if a is None or b is None:
        return a is b
    return a.folder == b.folder and a.to_dict() == b.to_dict()


#: fields of the project file the model does not depend on: a key pose's edit needs no rebuild
NOT_MODEL = ("rig", "poses")


def snapshot_key(project: Project) -> str:
    """A key that changes whenever the pipeline's input does: the document (less NOT_MODEL) plus
    each image's identity on disk, the part drawings' too (a drawing edited outside toonstudio
    gets a new key)."""
    stats = []
    for i, view in enumerate(project.views):
        for part in (None, *view.parts):        # a part drawing rewritten in place (the Regions tool) too
            try:
                st = project.image_path(i, part).stat()
                stats.append([st.st_mtime_ns, st.st_size])
            except OSError:
                stats.append(None)
    doc = {k: v for k, v in project.to_dict().items() if k not in NOT_MODEL}
    return json.dumps([str(project.folder), doc, stats], sort_keys=True, default=str)


def strokes_added(earlier: str, later: str) -> bool:
    """Whether the snapshot key `later` is `earlier` with strokes appended to its own, all else
    the same (snapshot_key's [folder, document, image stats])."""
    (folder, doc, stats), (folder2, doc2, stats2) = json.loads(earlier), json.loads(later)
    strokes, strokes2 = doc.pop("strokes", []), doc2.pop("strokes", [])
    return (folder, doc, stats) == (folder2, doc2, stats2) and len(strokes2) > len(strokes) \
        and strokes2[:len(strokes)] == strokes


class Document(QObject):
    #: the new Project (or None)
    changed = Signal(object)
    #: dirty (True when there are unsaved changes)
    dirtyChanged = Signal(bool)
    #: the file path, or None for an untitled project
    pathChanged = Signal(object)

    def __init__(self, parent=None):
        super().__init__(parent)
        self.undo_stack = QUndoStack(self)
        self.project: Project | None = None
        self.path: Path | None = None
        self._unsaved_new = False
        self.undo_stack.cleanChanged.connect(self._clean_changed)

    def _clean_changed(self, clean: bool) -> None:
        # computed from `clean`: the stack may be on its way out when it says so
        self.dirtyChanged.emit(self.project is not None and (self._unsaved_new or not clean))

    @property
    def dirty(self) -> bool:
        return self.project is not None and (self._unsaved_new or not self.undo_stack.isClean())

    # ---- edits -----------------------------------------------------------------------------
    def edit(self, after: Project, text: str, merge_key=None) -> bool:
        """Push an undoable change to `after`. Returns False (and does nothing) for a no-op."""
        if self.project is None or same_project(after, self.project):
            return False
        self.undo_stack.push(ProjectCommand(self, self.project, after, text, merge_key))
        return True

    def discard(self, merge_key) -> bool:
        """Take back the newest edit if it carries `merge_key` (a cancelled drag), leaving no undo
        or redo step. Returns whether there was one."""
        n = self.undo_stack.index()
        cmd = self.undo_stack.command(n - 1) if n == self.undo_stack.count() and n else None
        if merge_key is None or not isinstance(cmd, ProjectCommand) or cmd.merge_key != merge_key:
            return False
        before = cmd.before
        cmd.setObsolete(True)
        self.undo_stack.undo()      # deletes an obsolete command, without calling its undo()
        self.apply(before)
        return True

    def apply(self, project: Project) -> None:
        """Replace the snapshot (commands call this). Emits `changed`."""
        self.project = project
        self.changed.emit(project)

    # ---- files -----------------------------------------------------------------------------
    def reset(self, project: Project | None, path: Path | None, dirty: bool = False) -> None:
        """A newly opened, created or restored project: a fresh undo history."""
        was = self.dirty
        self.undo_stack.clear()
        self.path = Path(path) if path else None
        self._unsaved_new = bool(dirty)
        self.apply(project)
        self.pathChanged.emit(self.path)
        if was != self.dirty:
            self.dirtyChanged.emit(self.dirty)

    def open(self, path) -> Project:
        """Load a project file (raises ProjectError, leaving the current project as it is)."""
        project = load_project(path)
        self.reset(project, Path(path).resolve())
        return project

    def save(self, path=None) -> Path:
        """Save atomically (to `path` for Save As). Drawings outside the project's folder are copied
        into it first, so the folder is portable; the snapshot and its undo history are then
        rebased onto the copies (not an undo step)."""
        target = Path(path).resolve() if path else self.path
        if target is None:
            raise ValueError("save: the project has no file yet; use Save As")
        project = portable_copy(self.project, target)
        save_project(project, target)
        if not same_project(project, self.project):
            # Same content, new folder/paths: swap it into the history so undo stays coherent.
            self._rebase(self.project, project)
        self.path = target
        self._unsaved_new = False
        self.undo_stack.setClean()
        self.pathChanged.emit(self.path)
        self.dirtyChanged.emit(self.dirty)
        return target

    def _rebase(self, old: Project, new: Project) -> None:
        """After Save As moved the drawings, point every snapshot in the history at the copies."""
        mapping = {}
        for i, (was, now) in enumerate(zip(old.views, new.views)):
            mapping[str(old.image_path(i))] = now.image
            mapping.update({str(old.image_path(i, name)): now.parts[name] for name in was.parts})

        def moved(p: Project) -> Project:
            def path(i: int, part: str | None = None) -> str:
                key = str(p.image_path(i, part))
                return mapping.get(key, key)
            views = tuple(replace(v, image=path(i), parts={name: path(i, name) for name in v.parts})
                          for i, v in enumerate(p.views))
            return replace(p, views=views, folder=new.folder)

        for i in range(self.undo_stack.count()):
            cmd = self.undo_stack.command(i)
            if isinstance(cmd, ProjectCommand):
                cmd.before, cmd.after = moved(cmd.before), moved(cmd.after)
        self.project = new
        self.changed.emit(new)
