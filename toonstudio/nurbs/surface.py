"""Tensor-product NURBS surfaces with cached basis matrices."""

from __future__ import annotations

import threading
from collections import OrderedDict

import numpy as np

from . import knots as kn
from . import ops
from .basis import basis_matrices, ders_basis_funs, find_span, prepare_params
from .arrays import cross, extent, span
from .rational import from_homogeneous, rational_derivatives, to_homogeneous

__all__ = ["NurbsSurface"]

SCHEMA = "toonstudio-nurbs-surface"
_NAMES = {(0, 0): "S", (1, 0): "Su", (0, 1): "Sv", (2, 0): "Suu", (1, 1): "Suv", (0, 2): "Svv"}
_CACHE_SIZE = 256
_BASIS_CACHE: OrderedDict = OrderedDict()   # shared by all surfaces; see NurbsSurface.basis
_BASIS_LOCK = threading.Lock()


class NurbsSurface:
    """A NURBS surface ``S(u, v)`` in 3-D.

    Parameters
    ----------
    degree_u, degree_v : int
    knots_u, knots_v : knot vectors, clamped or periodic per direction
        (conventions in :mod:`toonstudio.nurbs.knots`).
    control_points : (nu, nv, 3); along a periodic direction only the unique
        control points are stored and the net wraps (as for ``NurbsCurve``).
    weights : (nu, nv) positive, default ones.
    periodic_u, periodic_v : bool

    Grid evaluation uses basis matrices ``Bu`` (len(us), nu) and ``Bv``
    (len(vs), nv), cached per parameter array (keyed on its bytes), so that
    ``S = Bu @ P @ Bv^T`` is two (sparse) matrix products on homogeneous points
    (or on Cartesian points when all weights are one).  Replacing the control points
    through the ``control_points``/``weights`` setters keeps the cache.
    """

    def __init__(self, degree_u, degree_v, knots_u, knots_v, control_points, weights=None,
                 periodic_u=False, periodic_v=False):
        pts = np.asarray(control_points, dtype=float)
        if pts.ndim != 3 or pts.shape[2] != 3:
            raise ValueError(f"control_points must have shape (nu, nv, 3), got {pts.shape}")
        self._degrees = (int(degree_u), int(degree_v))
        self._periodic = (bool(periodic_u), bool(periodic_v))
        self._knots = tuple(
            kn.validate(k, d, n, per).copy()
            for k, d, n, per in zip((knots_u, knots_v), self._degrees, pts.shape[:2], self._periodic))
        for k in self._knots:
            k.flags.writeable = False
        self._set_net(pts, weights)

    @classmethod
    def _from_cw(cls, degrees, knots, cw, periodic) -> "NurbsSurface":
        pts, w = from_homogeneous(cw)
        return cls(degrees[0], degrees[1], knots[0], knots[1], pts, w, periodic[0], periodic[1])

    def _set_net(self, pts, weights):
        w = np.ones(pts.shape[:2]) if weights is None else np.asarray(weights, dtype=float)
        if w.shape != pts.shape[:2]:
            raise ValueError(f"weights must have shape {pts.shape[:2]}, got {w.shape}")
        if not np.all(np.isfinite(pts)) or not np.all(np.isfinite(w)):
            raise ValueError("control points and weights must be finite")
        if np.any(w <= 0):
            raise ValueError("weights must be positive")
        self._pts, self._w = pts.copy(), w.copy()
        self._cw = to_homogeneous(pts, w)
        self._rational = bool(np.any(w != 1.0))
        net = self._cw if self._rational else self._pts
        self._net_shape = net.shape
        self._net_vt = np.ascontiguousarray(net.transpose(1, 0, 2)).reshape(net.shape[1], -1)
        self._extent_of_net = None

    def __getstate__(self) -> dict:
        # the net's homogeneous and transposed copies are remade on unpickling: a model goes to
        # the render process at a third of the bytes (5.0 -> 1.8 MB for spot's body)
        return {k: v for k, v in self.__dict__.items() if k not in ("_cw", "_net_vt", "_extent_of_net")}

    def __setstate__(self, state: dict) -> None:
        self._degrees, self._periodic, self._knots = state["_degrees"], state["_periodic"], state["_knots"]
        for k in self._knots:
            k.flags.writeable = False
        self._set_net(state["_pts"], state["_w"])

    # -------------------------------------------------------------- properties
    degree_u = property(lambda self: self._degrees[0])
    degree_v = property(lambda self: self._degrees[1])
    knots_u = property(lambda self: self._knots[0])
    knots_v = property(lambda self: self._knots[1])
    periodic_u = property(lambda self: self._periodic[0])
    periodic_v = property(lambda self: self._periodic[1])
    shape = property(lambda self: self._pts.shape[:2], doc="(nu, nv) control net size")
    domain_u = property(lambda self: kn.domain(self._knots[0], self._degrees[0]))
    domain_v = property(lambda self: kn.domain(self._knots[1], self._degrees[1]))
    rational = property(lambda self: self._rational, doc="False when all weights are one")

    @property
    def control_points(self) -> np.ndarray:
        """(nu, nv, 3) copy of the control net."""
        return self._pts.copy()

    @control_points.setter
    def control_points(self, pts):
        pts = np.asarray(pts, dtype=float)
        if pts.shape != self._pts.shape:
            raise ValueError(f"control_points must keep shape {self._pts.shape}")
        self._set_net(pts, self._w)

    @property
    def weights(self) -> np.ndarray:
        return self._w.copy()

    @weights.setter
    def weights(self, w):
        self._set_net(self._pts, w)

    # ------------------------------------------------------------ basis cache
    def basis(self, direction: int, params, order: int = 0, sparse: bool = False):
        """Cached basis matrices of direction 0 (u) or 1 (v) for ``params`` (m,).

        Dense: read-only array (order+1, m, n).  ``sparse=True``: tuple of
        ``order + 1`` :class:`~toonstudio.nurbs.basis.BandedBasis` (what the grid products use).  The cache is
        shared by all surfaces and keyed on the knots and the parameter bytes, so
        it survives control point updates, and the parts of a model, which share
        their knots around, share their bases too.
        """
        t = np.ascontiguousarray(params, dtype=float)
        knots, degree = self._knots[direction], self._degrees[direction]
        n, periodic = self._pts.shape[direction], self._periodic[direction]
        key = (knots.tobytes(), degree, n, periodic, order, sparse, t.shape, t.tobytes())
        with _BASIS_LOCK:
            hit = _BASIS_CACHE.get(key)
            if hit is not None:
                _BASIS_CACHE.move_to_end(key)
                return hit
        mats = basis_matrices(knots, degree, t, n, order, periodic, sparse)
        if sparse:
            mats = tuple(mats)
        else:
            mats.flags.writeable = False
        with _BASIS_LOCK:
            _BASIS_CACHE[key] = mats
            while len(_BASIS_CACHE) > _CACHE_SIZE:
                _BASIS_CACHE.popitem(last=False)
        return mats

    def _grid(self, bu, bv) -> np.ndarray:
        """``Bu @ net @ Bv^T`` -> (mu, mv, c) for banded ``bu`` (mu, nu), ``bv`` (mv, nv).

        The net is pre-transposed to (nv, nu*c), so the v-product comes first
        and the u-product writes the (mu, mv, c) result without a final copy.
        """
        return self._u_product(bu, self._v_product(bv))

    def _v_product(self, bv) -> np.ndarray:
        """``net @ Bv^T`` laid out (nu, mv*c) for `_u_product`."""
        nu, nv, c = self._net_shape
        t = (bv @ self._net_vt).reshape(-1, nu, c)                       # (mv, nu, c)
        return np.ascontiguousarray(t.transpose(1, 0, 2)).reshape(nu, -1)

    def _u_product(self, bu, t) -> np.ndarray:
        return (bu @ t).reshape(bu.shape[0], -1, self._net_shape[2])

    # -------------------------------------------------------------- evaluation
    def evaluate_grid(self, us, vs) -> np.ndarray:
        """Points on the grid ``us x vs``, shape (len(us), len(vs), 3).

        Two sparse matrix products on the cached basis matrices, on homogeneous
        points (Cartesian ones when all weights are one)."""
        h = self._grid(self.basis(0, us, sparse=True)[0], self.basis(1, vs, sparse=True)[0])
        return h[..., :3] / h[..., 3:] if self._rational else h

    def evaluate_grid_columns(self, us, vs, columns) -> np.ndarray:
        """Columns ``columns`` (k,) of ``evaluate_grid(us, vs)``, (len(us), k, 3), bit for bit:
        the same cached basis matrices, their rows taken, and the same products (each output
        row of a sparse product is summed on its own), so a grid whose control points moved
        only under some sections can re-evaluate just those."""
        bv = self.basis(1, vs, sparse=True)[0][np.asarray(columns, np.int64)]
        h = self._grid(self.basis(0, us, sparse=True)[0], bv)
        return h[..., :3] / h[..., 3:] if self._rational else h

    def derivatives_grid(self, us, vs, order: int = 1) -> dict[str, np.ndarray]:
        """Rational partial derivatives on the grid (A4.4 with matrix products).

        Returns a dict with keys ``S, Su, Sv`` (order >= 1) and ``Suu, Suv, Svv``
        (order 2), each (len(us), len(vs), 3).
        """
        if not 0 <= order <= 2:
            raise ValueError("order must be 0, 1 or 2")
        bu, bv = self.basis(0, us, order, sparse=True), self.basis(1, vs, order, sparse=True)
        along_v = [self._v_product(b) for b in bv]         # each v-product serves every u order
        if not self._rational:          # the products are the derivatives: no table to fill (a body's
            return {name: self._u_product(bu[k], along_v[l])   # contour grid: 24 MB zeroed and copied)
                    for (k, l), name in _NAMES.items() if k + l <= order}
        c = self._net_shape[2]
        table = np.zeros((order + 1, order + 1, bu[0].shape[0], bv[0].shape[0], c))
        for k in range(order + 1):
            for l in range(order + 1 - k):
                table[k, l] = self._u_product(bu[k], along_v[l])
        return self._named(table, order)

    def _named(self, table: np.ndarray, order: int) -> dict[str, np.ndarray]:
        s = rational_derivatives(table, order) if self._rational else table
        return {name: s[k, l] for (k, l), name in _NAMES.items() if k + l <= order}

    def derivatives(self, u, v, order: int = 1) -> dict[str, np.ndarray]:
        """Like :meth:`derivatives_grid` for paired parameters ``u, v`` (m,);
        each entry (m, 3).  Uses spans and local basis functions (A2.3, A3.6)."""
        params = []
        for t, d in zip((u, v), range(2)):
            p, kv, n = self._degrees[d], self._knots[d], self._pts.shape[d]
            t = prepare_params(kv, p, t, self._periodic[d])
            span = find_span(kv, p, t, n + p if self._periodic[d] else n)
            params.append((ders_basis_funs(kv, p, span, t, order),
                           (span[:, None] - p + np.arange(p + 1)) % n))
        (du, iu), (dv, iv) = params
        if iu.shape[0] != iv.shape[0]:
            raise ValueError("u and v must have the same length")
        net = self._cw if self._rational else self._pts
        local = net[iu[:, :, None], iv[:, None, :]]                       # (m, p+1, q+1, c)
        table = np.einsum("kmi,lmj,mijc->klmc", du, dv, local)
        return self._named(table, order)

    def evaluate(self, u, v) -> np.ndarray:
        """Points at paired parameters ``u, v`` (m,) (scalars allowed), shape (m, 3)."""
        return self.derivatives(u, v, 0)["S"]

    # ----------------------------------------------------------------- normals
    def _reference_speeds(self) -> tuple[float, float]:
        (u0, u1), (v0, v1) = self.domain_u, self.domain_v
        return self.extent() / (u1 - u0), self.extent() / (v1 - v0)

    def _unit_normals(self, su: np.ndarray, sv: np.ndarray):
        """Normalised ``Su x Sv`` and a mask of its degenerate entries."""
        n, length = _normalize(cross(su, sv))
        ru, rv = self._reference_speeds()
        return n, length <= 1e-9 * ru * rv

    def normals_grid(self, us, vs) -> np.ndarray:
        """Unit normals ``Su x Sv / |Su x Sv|`` on the grid, (len(us), len(vs), 3).

        Where ``Su x Sv`` vanishes (e.g. a pole: a collapsed row of control
        points makes ``Su = 0``) the normal is taken from the cross product with
        the mixed derivative (``Suv x Sv`` resp. ``Su x Suv``, the limit
        direction), oriented like ``Su x Sv`` at a parameter nudged into the
        domain; if that is degenerate too, the nudged normal itself is used and,
        failing everything, +z.  Never NaN.
        """
        d = self.derivatives_grid(us, vs, 1)
        n, bad = self._unit_normals(d["Su"], d["Sv"])
        if bad.any():
            iu, iv = np.nonzero(bad)
            n[iu, iv] = self._fallback_normals(np.asarray(us, float)[iu], np.asarray(vs, float)[iv])
        return n

    def _fallback_normals(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Normals at parameters (k,) where ``Su x Sv`` is degenerate, (k, 3)."""
        d = self.derivatives(u, v, 2)
        ru, rv = self._reference_speeds()
        su_bad = np.linalg.norm(d["Su"], axis=-1) <= 1e-9 * ru
        limit, length = _normalize(np.where(su_bad[:, None], cross(d["Suv"], d["Sv"]),
                                            cross(d["Su"], d["Suv"])))
        limit_bad = length <= 1e-9 * ru * rv
        nudged = np.tile([0.0, 0.0, 1.0], (u.size, 1))
        todo = np.ones(u.size, dtype=bool)
        (u0, u1), (v0, v1) = self.domain_u, self.domain_v
        for frac in (1e-6, 1e-4, 1e-2):
            du = frac * (u1 - u0) * np.where(u > 0.5 * (u0 + u1), -1.0, 1.0)
            dv = frac * (v1 - v0) * np.where(v > 0.5 * (v0 + v1), -1.0, 1.0)
            dn = self.derivatives(u[todo] + du[todo], v[todo] + dv[todo], 1)
            nn, nbad = self._unit_normals(dn["Su"], dn["Sv"])
            ids = np.flatnonzero(todo)[~nbad]
            nudged[ids] = nn[~nbad]
            todo[ids] = False
            if not todo.any():
                break
        sign = np.where((limit * nudged).sum(-1) < 0, -1.0, 1.0)
        return np.where(limit_bad[:, None], nudged, limit * sign[:, None])

    # ------------------------------------------------------- knot operations
    def _knot_op(self, direction: int, fn, *args) -> "NurbsSurface":
        cw = np.moveaxis(self._cw, direction, 0)
        k, cw = fn(self._knots[direction], self._degrees[direction], cw, *args, periodic=self._periodic[direction])
        knots = list(self._knots)
        knots[direction] = k
        return self._from_cw(self._degrees, knots, np.moveaxis(cw, 0, direction), self._periodic)

    def insert_knot_u(self, u: float, times: int = 1) -> "NurbsSurface":
        """New surface with ``u`` inserted ``times`` times in u (A5.3 = A5.1 on every column)."""
        return self._knot_op(0, ops.insert_knot, u, times)

    def insert_knot_v(self, v: float, times: int = 1) -> "NurbsSurface":
        """New surface with ``v`` inserted ``times`` times in v."""
        return self._knot_op(1, ops.insert_knot, v, times)

    def refine_knots_u(self, new_knots) -> "NurbsSurface":
        """New surface with ``new_knots`` inserted in u (A5.5 = A5.4 on every column)."""
        return self._knot_op(0, ops.refine_knots, new_knots)

    def refine_knots_v(self, new_knots) -> "NurbsSurface":
        """New surface with ``new_knots`` inserted in v."""
        return self._knot_op(1, ops.refine_knots, new_knots)

    # ------------------------------------------------------------ tessellation
    def extent(self) -> float:
        """Diagonal of the control net's bounding box (1 if the net is a point)."""
        if self._extent_of_net is None:
            self._extent_of_net = extent(self._pts) or 1.0
        return self._extent_of_net

    def _closed(self, direction: int) -> bool:
        """Periodic, or clamped with coinciding first and last control rows."""
        if self._periodic[direction]:
            return True
        first, last = np.take(self._cw, 0, axis=direction), np.take(self._cw, -1, axis=direction)
        return bool(np.allclose(first, last, rtol=0, atol=1e-12 * self.extent()))

    def pole_rows(self) -> tuple[int, ...]:
        """Indices (0 and/or nv - 1) of the open v-ends whose control row collapses to one point
        (poles), within 1e-12 of the net's extent."""
        if self._closed(1):
            return ()
        nv = self._pts.shape[1]
        return tuple(j for j in sorted({0, nv - 1}) if span(self._pts[:, j]) <= 1e-12 * self.extent())

    def tessellate(self, nu: int, nv: int):
        """Triangle mesh from an ``nu x nv`` parameter grid.

        A closed direction (periodic, or clamped with equal first and last
        control rows) gets ``n`` distinct samples: no duplicated seam column,
        the last quads reuse the first column, so the seam is watertight.  An
        open direction gets ``n`` samples including both ends.  An open v-end
        whose control row is collapsed (a pole, e.g. a skin cap) becomes ONE
        vertex with a triangle fan; its normal is the mean of the pole normals,
        its uv ``(u0, v_end)``.  Triangles ``(i,j) (i+1,j) (i+1,j+1)`` and
        ``(i,j) (i+1,j+1) (i,j+1)`` are counter-clockwise around ``Su x Sv``,
        i.e. seen from outside for u counter-clockwise about +z and v upward.

        Returns ``vertices (N, 3), normals (N, 3), triangles (T, 3) int64, uv (N, 2)``.
        """
        closed = (self._closed(0), self._closed(1))
        grids = []
        for d, n in enumerate((nu, nv)):
            a, b = (self.domain_u, self.domain_v)[d]
            if n < (3 if closed[d] else 2):
                raise ValueError("too few tessellation samples")
            grids.append(a + (b - a) * np.arange(n) / n if closed[d] else np.linspace(a, b, n))
        us, vs = grids
        pos = self.evaluate_grid(us, vs)
        nrm = self.normals_grid(us, vs)
        uv = np.stack(np.meshgrid(us, vs, indexing="ij"), axis=-1)
        keep = np.ones((nu, nv), dtype=bool)
        poles = [0 if j == 0 else nv - 1 for j in self.pole_rows()]      # net rows -> sample rows
        for j in poles:
            keep[1:, j] = False
            nrm[:, j] = _normalize(nrm[:, j].sum(axis=0))[0]
        ids = np.cumsum(keep.ravel()).reshape(nu, nv) - 1
        for j in poles:
            ids[:, j] = ids[0, j]
        i = np.arange(nu if closed[0] else nu - 1)
        j = np.arange(nv if closed[1] else nv - 1)
        i0, j0 = np.meshgrid(i, j, indexing="ij")
        i1, j1 = (i0 + 1) % nu, (j0 + 1) % nv
        a, b, c, e = ids[i0, j0], ids[i1, j0], ids[i1, j1], ids[i0, j1]
        tris = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, e], -1).reshape(-1, 3)])
        degenerate = (tris[:, 0] == tris[:, 1]) | (tris[:, 1] == tris[:, 2]) | (tris[:, 0] == tris[:, 2])
        flat = keep.ravel()
        return (pos.reshape(-1, 3)[flat], nrm.reshape(-1, 3)[flat],
                tris[~degenerate].astype(np.int64), uv.reshape(-1, 2)[flat])

    # --------------------------------------------------------------- JSON I/O
    def to_dict(self, arrays: bool = False) -> dict:
        """Plain-JSON representation (lists and scalars only).

        ``arrays=True`` keeps the knots, control points and weights as C-contiguous float64
        arrays, for orjson's ``OPT_SERIALIZE_NUMPY``: the same JSON text without building 150k
        Python lists and floats first.
        """
        out = np.ascontiguousarray if arrays else np.ndarray.tolist
        return {
            "schema": SCHEMA,
            "version": 1,
            "degree_u": self._degrees[0],
            "degree_v": self._degrees[1],
            "periodic_u": self._periodic[0],
            "periodic_v": self._periodic[1],
            "knots_u": out(self._knots[0]),
            "knots_v": out(self._knots[1]),
            "control_points": out(self._pts),
            "weights": out(self._w),
        }

    @classmethod
    def from_dict(cls, data: dict) -> "NurbsSurface":
        """The surface of a `to_dict` document; ValueError or TypeError naming the bad field."""
        if not isinstance(data, dict):
            raise TypeError(f"expected an object, got {type(data).__name__}")
        if data.get("schema") != SCHEMA or data.get("version") != 1:
            raise ValueError(f"not a {SCHEMA} version 1 document")
        for key in ("periodic_u", "periodic_v"):
            if not isinstance(data[key], bool):
                raise ValueError(f"{key}: expected true or false, got {data[key]!r}")
        for key in ("degree_u", "degree_v"):
            if isinstance(data[key], bool) or not isinstance(data[key], int):
                raise ValueError(f"{key}: expected a whole number, got {data[key]!r}")
        arrays = {key: _numbers(data, key) for key in ("knots_u", "knots_v", "control_points")}
        weights = None if data["weights"] is None else _numbers(data, "weights")
        return cls(data["degree_u"], data["degree_v"], arrays["knots_u"], arrays["knots_v"],
                   arrays["control_points"], weights, data["periodic_u"], data["periodic_v"])

    def __repr__(self) -> str:
        nu, nv = self.shape
        per = "".join(d for d, flag in zip("uv", self._periodic) if flag) or "none"
        return (f"NurbsSurface(degrees={self._degrees}, net={nu}x{nv}, periodic={per}, "
                f"rational={self._rational})")


def _numbers(data: dict, key: str) -> np.ndarray:
    """data[key] as a float array, or a ValueError naming the key (ragged lists, text, objects)."""
    try:
        return np.asarray(data[key], dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{key}: expected a regular array of numbers") from None


def _normalize(v: np.ndarray):
    """Unit vectors along the last axis (zero stays zero) and the lengths."""
    length = np.linalg.norm(v, axis=-1)
    return v / np.where(length > 0, length, 1.0)[..., None], length
