"""Silhouettes to NURBS parts (paper §2, Figs. 3 to 6): hull slices, section curves, skinned parts."""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from typing import Callable

import cv2
import numpy as np

from toonstudio.core.frame import ViewFrame
from toonstudio.reconstruction.hull import HullError, voted_hull
from toonstudio.reconstruction.limbs import limb_drawings, round_across
from toonstudio.core.model import Part
from toonstudio.reconstruction.parts import (PartTrack, absorb_slivers, drop_ghosts, join_slices, overlapped,
                                             slice_overlaps, split_bands, track_parts)
from toonstudio.reconstruction.polyline import padded_polygons, polygon_area
from toonstudio.reconstruction.sections import grazing_edges, known_directions, steady_free_edges, support_sections
from toonstudio.reconstruction.side_limbs import body_drawings, find_tubes, unknown_sides, with_tubes
from toonstudio.core.mirror import aligned, rotated_parts, symmetrize
from toonstudio.reconstruction.symmetry import with_mirrored_views
from toonstudio.nurbs import NurbsSurface, fit_closed_curves_uniform, knots, loft


@dataclass(frozen=True)
class ReconstructionSettings:
    """What the artist can set. Defaults follow the paper and the drawings' resolution."""

    gap_px: float = 2.0            # outline gaps up to this wide are closed before the fill
    slice_step_px: float = 1.0     # slice spacing, in view 0's pixel rows
    subpixel_sigma: float = 3.0    # vertical blur (px) giving silhouette rows sub-pixel ends; 0: off
    section_ctrl: int = 100        # control points per section curve (the paper's 100)
    section_samples: int = 400     # points a section polygon is resampled to before the fit
    smoothing: float = 0.0         # weight of the section fit's bending penalty
    row_spacing_px: float = 3.0    # height between control rows, in view 0 px: 1 interpolates every slice;
                                   # more fits them in least squares, which takes the slices' ripple out
    min_area_px: float = 2.0       # slice components smaller than this (view-0 px^2) are noise
    symmetry: float | str | None = None   # the mirror plane's front angle (degrees), "auto", or None: off
    hull_tolerance_px: int = 0     # robust hull: every view's silhouette rows widened by this much each side
    hull_vote: int = 0             # robust hull: keep what all views but this many contain (0 to 2)
    limbs: str = "auto"            # "auto": limbs held out sideways (limbs.py) or beside the body (side_limbs.py)
                                   # are found and built apart; "off"

    #: the range each setting must lie in (finite, inclusive); beyond these a reconstruction would
    #: run out of memory or time rather than fail, so they are refused up front
    RANGES = {"gap_px": (0, 100), "subpixel_sigma": (0, 8), "slice_step_px": (0.25, 64), "section_ctrl": (8, 1000),
              "section_samples": (16, 20000), "smoothing": (0, 1e6), "row_spacing_px": (1, 64),
              "min_area_px": (0, 1e6), "hull_tolerance_px": (0, 50), "hull_vote": (0, 2)}
    WHOLE = ("section_ctrl", "section_samples", "hull_tolerance_px", "hull_vote")

    def __post_init__(self):
        for name, (lo, hi) in self.RANGES.items():
            value = getattr(self, name)
            if not lo <= value <= hi:                      # NaN fails too
                shown = repr(value) if len(repr(value)) <= 24 else repr(value)[:12] + "..."
                raise SettingsError(name, f"{shown} is out of range ({lo:g} to {hi:g})")
            if name in self.WHOLE and value != int(value):
                raise SettingsError(name, f"expected a whole number, got {value!r}")
        object.__setattr__(self, "symmetry", symmetry_setting(self.symmetry))
        if self.limbs not in ("auto", "off"):
            raise SettingsError("limbs", f'expected "auto" or "off", got {self.limbs!r}')
        if self.section_samples < 2 * self.section_ctrl:
            raise SettingsError("section_samples", f"{self.section_samples!r} is less than twice "
                                f"section_ctrl ({self.section_ctrl})")
        for name in self.WHOLE:
            object.__setattr__(self, name, int(getattr(self, name)))

    @classmethod
    def from_mapping(cls, values) -> "ReconstructionSettings":
        """Settings from a project's `settings` object; keys it does not know are ignored."""
        if not isinstance(values, dict):
            raise SettingsError("", f"expected an object, got {values!r}")
        known = {k: v for k, v in values.items() if k in cls.__dataclass_fields__}
        for key, value in known.items():
            if key in ("symmetry", "limbs"):         # checked in __post_init__
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise SettingsError(key, f"expected a number, got {value!r}")
        return cls(**known)


