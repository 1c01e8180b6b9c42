"""SVG output of line drawings: the visible apparent contours as vector paths.

Coordinates are the view's continuous pixel frame (column, row): the SVG's user unit is one
pixel, x to the right and y down, viewBox "0 0 width height", so the file lies exactly over the
PNG of the same render (and over the drawing whose frame it uses) in Inkscape, Krita or
Illustrator. One group per part (named after it) holds that part's strokes, as polylines or,
with `bezier=True`, as cubic Béziers through the same points (Catmull-Rom tangents). The part
boundaries that the PNG draws (where two parts meet at about the same depth) follow in a group
of their own, id="part-boundaries", as polylines through the PNG's boundary dots.
"""
from __future__ import annotations

from xml.sax.saxutils import escape, quoteattr

import cv2
import numpy as np

from toonstudio.core.atomic import write_text_atomic


def simplify(xy: np.ndarray, tol: float = 0.05) -> np.ndarray:
    """Ramer-Douglas-Peucker (OpenCV's approxPolyDP): points (m, 2) -> a subset of them that
    keeps the polyline within tol pixels; the end points are kept. (Computed in float32 relative
    to the first point: within 1e-4 px for drawings up to thousands of pixels.)"""
    xy = np.asarray(xy, float)
    if len(xy) <= 2 or tol <= 0:
        return xy
    origin = xy[0]
    rel = np.ascontiguousarray(xy - origin, dtype=np.float32).reshape(-1, 1, 2)
    kept = cv2.approxPolyDP(rel, float(tol), False).reshape(-1, 2).astype(np.float64) + origin
    kept[0], kept[-1] = xy[0], xy[-1]
    return kept


def _num(x: float) -> str:
    s = f"{x:.2f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def path_data(xy: np.ndarray, bezier: bool = False) -> str:
    """SVG path data for a polyline (m, 2): 'M x,y L ...', or cubic Béziers ('C') through it."""
    pts = [f"{_num(x)},{_num(y)}" for x, y in xy]
    if not bezier or len(xy) < 3:
        return f"M{pts[0]} L" + " ".join(pts[1:])
    p = np.asarray(xy, float)
    ext = np.vstack([2 * p[0] - p[1], p, 2 * p[-1] - p[-2]])
    tangent = (ext[2:] - ext[:-2]) / 6.0                      # Catmull-Rom, as Bézier handles
    out = [f"M{pts[0]}"]
    for i in range(len(p) - 1):
        c1, c2 = p[i] + tangent[i], p[i + 1] - tangent[i + 1]
        out.append(f"C{_num(c1[0])},{_num(c1[1])} {_num(c2[0])},{_num(c2[1])} {pts[i + 1]}")
    return " ".join(out)


def lines_svg(strokes, width: int, height: int, line_width: float = 2.0, part_names=None,
              bezier: bool = False, tol: float = 0.05, title: str = "", boundaries=(),
              boundary_tol: float = 0.35) -> str:
    """An SVG document of `strokes` (objects with .part and .xy (m, 2) pixel coordinates).

    part_names: names for the part groups (default part_NN). tol: simplification tolerance, px.
    boundaries: part-boundary polylines [(m, 2)] (pixel coordinates), simplified within
    boundary_tol px (they are chained pixel cracks: this takes out the staircase).
    """
    by_part: dict[int, list[str]] = {}
    for s in strokes:
        xy = simplify(s.xy, tol) if tol > 0 else np.asarray(s.xy, float)
        if len(xy) >= 2:
            by_part.setdefault(int(s.part), []).append(path_data(xy, bezier))
    out = ['<?xml version="1.0" encoding="UTF-8"?>',
           f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
           f'viewBox="0 0 {width} {height}">']
    if title:
        out.append(f"  <title>{escape(title)}</title>")
    out.append(f'  <g fill="none" stroke="#000000" stroke-width="{_num(line_width)}" '
               'stroke-linecap="round" stroke-linejoin="round">')
    for part in sorted(by_part):
        name = part_names[part] if part_names is not None and part < len(part_names) else f"part_{part:02d}"
        out.append(f"    <g id={quoteattr(str(name))}>")
        out += [f'      <path d="{d}"/>' for d in by_part[part]]
        out.append("    </g>")
    paths = [path_data(xy) for xy in (simplify(b, boundary_tol) for b in boundaries) if len(xy) >= 2]
    if paths:
        out.append('    <g id="part-boundaries">')
        out += [f'      <path d="{d}"/>' for d in paths]
        out.append("    </g>")
    out += ["  </g>", "</svg>", ""]
    return "\n".join(out)


def write_svg(path, drawing, part_names=None, bezier: bool = False, title: str = "") -> None:
    """Write a `LineDrawing`'s visible contours and part boundaries as an SVG file (atomically)."""
    write_text_atomic(path, lines_svg(drawing.strokes, drawing.width, drawing.height, drawing.line_width,
                                      part_names, bezier, title=title, boundaries=drawing.boundaries))


def read_svg_paths(text: str) -> list[np.ndarray]:
    """The points of every path in an SVG written by `lines_svg` (for tests): [(m, 2)], including
    Bézier control points sampled at t = 0, 1/8, ..., 1."""
    import re

    out = []
    for d in re.findall(r'<path d="([^"]+)"', text):
        tokens = re.findall(r"[MLC]|-?\d+(?:\.\d+)?,-?\d+(?:\.\d+)?", d)
        pts, cmd, buf = [], None, []
        for t in tokens:
            if t in "MLC":
                cmd = t
                continue
            p = np.array([float(x) for x in t.split(",")])
            if cmd in "ML":
                pts.append(p)
            else:
                buf.append(p)
                if len(buf) == 3:
                    p0, (c1, c2, p3) = pts[-1], buf
                    for s in np.linspace(0, 1, 9)[1:]:
                        pts.append((1 - s) ** 3 * p0 + 3 * (1 - s) ** 2 * s * c1 + 3 * (1 - s) * s ** 2 * c2 + s ** 3 * p3)
                    buf = []
        out.append(np.array(pts))
    return out
