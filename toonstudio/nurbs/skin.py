"""Skinning (lofting) a surface through section curves (NURBS Book §10.3)."""

from __future__ import annotations

import numpy as np

from . import knots as kn
from .basis import basis_matrix
from .curve import NurbsCurve
from .fit import approximate_fixed_ends, solve_banded_system
from .surface import NurbsSurface

__all__ = ["skin", "loft", "align_sections", "alignment_indices"]

_KNOT_TOL = 1e-12


def alignment_indices(control_points) -> np.ndarray:
    """Per-section index arrays (k, n) that align closed sections to each other.

    Section ``j`` is re-indexed as ``P_j[idx[j]]`` with ``idx[j, i] = (r i + s)
    mod n``, ``r = ±1`` (direction) and ``s`` (seam shift) chosen to minimise
    ``sum_i |P'_{j-1,i} - P'_{j,i}|²`` against the already aligned previous
    section; section 0 is kept.  For uniform periodic knots every such
    re-indexing is a reparametrisation of the same closed curve.

    All neighbouring pairs are scored at once by FFT cross-correlation
    (forward) and convolution (reversed); the relative optima are then composed
    along the sequence.  ``control_points`` (k, n, d).
    """
    P = np.asarray(control_points, dtype=float)
    k, n, _ = P.shape
    F = np.fft.rfft(P, axis=1)
    fwd = np.fft.irfft(np.conj(F[:-1]) * F[1:], n, axis=1).sum(-1)   # sum_i A_i . B_{i+s}
    rev = np.fft.irfft(F[:-1] * F[1:], n, axis=1).sum(-1)            # sum_i A_i . B_{s-i}
    use_rev = rev.max(axis=1) > fwd.max(axis=1)
    r_rel = np.where(use_rev, -1, 1)
    s_rel = np.where(use_rev, rev.argmax(axis=1), fwd.argmax(axis=1))
    r = np.ones(k, dtype=int)
    s = np.zeros(k, dtype=int)
    for j in range(1, k):                       # g_j = h_j o g_{j-1}
        r[j] = r_rel[j - 1] * r[j - 1]
        s[j] = (r_rel[j - 1] * s[j - 1] + s_rel[j - 1]) % n
    return (r[:, None] * np.arange(n) + s[:, None]) % n


def align_sections(control_points) -> np.ndarray:
    """Closed sections (k, n, d) re-indexed by :func:`alignment_indices`."""
    P = np.asarray(control_points, dtype=float)
    return np.take_along_axis(P, alignment_indices(P)[..., None], axis=1)


def _normalised(curve: NurbsCurve) -> NurbsCurve:
    """The same curve with its domain mapped linearly onto [0, 1]."""
    u0, u1 = curve.domain
    return NurbsCurve(curve.degree, (curve.knots - u0) / (u1 - u0), curve.control_points,
                      curve.weights, curve.periodic)


def _knot_multiset(curve: NurbsCurve) -> np.ndarray:
    """The knots that define the spline space on a [0, 1] domain: interior
    knots (clamped) or one period's knots modulo 1 (periodic)."""
    p, k = curve.degree, curve.knots
    if curve.periodic:
        return np.sort(np.mod(k[p:curve.n_ctrl + p], 1.0))
    return k[p + 1:-p - 1]


def _make_compatible(curves: list[NurbsCurve]) -> list[NurbsCurve]:
    """Same degree and periodicity required; domains are normalised to [0, 1]
    and every curve is refined (A5.4) to the union of all knot multisets."""
    if len({c.degree for c in curves}) > 1 or len({c.periodic for c in curves}) > 1:
        raise ValueError("skin needs sections of one degree and one periodicity")
    if all(np.array_equal(c.knots, curves[0].knots) for c in curves):
        return curves
    curves = [_normalised(c) for c in curves]
    sets = [_knot_multiset(c) for c in curves]
    values = np.sort(np.concatenate(sets))
    if values.size == 0:
        return curves
    clusters = values[np.concatenate([[True], np.diff(values) > _KNOT_TOL])]
    def counts(s):
        return np.bincount(np.searchsorted(clusters, s + _KNOT_TOL, side="right") - 1, minlength=clusters.size)
    need = np.max([counts(s) for s in sets], axis=0)
    return [c.refine_knots(np.repeat(clusters, need - counts(s))) for c, s in zip(curves, sets)]


