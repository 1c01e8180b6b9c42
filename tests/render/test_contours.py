"""The contour generator (toonstudio.core.contours) against analytic and independent references."""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from toonstudio.core.contours import TOL, ContourGrid, contour_curves, contour_points, outward_sign

from render_shapes import cubic_blob, nurbs_sphere

directions = st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)).filter(
    lambda v: np.linalg.norm(v) > 0.1)


def unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def independent_residual(surface, u, v, d):
    """|n . d| from the kernel's own unit normals (A3.6 derivatives), not the contour code's."""
    der = surface.derivatives(u, v, 1)
    n = np.cross(der["Su"], der["Sv"])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return np.abs(n @ d)


@settings(max_examples=40, deadline=None)
@given(directions)
def test_sphere_contour_points_are_on_the_great_circle(d):
    """Sphere: the rim for direction d is the great circle x . d = 0; |n . d| <= 1e-9."""
    d = unit(d)
    s = nurbs_sphere(2.0, (0.5, -0.25, 1.0))
    cp = contour_points(s, d, np.linspace(0.002, 0.998, 41))
    assert len(cp) > 0 or abs(d[2]) > 0.99             # seen from a pole, the rim is a section
    assert cp.residual.max(initial=0) <= 1e-9
    assert independent_residual(s, cp.u, cp.v, d).max(initial=0) <= 1e-9
    x = cp.xyz - (0.5, -0.25, 1.0)
    assert np.abs(np.linalg.norm(x, axis=1) - 2.0).max(initial=0) <= 1e-12
    assert np.abs(x @ d).max(initial=0) <= 2e-9
    assert np.all(np.diff(cp.section) >= 0)              # sorted by section


@settings(max_examples=25, deadline=None)
@given(directions, st.tuples(st.floats(0.3, 2), st.floats(0.3, 2), st.floats(0.3, 2)))
def test_ellipsoid_rim_is_the_conjugate_plane(d, axes):
    """Ellipsoid x^2/a^2 + ...: its rim for d lies in the plane sum x_i d_i / a_i^2 = 0."""
    d = unit(d)
    a = np.asarray(axes)
    s = nurbs_sphere(1.0, (0, 0, 0), a)
    cp = contour_points(s, d, np.linspace(0.002, 0.998, 41))
    assert (len(cp) > 0 or abs(d[2]) > 0.5) and cp.residual.max(initial=0) <= 1e-9
    plane = d / a ** 2
    assert np.abs(cp.xyz @ (plane / np.linalg.norm(plane))).max(initial=0) <= 1e-8


@pytest.mark.parametrize("seed", range(4))
def test_blob_roots_match_a_dense_independent_scan(seed):
    """Non-rational bicubic part: every sign change of n . d along each section (dense scan with
    the kernel's normals) is found once, and every root is converged."""
    s = cubic_blob(seed)
    rng = np.random.default_rng(seed)
    for _ in range(3):
        d = unit(rng.normal(size=3))
        vs = np.linspace(0.05, 0.95, 13)
        cp = contour_points(s, d, vs, per_span=6)
        assert cp.residual.max() <= 1e-9
        assert independent_residual(s, cp.u, cp.v, d).max() <= 1e-9
        us = np.linspace(0, 1, 4001)[:-1]
        g = s.normals_grid(us, vs) @ d
        flips = (np.sign(g) != np.sign(np.roll(g, -1, axis=0))).sum(0)
        found = np.bincount(cp.section, minlength=vs.size)
        assert np.array_equal(found, flips), (found, flips)


def test_curves_close_through_the_poles_and_stay_on_the_rim():
    s = nurbs_sphere(1.0)
    for d, n_expected in (((0, 1, 0), 1), (unit((1, 2, 0.7)), 1), ((0, 0, 1), 1)):
        curves = contour_curves(s, d)
        assert len(curves) == n_expected
        c = curves[0]
        assert c.closed
        assert np.abs(np.linalg.norm(c.xyz, axis=1) - 1).max() <= 1e-12
        assert np.abs(c.xyz @ unit(d)).max() <= 1e-9
        # consecutive points are close: the chain follows the circle
        gaps = np.linalg.norm(np.diff(np.vstack([c.xyz, c.xyz[:1]]), axis=0), axis=1)
        assert gaps.max() < 0.5
    # seen from the side, the rim passes through both poles
    c = contour_curves(s, (0, 1, 0))[0]
    assert np.isclose(c.xyz[:, 2].max(), 1) and np.isclose(c.xyz[:, 2].min(), -1)


