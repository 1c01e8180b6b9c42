"""model.json: the native model file (core.model.Model as JSON)."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import orjson

from toonstudio.core.atomic import write_bytes_atomic
from toonstudio.core.files import FileReadError, read_bytes_limited
from toonstudio.reconstruction.images import MAX_SIDE
from toonstudio.core.model import Model, ModelView, Part
from toonstudio.io.project import MAX_VALUE, number_problem

FORMAT = "toonstudio-model"
VERSION = 1
#: how far a model may reach from the origin, in its largest view's extent (width / scale)
MAX_REACH = 100.0
#: the largest model file read (a spot model of 150k control points is about 10 MB)
MAX_MODEL_BYTES = 1 << 30


class ModelFileError(ValueError):
    """A model file that cannot be read; the message names the file and what is wrong."""


def model_json(model: Model) -> bytes:
    """The model file's UTF-8 bytes: compact JSON (orjson: 13x faster than json for 150k control
    points). The surfaces' arrays go to orjson as numpy arrays (OPT_SERIALIZE_NUMPY): the same
    bytes as through tolist(), in a fifth of the time (issue 19.3)."""
    return orjson.dumps(model.to_dict(arrays=True), option=orjson.OPT_APPEND_NEWLINE | orjson.OPT_SERIALIZE_NUMPY)


def save_model(model: Model, path: str | os.PathLike) -> None:
    write_bytes_atomic(path, model_json(model))


def load_model(path: str | os.PathLike) -> Model:
    path = Path(path)
    try:
        data = orjson.loads(read_bytes_limited(path, MAX_MODEL_BYTES))
    except FileReadError as exc:
        raise ModelFileError(f"{path}: {exc.reason}") from None
    except orjson.JSONDecodeError as exc:
        raise ModelFileError(f"{path}: cannot read a model: {exc}{_nan_hint(exc)}") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ModelFileError(f"{path}: format: not a toonstudio model (expected {FORMAT!r})")
    version = data.get("version")
    if isinstance(version, bool) or not isinstance(version, int) or not 1 <= version <= VERSION:
        raise ModelFileError(f"{path}: version: {version!r} is not a version this toonstudio reads "
                             f"(1 to {VERSION})")
    for key in ("views", "parts"):
        if not isinstance(data.get(key), list) or not data[key]:
            raise ModelFileError(f"{path}: {key}: expected a non-empty list")
    views = tuple(_item(path, f"views[{k}]", ModelView.from_dict, v) for k, v in enumerate(data["views"]))
    for k, v in enumerate(views):
        if not (1 <= v.width <= MAX_SIDE and 1 <= v.height <= MAX_SIDE):
            raise ModelFileError(f"{path}: views[{k}]: {v.width}x{v.height} is out of range "
                                 f"(1 to {MAX_SIDE} pixels a side)")
        for key in ("angle_deg", "axis_x", "baseline_y", "scale"):      # as a project's views are checked
            problem = number_problem(getattr(v.frame, key), positive=key == "scale")
            if problem:
                raise ModelFileError(f"{path}: views[{k}].{key}: {problem}")
    parts = tuple(_item(path, f"parts[{k}]", Part.from_dict, p) for k, p in enumerate(data["parts"]))
    # finite, but so far out that a render or an export tessellates it into gigabytes
    most = min(MAX_VALUE, MAX_REACH * max(max(v.width, v.height) / v.frame.scale for v in views))
    for k, part in enumerate(parts):
        reach = max(float(np.abs(part.surface.control_points).max()), *map(abs, part.z_range))
        if reach > most:
            raise ModelFileError(f"{path}: parts[{k}].surface: a coordinate of {reach:g} is out of range "
                                 f"(-{most:g} to {most:g} world units: {MAX_REACH:g} times the views' extent)")
    for k, part in enumerate(parts):
        for key in ("below", "above"):
            if any(not 0 <= i < len(parts) for i in getattr(part, key)):
                raise ModelFileError(f"{path}: parts[{k}].{key}: part indices are 0 to {len(parts) - 1}")
    provenance = data.get("provenance") or {}
    if not isinstance(provenance, dict):
        raise ModelFileError(f"{path}: provenance: expected an object, got {type(provenance).__name__}")
    return Model(str(data.get("name", "")), parts, views, provenance)


def _nan_hint(exc: orjson.JSONDecodeError) -> str:
    """Where the text fails at NaN or Infinity (Python's json writes them), say that JSON has none."""
    at = exc.doc[exc.pos:exc.pos + 9] if isinstance(exc.doc, str) else ""
    return " (NaN and Infinity are not numbers in JSON)" if at.lstrip("-").startswith(("NaN", "Infinity")) else ""


def _item(path: Path, where: str, parse, raw):
    """One view or part of a model file, or an error naming it."""
    try:
        if not isinstance(raw, dict):
            raise TypeError(f"expected an object, got {type(raw).__name__}")
        return parse(raw)
    except KeyError as exc:
        raise ModelFileError(f"{path}: {where}: missing {exc.args[0]!r}") from None
    except (TypeError, ValueError, IndexError, OverflowError) as exc:
        raise ModelFileError(f"{path}: {where}: {exc}") from None
