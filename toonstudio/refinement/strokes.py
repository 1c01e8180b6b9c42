"""Refinement strokes as the project file holds them (paper §3): dataclasses, parsing, settings.

Four kinds, all drawn in 2D except the last (docs/project-format.md):

    {"id": "s1", "kind": "contour", "angle_deg": 22.5, "frame_of_view": 0, "points": [[x, y], ...]}
    {"id": "s2", "kind": "curve", "drawings": [{"angle_deg": 0, "frame_of_view": 0, "points": [...]}, ...]}
    {"id": "s3", "kind": "point", "angle_deg": 30, "frame_of_view": 0, "from": [x, y], "to": [x, y]}
    {"id": "s4", "kind": "point3d", "source": [x, y, z], "target": [x, y, z]}

Every stroke has "enabled" (default true) and may have "mirror" (default true; false: with
symmetry on, the stroke is applied to its own side only; kept in `extra`). Points are continuous
pixel coordinates in the frame (axis_x, baseline_y, scale) of view `frame_of_view`, seen at
`angle_deg`. Optional fields: a contour's "closed" (default: whether its ends meet),
"capture_px" and "pressure" (the pen's, 0 to 1 per point: a point drawn lightly pulls the model
less; kept in `extra`); a curve's "n_ctrl". Fields toonstudio does not know are kept in `extra` and
written back.

This module is light (numpy only): io/project.py and the pipeline import it at start-up. The
solvers that apply strokes to a model are in refinement/apply.py.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar, Mapping, Sequence

import numpy as np

from toonstudio.core.errors import ProjectError

__all__ = ["StrokeError", "Drawing", "ContourStroke", "CurveStroke", "PointStroke", "Point3DStroke",
           "Stroke", "parse_strokes", "strokes_to_list", "strokes_of", "RefineSettings",
           "refine_settings_of", "refine_settings_from", "KINDS", "ENERGIES", "gesture_problem"]

KINDS = ("contour", "curve", "point", "point3d")
ENERGIES = ("minimal", "membrane", "thin_plate")     # the kinds of refinement/deform.py's Energy



#: a drawn line shorter than this (its extent, px) is a twitch of the pen, not a constraint
MIN_EXTENT_PX = 6.0
#: a line SCRIBBLE_RATIO times longer than its extent, and HULL_RATIO times longer than the outline
#: of its convex hull, goes back and forth over itself: a scribble. A closed outline is about 2.2
#: times its extent, but one of a figure with limbs 3.6 to 4.6 times (the sample at 4 of 8 angles,
#: a star of 8 arms), and it goes round its hull less than 2.2 times (the sample 1.65, the star
#: 2.1); a scribble back and forth over 30 px goes round it 18 times, a zigzag of 10 lines 2.75.
SCRIBBLE_RATIO, HULL_RATIO = 4.0, 2.5


def gesture_problem(points) -> str | None:
    """Why a drawn line (points (k, 2), px) cannot be meant as an outline, or None: shorter than
    MIN_EXTENT_PX across (the diagonal of its bounding box), or a scribble (its length over
    SCRIBBLE_RATIO times that and over HULL_RATIO times its convex hull's outline)."""
    p = np.asarray(points, float).reshape(-1, 2)
    extent = float(np.linalg.norm(p.max(0) - p.min(0))) if len(p) else 0.0
    if extent < MIN_EXTENT_PX:
        return f"it is {extent:.1f} px across (less than {MIN_EXTENT_PX:g}): a twitch of the pen"
    length = float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())
    if length > SCRIBBLE_RATIO * extent and length > HULL_RATIO * _hull_perimeter(p):
        return (f"it is {length:.0f} px long over {extent:.0f} px across: a scribble, not an outline "
                "(draw the outline once)")
    return None


def _hull_perimeter(points: np.ndarray) -> float:
    """The length of the outline of the convex hull of points (k, 2)."""
    import cv2      # only here: the module is imported at start-up with numpy alone (see above)

    hull = cv2.convexHull(points.astype(np.float32).reshape(-1, 1, 2))
    return float(cv2.arcLength(hull, True))


