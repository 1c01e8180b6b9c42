"""Starting projects (drawings, a model sheet, drag and drop), exports, and the gui command."""
import json
import os
import subprocess
import sys

import cv2
import numpy as np
import pytest
from PySide6.QtCore import QMimeData, QPointF, Qt, QUrl
from PySide6.QtGui import QDropEvent
from PySide6.QtWidgets import QApplication

from tests.ui.conftest import wait_settled
from tests.ui.test_edit_cycle import drag
from toonstudio.io.project import load_project
from toonstudio.resources import sample_project

VIEWS = sample_project().parent / "views"


def test_new_project_from_drawings_guesses_a_calibration(window, qtbot):
    paths = [VIEWS / "view_00.png", VIEWS / "view_02.png", VIEWS / "view_04.png"]
    assert window.new_from_drawings([str(p) for p in paths])
    p = window.doc.project
    assert [v.angle_deg for v in p.views] == [0.0, 120.0, 240.0]
    v = p.views[0]
    assert abs(v.axis_x - 256) < 8 and abs(v.baseline_y - 480) < 4 and 180 < v.scale < 210
    assert window.doc.dirty and "unsaved" in window.windowTitle()
    wait_settled(qtbot, window)
    assert window.result is not None


def test_dropping_several_images_starts_a_project(window, qtbot):
    mime = QMimeData()
    mime.setUrls([QUrl.fromLocalFile(str(VIEWS / n)) for n in ("view_00.png", "view_02.png")])
    pos = QPointF(window.width() / 2, window.height() / 2)
    for etype in ("enter", "drop"):
        from PySide6.QtGui import QDragEnterEvent
        cls = QDragEnterEvent if etype == "enter" else QDropEvent
        ev = cls(pos, Qt.DropAction.CopyAction, mime,
                 Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier)
        QApplication.sendEvent(window, ev)
        assert ev.isAccepted()
    assert [v.angle_deg for v in window.doc.project.views] == [0.0, 90.0], "front + side"


def test_one_model_sheet_is_cut_into_views_by_dragging_rectangles(window, qtbot, tmp_path):
    a = cv2.imread(str(VIEWS / "view_00.png"))
    b = cv2.imread(str(VIEWS / "view_02.png"))
    sheet = tmp_path / "sheet.png"
    cv2.imwrite(str(sheet), np.hstack([a, b]))
    window.open_paths([str(sheet)])                      # one image: a model sheet
    dlg = window.sheet_dialog
    assert dlg.isVisible()
    c = dlg.canvas
    qtbot.waitUntil(lambda: c.width() > 200)
    c.fit()
    for x0 in (0, 512):
        drag(qtbot, c, c.to_widget(QPointF(x0 + 4, 4)).toPoint(), c.to_widget(QPointF(x0 + 508, 508)).toPoint())
    assert len(dlg.rects) == 2
    dlg.buttons.button(dlg.buttons.StandardButton.Ok).click()
    p = window.doc.project
    assert len(p.views) == 2 and [v.angle_deg for v in p.views] == [0.0, 90.0]
    crop = cv2.imread(str(p.image_path(1)))
    assert abs(crop.shape[1] - 504) <= 2 and abs(crop.shape[0] - 504) <= 2
    assert window.doc.dirty


def test_exports(opened, qtbot, tmp_path):
    w = opened
    w.set_model_angle(30.0)
    wait_settled(qtbot, w)
    for kind, name in (("glb", "m.glb"), ("obj", "m.obj"), ("png", "v.png"), ("svg", "v.svg"),
                       ("contact_sheet", "sheet.png")):
        with qtbot.waitSignal(w.exported, timeout=60_000) as sig:
            w.export(kind, tmp_path / name, mode="shaded")
        assert sig.args[0] == tmp_path / name and (tmp_path / name).stat().st_size > 100
    assert (tmp_path / "m.glb").read_bytes()[:4] == b"glTF"
    assert (tmp_path / "m.obj").read_text().lstrip().startswith(("#", "v ", "o ", "mtllib", "g "))
    png = cv2.imread(str(tmp_path / "v.png"), cv2.IMREAD_UNCHANGED)
    assert png.shape[:2] == (512, 512)
    assert "<path" in (tmp_path / "v.svg").read_text()
    with qtbot.waitSignal(w.exported, timeout=60_000):
        w.export("turntable", tmp_path / "t.gif", mode="mask", frames=4)
    assert (tmp_path / "t.gif").read_bytes()[:3] == b"GIF"


