"""Refinement strokes (paper §3): accuracy on the shared benchmark and speed.

Accuracy (written to its own section of docs/accuracy.md): for each case, the reconstruction
alone; then the ground-truth silhouette's outline at one held-out angle drawn as contour strokes
(as an artist would draw the correct outline in a reprojected view), through `toonstudio
reconstruct` with the strokes in the project file; then `--correct`. Every model is rendered with
`toonstudio render --mode mask` and scored with toonbench.

Speed (written to its own section of docs/performance.md): a 200-point (600-row) and a 200-row
point-constraint solve on a 100 x 200 control net, a full contour stroke (match, solve, iterate) and
a multiview-curve stroke on the demo model, the model correction of an 8-view case, and what one
whole-outline contour stroke and 20 arcs of outlines add to a cold `toonstudio reconstruct` of spot
(with a bytecode cache, as an installed package has: common.bytecode_cache_env).

    python benchmarks/deform_bench.py [--meshes spot,cow] [--angle 22.5] [--cases DIR] [--busy] [--no-write]

--busy keeps the other core spinning meanwhile (common.busy) and writes a performance section of its
own (the accuracy section stays the quiet run's: the IoUs do not depend on the load).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import toonstudio  # noqa: F401 - before numpy: one BLAS thread, as the app runs (limit_blas_threads)
import numpy as np

from common import (ACCURACY_TITLE, BENCH, MESHES, REPO, add_busy_option, busy, busy_heading, bytecode_cache_env,
                    load_note, measured_line, replace_section, run, toonbench)



def score(case: Path, model_dir: Path, angles) -> dict:
    renders = model_dir.with_name(model_dir.name + "-renders")      # beside: an --out folder holds only its set
    run(sys.executable, "-m", "toonstudio", "render", model_dir / "model.json", "--angles",
        ",".join(str(a) for a in angles), "--mode", "mask", "--out", renders)
    return json.loads(toonbench("score", case, renders))


def reconstruct(project: Path, out: Path, *flags, env: dict | None = None) -> float:
    t = time.perf_counter()
    run(sys.executable, "-m", "toonstudio", "reconstruct", project, "--out", out, *flags, env=env)
    return time.perf_counter() - t


def outline_strokes(case: Path, angle: float, pieces: int = 1) -> list[dict]:
    """The case's true outline at `angle` as contour strokes (`capture_px` 48): each loop closed, or
    cut into `pieces` open arcs of equal length."""
    import cv2

    from toonstudio.refinement.apply import outline_loops

    mask = cv2.imread(str(case / "gt" / f"mask_{angle:.1f}.png"), cv2.IMREAD_GRAYSCALE) > 127
    strokes = []
    for k, loop in enumerate(outline_loops(mask)):
        n = len(loop)
        cuts = [loop] if pieces == 1 else [loop[j * n // pieces:(j + 1) * n // pieces + 1] for j in range(pieces)]
        for j, points in enumerate(cuts):
            strokes.append({"id": f"gt{angle:g}.{k}.{j}", "kind": "contour", "angle_deg": angle, "frame_of_view": 0,
                            "points": np.round(points, 3).tolist(), "closed": pieces == 1, "capture_px": 48})
    return strokes


def stroke_project(case: Path, strokes: list[dict], work: Path) -> Path:
    """A copy of the case's project with these strokes."""
    doc = json.loads((case / "project.json").read_text())
    doc["strokes"] = strokes
    for v in doc["views"]:                       # images stay where the case keeps them
        v["image"] = str((case / v["image"]).resolve())
        v["parts"] = {name: str((case / image).resolve()) for name, image in v.get("parts", {}).items()}
    doc.setdefault("settings", {})["allow_outside_images"] = True
    work.mkdir(parents=True, exist_ok=True)
    path = work / "project.json"
    path.write_text(json.dumps(doc))
    return path


