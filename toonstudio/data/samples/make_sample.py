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


def line_drawing(mask, angle_deg, axis_x, baseline_y, scale) -> np.ndarray:
    """Black 3 px outline centred on the silhouette's boundary, plus the face where it is visible."""
    img = np.full(mask.shape, 255, np.uint8)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    cv2.drawContours(img, contours, -1, 0, 3, lineType=cv2.LINE_8)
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
