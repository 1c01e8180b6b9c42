"""Smooth convex sections from the support function that the drawings give (paper §2, Fig. 4).

A slice component of the exact hull is a convex polygon P, the intersection of one strip per
view. Its support function h(phi) = max_{x in P} x . e(phi), e(phi) = (cos phi, sin phi), is what
the drawings say only at the view normals: h(t) and h(t + pi) are the ends of view t's run.
Between them the polygon's corners are only an upper bound, which is why the hull looks faceted.

Here h^2 is interpolated by a periodic cubic spline in phi through its values at the known
directions where the polygon has an edge (about a centre that moves smoothly with the polygon,
so the result does not depend on where the origin is), capped by the polygon's own support
(never outside the hull), and made convex on a fine grid of directions (the discrete Wulff
shape: a line x . e_j = h_j that the neighbouring lines cut off is lowered onto their meeting
point). The boundary is the envelope of the support lines, x(phi) = h e + h' e', sampled as the
meeting points of neighbouring grid lines. The drawn outlines are touched (where the spline of
a thin or boxy section bends the wrong way there and the Wulff shape cuts one off, the shape is
joined to a disc that touches it, `_touching`), the corners in between are round, and samples
are spaced half by arc length and half by normal, so that like samples of neighbouring sections
sit at like normals and the sections loft without a twist.
"""
from __future__ import annotations

import math

import cv2
import numpy as np

from toonstudio.reconstruction.polyline import padded_polygons

__all__ = ["known_directions", "periodic_spline_matrix", "grazing_edges", "steady_free_edges", "support_sections"]

_CONVEX_PASSES = 30   # lowering passes; a cap kink needs a few, a long overshoot is settled exactly
_TOUCH_RAMP = 2e-3             # a drawn edge missed by this share of the section's size is joined wholly, less in part


def known_directions(angles_deg) -> np.ndarray:
    """The distinct outward normals (M,) in [0, 2 pi), sorted, that views at these angles see.

    View t sees the run ends along +e_t and -e_t; views 180 degrees apart see the same two.
    """
    t = np.radians(np.asarray(angles_deg, float))
    phis = np.mod(np.concatenate([t, t + math.pi]), 2 * math.pi)
    phis = np.sort(phis)
    keep = np.r_[True, np.diff(phis) > 1e-9]
    if phis[keep][0] + 2 * math.pi - phis[keep][-1] <= 1e-9 and keep.sum() > 1:
        keep[np.flatnonzero(keep)[-1]] = False
    return phis[keep]


def periodic_spline_matrix(knots: np.ndarray, at: np.ndarray, period: float = 2 * math.pi) -> np.ndarray:
    """(len(at), M) matrix S: S @ y is the periodic cubic interpolating spline through (knots, y)
    evaluated at `at`.

    knots: (M,) increasing in [0, period). The spline's second derivatives m solve the cyclic
    tridiagonal system h_{i-1} m_{i-1} + 2 (h_{i-1} + h_i) m_i + h_i m_{i+1}
    = 6 ((y_{i+1} - y_i) / h_i - (y_i - y_{i-1}) / h_{i-1}) (de Boor, A Practical Guide to
    Splines, ch. IV); it is solved once for the identity, so any y costs one product. With M < 3
    the spline is the constant mean (M = 1) or a cosine-like periodic cubic through two values.
    """
    x = np.asarray(knots, float)
    M = len(x)
    if M == 1:
        return np.ones((len(at), 1))
    h = np.diff(np.r_[x, x[0] + period])                     # h_i = x_{i+1} - x_i, cyclic
    i = np.arange(M)
    prev = (i - 1) % M
    A = np.zeros((M, M))
    np.add.at(A, (i, i), 2 * (h[prev] + h))
    np.add.at(A, (i, prev), h[prev])
    np.add.at(A, (i, (i + 1) % M), h)
    B = np.zeros((M, M))
    np.add.at(B, (i, (i + 1) % M), 6 / h)
    np.add.at(B, (i, i), -6 / h - 6 / h[prev])
    np.add.at(B, (i, prev), 6 / h[prev])
    Mm = np.linalg.solve(A, B)                                # (M, M): m = Mm @ y
    q = np.mod(np.asarray(at, float) - x[0], period) + x[0]
    j = np.clip(np.searchsorted(x, q, side="right") - 1, 0, M - 1)
    hj = h[j]
    a = (x[j] + hj - q) / hj                                   # weight of knot j
    b = 1 - a                                                  # weight of knot j + 1
    S = np.zeros((len(q), M))
    rows = np.arange(len(q))
    nxt = (j + 1) % M
    np.add.at(S, (rows, j), a)
    np.add.at(S, (rows, nxt), b)
    S += ((a ** 3 - a) * hj ** 2 / 6)[:, None] * Mm[j] + ((b ** 3 - b) * hj ** 2 / 6)[:, None] * Mm[nxt]
    return S


