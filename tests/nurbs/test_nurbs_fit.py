import numpy as np
import pytest

from toonstudio.nurbs import (NurbsCurve, fit_closed_curve, fit_closed_curves_uniform, fit_open_curve,
                              interpolate_closed_curve, interpolate_curve, knots as kn, parametrize)


def circle(m, r=1.0, phase=0.0, center=(0.0, 0.0)):
    t = phase + 2 * np.pi * np.arange(m) / m
    return np.c_[center[0] + r * np.cos(t), center[1] + r * np.sin(t)]


def radial_error(curve, r, center=(0.0, 0.0)):
    p = curve.evaluate(np.linspace(*curve.domain, 20_000))
    return np.abs(np.linalg.norm(p - center, axis=1) - r).max()


@pytest.mark.parametrize("parametrization", ["chord", "centripetal"])
def test_periodic_fit_of_circle_is_accurate(parametrization):
    r = 3.7
    pts = circle(400, r, phase=0.3, center=(1.0, -2.0))
    c = fit_closed_curve(pts, n_ctrl=100, degree=3, parametrization=parametrization)
    assert c.periodic and c.n_ctrl == 100 and c.degree == 3
    assert radial_error(c, r, (1.0, -2.0)) < 1e-4 * r
    np.testing.assert_allclose(c.evaluate(0.0)[0], pts[0], atol=1e-4 * r)   # the seam is at the first point


def test_repeated_closing_point_is_ignored():
    pts = circle(300, 2.0)
    a = fit_closed_curve(pts, 40)
    b = fit_closed_curve(np.vstack([pts, pts[:1]]), 40)
    np.testing.assert_allclose(a.control_points, b.control_points, atol=1e-12)


def test_smoothing_trades_accuracy_for_smoothness():
    rng = np.random.default_rng(0)
    pts = circle(500, 1.0) + rng.normal(scale=0.01, size=(500, 2))
    rough = fit_closed_curve(pts, 100)
    smooth = fit_closed_curve(pts, 100, smoothing=1e-7)
    second = lambda c: np.abs(np.diff(np.vstack([c.control_points, c.control_points[:2]]), 2, axis=0)).sum()
    assert second(smooth) < 0.5 * second(rough)
    assert radial_error(smooth, 1.0) < radial_error(rough, 1.0)        # noise is filtered out
    with pytest.raises(ValueError):
        fit_closed_curve(pts, 100, smoothing=-1.0)


def test_batch_uniform_fit_equals_individual_fits():
    rng = np.random.default_rng(1)
    loops = np.stack([circle(240, r, phase=0.0) * [1.0, 0.7] for r in rng.uniform(0.5, 2.0, 6)])
    loops = np.concatenate([loops, np.zeros((6, 240, 1)) + np.arange(6)[:, None, None]], axis=2)  # 3-D
    ctrl, knots = fit_closed_curves_uniform(loops, n_ctrl=30, degree=3, smoothing=1e-6, return_knots=True)
    assert ctrl.shape == (6, 30, 3)
    np.testing.assert_array_equal(knots, kn.periodic_uniform(30, 3))
    for loop, c in zip(loops, ctrl):
        # same problem through the general solver with the same uniform parameters
        B = NurbsCurve.closed_uniform(c).basis_matrix(np.arange(240) / 240)
        D = (np.roll(np.eye(30), -1, 1) - 2 * np.eye(30) + np.roll(np.eye(30), 1, 1)) * 30**2
        A = np.vstack([B / np.sqrt(240), np.sqrt(1e-6 / 30) * D])
        ref = np.linalg.lstsq(A, np.vstack([loop / np.sqrt(240), np.zeros((30, 3))]), rcond=None)[0]
        np.testing.assert_allclose(c, ref, atol=1e-10)
    curve = NurbsCurve.closed_uniform(ctrl[0])
    assert np.abs(curve.evaluate(np.arange(240) / 240) - loops[0]).max() < 5e-3   # slight smoothing shrink


def test_batch_uniform_fit_of_circles_is_accurate():
    loops = np.stack([circle(600, r) for r in (1.0, 2.0, 5.0)])
    ctrl = fit_closed_curves_uniform(loops, n_ctrl=100)
    for c, r in zip(ctrl, (1.0, 2.0, 5.0)):
        assert radial_error(NurbsCurve.closed_uniform(c), r) < 1e-4 * r


