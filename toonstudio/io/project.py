"""The project file, format version 1 (docs/project-format.md).

A project is an immutable value: edits make a new one with `dataclasses.replace`, so the GUI can
hand a snapshot to a background worker while the artist keeps editing. Fields a reader does not
know are kept in `extra` and written back unchanged.
"""
from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Mapping

from toonstudio.core.atomic import write_text_atomic
from toonstudio.core.errors import ProjectError
from toonstudio.core.files import FileReadError, describe_unusable, read_bytes_limited
from toonstudio.reconstruction.build import ReconstructionSettings, SettingsError
from toonstudio.reconstruction.part_edits import PART_NAME, parse_part_edits

FORMAT = "toonstudio-project"
VERSION = 1

_VIEW_FIELDS = ("image", "angle_deg", "axis_x", "baseline_y", "scale", "parts")
_PROJECT_FIELDS = ("format", "version", "name", "views")


@dataclass(frozen=True)
class View:
    """One turn-around drawing and its calibration.

    `image` is relative to the project's folder (or absolute). Pixel mapping, for a world point
    (x, y, z) and t = angle_deg: column = axis_x + scale (x cos t + y sin t), row = baseline_y - scale z.
    """

    image: str
    angle_deg: float
    axis_x: float
    baseline_y: float
    scale: float = 1.0
    extra: Mapping[str, Any] = field(default_factory=dict, compare=False)
    #: part name -> the image of that part alone, drawn whole (hidden portions too), in this
    #: view's frame (paper Fig. 7); a part missing here is hidden in this view
    parts: Mapping[str, str] = field(default_factory=dict)

    def to_dict(self) -> dict:
        d = dict(self.extra)
        d.update(image=self.image, angle_deg=self.angle_deg, axis_x=self.axis_x,
                 baseline_y=self.baseline_y, scale=self.scale)
        if self.parts:
            d["parts"] = dict(self.parts)
        return d


@dataclass(frozen=True)
class Project:
    """A turn-around project. `folder` is where relative image paths are resolved."""

    name: str
    views: tuple[View, ...]
    folder: Path = Path(".")
    extra: Mapping[str, Any] = field(default_factory=dict, compare=False)

    def image_path(self, index: int, part: str | None = None) -> Path:
        """The drawing of view `index`, or of one of its parts."""
        view = self.views[index]
        return (self.folder / (view.image if part is None else view.parts[part])).resolve()

    @property
    def part_names(self) -> list[str]:
        """The parts any view draws on its own, in the order they first appear."""
        return list(dict.fromkeys(name for v in self.views for name in v.parts))

    def with_view(self, index: int, **changes) -> "Project":
        views = list(self.views)
        views[index] = replace(views[index], **changes)
        return replace(self, views=tuple(views))

    @property
    def settings(self) -> ReconstructionSettings:
        """The reconstruction settings saved in the project (validated on load), over the defaults."""
        return ReconstructionSettings.from_mapping(self.extra.get("settings", {}))

    def to_dict(self) -> dict:
        """The file's fields first, then what else it holds in the order read (a saved file keeps
        its layout: calibrate --write moved "license" to the top)."""
        known = {"format": FORMAT, "version": VERSION, "name": self.name, "views": [v.to_dict() for v in self.views]}
        return {**known, **{k: v for k, v in self.extra.items() if k not in known}}


#: the largest angle, pixel coordinate or scale a view may give: beyond it is a typing slip, and
#: the reconstruction's arithmetic would overflow
MAX_VALUE = 1e7
#: the largest project file read (a project with thousands of strokes is a few MB)
MAX_PROJECT_BYTES = 64 << 20


