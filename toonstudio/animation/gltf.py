"""A skinned, animated binary glTF 2.0 (.glb): the rig as joints, the parts' meshes skinned to them,
and the in-betweens as animation channels (issue 16, item 3).

One joint node per part, in the rig's hierarchy: the root's at its pivot (the centre of its
bounding box), every other at its joint's pivot, each with its parent's offset as translation and
no rotation at rest. A joint's inverse bind matrix undoes its rest placement (glTF 2.0
specification, 3.7.3 "Skins": the skinned position is sum_j w_j G_j IBM_j v), so that G_j IBM_j is
the part's transform of rig.part_transforms. Each part is one mesh of its surface sampled on
`core.mesh.adaptive_grid`'s parameters; a vertex's joints and weights are the surface's basis
applied to the control points' blend weights (rig.Skin; glTF blends linearly), the four heaviest
kept. The animation has, per joint, a rotation channel (LINEAR: slerp between the frames, which
are baked) and the root a translation channel. glTF is y-up: points, pivots and rotations are
turned from toonstudio's z-up by (x, y, z) -> (x, z, -y).
"""
from __future__ import annotations

import json
import struct

import numpy as np

from toonstudio import __version__
from toonstudio.core.mesh import adaptive_grid
from toonstudio.core.model import Model, part_colors

from . import quat
from .inbetween import interpolate
from .rig import Rig, Skin

_FLOAT, _USHORT, _UINT = 5126, 5123, 5125
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
#: z-up to y-up: (x, y, z) -> (x, z, -y)
Y_UP = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])


def _linear(c: float) -> float:
    """An sRGB component in linear light (IEC 61966-2-1), as glTF's baseColorFactor takes it."""
    return c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4


def skinned_part(part, weights: np.ndarray, px_per_unit: float):
    """(vertices (V, 3), normals (V, 3), triangles (T, 3), weights (V, K)) of a part at rest."""
    from scipy import sparse

    s = part.surface
    us, vs = adaptive_grid(s, px_per_unit)
    nu, nv = len(us), len(vs)
    vertices = s.evaluate_grid(us, vs).reshape(-1, 3)
    normals = s.normals_grid(us, vs).reshape(-1, 3)
    bad = ~np.all(np.isfinite(normals), axis=1) | (np.linalg.norm(normals, axis=1) < 0.5)
    normals[bad] = (vertices[bad] - vertices.mean(axis=0))          # the poles: outward from the middle
    normals /= np.linalg.norm(normals, axis=1, keepdims=True) + 1e-12
    if np.mean(np.sum(normals * (vertices - vertices.mean(axis=0)), axis=1)) < 0:
        normals = -normals                                          # outward, whatever the surface's u sense
    i0, j0 = np.meshgrid(np.arange(nu), np.arange(nv - 1), indexing="ij")
    ids = np.arange(nu * nv).reshape(nu, nv)
    a, b, c, e = ids[i0, j0], ids[(i0 + 1) % nu, j0], ids[(i0 + 1) % nu, j0 + 1], ids[i0, j0 + 1]
    tris = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, e], -1).reshape(-1, 3)])
    tris = tris[(tris[:, 0] != tris[:, 1]) & (tris[:, 1] != tris[:, 2]) & (tris[:, 0] != tris[:, 2])]
    area = np.linalg.norm(np.cross(vertices[tris[:, 1]] - vertices[tris[:, 0]], vertices[tris[:, 2]] - vertices[tris[:, 0]]), axis=1)
    tris = tris[area > 1e-14]                                       # the poles' slivers
    outward = np.sum(np.cross(vertices[tris[:, 1]] - vertices[tris[:, 0]], vertices[tris[:, 2]] - vertices[tris[:, 0]])
                     * normals[tris[:, 0]], axis=1)
    if np.mean(outward > 0) < 0.5:
        tris = tris[:, ::-1]                                        # counter-clockwise seen from outside
    basis = sparse.kron(s.basis(0, us, sparse=True)[0].tocsr(), s.basis(1, vs, sparse=True)[0].tocsr(), format="csr")
    w = s.weights.reshape(-1, 1)
    vw = (basis @ (weights * w)) / (basis @ w)
    return vertices, normals, tris, vw