class StrokeError(ProjectError):
    """A stroke that cannot be used. The message names the file and the field, e.g.
    ``project.json: strokes[2].points: expected a list of [x, y] pairs``."""


# ------------------------------------------------------------------ dataclasses
@dataclass(frozen=True)
class Drawing:
    """One view's drawing of a curve stroke."""

    angle_deg: float
    frame_of_view: int
    points: tuple[tuple[float, float], ...]
    extra: Mapping[str, Any] = field(default_factory=dict, compare=False)

    def to_dict(self) -> dict:
        d = dict(self.extra)
        d.update(angle_deg=self.angle_deg, frame_of_view=self.frame_of_view,
                 points=[list(p) for p in self.points])
        return d


@dataclass(frozen=True)
class ContourStroke:
    """Where an outline should be, drawn at angle_deg (paper §3.3)."""

    kind: ClassVar[str] = "contour"
    id: str
    angle_deg: float
    frame_of_view: int
    points: tuple[tuple[float, float], ...]
    closed: bool | None = None            # None: closed when the ends meet (within 1 px)
    capture_px: float | None = None
    enabled: bool = True
    extra: Mapping[str, Any] = field(default_factory=dict, compare=False)

    @property
    def is_closed(self) -> bool:
        if self.closed is not None:
            return self.closed
        p = np.asarray(self.points, float)
        return len(p) > 3 and float(np.linalg.norm(p[0] - p[-1])) <= 1.0

    def to_dict(self) -> dict:
        d = dict(self.extra)
        d.update(id=self.id, kind=self.kind, angle_deg=self.angle_deg, frame_of_view=self.frame_of_view,
                 points=[list(p) for p in self.points], enabled=self.enabled)
        if self.closed is not None:
            d["closed"] = self.closed
        if self.capture_px is not None:
            d["capture_px"] = self.capture_px
        return d


@dataclass(frozen=True)
class CurveStroke:
    """A 3D curve drawn in two or more views, that the surface is to pass through (paper §3.2)."""

    kind: ClassVar[str] = "curve"
    id: str
    drawings: tuple[Drawing, ...]
    n_ctrl: int | None = None
    enabled: bool = True
    extra: Mapping[str, Any] = field(default_factory=dict, compare=False)

    def to_dict(self) -> dict:
        d = dict(self.extra)
        d.update(id=self.id, kind=self.kind, drawings=[x.to_dict() for x in self.drawings],
                 enabled=self.enabled)
        if self.n_ctrl is not None:
            d["n_ctrl"] = self.n_ctrl
        return d


@dataclass(frozen=True)
class PointStroke:
    """Drag the visible surface point under `from_` to `to`, within the view plane (paper §3.1)."""

    kind: ClassVar[str] = "point"
    id: str
    angle_deg: float
    frame_of_view: int
    from_: tuple[float, float]
    to: tuple[float, float]
    enabled: bool = True
    extra: Mapping[str, Any] = field(default_factory=dict, compare=False)

    def to_dict(self) -> dict:
        d = dict(self.extra)
        d.update({"id": self.id, "kind": self.kind, "angle_deg": self.angle_deg,
                  "frame_of_view": self.frame_of_view, "from": list(self.from_), "to": list(self.to),
                  "enabled": self.enabled})
        return d


@dataclass(frozen=True)
class Point3DStroke:
    """Move the surface point nearest `source` to `target`, in world units (paper §3.1)."""

    kind: ClassVar[str] = "point3d"
    id: str
    source: tuple[float, float, float]
    target: tuple[float, float, float]
    enabled: bool = True
    extra: Mapping[str, Any] = field(default_factory=dict, compare=False)

    def to_dict(self) -> dict:
        d = dict(self.extra)
        d.update(id=self.id, kind=self.kind, source=list(self.source), target=list(self.target),
                 enabled=self.enabled)
        return d


Stroke = ContourStroke | CurveStroke | PointStroke | Point3DStroke


