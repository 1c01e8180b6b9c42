"""Triangle meshes: what the renderer draws and the OBJ and glTF writers export."""
from __future__ import annotations

import threading
import weakref
import zlib
from collections import OrderedDict
from functools import cached_property

import numpy as np

from toonstudio.nurbs import NurbsSurface, knots
from toonstudio.nurbs.arrays import bounds, cross, dots, extent, norms, span


class Mesh:
    """An indexed triangle mesh.

    vertices (N,3) float32, normals (N,3) float32 (per vertex, ideally unit and
    outward), triangles (T,3) uint32 indices into vertices. Arrays are converted
    on construction and made read-only, and the attributes cannot be set again, so a
    Renderer may cache the uploaded buffers per Mesh object (equality and hashing are by
    identity).

    normals may be given as a function of no arguments that returns them: they are then
    computed on first use (the line drawing and the mask never light a mesh). watertight:
    the triangles are known to close the surface, every edge shared by two triangles wound
    opposite ways (a grid mesh with both ends at poles), so `closed_outward` only has to
    check the volume's sign.
    """

    def __init__(self, name: str, vertices, normals, triangles, watertight: bool = False):
        v = np.array(vertices, dtype=np.float32, order="C").reshape(-1, 3)
        t = np.asarray(triangles)
        if t.size and (t.min() < 0 or t.max() >= len(v)):
            raise ValueError(f"mesh {name!r}: triangle index out of range")
        t = np.array(t, dtype=np.uint32, order="C").reshape(-1, 3)
        for a in (v, t):
            a.setflags(write=False)
        for key, value in (("name", name), ("vertices", v), ("triangles", t),
                           ("watertight", bool(watertight)), ("_normals_of", normals)):
            object.__setattr__(self, key, value)
        if not callable(normals):
            self.normals                         # noqa: B018 - checked now, where it was given

    def __setattr__(self, key, value):
        raise AttributeError(f"Mesh is immutable (tried to set {key!r})")

    def __repr__(self) -> str:
        return f"Mesh({self.name!r}, {len(self.vertices)} vertices, {len(self.triangles)} triangles)"

    @cached_property
    def normals(self) -> np.ndarray:
        given = self._normals_of
        n = np.array(given() if callable(given) else given, dtype=np.float32, order="C").reshape(-1, 3)
        if n.shape != self.vertices.shape:
            raise ValueError(f"mesh {self.name!r}: normals {n.shape} != vertices {self.vertices.shape}")
        n.setflags(write=False)
        object.__setattr__(self, "_normals_of", None)     # a function may hold a surface: let it go
        return n

    @cached_property
    def bounding_sphere(self) -> tuple[np.ndarray, float]:
        """(centre (3,) float64, radius) enclosing all vertices (box-centred, not minimal)."""
        if len(self.vertices) == 0:
            return np.zeros(3), 0.0
        v = self.vertices.astype(np.float64)
        lo, hi = bounds(v)
        c = 0.5 * (lo + hi)
        return c, float(np.sqrt(((v - c) ** 2).sum(1).max()))

    @cached_property
    def box_corners(self) -> np.ndarray:
        """(8, 3) float64: the corners of the vertices' axis-aligned bounding box (zeros if none)."""
        if len(self.vertices) == 0:
            return np.zeros((8, 3))
        lo, hi = bounds(self.vertices.astype(np.float64))
        pick = (np.arange(8)[:, None] >> np.arange(3)) & 1
        return np.where(pick == 1, hi, lo)

    @cached_property
    def normal_sign(self) -> int:
        """+1 if the vertex normals follow the winding (99 % agree), -1 if they are reversed,
        0 if they are mixed. With closed_outward, a renderer culling back faces may then light
        front faces with sign * normal, without a per-pixel side test."""
        a = normal_agreement(self)
        return 1 if a >= 0.99 else (-1 if a <= 0.01 else 0)

    @cached_property
    def lit_normals(self) -> np.ndarray:
        """(N, 3) float32 read-only: the normals, each turned to the side of the faces around its
        vertex (their area-weighted normal, by winding) where it points the other way. For one-sided
        lighting of a closed, outward-wound mesh (front faces only): what a per-pixel side test
        would do, per vertex. A reconstruction's shading normals point against their faces at
        5 to 15 % of the vertices of most of spot's parts (near the caps), so `normal_sign` is 0
        there; with these normals those parts are lit per vertex too (issue 19.5)."""
        n = self.normals
        flip = np.einsum("ij,ij->i", _vertex_face_normals(self), n.astype(np.float64)) < 0
        out = np.where(flip[:, None], -n, n).astype(np.float32)
        out.setflags(write=False)
        return out

    @cached_property
    def closed_outward(self) -> bool:
        """True if the surface (vertices welded by position, or watertight as built) is closed,
        consistently wound and encloses positive volume, i.e. CCW seen from outside. Back faces
        of such a mesh are always hidden, so renderers may cull them."""
        if len(self.triangles) == 0:
            return False
        if not self.watertight and not _closed_and_wound(self.vertices, self.triangles):
            return False
        v = self.vertices.astype(np.float64)[self.triangles]
        return float(np.einsum("ij,ij->i", v[:, 0], cross(v[:, 1], v[:, 2])).sum()) > 0


