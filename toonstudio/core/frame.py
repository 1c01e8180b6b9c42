"""The pixel frame of one orthographic turn-around view.

Convention (project format v1, normative): world z is up; a view at angle t maps a world
point (x, y, z) to the continuous image position

    column = axis_x + scale * (x cos t + y sin t)
    row    = baseline_y - scale * z

and pixel (c, r) covers [c, c+1) x [r, r+1), so its centre is (c + 0.5, r + 0.5).
The viewer at angle t looks along (-sin t, cos t, 0); the image's right is
e_t = (cos t, sin t) in the horizontal plane. Views are orthographic about the vertical
world axis (paper §2: each silhouette is extruded along its view direction).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["ViewFrame"]


@dataclass(frozen=True)
class ViewFrame:
    """Where a view's image sits in the world: its angle and its pixel frame.

    angle_deg: rotation of the view about the vertical axis, degrees.
    axis_x: image column (continuous) of the rotation axis.
    baseline_y: image row (continuous) of world height z = 0.
    scale: pixels per world unit (> 0).
    """

    angle_deg: float
    axis_x: float
    baseline_y: float
    scale: float = 1.0

    def __post_init__(self) -> None:
        for name in ("angle_deg", "axis_x", "baseline_y", "scale"):
            v = float(getattr(self, name))
            if not math.isfinite(v):
                raise ValueError(f"ViewFrame.{name} must be finite, got {v!r}")
            object.__setattr__(self, name, v)
        if self.scale <= 0:
            raise ValueError(f"ViewFrame.scale must be > 0, got {self.scale!r}")

    @classmethod
    def from_view(cls, view: dict) -> "ViewFrame":
        """From a project-file view entry (``angle_deg``, ``axis_x``, ``baseline_y``, optional ``scale``)."""
        return cls(view["angle_deg"], view["axis_x"], view["baseline_y"], view.get("scale", 1.0))

    @property
    def angle_rad(self) -> float:
        return math.radians(self.angle_deg)

    @property
    def direction(self) -> np.ndarray:
        """e_t = (cos t, sin t), shape (2,): the world horizontal direction of the image's right."""
        t = self.angle_rad
        return np.array([math.cos(t), math.sin(t)])

    @property
    def view_dir(self) -> np.ndarray:
        """(-sin t, cos t, 0), shape (3,): the direction the viewer looks along."""
        t = self.angle_rad
        return np.array([-math.sin(t), math.cos(t), 0.0])

    def project(self, points) -> np.ndarray:
        """World points (N, 3) -> continuous pixel coordinates (N, 2) as (column, row)."""
        p = np.asarray(points, dtype=float)
        if p.ndim != 2 or p.shape[1] != 3:
            raise ValueError(f"project expects points of shape (N, 3), got {p.shape}")
        e = self.direction
        col = self.axis_x + self.scale * (p[:, 0] * e[0] + p[:, 1] * e[1])
        row = self.baseline_y - self.scale * p[:, 2]
        return np.stack([col, row], axis=1)

    def row_of_height(self, z):
        """Integer image row holding height z: floor(baseline_y - scale * z). Scalar or array."""
        r = np.floor(self.baseline_y - self.scale * np.asarray(z, dtype=float)).astype(np.int64)
        return int(r) if r.ndim == 0 else r

    def height_of_row(self, r):
        """Height of the centre of image row r: z = (baseline_y - r - 0.5) / scale. Scalar or array."""
        z = (self.baseline_y - np.asarray(r, dtype=float) - 0.5) / self.scale
        return float(z) if z.ndim == 0 else z