def accuracy(meshes, angle: float, root: Path) -> list[dict]:
    rows = []
    for mesh in meshes:
        case = root / f"{mesh}-fill"
        if not (case / "case.json").is_file():
            toonbench("make-case", BENCH / "meshes" / MESHES[mesh], case, "--style", "fill")
        c = json.loads((case / "case.json").read_text())
        angles = c["heldout"] + c["train"]
        work = root / "deform" / mesh
        base_t = reconstruct(case / "project.json", work / "base")
        base = score(case, work / "base", angles)
        sp = stroke_project(case, outline_strokes(case, angle), work / "stroke")
        stroke_t = reconstruct(sp, work / "stroke" / "model")
        stroked = score(case, work / "stroke" / "model", angles)
        report = json.loads((work / "stroke" / "model" / "report.json").read_text())
        corr_t = reconstruct(case / "project.json", work / "correct", "--correct")
        corrected = score(case, work / "correct", angles)
        creport = json.loads((work / "correct" / "report.json").read_text())
        key = f"{angle:.1f}"
        others = [a for a in c["heldout"] if f"{a:.1f}" != key]
        loss = max(base["per_angle"][f"{a:.1f}"] - stroked["per_angle"][f"{a:.1f}"] for a in others)
        rows.append({
            "mesh": mesh, "angle": key,
            "base_at": base["per_angle"][key], "stroke_at": stroked["per_angle"][key],
            "other_loss": loss, "base_heldout": base["heldout_mean_iou"], "stroke_heldout": stroked["heldout_mean_iou"],
            "base_train": base["train_mean_iou"], "stroke_train": stroked["train_mean_iou"],
            "correct_train": corrected["train_mean_iou"], "correct_heldout": corrected["heldout_mean_iou"],
            "stroke_s": report["timings_s"].get("strokes", float("nan")),
            "correct_s": creport["timings_s"].get("correction", float("nan")),
            "base_s": base_t, "stroke_total_s": stroke_t, "correct_total_s": corr_t,
            "stroke_residual": [s["residual_px"] for s in report.get("strokes", [])],
        })
        print(json.dumps(rows[-1]), flush=True)
    return rows


def figure12(path: Path) -> dict:
    """The paper's Fig. 12 on the test's ball (tests/refinement/test_deform_contour.py): one contour stroke
    drawn outside the front view's outline adds an ear. Writes a before/after sheet (the front
    before, with the stroke in red, and after; 90 degrees before and after) to `path`; returns the
    stroke's report."""
    import cv2

    sys.path.insert(0, str(REPO / "tests" / "refinement"))
    from test_deform_contour import ball_model, ear_stroke

    from toonstudio.refinement.apply import apply_strokes
    from toonstudio.refinement.strokes import ContourStroke
    from toonstudio.render.model_views import ModelRenderer, camera_for, contact_sheet

    r = ModelRenderer()
    model = ball_model()
    points = ear_stroke(r.render(model, camera_for(model, 0.0), "mask") > 127)
    result = apply_strokes(model, [ContourStroke("ear", 0.0, 0, tuple(map(tuple, points)))])
    tiles = []
    for label, m, angle in (("front, stroke", model, 0.0), ("front, after", result.model, 0.0),
                            ("90 deg, before", model, 90.0), ("90 deg, after", result.model, 90.0)):
        img = np.ascontiguousarray(r.render(m, camera_for(m, angle), "toon"))
        if m is model and angle == 0.0:
            cv2.polylines(img, [np.round(points * 4).astype(np.int32)], False, (220, 30, 30, 255), 2,
                          cv2.LINE_AA, shift=2)
        tiles.append((label, img, False))
    sheet = contact_sheet(tiles, columns=4, tile_px=200)
    cv2.imwrite(str(path), cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_PNG_COMPRESSION, 9])
    return result.reports[0].to_dict()


def timed(fn, repeats: int):
    """(min, median) wall seconds of `repeats` calls, and the last result. The minimum is the
    figure to quote on shared cores; the median shows the spread."""
    times, out = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return float(np.min(times)), float(np.median(times)), out


