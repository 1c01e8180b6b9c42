"""Parts and limbs (issue 12) on characters made of primitives (benchmarks/figures.py): arms
hanging beside the body and touching it at the waist, and arms held out sideways.

For each figure, 8 views of 768 px (`toonbench.py make-case --up z`), reconstructed cold by the
CLI with the limbs found (the default), without (`settings.limbs` "off"), and from part drawings
(`--parts-dir`, one drawing a part and view); each scored at the held-out and the input angles
(`toonbench.py score`), by its surface normals (`normals.py`), its part count and the seconds
the reconstruction took; then the true outline at the held-out angle where the figure alone
scores worst, as a contour stroke (benchmarks/deform_bench.py), and that angle's IoU.

    python benchmarks/parts_bench.py [--cases DIR] [--busy]
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

from common import BENCH, add_busy_option, busy, run, toonbench
from deform_bench import outline_strokes, reconstruct, score, stroke_project
from figures import write_figures


def settings_project(case: Path, work: Path, **settings) -> Path:
    """A copy of the case's project with these reconstruction settings."""
    path = stroke_project(case, [], work)
    doc = json.loads(path.read_text())
    doc["settings"].update(settings)
    path.write_text(json.dumps(doc))
    return path


def normals(case: Path, mesh: Path, model: Path) -> dict:
    return json.loads(run(sys.executable, BENCH / "normals.py", case, mesh, model / "model.obj", "--up", "z"))


def measure(case: Path, mesh: Path, project: Path, out: Path) -> dict:
    c = json.loads((case / "case.json").read_text())
    seconds = reconstruct(project, out)
    s = score(case, out, c["heldout"] + c["train"])
    n = normals(case, mesh, out)
    parts = json.loads((out / "model.json").read_text())["parts"]
    return {"heldout": s["heldout_mean_iou"], "input": s["train_mean_iou"], "per_angle": s["per_angle"],
            "normals_deg": n["mean_deg"], "creases": n["creases"], "creases_true": n["creases_true"],
            "parts": len(parts), "names": [p["name"] for p in parts], "seconds": seconds}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default=str(Path(tempfile.gettempdir()) / "toonstudio-bench-cases" / "figures"))
    add_busy_option(ap)
    a = ap.parse_args()
    root = Path(a.cases)
    figures = write_figures(root / "meshes")
    rows = []
    with busy(a.busy):
        for name, (mesh, parts_dir) in figures.items():
            case, drawn = root / name, root / f"{name}-parts"
            for out, extra in ((case, []), (drawn, ["--parts-dir", parts_dir])):
                if not (out / "case.json").is_file():
                    toonbench("make-case", mesh, out, "--up", "z", "--style", "fill", *extra)
            work = root / "work" / name
            runs = {"limbs found": measure(case, mesh, settings_project(case, work / "auto"), work / "auto" / "model"),
                    "limbs off": measure(case, mesh, settings_project(case, work / "off", limbs="off"),
                                         work / "off" / "model"),
                    "part drawings": measure(drawn, mesh, settings_project(drawn, work / "drawn"),
                                             work / "drawn" / "model")}
            c = json.loads((case / "case.json").read_text())
            worst = min(c["heldout"], key=lambda t: runs["limbs off"]["per_angle"][f"{t:.1f}"])
            stroked = stroke_project(case, outline_strokes(case, worst), work / "stroke")
            reconstruct(stroked, work / "stroke" / "model")
            at = score(case, work / "stroke" / "model", c["heldout"] + c["train"])["per_angle"][f"{worst:.1f}"]
            for label, r in runs.items():
                rows.append((name, label, r))
                print(f"{name:9s} {label:14s} held-out {r['heldout']:.4f}  input {r['input']:.4f}  normals "
                      f"{r['normals_deg']:5.2f} deg  creases {r['creases']:.3f} (true {r['creases_true']:.3f})  "
                      f"parts {r['parts']:2d}  {r['seconds']:.1f} s", flush=True)
            print(f"{name:9s} true outline at {worst:g} deg as a contour stroke (limbs found): "
                  f"{runs['limbs found']['per_angle'][f'{worst:.1f}']:.4f} -> {at:.4f}", flush=True)


if __name__ == "__main__":
    main()
