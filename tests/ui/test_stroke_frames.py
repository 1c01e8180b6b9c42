"""Strokes keep their place when the views change: they follow an input view's angle, survive the
removal of view 1 in the new first view's frame, a pending multiview curve outlives tool and angle
changes, and Esc puts a dragged handle back."""
from PySide6.QtCore import Qt

from tests.ui.test_edit_cycle import canvas_point, drag
from toonstudio.ui import strokes as stroke_data


def type_value(qtbot, spin, text):
    spin.setFocus()
    spin.selectAll()
    qtbot.keyClicks(spin, text)
    qtbot.keyClick(spin, Qt.Key.Key_Return)


def undo(qtbot, w):
    qtbot.keyClick(w, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)


def strokes_of(w) -> dict:
    return {s["id"]: s for s in w.doc.project.extra.get("strokes", [])}


def shown_ids(w) -> set:
    return {s.id for s in w.canvas._strokes}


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