def speed(root: Path) -> dict:
    from toonstudio.refinement.deform import SurfaceDeformer, move_points
    from toonstudio.refinement.apply import apply_strokes
    from toonstudio.refinement.strokes import ContourStroke, CurveStroke, Drawing, RefineSettings
    from toonstudio.nurbs import NurbsSurface
    from toonstudio.nurbs import knots as kn

    out = {}
    nu, nv = 100, 200
    th = np.arange(nu) / nu * 2 * np.pi
    z = np.linspace(0, 2, nv)
    P = np.stack([np.cos(th)[:, None].repeat(nv, 1), np.sin(th)[:, None].repeat(nv, 1), z[None].repeat(nu, 0)], -1)
    s = NurbsSurface(3, 3, kn.periodic_uniform(nu, 3), kn.clamped_uniform(nv, 3), P, periodic_u=True)
    rng = np.random.default_rng(0)
    d = SurfaceDeformer(s)
    for label, m in (("200 points (600 rows)", 200), ("200 rows (67 points)", 67)):
        u, v = rng.random(m), rng.random(m)
        targets = s.evaluate(u, v) + 0.01 * rng.normal(size=(m, 3))
        lo, med, (moved, _) = timed(lambda: move_points(s, u, v, targets, deformer=d), 30)
        out[label] = (lo, med, float(np.abs(moved.evaluate(u, v) - targets).max()))
    # a full contour stroke on the demo model: push the right outline out 6 px over 80 rows
    from toonstudio import pipeline
    from toonstudio.refinement.contour_deform import ModelContours
    from toonstudio.refinement.apply import correct_model
    from toonstudio.io.project import load_project
    from toonstudio.resources import sample_project

    project = load_project(sample_project())
    model = pipeline.run(pipeline.RebuildRequest(project, project.settings)).model
    f = model.views[0].frame
    mask = ModelContours(model).mask(f, model.views[0].width, model.views[0].height)
    rows = np.arange(150, 231)
    right = np.array([np.flatnonzero(mask[r])[-1] + 1.0 for r in rows])
    cols = right + 6 * np.sin(np.pi * (rows - rows[0]) / (rows[-1] - rows[0])) ** 2
    stroke = ContourStroke("b", 0.0, 0, tuple(zip(cols.tolist(), (rows + 0.5).tolist())))
    lo, med, res = timed(lambda: apply_strokes(model, [stroke], RefineSettings(hold_views=False)), 9)
    out["contour stroke on the demo model"] = (lo, med, res.reports[0].residual_px)
    out["demo control points"] = model.control_point_count
    # a multiview-curve stroke: the belly's front middle line 8 px out, drawn in views 0 and 2
    side = model.views[2]
    side_mask = ModelContours(model).mask(side.frame, side.width, side.height)
    rows = np.arange(270.0, 331.0, 2.0)
    front = np.array([np.flatnonzero(side_mask[int(r)])[0] - 8.0 for r in rows])   # y < 0 is the front
    curve = CurveStroke("belly", (Drawing(0.0, 0, tuple((f.axis_x, r + 0.5) for r in rows)),
                                  Drawing(side.frame.angle_deg, 2, tuple(zip(front.tolist(), (rows + 0.5).tolist())))))
    lo, med, res = timed(lambda: apply_strokes(model, [curve]), 5)
    out["curve stroke on the demo model"] = (lo, med, res.reports[0].residual_px)
    # the model correction of an 8-view case
    case = root / "spot-fill"
    if not (case / "case.json").is_file():
        toonbench("make-case", BENCH / "meshes" / MESHES["spot"], case, "--style", "fill")
    spot = load_project(case / "project.json")
    sils = [pipeline.view_silhouette(spot, i, spot.settings.gap_px)[0] for i in range(len(spot.views))]
    smodel = pipeline.run(pipeline.RebuildRequest(spot, spot.settings)).model
    lo, med, (_, rep) = timed(lambda: correct_model(smodel, sils), 3)
    out["--correct, 8 views (spot)"] = (lo, med, max(v["residual_px"] for v in rep["views"]))
    # strokes that scale (issue 19): cold `toonstudio reconstruct` runs of spot without strokes, with
    # the true outline at 22.5 degrees, and with 20 arcs (the outlines at 4 held-out angles in fifths)
    work = root / "deform" / "spot-strokes"
    projects = {"none": stroke_project(case, [], work / "none"),
                "one outline": stroke_project(case, outline_strokes(case, 22.5), work / "one"),
                "20 arcs": stroke_project(case, [s for a in ARC_ANGLES for s in outline_strokes(case, a, 5)],
                                          work / "arcs")}
    env = bytecode_cache_env(root / "pycache")
    for path in projects.values():                  # fills the bytecode cache
        reconstruct(path, path.parent / "model", env=env)
    walls: dict[str, list] = {k: [] for k in projects}
    for _ in range(5):
        for k, path in projects.items():
            walls[k].append(reconstruct(path, path.parent / "model", env=env))
    none = float(np.median(walls["none"]))
    out["cold reconstruct of spot"] = none
    for k in ("one outline", "20 arcs"):
        out[f"{k} added"] = float(np.median(walls[k])) - none
    return out


ARC_ANGLES = (22.5, 67.5, 157.5, 247.5)


