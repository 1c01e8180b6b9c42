"""Interior contours: the regions that ink closes inside a line-art silhouette, as part candidates.

The step after the paper's per-part drawings (its Fig. 7; issue 12.4): in line art the lines
inside the outline say where the parts are, an arm drawn across the body, the line between the
legs, the chin over the neck. The paper inside the filled outline falls into connected
components separated by those lines; each is a candidate part of the view, which the artist
assigns to a named part with one click (`part_drawing` makes the part's drawing from it)
instead of painting a layer.

Ornamental lines (eyes, buttons, a belly button) close regions too, so a region counts on its
own only when it meets the outline (`RegionKind.OUTLINE`: it runs along the silhouette's
boundary for at least a stroke's width) or separates the figure (`SEPARATES`: without it the
figure falls into two pieces of a part's size, SEPARATE_FRACTION of it: a ring round a disc).
A region that does neither (`ENCLOSED`) is an ornament, unless another view shows a counted
region over the same heights (`match_regions`): an arm seen against the body in profile is a closed curve like a button, but
the front view shows it meeting the outline at those heights.

Candidates are matched across views by height (a world point has the same z in every view) and
by the side of the axis where they lie, predicted from the views matched so far; a region whose
view already draws a part over it carries that part's name, and its match in other views is
offered that name.

Everything is numpy and OpenCV: no Qt, no files (io/region_parts.py writes the drawings).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Mapping, Sequence

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy import ndimage
from scipy.optimize import linear_sum_assignment

from toonstudio.core.frame import ViewFrame
from toonstudio.reconstruction.silhouette import (
    ALPHA_THRESHOLD, INK_THRESHOLD, _perimeter, disk, gap_radius, paper_outside)

__all__ = ["RegionKind", "Region", "ViewRegions", "Candidate", "RegionMatch", "find_regions",
           "match_regions", "track_members", "part_drawing", "MIN_AREA_FRACTION", "SEPARATE_FRACTION", "SUPPORT_IOU", "MATCH_MIN"]

#: regions smaller than this share of the figure's area are slivers (where a line meets the
#: outline at a shallow angle), not candidates
MIN_AREA_FRACTION = 0.002
#: an enclosed region separates the figure when the figure less it keeps two pieces of at
#: least this share of the figure's area each (a pupil inside an eye's white is smaller)
SEPARATE_FRACTION = 0.02
#: an enclosed region counts when a counted region of another view spans heights with at least
#: this intersection over union (an ornament's few rows match no part's)
SUPPORT_IOU = 0.6
#: a region joins a track of other views' regions when its score (height IoU less the lateral
#: miss) is at least this
MATCH_MIN = 0.3
#: the lateral miss is weighed by this over the figure's height
LATERAL_WEIGHT = 2.0
#: assigning a region across the views takes its track's members at least this share of the
#: largest one's area: a smaller one is the part partly hidden (the far arm behind the body),
#: and a part drawing of it would carve the part
TRACK_SHARE = 0.7
#: a track with no region of its own in a view shares the region another track took there when
#: it scores within this of that track
SHARE_TOLERANCE = 0.1
#: a region is a part's when at least this share of it lies in the part's drawing
ASSIGNED_SHARE = 0.5


class RegionKind(StrEnum):
    OUTLINE = "outline"        # it meets the figure's outline
    SEPARATES = "separates"    # the figure falls apart without it
    ENCLOSED = "enclosed"      # closed inside by ink alone: an ornament on its own


@dataclass(frozen=True)
class Region:
    """One region of a view. bbox: (col0, row0, col1, row1) px, the ends exclusive; centroid_px:
    (col, row) continuous; outline_px: its pixels along the outline (0 for an enclosed one)."""

    index: int
    kind: RegionKind
    area_px: int
    bbox: tuple[int, int, int, int]
    centroid_px: tuple[float, float]
    outline_px: int

    @property
    def counts(self) -> bool:
        """A part candidate on its own (meets the outline or separates the figure)."""
        return self.kind is not RegionKind.ENCLOSED


@dataclass(frozen=True)
class ViewRegions:
    """The regions of one drawing.

    labels: (H, W) int32, the region index at each pixel, -1 on ink, on the paper around the
        figure and on slivers. figure: (H, W) bool, the figure with its outline stroke whole.
    ink: (H, W) bool. outline_width_px: the outline stroke's mean width.
    """

    labels: NDArray[np.int32]
    regions: tuple[Region, ...]
    figure: NDArray[np.bool_]
    ink: NDArray[np.bool_]
    outline_width_px: float

    def mask(self, index: int) -> NDArray[np.bool_]:
        """Region `index`'s pixels, (H, W) bool."""
        return self.labels == index

    def at(self, col: int, row: int) -> int | None:
        """The region under pixel (col, row), or None (ink, outside, sliver or off the image)."""
        h, w = self.labels.shape
        if not (0 <= row < h and 0 <= col < w):
            return None
        k = int(self.labels[row, col])
        return None if k < 0 else k