# ------------------------------------------------------------------ parsing
#: the largest coordinate, angle or radius a stroke may give (pixels or world units): anything
#: beyond is a typing slip, and would overflow the solvers
MAX_COORDINATE = 1e7
#: the most control points a curve stroke's 3D curve may ask for (its default is at most 40)
MAX_CURVE_CTRL = 500


class _Reader:
    def __init__(self, path, n_views: int | None):
        self.path, self.n_views = path, n_views

    def fail(self, where, reason):
        raise StrokeError(self.path, where, reason)

    def number(self, where, value, positive=False) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(where, f"expected a number, got {value!r}")
        if isinstance(value, float) and not math.isfinite(value):
            self.fail(where, f"expected a finite number, got {value!r}")
        if abs(value) > MAX_COORDINATE:           # before float(): a huge int would overflow
            self.fail(where, f"{value!r:.16} is out of range (-{MAX_COORDINATE:g} to {MAX_COORDINATE:g})")
        if positive and value <= 0:
            self.fail(where, f"must be greater than 0, got {value!r}")
        return float(value)

    def point(self, where, value, dim: int) -> tuple[float, ...]:
        if not isinstance(value, (list, tuple)) or len(value) != dim:
            self.fail(where, f"expected [{', '.join('xyz'[:dim])}], got {value!r}")
        return tuple(self.number(f"{where}[{k}]", v) for k, v in enumerate(value))

    def points(self, where, value, minimum: int = 2) -> tuple[tuple[float, float], ...]:
        if not isinstance(value, list):
            self.fail(where, f"expected a list of [x, y] pairs, got {type(value).__name__}")
        if all(isinstance(p, (list, tuple)) and len(p) == 2 and all(type(c) in (int, float) and abs(c) <= MAX_COORDINATE
                                                                    for c in p) for p in value):
            pts = tuple((float(x), float(y)) for x, y in value)      # all good (NaN fails <=): no names made
        else:
            pts = tuple(self.point(f"{where}[{k}]", p, 2) for k, p in enumerate(value))
        if len(pts) < minimum:
            self.fail(where, f"needs at least {minimum} points, got {len(pts)}")
        return pts

    def pressure(self, where, value, n: int) -> None:
        """A pen's pressure per point: n numbers from 0 to 1, one for each point."""
        if not isinstance(value, list) or len(value) != n:
            self.fail(where, f"expected a list of {n} numbers from 0 to 1 (one per point), got {value!r:.40}")
        for k, v in enumerate(value):
            if not 0.0 <= self.number(f"{where}[{k}]", v) <= 1.0:
                self.fail(f"{where}[{k}]", f"expected a number from 0 to 1, got {v!r}")

    def view(self, where, value) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(where, f"expected a view index, got {value!r}")
        if value < 0 or (self.n_views is not None and value >= self.n_views):
            top = f"0 to {self.n_views - 1}" if self.n_views else "none"
            self.fail(where, f"no view {value} (the project has views {top})")
        return value

    def flag(self, where, value) -> bool:
        if not isinstance(value, bool):
            self.fail(where, f"expected true or false, got {value!r}")
        return value


_FIELDS = {
    "contour": {"id", "kind", "angle_deg", "frame_of_view", "points", "closed", "capture_px", "enabled"},
    "curve": {"id", "kind", "drawings", "n_ctrl", "enabled"},
    "point": {"id", "kind", "angle_deg", "frame_of_view", "from", "to", "enabled"},
    "point3d": {"id", "kind", "source", "target", "enabled"},
}


