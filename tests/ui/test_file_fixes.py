"""File menu fixes with real events: the bundled sample is never written, export failures,
recent files, drops of projects and drawings together."""
import hashlib
from dataclasses import replace

from PySide6.QtCore import Qt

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


def test_parallel_views_show_a_no_depth_warning(window, qtbot, tmp_path):
    sample = load_project(sample_project())
    flat = replace(sample, views=tuple(replace(sample.views[i], image=str(sample.image_path(i))) for i in (0, 4)))
    save_project(flat, tmp_path / "flat.json")                  # 0 and 180 degrees
    assert window.open_project(tmp_path / "flat.json")
    wait_settled(qtbot, window)
    assert window.result is not None
    assert "no depth" in window.error_label.text() and window.error_label.isVisible()
    window.grab().save(str(tmp_path / "flat.png"))
    qtbot.keyClick(window.canvas, Qt.Key.Key_2)                 # view 2 to 90 degrees: the warning goes
    window.calibration.angle.setFocus()
    window.calibration.angle.selectAll()
    qtbot.keyClicks(window.calibration.angle, "90")
    qtbot.keyClick(window.calibration.angle, Qt.Key.Key_Return)
    qtbot.waitUntil(lambda: window.doc.project.views[1].angle_deg == 90.0)
    wait_settled(qtbot, window)
    assert window.error_label.text() == ""
