"""Renderer benchmark: 1280x720 shaded frames of a ~100k-triangle mesh on the local GL.

Run: python benchmarks/render_bench.py [--frames 20]. Context creation and the first
(upload + warm-up) frame are excluded; times include the draw, MSAA resolve and readback.
"""
from __future__ import annotations

import argparse
import statistics
import time

from toonstudio.render.camera import ViewCamera
from toonstudio.render.primitives import torus
from toonstudio.render.renderer import Renderer


def time_ms(fn, frames):
    fn()                                      # warm-up: upload, shader/FBO creation
    ts = []
    for _ in range(frames):
        t = time.perf_counter()
        fn()
        ts.append((time.perf_counter() - t) * 1000)
    return statistics.median(ts), min(ts), max(ts)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--frames", type=int, default=20)
    args = ap.parse_args(argv)
    t = time.perf_counter()
    r = Renderer()
    ctx_ms = (time.perf_counter() - t) * 1000
    mesh = torus(major=1.0, minor=0.4, n_major=250, n_minor=200)       # 100,000 triangles
    cam = ViewCamera(1280, 720, 640, 560, 230, angle_deg=30, elevation_deg=20)
    print(f"GL: {r.info['GL_RENDERER']} | {r.info['GL_VERSION']} | max samples {r.max_samples}")
    print(f"context creation: {ctx_ms:.1f} ms (excluded below)")
    print(f"mesh: {len(mesh.triangles)} triangles, {len(mesh.vertices)} vertices; frame 1280x720; "
          f"median/min/max ms over {args.frames} frames")
    cases = [
        ("shaded msaa=4", lambda: r.render_shaded([mesh], cam, msaa=4)),
        ("shaded msaa=0", lambda: r.render_shaded([mesh], cam, msaa=0)),
        ("shaded msaa=4 + part_ids + depth",
         lambda: r.render_shaded([mesh], cam, msaa=4, return_part_ids=True, return_depth=True)),
        ("mask", lambda: r.render_mask([mesh], cam)),
        ("toon (2x supersampled)", lambda: r.render_toon([mesh], cam)),
    ]
    for name, fn in cases:
        med, lo, hi = time_ms(fn, args.frames)
        print(f"{name:36s} {med:8.1f} {lo:8.1f} {hi:8.1f}")
        if name == "shaded msaa=4":
            print(f"{'  target <= 40 ms':36s} {'met' if med <= 40 else 'MISSED'}")


if __name__ == "__main__":
    main()