SLIVER = 0.025  # a part whose smallest bounding-box side is under this share of the model's height is a sliver
GHOST_GAP_PX = 0.25  # a part whose every view is covered by other parts but for gaps this narrow is a ghost
ABRUPT = 3.0    # a step this many times its neighbours' is a step of the hull (`abrupt_steps`)
LIMB_MIN_HALF_PX = 1.5  # a limb's round sections are at least this wide each side of its axis (view 0 px)
JUMP_PX = 4.0   # sections farther apart than this (view 0 px, as shapes) join by a straight piece
SLIDE_WINDOW = 6  # a section's samples may slide this many places along it from one to the next (`shape_steps`)
BAND_OVERLAP_PX = 4.0  # a band's cells reach this far (view 0 px) past the cut between them (`split_bands`)
FLICKER_PX = 8.0  # a part's edge held for fewer rows than this between rows where it is free is freed (`steady_free_edges`)


def symmetry_setting(value) -> float | str | None:
    """The `symmetry` setting as ReconstructionSettings holds it, from the project's or the
    command line's form: {"front_angle_deg": A} or a number (A), "auto", "off" or null (None)."""
    if isinstance(value, dict) and set(value) == {"front_angle_deg"}:
        value = value["front_angle_deg"]
    if value is None or value == "off":
        return None
    if value == "auto":
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise SettingsError("symmetry", f'expected "auto", "off" or {{"front_angle_deg": A}}, got {value!r}')
    if not -360 <= value <= 360:
        raise SettingsError("symmetry", f"a front angle of {value:g} degrees is out of range (-360 to 360)")
    return float(value)


class SettingsError(ValueError):
    """A setting out of range; `field` names it (empty for the settings object itself)."""

    def __init__(self, field: str, reason: str):
        self.field, self.reason = field, reason
        super().__init__(f"settings.{field}: {reason}" if field else f"settings: {reason}")


def widened(silhouettes: list[np.ndarray], px: int) -> list[np.ndarray]:
    """Silhouettes (H, W) bool with every row's runs widened by `px` on each side (the robust
    hull's tolerance: each view's strips dilated), or as they are for 0."""
    if px <= 0:
        return silhouettes
    kernel = np.ones((1, 2 * px + 1), np.uint8)
    return [cv2.dilate(s.astype(np.uint8), kernel) > 0 for s in silhouettes]


def slice_heights(frame: ViewFrame, image_height: int, step_px: float) -> np.ndarray:
    """Heights (S,) bottom to top at `step_px` spacing, through view 0's row centres when step is 1."""
    rows = np.arange(image_height - 1, -1, -step_px)
    return frame.height_of_row(rows)


def fit_sections(polygons: list[np.ndarray], directions: np.ndarray, settings: ReconstructionSettings,
                 unknown: np.ndarray | None = None) -> np.ndarray:
    """Closed cubic section curves (paper §2, Fig. 4) for hull slice components.

    polygons: convex (k, 2) CCW outlines; directions: the outward normals (M,) the views see
    (`sections.known_directions`). Each polygon is rounded into the smooth convex section that
    touches the drawn outlines (`sections.support_sections`), sampled half by arc length and half
    by outward normal, and fitted by a periodic uniform cubic curve (`NurbsCurve.closed_uniform`),
    all in one product.
    Returns the control points (P, section_ctrl, 2); control point i of neighbouring sections sits
    at about the same normal, so sections loft as they are (NURBS Book §10.3).
    """
    V = padded_polygons(polygons)
    counts = np.array([len(p) for p in polygons])
    loops = support_sections(V, counts, directions, settings.section_samples, unknown)
    return fit_closed_curves_uniform(loops, settings.section_ctrl, 3, settings.smoothing)


