"""Line drawings of a model: visible apparent contours and part boundaries, black on white.

The contours come from the NURBS parts themselves (`toonstudio.core.contours`, paper §3.3): the
contour generator of every part for the camera's view direction, chained into curves and
projected to the view's pixel frame. Hidden lines are removed against the depth buffer of the
tessellated model: the depth buffer is sampled 1.5 px to either side of the fold (along the
normal, which at a contour point lies in the image plane), and the point is visible when the
farther of the two samples (the outside of the fold) is farther than the point by more than a
small tolerance, and the filled model covers a pixel within 2 px (edge-on sheets of no area,
like a flat cap seen from the side, have a contour generator but no silhouette). Sampling
beside the fold rather than on it avoids comparing against the grazing surface itself, whose
depth changes without bound across the contour; taking the farther side needs no orientation of
the surface. An occluder covers both sides. Fold points where the surface is concave along the
view direction are hidden by the surface itself, which covers both sides too. A fold that rests
on another surface (a part's cap rim where the next part goes on) has that surface at its own
depth on the outside and is not drawn. Chains cross edge-on caps in long steps; those are
filled in before the test, so a flat head top is drawn and a cap inside the figure is not.
Ledges are not drawn either: a horizontal surface (|n_z| >= 0.9) seen edge-on inside the figure,
more than 2 px from its outline, on a piece of a part one slice tall that joins its neighbours at
C0 knots (a pole cap, or a straight step between two sections of different size: see
`reconstruction.build.capped_loft`). Those are the visual hull's flat steps, where a slice component
begins, ends or grows beside a part (a belly bulge's underside, a head top between the horns),
not features of the character; on the outline the same points are drawn. Rounded ends, which are
lofted smoothly through their sections, keep their contours.

The figure's outline is always closed: where the coverage buffer's outline runs more than 2 px
from every contour stroke (contour chains can break where parts meet, or visibility flickers
along a grazing rim), that piece of the coverage outline is drawn as a stroke of its own.

Part boundaries are drawn where, in the part-ID buffer, one part's visible region meets another
part's at about the same depth and their surfaces meet at a crease (where they cross or fold),
not where one part runs on smoothly into the next; a depth jump there is an occluding contour,
which the NURBS contours draw already. Hull fragments (parts only a few pixels of the input
drawings tall: one to three slices of the visual hull) are left out of the drawing, and contour
pieces shorter than a few pixels (terracing, slivers) are dropped, so that the drawing reads
cleanly.
"""
from __future__ import annotations

import time
import weakref
from dataclasses import dataclass, field

import cv2
import numpy as np

from toonstudio.core.contours import ContourGrid, default_sections, sample_params_u
from toonstudio.core.mesh import SurfaceToken, adaptive_grid, surface_extent
from toonstudio.nurbs.arrays import nonzero2, span
from toonstudio.render.camera import ViewCamera
from toonstudio.render.renderer import _filled, stroke_box


@dataclass(frozen=True)
class Stroke:
    """A visible polyline in continuous pixel coordinates (column, row) of the output frame."""

    part: int
    xy: np.ndarray          # (m, 2) float64

    @property
    def length(self) -> float:
        return float(np.linalg.norm(np.diff(self.xy, axis=0), axis=1).sum())


@dataclass
class LineDrawing:
    """What `draw_lines` returns: the image and the visible contour strokes drawn in it."""

    image: np.ndarray                       # (H, W, 4) uint8 RGBA, straight alpha
    strokes: list[Stroke]                   # visible apparent contours (what the SVG holds)
    width: int
    height: int
    line_width: float
    timings: dict = field(default_factory=dict)
    boundaries: list = field(default_factory=list)   # part-boundary polylines (m, 2), output pixels
    #: (H, W) uint8, 255 where the model covers the pixel centre (the mask render), when the
    #: hidden-line buffers had the output resolution (supersample 1); else None
    coverage: np.ndarray | None = None


@dataclass(frozen=True)
class LineStyle:
    """How lines mode draws.

    line_width: stroke width, output pixels. min_stroke_px: visible contour pieces spanning
    less than this (largest extent in x or y) are dropped, and part-boundary pieces as short.
    fragment_px: parts less tall than this many pixels of the input drawings are hull fragments
    and left out. boundaries: draw part boundaries. supersample: resolution factor of the
    ID/depth buffers (hidden lines, part boundaries); None: 2 up to 0.3 megapixels, else 1
    (at 1280x720 the two look alike, and 1 costs a third). flat_tol: |n . d| below which a surface
    counts as edge-on (see core.contours). crease_deg: part boundaries are drawn where the two
    parts' surfaces meet at least this angle (crossing or creased), not where one runs on
    smoothly into the other. color: ink colour.
    """

    line_width: float = 2.0
    min_stroke_px: float = 6.0
    fragment_px: float = 3.5
    boundaries: bool = True
    supersample: int | None = None
    flat_tol: float = 0.02
    crease_deg: float = 45.0
    color: tuple = (0, 0, 0)


