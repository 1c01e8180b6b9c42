"""Strokes keep their place when the views change: they follow an input view's angle, survive the
removal of view 1 in the new first view's frame, a pending multiview curve outlives tool and angle
changes, and Esc puts a dragged handle back."""
from PySide6.QtCore import Qt

from tests.ui.conftest import type_value, undo
from tests.ui.test_edit_cycle import canvas_point, drag
from toonstudio.ui import strokes as stroke_data


def strokes_of(w) -> dict:
    return {s["id"]: s for s in w.doc.project.extra.get("strokes", [])}


def shown_ids(w) -> set:
    return {s.id for s in w.canvas._strokes}


def test_strokes_drawn_on_a_view_follow_its_angle_in_the_same_undo_step(opened, qtbot):
    w = opened
    w.set_model_angle(90.0)                                    # the Model tab at view 3's angle
    qtbot.keyClick(w.canvas, Qt.Key.Key_C)
    drag(qtbot, w.canvas, canvas_point(w, 330, 250), canvas_point(w, 335, 300))
    qtbot.keyClick(w.canvas, Qt.Key.Key_3)                     # on view 3's drawing
    drag(qtbot, w.canvas, canvas_point(w, 300, 250), canvas_point(w, 305, 300))
    qtbot.keyClick(w.canvas, Qt.Key.Key_U)                     # a curve drawn on views 1 and 3
    qtbot.keyClick(w.canvas, Qt.Key.Key_1)
    drag(qtbot, w.canvas, canvas_point(w, 230, 150), canvas_point(w, 280, 150))
    qtbot.keyClick(w.canvas, Qt.Key.Key_3)
    drag(qtbot, w.canvas, canvas_point(w, 230, 152), canvas_point(w, 270, 152))
    qtbot.keyClick(w.canvas, Qt.Key.Key_Return)
    s = strokes_of(w)
    assert [(s[k]["frame_of_view"], s[k]["angle_deg"]) for k in ("s1", "s2")] == [(0, 90.0), (2, 90.0)]
    steps = w.doc.undo_stack.count()

    type_value(qtbot, w.calibration.angle, "95")
    s = strokes_of(w)
    assert w.doc.project.views[2].angle_deg == 95.0
    assert s["s2"]["angle_deg"] == 95.0, "drawn on view 3: follows it"
    assert [d["angle_deg"] for d in s["s3"]["drawings"]] == [0.0, 95.0]
    assert s["s1"]["angle_deg"] == 90.0 and s["s1"]["frame_of_view"] == 0, "the Model tab's stays"
    assert w.doc.undo_stack.count() == steps + 1
    assert {"s2", "s3"} <= shown_ids(w), "still drawn on view 3"
    assert w.strokes_panel.tree.topLevelItem(1).text(3) == "95° · view 3"

    undo(qtbot, w)
    s = strokes_of(w)
    assert w.doc.project.views[2].angle_deg == 90.0 and s["s2"]["angle_deg"] == 90.0
    assert [d["angle_deg"] for d in s["s3"]["drawings"]] == [0.0, 90.0]

    qtbot.keyClick(w.canvas, Qt.Key.Key_1)                     # view 1's frame is the Model tab's too
    type_value(qtbot, w.calibration.angle, "10")
    s = strokes_of(w)
    assert [d["angle_deg"] for d in s["s3"]["drawings"]] == [10.0, 90.0]
    assert s["s1"]["angle_deg"] == 90.0 and s["s2"]["angle_deg"] == 90.0


