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
