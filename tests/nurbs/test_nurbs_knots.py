import numpy as np
import pytest
from scipy.interpolate import BSpline

from toonstudio.nurbs import basis_matrix, knots as kn
from toonstudio.nurbs.basis import ders_basis_funs, find_span


def test_clamped_uniform():
    np.testing.assert_allclose(kn.clamped_uniform(6, 3), [0, 0, 0, 0, 1 / 3, 2 / 3, 1, 1, 1, 1])


def test_averaging_matches_nurbs_book_eq_9_8():
    t = np.array([0.0, 0.1, 0.3, 0.6, 0.8, 1.0])
    k = kn.clamped_from_params(t, 6, 2)
    np.testing.assert_allclose(k, [0, 0, 0, 0.2, 0.45, 0.7, 1, 1, 1])


def test_approximation_knots_put_parameters_in_every_span():
    t = np.sort(np.random.default_rng(3).random(40))
    t[0], t[-1] = 0.0, 1.0
    k = kn.clamped_from_params(t, 12, 3)
    assert k.size == 16
    inner = np.unique(k)
    counts = np.histogram(t, bins=inner)[0]
    assert np.all(counts >= 1)


def test_periodic_uniform_is_periodic():
    k = kn.periodic_uniform(7, 3)
    assert k.size == 7 + 2 * 3 + 1
    assert kn.domain(k, 3) == (0.0, 1.0)
    np.testing.assert_allclose(k[7:] - k[:-7], 1.0)
    kn.validate(k, 3, 7, periodic=True)


@pytest.mark.parametrize("knots, degree, n, periodic, message", [
    ([0, 0, 0, 1, 0.5, 1, 1, 1], 2, 5, False, "non-decreasing"),
    ([0, 0, 0, 1, 1, 1], 2, 4, False, "length"),
    ([0, 0, 0, 0, 0.5, 1, 1, 1], 2, 5, False, "multiplicity"),
    ([0, 0, 0, 0.5, 0.5, 0.5, 1, 1, 1], 2, 6, False, "interior knot multiplicity"),
    ([0, 0, 0, np.nan, 1, 1, 1], 2, 4, False, "NaN"),
    ([0, 0, 1, 1, 1, 2], 2, 3, False, "empty domain"),
    ([0, 0, 1, 1], 3, 0, False, "control points"),
    (np.arange(11) / 5.0 + np.r_[np.zeros(5), 0.01, np.zeros(5)], 3, 4, True, "period"),
    ([0, 0, 1], 0, 2, False, "degree"),
])
def test_invalid_knot_vectors_raise(knots, degree, n, periodic, message):
    with pytest.raises(ValueError, match=message):
        kn.validate(knots, degree, n, periodic)


def test_find_span_matches_definition():
    U = np.array([0, 0, 0, 1, 2, 3, 4, 4, 5, 5, 5], float)
    u = np.array([0.0, 0.5, 2.5, 4.0, 4.5, 5.0])
    np.testing.assert_array_equal(find_span(U, 2, u, 8), [2, 2, 4, 7, 7, 7])


def test_basis_and_derivatives_match_scipy():
    rng = np.random.default_rng(0)
    for degree in (1, 2, 3, 5):
        n = 11
        U = np.concatenate([np.zeros(degree + 1), np.sort(rng.random(n - degree - 1)), np.ones(degree + 1)])
        u = rng.random(60)
        B = np.stack([basis_matrix(U, degree, u, n, deriv=d) for d in range(3)])
        for i in range(n):
            spline = BSpline(U, np.eye(n)[i], degree)
            for d in range(3):
                np.testing.assert_allclose(B[d][:, i], spline(u, nu=d), atol=1e-9 * max(1, abs(spline(u, nu=d)).max()))


