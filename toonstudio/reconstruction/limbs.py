"""Limbs found in the drawings, so that an arm held out sideways is reconstructed on its own.

Horizontal slices cut a horizontal limb along its length: the hull of the whole figure then fuses
it with the chest into a flat shelf. In a view that sees it clear of the body, though, a limb is
a thin piece of the silhouette: what a morphological opening with a disc a little wider than the
limb takes away. Such pieces that are long, lie within LIMB_TILT_DEG of the horizontal and touch
the rest are limb candidates. Candidates of different views are the same limb when the hull of
one (with the other views' whole silhouettes) projects onto the other. Each limb then gets its
own drawings (`build.build_drawn_parts`): its candidates, grown a little sideways into the body
so that limb and body overlap, or the whole silhouette in a view where it is not seen clear of the body;
the body gets the silhouettes without the limbs (paper Fig. 7, with the segmentation made here).
"""
from __future__ import annotations

import cv2
import numpy as np

from toonstudio.core.frame import ViewFrame
from toonstudio.reconstruction.hull import Hull, HullError, compute_hull, hull_mask, packed_hull
from toonstudio.reconstruction.polyline import cut_convex

__all__ = ["limb_drawings", "round_across", "LIMB_RADIUS"]

#: the opening's disc radius, a share of the figure's height: pieces thinner than twice this are limbs
LIMB_RADIUS = 0.05
#: a limb's length over its thickness, at least
LIMB_ELONGATION = 2.5
#: a limb lies within this of the horizontal (vertical limbs slice well as they are)
LIMB_TILT_DEG = 35.0
#: the sections' superellipse exponent: 2 is a circle, more is fuller, so that a limb's top and
#: bottom slices keep some width and the drawn outline its last pixels
ROUNDNESS = 4.0
#: a candidate of another view is the same limb when this share of it falls in the limb's projection
SAME_LIMB = 0.5


def _candidates(full: np.ndarray) -> list[np.ndarray]:
    """The limb pieces (H, W) bool of one silhouette: long, near horizontal, thin, attached."""
    rows, cols = np.flatnonzero(full.any(axis=1)), np.flatnonzero(full.any(axis=0))
    if not len(rows):
        return []
    radius = max(2, int(round(LIMB_RADIUS * (rows[-1] + 1 - rows[0]))))
    r0, c0 = max(rows[0] - 2, 0), max(cols[0] - 2, 0)            # the work on the figure's box
    sil = full[r0:rows[-1] + 3, c0:cols[-1] + 3]
    # the opening by a disc, by two distance transforms (a large disc's erosion and dilation are slow):
    # the centres where the disc fits, then all within its radius of them
    core = cv2.distanceTransform(sil.astype(np.uint8), cv2.DIST_L2, 5) > radius
    body = ((cv2.distanceTransform((~core).astype(np.uint8), cv2.DIST_L2, 5) <= radius) & sil).astype(np.uint8)
    thin = (sil & (body == 0)).astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(thin, connectivity=8)
    near_body = cv2.dilate(body, np.ones((3, 3), np.uint8)) > 0
    out = []
    for k in range(1, n):
        if stats[k, cv2.CC_STAT_AREA] < (2 * radius) ** 2:         # specks and slivers
            continue
        piece = labels == k
        ys, xs = np.nonzero(piece)
        (cx, cy), (w, h), angle = cv2.minAreaRect(np.stack([xs, ys], 1).astype(np.float32))
        length, thickness = max(w, h), max(min(w, h), 1.0)
        along = angle if w >= h else angle + 90.0                 # the long side's angle, degrees
        tilt = abs(((along + 90.0) % 180.0) - 90.0)
        if length >= LIMB_ELONGATION * thickness and tilt <= LIMB_TILT_DEG and (piece & near_body).any():
            placed = np.zeros_like(full)
            placed[r0:r0 + piece.shape[0], c0:c0 + piece.shape[1]] = piece
            out.append(placed)
    return out


def _shrunk(sil: np.ndarray, height: int = 192) -> np.ndarray:
    """The silhouette at about `height` rows (area-averaged), for a cheap first look."""
    f = min(1.0, height / sil.shape[0])
    return cv2.resize(sil.astype(np.float32), None, fx=f, fy=f, interpolation=cv2.INTER_AREA) >= 0.5


