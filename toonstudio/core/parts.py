"""Coarse segmentation into parts: slice components tracked from slice to slice (paper §2, Fig. 5).

A part is a run of components over consecutive slices. A component continues the part of the
component below it when they overlap only each other, or when each is the other's largest
overlapping neighbour, their areas are alike, and whatever else touches them is small: so a
torso goes on past the small hull fragments that appear beside it, but where it splits into two legs, or an arm joins it, new parts begin. The
parts that met there are recorded as neighbours.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from toonstudio.core.polyline import polygon_area


@dataclass(frozen=True)
class PartTrack:
    """One part: `members` lists (slice index, component index) from bottom to top.

    `below` and `above` hold the indices of the parts it touches at its lower and upper end
    (a part that goes on past a small one touching it lists nothing for it).
    """

    members: tuple[tuple[int, int], ...]
    below: tuple[int, ...]
    above: tuple[int, ...]


def _padded(polys: list[np.ndarray], k: int) -> np.ndarray:
    """Polygons as one (P, k, 2) array, each padded by repeating its first vertex."""
    out = np.empty((len(polys), k, 2))
    for i, p in enumerate(polys):
        out[i, :len(p)], out[i, len(p):] = p, p[0]
    return out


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
    return bool(_convex_overlaps(_padded([a], k), _padded([b], k))[0])


def _slice_overlaps(slices: list[list[np.ndarray]]) -> list[np.ndarray]:
    """For each slice s > 0, the (len(slices[s-1]), len(slices[s])) bool matrix of overlaps.

    Boxes pick the candidate pairs of every consecutive slice pair; one batched separating-axis
    test settles them all.
    """
    flat = [p for comps in slices for p in comps]
    first = np.cumsum([0] + [len(c) for c in slices])
    out = [np.zeros((len(slices[s - 1]), len(slices[s])), bool) for s in range(1, len(slices))]
    if not flat:
        return out
    lo = np.array([p.min(0) for p in flat])
    hi = np.array([p.max(0) for p in flat])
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
    padded = _padded(flat, max(len(p) for p in flat))
    hit = _convex_overlaps(padded[pairs[:, 1]], padded[pairs[:, 2]])
    for (s, i, j) in pairs[hit]:
        out[s - 1][i - first[s - 1], j - first[s]] = True
    return out


SIMILAR_AREA = 0.6   # a continuing component keeps at least this fraction of the area, either way
SMALL_AREA = 0.25    # other neighbours below this fraction of a component's area do not break it


def _continues(overlap: np.ndarray, area_lo: np.ndarray, area_up: np.ndarray, j: int, k: int) -> bool:
    """Whether component k of the upper slice continues component j of the lower one."""
    preds, succs = np.nonzero(overlap[:, k])[0], np.nonzero(overlap[j])[0]
    if len(preds) == 1 and len(succs) == 1:
        return True
    if area_lo[preds].argmax() != list(preds).index(j) or area_up[succs].argmax() != list(succs).index(k):
        return False
    if not SIMILAR_AREA <= area_up[k] / area_lo[j] <= 1 / SIMILAR_AREA:
        return False
    others = np.concatenate([area_lo[preds[preds != j]], area_up[succs[succs != k]]])
    return bool(np.all(others < SMALL_AREA * min(area_lo[j], area_up[k])))


def track_parts(slices: list[list[np.ndarray]]) -> list[PartTrack]:
    """Split slice components into parts.

    slices: for each slice, bottom to top, its components as convex CCW polygons (k, 2).
    Returns the parts ordered by where they start (lowest first).
    """
    members: list[list[tuple[int, int]]] = []
    below: list[set[int]] = []
    above: list[set[int]] = []
    part_of_prev: list[int] = []
    area_prev = np.zeros(0)
    overlaps = [np.zeros((0, len(slices[0])), bool)] + _slice_overlaps(slices) if slices else []
    for s, comps in enumerate(slices):
        overlap = overlaps[s]
        area = np.array([polygon_area(p) for p in comps])
        part_of_this = []
        for k in range(len(comps)):
            preds = np.nonzero(overlap[:, k])[0]
            j = next((j for j in preds if _continues(overlap, area_prev, area, j, k)), None)
            if j is not None:
                part = part_of_prev[j]
                members[part].append((s, k))
                for other in preds[preds != j]:  # small parts that end against this one
                    above[part_of_prev[other]].add(part)
            else:
                part = len(members)
                members.append([(s, k)])
                below.append(set())
                above.append(set())
                for j in preds:
                    below[part].add(part_of_prev[j])
                    above[part_of_prev[j]].add(part)
            part_of_this.append(part)
        part_of_prev, area_prev = part_of_this, area
    return [PartTrack(tuple(m), tuple(sorted(b)), tuple(sorted(a)))
            for m, b, a in zip(members, below, above)]
