"""Where the bundled resources are: the repository's resources/ folder, or $TOONSTUDIO_RESOURCES."""
from __future__ import annotations

import os
from pathlib import Path


def resources_dir() -> Path:
    env = os.environ.get("TOONSTUDIO_RESOURCES")
    return Path(env) if env else Path(__file__).resolve().parent.parent / "resources"


def sample_project() -> Path:
    """The bundled sample turn-around (Bruno the bear)."""
    path = resources_dir() / "samples" / "bruno" / "project.json"
    if not path.is_file():
        raise FileNotFoundError(f"the bundled sample is missing: {path} (set TOONSTUDIO_RESOURCES "
                                f"to the folder holding samples/)")
    return path
