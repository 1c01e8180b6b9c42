"""Make the bundled sample turn-around: "Bruno", a bear built from ellipsoids, drawn as line art.

Run `python toonstudio/data/samples/make_sample.py [OUT]` to rebuild `toonstudio/data/samples/bruno/` (or OUT)
pixel for pixel.
The character is procedural, so the drawings are free to redistribute (CC0), and its true
silhouette at any angle is known exactly: an ellipsoid's orthographic shadow is an ellipse.
Besides the drawings, the script writes the true silhouettes at held-out angles (`gt/`) and a
`case.json` in the accuracy benchmark's conventions, so the sample doubles as a test case.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import cv2
import numpy as np

OUT = Path(__file__).resolve().parent / "bruno"
SIZE = 512
SCALE = 200.0  # pixels per world unit in view 0
INPUT_ANGLES = [0.0, 45.0, 90.0, 135.0, 180.0, 270.0]
HELDOUT_ANGLES = [22.5, 67.5, 112.5, 157.5, 202.5, 247.5, 292.5, 337.5]
# Model-sheet placement of each view: (axis_x offset px, baseline_y offset px, scale factor).
PLACEMENT = [(0, 0, 1.0), (14, -6, 0.97), (-10, 4, 1.02), (8, -3, 0.95), (-6, 2, 1.0), (12, 5, 0.98)]


def rot_z(deg: float) -> np.ndarray:
    t = math.radians(deg)
    return np.array([[math.cos(t), -math.sin(t), 0], [math.sin(t), math.cos(t), 0], [0, 0, 1]])


def rot_y(deg: float) -> np.ndarray:
    t = math.radians(deg)
    return np.array([[math.cos(t), 0, math.sin(t)], [0, 1, 0], [-math.sin(t), 0, math.cos(t)]])


# (centre (x, y, z), semi-axes, rotation): world units, z up, the bear faces -y (towards view 0).
ELLIPSOIDS = [
    ((0.00, 0.00, 1.02), (0.36, 0.30, 0.42), np.eye(3)),              # body
    ((0.00, -0.02, 1.62), (0.27, 0.25, 0.25), np.eye(3)),             # head
    ((0.00, -0.24, 1.56), (0.10, 0.08, 0.07), np.eye(3)),             # muzzle
    ((-0.20, 0.00, 1.86), (0.08, 0.05, 0.08), np.eye(3)),             # left ear
    ((0.20, 0.00, 1.86), (0.08, 0.05, 0.08), np.eye(3)),              # right ear
    ((-0.45, 0.00, 1.02), (0.09, 0.09, 0.30), rot_y(22)),             # left arm
    ((0.45, 0.00, 1.02), (0.09, 0.09, 0.30), rot_y(-22)),             # right arm
    ((-0.17, 0.00, 0.34), (0.12, 0.13, 0.36), np.eye(3)),             # left leg
    ((0.17, 0.00, 0.34), (0.12, 0.13, 0.36), np.eye(3)),              # right leg
    ((-0.17, -0.06, 0.05), (0.12, 0.17, 0.06), np.eye(3)),            # left foot
    ((0.17, -0.06, 0.05), (0.12, 0.17, 0.06), np.eye(3)),             # right foot
]
# Interior marks drawn where they face the viewer: (3D point, outward normal, radius px).
FEATURES = [((-0.10, -0.23, 1.70), (-0.3, -1, 0.3), 7), ((0.10, -0.23, 1.70), (0.3, -1, 0.3), 7),
            ((0.00, -0.31, 1.58), (0, -1, 0), 5), ((0.0, -0.29, 1.05), (0, -1, 0), 18)]


def shadow_ellipse(centre, axes, rotation, angle_deg, axis_x, baseline_y, scale):
    """The view's image of an ellipsoid: centre (2,) px and covariance (2, 2) px^2 of the ellipse."""
    t = math.radians(angle_deg)
    proj = scale * np.array([[math.cos(t), math.sin(t), 0.0], [0.0, 0.0, -1.0]])
    shape = rotation @ np.diag(np.square(axes)) @ rotation.T  # the ellipsoid is x^T shape^-1 x <= 1
    c = proj @ np.asarray(centre) + np.array([axis_x, baseline_y])
    return c, proj @ shape @ proj.T


