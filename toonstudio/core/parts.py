"""Coarse segmentation into parts: slice components tracked from slice to slice (paper §2, Fig. 5).

A part is a run of components over consecutive slices. A component continues the part of the
component below it when they overlap only each other, or when each is the other's largest
overlapping neighbour, their areas are alike, and whatever else touches them is small: so a torso goes on past the small hull fragments that
appear beside it, but where it splits into two legs, or an arm joins it, new parts begin. The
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


def convex_overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether convex polygons a (n, 2) and b (m, 2), counter-clockwise, share interior points.

    Separating-axis test: they are disjoint iff some edge normal of either separates them.
    """
    axes = np.concatenate([np.roll(p, -1, axis=0) - p for p in (a, b)])
    axes = np.stack([axes[:, 1], -axes[:, 0]], axis=1)  # outward normals of CCW edges
    pa, pb = a @ axes.T, b @ axes.T
    gap = np.minimum(pb.max(0) - pa.min(0), pa.max(0) - pb.min(0))
    length = np.linalg.norm(axes, axis=1)
    return bool(np.all(gap > 1e-9 * np.maximum(length, 1e-300)))


def _overlaps(lower: list[np.ndarray], upper: list[np.ndarray]) -> np.ndarray:
    """(len(lower), len(upper)) bool: which components of two consecutive slices overlap."""
    out = np.zeros((len(lower), len(upper)), bool)
    if not lower or not upper:
        return out
    box_lo = np.array([[p.min(0), p.max(0)] for p in lower])
    box_up = np.array([[p.min(0), p.max(0)] for p in upper])
    for i, j in zip(*np.nonzero(
            np.all(box_lo[:, None, 0] <= box_up[None, :, 1], axis=2)
            & np.all(box_up[None, :, 0] <= box_lo[:, None, 1], axis=2))):
        out[i, j] = convex_overlap(lower[i], upper[j])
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
    for s, comps in enumerate(slices):
        overlap = _overlaps(slices[s - 1], comps) if s else np.zeros((0, len(comps)), bool)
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
