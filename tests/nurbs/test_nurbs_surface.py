import json

import numpy as np
import pytest
from geomdl import NURBS
from hypothesis import given, settings, strategies as st

from nurbs_helpers import random_rational_surface
from toonstudio.nurbs import NurbsSurface, knots as kn

SETTINGS = settings(max_examples=20, deadline=None)
SQ = np.sqrt(0.5)


def rational_sphere(radius=1.0):
    """Exact sphere: 9-point circle in u (CCW about +z) x half circle in v (south -> north)."""
    cx = np.array([1, 1, 0, -1, -1, -1, 0, 1, 1.0])
    cy = np.array([0, 1, 1, 1, 0, -1, -1, -1, 0.0])
    cw = np.array([1, SQ, 1, SQ, 1, SQ, 1, SQ, 1])
    pr = np.array([0, 1, 1, 1, 0.0])
    pz = np.array([-1, -1, 0, 1, 1.0])
    pw = np.array([1, SQ, 1, SQ, 1])
    P = radius * np.stack([cx[:, None] * pr, cy[:, None] * pr, np.broadcast_to(pz, (9, 5))], axis=-1)
    return NurbsSurface(2, 2, [0, 0, 0, .25, .25, .5, .5, .75, .75, 1, 1, 1], [0, 0, 0, .5, .5, 1, 1, 1],
                        P, cw[:, None] * pw[None])


def test_rational_sphere_is_exact_and_normals_are_radial_even_at_poles():
    s = rational_sphere(1.5)
    us = np.linspace(0, 1, 37)
    vs = np.linspace(0, 1, 29)               # includes both poles, where Su = 0
    P = s.evaluate_grid(us, vs)
    np.testing.assert_allclose(np.linalg.norm(P, axis=-1), 1.5, atol=1e-12)
    N = s.normals_grid(us, vs)
    assert np.all(np.isfinite(N))
    np.testing.assert_allclose(N, P / 1.5, atol=1e-9)
    np.testing.assert_allclose(s.derivatives_grid(us, vs[:1], 1)["Su"], 0.0, atol=1e-12)  # really degenerate


def _surface_fd(s, u, v, h):
    e = lambda du, dv: s.evaluate(u + du, v + dv)
    return {
        "Su": (e(h, 0) - e(-h, 0)) / (2 * h),
        "Sv": (e(0, h) - e(0, -h)) / (2 * h),
        "Suu": (e(h, 0) - 2 * e(0, 0) + e(-h, 0)) / h**2,
        "Svv": (e(0, h) - 2 * e(0, 0) + e(0, -h)) / h**2,
        "Suv": (e(h, h) - e(h, -h) - e(-h, h) + e(-h, -h)) / (4 * h * h),
    }


@pytest.mark.parametrize("periodic", [(False, False), (True, False), (True, True)])
def test_surface_derivatives_match_finite_differences(periodic):
    rng = np.random.default_rng(0)
    s = random_rational_surface(rng, (7, 6), (3, 3), periodic)
    breaks = [np.unique(k) for k in (s.knots_u, s.knots_v)]
    u, v = rng.uniform(0.05, 0.95, (2, 300))
    ok = (np.min(np.abs(u[:, None] - breaks[0]), 1) > 2e-3) & (np.min(np.abs(v[:, None] - breaks[1]), 1) > 2e-3)
    u, v = u[ok], v[ok]
    d = s.derivatives(u, v, 2)
    fd1, fd2 = _surface_fd(s, u, v, 1e-6), _surface_fd(s, u, v, 1e-4)
    for key in ("Su", "Sv"):
        np.testing.assert_allclose(d[key], fd1[key], atol=1e-6 * np.abs(d[key]).max())
    for key in ("Suu", "Svv", "Suv"):
        np.testing.assert_allclose(d[key], fd2[key], atol=2e-4 * np.abs(d[key]).max())


@pytest.mark.parametrize("rational", [False, True])
def test_grid_matches_pointwise(rational):
    rng = np.random.default_rng(1)
    s = random_rational_surface(rng, (8, 6), (3, 2), (True, False))
    if not rational:
        s.weights = np.ones(s.shape)
    us, vs = np.linspace(-0.2, 1.2, 11), np.linspace(0, 1, 7)
    grid = s.derivatives_grid(us, vs, 2)
    uu, vv = np.meshgrid(us, vs, indexing="ij")
    point = s.derivatives(uu.ravel(), vv.ravel(), 2)
    assert set(grid) == {"S", "Su", "Sv", "Suu", "Suv", "Svv"}
    for key in grid:
        np.testing.assert_allclose(grid[key].reshape(-1, 3), point[key], atol=1e-10 * (1 + np.abs(point[key]).max()))
    np.testing.assert_allclose(s.evaluate_grid(us, vs), grid["S"], atol=1e-13)


