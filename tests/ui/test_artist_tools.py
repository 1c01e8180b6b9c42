"""Issue 14 item 6 with real events: the cursor readout, 100 % zoom, the mirrored canvas,
Help > Keyboard Shortcuts, trackpad pinch and scroll, and the translation hooks."""
import math

import numpy as np
from PySide6.QtCore import QCoreApplication, QPoint, QPointF, Qt
from PySide6.QtGui import QAction, QKeySequence, QNativeGestureEvent, QPointingDevice, QWheelEvent
from PySide6.QtWidgets import QApplication, QDialogButtonBox

from tests.ui.conftest import pen_stroke, send_pen, wait_settled
from tests.ui.test_consistency_ui import rgb


def test_the_status_bar_reads_the_cursor_position_in_view_pixels(window, qtbot):
    w = window
    qtbot.mouseMove(w.canvas, QPoint(150, 120))
    ip = w.canvas.to_image(QPointF(150, 120))
    qtbot.waitUntil(lambda: w.cursor_label.text() == f"x {math.floor(ip.x())}, y {math.floor(ip.y())} px")


def test_ctrl_1_zooms_to_100_percent(window, qtbot):
    w = window
    w.canvas.zoom_at(QPointF(100, 100), 2.7)
    qtbot.keyClick(w.canvas, Qt.Key.Key_1, Qt.KeyboardModifier.ControlModifier)
    assert w.canvas.zoom == 1.0


def test_mirror_canvas_flips_the_display_and_leaves_the_project_alone(opened, qtbot):
    w = opened
    before = rgb(w.canvas.grab().toImage())
    project = w.doc.project
    w.act_mirror.trigger()
    wait_settled(qtbot, w)
    after = rgb(w.canvas.grab().toImage())
    assert w.canvas.mirrored and w.doc.project is project and not w.doc.dirty
    body = slice(40, before.shape[0] - 40)                # leave out the hints at the edges
    same = np.abs(after[body].astype(int) - before[body, ::-1].astype(int)).max(axis=-1) <= 8
    assert same.mean() > 0.98
    assert not np.array_equal(after[body], before[body])
    p = QPointF(123.0, 45.0)
    assert w.canvas.to_image(w.canvas.to_widget(p)) == p
    assert w.canvas.to_widget(QPointF(10, 0)).x() > w.canvas.to_widget(QPointF(100, 0)).x()


def test_keyboard_shortcuts_lists_every_action_that_has_keys(window, qtbot):
    w = window
    w.act_shortcuts.trigger()
    table = w.shortcuts_window.table
    rows = {(table.item(r, 0).text(), table.item(r, 1).text()) for r in range(table.rowCount())}
    assert ("Actual Pixels (100 %)", QKeySequence("Ctrl+1").toString(QKeySequence.SequenceFormat.NativeText)) in rows
    assert ("Mirror Canvas", "M") in rows
    keyed = [a for a in w.findChildren(QAction) if not a.shortcut().isEmpty()]
    assert len(keyed) >= 25 and len(rows) == len(keyed)
    assert {a.shortcut().toString(QKeySequence.SequenceFormat.NativeText) for a in keyed} <= \
        {keys.split(", ")[0] for _, keys in rows}


def _wheel(canvas, pixels, angle, modifiers=Qt.KeyboardModifier.NoModifier):
    pos = QPointF(200, 150)
    event = QWheelEvent(pos, canvas.mapToGlobal(pos), pixels, angle, Qt.MouseButton.NoButton, modifiers,
                        Qt.ScrollPhase.ScrollUpdate, False)
    QApplication.sendEvent(canvas, event)


def test_trackpad_scroll_pans_ctrl_scroll_and_pinch_zoom(window, qtbot):
    c = window.canvas
    zoom, offset = c.zoom, QPointF(c.offset)
    _wheel(c, QPoint(12, -30), QPoint(12, -30))
    assert c.zoom == zoom and c.offset == offset + QPointF(12, -30)
    _wheel(c, QPoint(0, 60), QPoint(0, 120), Qt.KeyboardModifier.ControlModifier)
    assert c.zoom > zoom
    zoom = c.zoom
    pinch = QNativeGestureEvent(Qt.NativeGestureType.ZoomNativeGesture, QPointingDevice.primaryPointingDevice(), 2,
                                QPointF(200, 150), QPointF(200, 150), c.mapToGlobal(QPointF(200, 150)), 0.5,
                                QPointF(0, 0))
    QApplication.sendEvent(c, pinch)
    assert math.isclose(c.zoom, zoom * 1.5)


