"""Silhouette and visual-hull benchmark (paper §2) on an 8-view 768x768 toonbench case.

Run: python benchmarks/hull_bench.py [--mesh spot] [--style fill] [--repeats 7] [--case DIR] [--busy]
Makes the case in a temporary folder with ../shared/bench/toonbench.py (unless --case is given),
then times image loading, silhouettes, the exact hull (all slices) and hull_mask rasters, and
checks the hull against the benchmark's exact-hull IoU at the held-out angles. --busy keeps the
other core spinning while timing (common.busy).
"""
from __future__ import annotations

import argparse
import importlib.util
import json
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import toonstudio  # noqa: F401 - before numpy: one BLAS thread, as the app runs (limit_blas_threads)
import numpy as np

from common import BENCH, REPO, add_busy_option, busy, load_note

sys.path.insert(0, str(REPO))

from toonstudio.core.frame import ViewFrame  # noqa: E402
from toonstudio.reconstruction.hull import compute_hull, hull_mask  # noqa: E402
from toonstudio.reconstruction.images import load_image  # noqa: E402
from toonstudio.reconstruction.silhouette import silhouette_mask  # noqa: E402


def time_ms(fn, repeats):
    out = fn()  # warm-up
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        ts.append((time.perf_counter() - t) * 1000)
    return out, statistics.median(ts), min(ts)


def iou(a, b):
    a, b = a > 127, b > 127
    u = np.logical_or(a, b).sum()
    return 1.0 if u == 0 else float(np.logical_and(a, b).sum() / u)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--mesh", default="spot")
    ap.add_argument("--style", default="fill", choices=["fill", "lines", "rgba"])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--case", help="an existing case folder (else one is made)")
    ap.add_argument("--no-check", action="store_true", help="skip the comparison with toonbench's hull")
    add_busy_option(ap)
    args = ap.parse_args(argv)
    tmp = None
    if args.case:
        case = Path(args.case)
    else:
        tmp = tempfile.TemporaryDirectory()
        case = Path(tmp.name) / "case"
        subprocess.run([sys.executable, str(BENCH / "toonbench.py"), "make-case",
                        str(BENCH / "meshes" / f"{args.mesh}.obj"), str(case), "--style", args.style],
                       check=True, capture_output=True)
    proj = json.loads((case / "project.json").read_text())
    frames = [ViewFrame.from_view(v) for v in proj["views"]]
    paths = [case / v["image"] for v in proj["views"]]

    with busy(args.busy):
        print(f"machine: {platform.processor() or platform.machine()}, {platform.system()} {platform.release()}, "
              f"python {platform.python_version()}, numpy {np.__version__}")
        images, load_med, load_min = time_ms(lambda: [load_image(p) for p in paths], args.repeats)
        h, w = images[0].shape[:2]
        print(f"case: {args.case or args.mesh + ' ' + args.style}, {len(paths)} views {w}x{h}; "
              f"median / min ms over {args.repeats} runs")
        print(f"{'load images':28s} {load_med:8.1f} {load_min:8.1f}")
        sils, med, lo = time_ms(lambda: [silhouette_mask(im) for im in images], args.repeats)
        print(f"{'silhouettes':28s} {med:8.1f} {lo:8.1f}")
        hull, med, lo = time_ms(lambda: compute_hull(sils, frames), args.repeats)
        print(f"{'hull (all slices)':28s} {med:8.1f} {lo:8.1f}   {len(hull.heights)} slices, "
              f"{hull.n_polygons} convex polygons")
        angles = [22.5, 30, 67.5, 120, 157.5, 200, 247.5, 292.5]
        masks, med, lo = time_ms(lambda: {a: hull_mask(hull, frames[0], a, w, h) for a in angles}, args.repeats)
        print(f"{'hull_mask (8 angles)':28s} {med:8.1f} {lo:8.1f}")
        f0 = frames[0]
        dz = 1.0 / f0.scale
        step_hull, med, lo = time_ms(lambda: compute_hull(sils, frames, heights=4 * dz), args.repeats)
        print(f"{'hull (every 4th row)':28s} {med:8.1f} {lo:8.1f}   {len(step_hull.heights)} slices")
        _, med, lo = time_ms(lambda: compute_hull(sils, frames, heights=hull.heights, subpixel_sigma=3.0), args.repeats)
        print(f"{'hull, sub-pixel runs (sigma 3)':28s} {med:8.1f} {lo:8.1f}   the pipeline's default")
        print(f"load average {load_note()} at the end" + (", the other core kept busy" if args.busy else ""))

    if not args.no_check and (BENCH / "toonbench.py").exists() and (case / "case.json").exists():
        spec = importlib.util.spec_from_file_location("toonbench", BENCH / "toonbench.py")
        tb = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(tb)
        info = json.loads((case / "case.json").read_text())
        t = time.perf_counter()
        ref = tb.exact_hull_masks(str(case), info["heldout"])
        ref_ms = (time.perf_counter() - t) * 1000
        ours = {a: hull_mask(hull, f0, a, w, h) for a in info["heldout"]}
        gt = {a: tb.gt(str(case), a) for a in info["heldout"]}
        d = max(abs(iou(ours[a], gt[a]) - iou(ref[a], gt[a])) for a in info["heldout"])
        agree = min(iou(ours[a], ref[a]) for a in info["heldout"])
        held = np.mean([iou(ours[a], gt[a]) for a in info["heldout"]])
        print(f"held-out IoU {held:.4f}; max |IoU - toonbench limit| {d:.5f}; "
              f"min IoU vs toonbench's hull masks {agree:.5f} (toonbench itself: {ref_ms:.0f} ms)")
    if tmp is not None:
        tmp.cleanup()


if __name__ == "__main__":
    main()
