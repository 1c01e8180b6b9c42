"""Issue 16's must-shows: registration of a posed benchmark character, in-betweens, glTF, speed.

    python benchmarks/animation_bench.py OUT [--raise-deg 40] [--forward-deg 0] [--both] [--busy]

Makes an arms-out figure of primitives with trimesh (body and head ellipsoids, arm and leg
capsules) and a copy with its right arm raised by --raise-deg about the view axis (and swung
--forward-deg toward the viewer) about the point where the arm's axis meets the body; draws
`toonbench.py make-case REST OUT --up z` (8 views) and the keyframes with `--odd-view 0=POSED` and
`--odd-view 2=POSED` (the posed mesh at 0 and 90 degrees in the rest mesh's frame); reconstructs
the rest model; registers view 0's keyframe (and, with --both, both); measures the posed model's
masks (GL render of model.json) against both keyframes, the arm's direction, the time; then 25
in-between line frames at 1024 x 1024 and the glTF. Prints one JSON object. --busy keeps the
other core spinning while the pose and in-between commands run (common.busy), as another program would.
"""
from __future__ import annotations

import argparse
import json
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path

import toonstudio  # noqa: F401 - before numpy: one BLAS thread, as the app runs (limit_blas_threads)
import numpy as np

from common import add_busy_option, busy, load_note

ROOT = Path(__file__).resolve().parents[1]
TOONBENCH = ROOT.parent / "shared" / "bench" / "toonbench.py"


def figure(raise_deg: float = 0.0, forward_deg: float = 0.0):
    import trimesh
    from trimesh.transformations import rotation_matrix

    def ellipsoid(c, r):
        m = trimesh.creation.icosphere(subdivisions=4)
        m.vertices = m.vertices * r + c
        return m

    def capsule(a, b, r):
        a, b = np.array(a, float), np.array(b, float)
        m = trimesh.creation.capsule(height=np.linalg.norm(b - a), radius=r, count=[48, 48])
        m.apply_transform(trimesh.geometry.align_vectors([0, 0, 1], (b - a) / np.linalg.norm(b - a)))
        m.apply_translation((a + b) / 2)
        return m

    shoulder = np.array([0.28, 0, 1.25])
    joint = np.array([0.35 * np.sqrt(0.75), 0, 1.25])          # the arm's axis meets the body's surface
    arm = capsule(shoulder, shoulder + [0.75, 0, 0], 0.09)
    arm.apply_transform(rotation_matrix(np.radians(-raise_deg), [0, 1, 0], joint)
                        @ rotation_matrix(np.radians(-forward_deg), [0, 0, 1], joint))
    parts = [ellipsoid((0, 0, 1.0), (0.35, 0.25, 0.5)), ellipsoid((0, 0, 1.72), (0.25, 0.25, 0.25)), arm,
             capsule(shoulder * [-1, 1, 1], shoulder * [-1, 1, 1] - [0.75, 0, 0], 0.09),
             capsule((0.15, 0, 0.6), (0.15, 0, 0.1), 0.1), capsule((-0.15, 0, 0.6), (-0.15, 0, 0.1), 0.1)]
    return trimesh.util.concatenate(parts)


def run(*cmd) -> dict:
    out = subprocess.run([sys.executable, *map(str, cmd)], capture_output=True, text=True, cwd=ROOT)
    if out.returncode:
        raise SystemExit(f"{' '.join(map(str, cmd))}: {out.stderr}")
    return json.loads(out.stdout) if "--json" in cmd else {}


