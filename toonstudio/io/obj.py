"""Wavefront OBJ export: one named object per part, with vertex normals."""
from __future__ import annotations

import io
import os

import numpy as np

from toonstudio.core.atomic import write_text_atomic


def obj_text(meshes) -> str:
    """OBJ text for meshes (each with .name, .vertices (N,3), .normals (N,3), .triangles (T,3))."""
    out = io.StringIO()
    out.write("# toonstudio model\n")
    base = 1  # OBJ indices are 1-based and global across objects
    for mesh in meshes:
        out.write(f"o {mesh.name}\n")
        np.savetxt(out, np.asarray(mesh.vertices, float), fmt="v %.6f %.6f %.6f")
        np.savetxt(out, np.asarray(mesh.normals, float), fmt="vn %.5f %.5f %.5f")
        idx = np.asarray(mesh.triangles, np.int64) + base
        faces = np.repeat(idx, 2, axis=1)  # "v//vn": the normal index equals the vertex index
        np.savetxt(out, faces, fmt="f %d//%d %d//%d %d//%d")
        base += len(mesh.vertices)
    return out.getvalue()


def write_obj(path: str | os.PathLike, meshes) -> None:
    write_text_atomic(path, obj_text(meshes))
