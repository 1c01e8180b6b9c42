"""Mirror symmetry on the shared benchmark (issue 18), written to docs/accuracy.md.

For each symmetric mesh: 3 drawings (0, 45, 90 degrees) with and without symmetry against 8
drawings without (held-out IoU and reconstruct seconds); `auto` on the 8-view case as drawn and
with every angle turned by 30 degrees (the plane must then face 30); and `auto` on the bunny,
which is not symmetric and must be refused.

    python benchmarks/symmetry_bench.py [--meshes spot,cow] [--cases DIR] [--busy] [--no-write]
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from common import (ACCURACY_TITLE, BENCH, MESHES, REPO, add_busy_option, busy, busy_heading, load_note,
                    measured_line, replace_section, run, toonbench)


def case(root: Path, mesh: str, angles: str | None = None) -> Path:
    """The fill case of `mesh` with these drawing angles (default the benchmark's 8), made once."""
    path = root / (f"{mesh}-{angles.replace(',', '_')}" if angles else f"{mesh}-8")
    if not (path / "case.json").is_file():
        toonbench("make-case", BENCH / "meshes" / MESHES[mesh], path, *(["--angles", angles] if angles else []))
    return path


def turned(root: Path, source: Path, degrees: float) -> Path:
    """A copy of the case's project whose angles are all turned by `degrees`: the same drawings
    of a figure whose front now faces `degrees`."""
    path = root / f"{source.name}-turned{degrees:g}"
    path.mkdir(parents=True, exist_ok=True)
    project = json.loads((source / "project.json").read_text())
    for view in project["views"]:
        view["angle_deg"] += degrees
        view["image"] = str((source / view["image"]).resolve())
    project.setdefault("settings", {})["allow_outside_images"] = True
    (path / "project.json").write_text(json.dumps(project))
    return path


def reconstruct(project: Path, out: Path, symmetry: str) -> tuple[dict, float]:
    t = time.perf_counter()
    run(sys.executable, "-m", "toonstudio", "reconstruct", project, "--out", out, "--symmetry", symmetry)
    seconds = time.perf_counter() - t
    return json.loads((out / "report.json").read_text()), seconds


def held_out(case_dir: Path, work: Path, symmetry: str) -> tuple[float, float]:
    """(held-out IoU, reconstruct seconds) of the case reconstructed with this symmetry."""
    out = work / f"{case_dir.name}-{symmetry}"
    _, seconds = reconstruct(case_dir / "project.json", out / "model", symmetry)
    c = json.loads((case_dir / "case.json").read_text())
    run(sys.executable, "-m", "toonstudio", "render", out / "model" / "model.json", "--angles",
        ",".join(str(a) for a in c["heldout"]), "--mode", "mask", "--out", out / "renders")
    return json.loads(toonbench("score", case_dir, out / "renders"))["heldout_mean_iou"], seconds


def detected(project_dir: Path, work: Path) -> dict:
    report, _ = reconstruct(project_dir / "project.json", work / f"{project_dir.name}-auto", "auto")
    return report["symmetry"]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--meshes", default="spot,cow")
    p.add_argument("--cases", default="/tmp/toonstudio-symmetry", help="where cases are made and kept")
    p.add_argument("--no-write", action="store_true", help="print only; leave docs/accuracy.md alone")
    add_busy_option(p)
    a = p.parse_args()
    root, work = Path(a.cases), Path(a.cases) / "work"
    rows, auto = [], []
    with busy(a.busy):
        for mesh in a.meshes.split(","):
            three, eight = case(root, mesh, "0,45,90"), case(root, mesh)
            free3, t_free3 = held_out(three, work, "off")
            sym3, t_sym3 = held_out(three, work, "0" if mesh != "cow" else "90")
            free8, t_free8 = held_out(eight, work, "off")
            rows.append((mesh, free3, sym3, free8, sym3 - free8, t_free3, t_sym3, t_free8))
            print(rows[-1], flush=True)
            for project_dir, turn in ((eight, 0.0), (turned(root, eight, 30.0), 30.0)):
                auto.append((mesh, project_dir.name, f"{turn:+g}", detected(project_dir, work)))
                print(auto[-1], flush=True)
        bunny = case(root, "bunny")
        auto.append(("bunny (not symmetric)", bunny.name, "+0", detected(bunny, work)))
        print(auto[-1], flush=True)
        load = load_note()
    table = ("| mesh | 3 drawings | 3 drawings + symmetry | 8 drawings | symmetry - 8 | reconstruct s: 3 / 3 + symmetry / 8 |\n"
             "|---|---|---|---|---|---|\n" + "".join(
                 f"| {m} | {f3:.4f} | {s3:.4f} | {f8:.4f} | {d:+.4f} | {a3:.2f} / {b3:.2f} / {c8:.2f} |\n"
                 for m, f3, s3, f8, d, a3, b3, c8 in rows))
    found = ("| mesh | case | angles turned by | found (deg) | misfit | used |\n|---|---|---|---|---|---|\n" + "".join(
        f"| {m} | {name} | {turn} | {s['front_angle_deg']} | {s['misfit']} | {'yes' if s['used'] else 'no'} |\n"
        for m, name, turn, s in auto))
    print(table + "\n" + found)
    if not a.no_write:
        doc = REPO / "docs" / "accuracy.md"
        replace_section(doc, busy_heading("## Mirror symmetry", a.busy), (
            "\nMade by `python benchmarks/symmetry_bench.py`: held-out IoU (8 held-out angles) of 3 drawings\n"
            "(0, 45, 90) with and without `--symmetry` (spot's plane faces 0, cow's 90), against 8 drawings\n"
            "without; then `--symmetry auto` on the 8 drawings as drawn and with every angle turned by 30\n"
            "degrees, and on the bunny, which is not symmetric.\n\n"
            + measured_line(load, a.busy) + "\n\n" + table + "\n" + found), ACCURACY_TITLE)
        print(f"wrote {doc}")


if __name__ == "__main__":
    main()
