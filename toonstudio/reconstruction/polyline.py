"""Small polygon helpers shared by the reconstruction stages."""
from __future__ import annotations

import numpy as np


def polygon_area(poly: np.ndarray) -> float:
    """Signed area of a closed polygon (k, 2): positive when counter-clockwise (shoelace; the
    closing edge apart, without np.roll's copies: a reconstruction asks for thousands)."""
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.dot(x[:-1], y[1:]) - np.dot(y[:-1], x[1:]) + x[-1] * y[0] - y[-1] * x[0])


def resample_closed(poly: np.ndarray, m: int) -> np.ndarray:
    """m points (m, 2) at equal arc length around the closed polygon (k, 2).

    The loop starts where the polygon crosses the ray from its vertex mean towards +x (a point
    that moves continuously as the polygon changes), so that neighbouring sections of a part are
    sampled in phase and their fits round the corners alike.
    """
    centre = np.array([poly[:, 0].mean(), poly[:, 1].mean()])       # per column: see nurbs.arrays
    ring = np.vstack([poly, poly[:1]]) - centre
    seg = np.hypot(ring[1:, 0] - ring[:-1, 0], ring[1:, 1] - ring[:-1, 1])
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    # the edge that crosses the +x ray: y changes sign upwards, at x > 0
    y0, y1 = ring[:-1, 1], ring[1:, 1]
    t = np.where(y1 != y0, -y0 / np.where(y1 != y0, y1 - y0, 1.0), -1.0)
    x = ring[:-1, 0] + t * (ring[1:, 0] - ring[:-1, 0])
    hit = np.nonzero((y0 <= 0) & (y1 > 0) & (x > 0))[0]
    offset = cum[hit[0]] + t[hit[0]] * seg[hit[0]] if len(hit) else 0.0
    s = (offset + np.arange(m) * (cum[-1] / m)) % cum[-1]
    return centre + np.stack([np.interp(s, cum, ring[:, 0]), np.interp(s, cum, ring[:, 1])], axis=1)