def _section_params(pts: np.ndarray) -> np.ndarray:
    """Averaged chord-length parameters (K,) of sections (K, n, 3) on [0, 1]
    (NURBS Book eq. 10.8 style: chord parameters per column, averaged)."""
    chords = np.linalg.norm(np.diff(pts, axis=0), axis=-1)             # (K-1, n)
    totals = chords.sum(axis=0)
    ok = totals > 0
    if not ok.any():
        raise ValueError("all sections coincide")
    per_column = np.cumsum(chords[:, ok] / totals[ok], axis=0)
    v = np.concatenate([[0.0], per_column.mean(axis=1)])
    v[-1] = 1.0
    return v


def _mean_chord(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b, axis=-1).mean())


def skin(curves, degree_v: int = 3, v_params=None, cap_start=None, cap_end=None,
         align: bool = True, return_params: bool = False, n_rows: int | None = None,
         smoothing: float = 0.0):
    """Skinned surface through section ``curves`` (NURBS Book §10.3).

    1. Compatibility: sections must share degree and periodicity; their
       domains are normalised to [0, 1] and knots unified by refinement (A5.4).
    2. Alignment (``align=True``, closed sections on uniform knots): each
       section's seam and direction are matched to its predecessor
       (:func:`alignment_indices`).
    3. Optional caps: ``cap_start`` / ``cap_end`` (3,) pole points become an
       extra degenerate section (all control points at the pole, weight 1)
       before the first / after the last curve, closing the surface there.
    4. ``v`` parameters: ``v_params`` (one per curve, increasing) or averaged
       chord length.  A cap's parameter gap is the mean distance from the pole
       to the adjacent section's control points, measured in the same way: by
       averaged chord length when ``v_params`` is None, otherwise converted
       with the rate ``Δv / mean chord`` of the adjacent curve pair (the
       first two resp. last two curves; 1 per unit length for a single curve).  All parameters are then mapped to [0, 1], so
       the caps sit exactly at ``v = 0`` and ``v = 1``.
    5. Every control-point column is interpolated across the sections (A9.1,
       degree ``min(degree_v, K - 1)``, knots by averaging eq. 9.8) in
       homogeneous coordinates, with one banded LU shared by all columns.
       With ``n_rows`` fewer than the sections (caps included), every column is
       instead approximated by least squares with ``n_rows`` control rows, the
       end rows kept exactly, and an optional second-difference ``smoothing``
       (NURBS Book §9.4.1; :func:`approximate_fixed_ends`): the surface then
       passes near, not through, the sections, and dense noisy stacks of
       sections (a hull sliced every pixel) give a smooth surface.

    The surface's u is the section direction (periodic for closed sections),
    v runs across sections.  With ``return_params=True`` returns
    ``(surface, v)`` where ``v`` (len(curves),) are the curves' parameters on
    the surface: ``S(., v[j])`` reproduces ``curves[j]`` (up to the alignment
    reparametrisation).
    """
    curves = list(curves)
    if not curves:
        raise ValueError("skin needs at least one section curve")
    if any(c.dimension != 3 for c in curves):
        raise ValueError("skin needs 3-D section curves")
    curves = _make_compatible(curves)
    ref = curves[0]
    cw = np.stack([c.homogeneous_control_points for c in curves])       # (k, n, 4)
    uniform = np.allclose(np.diff(ref.knots), np.diff(ref.knots)[0], rtol=0, atol=_KNOT_TOL)
    if align and ref.periodic and uniform:
        cw = np.take_along_axis(cw, alignment_indices(cw[..., :3] / cw[..., 3:])[..., None], axis=1)
    pts = cw[..., :3] / cw[..., 3:]
    caps = [None if c is None else np.asarray(c, dtype=float).reshape(3) for c in (cap_start, cap_end)]
    n = cw.shape[1]
    cap_rows = [[np.concatenate([np.broadcast_to(c, (1, n, 3)), np.ones((1, n, 1))], -1)] if c is not None
                else [] for c in caps]
    rows = np.concatenate(cap_rows[0] + [cw] + cap_rows[1])                 # (K, n, 4)
    K = rows.shape[0]
    if K < 2:
        raise ValueError("skin needs at least two sections (curves plus caps)")
    all_pts = rows[..., :3] / rows[..., 3:]
    v = _section_params(all_pts) if v_params is None else _user_params(np.asarray(v_params, float), pts, caps)
    first = len(cap_rows[0])
    surface = loft(rows, ref.degree, ref.knots, ref.periodic, v, degree_v, n_rows, smoothing)
    return (surface, v[first:first + len(curves)]) if return_params else surface


