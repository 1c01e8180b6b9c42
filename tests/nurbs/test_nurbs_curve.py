import json

import numpy as np
import pytest
from geomdl import NURBS
from hypothesis import given, settings, strategies as st

from nurbs_helpers import random_rational_curve
from toonstudio.nurbs import NurbsCurve, knots as kn

SETTINGS = settings(max_examples=25, deadline=None)
SQ = np.sqrt(0.5)


def nine_point_circle(r):
    P = np.array([[1, 0], [1, 1], [0, 1], [-1, 1], [-1, 0], [-1, -1], [0, -1], [1, -1], [1, 0]]) * r
    w = [1, SQ, 1, SQ, 1, SQ, 1, SQ, 1]
    U = [0, 0, 0, .25, .25, .5, .5, .75, .75, 1, 1, 1]
    return NurbsCurve(2, U, P, w)


def seven_point_circle(r):
    a = np.deg2rad([0, 60, 120, 180, 240, 300, 360])
    P = np.c_[np.cos(a), np.sin(a)] * r
    P[1::2] *= 2  # the triangle corners sit at distance 2r
    U = [0, 0, 0, 1 / 3, 1 / 3, 2 / 3, 2 / 3, 1, 1, 1]
    return NurbsCurve(2, U, P, [1, .5, 1, .5, 1, .5, 1])


@pytest.mark.parametrize("make", [nine_point_circle, seven_point_circle])
def test_rational_circle_is_exact(make):
    c = make(2.5)
    u = np.linspace(0, 1, 2001)
    np.testing.assert_allclose(np.linalg.norm(c.evaluate(u), axis=1), 2.5, rtol=0, atol=1e-12)
    np.testing.assert_allclose(c.evaluate(0.5)[0], [-2.5, 0], atol=1e-12)      # half way round


def _fd(curve, u, h):
    d1 = (curve.evaluate(u + h) - curve.evaluate(u - h)) / (2 * h)
    d2 = (curve.evaluate(u + h) - 2 * curve.evaluate(u) + curve.evaluate(u - h)) / h**2
    return d1, d2


@pytest.mark.parametrize("periodic", [False, True])
def test_derivatives_match_finite_differences(periodic):
    rng = np.random.default_rng(1)
    c = random_rational_curve(rng, 9, 3, periodic=periodic)
    U = np.unique(c.knots)
    u = rng.uniform(0.02, 0.98, 200)
    u = u[np.min(np.abs(u[:, None] - U[None]), axis=1) > 2e-3]    # C2 is only broken near double knots
    d = c.derivatives(u, 2)
    np.testing.assert_allclose(d[0], c.evaluate(u), atol=1e-14)
    d1, _ = _fd(c, u, 1e-6)
    _, d2 = _fd(c, u, 1e-4)
    scale = np.abs(d[1]).max()
    np.testing.assert_allclose(d[1], d1, atol=1e-6 * scale)
    np.testing.assert_allclose(d[2], d2, atol=1e-4 * np.abs(d[2]).max())


def test_circle_derivative_is_tangent():
    c = nine_point_circle(1.0)
    u = np.linspace(0.01, 0.99, 77)
    d = c.derivatives(u, 1)
    np.testing.assert_allclose((d[0] * d[1]).sum(1), 0.0, atol=1e-12)


def _geomdl_curve(c):
    g = NURBS.Curve()
    g.degree = c.degree
    g.ctrlptsw = c.homogeneous_control_points.tolist()
    g.knotvector = c.knots.tolist()
    return g


