"""Issue 14 item 6, the rest: the pen's tilt kept per point like its pressure, the stroke
stabiliser (Preferences), and the onion skin that names the drawing it shows and lets it be chosen."""
import numpy as np
from PySide6.QtCore import QPointF, Qt

from tests.ui.conftest import pen_stroke, wait_settled
from toonstudio.io.project import load_project
from toonstudio.refinement.strokes import strokes_of


def _pen_stroke(canvas, image_points, pressures=None, tilts=None, mouse=False, qtbot=None):
    pts = [canvas.to_widget(QPointF(*p)) for p in image_points]
    if mouse:
        qtbot.mousePress(canvas, Qt.MouseButton.LeftButton, pos=pts[0].toPoint())
        for p in pts[1:]:
            qtbot.mouseMove(canvas, p.toPoint())
        qtbot.mouseRelease(canvas, Qt.MouseButton.LeftButton, pos=pts[-1].toPoint())
        return
    pen_stroke(canvas, pts, pressures, tilts)


def test_pen_tilt_is_kept_per_point_and_saved_with_the_project(opened_private, qtbot, tmp_path):
    w = opened_private
    w.set_model_angle(45.0)
    w.set_tool("contour")
    tilts = [(-30.0 + 5 * k, 12.0 - 2 * k) for k in range(8)]
    _pen_stroke(w.canvas, [(300 + k, 200 + 4 * k) for k in range(8)], tilts=tilts)
    s = w.doc.project.extra["strokes"][0]
    assert len(s["tilt"]) == len(s["points"]) == len(s["pressure"]) == 8
    assert np.allclose(s["tilt"], tilts, atol=0.01)
    wait_settled(qtbot, w)
    target = tmp_path / "tilted.json"
    assert w.save_to(target)
    again = strokes_of(load_project(target))[0]
    assert np.allclose(again.extra["tilt"], tilts, atol=0.01)
    assert np.allclose(again.extra["pressure"], [0.6] * 8)


def test_a_pen_without_tilt_and_a_mouse_record_no_tilt(opened, qtbot):
    w = opened
    w.set_model_angle(45.0)
    w.set_tool("contour")
    _pen_stroke(w.canvas, [(300 + k, 200 + 4 * k) for k in range(8)])                  # no tilt reported
    _pen_stroke(w.canvas, [(200 + k, 200 + 4 * k) for k in range(8)], mouse=True, qtbot=qtbot)
    first, second = w.doc.project.extra["strokes"]
    assert "pressure" in first and "tilt" not in first
    assert "pressure" not in second and "tilt" not in second


def _jitter(n=60, seed=3):
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.0, n)
    base = np.column_stack([260 + 120 * t, 150 + 200 * t + 25 * np.sin(3 * t)])
    return base + rng.normal(0.0, 2.0, base.shape) * [1, 0.3]


def _roughness(points) -> float:
    """Sum of squared second differences, per point (px^2): a jittery line is rough."""
    p = np.asarray(points, float)
    return float((np.diff(p, 2, axis=0) ** 2).sum(1).mean())


def test_the_stabiliser_smooths_a_jittery_stroke_and_off_leaves_it_alone(opened, qtbot):
    w = opened
    w.set_model_angle(45.0)
    w.set_tool("contour")
    c = w.canvas
    c.set_rotation(0.0)
    raw = _jitter()
    assert c.stabiliser == 0                                        # off by default
    _pen_stroke(c, raw)
    plain = np.array(w.doc.project.extra["strokes"][-1]["points"])
    drawn = np.array([[q.x(), q.y()] for q in (c.to_image(c.to_widget(QPointF(*p))) for p in raw)])
    assert plain.shape == drawn.shape and np.abs(plain - drawn).max() <= 0.006     # as drawn (to 0.01 px)
    c.stabiliser = 6
    _pen_stroke(c, raw)
    smooth = np.array(w.doc.project.extra["strokes"][-1]["points"])
    assert _roughness(smooth) < 0.2 * _roughness(plain), (_roughness(smooth), _roughness(plain))
    assert np.abs(smooth[0] - plain[0]).max() < 0.01 and np.abs(smooth[-1] - plain[-1]).max() < 0.01   # caught up
    s = w.doc.project.extra["strokes"][-1]
    assert len(s["pressure"]) == len(s["points"])


def test_the_stabiliser_is_a_preference(make_window, qtbot):
    from PySide6.QtWidgets import QDialogButtonBox

    from tests.ui.conftest import type_value
    from toonstudio.ui.preferences import PreferencesDialog
    w = make_window()
    dlg = PreferencesDialog(w)
    assert dlg.stabiliser.value() == 0
    type_value(qtbot, dlg.stabiliser, "8")
    qtbot.mouseClick(dlg.findChild(QDialogButtonBox).button(QDialogButtonBox.StandardButton.Ok),
                     Qt.MouseButton.LeftButton)
    assert w.canvas.stabiliser == 8 and int(w.settings.value("preferences/stabiliser")) == 8
    assert make_window().canvas.stabiliser == 8                     # a later window starts with it


def test_the_onion_skin_names_its_drawing_and_can_be_chosen(opened, qtbot, tmp_path):
    from tests.ui.test_consistency_ui import rgb
    w = opened
    bar = w.viewbar
    assert not bar.onion_label.isVisible()                         # no onion skin yet
    w.show_model_view()
    w.set_model_angle(40.0)
    bar.overlay.setChecked(True)
    wait_settled(qtbot, w)
    assert bar.onion.currentText() == "Nearest view" and w.onion_drawing == 1
    assert bar.onion_label.isVisible() and bar.onion_label.text() == "Onion: view 2 (45°) view_01.png"
    assert w.canvas._overlay[0] is w._drawing(1)
    nearest = rgb(w.canvas.grab().toImage())

    bar.onion.setCurrentIndex(bar.onion.findData(4))               # the back view, 180 degrees
    qtbot.wait(30)
    assert bar.onion.currentText() == "view 5 (180°) view_04.png"
    assert w.onion_drawing == 4 and w.canvas._overlay[0] is w._drawing(4)
    assert bar.onion_label.text() == "Onion: view 5 (180°) view_04.png"
    chosen = rgb(w.canvas.grab().toImage())
    assert np.abs(chosen.astype(int) - nearest.astype(int)).max(axis=-1).__gt__(30).mean() > 0.005
    w.set_model_angle(90.0)                                        # it stays when the angle turns
    wait_settled(qtbot, w)
    assert w.onion_drawing == 4
    w.grab().save(str(tmp_path / "onion.png"))

    bar.onion.setCurrentIndex(0)                                   # back to the nearest
    assert w.onion_drawing == 2 and bar.onion_label.text() == "Onion: view 3 (90°) view_02.png"
    bar.overlay.setChecked(False)
    assert w.onion_drawing is None and not bar.onion_label.isVisible() and w.canvas._overlay is None
