"""Silhouettes of turn-around drawings (paper §2: the silhouettes the visual hull is built from).

The rule (project format, normative):

* where the image has an alpha channel that is not fully opaque, the silhouette is alpha >= 128,
  unless those opaque pixels are line art: when what they enclose (by the ink rule below, with
  the opaque pixels as ink) is over twice their own area, that is the silhouette;
* otherwise dark pixels (gray < 128) are ink, and the silhouette is every pixel not reachable
  from the image border through non-ink pixels (a flood fill from the border). Filled figures
  and closed line art both work that way;
* for line art (an outline rather than a filled figure) the silhouette's boundary is the centre
  line of the outline stroke, so half the stroke width is peeled off.

Small gaps in an outline are closed before the flood fill (a morphological closing of the ink,
used only to block the fill), so a sketchy outline still gives a filled figure.
"""
from __future__ import annotations

import math

import cv2
import numpy as np

__all__ = ["SilhouetteError", "silhouette_mask", "ink_mask", "paper_outside", "disk", "gap_radius"]

INK_THRESHOLD = 128
ALPHA_THRESHOLD = 128
#: opaque pixels that enclose this many times their own area are line art on a transparent
#: ground (a drawing, not a mask): a filled figure encloses only itself and its small holes
LINE_ART_ON_ALPHA = 2.0


class SilhouetteError(ValueError):
    """No usable silhouette: empty, or touching all four image borders. The caller adds the view name."""


def disk(radius: float) -> np.ndarray:
    """A digital disk: the pixel offsets d with |d| <= radius, (2k+1, 2k+1) uint8, k = floor(radius)."""
    k = int(math.floor(radius))
    y, x = np.mgrid[-k:k + 1, -k:k + 1]
    return ((x * x + y * y) <= radius * radius + 1e-9).astype(np.uint8)


def gap_radius(gap_px: float) -> float:
    """The closing radius that bridges a gap of gap_px pixels in a stroke, 0 for no closing.

    The two stroke ends' pixel centres are gap_px + 1 apart across a straight gap and up to
    about gap_px + 1.5 across a diagonal one (a staircase line); a disk of radius
    (gap_px + 1.5) / 2 round each end makes them meet. gap_px = 2 gives the full 3x3 square.
    """
    return 0.0 if gap_px <= 0 else (gap_px + 1.5) / 2


def _gray(image: np.ndarray) -> np.ndarray:
    if image.ndim == 2:
        return image
    if image.shape[2] == 4:
        return cv2.cvtColor(image, cv2.COLOR_BGRA2GRAY)
    return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)


def _check_image(image) -> np.ndarray:
    if not isinstance(image, np.ndarray):
        raise TypeError(f"silhouette_mask expects a numpy array, got {type(image).__name__}")
    if image.ndim == 3 and image.shape[2] == 1:
        image = image[..., 0]
    if image.ndim not in (2, 3) or (image.ndim == 3 and image.shape[2] not in (3, 4)):
        raise ValueError(f"expected an (H, W), (H, W, 3) or (H, W, 4) image, got shape {image.shape}")
    if image.shape[0] == 0 or image.shape[1] == 0:
        raise SilhouetteError(f"the image is empty ({image.shape[1]}x{image.shape[0]} pixels)")
    if image.dtype != np.uint8 and image.dtype != np.bool_:
        raise ValueError(f"expected a uint8 image (use load_image), got dtype {image.dtype}")
    return np.ascontiguousarray(image)


def ink_mask(image: np.ndarray) -> np.ndarray:
    """Dark pixels of an opaque drawing: gray < 128. (H, W) bool."""
    return _gray(_check_image(image)) < INK_THRESHOLD


def _flood_border(free: np.ndarray) -> np.ndarray:
    """4-connected flood fill of `free` (uint8, the border rows/columns must be free) from (0, 0)."""
    work = free.copy()
    mask = np.zeros((work.shape[0] + 2, work.shape[1] + 2), np.uint8)
    cv2.floodFill(work, mask, (0, 0), 2, flags=4)  # 4-connected: a diagonal ink line blocks
    return work == 2


def _outside(ink: np.ndarray, gap_px: int) -> np.ndarray:
    """Pixels reachable from the border through non-ink pixels, with gaps up to gap_px blocked.

    The ink is closed with a disk of radius gap_radius(gap_px) (for a 2 px gap, straight or
    diagonal, the 3x3 square), and the closing only blocks the fill: we flood the free space eroded by
    that disk (the complement of the dilated ink) from the border, then dilate the flooded
    region back by the same disk. That is the part of the free space's opening (the complement
    of the ink's closing) connected to the border, so the figure's concave corners come back.
    Regions the closing sealed off that are thin everywhere (no pixel whose disk of radius
    + 1 is free of ink: a narrow channel or notch between two parts, not the inside of an
    outline) are given back to the outside too.
    """
    h, w = ink.shape
    rad = gap_radius(gap_px)
    pad = int(math.floor(rad)) + 1
    free = np.ones((h + 2 * pad, w + 2 * pad), np.uint8)  # paper around the image: the fill starts there
    free[pad:pad + h, pad:pad + w] = ~ink
    if rad == 0:
        return _flood_border(free)[pad:pad + h, pad:pad + w]
    k = disk(rad)
    seedable = cv2.erode(free, k, borderType=cv2.BORDER_CONSTANT, borderValue=1)
    out = cv2.dilate(_flood_border(seedable).astype(np.uint8), k,
                     borderType=cv2.BORDER_CONSTANT, borderValue=0) & free
    sealed = (_flood_border(free) & ~out.astype(bool)).astype(np.uint8)
    if sealed.any():
        n, lab = cv2.connectedComponents(sealed, connectivity=4)
        deep = cv2.erode(free, disk(rad + 1), borderType=cv2.BORDER_CONSTANT, borderValue=1)
        far = np.zeros(n, bool)
        far[lab[(deep > 0) & (sealed > 0)]] = True
        thin = ~far
        thin[0] = False
        out |= thin[lab].astype(np.uint8)
    return out[pad:pad + h, pad:pad + w].astype(bool)