def unit_normals(angles) -> np.ndarray:
    """The unit vectors (M, 2) e(phi) = (cos phi, sin phi) at angles (M,) radians."""
    angles = np.asarray(angles, float)
    return np.stack([np.cos(angles), np.sin(angles)], 1)


def grazing_edges(polygons: list[np.ndarray], slice_of: list[int], directions: np.ndarray,
                  ratio: float = 0.5) -> np.ndarray:
    """Which polygons' edges (P, M) bool along the known normals (M,) only graze an outline that
    another component of the same slice draws: shorter than `ratio` times that component's edge
    on the same line.

    polygons: convex (k, 2) CCW slice components; slice_of (P,) their slices. A view's run end at
    a slice is one line x . e_j = c, and every component that reaches it has an edge there. Where
    a chin overhangs a chest in a three-quarter view, the chest's box corner just grazes the line
    that the chin draws, for a few rows: that short edge says nothing of the chest (the chin makes
    the outline), and holding the chest's section out to it makes boxy sections at those heights
    between round ones, ledges across the body. Such edges are left to be interpolated across,
    like corners (`support_sections`' `unknown`); the outline is still drawn by the other. So
    is an ear's edge on the line that the head beside it draws in a profile, which no view
    separates from the head: held, it would make the ear as deep as the head."""
    M = len(directions)
    out = np.zeros((len(polygons), M), bool)
    slice_of = np.asarray(slice_of)
    _, of_slice, count = np.unique(slice_of, return_inverse=True, return_counts=True)
    shared = np.flatnonzero(count[of_slice.ravel()] > 1)                               # in a slice with others
    if shared.size == 0:
        return out
    shared = shared[np.argsort(slice_of[shared], kind="stable")]
    V = padded_polygons([polygons[p] for p in shared])                                 # (Q, K, 2)
    known = unit_normals(directions)
    across = np.stack([-known[:, 1], known[:, 0]], 1)
    size = float(np.abs(V).max())
    proj, side = V @ known.T, V @ across.T                                             # (Q, K, M)
    top = proj.max(axis=1)                                                             # the lines, (Q, M)
    on = proj >= top[:, None, :] - 1e-9 * size                                         # the edges' vertices
    length = np.where(on, side, -np.inf).max(1) - np.where(on, side, np.inf).min(1)     # (Q, M)
    # the components of a slice side by side: (slices, most components a slice has, M)
    group = np.r_[0, np.cumsum(np.diff(slice_of[shared]) != 0)]                      # shared is by slice
    rank = np.arange(shared.size) - np.searchsorted(group, group)
    lines = np.full((group.max() + 1, rank.max() + 1, M), np.nan)
    lengths = np.zeros(lines.shape)
    lines[group, rank], lengths[group, rank] = top, length
    same = np.abs(lines[:, :, None] - lines[:, None, :]) <= 1e-6 * size                 # NaN: never
    longest = np.where(same, lengths[:, None], 0.0).max(axis=2)[group, rank]            # (Q, M)
    out[shared] = length < ratio * longest
    return out


def _support(V: np.ndarray, centre: np.ndarray, e: np.ndarray) -> np.ndarray:
    """Support values (P, D) of padded polygons V (P, K, 2) about `centre` (P, 2) along e (D, 2)."""
    P, K, _ = V.shape
    return ((V - centre[:, None, :]).reshape(P * K, 2) @ e.T).reshape(P, K, -1).max(axis=1)