def _tracked(silhouettes: list[np.ndarray], frames: list[ViewFrame], settings: ReconstructionSettings,
             stage: Callable[[str, float], None], timings: dict, limb: bool):
    """The visual hull of silhouettes (H_i, W_i) bool, its slices' components (noise left out),
    their overlaps (`slice_overlaps`) and the parts over them; the stages' seconds added to
    `timings`."""
    stage("visual hull", 0.0)
    t = time.perf_counter()
    step = settings.slice_step_px
    heights = slice_heights(frames[0], silhouettes[0].shape[0], step)
    hull = voted_hull(widened(silhouettes, settings.hull_tolerance_px), frames, heights, settings.hull_vote,
                      settings.subpixel_sigma)
    if limb:                                        # a limb found in the drawings (limbs.py)
        hull = round_across(hull, LIMB_MIN_HALF_PX / frames[0].scale)
    timings["hull"] = timings.get("hull", 0.0) + time.perf_counter() - t

    stage("parts", 0.0)
    t = time.perf_counter()
    min_area = settings.min_area_px / frames[0].scale ** 2
    slices = [[p for p in comps if polygon_area(p) >= min_area] for comps in hull.slices]
    if not any(slices):
        raise HullError("the visual hull has no slice larger than the noise threshold")
    overlaps = slice_overlaps(slices)
    tracks = _tracks_of(slices, overlaps, frames, step / frames[0].scale)
    timings["parts"] = timings.get("parts", 0.0) + time.perf_counter() - t
    return hull, slices, overlaps, tracks


def _tracks_of(slices: list[list[np.ndarray]], overlaps: list[np.ndarray], frames: list[ViewFrame],
               dz: float) -> list[PartTrack]:
    """The parts over slices' components (their overlaps as track_parts takes them; slice
    spacing dz), slivers absorbed, ghosts dropped."""
    height = (len(slices) - next(s for s, comps in enumerate(slices[::-1]) if comps)
              - next(s for s, comps in enumerate(slices) if comps)) * dz
    return drop_ghosts(absorb_slivers(track_parts(slices, overlaps), slices, dz, SLIVER * height), slices,
                       np.array([f.direction for f in frames]), GHOST_GAP_PX / frames[0].scale)


def build_parts(silhouettes: list[np.ndarray], frames: list[ViewFrame], settings: ReconstructionSettings,
                stage: Callable[[str, float], None], limb: bool = False) -> tuple[list[Part], dict[str, float]]:
    """Reconstruct the parts from silhouettes (H_i, W_i) bool and their frames.

    Returns the parts and the time per stage in seconds. Raises HullError when the views'
    extrusions do not intersect.

    With `settings.symmetry` a front angle, every view also gives its mirrored view
    (`symmetry.with_mirrored_views`), the parts are built in the character's own frame (so that
    their sections pair up under the mirror) and made exactly symmetric (`symmetry.symmetrize`).
    """
    front = settings.symmetry
    if front is not None:
        silhouettes, frames = with_mirrored_views(silhouettes, frames, front)
        frames = [replace(f, angle_deg=(f.angle_deg - aligned(front)) % 360.0) for f in frames]
    timings = {}
    hull, slices, overlaps, tracks = _tracked(silhouettes, frames, settings, stage, timings, limb)
    dz = settings.slice_step_px / frames[0].scale
    directions = known_directions([f.angle_deg for f in frames])
    tubes, hidden = [], None
    if settings.limbs == "auto" and not limb:
        tubes = find_tubes(slices, tracks, dz)     # limbs beside the body (side_limbs.py)
        if tubes:
            body, hidden = body_drawings(silhouettes, frames, hull.heights, tubes)
            hull, slices, overlaps, tracks = _tracked(body, frames, settings, stage, timings, False)
    # bands where the body's pieces merge and part again, once the limbs beside it are apart
    banded, overlaps = split_bands(slices, overlaps, dz, BAND_OVERLAP_PX / frames[0].scale)
    if banded is not slices:
        slices, tracks = banded, _tracks_of(banded, overlaps, frames, dz)
    body_tracks = len(tracks)
    tracks, slices = with_tubes(tracks, slices, tubes)
    # names say left and back in the character's frame: world x and y, or with a mirror plane
    # its normal e_front (-y there) and its back direction (+x there); they are the parts' own
    # places, before the parts go on into their neighbours
    to_character = np.eye(2) if front is None else np.array([[0.0, -1.0], [1.0, 0.0]])
    names = part_names(tracks, slices, hull.heights, silhouettes[0].shape[0] / frames[0].scale, to_character)
    tracks, slices, carried_from = overlapped(tracks, slices, join_slices(settings.slice_step_px))
    step = settings.slice_step_px

    stage("sections", 0.0)
    t = time.perf_counter()
    flat = sorted({sk for track in tracks for sk in track.members})
    index = {sk: i for i, sk in enumerate(flat)}
    unknown = grazing_edges([slices[s][k] for s, k in flat], [s for s, _ in flat], directions)
    # a section carried into a neighbour is no drawing: where its end section's edge is no drawn
    # outline, neither is its own (a hand's, as deep as the body beside it, stays unpinned)
    for sk, source in carried_from.items():
        unknown[index[sk]] |= unknown[index[source]]
    unknown = steady_free_edges(unknown, [[index[sk] for sk in t.members] for t in tracks],
                                max(1, round(FLICKER_PX / step)))
    if hidden is not None:
        body_members = {sk for track in tracks[:body_tracks] for sk in track.members}
        on_body = np.array([sk in body_members for sk in flat])
        unknown |= unknown_sides([slices[s][k] for s, k in flat], [s for s, _ in flat], hull.heights, frames,
                                 hidden, directions, silhouettes) & on_body[:, None]
    ctrl = fit_sections([slices[s][k] for s, k in flat], directions, settings, unknown)
    timings["sections"] = time.perf_counter() - t

    stage("surfaces", 0.0)
    t = time.perf_counter()
    knots_u = knots.periodic_uniform(settings.section_ctrl, 3)
    jump = JUMP_PX / frames[0].scale
    parts = []
    for n, track in enumerate(tracks):
        stage("surfaces", n / len(tracks))
        zs = np.array([hull.heights[s] for s, _ in track.members])
        rings = ctrl[[index[sk] for sk in track.members]]
        surface = capped_loft(rings, zs, dz / 2, knots_u, step / settings.row_spacing_px, jump)
        parts.append(Part(names[n], surface, (float(zs[0] - dz / 2), float(zs[-1] + dz / 2)),
                          track.below, track.above))
    if front is not None:
        parts, _ = symmetrize(rotated_parts(parts, aligned(front)), front, settings.section_samples)
    timings["surfaces"] = time.perf_counter() - t
    return parts, timings