def _parse_one(r: _Reader, i: int, raw, seen: dict) -> Stroke:
    w = f"strokes[{i}]"
    if not isinstance(raw, dict):
        r.fail(w, "expected an object")
    kind = raw.get("kind")
    if kind not in KINDS:
        r.fail(f"{w}.kind", f"expected one of {', '.join(KINDS)}, got {kind!r}")
    sid = raw.get("id", f"s{i + 1}")
    if not isinstance(sid, str) or not sid:
        r.fail(f"{w}.id", f"expected a non-empty text, got {sid!r}")
    if sid in seen:
        r.fail(f"{w}.id", f"{sid!r} is also the id of strokes[{seen[sid]}]")
    seen[sid] = i
    for key in {"contour": ("angle_deg", "points"), "curve": ("drawings",),
                "point": ("angle_deg", "from", "to"), "point3d": ("source", "target")}[kind]:
        if key not in raw:
            r.fail(f"{w}.{key}", "missing")
    enabled = r.flag(f"{w}.enabled", raw.get("enabled", True))
    if "mirror" in raw:                       # kept in extra: refinement/apply.py reads it there
        r.flag(f"{w}.mirror", raw["mirror"])
    extra = {k: v for k, v in raw.items() if k not in _FIELDS[kind]}
    if kind == "contour":
        closed = raw.get("closed")
        cap = raw.get("capture_px")
        angle, view, points = (r.number(f"{w}.angle_deg", raw["angle_deg"]),
                               r.view(f"{w}.frame_of_view", raw.get("frame_of_view", 0)),
                               r.points(f"{w}.points", raw["points"]))
        if "pressure" in raw:                 # kept in extra: refinement/apply.py weighs the points by it
            r.pressure(f"{w}.pressure", raw["pressure"], len(points))
        return ContourStroke(sid, angle, view, points,
                             None if closed is None else r.flag(f"{w}.closed", closed),
                             None if cap is None else r.number(f"{w}.capture_px", cap, positive=True),
                             enabled, extra)
    if kind == "curve":
        raw_d = raw["drawings"]
        if not isinstance(raw_d, list) or len(raw_d) < 2:
            r.fail(f"{w}.drawings", "expected a list of at least 2 drawings (one per view)")
        drawings = []
        for k, d in enumerate(raw_d):
            wd = f"{w}.drawings[{k}]"
            if not isinstance(d, dict):
                r.fail(wd, "expected an object")
            for key in ("angle_deg", "points"):
                if key not in d:
                    r.fail(f"{wd}.{key}", "missing")
            drawings.append(Drawing(r.number(f"{wd}.angle_deg", d["angle_deg"]),
                                    r.view(f"{wd}.frame_of_view", d.get("frame_of_view", 0)),
                                    r.points(f"{wd}.points", d["points"]),
                                    {k2: v for k2, v in d.items() if k2 not in ("angle_deg", "frame_of_view", "points")}))
        n_ctrl = raw.get("n_ctrl")
        if n_ctrl is not None and (isinstance(n_ctrl, bool) or not isinstance(n_ctrl, int)
                                   or not 4 <= n_ctrl <= MAX_CURVE_CTRL):
            r.fail(f"{w}.n_ctrl", f"expected a whole number from 4 to {MAX_CURVE_CTRL}, got {n_ctrl!r:.24}")
        return CurveStroke(sid, tuple(drawings), n_ctrl, enabled, extra)
    if kind == "point":
        return PointStroke(sid, r.number(f"{w}.angle_deg", raw["angle_deg"]),
                           r.view(f"{w}.frame_of_view", raw.get("frame_of_view", 0)),
                           r.point(f"{w}.from", raw["from"], 2), r.point(f"{w}.to", raw["to"], 2),
                           enabled, extra)
    return Point3DStroke(sid, r.point(f"{w}.source", raw["source"], 3), r.point(f"{w}.target", raw["target"], 3),
                         enabled, extra)


def parse_strokes(raw, path="project.json", n_views: int | None = None) -> tuple[Stroke, ...]:
    """Validate a decoded `strokes` list. Raises StrokeError naming `path` and the field."""
    if raw is None:
        return ()
    r = _Reader(path, n_views)
    if not isinstance(raw, list):
        r.fail("strokes", f"expected a list of strokes, got {type(raw).__name__}")
    seen: dict[str, int] = {}
    return tuple(_parse_one(r, i, s, seen) for i, s in enumerate(raw))