LEDGE_NZ = 0.9        # |n_z| of an edge-on surface that counts as horizontal (a ledge), see above
OUTLINE_PX = 2.0      # how near the figure's outline (output px) a point counts as on it


def scaled_camera(camera: ViewCamera, k: int) -> ViewCamera:
    """The same view with k times the pixels (same world framing)."""
    if k == 1:
        return camera
    return ViewCamera(camera.width * k, camera.height * k, camera.axis_x * k, camera.baseline_y * k,
                      camera.scale * k, camera.angle_deg, camera.elevation_deg)


def contour_density(surface, px_per_unit: float, tol_px: float = 0.05, max_step_px: float = 4.0):
    """(us, vs): where to sample a part for contour searches at this pixel size.

    Curvature-adaptive (`toonstudio.core.mesh.adaptive_params`): samples at most max_step_px
    apart and denser where the surface turns (chords within tol_px), so the flat caps and sides
    of hull parts cost little; sections stop 2e-3 of the v-domain short of the poles. Surfaces
    that are not periodic in u and open in v get uniform samples, about 1.5 px apart.
    """
    if not surface.periodic_u or surface.periodic_v:
        ring, column = surface_extent(surface)
        n_sections = int(np.clip(np.ceil(column * px_per_unit / 1.5), 8, 2048))
        ku = np.asarray(surface.knots_u)
        u0, u1 = surface.domain_u
        spans = max(1, len(np.unique(ku[(ku >= u0) & (ku <= u1)])) - 1)
        per_span = int(np.clip(np.ceil(ring * px_per_unit / spans / 1.5), 2, 512))
        return sample_params_u(surface, per_span), default_sections(surface, count=n_sections)
    us, vs = adaptive_grid(surface, px_per_unit, tol_px, max_step_px, 2048)
    v0, v1 = surface.domain_v
    eps = 2e-3 * (v1 - v0)
    vs = np.clip(vs, v0 + eps, v1 - eps)
    return us, np.unique(vs)


def fragment_parts(model, fragment_px: float = 3.5) -> np.ndarray:
    """(n_parts,) bool: parts less tall than `fragment_px` pixels of the input drawings."""
    if not model.parts:
        return np.zeros(0, bool)
    scale = float(np.median([v.frame.scale for v in model.views])) if model.views else 1.0
    return np.array([(p.z_range[1] - p.z_range[0]) * scale < fragment_px for p in model.parts])


class ContourCache:
    """ContourGrids per part surface and density level, reused while the surface is unchanged.

    Keyed by surface identity (weakly held) and checked with a `SurfaceToken`, so an edited
    surface gets a new grid. Least recently used grids go beyond max_bytes of sample arrays
    (or max_items grids). One per ModelRenderer (not thread-safe).
    """

    def __init__(self, max_items: int = 512, max_bytes: int = 256 << 20):
        self._items: dict = {}
        self._steps: dict = {}
        self._bytes = 0
        self.max_items, self.max_bytes = max_items, max_bytes

    def step_pieces(self, surface, px_per_unit: float) -> tuple[np.ndarray, np.ndarray]:
        """`_step_pieces` of a surface, remembered while it is unchanged (every frame asks)."""
        key = (id(surface), float(px_per_unit))
        hit = self._steps.pop(key, None)
        if hit is None or hit[0]() is not surface or not hit[1].matches(surface):
            hit = (weakref.ref(surface), SurfaceToken(surface), _step_pieces(surface, px_per_unit))
        self._steps[key] = hit
        while len(self._steps) > self.max_items:
            self._steps.pop(next(iter(self._steps)))
        return hit[2]

    @staticmethod
    def _size(g: ContourGrid) -> int:
        return g.N.nbytes + g.S.nbytes          # N first: it finds S on the way

    @staticmethod
    def _level(px_per_unit: float) -> int:
        return int(np.floor(np.log2(max(px_per_unit, 1e-9)) * 4))     # 2^(1/4) steps

    def _cached(self, surface, level: int) -> ContourGrid | None:
        key = (id(surface), level)
        hit = self._items.pop(key, None)
        if hit is None:
            return None
        if hit[0]() is surface and hit[1].matches(surface):
            self._items[key] = hit
            return hit[2]
        self._bytes -= self._size(hit[2])
        return None

    def grid(self, surface, px_per_unit: float, reuse_px: float | None = None) -> ContourGrid:
        """The grid for px_per_unit, or one made for reuse_px (finer) if that is cached."""
        level = self._level(px_per_unit)
        g = (self._cached(surface, self._level(reuse_px)) if reuse_px else None) or self._cached(surface, level)
        if g is not None:
            return g
        key = (id(surface), level)
        token = SurfaceToken(surface)
        us, vs = contour_density(surface, 2 ** ((level + 1) / 4))
        g = ContourGrid(surface, vs, us=us)
        self._items[key] = (weakref.ref(surface), token, g)
        self._bytes += self._size(g)
        while len(self._items) > 1 and (len(self._items) > self.max_items or self._bytes > self.max_bytes):
            self._bytes -= self._size(self._items.pop(next(iter(self._items)))[2])
        return g