def test_derivatives_match_scipy_across_full_multiplicity_knots():
    """C0 joints inside (a knot repeated degree times, as a reconstructed part's caps and steps
    have), evaluated on both sides of them and at them."""
    for degree in (2, 3):
        inner = np.r_[0.2, [0.45] * degree, 0.7, [0.8] * degree]
        U = np.concatenate([np.zeros(degree + 1), inner, np.ones(degree + 1)])
        n = len(U) - degree - 1
        u = np.concatenate([np.linspace(0.0, 1.0, 41), [0.45, 0.8, 0.45 - 1e-9, 0.8 + 1e-9]])
        for d in range(3):
            B = basis_matrix(U, degree, u, n, deriv=d)
            want = np.stack([BSpline(U, np.eye(n)[i], degree)(u, nu=d) for i in range(n)], 1)
            assert np.isfinite(B).all()
            np.testing.assert_allclose(B, want, atol=1e-8 * max(1.0, np.abs(want).max()))


def test_ders_basis_funs_sums():
    U = kn.clamped_uniform(9, 4)
    u = np.linspace(0, 1, 33)
    ders = ders_basis_funs(U, 4, find_span(U, 4, u, 9), u, 3)
    np.testing.assert_allclose(ders[0].sum(1), 1.0, atol=1e-14)
    np.testing.assert_allclose(ders[1:].sum(2), 0.0, atol=1e-9)


def test_periodic_basis_matrix_wraps_columns():
    n, p = 8, 3
    U = kn.periodic_uniform(n, p)
    u = np.linspace(0, 1, 41)
    B = basis_matrix(U, p, u, n, periodic=True)
    assert B.shape == (41, n)
    np.testing.assert_allclose(B.sum(1), 1.0, atol=1e-14)
    np.testing.assert_allclose(B[0], B[-1], atol=1e-14)            # u = 0 and u = 1 coincide
    # uniform periodic basis is shift-invariant: shifting u by 1/n shifts columns by one
    np.testing.assert_allclose(basis_matrix(U, p, u[:5] + 1 / n, n, periodic=True),
                               np.roll(B[:5], 1, axis=1), atol=1e-14)
    Bs = basis_matrix(U, p, u, n, periodic=True, sparse=True)
    np.testing.assert_allclose(Bs.toarray(), B)


@pytest.mark.parametrize("periodic", [False, True])
@pytest.mark.parametrize("m, width", [(41, 12), (2000, 300)])
def test_banded_products_are_scipy_csr_products_bit_for_bit(periodic, m, width):
    """The grids' basis products (BandedBasis, issue 19.2) give scipy's CSR product's bits whether
    numpy sums them (a cold command before scipy.sparse is loaded) or scipy does, for every
    derivative, a period's wrapped columns and taken rows included."""
    import scipy.sparse as sp

    from toonstudio.nurbs.basis import _gathered, basis_matrices

    n, p = 9, 3
    U = kn.periodic_uniform(n, p) if periodic else kn.clamped_uniform(n, p)
    u = np.random.default_rng(m).random(m)
    x = np.random.default_rng(1).normal(size=(n, width))
    for B in basis_matrices(U, p, u, n, 2, periodic, sparse=True):
        m_, k = B.values.shape
        csr = sp.csr_matrix((B.values.ravel(), B.columns.ravel(), np.arange(0, m_ * k + 1, k)), shape=B.shape)
        for rows in (slice(None), np.arange(m)[::-3]):
            want = (csr[rows] @ x).tobytes()
            assert _gathered(B.values[rows], B.columns[rows], x).tobytes() == want
            assert (B[rows] @ x).tobytes() == want
        assert _gathered(B.values, B.columns, x[:, 0]).tobytes() == (csr @ x[:, 0]).tobytes()
        np.testing.assert_array_equal(B.toarray(), csr.toarray())


def test_basis_funs_is_the_zeroth_derivative_row():
    from toonstudio.nurbs.basis import basis_funs

    U = np.array([0, 0, 0, 1, 2, 3, 4, 4, 5, 5, 5], float) / 5
    u = np.linspace(0, 1, 17)
    span = find_span(U, 2, u, 8)
    np.testing.assert_allclose(basis_funs(U, 2, span, u), ders_basis_funs(U, 2, span, u, 2)[0])
    # NURBS Book Ex. 2.3: u = 5/2 (here 0.5) gives N_{2,2} = 1/8, N_{3,2} = 6/8, N_{4,2} = 1/8
    np.testing.assert_allclose(basis_funs(U, 2, find_span(U, 2, np.array([0.5]), 8), np.array([0.5]))[0],
                               [1 / 8, 6 / 8, 1 / 8])
