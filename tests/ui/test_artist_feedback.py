"""Issue 14 with real events: accidental strokes, a failed rebuild, the number fields, and the
canvas's legibility (items 2 to 5)."""
from dataclasses import replace

from PySide6.QtCore import QPointF, Qt
from PySide6.QtGui import QColor

from tests.ui.conftest import type_value, undo, wait_settled
from toonstudio.ui import scheduling
from toonstudio.ui.scheduling import for_artist
from toonstudio.ui.strokes_panel import COL_RESIDUAL, WARNING_COLOR


def draw(qtbot, w, points):
    pts = [w.canvas.to_widget(QPointF(*p)).toPoint() for p in points]
    qtbot.mousePress(w.canvas, Qt.MouseButton.LeftButton, pos=pts[0])
    for p in pts[1:]:
        qtbot.mouseMove(w.canvas, p)
    qtbot.mouseRelease(w.canvas, Qt.MouseButton.LeftButton, pos=pts[-1])


def test_a_twitch_is_skipped_and_said_so_in_the_list_and_the_status_bar(opened, qtbot):
    w = opened
    w.set_model_angle(22.5)
    w.set_tool("contour")
    wait_settled(qtbot, w)
    model = w.result.model
    f = model.views[0].frame
    draw(qtbot, w, [(f.axis_x + 70.0, 320.0), (f.axis_x + 71.0, 320.5), (f.axis_x + 71.5, 321.0)])
    qtbot.waitUntil(lambda: len(w.result.report.get("strokes", [])) == 1, timeout=60_000)
    wait_settled(qtbot, w)
    item = w.strokes_panel.tree.topLevelItem(0)
    assert item.text(COL_RESIDUAL) == "skipped"
    assert item.foreground(COL_RESIDUAL).color() == WARNING_COLOR and "twitch" in item.toolTip(0)
    assert "twitch" in w.statusBar().currentMessage()
    assert all(a.surface is b.surface for a, b in zip(w.result.model.parts, model.parts))   # not moved
    draw(qtbot, w, [(f.axis_x - 70.0, 320.0), (f.axis_x - 71.0, 320.5), (f.axis_x - 71.5, 321.0)])
    qtbot.waitUntil(lambda: len(w.result.report.get("strokes", [])) == 2, timeout=60_000)
    wait_settled(qtbot, w)
    newest = w.result.report["strokes"][-1]["id"]
    assert w.statusBar().currentMessage().startswith(f"Stroke {newest}")       # the one just drawn