def _closed_and_wound(vertices: np.ndarray, triangles: np.ndarray) -> bool:
    """Whether triangles (T, 3) on vertices (N, 3), welded by position, close a surface with
    every edge used exactly twice, once each way."""
    t = _weld(vertices)[triangles]
    t = t[(t[:, 0] != t[:, 1]) & (t[:, 1] != t[:, 2]) & (t[:, 2] != t[:, 0])]
    if len(t) == 0:
        return False
    a, b = t.reshape(-1), t[:, [1, 2, 0]].reshape(-1)      # directed edges a -> b
    # every undirected edge used exactly twice, once each way: sorted keys 2 * edge + direction
    # then come in pairs (2e, 2e + 1)
    n = int(t.max()) + 1
    key = np.sort(2 * (np.minimum(a, b) * n + np.maximum(a, b)) + (a < b))
    return not (len(key) % 2 or np.any(key[0::2] % 2) or not np.array_equal(key[1::2], key[0::2] + 1))


def _weld(vertices: np.ndarray) -> np.ndarray:
    """(N,) int64 ids of vertices (N, 3) by position: equal positions get equal ids (a lexsort,
    3x faster than np.unique(axis=0) on float rows)."""
    order = np.lexsort(vertices.T[::-1])
    s = vertices[order]
    ids = np.empty(len(vertices), np.int64)
    ids[order] = np.cumsum(np.r_[True, np.any(s[1:] != s[:-1], axis=1)]) - 1
    return ids


def _vertex_face_normals(mesh) -> np.ndarray:
    """(N, 3) float64: the sum of the (area-weighted, by winding) normals of each vertex's faces."""
    v = mesh.vertices.astype(np.float64)
    t = mesh.triangles.astype(np.int64)
    if len(t) == 0:
        return np.zeros_like(v)
    fn = cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
    idx = t.reshape(-1)
    return np.stack([np.bincount(idx, np.repeat(fn[:, c], 3), minlength=len(v)) for c in range(3)], 1)


def normal_agreement(mesh) -> float:
    """Share (0..1) of vertex normals on the same side as the area-weighted normals of the faces
    around them: 1 when the given normals follow the winding, 0 when they are all reversed."""
    if len(mesh.triangles) == 0:
        return 1.0
    acc = _vertex_face_normals(mesh)
    used = np.linalg.norm(acc, axis=1) > 0
    if not used.any():
        return 1.0
    return float(((acc[used] * mesh.normals[used]).sum(1) > 0).mean())


