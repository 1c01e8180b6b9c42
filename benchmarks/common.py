"""What the benchmarks share: the shared accuracy benchmark's tool, and their docs sections.

Each benchmark writes its results into docs/*.md, into its own "## " section only.
"""
from __future__ import annotations

import contextlib
from datetime import date
import os
import platform
import re
import subprocess
import sys
from pathlib import Path

import toonstudio  # noqa: F401 - before numpy: one BLAS thread, as the app runs (limit_blas_threads)

REPO = Path(__file__).resolve().parents[1]
BENCH = REPO.parent / "shared" / "bench"
MESHES = {"spot": "spot.obj", "cheburashka": "cheburashka.obj", "cow": "cow.obj", "bunny": "stanford-bunny.obj"}


def run(*args, env: dict | None = None) -> str:
    """Run a command (arguments of any type; in `env`, else this environment), fail on a non-zero
    exit, return its stdout."""
    return subprocess.run([str(a) for a in args], check=True, capture_output=True, text=True, env=env).stdout


def bytecode_cache_env(cache: Path) -> dict:
    """This environment for a timed `python -m toonstudio` child, with a bytecode cache under `cache`
    as an installed package has one: without it (PYTHONDONTWRITEBYTECODE, set on these machines) every
    cold run compiles each toonstudio module it imports, 0.25-0.3 s. The first run fills the cache;
    time the ones after it."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPYCACHEPREFIX"] = str(cache)
    return env


def toonbench(*args) -> str:
    """../shared/bench/toonbench.py with these arguments; its stdout."""
    return run(sys.executable, BENCH / "toonbench.py", *args)


def make_spot_case(root: Path, style: str, jitter: bool = True) -> Path:
    """The spot case in this style, with model-sheet jitter or without, made once under root."""
    case = root / f"spot-{style}{'' if jitter else '-exact'}"
    if not (case / "case.json").is_file():
        toonbench("make-case", BENCH / "meshes" / MESHES["spot"], case, "--style", style, *(["--jitter"] if jitter else []))
    return case

@contextlib.contextmanager
def busy(on: bool = True):
    """While in the block, a spinning process keeps one core busy (the last one this process may
    use), as another program would on a shared machine or an artist's laptop; it is stopped after.

    `busy(False)` does nothing, so that a benchmark can write `with busy(args.busy):`.
    """
    if not on:
        yield
        return
    spin = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        if hasattr(os, "sched_setaffinity"):
            os.sched_setaffinity(spin.pid, {max(os.sched_getaffinity(0))})
        yield
    finally:
        spin.kill()
        spin.wait()


BUSY_SUFFIX = ", the other core busy"


def add_busy_option(parser) -> None:
    """The benchmarks' `--busy` flag: measure inside `busy()`, and write the docs under
    `busy_heading` (a section of its own, beside the quiet one)."""
    parser.add_argument("--busy", action="store_true",
                        help="keep the other core spinning while measuring, as another program would")


def busy_heading(heading: str, on: bool) -> str:
    """The docs heading of a run: `heading` when quiet, with BUSY_SUFFIX when busy."""
    return heading + BUSY_SUFFIX if on else heading


def load_note() -> str:
    """The load averages now, for the docs' "measured on" lines."""
    return ", ".join(f"{x:.1f}" for x in os.getloadavg())

ACCURACY_TITLE = "# Accuracy on the shared benchmark"


def measured_line(load: str, busy: bool) -> str:
    """The docs' "Measured <date> on <CPU> ..." sentence, with the load average at the end of the run."""
    return (f"Measured {date.today().isoformat()} on {cpu_name()} ({platform.machine()}, 2 cores shared; load "
            f"average {load} at the end{', the other core kept busy' if busy else ''}).")


def cpu_name() -> str:
    """The CPU's model name (for the docs' "measured on" lines)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def replace_section(doc: Path, heading: str, body: str, title: str) -> None:
    """Replace the section that starts with `heading` (a "## " line) up to the next one, or add it.

    `title` is the document's first line when the file does not exist yet. A new busy section
    (`busy_heading`) goes right after its quiet one, so that the two read side by side.
    """
    text = doc.read_text() if doc.is_file() else f"{title}\n"
    section = f"{heading}\n\n{body.strip()}\n"

    def find(h):
        return re.compile(rf"^{re.escape(h)}\n.*?(?=^## |\Z)", re.S | re.M).search(text)

    quiet = find(heading.removesuffix(BUSY_SUFFIX)) if heading.endswith(BUSY_SUFFIX) else None
    if old := find(heading):
        text = (text[:old.start()] + section + "\n" + text[old.end():]).rstrip("\n") + "\n"
    elif quiet:
        head = text[:quiet.end()].rstrip("\n")
        text = (head + "\n\n" + section + "\n" + text[quiet.end():]).rstrip("\n") + "\n"
    else:
        text = text.rstrip("\n") + "\n\n" + section
    doc.parent.mkdir(parents=True, exist_ok=True)
    doc.write_text(text)
