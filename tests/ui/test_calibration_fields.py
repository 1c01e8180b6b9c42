"""Typed calibration values: each value typed and entered is its own undo step; a run of arrow
steps is one."""
from PySide6.QtCore import QPoint, Qt

from tests.ui.conftest import type_value, undo


def test_each_entered_value_is_one_undo_step_and_arrow_steps_merge(opened, qtbot):
    w = opened
    qtbot.keyClick(w.canvas, Qt.Key.Key_2)
    view = lambda: w.doc.project.views[1]          # noqa: E731
    start = view().axis_x
    spin = w.calibration.axis
    type_value(qtbot, spin, "300")
    type_value(qtbot, spin, "310")
    assert view().axis_x == 310
    for _ in range(3):                             # arrow steps, without leaving the field
        qtbot.keyClick(spin, Qt.Key.Key_Up)
    stepped = view().axis_x
    assert stepped > 310
    type_value(qtbot, spin, "320")                 # typed after the steps: an edit of its own
    undo(qtbot, w)
    assert view().axis_x == stepped
    undo(qtbot, w)
    assert view().axis_x == 310                    # the three steps were one edit
    undo(qtbot, w)
    assert view().axis_x == 300
    undo(qtbot, w)
    assert view().axis_x == start


def test_each_entered_setting_is_one_undo_step_too(opened, qtbot):
    """The gap typed twice, with a click on the canvas between: two undo steps (they were one,
    whose undo went back past the first)."""
    w = opened
    gap = lambda: w.doc.project.settings.gap_px     # noqa: E731
    start = gap()
    type_value(qtbot, w.calibration.gap, "3")
    qtbot.mouseClick(w.canvas, Qt.MouseButton.LeftButton, pos=QPoint(5, 5))
    type_value(qtbot, w.calibration.gap, "6")
    assert gap() == 6.0
    undo(qtbot, w)
    assert gap() == 3.0
    undo(qtbot, w)
    assert gap() == start


def test_a_small_window_gives_the_canvas_more_room_and_a_large_one_keeps_the_docks(make_window, qtbot):
    w = make_window(remember_geometry=False)
    w.resize(1280, 820)
    qtbot.wait(100)
    wide = {d.objectName(): d.width() for d in w.docks}
    assert wide["calibrationDock"] == 240 and wide["orbitDock"] == 300       # the defaults, kept
    w.resize(800, 520)
    qtbot.waitUntil(lambda: w.canvas.width() >= 0.36 * 800, timeout=2000)    # was 248 px: 31 %
    assert all(d.width() >= d.minimumSizeHint().width() for d in w.docks)
