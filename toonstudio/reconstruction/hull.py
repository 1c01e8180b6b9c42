"""The visual hull of turn-around silhouettes, exact in the horizontal plane (paper §2).

Each silhouette, extruded along its view direction, is a generalised cylinder; the visual
hull is their intersection (Triki et al., paper §2: visual hull by silhouette extrusion and
intersection). Views are orthographic about the vertical world axis, so the hull decomposes
into horizontal slices: at height z, view t contributes its silhouette row
floor(baseline_y - scale * z), a set of runs [c0, c1) of pixels (pixel edges), and each run
extrudes to a strip {p in R^2 : u0 <= p . e_t <= u1}, u = (c - axis_x) / scale,
e_t = (cos t, sin t). The slice is the intersection over views of the union of that view's
strips.

Runs in one row are disjoint with gaps between them, so the strips of one view are disjoint
and every connected component of a slice is the intersection of exactly ONE strip per view:
a convex polygon. We compute each slice exactly as a list of convex polygons by clipping:
start from a big box, and for every view replace each polygon by its clips against the
strips its projection interval overlaps (found by binary search on the run edges), dropping
polygons that vanish. All slices are processed at once, as one batch of padded polygons,
so the cost is a few numpy operations per view.

Views 180 degrees apart carry the same information: their strips coincide (the image of one
is the mirror image of the other, u -> -u, so a run [u0, u1] becomes [-u1, -u0] along
e_{t+180} = -e_t, the same strip). They add nothing to the hull except a consistency check.
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from toonstudio.core.frame import ViewFrame

__all__ = ["Hull", "HullError", "ViewFrame", "compute_hull", "hull_mask", "silhouette_runs",
           "polygon_area", "drawn_inside"]


class HullError(ValueError):
    """The visual hull is empty (the views' silhouettes do not intersect), or the input is unusable."""


def polygon_area(poly) -> float:
    """Signed area of a polygon (k, 2): positive when counter-clockwise."""
    p = np.asarray(poly, float)
    if len(p) < 3:
        return 0.0
    x, y = p[:, 0], p[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


@dataclass
class Hull:
    """A visual hull as horizontal slices.

    heights: (S,) world heights z of the slices.
    slices: S lists of convex polygons, each (k, 2) float world (x, y), counter-clockwise.
    The packed arrays (``verts`` (P, K, 2), padded with each polygon's first vertex,
    ``counts`` (P,), ``slice_of`` (P,)) hold the same polygons for vectorised use.
    """

    heights: np.ndarray
    slices: list
    verts: np.ndarray = field(repr=False, default=None)
    counts: np.ndarray = field(repr=False, default=None)
    slice_of: np.ndarray = field(repr=False, default=None)

    @property
    def n_polygons(self) -> int:
        return int(sum(len(s) for s in self.slices))

    def areas(self) -> np.ndarray:
        """(S,) total area of each slice, world units squared."""
        return np.array([sum(polygon_area(p) for p in s) for s in self.slices], float)

    def volume(self) -> float:
        """Sum of slice area x slice spacing (midpoint rule on the slice heights)."""
        h = np.asarray(self.heights, float)
        if len(h) == 0:
            return 0.0
        if len(h) == 1:
            return 0.0
        order = np.argsort(h)
        hs = h[order]
        edges = np.concatenate([[hs[0] - (hs[1] - hs[0]) / 2], (hs[1:] + hs[:-1]) / 2,
                                [hs[-1] + (hs[-1] - hs[-2]) / 2]])
        return float(np.dot(self.areas()[order], np.diff(edges)))


# ----------------------------------------------------------------------------- runs

@dataclass(frozen=True)
class _Runs:
    """All silhouette runs of one view, sorted by (row, column). Runs are [c0, c1) in pixels."""

    row: np.ndarray     # (M,) int64
    c0: np.ndarray      # (M,) int64
    c1: np.ndarray      # (M,) int64
    ptr: np.ndarray     # (H + 1,) int64: runs of row r are ptr[r]:ptr[r+1]
    width: int

    @property
    def height(self) -> int:
        return len(self.ptr) - 1

    def key0(self, stride):
        return self.row * float(stride) + self.c0

    def key1(self, stride):
        return self.row * float(stride) + self.c1


def silhouette_runs(sil: np.ndarray):
    """Runs of a silhouette, every row at once. sil: (H, W) bool.

    Returns (row, c0, c1, ptr): (M,) int arrays of the runs [c0, c1) (pixel edges) sorted by
    row then column, and ptr (H + 1,) so row r's runs are ptr[r]:ptr[r+1].
    """
    r = _runs(sil)
    return r.row, r.c0, r.c1, r.ptr


def _runs(sil: np.ndarray) -> _Runs:
    s = np.asarray(sil)
    if s.ndim != 2:
        raise HullError(f"a silhouette must be a 2-D (H, W) mask, got shape {s.shape}")
    h, w = s.shape
    # rows laid end to end with a False column between them, so runs never cross rows
    p = np.zeros((h, w + 1), bool)
    p[:, :w] = s
    flat = p.ravel()
    edges = np.flatnonzero(flat[1:] != flat[:-1]) + 1  # starts and ends, alternating
    if flat[0]:
        edges = np.concatenate([[0], edges])
    starts, ends = edges[0::2], edges[1::2]
    rs = starts // (w + 1)
    c0 = starts - rs * (w + 1)
    c1 = ends - rs * (w + 1)
    ptr = np.zeros(h + 1, np.int64)
    np.cumsum(np.bincount(rs, minlength=h), out=ptr[1:])
    return _Runs(rs.astype(np.int64), c0.astype(np.int64), c1.astype(np.int64), ptr, w)


def _runs_at_heights(sil: np.ndarray, frame: ViewFrame, z: np.ndarray, sigma: float) -> _Runs:
    """Runs with sub-pixel ends at heights z (S,): "row" s of the result is height z[s].

    A drawn outline is a smooth curve, but a silhouette's rows end on whole pixels, and a view
    drawn at another scale than view 0 sees each slice through the nearest of its rows; both
    make slice outlines step from slice to slice, and the skinned surface shows terraces. Here
    the mask is blurred across rows only (sigma px), sampled at each height by linear
    interpolation between rows, and each run ends where that profile crosses 0.5 (linear
    interpolation between pixel centres). A straight vertical edge stays exactly on its pixel
    edge, a view's own row centres give its own rows, and the gaps within a row never close.
    """
    s = np.asarray(sil, np.float32)
    h, w = s.shape
    k = 2 * int(np.ceil(3 * sigma)) + 1
    kernel = cv2.getGaussianKernel(k, sigma).astype(np.float32)
    blur = cv2.sepFilter2D(s, -1, np.ones((1, 1), np.float32), kernel, borderType=cv2.BORDER_CONSTANT)
    padded = np.zeros((h + 2, w + 2), np.float32)  # a zero row above and below, a zero column each side
    padded[1:-1, 1:-1] = blur
    y = np.clip(frame.baseline_y - frame.scale * np.asarray(z, float) - 0.5, -1.0, float(h))  # row-centre units
    r0 = np.floor(y).astype(np.int64)
    f = (y - r0).astype(np.float32)[:, None]
    profile = (1 - f) * padded[r0 + 1] + f * padded[np.minimum(r0 + 2, h + 1)]  # (S, w + 2)
    inside = profile >= 0.5
    rs, js = np.nonzero(inside[:, 1:] != inside[:, :-1])  # between padded columns j and j + 1
    a, b = profile[rs, js], profile[rs, js + 1]
    x = js - 0.5 + (a - 0.5) / (a - b)  # the centre of padded column j sits at j - 0.5
    starts = inside[rs, js + 1]
    row = rs[starts]
    ptr = np.zeros(len(z) + 1, np.int64)
    np.cumsum(np.bincount(row, minlength=len(z)), out=ptr[1:])
    return _Runs(row.astype(np.int64), x[starts].astype(float), x[~starts].astype(float), ptr, w)


# ----------------------------------------------------------------------------- clipping

def _clip(V, n, a, b):
    """Clip a batch of convex polygons by the half-planes a . p <= b.

    V: (P, K, 2) vertices (counter-clockwise, padded past n with the first vertex),
    n: (P,) vertex counts, a: (P, 2), b: (P,). Returns (V', n') in the same layout;
    polygons clipped away get n' < 3. A vertex on the line is kept and makes no new vertex,
    so no duplicates appear and a convex polygon keeps at most one vertex per line.
    """
    P, K, _ = V.shape
    if P == 0:
        return V, n
    d = V[:, :, 0] * a[:, 0, None] + V[:, :, 1] * a[:, 1, None] - b[:, None]
    ar = np.arange(K)
    valid = ar[None, :] < n[:, None]
    nxt = ar[None, :] + 1
    nxt = np.where(nxt < n[:, None], nxt, 0)
    dn = np.take_along_axis(d, nxt, axis=1)
    keep = (d <= 0) & valid
    cross = valid & (((d < 0) & (dn > 0)) | ((d > 0) & (dn < 0)))
    if not cross.any():  # nothing cut: each polygon is wholly in or wholly out
        outside = ((d > 0) & valid).any(axis=1)  # convex and uncut: wholly on one side
        return V, np.where(outside, 0, n)
    emit = keep.astype(np.int64) + cross
    pos = np.cumsum(emit, axis=1) - emit
    n2 = emit.sum(axis=1)
    K2 = max(int(n2.max()), 1)
    out = np.empty((P, K2, 2))
    base = (np.arange(P) * K2)[:, None]
    flat = out.reshape(-1, 2)
    kp, ki = np.nonzero(keep)
    flat[(base + pos)[kp, ki]] = V[kp, ki]
    cp, ci = np.nonzero(cross)
    cj = nxt[cp, ci]
    di, dj = d[cp, ci], d[cp, cj]
    t = (di / (di - dj))[:, None]
    vi = V[cp, ci]
    flat[(base + pos)[cp, ci] + keep[cp, ci]] = vi + t * (V[cp, cj] - vi)
    ar2 = np.arange(K2)
    pad = ar2[None, :] >= n2[:, None]
    if pad.any():
        out = np.where(pad[:, :, None], out[:, :1, :], out)
    return out, n2


def _areas(V):
    """Areas (P,) of padded counter-clockwise polygons (the padding repeats the first vertex)."""
    x, y = V[:, :, 0], V[:, :, 1]
    xn, yn = np.roll(x, -1, axis=1), np.roll(y, -1, axis=1)
    return 0.5 * (x * yn - xn * y).sum(axis=1)


def _compact(V, n, sid, keep):
    V, n, sid = V[keep], n[keep], sid[keep]
    if len(n):
        K = int(n.max())
        if K < V.shape[1]:
            V = V[:, :K]
    return V, n, sid


# ----------------------------------------------------------------------------- hull

def _check_inputs(silhouettes, frames):
    if len(silhouettes) == 0:
        raise HullError("no views: the visual hull needs at least one silhouette")
    if len(silhouettes) != len(frames):
        raise HullError(f"{len(silhouettes)} silhouettes but {len(frames)} view frames")
    for i, (s, f) in enumerate(zip(silhouettes, frames)):
        if not isinstance(f, ViewFrame):
            raise TypeError(f"frames[{i}] must be a ViewFrame, got {type(f).__name__}")
        if np.ndim(s) != 2:
            raise HullError(f"silhouette {i} must be a 2-D (H, W) mask, got shape {np.shape(s)}")


def _common_height_range(runs, frames):
    """[z_lo, z_hi] where every view has silhouette rows, from the rows' continuous extents."""
    lo, hi = -math.inf, math.inf
    for r, f in zip(runs, frames):
        rows = np.nonzero(np.diff(r.ptr) > 0)[0]
        if len(rows) == 0:
            return None
        # row r covers rows [r, r+1): heights ((baseline - r - 1) / s, (baseline - r) / s]
        lo = max(lo, (f.baseline_y - rows.max() - 1) / f.scale)
        hi = min(hi, (f.baseline_y - rows.min()) / f.scale)
    return (lo, hi) if lo < hi else None


def _default_heights(runs, frames):
    f0 = frames[0]
    z = f0.height_of_row(np.arange(runs[0].height))
    ok = np.ones(len(z), bool)
    for r, f in zip(runs, frames):
        rr = f.row_of_height(z)
        inside = (rr >= 0) & (rr < r.height)
        nonempty = np.zeros(len(z), bool)
        nonempty[inside] = np.diff(r.ptr)[rr[inside]] > 0
        ok &= nonempty
    return z[ok]


def compute_hull(silhouettes, frames, heights=None, subpixel_sigma: float = 0.0) -> Hull:
    """The exact visual hull of the views, as horizontal slices of convex polygons (paper §2).

    silhouettes: list of (H_i, W_i) bool masks, one per view.
    frames: list of ViewFrame, one per view (orthographic about the vertical axis).
    heights: None (default) for the centres of view 0's image rows where every view has a
        nonempty row, z = frames[0].height_of_row(r); a positive number for slices that far
        apart over the height range every view covers; or an array (S,) of heights.
    Returns a Hull: heights (S,) and slices, S lists of counter-clockwise (k, 2) polygons.
    A slice at a height where some view has no silhouette row is empty. With parallel views
    only (one view, or views 180 degrees apart) the hull is unbounded along the view
    direction; it is then cut by a box ten times the images' extent.
    subpixel_sigma > 0 samples every view at each slice height with sub-pixel run ends, from a
    vertical blur of that many pixels (see `_runs_at_heights`), for smooth rather than stepped
    slices; 0 gives the exact hull of the pixel silhouettes.
    Raises HullError when the hull is empty (the views do not intersect).
    """
    _check_inputs(silhouettes, frames)
    runs = [_runs(s) for s in silhouettes]
    if heights is None:
        z = _default_heights(runs, frames)
        if len(z) == 0:
            raise HullError("the visual hull is empty: no image row of view 0 has silhouette pixels "
                            "in every view (check the views' baseline_y and scale)")
    elif np.ndim(heights) == 0:
        step = float(heights)
        if not step > 0:
            raise ValueError(f"a height step must be > 0, got {heights!r}")
        rng = _common_height_range(runs, frames)
        if rng is None:
            raise HullError("the visual hull is empty: the views' silhouettes share no height range "
                            "(check the views' baseline_y and scale)")
        z = np.arange(rng[0] + step / 2, rng[1], step)
    else:
        z = np.asarray(heights, float).ravel()
    z = np.asarray(z, float)
    if not np.all(np.isfinite(z)):
        raise ValueError("slice heights must be finite")
    S = len(z)
    if subpixel_sigma > 0:
        runs = [_runs_at_heights(s, f, z, subpixel_sigma) for s, f in zip(silhouettes, frames)]

    # rows of every view at every height (-1: none)
    rows = []
    alive = np.ones(S, bool)
    for r, f in zip(runs, frames):
        if subpixel_sigma > 0:
            rr = np.arange(S)
        else:
            rr = f.row_of_height(z) if S else np.zeros(0, np.int64)
        rr = np.atleast_1d(rr)
        ok = (rr >= 0) & (rr < r.height)
        cnt = np.zeros(S, np.int64)
        cnt[ok] = np.diff(r.ptr)[rr[ok]]
        alive &= cnt > 0
        rows.append(np.where(ok, rr, -1))

    big = _box_half_size(silhouettes, frames)
    sid = np.nonzero(alive)[0]
    P = len(sid)
    box = np.array([[-big, -big], [big, -big], [big, big], [-big, big]])
    V = np.broadcast_to(box, (P, 4, 2)).copy()
    n = np.full(P, 4, np.int64)
    min_area = 1e-10 / max(f.scale for f in frames) ** 2

    for vi in _view_order(frames):
        if len(n) == 0:
            break
        V, n, sid = _clip_by_view(V, n, sid, runs[vi], frames[vi], rows[vi], min_area)

    if len(n) == 0:
        raise HullError("the visual hull is empty: the views' silhouettes do not intersect "
                        "(check the views' angles, axis_x, baseline_y and scale)")
    return _pack(z, V, n, sid)


def _clip_by_view(V, n, sid, r: _Runs, f: ViewFrame, rows: np.ndarray, min_area: float):
    """The polygons (V (P, K, 2), n (P,), sid (P,): slice) clipped by one view's strips: each
    replaced by its clips against the strips of the runs its projection interval overlaps in the
    view's row for its slice (rows (S,): that row, -1 for none), less those cut to under min_area
    (world units squared). Returns (V, n, sid) compacted."""
    e = f.direction
    stride = r.width + 4
    k0, k1 = r.key0(stride), r.key1(stride)
    prow = rows[sid]
    proj = V[:, :, 0] * e[0] + V[:, :, 1] * e[1]  # padding repeats vertex 0: min/max unaffected
    cmin = f.axis_x + f.scale * proj.min(axis=1)
    cmax = f.axis_x + f.scale * proj.max(axis=1)
    lim_lo, lim_hi = -1.0, r.width + 1.0
    qlo = prow * float(stride) + np.clip(cmin, lim_lo, lim_hi)
    qhi = prow * float(stride) + np.clip(cmax, lim_lo, lim_hi)
    i0 = np.searchsorted(k1, qlo, side="right")  # first run ending after the interval starts
    i1 = np.searchsorted(k0, qhi, side="left")   # first run starting at/after it ends
    cnt = np.where(prow >= 0, np.maximum(i1 - i0, 0), 0)
    total = int(cnt.sum())
    if total == 0:
        return V[:0], n[:0], sid[:0]
    rep = np.repeat(np.arange(len(n)), cnt)
    first = np.cumsum(cnt) - cnt
    run = i0[rep] + (np.arange(total) - first[rep])
    c0, c1 = r.c0[run], r.c1[run]
    Vr, nr, sr = V[rep], n[rep], sid[rep]
    # clip only where the strip edge cuts the polygon's interval
    lo_cut = c0 > cmin[rep]
    hi_cut = c1 < cmax[rep]
    u0 = (c0 - f.axis_x) / f.scale
    u1 = (c1 - f.axis_x) / f.scale
    Vr, nr = _clip_subset(Vr, nr, lo_cut, -e, -u0)
    Vr, nr = _clip_subset(Vr, nr, hi_cut, e, u1)
    keep = nr >= 3
    if keep.any():
        cut = lo_cut | hi_cut
        area_ok = np.ones(len(nr), bool)
        idx = np.nonzero(cut & keep)[0]
        if len(idx):
            area_ok[idx] = _areas(Vr[idx]) > min_area
        keep &= area_ok
    return _compact(Vr, nr, sr, keep)


def _box_half_size(silhouettes, frames) -> float:
    """Half-size of a start box that holds the whole hull.

    View i sees |p . e_i| <= U_i (its image's column range), so two views at an angle d to
    each other confine the hull to a parallelogram within (U_i + U_j) / |sin d| of the axis.
    With parallel views only the hull is unbounded: then ten times the images' extent.
    """
    U = np.array([max(abs(f.axis_x), abs(np.shape(s)[1] - f.axis_x)) / f.scale
                  for s, f in zip(silhouettes, frames)])
    t = np.radians([f.angle_deg for f in frames])
    sin = np.abs(np.sin(t[:, None] - t[None, :]))
    ok = sin > 1e-6
    if ok.any():
        bound = ((U[:, None] + U[None, :])[ok] / sin[ok]).min()
        return 1.5 * float(bound) + 1.0
    return 10.0 * max(max(np.shape(s)) / f.scale + abs(f.axis_x) / f.scale + abs(f.baseline_y) / f.scale
                      for s, f in zip(silhouettes, frames))


def _clip_subset(V, n, which, e, off):
    """Clip the polygons selected by `which` (P,) bool by the half-planes a . p <= b."""
    idx = np.nonzero(which)[0]
    if len(idx) == 0:
        return V, n
    a = np.broadcast_to(e, (len(idx), 2))
    b = off[idx] if np.ndim(off) else np.full(len(idx), off)
    Vs, ns = _clip(V[idx], n[idx], a, b)
    K = max(V.shape[1], Vs.shape[1])
    if K > V.shape[1]:
        V = np.concatenate([V, np.broadcast_to(V[:, :1], (len(V), K - V.shape[1], 2))], axis=1)
    if Vs.shape[1] < K:
        Vs = np.concatenate([Vs, np.broadcast_to(Vs[:, :1], (len(Vs), K - Vs.shape[1], 2))], axis=1)
    n = n.copy()
    V[idx] = Vs
    n[idx] = ns
    return V, n


def _view_order(frames):
    """Clip first by view 0, then by the view most nearly perpendicular to it (so polygons get
    bounded at once), then the rest; the result does not depend on the order."""
    m = len(frames)
    if m <= 2:
        return list(range(m))
    e0 = frames[0].direction
    rest = sorted(range(1, m), key=lambda i: abs(float(np.dot(frames[i].direction, e0))))
    return [0] + rest


def _pack(z, V, n, sid) -> Hull:
    # sort by slice, then drop (numerically) repeated consecutive vertices
    o = np.argsort(sid, kind="stable")
    V, n, sid = V[o], n[o], sid[o]
    P, K, _ = V.shape
    ar = np.arange(K)
    valid = ar[None, :] < n[:, None]
    nxt = np.where(ar[None, :] + 1 < n[:, None], ar[None, :] + 1, 0)
    step = np.take_along_axis(V, nxt[:, :, None], axis=1) - V
    scale_len = max(1.0, float(np.abs(V).max()) if V.size else 1.0)
    dup = valid & (np.hypot(step[:, :, 0], step[:, :, 1]) <= 1e-12 * scale_len)
    if dup.any():
        keepv = valid & ~dup
        n = keepv.sum(axis=1)
        pos = np.cumsum(keepv, axis=1) - 1
        K2 = int(n.max())
        out = np.empty((P, K2, 2))
        pp, kk = np.nonzero(keepv)
        out[pp, pos[pp, kk]] = V[pp, kk]
        pad = np.arange(K2)[None, :] >= n[:, None]
        V = np.where(pad[:, :, None], out[:, :1], out)
        good = n >= 3
        V, n, sid = V[good], n[good], sid[good]
    S = len(z)
    slices = [[] for _ in range(S)]
    for p in range(len(n)):
        slices[sid[p]].append(V[p, :n[p]].copy())
    return Hull(heights=np.asarray(z, float), slices=slices, verts=V, counts=n, slice_of=sid)


# ----------------------------------------------------------------------------- raster

def hull_mask(hull: Hull, frame: ViewFrame, angle_deg: float, width: int, height: int) -> np.ndarray:
    """Rasterise the hull as seen at angle_deg in `frame`'s pixel frame: (height, width) uint8, 255 inside.

    Row r shows the slice nearest its centre height frame.height_of_row(r) (none if that is
    more than half a slice spacing away). Each convex polygon fills the pixels whose centres
    fall inside its projection interval onto e = (cos a, sin a): columns
    ceil(axis_x + scale * u_min - 0.5) .. floor(axis_x + scale * u_max - 0.5).
    With the default hull heights and view 0's frame this is exactly the exact visual hull
    render of the benchmark.
    """
    width, height = int(width), int(height)
    out = np.zeros((height, width), np.uint8)
    if width <= 0 or height <= 0:
        return out
    rr, a, b = _row_intervals(hull, frame, angle_deg, width, height)
    # every pixel of every interval, as flat indices (overlaps are simply written twice)
    length = b - a + 1
    first_px = rr * width + a
    off = np.cumsum(length) - length
    idx = np.arange(int(length.sum())) + np.repeat(first_px - off, length)
    out.reshape(-1)[idx] = 255
    return out


def drawn_inside(hull: Hull, frame: ViewFrame, prefix: np.ndarray) -> int:
    """How many drawn pixels `hull_mask(hull, frame, frame.angle_deg, W, H)` covers, without
    drawing it: prefix (H, W + 1) int, each row's running count of drawn pixels (0 first). The
    polygons' column intervals are merged row by row (sorted by start, a running maximum of the
    ends) and each merged interval counts prefix[r, b + 1] - prefix[r, a]."""
    height, width = prefix.shape[0], prefix.shape[1] - 1
    rr, a, b = _row_intervals(hull, frame, frame.angle_deg, width, height)
    if len(rr) == 0:
        return 0
    stride = width + 2
    o = np.lexsort((a, rr))
    rr, a, b = rr[o], a[o], b[o]
    reach = np.maximum.accumulate(rr * stride + b) - rr * stride   # the furthest end so far in the row
    new = np.ones(len(rr), bool)
    new[1:] = (rr[1:] != rr[:-1]) | (a[1:] > reach[:-1] + 1)
    start = np.flatnonzero(new)
    stop = np.append(start[1:], len(rr)) - 1
    rows = rr[start]
    return int((prefix[rows, reach[stop] + 1] - prefix[rows, a[start]]).sum())


def _rows_to_slices(hz: np.ndarray, frame: ViewFrame, height: int) -> tuple[np.ndarray, np.ndarray]:
    """The rows of an image `height` rows tall in `frame` that show a slice of heights hz (S,),
    the one nearest each row's centre height (none when that is more than half a slice spacing
    away): (rows (N,), their slices (N,))."""
    order = np.argsort(hz)
    hs = hz[order]
    zr = frame.height_of_row(np.arange(height))
    j = np.clip(np.searchsorted(hs, zr), 1, max(len(hs) - 1, 1))
    if len(hs) == 1:
        near = np.zeros(height, np.int64)
        tol = 0.5 / frame.scale
    else:
        left, right = hs[j - 1], hs[j]
        near = np.where(np.abs(zr - left) <= np.abs(zr - right), j - 1, j)
        tol = 0.5 * float(np.median(np.diff(hs)))
    ok = np.abs(zr - hs[near]) <= tol * (1 + 1e-9)
    rows = np.nonzero(ok)[0]
    return rows, order[near[rows]]


def _row_intervals(hull: Hull, frame: ViewFrame, angle_deg: float, width: int, height: int):
    """The hull's pixel intervals seen at angle_deg in `frame`'s pixels (as `hull_mask` fills
    them): rows (N,), first and last columns (N,), inclusive, within the image, one a polygon
    of the row's slice."""
    empty = np.zeros(0, np.int64)
    hz = np.asarray(hull.heights, float)
    if hull.verts is None or len(hull.counts) == 0 or len(hz) == 0:
        return empty, empty, empty
    V, sid = hull.verts, hull.slice_of
    t = math.radians(angle_deg)
    e = np.array([math.cos(t), math.sin(t)])
    u = V[:, :, 0] * e[0] + V[:, :, 1] * e[1]
    eps = 1e-7  # a pixel centre exactly on a polygon's edge is inside (the strips are closed)
    lo = np.ceil(frame.axis_x + frame.scale * u.min(axis=1) - 0.5 - eps).astype(np.int64)
    hi = np.floor(frame.axis_x + frame.scale * u.max(axis=1) - 0.5 + eps).astype(np.int64)

    rows, slice_of_row = _rows_to_slices(hz, frame, height)
    if len(rows) == 0:
        return empty, empty, empty

    # polygons of each slice: sid is sorted in the packed hull
    S = len(hz)
    start = np.searchsorted(sid, np.arange(S), side="left")
    stop = np.searchsorted(sid, np.arange(S), side="right")
    cnt = stop[slice_of_row] - start[slice_of_row]
    total = int(cnt.sum())
    if total == 0:
        return empty, empty, empty
    rr = np.repeat(rows, cnt)
    first = np.cumsum(cnt) - cnt
    poly = np.repeat(start[slice_of_row], cnt) + (np.arange(total) - np.repeat(first, cnt))
    a, b = np.maximum(lo[poly], 0), np.minimum(hi[poly], width - 1)
    good = b >= a
    return rr[good], a[good], b[good]


#: a left-out set whose kept views disagree by more than this share of their drawings beyond the
#: set that agrees best is not part of the vote (`voted_hull`)
VOTE_MARGIN = 0.005
#: the band (px) along the outlines that rounding leaves unexplained, not counted as disagreement
_VOTE_BAND_PX = 2


def _disagreement(hull: Hull, silhouettes, frames) -> float:
    """The share of these views' drawn pixels (H_i, W_i) bool that the hull leaves out, less bands
    under _VOTE_BAND_PX wide along the outlines (as `consistency._unexplained` counts them)."""
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * _VOTE_BAND_PX + 1, 2 * _VOTE_BAND_PX + 1))
    gone = drawn = 0
    for s, f in zip(silhouettes, frames):
        seen = hull_mask(hull, f, f.angle_deg, s.shape[1], s.shape[0]) > 0
        gone += int(cv2.morphologyEx((s & ~seen).astype(np.uint8), cv2.MORPH_OPEN, kernel).sum())
        drawn += int(s.sum())
    return gone / max(drawn, 1)