def test_removing_view_1_keeps_the_model_tab_strokes_in_the_new_first_frame(opened, qtbot):
    w = opened
    a, b = w.doc.project.views[0], w.doc.project.views[1]      # view 1's frame, then view 2's
    ground = [(0.1, 1.2), (0.25, 0.9)]                          # view-plane points (u, z)

    def pixels(v):
        return [[v.axis_x + v.scale * u, v.baseline_y - v.scale * z] for u, z in ground]

    on = lambda v, angle, frame: {"angle_deg": angle, "frame_of_view": frame, "points": pixels(v)}  # noqa: E731
    model = pixels(a)
    strokes = [
        {"id": "s1", "kind": "contour", **on(a, 22.5, 0), "enabled": True},       # Model tab: kept
        {"id": "s2", "kind": "contour", **on(a, 0.0, 0), "enabled": True},        # view 1's drawing: goes
        {"id": "s3", "kind": "point", "angle_deg": 300.0, "frame_of_view": 0,     # Model tab: kept
         "from": model[0], "to": model[1], "enabled": True},
        {"id": "s4", "kind": "curve", "enabled": True, "drawings": [on(a, 22.5, 0), on(w.doc.project.views[2], 90.0, 2)]},
        {"id": "s5", "kind": "curve", "enabled": True, "drawings": [on(a, 0.0, 0), on(b, 45.0, 1)]},  # goes
        {"id": "s6", "kind": "contour", **on(w.doc.project.views[4], 180.0, 4), "enabled": True},
        {"id": "s7", "kind": "point3d", "source": [0, 0, 1], "target": [0, 0, 1.1], "enabled": True},
        {"id": "s8", "kind": "curve", "enabled": True,                          # loses view 1's drawing only
         "drawings": [on(a, 0.0, 0), on(b, 45.0, 1), on(w.doc.project.views[2], 90.0, 2)]}]
    w.doc.edit(stroke_data.with_strokes(w.doc.project, strokes), "strokes")
    qtbot.keyClick(w.canvas, Qt.Key.Key_1)
    w.act_remove.trigger()

    left = strokes_of(w)
    assert sorted(left) == ["s1", "s3", "s4", "s6", "s7", "s8"]
    assert [(d["frame_of_view"], d["angle_deg"]) for d in left["s8"]["drawings"]] == [(0, 45.0), (1, 90.0)]
    assert w.doc.undo_stack.undoText() == "Remove view 1 and the 2 stroke(s) drawn on it"
    assert "2 stroke(s)" in w.statusBar().currentMessage()
    expected = pixels(b)                                        # the same points, in view 2's frame
    for got in (left["s1"]["points"], [left["s3"]["from"], left["s3"]["to"]], left["s4"]["drawings"][0]["points"]):
        assert max(abs(g - e) for p, q in zip(got, expected) for g, e in zip(p, q)) < 1e-9
    assert left["s1"]["frame_of_view"] == 0 and left["s1"]["angle_deg"] == 22.5
    assert [d["frame_of_view"] for d in left["s4"]["drawings"]] == [0, 1]
    assert left["s4"]["drawings"][1]["points"] == pixels(w.doc.project.views[1])   # view 3, unmoved
    assert left["s6"]["frame_of_view"] == 3
    stroke_data.check(w.doc.project, list(left.values()))

    undo(qtbot, w)
    assert w.doc.project.extra["strokes"] == strokes


def test_a_pending_curve_survives_tool_and_angle_changes(opened, qtbot):
    w = opened
    qtbot.keyClick(w.canvas, Qt.Key.Key_U)
    qtbot.keyClick(w.canvas, Qt.Key.Key_3)
    drag(qtbot, w.canvas, canvas_point(w, 230, 150), canvas_point(w, 280, 150))
    qtbot.keyClick(w.canvas, Qt.Key.Key_V)                     # fix an axis meanwhile
    assert w.canvas.tool == "calibrate" and len(w.pending_curve) == 1
    type_value(qtbot, w.calibration.angle, "95")               # and view 3's angle
    assert w.pending_curve[0]["angle_deg"] == 95.0
    assert "pending" in shown_ids(w), "still drawn on view 3"
    undo(qtbot, w)
    assert w.pending_curve[0]["angle_deg"] == 90.0
    w.set_model_angle(30.0)
    qtbot.keyClick(w.canvas, Qt.Key.Key_U)
    qtbot.keyClick(w.canvas, Qt.Key.Key_1)
    drag(qtbot, w.canvas, canvas_point(w, 230, 152), canvas_point(w, 270, 152))
    qtbot.keyClick(w.canvas, Qt.Key.Key_Return)
    curve = strokes_of(w)["s1"]
    assert [(d["frame_of_view"], d["angle_deg"]) for d in curve["drawings"]] == [(2, 90.0), (0, 0.0)]

    qtbot.keyClick(w.canvas, Qt.Key.Key_3)                     # Esc still drops a pending curve
    drag(qtbot, w.canvas, canvas_point(w, 230, 150), canvas_point(w, 280, 150))
    qtbot.keyClick(w.canvas, Qt.Key.Key_Escape)
    assert w.pending_curve == []


def test_esc_during_a_handle_drag_puts_the_handle_back_with_no_undo_step(opened, qtbot):
    w = opened
    qtbot.keyClick(w.canvas, Qt.Key.Key_2)
    v = w.doc.project.views[1]
    start = canvas_point(w, v.axis_x, 250)
    for which, to in (("axis", canvas_point(w, v.axis_x + 40, 250)),
                      ("height", canvas_point(w, v.axis_x, v.baseline_y - v.scale * w.reference_height - 30))):
        if which == "height":
            start = canvas_point(w, v.axis_x, v.baseline_y - v.scale * w.reference_height)
        assert w.canvas.handle_at(start.toPointF()) == which
        qtbot.mousePress(w.canvas, Qt.MouseButton.LeftButton, pos=start)
        for k in range(1, 5):
            qtbot.mouseMove(w.canvas, start + (to - start) * (k / 4))
            qtbot.wait(5)
        assert w.doc.project.views[1] != v, "the drag moved it"
        qtbot.keyClick(w.canvas, Qt.Key.Key_Escape)
        assert w.doc.project.views[1] == v
        qtbot.mouseMove(w.canvas, start + (to - start) * 2)     # the button is still down: no drag now
        qtbot.mouseRelease(w.canvas, Qt.MouseButton.LeftButton, pos=start + (to - start) * 2)
        assert w.doc.project.views[1] == v
        assert w.doc.undo_stack.count() == 0 and not w.doc.dirty
        assert w.canvas._calibration[0] == v.axis_x
