"""A model out to any format: what `toonstudio export` and the app's Export dialog both call.

NURBS formats carry the parts' surfaces themselves: 3dm (rhino3dm), STEP and IGES (Open CASCADE,
the optional `cad` extra), json (toonstudio's own model file). Mesh formats (glb, obj, stl)
carry triangles whose density follows a chord tolerance in world units (no chord further than
that from the surface along the grid lines, `core.mesh.adaptive_params`) or explicit segments
around (u) and along (v) every part.

Every file is encoded before the first is written, each is written atomically, and existing
files are refused unless `force`.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

from typing import TYPE_CHECKING

from toonstudio.core.atomic import write_bytes_atomic

if TYPE_CHECKING:                               # numpy loads only with an export: the CLI's parser imports this
    from toonstudio.core.mesh import Mesh
    from toonstudio.core.model import Model

#: format -> usual file suffix
FORMATS = {"3dm": ".3dm", "step": ".step", "iges": ".igs", "glb": ".glb", "obj": ".obj", "stl": ".stl",
           "json": ".json"}
#: file suffix -> format
SUFFIXES = {**{suffix: fmt for fmt, suffix in FORMATS.items()}, ".stp": "step", ".iges": "iges"}
MESH_FORMATS = ("glb", "obj", "stl")
#: the up axis each mesh format is written with by default (glTF is y-up by its specification)
DEFAULT_UP = {"glb": "y", "obj": "y", "stl": "z"}
MAX_SEGMENTS = 4096
#: the most vertices an export with --segments makes, all parts together (a part's tessellation
#: peaks at about 360 bytes a vertex: 8 million, 3 GB at most)
MAX_SAMPLES = 1 << 23


@dataclass(frozen=True)
class ExportOptions:
    """tolerance: mesh chord tolerance, world units (default: MESH_TOL_PX of view 0's pixels,
    as the app renders). segments: (around, along) samples of every part instead. up: "y" or
    "z" for obj and stl (default DEFAULT_UP). split: stl, one file per part. force: replace
    existing files."""

    tolerance: float | None = None
    segments: tuple[int, int] | None = None
    up: str | None = None
    split: bool = False
    force: bool = False

    def __post_init__(self):
        if self.tolerance is not None and not (math.isfinite(self.tolerance) and self.tolerance > 0):
            raise ValueError(f"--tolerance: expected a positive length in world units, got {self.tolerance:g}")
        if self.tolerance is not None and self.segments is not None:
            raise ValueError("--tolerance and --segments: give one of them")
        if self.segments is not None:
            u, v = self.segments
            if not (3 <= u <= MAX_SEGMENTS and 2 <= v <= MAX_SEGMENTS):
                raise ValueError(f"--segments: {u},{v} is out of range (3 to {MAX_SEGMENTS} around, "
                                 f"2 to {MAX_SEGMENTS} along)")
        if self.up not in (None, "y", "z"):
            raise ValueError(f"--up: expected y or z, got {self.up!r}")

    def check_for(self, fmt: str) -> None:
        """Refuse options that do not apply to fmt (ValueError naming the option)."""
        if fmt not in FORMATS:
            raise ValueError(f"--format: expected one of {', '.join(FORMATS)}, got {fmt!r}")
        if fmt not in MESH_FORMATS and (self.tolerance is not None or self.segments is not None):
            raise ValueError(f"--tolerance, --segments: {fmt} keeps the NURBS surfaces; only "
                             f"{', '.join(MESH_FORMATS)} are tessellated")
        if self.up is not None and fmt not in ("obj", "stl") and not (fmt == "glb" and self.up == "y"):
            raise ValueError("--up: only obj and stl take it (glb is y-up by the glTF specification; "
                             "3dm, STEP, IGES and json keep world z up, as Rhino and CAD do)")
        if self.split and fmt != "stl":
            raise ValueError("--split: only stl writes one file per part")


def format_of(path: str | os.PathLike) -> str | None:
    """The format a file name's suffix names (SUFFIXES), or None."""
    return SUFFIXES.get(Path(path).suffix.lower())


def export_meshes(model: Model, tolerance: float | None = None,
                  segments: tuple[int, int] | None = None) -> list[Mesh]:
    """One mesh per part: explicit segments (around, along), or a chord tolerance (world units)."""
    from toonstudio.core.mesh import MESH_TOL_PX, Mesh, part_mesh

    if segments is not None:
        samples = segments[0] * segments[1] * len(model.parts)
        if samples > MAX_SAMPLES:
            raise ValueError(f"--segments: {segments[0]},{segments[1]} on {len(model.parts)} parts is "
                             f"{samples / 1e6:.0f} million vertices, over the {MAX_SAMPLES / 1e6:.0f} million an "
                             "export makes; use fewer")
        return [Mesh(p.name, *p.surface.tessellate(*segments)[:3]) for p in model.parts]
    if tolerance is None:
        tolerance = MESH_TOL_PX / model.views[0].frame.scale
    # one "pixel" is the tolerance; no cap on a chord's length, only on how far it is off the surface
    return [part_mesh(p, 1.0 / tolerance, tol_px=1.0, max_chord_px=math.inf) for p in model.parts]


def _encoded(model: Model, fmt: str, path: Path, options: ExportOptions) -> dict[Path, bytes]:
    """{file: its bytes}: every file the export writes, encoded."""
    if fmt == "3dm":
        from toonstudio.io.rhino import model_3dm
        return {path: model_3dm(model)}
    if fmt in ("step", "iges"):
        from toonstudio.io.step import model_iges, model_step
        return {path: (model_step if fmt == "step" else model_iges)(model)}
    if fmt == "json":
        from toonstudio.io.model_json import model_json
        return {path: model_json(model)}
    from toonstudio.core.model import part_colors

    meshes = export_meshes(model, options.tolerance, options.segments)
    up = options.up or DEFAULT_UP[fmt]
    if fmt == "glb":
        from toonstudio.io.gltf import glb_bytes
        return {path: glb_bytes(meshes, part_colors(model.parts))}
    if fmt == "obj":
        from toonstudio.io.obj import mtl_path, mtl_text, obj_text
        mtl = mtl_path(path)
        return {mtl: mtl_text(meshes, part_colors(model.parts)).encode(),
                path: obj_text(meshes, up, mtl.name).encode()}
    from toonstudio.io.stl import stl_files
    return stl_files(path, meshes, model.name, up, options.split)


def export_model(model: Model, fmt: str, path: str | os.PathLike,
                 options: ExportOptions = ExportOptions()) -> list[Path]:
    """Write model as fmt (a FORMATS key) to path; returns the files written. FileExistsError
    if one exists and not options.force; the NURBS formats' own errors (CadUnavailable)."""
    options.check_for(fmt)
    path = Path(path)
    if not path.parent.is_dir():                   # name the file asked for, not its .mtl
        raise FileNotFoundError(f"cannot write {path.name}: the folder {path.parent} does not exist")
    files = _encoded(model, fmt, path, options)
    if not options.force:
        for target in sorted(files, key=lambda t: t != path):
            if target.exists():
                raise FileExistsError(f"{target} already exists (--force replaces it)")
    for target, data in files.items():
        write_bytes_atomic(target, data)
    return list(files)