def voted_hull(silhouettes, frames, heights, k: int, subpixel_sigma: float = 0.0) -> Hull:
    """The points that all but at most k views contain (a hull that tolerates k drawings that
    disagree), as slices of convex polygons: the union of the hulls of the views less each k of
    them that the kept views agree on, with each slice's overlapping polygons replaced by their
    convex hull (the union of overlapping convex cells is not convex; its convex hull may keep a
    little more).

    Which left-out sets vote. A per-point vote (every set of k) keeps what any one view alone
    leaves out. A view and its opposite, 180 degrees away, see along the same lines: where one of
    them is drawn in another pose the pair disagree, and each alone carves what the other covers.
    The vote keeps the odd view's missing part (right) but also fills what only its opposite
    carves, the gap between a profile's legs (wrong), and nothing in the two drawings tells which
    is which. The other views do: leaving out the odd view, the rest agree (their hull explains
    their drawings), while any set that keeps it carves the others. So a left-out set votes only
    when its kept views disagree (`_disagreement`: drawn pixels their hull leaves out) by at most
    VOTE_MARGIN more than the set that agrees best, a consensus over the views (as RANSAC keeps the
    hypothesis most data agree with). Drawings that agree let every set vote, as before; one odd
    view leaves only the hull without it; two odd ones (with k = 1) let both sets vote.

    heights: (S,) the slices' heights, shared by all the hulls. k = 0 is `compute_hull`.
    """
    if k <= 0:
        return compute_hull(silhouettes, frames, heights=heights, subpixel_sigma=subpixel_sigma)
    views = range(len(silhouettes))
    parts = []
    for left_out in itertools.combinations(views, k):
        keep = [i for i in views if i not in left_out]
        try:
            part = compute_hull([silhouettes[i] for i in keep], [frames[i] for i in keep],
                                heights=heights, subpixel_sigma=subpixel_sigma)
        except HullError:
            continue
        parts.append((_disagreement(part, [silhouettes[i] for i in keep], [frames[i] for i in keep]), part))
    if not parts:
        raise HullError("the visual hull is empty even with all but %d views voting" % k)
    best = min(d for d, _ in parts)
    pieces = [[] for _ in heights]
    for d, part in parts:
        if d <= best + VOTE_MARGIN:
            for s, polys in enumerate(part.slices):
                pieces[s] += polys
    from scipy.spatial import ConvexHull          # here: scipy.spatial costs 0.3-0.5 s of start-up

    V, sid = [], []
    for s, polys in enumerate(pieces):
        for group in _overlapping_groups(polys):
            points = np.concatenate(group)
            V.append(points[ConvexHull(points).vertices])           # counter-clockwise in 2D
            sid.append(s)
    return packed_hull(heights, [[v for v, s2 in zip(V, sid) if s2 == s] for s in range(len(pieces))])