def bounding_sphere(meshes) -> tuple[np.ndarray, float]:
    """Sphere (centre (3,), radius) enclosing the bounding spheres of all meshes."""
    spheres = [m.bounding_sphere for m in meshes if len(m.vertices)]
    if not spheres:
        return np.zeros(3), 0.0
    lo = np.min([c - r for c, r in spheres], axis=0)
    hi = np.max([c + r for c, r in spheres], axis=0)
    c = 0.5 * (lo + hi)
    return c, max(float(np.linalg.norm(sc - c)) + r for sc, r in spheres)


def surface_fingerprint(surface) -> bytes:
    """A digest (CRC-32 of the bytes) of a surface's control net and weights."""
    crc = zlib.crc32(repr((surface.shape, surface.degree_u, surface.degree_v)).encode())
    for a in (surface.control_points, surface.weights):
        crc = zlib.crc32(memoryview(np.ascontiguousarray(a)), crc)
    return crc.to_bytes(4, "little")


class SurfaceToken:
    """What a cache remembers of a surface, to tell later whether it has been edited since.

    NurbsSurface replaces its control-net arrays whenever its points or weights are set (it
    hands out copies only), so holding weak references to those arrays is an exact O(1) test.
    For surface types without them, a fingerprint of the net is compared instead.
    """

    __slots__ = ("_refs", "_fp")

    def __init__(self, surface):
        arrays = [getattr(surface, name, None) for name in ("_pts", "_w")]
        if all(isinstance(a, np.ndarray) for a in arrays):
            self._refs, self._fp = tuple(weakref.ref(a) for a in arrays), None
        else:
            self._refs, self._fp = None, surface_fingerprint(surface)

    def matches(self, surface) -> bool:
        if self._refs is not None:
            return all(r() is getattr(surface, name, None) for r, name in zip(self._refs, ("_pts", "_w")))
        return self._fp == surface_fingerprint(surface)


def tessellation_level(px_per_unit: float) -> float:
    """px_per_unit rounded up to the next power of 2^(1/4), so that nearby zooms share meshes."""
    return float(2.0 ** (np.ceil(np.log2(max(float(px_per_unit), 1e-9)) * 4 - 1e-9) / 4))


