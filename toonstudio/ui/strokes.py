"""The project's strokes as the GUI edits them: plain dicts in the project file's JSON form
(issue 5's format), read from and written to the project's top-level `strokes` list.

    {"id": "s1", "kind": "contour", "angle_deg": 22.5, "frame_of_view": 0, "points": [[x, y], ...], "enabled": true}
    {"id": "s2", "kind": "curve", "drawings": [{"angle_deg": 0, "frame_of_view": 0, "points": [...]}, ...], "enabled": true}
    {"id": "s3", "kind": "point", "angle_deg": 30, "frame_of_view": 0, "from": [x, y], "to": [x, y], "enabled": true}
"""
from __future__ import annotations

import copy
import math
from dataclasses import replace

from toonstudio.io.project import Project, View

KINDS = ("contour", "curve", "point", "point3d")


def get_strokes(project: Project | None) -> list[dict]:
    """A deep copy of the project's strokes (JSON form)."""
    if project is None:
        return []
    typed = getattr(project, "strokes", None)
    if typed is not None and not isinstance(typed, (list, tuple)):
        typed = None
    raw = typed if typed is not None else project.extra.get("strokes", [])
    out = []
    for s in raw or []:
        out.append(copy.deepcopy(s.to_dict() if hasattr(s, "to_dict") else dict(s)))
    return out


def with_strokes(project: Project, strokes: list[dict]) -> Project:
    """The project with its stroke list replaced (an empty list removes the field)."""
    extra = dict(project.extra)
    if strokes:
        extra["strokes"] = copy.deepcopy(list(strokes))
    else:
        extra.pop("strokes", None)
    return replace(project, extra=extra)


def next_id(strokes: list[dict]) -> str:
    n = 0
    for s in strokes:
        sid = str(s.get("id", ""))
        if sid.startswith("s") and sid[1:].isdigit():
            n = max(n, int(sid[1:]))
    return f"s{n + 1}"


def same_angle(a: float, b: float, tol: float = 1e-6) -> bool:
    return abs((a - b + 180.0) % 360.0 - 180.0) <= tol


def check(project: Project, strokes: list[dict]) -> None:
    """Raise StrokeError (naming the field) if the list would not load from the project file."""
    from toonstudio.refinement.strokes import parse_strokes
    parse_strokes(strokes, project.name or "project", len(project.views))


def _framed(stroke: dict) -> list[dict]:
    """The dicts of a stroke that carry a frame_of_view and an angle_deg: a curve's drawings, a
    contour or point stroke itself (a point3d stroke has none)."""
    kind = stroke.get("kind")
    return stroke.get("drawings", []) if kind == "curve" else [] if kind == "point3d" else [stroke]


def on_drawing(d: dict, index: int, view: View) -> bool:
    """Whether drawing `d` was drawn on input view `index` (`view`): in its frame at its angle."""
    return d.get("frame_of_view", 0) == index and same_angle(float(d["angle_deg"]), view.angle_deg)


def follow_angle(drawings: list[dict], index: int, view: View, angle: float) -> bool:
    """Give the drawings made on input view `index` (`view`, before its angle changes) the new
    `angle`, in place. Returns whether any moved."""
    moved = [d for d in drawings if on_drawing(d, index, view)]
    for d in moved:
        d["angle_deg"] = float(angle)
    return bool(moved)


def with_view(project: Project, index: int, **changes) -> Project:
    """project.with_view(index, **changes); when the angle changes, the strokes drawn on that
    view's drawing follow it (strokes drawn on the Model tab at other angles stay)."""
    after = project.with_view(index, **changes)
    if "angle_deg" not in changes:          # an axis drag's every move: no copy of the strokes
        return after
    strokes = get_strokes(project)
    moved = follow_angle([d for s in strokes for d in _framed(s)], index, project.views[index], changes["angle_deg"])
    return with_strokes(after, strokes) if moved else after


def map_points(points: list, a: View, b: View) -> list[list[float]]:
    """Pixel points [[x, y], ...] in view a's frame -> view b's frame, through the view plane's
    point ((x - a.axis_x) / a.scale, (a.baseline_y - y) / a.scale) (the View docstring's mapping)."""
    k = b.scale / a.scale
    return [[b.axis_x + k * (float(x) - a.axis_x), b.baseline_y - k * (a.baseline_y - float(y))]
            for x, y in points]


