"""File menu fixes with real events: the bundled sample is never written, export failures,
recent files, drops of projects and drawings together."""
import hashlib
from dataclasses import replace

import pytest

from PySide6.QtCore import QMimeData, QPointF, Qt, QUrl
from PySide6.QtGui import QDragEnterEvent, QDropEvent
from PySide6.QtWidgets import QApplication, QDialogButtonBox, QMessageBox

from tests.ui.conftest import wait_settled
from tests.ui.test_edit_cycle import canvas_point, drag
from toonstudio.io.project import load_project, save_project
from toonstudio.resources import sample_project


def _digests(folder):
    return {p.relative_to(folder): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def test_the_sample_opens_untitled_and_save_asks_where(window, qtbot, tmp_path):
    shipped = sample_project().parent
    before = _digests(shipped)
    window.act_sample.trigger()
    wait_settled(qtbot, window)
    assert window.doc.path is None and "unsaved" in window.windowTitle()
    qtbot.keyClick(window.canvas, Qt.Key.Key_2)                 # view 2: move its axis
    v = window.doc.project.views[1]
    drag(qtbot, window.canvas, canvas_point(window, v.axis_x, 250), canvas_point(window, v.axis_x + 14, 250))
    assert window.doc.dirty
    qtbot.keyClick(window.canvas, Qt.Key.Key_S, Qt.KeyboardModifier.ControlModifier)
    dlg = window.file_dialog
    assert dlg.isVisible() and dlg.acceptMode() == dlg.AcceptMode.AcceptSave, "Save asks where"
    target = tmp_path / "mine" / "bruno.json"
    target.parent.mkdir()
    dlg.fileSelected.emit(str(target))
    assert _digests(shipped) == before, "nothing in resources/ changed"
    saved = load_project(target)
    assert abs(saved.views[1].axis_x - (v.axis_x + 14)) < 1.0
    for i in range(len(saved.views)):                            # the drawings were copied beside it
        assert saved.image_path(i).is_relative_to(target.parent)
        assert saved.image_path(i).read_bytes() == (shipped / v.image).parent.joinpath(
            saved.image_path(i).name).read_bytes()
    assert not window.doc.dirty and window.doc.path == target.resolve()


def test_parallel_views_show_the_no_depth_error(window, qtbot, tmp_path):
    sample = load_project(sample_project())
    flat = replace(sample, views=tuple(replace(sample.views[i], image=str(sample.image_path(i))) for i in (0, 4)),
                   extra={**sample.extra, "settings": {"allow_outside_images": True}})
    save_project(flat, tmp_path / "flat.json")                  # 0 and 180 degrees
    assert window.open_project(tmp_path / "flat.json")
    wait_settled(qtbot, window)
    assert window.result is None, "refused (#17.5)"
    assert "no depth" in window.error_label.text() and window.error_label.isVisible()
    dialog = window.error_dialog                                # just opened: said in a dialog too
    assert dialog.isVisible() and dialog.windowTitle() == "No model can be made from this project"
    assert "no depth" in dialog.text()
    dialog.button(QMessageBox.StandardButton.Ok).click()
    with qtbot.waitActive(window):                              # offscreen Qt gives the focus back only when asked
        window.activateWindow()
    window.grab().save(str(tmp_path / "flat.png"))
    qtbot.keyClick(window.canvas, Qt.Key.Key_2)                 # view 2 to 90 degrees: the warning goes
    window.calibration.angle.setFocus()
    window.calibration.angle.selectAll()
    qtbot.keyClicks(window.calibration.angle, "90")
    qtbot.keyClick(window.calibration.angle, Qt.Key.Key_Return)
    qtbot.waitUntil(lambda: window.doc.project.views[1].angle_deg == 90.0)
    wait_settled(qtbot, window)
    assert window.error_label.text() == ""


def test_a_failed_export_names_the_missing_folder_and_clears_the_status(opened, qtbot, tmp_path):
    w = opened
    missing = tmp_path / "no" / "such" / "folder"
    w.export("png", missing / "view.png", mode="lines")
    assert w.statusBar().currentMessage().startswith("Exporting")
    qtbot.waitUntil(lambda: w.error_dialog is not None and w.error_dialog.isVisible(), timeout=60_000)
    text = w.error_dialog.text()
    assert f"the folder {missing} does not exist" in text and ".tmp" not in text
    w.grab().save(str(tmp_path / "failed.png"))
    w.error_dialog.done(0)
    assert not w.statusBar().currentMessage().startswith("Exporting")
    assert "Export failed" in w.statusBar().currentMessage()
    bar = w.statusBar().grab().toImage()
    ink = sum(bar.pixelColor(x, bar.height() // 2).lightness() < 128 for x in range(0, 300))
    assert ink > 10, "the message is drawn in the status bar, not squeezed out"


def test_the_export_dialog_stays_open_on_a_missing_folder(opened, qtbot, tmp_path):
    w = opened
    qtbot.keyClick(w.canvas, Qt.Key.Key_E, Qt.KeyboardModifier.ControlModifier)
    dlg = w.export_window
    dlg.kind.setCurrentIndex(dlg.kind.findData("png"))
    dlg.path.clear()
    qtbot.keyClicks(dlg.path, str(tmp_path / "gone" / "v.png"))
    export = dlg.findChild(QDialogButtonBox).button(QDialogButtonBox.StandardButton.Ok)
    with qtbot.assertNotEmitted(dlg.exportChosen):
        qtbot.mouseClick(export, Qt.MouseButton.LeftButton)
    assert dlg.isVisible() and dlg.problem.isVisible()
    assert dlg.problem.text() == f"The folder {tmp_path / 'gone'} does not exist"
    dlg.grab().save(str(tmp_path / "export_dialog.png"))
    dlg.path.clear()
    assert not dlg.problem.isVisible(), "a new path clears the message"
    qtbot.keyClicks(dlg.path, str(tmp_path / "v.png"))
    with qtbot.waitSignal(w.exported, timeout=60_000):
        qtbot.mouseClick(export, Qt.MouseButton.LeftButton)
    assert not dlg.isVisible() and (tmp_path / "v.png").is_file()


@pytest.mark.parametrize("kind, name, said", [
    ("glb", "adir", "it is a folder"),
    ("obj", "adir.obj", "it is a folder"),
    ("turntable", "spin", "spin: this export is written as .gif or .mp4"),
    ("stl", "model.glb", "model.glb: this export is written as .stl"),
    ("png", "~nosuchuser/v.png", "~nosuchuser: there is no such home folder"),
])
def test_the_export_dialog_refuses_what_it_cannot_write_while_open(opened, qtbot, tmp_path, kind, name, said):
    w = opened
    (tmp_path / "adir").mkdir()
    (tmp_path / "adir.obj").mkdir()
    w.export_dialog()
    dlg = w.export_window
    dlg.kind.setCurrentIndex(dlg.kind.findData(kind))
    dlg.path.setText(name if name.startswith("~") else str(tmp_path / name))
    export = dlg.findChild(QDialogButtonBox).button(QDialogButtonBox.StandardButton.Ok)
    with qtbot.assertNotEmitted(dlg.exportChosen):
        for _ in range(2):                                      # not even when pressed again
            qtbot.mouseClick(export, Qt.MouseButton.LeftButton)
    assert dlg.isVisible() and said in dlg.problem.text()
    dlg.close()


def test_a_missing_recent_file_leaves_open_recent(window, qtbot, sample_copy, tmp_path):
    gone = tmp_path / "gone" / "project.json"
    window.settings.setValue("recent", [str(gone), str(sample_copy)])
    window._refresh_recent_menu()
    first = window.recent_menu.actions()[0]
    assert str(gone) in first.text()
    first.trigger()
    assert window.error_dialog.isVisible() and "file not found" in window.error_dialog.text()
    window.error_dialog.done(0)
    assert window.recent_files() == [str(sample_copy)]
    assert [str(gone) in a.text() for a in window.recent_menu.actions()] == [False]


def _send_drop(window, paths):
    """A real drag enter, then (if accepted) the drop; returns whether the enter was accepted."""
    mime = QMimeData()
    mime.setUrls([QUrl.fromLocalFile(str(p)) for p in paths])
    pos = QPointF(window.width() / 2, window.height() / 2)
    args = (pos, Qt.DropAction.CopyAction, mime, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier)
    enter = QDragEnterEvent(*args)
    QApplication.sendEvent(window, enter)
    if enter.isAccepted():
        QApplication.sendEvent(window, QDropEvent(*args))
    return enter.isAccepted()


def test_a_project_dropped_with_a_drawing_is_refused(opened, qtbot, shared_sample):
    w = opened
    before = w.doc.project
    drawing = shared_sample.parent / "views" / "view_00.png"
    assert not _send_drop(w, [shared_sample, drawing]), "the drag is refused"
    assert w.doc.project is before
    w.open_paths([str(shared_sample), str(drawing)])
    assert w.error_dialog.isVisible()
    assert w.error_dialog.text() == "drop a project file (project.json) on its own, or drawings only"
    assert w.doc.project is before
    w.error_dialog.done(0)
    assert _send_drop(w, [shared_sample]), "a project alone is still taken"


def test_a_project_with_a_corrupt_drawing_says_so_in_a_dialog_once(window, qtbot, sample_copy):
    (sample_copy.parent / "views" / "view_02.png").write_bytes(b"not a png at all")
    assert window.open_project(sample_copy)
    wait_settled(qtbot, window)
    dialog = window.error_dialog
    assert window.result is None and dialog.isVisible() and "view_02.png" in dialog.text()
    dialog.close()
    window.error_dialog = None
    window._edit_view(1, "axis_x", window.doc.project.views[1].axis_x + 1)     # a later failure: the status bar
    wait_settled(qtbot, window)
    assert window.error_dialog is None and "view_02.png" in window.error_label.text()


def test_export_refuses_a_model_older_than_the_project(opened, qtbot):
    """After an edit, until its model is shown (or when it failed), the model on screen is an
    earlier edit's: exporting it would write the wrong character without a word."""
    w = opened
    axis = w.doc.project.views[2].axis_x
    w._edit_view(2, "axis_x", axis + 2.71)                 # its rebuild has not even started (a value
    assert w.rebuilding                                    # no other test's model has: not cached)
    w.export_window = None
    w.export_dialog()
    assert w.export_window is None and w.error_dialog.windowTitle() == "The model is out of date"
    assert "still being built" in w.error_dialog.text()
    w.error_dialog.close()
    wait_settled(qtbot, w)
    w._edit_view(2, "axis_x", 5000.0)                      # a rebuild that fails
    wait_settled(qtbot, w)
    assert w.error is not None and w.result is not None
    assert w.export("json", "/nonexistent/never.json") == 0
    assert "could not be made" in w.error_dialog.text()
    w.error_dialog.close()
    w.doc.undo_stack.undo()
    wait_settled(qtbot, w)
    w.export_dialog()
    assert w.export_window is not None and w.export_window.isVisible()
    w.export_window.close()