@pytest.mark.parametrize("seed", range(4))
def test_matches_geomdl(seed):
    rng = np.random.default_rng(seed)
    degree = int(rng.integers(1, 5))
    c = random_rational_curve(rng, int(rng.integers(degree + 1, 12)), degree)
    g = _geomdl_curve(c)
    u = rng.random(20)
    ref = np.array([g.derivatives(x, 2) for x in u]).transpose(1, 0, 2)
    np.testing.assert_allclose(c.derivatives(u, 2), ref, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(c.evaluate(u), np.array(g.evaluate_list(u.tolist())), atol=1e-9)


@st.composite
def curve_and_knots(draw, periodic):
    seed = draw(st.integers(0, 2**31))
    degree = draw(st.integers(1, 4))
    n = draw(st.integers(degree + 1, degree + 7))
    rng = np.random.default_rng(seed)
    c = random_rational_curve(rng, n, degree, dim=draw(st.sampled_from([2, 3])), periodic=periodic)
    u0, u1 = c.domain
    existing = np.unique(c.knots[degree:-degree])
    fresh = st.integers(0, 1000).map(lambda i: u0 + (u1 - u0) * i / 1000)   # no denormal-width spans
    new = draw(st.lists(st.one_of(fresh, st.sampled_from(list(existing))), min_size=1, max_size=6))
    return c, np.array(new)


def _multiplicity(curve, u):
    """Multiplicity of knot u (for periodic curves: within one period, seam u0 == u1)."""
    p, k = curve.degree, curve.knots
    u0, u1 = curve.domain
    if not curve.periodic:
        return np.count_nonzero(k == u)
    period = k[p + 1:curve.n_ctrl + p + 1]
    u = u0 + (u - u0) % (u1 - u0)
    return np.count_nonzero((period == u0) | (period == u1)) if u == u0 else np.count_nonzero(period == u)


def _insertable(curve, u, times):
    u0, u1 = curve.domain
    if not curve.periodic and (u <= u0 or u >= u1):
        return False
    return _multiplicity(curve, u) + times <= curve.degree


@pytest.mark.parametrize("periodic", [False, True])
@SETTINGS
@given(data=st.data())
def test_knot_insertion_keeps_curve(periodic, data):
    c, new = data.draw(curve_and_knots(periodic))
    times = data.draw(st.integers(1, c.degree))
    u = float(new[0])
    if not _insertable(c, u, times):
        with pytest.raises(ValueError):
            c.insert_knot(u, times)
        return
    c2 = c.insert_knot(u, times)
    assert c2.n_ctrl == c.n_ctrl + times
    t = np.linspace(*c.domain, 301)
    np.testing.assert_allclose(c2.evaluate(t), c.evaluate(t), rtol=0, atol=1e-12 * (1 + np.abs(c.control_points).max()))


@pytest.mark.parametrize("periodic", [False, True])
@SETTINGS
@given(data=st.data())
def test_knot_refinement_keeps_curve(periodic, data):
    c, new = data.draw(curve_and_knots(periodic))
    u0, u1 = c.domain
    if not periodic:
        new = new[(new > u0) & (new < u1)]
    keep = []                                   # insert each value only while its multiplicity stays <= degree
    for v in new:
        v = u0 + (v - u0) % (u1 - u0) if periodic else v        # u1 is the seam knot u0
        if _multiplicity(c, v) + keep.count(v) < c.degree:
            keep.append(float(v))
    c2 = c.refine_knots(keep)
    assert c2.n_ctrl == c.n_ctrl + len(keep)
    t = np.linspace(u0, u1, 301)
    np.testing.assert_allclose(c2.evaluate(t), c.evaluate(t), rtol=0, atol=1e-12 * (1 + np.abs(c.control_points).max()))
    assert c2.domain == c.domain


def test_refine_equals_repeated_insertion():
    c = random_rational_curve(np.random.default_rng(7), 8, 3)
    a = c.refine_knots([0.7, 0.2, 0.45])
    b = c.insert_knot(0.2).insert_knot(0.45).insert_knot(0.7)
    np.testing.assert_allclose(a.knots, b.knots)
    np.testing.assert_allclose(a.control_points, b.control_points, atol=1e-13)


def test_periodic_curve_wraps_and_is_smooth_across_seam():
    c = random_rational_curve(np.random.default_rng(2), 7, 3, periodic=True)
    u0, u1 = c.domain
    np.testing.assert_allclose(c.evaluate([u0 - 0.1, u0 + 0.3]), c.evaluate([u1 - 0.1, u1 + 0.3]), atol=1e-13)
    left = c.derivatives(u1 - 1e-9, 2)
    right = c.derivatives(u0 + 1e-9, 2)
    np.testing.assert_allclose(left[:2], right[:2], atol=1e-6)
    np.testing.assert_allclose(left[2], right[2], atol=1e-5 * np.abs(left[2]).max())


@pytest.mark.parametrize("periodic", [False, True])
def test_reverse(periodic):
    c = random_rational_curve(np.random.default_rng(3), 8, 3, periodic=periodic)
    u0, u1 = c.domain
    t = np.linspace(u0, u1, 101)
    np.testing.assert_allclose(c.reverse().evaluate(t), c.evaluate(u0 + u1 - t), atol=1e-13)
    assert c.reverse().domain == c.domain


@pytest.mark.parametrize("periodic", [False, True])
def test_closest_point_beats_dense_sampling(periodic):
    rng = np.random.default_rng(4)
    c = random_rational_curve(rng, 10, 3, periodic=periodic)
    pts = rng.normal(size=(60, 3)) * 2
    u, p, d = c.closest_point(pts)
    np.testing.assert_allclose(c.evaluate(u), p, atol=1e-14)
    np.testing.assert_allclose(np.linalg.norm(p - pts, axis=1), d, atol=1e-14)
    dense = c.evaluate(np.linspace(*c.domain, 100_001))
    brute = np.sqrt(((pts[:, None] - dense[None]) ** 2).sum(-1)).min(1)
    assert np.all(d <= brute + 1e-12)
    assert np.all(d >= brute - 1e-5)          # dense sampling is itself slightly off
    # interior minima are stationary: C'(u) . (C(u) - P) = 0
    inner = (u > c.domain[0] + 1e-6) & (u < c.domain[1] - 1e-6) if not periodic else np.ones(u.size, bool)
    d1 = c.derivatives(u, 1)[1]
    assert np.abs((d1 * (p - pts)).sum(1))[inner].max() < 1e-8


def test_closest_point_on_circle():
    c = nine_point_circle(2.0)
    ang = np.linspace(0.05, 6.2, 25)
    pts = np.c_[np.cos(ang), np.sin(ang)] * 3.0
    _, p, d = c.closest_point(pts)
    np.testing.assert_allclose(d, 1.0, atol=1e-12)
    np.testing.assert_allclose(p, pts * 2 / 3, atol=1e-12)


def test_curve_basis_matrix_reproduces_points():
    c = random_rational_curve(np.random.default_rng(5), 9, 3, periodic=True)
    u = np.linspace(-0.3, 1.4, 50)
    for deriv in (0, 1):
        h = c.basis_matrix(u, deriv) @ c.homogeneous_control_points
        if deriv == 0:
            np.testing.assert_allclose(h[:, :-1] / h[:, -1:], c.evaluate(u), atol=1e-13)
    flat = NurbsCurve.closed_uniform(c.control_points)
    np.testing.assert_allclose(flat.basis_matrix(u) @ flat.control_points, flat.evaluate(u), atol=1e-13)


@pytest.mark.parametrize("periodic", [False, True])
def test_dict_round_trip_is_exact(periodic):
    c = random_rational_curve(np.random.default_rng(6), 9, 3, periodic=periodic)
    data = json.loads(json.dumps(c.to_dict()))
    assert data["schema"] == "toonstudio-nurbs-curve" and data["version"] == 1
    c2 = NurbsCurve.from_dict(data)
    assert c2.to_dict() == c.to_dict()
    np.testing.assert_array_equal(c2.evaluate([0.1, 0.7]), c.evaluate([0.1, 0.7]))
    with pytest.raises(ValueError):
        NurbsCurve.from_dict({**data, "schema": "other"})


def test_invalid_inputs_raise():
    with pytest.raises(ValueError):
        NurbsCurve(3, kn.clamped_uniform(5, 3), np.zeros((5, 4)))
    with pytest.raises(ValueError):
        NurbsCurve(3, kn.clamped_uniform(5, 3), np.zeros((5, 2)), weights=[1, 1, 0, 1, 1])
    with pytest.raises(ValueError):
        NurbsCurve(3, kn.clamped_uniform(5, 3), np.zeros((6, 2)))
    c = NurbsCurve(2, kn.clamped_uniform(5, 2), np.random.default_rng(0).random((5, 2)))
    with pytest.raises(ValueError):
        c.insert_knot(0.0)
    with pytest.raises(ValueError):
        c.insert_knot(0.5, 3)


def test_control_point_setter_keeps_knots():
    c = random_rational_curve(np.random.default_rng(8), 6, 3)
    c.control_points = c.control_points + 1.0
    np.testing.assert_allclose(c.evaluate([0.3]), random_rational_curve(np.random.default_rng(8), 6, 3).evaluate([0.3]) + 1.0,
                               atol=1e-13)
    with pytest.raises(ValueError):
        c.control_points = np.zeros((5, 3))