def test_remembered_curves_are_a_fresh_grids():
    """A grid remembers its last CURVES_KEPT directions' curves (a renderer asks again for the
    parts that did not move): asked again, after other directions too, they equal a fresh grid's
    exactly, and cannot be written to."""
    from toonstudio.core.contours import CURVES_KEPT

    s = cubic_blob(2)
    vs = np.linspace(0.002, 0.998, 120)
    grid = ContourGrid(s, vs, per_span=6)
    d = unit((0.3, 1.0, -0.2))
    first = grid.curves(d, 0.02, refine=False)
    for k in range(CURVES_KEPT - 1):                      # others, not so many that d is dropped
        grid.curves(unit((1.0, 0.1 * k, 0.0)), 0.02, refine=False)
    again = grid.curves(d, 0.02, refine=False)
    fresh = ContourGrid(s, vs, per_span=6).curves(d, 0.02, refine=False)
    assert again is not first and all(a is b for a, b in zip(again, first))
    assert len(again) == len(fresh) > 0
    for a, b in zip(again, fresh):
        assert a.closed == b.closed
        for x, y in ((a.u, b.u), (a.v, b.v), (a.xyz, b.xyz), (a.normal, b.normal), (a.residual, b.residual)):
            assert np.array_equal(x, y)
    with pytest.raises(ValueError):
        again[0].xyz[0, 0] = 0.0
    # other settings are other results, not the remembered ones
    refined = grid.curves(d, 0.02, refine=True)
    assert max(c.residual.max() for c in refined) <= 1e-9
    assert refined[0] is not first[0]


def test_a_moved_grid_is_a_fresh_grid_where_the_net_did_not_move():
    """ContourGrid.moved re-evaluates only the sections whose v basis spans a control column that
    moved; their samples and the extreme roots of every section are a fresh grid's bit for bit
    (the contour solver keeps the roots of the sections marked unmoved)."""
    from toonstudio.nurbs import NurbsSurface

    s = cubic_blob(1, n_u=24, n_v=16)
    vs = np.linspace(0.002, 0.998, 40)
    grid = ContourGrid(s, vs, per_span=3)
    dirs = np.array([unit((1.0, 0.2, 0.1)), unit((-0.3, 1.0, 0.0))])
    grid.extreme_points(dirs, 1e-3)                       # the samples and section nets made
    pts = s.control_points.copy()
    pts[5:9, 6:8] += 0.05                                 # two control columns, partly
    moved = NurbsSurface(s.degree_u, s.degree_v, s.knots_u, s.knots_v, pts, None, s.periodic_u, s.periodic_v)
    after, fresh = grid.moved(moved), ContourGrid(moved, vs, per_span=3)
    assert 0 < after.moved_sections.sum() < vs.size / 2
    spans = after.moved_sections
    assert np.array_equal(after.S, fresh.S)
    assert not np.array_equal(after.S[:, spans], grid.S[:, spans])
    assert np.array_equal(after.S[:, ~spans], grid.S[:, ~spans])
    for subset in (None, np.flatnonzero(spans), np.flatnonzero(~spans)[::3]):
        for a, b in zip(after.extreme_points(dirs, 1e-3, subset), fresh.extreme_points(dirs, 1e-3, subset)):
            for x, y in ((a.u, b.u), (a.xyz, b.xyz), (a.normal, b.normal), (a.residual, b.residual),
                         (a.section, b.section)):
                assert np.array_equal(x, y)
    # the unmoved sections' roots are the old grid's too
    kept = np.flatnonzero(~spans)
    old, new = grid.extreme_points(dirs, 1e-3, kept), after.extreme_points(dirs, 1e-3, kept)
    for a, b in zip(old, new):
        assert np.array_equal(a.u, b.u) and np.array_equal(a.xyz, b.xyz)