def reconstruct_parts(silhouettes: list[np.ndarray], frames: list[ViewFrame], settings: ReconstructionSettings,
                      stage: Callable[[str, float], None], drawings: dict | None = None) -> tuple[list[Part], dict[str, float]]:
    """The parts of a figure: from its part drawings when it has them (`build_drawn_parts`), else
    with the limbs the drawings show held out (`limbs.limb_drawings`, unless settings.limbs is
    "off"), else from the whole silhouettes (`build_parts`)."""
    if drawings:
        return build_drawn_parts(drawings, frames, settings, stage)
    limbs = limb_drawings(silhouettes, frames) if settings.limbs == "auto" else None
    if not limbs:
        return build_parts(silhouettes, frames, settings, stage)
    parts, timings = build_drawn_parts(limbs, frames, settings, stage, auto_named=("body",),
                                       limbs=tuple(n for n in limbs if n != "body"))
    # a limb's drawings grow into the body: what falls apart from the limb there are scraps
    # inside the body; each limb keeps its largest piece, under its own name
    keep = [p for p in parts if not p.name.startswith("limb_") or p.name in limbs]
    for name in limbs:
        pieces = [p for p in parts if p.name.startswith(name + "_")]
        if pieces:
            keep.append(replace(max(pieces, key=lambda p: float(np.prod(np.ptp(
                p.surface.control_points.reshape(-1, 3), axis=0)))), name=name, below=(), above=()))
    return keep, timings