def surface_extent(surface, n: int = 64) -> tuple[float, float]:
    """(longest section ring, longest line along v) of a surface, world units.

    Measured on an n x n/2 grid of surface points (not on the control net, which a noisy fit
    makes much longer than the surface)."""
    (u0, u1), (v0, v1) = surface.domain_u, surface.domain_v
    us = np.linspace(u0, u1, n + 1)
    vs = np.linspace(v0, v1, n // 2 + 1)
    p = surface.evaluate_grid(us, vs)
    ring = np.linalg.norm(np.diff(p, axis=0), axis=2).sum(0).max()
    column = np.linalg.norm(np.diff(p, axis=1), axis=2).sum(1).max()
    return float(ring), float(column)


def adaptive_params(points: np.ndarray, params: np.ndarray, closed: bool, px_per_unit: float,
                    tol_px: float = 0.1, max_chord_px: float = 12.0, max_count: int = 1024) -> np.ndarray:
    """Parameters for tessellating along axis 0 of a sampled grid, placed where they are needed.

    points (n, m, 3): the surface sampled at params (n,) (n - 1 intervals, or n for a closed
    direction, whose last interval wraps to the first sample) on m lines across. An interval of
    length l px whose polyline turns by theta gets max(l / max_chord_px, sqrt(theta l / (8 tol_px)))
    segments, the worst over the m lines: a chord of length c on a radius R is c^2 / (8 R) off the
    curve, so curved stretches get chords of about sqrt(8 R tol_px) and flat ones (the flat caps
    and sides of a visual hull) long chords. Samples are spread evenly in that count and mapped
    back to parameters (piecewise linear). Returns the sample parameters (closed: without the end).
    """
    p = np.concatenate([points, points[:1]]) if closed else points
    t = np.append(params, params[0] + (params[-1] - params[0]) * len(params) / (len(params) - 1)) \
        if closed else params
    seg = np.diff(p, axis=0) * px_per_unit                               # (k, m, 3)
    length = norms(seg)
    unit = seg / np.maximum(length, 1e-12)[..., None]
    turn = np.arccos(np.clip(dots(unit[1:], unit[:-1]), -1, 1))        # at inner vertices (k-1, m)
    if closed:
        wrap = np.arccos(np.clip(dots(unit[0], unit[-1]), -1, 1))[None]
        turn_at = np.concatenate([wrap, turn, wrap])                    # at every vertex (k+1, m)
    else:                                   # an end turns as the vertex next to it (a cap's rim)
        ends = turn[[0, -1]] if len(turn) else np.zeros((2, turn.shape[1]))
        turn_at = np.concatenate([ends[:1], turn, ends[1:]])
    theta = 0.5 * (turn_at[:-1] + turn_at[1:])                          # turning within each interval
    need = np.maximum(length / max_chord_px, np.sqrt(theta * length / (8 * tol_px))).max(1)
    cum = np.concatenate([[0.0], np.cumsum(need)])
    n = int(np.clip(np.ceil(cum[-1]), 8 if closed else 4, max_count))
    targets = cum[-1] * np.arange(n + (0 if closed else 1)) / n
    return np.interp(targets, cum, t)


#: shading normals: the control rows' smoothing within a C0 piece, and across the joins between
#: pieces, in rows, and how many rows from a join the broader smoothing reaches
PIECE_SIGMA_ROWS, JOIN_SIGMA_ROWS, JOIN_REACH_ROWS = 3.0, 4.0, 4.0


def _along_v(rows: np.ndarray, sigma_rows: float) -> np.ndarray:
    """Control rows (nu, k, 3) smoothed along v by a Gaussian of sigma_rows, past the ends
    continued by point reflection about them (an end keeps its slope, where repeating the end
    row would stand it straight).

    The Gaussian runs over half the row index and half the arc length in median row spacings:
    the slices' ripple is per row, but rows even in z lie far apart near a dome's top, where a
    Gaussian in rows bends it flat (a lofted ball: 2.0 degrees off beyond 30 degrees of latitude,
    3.4 with a Gaussian in rows over the whole net)."""
    nu, k, _ = rows.shape
    if k < 2:
        return rows
    gaps = norms(np.diff(rows, axis=1)).mean(axis=0)                 # (k - 1,)
    where = 0.5 * (np.arange(k) + np.r_[0.0, np.cumsum(gaps)] / (float(np.median(gaps)) or 1.0))
    r = min(k - 1, int(8 * sigma_rows) + 1)          # rows within 4 sigma: where grows >= 1/2 a row
    padded = np.pad(rows, ((0, 0), (r, r), (0, 0)), mode="reflect", reflect_type="odd")
    around = np.pad(where, r, mode="reflect", reflect_type="odd")
    weight = np.exp(-0.5 * ((where[:, None] - around[None, :]) / sigma_rows) ** 2)   # (k, k + 2r)
    weight /= weight.sum(axis=1, keepdims=True)
    return (weight @ padded.transpose(1, 0, 2).reshape(k + 2 * r, -1)).reshape(k, nu, 3).transpose(1, 0, 2)


def _shading_rows(surface) -> tuple[np.ndarray, list[bool], np.ndarray]:
    """The control rows (nu, nv, 3) that `_shading_normals` takes normals from, whether each
    v-end (first, last) is a pole cap, and the v values of the C0 joins (k,)."""
    rows = surface.control_points
    nv = rows.shape[1]
    joins, join_v = knots.c0_joins(surface.knots_v, surface.degree_v)
    ends = np.r_[0, joins, nv - 1]
    smooth = rows.copy()
    for a, b in zip(ends[:-1], ends[1:]):
        if b - a > surface.degree_v:                  # a piece of more than one Bezier span
            smooth[:, a:b + 1] = _along_v(rows[:, a:b + 1], PIECE_SIGMA_ROWS)
    # the body between the caps: a first or last piece that ends in a pole is a cap
    size = extent(rows) or 1.0
    capped = [joins.size > 0 and span(rows[:, j]) <= 1e-9 * size for j in (0, -1)]
    lo, hi = joins[0] if capped[0] else 0, joins[-1] if capped[1] else nv - 1
    inner = joins[(joins > lo) & (joins < hi)]
    if inner.size:
        across = _along_v(rows[:, lo:hi + 1], JOIN_SIGMA_ROWS)
        near = np.abs(np.arange(lo, hi + 1)[:, None] - inner[None, :]).min(axis=1)
        weight = np.exp(-0.5 * (near / JOIN_REACH_ROWS) ** 2)[None, :, None]
        smooth[:, lo:hi + 1] += weight * (across - smooth[:, lo:hi + 1])
    return smooth, capped, join_v


def _shading_normals(surface, us, vs) -> np.ndarray:
    """(len(us), len(vs), 3) unit normals for shading the grid us x vs.

    A reconstructed part interpolates one section a slice (a control row each): the slices'
    sub-pixel differences ripple the surface over a few rows, and its sampled normals band the
    shading horizontally. On a surface with many v spans the normals are taken from a copy whose
    control rows are smoothed along v (`_along_v`), so the bands fade while the positions, and
    so the silhouette and the contours, stay the surface's own (`_shading_rows`):
    - within each C0 piece by PIECE_SIGMA_ROWS, so the smoothing does not carry one piece's
      slope into the next, nor the pole caps' rows (a cap is one Bezier piece half a slice tall,
      whose rows collapse to the pole) into the part's end, which tilts a whole end's normals;
    - near the joins between pieces (a loft broken where the hull steps, joined by a straight
      ledge) by JOIN_SIGMA_ROWS across them, fading out over JOIN_REACH_ROWS rows (a Gaussian
      weight), so the normals turn across a ledge without a crease; the caps stay out of it.
    A cap starts straight up from its end section (a rim half a slice tall), so the end
    section's row takes the normal of the part's side, with which a dome turns up to its pole;
    a pole takes the mean of the normals of the grid row round it.
    """
    if len(np.unique(np.asarray(surface.knots_v))) < 17 or len(vs) < 3:
        return surface.normals_grid(us, vs)
    rows, capped, join_v = _shading_rows(surface)
    shading = NurbsSurface(surface.degree_u, surface.degree_v, surface.knots_u, surface.knots_v, rows,
                           surface.weights, surface.periodic_u, surface.periodic_v)
    us, vs = np.asarray(us, dtype=float), np.asarray(vs, dtype=float).copy()
    knots_v = np.asarray(surface.knots_v)
    poles = []
    for is_cap, join, end, pole, inward in zip(capped, join_v[[0, -1]] if join_v.size else (),
                                               knots_v[[0, -1]], (0, len(vs) - 1), (1.0, -1.0)):
        if is_cap:
            vs[vs == join] += inward * 1e-9         # the end section's row, from the side's piece
            if vs[pole] == end:
                poles.append(pole)
    rest = np.setdiff1d(np.arange(len(vs)), poles)
    out = np.empty((len(us), len(vs), 3))
    out[:, rest] = shading.normals_grid(us, vs[rest])
    for pole in poles:
        mean = out[:, 1 if pole == 0 else -2].sum(axis=0)
        out[:, pole] = mean / (np.linalg.norm(mean) or 1.0)
    return out


def _grid_mesh(surface, us, vs, name: str) -> Mesh:
    """Triangles on the parameter grid us x vs (u closed, v open), one vertex at collapsed v-ends;
    the normals are computed when first used. With both v-ends collapsed the mesh is watertight."""
    pos = surface.evaluate_grid(us, vs)
    nu, nv = len(us), len(vs)
    ext = extent(pos) or 1.0
    poles = [j for j in (0, nv - 1) if span(pos[:, j]) <= 1e-9 * ext]
    keep = np.ones((nu, nv), bool)
    for j in poles:
        keep[1:, j] = False
    ids = np.cumsum(keep.ravel()).reshape(nu, nv) - 1
    for j in poles:
        ids[:, j] = ids[0, j]
    i0, j0 = np.meshgrid(np.arange(nu), np.arange(nv - 1), indexing="ij")
    i1, j1 = (i0 + 1) % nu, j0 + 1
    a, b, c, e = ids[i0, j0], ids[i1, j0], ids[i1, j1], ids[i0, j1]
    tris = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, e], -1).reshape(-1, 3)])
    tris = tris[(tris[:, 0] != tris[:, 1]) & (tris[:, 1] != tris[:, 2]) & (tris[:, 0] != tris[:, 2])]
    flat = keep.ravel()

    def normals() -> np.ndarray:
        nrm = _shading_normals(surface, us, vs)
        for j in poles:
            m = nrm[:, j].sum(0)
            nrm[:, j] = m / (np.linalg.norm(m) or 1.0)
        return nrm.reshape(-1, 3)[flat]

    return Mesh(name, pos.reshape(-1, 3)[flat], normals, tris, watertight=len(poles) == 2)