def test_a_grid_asked_for_normals_first_has_the_points_of_one_asked_for_points_first():
    """N finds S on the way (the derivatives' products on the same bases): the same samples, bit
    for bit, whichever a caller asks for first; the normals are unit or zero, as Su x Sv."""
    s = cubic_blob(2, n_u=24, n_v=16)
    vs, us = np.linspace(0.002, 0.998, 33), np.linspace(0.0, 1.0, 50, endpoint=False)
    points_first, normals_first = ContourGrid(s, vs, us=us), ContourGrid(s, vs, us=us)
    S = points_first.S
    N = normals_first.N
    assert np.array_equal(normals_first.S, S) and np.array_equal(points_first.N, N)
    assert np.array_equal(S, s.evaluate_grid(us, vs))
    der = s.derivatives_grid(us, vs, 1)
    c = np.cross(der["Su"], der["Sv"])
    np.testing.assert_allclose(N, c / np.linalg.norm(c, axis=-1, keepdims=True), atol=1e-15)


@pytest.mark.parametrize("d", [(1.0, 0.2, 0.0), (-0.3, 1.0, 0.0), (0.7, -0.7, 0.0)])
def test_the_extreme_roots_of_a_rational_sphere_are_on_its_great_circle(d):
    """extreme_points works on each section's own (homogeneous) nets: on the exact rational
    sphere its roots, for the views' horizontal directions, are surface points on the rim
    x . d = 0."""
    d = unit(d)
    centre = np.array([0.5, -0.25, 1.0])
    s = nurbs_sphere(2.0, tuple(centre))
    cp = ContourGrid(s, np.linspace(0.002, 0.998, 41), per_span=3).extreme_points(d[None], 1e-3)[0]
    assert len(cp) >= 2 * 41 - 4                       # two a section, but where a pole's rows meet
    assert cp.residual.max() <= 1e-9
    assert np.allclose(cp.xyz, s.evaluate(cp.u, cp.v), rtol=0, atol=1e-12)
    assert independent_residual(s, cp.u, cp.v, d).max() <= 1e-9
    assert np.abs((cp.xyz - centre) @ d).max() <= 2e-9


def test_a_run_of_sections_finds_the_roots_it_finds_among_others():
    """A contiguous run of sections is searched on a view of the grid, any other set on a gathered
    copy: the run's roots are the same, bit for bit, either way."""
    s = cubic_blob(1)
    grid = ContourGrid(s, np.linspace(0.002, 0.998, 60), per_span=3)
    dirs = np.array([unit((1.0, 0.2, 0.1)), unit((-0.3, 1.0, 0.0))])
    run = np.arange(20, 35)
    for a, b in zip(grid.extreme_points(dirs, 1e-3, run), grid.extreme_points(dirs, 1e-3, np.r_[run, 50])):
        mine = np.isin(b.section, run)
        assert a.u.size == mine.sum() > 0
        for x, y in ((a.u, b.u), (a.xyz, b.xyz), (a.normal, b.normal), (a.residual, b.residual),
                     (a.section, b.section)):
            assert np.array_equal(x, y[mine])


def test_unrefined_curves_are_close_to_the_rim():
    s = cubic_blob(1)
    d = unit((0.3, 1.0, -0.2))
    grid = ContourGrid(s, np.linspace(0.002, 0.998, 200), per_span=8)
    refined = grid.curves(d, refine=True)
    rough = grid.curves(d, refine=False)
    assert sum(len(c) for c in refined) == sum(len(c) for c in rough)
    assert max(c.residual.max() for c in refined) <= 1e-9
    for a, b in zip(refined, rough):
        assert np.linalg.norm(a.xyz - b.xyz, axis=1).max() < 0.02


