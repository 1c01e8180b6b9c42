"""The power-basis form of a B-spline curve (NURBS Book §6.6): the same curve, evaluated by Horner."""
import numpy as np
import pytest

from toonstudio.nurbs import NurbsCurve
from toonstudio.nurbs import knots as kn
from toonstudio.nurbs.power import PowerPieces


def test_a_single_span_cubic_has_its_own_polynomial_coefficients():
    # the Bezier cubic with control points (0, 0), (1/3, 0), (2/3, 0), (1, 1) is (u, u^3)
    curve = NurbsCurve(3, [0, 0, 0, 0, 1, 1, 1, 1], [[0, 0], [1 / 3, 0], [2 / 3, 0], [1, 1]])
    pieces = PowerPieces(curve)
    assert np.allclose(pieces.coef[0], [[0, 0], [1, 0], [0, 0], [0, 1]], atol=1e-15)
    u = np.linspace(0.0, 1.0, 7)
    d = pieces.derivatives(u, 3)
    assert np.allclose(d[0], np.column_stack([u, u ** 3]), atol=1e-15)
    assert np.allclose(d[1], np.column_stack([np.ones_like(u), 3 * u ** 2]), atol=1e-14)
    assert np.allclose(d[2], np.column_stack([np.zeros_like(u), 6 * u]), atol=1e-13)
    assert np.allclose(d[3], np.column_stack([np.zeros_like(u), np.full_like(u, 6.0)]), atol=1e-12)


@pytest.mark.parametrize("periodic", [False, True])
@pytest.mark.parametrize("degree, dim", [(3, 2), (2, 3), (3, 3)])
def test_the_pieces_are_the_curve(periodic, degree, dim):
    rng = np.random.default_rng(degree * 10 + dim + periodic)
    n = 23
    pts = 300.0 * rng.random((n, dim))
    knots = kn.periodic_uniform(n, degree) if periodic else kn.clamped_uniform(n, degree)
    curve = NurbsCurve(degree, knots, pts, periodic=periodic)
    pieces = PowerPieces(curve)
    u0, u1 = curve.domain
    # inside spans, on knots, at both ends and (wrapped or clamped) outside the domain
    u = np.concatenate([rng.uniform(u0, u1, 400), np.unique(knots), [u0, u1, u0 - 0.3, u1 + 0.45]])
    want, got = curve.derivatives(u, 2), pieces.derivatives(u, 2)
    scale = np.abs(want).max(axis=(1, 2), keepdims=True)
    assert np.all(np.abs(got - want) <= 1e-12 * scale)
    assert np.allclose(pieces.evaluate(u), curve.evaluate(u), rtol=0, atol=1e-12 * 300)


def test_a_rational_curve_has_no_power_pieces():
    w = np.ones(8)
    w[3] = 2.0
    curve = NurbsCurve(3, kn.clamped_uniform(8, 3), np.random.default_rng(0).random((8, 2)), weights=w)
    with pytest.raises(ValueError, match="non-rational"):
        PowerPieces(curve)


@pytest.mark.parametrize("periodic", [False, True])
def test_the_power_basis_is_the_basis(periodic):
    from toonstudio.nurbs.basis import ders_basis_funs, find_span, prepare_params
    from toonstudio.nurbs.power import power_basis

    rng = np.random.default_rng(3 + periodic)
    p, n = 3, 30
    if periodic:
        knots = kn.periodic_uniform(n, p)
    else:                                     # uneven spans and a double interior knot
        inner = np.sort(np.concatenate([rng.random(n - p - 2), [0.5]]))
        knots = np.concatenate([np.zeros(p + 1), np.sort(np.r_[inner, 0.5])[: n - p - 1], np.ones(p + 1)])
    n_funcs = n + p if periodic else n
    u = np.concatenate([rng.uniform(-0.2, 1.2, 500), knots])
    t = prepare_params(knots, p, u, periodic)
    span = find_span(knots, p, t, n_funcs)
    want, got = ders_basis_funs(knots, p, span, t, 2), power_basis(knots, p, n_funcs).ders(span, t, 2)
    scale = np.abs(want).max(axis=(1, 2), keepdims=True)
    assert np.all(np.abs(got - want) <= 1e-11 * scale)
    assert np.allclose(got[0].sum(axis=1), 1.0, atol=1e-13)          # a partition of unity


@pytest.mark.parametrize("periodic", [False, True])
def test_the_local_basis_weighs_the_columns_of_the_basis_matrices(periodic):
    from toonstudio.nurbs.basis import basis_matrices
    from toonstudio.nurbs.power import local_basis

    p, n = 3, 12
    knots = kn.periodic_uniform(n, p) if periodic else kn.clamped_uniform(n, p)
    u = np.random.default_rng(5).uniform(-0.3, 1.3, 200)      # wrapped or clamped like the matrices'
    vals, cols = local_basis(knots, p, n, periodic, u, 1)
    dense = np.zeros((2, u.size, n))
    for k in range(2):
        np.add.at(dense[k], (np.arange(u.size)[:, None], cols), vals[k])
    want = basis_matrices(knots, p, u, n, 1, periodic)
    assert np.all(np.abs(dense - want) <= 1e-11 * np.abs(want).max(axis=(1, 2), keepdims=True))