_DEFAULT_CACHE = ContourCache()


def _densified(first: np.ndarray, count: np.ndarray, closed: np.ndarray, xy: np.ndarray, arrays,
               step_px: float = 4.0):
    """Polylines laid end to end (line l: points first[l] .. first[l] + count[l] - 1 of xy (n, 2)
    and of each of `arrays` (n, ...)), with points every step_px or closer: (count (L,), xy,
    arrays) of the new polylines, laid out the same way.

    Chains cross edge-on caps in long steps (the search stops short of the pole): the chord lies
    on the flat cap, where it is the outline (a flat head top) or hidden (a cap inside the
    figure), so its inside points get a visibility test of their own. New points interpolate
    their neighbours linearly; a closed line's last point also gets the chord back to its first.
    """
    last = first + count - 1
    to = np.arange(1, len(xy) + 1)
    to[last] = np.where(closed, first, last)              # an open line's end: a chord to itself
    n = np.maximum(np.ceil(np.linalg.norm(xy[to] - xy, axis=1) / step_px), 1).astype(np.int64)
    i = np.repeat(np.arange(len(xy)), n)
    f = ((np.arange(len(i)) - np.repeat(np.cumsum(n) - n, n)) / np.repeat(n, n))[:, None]
    new = [a[i] + f * (a[to[i]] - a[i]) for a in (xy, *arrays)]
    return np.add.reduceat(n, first), new[0], new[1:]


def _visible_runs(first: np.ndarray, count: np.ndarray, closed: np.ndarray, xy: np.ndarray,
                  vis: np.ndarray, min_px: float) -> list[tuple[int, np.ndarray]]:
    """[(line, (m, 2) points)]: the visible runs of polylines laid end to end (as `_densified`'s)
    with visibility vis (n,), spanning at least min_px (extent, not path length), in order.

    A closed line is a ring through its first point again. Isolated single samples along a ring
    are flipped first (visibility flicker; each end takes its neighbour's value), and a closed
    ring with hidden points starts at its first hidden one, so that no run wraps around.
    """
    size = count + closed                                  # ring lengths
    line = np.repeat(np.arange(len(first)), size)
    ring0 = np.cumsum(size) - size
    t = np.arange(len(line)) - ring0[line]
    v = vis[first[line] + t % count[line]]
    at = np.arange(len(line))
    head, tail = t == 0, t == size[line] - 1
    prev, nxt = v[np.where(head, at + 1, at - 1)], v[np.where(tail, at - 1, np.minimum(at + 1, len(at) - 1))]
    v = np.where((size[line] >= 3) & (prev == nxt) & (v != prev), prev, v)
    hidden = np.where((t < count[line]) & ~v, t, np.iinfo(np.int64).max)
    s = np.minimum.reduceat(hidden, ring0)
    s = np.where(closed & (s < np.iinfo(np.int64).max), s, 0)
    local = (s[line] + t) % count[line]                    # the ring from its first hidden point
    v, pts = v[ring0[line] + local], xy[first[line] + local]
    starts = np.flatnonzero(v & (head | ~np.r_[False, v[:-1]]))
    ends = np.flatnonzero(v & (tail | ~np.r_[v[1:], False])) + 1
    if not starts.size:
        return []
    bounds = np.ravel(np.column_stack([starts, ends]))
    padded = np.vstack([pts, pts[:1]])
    extent = (np.maximum.reduceat(padded, bounds)[::2] - np.minimum.reduceat(padded, bounds)[::2]).max(1)
    keep = (ends - starts >= 2) & (extent >= min_px)
    return [(int(line[a]), pts[a:e]) for a, e in zip(starts[keep].tolist(), ends[keep].tolist())]


