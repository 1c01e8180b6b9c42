"""Coarse segmentation into parts: slice components tracked from slice to slice (paper §2, Fig. 5).

A part is a run of components over consecutive slices. The dominant component goes on through
merges and splits (a torso past the arms that join it, a head past its ears), comparable
branches that meet (legs into a torso) end and begin parts, and a part that merges into a
neighbour for a few slices goes on where it reappears (the exact hull of a drawing flickers
between "ears apart" and "ears merged"), so parts are body parts rather than slivers. The parts
that meet are recorded as neighbours.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from toonstudio.reconstruction.polyline import clip_convex, cut_convex, padded_polygons, polygon_area


@dataclass(frozen=True)
class PartTrack:
    """One part: `members` lists (slice index, component index) from bottom to top, one per
    slice (a part bridged across a merge shares the merged components with its neighbour).

    `below` and `above` hold the indices of the parts it touches at its lower and upper end
    (a part that goes on past a small one touching it lists nothing for it).
    """

    members: tuple[tuple[int, int], ...]
    below: tuple[int, ...]
    above: tuple[int, ...]


def _convex_overlaps(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """For pairs of padded convex CCW polygons a, b (m, k, 2): whether each pair shares interior.

    Separating-axis test: two convex polygons are disjoint iff some edge normal of either
    separates their projections. Padding adds zero-length edges, which separate nothing.
    """
    both = np.concatenate([a, b], axis=1)                                  # (m, 2k, 2)
    edges = np.concatenate([np.roll(a, -1, axis=1) - a, np.roll(b, -1, axis=1) - b], axis=1)
    normals = np.stack([edges[..., 1], -edges[..., 0]], axis=-1)           # outward for CCW edges
    proj = np.einsum("mvd,mad->mav", both, normals)                        # (m, axes, vertices)
    k = a.shape[1]
    pa, pb = proj[..., :k], proj[..., k:]
    gap = np.minimum(pb.max(-1) - pa.min(-1), pa.max(-1) - pb.min(-1))
    length = np.linalg.norm(normals, axis=-1)
    return np.all((gap > 1e-9 * length) | (length == 0), axis=1)


def convex_overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether convex polygons a (n, 2) and b (m, 2), counter-clockwise, share interior points."""
    k = max(len(a), len(b))
    return bool(_convex_overlaps(padded_polygons([a], k), padded_polygons([b], k))[0])


def slice_overlaps(slices: list[list[np.ndarray]]) -> list[np.ndarray]:
    """For each slice s > 0, the (len(slices[s-1]), len(slices[s])) bool matrix of overlaps.

    Boxes pick the candidate pairs of every consecutive slice pair; one batched separating-axis
    test settles them all.
    """
    flat = [p for comps in slices for p in comps]
    first = np.cumsum([0] + [len(c) for c in slices])
    out = [np.zeros((len(slices[s - 1]), len(slices[s])), bool) for s in range(1, len(slices))]
    if not flat:
        return out
    padded = padded_polygons(flat, max(len(p) for p in flat))       # the padding repeats a vertex:
    lo, hi = padded.min(axis=1), padded.max(axis=1)                     # the same boxes
    pairs = []
    for s in range(1, len(slices)):
        a, b = np.arange(first[s - 1], first[s]), np.arange(first[s], first[s + 1])
        if len(a) and len(b):
            box = np.all(lo[a][:, None] <= hi[b][None], axis=2) & np.all(lo[b][None] <= hi[a][:, None], axis=2)
            i, j = np.nonzero(box)
            pairs.append(np.stack([np.full(len(i), s), a[i], b[j]], axis=1))
    if not pairs:
        return out
    pairs = np.concatenate(pairs)
    hit = _convex_overlaps(padded[pairs[:, 1]], padded[pairs[:, 2]])
    for (s, i, j) in pairs[hit]:
        out[s - 1][i - first[s - 1], j - first[s]] = True
    return out