LIMITS = ("What is left at the stroke's angle is mostly where the true outline has a notch inside one\n"
          "section's interval on its image row (between spot's hind legs, and between cheburashka's ears and\n"
          "head on the rows where the hull made one slice of them): moving a section's two ends cannot open a\n"
          "gap inside it. Where two parts overlap across such a gap instead, a closed stroke pulls their\n"
          "hidden ends back to their own runs of the row, which opened most of cheburashka's. The input\n"
          "angles lose 0.002 to 0.005 where the held-out outline cuts hull corners next to the drawings' own\n"
          "contact points.\n")


FIG12 = ("A contour stroke drawn outside the silhouette pulls the nearest outline out to it, which is how\n"
         "the paper adds an ear from a single front view (its Fig. 12). On a ball, one stroke up to 20 px\n"
         "outside the front outline pulls the outline onto it (residual {residual_px:.2f} px after {iterations}\n"
         "rounds); `test_a_stroke_outside_the_silhouette_pulls_the_outline_out_to_it` checks on GL renders\n"
         "that the outline is within 1.5 px of the stroke there, and moves by 1 px at most at 90 degrees.\n\n"
         "![front before with the stroke, front after, 90 degrees before and after](fig12_contour_stroke.png)\n\n"
         "The ear has a notch at its upper end (a crease in the outline and the tone, where the stroke's\n"
         "matches begin): it came with the contour strokes' membrane energy (30f43a7, issue 14.1; the\n"
         "figure before it was smooth, with residual 0.49 px against 0.52 px), whose displacement bends\n"
         "sharply at the edge of what a stroke pulls. A thin-plate energy instead (alpha 2 to 30) takes the\n"
         "notch away and keeps the sample's stroke after an 11 px axis move smooth (roughness 4.8 to 16 px\n"
         "against membrane's 10.3; under 12 from alpha 6), but a lightly drawn part of a stroke then pulls (alpha 4 to 10)\n"
         "0.89 to 0.93 as far as a firm one (membrane: 0.80; tests/refinement/test_stroke_pressure.py asks\n"
         "under 0.85): not mended yet.\n")


CURVE_NOTE = ("\nThe curve stroke took 797 to 827 ms (best of 5, 2 runs alternating with the new code, 2026-12-14)\n"
              "before: the 3D curve's Levenberg-Marquardt built a NurbsCurve per evaluation (now one basis call\n"
              "gives the curve and its tangent), the surface prior's outside test reduced (n, 2) arrays along n,\n"
              "closest_points ran every point through all 12 Newton steps (now a point stops once converged:\n"
              "118 -> 45 ms for the body's 400 targets), and basis derivatives looped over the span's functions\n"
              "(A2.3; now eq. 2.9 vectorised). It takes 580 to 605 ms after. What is left: the 3D curve's 3 runs\n"
              "(48 to 90 steps each; it creeps at about 1 % a step), the surface prior, and the closest points.\n"
              "The stroke's end residual moved from 0.52 to 0.07 px across these changes, which alter only the\n"
              "last bits of the arithmetic: its rounds are sensitive to them.\n")