def silhouette(angle_deg, axis_x, baseline_y, scale, size=SIZE) -> np.ndarray:
    """Exact silhouette (size, size) uint8, 255 where a pixel centre lies inside the character."""
    cols, rows = np.meshgrid(np.arange(size) + 0.5, np.arange(size) + 0.5)
    inside = np.zeros((size, size), bool)
    for centre, axes, rotation in ELLIPSOIDS:
        c, cov = shadow_ellipse(centre, axes, rotation, angle_deg, axis_x, baseline_y, scale)
        inv = np.linalg.inv(cov)
        dx, dy = cols - c[0], rows - c[1]
        inside |= inv[0, 0] * dx * dx + 2 * inv[0, 1] * dx * dy + inv[1, 1] * dy * dy <= 1.0
    return inside.astype(np.uint8) * 255


def _pixel_rays(points, angle_deg, axis_x, baseline_y, scale):
    """Orthographic rays through image points (..., 2) px: their origins (..., 3) and direction d."""
    t = math.radians(angle_deg)
    u = (points[..., 0] - axis_x) / scale
    z = (baseline_y - points[..., 1]) / scale
    return np.stack([u * math.cos(t), u * math.sin(t), z], axis=-1), np.array([-math.sin(t), math.cos(t), 0.0])


def _fronts(origins, d):
    """Each ellipsoid's nearest hit along the rays: (len(ELLIPSOIDS), ...) ray parameter s, inf for a miss.

    The ray X(s) = o + s d (the viewer at s = -inf) meets (X - m)^T S^-1 (X - m) <= 1 where
    a s^2 + 2 b s + c <= 0; the front is the smaller root.
    """
    out = []
    for centre, axes, rotation in ELLIPSOIDS:
        inv = np.linalg.inv(rotation @ np.diag(np.square(axes)) @ rotation.T)
        p = origins - np.asarray(centre)
        a = d @ inv @ d
        b = p @ (inv @ d)
        c = np.einsum("...i,ij,...j->...", p, inv, p) - 1.0
        disc = b * b - a * c
        out.append(np.where(disc >= 0, (-b - np.sqrt(np.maximum(disc, 0.0))) / a, np.inf))
    return np.stack(out)


def front_parts(angle_deg, axis_x, baseline_y, scale, size=SIZE) -> np.ndarray:
    """The part nearest the viewer at each pixel centre: (size, size) int, an index into
    ELLIPSOIDS, -1 off the figure."""
    cols, rows = np.meshgrid(np.arange(size) + 0.5, np.arange(size) + 0.5)
    fronts = _fronts(*_pixel_rays(np.stack([cols, rows], -1), angle_deg, axis_x, baseline_y, scale))
    label = np.argmin(fronts, axis=0)
    label[~np.isfinite(fronts.min(axis=0))] = -1
    return label


#: visible pieces of a part smaller than this (pixels) get no line of their own (slivers at tangencies)
MIN_PIECE_PX = 40


def _holes(mask) -> np.ndarray:
    """Paper the figure closes in (the gap between two legs that touch below it), (H, W) bool:
    what the border's flood fill does not reach, less the figure. The silhouette rule counts
    it in the silhouette, so lines drawn there leave the silhouette as it is."""
    h, w = mask.shape
    free = np.pad((mask == 0).astype(np.uint8), 1, constant_values=1)
    cv2.floodFill(free, np.zeros((h + 4, w + 4), np.uint8), (0, 0), 2, flags=4)
    return free[1:-1, 1:-1] == 1


