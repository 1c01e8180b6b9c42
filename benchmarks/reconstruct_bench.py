"""Speed and memory of `toonstudio reconstruct` on 8-view 768 x 768 cases of the shared benchmark.

Runs the real command in a fresh process per repeat and reports wall time (process start to exit,
imports included), the pipeline's own stage times from report.json, and peak resident memory.
Targets: <= 2 s wall, <= 1.5 GB peak, hull stage <= 0.3 s.

    python benchmarks/reconstruct_bench.py [--repeats 5] [--busy] [--write-docs]

--busy keeps the other core spinning for the benchmark's duration (common.busy), as another
program would; its docs section is a separate one.
"""
from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from datetime import date
from pathlib import Path

from common import REPO, add_busy_option, busy, busy_heading, cpu_name, load_note, make_spot_case, replace_section

SECTION = "## Reconstruction (`toonstudio reconstruct`)"


def one_run(case: Path, out: Path) -> tuple[float, dict, float]:
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    t = time.perf_counter()
    subprocess.run([sys.executable, "-m", "toonstudio", "reconstruct", case / "project.json", "--out", out],
                   check=True, capture_output=True)
    wall = time.perf_counter() - t
    peak_mb = max(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, before) / 1024
    return wall, json.loads((out / "report.json").read_text()), peak_mb


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=5)
    add_busy_option(p)
    p.add_argument("--write-docs", action="store_true")
    a = p.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for style in ("fill", "lines"):
            case = make_spot_case(Path(tmp), style)
            with busy(a.busy):
                runs = [one_run(case, Path(tmp) / f"out-{style}") for _ in range(a.repeats)]
                load = load_note()
            walls = [w for w, _, _ in runs]
            stages = {k: statistics.median(r["timings_s"][k] for _, r, _ in runs) for k in runs[0][1]["timings_s"]}
            peak = max(m for _, _, m in runs)
            rows.append((style, statistics.median(walls), min(walls), stages, peak))
            print(f"{style}: wall median {rows[-1][1]:.2f} s (min {rows[-1][2]:.2f}), peak {peak:.0f} MB, "
                  f"stages {json.dumps({k: round(v, 3) for k, v in stages.items()})}", flush=True)
    if a.write_docs:
        cpu = cpu_name()
        stage_names = list(rows[0][3])
        table = ("| case | wall median (min) | peak memory | " + " | ".join(stage_names) + " |\n"
                 + "|---" * (3 + len(stage_names)) + "|\n"
                 + "".join(f"| spot {s}, 8 x 768^2, jitter | {w:.2f} s ({m:.2f}) | {pk:.0f} MB | "
                           + " | ".join(f"{st[k]:.3f}" for k in stage_names) + " |\n"
                           for s, w, m, st, pk in rows))
        flag = " --busy" if a.busy else ""
        body = (f"\nMeasured {date.today().isoformat()} on {cpu} (2 cores, shared; load average {load} "
                f"at the end of the runs{', the other core kept busy' if a.busy else ''}), with "
                f"`python benchmarks/reconstruct_bench.py --repeats {a.repeats}{flag}`. Wall time is the whole command in "
                "a fresh process (imports, silhouettes, hull, sections, parts, report, and writing model.json, "
                "model.glb, model.obj, report.json); stage columns are the pipeline's own seconds. "
                "Targets: <= 2 s wall, <= 1.5 GB, hull <= 0.3 s.\n\n" + table)
        replace_section(REPO / "docs" / "performance.md", busy_heading(SECTION, a.busy), body, "# Performance")
        print("updated docs/performance.md")


if __name__ == "__main__":
    main()