def paper_outside(ink: np.ndarray, gap_px: float = 2) -> np.ndarray:
    """The paper around the figure, (H, W) bool: the pixels the silhouette rule's flood fill
    reaches from the image border through non-ink pixels of `ink` (H, W) bool, gaps up to
    gap_px blocked. Its complement is the figure with its outline stroke whole (unpeeled)."""
    return _outside(np.asarray(ink, bool), float(gap_px))


def _perimeter(mask: np.ndarray) -> float:
    cs, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    return float(sum(cv2.arcLength(c, True) for c in cs))


def _peel_outline(sil: np.ndarray, ink: np.ndarray, outside: np.ndarray) -> np.ndarray:
    """Line art: move the boundary from the stroke's outer edge to its centre line.

    The outline band is the ink connected to the outside (8-connected). The drawing is line art
    when the interior (silhouette minus band) is larger than the band. The stroke width is
    band area / centre-line length, the centre-line length being the mean of the band's outer
    and inner boundary lengths (this stays right when interior lines join the outline: each
    adds its area and, through the inner boundary, its length). Pixels whose exact Euclidean
    distance to the outside exceeds half the width are kept.
    """
    n, lab = cv2.connectedComponents(ink.astype(np.uint8), connectivity=8)
    near_out = cv2.dilate(outside.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    touching = np.unique(lab[near_out & ink])
    touching = touching[touching > 0]
    if touching.size == 0:
        return sil
    lut = np.zeros(n, bool)
    lut[touching] = True
    band = lut[lab] & sil
    band_area = int(band.sum())
    interior = sil & ~band
    if band_area == 0 or int(interior.sum()) <= band_area:  # a filled figure
        return sil
    outer = _perimeter(sil)
    inner = _perimeter(interior)
    length = 0.5 * (outer + inner) if inner > 0 else outer
    if length <= 0:
        return sil
    half = 0.5 * band_area / length
    dist = cv2.distanceTransform(sil.astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    return dist > half


def _ink_silhouette(ink: np.ndarray, gap_px: int) -> np.ndarray:
    """Flood fill + line-art peel, computed on the ink's bounding box (plus a free margin,
    which stands for the whole paper around it: the result is the same as on the full image)."""
    h, w = ink.shape
    rows = np.flatnonzero(ink.any(axis=1))
    if len(rows) == 0:
        return np.zeros((h, w), bool)
    cols = np.flatnonzero(ink.any(axis=0))
    m = int(math.floor(gap_radius(gap_px))) + 2
    r0, r1 = max(rows[0] - m, 0), min(rows[-1] + 1 + m, h)
    c0, c1 = max(cols[0] - m, 0), min(cols[-1] + 1 + m, w)
    sub = np.ascontiguousarray(ink[r0:r1, c0:c1])
    outside = _outside(sub, gap_px)
    sil = ~outside
    if sil.any():
        sil = _peel_outline(sil, sub, outside)
    full = np.zeros((h, w), bool)
    full[r0:r1, c0:c1] = sil
    return full


def silhouette_mask(image: np.ndarray, gap_px: int = 2) -> np.ndarray:
    """The silhouette of a drawing, (H, W) bool (paper §2).

    image: (H, W) gray, (H, W, 3) BGR or (H, W, 4) BGRA uint8, as from ``load_image``;
        a bool (H, W) array is taken as a ready-made silhouette (still checked).
    gap_px: gaps up to this many pixels in an outline do not let the background flood fill
        leak in (0 disables gap closing).

    Raises SilhouetteError when the silhouette is empty or touches all four image borders.
    """
    image = _check_image(image)
    gap_px = float(gap_px)
    if not gap_px >= 0:
        raise ValueError(f"gap_px must be >= 0, got {gap_px}")
    if image.dtype == np.bool_:
        if image.ndim != 2:
            raise ValueError(f"a bool silhouette must be (H, W), got shape {image.shape}")
        sil, how = image.copy(), "the given mask"
    elif image.ndim == 3 and image.shape[2] == 4 and int(image[..., 3].min()) < 255:
        sil = image[..., 3] >= ALPHA_THRESHOLD
        how = "alpha channel (no pixel has alpha >= 128)"
        enclosed = _ink_silhouette(sil, gap_px)
        if enclosed.sum() > LINE_ART_ON_ALPHA * sil.sum():   # opaque ink on a transparent ground
            sil = enclosed
    else:
        ink = _gray(image) < INK_THRESHOLD
        sil = _ink_silhouette(ink, gap_px)
        how = (f"dark ink (gray < 128): no ink encloses a region (is the outline open by more "
               f"than gap_px={gap_px:g} pixels?)" if ink.any()
               else "dark ink (gray < 128): the image has no dark pixels")
    if not sil.any():
        raise SilhouetteError(f"empty silhouette from {how}")
    if sil[0].any() and sil[-1].any() and sil[:, 0].any() and sil[:, -1].any():
        raise SilhouetteError(
            "the silhouette touches all four image borders: no background was found around the "
            "figure (dark or transparent paper, a cropped figure, or an outline open to the border?)")
    return sil
