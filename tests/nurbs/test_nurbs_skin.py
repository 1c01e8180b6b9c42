import time

import numpy as np
import pytest

from toonstudio.nurbs import NurbsCurve, align_sections, alignment_indices, fit_closed_curves_uniform, knots as kn, skin


def ring(r, z, n=24, phase=0.0, cw=False):
    t = phase + 2 * np.pi * np.arange(n) / n
    if cw:
        t = -t
    return np.c_[r * np.cos(t), r * np.sin(t), np.full(n, z)]


def scrambled_sections(rng, radii, heights, n=24):
    """Closed uniform cubic sections with random seam shifts and directions (first one CCW)."""
    curves = []
    for k, (r, z) in enumerate(zip(radii, heights)):
        P = ring(r, z, n) + rng.normal(scale=0.02, size=(n, 3)) * [1, 1, 0]
        if k:
            P = np.roll(P, rng.integers(n), axis=0)
            if rng.random() < 0.5:
                P = P[::-1]
        curves.append(NurbsCurve.closed_uniform(P))
    return curves


def test_align_sections_recovers_known_reindexing():
    rng = np.random.default_rng(0)
    base = ring(1.0, 0.0, 30) + rng.normal(scale=0.05, size=(30, 3))
    truth = [np.arange(30)]
    sections = [base]
    for k in range(1, 8):
        idx = (rng.choice([-1, 1]) * np.arange(30) + rng.integers(30)) % 30
        sections.append((base + [0, 0, 0.1 * k])[idx])
        truth.append(idx)
    aligned = align_sections(np.stack(sections))
    for k, a in enumerate(aligned):
        np.testing.assert_allclose(a, base + [0, 0, 0.1 * k], atol=1e-12)
    idx = alignment_indices(np.stack(sections))
    np.testing.assert_array_equal(idx[0], np.arange(30))


@pytest.mark.parametrize("v_params", [None, "given"])
def test_skinned_surface_reproduces_misaligned_sections(v_params):
    rng = np.random.default_rng(1)
    radii = 1.0 + 0.4 * np.sin(np.linspace(0, 3, 9))
    heights = np.linspace(0.0, 2.0, 9) ** 1.3
    curves = scrambled_sections(rng, radii, heights)
    given = None if v_params is None else np.linspace(0, 1, 9) ** 1.5
    S, v = skin(curves, v_params=given, return_params=True)
    assert S.periodic_u and not S.periodic_v and S.shape == (24, 9)
    if given is not None:
        np.testing.assert_allclose(v, given)
    u = np.linspace(0, 1, 60, endpoint=False)
    n = curves[0].n_ctrl
    for c, vk in zip(curves, v):
        iso = S.evaluate_grid(u, [vk])[:, 0]
        # alignment only re-indexes control points, i.e. reparametrises u -> r u + j / n
        errors = [np.abs(iso - c.evaluate(r * u + j / n)).max() for r in (1, -1) for j in range(n)]
        assert min(errors) < 1e-9
    # alignment made neighbouring sections start at nearby points with the same direction
    starts = S.evaluate_grid([0.0, 0.05], v)
    step = starts[1] - starts[0]
    heading = starts[0, :, 0] * step[:, 1] - starts[0, :, 1] * step[:, 0]     # z of p x dp
    assert np.all(heading > 0)                                              # all CCW, like section 0
    assert np.all(np.linalg.norm(np.diff(starts[0, :, :2], axis=0), axis=1) < 0.3)  # seams line up


def test_skin_unifies_different_knot_vectors():
    rng = np.random.default_rng(2)
    P = ring(1.0, 0.0, 8)
    a = NurbsCurve.closed_uniform(P)
    b = NurbsCurve.closed_uniform(P + [0, 0, 1]).insert_knot(0.3).insert_knot(0.61)
    c = NurbsCurve(3, (a.knots + 1.0) * 2.0, P * 1.5 + [0, 0, 2], periodic=True)   # other domain
    S, v = skin([a, b, c], return_params=True)
    u = rng.random(50)
    for curve, vk in zip([a, b, c], v):
        u0, u1 = curve.domain
        np.testing.assert_allclose(S.evaluate(u, np.full(50, vk)), curve.evaluate(u0 + (u1 - u0) * u), atol=1e-12)
    with pytest.raises(ValueError):
        skin([a, NurbsCurve(3, kn.clamped_uniform(8, 3), P)])


def test_open_sections_skin_too():
    P = np.c_[np.linspace(0, 1, 6), np.zeros(6), np.zeros(6)]
    curves = [NurbsCurve(3, kn.clamped_uniform(6, 3), P + [0, y, y * y]) for y in np.linspace(0, 1, 5)]
    S, v = skin(curves, degree_v=3, return_params=True)
    assert not S.periodic_u
    u = np.linspace(0, 1, 13)
    for c, vk in zip(curves, v):
        np.testing.assert_allclose(S.evaluate(u, np.full(13, vk)), c.evaluate(u), atol=1e-12)


def _edge_counts(tris):
    edges = np.sort(np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]]), axis=1)
    return np.unique(edges, axis=0, return_counts=True)[1]