def limb_drawings(silhouettes: list[np.ndarray], frames: list[ViewFrame]) -> dict[str, list[np.ndarray]] | None:
    """Per-part drawings {name: [mask (H_i, W_i) bool per view]} with the limbs apart, "body"
    first; None when no view shows a limb. Limbs are named limb_1, limb_2... by size."""
    if not any(_candidates(_shrunk(s)) for s in silhouettes):      # a quick look first, at low resolution
        return None
    found = [(i, c) for i, s in enumerate(silhouettes) for c in _candidates(s)]
    if not found:
        return None
    found.sort(key=lambda ic: -int(ic[1].sum()))
    taken = [False] * len(found)
    limbs = []
    for a, (i, piece) in enumerate(found):
        if taken[a]:
            continue
        taken[a] = True
        members = {i: piece}
        try:
            hull = compute_hull([piece] + [s for j, s in enumerate(silhouettes) if j != i],
                                [frames[i]] + [f for j, f in enumerate(frames) if j != i])
        except HullError:
            continue
        for b, (j, other) in enumerate(found):
            if taken[b] or j in members:
                continue
            seen = hull_mask(hull, frames[j], frames[j].angle_deg, other.shape[1], other.shape[0]) > 0
            if (other & seen).sum() >= SAME_LIMB * other.sum():
                members[j], taken[b] = other, True
        limbs.append(members)
    drawings = {"body": [s & ~np.any([m[i] for m in limbs if i in m] or [np.zeros_like(s)], axis=0)
                         for i, s in enumerate(silhouettes)]}
    for n, members in enumerate(limbs):
        drawings[f"limb_{n + 1}"] = [_grown(members[i], s) if i in members else s for i, s in enumerate(silhouettes)]
    return drawings


def _grown(piece: np.ndarray, sil: np.ndarray) -> np.ndarray:
    """A limb's piece grown sideways into the silhouette by its thickness, so that the limb's
    surface reaches into the body's and no crack opens where they meet (sideways only: grown up
    or down it would take in a slab of the chest)."""
    rows = np.flatnonzero(piece.any(axis=1))
    reach = max(2, int(rows[-1] + 1 - rows[0]))
    return (cv2.dilate(piece.astype(np.uint8), np.ones((1, 2 * reach + 1), np.uint8)) > 0) & sil


def round_across(hull: Hull, min_half: float, bins: int = 64) -> Hull:
    """A limb's hull with round sections across its axis (the limbs' prior).

    A view that sees a horizontal limb clear of the body bounds its top and bottom; the views
    that see it in front of the body bound its depth only loosely, and its hull is a long diamond
    prism. A limb is about as deep as it is tall: each slice is cut to a strip along the axis (the
    slices' principal direction, through their middle) as wide as a round section (a
    superellipse, ROUNDNESS) of the limb's radius and middle height is at that slice's height,
    where the limb is thickest, and at least `min_half` each side of the axis (the top and
    bottom slices would otherwise go, and the drawn outline with them). Cut by straight lines,
    the slice keeps its drawn ends, and the hull only shrinks.
    """
    V = np.concatenate([p for polys in hull.slices for p in polys])
    centre = V.mean(axis=0)
    axis = np.linalg.svd(V - centre, full_matrices=False)[2][0]
    across = np.array([-axis[1], axis[0]])
    s_all = (V - centre) @ axis
    edges = np.linspace(s_all.min(), s_all.max(), bins + 1)
    mids = (edges[:-1] + edges[1:]) / 2
    low, high = np.full(bins, np.inf), np.full(bins, -np.inf)
    for z, polys in zip(hull.heights, hull.slices):
        for p in polys:
            s = (p - centre) @ axis
            covered = (mids >= s.min()) & (mids <= s.max())
            low[covered], high[covered] = np.minimum(low[covered], z), np.maximum(high[covered], z)
    seen = np.isfinite(low)
    radius, middle = (high[seen] - low[seen]) / 2, (high[seen] + low[seen]) / 2
    slices = []
    for z, polys in zip(hull.heights, hull.slices):
        d = np.minimum(np.abs(z - middle) / np.maximum(radius, 1e-12), 1.0)
        half = max(float((radius * (1.0 - d ** ROUNDNESS) ** (1.0 / ROUNDNESS)).max()) if len(radius) else 0.0,
                   min_half)
        offset = float(centre @ across)
        out = []
        for p in polys:
            for normal, bound in ((across, offset + half), (-across, half - offset)):
                p = cut_convex(p, normal, bound)
                if p is None:
                    break
            if p is not None:
                out.append(p)
        slices.append(out)
    return packed_hull(hull.heights, slices)