def _ink(image: NDArray[np.uint8]) -> NDArray[np.bool_]:
    """The drawing's lines, (H, W) bool: dark pixels, or the opaque ones on a transparent ground."""
    if image.dtype == np.bool_:
        return image.copy()
    if image.ndim == 3 and image.shape[2] == 1:
        image = image[..., 0]
    if image.ndim == 3 and image.shape[2] == 4 and int(image[..., 3].min()) < 255:
        return image[..., 3] >= ALPHA_THRESHOLD
    gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    return gray < INK_THRESHOLD


def _outline_width(ink: NDArray[np.bool_], figure: NDArray[np.bool_]) -> float:
    """The outline stroke's mean width: the ink connected to the paper outside (8-connected), its
    area over its centre line's length (the mean of its outer and inner boundaries' lengths, which
    stays right where interior lines join it: each adds its area and twice its length inside)."""
    n, lab = cv2.connectedComponents(ink.astype(np.uint8), connectivity=8)
    near_out = cv2.dilate((~figure).astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    touching = np.unique(lab[near_out & ink])
    touching = touching[touching > 0]
    if touching.size == 0:
        return 1.0
    band = np.isin(lab, touching) & figure
    length = 0.5 * (_perimeter(figure) + _perimeter(figure & ~band))
    return float(band.sum()) / length if length > 0 else 1.0


def find_regions(image: NDArray, gap_px: float = 2, min_area_fraction: float = MIN_AREA_FRACTION) -> ViewRegions:
    """The regions ink closes inside a drawing's figure.

    image: (H, W) gray, (H, W, 3) BGR or (H, W, 4) BGRA uint8 (as from ``load_image``), or an
        (H, W) bool ink mask. gap_px: gaps up to this many pixels in a line close it, as for the
        silhouette (the figure is the silhouette rule's: what the border's flood fill misses).

    The paper inside the figure (figure less ink) is split at the ink closed by the gap disk,
    4-connected, and the pixels the closing took are given to the nearest region. A region meets
    the outline where its pixels lie within outline width + 1.5 px of the paper outside, over
    at least max(3, width) pixels; an enclosed one separates the figure when the figure less it
    (8-connected) keeps two pieces of at least SEPARATE_FRACTION of its area each.
    """
    ink = _ink(image)
    h, w = ink.shape
    figure = ~paper_outside(ink, gap_px)
    paper = figure & ~ink
    rad = gap_radius(gap_px)
    if rad > 0:
        closed = cv2.morphologyEx(ink.astype(np.uint8), cv2.MORPH_CLOSE, disk(rad)).astype(bool)
    else:
        closed = ink
    n, lab = cv2.connectedComponents((paper & ~closed).astype(np.uint8), connectivity=4)
    if n > 1 and (paper & (lab == 0)).any():        # what the closing took: the nearest region's
        _, (ri, ci) = ndimage.distance_transform_edt(lab == 0, return_indices=True)
        taken = paper & (lab == 0)
        lab[taken] = lab[ri[taken], ci[taken]]
    area = np.bincount(lab.ravel(), minlength=n)
    min_area = max(20, int(min_area_fraction * int(figure.sum())))
    width = _outline_width(ink, figure)
    dist = cv2.distanceTransform(np.pad(figure, 1).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)[1:-1, 1:-1]
    near = dist <= width + 1.5
    contact = np.bincount(lab[near & (lab > 0)], minlength=n)
    keep = [k for k in range(1, n) if area[k] >= min_area]
    centroids = {k: tuple(float(v) for v in np.argwhere(lab == k).mean(axis=0)[::-1] + 0.5) for k in keep}
    keep.sort(key=lambda k: (round(centroids[k][1]), centroids[k][0]))   # top to bottom, left to right
    labels = np.full((h, w), -1, np.int32)
    regions = []
    for index, k in enumerate(keep):
        pix = lab == k
        labels[pix] = index
        rows, cols = np.nonzero(pix)
        if contact[k] >= max(3, round(width)):
            kind = RegionKind.OUTLINE
        else:
            rest = (figure & ~pix).astype(np.uint8)
            m, _, stats, _ = cv2.connectedComponentsWithStats(rest, connectivity=8)
            piece = SEPARATE_FRACTION * int(figure.sum())
            big = int((stats[1:, cv2.CC_STAT_AREA] >= piece).sum()) if m > 1 else 0
            kind = RegionKind.SEPARATES if big >= 2 else RegionKind.ENCLOSED
        regions.append(Region(index, kind, int(area[k]),
                              (int(cols.min()), int(rows.min()), int(cols.max()) + 1, int(rows.max()) + 1),
                              centroids[k], int(contact[k]) if kind is RegionKind.OUTLINE else 0))
    for a in (labels, figure, ink):
        a.setflags(write=False)
    return ViewRegions(labels, tuple(regions), figure, ink, width)


def part_drawing(regions: ViewRegions, indices: Sequence[int],
                 add_to: NDArray[np.bool_] | None = None, complete: bool = True) -> NDArray[np.uint8]:
    """A part's drawing made of regions: (H, W) uint8, the part filled black on white, which the
    silhouette rule reads back as exactly that figure (a filled figure, its holes filled).

    Each ink pixel within an outline width of a region goes to the nearest region, so the part's
    boundary is the centre line of the lines that bound it, and two parts made of neighbouring
    regions meet on the line between them; along the outline it is then peeled to the outline's
    centre line as the silhouette rule peels it (distance to the paper outside over half the
    outline width). A part drawing is the part drawn whole, but a region is only what the view
    shows of it: where a part in front hides some of it (the body behind an arm), `complete`
    gives it the rest of each region's convex hull that lies inside the figure. Too much there
    costs little (the other views carve it away); a hole would carve the part in every view.
    add_to: (H, W) bool, the part's silhouette so far (its drawing in the view,
    to add the regions to), or None.
    """
    labels = regions.labels
    dist, (ri, ci) = ndimage.distance_transform_edt(labels < 0, return_indices=True)
    owner = labels[ri, ci]
    mine = np.isin(owner, np.asarray(list(indices), np.int32)) & (dist <= regions.outline_width_px)
    out_dist = cv2.distanceTransform(np.pad(regions.figure, 1).astype(np.uint8), cv2.DIST_L2,
                                     cv2.DIST_MASK_PRECISE)[1:-1, 1:-1]
    inside = out_dist > 0.5 * regions.outline_width_px
    grown = mine & inside
    if complete:
        hull = np.zeros(grown.shape, np.uint8)
        for k in indices:                       # each region's own hull: not across the gaps between them
            piece = (grown & (owner == k)).astype(np.uint8)
            if piece.any():
                cv2.fillConvexPoly(hull, cv2.convexHull(cv2.findNonZero(piece)), 1)
        grown |= (hull > 0) & inside
    if add_to is not None:
        grown |= add_to
    out = np.full(grown.shape, 255, np.uint8)
    out[grown] = 0
    return out


@dataclass(frozen=True)
class Candidate:
    """A region of one view as a part candidate. heights: (z_lo, z_hi) world units (z up);
    lateral: the centroid's signed distance from the view's axis, world units; counted: a part
    candidate (on its own, or an enclosed region that another view's counted region supports);
    assigned: the part the view's part drawings make it (None when none covers half of it);
    track: its match across views (an index into RegionMatch.tracks), None when not counted;
    name: the part offered for it (its own assigned name, else its track's)."""

    view: int
    region: int
    kind: RegionKind
    counted: bool
    heights: tuple[float, float]
    lateral: float
    area_px: int
    assigned: str | None = None
    track: int | None = None
    name: str | None = None


@dataclass(frozen=True)
class RegionMatch:
    """views: per view, its candidates in region order. tracks: per track, its (view, region)
    members (a region shared by two tracks in both); track_names: per track, the part its members are assigned to (the most frequent), or None."""

    views: tuple[tuple[Candidate, ...], ...]
    tracks: tuple[tuple[tuple[int, int], ...], ...]
    track_names: tuple[str | None, ...] = field(default=())

    def candidate(self, view: int, region: int) -> Candidate:
        return self.views[view][region]


def _height_iou(a: tuple[float, float], b: tuple[float, float]) -> float:
    inter = min(a[1], b[1]) - max(a[0], b[0])
    union = max(a[1], b[1]) - min(a[0], b[0])
    return max(inter, 0.0) / union if union > 0 else 0.0


def _predict_lateral(members: list[tuple[float, float]], angle_deg: float) -> float:
    """Where a track's centre falls across the view at angle_deg: the (x, y) whose projections
    u = x cos t + y sin t best fit its members' (angle_deg, lateral), by least squares (the
    least-norm one when the members' views are parallel or one: depth unknown, taken on the axis)."""
    a = np.array([[math.cos(math.radians(t)), math.sin(math.radians(t))] for t, _ in members])
    xy = np.linalg.lstsq(a, np.array([u for _, u in members]), rcond=None)[0]
    t = math.radians(angle_deg)
    return float(xy[0] * math.cos(t) + xy[1] * math.sin(t))


def _track_score(track: list[dict], c: dict, frames: Sequence[ViewFrame], view: int, fig_height: float) -> float:
    """How well region `c` of `view` continues `track`: the IoU of its heights with the track's
    mean heights, less LATERAL_WEIGHT times its miss of the track's predicted lateral place over
    the figure's height."""
    lo = float(np.mean([m["heights"][0] for m in track]))
    hi = float(np.mean([m["heights"][1] for m in track]))
    pred = _predict_lateral([(frames[m["view"]].angle_deg, m["lateral"]) for m in track], frames[view].angle_deg)
    return _height_iou(c["heights"], (lo, hi)) - LATERAL_WEIGHT * abs(c["lateral"] - pred) / fig_height


def match_regions(views: Sequence[ViewRegions], frames: Sequence[ViewFrame],
                  parts: Sequence[Mapping[str, NDArray[np.bool_]]] | None = None) -> RegionMatch:
    """Each view's candidates, matched across the views.

    views, frames: one per view. parts: per view, its part drawings' silhouettes (H, W) bool by
    name (None: none). A region is assigned to the part that covers at least ASSIGNED_SHARE of
    it. An enclosed region counts when assigned, or when a counted region of another view spans
    its heights (IoU >= SUPPORT_IOU). Counted regions assigned to a part join that part's track;
    the others are matched view by view to the tracks so far (Hungarian assignment, at most one
    region of a view a track) on score = height IoU - LATERAL_WEIGHT |lateral - predicted| /
    figure height, at least MATCH_MIN, or start a track. A track left without a region in a view
    shares the one its best score went to when it scores within SHARE_TOLERANCE of the track that
    took it (the near arm in profile stands for the far one it hides): tracks may then hold a
    region that is another track's (Candidate.track names the one it went to).
    """
    parts = list(parts) if parts is not None else [{} for _ in views]
    fig_height = max((float(np.ptp(np.nonzero(v.figure.any(axis=1))[0])) / f.scale
                      for v, f in zip(views, frames) if v.figure.any()), default=1.0) or 1.0
    raw: list[list[dict]] = []
    for vi, (vr, frame) in enumerate(zip(views, frames)):
        row = []
        for r in vr.regions:
            c0, r0, c1, r1 = r.bbox
            heights = ((frame.baseline_y - r1) / frame.scale, (frame.baseline_y - r0) / frame.scale)
            lateral = (r.centroid_px[0] - frame.axis_x) / frame.scale
            assigned = None
            if parts[vi]:
                pix = vr.labels == r.index
                share = {name: float((pix & m).sum()) / max(r.area_px, 1) for name, m in parts[vi].items()}
                best = max(share, key=share.get)
                assigned = best if share[best] >= ASSIGNED_SHARE else None
            row.append(dict(view=vi, region=r.index, kind=r.kind, heights=heights, lateral=lateral,
                            area_px=r.area_px, assigned=assigned, counted=r.counts or assigned is not None))
        raw.append(row)
    for vi, row in enumerate(raw):              # enclosed regions that other views support
        for c in row:
            if not c["counted"]:
                c["counted"] = any(o["kind"] is not RegionKind.ENCLOSED and _height_iou(c["heights"], o["heights"]) >= SUPPORT_IOU
                                   for vj, other in enumerate(raw) if vj != vi for o in other)
    tracks: list[list[dict]] = []
    by_name: dict[str, int] = {}
    for row in raw:
        for c in row:
            if c["counted"] and c["assigned"] is not None:
                if c["assigned"] not in by_name:
                    by_name[c["assigned"]] = len(tracks)
                    tracks.append([])
                tracks[by_name[c["assigned"]]].append(c)
    for vi, row in enumerate(raw):
        free = [c for c in row if c["counted"] and c["assigned"] is None]
        if not free:
            continue
        open_tracks = [k for k, t in enumerate(tracks) if all(m["view"] != vi for m in t)]
        score = np.full((len(free), len(open_tracks)), -np.inf)
        for i, c in enumerate(free):
            for j, k in enumerate(open_tracks):
                score[i, j] = _track_score(tracks[k], c, frames, vi, fig_height)
        taken = set()
        if score.size:
            rows, cols = linear_sum_assignment(-np.where(np.isfinite(score), score, -1e9))
            for i, j in zip(rows, cols):
                if score[i, j] >= MATCH_MIN:
                    tracks[open_tracks[j]].append(free[i])
                    taken.add(i)
        for i, c in enumerate(free):
            if i not in taken:
                tracks.append([c])
    # a track with no region in a view whose best one there went to a track it scores as well as:
    # one region stands for both (the near arm in profile hides the far one, which would be
    # drawn in the same place), so both tracks take it, shared
    owner = {(m["view"], m["region"]): k for k, t in enumerate(tracks) for m in t}
    shared = []
    for vi, row in enumerate(raw):
        for k, t in enumerate(tracks):
            if len(t) < 2 or any(m["view"] == vi for m in t):
                continue
            best = max(((_track_score(t, c, frames, vi, fig_height), c) for c in row
                        if (vi, c["region"]) in owner), key=lambda sc: sc[0], default=None)
            if best is None or best[0] < MATCH_MIN:
                continue
            other = tracks[owner[(vi, best[1]["region"])]]
            rest = [m for m in other if m is not best[1]]
            theirs = _track_score(rest, best[1], frames, vi, fig_height) if rest else best[0]
            if best[0] >= theirs - SHARE_TOLERANCE:
                shared.append((k, {**best[1], "shared": True}))
    for k, m in shared:
        tracks[k].append(m)
    names = []
    for k, t in enumerate(tracks):
        assigned = [m["assigned"] for m in t if m["assigned"] is not None and not m.get("shared")]
        names.append(max(set(assigned), key=assigned.count) if assigned else None)
        for m in t:
            if not m.get("shared"):
                m["track"] = k
    out = tuple(tuple(Candidate(**{**{f: v for f, v in c.items() if f != "shared"}, "track": c.get("track"),
                                   "name": c["assigned"] or (names[c["track"]] if c.get("track") is not None else None)})
                      for c in row) for row in raw)
    return RegionMatch(out, tuple(tuple((m["view"], m["region"]) for m in t) for t in tracks), tuple(names))


def track_members(match: RegionMatch, view: int, region: int, min_share: float = TRACK_SHARE) -> list[tuple[int, int]]:
    """What one click on region `region` of view `view` assigns when it goes to every view: the
    region, and the members of its track in the other views whose area is at least min_share of
    the largest member's (a smaller one shows the part partly hidden). (view, region) pairs,
    the clicked one first; just it when it is in no track."""
    track = match.candidate(view, region).track
    if track is None:
        return [(view, region)]
    members = match.tracks[track]
    largest = max(match.candidate(v, r).area_px for v, r in members)
    return [(view, region)] + [(v, r) for v, r in members if (v, r) != (view, region)
                               and v != view and match.candidate(v, r).area_px >= min_share * largest]
