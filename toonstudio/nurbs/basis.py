"""B-spline basis functions, vectorised over many parameters.

All functions take a knot vector ``knots`` (see :mod:`toonstudio.nurbs.knots`
for the clamped and periodic conventions), a degree ``p`` and parameters
``u`` of shape ``(m,)``.
"""

from __future__ import annotations

import sys

import numpy as np

from .knots import domain

__all__ = ["find_span", "basis_funs", "ders_basis_funs", "basis_matrices", "basis_matrix", "prepare_params",
           "BandedBasis"]

#: Products ``B @ X`` go to scipy's CSR product, except those of up to this many entries while
#: scipy.sparse is not loaded yet: they are summed in numpy (3 to 6 times slower, at most about 6
#: ms), so a command that needs no other sparse algebra, like a cold reconstruct, does not pay its
#: import (0.2 s: it loads numpy.f2py and numpy.testing). Both add the same terms in the same
#: order, so which one runs never changes a bit.
GATHER_LIMIT = 1 << 19


def prepare_params(knots: np.ndarray, degree: int, u, periodic: bool) -> np.ndarray:
    """Parameters as a float array (m,): wrapped into ``[u0, u1)`` for periodic
    knots, clamped into ``[u0, u1]`` otherwise."""
    u0, u1 = domain(knots, degree)
    u = np.atleast_1d(np.asarray(u, dtype=float)).ravel()
    if not periodic:
        return np.clip(u, u0, u1)
    w = u0 + np.mod(u - u0, u1 - u0)
    return np.where(w >= u1, u0, w)          # mod can round up to exactly one period


def find_span(knots: np.ndarray, degree: int, u: np.ndarray, n_ctrl: int) -> np.ndarray:
    """Knot span index ``i`` with ``U[i] <= u < U[i+1]`` (NURBS Book A2.1).

    ``n_ctrl`` is the number of basis functions (for periodic knots: unique
    control points + degree).  ``u`` (m,) must lie in the domain; ``u == U[n]``
    maps to the last non-empty span.  Returns int array (m,).
    """
    span = np.searchsorted(knots, u, side="right") - 1
    return np.clip(span, degree, n_ctrl - 1)


