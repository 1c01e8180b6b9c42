"""Mirror symmetry as the app shows it: the plane in use, its line on the canvas, the strokes'
mirrored copies, and the words for the panel.

The plane is vertical, through the rotation axis, with normal e_A (A: the front angle of
settings.symmetry). Its points p = s w + z (w = (-sin A, cos A), the front view's line of sight)
land in a view at angle t on column axis_x + scale * s * sin(t - A) (core/frame.py): edge-on in
the front and back views (t = A, A + 180) it is the axis column, elsewhere it covers the image.
So the canvas draws what an artist draws as the centre line: where the plane cuts the model's
surface, on the side facing the viewer (s cos(t - A) < 0; both sides in the profile views, where
they are the profile's front and back outline). In the front and back views that is the axis
column over the parts the plane cuts; parts wholly on one side (legs, arms) have none.
"""
from __future__ import annotations

import math

import numpy as np

from toonstudio.core.mirror import mirrored_angle
from toonstudio.ui.strokes import drawings_of, map_points, same_angle

#: a stroke's mirror is shown in a view within this of its mirrored angle (degrees)
MIRROR_MATCH_DEG = 0.5
#: surface samples around (u) and along (v) each part for its centre line
CENTRE_SAMPLES = (256, 96)


def in_use(setting, report: dict | None) -> float | None:
    """The front angle (degrees) of the plane in use: the setting's, or for "auto" the one the
    rebuild found (None: off, not found yet, or the drawings are not symmetric)."""
    if setting is None or isinstance(setting, float):
        return setting
    found = (report or {}).get("symmetry") or {}
    return float(found["front_angle_deg"]) if found.get("source") == "auto" and found.get("used") else None


def facing_front(front_deg: float, front_view_deg: float) -> float:
    """The same plane (A and A + 180 are one plane) named by the angle nearer the front view's."""
    return (front_deg + 180.0 * round(((front_view_deg - front_deg + 180.0) % 360.0 - 180.0) / 180.0)) % 360.0


def describe(setting, report: dict | None, front_view_deg: float) -> str:
    """The panel's line on what the last rebuild used: the plane and, for auto, the misfit."""
    found = (report or {}).get("symmetry") or {}
    if setting is None:
        return "No mirror: both sides are free"
    if setting == "auto" and found.get("source") != "auto":
        return "Looking for the mirror plane…"
    if setting == "auto":
        plane = facing_front(float(found["front_angle_deg"]), front_view_deg)
        if not found.get("used"):
            return f"Not symmetric (best plane {plane:.1f}°, misfit {found['misfit']:.4f}): no mirror"
        return f"Mirror plane facing {plane:.1f}° (found, misfit {found['misfit']:.4f})"
    return f"Mirror plane facing {setting:g}°"


def centre_line(model, front_deg: float) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Where the plane cuts the model's surface, as world polylines (N, 3): the side toward -w
    (the front view's near side) and the side toward +w. At each surface row (a section) the
    crossings of the plane are found along u; the outermost on each side is kept."""
    a = math.radians(front_deg)
    normal, w = np.array([math.cos(a), math.sin(a), 0.0]), np.array([-math.sin(a), math.cos(a), 0.0])
    near, far = [], []
    for part in model.parts:
        s = part.surface
        (u0, u1), (v0, v1) = s.domain_u, s.domain_v
        nu, nv = CENTRE_SAMPLES
        grid = s.evaluate_grid(u0 + (u1 - u0) * np.arange(nu) / nu, np.linspace(v0, v1, nv))   # (nu, nv, 3)
        d = grid @ normal
        nxt = np.roll(grid, -1, axis=0)
        dn = np.roll(d, -1, axis=0)
        cross = (d > 0) != (dn > 0)                              # the plane between samples i and i + 1
        t = np.where(cross, d / np.where(cross, d - dn, 1.0), 0.0)[..., None]
        points = grid + t * (nxt - grid)
        depth = np.where(cross, points @ w, np.nan)               # (nu, nv)
        rows = np.flatnonzero(cross.any(axis=0))
        for out, pick in ((near, np.nanargmin), (far, np.nanargmax)):
            line = np.array([points[pick(depth[:, j]), j] for j in rows]).reshape(-1, 3)
            out += [piece for piece in np.split(line, np.flatnonzero(np.diff(rows) > 1) + 1) if len(piece) > 1]
    return near, far


def plane_lines(lines: tuple[list[np.ndarray], list[np.ndarray]], camera, front_deg: float) -> list[np.ndarray]:
    """The centre line's visible side in a view (`camera`, at camera.angle_deg), in its pixels."""
    c = math.cos(math.radians(camera.angle_deg - front_deg))
    near, far = lines
    shown = (near if c > -1e-6 else []) + (far if c < 1e-6 else [])
    return [camera.project(line) for line in shown]


def mirrored_drawings(stroke: dict, front_deg: float, frame: int, angle: float, views) -> list[list]:
    """The drawings of a stroke seen mirrored in the view at `angle` in view `frame`'s pixel frame
    (`views`: the project's): each drawing whose mirrored angle is `angle`, in this frame's pixels
    (a symmetric model seen there is that drawing's image). None for a stroke applied to one side
    only ("mirror": false), or for a drawing that is already at `angle` (the profile views)."""
    if stroke.get("mirror", True) is False:
        return []
    out = []
    for d in drawings_of(stroke):
        a = float(d["angle_deg"])
        if same_angle(mirrored_angle(a, front_deg), angle, MIRROR_MATCH_DEG) and not same_angle(a, angle):
            out.append(map_points(d["points"], views[d.get("frame_of_view", 0)], views[frame]))
    return out
