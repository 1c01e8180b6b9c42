"""Wavefront OBJ export: one named object per part, with vertex normals and a material library.

Blender, Maya and most OBJ readers take y as up, so by default the model is turned from
toonstudio's z-up world to y-up, (x, y, z) -> (x, z, -y), as the glTF root node does; `up="z"`
keeps world coordinates. Each part uses a material of its own colour (`core.model.part_colors`)
from the .mtl file written beside the .obj (Paul Bourke's MTL description: Kd diffuse colour,
illum 1, no specular).
"""
from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np


UP_AXES = ("y", "z")


def turned_up(points: np.ndarray, up: str) -> np.ndarray:
    """Points or normals (N, 3) of the z-up world in a frame with `up` ("y" or "z") up."""
    if up not in UP_AXES:
        raise ValueError(f"up: expected y or z, got {up!r}")
    p = np.asarray(points)
    return p if up == "z" else np.stack([p[:, 0], p[:, 2], -p[:, 1]], axis=1)


def _rows(fmt: str, array) -> str:
    """Format every row of a 2-D array with one %-format, in one C-level operation."""
    a = np.asarray(array)
    return (fmt * len(a)) % tuple(a.ravel().tolist())


def obj_text(meshes, up: str = "y", mtllib: str | None = None) -> str:
    """OBJ text for meshes (each with .name, .vertices (N,3), .normals (N,3), .triangles (T,3));
    with mtllib, each object uses the material of its name from that library (`mtl_text`)."""
    out = io.StringIO()
    out.write("# toonstudio model\n")
    if mtllib:
        out.write(f"mtllib {mtllib}\n")
    base = 1  # OBJ indices are 1-based and global across objects
    for mesh in meshes:
        out.write(f"o {mesh.name}\n")
        if mtllib:
            out.write(f"usemtl {mesh.name}\n")
        out.write(_rows("v %.6f %.6f %.6f\n", turned_up(mesh.vertices, up)))
        out.write(_rows("vn %.5f %.5f %.5f\n", turned_up(mesh.normals, up)))
        idx = np.asarray(mesh.triangles, np.int64) + base
        out.write(_rows("f %d//%d %d//%d %d//%d\n", np.repeat(idx, 2, axis=1)))  # normal index = vertex index
        base += len(mesh.vertices)
    return out.getvalue()


def mtl_text(meshes, colors: dict) -> str:
    """The material library: one diffuse material per mesh, in its part's colour (colors {name:
    RGB 0..1}: the model's `part_colors`)."""
    out = ["# toonstudio materials\n"]
    for mesh in meshes:
        r, g, b = colors[mesh.name]
        out.append(f"newmtl {mesh.name}\nKa 0 0 0\nKd {r:.4f} {g:.4f} {b:.4f}\nKs 0 0 0\nd 1\nillum 1\n")
    return "".join(out)


def mtl_path(path: str | os.PathLike) -> Path:
    """The .mtl file beside an .obj file."""
    return Path(path).with_suffix(".mtl")
