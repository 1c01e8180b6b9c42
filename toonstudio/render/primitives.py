"""Small procedural meshes (tests, benchmarks, previews). Winding is CCW seen from outside."""
from __future__ import annotations

import numpy as np

from .mesh import Mesh


def uv_sphere(name="sphere", radius=1.0, center=(0, 0, 0), n_lat=32, n_lon=64) -> Mesh:
    """Latitude/longitude sphere with one vertex per pole, 2*n_lon*(n_lat-1) triangles."""
    theta = np.linspace(0, np.pi, n_lat + 1)[1:-1, None]     # ring colatitudes
    phi = np.linspace(0, 2 * np.pi, n_lon, endpoint=False)[None, :]
    rings = np.stack(np.broadcast_arrays(np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi),
                                         np.cos(theta) + 0 * phi), -1).reshape(-1, 3)
    n = np.concatenate([[[0, 0, 1]], rings, [[0, 0, -1]]])
    south, k = len(n) - 1, np.arange(n_lon)
    ring = lambda i, j: 1 + i * n_lon + j % n_lon                   # noqa: E731
    r, c = np.mgrid[0:n_lat - 2, 0:n_lon]
    a, b, d, e = ring(r, c), ring(r, c + 1), ring(r + 1, c), ring(r + 1, c + 1)
    tri = np.concatenate([
        np.stack([np.zeros(n_lon, int), ring(0, k), ring(0, k + 1)], -1),
        np.stack([a, d, e], -1).reshape(-1, 3), np.stack([a, e, b], -1).reshape(-1, 3),
        np.stack([np.full(n_lon, south), ring(n_lat - 2, k + 1), ring(n_lat - 2, k)], -1)])
    return Mesh(name, radius * n + np.asarray(center, float), n, tri)


def torus(name="torus", major=1.0, minor=0.35, center=(0, 0, 0), n_major=128, n_minor=64) -> Mesh:
    """Torus around the z axis, 2*n_major*n_minor triangles."""
    u = np.linspace(0, 2 * np.pi, n_major, endpoint=False)[:, None]
    w = np.linspace(0, 2 * np.pi, n_minor, endpoint=False)[None, :]
    n = np.stack(np.broadcast_arrays(np.cos(w) * np.cos(u), np.cos(w) * np.sin(u), np.sin(w) + 0 * u), -1)
    ring = np.stack(np.broadcast_arrays(np.cos(u), np.sin(u), 0 * u + 0 * w), -1)
    v = (major * ring + minor * n).reshape(-1, 3)
    # wrap both directions: rows wrap too
    r, c = np.mgrid[0:n_major, 0:n_minor]
    a = r * n_minor + c
    b = r * n_minor + (c + 1) % n_minor
    d = ((r + 1) % n_major) * n_minor + c
    e = ((r + 1) % n_major) * n_minor + (c + 1) % n_minor
    tri = np.concatenate([np.stack([a, d, e], -1), np.stack([a, e, b], -1)]).reshape(-1, 3)
    return Mesh(name, v + np.asarray(center, float), n.reshape(-1, 3), tri)


def box(name="box", size=(1, 1, 1), center=(0, 0, 0)) -> Mesh:
    """Axis-aligned box with flat face normals (24 vertices, 12 triangles)."""
    h = np.asarray(size, float) / 2
    verts, norms, tris = [], [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            nrm = np.zeros(3); nrm[axis] = sign
            u, w = np.zeros(3), np.zeros(3)
            u[(axis + 1) % 3] = 1; w[(axis + 2) % 3] = 1
            if sign < 0:
                u, w = w, u                       # keep u x w = outward normal
            base = len(verts)
            for du, dw in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                verts.append(nrm * h + du * u * h + dw * w * h)
                norms.append(nrm)
            tris += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
    return Mesh(name, np.array(verts) + np.asarray(center, float), norms, tris)
