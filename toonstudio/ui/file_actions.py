"""The File menu's work, as a part of the main window: open, save, new projects, recovery, drops.

Dialogs are non-blocking (`open()`), and every action has a plain method that takes paths
(`open_project`, `save_to`, `new_from_drawings`, ...), which is what the dialogs, drag and drop
and the tests call. A failure shows an error dialog and leaves the open project as it was.
"""
from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path

from PySide6.QtCore import Qt
from PySide6.QtWidgets import QFileDialog, QMessageBox

from toonstudio.reconstruction.images import SUPPORTED_EXTENSIONS, load_image
from toonstudio.io.project import ProjectError
from toonstudio.ui import strokes as stroke_data
from toonstudio.io.recovery import find_recoveries, remove_recovery
from toonstudio.ui.document import snapshot_key
from toonstudio.ui.qimages import rgb_of, to_qimage
from toonstudio.ui.worker import describe_error

MAX_RECENT = 8
IMAGE_FILTER = f"Drawings ({' '.join('*' + ext for ext in SUPPORTED_EXTENSIONS)})"
PROJECT_FILTER = "toonstudio projects (*.json)"


class FileActions:
    """Mixed into MainWindow (which provides doc, settings, data_dir, show_error, _status...)."""

    def recent_files(self) -> list[str]:
        value = self.settings.value("recent", [])
        if isinstance(value, str):
            value = [value]
        return [str(v) for v in (value or [])]

    def _add_recent(self, path: Path) -> None:
        items = [str(path)] + [p for p in self.recent_files() if p != str(path)]
        self.settings.setValue("recent", items[:MAX_RECENT])
        self._refresh_recent_menu()

    def _forget_recent(self, path: Path) -> None:
        self.settings.setValue("recent", [p for p in self.recent_files() if p != str(path)])
        self._refresh_recent_menu()

    def _refresh_recent_menu(self) -> None:
        self.recent_menu.clear()
        items = self.recent_files()
        for i, p in enumerate(items):
            a = self.recent_menu.addAction(f"&{i + 1} {p}")
            a.triggered.connect(lambda _=False, path=p: self._confirm_discard(lambda: self.open_project(path)))
        self.recent_menu.setEnabled(bool(items))

    def _confirm_discard(self, then) -> None:
        """Run `then` once unsaved changes are saved or discarded (asks first when dirty)."""
        if not self.doc.dirty:
            then()
            return
        box = QMessageBox(QMessageBox.Icon.Question, "Unsaved changes",
                          f"Save the changes to {self.doc.path.name if self.doc.path else 'the project'}?",
                          QMessageBox.StandardButton.Save | QMessageBox.StandardButton.Discard |
                          QMessageBox.StandardButton.Cancel, self)
        box.setObjectName("unsavedDialog")
        box.setWindowModality(Qt.WindowModality.WindowModal)

        def done(button) -> None:
            role = box.standardButton(button)
            if role == QMessageBox.StandardButton.Save:
                if self.doc.path is None:
                    self.save_as_dialog(after=then)
                elif self.save():
                    then()
            elif role == QMessageBox.StandardButton.Discard:
                then()

        box.buttonClicked.connect(done)
        box.open()
        self.unsaved_prompt = box

    def _file_dialog(self, title: str, accept_save: bool, name_filter: str, on_file, many: bool = False,
                     directory: str | None = None) -> QFileDialog:
        dlg = QFileDialog(self, title, directory or str(self.doc.project.folder if self.doc.project else Path.home()))
        dlg.setObjectName("fileDialog")
        dlg.setOption(QFileDialog.Option.DontUseNativeDialog, os.environ.get("QT_QPA_PLATFORM") == "offscreen")
        dlg.setNameFilter(name_filter)
        if accept_save:
            dlg.setAcceptMode(QFileDialog.AcceptMode.AcceptSave)
            dlg.setDefaultSuffix("json")
        else:
            dlg.setFileMode(QFileDialog.FileMode.ExistingFiles if many else QFileDialog.FileMode.ExistingFile)
        if many:
            dlg.filesSelected.connect(on_file)
        else:
            dlg.fileSelected.connect(on_file)
        dlg.open()
        self.file_dialog = dlg
        return dlg

    def open_dialog(self) -> None:
        self._confirm_discard(lambda: self._file_dialog("Open project", False, PROJECT_FILTER, self.open_project))

    def open_sample(self) -> None:
        self._confirm_discard(self._open_sample_untitled)

    def _open_sample_untitled(self) -> bool:
        """The bundled sample as an untitled project: its drawings are read where they are, and
        Save goes to Save As, which copies them, so nothing is ever written into the bundled data."""
        from toonstudio.io.project import load_project
        from toonstudio.resources import sample_project
        try:
            project = load_project(sample_project())
        except (ProjectError, OSError) as exc:
            self.show_error("Cannot open the sample", str(exc))
            return False
        self.doc.reset(project, None)
        self._new_session_state()
        self._status("Opened the sample: use Save As to keep your changes")
        return True

    def open_project(self, path) -> bool:
        """Open a project file. On error: a dialog, and the current project stays as it was."""
        self._opened_unbuilt = True                 # before: a cached model is shown at once
        try:
            self.doc.open(path)
        except (ProjectError, OSError, ValueError) as exc:
            self._opened_unbuilt = False
            self.show_error("Cannot open project", str(exc))
            if not Path(path).exists():
                self._forget_recent(Path(path).resolve())
            return False
        self._new_session_state()
        self._add_recent(Path(path).resolve())
        self._status(f"Opened {path}")
        return True

    def save(self) -> bool:
        if self.doc.project is None:
            return False
        if self.doc.path is None:
            self.save_as_dialog()
            return False
        return self.save_to(self.doc.path)

    def save_as_dialog(self, *_checked, after=None) -> None:
        def chosen(path: str) -> None:
            if self.save_to(path) and after is not None:
                after()
        start = str(self.doc.path.parent if self.doc.path else Path.home())
        self._file_dialog("Save project as", True, PROJECT_FILTER, chosen, directory=start)

    def save_to(self, path) -> bool:
        """Save (atomically) to `path`; drawings outside its folder are copied in."""
        before = self.doc.project
        old_key = self._result_key
        try:
            target = self.doc.save(path)
        except (OSError, ValueError) as exc:
            self.show_error("Cannot save", str(exc))
            return False
        if self.result is not None and old_key == snapshot_key(before) and self.doc.project is not before:
            # the same drawings, copied: the current model is this snapshot's model too
            self._remember(snapshot_key(self.doc.project), self.result)
            self._result_key = snapshot_key(self.doc.project)
            self._schedule_rebuild()        # finds the model in place: the queued rebuild is dropped
        if self.autosave is not None:
            self.autosave.discard()
        self._add_recent(target)
        self._status(f"Saved {target}")
        return True

    def new_from_drawings_dialog(self) -> None:
        self._confirm_discard(lambda: self._file_dialog("Drawings, one per view", False, IMAGE_FILTER,
                                                        self.new_from_drawings, many=True))

    def new_from_drawings(self, paths) -> bool:
        from toonstudio.ui.project_files import project_from_drawings
        try:
            project = project_from_drawings(paths)
        except (OSError, ValueError) as exc:
            self.show_error("Cannot use these drawings", describe_error(exc))
            return False
        return self._start_unsaved(project, f"New project from {len(paths)} drawings")

    def new_from_sheet_dialog(self) -> None:
        self._confirm_discard(lambda: self._file_dialog("Model sheet", False, IMAGE_FILTER, self.cut_sheet))

    def cut_sheet(self, path) -> None:
        from toonstudio.ui.sheet_cut import SheetCutDialog
        try:
            image = load_image(path)
        except (OSError, ValueError) as exc:
            self.show_error("Cannot read the model sheet", describe_error(exc))
            return
        dlg = SheetCutDialog(Path(path), to_qimage(rgb_of(image)), self)
        dlg.cropsChosen.connect(lambda rects: self.new_from_sheet(path, rects))
        dlg.open()
        self.sheet_dialog = dlg

    def new_from_sheet(self, sheet_path, rects) -> bool:
        from toonstudio.ui.project_files import crop_sheet, project_from_drawings, staging_folder
        try:
            out = staging_folder(self.data_dir / "sheets")
            crops = crop_sheet(sheet_path, rects, out / "views")
            project = replace(project_from_drawings(crops, name=Path(sheet_path).stem), folder=out)
            project = replace(project, views=tuple(replace(v, image=f"views/{Path(v.image).name}")
                                                   for v in project.views))
        except (OSError, ValueError) as exc:
            self.show_error("Cannot cut the model sheet", describe_error(exc))
            return False
        return self._start_unsaved(project, f"{len(crops)} views cut from {Path(sheet_path).name}")

    def _start_unsaved(self, project, what: str) -> bool:
        """Open a new, not yet saved project made from drawings; what: how it was made."""
        self.doc.reset(project, None, dirty=True)
        self._new_session_state()
        self._status(f"{what}: calibrate each view")
        return True

    def add_drawing_dialog(self) -> None:
        self._file_dialog("Add drawings", False, IMAGE_FILTER, self.add_drawings, many=True)

    def _check_drawing(self, path) -> bool:
        try:
            load_image(path)
        except (OSError, ValueError) as exc:
            self.show_error("Cannot read the drawing", describe_error(exc))
            return False
        return True

    def add_drawings(self, paths) -> bool:
        """Add one view per drawing. A drawing that cannot be read shows an error; nothing changes."""
        from toonstudio.ui.project_files import free_angle, guess_view
        p = self.doc.project
        if p is None:
            return self.new_from_drawings(paths)
        views = list(p.views)
        for path in paths:
            try:
                image = load_image(path)
            except (OSError, ValueError) as exc:
                self.show_error("Cannot read the drawing", describe_error(exc))
                return False
            views.append(guess_view(str(Path(path).resolve()), image, free_angle(v.angle_deg for v in views)))
        self.doc.edit(replace(p, views=tuple(views)), f"Add {len(paths)} view(s)")
        self.show_input_view(len(views) - 1)
        return True

    def replace_drawing_dialog(self) -> None:
        self._file_dialog("Replace drawing", False, IMAGE_FILTER, self.replace_drawing)

    def replace_drawing(self, path) -> bool:
        p = self.doc.project
        if p is None or self.showing_model or not self._check_drawing(path):
            return False
        self.doc.edit(p.with_view(self.current_view, image=str(Path(path).resolve())),
                      f"Replace drawing of view {self.current_view + 1}")
        return True

    def remove_view(self) -> None:
        p = self.doc.project
        if p is None or len(p.views) <= 1 or self.showing_model:     # the Model tab shows no view
            return
        views = list(p.views)
        del views[self.current_view]
        strokes, gone = stroke_data.without_view(stroke_data.get_strokes(p), p.views, self.current_view)
        drawn = f" and the {gone} stroke(s) drawn on it" if gone else ""
        removed = self.current_view + 1
        self.current_view = min(self.current_view, len(views) - 1)
        if self.doc.edit(stroke_data.with_strokes(replace(p, views=tuple(views)), strokes),
                         f"Remove view {removed}{drawn}") and gone:
            self._status(f"Removed view {removed}{drawn}")

    def offer_recovery(self) -> QMessageBox | None:
        """If a crashed session left a recovery file, ask whether to restore it (non-blocking)."""
        found = find_recoveries(self.data_dir)
        if not found:
            return None
        rec = found[0]
        box = QMessageBox(QMessageBox.Icon.Question, "Restore unsaved work?",
                          f"toonstudio did not close properly last time.\nRestore {rec.title}?",
                          QMessageBox.StandardButton.NoButton, self)
        box.setObjectName("recoveryDialog")
        restore = box.addButton("Restore", QMessageBox.ButtonRole.AcceptRole)
        box.addButton("Discard", QMessageBox.ButtonRole.DestructiveRole)
        box.addButton("Not now", QMessageBox.ButtonRole.RejectRole)
        box.setWindowModality(Qt.WindowModality.WindowModal)

        def done(button) -> None:
            if button is restore:
                self.doc.reset(rec.project, rec.original, dirty=True)
                self._new_session_state()
                self._status("Restored the autosaved project: save it to keep it")
                if self.autosave is not None:       # kept until an autosave or a save replaces it
                    self.autosave.adopt(rec)
            elif box.buttonRole(button) == QMessageBox.ButtonRole.DestructiveRole:
                remove_recovery(rec)

        box.buttonClicked.connect(done)
        box.open()
        self.recovery_prompt = box
        self.recovery = rec
        return box

    def dragEnterEvent(self, event) -> None:  # noqa: N802
        from toonstudio.ui.project_files import drop_kind
        try:
            drop_kind([u.toLocalFile() for u in event.mimeData().urls() if u.isLocalFile()])
        except ValueError:
            return                  # refused: the cursor says so
        event.acceptProposedAction()

    def dropEvent(self, event) -> None:  # noqa: N802
        paths = [u.toLocalFile() for u in event.mimeData().urls() if u.isLocalFile()]
        event.acceptProposedAction()
        self.open_paths(paths)

    def open_paths(self, paths) -> None:
        """What a drop does: a .json opens, one image is a model sheet to cut, several are views;
        anything else (a project with drawings) is an error and nothing changes."""
        from toonstudio.ui.project_files import drop_kind
        try:
            kind = drop_kind(paths)
        except ValueError as exc:
            self.show_error("Cannot open these files", str(exc))
            return
        if kind == "project":
            self._confirm_discard(lambda: self.open_project(paths[0]))
        elif kind == "sheet":
            self._confirm_discard(lambda: self.cut_sheet(paths[0]))
        else:
            self._confirm_discard(lambda: self.new_from_drawings(paths))
