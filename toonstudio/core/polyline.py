"""Small polygon helpers shared by the reconstruction stages."""
from __future__ import annotations

import numpy as np


def polygon_area(poly: np.ndarray) -> float:
    """Signed area of a closed polygon (k, 2): positive when counter-clockwise (shoelace)."""
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def resample_closed(poly: np.ndarray, m: int) -> np.ndarray:
    """m points (m, 2) at equal arc length around the closed polygon (k, 2).

    The loop starts where the polygon meets the ray from its vertex mean towards +x, so that
    sections of one part start at about the same place and a seam alignment has little to do.
    """
    centre = poly.mean(0)
    rel = poly - centre
    start = int(np.argmin(np.abs(np.arctan2(rel[:, 1], rel[:, 0]))))
    ring = np.roll(poly, -start, axis=0)
    ring = np.vstack([ring, ring[:1]])
    seg = np.linalg.norm(np.diff(ring, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    s = np.arange(m) * (cum[-1] / m)
    return np.stack([np.interp(s, cum, ring[:, 0]), np.interp(s, cum, ring[:, 1])], axis=1)
