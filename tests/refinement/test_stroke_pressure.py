"""A contour stroke's pen pressure (its 'pressure', 0 to 1 per point) weighs its matches: where it
was drawn lightly it pulls the outline less than where it was drawn firmly, and a stroke without
pressure (a mouse's) is solved exactly as before."""
import numpy as np
import pytest

from tests.refinement.test_deform_contour import AXIS, BASE, SCALE, bulge, cylinder_model
from toonstudio.refinement.apply import apply_strokes
from toonstudio.refinement.stroke_curve import StrokeWeights
from toonstudio.refinement.strokes import ContourStroke, StrokeError, parse_strokes


def outline_shift(before, after, r0, r1):
    """Mean outward move (px) of the right outline (the sections' largest column) over image rows r0..r1."""
    def right(model):
        s = model.parts[0].surface
        v = np.linspace(*s.domain_v, 400)
        xyz = s.evaluate_grid(np.linspace(0, 1, 720, endpoint=False), v)         # (u, v, 3)
        return AXIS + SCALE * xyz[..., 0].max(0), BASE - SCALE * xyz[:, :, 2].mean(0)
    c0, rows = right(before)
    c1, _ = right(after)
    band = (rows >= r0) & (rows <= r1)
    return float((c1 - c0)[band].mean())


@pytest.fixture(scope="module")
def bulged():
    model = cylinder_model()
    points, _ = bulge(model, 0.0, height_px=10.0)            # rows 90 to 170, 10 px out at row 130
    pts = tuple(map(tuple, points))
    light_top = [0.15 if y < 130 else 1.0 for _, y in pts]

    def solve(pressure):
        extra = {} if pressure is None else {"pressure": pressure}
        return apply_strokes(model, [ContourStroke("b", 0.0, 0, pts, extra=extra)]).model
    return model, pts, solve, light_top


def test_points_drawn_lightly_pull_the_outline_less(bulged):
    model, pts, solve, light_top = bulged
    firm, light = solve([1.0] * len(pts)), solve(light_top)
    firm_top, light_top_shift = outline_shift(model, firm, 100, 122), outline_shift(model, light, 100, 122)
    assert firm_top > 4.0                                       # the firm stroke does pull it out
    assert light_top_shift < 0.85 * firm_top, (light_top_shift, firm_top)
    # where both were drawn firmly they pull alike
    assert abs(outline_shift(model, light, 138, 160) - outline_shift(model, firm, 138, 160)) < 0.5


def test_a_stroke_without_pressure_is_solved_as_at_full_pressure_bit_for_bit(bulged):
    model, pts, solve, _ = bulged
    mouse, full = solve(None), solve([1.0] * len(pts))
    assert np.array_equal(mouse.parts[0].surface.control_points, full.parts[0].surface.control_points)
    assert not np.array_equal(mouse.parts[0].surface.control_points, model.parts[0].surface.control_points)


def test_the_weights_follow_the_stroke_and_have_a_floor():
    w = StrokeWeights([[0, 0], [10, 0], [20, 0]], [0.0, 0.5, 1.0])
    assert np.allclose(w.at([[0, 3], [5, -2], [10, 1], [20, 0], [30, 0]]), [0.1, 0.3, 0.5, 1.0, 1.0])


def test_pressure_must_be_one_number_from_0_to_1_per_point():
    raw = {"id": "s1", "kind": "contour", "angle_deg": 0, "points": [[0, 0], [5, 9], [9, 9]]}
    assert parse_strokes([dict(raw, pressure=[0.2, 0.5, 1])])[0].extra["pressure"] == [0.2, 0.5, 1]
    with pytest.raises(StrokeError, match=r"strokes\[0\].pressure: expected a list of 3 numbers"):
        parse_strokes([dict(raw, pressure=[0.2, 0.5])])
    with pytest.raises(StrokeError, match=r"strokes\[0\].pressure\[1\]: expected a number from 0 to 1"):
        parse_strokes([dict(raw, pressure=[0.2, 1.5, 1])])