def test_new_strings_go_through_the_translator(make_window, qtbot):
    from PySide6.QtCore import QTranslator

    class Marking(QTranslator):
        def translate(self, context, source, disambiguation=None, n=-1):
            return f"«{source}»"

        def isEmpty(self):  # noqa: N802
            return False

    marking = Marking()
    QCoreApplication.installTranslator(marking)
    try:
        w = make_window()
    finally:
        QCoreApplication.removeTranslator(marking)
    assert w.act_mirror.text() == "«&Mirror Canvas»"
    assert w.act_shortcuts.text() == "«&Keyboard Shortcuts»"


def test_rotate_canvas_turns_the_display_and_strokes_and_handles_land_where_drawn(window, qtbot):
    c = window.canvas
    c.set_calibration(256.0, 400.0, 100.0)
    before = c.to_widget(QPointF(100, 0)) - c.to_widget(QPointF(0, 0))
    window.act_rotate_right.trigger()
    window.act_rotate_right.trigger()
    assert c.rotation == 30.0
    d = c.to_widget(QPointF(100, 0)) - c.to_widget(QPointF(0, 0))
    assert math.isclose(math.degrees(math.atan2(d.y(), d.x())), 30.0, abs_tol=1e-6)
    assert math.isclose(math.hypot(d.x(), d.y()), before.x(), rel_tol=1e-9)
    p = QPointF(123.0, 45.0)
    q = c.to_image(c.to_widget(p))
    assert abs(q.x() - p.x()) < 1e-9 and abs(q.y() - p.y()) < 1e-9
    moves = []
    c.handleDragged.connect(lambda which, value, serial: moves.append((which, value)))
    qtbot.mousePress(c, Qt.MouseButton.LeftButton, pos=c.to_widget(QPointF(256.0, 250.0)).toPoint())
    qtbot.mouseMove(c, c.to_widget(QPointF(270.0, 250.0)).toPoint())
    qtbot.mouseRelease(c, Qt.MouseButton.LeftButton, pos=c.to_widget(QPointF(270.0, 250.0)).toPoint())
    assert moves and moves[-1][0] == "axis" and abs(moves[-1][1] - 270.0) < 2.0
    drawn = []
    c.strokeDrawn.connect(lambda kind, points: drawn.append(points))
    c.set_tool("contour")
    pts = [QPointF(200 + 10 * k, 300 + 5 * k) for k in range(6)]
    qtbot.mousePress(c, Qt.MouseButton.LeftButton, pos=c.to_widget(pts[0]).toPoint())
    for pt in pts[1:]:
        qtbot.mouseMove(c, c.to_widget(pt).toPoint())
    qtbot.mouseRelease(c, Qt.MouseButton.LeftButton, pos=c.to_widget(pts[-1]).toPoint())
    assert drawn and all(abs(x - pt.x()) < 2 and abs(y - pt.y()) < 2 for (x, y), pt in zip(drawn[0], pts))
    w0 = c.to_widget(p)
    c.pan(30, 0)                          # the image moves the way the hand does, on screen
    moved = c.to_widget(p) - w0
    assert abs(moved.x() - 30) < 1e-6 and abs(moved.y()) < 1e-6
    window.act_rotate_reset.trigger()
    assert c.rotation == 0.0