def visible_strokes(model, camera: ViewCamera, depth: np.ndarray, k: int = 1, style: LineStyle = LineStyle(),
                    parts=None, cache: ContourCache | None = None, offset_px: float = 1.5,
                    tol_px: float = 2.0, origin=(0, 0), reuse_px: float | None = None) -> list[Stroke]:
    """Visible pieces of the apparent contours of `parts` (indices; default all), output pixels.

    depth: view depth buffer (world units, inf = background) of what occludes, seen by the
    camera scaled k times; it covers that frame's columns origin[0].. and rows origin[1]..
    (multiples of k). Returns strokes of at least style.min_stroke_px pixels. The contours of
    all parts are tested together, laid end to end.
    """
    cache = cache or _DEFAULT_CACHE
    d = camera.view_direction
    b = camera.basis
    tol = tol_px / camera.scale
    ox, oy = origin
    # the filled model within 2 output px: edge-on sheets of (almost) no area, like flat caps
    # seen side-on, have a contour generator but no silhouette; where they stick out of the
    # figure (as the mask and shaded renders show it, at output pixels) they are left out
    filled = np.isfinite(depth).astype(np.uint8)
    if k > 1:                                     # an output pixel is filled if all its samples are
        h, w = filled.shape[0] // k, filled.shape[1] // k
        filled = (filled[:h * k, :w * k].reshape(h, k, w, k).sum((1, 3)) == k * k).astype(np.uint8)
    covered = cv2.dilate(filled, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))).astype(float)
    edge = filled - cv2.erode(filled, np.ones((3, 3), np.uint8), borderValue=0)
    near_outline = _within(edge, OUTLINE_PX)
    shift_k, shift_1 = np.array([ox, oy], float), np.array([ox, oy], float) / k
    curves = [(pi, c) for pi in (range(len(model.parts)) if parts is None else parts)
              for c in cache.grid(model.parts[pi].surface, camera.scale, reuse_px).curves(d, style.flat_tol,
                                                                                          refine=False)
              if len(c) >= 2]
    if not curves:
        return []
    count = np.array([len(c) for _, c in curves])
    xy = camera.project(np.concatenate([c.xyz for _, c in curves]))
    first = np.cumsum(count) - count
    keep = (np.maximum.reduceat(xy, first) - np.minimum.reduceat(xy, first)).max(1) >= style.min_stroke_px
    if not keep.any():
        return []
    on = np.repeat(keep, count)
    curves = [pc for pc, kept in zip(curves, keep) if kept]
    count = count[keep]
    first = np.cumsum(count) - count
    closed = np.array([c.closed for _, c in curves])
    count, xy, (xyz, normal, v) = _densified(
        first, count, closed, xy[on],
        [np.concatenate([getattr(c, name) for _, c in curves]).reshape(-1, width)
         for name, width in (("xyz", 3), ("normal", 3), ("v", 1))])
    first = np.cumsum(count) - count
    part = np.repeat([pi for pi, _ in curves], count)
    v = v[:, 0]
    # the normal in image coordinates (column right, row down): in-plane at the rim.
    # Probe both sides of the fold and keep the farther depth: that is the outside, so
    # the test needs no surface orientation (sections of a reconstruction may turn
    # either way, or both, along a part)
    ns = np.stack([normal @ b[0], -(normal @ b[1])], 1)
    ns /= np.maximum(np.linalg.norm(ns, axis=1), 1e-12)[:, None]
    step = ns * (offset_px / k)
    dz_out = np.maximum(_sample(depth, (xy + step) * k - shift_k), _sample(depth, (xy - step) * k - shift_k))
    vis = (dz_out >= camera.depth(xyz) + tol) & (_sample(covered, xy - shift_1) > 0)
    ledge = np.abs(normal[:, 2]) >= LEDGE_NZ
    for pi in np.unique(part[ledge]).tolist() if model.views else ():
        at = np.flatnonzero(ledge & (part == pi))
        ledge[at] = _on_step(v[at], cache.step_pieces(model.parts[pi].surface, model.views[0].frame.scale))
    vis &= ~ledge | (_sample(near_outline, xy - shift_1) == 1)
    return [Stroke(int(curves[line][0]), run)
            for line, run in _visible_runs(first, count, closed, xy, vis, style.min_stroke_px)]


