"""Small polygon helpers shared by the reconstruction stages."""
from __future__ import annotations

import numpy as np


def polygon_area(poly: np.ndarray) -> float:
    """Signed area of a closed polygon (k, 2): positive when counter-clockwise (shoelace; the
    closing edge apart, without np.roll's copies: a reconstruction asks for thousands)."""
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.dot(x[:-1], y[1:]) - np.dot(y[:-1], x[1:]) + x[-1] * y[0] - y[-1] * x[0])


def padded_polygons(polys: list[np.ndarray], k: int | None = None) -> np.ndarray:
    """Polygons (k_i, 2) as one (P, k, 2) array, each padded by repeating its first vertex;
    k defaults to the most vertices any has."""
    k = max(len(p) for p in polys) if k is None else k
    out = np.empty((len(polys), k, 2))
    for i, p in enumerate(polys):
        out[i, :len(p)], out[i, len(p):] = p, p[0]
    return out


def cut_convex(poly: np.ndarray, normal: np.ndarray, bound: float) -> np.ndarray | None:
    """A convex counter-clockwise polygon (k, 2) cut to normal . x <= bound; None when too little is left."""
    inside = poly @ normal <= bound
    if inside.all():
        return poly
    out = []
    for k in range(len(poly)):
        a, b = poly[k], poly[(k + 1) % len(poly)]
        if inside[k]:
            out.append(a)
        if inside[k] != inside[(k + 1) % len(poly)]:
            fa, fb = a @ normal - bound, b @ normal - bound
            out.append(a + (b - a) * (fa / (fa - fb) if fa != fb else 0.0))
    return np.array(out) if len(out) >= 3 else None


def depth_inside(poly: np.ndarray, window: np.ndarray) -> float:
    """How deep inside the convex CCW polygon `window` (m, 2) the polygon `poly` (k, 2) lies: the
    least distance of its vertices to the window's edges' lines (negative when one is outside)."""
    edges = np.roll(window, -1, axis=0) - window
    length = np.linalg.norm(edges, axis=1)
    keep = length > 0                                         # a repeated vertex has no edge
    outward = np.column_stack([edges[keep, 1], -edges[keep, 0]]) / length[keep, None]
    return float(((window[keep] * outward).sum(axis=1)[None, :] - poly @ outward.T).min())


def clip_convex(poly: np.ndarray, window: np.ndarray) -> np.ndarray | None:
    """A convex CCW polygon (k, 2) cut to a convex CCW polygon `window` (m, 2); None when nothing is left."""
    for p, q in zip(window, np.roll(window, -1, axis=0)):
        normal = np.array([q[1] - p[1], p[0] - q[0]])        # outward for a CCW edge
        poly = cut_convex(poly, normal, float(normal @ p))
        if poly is None:
            return None
    return poly
