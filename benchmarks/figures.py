"""Test characters made of primitives, written as OBJ meshes (z up) for `toonbench.py make-case ... --up z`.

"armsdown": an ellipsoid body and head, capsule legs, and capsule arms that hang beside the body
and touch it at the waist (so the hull fuses them with the chest there). "armsout": the same
with the arms held out sideways (horizontal slices cut them along their length). Each figure
comes as one mesh and as a folder of one mesh per part (`--parts-dir`).

    python benchmarks/figures.py OUT_FOLDER      # writes OUT/<figure>.obj and OUT/<figure>-parts/
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

RINGS, SEGMENTS = 48, 64


def _grid_faces(rows: int, cols: int) -> np.ndarray:
    """Triangles (2 (rows - 1) cols, 3) of a rows x cols vertex grid closed around its columns."""
    r, c = np.meshgrid(np.arange(rows - 1), np.arange(cols), indexing="ij")
    a, b = r * cols + c, r * cols + (c + 1) % cols
    return np.concatenate([np.stack([a, b, a + cols], -1), np.stack([b, b + cols, a + cols], -1)]).reshape(-1, 3)


def ellipsoid(centre, radii):
    """(vertices (n, 3), faces (m, 3)) of an axis-aligned ellipsoid."""
    lat = np.linspace(-np.pi / 2, np.pi / 2, RINGS)
    lon = np.linspace(0, 2 * np.pi, SEGMENTS, endpoint=False)
    la, lo = np.meshgrid(lat, lon, indexing="ij")
    unit = np.stack([np.cos(la) * np.cos(lo), np.cos(la) * np.sin(lo), np.sin(la)], -1).reshape(-1, 3)
    return unit * radii + centre, _grid_faces(RINGS, SEGMENTS)


def capsule(a, b, radius):
    """(vertices, faces) of the points within `radius` of the segment from a to b (3,)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    length = float(np.linalg.norm(b - a))
    t = np.linspace(-np.pi / 2, np.pi / 2, RINGS)
    ring_r = radius * np.cos(t)
    ring_z = radius * np.sin(t) + np.where(t > 0, length, 0.0)        # the top hemisphere lifted
    lo = np.linspace(0, 2 * np.pi, SEGMENTS, endpoint=False)
    local = np.stack([ring_r[:, None] * np.cos(lo), ring_r[:, None] * np.sin(lo),
                      np.broadcast_to(ring_z[:, None], (RINGS, SEGMENTS))], -1).reshape(-1, 3)
    z = (b - a) / length
    x = np.cross(z, [0.0, 1.0, 0.0] if abs(z[1]) < 0.9 else [1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    frame = np.stack([x, np.cross(z, x), z])
    return local @ frame + a, _grid_faces(RINGS, SEGMENTS)


BODY, HEAD = ellipsoid((0, 0, 1.0), (0.34, 0.26, 0.42)), ellipsoid((0, 0, 1.68), (0.27, 0.25, 0.27))
LEGS = {"leg_left": capsule((0.15, 0, 0.66), (0.16, 0, 0.11), 0.11),
        "leg_right": capsule((-0.15, 0, 0.66), (-0.16, 0, 0.11), 0.11)}
FIGURES = {
    "armsdown": {"body": BODY, "head": HEAD, **LEGS,
                 "arm_left": capsule((0.37, 0, 1.30), (0.45, 0, 0.74), 0.085),
                 "arm_right": capsule((-0.37, 0, 1.30), (-0.45, 0, 0.74), 0.085)},
    "armsout": {"body": BODY, "head": HEAD, **LEGS,
                "arm_left": capsule((0.30, 0, 1.25), (0.95, 0, 1.22), 0.085),
                "arm_right": capsule((-0.30, 0, 1.25), (-0.95, 0, 1.22), 0.085)},
}


def write_obj(path: Path, meshes) -> None:
    """One OBJ of the meshes [(vertices, faces)], 1-based indices."""
    lines, base = [], 1
    for v, f in meshes:
        lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in v]
        lines += [f"f {a} {b} {c}" for a, b, c in f + base]
        base += len(v)
    path.write_text("\n".join(lines) + "\n")


def write_figures(out: Path) -> dict[str, tuple[Path, Path]]:
    """Each figure's mesh and parts folder under `out`: {name: (mesh, parts folder)}."""
    out.mkdir(parents=True, exist_ok=True)
    written = {}
    for name, parts in FIGURES.items():
        mesh, folder = out / f"{name}.obj", out / f"{name}-parts"
        folder.mkdir(exist_ok=True)
        write_obj(mesh, parts.values())
        for part, m in parts.items():
            write_obj(folder / f"{part}.obj", [m])
        written[name] = (mesh, folder)
    return written


if __name__ == "__main__":
    for name, (mesh, folder) in write_figures(Path(sys.argv[1] if len(sys.argv) > 1 else "figures")).items():
        print(name, mesh, folder)