def test_flat_tol_ignores_noisy_edge_on_facets():
    """A section with a straight side parallel to d (as a visual hull gives at an input angle)
    has many noisy sign changes; flat_tol keeps one root per genuine crossing."""
    n_u, n_v = 40, 8
    t = np.linspace(0, 1, n_u, endpoint=False)
    # a square-ish section: straight sides x = +-1 and y = +-1
    side = np.clip(np.stack([np.cos(2 * np.pi * t), np.sin(2 * np.pi * t)], 1) * 1.6, -1, 1)
    rng = np.random.default_rng(3)
    z = np.linspace(-1, 1, n_v)
    p = np.zeros((n_u, n_v, 3))
    p[..., :2] = side[:, None, :] * np.sqrt(np.clip(1 - z ** 2, 0.05, 1))[None, :, None]
    p[..., :2] += rng.normal(scale=1e-4, size=(n_u, n_v, 2))
    p[..., 2] = z
    p[:, 0], p[:, -1] = p[:, 0].mean(0), p[:, -1].mean(0)
    from toonstudio.nurbs import NurbsSurface
    from toonstudio.nurbs import knots as kn
    s = NurbsSurface(3, 3, kn.periodic_uniform(n_u, 3), kn.clamped_uniform(n_v, 3), p, periodic_u=True)
    vs = np.linspace(0.3, 0.7, 5)
    noisy = contour_points(s, (0, 1, 0), vs, per_span=8)
    clean = contour_points(s, (0, 1, 0), vs, per_span=8, flat_tol=0.02)
    assert np.bincount(noisy.section).max() > 4
    assert np.array_equal(np.bincount(clean.section, minlength=5), [2] * 5)
    assert clean.residual.max() <= 1e-9
    # the two roots are on the two edge-on sides: x = -1 and x = +1, times the section scale
    assert np.all(np.abs(np.abs(clean.xyz[:, 0]) - np.abs(p[:, 2:6, 0]).max()) < 0.05)


def test_outward_sign():
    s = nurbs_sphere(1.0)
    assert outward_sign(s) == 1.0 and ContourGrid(s).outward == 1.0
    from toonstudio.nurbs import NurbsSurface
    flipped = NurbsSurface(s.degree_u, s.degree_v, s.knots_u, s.knots_v, s.control_points[::-1], s.weights[::-1],
                           periodic_u=True)
    assert outward_sign(flipped) == -1.0


def test_bad_view_direction():
    with pytest.raises(ValueError, match="view_dir"):
        contour_points(nurbs_sphere(), (0, 0, 0))


def test_outward_sign_does_not_depend_on_the_sampling():
    """ContourGrid.outward comes from an evenly weighted volume integral, whatever the samples."""
    s = nurbs_sphere(1.0, (5.0, 0.0, 0.0))
    us = np.r_[np.linspace(0, 0.02, 200, endpoint=False), np.linspace(0.02, 1, 10, endpoint=False)]
    vs = np.r_[np.linspace(0.01, 0.1, 100), np.linspace(0.11, 0.99, 5)]
    assert ContourGrid(s, vs, us=us).outward == 1.0


@pytest.mark.parametrize("shape", ["sphere", "blob1", "blob2"])
@pytest.mark.parametrize("d", [(1, 0.3, 0.2), (0.2, 1, -0.4), (0.6, -0.7, 0.1)])
def test_newton_meets_its_stated_tolerance_in_a_few_iterations(shape, d):
    """The safeguarded Newton's contract (TOL = 1e-13, not just ACCEPT = 1e-9), and its speed:
    quadratic convergence from a regula falsi start takes a handful of steps per batch of roots
    (here 3 to 5, plus the two bracket ends); falling back to bisection would take its 30."""
    s = nurbs_sphere(2.0, (0.5, -0.25, 1.0)) if shape == "sphere" else cubic_blob(int(shape[-1]))
    d = unit(d)
    grid = ContourGrid(s, np.linspace(0.002, 0.998, 41), 4)
    ev, calls = grid.evaluator, []
    for name in ("along_u", "along_v"):
        real = getattr(ev, name)
        setattr(ev, name, lambda line, t, real=real: (calls.append(len(t)), real(line, t))[1])
    cp = grid.points(d)
    assert len(cp) > 40
    assert cp.residual.max() <= TOL
    assert independent_residual(s, cp.u, cp.v, d).max() <= 1e-12
    assert len(calls) <= 10 and sum(calls) <= 8 * len(cp), calls     # evaluations: batches, points
    calls.clear()
    curves = grid.curves(d)
    assert max(c.residual.max() for c in curves) <= TOL
    assert sum(calls) <= 12 * sum(len(c.u) for c in curves), calls