def _part_boundaries(mask, angle_deg, axis_x, baseline_y, scale) -> np.ndarray:
    """The boundaries of the front-most-part map inside the silhouette, (H, W) bool: where two
    parts' visible surfaces cross (the chin over the neck, the legs under the body) or one passes
    in front of the other. Visible pieces under MIN_PIECE_PX join the part around them."""
    label = front_parts(angle_deg, axis_x, baseline_y, scale, mask.shape[0])
    label[mask == 0] = -1
    holes = _holes(mask)
    if holes.any():                             # paper closed in goes to the nearest part
        from scipy import ndimage
        _, (ri, ci) = ndimage.distance_transform_edt(label < 0, return_indices=True)
        label[holes] = label[ri[holes], ci[holes]]
    for i in range(len(ELLIPSOIDS)):
        n, comp, stats, _ = cv2.connectedComponentsWithStats((label == i).astype(np.uint8), connectivity=4)
        for k in range(1, n):
            if stats[k, cv2.CC_STAT_AREA] < MIN_PIECE_PX:
                piece = comp == k
                ring = cv2.dilate(piece.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool) & ~piece
                around = label[ring & (label >= 0) & (label != i)]
                if around.size:
                    label[piece] = np.bincount(around).argmax()
    edge = np.zeros(mask.shape, bool)
    edge[:, 1:] |= (label[:, 1:] != label[:, :-1]) & (label[:, 1:] >= 0) & (label[:, :-1] >= 0)
    edge[1:, :] |= (label[1:, :] != label[:-1, :]) & (label[1:, :] >= 0) & (label[:-1, :] >= 0)
    return edge


#: how far beyond a part's outline (px) the figure is looked for: the outline is interior if it is there
PROBE_PX = (2.0, 3.0, 4.0, 5.0, 6.0)


def _occluding_rims(mask, angle_deg, axis_x, baseline_y, scale, samples=3000):
    """The parts' outlines where they pass in front of another part: a list of (n, 2) int32 polylines.

    Part i's outline is its shadow ellipse's boundary (shadow_ellipse), traced by the rim points
    where the view's rays graze the ellipsoid (s = -b / a). A rim point is drawn when no other
    part's front is nearer the viewer there (it is visible) and the figure goes on 2 to 6 px beyond
    it, farther from the viewer (something is behind it, so it is not the outer outline, which is drawn already; across a
    notch narrower than that, such as the thin gap between two legs that nearly touch, the line
    goes on, as an artist's would).
    """
    runs = []
    phi = np.linspace(0.0, 2 * math.pi, samples, endpoint=False)
    ring = np.stack([np.cos(phi), np.sin(phi)], -1)
    h, w = mask.shape
    cols, rows = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    depth = _fronts(*_pixel_rays(np.stack([cols, rows], -1), angle_deg, axis_x, baseline_y, scale)).min(axis=0)
    for i, (centre, axes, rotation) in enumerate(ELLIPSOIDS):
        c, cov = shadow_ellipse(centre, axes, rotation, angle_deg, axis_x, baseline_y, scale)
        chol = np.linalg.cholesky(cov)
        pts = c + ring @ chol.T                                  # (samples, 2) px
        normal = ring @ np.linalg.inv(chol)                      # outward normals of the ellipse
        normal /= np.linalg.norm(normal, axis=1, keepdims=True)
        origins, d = _pixel_rays(pts, angle_deg, axis_x, baseline_y, scale)
        fronts = _fronts(origins, d)
        inv = np.linalg.inv(rotation @ np.diag(np.square(axes)) @ rotation.T)
        rim = -((origins - np.asarray(centre)) @ (inv @ d)) / (d @ inv @ d)
        others = np.delete(fronts, i, axis=0)
        visible = ~(others < rim - 1e-4).any(axis=0)
        behind = np.zeros(samples, bool)
        for step_px in PROBE_PX:
            probe = np.round(pts + step_px * normal - 0.5).astype(int)
            ok = (probe[:, 0] >= 0) & (probe[:, 0] < w) & (probe[:, 1] >= 0) & (probe[:, 1] < h)
            behind[ok] |= (mask[probe[ok, 1], probe[ok, 0]] > 0) & (depth[probe[ok, 1], probe[ok, 0]] > rim[ok])
        keep = visible & behind
        if keep.all():
            runs.append(np.round(pts - 0.5).astype(np.int32))
            continue
        start = int(np.flatnonzero(~keep)[0])                   # walk the ring from a gap
        order = np.roll(np.arange(samples), -start)
        run = []
        for k in order:
            if keep[k]:
                run.append(pts[k])
            elif run:
                runs.append(np.round(np.asarray(run) - 0.5).astype(np.int32))
                run = []
        if run:
            runs.append(np.round(np.asarray(run) - 0.5).astype(np.int32))
    return runs