#: a piece that merges into a component and leaves it again (`split_bands`) holds at least this
#: share of the merged component's area, and is back within BAND_LENGTH times its size (the
#: square root of its area) as a piece of an area within a factor BAND_ALIKE of its own
BAND_SHARE, BAND_LENGTH, BAND_ALIKE = 0.1, 2.0, 2.0
#: the lines that separate it from the rest below and above the band turn by at most 10 degrees
BAND_TURN = math.cos(math.radians(10))


def _separating_line(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, float] | None:
    """(n (2,), c): a line n . x = c between disjoint convex CCW polygons a (k, 2) and b (m, 2),
    a on its n . x <= c side, halfway across the widest gap between them along an edge normal
    of either (there is one: separating axes); None when they overlap."""
    edges = np.concatenate([np.roll(a, -1, axis=0) - a, np.roll(b, -1, axis=0) - b])
    normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)
    length = np.linalg.norm(normals, axis=1)
    normals = normals[length > 0] / length[length > 0, None]
    pa, pb = a @ normals.T, b @ normals.T
    gap_ab, gap_ba = pb.min(0) - pa.max(0), pa.min(0) - pb.max(0)     # b beyond a along +n / -n
    gap = np.maximum(gap_ab, gap_ba)
    k = int(np.argmax(gap))
    if gap[k] <= 0:
        return None
    if gap_ab[k] >= gap_ba[k]:
        return normals[k], float(pa[:, k].max() + gap[k] / 2)
    return -normals[k], float(-pa[:, k].min() + gap[k] / 2)


def split_bands(slices: list[list[np.ndarray]], overlaps: list[np.ndarray], dz: float,
                overlap: float) -> tuple[list[list[np.ndarray]], list[np.ndarray]]:
    """The slices with every band cut apart: where a piece B (an ear) merges into a bigger
    component (the head's) and a piece like it leaves again a little higher up (BAND_SHARE,
    BAND_LENGTH, BAND_ALIKE), no view separated them in between, and the hull's one convex
    component there stands for both. It is cut into B's cell and the rest along the line that
    separates B from the rest below the band, turned and moved towards the line that separates
    them above it (BAND_TURN), each cell reaching `overlap` past it: the cells cover the
    component, so every drawing is drawn as before, and where their sections round off along the
    cut they still meet. The parts go on through the band: not a head that swallows an ear for a
    while, with a ledge where it does.

    slices: each slice's components, convex CCW polygons (k, 2), bottom to top; overlaps: theirs
    (`slice_overlaps`); dz: their spacing; overlap: world units. Returns new lists (the cells
    after each slice's other components) and their overlaps, in which the components on either
    side of a band's cut, which overlap along the moving line, do not go on into each other; or
    the inputs themselves when there is no band."""
    areas = [np.array([polygon_area(p) for p in comps]) for comps in slices]
    # each component's successors: how many, and the largest (-1: none)
    succs = [o.sum(axis=1).tolist() for o in overlaps]
    largest = [np.where(o.any(axis=1), np.argmax(np.where(o, a[None, :], -1.0), axis=1), -1).tolist()
               if o.size else [-1] * o.shape[0] for o, a in zip(overlaps, areas[1:])]
    bands = []
    for s in range(1, len(slices)):
        for c in np.flatnonzero(overlaps[s - 1].sum(axis=0) >= 2):
            preds = np.flatnonzero(overlaps[s - 1][:, c])
            big = preds[np.argmax(areas[s - 1][preds])]
            for b in preds[(preds != big) & (areas[s - 1][preds] >= BAND_SHARE * areas[s][c])]:
                band = _band(slices, overlaps, (areas, succs, largest), s, int(c), int(big), int(b), dz)
                if band is not None:
                    bands.append(band)
    if not bands:
        return slices, overlaps
    lines: dict[tuple[int, int], list[tuple[int, np.ndarray, float]]] = {}
    for i, band in enumerate(bands):
        for u, k, n, d in band["cuts"]:
            lines.setdefault((u, k), []).append((i, n, d))
    out = [list(comps) for comps in slices]
    side: list[dict[tuple[int, int], bool]] = [dict(band["ends"]) for band in bands]   # on B's side?
    for (s, c), found in lines.items():
        rest, cells = slices[s][c], []
        for i, n, d in found:                 # B's cell: n . x >= d - overlap, and on the rest's
            cell = cut_convex(slices[s][c], -n, overlap - d)          # side of the others' lines
            for j, m, e in found:
                cell = cell if j == i or cell is None else cut_convex(cell, m, e + overlap)
            if cell is not None and rest is not None:
                cells.append((i, cell))
                rest = cut_convex(rest, n, d + overlap)
        # crossing lines (two pieces' cells that would overlap) leave the component whole
        if rest is None or not cells or \
                polygon_area(rest) + sum(polygon_area(p) for _, p in cells) < (1 - 1e-6) * areas[s][c]:
            continue
        out[s][c] = rest
        for i, _, _ in found:
            side[i][s, c] = False
        for i, cell in cells:
            for j, _, _ in found:
                side[j][s, len(out[s])] = i == j
            out[s].append(cell)
    cut = slice_overlaps(out)
    for sides in side:
        by_slice: dict[int, list[tuple[int, bool]]] = {}
        for (u, k), on in sides.items():
            by_slice.setdefault(u, []).append((k, on))
        for u, here in by_slice.items():
            for k, on in here:
                for j, other in by_slice.get(u + 1, ()):
                    if on != other:
                        cut[u][k, j] = False
    return out, cut