#: How far (px) a render mesh's chords may be off the surface along its grid lines (across a cell's
#: diagonal up to twice that: tests/core/test_mesh.py). 0.25 px is a quarter of an anti-aliased
#: edge's ramp and a third of the triangles of 0.1 px (spot at 1280 x 720: 164k -> 95k).
MESH_TOL_PX = 0.25
#: The longest chord (px) of a render mesh: only where the surface stays within MESH_TOL_PX of a
#: chord that long (a radius of 288 px or more along the grid line), whose normals then turn by at
#: most 8 MESH_TOL_PX / 24 = 0.083 rad along it, so per-vertex lighting and interpolated normals
#: are as good there. 24 rather than 12 px (issue 19.5): spot at 1280 x 720 93k -> 63k triangles,
#: every pass draws a third fewer; the images change only at the visual hull's thin ledges.
MESH_MAX_CHORD_PX = 24.0


def part_mesh(part, px_per_unit: float, tol_px: float = MESH_TOL_PX,
              max_chord_px: float = MESH_MAX_CHORD_PX) -> Mesh:
    """Tessellate a model part for a render at px_per_unit pixels per world unit.

    Sample parameters are placed by `adaptive_params` on a 129 x 65 preview grid of the
    surface, around (u) and along (v): chords at most tol_px (MESH_TOL_PX) off the surface and at
    most max_chord_px (MESH_MAX_CHORD_PX) long, so round parts get dense rings where they curve and the flat caps
    and sides that a visual hull leaves get few. The normals shade without the slices' ripple
    (`_shading_normals`).
    Surfaces that are not closed in u with an open v (the model's parts are) use a uniform grid.
    """
    surface = part.surface
    if not surface.periodic_u or surface.periodic_v:
        ring, column = surface_extent(surface)
        nu = int(np.clip(np.ceil(ring * px_per_unit / 2.0), 24, 1024))
        nv = int(np.clip(np.ceil(column * px_per_unit / 2.0) + 1, 24, 1024))
        vertices, normals, triangles, _ = surface.tessellate(nu, nv)
        return Mesh(part.name, vertices, normals, triangles)
    us, vs = adaptive_grid(surface, px_per_unit, tol_px, max_chord_px)
    return _grid_mesh(surface, us, vs, part.name)


