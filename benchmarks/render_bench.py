"""Renderer benchmark: writes the "## Renderer" section of docs/performance.md (--no-write: print only).

Run: python benchmarks/render_bench.py [--frames 20] [--model MODEL.json] [--skip-turntable] [--busy] [--no-write]

1. Shaded 1280x720 frames of a ~100k-triangle torus: the default anti-aliasing (4 samples: 2x2
   supersampling on llvmpipe), 4x MSAA, and no anti-aliasing; plus mask, geometry, flat toon tones.
2. Lines mode (NURBS contour extraction, hidden lines, part boundaries, strokes) of the bundled
   sample (reconstructed first, not timed) in its own 512x512 frame and at 1280x720; cold (first
   frame of a model: tessellation and contour grids) and warm (another angle); shaded and toon
   (tones + lines) frames of the same model.
3. A 36-frame turntable at 512x512: rendering, PNG files and the GIF, end to end.

Context creation and each case's first (upload, shader and framebuffer creation) frame are
excluded from the per-frame numbers; every frame includes the readback to numpy. The machine is
shared: the table gives each case's median and minimum, and the load averages before and after.
--busy keeps the other core spinning meanwhile (common.busy) and writes a section of its own.
"""
from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
import time
from datetime import date

from common import REPO, add_busy_option, busy, busy_heading, replace_section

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


ROWS: list[tuple[str, str, str]] = []          # (case, measured, target) for the docs table


def row(name, stats, target=None):
    med, lo, hi = stats
    verdict = "" if target is None else ("  met" if med <= target else "  MISSED") + f" (target <= {target:g} ms)"
    print(f"{name:44s} {med:8.1f} {lo:8.1f} {hi:8.1f}{verdict}", flush=True)
    ROWS.append((name, f"{med:.0f} ms ({lo:.0f})", "" if target is None else f"<= {target:g} ms"))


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
    ap.add_argument("--no-write", action="store_true", help="print only; leave docs/performance.md alone")
    add_busy_option(ap)
    args = ap.parse_args(argv)
    with busy(args.busy):
        r, ctx_ms, load_before, load_after = bench(args)
    if not args.no_write:
        write_doc(r, ctx_ms, load_before, load_after, argv, args.busy)


def bench(args):
    """Time every case (printed, and the docs table's rows in ROWS): (renderer, context ms, load
    averages before and after)."""
    load_before = os.getloadavg()[0]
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

    shaded = time_ms(lambda: r.render_shaded([mesh], cam), args.frames)
    row(f"shaded, 4 samples ({default}, default)", shaded, 40)
    row("shaded, 4x MSAA", time_ms(with_method("msaa", msaa=4), args.frames))
    row("shaded, no anti-aliasing", time_ms(lambda: r.render_shaded([mesh], cam, msaa=0), args.frames))
    row("shaded + part_ids + depth", time_ms(lambda: r.render_shaded([mesh], cam, return_part_ids=True,
                                                                     return_depth=True), args.frames))
    row("mask", time_ms(lambda: r.render_mask([mesh], cam), args.frames))
    row("geometry (part ids + depth)", time_ms(lambda: r.render_geometry([mesh], cam), args.frames))
    row("flat toon tones (toon mode's fill)", time_ms(lambda: r.render_shaded([mesh], cam, tones=3), args.frames))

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
            big = size is not None                  # issue 19's frame budgets at 1280x720
            row(f"lines, {name}, {label}, warm, new angles", stats, 80 if big else 150)
            d = mr.render_lines(model, camera_for(model, 22.5, 0, size))
            print("    stages (ms): " + ", ".join(f"{k} {v:.1f}" for k, v in d.timings.items()))
            row(f"shaded, {name}, {label}", time_ms(lambda: mr.render(model, c0, "shaded"), args.frames),
                40 if big else None)
            row(f"toon, {name}, {label}, warm, new angles",
                time_ms(lambda: mr.render(model, camera_for(model, next(angles), 0, size), "toon"), args.frames,
                        warm=False), 80 if big else None)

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
            ROWS.append((f"turntable, 36 frames 512x512, {mode}, PNGs + GIF (cold model)", f"{total / 1000:.2f} s",
                         "<= 5 s"))
    load_after = os.getloadavg()[0]
    print(f"load average {load_before:.2f} before, {load_after:.2f} after")
    return r, ctx_ms, load_before, load_after


def write_doc(r, ctx_ms, load_before, load_after, argv, busy_run=False):
    """The "## Renderer" section of docs/performance.md: this run's table."""
    import cv2
    import moderngl
    import numpy as np

    width = max(len(name) for name, _, _ in ROWS)
    lines = [f"| {'case':{width}s} | median (min) | target    |", f"|{'-' * (width + 2)}|--------------|-----------|"]
    lines += [f"| {name:{width}s} | {value:12s} | {target:9s} |" for name, value, target in ROWS]
    command = " ".join(["python benchmarks/render_bench.py", *(sys.argv[1:] if argv is None else argv)])
    body = f"""Written by `{command}` on {date.today()}:
{os.cpu_count()} cores, Python {platform.python_version()}, numpy {np.__version__}, OpenCV {cv2.__version__},
moderngl {moderngl.__version__}, {r.info['GL_RENDERER']}, {r.info['GL_VERSION']}; load average {load_before:.1f}
before and {load_after:.1f} after{", the other core kept busy" if busy_run else ""} (the machine is shared: compare rows of one run). The first rows are a torus of
100k triangles at 1280x720; then the bundled sample (reconstructed first) and the --model, each in its own frame
and at 1280x720. Context creation ({ctx_ms:.0f} ms) and each case's first frame (upload, shaders, framebuffers)
are excluded; every frame includes the readback to numpy. Lines frames are warm (another angle of a model already
drawn, as in a turntable or the GUI). How the frames are made, and what changed, is in the next section.

""" + "\n".join(lines)
    replace_section(REPO / "docs" / "performance.md", busy_heading("## Renderer", busy_run), body, "# Performance")
    print("wrote the Renderer section of docs/performance.md")


if __name__ == "__main__":
    main()
