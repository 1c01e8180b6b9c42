"""Bounding boxes of point arrays, computed one coordinate at a time.

numpy 2.4 reduces an (n, 3) array along its long axis about 10x slower than it reduces each
(strided) column on its own: 2.3 ms against 0.2 ms for a part's 57,000 control points. The
interactive paths take these boxes on every stroke and frame.
"""
from __future__ import annotations

import numpy as np


def bounds(points) -> tuple[np.ndarray, np.ndarray]:
    """(lo (k,), hi (k,)): per-coordinate min and max of points (..., k), at least one point."""
    p = np.asarray(points)
    p = p.reshape(-1, p.shape[-1])
    return (np.array([p[:, c].min() for c in range(p.shape[1])]),
            np.array([p[:, c].max() for c in range(p.shape[1])]))


def extent(points) -> float:
    """The diagonal of the bounding box of points (..., k); 0 for one point."""
    lo, hi = bounds(points)
    return float(np.linalg.norm(hi - lo))


def span(points) -> float:
    """The largest side of the bounding box of points (..., k) (numpy's ptp, then max)."""
    lo, hi = bounds(points)
    return float((hi - lo).max())
