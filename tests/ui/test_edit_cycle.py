"""The edit cycle with real events: open, drag an axis, rebuild, undo, save, reopen."""
import json

import numpy as np
from PySide6.QtCore import QPoint, QPointF, Qt

from toonstudio import pipeline
from toonstudio.io.project import load_project
from tests.ui.conftest import wait_settled


def arrays(model):
    return [p.surface.control_points for p in model.parts]


def same_model(a, b) -> bool:
    return len(a.parts) == len(b.parts) and all(np.array_equal(x, y) for x, y in zip(arrays(a), arrays(b)))


def canvas_point(w, x, y) -> QPoint:
    return w.canvas.to_widget(QPointF(x, y)).toPoint()


def drag(qtbot, widget, start: QPoint, end: QPoint, steps: int = 8, button=Qt.MouseButton.LeftButton):
    qtbot.mousePress(widget, button, pos=start)
    for k in range(1, steps + 1):
        qtbot.mouseMove(widget, start + (end - start) * (k / steps))
        qtbot.wait(5)
    qtbot.mouseRelease(widget, button, pos=end)


def test_open_sample_from_help_menu_builds_the_first_model(window, qtbot):
    window.act_sample.trigger()
    wait_settled(qtbot, window)
    assert window.result is not None and window.error is None
    assert len(window.result.model.parts) > 0
    assert "parts" in window.stage_label.text()
    assert window.viewbar.tabs.count() == len(window.doc.project.views) + 1
    assert window.canvas.contours, "the canvas shows the model's apparent contours"
    assert not window.doc.dirty


def test_axis_drag_rebuilds_and_undo_restores_the_model_exactly(opened, qtbot):
    w = opened
    m0 = w.result.model
    qtbot.keyClick(w.canvas, Qt.Key.Key_2)                  # view 2
    assert w.current_view == 1 and not w.showing_model
    v = w.doc.project.views[1]
    start = canvas_point(w, v.axis_x, 250)
    assert w.canvas.handle_at(QPointF(start)) == "axis"
    drag(qtbot, w.canvas, start, canvas_point(w, v.axis_x + 14, 250))
    assert w.doc.undo_stack.count() == 1, "one drag is one undo step"
    moved = w.doc.project.views[1].axis_x
    assert abs(moved - (v.axis_x + 14)) < 1.0
    assert w.isWindowModified()
    with qtbot.waitSignal(w.resultShown, timeout=60_000):
        pass
    wait_settled(qtbot, w)
    m1 = w.result.model
    assert not same_model(m0, m1), "the drag changed the model"
    assert m1.views[1].frame.axis_x == moved

    qtbot.keyClick(w, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)
    assert w.doc.project.views[1].axis_x == v.axis_x
    wait_settled(qtbot, w)
    assert w.result.model is m0                            # the earlier result itself
    fresh = pipeline.run(pipeline.RebuildRequest(w.doc.project, w.doc.project.settings)).model
    assert same_model(fresh, m0), "and a fresh rebuild of the undone project is that model, bit for bit"
    assert not w.doc.dirty and not w.isWindowModified()

    qtbot.keyClick(w, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier | Qt.KeyboardModifier.ShiftModifier)
    assert w.doc.project.views[1].axis_x == moved
    wait_settled(qtbot, w)
    assert w.result.model is m1


def test_save_and_reopen_gives_the_same_project(opened_private, qtbot, sample_copy, make_window):
    w = opened_private
    qtbot.keyClick(w.canvas, Qt.Key.Key_3)
    spin = w.calibration.scale
    spin.setFocus()
    spin.selectAll()
    qtbot.keyClicks(spin, "210")
    qtbot.keyClick(spin, Qt.Key.Key_Return)
    assert w.doc.project.views[2].scale == 210.0
    w.canvas.setFocus()
    qtbot.keyClick(w.canvas, Qt.Key.Key_S, Qt.KeyboardModifier.ControlModifier)
    assert not w.doc.dirty
    on_disk = json.loads(sample_copy.read_text())
    assert on_disk["views"][2]["scale"] == 210.0
    assert on_disk["license"].startswith("CC0"), "fields toonstudio does not know survive"

    w2 = make_window()
    assert w2.open_project(sample_copy)
    assert w2.doc.project.to_dict() == w.doc.project.to_dict()
    assert str(sample_copy) in w2.recent_files()[0]


