"""Smooth sections from the support function (reconstruction.sections), against analytic shapes."""
import math

import numpy as np
import pytest

from toonstudio.reconstruction.polyline import depth_inside, padded_polygons, polygon_area
from toonstudio.reconstruction.sections import (grazing_edges, known_directions, periodic_spline_matrix,
                                               steady_free_edges, support_sections)


def strip_polygon(points: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """The exact hull's slice of a shape given by boundary points (m, 2): the polygon where the
    strips of the known normals meet (one line per normal, in angle order)."""
    e = np.stack([np.cos(directions), np.sin(directions)], 1)
    h = (points @ e.T).max(0)
    corners = [np.linalg.solve(np.stack([e[i], e[(i + 1) % len(e)]]), [h[i], h[(i + 1) % len(e)]])
               for i in range(len(e))]
    return np.array(corners)


def ellipse(a, b, rotation=0.0, centre=(0.0, 0.0), m=4000):
    t = np.linspace(0, 2 * np.pi, m, endpoint=False)
    c, s = math.cos(rotation), math.sin(rotation)
    p = np.stack([a * np.cos(t), b * np.sin(t)], 1) @ np.array([[c, s], [-s, c]])
    return p + centre


def section(points, angles_deg, samples=400):
    d = known_directions(angles_deg)
    poly = strip_polygon(points, d)
    return poly, d, support_sections(padded_polygons([poly]), np.array([len(poly)]), d, samples)[0]


def test_known_directions_are_the_distinct_view_normals():
    assert np.allclose(np.degrees(known_directions([0, 180, 90, 270])), [0, 90, 180, 270])
    assert np.allclose(np.degrees(known_directions([0, 55, 90, 125])), [0, 55, 90, 125, 180, 235, 270, 305])


def test_the_periodic_spline_interpolates_and_is_exact_for_constants():
    knots = np.radians([0, 55, 90, 125, 180, 235, 270, 305])
    at = np.linspace(0, 2 * np.pi, 97)
    S = periodic_spline_matrix(knots, np.r_[knots, at])
    y = np.cos(2 * knots) + 0.3 * np.sin(knots)
    assert np.allclose(S[:len(knots)] @ y, y, atol=1e-12)
    assert np.allclose(S.sum(1), 1.0, atol=1e-12)           # a constant is reproduced
    smooth = S[len(knots):] @ y                                # and a smooth one closely
    assert np.abs(smooth - (np.cos(2 * at) + 0.3 * np.sin(at))).max() < 0.15


@pytest.mark.parametrize("angles", [[0, 45, 90, 135], [0, 90], [0, 55, 90, 125], [0, 30, 60, 90, 120, 150]])
@pytest.mark.parametrize("shape", [(1, 1, 0.0), (2, 1, 1.0), (5, 1, 0.3)])
def test_sections_touch_every_outline_stay_inside_and_are_convex(angles, shape):
    a, b, rotation = shape
    truth = ellipse(a, b, rotation, centre=(7.0, -3.0))
    poly, d, pts = section(truth, angles)
    e = np.stack([np.cos(d), np.sin(d)], 1)
    h_truth = (truth @ e.T).max(0)
    touch = (pts @ e.T).max(0) - h_truth
    # every drawn outline touched: exactly on the grid of normals; between its lines the grid's
    # meeting points next to a polygon edge stand out by up to delta / 2 times the edge's length
    assert touch.max() <= 2e-4 * a and touch.min() >= -0.003 * a
    dense = np.linspace(0, 2 * np.pi, 720, endpoint=False)
    ed = np.stack([np.cos(dense), np.sin(dense)], 1)
    # never outside the hull, but for where two grid lines meet just past a polygon edge (as above)
    assert ((pts @ ed.T).max(0) <= (poly @ ed.T).max(0) + 2e-4 * a).all()
    step = np.diff(np.vstack([pts, pts[:1]]), axis=0)
    turn = step[:, 0] * np.roll(step, -1, 0)[:, 1] - step[:, 1] * np.roll(step, -1, 0)[:, 0]
    assert turn.min() >= -1e-12 * a * a                                 # convex, counter-clockwise
    # rounder than the hull: nearer the true area than the polygon is (two views of a turned
    # ellipse cannot see its turn: a rounded box of the right size is all they allow)
    gain = 0.5 if len(angles) > 2 or rotation == 0 else 0.9
    assert abs(polygon_area(pts) - math.pi * a * b) < gain * abs(polygon_area(poly) - math.pi * a * b) + 1e-3


def test_a_circle_from_eight_views_is_round():
    _, _, pts = section(ellipse(2, 2, centre=(1.0, 1.0)), [0, 45, 90, 135])
    r = np.hypot(pts[:, 0] - 1, pts[:, 1] - 1)
    assert np.abs(r - 2).max() < 1e-3                                    # the octagon's corners are 8 % out


def test_samples_correspond_from_section_to_section():
    """Sample j of a section sits at the same place on like sections: a section that grows,
    moves or turns a little keeps each sample's outward normal within a few degrees."""
    d = known_directions([0, 45, 90, 135])
    normals, lengths = [], []
    for k in range(5):
        truth = ellipse(3 + 0.05 * k, 1 + 0.02 * k, 0.2 + 0.01 * k, centre=(0.03 * k, 0))
        poly = strip_polygon(truth, d)
        pts = support_sections(padded_polygons([poly]), np.array([len(poly)]), d, 200)[0]
        edge = np.roll(pts, -1, 0) - pts
        normals.append(np.arctan2(-edge[:, 0], edge[:, 1]))
        lengths.append(np.linalg.norm(edge, axis=1))
    turn = np.abs(np.angle(np.exp(1j * np.diff(normals, axis=0))))
    edges = np.minimum(lengths[1:], lengths[:-1]) > 1e-9          # a corner's repeated points have none
    assert np.degrees(turn[edges]).max() < 3.0


def superellipse(a, b, power, m=4000):
    t = np.linspace(0, 2 * np.pi, m, endpoint=False)
    c, s = np.cos(t), np.sin(t)
    return np.stack([a * np.sign(c) * np.abs(c) ** (2 / power), b * np.sign(s) * np.abs(s) ** (2 / power)], 1)


@pytest.mark.parametrize("shape", [(3.0, 2.2, 6.0, 0.0),      # boxy: a spline of h^2 bends the wrong way at 45 deg
                                   (0.03, 1.0, 8.0, 0.0),     # a thin slab
                                   (0.05, 1.0, 2.0, 0.3)])    # a thin turned ellipse
def test_boxy_and_thin_sections_still_touch_every_outline(shape):
    a, b, power, rotation = shape
    c, s = math.cos(rotation), math.sin(rotation)
    truth = superellipse(a, b, power) @ np.array([[c, s], [-s, c]])
    poly, d, pts = section(truth, [0, 45, 90, 135])
    e = np.stack([np.cos(d), np.sin(d)], 1)
    touch = (pts @ e.T).max(0) - (poly @ e.T).max(0)
    assert touch.max() <= 1e-6 * b and touch.min() >= -2e-3 * b
    dense = np.linspace(0, 2 * np.pi, 720, endpoint=False)
    ed = np.stack([np.cos(dense), np.sin(dense)], 1)
    assert ((pts @ ed.T).max(0) <= (poly @ ed.T).max(0) + 1e-4 * b).all()
    step = np.diff(np.vstack([pts, pts[:1]]), axis=0)
    turn = step[:, 0] * np.roll(step, -1, 0)[:, 1] - step[:, 1] * np.roll(step, -1, 0)[:, 0]
    assert turn.min() >= -1e-12 * b * b


def test_an_edge_that_grazes_another_components_outline_is_not_held():
    """A chest's box corner cut by a 0.7-unit edge on the 45-degree line that a chin beside it
    draws with a 4.2-unit edge: the chest's edge is left free, the chin's is held; alone, or
    beside a component with no longer edge there, the short edge is held."""
    d = known_directions([0, 45, 90, 135])
    diagonal = int(np.argmin(np.abs(d - math.pi / 4)))
    square = np.array([[-10.0, -10.0], [10.0, -10.0], [10.0, 9.5], [9.5, 10.0], [-10.0, 10.0]])
    chin = np.array([[12.0, 4.5], [15.0, 4.5], [12.0, 7.5]])          # its long edge on x + y = 19.5
    free = grazing_edges([square, chin], [0, 0], d)
    assert free[0, diagonal] and not free[1].any() and free[0].sum() == 1
    assert not grazing_edges([square, chin], [0, 1], d).any()                   # other slices
    assert not grazing_edges([square, chin], [0, 0], d, ratio=0.1).any()        # not short enough
    twin = square + [0.0, -30.0]                                                 # off that line
    assert not grazing_edges([square, twin], [0, 0], d)[:, diagonal].any()
    # the freed edge lets the section round the corner instead of reaching into it
    V, counts = padded_polygons([square]), np.array([len(square)])
    held = support_sections(V, counts, d, 400)[0]
    rounded = support_sections(V, counts, d, 400, free[:1])[0]
    e = np.array([1.0, 1.0]) / math.sqrt(2)
    assert (held @ e).max() == pytest.approx(19.5 / math.sqrt(2), abs=1e-6)
    assert (rounded @ e).max() < 19.5 / math.sqrt(2) - 0.5


def test_depth_inside_is_the_least_distance_of_a_vertex_to_the_windows_edges():
    square = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])
    inside = np.array([[0.5, 0.5], [1.2, 0.7], [1.0, 1.6]])
    assert depth_inside(inside, square) == pytest.approx(0.4)          # (1.0, 1.6): 0.4 under the top
    assert depth_inside(inside + [1.3, 0.0], square) == pytest.approx(-0.5)   # (2.5, 0.7): 0.5 past the right
    repeated = np.insert(square, 1, square[1], axis=0)                  # a vertex twice: no edge there
    assert depth_inside(inside, repeated) == pytest.approx(0.4)


def test_an_edge_held_for_a_few_slices_between_free_ones_is_freed_and_nothing_else_changes():
    free = np.zeros((30, 2), bool)
    free[0:10, 0] = free[16:30, 0] = True        # held over 6 slices between free ones: freed
    free[0:2, 1] = free[28:30, 1] = True         # held over 12 slices, twice: drawn edges, kept
    free[14:16, 1] = True                        # free for 2 slices between them: kept
    order = list(range(29, -1, -1))              # a part's rows, bottom to top (here reversed)
    out = steady_free_edges(free, [order], 8)
    assert out[:, 0].all()
    assert np.array_equal(out[:, 1], free[:, 1])
    assert np.array_equal(steady_free_edges(free, [order], 6)[:, 0], free[:, 0])   # 6 is not under 6
