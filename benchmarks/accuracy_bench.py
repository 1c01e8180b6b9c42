"""Accuracy on the shared turn-around benchmark (../shared/bench), written to docs/accuracy.md.

For each mesh, style and placement (with and without --jitter) it makes a case with toonbench,
takes the exact visual hull's held-out IoU (the ceiling for silhouettes alone), reconstructs with
`toonstudio reconstruct`, renders the masks with `toonstudio render --mode mask` and scores them.

    python benchmarks/accuracy_bench.py [--meshes spot,cow] [--styles fill] [--cases DIR] [--busy] [--no-write]

--busy keeps the other core spinning meanwhile (common.busy): only the reconstruct seconds change, and
the docs get a section of their own.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from common import (ACCURACY_TITLE, BENCH, MESHES, REPO, add_busy_option, busy, busy_heading, load_note,
                    measured_line, replace_section, run, toonbench)



def measure(case: Path, work: Path) -> dict:
    c = json.loads((case / "case.json").read_text())
    limit = json.loads(toonbench("limit", case))["heldout_mean_iou"]
    out, renders = work / "model", work / "renders"
    t = time.perf_counter()
    run(sys.executable, "-m", "toonstudio", "reconstruct", case / "project.json", "--out", out)
    seconds = time.perf_counter() - t
    angles = ",".join(str(a) for a in c["heldout"] + c["train"])
    run(sys.executable, "-m", "toonstudio", "render", out / "model.json", "--angles", angles,
        "--mode", "mask", "--out", renders)
    score = json.loads(toonbench("score", case, renders))
    return {"limit": limit, "heldout": score["heldout_mean_iou"], "train": score["train_mean_iou"],
            "seconds": seconds}


def cases(a) -> list[tuple]:
    """Every case of --meshes and --styles, without and with jitter, made if missing and measured: table rows."""
    root = Path(a.cases)
    rows = []
    for mesh in a.meshes.split(","):
        for style in a.styles.split(","):
            for jitter in (False, True):
                name = f"{mesh}-{style}{'-jitter' if jitter else ''}"
                case = root / name
                if not (case / "case.json").is_file():
                    toonbench("make-case", BENCH / "meshes" / MESHES[mesh], case, "--style", style,
                              *(["--jitter"] if jitter else []))
                r = measure(case, root / "work" / name)
                ok = r["heldout"] >= r["limit"] - 0.01 and r["train"] >= (0.985 if style == "lines" else 0.99)
                rows.append((mesh, style, "yes" if jitter else "no", r["limit"], r["heldout"],
                             r["heldout"] - r["limit"], r["train"], r["seconds"], "ok" if ok else "FAIL"))
                print(" ".join(str(x) if not isinstance(x, float) else f"{x:.4f}" for x in rows[-1]), flush=True)
    return rows


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--meshes", default=",".join(MESHES))
    p.add_argument("--styles", default="fill,lines,rgba")
    p.add_argument("--cases", default="/tmp/toonstudio-accuracy", help="where cases are made and kept")
    p.add_argument("--no-write", action="store_true", help="print only; leave docs/accuracy.md alone")
    add_busy_option(p)
    a = p.parse_args()
    with busy(a.busy):
        rows = cases(a)
        load = load_note()
    header = ("| mesh | style | jitter | hull limit (held-out) | model held-out | model - limit "
              "| model input angles | reconstruct s | target |\n|---|---|---|---|---|---|---|---|---|\n")
    table = header + "".join(
        f"| {m} | {s} | {j} | {l:.4f} | {h:.4f} | {d:+.4f} | {t:.4f} | {sec:.2f} | {ok} |\n"
        for m, s, j, l, h, d, t, sec, ok in rows)
    print(table)
    if not a.no_write:
        doc = REPO / "docs" / "accuracy.md"
        replace_section(doc, busy_heading("## Reconstruction from silhouettes", a.busy), (
            "\nMade by `python benchmarks/accuracy_bench.py`. Each case has 8 input views (0, 45, ... 315 degrees)\n"
            "and 8 held-out angles; IoU is against the true silhouettes in view 0's frame. The targets:\n"
            "held-out IoU at least the exact visual hull's minus 0.01; input-angle IoU at least 0.99\n"
            "(0.985 for line art).\n\n" + measured_line(load, a.busy) + "\n\n" + table),
            ACCURACY_TITLE)
        print(f"wrote {doc}")


if __name__ == "__main__":
    main()