def loft(rows, degree_u: int, knots_u, periodic_u: bool, v, degree_v: int = 3,
         n_rows: int | None = None, smoothing: float = 0.0) -> NurbsSurface:
    """The last step of :func:`skin`, on arrays: a surface through compatible, aligned sections.

    rows (K, n, 3) Cartesian or (K, n, 4) homogeneous control points of K sections sharing
    ``degree_u``, ``knots_u`` and ``periodic_u``; v (K,) increasing parameters on [0, 1].
    Interpolates every control-point column (A9.1), or approximates it with ``n_rows`` control
    rows (see :func:`skin`). For callers that already hold many sections as one array (the
    reconstruction), this skips building a NurbsCurve per section.
    """
    rows = np.asarray(rows, dtype=float)
    if rows.shape[-1] == 3:
        rows = np.concatenate([rows, np.ones(rows.shape[:-1] + (1,))], -1)
    K = rows.shape[0]
    q = min(int(degree_v), K - 1)
    rational = not np.all(rows[..., 3] == 1.0)
    data = rows if rational else rows[..., :3]
    if n_rows is None or n_rows >= K:
        knots_v = kn.clamped_from_params(v, K, q)
        net = solve_banded_system(basis_matrix(knots_v, q, v, K), data)
    else:  # approximate across the sections instead: fewer control rows, ends kept exactly
        knots_v, net = approximate_fixed_ends(v, data.reshape(K, -1), max(int(n_rows), q + 1), q, smoothing)
        net = net.reshape(-1, *data.shape[1:])
    net = net.transpose(1, 0, 2)                                            # (n, rows, c)
    weights = net[..., 3] if rational else None
    ctrl = net[..., :3] / net[..., 3:] if rational else net
    return NurbsSurface(degree_u, q, knots_u, knots_v, ctrl, weights, periodic_u=periodic_u)


def _user_params(v: np.ndarray, pts: np.ndarray, caps) -> np.ndarray:
    """Curve parameters plus cap parameters (see :func:`skin`), mapped to [0, 1]."""
    if v.shape != (pts.shape[0],) or np.any(np.diff(v) <= 0):
        raise ValueError("v_params must be strictly increasing, one per curve")
    def rate(a, b):                      # parameter per unit of averaged chord between curves a, b
        return (v[b] - v[a]) / _mean_chord(pts[b], pts[a]) if v.size > 1 else 1.0
    ends = []
    if caps[0] is not None:
        ends.append(v[0] - rate(0, 1) * _mean_chord(pts[0], caps[0]))
    if caps[1] is not None:
        ends.append(v[-1] + rate(-2, -1) * _mean_chord(pts[-1], caps[1]))
    v = np.sort(np.concatenate([ends, v]))
    return (v - v[0]) / (v[-1] - v[0])