def strokes_to_list(strokes: Sequence[Stroke]) -> list[dict]:
    """The JSON form of strokes (what goes into the project file's `strokes`)."""
    return [s.to_dict() for s in strokes]


def strokes_of(project) -> tuple[Stroke, ...]:
    """The strokes of a Project (its `strokes` field, kept in `extra`)."""
    return parse_strokes(project.extra.get("strokes"), getattr(project, "name", "project") or "project",
                         len(project.views))


# ------------------------------------------------------------------ settings
@dataclass(frozen=True)
class RefineSettings:
    """How strokes are applied.

    correct: apply the model correction (every input view's outline as contour strokes) first.
    energy: "thin_plate" (default), "membrane" or "minimal" (the paper's §3.1 least displacement)
      for point and curve strokes (contour strokes keep their own solver). Thin plate by default:
      a curve stroke 10 px off Bruno's belly met its samples as closely (RMS 0.009 px against
      minimal's 0.027) but as one smooth bump, where minimal pulled a ribbed ridge (the largest
      second difference of the displacement along the curve, 2000 samples: 0.09 px against 2.5,
      membrane 0.29); on a cylinder pulled out by a curve its section is within 0.15 px of the
      truth (minimal 5.6, membrane 1.6, both rippled). A point stroke makes a round bump, not a
      spike (minimal) or a cone (membrane). Cost: about 1.2 times minimal's solve time for a
      curve stroke, the same for a point stroke (tests/refinement/test_deform_curve_stroke.py).
    capture_px: contour strokes match outline points up to this far (a stroke may set its own).
    hold_views: while a contour stroke is solved, also match the other input views' silhouette
      outlines on the parts it moves (at half weight), to keep those views on their drawings.
      Off: on the benchmark it slowed the stroke's convergence (held-out outline stroke on spot:
      0.974 instead of 0.981) and did not protect the input views (0.992 instead of 0.994).
    mirror_front_deg: the mirror plane of a symmetric reconstruction (the pipeline sets it from the
      reconstruction's `symmetry`): every stroke whose `mirror` is not false is also applied
      mirrored, and the model is made exactly symmetric again after each (core.mirror).
    mirror_samples: the reconstruction's section_samples, which fix how control points pair.
    """

    correct: bool = False
    energy: str = "thin_plate"
    capture_px: float = 32.0
    max_iterations: int = 8
    hold_views: bool = False
    mirror_front_deg: float | None = None
    mirror_samples: int = 400

    def __post_init__(self):
        if self.energy not in ENERGIES:
            raise ValueError(f"refine settings: energy must be one of {', '.join(ENERGIES)}, got {self.energy!r}")
        if not (self.capture_px > 0 and self.max_iterations >= 1):
            raise ValueError("refine settings: capture_px must be > 0 and max_iterations >= 1")


def refine_settings_from(raw, path="project.json") -> RefineSettings:
    """Refinement settings from a project's `settings` object: `correct` (true/false), `energy`
    (thin_plate, membrane, minimal), `capture_px` (> 0), over the defaults; other keys ignored.
    Raises StrokeError naming the field."""
    raw = raw if isinstance(raw, dict) else {}
    values = {}
    if "correct" in raw:
        if not isinstance(raw["correct"], bool):
            raise StrokeError(path, "settings.correct", f"expected true or false, got {raw['correct']!r}")
        values["correct"] = raw["correct"]
    if "energy" in raw:
        if raw["energy"] not in ENERGIES:
            raise StrokeError(path, "settings.energy",
                              f"expected minimal, membrane or thin_plate, got {raw['energy']!r}")
        values["energy"] = raw["energy"]
    if "capture_px" in raw:
        v = raw["capture_px"]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not v > 0:
            raise StrokeError(path, "settings.capture_px", f"expected a number > 0, got {v!r}")
        values["capture_px"] = float(v)
    return RefineSettings(**values)


def refine_settings_of(project) -> RefineSettings:
    """A project's saved refinement settings (see refine_settings_from)."""
    return refine_settings_from(project.extra.get("settings", {}), getattr(project, "name", "project"))
