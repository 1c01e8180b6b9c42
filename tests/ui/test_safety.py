"""Nothing lost, nothing broken: autosave after a crash, bad drawings, pipeline errors, closing."""
import os
import signal
import subprocess
import sys
import textwrap

from PySide6.QtCore import Qt
from PySide6.QtWidgets import QMessageBox

from tests.ui.conftest import wait_settled
from toonstudio.ui.document import same_project

CHILD = textwrap.dedent("""
    import sys, time
    from toonstudio.ui.app import application, create_window
    app = application()
    w = create_window()
    w.show()
    assert w.open_project(sys.argv[1])
    w._edit_view(0, "axis_x", 301.5)                 # an unsaved edit
    while not w.autosave.file.exists():
        app.processEvents()
        time.sleep(0.01)
    print("autosaved", flush=True)
    while True:                                       # busy until killed, never saving
        app.processEvents()
        time.sleep(0.01)
""")


def test_a_crash_without_saving_is_offered_for_restore_at_the_next_start(ui_env, sample_copy, make_window, qtbot):
    env = dict(os.environ, TOONSTUDIO_AUTOSAVE_MS="200", QT_QPA_PLATFORM="offscreen")
    child = subprocess.Popen([sys.executable, "-c", CHILD, str(sample_copy)], env=env, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    try:
        line = child.stdout.readline()
        assert line.strip() == "autosaved", child.stderr.read()
    finally:
        child.send_signal(signal.SIGKILL)                 # the crash: no close, no save
        child.wait(10)
    recovery = list((ui_env / "data").glob("recovery-*.json"))
    assert len(recovery) == 1
    assert '"axis_x": 301.5' in recovery[0].read_text()
    assert sample_copy.read_text().count("301.5") == 0, "the project file itself was never touched"

    w = make_window()
    box = w.offer_recovery()
    assert box is not None and box.isVisible()
    restore = next(b for b in box.buttons() if b.text() == "Restore")
    qtbot.mouseClick(restore, Qt.MouseButton.LeftButton)
    assert w.doc.project.views[0].axis_x == 301.5
    assert w.doc.path == sample_copy.resolve()
    assert w.doc.dirty and w.isWindowModified()
    assert recovery[0].exists(), "kept until an autosave or a save replaces it: a second crash loses nothing"
    assert make_window().offer_recovery() is None, "this session holds it now"
    wait_settled(qtbot, w)
    assert w.result is not None and w.result.model.views[0].frame.axis_x == 301.5
    assert w.autosave.save_now() and not recovery[0].exists()
    assert '"axis_x": 301.5' in w.autosave.file.read_text()


def test_a_failing_autosave_is_shown_and_retried_until_it_works(opened, qtbot, tmp_path):
    """A data folder that cannot be written (here: its path is a file's) shows a persistent
    indicator and a status message; the retry that works clears them."""
    w = opened
    blocked = tmp_path / "blocked"
    blocked.write_text("a file where the data folder should be")
    w.autosave.session.folder = blocked / "data"
    w.autosave.session.file = blocked / "data" / w.autosave.file.name
    w._edit_view(0, "axis_x", 300.0)
    assert not w.autosave.save_now()
    assert w.autosave_label.isVisible() and "Autosave failing" in w.autosave_label.text()
    assert "autosave failed" in w.statusBar().currentMessage().lower()
    assert w.autosave.timer.isActive() and w.autosave.timer.interval() == 10_000, "retried soon, not in 2 min"
    blocked.unlink()
    w.autosave.timer.timeout.emit()                  # the retry
    assert not w.autosave_label.isVisible() and w.autosave.file.exists()
    assert w.autosave.timer.interval() == 120_000


def test_no_offer_when_the_last_session_closed_cleanly(ui_env, opened, make_window):
    opened._edit_view(0, "axis_x", 300.0)
    assert opened.autosave.save_now()
    assert opened.autosave.file.exists()
    opened._close_confirmed = True
    opened.close()
    assert not opened.autosave.file.exists()
    assert make_window().offer_recovery() is None


def test_a_corrupt_drawing_shows_an_error_dialog_and_keeps_the_project(opened, qtbot, tmp_path):
    w = opened
    bad = tmp_path / "side.png"
    bad.write_bytes(b"\x89PNG\r\n\x1a\n" + os.urandom(300))
    before, steps = w.doc.project, w.doc.undo_stack.count()
    w.act_add.trigger()
    w.file_dialog.selectFile(str(bad))
    w.file_dialog.accept()
    box = w.error_dialog
    assert box is not None and box.isVisible()
    assert "side.png" in box.text()
    assert w.doc.project is before and w.doc.undo_stack.count() == steps and not w.doc.dirty
    qtbot.mouseClick(box.button(QMessageBox.StandardButton.Ok), Qt.MouseButton.LeftButton)
    assert not box.isVisible()

    assert not w.replace_drawing(bad)
    assert w.doc.project is before


def test_a_drawing_broken_on_disk_is_an_error_in_the_ui_and_the_last_model_stays(opened_private, qtbot):
    w = opened_private
    model = w.result.model
    path = w.doc.project.image_path(3)
    path.write_bytes(b"not an image at all")
    w._edit_view(1, "axis_x", w.doc.project.views[1].axis_x + 2)
    with qtbot.waitSignal(w.rebuildFailed, timeout=30_000) as sig:
        pass
    assert "view_03.png" in sig.args[0]
    assert "view_03.png" in w.error_label.text()
    assert w.result.model is model, "the last good model stays visible"
    w.show_model_view()
    wait_settled(qtbot, w)
    assert not w.canvas._picture.isNull()


def test_an_empty_hull_is_a_message_and_the_last_model_stays(opened, qtbot):
    w = opened
    model = w.result.model
    w._edit_view(2, "axis_x", -4000.0)          # the 90° extrusion now misses the others
    with qtbot.waitSignal(w.rebuildFailed, timeout=30_000):
        pass
    assert w.error_label.text()
    assert w.result.model is model
    qtbot.keyClick(w, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)
    wait_settled(qtbot, w)
    assert w.error is None and w.error_label.text() == "" and w.result.model is model


def test_closing_with_unsaved_changes_asks_first(opened, qtbot):
    w = opened
    w._edit_view(0, "baseline_y", 470.0)
    assert w.windowTitle().startswith("project.json[*]") and w.isWindowModified()
    w.close()
    assert w.isVisible(), "not closed yet: it asks"
    box = w.unsaved_prompt
    assert box.isVisible()
    qtbot.mouseClick(box.button(QMessageBox.StandardButton.Cancel), Qt.MouseButton.LeftButton)
    assert w.isVisible() and w.doc.dirty
    w.close()
    qtbot.mouseClick(w.unsaved_prompt.button(QMessageBox.StandardButton.Discard), Qt.MouseButton.LeftButton)
    qtbot.waitUntil(lambda: not w.isVisible(), timeout=5000)


def test_open_a_bad_project_file_keeps_the_current_one(opened, tmp_path):
    w = opened
    before = w.doc.project
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "toonstudio-project", "version": 1, "views": [{"image": "x.png"}]}')
    assert not w.open_project(bad)
    assert "views[0].angle_deg" in w.error_dialog.text()
    assert same_project(w.doc.project, before)


def test_the_window_restores_its_geometry(ui_env, qtbot):
    from toonstudio.ui.app import create_window
    from tests.ui.conftest import close_window

    w = create_window()
    w.show()
    w.resize(700, 500)
    qtbot.wait(20)
    close_window(w)
    w2 = create_window()
    try:
        assert (w2.width(), w2.height()) == (700, 500)
    finally:
        close_window(w2)


def test_a_view_the_model_cannot_match_is_warned_of_once_the_report_is_in(make_window, sample_copy, qtbot):
    """#17.5: the report's per-view check comes after the model is on screen; its warning too."""
    import json
    doc = json.loads(sample_copy.read_text())
    doc["views"][2]["axis_x"] += 25
    sample_copy.write_text(json.dumps(doc))
    w = make_window()
    assert w.open_project(sample_copy)
    wait_settled(qtbot, w)
    qtbot.waitUntil(lambda: "views" in w.result.report, timeout=60_000)
    assert "Warning: views[2]" in w.error_label.text() and "IoU" in w.error_label.text()