def _geomdl_surface(s):
    g = NURBS.Surface()
    g.degree_u, g.degree_v = s.degree_u, s.degree_v
    g.ctrlpts_size_u, g.ctrlpts_size_v = s.shape
    cw = np.concatenate([s.control_points * s.weights[..., None], s.weights[..., None]], -1)
    g.ctrlptsw = cw.reshape(-1, 4).tolist()
    g.knotvector_u, g.knotvector_v = s.knots_u.tolist(), s.knots_v.tolist()
    return g


@pytest.mark.parametrize("seed", range(3))
def test_surface_matches_geomdl(seed):
    rng = np.random.default_rng(seed)
    degrees = tuple(int(d) for d in rng.integers(1, 4, 2))
    shape = tuple(int(d + rng.integers(1, 5)) for d in degrees)
    s = random_rational_surface(rng, shape, degrees)
    g = _geomdl_surface(s)
    u, v = rng.random((2, 12))
    d = s.derivatives(u, v, 2)
    names = {(0, 0): "S", (1, 0): "Su", (0, 1): "Sv", (2, 0): "Suu", (1, 1): "Suv", (0, 2): "Svv"}
    for i in range(u.size):
        skl = np.array(g.derivatives(u[i], v[i], 2))
        for (k, l), name in names.items():
            np.testing.assert_allclose(d[name][i], skl[k, l], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(s.evaluate_grid(u[:4], v[:3]).reshape(-1, 3),
                               np.array(g.evaluate_list([(a, b) for a in u[:4] for b in v[:3]])), atol=1e-9)


@st.composite
def surface_and_knot(draw):
    seed = draw(st.integers(0, 2**31))
    per = draw(st.sampled_from([(False, False), (True, False), (False, True)]))
    direction = draw(st.integers(0, 1))
    rng = np.random.default_rng(seed)
    degrees = (draw(st.integers(1, 3)), draw(st.integers(1, 3)))
    shape = (degrees[0] + draw(st.integers(1, 4)), degrees[1] + draw(st.integers(1, 4)))
    s = random_rational_surface(rng, shape, degrees, per)
    knots = st.lists(st.integers(1, 999).map(lambda i: i / 1000), min_size=1, max_size=4, unique=True)
    return s, direction, np.array(draw(knots))


@SETTINGS
@given(surface_and_knot())
def test_surface_knot_insertion_and_refinement_keep_surface(case):
    s, direction, new = case
    knots = (s.knots_u, s.knots_v)[direction]
    new = new[~np.isin(new, knots)]                 # fresh values: multiplicity 1 is always valid
    if new.size == 0:
        return
    us, vs = np.linspace(0, 1, 23), np.linspace(0, 1, 19)
    ref = s.evaluate_grid(us, vs)
    insert = (s.insert_knot_u, s.insert_knot_v)[direction]
    refine = (s.refine_knots_u, s.refine_knots_v)[direction]
    degree = (s.degree_u, s.degree_v)[direction]
    a = insert(float(new[0]), degree)
    b = refine(new)
    for t in (a, b):
        np.testing.assert_allclose(t.evaluate_grid(us, vs), ref, rtol=0, atol=1e-12 * (1 + np.abs(ref).max()))
    assert b.shape[direction] == s.shape[direction] + new.size
    assert a.shape[direction] == s.shape[direction] + degree


def test_periodic_grid_wraps():
    s = random_rational_surface(np.random.default_rng(2), (7, 6), (3, 3), (True, False))
    vs = np.linspace(0, 1, 9)
    np.testing.assert_allclose(s.evaluate_grid([0.0, 1.0, 1.25, -0.5], vs), s.evaluate_grid([1.0, 0.0, 0.25, 0.5], vs),
                               atol=1e-13)


def test_basis_cache_and_control_point_update():
    s = random_rational_surface(np.random.default_rng(3), (7, 6), (3, 3), (True, False))
    us, vs = np.linspace(0, 1, 40, endpoint=False), np.linspace(0, 1, 30)
    first = s.evaluate_grid(us, vs)
    bu = s.basis(0, us)
    assert s.basis(0, us.copy()) is bu                          # keyed on the bytes, not the object
    assert s.basis(0, us + 1e-9) is not bu
    s.control_points = s.control_points * 2.0
    assert s.basis(0, us) is bu                                 # knots unchanged: cache survives
    np.testing.assert_allclose(s.evaluate_grid(us, vs), 2.0 * first, atol=1e-12)


def _edge_counts(tris):
    edges = np.sort(np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]]), axis=1)
    return np.unique(edges, axis=0, return_counts=True)


