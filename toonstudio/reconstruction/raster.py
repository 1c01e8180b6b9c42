"""Silhouettes of a reconstructed model without OpenGL, for reports and checks.

A reconstructed part's control points lie in horizontal rows (its sections), so its horizontal
slice at height z is the curve S(u, v(z)), where v(z) inverts the part's height along v. Each image
row's silhouette is then the interval of that curve's projection (sections are convex, as hull
slices are). This holds for models as reconstructed, not after 3D deformation. The GL mask render of the same model must agree with this to within a few pixels on
the boundary; tests check both against each other.
"""
from __future__ import annotations

import numpy as np

from toonstudio.core.frame import ViewFrame

_U_SAMPLES = 360


def part_height_table(surface, n: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(v (n,), z (n,)) along the part, z increasing: its height profile z(v) (rows are horizontal)."""
    v0, v1 = surface.domain_v
    vs = np.linspace(v0, v1, n or 8 * surface.shape[1] + 1)
    z = surface.evaluate_grid(np.array([surface.domain_u[0]]), vs)[0, :, 2]
    order = np.argsort(z, kind="stable")
    return vs[order], z[order]


class ModelRaster:
    """CPU silhouettes of one model in any frame and at any angle.

    Each part is sampled once on a grid (360 points around, two rows per control row up the
    part); a view's silhouette row at height z is then the projection interval of the part's
    slice there, interpolated linearly between the sampled slices.
    """

    def __init__(self, model):
        self._parts = []
        for part in model.parts:
            surface = part.surface
            vs, zs = part_height_table(surface, 2 * surface.shape[1] + 1)
            u0, u1 = surface.domain_u
            pts = surface.evaluate_grid(np.linspace(u0, u1, _U_SAMPLES, endpoint=False), vs)
            self._parts.append((zs, pts[..., 0], pts[..., 1]))  # (nv,), (nu, nv), (nu, nv)

    def mask(self, frame: ViewFrame, width: int, height: int, angle_deg: float | None = None) -> np.ndarray:
        """The silhouette (height, width) uint8, 255 inside, in `frame` seen at `angle_deg`.

        A pixel is inside when its centre is: the convention of the mask render and the benchmark.
        """
        t = np.radians(frame.angle_deg if angle_deg is None else angle_deg)
        inside = np.zeros((height, width), bool)
        z_rows = frame.height_of_row(np.arange(height))
        centres = np.arange(width) + 0.5
        for zs, x, y in self._parts:
            rows = np.nonzero((z_rows > zs[0]) & (z_rows < zs[-1]))[0]
            if not len(rows):
                continue
            # the columns' extremes per sampled slice: the extremes of the projection, mapped
            # to columns after (the same numbers: rounding keeps the order, and scale > 0)
            across = x * np.cos(t) + y * np.sin(t)
            lo = np.interp(z_rows[rows], zs, frame.axis_x + frame.scale * across.min(0))
            hi = np.interp(z_rows[rows], zs, frame.axis_x + frame.scale * across.max(0))
            inside[rows] |= (centres >= lo[:, None]) & (centres <= hi[:, None])
        return inside.astype(np.uint8) * 255


def model_mask(model, frame: ViewFrame, width: int, height: int, angle_deg: float | None = None) -> np.ndarray:
    """One silhouette of `model` (see ModelRaster.mask); build a ModelRaster for many."""
    return ModelRaster(model).mask(frame, width, height, angle_deg)


def iou(a: np.ndarray, b: np.ndarray) -> float:
    """Intersection over union of two masks of one shape (nonzero / > 127 counts as inside)."""
    a = a > 127 if a.dtype == np.uint8 else a.astype(bool)
    b = b > 127 if b.dtype == np.uint8 else b.astype(bool)
    union = np.logical_or(a, b).sum()
    return 1.0 if union == 0 else float(np.logical_and(a, b).sum() / union)