def _step_pieces(surface, px_per_unit: float, max_px: float = 1.5) -> tuple[np.ndarray, np.ndarray]:
    """(knots (k,), pieces (m,)): the distinct v knots of a surface and the indices of its knot
    spans that are step pieces: spans bounded by C0 joints (knots of multiplicity >= degree, or
    the domain's ends) whose two end rows are at most max_px apart in height, at px_per_unit
    pixels of the input drawings per world unit (a pole cap, or one slice's step between
    sections of different size)."""
    knots, mult = np.unique(np.asarray(surface.knots_v, float), return_counts=True)
    joint = mult >= surface.degree_v
    pieces = np.flatnonzero(joint[:-1] & joint[1:])
    if len(pieces):
        ends = np.unique(np.r_[pieces, pieces + 1])
        z = surface.evaluate_grid(np.linspace(*surface.domain_u, 16), knots[ends])[..., 2]   # (16, ends)
        lo, hi = np.searchsorted(ends, pieces), np.searchsorted(ends, pieces + 1)
        tall = np.maximum(z[:, lo], z[:, hi]).max(0) - np.minimum(z[:, lo], z[:, hi]).min(0)
        pieces = pieces[tall * px_per_unit <= max_px]
    return knots, pieces


def _on_step(v: np.ndarray, steps: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """(m,) bool: whether each v (m,) lies on one of the step pieces `steps` (`_step_pieces`)."""
    knots, pieces = steps
    span = np.clip(np.searchsorted(knots, v, side="right") - 1, 0, len(knots) - 2)
    return np.isin(span, pieces)


def _within(mask: np.ndarray, px: float) -> np.ndarray:
    """(H, W) uint8: 1 at the pixels within px of a non-zero pixel of mask (H, W) uint8, else 0.

    The distance is OpenCV's 3 x 3 chamfer (`distanceTransform`, DIST_L2, mask 3: 0.955 a step,
    1.3693 a diagonal one), so this is `distanceTransform(mask == 0) <= px`, as one dilation by
    the offsets that near (a 2 px reach is the diamond of radius 2): a tenth of the time."""
    r = int(px / 0.955)
    dy, dx = np.abs(np.mgrid[-r:r + 1, -r:r + 1])
    lo, hi = np.minimum(dx, dy), np.maximum(dx, dy)
    kernel = (1.3693 * lo + 0.955 * (hi - lo) <= px).astype(np.uint8)
    return cv2.dilate((mask > 0).astype(np.uint8), kernel, borderType=cv2.BORDER_CONSTANT, borderValue=0)


def _sample(buffer: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """buffer values (n,) at the pixels containing points xy (n, 2) (column, row); inf outside."""
    h, w = buffer.shape
    col, row = np.floor(xy[:, 0]).astype(np.int64), np.floor(xy[:, 1]).astype(np.int64)
    inside = (col >= 0) & (col < w) & (row >= 0) & (row < h)
    out = np.full(len(xy), np.inf)
    out[inside] = buffer[row[inside], col[inside]]
    return out


def boundary_mask(ids: np.ndarray, depth: np.ndarray, tol: float, px_per_unit: float | None = None,
                  crease_deg: float = 0.0) -> np.ndarray:
    """(H, W) bool: pixels where one part meets another at about the same depth (4-neighbours),
    at a crease of at least crease_deg (see `_boundary_cracks`)."""
    out = np.zeros(ids.shape, bool)
    for a, c in _boundary_cracks(ids, depth, tol, px_per_unit, crease_deg):
        out[a] = True
    return out


def _depth_normals(ids: np.ndarray, depth: np.ndarray, px_per_unit: float, rows: np.ndarray,
                   cols: np.ndarray) -> np.ndarray:
    """(k, 3) unit view-space normals at the pixels (rows, cols) (k,) from the depth buffer's slopes
    (world units per world unit across the image): the mean of the differences to the next and
    from the previous pixel along each axis, taken only between pixels of the same part (one-sided
    beside a part boundary, so each side of a boundary gets its own part's normal). Slopes of
    pixels with no same-part neighbour along an axis count as 0."""
    h, w = depth.shape
    here_d, here_id = depth[rows, cols].astype(np.float64), ids[rows, cols]
    slopes = []
    for dr, dc in ((0, 1), (1, 0)):
        total, count = np.zeros(len(rows)), np.zeros(len(rows))
        for step in (1, -1):
            r, c = rows + step * dr, cols + step * dc
            inside = (r >= 0) & (r < h) & (c >= 0) & (c < w)
            r, c = np.clip(r, 0, h - 1), np.clip(c, 0, w - 1)
            with np.errstate(invalid="ignore"):                          # inf - inf off the figure
                diff = (depth[r, c] - here_d) * (step * px_per_unit)
            same = inside & (ids[r, c] == here_id) & np.isfinite(diff)
            total += np.where(same, diff, 0.0)
            count += same
        slopes.append(total / np.maximum(count, 1))
    n = np.stack([-slopes[0], -slopes[1], np.ones(len(rows))], -1)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def _boundary_cracks(ids, depth, tol, px_per_unit=None, crease_deg=0.0):
    """Per direction (down, right): ((rows, cols) of the first pixel of every pixel pair across
    which the part changes at about the same depth, (rows, cols) of the second).

    With px_per_unit (the buffers' pixels per world unit), only pairs whose surface normals
    differ by at least crease_deg: where two parts cross or meet at a crease, not where one
    part's surface runs on smoothly into the next one's (a part ending on another's section).
    """
    creases = bool(px_per_unit and crease_deg > 0)
    cos_max = np.cos(np.radians(crease_deg))
    out = []
    with np.errstate(invalid="ignore"):
        for dy, dx in ((1, 0), (0, 1)):
            h, w = ids.shape[0] - dy, ids.shape[1] - dx
            # the pairs whose ids differ (a few percent of the figure's pixels), then the tests on
            # those only: the same pairs in the same order as testing every pixel
            r, q = nonzero2(ids[:h, :w] != ids[dy:, dx:])
            a, c = ids[r, q], ids[r + dy, q + dx]
            near = (a >= 0) & (c >= 0) & (np.abs(depth[r, q] - depth[r + dy, q + dx]) <= tol)
            r, q = r[near], q[near]
            if creases:                   # a pixel further out on either side: a cap's rim rounds off
                na = _depth_normals(ids, depth, px_per_unit, np.maximum(r - dy, 0), np.maximum(q - dx, 0))
                nc = _depth_normals(ids, depth, px_per_unit, np.minimum(r + 2 * dy, h), np.minimum(q + 2 * dx, w))
                creased = (na * nc).sum(-1) <= cos_max
                r, q = r[creased], q[creased]
            out.append(((r, q), (r + dy, q + dx)))
    return out


def boundary_dots(ids: np.ndarray, depth: np.ndarray, tol: float, min_px: float,
                  px_per_unit: float | None = None, crease_deg: float = 0.0) -> np.ndarray:
    """(n, 2) points (column, row, in the buffers' pixels) on the part boundaries: the midpoints
    between the pixel centres of every crack, without boundary pieces spanning less than min_px
    (creases: see `_boundary_cracks`)."""
    cracks = _boundary_cracks(ids, depth, tol, px_per_unit, crease_deg)
    rows = np.concatenate([r for (r, _), _ in cracks])
    cols = np.concatenate([q for (_, q), _ in cracks])
    if rows.size == 0:
        return np.zeros((0, 2))
    # the pieces labelled on the cracks' own rectangle only (their components are the same)
    r0, c0 = rows.min(), cols.min()
    mask = np.zeros((rows.max() - r0 + 1, cols.max() - c0 + 1), np.uint8)
    mask[rows - r0, cols - c0] = 1
    n, lab, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    big = np.maximum(stats[:, cv2.CC_STAT_WIDTH], stats[:, cv2.CC_STAT_HEIGHT]) >= min_px     # extent
    big[0] = False
    pts = []
    for (r, q), (r2, q2) in cracks:
        keep = big[lab[r - r0, q - c0]]
        pts.append(np.stack([(q[keep] + q2[keep]) / 2 + 0.5, (r[keep] + r2[keep]) / 2 + 0.5], 1))
    return np.concatenate(pts)


def boundary_polylines(dots: np.ndarray) -> list[np.ndarray]:
    """Chain `boundary_dots` into polylines [(m, 2)] through them, in the same pixels.

    Every dot is the midpoint of a crack: the unit edge of the pixel grid between the two
    pixels (a dot at (column + 1/2, row) lies on a horizontal grid edge, one at (column,
    row + 1/2) on a vertical one). The cracks join at pixel corners; a chain runs along cracks
    from corner to corner until a corner where it ends or branches (not two cracks), and a
    closed chain repeats its first dot at the end. Successive dots are at most 1 px apart.
    """
    d2 = np.rint(np.asarray(dots, float).reshape(-1, 2) * 2).astype(np.int64)     # doubled: integers
    horizontal = d2[:, 0] % 2 == 1                       # x half-integer: a horizontal grid edge
    step = np.where(horizontal[:, None], [1, 0], [0, 1])
    ends = np.stack([d2 - step, d2 + step], 1)           # (n, 2 corners, 2), doubled coordinates
    at: dict[tuple, list[int]] = {}
    for i, (a, b) in enumerate(ends.tolist()):
        at.setdefault(tuple(a), []).append(i)
        at.setdefault(tuple(b), []).append(i)
    used = np.zeros(len(d2), bool)
    chains = []

    def walk(corner, crack):
        chain = []
        while True:
            used[crack] = True
            chain.append(crack)
            a, b = map(tuple, ends[crack].tolist())
            corner = b if a == corner else a
            nxt = [c for c in at[corner] if not used[c]]
            if len(at[corner]) != 2 or not nxt:
                return chain + ([chain[0]] if len(at[corner]) == 2 and len(chain) > 2 else [])
            crack = nxt[0]

    starts = [c for c, cracks in at.items() if len(cracks) != 2] + list(at)   # open chains first
    for corner in starts:
        for crack in at[corner]:
            if not used[crack]:
                chains.append(walk(corner, crack))
    return [d2[c] / 2.0 for c in chains if len(c) >= 2]


def outline_gaps(ids: np.ndarray, depth: np.ndarray, k: int, origin, parts, strokes, width: int, height: int,
                 min_px: float) -> list[Stroke]:
    """Pieces of the figure's outline that no stroke runs along: strokes in output pixels.

    ids, depth: the ID buffer (indices into `parts`, -1 = background) and depth buffer, k times
    the output pixels, cropped at origin (as `visible_strokes` takes them). The outline is traced
    on the coverage (boundary pixel centres, within 1/(2k) px of the edge); a point is uncovered
    where it is more than OUTLINE_PX from every stroke, and each uncovered run, one point longer
    at either end so that it meets the strokes, becomes a stroke of the part that covers most of
    it. Outlines of blobs spanning less than min_px (specks) are left out.
    """
    ink = np.zeros((height, width), np.uint8)
    cv2.polylines(ink, [np.rint(s.xy - 0.5).astype(np.int32) for s in strokes], False, 1)
    near_ink = _within(ink, OUTLINE_PX)
    loops, _ = cv2.findContours(np.isfinite(depth).astype(np.uint8), cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
    out = []
    for loop in loops:
        px = loop[:, 0, :]                                           # (m, 2) column, row
        xy = (px + 0.5 + np.asarray(origin, float)) / k
        if len(xy) < 3 or span(xy) < min_px:
            continue
        gap = _sample(near_ink, xy) != 1
        if not gap.any():
            continue
        gap = gap | np.roll(gap, 1) | np.roll(gap, -1)             # reach the strokes at both ends
        for run in _cyclic_runs(gap):
            on = ids[px[run, 1], px[run, 0]]
            part = int(np.asarray(parts)[np.bincount(on[on >= 0]).argmax()]) if (on >= 0).any() else -1
            out.append(Stroke(part, xy[np.r_[run, run[:1]] if len(run) == len(xy) else run]))
    return out


def _cyclic_runs(mask: np.ndarray) -> list[np.ndarray]:
    """Index arrays (ascending around the cycle) of the runs of True in a cyclic mask (n,)."""
    if mask.all():
        return [np.arange(len(mask))]
    s = int(np.argmin(mask))                                         # start at a False
    edges = np.flatnonzero(np.diff(np.r_[0, np.roll(mask, -s).astype(np.int8), 0]))
    return [(np.arange(a, e) + s) % len(mask) for a, e in zip(edges[::2], edges[1::2])]


def _segments(strokes, tol: float = 0.1) -> np.ndarray:
    """(S, 4) segments of the strokes' polylines, simplified within tol pixels."""
    from toonstudio.render.svg import simplify

    segs = [np.hstack([xy[:-1], xy[1:]]) for xy in (simplify(s.xy, tol) for s in strokes) if len(xy) >= 2]
    return np.concatenate(segs) if segs else np.zeros((0, 4))


def draw_lines(renderer, model, meshes, camera: ViewCamera, style: LineStyle = LineStyle(),
               background=(1, 1, 1, 1), cache: ContourCache | None = None,
               reuse_px: float | None = None, fill: tuple | None = None) -> LineDrawing:
    """The model's line drawing in `camera`: visible contours plus part boundaries.

    renderer: a `Renderer`, for the ID and depth buffers of `meshes` (the model's tessellation,
    one mesh per part) and the strokes. background: RGBA in 0..1 (or 0..255), or None for
    transparent (ink only, alpha = coverage). reuse_px: contour grids made for this finer scale
    are taken where cached (`ContourCache.grid`). fill: (colour, background) of the toon mode's
    flat tones, drawn by the same pass as the ID and depth buffers (`Renderer.render_toon`; the
    lines are the same), with the hull fragments: the image is then the ink over them (the toon
    frame) instead of over `background`.
    """
    t0 = time.perf_counter()
    k = style.supersample or (2 if camera.width * camera.height <= 300_000 else 1)
    k = max(1, int(k))
    cam_k = scaled_camera(camera, k)
    fragment = fragment_parts(model, style.fragment_px)
    keep = np.flatnonzero(~fragment)
    tones = None
    if fill is None:
        ids, depth, origin = renderer.render_geometry([meshes[i] for i in keep], cam_k, crop=True, align=k)
    else:
        tones, ids, depth, origin = renderer.render_toon(
            [meshes[i] for i in keep], cam_k, fill[0], k, fill[1], [meshes[i] for i in np.flatnonzero(fragment)],
            align=k)
    t1 = time.perf_counter()
    strokes = visible_strokes(model, camera, depth, k, style, keep, cache, origin=origin, reuse_px=reuse_px)
    strokes += outline_gaps(ids, depth, k, origin, keep, strokes, camera.width, camera.height, style.min_stroke_px)
    t2 = time.perf_counter()
    segs = [_segments(strokes)]
    boundaries = []
    if style.boundaries and len(keep) > 1:
        dots = boundary_dots(ids, depth, 2.0 / camera.scale, style.min_stroke_px * k, cam_k.scale,
                             style.crease_deg)
        boundaries = [(b + origin) / k for b in boundary_polylines(dots)]
        dots = (dots + origin) / k
        segs.append(np.hstack([dots, dots]))
    segs = np.concatenate(segs)
    ink = renderer.render_strokes(segs, camera.width, camera.height, style.line_width)
    image = _compose(ink, style.color, background if tones is None else tones,
                     stroke_box(segs, style.line_width, camera.width, camera.height))
    coverage = None
    if k == 1:              # the ID buffer's coverage, plus the fragments it left out: the mask
        fragments = [meshes[i] for i in np.flatnonzero(fragment)]
        coverage = renderer.render_mask(fragments, camera) if fragments else \
            np.zeros((camera.height, camera.width), np.uint8)
        h, w = depth.shape
        coverage[origin[1]:origin[1] + h, origin[0]:origin[0] + w][np.isfinite(depth)] = 255
    t3 = time.perf_counter()
    return LineDrawing(image, strokes, camera.width, camera.height, style.line_width,
                       {"buffers_ms": 1e3 * (t1 - t0), "contours_ms": 1e3 * (t2 - t1),
                        "ink_ms": 1e3 * (t3 - t2), "total_ms": 1e3 * (t3 - t0)}, boundaries, coverage)


def _unit_rgba(c) -> np.ndarray:
    c = np.asarray([float(x) for x in c], np.float32)
    if c.max(initial=0) > 1:
        c = c / 255
    return np.r_[c, np.ones(4 - len(c), np.float32)] if len(c) < 4 else c


def _compose(ink: np.ndarray, color, background, box=None) -> np.ndarray:
    """(H, W) uint8 ink coverage -> (H, W, 4) uint8 RGBA over the background: None (transparent),
    an RGBA colour, or an (H, W, 4) uint8 straight-alpha image (the toon mode's tones), which
    the ink goes over (Porter-Duff) on its inked pixels only (a few percent of the frame), in
    place: the image is returned. box (x0, y0, x1, y1): the ink is 0 outside it (`stroke_box`),
    so an opaque background is filled there and the ink composited inside only."""
    c = (_unit_rgba(color)[:3] * 255).round().astype(np.uint8)
    h, w = ink.shape
    x0, y0, x1, y1 = (0, 0, w, h) if box is None else box
    if isinstance(background, np.ndarray) and background.ndim == 3:
        out = background
        flat = out.reshape(-1, 4)
        rows, cols = nonzero2(ink[y0:y1, x0:x1])
        inked = (rows + y0) * w + cols + x0
        a = ink.ravel()[inked].astype(np.float32)[:, None] / 255
        under = flat[inked].astype(np.float32)
        ab = under[:, 3:] / 255
        alpha = a + ab * (1 - a)
        rgb = (c * a + under[:, :3] * ab * (1 - a)) / np.maximum(alpha, 1e-6)
        flat[inked] = np.concatenate([rgb + 0.5, alpha * 255 + 0.5], -1).astype(np.uint8)
        return out
    out = np.empty((h, w, 4), np.uint8)
    if background is None:
        out[..., :3] = c
        out[..., 3] = ink
        return out
    bg = _unit_rgba(background)
    if bg[3] >= 1:                                   # opaque: lerp in uint8 with cv2 (fast)
        out = _filled(h, w, bg)
        if x1 > x0 and y1 > y0:
            a = ink[y0:y1, x0:x1].astype(np.float32) * np.float32(1 / 255)
            for ch in range(3):
                out[y0:y1, x0:x1, ch] = cv2.convertScaleAbs(a, alpha=float(c[ch]) - 255 * float(bg[ch]),
                                                            beta=255 * float(bg[ch]))
        return out
    a = ink.astype(np.float32)[..., None] / 255
    alpha = bg[3] * (1 - a) + a
    rgb = (bg[:3] * bg[3] * (1 - a) + c / 255 * a) / np.maximum(alpha, 1e-6)
    return cv2.convertScaleAbs(np.dstack([rgb, alpha]), alpha=255)