def _band(slices, overlaps, counts, s, c, big, piece, dz) -> dict | None:
    """The band of the piece (index `piece` at slice s - 1) that merged into component c at
    slice s with the component `big`, followed up to where a piece like it leaves again
    (counts: the components' areas, how many successors each has and its largest one):
    {"cuts": [(slice, component, n, d)], the piece's cell on the n . x >= d side of each;
    "ends": {(slice, component): on the piece's side?} for the pieces below and above}, or None."""
    areas, succs, largest = counts
    below_piece = slices[s - 1][piece]
    start = _separating_line(slices[s - 1][big], below_piece)
    if start is None:
        return None
    area = areas[s - 1][piece]
    limit = BAND_LENGTH * np.sqrt(area) / dz                      # slices
    chain, t, k = [], s, c
    while True:
        chain.append((t, k))
        if t + 1 >= len(slices) or succs[t][k] == 0 or t - s > limit:
            return None
        top = largest[t][k]
        if succs[t][k] >= 2:
            back = [j for j in np.flatnonzero(overlaps[t][k]) if j != top and
                    convex_overlap(slices[t + 1][j], below_piece) and
                    1 / BAND_ALIKE <= areas[t + 1][j] / area <= BAND_ALIKE]
            if back:
                break
        k, t = top, t + 1
    end = _separating_line(slices[t + 1][top], slices[t + 1][back[0]])
    if end is None or start[0] @ end[0] < BAND_TURN:
        return None
    (n0, c0), (n1, c1) = start, end
    cuts = []
    for i, (u, k) in enumerate(chain):
        f = (i + 1) / (len(chain) + 1)
        n = (1 - f) * n0 + f * n1
        norm = float(np.linalg.norm(n))
        cuts.append((u, k, n / norm, ((1 - f) * c0 + f * c1) / norm))
    ends = {(s - 1, big): False, (s - 1, piece): True, (t + 1, int(top)): False, (t + 1, int(back[0])): True}
    return {"cuts": cuts, "ends": ends}


FORK_AREA = 0.6      # branches whose second largest has this fraction of the largest's area fork
BRIDGE_SLICES = 8    # a part merged into a neighbour for at most this many slices goes on after


def _forks(areas: np.ndarray) -> bool:
    """Whether the components with these areas (n,), meeting one component, are comparable
    branches (legs into a torso) rather than one dominant component and smaller ones."""
    return len(areas) > 1 and np.sort(areas)[-2] >= FORK_AREA * areas.max()


def _continues(overlap: np.ndarray, area_lo: np.ndarray, area_up: np.ndarray, j: int, k: int) -> bool:
    """Whether component k of the upper slice continues component j of the lower one: each is
    the other's largest overlapping neighbour, and neither side forks."""
    preds, succs = np.nonzero(overlap[:, k])[0], np.nonzero(overlap[j])[0]
    return (preds[area_lo[preds].argmax()] == j and succs[area_up[succs].argmax()] == k
            and not _forks(area_lo[preds]) and not _forks(area_up[succs]))