def test_save_as_copies_the_drawings_so_the_project_is_portable(opened, qtbot, tmp_path):
    w = opened
    target = tmp_path / "elsewhere" / "bear.json"
    target.parent.mkdir()
    w.act_save_as.trigger()
    dlg = w.file_dialog
    assert dlg.isVisible()
    dlg.selectFile(str(target))
    dlg.accept()
    assert target.is_file()
    saved = load_project(target)
    for i, v in enumerate(saved.views):
        assert not v.image.startswith("/")
        assert saved.image_path(i).is_relative_to(target.parent), v.image
        assert saved.image_path(i).is_file()
    assert w.doc.path == target.resolve() and not w.doc.dirty
    assert "bear.json" in w.windowTitle()
    assert not w.rebuilding, "the same drawings, copied: no rebuild needed"


def test_rebuilds_run_off_the_ui_thread_report_progress_and_drop_stale_results(make_window, shared_sample,
                                                                               qtbot, monkeypatch):
    import threading
    import time

    seen_threads, shown = [], []
    real_run = pipeline.run

    def spy(request, progress=None, cancelled=None, preview=None):
        seen_threads.append(threading.get_ident())
        t_end = time.perf_counter() + 0.4      # slower than the edits come, on any machine
        while time.perf_counter() < t_end:
            if cancelled is not None and cancelled():
                raise pipeline.Cancelled()
            time.sleep(0.01)
        return real_run(request, progress, cancelled, preview)

    monkeypatch.setattr(pipeline, "run", spy)
    w = make_window()
    w.resultShown.connect(lambda r: shown.append(r))
    assert w.open_project(shared_sample)
    wait_settled(qtbot, w)
    shown.clear()
    x = w.doc.project.views[2].axis_x
    stages = []
    w.worker.progressed.connect(lambda gen, stage, f: stages.append(stage))
    for k in range(1, 5):                        # edits that each start a job, then supersede it
        w._edit_view(2, "axis_x", x + 0.75 * k)
        qtbot.wait(170)
        assert w.progress.isVisible() and w.stage_label.text().startswith(("Rebuilding", "Edit queued"))
    wait_settled(qtbot, w)
    assert threading.get_ident() not in seen_threads, "the pipeline never runs in the UI thread"
    assert [r.model.views[2].frame.axis_x for r in shown] == [x + 3.0], "only the newest result is shown"
    assert {"silhouettes", "visual hull", "sections", "parts"} <= set(stages)
    assert not w.progress.isVisible()


def test_the_orbit_preview_turns_when_dragged(opened, qtbot):
    w = opened
    o = w.orbit
    before = o.image
    yaw = o.yaw
    drag(qtbot, o, QPoint(60, 60), QPoint(120, 70))
    assert abs(((o.yaw - yaw + 180) % 360) - 180 + 36) < 1e-6      # 0.6 degree per pixel
    qtbot.waitUntil(lambda: o.image is not before and not o.image.isNull(), timeout=30_000)


def test_undo_after_save_as_points_at_the_copied_drawings(qapp, sample_copy, tmp_path):
    """Save As copies the drawings and rebases the whole history onto the new folder: once the
    old folder is gone, undo and redo still find every drawing."""
    import shutil

    from toonstudio.ui.document import Document

    doc = Document()
    doc.open(sample_copy)
    old_folder = doc.project.folder
    v, scale = doc.project.views[1], doc.project.views[2].scale
    assert doc.edit(doc.project.with_view(1, axis_x=v.axis_x + 5), "Move axis")
    assert doc.edit(doc.project.with_view(2, scale=scale * 1.01), "Scale")
    target = tmp_path / "elsewhere" / "bear.json"
    target.parent.mkdir()
    doc.save(target)
    shutil.rmtree(old_folder)
    new_folder = target.parent.resolve()

    def on_disk(project):
        assert project.folder == new_folder
        for i in range(len(project.views)):
            path = project.image_path(i)
            assert path.is_relative_to(new_folder) and path.is_file(), path

    on_disk(doc.project)
    doc.undo_stack.undo()
    on_disk(doc.project)
    assert doc.project.views[2].scale == scale and doc.project.views[1].axis_x == v.axis_x + 5
    doc.undo_stack.undo()
    on_disk(doc.project)
    assert doc.project.views[1].axis_x == v.axis_x and doc.dirty
    doc.undo_stack.redo()
    doc.undo_stack.redo()
    on_disk(doc.project)
    assert doc.project.views[1].axis_x == v.axis_x + 5 and not doc.dirty