def _centres(V: np.ndarray, counts: np.ndarray, known: np.ndarray, e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centres (P, 2) that move smoothly with the polygons V (P, K, 2), and the polygons'
    support values about them along the directions e (P, N).

    The least-squares point c on the middle lines of the polygons' extents along the known
    normals (M, 2) (they come in opposite pairs, so this minimises sum_j (c . e_j - h_j)^2). A
    vertex mean would jump when a corner appears, and the interpolated shape with it. Along a
    direction no view sees (views all parallel) the vertex mean stands in, and so it does for a
    polygon whose c is not strictly inside it (along the directions e (N, 2)).
    """
    valid = np.arange(V.shape[1])[None, :] < counts[:, None]
    mean = np.stack([(V[:, :, d] * valid).sum(1) / counts for d in (0, 1)], 1)
    gram = known.T @ known
    inverse = np.linalg.pinv(gram)
    centre = _support(V, np.zeros_like(mean), known) @ known @ inverse + mean @ (np.eye(2) - inverse @ gram)
    support = _support(V, centre, e)
    outside = support.min(axis=1) <= 0
    centre[outside] = mean[outside]
    if outside.any():
        support[outside] = _support(V[outside], centre[outside], e)
    return centre, support


def _support_and_edges(V: np.ndarray, counts: np.ndarray, centre: np.ndarray,
                       e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Support values (P, D) along e (D, 2) of padded polygons V (P, K, 2) with counts (P,)
    vertices, and whether each has an edge there (P, D) bool: its two highest vertices tie (to
    1e-9 of its size), not a lone corner."""
    x, y = V[:, :, 0] - centre[:, :1], V[:, :, 1] - centre[:, 1:]
    proj = x[:, :, None] * e[None, None, :, 0] + y[:, :, None] * e[None, None, :, 1]     # (P, K, D)
    proj[np.arange(V.shape[1])[None, :] >= counts[:, None]] = -np.inf                   # not the padding
    top = -np.partition(-proj, 1, axis=1)[:, :2]                                        # (P, 2, D)
    size = top[:, 0].max(axis=1, keepdims=True)
    return top[:, 0], top[:, 0] - top[:, 1] <= 1e-9 * size


def steady_free_edges(free: np.ndarray, parts: list[list[int]], shortest: int) -> np.ndarray:
    """The flags free (P, M) (`grazing_edges`) with each run of held edges along a part shorter
    than `shortest` slices, between slices where the edge is free, freed too.

    parts: each part's rows into free, bottom to top. Whether an edge grazes is decided slice by
    slice, and where another component of the slice changes (a band's cut ends beside an ear) an
    ear's edge can count as drawn for a few slices between many where it does not: held there,
    those sections reach out as deep as the head, a blade across the ear. A short run of free
    edges between held ones stays (a chin's shadow on a chest for a few rows)."""
    out = free.copy()
    for rows in parts:
        rows = np.asarray(rows)
        for m in range(free.shape[1]):
            col = free[rows, m]
            cuts = np.flatnonzero(col[1:] != col[:-1]) + 1
            for a, b in zip(cuts[:-1], cuts[1:]):              # the runs with a run on either side
                if not col[a] and b - a < shortest:
                    out[rows[a:b], m] = True
    return out


def support_sections(V: np.ndarray, counts: np.ndarray, directions: np.ndarray, samples: int,
                     unknown: np.ndarray | None = None) -> np.ndarray:
    """Smooth convex boundaries (P, samples, 2) of convex polygons, counter-clockwise from the
    point with outward normal +x, sampled evenly in half arc length, half normal (`_even_out`).

    V: (P, K, 2) counter-clockwise polygons padded with their first vertex; counts (P,) their
    vertex counts; directions: the known normals (M,) from `known_directions`; unknown (P, M)
    bool: normals along which a polygon's edge is no drawn outline (a limb hides it), interpolated
    across like its corners.
    """
    phi = 2 * math.pi * np.arange(samples) / samples
    e = unit_normals(phi)
    known = unit_normals(directions)
    centre, h_poly = _centres(V, counts, known, e)                                      # (P, 2), (P, N)
    h_known, edge = _support_and_edges(V, counts, centre, known)                         # (P, M)
    if unknown is not None:
        edge = edge & ~unknown
    # h^2 is interpolated: for an ellipse about its centre it is a trigonometric quadratic,
    # which the spline follows closely; h itself ripples at an elongated section's ends. Only
    # the normals where the polygon has an edge are drawn outlines: where another view's strip
    # cut a view's strip away, its support is a corner of the hull, and pinning it would keep it.
    spline = np.empty_like(h_poly)
    for mask in np.unique(edge, axis=0):
        rows = np.flatnonzero((edge == mask).all(axis=1))
        use = mask if mask.any() else np.ones_like(mask)
        S = periodic_spline_matrix(directions[use], phi)
        spline[rows] = np.sqrt(np.maximum(h_known[rows][:, use] ** 2 @ S.T, 0.0))
    h = np.maximum(np.minimum(spline, h_poly), 1e-3 * h_poly)
    pinned = np.zeros(h.shape, bool)
    on_grid = np.rint(directions / (2 * math.pi) * samples).astype(int) % samples
    pinned[:, on_grid] = edge
    loops = _touching(_convex(h, h_poly, pinned), e, V - centre[:, None, :], counts, known, h_known, edge)
    return _even_out(loops) + centre[:, None, :]


def _even_out(loops: np.ndarray) -> np.ndarray:
    """Loops (P, N, 2) resampled at even steps of t = (arc length / perimeter + normal / 2 pi) / 2,
    from the point with outward normal +x.

    By normal alone, a corner that the hull keeps gathers many samples in one point and a flat
    side few, and a uniform fit rings at the corner; by arc length alone, samples would no
    longer sit at like normals from section to section. Half of each keeps both in check.
    Point k of a loop is where lines k and k + 1 of `_convex` meet, at normal (k + 1/2) 2 pi / N;
    the first sample is the middle of line 0 between points N - 1 and 0, so a loop symmetric in
    y -> -y gives samples j and -j mirrored (`symmetry.mirror_index`).
    """
    P, N, _ = loops.shape
    start = 0.5 * (loops[:, -1] + loops[:, 0])
    ring = np.concatenate([start[:, None], loops, start[:, None]], axis=1)             # (P, N + 2, 2)
    step = np.linalg.norm(np.diff(ring, axis=1), axis=2)                                # (P, N + 1)
    arc = np.concatenate([np.zeros((P, 1)), np.cumsum(step, axis=1)], axis=1)
    normal = np.r_[0.0, (np.arange(N) + 0.5) / N, 1.0]
    t = 0.5 * (arc / np.maximum(arc[:, -1:], 1e-300) + normal)                           # (P, N + 2)
    target = np.arange(N) / N
    out = np.empty_like(loops)
    for i in range(P):
        out[i, :, 0] = np.interp(target, t[i], ring[i, :, 0])
        out[i, :, 1] = np.interp(target, t[i], ring[i, :, 1])
    return out


def _convex(h: np.ndarray, cap: np.ndarray, pinned: np.ndarray) -> np.ndarray:
    """Boundary points of the discrete Wulff shapes {x : x . e_j <= h_j} (P, N, 2) about the origin.

    h, cap: (P, N) support values on N even directions, h <= cap, cap convex (a polygon's
    support). Line j is cut off by its neighbours when h_j > (h_{j-1} + h_{j+1}) / (2 cos delta)
    (a negative radius of curvature h + h''). Such a line is lowered onto their meeting point,
    unless it is `pinned` (P, N) bool, a drawn outline: then its neighbours are raised instead,
    never past `cap`, so the outline stays touched.
    """
    N = h.shape[1]
    delta = 2 * math.pi / N
    two_cos = 2 * math.cos(delta)
    h, rows = h.copy(), np.arange(len(h))          # the passes go on only where a line is cut off
    # the rows' values, updated in place and taken out again when fewer rows go on
    hr, cr, pr, free, tol = h.copy(), cap, pinned, ~pinned, 1e-9 * cap
    for _ in range(_CONVEX_PASSES):
        pair = _neighbours(hr)
        deficit = np.multiply(hr, two_cos)
        deficit -= pair
        over = deficit > tol
        busy = over.any(axis=1)
        if not busy.any():
            h[rows] = hr
            rows = rows[:0]
            break
        lift = np.where(over & pr, deficit / 2, 0.0)
        np.divide(pair, two_cos, out=hr, where=over & free)
        hr += _neighbours(lift)
        np.minimum(hr, cr, out=hr)
        if not busy.all():
            h[rows] = hr
            rows, hr, cr, pr, free, tol = rows[busy], hr[busy], cr[busy], pr[busy], free[busy], tol[busy]
    else:
        h[rows] = hr
    e = unit_normals(delta * np.arange(N))
    # the meeting point of lines a and b: e_a . x = h_a, e_b . x = h_b; sample j takes the
    # lines on either side of its normal that are not cut off (for most rows j and j + 1)
    a = np.broadcast_to(np.arange(N), h.shape).copy()
    b = (a + 1) % N
    for row in rows:                                  # a long overshoot the passes left: exactly
        a[row], b[row] = _active_lines(h[row], e)
    return _meeting_points(h, e, a, b)


def _meeting_points(h: np.ndarray, e: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Points (P, N, 2) where lines e_a . x = h_a and e_b . x = h_b meet: h (P, N) support values
    on the directions e (N, 2); a, b (P, N) the two lines of each point."""
    rows = np.arange(len(h))[:, None]
    ha, hb, ea, eb = h[rows, a], h[rows, b], e[a], e[b]
    det = ea[..., 0] * eb[..., 1] - ea[..., 1] * eb[..., 0]
    x = (ha * eb[..., 1] - hb * ea[..., 1]) / det
    y = (hb * ea[..., 0] - ha * eb[..., 0]) / det
    return np.stack([x, y], 2)


def _touching(loops: np.ndarray, e: np.ndarray, V: np.ndarray, counts: np.ndarray, known: np.ndarray,
              h_known: np.ndarray, pinned: np.ndarray) -> np.ndarray:
    """Loops (P, N, 2) that touch every pinned outline: where a loop of `_convex` falls short of a
    drawn edge (the spline of an elongated or boxy section bends the wrong way there, and the Wulff
    shape cuts the edge's line off), it is joined to the largest disc inside its polygon tangent to
    that edge: the convex hull of both (support max(h_loop, c . e + r)), so the outline is touched
    and the boundary stays smooth (C1: bitangents between round pieces). A miss under _TOUCH_RAMP
    of the section's size joins the loop to its Minkowski mix with the disc, (1 - s) loop + s disc
    with s the miss over that share (support h_loop + s max(0, h_disc - h_loop)), so that the loops
    of neighbouring heights, one just touching and one just not, stay alike. (Smaller discs, which
    would change less, were tried and leave creases: tight bends at the touch.)

    loops, polygons V (P, K, 2) with counts (P,) vertices: about the same centre, loop point k at
    normal (k + 1/2) 2 pi / N, e (N, 2) the grid's normals; known (M, 2) normals, h_known (P, M) the polygons' support there,
    pinned (P, M) bool the drawn edges.
    """
    # the loop's support along a known normal is at the point of the grid's lines about it
    N = loops.shape[1]
    at = np.floor(np.mod(np.arctan2(known[:, 1], known[:, 0]), 2 * math.pi) / (2 * math.pi) * N).astype(int)
    near = loops[:, (at[:, None] + np.arange(-1, 2)[None, :]) % N]                       # (P, M, 3, 2)
    miss = np.where(pinned, h_known - np.einsum("pmkd,md->pmk", near, known).max(axis=2), 0.0)
    share = np.clip(miss / (_TOUCH_RAMP * np.abs(h_known).max(axis=1, keepdims=True)), 0.0, 1.0)
    rows = np.flatnonzero(share.any(axis=1))
    if not len(rows):
        return loops
    centres, radii = _tangent_discs(V[rows], counts[rows], known, h_known[rows])
    # the loop's support along normal k is at one of the points on line k's ends, k - 1 and k
    mine = loops[rows]
    h = np.maximum((mine * e).sum(axis=2), (np.roll(mine, 1, axis=1) * e).sum(axis=2))   # (R, N)
    rise = np.maximum(centres @ e.T + radii[:, :, None] - h[:, None, :], 0.0)            # (R, M, N)
    h = h + (share[rows][:, :, None] * rise).max(axis=1)
    # the meeting points of lines k and k + 1: x = (h_k e_{k+1} - h_{k+1} e_k) x z / sin(delta)
    following = np.roll(h, -1, axis=1)
    ef = np.roll(e, -1, axis=0)
    out = loops.copy()
    out[rows] = np.stack([h * ef[:, 1] - following * e[:, 1], following * e[:, 0] - h * ef[:, 0]], 2) / math.sin(2 * math.pi / N)
    return out


def _tangent_discs(V: np.ndarray, counts: np.ndarray, known: np.ndarray, h_known: np.ndarray,
                   tries: int = 17) -> tuple[np.ndarray, np.ndarray]:
    """The largest discs inside convex CCW polygons V (P, K, 2) with counts (P,) vertices that are
    tangent to their edges x . e_j = h_j along each normal of known (M, 2) (h_known (P, M)):
    centres (P, M, 2) and radii (P, M).

    A disc tangent at p has centre p - r e_j and lies inside every edge k (outward normal n_k,
    offset c_k) while r (1 - n_k . e_j) <= c_k - p . n_k; p is tried at `tries` points along the edge.
    """
    K = V.shape[1]
    k = np.arange(K)
    valid = k[None, :] < counts[:, None]
    following = np.where(k[None, :] + 1 < counts[:, None], k[None, :] + 1, 0)
    d = np.take_along_axis(V, following[:, :, None], axis=1) - V                    # (P, K, 2) edges
    length = np.linalg.norm(d, axis=2)
    valid &= length > 1e-12 * np.abs(V).max()
    n = np.stack([d[..., 1], -d[..., 0]], 2) / np.maximum(length, 1e-300)[:, :, None]
    c = (n * V).sum(axis=2)                                                          # (P, K)
    scale = np.abs(h_known).max(axis=1)[:, None, None]
    on = valid[:, :, None] & (np.einsum("pkd,md->pkm", V, known) >= h_known[:, None, :] - 1e-9 * scale)
    t = np.stack([-known[:, 1], known[:, 0]], 1)                                    # (M, 2) along each edge
    along = np.einsum("pkd,md->pkm", V, t)
    lo = np.where(on, along, np.inf).min(axis=1)                                     # (P, M)
    hi = np.where(on, along, -np.inf).max(axis=1)
    hi = np.where(np.isfinite(hi), hi, lo)
    at = lo[..., None] + (hi - lo)[..., None] * np.linspace(0.0, 1.0, tries)         # (P, M, T)
    p = h_known[..., None, None] * known[None, :, None, :] + at[..., None] * t[None, :, None, :]   # (P, M, T, 2)
    room = c[:, None, None, :] - np.einsum("pmtd,pkd->pmtk", p, n)                   # (P, M, T, K)
    slope = 1.0 - np.einsum("md,pkd->pmk", known, n)[:, :, None, :]
    tilted = valid[:, None, None, :] & (slope > 1e-9)
    r = np.maximum(np.where(tilted, room / np.where(tilted, slope, 1.0), np.inf).min(axis=3), 0.0)   # (P, M, T)
    best = r.argmax(axis=2)
    radius = np.take_along_axis(r, best[..., None], axis=2)[..., 0]
    touch = np.take_along_axis(p, best[..., None, None].repeat(2, axis=3), axis=2)[:, :, 0]
    return touch - radius[..., None] * known[None], radius


def _neighbours(a: np.ndarray) -> np.ndarray:
    """a[:, j - 1] + a[:, j + 1] (P, N), cyclic in j."""
    out = np.empty_like(a)
    out[:, 1:-1] = a[:, :-2] + a[:, 2:]
    out[:, 0] = a[:, -1] + a[:, 1]
    out[:, -1] = a[:, -2] + a[:, 0]
    return out


def _active_lines(h: np.ndarray, e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For lines e_j . x = h_j (N,), h > 0, the two lines (a_j, b_j) (N,) of the Wulff shape's
    boundary on either side of normal j + 1/2: a line is on the boundary iff its polar point
    e_j / h_j is a corner of the polar points' convex hull."""
    hull = cv2.convexHull((e / h[:, None]).astype(np.float32), returnPoints=False).ravel()
    active = np.sort(hull)
    N = len(h)
    j = np.arange(N)
    k = np.searchsorted(active, j, side="right") - 1     # last active line at or before j
    return active[k % len(active)], active[(k + 1) % len(active)]