def track_parts(slices: list[list[np.ndarray]], overlaps: list[np.ndarray] | None = None) -> list[PartTrack]:
    """Split slice components into parts.

    slices: for each slice, bottom to top, its components as convex CCW polygons (k, 2);
    overlaps: `slice_overlaps(slices)`, or with the pairs that are not to go on into each other
    (the two sides of a band's cut, `split_bands`) False. Returns the parts ordered by where they
    start (lowest first).

    The dominant component goes on through merges and splits: the smaller component that joins
    it ends its part (its cap lies inside the dominant one), the one that leaves begins a part.
    Where comparable branches meet (`FORK_AREA`) all of them end and a new part begins. A
    component that would begin a part next to a neighbour that a part ended into at most
    `BRIDGE_SLICES` slices below, overlapping that part's last component, continues that part
    instead, across the gap: so the hull's flicker between "ears apart" and "ears merged" over a
    few slices, or legs that merge and part again, does not cut the figure into slivers.
    """
    members: list[list[tuple[int, int]]] = []
    below: list[set[int]] = []
    above: list[set[int]] = []
    part_of_prev: list[int] = []
    area_prev = np.zeros(0)
    if overlaps is None:
        overlaps = slice_overlaps(slices)
    overlaps = [np.zeros((0, len(slices[0])), bool)] + list(overlaps) if slices else []
    for s, comps in enumerate(slices):
        overlap = overlaps[s]
        area = np.array([polygon_area(p) for p in comps])
        part_of_this = [-1] * len(comps)
        for k in range(len(comps)):
            preds = np.nonzero(overlap[:, k])[0]
            j = next((j for j in preds if _continues(overlap, area_prev, area, j, k)), None)
            if j is not None:
                part = part_of_this[k] = part_of_prev[j]
                members[part].append((s, k))
                for other in preds[preds != j]:  # smaller parts that end inside this one
                    above[part_of_prev[other]].add(part)
        going = {p for p in part_of_this if p >= 0}
        for k in np.flatnonzero(np.array(part_of_this, int) == -1):
            near = {part_of_prev[j] for j in np.nonzero(overlap[:, k])[0]}
            part, gap = _bridged(members, above, going, near, slices, comps[k], area[k], s)
            if part is None:
                part = len(members)
                members.append([])
                below.append(set())
                above.append(set())
            members[part] += gap + [(s, int(k))]
            going.add(part)
            for other in near - {part}:
                below[part].add(other)
                above[other].add(part)
            part_of_this[k] = part
        part_of_prev, area_prev = part_of_this, area
    return [PartTrack(tuple(m), tuple(sorted(b)), tuple(sorted(a))) for m, b, a in zip(members, below, above)]


def _bridged(members, above, going, near, slices, poly, area, s):
    """(part, gap members): the ended part that a new component `poly` (area `area`) at slice s
    continues, and what it takes in the slices between, or (None, []).

    Candidates ended at most BRIDGE_SLICES slices below s into a part of `near` (those of the
    components below poly) that has a component in every slice between, and their last
    component overlaps poly; of those, the one whose last component's area is closest to
    poly's. Across the gap the part takes the components of the part it ran into (a merged
    slice belongs to both), so its surface stays inside the hull there.
    """
    best, best_ratio = (None, []), 0.0
    for part, m in enumerate(members):
        ls, lk = m[-1]
        if (s - ls - 1 > BRIDGE_SLICES or part in going or not above[part] & near
                or not convex_overlap(slices[ls][lk], poly)):
            continue
        fills = ([sk for sk in members[d] if ls < sk[0] < s] for d in sorted(above[part] & near))
        gap = next((f for f in fills if [sk[0] for sk in f] == list(range(ls + 1, s))), None)
        last = polygon_area(slices[ls][lk])
        ratio = min(last, area) / max(last, area)
        if gap is not None and ratio > best_ratio:
            best, best_ratio = (part, gap), ratio
    return best