def interior_lines(mask, angle_deg, axis_x, baseline_y, scale) -> np.ndarray:
    """The lines an artist draws inside the outline, (H, W) bool, 3 px wide: the part boundaries
    (_part_boundaries: the chin over the neck, the legs under the body) and, traced exactly so
    that slivers leave no gap, a part's outline where it passes in front of another (an arm
    across the body, the near leg over the far one: _occluding_rims). Only
    pixels inside the silhouette are inked, so the outer outline, and the silhouette, stay as
    they were.
    """
    img = np.zeros(mask.shape, np.uint8)
    runs = [r for r in _occluding_rims(mask, angle_deg, axis_x, baseline_y, scale) if len(r) > 1]
    cv2.polylines(img, runs, False, 1, 3, lineType=cv2.LINE_8)
    seams = cv2.dilate(_part_boundaries(mask, angle_deg, axis_x, baseline_y, scale).astype(np.uint8),
                       np.ones((3, 3), np.uint8))
    return ((img > 0) | (seams > 0)) & ((mask > 0) | _holes(mask))


def line_drawing(mask, angle_deg, axis_x, baseline_y, scale) -> np.ndarray:
    """Black 3 px outline centred on the silhouette's boundary, the lines where parts meet inside
    it (interior_lines), and the face where it is visible."""
    img = np.full(mask.shape, 255, np.uint8)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    cv2.drawContours(img, contours, -1, 0, 3, lineType=cv2.LINE_8)
    img[interior_lines(mask, angle_deg, axis_x, baseline_y, scale)] = 0
    t = math.radians(angle_deg)
    view_dir = np.array([-math.sin(t), math.cos(t), 0.0])
    for point, normal, radius in FEATURES:
        n = np.asarray(normal, float) / np.linalg.norm(normal)
        if n @ view_dir < -0.6:  # faces the viewer well enough to be drawn
            p = np.asarray(point)
            c = (axis_x + scale * (p[0] * math.cos(t) + p[1] * math.sin(t)), baseline_y - scale * p[2])
            cv2.circle(img, (round(c[0]), round(c[1])), round(radius * scale / SCALE), 0, 2)
    return img


def main(out: Path = OUT) -> None:
    (out / "views").mkdir(parents=True, exist_ok=True)
    (out / "gt").mkdir(exist_ok=True)
    views = []
    for i, (angle, (dx, dy, ds)) in enumerate(zip(INPUT_ANGLES, PLACEMENT)):
        axis_x, baseline_y, scale = SIZE / 2 + dx, 0.93 * SIZE + dy, SCALE * ds
        drawing = line_drawing(silhouette(angle, axis_x, baseline_y, scale), angle, axis_x, baseline_y, scale)
        name = f"views/view_{i:02d}.png"
        cv2.imwrite(str(out / name), drawing)
        views.append({"image": name, "angle_deg": angle, "axis_x": axis_x,
                      "baseline_y": baseline_y, "scale": scale})
    frame0 = views[0]
    for angle in HELDOUT_ANGLES + INPUT_ANGLES:
        gt = silhouette(angle, frame0["axis_x"], frame0["baseline_y"], frame0["scale"])
        cv2.imwrite(str(out / "gt" / f"mask_{angle:.1f}.png"), gt)
    project = {"format": "toonstudio-project", "version": 1, "name": "Bruno", "views": views,
               "license": "CC0-1.0, made by toonstudio/data/samples/make_sample.py"}
    (out / "project.json").write_text(json.dumps(project, indent=2) + "\n")
    case = {"mesh": "procedural ellipsoids", "size": SIZE, "train": INPUT_ANGLES,
            "heldout": HELDOUT_ANGLES, "style": "lines", "jitter": True}
    (out / "case.json").write_text(json.dumps(case, indent=2) + "\n")
    print(out)


if __name__ == "__main__":
    import sys

    main(Path(sys.argv[1]) if len(sys.argv) > 1 else OUT)
