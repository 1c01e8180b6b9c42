"""model.json: the native model file (core.model.Model as JSON)."""
from __future__ import annotations

import json
import os
from pathlib import Path

from toonstudio.core.atomic import write_text_atomic
from toonstudio.core.model import Model

FORMAT = "toonstudio-model"
VERSION = 1


class ModelFileError(ValueError):
    """A model file that cannot be read; the message names the file and what is wrong."""


def model_json(model: Model) -> str:
    return json.dumps(model.to_dict(), separators=(",", ":")) + "\n"


def save_model(model: Model, path: str | os.PathLike) -> None:
    write_text_atomic(path, model_json(model))


def load_model(path: str | os.PathLike) -> Model:
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ModelFileError(f"{path}: file not found") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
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
