"""Triangle meshes: what the renderer draws and the OBJ and glTF writers export."""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np


@dataclass(frozen=True, eq=False)
class Mesh:
    """An indexed triangle mesh.

    vertices (N,3) float32, normals (N,3) float32 (per vertex, ideally unit and
    outward), triangles (T,3) uint32 indices into vertices. Arrays are converted
    on construction and made read-only, so a Renderer may cache the uploaded
    buffers per Mesh object (equality and hashing are by identity).
    """

    name: str
    vertices: np.ndarray
    normals: np.ndarray
    triangles: np.ndarray

    def __post_init__(self):
        v = np.array(self.vertices, dtype=np.float32, order="C").reshape(-1, 3)
        n = np.array(self.normals, dtype=np.float32, order="C").reshape(-1, 3)
        t = np.asarray(self.triangles)
        if t.size and (t.min() < 0 or t.max() >= len(v)):
            raise ValueError(f"mesh {self.name!r}: triangle index out of range")
        t = np.array(t, dtype=np.uint32, order="C").reshape(-1, 3)
        if n.shape != v.shape:
            raise ValueError(f"mesh {self.name!r}: normals {n.shape} != vertices {v.shape}")
        for a in (v, n, t):
            a.setflags(write=False)
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "normals", n)
        object.__setattr__(self, "triangles", t)

    @cached_property
    def bounding_sphere(self) -> tuple[np.ndarray, float]:
        """(centre (3,) float64, radius) enclosing all vertices (box-centred, not minimal)."""
        if len(self.vertices) == 0:
            return np.zeros(3), 0.0
        v = self.vertices.astype(np.float64)
        c = 0.5 * (v.min(0) + v.max(0))
        return c, float(np.sqrt(((v - c) ** 2).sum(1).max()))

    @cached_property
    def closed_outward(self) -> bool:
        """True if the surface (vertices welded by position) is closed, consistently wound
        and encloses positive volume, i.e. CCW seen from outside. Back faces of such a
        mesh are always hidden, so renderers may cull them."""
        if len(self.triangles) == 0:
            return False
        _, weld = np.unique(self.vertices, axis=0, return_inverse=True)
        t = weld.reshape(-1)[self.triangles].astype(np.int64)
        t = t[(t[:, 0] != t[:, 1]) & (t[:, 1] != t[:, 2]) & (t[:, 2] != t[:, 0])]
        if len(t) == 0:
            return False
        a, b = t.reshape(-1), t[:, [1, 2, 0]].reshape(-1)      # directed edges a -> b
        n = int(t.max()) + 1
        fwd, rev = np.sort(a * n + b), np.sort(b * n + a)
        if np.any(fwd[1:] == fwd[:-1]) or not np.array_equal(fwd, rev):
            return False      # an edge used twice the same way, or an open / non-manifold edge
        v = self.vertices.astype(np.float64)[self.triangles]
        return float(np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])).sum()) > 0


def bounding_sphere(meshes) -> tuple[np.ndarray, float]:
    """Sphere (centre (3,), radius) enclosing the bounding spheres of all meshes."""
    spheres = [m.bounding_sphere for m in meshes if len(m.vertices)]
    if not spheres:
        return np.zeros(3), 0.0
    lo = np.min([c - r for c, r in spheres], axis=0)
    hi = np.max([c + r for c, r in spheres], axis=0)
    c = 0.5 * (lo + hi)
    return c, max(float(np.linalg.norm(sc - c)) + r for sc, r in spheres)


def part_mesh(part, px_per_unit: float, max_chord_px: float = 1.5) -> Mesh:
    """Tessellate a model part so that no edge around it is longer than about max_chord_px pixels.

    Around (u): enough samples for the widest section's control polygon; along (v): two rows per
    section, so the mesh follows the sections that the hull gave.
    """
    surface = part.surface
    ctrl = surface.control_points
    perimeter = np.linalg.norm(np.diff(ctrl, axis=0, append=ctrl[:1]), axis=2).sum(0).max()
    nu = int(np.clip(np.ceil(perimeter * px_per_unit / max_chord_px), 24, 720))
    nv = max(2 * surface.shape[1], 4)
    vertices, normals, triangles, _ = surface.tessellate(nu, nv)
    return Mesh(part.name, vertices, normals, triangles)


def model_meshes(model, px_per_unit: float) -> list[Mesh]:
    """One mesh per part, tessellated for a render at px_per_unit pixels per world unit."""
    return [part_mesh(p, px_per_unit) for p in model.parts]
