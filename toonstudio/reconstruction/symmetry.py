"""Mirror symmetry from the drawings: free mirrored views, and the plane found from the drawings.

Every drawing of a character symmetric about the plane facing phi is also a drawing at its
partner angle (`core.mirror.mirrored_angle`); the parts are mirrored exactly by
`core.mirror.symmetrize`.
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from toonstudio.core.frame import ViewFrame
from toonstudio.core.mirror import mirrored_angle

__all__ = ["with_mirrored_views", "detect_front_angle", "SymmetryEstimate"]

#: two views closer than this (degrees, modulo 180) carry the same silhouette information
SAME_VIEW_DEG = 0.5
#: misfits closer than this to the least are as good (a flat bottom: few views, round figures)
FLAT = 1e-4


def with_mirrored_views(silhouettes: list, frames: list[ViewFrame], front_deg: float) -> tuple[list, list]:
    """The views plus each one's mirrored partner (the same silhouette at `mirrored_angle`),
    leaving out partners within SAME_VIEW_DEG (modulo 180) of a view already there."""
    sils, out = list(silhouettes), list(frames)
    for sil, frame in zip(silhouettes, frames):
        angle = mirrored_angle(frame.angle_deg, front_deg)
        if all(min((angle - f.angle_deg) % 180.0, 180.0 - (angle - f.angle_deg) % 180.0) >= SAME_VIEW_DEG
               for f in out):
            sils.append(sil)
            out.append(replace(frame, angle_deg=angle))
    return sils, out


class SymmetryEstimate:
    """What `detect_front_angle` found: the plane's front angle (degrees, [0, 180)), how far the
    drawings are from symmetric about it (`misfit`: how far the mirrored views cut into the
    drawings' own extents, over the figure's mean half-width), and whether that is close
    enough to use."""

    #: drawings of a symmetric character misfit by under this; a lopsided one by several times it
    ACCEPT = 0.01

    def __init__(self, front_deg: float, misfit: float):
        self.front_deg, self.misfit = front_deg, misfit

    @property
    def accepted(self) -> bool:
        return self.misfit <= self.ACCEPT

    def describe(self) -> str:
        verdict = "symmetric" if self.accepted else f"not symmetric enough to use (misfit over {self.ACCEPT:g})"
        return f"mirror plane facing {self.front_deg:.1f} deg, misfit {self.misfit:.4f}: {verdict}"


def _row_extents(silhouettes: list, frames: list[ViewFrame], rows: int = 32) -> tuple[np.ndarray, np.ndarray]:
    """Support values (R, 2V) of the figure's horizontal slices at R heights every view covers,
    along the views' rights e_t then lefts -e_t, in world units about the axis; and those
    directions (2V,) in radians. From each view's outermost silhouette pixels in the row."""
    tops, bottoms = [], []
    for sil, f in zip(silhouettes, frames):
        filled = np.flatnonzero(sil.any(axis=1))
        if not len(filled):
            return np.zeros((0, 2 * len(frames))), np.zeros(2 * len(frames))
        tops.append(f.height_of_row(filled[-1] + 0.5))
        bottoms.append(f.height_of_row(filled[0] + 0.5))
    z = np.linspace(max(tops), min(bottoms), rows + 2)[1:-1]
    h = np.empty((rows, 2 * len(frames)))
    for v, (sil, f) in enumerate(zip(silhouettes, frames)):
        r = np.clip(f.row_of_height(z), 0, sil.shape[0] - 1)
        cols = [np.flatnonzero(sil[k]) for k in r]
        h[:, v] = [(c[-1] + 1 - f.axis_x) / f.scale if len(c) else np.nan for c in cols]
        h[:, len(frames) + v] = [(f.axis_x - c[0]) / f.scale if len(c) else np.nan for c in cols]
    t = np.radians([f.angle_deg for f in frames])
    return h[np.isfinite(h).all(axis=1)], np.r_[t, t + math.pi]


def _supports(h: np.ndarray, theta: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Support values (R, M) along directions `at` (M,) of the polygons {x : x . e_k <= h_k}
    (R, K) with normals theta (K,): in 2D the bound is met by two of the constraints, so it is the
    least of a_k h_k + b_l h_l over the pairs whose normals' cone holds the direction
    (e = a e_k + b e_l, a, b >= 0)."""
    gap = np.sin(theta[None, :] - theta[:, None])                                  # (K, K): sin(l - k)
    a = np.sin(theta[None, None, :] - at[:, None, None]) / np.where(np.abs(gap) > 1e-9, gap, np.nan)
    b = np.sin(at[:, None, None] - theta[None, :, None]) / np.where(np.abs(gap) > 1e-9, gap, np.nan)
    ok = (a >= -1e-12) & (b >= -1e-12)                                              # (M, K, K)
    bound = h[:, None, :, None] * a[None] + h[:, None, None, :] * b[None]            # (R, M, K, K)
    bound = np.where(ok[None], bound, np.inf).min(axis=(2, 3))
    alone = np.abs(np.cos(at[:, None] - theta[None, :]) - 1) < 1e-12                # a constraint along it
    return np.minimum(bound, np.where(alone[None], h[:, None, :], np.inf).min(axis=2))


def detect_front_angle(silhouettes: list, frames: list[ViewFrame]) -> SymmetryEstimate:
    """The front angle of the mirror plane the drawings agree with best.

    For a plane facing phi, each view's row extents are also those of its mirrored view
    (`mirrored_angle`). For a symmetric figure and the right phi, the slice these bound
    together still reaches every drawn extent; a wrong phi or a lopsided figure makes the
    mirrored extents cut into the drawn ones. The misfit is the mean cut over the figure's mean
    half-width, over a 2-degree grid of phi and then a 0.1-degree one about the best (where
    few views leave the misfit flat about its least, the middle of the flat).
    """
    h, theta = _row_extents(silhouettes, frames)
    if not len(h):
        return SymmetryEstimate(0.0, math.inf)
    scale = max(float(np.abs(h).mean()), 1e-300)
    t = np.radians([f.angle_deg for f in frames])

    def misfit(front_deg: float) -> float:
        mirrored = np.radians(2.0 * front_deg + 180.0) - t
        normals = np.r_[theta, mirrored, mirrored + math.pi]
        values = np.concatenate([h, h], axis=1)                 # a mirrored view's right is the drawing's
        return float((h - _supports(values, normals, theta)).mean() / scale)

    grid = np.arange(0.0, 180.0, 2.0)
    best = float(grid[np.argmin([misfit(a) for a in grid])])
    fine = best + np.arange(-2.0, 2.0001, 0.1)
    values = np.array([misfit(a) for a in fine])
    best = float(fine[values <= values.min() + FLAT].mean())   # the middle of a flat bottom
    return SymmetryEstimate(best % 180.0, misfit(best))