def _top4(weights: np.ndarray, columns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(joints (V, 4) uint16, weights (V, 4) float32 summing to one) from (V, K) weights whose
    columns are the joints `columns` (K,)."""
    k = min(4, weights.shape[1])
    order = np.argsort(-weights, axis=1)[:, :k]
    w = np.take_along_axis(weights, order, axis=1)
    w = np.clip(w, 0, None).astype(np.float32)
    w[w < 1e-6] = 0.0
    w /= w.sum(axis=1, keepdims=True)
    joints = np.where(w > 0, columns[order], 0)                 # glTF: an unused slot names joint 0
    pad = 4 - k
    return (np.pad(joints, ((0, 0), (0, pad))).astype(np.uint16), np.pad(w, ((0, 0), (0, pad))))


def animation_glb(model: Model, rig: Rig, keys, times: np.ndarray, fps: float = 25.0,
                  px_per_unit: float | None = None, name: str = "inbetween") -> bytes:
    """The .glb of the model skinned to its rig and animated through the key poses at the eased
    `times` (one frame each, 1 / fps apart)."""
    skin = Skin(model, rig)
    order = [rig.root] + [j.part for j in rig.joints]          # joint k is part order[k]
    index = {p: k for k, p in enumerate(order)}
    parent = {j.part: j.parent for j in rig.joints}
    root_pts = next(p for p in model.parts if p.name == rig.root).surface.control_points.reshape(-1, 3)
    pivots = {rig.root: (root_pts.min(0) + root_pts.max(0)) / 2, **{j.part: np.asarray(j.pivot) for j in rig.joints}}
    scale = px_per_unit or (model.views[0].frame.scale if model.views else 100.0)

    blob = bytearray()
    views, accessors = [], []

    def add(array: np.ndarray, component: int, kind: str, target: int | None = None, bounds: bool = False) -> int:
        data = np.ascontiguousarray(array).tobytes()
        view = {"buffer": 0, "byteOffset": len(blob), "byteLength": len(data)}
        if target is not None:
            view["target"] = target
        views.append(view)
        blob.extend(data + b"\0" * (-len(data) % 4))
        count = int(array.shape[0]) if kind != "SCALAR" or array.ndim > 1 else int(array.size)
        acc = {"bufferView": len(views) - 1, "componentType": component, "count": count, "type": kind}
        if bounds:
            flat = array.reshape(count, -1)
            acc["min"], acc["max"] = flat.min(0).tolist(), flat.max(0).tolist()
        accessors.append(acc)
        return len(accessors) - 1

    nodes = []
    for part in order:                                          # the joints
        offset = pivots[part] - (pivots[parent[part]] if part in parent else 0.0)
        nodes.append({"name": f"joint_{part}", "translation": (Y_UP @ offset).tolist(),
                      "children": [index[j.part] for j in rig.joints if j.parent == part]})
    for n in nodes:
        if not n["children"]:
            del n["children"]
    ibm = np.tile(np.eye(4), (len(order), 1, 1))
    for k, part in enumerate(order):
        ibm[k, :3, 3] = -(Y_UP @ pivots[part])
    skins = [{"joints": list(range(len(order))), "skeleton": 0,
              "inverseBindMatrices": add(ibm.transpose(0, 2, 1).reshape(-1, 16).astype(np.float32), _FLOAT, "MAT4")}]
    meshes, materials, roots = [], [], [0]
    colours = part_colors(model.parts)
    for part in model.parts:
        ps = skin.parts[part.name]
        v, n, t, w = skinned_part(part, ps.weights, scale)
        joints, weights = _top4(w, np.array([index[i] for i in ps.influences]))
        prim = {"attributes": {"POSITION": add((v @ Y_UP.T).astype(np.float32), _FLOAT, "VEC3", _ARRAY_BUFFER, True),
                               "NORMAL": add((n @ Y_UP.T).astype(np.float32), _FLOAT, "VEC3", _ARRAY_BUFFER),
                               "JOINTS_0": add(joints, _USHORT, "VEC4", _ARRAY_BUFFER),
                               "WEIGHTS_0": add(weights, _FLOAT, "VEC4", _ARRAY_BUFFER)},
                "indices": add(t.astype(np.uint32).reshape(-1), _UINT, "SCALAR", _ELEMENT_ARRAY_BUFFER),
                "mode": 4, "material": len(materials)}
        rgb = colours[part.name]
        materials.append({"name": part.name, "pbrMetallicRoughness": {
            "baseColorFactor": [*(round(_linear(float(c)), 6) for c in rgb), 1.0],
            "metallicFactor": 0.0, "roughnessFactor": 0.7}})
        meshes.append({"name": part.name, "primitives": [prim]})
        roots.append(len(nodes))
        nodes.append({"name": part.name, "mesh": len(meshes) - 1, "skin": 0})

    frames = interpolate(rig, keys, times)
    seconds = np.arange(len(frames), dtype=np.float32) / np.float32(fps)
    time_acc = add(seconds, _FLOAT, "SCALAR", bounds=True)
    samplers, channels = [], []
    for part in order[1:]:
        q = quat.from_matrix(np.stack([Y_UP @ rot[part] @ Y_UP.T for rot, _ in frames]))
        q = np.concatenate([q[:, 1:], q[:, :1]], axis=1)        # glTF: (x, y, z, w)
        for i in range(1, len(q)):                              # the nearer of +-q: no spin the long way
            if np.dot(q[i], q[i - 1]) < 0:
                q[i] = -q[i]
        samplers.append({"input": time_acc, "output": add(q.astype(np.float32), _FLOAT, "VEC4"), "interpolation": "LINEAR"})
        channels.append({"sampler": len(samplers) - 1, "target": {"node": index[part], "path": "rotation"}})
    shifts = np.stack([Y_UP @ (pivots[rig.root] + np.asarray(s)) for _, s in frames]).astype(np.float32)
    samplers.append({"input": time_acc, "output": add(shifts, _FLOAT, "VEC3"), "interpolation": "LINEAR"})
    channels.append({"sampler": len(samplers) - 1, "target": {"node": 0, "path": "translation"}})
    doc = {"asset": {"version": "2.0", "generator": f"toonstudio {__version__}"},
           "scene": 0, "scenes": [{"name": model.name, "nodes": roots}], "nodes": nodes, "skins": skins,
           "meshes": meshes, "materials": materials, "animations": [{"name": name, "samplers": samplers, "channels": channels}],
           "accessors": accessors, "bufferViews": views, "buffers": [{"byteLength": len(blob)}]}
    json_chunk = json.dumps(doc, separators=(",", ":")).encode()
    json_chunk += b" " * (-len(json_chunk) % 4)
    total = 12 + 8 + len(json_chunk) + 8 + len(blob)
    return (struct.pack("<4sII", b"glTF", 2, total) + struct.pack("<I4s", len(json_chunk), b"JSON") + json_chunk
            + struct.pack("<I4s", len(blob), b"BIN\0") + bytes(blob))