SPECK = 6   # a sliver whose largest side is under this many min_sides may go (15 % of the height)


def absorb_slivers(tracks: list[PartTrack], slices: list[list[np.ndarray]], dz: float,
                   min_side: float) -> list[PartTrack]:
    """Parts without slivers: a part whose smallest bounding-box side is under `min_side` (world
    units; its height is its slice count times dz) joins a neighbour.

    The smallest sliver first: a neighbour that ends on the slice below it or begins on the
    slice above it (the bigger of them) gets its sections, so a merged pair of legs a few slices
    tall becomes the top of one leg or the torso's bottom. Else a speck (every side under
    SPECK * min_side: a component that flickers beside a torso for a few slices) goes, and its
    neighbours below and above touch each other; a wide flat slab stays: it holds the figure's
    volume over its slices. (A sliver beside a part of its slice cannot go into that part's
    sections: distinct components of a slice are apart in some view, and their convex hull would
    fill that gap.) Returns the parts ordered by where they start, `below` and `above` renumbered.
    """
    members = [list(t.members) for t in tracks]
    below = [set(t.below) for t in tracks]
    above = [set(t.above) for t in tracks]
    alive = set(range(len(tracks)))

    known: dict[int, tuple[float, float]] = {}          # sides of the parts, until their members change

    def sides(i: int) -> tuple[float, float]:
        """(smallest, largest) side of the part's bounding box."""
        if i not in known:
            points = np.concatenate([slices[s][k] for s, k in members[i]])
            box = (float(np.ptp(points[:, 0])), float(np.ptp(points[:, 1])),
                   (members[i][-1][0] - members[i][0][0] + 1) * dz)
            known[i] = min(box), max(box)
        return known[i]

    def replace(old: int, new: int | None) -> None:
        for links in below + above:
            if old in links:
                links.discard(old)
                if new is not None:
                    links.add(new)

    kept = set()     # slivers that no neighbour can take and that are no specks: slabs of the hull
    while True:
        slivers = sorted((sides(i)[0], i) for i in alive - kept if sides(i)[0] < min_side)
        if not slivers:
            break
        i = slivers[0][1]
        first, last = members[i][0][0], members[i][-1][0]
        near = sorted(((sides(j)[0], j) for j in (below[i] | above[i]) & alive - {i}), reverse=True)
        ends = [j for _, j in near if (j in below[i] and members[j][-1][0] == first - 1)
                or (j in above[i] and members[j][0][0] == last + 1)]
        if not ends and sides(i)[1] >= SPECK * min_side:
            kept.add(i)
            continue
        alive.discard(i)
        if ends:
            j = ends[0]
            members[j] = sorted(members[j] + members[i])
            known.pop(j, None)
            below[j], above[j] = below[j] | below[i], above[j] | above[i]
            replace(i, j)
            kept.discard(j)          # grown, it may be no sliver now, or joinable
        else:
            replace(i, None)
            for a in below[i] & alive:
                above[a] |= above[i] & alive
            for b in above[i] & alive:
                below[b] |= below[i] & alive
    order = sorted(alive, key=lambda i: (members[i][0], i))
    number = {old: new for new, old in enumerate(order)}
    return [PartTrack(tuple(members[i]), tuple(sorted(number[b] for b in below[i] - {i} if b in number)),
                      tuple(sorted(number[a] for a in above[i] - {i} if a in number))) for i in order]


def _covered(lo: float, hi: float, spans: list[tuple[float, float]], tol: float) -> bool:
    """Whether [lo, hi] lies in the union of the intervals `spans`, but for gaps up to tol."""
    reach = lo
    for a, b in sorted(spans):
        if a > reach + tol:
            break
        reach = max(reach, b)
    return reach >= hi - tol