def without_view(strokes: list[dict], views, index: int) -> tuple[list[dict], int]:
    """The strokes once view `index` of `views` is removed, and how many were deleted: strokes drawn
    on its drawing go (a curve loses its drawing there, and goes only when fewer than 2 are left);
    the others in its frame (the Model tab's, drawn at other angles in view 1's frame) are
    re-expressed in the new first view's frame; later frames shift down by one."""
    new_first = views[1] if index == 0 else views[0]
    out = []
    for s in copy.deepcopy(strokes):
        if s.get("kind") == "curve":
            s["drawings"] = [d for d in s.get("drawings", []) if not on_drawing(d, index, views[index])]
            if len(s["drawings"]) < 2:
                continue
        parts = _framed(s)
        if any(on_drawing(d, index, views[index]) for d in parts):
            continue
        for d in parts:
            frame = d.get("frame_of_view", 0)
            if frame == index:
                if "points" in d:
                    d["points"] = map_points(d["points"], views[index], new_first)
                else:                                   # a point stroke
                    d["from"], d["to"] = map_points([d["from"], d["to"]], views[index], new_first)
                d["frame_of_view"] = 0
            elif frame > index:
                d["frame_of_view"] = frame - 1
        out.append(s)
    return out, len(strokes) - len(out)


def drawings_of(stroke: dict) -> list[dict]:
    """Every 2-D drawing of a stroke: [{'angle_deg', 'frame_of_view', 'points'}]. A point stroke's
    points are [from, to]; a point3d stroke has none."""
    kind = stroke.get("kind")
    if kind == "point3d":
        return []
    if kind == "curve":
        return [d for d in stroke.get("drawings", [])]
    if kind == "point":
        return [{"angle_deg": stroke["angle_deg"], "frame_of_view": stroke.get("frame_of_view", 0),
                 "points": [stroke["from"], stroke["to"]]}]
    return [{"angle_deg": stroke["angle_deg"], "frame_of_view": stroke.get("frame_of_view", 0),
             "points": stroke["points"]}]


def describe(stroke: dict) -> str:
    """Where a stroke was drawn, for the stroke list: '22.5°' (the model view, in view 1's frame),
    '90° · view 3' (drawn on input view 3) or '2 views'; ' · one side' when it is not mirrored."""
    one_side = " · one side" if stroke.get("mirror", True) is False else ""
    if stroke.get("kind") == "curve":
        return f"{len(stroke.get('drawings', []))} views{one_side}"
    if stroke.get("kind") == "point3d":
        return "3D" + one_side
    frame = stroke.get("frame_of_view", 0)
    return f"{float(stroke['angle_deg']):g}°" + (f" · view {frame + 1}" if frame else "") + one_side


def _entry(report: dict | None, stroke_id: str) -> dict | None:
    """A stroke's entry in the pipeline's report, if there is one."""
    entries = (report or {}).get("strokes")
    if isinstance(entries, dict):
        entries = [dict(v, id=k) for k, v in entries.items() if isinstance(v, dict)]
    return next((e for e in entries or [] if isinstance(e, dict) and str(e.get("id")) == stroke_id), None)


def warnings_of(report: dict | None, stroke_id: str) -> list[str]:
    """The pipeline's warnings about a stroke (skipped, undone by a later stroke...)."""
    e = _entry(report, stroke_id)
    return [str(w) for w in e.get("warnings") or []] if e else []


def skipped(report: dict | None, stroke_id: str) -> bool:
    """Whether the pipeline skipped the stroke (a twitch, a scribble, nothing to pull...)."""
    return (_entry(report, stroke_id) or {}).get("status") == "skipped"


def residual_of(report: dict | None, stroke_id: str) -> float | None:
    """The pipeline's residual for a stroke (pixels) if its report has one: on the final model when
    a later stroke undid it (final_residual_px), else right after it was applied."""
    e = _entry(report, stroke_id) or {}
    for key in ("final_residual_px", "residual_px", "residual", "rms_px", "error_px"):
        value = e.get(key)
        if isinstance(value, (int, float)) and math.isfinite(value):
            return float(value)
    return None
