"""Calibration of drawings that disagree (issue 13) on the shared benchmark, written to docs/accuracy.md.

For each mesh and style (fill; line art with model-sheet jitter) a case is made with toonbench,
its angles off by up to --angles degrees and its axes by up to --axis px (view 0 exact), and
`toonstudio calibrate --write` is timed on a copy of its project. Reported per case: the largest
angle and axis error left (against case.json's `true_views`), the drawn pixels the views carve
from each other before and after, and the input-angle IoU (`reconstruct`, `render --mode mask`,
`toonbench score`) with the frames given, calibrated and true. Then the robust hull: spot with its
rear raised by 30 degrees in view 2 (`--odd-view`, the raised mesh made here with trimesh), every
view's input IoU with `hull_vote` 0 and 1 against the consistent case's.

    python benchmarks/calibration_bench.py [--meshes spot,cow] [--styles fill,lines] [--seeds 7,11,23]
                                           [--cases DIR] [--no-odd] [--busy] [--no-write] [--before DIR]

--busy keeps the other core spinning meanwhile (common.busy); the docs get a section of its own.
--before DIR: a checkout of the code before a change (`git archive COMMIT | tar -x -C DIR`); each
case is also calibrated (and its calibrated frames scored) with that code, just before this code,
so that before and after come from the same run and the same load; the table shows both. Times
are the command's wall and CPU (user + system) seconds.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import resource
import sys
import time
from pathlib import Path

import toonstudio  # noqa: F401 - before numpy: one BLAS thread, as the app runs (limit_blas_threads)
import numpy as np

from common import (ACCURACY_TITLE, BENCH, MESHES, REPO, add_busy_option, busy, busy_heading, load_note,
                    measured_line, replace_section, run, toonbench)

#: the issue's targets
ANGLE_DEG, AXIS_PX, IOU_GAP, SECONDS = 1.0, 1.5, 0.003, 20.0


def perturbed_case(root: Path, mesh: str, style: str, angles: float, axis: float, seed: int = 7) -> Path:
    """The case of `mesh` in `style` (lines: with jitter) with frames perturbed by toonbench's
    random numbers from `seed` (7 is toonbench's default), made once."""
    case = root / f"{mesh}-{style}{'' if seed == 7 else f'-s{seed}'}-a{angles:g}-x{axis:g}"
    if not (case / "case.json").is_file():
        toonbench("make-case", BENCH / "meshes" / MESHES[mesh], case, "--style", style,
                  *(["--jitter"] if style == "lines" else []),
                  "--perturb-angles", angles, "--perturb-axis", axis, "--seed", seed)
    return case


def with_views(case: Path, name: str, views: list[dict], settings: dict | None = None) -> Path:
    """A copy of the case's project beside it (same drawings) with these views and settings."""
    project = json.loads((case / "project.json").read_text())
    project["views"] = views
    if settings:
        project["settings"] = dict(project.get("settings", {}), **settings)
    path = case / name
    path.write_text(json.dumps(project, indent=1))
    return path


def input_ious(case: Path, project: Path, work: Path) -> dict[str, float]:
    """The model of `project` scored at the case's input angles, in view 0's frame: {angle: IoU}."""
    angles = json.loads((case / "case.json").read_text())["train"]
    run(sys.executable, "-m", "toonstudio", "reconstruct", project, "--out", work / "model")
    run(sys.executable, "-m", "toonstudio", "render", work / "model" / "model.json",
        "--angles", ",".join(str(a) for a in angles), "--mode", "mask", "--out", work / "renders")
    per_angle = json.loads(toonbench("score", case, work / "renders"))["per_angle"]
    return {a: per_angle[f"{a:.1f}"] for a in angles}


def errors(views: list[dict], true: list[dict]) -> tuple[float, float]:
    """The largest angle error (degrees, wrapped) and axis error (px) of views against true."""
    angle = max(abs((v["angle_deg"] - t["angle_deg"] + 180.0) % 360.0 - 180.0) for v, t in zip(views, true))
    axis = max(abs(v["axis_x"] - t["axis_x"]) for v, t in zip(views, true))
    return angle, axis


@contextlib.contextmanager
def code_of(checkout: Path | None):
    """While in the block, the commands run (`python -m toonstudio`) import toonstudio from
    `checkout` (None: as this process would): it is their PYTHONPATH and, since `-m` puts the
    working folder first, the working folder (paths given to them must be absolute)."""
    old, cwd = os.environ.get("PYTHONPATH"), os.getcwd()
    if checkout is not None:
        os.environ["PYTHONPATH"] = str(checkout)
        os.chdir(checkout)
    try:
        yield
    finally:
        if checkout is not None:
            os.chdir(cwd)
            if old is None:
                del os.environ["PYTHONPATH"]
            else:
                os.environ["PYTHONPATH"] = old


def calibrated(case: Path, work: Path, checkout: Path | None = None, name: str = "calibrated") -> dict:
    """`calibrate --write` (of `checkout`'s code) on a copy of the case's project, timed, and the
    calibrated frames scored: {seconds, cpu (user + system s), carved, err, calibrated (input IoU)}."""
    c = json.loads((case / "case.json").read_text())
    cal = with_views(case, f"project_{name}.json", json.loads((case / "project.json").read_text())["views"])
    with code_of(checkout):
        cpu = resource.getrusage(resource.RUSAGE_CHILDREN)
        t = time.perf_counter()
        out = run(sys.executable, "-m", "toonstudio", "calibrate", cal, "--write")
        seconds = time.perf_counter() - t
        now = resource.getrusage(resource.RUSAGE_CHILDREN)
        carved = [line for line in out.splitlines() if line.startswith("drawn pixels")]
        iou = float(np.mean(list(input_ious(case, cal, work / case.name / name).values())))
    return {"seconds": seconds, "cpu": now.ru_utime + now.ru_stime - cpu.ru_utime - cpu.ru_stime,
            "carved": carved[-1].split(": ", 1)[-1] if carved else "",
            "err": errors(json.loads(cal.read_text())["views"], c["true_views"]), "calibrated": iou}


def calibration_row(case: Path, work: Path, before: Path | None = None) -> dict:
    """The case's row: its given and true frames scored, calibrated by this code (and first by
    `before`'s, under "before", when given)."""
    c = json.loads((case / "case.json").read_text())
    given = json.loads((case / "project.json").read_text())["views"]
    row = {"case": case.name, "given_err": errors(given, c["true_views"])}
    if before is not None:
        row["before"] = calibrated(case, work, before, "calibrated_before")
    row.update(calibrated(case, work))
    true = with_views(case, "project_true.json", c["true_views"])
    for name, project in (("given", case / "project.json"), ("true", true)):
        row[name] = float(np.mean(list(input_ious(case, project, work / case.name / name).values())))
    for r in [row] + ([row["before"]] if before is not None else []):
        r["ok"] = (r["err"][0] <= ANGLE_DEG and r["err"][1] <= AXIS_PX and r["calibrated"] >= row["true"] - IOU_GAP
                   and r["seconds"] <= SECONDS)
    print(row, flush=True)
    return row


def calibration_table(rows: list[dict]) -> str:
    """The rows as a markdown table; with "before" rows, each calibrated value as before -> now."""
    cells = {"err": lambda x: f"**{x['err'][0]:.2f}°** / **{x['err'][1]:.2f} px**",
             "carved": lambda x: x["carved"],
             "iou": lambda x: f"{x['calibrated']:.4f}",
             "time": lambda x: f"{x['seconds']:.1f} ({x['cpu']:.1f})",
             "ok": lambda x: "ok" if x["ok"] else "FAIL"}

    def cell(r: dict, name: str) -> str:
        if "before" not in r:
            return cells[name](r)
        if name == "carved":                    # the given frames' share is the same
            return f"{r['carved']} (before: {r['before']['carved'].split(' -> ')[-1]})"
        return f"{cells[name](r['before'])} -> {cells[name](r)}"

    return ("| case | errors given: angle / axis | after calibrate | carved away before -> after "
            "| input IoU: given / calibrated / true frames | calibrate s (CPU s) | target |\n"
            "|---|---|---|---|---|---|---|\n" + "".join(
                f"| {r['case']} | {r['given_err'][0]:.2f}° / {r['given_err'][1]:.2f} px | {cell(r, 'err')} "
                f"| {cell(r, 'carved')} | {r['given']:.4f} / {cell(r, 'iou')} / {r['true']:.4f} | {cell(r, 'time')} "
                f"| {cell(r, 'ok')} |\n" for r in rows))


def raised_rear(path: Path, degrees: float = 30.0) -> Path:
    """Spot with its rear (mesh z > 0.3; the head is at -z, y up) turned up by `degrees` about
    a sideways axis through the hips: another pose for one view. Made once."""
    if not path.is_file():
        import trimesh

        mesh = trimesh.load(BENCH / "meshes" / MESHES["spot"], force="mesh", process=False)
        v = np.asarray(mesh.vertices, float).copy()
        a, z0 = math.radians(degrees), 0.3
        rear = v[:, 2] > z0
        dz, dy = v[rear, 2] - z0, v[rear, 1]
        v[rear, 2] = z0 + dz * math.cos(a) - dy * math.sin(a)
        v[rear, 1] = dz * math.sin(a) + dy * math.cos(a)
        trimesh.Trimesh(v, mesh.faces, process=False).export(path)
    return path


def odd_view_rows(root: Path, work: Path, odd: int = 2) -> list[tuple]:
    """(case, hull_vote, per-view input IoU) for spot consistent, and with view `odd` in another pose."""
    consistent = root / "spot-fill"
    if not (consistent / "case.json").is_file():
        toonbench("make-case", BENCH / "meshes" / MESHES["spot"], consistent)
    posed = root / f"spot-fill-odd{odd}"
    if not (posed / "case.json").is_file():
        toonbench("make-case", BENCH / "meshes" / MESHES["spot"], posed, "--odd-view",
                  f"{odd}={raised_rear(root / 'spot-rear-raised.obj')}")
    rows = []
    for case, vote in ((consistent, 0), (posed, 0), (posed, 1)):
        views = json.loads((case / "project.json").read_text())["views"]
        project = with_views(case, f"project_vote{vote}.json", views, {"hull_vote": vote})
        ious = input_ious(case, project, work / f"{case.name}-vote{vote}")
        rows.append((case.name, vote, list(ious.values())))
        print(rows[-1], flush=True)
    return rows


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--meshes", default="spot,cow")
    p.add_argument("--styles", default="fill,lines")
    p.add_argument("--angles", type=float, default=8.0, help="angles off by up to this many degrees (8)")
    p.add_argument("--axis", type=float, default=15.0, help="axes off by up to this many px (15)")
    p.add_argument("--seeds", default="7,11,23", help="toonbench seeds: one case of each mesh and style per seed")
    p.add_argument("--cases", default="/tmp/toonstudio-calibration", help="where cases are made and kept")
    p.add_argument("--no-odd", action="store_true", help="leave out the odd-view (robust hull) cases")
    p.add_argument("--no-write", action="store_true", help="print only; leave docs/accuracy.md alone")
    p.add_argument("--before", type=lambda d: Path(d).resolve(),
                   help="a checkout of the code before a change, run alternately with this one")
    p.add_argument("--before-label", help="what --before is, for the docs (its folder's name)")
    add_busy_option(p)
    a = p.parse_args()
    root = Path(a.cases).resolve()
    work = root / "work"
    with busy(a.busy):
        rows = [calibration_row(perturbed_case(root, mesh, style, a.angles, a.axis, int(seed)), work, a.before)
                for seed in a.seeds.split(",") for mesh in a.meshes.split(",") for style in a.styles.split(",")]
        load = load_note()
    odd = [] if a.no_odd else odd_view_rows(root, work)
    table = calibration_table(rows)
    before = "" if a.before is None else (
        f"Each calibrated value is before -> after: before is {a.before_label or a.before.name},\n"
        "run just before the code measured, case by case.\n\n")
    robust = ""
    if odd:
        base = odd[0][2]
        robust = ("\n| case | hull_vote | input IoU per view (0 .. 7) | worst other view - consistent |\n|---|---|---|---|\n"
                  + "".join(f"| {name} | {vote} | {' '.join(f'{x:.4f}' for x in ious)} | "
                            f"{min(x - b for k, (x, b) in enumerate(zip(ious, base)) if k != 2):+.4f} |\n"
                            for name, vote, ious in odd))
    print(table + robust)
    if not a.no_write:
        doc = REPO / "docs" / "accuracy.md"
        replace_section(doc, busy_heading("## Calibration of perturbed drawings (issue 13)", a.busy), (
            "\nMade by `python benchmarks/calibration_bench.py`: 8 views of 768 px, angles off by up to "
            f"{a.angles:g} degrees\nand axes by up to {a.axis:g} px (view 0 exact; toonbench seeds {a.seeds}), "
            "`toonstudio calibrate --write` with its\ndefaults (angles, axes, baselines and scales) timed as a "
            f"command. The targets: every angle within {ANGLE_DEG:g}\ndegree and every axis within {AXIS_PX:g} px, "
            f"the input IoU within {IOU_GAP:g} of the true frames', at most {SECONDS:g} s.\n"
            "Line art is drawn with model-sheet jitter.\n\n"
            + measured_line(load, a.busy) + "\n\n" + before + table
            + ("\nThe robust hull, spot with its rear raised by 30 degrees in view 2 (measured after the "
               "calibration,\nwithout the other core kept busy): the input IoU of every view against the true "
               "silhouettes\n(view 2's of the pose the others show).\n" + robust if robust else "")),
            ACCURACY_TITLE)
        print(f"wrote {doc}")


if __name__ == "__main__":
    main()
