"""Accidental strokes (issue 14.2): a twitch or a scribble is skipped with a warning, and a stroke
the model does not follow is flagged in its report; checked on a cylinder and with the checks'
own rules (refinement/strokes.py's gesture_problem)."""
import numpy as np

from tests.refinement.test_deform_contour import bulge, cylinder_model
from toonstudio.refinement.apply import apply_strokes
from toonstudio.refinement.strokes import ContourStroke, CurveStroke, Drawing, gesture_problem


def contour(sid, points):
    return ContourStroke(sid, 0.0, 0, tuple(map(tuple, np.asarray(points, float))))


def test_a_twitch_and_a_scribble_are_not_outlines_and_an_outline_is():
    assert "twitch" in gesture_problem([[100, 100], [101, 100.5]])
    t = np.linspace(0, 40 * np.pi, 1500)                             # back and forth over 30 px
    assert "scribble" in gesture_problem(np.column_stack([200 + 15 * np.sin(t), 100 + 0.02 * t]))
    th = np.linspace(0, 2 * np.pi, 200)                              # a closed outline is fine
    assert gesture_problem(np.column_stack([100 + 30 * np.cos(th), 100 + 50 * np.sin(th)])) is None
    points, _ = bulge(cylinder_model(), 0.0)
    assert gesture_problem(points) is None


def test_the_outline_of_a_figure_with_limbs_is_not_a_scribble_and_a_zigzag_is():
    """A closed outline with many limbs is over 4 times as long as it is wide (as the sample's is at
    some angles), but it goes round its convex hull about twice; a zigzag hatch many times."""
    th = np.linspace(0, 2 * np.pi, 2000)
    r = 100 * (1 - 0.8 * np.abs(np.sin(4 * th)) ** 0.5)                # a star of 8 arms
    star = np.column_stack([200 + r * np.cos(th), 200 + r * np.sin(th)])
    length = np.linalg.norm(np.diff(star, axis=0), axis=1).sum()
    assert length > 4.5 * np.linalg.norm(star.max(0) - star.min(0))
    assert gesture_problem(star) is None
    zigzag = [[0.0 if i % 2 else 30.0, 2.5 * i] for i in range(13)]   # 12 lines over 30 px
    assert "scribble" in gesture_problem(zigzag)


def test_a_twitch_on_the_outline_is_skipped_and_leaves_the_model_alone():
    model = cylinder_model()
    points, edge = bulge(model, 0.0)
    twitch = contour("t", [[edge + 1.0, 130.0], [edge + 1.5, 130.5]])
    curve = CurveStroke("c", (Drawing(0.0, 0, ((edge, 130.0), (edge + 0.5, 130.0))),
                              Drawing(90.0, 0, ((128.0, 130.0), (128.0, 131.0)))))
    result = apply_strokes(model, [twitch, curve])
    assert [r.status for r in result.reports] == ["skipped", "skipped"]
    assert "twitch" in result.reports[0].warnings[0] and "twitch" in result.reports[1].warnings[0]
    assert result.model.parts[0].surface is model.parts[0].surface


def test_a_stroke_the_model_cannot_follow_is_flagged_and_a_good_one_is_not():
    model = cylinder_model()
    points, edge = bulge(model, 0.0)
    good = apply_strokes(model, [contour("g", points)]).reports[0]
    assert good.status == "applied" and not good.warnings, good.to_dict()
    # the same stroke, its middle third taken 60 px further out: out of reach of the outline
    far = points.copy()
    far[40:80, 0] += 60.0
    rep = apply_strokes(model, [contour("f", far)]).reports[0]
    assert rep.status == "applied" and rep.max_residual_px > 8.0
    assert any("does not follow the stroke" in w for w in rep.warnings), rep.to_dict()