@pytest.mark.parametrize("smoothing", [0.0, 1e-4])
def test_open_fit_keeps_end_points_exactly(smoothing):
    rng = np.random.default_rng(2)
    pts = np.cumsum(rng.normal(size=(80, 2)), axis=0)
    c = fit_open_curve(pts, n_ctrl=15, degree=3, smoothing=smoothing)
    assert not c.periodic and c.n_ctrl == 15
    np.testing.assert_array_equal(c.evaluate([0.0, 1.0]), pts[[0, -1]])


def test_open_fit_solves_the_constrained_least_squares_problem():
    """Compare with the KKT (Lagrange multiplier) solution of the same problem."""
    rng = np.random.default_rng(3)
    pts = np.cumsum(rng.normal(size=(60, 3)), axis=0)
    n = 12
    c = fit_open_curve(pts, n_ctrl=n, degree=3)
    t = parametrize(pts)
    np.testing.assert_array_equal(c.knots, kn.clamped_from_params(t, n, 3))
    B = c.basis_matrix(t)
    C = np.zeros((2, n))
    C[0, 0] = C[1, -1] = 1.0
    kkt = np.block([[2 * B.T @ B, C.T], [C, np.zeros((2, 2))]])
    sol = np.linalg.solve(kkt, np.vstack([2 * B.T @ pts, pts[[0, -1]]]))
    np.testing.assert_allclose(c.control_points, sol[:n], atol=1e-9)


def test_open_fit_of_smooth_arc_is_accurate():
    t = np.linspace(0, 1, 300)
    pts = np.c_[t, np.sin(3 * t), np.cos(2 * t)]
    c = fit_open_curve(pts, n_ctrl=20)
    _, _, d = c.closest_point(pts)
    assert d.max() < 1e-4


@pytest.mark.parametrize("degree", [2, 3, 5])
@pytest.mark.parametrize("parametrization", ["chord", "centripetal"])
def test_interpolation_passes_through_points(degree, parametrization):
    rng = np.random.default_rng(4)
    pts = rng.normal(size=(25, 3))
    c = interpolate_curve(pts, degree, parametrization)
    np.testing.assert_allclose(c.evaluate(parametrize(pts, kind=parametrization)), pts, atol=1e-10)


@pytest.mark.parametrize("degree", [2, 3, 4])
def test_closed_interpolation_passes_through_points(degree):
    rng = np.random.default_rng(5)
    pts = circle(17, 2.0) + rng.normal(scale=0.2, size=(17, 2))
    c = interpolate_closed_curve(pts, degree)
    assert c.periodic and c.n_ctrl == 17
    _, _, d = c.closest_point(pts)
    assert d.max() < 1e-10
    # smooth across the seam
    u0, u1 = c.domain
    np.testing.assert_allclose(c.derivatives(u0, 1), c.derivatives(u1 - 1e-12, 1), atol=1e-8)


def test_invalid_fit_inputs():
    with pytest.raises(ValueError):
        fit_closed_curve(circle(20), n_ctrl=30)              # fewer points than control points
    with pytest.raises(ValueError):
        parametrize(np.zeros((5, 2)))
    with pytest.raises(ValueError):
        parametrize(circle(5), kind="uniformish")
    with pytest.raises(ValueError):
        fit_closed_curves_uniform(circle(20), 10)


@pytest.mark.parametrize("m, n_ctrl, degree, smoothing", [
    (400, 100, 3, 0.0), (500, 100, 3, 1e-4), (200, 100, 3, 0.0), (240, 30, 3, 1e-6), (60, 16, 2, 1.0),
    (24, 30, 3, 1e-2)])
