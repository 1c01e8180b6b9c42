"""Mirror symmetry in the app: the setting's control (undoable), the plane's centre line on the
canvas, the strokes' faint mirrored copies, and "Apply to One Side Only"."""
import math

import numpy as np
import pytest
from PySide6.QtCore import QPointF

from tests.reconstruction.test_symmetry import FRONT, figure, frames_at, silhouettes
from tests.reconstruction.test_reconstruct import build
from tests.ui.conftest import type_value, undo, wait_settled
from toonstudio.io.project import View
from toonstudio.render.model_views import camera_for
from toonstudio.ui import symmetry
from toonstudio.ui import strokes as stroke_data
from toonstudio.ui.canvas import MIRRORED_COLOR, PLANE_COLOR, STROKE_COLOR, Canvas, CanvasStroke


def grab(canvas):
    """The canvas at zoom 1 (a 200 px frame, 12 px margins)."""
    canvas.resize(224, 224)
    canvas.set_frame(200, 200)
    canvas.fit()
    assert canvas.zoom == 1.0
    return canvas.grab().toImage()


def colour_at(image, canvas, x, y):
    """The colour of the widget pixel that image point (x, y) falls in."""
    p = canvas.to_widget(QPointF(x, y))
    return image.pixelColor(math.floor(p.x()), math.floor(p.y()))


def near(colour, target, tol=40) -> bool:
    return max(abs(colour.red() - target.red()), abs(colour.green() - target.green()),
               abs(colour.blue() - target.blue())) <= tol


def test_the_plane_and_a_faint_mirrored_stroke_are_drawn(qtbot):
    c = Canvas()
    qtbot.addWidget(c)
    c.set_plane([np.array([[100.5, 10.0], [100.5, 190.0]])])
    c.set_strokes([CanvasStroke("s1", "contour", ((40.5, 20.0), (40.5, 180.0))),
                   CanvasStroke("s1:mirror", "contour", ((160.5, 20.0), (160.5, 180.0)), mirrored=True)])
    image = grab(c)
    rows = range(20, 180, 2)
    on_plane = [near(colour_at(image, c, 100.5, y), PLANE_COLOR) for y in rows]
    assert 0.4 < np.mean(on_plane) < 1.0, "a dash-dot line in the plane's colour"
    assert near(colour_at(image, c, 40.5, 100), STROKE_COLOR)
    faint = colour_at(image, c, 160.5, 100)
    a = MIRRORED_COLOR.alphaF()             # over white paper
    assert near(faint, type(faint)(*(round(255 + a * (v - 255)) for v in STROKE_COLOR.getRgb()[:3])), 25)
    assert faint.lightness() > colour_at(image, c, 40.5, 100).lightness() + 60, "fainter than the stroke"
    assert colour_at(image, c, 130, 100).lightness() == 255


def test_the_centre_line_lies_on_the_plane_and_faces_the_viewer():
    frames = frames_at([0, 45, 90])
    model = build(frames, silhouettes(frames, figure()), symmetry=FRONT)
    near_side, far_side = symmetry.centre_line(model, FRONT)
    a = math.radians(FRONT)
    normal, w = np.array([math.cos(a), math.sin(a), 0]), np.array([-math.sin(a), math.cos(a), 0])
    for line in near_side + far_side:
        assert np.abs(line @ normal).max() < 1e-3
    points = np.concatenate(near_side)
    # the head's front (0.3 + 0.3 in front of the axis) to the body's back (0.2 + 0.55 behind it)
    assert abs((points @ w).min() + 0.6) < 0.02 and abs((np.concatenate(far_side) @ w).max() - 0.75) < 0.02
    assert abs(points[:, 2].min() - 0.6) < 0.02, "from the body's bottom: the legs are off the plane"
    # the front view sees it edge-on: the axis column; a 3/4 view sees the near side only
    front = camera_for(model, FRONT, 0)
    assert all(np.allclose(line[:, 0], front.axis_x, atol=0.05) for line in symmetry.plane_lines((near_side, far_side), front, FRONT))
    assert len(symmetry.plane_lines((near_side, far_side), camera_for(model, FRONT + 45, 0), FRONT)) == len(near_side)
    assert len(symmetry.plane_lines((near_side, far_side), camera_for(model, FRONT + 90, 0), FRONT)) == \
        len(near_side) + len(far_side), "the profile: both outlines"


def test_mirrored_drawings_come_at_the_mirrored_angle_in_the_views_frame():
    views = (View("a.png", 0.0, 100.0, 200.0, 50.0), View("b.png", 45.0, 120.0, 210.0, 100.0),
             View("c.png", 135.0, 90.0, 190.0, 25.0))
    stroke = {"id": "s1", "kind": "contour", "angle_deg": 45.0, "frame_of_view": 1, "points": [[120, 210], [220, 110]]}
    assert symmetry.mirrored_drawings(stroke, 0.0, 2, 135.0, views) == [[[90.0, 190.0], [115.0, 165.0]]]
    assert symmetry.mirrored_drawings(stroke, 0.0, 2, 135.4, views), "within half a degree"
    assert not symmetry.mirrored_drawings(stroke, 0.0, 2, 136.0, views)
    assert not symmetry.mirrored_drawings(dict(stroke, mirror=False), 0.0, 2, 135.0, views)
    profile = dict(stroke, angle_deg=90.0)
    assert not symmetry.mirrored_drawings(profile, 0.0, 1, 90.0, views), "its own drawing is there already"


