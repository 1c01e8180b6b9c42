"""Binary glTF 2.0 (.glb) export: one named mesh, node and material per part, under a y-up root.

The format is small enough to write directly: a JSON chunk describing buffer views and accessors,
and one binary chunk with float32 positions and normals and uint32 indices per part. Each part's
material is a dielectric PBR one (metallic 0, roughness 0.7) in the part's colour
(`core.model.part_colors`, sRGB), which glTF's baseColorFactor takes in linear light (glTF 2.0
specification, 3.9.2 "Metallic-Roughness Material"): it is converted with the sRGB transfer
function (IEC 61966-2-1).
"""
from __future__ import annotations

import json
import struct

import numpy as np

from toonstudio import __version__

_FLOAT, _UINT = 5126, 5125
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963


def _pad(data: bytes, fill: bytes) -> bytes:
    return data + fill * (-len(data) % 4)


def srgb_to_linear(c: float) -> float:
    """An sRGB component (0..1) in linear light (IEC 61966-2-1)."""
    return c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4


def material(name: str, rgb) -> dict:
    """A glTF PBR material of sRGB colour rgb (0..1)."""
    return {"name": name, "pbrMetallicRoughness": {
        "baseColorFactor": [*(round(srgb_to_linear(float(c)), 6) for c in rgb), 1.0],
        "metallicFactor": 0.0, "roughnessFactor": 0.7}}


def glb_bytes(meshes, colors: dict) -> bytes:
    """The .glb file for meshes (each with .name, .vertices (N,3), .normals (N,3), .triangles (T,3)),
    each in its part's colour: colors {name: RGB 0..1} (the model's `part_colors`)."""
    blob = bytearray()
    views, accessors, gl_meshes, nodes, materials = [], [], [], [], []

    def add(array: np.ndarray, target: int, component: int, kind: str, bounds: bool = False) -> int:
        data = array.tobytes()
        views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": len(data), "target": target})
        blob.extend(_pad(data, b"\0"))
        acc = {"bufferView": len(views) - 1, "componentType": component,
               "count": int(array.shape[0] if kind != "SCALAR" else array.size), "type": kind}
        if bounds:
            acc["min"], acc["max"] = array.min(0).tolist(), array.max(0).tolist()
        accessors.append(acc)
        return len(accessors) - 1

    for mesh in meshes:
        v = np.ascontiguousarray(mesh.vertices, np.float32)
        n = np.ascontiguousarray(mesh.normals, np.float32)
        t = np.ascontiguousarray(mesh.triangles, np.uint32).reshape(-1)
        prim = {"attributes": {"POSITION": add(v, _ARRAY_BUFFER, _FLOAT, "VEC3", bounds=True),
                               "NORMAL": add(n, _ARRAY_BUFFER, _FLOAT, "VEC3")},
                "indices": add(t, _ELEMENT_ARRAY_BUFFER, _UINT, "SCALAR"), "mode": 4,
                "material": len(materials)}
        materials.append(material(mesh.name, colors[mesh.name]))
        gl_meshes.append({"name": mesh.name, "primitives": [prim]})
        nodes.append({"name": mesh.name, "mesh": len(gl_meshes) - 1})
    # glTF is y-up; toonstudio is z-up: a root node turns the model (-90 degrees about x).
    root = {"name": "toonstudio", "rotation": [-0.7071067811865476, 0.0, 0.0, 0.7071067811865476],
            "children": list(range(len(nodes)))}
    doc = {"asset": {"version": "2.0", "generator": f"toonstudio {__version__}"},
           "scene": 0, "scenes": [{"nodes": [len(nodes)]}], "nodes": nodes + [root],
           "meshes": gl_meshes, "materials": materials, "accessors": accessors, "bufferViews": views,
           "buffers": [{"byteLength": len(blob)}]}
    json_chunk = _pad(json.dumps(doc, separators=(",", ":")).encode(), b" ")
    bin_chunk = bytes(blob)
    total = 12 + 8 + len(json_chunk) + 8 + len(bin_chunk)
    return (struct.pack("<4sII", b"glTF", 2, total)
            + struct.pack("<I4s", len(json_chunk), b"JSON") + json_chunk
            + struct.pack("<I4s", len(bin_chunk), b"BIN\0") + bin_chunk)
