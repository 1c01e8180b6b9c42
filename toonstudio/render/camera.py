"""Orthographic view camera implementing the project's image convention.

World z is up. At angle t (and elevation 0) world p = (x, y, z) maps to
    column = axis_x + scale * (x cos t + y sin t),   row = baseline_y - scale * z
and the viewer looks along (-sin t, cos t, 0). Pixel (c, r) covers
[c, c+1) x [r, r+1); its centre is (c + 0.5, r + 0.5).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from pyrr import matrix44


@dataclass(frozen=True)
class ViewCamera:
    """A frame (width, height, axis_x, baseline_y, scale) seen at angle_deg.

    elevation_deg > 0 looks from above: the view tilts about the image's
    horizontal axis through image point (axis_x, baseline_y), i.e. about the
    world line through the origin along `right`.
    """

    width: int
    height: int
    axis_x: float
    baseline_y: float
    scale: float
    angle_deg: float
    elevation_deg: float = 0.0

    @cached_property
    def basis(self) -> np.ndarray:
        """(3,3) float64 rows: right (image +column), up (image -row), view direction."""
        t, e = np.radians(self.angle_deg), np.radians(self.elevation_deg)
        right = np.array([np.cos(t), np.sin(t), 0.0])
        d0 = np.array([-np.sin(t), np.cos(t), 0.0])
        z = np.array([0.0, 0.0, 1.0])
        ce, se = (1.0, 0.0) if e == 0 else (np.cos(e), np.sin(e))
        return np.stack([right, ce * z + se * d0, ce * d0 - se * z])

    @property
    def view_direction(self) -> np.ndarray:
        """(3,) unit vector the viewer looks along; nearer points have smaller dot."""
        return self.basis[2].copy()

    def project(self, points) -> np.ndarray:
        """World points (N,3) -> continuous pixel coordinates (N,2) as (column, row)."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        b = self.basis
        return np.stack([self.axis_x + self.scale * (p @ b[0]),
                         self.baseline_y - self.scale * (p @ b[1])], axis=1)

    def depth(self, points) -> np.ndarray:
        """View depth (N,) = view_direction . p, world units (smaller is nearer)."""
        return np.asarray(points, dtype=np.float64).reshape(-1, 3) @ self.basis[2]

    def depth_range(self, center, radius, pad=1e-3) -> tuple[float, float]:
        """(near, far) view depths enclosing a bounding sphere, slightly padded."""
        d = float(np.asarray(center, float) @ self.basis[2])
        r = float(radius) * (1 + pad) + 1e-6 * max(1.0, abs(d))
        return d - r, d + r

    def mvp(self, depth_range) -> np.ndarray:
        """(4,4) float64 world -> clip matrix (column vectors: clip = M @ [p, 1]).

        NDC x = 2 column / width - 1, NDC y = 1 - 2 row / height, NDC z maps
        depth_range (near, far) to (-1, 1). With a (width, height) viewport, GL
        window x = column and window y = height - row, so sampling at window
        pixel centres is sampling at image pixel centres (row flip on readback).
        """
        near, far = depth_range
        b, w, h, s = self.basis, self.width, self.height, self.scale
        view = np.eye(4)  # eye space: x right, y up, looking down -z (GL's convention)
        view[0, :3], view[1, :3], view[2, :3] = b[0], b[1], -b[2]
        # the image's pixel frame as a glOrtho box in eye units (pyrr is row-major: transpose)
        ortho = matrix44.create_orthogonal_projection(
            -self.axis_x / s, (w - self.axis_x) / s, (self.baseline_y - h) / s, self.baseline_y / s,
            near, far, dtype=np.float64).T
        return ortho @ view