def test_capped_sphere_is_watertight_with_outward_normals():
    lat = np.linspace(-np.pi / 2, np.pi / 2, 16)[1:-1]
    rng = np.random.default_rng(3)
    loops = np.stack([np.roll(ring(np.cos(a), np.sin(a), 64), rng.integers(64), axis=0) for a in lat])
    ctrl = fit_closed_curves_uniform(loops, n_ctrl=16)
    curves = [NurbsCurve.closed_uniform(c) for c in ctrl]
    S, v = skin(curves, cap_start=[0, 0, -1], cap_end=[0, 0, 1], return_params=True)
    assert 0 < v[0] and v[-1] < 1
    np.testing.assert_allclose(S.evaluate([0.0, 0.4], [0.0, 0.0]), [[0, 0, -1]] * 2, atol=1e-12)
    np.testing.assert_allclose(S.evaluate([0.0, 0.7], [1.0, 1.0]), [[0, 0, 1]] * 2, atol=1e-12)
    V, N, T, UV = S.tessellate(40, 30)
    assert V.shape[0] == 40 * 28 + 2
    counts = _edge_counts(T)
    assert np.all(counts == 2)
    assert V.shape[0] - counts.size + T.shape[0] == 2
    assert np.all(np.isfinite(N))
    assert np.abs(np.linalg.norm(V, axis=1) - 1).max() < 2e-2
    assert np.all((N * V).sum(1) > 0.9)                            # outward, also at the poles
    face = np.cross(V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]])
    assert np.all((face * V[T].mean(1)).sum(1) > 0)


def test_skinned_cylinder_normals_point_outward():
    rng = np.random.default_rng(4)
    curves = scrambled_sections(rng, np.ones(6), np.linspace(0, 3, 6))
    S = skin(curves)
    V, N, T, _ = S.tessellate(32, 12)
    radial = V * [1, 1, 0]
    assert np.all((N * radial).sum(1) > 0.95 * np.linalg.norm(radial, axis=1))


def test_cap_parameters_with_given_v():
    curves = [NurbsCurve.closed_uniform(ring(1.0, z, 12)) for z in (0.0, 1.0, 3.0)]
    S, v = skin(curves, v_params=[0.0, 1.0, 4.0], cap_start=[0, 0, -0.5], cap_end=[0, 0, 3.5], return_params=True)
    # each cap gap is the mean pole distance times the rate (dv per unit chord) of the adjacent curve pair
    gap_start = 1.0 * np.linalg.norm(ring(1.0, 0.0, 12) - [0, 0, -0.5], axis=1).mean()
    gap_end = 1.5 * np.linalg.norm(ring(1.0, 3.0, 12) - [0, 0, 3.5], axis=1).mean()
    np.testing.assert_allclose(v, (np.array([0.0, 1.0, 4.0]) + gap_start) / (4.0 + gap_start + gap_end))
    np.testing.assert_allclose(S.evaluate([0.3, 0.8], [1.0, 0.0]), [[0, 0, 3.5], [0, 0, -0.5]], atol=1e-12)
    for c, vk in zip(curves, v):
        np.testing.assert_allclose(S.evaluate(np.linspace(0, 1, 7), np.full(7, vk)), c.evaluate(np.linspace(0, 1, 7)),
                                   atol=1e-12)


def test_many_sections_skin_fast():
    loops = np.stack([ring(1.0 + 0.2 * np.sin(z), z, 200, phase=0.01 * k) for k, z in enumerate(np.linspace(0, 6, 600))])
    ctrl = fit_closed_curves_uniform(loops, n_ctrl=100)
    curves = [NurbsCurve.closed_uniform(c) for c in ctrl]
    best = np.inf
    for _ in range(3):
        t = time.perf_counter()
        S = skin(curves, cap_start=[0, 0, -0.05], cap_end=[0, 0, 6.05])
        best = min(best, time.perf_counter() - t)
    assert S.shape == (100, 602)
    assert best < 0.2


@pytest.mark.parametrize("smoothing", [0.0, 1e-3])
def test_approximating_loft_fits_every_column_by_the_penalised_problem(smoothing):
    """Lofting with fewer control rows than sections (and smoothing) approximates each
    control-point column across the sections: compare with the problem solved from its
    statement (tests/nurbs/test_nurbs_fit.py's KKT reference) column by column."""
    from tests.nurbs.test_nurbs_fit import kkt_smoothed_open_fit
    from toonstudio.nurbs.skin import loft

    rng = np.random.default_rng(7)
    K, n = 40, 16
    z = np.linspace(0.0, 3.0, K)
    v = (z - z[0]) / (z[-1] - z[0])
    rows = np.stack([ring(1.0 + 0.3 * np.sin(2 * zk), zk, n) for zk in z]) + 0.01 * rng.normal(size=(K, n, 3))
    knots_u = kn.periodic_uniform(n, 3)
    S = loft(rows, 3, knots_u, True, v, 3, n_rows=10, smoothing=smoothing)
    assert S.control_points.shape == (n, 10, 3)
    ref = kkt_smoothed_open_fit(v, rows.reshape(K, -1), 10, 3, smoothing).reshape(10, n, 3).transpose(1, 0, 2)
    np.testing.assert_allclose(S.control_points, ref, rtol=0, atol=1e-8)
    np.testing.assert_array_equal(S.control_points[:, [0, -1]], rows[[0, -1]].transpose(1, 0, 2))