def test_uniform_fit_operator_equals_the_pseudo_inverse(m, n_ctrl, degree, smoothing):
    """The cached operator (normal equations, issue 19.1) is the former pinv-based one to rounding."""
    from toonstudio.nurbs import basis_matrix
    from toonstudio.nurbs.fit import _closed_uniform_operator, _penalised_system, _second_difference

    B = basis_matrix(kn.periodic_uniform(n_ctrl, degree), degree, np.arange(m) / m, n_ctrl, periodic=True)
    A, a, _ = _penalised_system(B, _second_difference(n_ctrl, True, 1.0 / n_ctrl), smoothing)
    old = np.linalg.pinv(A)[:, :m] * a
    new = _closed_uniform_operator(m, n_ctrl, degree, smoothing)
    assert new.shape == (n_ctrl, m) and not new.flags.writeable
    np.testing.assert_allclose(new, old, rtol=0, atol=1e-9 * np.abs(old).max())
    loops = np.random.default_rng(3).normal(size=(5, m, 2))
    np.testing.assert_allclose(fit_closed_curves_uniform(loops, n_ctrl, degree, smoothing),
                               np.einsum("cm,kmd->kcd", old, loops), rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("n", [40, 300, 600])
def test_banded_solve_dense_or_banded_matches_a_dense_solve(n):
    """Up to DENSE_MAX rows numpy solves it (no scipy.linalg import), beyond it LAPACK gbsv."""
    from toonstudio.nurbs import basis_matrix
    from toonstudio.nurbs.fit import solve_banded_system

    v = np.linspace(0, 1, n) ** 1.5
    A = basis_matrix(kn.clamped_from_params(v, n, 3), 3, v, n)
    rhs = np.random.default_rng(5).normal(size=(n, 7, 3))
    np.testing.assert_allclose(solve_banded_system(A, rhs), np.linalg.solve(A, rhs.reshape(n, -1)).reshape(rhs.shape),
                               atol=1e-10)


def kkt_smoothed_open_fit(t, Q, n, degree, smoothing):
    """The smoothed open fit's problem solved from its statement (module doc), by Lagrange
    multipliers: min mean|B P - Q|^2 + smoothing * mean|Δ²P / h²|^2, h = 1 / (n - degree),
    subject to P_0 = Q_0 and P_{n-1} = Q_{m-1}."""
    B = NurbsCurve(degree, kn.clamped_from_params(t, n, degree), np.zeros((n, 3))).basis_matrix(t)
    D = np.diff(np.eye(n), 2, axis=0) * (n - degree) ** 2          # second differences / h^2, (n-2, n)
    H = 2 * B.T @ B / len(t) + 2 * smoothing * D.T @ D / D.shape[0]
    C = np.zeros((2, n))
    C[0, 0] = C[1, -1] = 1.0
    kkt = np.block([[H, C.T], [C, np.zeros((2, 2))]])
    return np.linalg.solve(kkt, np.vstack([2 * B.T @ Q / len(t), Q[[0, -1]]]))[:n]


@pytest.mark.parametrize("smoothing", [1e-6, 1e-4, 1e-2])
def test_smoothed_open_fit_solves_its_penalised_problem(smoothing):
    """With the ends far from zero, a wrong end term of the smoothing (its sign) moves the fit."""
    t = np.linspace(0, 1, 200)
    pts = np.c_[10 + t, 5 + np.sin(3 * t), 7 + np.cos(2 * t)] + 1e-3 * np.random.default_rng(5).normal(size=(200, 3))
    c = fit_open_curve(pts, n_ctrl=14, degree=3, smoothing=smoothing)
    ref = kkt_smoothed_open_fit(parametrize(pts), pts, 14, 3, smoothing)
    np.testing.assert_allclose(c.control_points, ref, rtol=0, atol=1e-8)


def test_smoothed_open_fit_of_a_smooth_arc_stays_close():
    t = np.linspace(0, 1, 300)
    pts = np.c_[4 + t, 2 + np.sin(3 * t), 3 + np.cos(2 * t)]
    c = fit_open_curve(pts, n_ctrl=20, smoothing=1e-4)
    _, _, d = c.closest_point(pts)
    assert d.max() < 0.03                  # 0.024 here; a wrong end term: 0.24
    assert d.max() > 1e-4                  # and smoothing did act (unsmoothed: < 1e-4)


@pytest.mark.parametrize("smoothing", [1e-7, 1e-5])
def test_smoothed_closed_fit_solves_its_penalised_problem(smoothing):
    """fit_closed_curve's problem from its statement (module doc): the periodic second
    differences of the control points over h = 1 / n_ctrl, solved by its normal equations."""
    rng = np.random.default_rng(6)
    pts = circle(300, 2.0, center=(3.0, -1.0)) + 0.01 * rng.normal(size=(300, 2))
    n = 40
    c = fit_closed_curve(pts, n, smoothing=smoothing)
    B = c.basis_matrix(parametrize(pts, closed=True))
    I = np.eye(n)
    D = (np.roll(I, -1, axis=1) - 2 * I + np.roll(I, 1, axis=1)) * n ** 2
    H = B.T @ B / len(pts) + smoothing * D.T @ D / n
    np.testing.assert_allclose(c.control_points, np.linalg.solve(H, B.T @ pts / len(pts)), rtol=0, atol=1e-9)
