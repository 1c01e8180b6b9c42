"""Benchmark NurbsSurface.evaluate_grid against geomdl and scipy.

Surface: bicubic, 100 x 60 control points, periodic in u, evaluated on a
256 x 256 parameter grid.  Prints the timings and ratios; with
``--write-docs`` it also replaces the section "## NURBS kernel (evaluate_grid)"
of docs/performance.md (other sections are kept).

    python benchmarks/nurbs_bench.py [--busy] [--write-docs]

--busy keeps the other core spinning meanwhile (common.busy); its docs section is its own.
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import time
from pathlib import Path

import toonstudio  # noqa: F401 - before numpy: one BLAS thread, as the app runs (limit_blas_threads)
import numpy as np
from scipy.interpolate import BSpline, NdBSpline

from common import add_busy_option, busy, busy_heading, cpu_name, load_note, replace_section
from toonstudio.nurbs import NurbsSurface, knots as kn

NU, NV, DEG, GRID = 100, 60, 3, 256
GEOMDL_GRID = 32                    # geomdl is timed on 32 x 32 points and scaled by point count
HEADING = "## NURBS kernel (evaluate_grid)"
DOC = Path(__file__).resolve().parents[1] / "docs" / "performance.md"


def best_of(fn, repeat):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return min(times), float(np.median(times)), out


def make_surface(rng):
    a = 2 * np.pi * np.arange(NU) / NU
    z = np.linspace(0, 2, NV)
    r = 1 + 0.2 * np.sin(3 * a)[:, None] * np.cos(2 * z)[None] + 0.02 * rng.random((NU, NV))
    P = np.stack([r * np.cos(a)[:, None], r * np.sin(a)[:, None], np.broadcast_to(z, (NU, NV))], axis=-1)
    return P, kn.periodic_uniform(NU, DEG), kn.clamped_uniform(NV, DEG)


def bench():
    rng = np.random.default_rng(0)
    P, ku, kv = make_surface(rng)
    us = np.arange(GRID) / GRID                  # periodic direction: [0, 1)
    vs = np.linspace(0.0, 1.0, GRID)
    res = {}

    # toonstudio: cold = fresh surface (empty basis cache), cached = repeated calls
    fresh = lambda: NurbsSurface(DEG, DEG, ku, kv, P, periodic_u=True)
    surfaces = [fresh() for _ in range(20)]
    it = iter(surfaces)
    res["ts_cold"], res["ts_cold_med"], _ = best_of(lambda: next(it).evaluate_grid(us, vs), 20)
    s = surfaces[0]
    res["ts_cached"], res["ts_cached_med"], ours = best_of(lambda: s.evaluate_grid(us, vs), 200)
    W = 0.5 + rng.random((NU, NV))
    sr = NurbsSurface(DEG, DEG, ku, kv, P, W, periodic_u=True)
    sr.evaluate_grid(us, vs)
    res["ts_rational"], res["ts_rational_med"], _ = best_of(lambda: sr.evaluate_grid(us, vs), 200)

    # the same spline as an ordinary unclamped B-spline over the wrapped control net
    Pw = P[np.arange(NU + DEG) % NU]

    # scipy: sparse design matrices (cold) and the two products alone (cached)
    def scipy_products(Bu, Bv):
        t = (Bu @ Pw.reshape(NU + DEG, -1)).reshape(GRID, NV, 3)
        t = Bv @ t.transpose(1, 0, 2).reshape(NV, -1)
        return np.ascontiguousarray(t.reshape(GRID, GRID, 3).transpose(1, 0, 2))

    design = lambda: (BSpline.design_matrix(us, ku, DEG), BSpline.design_matrix(vs, kv, DEG))
    res["sp_cold"], res["sp_cold_med"], _ = best_of(lambda: scipy_products(*design()), 20)
    Bu, Bv = design()
    res["sp_cached"], res["sp_cached_med"], theirs = best_of(lambda: scipy_products(Bu, Bv), 100)
    res["sp_diff"] = float(np.abs(theirs - ours).max())
    nd = NdBSpline((ku, kv), Pw, (DEG, DEG))
    xi = np.stack(np.meshgrid(us, vs, indexing="ij"), -1).reshape(-1, 2)
    res["nd"], res["nd_med"], nd_out = best_of(lambda: nd(xi), 3)
    res["nd_diff"] = float(np.abs(nd_out.reshape(GRID, GRID, 3) - ours).max())

    # geomdl (pure Python): a 32 x 32 sub-grid, scaled by the number of points
    from geomdl import BSpline as GBSpline

    g = GBSpline.Surface(normalize_kv=False)
    g.degree_u = g.degree_v = DEG
    g.ctrlpts_size_u, g.ctrlpts_size_v = NU + DEG, NV
    g.ctrlpts = Pw.reshape(-1, 3).tolist()
    g.knotvector_u, g.knotvector_v = ku.tolist(), kv.tolist()
    step = GRID // GEOMDL_GRID
    sub = [(float(a), float(b)) for a in us[::step] for b in vs[::step]]
    t = time.perf_counter()
    gpts = np.array(g.evaluate_list(sub))
    res["geomdl_sub"] = time.perf_counter() - t
    res["geomdl"] = res["geomdl_sub"] * (GRID / GEOMDL_GRID) ** 2
    res["geomdl_diff"] = float(np.abs(gpts - ours[::step, ::step].reshape(-1, 3)).max())
    return res


def report(res, heading, load):
    ms = lambda x: f"{1e3 * x:.2f} ms"
    lines = [
        heading,
        "",
        f"Bicubic surface, {NU} x {NV} control points, periodic in u, non-rational, evaluated on a "
        f"{GRID} x {GRID} grid (`benchmarks/nurbs_bench.py`).  Best of repeated runs (median in brackets).",
        "",
        f"- Machine: `nproc` = {os.cpu_count()}, CPU: {cpu_name()}; numpy {np.__version__}",
        f"- Date: {dt.date.today().isoformat()}; load average {load} at the end",
        "",
        "| implementation | time | ratio vs toonstudio cached |",
        "| --- | --- | --- |",
        f"| toonstudio cached (basis matrices cached) | {ms(res['ts_cached'])} ({ms(res['ts_cached_med'])}) | 1 |",
        f"| toonstudio cold (first call, builds both basis matrices) | {ms(res['ts_cold'])} ({ms(res['ts_cold_med'])}) "
        f"| {res['ts_cold'] / res['ts_cached']:.1f} |",
        f"| toonstudio cached, rational (random weights) | {ms(res['ts_rational'])} ({ms(res['ts_rational_med'])}) "
        f"| {res['ts_rational'] / res['ts_cached']:.1f} |",
        f"| scipy cached (sparse `BSpline.design_matrix` products only) | {ms(res['sp_cached'])} ({ms(res['sp_cached_med'])}) "
        f"| {res['sp_cached'] / res['ts_cached']:.1f} |",
        f"| scipy cold (design matrices + products) | {ms(res['sp_cold'])} ({ms(res['sp_cold_med'])}) "
        f"| {res['sp_cold'] / res['ts_cached']:.1f} |",
        f"| scipy `NdBSpline` on the 65536 points | {ms(res['nd'])} | {res['nd'] / res['ts_cached']:.0f} |",
        f"| geomdl 5 `evaluate_list` (extrapolated) | {res['geomdl']:.2f} s | {res['geomdl'] / res['ts_cached']:.0f} |",
        "",
        f"geomdl was timed on a {GEOMDL_GRID} x {GEOMDL_GRID} sub-grid ({1e3 * res['geomdl_sub']:.0f} ms) and scaled "
        f"linearly by the point count (x{(GRID // GEOMDL_GRID) ** 2}); its cost per point is independent of the grid.  "
        f"Cold vs cold: scipy / toonstudio = {res['sp_cold'] / res['ts_cold']:.2f}.  Max differences to "
        f"toonstudio: scipy {res['sp_diff']:.1e}, NdBSpline {res['nd_diff']:.1e}, geomdl {res['geomdl_diff']:.1e}.",
        "",
        "Targets: cached <= 5 ms; >= 100x faster than geomdl; no slower than scipy.",
        "",
    ]
    return "\n".join(lines)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write-docs", action="store_true", help=f"update {DOC.name}")
    add_busy_option(parser)
    args = parser.parse_args()
    with busy(args.busy):
        res = bench()
        load = load_note()
    section = report(res, busy_heading(HEADING, args.busy), load)
    print(section)
    if args.write_docs:
        replace_section(DOC, busy_heading(HEADING, args.busy), section.split("\n", 1)[1], "# Performance")
        print(f"wrote {DOC}")


if __name__ == "__main__":
    main()
