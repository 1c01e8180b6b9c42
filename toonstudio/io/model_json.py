"""model.json: the native model file (core.model.Model as JSON)."""
from __future__ import annotations

import os
from pathlib import Path

import orjson

from toonstudio.core.atomic import write_bytes_atomic
from toonstudio.core.model import Model

FORMAT = "toonstudio-model"
VERSION = 1


class ModelFileError(ValueError):
    """A model file that cannot be read; the message names the file and what is wrong."""


def model_json(model: Model) -> bytes:
    """The model file's UTF-8 bytes: compact JSON (orjson: 13x faster than json for 150k control points)."""
    return orjson.dumps(model.to_dict(), option=orjson.OPT_APPEND_NEWLINE)


def save_model(model: Model, path: str | os.PathLike) -> None:
    write_bytes_atomic(path, model_json(model))


def load_model(path: str | os.PathLike) -> Model:
    path = Path(path)
    try:
        data = orjson.loads(path.read_bytes())
    except FileNotFoundError:
        raise ModelFileError(f"{path}: file not found") from None
    except (OSError, orjson.JSONDecodeError) as exc:
        raise ModelFileError(f"{path}: cannot read a model: {exc}") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ModelFileError(f"{path}: format: not a toonstudio model (expected {FORMAT!r})")
    if not isinstance(data.get("version"), int) or data["version"] > VERSION:
        raise ModelFileError(f"{path}: version: {data.get('version')!r} is not a version this "
                             f"toonstudio reads (up to {VERSION})")
    try:
        return Model.from_dict(data)
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise ModelFileError(f"{path}: malformed model ({type(exc).__name__}: {exc})") from None