def build_drawn_parts(drawings: dict[str, list[np.ndarray]], frames: list[ViewFrame], settings: ReconstructionSettings,
                      stage: Callable[[str, float], None], auto_named: tuple[str, ...] = (),
                      limbs: tuple[str, ...] = ()) -> tuple[list[Part], dict[str, float]]:
    """Parts drawn on their own (paper Fig. 7): each part's silhouettes (H_i, W_i) bool, one a
    view (the whole figure's where a view does not draw the part), reconstructed alone by
    `build_parts`. A part named "arm" comes out as "arm", or "arm_1", "arm_2"... when its hull
    falls into pieces; the pieces of the drawings named in `auto_named` keep `part_names`' names,
    and those named in `limbs` get round sections across (`limbs.round_across`).
    Returns the parts and the summed time per stage. Raises HullError naming the part whose views
    do not intersect."""
    parts, timings = [], {}
    for name, silhouettes in drawings.items():
        try:
            pieces, t = build_parts(silhouettes, frames, settings, stage, limb=name in limbs)
        except HullError as exc:
            raise HullError(f"part {name!r}: {exc}") from None
        first = len(parts)
        for k, piece in enumerate(pieces):
            own = piece.name if name in auto_named else name if len(pieces) == 1 else f"{name}_{k + 1}"
            parts.append(replace(piece, name=own,
                                 below=tuple(first + i for i in piece.below), above=tuple(first + i for i in piece.above)))
        for key, seconds in t.items():
            timings[key] = timings.get(key, 0.0) + seconds
    return parts, timings


def part_names(tracks: list[PartTrack], slices: list[list[np.ndarray]], heights: np.ndarray,
               unit: float, to_character: np.ndarray | None = None) -> list[str]:
    """Names that follow a part's own place on the figure, so a rebuild that adds or loses another
    part keeps them (and the colours drawn from them): its mean height in twentieths of `unit`
    (view 0's image height in world units, fixed for a project), then its side (the character
    faces the front view, so its left is +x) and front (-y) or back, each when off the axis by
    more than 2.5 % of `unit`: "part_h07_left_front". Parts that would share a name are told
    apart by _2, _3 in the order they start. `to_character` (2, 2) takes the slices' xy to the
    character's (left, back) axes when they are not the world's.
    """
    names, seen = [], {}
    for track in tracks:
        xy = np.concatenate([slices[s][k] for s, k in track.members]).mean(axis=0)
        if to_character is not None:
            xy = to_character @ xy
        zmid = np.mean([heights[s] for s, _ in track.members])
        name = f"part_h{int(round(20 * zmid / unit)):02d}"
        for value, low, high in ((xy[0], "right", "left"), (xy[1], "front", "back")):
            if abs(value) > 0.025 * unit:
                name += f"_{high if value > 0 else low}"
        seen[name] = seen.get(name, 0) + 1
        names.append(name if seen[name] == 1 else f"{name}_{seen[name]}")
    return names


def abrupt_steps(steps: np.ndarray, jump: float) -> np.ndarray:
    """Which steps between sections (K - 1,) are steps of the hull, not of its slope: over `jump`,
    and over ABRUPT times the larger of the steps on either side or ABRUPT times `jump`. A level
    surface (the top of a back) steps a few pixels a slice, smoothly, and interpolates as well as
    a steep one; a merge or a split steps tens of pixels at once, and an interpolant rings past
    it, as it does past a run of such steps (an arm joining a torso's shelf)."""
    beside = np.maximum(np.r_[0.0, steps[:-1]], np.r_[steps[1:], 0.0])
    return (steps > jump) & ((steps > ABRUPT * beside) | (steps > ABRUPT * jump))


def shape_steps(rings: np.ndarray, jump: float, window: int = SLIDE_WINDOW) -> np.ndarray:
    """How far each section moves to the next (K - 1,), as a shape, for `abrupt_steps`: the
    largest distance from a control point of one ring to the other's closed control polygon (its
    segments within `window` places of the point's own), both ways. rings (K, n, 2).

    Not how far like control points move: along a long flat side a section's samples slide with
    the rest of its loop (a rounder corner elsewhere changes the arc length), by 50 px between rows
    that hardly differ, and a loft broken there leaves a crease all round the part. A shape moves
    no farther than its control points, so only steps whose points move over `jump`, and their
    neighbours (abrupt_steps compares with those), are measured; the others keep the points' move."""
    K, n, _ = rings.shape
    steps = np.abs(np.diff(rings, axis=0)).max(axis=(1, 2))
    over = steps > jump
    todo = np.flatnonzero(over | np.r_[over[1:], False] | np.r_[False, over[:-1]])
    if todo.size == 0:
        return steps
    near = (np.arange(n)[:, None] + np.arange(-window, window + 1)) % n                  # (n, w)
    x, y = rings[..., 0], rings[..., 1]
    dx, dy = np.roll(x, -1, axis=1) - x, np.roll(y, -1, axis=1) - y                       # segments
    dd = np.maximum(dx * dx + dy * dy, 1e-300)

    def one_way(a, b):            # from rings b's points to rings a's polygons, (len(a),)
        px, py, gx, gy, g2 = (v[a][:, near] for v in (x, y, dx, dy, dd))                  # (k, n, w)
        X, Y = x[b][:, :, None] - px, y[b][:, :, None] - py
        t = np.clip((X * gx + Y * gy) / g2, 0.0, 1.0)
        X -= t * gx
        Y -= t * gy
        return np.sqrt((X * X + Y * Y).min(-1).max(-1))
    steps[todo] = np.maximum(one_way(todo, todo + 1), one_way(todo + 1, todo))
    return steps