def test_a_failed_rebuild_dims_the_old_model_under_a_banner_until_one_succeeds(opened_private, qtbot):
    w = opened_private
    w.show_model_view()
    wait_settled(qtbot, w)
    p = w.doc.project
    w.doc.edit(replace(p, views=p.views[:2] + (replace(p.views[2], image="views/missing.png"),) + p.views[3:]),
               "Break view 3")
    with qtbot.waitSignal(w.rebuildFailed, timeout=60_000) as failed:
        pass
    assert w.result is not None                               # the old model is still there...
    assert w.canvas.stale == w.error and "view" in failed.args[0]
    assert w.error_label.text().startswith("Rebuild failed: ")        # reads forwards
    shot = w.canvas.grab().toImage()
    banner = QColor(shot.pixel(shot.width() // 2, 6))      # the banner's top margin: no glyph of its text
    assert banner.red() > 150 and banner.green() < 80                 # ...under the red banner
    undo(qtbot, w)
    wait_settled(qtbot, w)
    assert w.canvas.stale is None and w.error is None


def frames_after_an_axis_edit(qtbot, w) -> list[tuple[bool, bool, bool]]:
    """(draft, canvas rebuilding, progress bar shown) for each canvas frame after view 2's axis moves."""
    w.show_model_view()
    wait_settled(qtbot, w)
    seen = []
    w.canvasRendered.connect(lambda out: seen.append((out.draft, w.canvas.rebuilding, w.progress.isVisible())))
    qtbot.keyClick(w.canvas, Qt.Key.Key_2)
    w._edit_view(1, "axis_x", w.doc.project.views[1].axis_x + 3.0)
    w.show_model_view()
    assert w.canvas.rebuilding
    qtbot.waitUntil(lambda: any(not draft for draft, _, _ in seen), timeout=60_000)
    wait_settled(qtbot, w)
    w.canvasRendered.disconnect()
    return seen


def test_the_canvas_says_rebuilding_until_the_new_full_frame_is_on_screen(opened, qtbot, monkeypatch):
    monkeypatch.setattr(scheduling, "DRAFT_FROM_PX", 0)          # every frame drafted first
    w = opened
    seen = frames_after_an_axis_edit(qtbot, w)
    assert any(draft for draft, _, _ in seen), seen
    assert all(busy and bar for draft, busy, bar in seen if draft), seen    # a draft is not the frame yet
    assert not w.canvas.rebuilding and not w.progress.isVisible()


def test_a_frame_of_the_samples_size_comes_sharp_without_a_draft(opened, qtbot):
    """A draft before a small frame only delays it (issue 14.7: pen-up to the full frame)."""
    seen = frames_after_an_axis_edit(qtbot, opened)
    assert [draft for draft, _, _ in seen] == [False], seen


def test_angles_typed_wrap_and_esc_or_a_click_elsewhere_drop_a_half_typed_value(opened, qtbot):
    w = opened
    qtbot.keyClick(w.canvas, Qt.Key.Key_2)
    angle, axis = w.calibration.angle, w.calibration.axis
    type_value(qtbot, angle, "-30")
    assert w.doc.project.views[1].angle_deg == 330.0
    type_value(qtbot, angle, "400")
    assert w.doc.project.views[1].angle_deg == 40.0 and angle.text() == "40.00°"
    type_value(qtbot, angle, "765")
    assert w.doc.project.views[1].angle_deg == 45.0
    before, steps = w.doc.project.views[1].axis_x, w.doc.undo_stack.count()
    axis.setFocus()
    axis.selectAll()
    qtbot.keyClicks(axis, "3")
    qtbot.keyClick(axis, Qt.Key.Key_Escape)
    assert axis.value() == before and axis.text() == f"{before:.2f} px"
    axis.selectAll()
    qtbot.keyClicks(axis, "3")
    qtbot.mouseClick(w.canvas, Qt.MouseButton.LeftButton, pos=w.canvas.rect().center())
    assert w.doc.project.views[1].axis_x == before and w.doc.undo_stack.count() == steps
    wait_settled(qtbot, w)


def test_on_the_model_tab_the_angle_field_turns_the_model(opened, qtbot):
    w = opened
    qtbot.keyClick(w.canvas, Qt.Key.Key_0)
    assert w.showing_model and not w.calibration.axis.isEnabled()
    type_value(qtbot, w.calibration.angle, "100")
    assert w.model_angle == 100.0 and w.doc.project.views[0].angle_deg == 0.0
    assert w.doc.undo_stack.count() == 0
    wait_settled(qtbot, w)


def test_errors_count_views_from_one_and_remove_view_needs_two(opened_private, qtbot):
    assert for_artist("project.json: views[3].axis_x: expected a number") == \
        "project.json: view 4's axis_x: expected a number"
    w = opened_private
    assert w.act_remove.isEnabled()
    p = w.doc.project
    w.doc.edit(replace(p, views=p.views[:1]), "Keep view 1")
    assert not w.act_remove.isEnabled()
    wait_settled(qtbot, w)


def test_canvas_hints_are_legible_on_the_paper_in_the_dark_theme(window, qtbot):
    from toonstudio.ui.app import dark_palette

    c = window.canvas
    c.setPalette(dark_palette())
    c.zoom_at(c.rect().center().toPointF(), 8.0)              # the white paper fills the canvas
    c.set_message("Open a project (Ctrl+O)")
    shot = c.grab().toImage()
    band = [QColor(shot.pixel(x, shot.height() - 14)).lightness() for x in range(0, shot.width(), 2)]
    assert min(band) < 90 and max(band) > 160                # dark box, light text