def test_the_panel_says_what_the_rebuild_used():
    found = {"symmetry": {"source": "auto", "front_angle_deg": 179.83, "misfit": 0.002, "used": True}}
    refused = {"symmetry": {"source": "auto", "front_angle_deg": 12.0, "misfit": 0.25, "used": False}}
    assert symmetry.in_use("auto", found) == 179.83 and symmetry.in_use("auto", refused) is None
    assert symmetry.in_use(30.0, None) == 30.0 and symmetry.in_use(None, found) is None
    assert symmetry.describe("auto", found, 0.0) == "Mirror plane facing 359.8° (found, misfit 0.0020)"
    assert "Not symmetric" in symmetry.describe("auto", refused, 0.0)
    assert symmetry.describe(30.0, None, 0.0) == "Mirror plane facing 30°"
    assert symmetry.facing_front(179.83, 0.0) == pytest.approx(359.83) and symmetry.facing_front(10.0, 90.0) == 10.0


def setting(w):
    return w.doc.project.extra.get("settings", {}).get("symmetry")


def choose(w, label):
    box = w.calibration.symmetry.choice
    box.setCurrentIndex(box.findText(label))
    box.activated.emit(box.currentIndex())


def test_the_mirror_choice_is_undoable_and_draws_the_plane(opened, qtbot):
    w = opened
    control = w.calibration.symmetry
    assert setting(w) is None and control.choice.currentText() == "Off" and not control.angle.isEnabled()
    choose(w, "Auto")
    assert setting(w) == "auto"
    undo(qtbot, w)
    assert setting(w) is None and control.choice.currentText() == "Off"
    w.act_redo.trigger()
    assert setting(w) == "auto" and control.choice.currentText() == "Auto"
    wait_settled(qtbot, w)
    assert w.result.report["symmetry"]["used"] and control.status.text().startswith("Mirror plane facing 359.8°")

    choose(w, "Facing")                              # offers the plane found, then takes a typed one
    assert setting(w) == {"front_angle_deg": 359.83} and control.angle.isEnabled()
    type_value(qtbot, control.angle, "0")
    assert setting(w) == {"front_angle_deg": 0.0}
    undo(qtbot, w)
    assert setting(w) == "auto", "choosing Facing and typing its angle is one step"
    w.act_redo.trigger()
    wait_settled(qtbot, w)
    assert control.status.text() == "Mirror plane facing 0°"

    w.set_model_angle(45.0)
    wait_settled(qtbot, w)
    assert w.mirror_front() == 0.0 and not w.canvas._plane.isEmpty()
    image = w.canvas.grab().toImage()
    cam = camera_for(w.result.model, 45.0, 0)
    line = max(symmetry.plane_lines(symmetry.centre_line(w.result.model, 0.0), cam, 0.0), key=len)
    hits = [near(colour_at(image, w.canvas, x, y), PLANE_COLOR, 60) for x, y in line[::2]]
    assert np.mean(hits) > 0.3, "the centre line is on the canvas"
    choose(w, "Off")
    assert setting(w) is None and w.canvas._plane.isEmpty()


def test_mirrored_strokes_show_faintly_and_one_side_strokes_do_not(opened, qtbot):
    w = opened
    views = w.doc.project.views
    b = views[1]                                                    # view 2, at 45 degrees
    drawn = [[b.axis_x + 60, 200.0], [b.axis_x + 70, 260.0]]
    strokes = [{"id": f"s{k}", "kind": "contour", "angle_deg": 45.0, "frame_of_view": 1, "points": drawn,
                "enabled": False} for k in (1, 2)]
    w.doc.edit(stroke_data.with_strokes(w.doc.project, strokes), "strokes")
    choose(w, "Facing")
    type_value(qtbot, w.calibration.symmetry.angle, "0")
    w.show_input_view(3)                                            # view 4, at 135 = 180 - 45
    shown = {s.id: s for s in w.canvas._strokes}
    assert set(shown) == {"s1:mirror", "s2:mirror"} and shown["s1:mirror"].mirrored
    d = views[3]
    assert np.allclose(shown["s1:mirror"].points, stroke_data.map_points(drawn, b, d))

    w.show_input_view(1)
    w.strokes_panel.select(["s2"])
    assert not w.strokes_panel.one_side.isChecked()
    w.strokes_panel.one_side.trigger()                              # Apply to One Side Only
    assert stroke_data.get_strokes(w.doc.project)[1]["mirror"] is False
    assert w.strokes_panel.tree.topLevelItem(1).text(3) == "45° · view 2 · one side"
    w.show_input_view(3)
    assert {s.id for s in w.canvas._strokes} == {"s1:mirror"}
    undo(qtbot, w)
    assert "mirror" not in stroke_data.get_strokes(w.doc.project)[1]
    assert {s.id for s in w.canvas._strokes} == {"s1:mirror", "s2:mirror"}
    w.strokes_panel.select(["s1", "s2"])
    w.strokes_panel.one_side.trigger()
    assert [s.get("mirror") for s in stroke_data.get_strokes(w.doc.project)] == [False, False]
    w.strokes_panel.select(["s1", "s2"])
    assert w.strokes_panel.one_side.isChecked()
    w.strokes_panel.one_side.trigger()
    assert [s.get("mirror") for s in stroke_data.get_strokes(w.doc.project)] == [None, None]