def children_cpu() -> float:
    """User + system seconds of the finished child processes so far."""
    use = resource.getrusage(resource.RUSAGE_CHILDREN)
    return use.ru_utime + use.ru_stime


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--raise-deg", type=float, default=40.0)
    ap.add_argument("--forward-deg", type=float, default=0.0)
    ap.add_argument("--both", action="store_true", help="register the 0 and 90 degree keyframes together")
    add_busy_option(ap)
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    figure().export(out / "rest.obj")
    figure(a.raise_deg, a.forward_deg).export(out / "posed.obj")
    for name, extra in (("case", []), ("key0", ["--odd-view", f"0={out / 'posed.obj'}"]),
                        ("key2", ["--odd-view", f"2={out / 'posed.obj'}"])):
        shutil.rmtree(out / name, ignore_errors=True)
        run(TOONBENCH, "make-case", out / "rest.obj", out / name, "--up", "z", *extra)
    project = out / "case" / "project.json"
    shutil.copy(out / "key0" / "views" / "view_00.png", out / "case" / "key_0.png")
    shutil.copy(out / "key2" / "views" / "view_02.png", out / "case" / "key_90.png")
    run("-m", "toonstudio", "reconstruct", project, "--out", out / "rest_model")
    keys = ["--keyframe", out / "case" / "key_0.png", "--angle", "0"]
    if a.both:
        keys += ["--keyframe", out / "case" / "key_90.png", "--angle", "90"]
    with busy(a.busy):
        c0 = children_cpu()
        pose = run("-m", "toonstudio", "--json", "pose", project, *keys, "--name", "raise", "--model",
                   out / "rest_model" / "model.json", "--out", out / "posed_model")
        pose_cpu = children_cpu() - c0
        t = time.perf_counter()
        ib = run("-m", "toonstudio", "--json", "inbetween", project, "--from", "rest", "--to", "raise", "--frames",
                 "25", "--size", "1024x1024", "--video", "none", "--model", out / "rest_model" / "model.json",
                 "--out", out / "frames", "--gltf", out / "frames" / "raise.glb")
        inbetween_wall = time.perf_counter() - t
        load = load_note()
    run("-m", "toonstudio", "render", out / "posed_model" / "model.json", "--angles", "0,90", "--mode", "mask",
        "--out", out / "posed_masks")
    from scipy.spatial.transform import Rotation

    from toonstudio.io.model_json import load_model
    from toonstudio.reconstruction.images import load_image
    from toonstudio.reconstruction.raster import iou
    from toonstudio.reconstruction.silhouette import silhouette_mask

    ious = {}
    for angle, key in (("0.0", "key_0.png"), ("90.0", "key_90.png")):
        mask = load_image(out / "posed_masks" / f"mask_{angle}.png")
        mask = mask if mask.ndim == 2 else mask[..., 0]
        ious[angle] = iou(mask, silhouette_mask(load_image(out / "case" / key)))
    rest = load_model(out / "rest_model" / "model.json")
    arm = max(rest.parts, key=lambda p: p.surface.control_points[..., 0].mean())      # the +x arm
    found = Rotation.from_euler("xyz", pose["rotations_deg"].get(arm.name, [0, 0, 0]), degrees=True).apply([1, 0, 0])
    true = Rotation.from_euler("zy", [-a.forward_deg, -a.raise_deg], degrees=True).apply([1, 0, 0])
    print(json.dumps({
        "raise_deg": a.raise_deg, "forward_deg": a.forward_deg, "keyframes": 2 if a.both else 1,
        "registration_s": round(pose["seconds"], 2), "registration_iou": [round(i, 4) for i in pose["ious"]],
        "posed_mask_iou_at_0": round(ious["0.0"], 4), "posed_mask_iou_at_90": round(ious["90.0"], 4),
        "arm_direction_error_deg": round(float(np.degrees(np.arccos(np.clip(found @ true, -1, 1)))), 2),
        "arm_elevation_deg": round(float(np.degrees(np.arcsin(found[2]))), 2),
        "inbetween_25_lines_1024_s": round(ib["seconds"], 2), "largest_step_ratio": round(ib["largest_step_ratio"], 3),
        "inbetween_command_s": round(inbetween_wall, 2), "pose_process_cpu_s": round(pose_cpu, 2),
        "busy": a.busy, "load": load,
    }, indent=1))


if __name__ == "__main__":
    main()
