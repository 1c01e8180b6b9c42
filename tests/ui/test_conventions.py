"""Conventions: pen input, palettes, high DPI, shortcuts, autosave period, tooltips."""
import os
import subprocess
import sys

import cv2
import pytest
from PySide6.QtCore import QPointF
from PySide6.QtGui import QKeySequence, QPalette

from tests.ui.conftest import pen_stroke
from toonstudio.resources import sample_project
from toonstudio.ui import app as ui_app
from toonstudio.ui.autosave import INTERVAL_MS, interval_ms


def test_a_pen_draws_a_contour_stroke(opened, qtbot):
    w = opened
    w.set_model_angle(45.0)
    w.set_tool("contour")
    c = w.canvas
    pts = [c.to_widget(QPointF(300 + k, 200 + 4 * k)) for k in range(8)]
    ev = pen_stroke(c, pts)
    assert ev.isAccepted(), "the pen is handled once (no synthesized mouse events)"
    s = w.doc.project.extra["strokes"][0]
    assert s["kind"] == "contour" and s["angle_deg"] == 45.0 and len(s["points"]) == 8
    assert abs(s["points"][-1][1] - 228) < 0.5


def test_dark_and_light_palettes(qapp, monkeypatch):
    monkeypatch.setenv("TOONSTUDIO_COLOR_SCHEME", "dark")
    assert ui_app.apply_palette(qapp) == "dark"
    assert qapp.palette().color(QPalette.ColorRole.Window).lightness() < 80
    monkeypatch.setenv("TOONSTUDIO_COLOR_SCHEME", "light")
    assert ui_app.apply_palette(qapp) == "light"
    assert qapp.palette().color(QPalette.ColorRole.Window).lightness() > 180


def test_standard_shortcuts_and_tooltips(window):
    K = QKeySequence
    assert window.act_open.shortcut() == K(K.StandardKey.Open)
    assert window.act_save.shortcut() == K(K.StandardKey.Save)
    assert window.act_undo.shortcut() == K(K.StandardKey.Undo)
    assert K("Ctrl+Shift+Z") in window.act_redo.shortcuts()
    assert window.act_export.shortcut() == K("Ctrl+E")
    assert window.act_fit.shortcut() == K("F")
    assert [a.shortcut().toString() for a in window.view_actions] == [str(i) for i in range(1, 9)]
    for widget in (window.calibration.angle, window.calibration.axis, window.calibration.scale,
                   window.calibration.gap, window.calibration.dial, window.viewbar.slider,
                   window.viewbar.mode, window.orbit, window.strokes_panel.tree):
        assert widget.toolTip(), widget
    for a in window.tool_actions.values():
        assert a.toolTip()


def test_autosave_runs_every_two_minutes(window, monkeypatch):
    assert INTERVAL_MS == 120_000
    monkeypatch.delenv("TOONSTUDIO_AUTOSAVE_MS", raising=False)
    assert interval_ms() == 120_000
    assert window.autosave.timer.interval() == 120_000 and window.autosave.timer.isActive()


@pytest.mark.slow
def test_high_dpi_screenshot(tmp_path):
    out = tmp_path / "hidpi.png"
    env = dict(os.environ, QT_SCALE_FACTOR="2", TOONSTUDIO_CONFIG_DIR=str(tmp_path / "c"),
               TOONSTUDIO_DATA_DIR=str(tmp_path / "d"))
    r = subprocess.run([sys.executable, "-m", "toonstudio", "gui", str(sample_project()), "--screenshot", str(out),
                        "--size", "800x560"], env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert cv2.imread(str(out)).shape[:2] == (1120, 1600)


def test_panels_can_be_hidden_for_small_screens(window, qtbot):
    window.resize(640, 420)
    widths = window.canvas.width()
    for dock in window.docks:
        dock.toggleViewAction().trigger()
    qtbot.waitUntil(lambda: window.canvas.width() > widths + 200, timeout=2000)
