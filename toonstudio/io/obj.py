"""Wavefront OBJ export: one named object per part, with vertex normals."""
from __future__ import annotations

import io
import os

import numpy as np

from toonstudio.core.atomic import write_text_atomic


def _rows(fmt: str, array) -> str:
    """Format every row of a 2-D array with one %-format, in one C-level operation."""
    a = np.asarray(array)
    return (fmt * len(a)) % tuple(a.ravel().tolist())


def obj_text(meshes) -> str:
    """OBJ text for meshes (each with .name, .vertices (N,3), .normals (N,3), .triangles (T,3))."""
    out = io.StringIO()
    out.write("# toonstudio model\n")
    base = 1  # OBJ indices are 1-based and global across objects
    for mesh in meshes:
        out.write(f"o {mesh.name}\n")
        out.write(_rows("v %.6f %.6f %.6f\n", mesh.vertices))
        out.write(_rows("vn %.5f %.5f %.5f\n", mesh.normals))
        idx = np.asarray(mesh.triangles, np.int64) + base
        out.write(_rows("f %d//%d %d//%d %d//%d\n", np.repeat(idx, 2, axis=1)))  # normal index = vertex index
        base += len(mesh.vertices)
    return out.getvalue()


def write_obj(path: str | os.PathLike, meshes) -> None:
    write_text_atomic(path, obj_text(meshes))
