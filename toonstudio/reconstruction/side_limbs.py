"""Limbs beside the body: arms that hang along the chest, an elbow at the waist.

Horizontal slices cut a hanging arm across, so below the armpit it is a slice component of its
own. Near the body three things go wrong, all from what silhouettes cannot tell:
- where the arm touches the body (the armpit, an elbow at the waist) the hull's slice is one
  convex component across arm and chest, lofted as a shelf as wide as both;
- the views that see the arm in front of the body (the profiles) do not bound its depth, so its
  own sections are slabs as deep as the chest;
- the views that see arm and chest overlap (the three-quarter views) push the chest's corners out
  to where the arm is, so the chest is a box.

A part much thinner than one it runs along or ends in beside it (`find_tubes`) is taken for a
limb. Its own sections are cut round where a bigger component bounds their depth (`rounded`);
across a run along the body, or between a piece that goes into the body and one that comes out
again, its sections are Minkowski combinations of those on either side (`_blend`); past an end
it goes on as its end section moved along its axis while that stays in the hull, beside the
body's outline (not across the chest, where no drawing shows it). The body is
then rebuilt from the drawings without what the limbs explain (`body_drawings`): a limb's
projection taken out where it is a row's outermost ink, the body's side where a limb hides it
drawn in between the rows that show it, or, over a long stretch, left to the silhouette and not
pinned by the sections (`unknown_sides`: the support function is interpolated across it).
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from toonstudio.core.frame import ViewFrame
from toonstudio.reconstruction.parts import PartTrack
from toonstudio.reconstruction.polyline import clip_convex, cut_convex, depth_inside, polygon_area

__all__ = ["Tube", "find_tubes", "body_drawings", "unknown_sides", "with_tubes"]

#: a limb is at most this share of the width of the part it meets
LIMB_WIDTH = 0.6
#: its own slices span at least this many of its widths
LIMB_LENGTH = 1.0
#: the part it ends in runs beside it and goes on past its end, each by at least this many of its widths
PAST = 1.0
#: past its end it goes on while its moved end section keeps this share of its area in the hull,
#: for at most REACH of its widths
KEEP, REACH = 0.5, 3.0
#: and while that section stays beside the body: within this share of its width of the outline
#: of the body's slice component. An arm hanging at the side goes on up into the shoulder (the
#: sample's reach the outline within 0.015 of their widths); one whose axis leads into the chest
#: (a hand held out from the waist) is not carried across it, where no drawing shows it
SIDE = 0.05
#: a section longer than this many times its width is cut round, when a bigger component of its
#: slice is at least about as long (DEPTH_SHARE of it) along that axis
FLAT, DEPTH_SHARE = 1.2, 0.7
#: two pieces of a limb, one going into the body and one coming out, are one limb across at most
#: this many of their widths
GAP = 4.0


@dataclass(frozen=True)
class Tube:
    """A limb's sections: consecutive slice indices (k,), increasing, and a convex CCW polygon
    (m_i, 2) at each."""

    slices: tuple[int, ...]
    polygons: tuple[np.ndarray, ...]


def _axes(poly: np.ndarray) -> tuple[np.ndarray, float, float]:
    """(long axis (2,), length along it, width across it) of a polygon (k, 2), the axis its
    second moments give."""
    m = cv2.moments(poly.astype(np.float32))
    theta = 0.5 * np.arctan2(2.0 * m["mu11"], m["mu20"] - m["mu02"])
    along = np.array([np.cos(theta), np.sin(theta)])
    return along, float(np.ptp(poly @ along)), float(np.ptp(poly @ np.array([-along[1], along[0]])))


def _width(poly: np.ndarray) -> float:
    """How wide a polygon (k, 2) is across its long axis."""
    return _axes(poly)[2]


def rounded(poly: np.ndarray) -> np.ndarray:
    """A convex CCW polygon (k, 2) cut across its long axis (its second moments') to a strip as
    wide as the polygon is across, when it is more than FLAT times longer than that."""
    along, length, width = _axes(poly)
    a = poly @ along
    if length <= FLAT * width:
        return poly
    middle = (a.min() + a.max()) / 2
    cut = cut_convex(poly, along, middle + width / 2)
    cut = None if cut is None else cut_convex(cut, -along, width / 2 - middle)
    return poly if cut is None else cut


def _round_unless_drawn(poly: np.ndarray, others: list[np.ndarray]) -> np.ndarray:
    """The polygon `rounded` when its length along its long axis is what a bigger component of its
    slice has too (both bounded by the same views: a profile that sees the limb in front of the
    body), else as it is (a flat ear that a view sees broad)."""
    along, length, _ = _axes(poly)
    if any(float(np.ptp(o @ along)) * DEPTH_SHARE <= length for o in others if polygon_area(o) > polygon_area(poly)):
        return rounded(poly)
    return poly


def _blend(a: np.ndarray, b: np.ndarray, f: float) -> np.ndarray:
    """The Minkowski combination (1 - f) a + f b (n + m, 2) of convex CCW polygons a (n, 2) and
    b (m, 2): from the sum of their lowest vertices, the edges of both in the order of their angles."""
    def from_lowest(p):
        return np.roll(p, -int(np.lexsort((p[:, 0], p[:, 1]))[0]), axis=0)
    a, b = from_lowest((1 - f) * a), from_lowest(f * b)
    edges = np.concatenate([np.roll(a, -1, axis=0) - a, np.roll(b, -1, axis=0) - b])
    angle = np.mod(np.arctan2(edges[:, 1], edges[:, 0]), 2 * np.pi)
    edges = edges[np.argsort(angle, kind="stable")]
    return a[0] + b[0] + np.concatenate([np.zeros((1, 2)), np.cumsum(edges[:-1], axis=0)])


def _blended(a: np.ndarray, b: np.ndarray, f: float, window: np.ndarray | None) -> np.ndarray:
    """`_blend` of a and b cut to the convex `window` (the hull's component there), or uncut where
    it misses it."""
    blend = _blend(a, b, f)
    inside = None if window is None else clip_convex(blend, window)
    return blend if inside is None else inside


def find_tubes(slices: list[list[np.ndarray]], tracks: list[PartTrack], dz: float) -> list[Tube]:
    """The limbs among the parts, as tubes.

    slices: each slice's components, convex CCW polygons (k, 2); tracks: the parts over them
    (members shared by two tracks are a short run along another part); dz: the slice spacing.
    A limb's two pieces on either side of a longer run along the body (an arm whose elbow
    touches the waist) are paired into one tube.
    """
    users: dict[tuple[int, int], set[int]] = {}
    for i, t in enumerate(tracks):
        for sk in t.members:
            users.setdefault(sk, set()).add(i)
    shared = {sk for sk, u in users.items() if len(u) > 1}
    own = [[sk for sk in t.members if sk not in shared] for t in tracks]
    widths = {(s, k): _width(slices[s][k]) for s, k in users}
    width = [float(np.median([widths[sk] for sk in o])) if o else 0.0 for o in own]
    at = [dict(t.members) for t in tracks]
    limbs, ends = [], {}
    for i, t in enumerate(tracks):
        if not own[i]:
            continue
        thin = {d for d in range(len(tracks)) if d != i and width[i] <= LIMB_WIDTH * width[d]}
        inner = t.members[t.members.index(own[i][0]):t.members.index(own[i][-1])]
        along = any(users[sk] - {i} & thin for sk in inner)      # a run along a part, own slices either side
        for (e, k), step, links in ((t.members[-1], 1, t.above), (t.members[0], -1, t.below)):
            for d in set(links) & thin:
                # only where the part is as wide as the limb: a hull's slivers between two legs
                # carry a torso's track down beside them, and no leg ends beside such a sliver
                reach = [(s - e) * step * dz for s, c in at[d].items() if widths[s, c] >= width[i]]
                if at[d].get(e, k) != k and reach and max(reach) >= PAST * width[i] and -min(reach) >= PAST * width[i]:
                    ends[i, step] = (e, d)        # beside it before its end, and it goes on past
                    break
        if len(own[i]) * dz >= LIMB_LENGTH * width[i] and (along or (i, 1) in ends or (i, -1) in ends):
            limbs.append(i)
    tubes, taken = [], set()
    for i in limbs:
        if i in taken:
            continue
        sections = _own_sections(slices, tracks[i], shared)
        _blend_runs(sections, tracks[i].members, slices)
        top = ends.get((i, 1))
        mate = _mate(i, top, ends, taken, sections, slices, tracks, width, dz) if top else None
        if mate is not None:
            taken.add(mate)
            more = _own_sections(slices, tracks[mate], shared)
            _blend_runs(more, tracks[mate].members, slices)
            e, d = top
            b = min(more)
            sections.update(more)
            for s in range(e + 1, b):                        # across the run along the body
                sections[s] = _blended(sections[e], sections[b], (s - e) / (b - e),
                                       slices[s][at[d][s]] if s in at[d] else None)
            ends.pop((mate, -1), None)
            ends.pop((i, 1), None)
        for step, who in ((1, mate if mate is not None else i), (-1, i)):
            if (who, step) in ends:
                e, d = ends[who, step]
                _extend(sections, e, step, at[d], slices, max(width[i], width[who]), dz)
        keys = sorted(sections)
        run = max(np.split(np.array(keys), np.flatnonzero(np.diff(keys) > 1) + 1), key=len)   # consecutive slices
        tubes.append(Tube(tuple(int(s) for s in run), tuple(sections[int(s)] for s in run)))
    return tubes


def _mate(i, top, ends, taken, sections, slices, tracks, width, dz):
    """The limb piece that comes out of the body where limb i went into it (`top`: its end slice
    and the body), about as wide and where i's axis leads, within GAP of their widths; or None."""
    e, d = top
    near = [o for o in sorted(sections) if e - o < 8]
    slope = _slope(sections, near)
    best = None
    for (j, step), (b, dj) in ends.items():
        if step != -1 or j == i or j in taken or dj != d:
            continue
        w = max(width[i], width[j])
        if not 0 < (b - e) * dz <= GAP * w or abs(width[i] - width[j]) > 0.5 * w:
            continue
        start = slices[b][dict(tracks[j].members)[b]].mean(axis=0)
        if np.linalg.norm(sections[e].mean(axis=0) + slope * (b - e) - start) <= w and (best is None or b < best[0]):
            best = (b, j)
    return None if best is None else best[1]


def _slope(sections: dict, near: list[int]) -> np.ndarray:
    """The centroids' drift per slice (2,) over the slices `near`, by least squares."""
    if len(near) < 2:
        return np.zeros(2)
    return np.polyfit(np.array(near, float), np.array([sections[o].mean(axis=0) for o in near]), 1)[0]


def _own_sections(slices, track: PartTrack, shared: set) -> dict[int, np.ndarray]:
    """{slice: section} of a limb's own (unshared) components, rounded unless drawn."""
    return {s: _round_unless_drawn(slices[s][k], [p for j, p in enumerate(slices[s]) if j != k])
            for s, k in track.members if (s, k) not in shared}


def _blend_runs(sections: dict, members, slices) -> None:
    """Sections for a limb's shared members between own ones: blended across, cut to the shared
    component (in place)."""
    own = sorted(sections)
    for s, k in members:
        if s in sections:
            continue
        below = max((o for o in own if o < s), default=None)
        above = min((o for o in own if o > s), default=None)
        if below is None or above is None:
            continue
        sections[s] = _blended(sections[below], sections[above], (s - below) / (above - below), slices[s][k])


def _extend(sections: dict, e: int, step: int, body: dict, slices, width: float, dz: float) -> None:
    """A limb carried on past its end slice e (direction step) into the body's components
    ({slice: component index}) as its end section moved along its axis, while that keeps KEEP of
    its area in the hull and comes within SIDE of its width of the component's outline, for at
    most REACH widths (in place)."""
    slope = _slope(sections, [o for o in sorted(sections) if abs(o - e) < 8])
    last, area = sections[e], polygon_area(sections[e])
    s = e + step
    while s in body and abs(s - e) * dz <= REACH * width:
        shifted, component = last + slope * (s - e), slices[s][body[s]]
        if depth_inside(shifted, component) > SIDE * width:
            break                                     # into the body, away from its side
        moved = clip_convex(shifted, component)
        if moved is None or polygon_area(moved) < KEEP * area:
            break
        sections[s] = moved
        s += step


def _tube_mask(tube: Tube, heights: np.ndarray, frame: ViewFrame, shape: tuple[int, int]) -> np.ndarray:
    """Where a tube projects in a view (H, W) bool: between consecutive sections, the quad from
    one's projected extent to the next's."""
    mask = np.zeros(shape, np.uint8)
    e = frame.direction
    rows = frame.baseline_y - frame.scale * heights[list(tube.slices)]
    spans = [(frame.axis_x + frame.scale * (p @ e).min(), frame.axis_x + frame.scale * (p @ e).max())
             for p in tube.polygons]
    for j in range(len(spans) - 1):
        (a0, a1), (b0, b1) = spans[j], spans[j + 1]
        quad = np.array([[a0, rows[j]], [a1, rows[j]], [b1, rows[j + 1]], [b0, rows[j + 1]]])
        cv2.fillConvexPoly(mask, np.round(quad * 16).astype(np.int32), 1, shift=4)
    return mask > 0


#: a limb hides the body's side over at most this share of the body's rows in a view, and the side
#: is drawn in between the rows that show it; over more, the drawing keeps the limb's pixels there
#: (an upper bound) and the sections do not pin that side (`unknown_sides`)
SHORT = 0.3


def _sides(body: np.ndarray, sil: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The body's drawing (H, W) bool with its sides where a limb hides them drawn in, and which
    rows' sides (H, 2) bool (right, left) it left hidden.

    On each side, a row whose outermost body pixel has the silhouette (a limb) beyond it hides the
    body's side. A run of such rows that is short (SHORT) and has rows that show the side above
    and below gets the side interpolated from them; a longer one gets the silhouette's extent,
    and is told apart as hidden."""
    out = body.copy()
    hidden = np.zeros((body.shape[0], 2), bool)
    rows = np.flatnonzero(body.any(axis=1))
    if rows.size < 2:
        return out, hidden
    width = body.shape[1]
    for side, flip in ((0, True), (1, False)):
        b, s = body[rows], sil[rows]
        if flip:
            b, s = b[:, ::-1], s[:, ::-1]
        edge = np.argmax(b, axis=1)                             # the first body pixel from this side
        outer = np.argmax(s, axis=1)                            # the silhouette's
        hide = (edge > 0) & s[np.arange(rows.size), np.maximum(edge - 1, 0)]
        target = edge.astype(float)
        if hide.any() and not hide.all():
            runs = np.split(np.flatnonzero(hide), np.flatnonzero(np.diff(np.flatnonzero(hide)) > 1) + 1)
            for run in runs:
                if run[0] > 0 and run[-1] < rows.size - 1 and len(run) <= SHORT * rows.size:
                    target[run] = np.interp(rows[run], rows[~hide], edge[~hide])
                else:
                    target[run] = outer[run]
                    hidden[rows[run], side] = True
        elif hide.all():
            target[:] = outer
            hidden[rows, side] = True
        for r, e, t in zip(rows, edge, np.ceil(target).astype(int)):
            if t < e:
                cols = np.arange(t, e)
                cols = width - 1 - cols if flip else cols
                out[r, cols] = sil[r, cols]
    return out, hidden


def _rows_kept(body: np.ndarray, sil: np.ndarray) -> np.ndarray:
    """The body's drawing (H, W) bool with the rows that the limbs took whole given back: between
    rows that show the body, a row with ink but none of the body's (a view that sees the limbs
    across the whole body there) gets the silhouette between the body's ends interpolated from
    the rows above and below, so the body has no hole at that height."""
    shown = np.flatnonzero(body.any(axis=1))
    if shown.size < 2:
        return body
    lost = np.flatnonzero(sil.any(axis=1) & ~body.any(axis=1))
    lost = lost[(lost > shown[0]) & (lost < shown[-1])]
    if lost.size == 0:
        return body
    out = body.copy()
    first = np.argmax(body[shown], axis=1)
    last = body.shape[1] - 1 - np.argmax(body[shown, ::-1], axis=1)
    lo = np.floor(np.interp(lost, shown, first)).astype(int)
    hi = np.ceil(np.interp(lost, shown, last)).astype(int)
    cols = np.arange(body.shape[1])
    out[lost] = sil[lost] & (cols[None, :] >= lo[:, None]) & (cols[None, :] <= hi[:, None])
    return out


def body_drawings(silhouettes: list[np.ndarray], frames: list[ViewFrame], heights: np.ndarray,
                  tubes) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """The silhouettes (H_i, W_i) bool without what the tubes explain, and per view the rows
    whose right and left sides (H_i, 2) bool a limb hides: the tubes' projections (grown by a
    pixel) taken out where they are the row's outermost ink (between the body's pixels they are
    a limb in front of the body), and the body's sides that a limb hides drawn in (`_sides`)."""
    drawings, hidden = [], []
    for sil, frame in zip(silhouettes, frames):
        limbs = np.zeros(sil.shape, bool)
        for tube in tubes:
            limbs |= _tube_mask(tube, heights, frame, sil.shape)
        limbs = (cv2.dilate(limbs.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0) & sil
        rest = sil & ~limbs
        # a limb's pixels between the body's in a row are the limb in front of the body: kept
        first = np.where(rest.any(axis=1), np.argmax(rest, axis=1), sil.shape[1])
        last = sil.shape[1] - 1 - np.argmax(rest[:, ::-1], axis=1)
        cols = np.arange(sil.shape[1])
        inside = (cols[None, :] >= first[:, None]) & (cols[None, :] <= last[:, None])
        drawing, h = _sides(_rows_kept(rest | (limbs & inside), sil), sil)
        drawings.append(drawing)
        hidden.append(h)
    return drawings, hidden


def unknown_sides(polygons: list[np.ndarray], slice_of: list[int], heights: np.ndarray, frames: list[ViewFrame],
                  hidden: list[np.ndarray], directions: np.ndarray, silhouettes: list[np.ndarray]) -> np.ndarray:
    """Which known normals (M,) of each section polygon (P, M) bool no drawing shows: the polygon
    reaches a view's outline on a side that a limb hides there (`body_drawings`' hidden rows)."""
    out = np.zeros((len(polygons), len(directions)), bool)
    for frame, h, sil in zip(frames, hidden, silhouettes):
        if not h.any():
            continue
        e = frame.direction
        t = np.radians(frame.angle_deg) % (2 * np.pi)
        right = int(np.argmin(np.abs(np.angle(np.exp(1j * (directions - t))))))
        left = int(np.argmin(np.abs(np.angle(np.exp(1j * (directions - t - np.pi))))))
        filled = sil.any(axis=1)
        first, last = np.argmax(sil, axis=1), sil.shape[1] - 1 - np.argmax(sil[:, ::-1], axis=1)
        for p, (poly, s) in enumerate(zip(polygons, slice_of)):
            r = frame.row_of_height(heights[s])
            if not 0 <= r < sil.shape[0] or not filled[r]:
                continue
            proj = frame.axis_x + frame.scale * (poly @ e)
            if h[r, 0] and proj.max() >= last[r] - 1.0:
                out[p, right] = True
            if h[r, 1] and proj.min() <= first[r] + 2.0:
                out[p, left] = True
    return out


def with_tubes(tracks: list[PartTrack], slices: list[list[np.ndarray]],
               tubes) -> tuple[list[PartTrack], list[list[np.ndarray]]]:
    """The tracks and slices with each tube added as a part of its own (touching none)."""
    slices = [list(comps) for comps in slices]
    tracks = list(tracks)
    for tube in tubes:
        members = []
        for s, poly in zip(tube.slices, tube.polygons):
            slices[s].append(poly)
            members.append((s, len(slices[s]) - 1))
        tracks.append(PartTrack(tuple(members), (), ()))
    return tracks, slices
