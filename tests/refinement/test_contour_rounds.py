"""When the contour strokes' match-and-solve rounds stop, and which parts a round solves
(ContourSettings.settle_px, contour_deform._next_fall_small)."""
from dataclasses import replace

import numpy as np

from tests.refinement.test_deform_contour import AXIS, SCALE, SIZE, cylinder_model
from toonstudio.core.model import Model, Part
from toonstudio.nurbs import NurbsSurface
from toonstudio.refinement.contour_deform import ContourSettings, ContourTarget, _next_fall_small, deform_to_contours
from toonstudio.refinement.stroke_curve import StrokeCurve


def two_cylinders() -> Model:
    """The test cylinder (radius 0.5) twice, 0.7 to the right and to the left of the axis."""
    one = cylinder_model(radius=0.5, rows=60)
    s = one.parts[0].surface

    def moved(dx):
        return NurbsSurface(s.degree_u, s.degree_v, s.knots_u, s.knots_v, s.control_points + [dx, 0.0, 0.0],
                            None, s.periodic_u, s.periodic_v)
    return replace(one, parts=(Part("right", moved(0.7), one.parts[0].z_range),
                               Part("left", moved(-0.7), one.parts[0].z_range)))


def outline_column(surface, side: float) -> float:
    """The column of a part's right (side 1) or left (side -1) outline at the front view, from dense
    samples of its middle section."""
    us = np.linspace(0, 1, 2000, endpoint=False)
    return AXIS + SCALE * side * float((side * surface.evaluate_grid(us, np.array([0.5]))[:, 0, 0]).max())


def stroke(column, bulge_px=0.0, r0=90.0, r1=170.0):
    rows = np.linspace(r0, r1, 100)
    return np.column_stack([column + bulge_px * np.sin(np.pi * (rows - r0) / (r1 - r0)) ** 2, rows])


def test_a_part_already_on_its_stroke_is_not_solved_while_the_other_one_moves():
    model = two_cylinders()
    view = model.views[0]
    right, left = (outline_column(p.surface, side) for p, side in zip(model.parts, (1.0, -1.0)))
    targets = [ContourTarget(view.frame, SIZE, SIZE, StrokeCurve(stroke(right, 6.0))),
               ContourTarget(view.frame, SIZE, SIZE, StrokeCurve(stroke(left)))]       # on the outline
    out, outcomes = deform_to_contours(model, targets, ContourSettings())
    assert out.parts[1].surface is model.parts[1].surface
    assert np.abs(out.parts[0].surface.control_points - model.parts[0].surface.control_points).max() > 0.05
    assert outcomes[0].iterations >= 1 and outcomes[0].residual_px < 1.0
    assert outcomes[1].matched > 0 and outcomes[1].residual_px < 0.5


def test_strokes_already_met_leave_the_model_as_it_is():
    model = two_cylinders()
    view = model.views[0]
    right = outline_column(model.parts[0].surface, 1.0)
    target = ContourTarget(view.frame, SIZE, SIZE, StrokeCurve(stroke(right + 0.2)))      # 0.2 px out
    out, (outcome,) = deform_to_contours(model, target, ContourSettings())
    assert outcome.status == "applied" and outcome.matched > 0 and outcome.iterations == 0
    assert all(a.surface is b.surface for a, b in zip(out.parts, model.parts))
    # asked to settle to a tenth of a pixel, the same stroke is solved
    out, (outcome,) = deform_to_contours(model, target, ContourSettings(settle_px=0.1))
    assert outcome.iterations >= 1 and out.parts[0].surface is not model.parts[0].surface


def test_rounds_stop_when_the_next_fall_is_expected_under_four_percent():
    # falls after the first: 0.3 then 0.1, next about 0.1 * 0.1 / 0.3 = 0.033 > 4 % of 0.8
    assert not _next_fall_small([5.0, 1.2, 0.9, 0.8])
    # 0.3 then 0.05: next about 0.008 < 4 % of 0.85
    assert _next_fall_small([5.0, 1.2, 0.9, 0.85])
    # spot's whole outline: 0.095 then 0.047, next about 0.023, 3.2 % of 0.723; the round after
    # that made it worse
    assert _next_fall_small([3.883, 1.120, 0.865, 0.770, 0.723])
    assert not _next_fall_small([3.883, 1.120, 0.865, 0.770])
    # the first fall (from the drawn misfit) does not count: two rounds are not enough to tell
    assert not _next_fall_small([5.0, 1.0, 0.97])
    # falls that do not shrink, or a rise, say nothing
    assert not _next_fall_small([5.0, 1.2, 1.1, 1.0])
    assert not _next_fall_small([5.0, 1.2, 1.0, 1.05])