def _ndu_table(knots: np.ndarray, degree: int, span: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The triangular table of A2.3 (first part, the A2.2 recurrence), (m, p+1, p+1).

    Upper triangle ``ndu[:, r, j]`` holds the degree-``j`` basis functions
    ``N_{span-j+r, j}(u)``; the lower triangle holds the knot differences.
    """
    m, p = u.size, degree
    ndu = np.zeros((m, p + 1, p + 1))
    ndu[:, 0, 0] = 1.0
    left = np.zeros((m, p + 1))
    right = np.zeros((m, p + 1))
    for j in range(1, p + 1):
        left[:, j] = u - knots[span + 1 - j]
        right[:, j] = knots[span + j] - u
        den = right[:, 1:j + 1] + left[:, j:0:-1]          # r = 0 .. j-1
        ndu[:, j, :j] = den
        temp = ndu[:, :j, j - 1] / den
        ndu[:, :j, j] = right[:, 1:j + 1] * temp
        ndu[:, 1:j + 1, j] += left[:, j:0:-1] * temp      # the "saved" terms of A2.2
    return ndu


def basis_funs(knots: np.ndarray, degree: int, span: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Non-zero basis functions ``N_{span-p .. span, p}(u)`` (NURBS Book A2.2), (m, p+1)."""
    return _ndu_table(knots, degree, span, u)[:, :, degree]


def ders_basis_funs(knots: np.ndarray, degree: int, span: np.ndarray, u: np.ndarray, order: int) -> np.ndarray:
    """Basis functions and their derivatives up to ``order`` (NURBS Book A2.3, eq. 2.9).

    Returns (order+1, m, p+1): ``ders[k, :, r]`` is the k-th derivative of
    ``N_{span-p+r, p}``.  Derivatives beyond ``p`` are zero.

    As A2.3, from its table of the lower-degree functions and knot differences; the k-th
    derivatives are the degree p-k functions raised one degree at a time by eq. 2.9,
    N^(k)_{i,q} = q (N^(k-1)_{i,q-1} / (u_{i+q} - u_i) - N^(k-1)_{i+1,q-1} / (u_{i+q+1} - u_{i+1})),
    each raise vectorised over the span's functions (A2.3 loops over them: for a cubic's second
    derivatives, a third of the numpy calls). Both differences of a raise to degree q are the
    table's row q (`_ndu_table`), positive on a non-empty span.
    """
    p = degree
    ndu = _ndu_table(knots, degree, span, u)
    ders = np.zeros((order + 1, u.size, p + 1))
    ders[0] = ndu[:, :, p]
    for k in range(1, min(order, p) + 1):
        d = ndu[:, :p - k + 1, p - k]                      # N_{span-(p-k)+r, p-k}, r = 0 .. p-k
        for q in range(p - k + 1, p + 1):
            t = q * d / ndu[:, q, :q]
            d = np.zeros((u.size, q + 1))
            d[:, 1:] = t
            d[:, :-1] -= t
        ders[k] = d
    return ders


def basis_matrices(knots, degree: int, params, n_ctrl: int, order: int = 0,
                   periodic: bool = False, sparse: bool = False):
    """Basis matrices of all derivative orders ``0 .. order``.

    ``n_ctrl`` counts the unique control points.  For ``periodic=True`` the
    knots are the periodic vector of length ``n_ctrl + 2p + 1`` and column
    ``(span - p + r) mod n_ctrl`` receives each basis function, i.e. the
    matrices act directly on the ``n_ctrl`` unique control points.  Parameters
    are wrapped (periodic) or clamped into the domain.

    Returns a dense array (order+1, m, n_ctrl), or a list of ``order + 1``
    :class:`BandedBasis` when ``sparse=True``.
    """
    knots = np.asarray(knots, dtype=float)
    u = prepare_params(knots, degree, params, periodic)
    n_funcs = n_ctrl + degree if periodic else n_ctrl
    span = find_span(knots, degree, u, n_funcs)
    vals = ders_basis_funs(knots, degree, span, u, order)
    cols = span[:, None] - degree + np.arange(degree + 1)
    if periodic:
        cols %= n_ctrl
    if sparse:
        return [BandedBasis(v, cols, n_ctrl) for v in vals]
    out = np.zeros((order + 1, u.size, n_ctrl))
    out[:, np.arange(u.size)[:, None], cols] = vals
    return out


def basis_matrix(knots, degree: int, params, n_ctrl: int, deriv: int = 0,
                 periodic: bool = False, sparse: bool = False):
    """Matrix ``B`` (m, n_ctrl) with ``C^(deriv)(params) = B @ P`` for a
    non-rational curve (or ``B @ Pw`` in homogeneous coordinates).

    Rows are sample points, columns control points (periodic columns already
    wrapped onto the unique control points).  See :func:`basis_matrices`.
    """
    return basis_matrices(knots, degree, params, n_ctrl, deriv, periodic, sparse)[deriv]


class BandedBasis:
    """A basis matrix (m, n) kept as its p + 1 non-zeros a row: ``values`` (m, p+1) in columns
    ``columns`` (m, p+1), in order but for where a period wraps.

    ``B @ X`` (X dense, (n,) or (n, k)) adds each row's terms in that order to zero, which is what
    scipy's CSR product does: by ``tocsr()``'s product, or `_gathered` (GATHER_LIMIT), with the same
    bits either way. ``B[rows]`` takes rows.
    """

    def __init__(self, values: np.ndarray, columns: np.ndarray, n: int):
        self.values, self.columns, self.shape = values, columns, (values.shape[0], n)
        self._csr = None

    def __getitem__(self, rows) -> "BandedBasis":
        return BandedBasis(self.values[rows], self.columns[rows], self.shape[1])

    def __matmul__(self, x) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if "scipy.sparse" in sys.modules or self.shape[0] * (x.size // max(len(x), 1)) > GATHER_LIMIT:
            return self.tocsr() @ x
        return _gathered(self.values, self.columns, x)

    def tocsr(self):
        """The matrix as a ``scipy.sparse.csr_matrix`` (made once)."""
        if self._csr is None:
            import scipy.sparse as sp      # here, not at the top: see GATHER_LIMIT
            m, k = self.values.shape
            self._csr = sp.csr_matrix((self.values.ravel(), self.columns.ravel(), np.arange(0, m * k + 1, k)),
                                      shape=self.shape)
        return self._csr

    def toarray(self) -> np.ndarray:
        out = np.zeros(self.shape)
        np.add.at(out, (np.arange(self.shape[0])[:, None], self.columns), self.values)
        return out


def _gathered(values: np.ndarray, columns: np.ndarray, x: np.ndarray) -> np.ndarray:
    """sum_k values[:, k] * x[columns[:, k]] -> (m, ...), added to zero term by term in k's order
    (as scipy's CSR product adds a row's entries): values, columns (m, p+1); x (n,) or (n, w)."""
    m = len(values)
    out = np.zeros((m,) + x.shape[1:])
    term = np.empty_like(out)
    for k in range(values.shape[1]):
        np.take(x, columns[:, k], axis=0, out=term)
        term *= values[:, k].reshape((m,) + (1,) * (x.ndim - 1))
        out += term
    return out