def test_save_as_copies_the_part_drawings_and_the_history_finds_them(qapp, sample_copy, tmp_path):
    """A part drawing (the Regions tool's views/v0_arm.png) goes with Save As like the views' own:
    the saved project reopens, and undo and redo find it once the old folder is gone."""
    import shutil

    from toonstudio.ui.document import Document

    doc = Document()
    doc.open(sample_copy)
    old_folder = doc.project.folder
    shutil.copyfile(doc.project.image_path(0), old_folder / "views" / "v0_arm.png")
    assert doc.edit(doc.project.with_view(0, parts={"arm": "views/v0_arm.png"}), "Assign")
    assert doc.edit(doc.project.with_view(1, axis_x=doc.project.views[1].axis_x + 5), "Move axis")
    target = tmp_path / "elsewhere" / "bear.json"
    target.parent.mkdir()
    doc.save(target)
    shutil.rmtree(old_folder)
    new_folder = target.parent.resolve()
    assert load_project(target).image_path(0, "arm").is_file()
    for step in (doc.undo_stack.undo, doc.undo_stack.redo):
        step()
        assert doc.project.views[0].parts == {"arm": "views/v0_arm.png"}
        assert doc.project.image_path(0, "arm") == new_folder / "views" / "v0_arm.png"


def test_an_axis_drag_back_to_where_it_began_is_no_edit(opened, qtbot):
    w = opened
    qtbot.keyClick(w.canvas, Qt.Key.Key_2)
    v = w.doc.project.views[1]
    start = canvas_point(w, v.axis_x, 250)
    qtbot.mousePress(w.canvas, Qt.MouseButton.LeftButton, pos=start)
    moved = []
    for dx in (10, 20, 10, 0):                             # out and back again
        qtbot.mouseMove(w.canvas, start + QPoint(dx, 0))
        qtbot.wait(5)
        moved.append(w.doc.project.views[1].axis_x - v.axis_x)
    assert moved[1] > 0 and moved[-1] == 0, moved         # the handle was held
    qtbot.mouseRelease(w.canvas, Qt.MouseButton.LeftButton, pos=start)
    assert w.doc.project.views[1].axis_x == v.axis_x
    assert w.doc.undo_stack.count() == 0 and not w.doc.dirty


def test_the_model_tab_offers_no_view_to_remove_or_replace(opened, qtbot):
    """Remove View on the Model tab removed view 1 unasked (it is the view behind the tab)."""
    w = opened
    views = w.doc.project.views
    qtbot.keyClick(w.canvas, Qt.Key.Key_0)                  # the Model tab
    assert w.showing_model and not w.act_remove.isEnabled() and not w.act_replace.isEnabled()
    w.act_remove.trigger()
    w.remove_view()
    assert w.doc.project.views == views and w.doc.undo_stack.count() == 0
    qtbot.keyClick(w.canvas, Qt.Key.Key_2)
    assert w.act_remove.isEnabled() and w.act_replace.isEnabled()


def test_with_no_project_the_tools_and_the_player_are_off(window, qtbot, shared_sample):
    """They answered a click with "nothing to ..." messages; now they wait for a project, and
    Delete Stroke, Finish Curve and Play for a stroke selected, a curve's drawings pending and a
    key pose other than rest (tests/ui/test_poses_ui.py plays one)."""
    w = window
    off = [*w.tool_actions.values(), w.act_regions_rest, w.animation_panel.register_button]
    play = w.animation_panel.play_button
    assert not any(a.isEnabled() for a in [*off, w.act_finish_curve, w.act_delete, play])
    assert w.open_project(shared_sample)
    assert all(a.isEnabled() for a in off)
    assert not w.act_delete.isEnabled() and not w.act_finish_curve.isEnabled()
    assert not play.isEnabled(), "rest alone is nothing to play"
    w._stroke_selection(["s1"])
    assert w.act_delete.isEnabled()
    w._stroke_selection([])
    assert not w.act_delete.isEnabled()
