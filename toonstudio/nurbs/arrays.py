"""Array helpers for the interactive paths, where numpy's general versions cost too much.

numpy 2.4 reduces an (n, 3) array along its long axis about 10x slower than it reduces each
(strided) column on its own (2.3 ms against 0.2 ms for a part's 57,000 control points), and
np.cross spends most of a small call moving axes (23 us against 8 for 26 vectors; 2.4x faster
at 50,000 too). A stroke's solve and frame take these on every round and part.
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


def norms(x: np.ndarray) -> np.ndarray:
    """np.linalg.norm(x, axis=-1) for (..., 3) x, bit for bit (the same sum, x0^2 + x1^2 then
    + x2^2), coordinate by coordinate: numpy reduces a length-3 last axis slowly."""
    return np.sqrt(x[..., 0] * x[..., 0] + x[..., 1] * x[..., 1] + x[..., 2] * x[..., 2])


def dots(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(a * b).sum(-1) for broadcastable (..., 3) a and b, bit for bit, coordinate by coordinate
    (as `norms`)."""
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis (length 3) of broadcastable float arrays: np.cross's values."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    np.subtract(a1 * b2, a2 * b1, out=out[..., 0])
    np.subtract(a2 * b0, a0 * b2, out=out[..., 1])
    np.subtract(a0 * b1, a1 * b0, out=out[..., 2])
    return out


def nonzero2(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``np.nonzero`` of a 2-D mask, the same (rows, cols) in the same (row-major) order: numpy 2.4's
    2-D nonzero takes 1.1 ms on a 560 x 630 mask with 2,000 set, flatnonzero and divmod 0.1 ms."""
    rows, cols = np.divmod(np.flatnonzero(mask), mask.shape[1])
    return rows, cols