def test_export_dialog_from_ctrl_e(opened, qtbot, tmp_path):
    w = opened
    qtbot.keyClick(w.canvas, Qt.Key.Key_E, Qt.KeyboardModifier.ControlModifier)
    dlg = w.export_window
    assert dlg.isVisible()
    dlg.kind.setCurrentIndex(dlg.kind.findData("glb"))
    dlg.path.setText(str(tmp_path / "bear.glb"))
    with qtbot.waitSignal(w.exported, timeout=60_000):
        dlg._accept()
    assert (tmp_path / "bear.glb").is_file()


@pytest.mark.slow
def test_gui_command_screenshot_hook(tmp_path):
    out = tmp_path / "shot.png"
    env = dict(os.environ, TOONSTUDIO_CONFIG_DIR=str(tmp_path / "c"), TOONSTUDIO_DATA_DIR=str(tmp_path / "d"))
    env.pop("QT_QPA_PLATFORM", None)                     # the hook goes offscreen by itself
    r = subprocess.run([sys.executable, "-m", "toonstudio", "gui", str(sample_project()), "--screenshot", str(out),
                        "--angle", "22.5", "--mode", "lines", "--size", "900x600"],
                       env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    img = cv2.imread(str(out))
    assert img.shape[:2] == (600, 900)
    assert img.std() > 10


@pytest.mark.slow
def test_gui_command_errors_are_one_line(tmp_path, cli, monkeypatch):
    env = dict(os.environ, TOONSTUDIO_CONFIG_DIR=str(tmp_path / "c"), TOONSTUDIO_DATA_DIR=str(tmp_path / "d"))
    r = subprocess.run([sys.executable, "-m", "toonstudio", "gui", str(tmp_path / "none.json"), "--screenshot",
                        str(tmp_path / "s.png")], env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 1
    assert r.stderr.strip().splitlines()[-1].startswith("toonstudio: error:") and "none.json" in r.stderr
    for name in ("TOONSTUDIO_CONFIG_DIR", "TOONSTUDIO_DATA_DIR"):
        monkeypatch.setenv(name, env[name])
    r = cli("gui", "--screenshot", tmp_path / "s.png", "--mode", "crayon")     # refused before the app starts
    assert r.returncode == 2 and "--mode" in r.stderr and len(r.stderr.splitlines()) == 1, r.stderr


@pytest.mark.slow
def test_the_cli_without_the_gui_never_imports_qt():
    code = ("import sys; from toonstudio.cli import main; rc = main(['info', %r]); "
            "assert 'PySide6' not in sys.modules, 'Qt imported'; sys.exit(rc)") % str(sample_project())
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    r = subprocess.run([sys.executable, "-m", "toonstudio", "--version"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and r.stdout.startswith("toonstudio ")


def test_plain_toonstudio_opens_the_app(monkeypatch):
    import toonstudio.ui.app as app
    from toonstudio import cli
    seen = {}
    monkeypatch.setattr(app, "run", lambda *a, **k: seen.setdefault("args", a) and 0)
    assert cli.main([]) == 0
    assert seen["args"][0] is None


def test_saved_project_round_trips_strokes_and_settings(opened_private, sample_copy, qtbot):
    w = opened_private
    w.set_model_angle(22.5)
    w.set_tool("contour")
    drag(qtbot, w.canvas, w.canvas.to_widget(QPointF(300, 200)).toPoint(),
         w.canvas.to_widget(QPointF(305, 240)).toPoint())
    w.calibration.gap.setValue(3.0)
    assert w.save()
    data = json.loads(sample_copy.read_text())
    assert data["settings"]["gap_px"] == 3.0
    assert data["strokes"][0]["kind"] == "contour" and data["strokes"][0]["angle_deg"] == 22.5
    again = load_project(sample_copy)
    assert again.to_dict() == w.doc.project.to_dict()
