"""Silhouettes to NURBS parts (paper §2, Figs. 3 to 6): hull slices, section curves, skinned parts."""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from toonstudio.core.frame import ViewFrame
from toonstudio.core.hull import HullError, compute_hull
from toonstudio.core.model import Part
from toonstudio.core.parts import track_parts
from toonstudio.core.polyline import polygon_area, resample_closed
from toonstudio.nurbs import align_sections, fit_closed_curves_uniform, knots, loft


@dataclass(frozen=True)
class ReconstructionSettings:
    """What the artist can set. Defaults follow the paper and the drawings' resolution."""

    gap_px: float = 2.0            # outline gaps up to this wide are closed before the fill
    slice_step_px: float = 1.0     # slice spacing, in view 0's pixel rows
    subpixel_sigma: float = 3.0    # vertical blur (px) giving silhouette rows sub-pixel ends; 0: off
    section_ctrl: int = 100        # control points per section curve (the paper's 100)
    section_samples: int = 400     # points a section polygon is resampled to before the fit
    smoothing: float = 0.0         # weight of the section fit's bending penalty
    row_spacing_px: float = 1.0    # height between control rows, in view 0 px: 1 interpolates every slice
    min_area_px: float = 2.0       # slice components smaller than this (view-0 px^2) are noise

    def __post_init__(self):
        checks = {"gap_px": self.gap_px >= 0, "subpixel_sigma": 0 <= self.subpixel_sigma <= 8,
                  "slice_step_px": 0.25 <= self.slice_step_px <= 64,
                  "section_ctrl": 8 <= self.section_ctrl <= 1000,
                  "section_samples": self.section_samples >= 2 * self.section_ctrl,
                  "smoothing": self.smoothing >= 0,
                  "row_spacing_px": 1 <= self.row_spacing_px <= 64,
                  "min_area_px": self.min_area_px >= 0}
        for name, ok in checks.items():
            if not ok:
                raise SettingsError(name, f"{getattr(self, name)!r} is out of range")

    @classmethod
    def from_mapping(cls, values) -> "ReconstructionSettings":
        """Settings from a project's `settings` object; keys it does not know are ignored."""
        if not isinstance(values, dict):
            raise SettingsError("", f"expected an object, got {values!r}")
        known = {k: v for k, v in values.items() if k in cls.__dataclass_fields__}
        for key, value in known.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise SettingsError(key, f"expected a number, got {value!r}")
        return cls(**known)


class SettingsError(ValueError):
    """A setting out of range; `field` names it (empty for the settings object itself)."""

    def __init__(self, field: str, reason: str):
        self.field, self.reason = field, reason
        super().__init__(f"settings.{field}: {reason}" if field else f"settings: {reason}")


def slice_heights(frame: ViewFrame, image_height: int, step_px: float) -> np.ndarray:
    """Heights (S,) bottom to top at `step_px` spacing, through view 0's row centres when step is 1."""
    rows = np.arange(image_height - 1, -1, -step_px)
    return frame.height_of_row(rows)


def fit_sections(polygons: list[np.ndarray], settings: ReconstructionSettings) -> np.ndarray:
    """Closed cubic section curves (paper §2, Fig. 4) for hull slice components.

    polygons: convex (k, 2) CCW outlines. Returns the control points (P, section_ctrl, 2) of
    periodic uniform cubic curves (`NurbsCurve.closed_uniform`), all fitted in one product.
    Sections are skinned by lofting their aligned control points (NURBS Book §10.3).
    """
    loops = np.stack([resample_closed(p, settings.section_samples) for p in polygons])
    return fit_closed_curves_uniform(loops, settings.section_ctrl, 3, settings.smoothing)


def build_parts(silhouettes: list[np.ndarray], frames: list[ViewFrame], settings: ReconstructionSettings,
                stage: Callable[[str, float], None]) -> tuple[list[Part], dict[str, float]]:
    """Reconstruct the parts from silhouettes (H_i, W_i) bool and their frames.

    Returns the parts and the time per stage in seconds. Raises HullError when the views'
    extrusions do not intersect.
    """
    timings = {}
    stage("visual hull", 0.0)
    t = time.perf_counter()
    step = settings.slice_step_px
    heights = slice_heights(frames[0], silhouettes[0].shape[0], step)
    hull = compute_hull(silhouettes, frames, heights=heights, subpixel_sigma=settings.subpixel_sigma)
    timings["hull"] = time.perf_counter() - t

    stage("sections", 0.0)
    t = time.perf_counter()
    min_area = settings.min_area_px / frames[0].scale ** 2
    slices = [[p for p in comps if polygon_area(p) >= min_area] for comps in hull.slices]
    flat = [(s, k) for s, comps in enumerate(slices) for k in range(len(comps))]
    if not flat:
        raise HullError("the visual hull has no slice larger than the noise threshold")
    ctrl = fit_sections([slices[s][k] for s, k in flat], settings)
    index = {sk: i for i, sk in enumerate(flat)}
    timings["sections"] = time.perf_counter() - t

    stage("parts", 0.0)
    t = time.perf_counter()
    tracks = track_parts(slices)
    dz = step / frames[0].scale
    knots_u = knots.periodic_uniform(settings.section_ctrl, 3)
    parts = []
    for n, track in enumerate(tracks):
        stage("parts", n / len(tracks))
        zs = np.array([hull.heights[s] for s, _ in track.members])
        lo, hi = zs[0] - dz / 2, zs[-1] + dz / 2
        rings = align_sections(ctrl[[index[sk] for sk in track.members]])
        # Pole caps half a slice beyond the end sections, as degenerate sections: with v
        # proportional to z, the part's height is linear in v and its slice at z is S(u, v(z)).
        rings = np.concatenate([rings[:1].mean(1, keepdims=True).repeat(rings.shape[1], 1), rings,
                                rings[-1:].mean(1, keepdims=True).repeat(rings.shape[1], 1)])
        ring_z = np.concatenate([[lo], zs, [hi]])
        sections = np.concatenate([rings, np.broadcast_to(ring_z[:, None, None], rings.shape[:2] + (1,))], 2)
        n_rows = max(4, int(np.ceil(len(sections) * step / settings.row_spacing_px)))
        surface = loft(sections, 3, knots_u, True, (ring_z - lo) / (hi - lo), 3, n_rows)
        parts.append(Part(f"part_{n:02d}", surface, (float(lo), float(hi)), track.below, track.above))
    timings["parts"] = time.perf_counter() - t
    return parts, timings
