"""Exact CPU rasteriser for silhouettes: ground truth for render_mask.

Samples pixel centres exactly (float64) with the tie rule llvmpipe was measured to
use: a centre lying exactly on an edge is inside for left edges and for bottom
edges (interior above, in image rows). Note cv2.fillConvexPoly is NOT a
pixel-centre rasteriser: it rounds span ends to the nearest pixel and draws the
edges, so it covers about half a pixel more on every side.
"""
from __future__ import annotations

import numpy as np

from .camera import ViewCamera


def reference_mask(meshes, camera: ViewCamera) -> np.ndarray:
    """(H,W) uint8, 255 where a pixel centre is covered by a projected triangle."""
    h, w = camera.height, camera.width
    mask = np.zeros((h, w), bool)
    for m in meshes:
        for tri in camera.project(m.vertices)[m.triangles]:
            (x0, y0), (x1, y1), (x2, y2) = tri
            area = (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0)
            if area == 0:
                continue
            if area < 0:
                tri = tri[[0, 2, 1]]
            c0 = np.clip(np.floor(tri[:, 0].min() - 0.5).astype(int), 0, w)
            c1 = np.clip(np.ceil(tri[:, 0].max() + 0.5).astype(int), 0, w)
            r0 = np.clip(np.floor(tri[:, 1].min() - 0.5).astype(int), 0, h)
            r1 = np.clip(np.ceil(tri[:, 1].max() + 0.5).astype(int), 0, h)
            if c1 <= c0 or r1 <= r0:
                continue
            py, px = np.mgrid[r0:r1, c0:c1] + 0.5
            inside = np.ones(px.shape, bool)
            for a, b in ((tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0])):
                dx, dy = b - a
                e = dx * (py - a[1]) - dy * (px - a[0])        # >= 0 inside
                tie_in = dy < 0 or (dy == 0 and dx < 0)         # left or bottom edge
                inside &= (e >= 0) if tie_in else (e > 0)
            mask[r0:r1, c0:c1] |= inside
    return mask.astype(np.uint8) * 255