def correct_note(rows) -> str:
    """Why `--correct` is (not) the default, from the measured rows."""
    gain = [r["correct_train"] - r["base_train"] for r in rows]
    held = [r["correct_heldout"] - r["base_heldout"] for r in rows]
    return (f"`--correct` (the paper's model correction, Fig. 11) changes the input-angle IoU by "
            f"{min(gain):+.4f} to {max(gain):+.4f} and the held-out mean by {min(held):+.4f} to {max(held):+.4f}, "
            f"from input-angle IoUs of {min(r['base_train'] for r in rows):.4f} and up without it, for "
            f"{min(r['correct_s'] for r in rows):.1f} to {max(r['correct_s'] for r in rows):.1f} s more per rebuild. "
            "The lofted sections already project onto the drawings to well under a pixel, so the correction "
            "has little left to do: it stays off by default (`settings.correct` or `--correct` turn it on, "
            "e.g. for drawings whose silhouettes the hull cannot reach).\n")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--meshes", default="spot,cow")
    p.add_argument("--angle", type=float, default=22.5, help="the held-out angle the outline is drawn at")
    p.add_argument("--cases", default="/tmp/toonstudio-accuracy", help="where cases are made and kept")
    p.add_argument("--no-write", action="store_true", help="print only; leave the docs alone")
    p.add_argument("--skip-accuracy", action="store_true")
    add_busy_option(p)
    a = p.parse_args()
    with busy(a.busy):
        sp = speed(Path(a.cases))
        for k, v in sp.items():
            print(k, v)
        rows = [] if a.skip_accuracy else accuracy(a.meshes.split(","), a.angle, Path(a.cases))
        load = load_note()
    when = measured_line(load, a.busy)
    if not a.skip_accuracy:
        table = ("| mesh | angle | hull IoU there | with the outline stroke | worst loss at the other held-out "
                 "angles | held-out mean: hull / stroke / --correct | input angles: hull / stroke / --correct "
                 "| strokes s | --correct s |\n|---|---|---|---|---|---|---|---|---|\n")
        for r in rows:
            table += (f"| {r['mesh']} | {r['angle']} | {r['base_at']:.4f} | {r['stroke_at']:.4f} | "
                      f"{r['other_loss']:+.4f} | {r['base_heldout']:.4f} / {r['stroke_heldout']:.4f} / "
                      f"{r['correct_heldout']:.4f} | {r['base_train']:.4f} / {r['stroke_train']:.4f} / "
                      f"{r['correct_train']:.4f} | {r['stroke_s']:.2f} | {r['correct_s']:.2f} |\n")
        print(table)
    if not a.no_write:
        if not (a.skip_accuracy or a.busy):      # IoUs do not depend on the load: one section, the quiet run's
            fig = figure12(REPO / "docs" / "fig12_contour_stroke.png")
            body = (
                "Made by `python benchmarks/deform_bench.py`. Each case (toonbench, `--style fill`, 8 input views)\n"
                f"is reconstructed alone; then with the true silhouette's outline at {a.angle:g} degrees (held out)\n"
                "drawn as closed contour strokes in the project file (`capture_px` 48), as an artist would draw\n"
                "the correct outline in a reprojected view; then with `--correct`. Masks by `toonstudio render`,\n"
                "scores by `toonbench score`. Targets: the stroke's angle rises to >= 0.98; no other held-out\n"
                "angle loses more than 0.005; with `--correct` the input angles reach >= 0.995.\n\n"
                f"{when}\n\n" + table + "\n" + LIMITS + "\n" + correct_note(rows) + "\n" + FIG12.format(**fig))
            replace_section(REPO / "docs" / "accuracy.md", busy_heading("## Refinement strokes (paper §3)", a.busy), body,
                            ACCURACY_TITLE)
        ms = lambda k: f"{sp[k][0] * 1e3:.1f} ms (median {sp[k][1] * 1e3:.1f})"      # noqa: E731
        perf = (
            "Made by `python benchmarks/deform_bench.py`: best of repeated runs (the cores are shared; the\n"
            "median shows the spread), warm caches.\n\n"
            f"{when}\n\n| what | time | target |\n|---|---|---|\n"
            f"| point constraints, 200 points (600 rows), 100 x 200 net | {ms('200 points (600 rows)')} | <= 10 ms |\n"
            f"| point constraints, 200 rows, 100 x 200 net | {ms('200 rows (67 points)')} | <= 10 ms |\n"
            f"| a contour stroke on the demo model ({sp['demo control points']} control points; match, solve, "
            f"iterate) | {ms('contour stroke on the demo model')} | <= 150 ms |\n"
            f"| a multiview-curve stroke on the demo model (the belly's middle line 8 px out, drawn in 2 views: "
            f"the 3D curve, closest points, solves) | {ms('curve stroke on the demo model')} | |\n"
            f"| the model correction of an 8-view case (spot) | {sp['--correct, 8 views (spot)'][0]:.2f} s "
            f"(median {sp['--correct, 8 views (spot)'][1]:.2f}) | <= 3 s |\n"
            f"| spot: one whole-outline contour stroke (the true outline at 22.5 degrees), added to a cold "
            f"`toonstudio reconstruct` ({sp['cold reconstruct of spot']:.2f} s without strokes; medians of 5) | "
            f"{sp['one outline added']:.2f} s | <= 0.5 s |\n"
            f"| spot: 20 arcs (the outlines at {', '.join(f'{a:g}' for a in ARC_ANGLES)} degrees, each in fifths), "
            f"added to it | {sp['20 arcs added']:.2f} s | <= 2 s |\n")
        perf += CURVE_NOTE
        if not a.skip_accuracy:
            perf += ("\nIn a cold `toonstudio reconstruct --correct` process the correction stage took "
                     + ", ".join(f"{r['correct_s']:.2f} s ({r['mesh']})" for r in rows) + ".\n")
        replace_section(REPO / "docs" / "performance.md", busy_heading("## Refinement strokes", a.busy), perf,
                        "# Performance")
        print("wrote the docs' sections")


if __name__ == "__main__":
    main()