def test_preferences_are_stored_in_the_settings_and_applied_at_once(make_window, qtbot):
    from PySide6.QtGui import QPalette

    from toonstudio.ui.app import apply_palette
    from toonstudio.ui.render_jobs import available_modes
    w = make_window()
    mode = available_modes()[-1]
    w.act_preferences.trigger()
    dlg = w.preferences_dialog
    dlg.autosave.setValue(5)
    dlg.theme.setCurrentIndex(dlg.theme.findData("dark"))
    dlg.mode.setCurrentText(mode)
    dlg.opacity.setValue(60)
    try:
        qtbot.mouseClick(dlg.findChild(QDialogButtonBox).button(QDialogButtonBox.StandardButton.Ok),
                         Qt.MouseButton.LeftButton)
        assert w.autosave.timer.interval() == 5 * 60_000
        assert QApplication.instance().palette().color(QPalette.ColorRole.Window).lightness() < 80
        assert w.mode == mode and w.viewbar.mode.currentText() == mode
        assert w.viewbar.opacity.value() == 60 and w.overlay[1] == 0.6
        assert int(w.settings.value("preferences/autosave_minutes")) == 5
        again = make_window()                               # a later window starts with them
        assert again.autosave.timer.interval() == 5 * 60_000 and again.mode == mode
        assert again.viewbar.opacity.value() == 60
    finally:
        apply_palette(QApplication.instance(), "system")


def test_pen_pressure_is_kept_per_point_and_the_eraser_end_erases_a_stroke(opened, qtbot):
    from PySide6.QtGui import QTabletEvent

    from tests.ui.conftest import undo
    from toonstudio.refinement.strokes import strokes_of
    w = opened
    w.set_model_angle(45.0)
    w.set_tool("contour")
    c = w.canvas
    pts = [c.to_widget(QPointF(300 + k, 200 + 4 * k)) for k in range(8)]
    pressures = [0.2 + 0.1 * k for k in range(8)]
    T = QTabletEvent.Type
    pen_stroke(c, pts, pressures)
    s = w.doc.project.extra["strokes"][0]
    assert len(s["pressure"]) == len(s["points"]) == 8
    assert np.allclose(s["pressure"], pressures, atol=1e-3)
    assert np.allclose(strokes_of(w.doc.project)[0].extra["pressure"], pressures, atol=1e-3)
    wait_settled(qtbot, w)

    eraser = QPointingDevice.PointerType.Eraser
    away = c.to_widget(QPointF(100, 450))
    send_pen(c, T.TabletPress, away, Qt.MouseButton.LeftButton, 0.5, eraser)   # on empty paper: nothing
    send_pen(c, T.TabletRelease, away, Qt.MouseButton.NoButton, 0.0, eraser)
    assert len(w.doc.project.extra["strokes"]) == 1
    on = c.to_widget(QPointF(303.5, 214.0))
    send_pen(c, T.TabletPress, on, Qt.MouseButton.LeftButton, 0.5, eraser)
    send_pen(c, T.TabletRelease, on, Qt.MouseButton.NoButton, 0.0, eraser)
    assert w.doc.project.extra.get("strokes", []) == []
    undo(qtbot, w)
    assert [x["id"] for x in w.doc.project.extra["strokes"]] == [s["id"]]


def test_a_mouse_stroke_has_no_pressure(opened, qtbot):
    w = opened
    w.set_model_angle(45.0)
    w.set_tool("contour")
    c = w.canvas
    pts = [c.to_widget(QPointF(300 + k, 200 + 4 * k)).toPoint() for k in range(8)]
    qtbot.mousePress(c, Qt.MouseButton.LeftButton, pos=pts[0])
    for p in pts[1:]:
        qtbot.mouseMove(c, p)
    qtbot.mouseRelease(c, Qt.MouseButton.LeftButton, pos=pts[-1])
    assert "pressure" not in w.doc.project.extra["strokes"][0]


def test_preferences_edited_by_hand_out_of_range_or_unreadable_do_not_stop_the_app(make_window):
    """`autosave_minutes=abc` in the settings file aborted the app at start (exit 134)."""
    w = make_window()
    for key, value in (("autosave_minutes", "abc"), ("onion_opacity", "3.5"), ("stabiliser", "100000000")):
        w.settings.setValue(f"preferences/{key}", value)
    w.settings.sync()
    again = make_window()
    assert again.autosave.timer.interval() == 2 * 60_000                    # unreadable: the default
    assert again.viewbar.opacity.value() == 5                               # brought into its range
    from toonstudio.ui.canvas import MAX_STABILISER
    assert again.canvas.stabiliser == MAX_STABILISER