def number_problem(value, positive: bool = False) -> str | None:
    """Why `value` is not a usable view number (angle, pixel coordinate, scale), or None."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return f"expected a number, got {value!r}"
    if isinstance(value, float) and not math.isfinite(value):
        return f"expected a finite number, got {value!r}"
    if abs(value) > MAX_VALUE:                  # before float(): a huge int would overflow
        shown = repr(value) if len(repr(value)) <= 16 else f"a number of {len(str(abs(value)))} digits"
        return f"{shown} is out of range (-{MAX_VALUE:g} to {MAX_VALUE:g})"
    if positive and value <= 0:
        return f"must be greater than 0, got {value!r}"
    return None


def _number(path, where: str, value, positive: bool = False) -> float:
    problem = number_problem(value, positive)
    if problem:
        raise ProjectError(path, where, problem)
    return float(value)


def _text(path, where: str, value, what: str = "text", blank: bool = True) -> str:
    """A string that can be written back as UTF-8 (JSON's \\ud800 escapes decode to lone surrogates)."""
    if not isinstance(value, str) or not (blank or value.strip()):
        raise ProjectError(path, where, f"expected {what}, got {value!r}")
    try:
        value.encode("utf-8")
    except UnicodeEncodeError as exc:
        raise ProjectError(path, where, f"not valid Unicode text (a lone surrogate at character {exc.start})") from None
    return value


#: the project setting that lets view images lie outside the project's folder
OUTSIDE_SETTING = "allow_outside_images"


def _check_inside(path, where: str, folder: Path, image: str) -> None:
    """A view's image must be a relative path that stays in the project's folder once `..` and
    symbolic links are followed, so a project file can only make toonstudio read the drawings
    beside it. Checked before the file is looked at: the error says nothing of what exists."""
    real_folder = os.path.realpath(folder)
    target = os.path.realpath(folder / image)
    if os.path.isabs(image) or os.path.commonpath([real_folder, target]) != real_folder:
        raise ProjectError(path, where, f"{image!r} is outside the project's folder; copy it in (the app's Save As "
                                        f"does), or set settings.{OUTSIDE_SETTING} to true")


def _check_image_file(path, where: str, folder: Path, image: str, check_images: bool, allow_outside: bool) -> None:
    """A drawing's path: inside the project's folder unless allowed, and a usable file if checked."""
    if not allow_outside:
        _check_inside(path, where, folder, image)
    problem = check_images and describe_unusable(folder / image)
    if problem:                                 # not found, a folder, a FIFO, a link loop...
        raise ProjectError(path, where, f"{problem}: {folder / image}")


def _parse_view(path, folder: Path, i: int, raw, check_images: bool, allow_outside: bool) -> View:
    where = f"views[{i}]"
    if not isinstance(raw, dict):
        raise ProjectError(path, where, "expected an object")
    for key in ("image", "angle_deg", "axis_x", "baseline_y"):
        if key not in raw:
            raise ProjectError(path, f"{where}.{key}", "missing")
    image = _text(path, f"{where}.image", raw["image"], "a file path", blank=False)
    _check_image_file(path, f"{where}.image", folder, image, check_images, allow_outside)
    parts = raw.get("parts", {})
    if not isinstance(parts, dict):
        raise ProjectError(path, f"{where}.parts", f"expected an object of part name: image, got {parts!r}")
    for name, part_image in parts.items():
        if not PART_NAME.fullmatch(name):
            raise ProjectError(path, f"{where}.parts", f"{name!r} is not a part name (letters, digits, _ and -)")
        part_image = _text(path, f"{where}.parts.{name}", part_image, "a file path", blank=False)
        _check_image_file(path, f"{where}.parts.{name}", folder, part_image, check_images, allow_outside)
    return View(
        image=image,
        angle_deg=_number(path, f"{where}.angle_deg", raw["angle_deg"]),
        axis_x=_number(path, f"{where}.axis_x", raw["axis_x"]),
        baseline_y=_number(path, f"{where}.baseline_y", raw["baseline_y"]),
        scale=_number(path, f"{where}.scale", raw.get("scale", 1.0), positive=True),
        extra={k: v for k, v in raw.items() if k not in _VIEW_FIELDS},
        parts=dict(parts),
    )


def parse_project(data, path: str | os.PathLike = "<project>", folder: Path | None = None,
                  check_images: bool = True, allow_outside: bool = False) -> Project:
    """Validate a decoded project document. Raises ProjectError naming `path` and the field.
    Images outside `folder` are refused unless the project's settings.allow_outside_images or
    `allow_outside` (a recovery file of an unsaved project) allows them."""
    folder = Path(path).parent if folder is None else folder
    if not isinstance(data, dict):
        raise ProjectError(path, "", "expected a JSON object at the top level")
    if data.get("format") != FORMAT:
        raise ProjectError(path, "format", f"expected {FORMAT!r}, got {data.get('format')!r}")
    version = data.get("version")
    if isinstance(version, bool) or not isinstance(version, int):
        raise ProjectError(path, "version", f"expected a whole number, got {version!r}")
    if version > VERSION:
        raise ProjectError(path, "version", f"version {version} is newer than this toonstudio "
                                             f"reads (up to {VERSION}); please upgrade")
    if version < 1:
        raise ProjectError(path, "version", f"unknown version {version}")
    name = _text(path, "name", data.get("name", Path(path).stem))
    raw_views = data.get("views")
    if not isinstance(raw_views, list) or not raw_views:
        raise ProjectError(path, "views", "expected a non-empty list of views")
    settings = data.get("settings")
    outside = settings.get(OUTSIDE_SETTING, False) if isinstance(settings, dict) else False
    if not isinstance(outside, bool):
        raise ProjectError(path, f"settings.{OUTSIDE_SETTING}", f"expected true or false, got {outside!r}")
    views = tuple(_parse_view(path, folder, i, raw, check_images, allow_outside or outside)
                  for i, raw in enumerate(raw_views))
    seen: dict[float, int] = {}
    for i, v in enumerate(views):
        key = round(v.angle_deg % 360.0, 6) % 360.0
        if key in seen:
            raise ProjectError(path, f"views[{i}].angle_deg",
                               f"{v.angle_deg:g} is the same angle as views[{seen[key]}]")
        seen[key] = i
    if "settings" in data:
        try:
            ReconstructionSettings.from_mapping(data["settings"])
        except SettingsError as exc:
            raise ProjectError(path, f"settings.{exc.field}" if exc.field else "settings", exc.reason) from None
    if "strokes" in data or "settings" in data:   # refinement (refinement/strokes.py): validated here too
        from toonstudio.refinement.strokes import parse_strokes, refine_settings_from
        parse_strokes(data.get("strokes"), path, len(views))
        refine_settings_from(data.get("settings"), path)
    if "part_edits" in data:                     # renames, merges, splits (reconstruction/part_edits.py)
        parse_part_edits(data["part_edits"], path)
    extra = {k: v for k, v in data.items() if k not in _PROJECT_FIELDS}
    return Project(name=name, views=views, folder=folder, extra=extra)


def load_project(path: str | os.PathLike, check_images: bool = True) -> Project:
    """Read and validate a project file."""
    path = Path(path)
    try:
        text = read_bytes_limited(path, MAX_PROJECT_BYTES).decode("utf-8-sig")   # a BOM (Windows editors) is skipped
    except FileReadError as exc:
        raise ProjectError(path, "", exc.reason) from None
    except UnicodeDecodeError as exc:
        raise ProjectError(path, "", f"cannot read: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ProjectError(path, f"line {exc.lineno} column {exc.colno}",
                           f"not valid JSON ({exc.msg})") from None
    except RecursionError:
        raise ProjectError(path, "", "not a project: its JSON is nested too deeply") from None
    return parse_project(data, path, path.parent.resolve(), check_images)


def save_project(project: Project, path: str | os.PathLike) -> None:
    """Write the project atomically. Image paths are written as they are in the project."""
    write_text_atomic(path, json.dumps(project.to_dict(), indent=2) + "\n")