def test_tessellation_of_closed_sphere_is_watertight_and_outward():
    s = rational_sphere(2.0)
    V, N, T, UV = s.tessellate(24, 13)
    assert V.shape == (24 * 11 + 2, 3) and UV.shape == (V.shape[0], 2) and T.dtype == np.int64
    _, counts = _edge_counts(T)
    assert np.all(counts == 2)                                   # watertight, no seam gap
    n_edges = counts.size
    assert V.shape[0] - n_edges + T.shape[0] == 2               # Euler characteristic of a sphere
    assert np.unique(np.round(V, 9), axis=0).shape[0] == V.shape[0]   # no duplicated seam vertices
    np.testing.assert_allclose(np.linalg.norm(V, axis=1), 2.0, atol=1e-12)
    np.testing.assert_allclose(N, V / 2.0, atol=1e-9)
    face_n = np.cross(V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]])
    assert np.all((face_n * V[T].mean(1)).sum(1) > 0)             # counter-clockwise seen from outside
    np.testing.assert_allclose(s.evaluate(UV[:, 0], UV[:, 1]), V, atol=1e-12)


def test_tessellation_of_open_cylinder_is_one_seamless_tube():
    a = 2 * np.pi * np.arange(8) / 8
    P = np.stack([np.c_[np.cos(a), np.sin(a), np.full(8, z)] for z in (0.0, 1.0, 2.0)], axis=1)
    s = NurbsSurface(3, 1, kn.periodic_uniform(8, 3), kn.clamped_uniform(3, 1), P, periodic_u=True)
    V, N, T, UV = s.tessellate(16, 5)
    assert V.shape[0] == 16 * 5 and np.all(UV[:, 0] < 1.0)               # no duplicated seam column
    _, counts = _edge_counts(T)
    assert counts.max() == 2 and np.count_nonzero(counts == 1) == 2 * 16  # only the two rims are boundary
    assert np.all((N * (V * [1, 1, 0])).sum(1) > 0)                     # outward


def test_dict_round_trip_is_exact():
    s = random_rational_surface(np.random.default_rng(4), (6, 5), (3, 2), (True, False))
    data = json.loads(json.dumps(s.to_dict()))
    assert data["schema"] == "toonstudio-nurbs-surface" and data["version"] == 1
    s2 = NurbsSurface.from_dict(data)
    assert s2.to_dict() == s.to_dict()
    np.testing.assert_array_equal(s2.evaluate_grid([0.1, 0.5], [0.3]), s.evaluate_grid([0.1, 0.5], [0.3]))
    with pytest.raises(ValueError):
        NurbsSurface.from_dict({**data, "version": 2})


def test_pickle_round_trip_is_exact_and_leaves_the_derived_copies_out():
    import pickle

    s = random_rational_surface(np.random.default_rng(5), (60, 50), (3, 2), (True, False))
    data = pickle.dumps(s)
    net = s.control_points.nbytes + s.weights.nbytes
    assert len(data) < 1.1 * net < 0.5 * len(pickle.dumps(vars(s)))    # not the homogeneous copies
    s2 = pickle.loads(data)
    assert s2.to_dict() == s.to_dict()
    grid = ([0.1, 0.5, 0.9], [0.0, 0.3, 1.0])
    np.testing.assert_array_equal(s2.evaluate_grid(*grid), s.evaluate_grid(*grid))
    np.testing.assert_array_equal(s2.derivatives_grid(*grid, 1)["Sv"], s.derivatives_grid(*grid, 1)["Sv"])
    assert not s2.knots_u.flags.writeable


def test_invalid_surfaces_raise():
    k = kn.clamped_uniform(4, 3)
    with pytest.raises(ValueError):
        NurbsSurface(3, 3, k, k, np.zeros((4, 4, 2)))
    with pytest.raises(ValueError):
        NurbsSurface(3, 3, k, kn.clamped_uniform(5, 3), np.zeros((4, 4, 3)))
    with pytest.raises(ValueError):
        NurbsSurface(3, 3, k, k, np.zeros((4, 4, 3)), weights=-np.ones((4, 4)))
