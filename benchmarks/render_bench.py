"""Renderer benchmark (results in docs/performance.md, "Renderer").

Run: python benchmarks/render_bench.py [--frames 20] [--model MODEL.json] [--skip-turntable]

1. Shaded 1280x720 frames of a ~100k-triangle torus: the default anti-aliasing (4 samples: 2x2
   supersampling on llvmpipe), 4x MSAA, and no anti-aliasing; plus mask, geometry, toon.
2. Lines mode (NURBS contour extraction, hidden lines, part boundaries, strokes) of the bundled
   sample (reconstructed first, not timed) in its own 512x512 frame and at 1280x720; cold (first
   frame of a model: tessellation and contour grids) and warm (another angle).
3. A 36-frame turntable at 512x512: rendering, PNG files and the GIF, end to end.

Context creation and each case's first (upload, shader and framebuffer creation) frame are
excluded from the per-frame numbers; every frame includes the readback to numpy.
"""
from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time

from toonstudio.render.camera import ViewCamera
from toonstudio.render.primitives import torus
from toonstudio.render.renderer import Renderer


def time_ms(fn, frames, warm=True):
    if warm:
        fn()                                  # warm-up: upload, shader/FBO creation
    ts = []
    for _ in range(frames):
        t = time.perf_counter()
        fn()
        ts.append((time.perf_counter() - t) * 1000)
    return statistics.median(ts), min(ts), max(ts)


def row(name, stats, target=None):
    med, lo, hi = stats
    verdict = "" if target is None else ("  met" if med <= target else "  MISSED") + f" (target <= {target:g} ms)"
    print(f"{name:44s} {med:8.1f} {lo:8.1f} {hi:8.1f}{verdict}", flush=True)


def sample_model():
    from toonstudio import pipeline
    from toonstudio.io.project import load_project
    from toonstudio.resources import sample_project

    project = load_project(sample_project())
    return pipeline.run(pipeline.RebuildRequest(project, project.settings)).model


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=20)
    ap.add_argument("--model", help="also time lines mode on this model.json (e.g. a toonbench case)")
    ap.add_argument("--skip-turntable", action="store_true")
    args = ap.parse_args(argv)
    t = time.perf_counter()
    r = Renderer()
    ctx_ms = (time.perf_counter() - t) * 1000
    mesh = torus(major=1.0, minor=0.4, n_major=250, n_minor=200)       # 100,000 triangles
    cam = ViewCamera(1280, 720, 640, 560, 230, angle_deg=30, elevation_deg=20)
    print(f"GL: {r.info['GL_RENDERER']} | {r.info['GL_VERSION']} | max samples {r.max_samples} | "
          f"aa_method {r.aa_method} | load average {os.getloadavg()[0]:.2f}")
    print(f"context creation: {ctx_ms:.1f} ms (excluded below)")
    print(f"torus: {len(mesh.triangles)} triangles, {len(mesh.vertices)} vertices; frame 1280x720")
    print(f"{'case':44s} {'median':>8s} {'min':>8s} {'max':>8s}   ms over {args.frames} frames")
    default = r.aa_method

    def with_method(method, **kw):
        def fn():
            r.aa_method = method
            try:
                return r.render_shaded([mesh], cam, **kw)
            finally:
                r.aa_method = default
        return fn

    row(f"shaded, 4 samples ({default}, default)", time_ms(lambda: r.render_shaded([mesh], cam), args.frames), 40)
    row("shaded, 4x MSAA", time_ms(with_method("msaa", msaa=4), args.frames))
    row("shaded, no anti-aliasing", time_ms(lambda: r.render_shaded([mesh], cam, msaa=0), args.frames))
    row("shaded + part_ids + depth", time_ms(lambda: r.render_shaded([mesh], cam, return_part_ids=True,
                                                                     return_depth=True), args.frames))
    row("mask", time_ms(lambda: r.render_mask([mesh], cam), args.frames))
    row("geometry (part ids + depth)", time_ms(lambda: r.render_geometry([mesh], cam), args.frames))
    row("toon (2x supersampled)", time_ms(lambda: r.render_toon([mesh], cam), max(3, args.frames // 4)))

    from toonstudio.render.model_views import ModelRenderer, camera_for

    models = [("sample", sample_model())]
    if args.model:
        from toonstudio.io.model_json import load_model
        models.append((os.path.basename(os.path.dirname(os.path.abspath(args.model))) or "model",
                       load_model(args.model)))
    for name, model in models:
        for size in (None, (1280, 720)):
            mr = ModelRenderer(r)
            c0 = camera_for(model, 0.0, 0, size)
            label = f"{c0.width}x{c0.height}"
            t = time.perf_counter()
            mr.render(model, c0, "lines")
            cold = (time.perf_counter() - t) * 1000
            n_tri = sum(len(m.triangles) for m in mr.meshes(model, c0.scale))
            print(f"lines, {name} ({len(model.parts)} parts, {n_tri} triangles), {label}: "
                  f"cold first frame {cold:.0f} ms")
            angles = iter(range(10, 10_000, 17))
            stats = time_ms(lambda: mr.render_lines(model, camera_for(model, next(angles), 0, size)),
                            args.frames, warm=False)
            row(f"lines, {name}, {label}, warm, new angles", stats, 150)
            d = mr.render_lines(model, camera_for(model, 22.5, 0, size))
            print("    stages (ms): " + ", ".join(f"{k} {v:.1f}" for k, v in d.timings.items()))
            row(f"shaded, {name}, {label}", time_ms(lambda: mr.render(model, c0, "shaded"), args.frames))

    if not args.skip_turntable:
        from toonstudio.render.turntable import render_turntable

        model = models[0][1]
        for mode in ("shaded", "lines"):
            with tempfile.TemporaryDirectory() as tmp:
                mr = ModelRenderer(r)
                t = time.perf_counter()
                out = render_turntable(mr, model, 36, tmp, mode, size=(512, 512))
                total = (time.perf_counter() - t) * 1000
            print(f"turntable, 36 frames 512x512, {mode}, PNGs + GIF, from a cold model: "
                  f"{total / 1000:.2f} s ({'met' if total <= 5000 else 'MISSED'}, target <= 5 s); "
                  f"{len(out['frames'])} frames")


if __name__ == "__main__":
    main()