def packed_hull(heights, slices: list[list[np.ndarray]]) -> Hull:
    """A Hull of these slices (S lists of counter-clockwise convex (k, 2) polygons) at heights (S,)."""
    V = [p for polys in slices for p in polys]
    if not V:
        return Hull(heights=np.asarray(heights, float), slices=[[] for _ in heights],
                    verts=np.zeros((0, 3, 2)), counts=np.zeros(0, int), slice_of=np.zeros(0, int))
    sid = np.array([s for s, polys in enumerate(slices) for _ in polys])
    n = np.array([len(p) for p in V])
    K = int(n.max())
    packed = np.stack([np.concatenate([v, np.repeat(v[:1], K - len(v), axis=0)]) for v in V])
    return _pack(np.asarray(heights, float), packed, n, sid)


def _overlapping_groups(polys: list[np.ndarray]) -> list[list[np.ndarray]]:
    """Convex polygons (k, 2) grouped by overlap (transitively)."""
    parent = list(range(len(polys)))

    def root(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    boxes = [(p.min(axis=0), p.max(axis=0)) for p in polys]
    for i in range(len(polys)):
        for j in range(i + 1, len(polys)):
            if root(i) == root(j) or (boxes[i][1] < boxes[j][0]).any() or (boxes[j][1] < boxes[i][0]).any():
                continue
            area, _ = cv2.intersectConvexConvex(polys[i].astype(np.float32), polys[j].astype(np.float32))
            if area > 0:
                parent[root(j)] = root(i)
    groups: dict[int, list] = {}
    for i, p in enumerate(polys):
        groups.setdefault(root(i), []).append(p)
    return list(groups.values())