def drop_ghosts(tracks: list[PartTrack], slices: list[list[np.ndarray]], view_dirs: np.ndarray,
                tol: float) -> list[PartTrack]:
    """The parts without those no drawing needs: a part whose section, at every one of its
    slices, every view (`view_dirs` (D, 2), their image rights) sees covered by the other parts'
    sections there (but for gaps up to `tol`, world units: a fraction of a pixel). Such a part is
    a ghost of the visual hull (the phantom between four legs), which the views' silhouettes
    allow but none shows; without it every drawing is drawn as before. The smallest go first, so
    that of two that cover each other one stays. Returns the parts in their order, `below` and
    `above` renumbered, the ghosts' neighbours linked.
    """
    users: dict[tuple[int, int], set[int]] = {}
    for i, t in enumerate(tracks):
        for sk in t.members:
            users.setdefault(sk, set()).add(i)
    by_slice: dict[int, set[tuple[int, int]]] = {}
    for sk in users:
        by_slice.setdefault(sk[0], set()).add(sk)
    extent = {}                                             # each section's (lo, hi) (D,) in every view
    for sk in users:
        proj = slices[sk[0]][sk[1]] @ view_dirs.T                                # (k, D)
        extent[sk] = (proj.min(axis=0).tolist(), proj.max(axis=0).tolist())

    def needed(i: int) -> bool:
        for s, k in tracks[i].members:
            if users[(s, k)] - {i}:
                continue                                   # shared with a part that stays
            others = [extent[o] for o in by_slice[s] if o != (s, k) and users[o]]
            lo, hi = extent[(s, k)]
            for d in range(len(view_dirs)):
                if not _covered(lo[d], hi[d], [(a[d], b[d]) for a, b in others], tol):
                    return True
        return False

    size = [sum(polygon_area(slices[s][k]) for s, k in t.members) for t in tracks]
    gone = set()
    for i in sorted(range(len(tracks)), key=lambda i: size[i]):
        if not needed(i):
            gone.add(i)
            for sk in tracks[i].members:
                users[sk].discard(i)
    keep = [i for i in range(len(tracks)) if i not in gone]
    number = {old: new for new, old in enumerate(keep)}

    def links(i: int, side: str) -> tuple[int, ...]:
        out, todo, seen = set(), list(getattr(tracks[i], side)), set()
        while todo:                                        # through ghosts to the parts beyond them
            j = todo.pop()
            if j in seen:
                continue
            seen.add(j)
            if j in number:
                out.add(number[j])
            else:
                todo += getattr(tracks[j], side)
        return tuple(sorted(out - {number[i]}))

    return [PartTrack(tracks[i].members, links(i, "below"), links(i, "above")) for i in keep]


#: parts go on this far (view 0 px) into the parts they meet at their ends (`overlapped`)
JOIN_PX = 6.0


def join_slices(step_px: float) -> int:
    """How many slices `step_px` apart a part goes on into the one it meets (JOIN_PX)."""
    return max(1, round(JOIN_PX / step_px))


def overlapped(tracks: list[PartTrack], slices: list[list[np.ndarray]],
               reach: int) -> tuple[list[PartTrack], list[list[np.ndarray]], dict]:
    """Parts that go on up to `reach` slices into the parts they touch at their ends: each end
    section carried on, cut to the neighbour's component there (while half of it is left), so
    that where a leg meets the hips their caps lie inside each other and no seam shows.

    Returns the tracks, the slices with the carried sections added as components, and which end
    section each was carried from ({(slice, component): (slice, component)})."""
    out = [list(comps) for comps in slices]
    at = [dict(t.members) for t in tracks]
    carried, sources = [], {}
    for t in tracks:
        members = list(t.members)
        for (end, k), step, links in ((t.members[-1], 1, t.above), (t.members[0], -1, t.below)):
            section = slices[end][k]
            for j in range(1, reach + 1):
                s = end + step * j
                window = next((slices[s][at[d][s]] for d in links if s in at[d]), None)
                cut = None if window is None else clip_convex(section, window)
                if cut is None or polygon_area(cut) < 0.5 * polygon_area(section):
                    break
                out[s].append(cut)
                members.append((s, len(out[s]) - 1))
                sources[members[-1]] = (end, k)
        carried.append(PartTrack(tuple(sorted(members)), t.below, t.above))
    return carried, out, sources
