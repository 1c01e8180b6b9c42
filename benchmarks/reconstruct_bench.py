"""Speed and memory of a cold `toonstudio reconstruct` on 8-view 768 x 768 cases of the shared benchmark.

Runs the real command in a fresh process per repeat and reports its wall time (process start to
exit, imports included), its CPU time (user + system: what the other jobs on a shared machine do
not change), its peak resident memory, and the pipeline's own stage times from report.json.
Targets (issue 19): <= 1.5 s wall quiet, <= 2.2 s with the other core busy, under 400 MB.

    python benchmarks/reconstruct_bench.py [--repeats 5] [--busy] [--against REV] [--write-docs]

The command runs this checkout (PYTHONPATH), with a bytecode cache as an installed package has
one: PYTHONDONTWRITEBYTECODE is dropped and the cache goes to a temporary PYTHONPYCACHEPREFIX,
filled by one run per tree before the timed ones (without a cache every run compiles the 45
toonstudio modules it imports first, 0.25-0.3 s). --against REV also runs REV's tree (`git
archive`), alternately with this one, for a before/after from the same run. --busy keeps the other
core spinning for the benchmark's duration (common.busy), as another program would; its docs
section is a separate one.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from datetime import date
from pathlib import Path

from common import (REPO, add_busy_option, busy, busy_heading, bytecode_cache_env, cpu_name, load_note, make_spot_case,
                    replace_section)

SECTION = "## Reconstruction (`toonstudio reconstruct`)"
CASES = (("fill", False), ("lines", True))       # spot fill as /tmp/acc/spot-fill (issue 19), lines with jitter


def one_run(tree: Path, env: dict, case: Path, out: Path) -> tuple[float, float, float, dict]:
    """(wall s, CPU s, peak MB, report.json) of one reconstruct of `case` by the code in `tree`."""
    with tempfile.TemporaryFile() as err:
        t = time.perf_counter()
        proc = subprocess.Popen([sys.executable, "-m", "toonstudio", "reconstruct", case / "project.json", "--out", out],
                                env=dict(env, PYTHONPATH=str(tree)), cwd=out.parent,   # not the checkout: `-m`
                                stdout=subprocess.DEVNULL, stderr=err)                 # puts the current folder first
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t
        if status != 0:
            err.seek(0)
            raise RuntimeError(f"reconstruct {case} failed ({status}): {err.read().decode()}")
    return wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024, json.loads((out / "report.json").read_text())


def summary(runs: list) -> dict:
    """Medians (and minima) of a tree's runs on one case."""
    stages = {k: statistics.median(r[3]["timings_s"][k] for r in runs) for k in runs[0][3]["timings_s"]}
    return {"wall": statistics.median(r[0] for r in runs), "wall_min": min(r[0] for r in runs),
            "cpu": statistics.median(r[1] for r in runs), "peak": max(r[2] for r in runs), "stages": stages}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--against", metavar="REV", help="also time this git revision, alternately (before/after)")
    add_busy_option(p)
    p.add_argument("--write-docs", action="store_true")
    a = p.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        env = bytecode_cache_env(Path(tmp) / "pycache")
        head = subprocess.run(["git", "-C", REPO, "rev-parse", "--short", "HEAD"], check=True, capture_output=True,
                              text=True).stdout.strip()
        edited = subprocess.run(["git", "-C", REPO, "status", "--porcelain", "--untracked-files=no", "toonstudio"],
                                check=True, capture_output=True, text=True).stdout.strip()
        trees = {head + (" + edits" if edited else ""): REPO}
        if a.against:
            rev = subprocess.run(["git", "-C", REPO, "rev-parse", "--short", a.against], check=True,
                                 capture_output=True, text=True).stdout.strip()
            tree = Path(tmp) / rev
            tree.mkdir()
            archive = subprocess.run(["git", "-C", REPO, "archive", rev], check=True, capture_output=True).stdout
            subprocess.run(["tar", "-x", "-C", tree], input=archive, check=True)
            trees = {rev: tree, **trees}
        for style, jitter in CASES:
            case = make_spot_case(Path(tmp), style, jitter)
            for tree in trees.values():                 # the bytecode cache, and the files in the page cache
                one_run(tree, env, case, Path(tmp) / "warm")
            runs = {name: [] for name in trees}
            with busy(a.busy):
                for _ in range(a.repeats):
                    for k, (name, tree) in enumerate(trees.items()):
                        runs[name].append(one_run(tree, env, case, Path(tmp) / f"out-{k}"))
                load = load_note()
            label = f"spot {style}{', jitter' if jitter else ''}"
            for name in trees:
                s = summary(runs[name])
                rows.append((label, name, s, load))
                print(f"{label} [{name}]: wall median {s['wall']:.2f} s (min {s['wall_min']:.2f}), CPU {s['cpu']:.2f} s, "
                      f"peak {s['peak']:.0f} MB, stages {json.dumps({k: round(v, 3) for k, v in s['stages'].items()})} "
                      f"(load {load})", flush=True)
    if a.write_docs:
        stage_names = list(dict.fromkeys(k for row in rows for k in row[2]["stages"]))
        table = ("| case | code | wall median (min) | CPU | peak memory | load | " + " | ".join(stage_names) + " |\n"
                 + "|---" * (6 + len(stage_names)) + "|\n"
                 + "".join(f"| {label}, 8 x 768^2 | {name} | {s['wall']:.2f} s "
                           f"({s['wall_min']:.2f}) | {s['cpu']:.2f} s | {s['peak']:.0f} MB | {load} | "
                           + " | ".join(f"{s['stages'][k]:.3f}" if k in s["stages"] else "-" for k in stage_names) + " |\n"
                           for label, name, s, load in rows))
        flag = (" --busy" if a.busy else "") + (f" --against {a.against}" if a.against else "")
        body = (f"\nMeasured {date.today().isoformat()} on {cpu_name()} (2 cores, shared; load average at the end of "
                f"each case's runs in the table{', the other core kept busy' if a.busy else ''}), with "
                f"`python benchmarks/reconstruct_bench.py --repeats {a.repeats}{flag}`. Wall time is the whole command "
                "in a fresh process with a bytecode cache (imports, silhouettes, hull, parts, sections, report, and "
                "writing model.json, model.glb, model.obj, report.json and the consistency images); CPU is its user + "
                "system time; stage columns are the pipeline's own seconds (medians). Targets (issue 19): <= 1.5 s "
                "wall quiet, <= 2.2 s busy, under 400 MB.\n\n" + table)
        replace_section(REPO / "docs" / "performance.md", busy_heading(SECTION, a.busy), body, "# Performance")
        print("updated docs/performance.md")


if __name__ == "__main__":
    main()