def capped_loft(rings: np.ndarray, zs: np.ndarray, cap: float, knots_u: np.ndarray, rows_per_ring: float,
                jump: float) -> NurbsSurface:
    """A part's surface: its sections lofted (NURBS Book §10.3) and closed by pole caps `cap`
    beyond the end sections.

    rings: (K, n, 2) aligned section control points at heights zs (K,), increasing. The surface
    is cubic in v and made of pieces joined C0 (triple knots): runs of at least 4 sections are
    interpolated (approximated with rows_per_ring control rows a section when that is below 1);
    where consecutive sections step abruptly (`abrupt_steps` of `shape_steps`: a section moves
    farther than `jump`, and thrice as far as in the steps beside or than `jump`), and within
    runs too short to interpolate, sections are joined by straight segments, since an
    interpolant through such a step rings past both sections. Each cap is a cubic Bezier segment
    with control rows [end section, end section, centroid, centroid]: it narrows to its pole
    without bulging past the end section (convex hull property), which an interpolated pole does
    by a tenth of the section's size. Every piece's z rows are evenly spaced in v, so v is
    proportional to z throughout and the slice at z is S(u, v(z)).
    """
    n = rings.shape[1]
    lo, hi = zs[0] - cap, zs[-1] + cap
    t = (zs - lo) / (hi - lo)
    pts = np.concatenate([rings, np.broadcast_to(zs[:, None, None], rings.shape[:2] + (1,))], 2)

    def straight(a, b, xy=None):
        """A cubic piece from rows a to b (n, 3), z even in v; xy: its 4 rows' xy if not a line."""
        rows = np.stack([a + f * (b - a) for f in np.linspace(0, 1, 4)])
        if xy is not None:
            rows[..., :2] = xy
        return rows, np.zeros(0), (b[0, 2] - lo) / (hi - lo)

    def pole(ring, z):
        return np.concatenate([np.broadcast_to(ring.mean(0), (n, 2)), np.full((n, 1), z)], 1)

    bottom, top = pole(rings[0], lo), pole(rings[-1], hi)
    pieces = [straight(bottom, pts[0], np.stack([bottom[:, :2]] * 2 + [rings[0]] * 2))]
    steps = shape_steps(rings, jump) if len(rings) > 1 else np.zeros(0)
    cuts = np.r_[0, np.flatnonzero(abrupt_steps(steps, jump)) + 1, len(rings)]
    for a, b in zip(cuts[:-1], cuts[1:]):
        if a:
            pieces.append(straight(pts[a - 1], pts[a]))
        if b - a >= 4:
            span = t[b - 1] - t[a]
            body = loft(pts[a:b], 3, knots_u, True, (t[a:b] - t[a]) / span, 3,
                        max(4, int(np.ceil((b - a) * rows_per_ring))))
            pieces.append((body.control_points.transpose(1, 0, 2), t[a] + span * np.asarray(body.knots_v)[4:-4],
                           t[b - 1]))
        else:
            pieces += [straight(pts[j], pts[j + 1]) for j in range(a, b - 1)]
    pieces.append(straight(pts[-1], top, np.stack([rings[-1]] * 2 + [top[:, :2]] * 2)))
    net = np.concatenate([pieces[0][0]] + [rows[1:] for rows, _, _ in pieces[1:]])
    knots_v = np.concatenate([np.zeros(4)] + [np.r_[inner, [end] * 3] for _, inner, end in pieces[:-1]]
                             + [np.ones(4)])
    return NurbsSurface(3, 3, knots_u, knots_v, net.transpose(1, 0, 2), periodic_u=True)
