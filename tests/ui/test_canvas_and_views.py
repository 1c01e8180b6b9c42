"""Canvas navigation, view switching, the angle slider and keys, the dial, stroke tools."""
import json

from PySide6.QtCore import QPoint, QPointF, Qt

from tests.ui.conftest import wait_settled
from tests.ui.test_edit_cycle import canvas_point, drag
from toonstudio.ui.panels import snap
from toonstudio.ui.widgets import dial_angle, dial_position


def test_wheel_zooms_at_the_cursor_and_pans_with_middle_or_space_drag(opened, qtbot):
    c = opened.canvas
    anchor = QPoint(c.width() // 3, c.height() // 2)
    under = c.to_image(QPointF(anchor))
    z0 = c.zoom
    qtbot.wait(10)
    from PySide6.QtGui import QWheelEvent
    from PySide6.QtWidgets import QApplication
    ev = QWheelEvent(QPointF(anchor), QPointF(c.mapToGlobal(anchor)), QPoint(0, 0), QPoint(0, 240),
                     Qt.MouseButton.NoButton, Qt.KeyboardModifier.NoModifier, Qt.ScrollPhase.NoScrollPhase, False)
    QApplication.sendEvent(c, ev)
    assert c.zoom > z0 * 1.3
    after = c.to_image(QPointF(anchor))
    assert abs(after.x() - under.x()) < 1e-6 and abs(after.y() - under.y()) < 1e-6, "the point under the cursor stays"

    o = c.offset
    drag(qtbot, c, QPoint(200, 200), QPoint(260, 230), button=Qt.MouseButton.MiddleButton)
    assert abs(c.offset.x() - o.x() - 60) < 1 and abs(c.offset.y() - o.y() - 30) < 1

    qtbot.keyClick(c, Qt.Key.Key_P)          # point tool: left-drag would draw, space+drag pans
    assert c.tool == "point"
    o = c.offset
    qtbot.keyPress(c, Qt.Key.Key_Space)
    drag(qtbot, c, QPoint(200, 200), QPoint(150, 180))
    qtbot.keyRelease(c, Qt.Key.Key_Space)
    assert abs(c.offset.x() - o.x() + 50) < 1 and abs(c.offset.y() - o.y() + 20) < 1
    assert opened.doc.undo_stack.count() == 0, "panning is not an edit"

    qtbot.keyClick(c, Qt.Key.Key_F)
    w, h = c._frame
    assert abs(min((c.width() - 24) / w, (c.height() - 24) / h) - c.zoom) < 1e-9


def test_number_keys_pick_views_and_arrow_keys_turn_the_reprojection(opened, qtbot):
    w = opened
    for k, key in enumerate([Qt.Key.Key_1, Qt.Key.Key_2, Qt.Key.Key_6]):
        qtbot.keyClick(w.canvas, key)
        assert w.current_view == [0, 1, 5][k] and not w.showing_model
        assert w.viewbar.tabs.currentIndex() == w.current_view
    qtbot.keyClick(w.canvas, Qt.Key.Key_0)
    assert w.showing_model
    w.set_model_angle(40.0)
    qtbot.keyClick(w.canvas, Qt.Key.Key_Right)
    assert w.model_angle == 45.0, "snaps to the input angle 45"
    qtbot.keyClick(w.canvas, Qt.Key.Key_Right)
    assert w.model_angle == 50.0
    qtbot.keyClick(w.canvas, Qt.Key.Key_Right, Qt.KeyboardModifier.ShiftModifier)
    assert w.model_angle == 90.0
    qtbot.keyClick(w.canvas, Qt.Key.Key_Left, Qt.KeyboardModifier.ShiftModifier)
    assert w.model_angle == 45.0
    wait_settled(qtbot, w)
    assert w._last_canvas.camera.angle_deg == 45.0 and not w.canvas._picture.isNull()


def test_the_slider_snaps_to_input_angles(opened, qtbot):
    w = opened
    s = w.viewbar.slider
    s.setFocus()
    s.setValue(int(133.5 * 10))
    assert w.showing_model and w.model_angle == 135.0
    s.setValue(int(120 * 10))
    assert w.model_angle == 120.0
    assert snap(268.0, [0, 90, 270]) == 270.0 and snap(260.0, [0, 90, 270]) == 260.0
    s.setValue(3590)                               # near the right end: snaps to 0 degrees there
    assert w.model_angle == 0.0 and s.value() == 3600
    s.setValue(10)                                 # and at the left end, there
    assert w.model_angle == 0.0 and s.value() == 0


def test_every_mode_renders_and_the_nearest_drawing_overlays(opened, qtbot):
    w = opened
    w.set_model_angle(100.0)
    for mode in [w.viewbar.mode.itemText(i) for i in range(w.viewbar.mode.count())]:
        w.viewbar.mode.setCurrentText(mode)
        wait_settled(qtbot, w)
        assert w._last_canvas.mode == mode and not w.canvas._picture.isNull()
    w.viewbar.overlay.setChecked(True)
    assert w.canvas._overlay is not None
    image, transform, opacity = w.canvas._overlay
    assert opacity == 0.35
    f0, f2 = w.result.model.views[0].frame, w.result.model.views[2].frame   # 90° is nearest to 100°
    k = f0.scale / f2.scale
    p = transform.map(QPointF(f2.axis_x, f2.baseline_y))
    assert abs(p.x() - f0.axis_x) < 1e-6 and abs(p.y() - f0.baseline_y) < 1e-6 and abs(transform.m11() - k) < 1e-12


def test_a_frame_asked_for_and_then_not_wanted_is_not_kept(opened, qtbot):
    """Lines, shaded and back to lines before the shaded frame comes: the lines frame is shown
    from memory, and the shaded one, arriving late, is neither kept as the lines frame nor taken
    for the canvas's (zoomed in, the view is rendered sharp again)."""
    w = opened
    w.set_model_angle(22.5)
    w.set_mode("lines")
    wait_settled(qtbot, w)
    w.set_mode("shaded")
    w.set_mode("lines")
    wait_settled(qtbot, w)
    assert all(key[2] == frame.mode for key, frame in w._frames.items())
    assert w._last_canvas.mode == "lines"
    with qtbot.waitSignal(w.detailRendered, timeout=30_000):
        w.canvas.zoom_at(w.canvas.to_widget(QPointF(256, 200)), 4.0 / w.canvas.zoom)


def test_dial_geometry_and_drag_sets_the_angle_in_one_undo_step(opened, qtbot):
    for a in (0.0, 45.0, 90.0, 200.0):
        assert abs(dial_angle(*dial_position(a, 50)) - a) < 1e-9
    assert dial_position(90, 10) == (10.0, 10 * 6.123233995736766e-17)
    w = opened
    qtbot.keyClick(w.canvas, Qt.Key.Key_2)
    dial = w.calibration.dial
    c = QPoint(dial.width() // 2, dial.height() // 2)
    r = min(dial.width(), dial.height()) / 2 - 12
    a_pos = QPoint(*(round(c.x() + v) if i == 0 else round(c.y() + v) for i, v in enumerate(dial_position(50, r))))
    b_pos = QPoint(*(round(c.x() + v) if i == 0 else round(c.y() + v) for i, v in enumerate(dial_position(60, r))))
    drag(qtbot, dial, a_pos, b_pos)
    assert w.doc.project.views[1].angle_deg == 60.0
    assert w.doc.undo_stack.count() == 1
    assert w.calibration.angle.value() == 60.0


def test_two_views_cannot_share_an_angle(opened):
    w = opened
    assert not w._edit_view(1, "angle_deg", 360.0)
    assert w.doc.project.views[1].angle_deg == 45.0


def test_height_handle_sets_the_scale(opened, qtbot):
    w = opened
    qtbot.keyClick(w.canvas, Qt.Key.Key_3)
    v = w.doc.project.views[2]
    H = w.reference_height
    row = v.baseline_y - v.scale * H
    start = canvas_point(w, v.axis_x, row)
    assert w.canvas.handle_at(QPointF(start)) == "height"
    drag(qtbot, w.canvas, start, canvas_point(w, v.axis_x, row - 20))
    new = w.doc.project.views[2].scale
    assert abs(new - (v.baseline_y - (row - 20)) / H) < 0.5
    assert w.doc.undo_stack.count() == 1


def test_strokes_are_drawn_listed_toggled_hidden_deleted_and_undone(opened, qtbot):
    w = opened
    w.set_model_angle(22.5)
    qtbot.keyClick(w.canvas, Qt.Key.Key_C)
    assert w.canvas.tool == "contour"
    drag(qtbot, w.canvas, canvas_point(w, 330, 250), canvas_point(w, 335, 300), steps=10)
    strokes = w.doc.project.extra["strokes"]
    assert len(strokes) == 1
    s = strokes[0]
    assert s["id"] == "s1" and s["kind"] == "contour" and s["angle_deg"] == 22.5 and s["frame_of_view"] == 0
    assert len(s["points"]) >= 5 and abs(s["points"][0][0] - 330) < 1 and abs(s["points"][-1][1] - 300) < 1
    json.dumps(w.doc.project.to_dict())
    tree = w.strokes_panel.tree
    assert tree.topLevelItemCount() == 1
    assert len(w.canvas._strokes) == 1

    qtbot.keyClick(w.canvas, Qt.Key.Key_P)
    drag(qtbot, w.canvas, canvas_point(w, 256, 200), canvas_point(w, 270, 195))
    p = w.doc.project.extra["strokes"][1]
    assert p["kind"] == "point" and p["id"] == "s2" and abs(p["to"][0] - 270) < 1

    qtbot.keyClick(w.canvas, Qt.Key.Key_U)                     # a multiview curve: two views, then Enter
    qtbot.keyClick(w.canvas, Qt.Key.Key_1)
    drag(qtbot, w.canvas, canvas_point(w, 230, 150), canvas_point(w, 280, 150))
    qtbot.keyClick(w.canvas, Qt.Key.Key_3)
    drag(qtbot, w.canvas, canvas_point(w, 230, 152), canvas_point(w, 270, 152))
    assert len(w.doc.project.extra["strokes"]) == 2, "not committed before Enter"
    qtbot.keyClick(w.canvas, Qt.Key.Key_Return)
    curve = w.doc.project.extra["strokes"][2]
    assert curve["kind"] == "curve" and [d["frame_of_view"] for d in curve["drawings"]] == [0, 2]
    assert [d["angle_deg"] for d in curve["drawings"]] == [0.0, 90.0]
    assert tree.topLevelItemCount() == 3

    item = tree.topLevelItem(0)
    item.setCheckState(0, Qt.CheckState.Unchecked)                # disable s1: an undoable edit
    qtbot.waitUntil(lambda: w.doc.project.extra["strokes"][0]["enabled"] is False, timeout=2000)
    tree.topLevelItem(0).setCheckState(1, Qt.CheckState.Unchecked)  # hide s1: a display choice only
    qtbot.waitUntil(lambda: "s1" in w.hidden_strokes, timeout=2000)
    steps = w.doc.undo_stack.count()
    tree.topLevelItem(1).setSelected(True)
    qtbot.mouseClick(w.strokes_panel.delete_button, Qt.MouseButton.LeftButton)
    assert [s["id"] for s in w.doc.project.extra["strokes"]] == ["s1", "s3"]
    assert w.doc.undo_stack.count() == steps + 1
    for _ in range(w.doc.undo_stack.count()):
        qtbot.keyClick(w, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)
    assert "strokes" not in w.doc.project.extra and not w.doc.dirty


def test_removing_a_view_keeps_the_other_strokes_in_their_frames(opened):
    from toonstudio.ui import strokes as stroke_data
    w = opened
    p = w.doc.project
    strokes = [{"id": "s1", "kind": "contour", "angle_deg": 45.0, "frame_of_view": 1, "points": [[1, 1], [2, 2]]},
               {"id": "s2", "kind": "contour", "angle_deg": 135.0, "frame_of_view": 3, "points": [[1, 1], [2, 2]]},
               {"id": "s3", "kind": "curve", "drawings": [
                   {"angle_deg": 0, "frame_of_view": 0, "points": [[1, 1], [2, 2]]},
                   {"angle_deg": 180, "frame_of_view": 4, "points": [[1, 1], [2, 2]]}]},
               {"id": "s4", "kind": "point3d", "source": [0, 0, 1], "target": [0, 0, 1.1]}]
    w.doc.edit(stroke_data.with_strokes(p, strokes), "strokes")
    w.show_input_view(1)
    w.remove_view()
    left = w.doc.project.extra["strokes"]
    assert [s["id"] for s in left] == ["s2", "s3", "s4"]
    assert left[0]["frame_of_view"] == 2 and [d["frame_of_view"] for d in left[1]["drawings"]] == [0, 3]
    stroke_data.check(w.doc.project, left)
    assert w.strokes_panel.tree.topLevelItemCount() == 3


def test_a_stroke_the_file_format_would_refuse_is_not_added(opened):
    w = opened
    w._add_stroke({"id": "s1", "kind": "contour", "angle_deg": 0.0, "frame_of_view": 9,
                   "points": [[1, 1], [2, 2]], "enabled": True})
    assert "strokes" not in w.doc.project.extra and w.doc.undo_stack.count() == 0
    assert "no view 9" in w.statusBar().currentMessage()