def adaptive_grid(surface, px_per_unit: float, tol_px: float = MESH_TOL_PX, max_chord_px: float = 12.0,
                  max_count: int = 1024) -> tuple[np.ndarray, np.ndarray]:
    """(us, vs): `adaptive_params` around and along a surface periodic in u, open in v, from a
    129 x 65 preview grid; us covers [u0, u1), vs [v0, v1] with both ends, and the v of every
    C0 joint (a v knot of full multiplicity: a reconstructed part's caps and steps), where the
    surface turns in less than a sample."""
    (u0, u1), (v0, v1) = surface.domain_u, surface.domain_v
    pu = u0 + (u1 - u0) * np.arange(128) / 128
    pv = np.linspace(v0, v1, 65)
    grid = surface.evaluate_grid(pu, pv)
    us = adaptive_params(grid, pu, True, px_per_unit, tol_px, max_chord_px, max_count)
    vs = adaptive_params(grid.transpose(1, 0, 2), pv, False, px_per_unit, tol_px, max_chord_px, max_count)
    kv = np.asarray(surface.knots_v)
    knot, count = np.unique(kv[(kv > v0) & (kv < v1)], return_counts=True)
    return us, np.union1d(vs, knot[count >= surface.degree_v])


class MeshCache:
    """Part meshes per (surface, tessellation level), reused while the surface is unchanged.

    Keyed by surface identity (held weakly) and checked with a `SurfaceToken`, so an edited
    surface is tessellated again. Least recently used meshes are dropped beyond
    `max_vertices` vertices in all. Thread-safe.
    """

    def __init__(self, max_vertices: int = 6_000_000):
        self.max_vertices = int(max_vertices)
        self._items: OrderedDict = OrderedDict()
        self._vertices = 0
        self._lock = threading.Lock()

    def _cached(self, part, level: float) -> Mesh | None:
        key = (id(part.surface), level, part.name)
        with self._lock:
            hit = self._items.get(key)
            if hit is not None and hit[0]() is part.surface and hit[1].matches(part.surface):
                self._items.move_to_end(key)
                return hit[2]
        return None

    def part_mesh(self, part, px_per_unit: float, reuse_px: float | None = None) -> Mesh:
        """The part's mesh for px_per_unit, or the one made for reuse_px if that is cached."""
        level = tessellation_level(px_per_unit)
        mesh = (self._cached(part, tessellation_level(reuse_px)) if reuse_px else None) or self._cached(part, level)
        if mesh is not None:
            return mesh
        key = (id(part.surface), level, part.name)
        token = SurfaceToken(part.surface)
        mesh = part_mesh(part, level)
        with self._lock:
            old = self._items.pop(key, None)
            if old is not None:
                self._vertices -= len(old[2].vertices)
            self._items[key] = (weakref.ref(part.surface), token, mesh)
            self._vertices += len(mesh.vertices)
            while self._vertices > self.max_vertices and len(self._items) > 1:
                _, (_, _, m) = self._items.popitem(last=False)
                self._vertices -= len(m.vertices)
        return mesh

    def clear(self) -> None:
        with self._lock:
            self._items.clear()
            self._vertices = 0


#: The process-wide cache behind `model_meshes`.
MESH_CACHE = MeshCache()


def model_meshes(model, px_per_unit: float, cache: MeshCache | None = MESH_CACHE,
                 reuse_px: float | None = None) -> list[Mesh]:
    """One mesh per part, tessellated for a render at px_per_unit pixels per world unit.

    Meshes come from `cache` (default: the process-wide MESH_CACHE; None tessellates afresh) at
    the tessellation level at or just above px_per_unit, so repeated renders of a model, at any
    angle and nearby zooms, reuse both the tessellation and the renderer's uploaded buffers.
    reuse_px: a part whose mesh for this scale is cached gets that one.
    """
    if cache is None:
        return [part_mesh(p, px_per_unit) for p in model.parts]
    return [cache.part_mesh(p, px_per_unit, reuse_px) for p in model.parts]
