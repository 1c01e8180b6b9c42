"""Binary STL export: the parts merged into one solid, or one file each.

Binary STL (3D Systems' StereoLithography Interface Specification, 1988): an 80-byte header,
a uint32 triangle count, then per triangle a float32 normal, three float32 vertices and a
uint16 attribute count (0), little-endian. STL has no units and no names beyond the header,
and slicers and Blender's importer take z as up, so world coordinates are kept by default.
"""
from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from toonstudio import __version__
from toonstudio.io.obj import turned_up

_TRIANGLE = np.dtype([("normal", "<f4", 3), ("vertices", "<f4", (3, 3)), ("attribute", "<u2")])


def stl_bytes(meshes, name: str, up: str = "z") -> bytes:
    """One binary STL solid of all the triangles of meshes (each with .vertices (N,3),
    .triangles (T,3)); facet normals from the winding (counter-clockwise seen from outside)."""
    corners = [turned_up(np.asarray(m.vertices, np.float64), up)[np.asarray(m.triangles, np.int64)]
               for m in meshes]
    tri = np.concatenate(corners) if corners else np.zeros((0, 3, 3))
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
    records = np.zeros(len(tri), _TRIANGLE)
    records["normal"], records["vertices"] = normal, tri
    header = f"toonstudio {__version__} binary STL: {name}".encode("utf-8", "replace")[:80].ljust(80, b" ")
    return header + np.uint32(len(tri)).tobytes() + records.tobytes()


def part_stl_path(path: str | os.PathLike, part_name: str) -> Path:
    """FILE-<part>.stl beside FILE.stl, the part's name kept to file-name-safe characters."""
    path = Path(path)
    return path.with_name(f"{path.stem}-{re.sub(r'[^A-Za-z0-9_.-]+', '_', part_name)}{path.suffix or '.stl'}")


def stl_files(path: str | os.PathLike, meshes, name: str, up: str = "z", split: bool = False) -> dict[Path, bytes]:
    """The STL files to write: {path: one merged solid}, or with split one file per part."""
    if not split:
        return {Path(path): stl_bytes(meshes, name, up)}
    files: dict[Path, bytes] = {}
    owner: dict[Path, str] = {}
    for m in meshes:
        target = part_stl_path(path, m.name)
        if target in owner:
            raise ValueError(f"split: parts {owner[target]!r} and {m.name!r} would both be written to "
                             f"{target.name}; give them names of their own")
        owner[target] = m.name
        files[target] = stl_bytes([m], f"{name} {m.name}", up)
    return files

