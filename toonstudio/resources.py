"""Where the bundled resources are: the package's data/ folder (the sample, the icons), or
$TOONSTUDIO_RESOURCES.

They are package data, found through importlib.resources, so a wheel install, an editable
checkout and the PyInstaller bundle (whose importer serves the same files) all find them.
"""
from __future__ import annotations

import os
from importlib.resources import files
from pathlib import Path


def resources_dir() -> Path:
    env = os.environ.get("TOONSTUDIO_RESOURCES")
    return Path(env) if env else Path(str(files("toonstudio") / "data"))


def sample_project() -> Path:
    """The bundled sample turn-around (Bruno the bear)."""
    path = resources_dir() / "samples" / "bruno" / "project.json"
    if not path.is_file():
        raise FileNotFoundError(f"the bundled sample is missing: {path} (set TOONSTUDIO_RESOURCES "
                                f"to the folder holding samples/)")
    return path


#: the PNG sizes of the app icon (packaging/make_icons.py renders them from the SVG)
ICON_SIZES = (16, 32, 48, 64, 128, 256, 512)


def icon_path(size: int | None = None) -> Path:
    """The app icon: the SVG, or the PNG of `size` pixels (one of ICON_SIZES)."""
    name = "toonstudio.svg" if size is None else f"toonstudio-{size}.png"
    return resources_dir() / "icons" / name
