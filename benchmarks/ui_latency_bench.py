"""How responsive the desktop app stays while it rebuilds: UI-thread event latency and stroke latency.

On an 8-view 768 x 768 case of the shared benchmark (spot, made by toonbench make-case) and on the
bundled Bruno (6 x 512 x 512), the app runs offscreen with its real event loop, driven by real
mouse events (QTest):

* axis drags: a 60 Hz drag of view 2's axis, then the debounced rebuild in the worker and the
  renders in the render process. A 2 ms precise QTimer in the UI thread records every tick; the
  worst gap between ticks, from the first mouse press until the new model is on the canvas, is how
  long the UI thread could not react. Target: <= 100 ms.
* contour strokes: in the reprojected view at 22.5 degrees, a stroke drawn just outside the
  apparent contour; the time from the mouse release to the canvas showing the model rebuilt with
  that stroke. Target: median <= 300 ms. Each stroke alone on the unrefined model (undone after
  it is measured), then a sequence of strokes kept one after the other (only the newest is
  solved), then the undo of each (the remembered earlier model comes back).

* pen-up to full frame (--pen-up): what the artist waits for. At each of UNSEEN angles (none
  an input angle, none shown before), the model is turned there and drawn, then a contour stroke
  is drawn just outside its outline, along a twelfth of it and, in a window of its own, along all
  of it: the time from the mouse release to the full-resolution frame of the model rebuilt with
  that stroke on the canvas (not the half-resolution draft before it), then undone. Quiet, and
  again with the other core busy (common.busy); median and 90th percentile. Target: median <=
  300 ms, 90th percentile <= 600 ms.

    python benchmarks/ui_latency_bench.py [--repeats 6] [--strokes 9] [--sequence 6] [--case both|spot|bruno] [--busy]
    python benchmarks/ui_latency_bench.py --pen-up [--case both|spot|bruno]

With both cases it writes the "## Desktop app" section of docs/performance.md (--no-docs: not); --busy
keeps the other core spinning meanwhile (common.busy) and writes a section of its own.
"""
from __future__ import annotations

import argparse
import itertools
import json
import os
import platform
import statistics
import tempfile
import textwrap
import time
from datetime import date
from pathlib import Path

from common import REPO, add_busy_option, busy, busy_heading, cpu_name, make_spot_case, replace_section


class Probe:
    """Ticks of a 2 ms precise timer in the UI thread."""

    def __init__(self):
        from PySide6.QtCore import Qt, QTimer
        self.ticks: list[float] = []
        self.timer = QTimer()
        self.timer.setTimerType(Qt.TimerType.PreciseTimer)
        self.timer.setInterval(2)
        self.timer.timeout.connect(lambda: self.ticks.append(time.perf_counter()))

    def start(self):
        self.ticks = [time.perf_counter()]
        self.timer.start()

    def stop(self) -> list[float]:
        self.timer.stop()
        self.ticks.append(time.perf_counter())
        return [b - a for a, b in zip(self.ticks, self.ticks[1:])]


def wait_for(condition, timeout_s: float = 60.0) -> bool:
    """Run the real event loop until condition() holds."""
    from PySide6.QtCore import QEventLoop, QTimer
    if condition():
        return True
    loop = QEventLoop()
    poll = QTimer()
    poll.timeout.connect(lambda: loop.quit() if condition() else None)
    poll.start(1)
    QTimer.singleShot(int(timeout_s * 1000), loop.quit)
    loop.exec()
    poll.stop()
    return condition()


def play(steps, interval_ms: int = 16) -> None:
    """Run callables one per interval inside the event loop, in order (a 60 Hz mouse). One
    precise repeating timer: single shots, coarse by default, may fire up to 5 % of their delay
    early or late, and so out of order along a stroke of some seconds."""
    from PySide6.QtCore import Qt, QTimer
    pending = list(reversed(steps))
    timer = QTimer()
    timer.setTimerType(Qt.TimerType.PreciseTimer)
    timer.timeout.connect(lambda: pending.pop()() if pending else timer.stop())
    timer.start(interval_ms)
    wait_for(lambda: not timer.isActive())


def settled(w) -> bool:
    return (w.result is not None or w.error is not None) and not w.rebuilding and w.renderer.idle()


def mouse_drag(widget, points, button=None) -> float:
    """Drag through widget points at 60 Hz; returns the perf_counter time of the release (the
    drag returns a poll or two later)."""
    from PySide6.QtCore import QPoint, Qt
    from PySide6.QtTest import QTest
    button = button or Qt.MouseButton.LeftButton
    pts = [QPoint(round(x), round(y)) for x, y in points]
    released = []
    steps = [lambda: QTest.mousePress(widget, button, Qt.KeyboardModifier.NoModifier, pts[0])]
    steps += [lambda p=p: QTest.mouseMove(widget, p) for p in pts[1:]]
    steps += [lambda: (released.append(time.perf_counter()),
                       QTest.mouseRelease(widget, button, Qt.KeyboardModifier.NoModifier, pts[-1]))]
    play(steps)
    return released[0]


def bench_axis(w, repeats: int) -> list[dict]:
    from PySide6.QtCore import QPointF
    out = []
    w.show_input_view(1)
    wait_for(lambda: settled(w))
    for k in range(repeats):
        probe = Probe()
        v = w.doc.project.views[1]
        row = v.baseline_y * 0.6
        a = w.canvas.to_widget(QPointF(v.axis_x, row))
        d = 2.0                     # always on: every edit is a new snapshot (no cached result)
        path = [(a.x() + d * j / 6 * w.canvas.zoom, a.y()) for j in range(7)]
        before = w.result
        shown = []
        w.canvasRendered.connect(lambda out, b=before: shown.append(time.perf_counter())
                                 if w.result is not b else None)
        probe.start()
        t0 = time.perf_counter()
        t_release = mouse_drag(w.canvas, path)
        wait_for(lambda: w.result is not before and bool(shown) and settled(w))
        gaps = probe.stop()
        w.canvasRendered.disconnect()
        out.append({"worst_gap_ms": 1000 * max(gaps), "p99_gap_ms": 1000 * sorted(gaps)[int(0.99 * len(gaps))],
                    "drag_ms": 1000 * (t_release - t0), "edit_to_view_ms": 1000 * (shown[0] - t_release),
                    "settled_ms": 1000 * (time.perf_counter() - t_release),
                    "pipeline_ms": 1000 * (w.last_rebuild_seconds or float("nan")),
                    "render_ms": 1000 * w.renderer.last_seconds.get("canvas", float("nan")), "ticks": len(gaps)})
    return out


#: how far outside the model's outline the benchmark's contour strokes are drawn (px of the frame)
STROKE_OFFSET_PX = 6


def stroke_points(w, k: int, n: int, phase: float = 0.0, whole: bool = False):
    """Widget points of a stroke STROKE_OFFSET_PX outside the longest apparent contour (on the
    outline of the region it bounds grown by that many pixels: no loops where the outline turns
    inward), at the k-th of n places (shifted by phase of a place): a twelfth of it, or all of it
    (`whole`)."""
    import cv2
    import numpy as np
    from PySide6.QtCore import QPointF
    contours = sorted(w.canvas.contours, key=len, reverse=True)
    if not contours:
        raise RuntimeError("no apparent contours on the canvas")
    c = np.asarray(contours[0], float)
    r = STROKE_OFFSET_PX
    origin = np.floor(c.min(0)) - 2 * r
    size = tuple(int(v) for v in np.ceil(c.max(0) - origin) + 2 * r)
    inside = cv2.fillPoly(np.zeros(size[::-1], np.uint8), [np.round(c - origin - 0.5).astype(np.int32)], 1)
    grown = cv2.dilate(inside, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1)))
    found, _ = cv2.findContours(grown, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    ring = max(found, key=len)[:, 0, :].astype(float) + origin + 0.5
    m = len(ring)
    start = (int((k + phase) * m / max(n, 1)) + m // 7) % m
    pick = [(start + j) % m for j in range(0, m if whole else max(8, m // 12), max(1, m // 240))]
    return [w.canvas.to_widget(QPointF(*p)) for p in ring[pick]]


def strokes_in(result) -> int:
    return len(result.report.get("strokes", ())) if result is not None else 0


def until_shown(w, act, timeout_s: float = 60, new_stroke: bool = False) -> dict:
    """Run act() (an edit); the time until the canvas shows a model other than the one before
    (a first frame: a first look at a model still being refined, or a half-resolution draft),
    and until the full-resolution frame of the rebuilt model. With new_stroke, only a model with
    more strokes than the one before counts as rebuilt (not the one before coming back with its
    report completed)."""
    before = w.result

    def rebuilt(out) -> bool:
        r = w.result
        return r is not before and out.model is r.model and (not new_stroke or strokes_in(r) > strokes_in(before))
    shown, sharp = [], []

    def rendered(out) -> None:
        if before is None or out.model is not before.model:
            shown.append(time.perf_counter())
            if rebuilt(out) and not out.draft:
                sharp.append(shown[-1])
    w.canvasRendered.connect(rendered)
    probe = Probe()
    probe.start()
    t0 = act()
    ok = wait_for(lambda: bool(sharp) and settled(w) and bool(w.canvas.contours), timeout_s)
    gaps = probe.stop()
    w.canvasRendered.disconnect()
    r = w.result
    return {"to_view_ms": 1000 * (shown[0] - t0) if ok and shown else float("nan"),
            "sharp_ms": 1000 * (sharp[0] - t0) if ok and sharp else float("nan"),
            "pipeline_ms": 1000 * (w.last_rebuild_seconds or float("nan")),
            "render_ms": 1000 * w.renderer.last_seconds.get("canvas", float("nan")),
            "stages_s": dict(r.report.get("timings_s", {})) if r is not None else {},
            "reused": r.report.get("strokes_reused", 0) if r is not None else 0,
            "stroke_status": (r.report.get("strokes") or [{}])[-1].get("status") if r is not None else None,
            "worst_gap_ms": 1000 * max(gaps), "error": w.error}


def bench_strokes(w, n: int, keep: bool = False) -> list[dict]:
    """n contour strokes: each alone on the unrefined model (undone after it is measured), or,
    with keep, one after the other."""
    from PySide6.QtCore import Qt
    from PySide6.QtTest import QTest
    w.set_model_angle(22.5)
    w.set_tool("contour")
    wait_for(lambda: settled(w) and bool(w.canvas.contours))
    out = []
    for k in range(n):
        points = stroke_points(w, k, n, 0.5 if keep else 0.0)     # not the strokes measured alone

        def draw():
            return mouse_drag(w.canvas, [(p.x(), p.y()) for p in points])
        out.append(until_shown(w, draw, new_stroke=True))
        if not keep:
            QTest.keyClick(w.canvas, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)
            wait_for(lambda: settled(w) and bool(w.canvas.contours))
    return out


def bench_undo(w, n: int) -> list[dict]:
    """Ctrl+Z n times, each until the earlier model is on the canvas."""
    from PySide6.QtCore import Qt
    from PySide6.QtTest import QTest

    def undo():
        t0 = time.perf_counter()
        QTest.keyClick(w.canvas, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)
        return t0
    return [until_shown(w, undo) for _ in range(n)]


#: reprojection angles no input view has and the other measurements do not show
UNSEEN = (17.0, 61.0, 113.0, 157.0, 203.0, 251.0, 299.0, 331.0)


def bench_pen_up(w, angles=UNSEEN, whole: bool = False) -> list[dict]:
    """At each angle, new to the canvas and to the stroke solver: turn there, then one contour
    stroke (along a twelfth of the outline, or all of it: `whole`); pen-up to the full frame
    (until_shown's sharp_ms), then undo."""
    from PySide6.QtCore import Qt
    from PySide6.QtTest import QTest
    w.set_tool("contour")
    out = []
    for k, angle in enumerate(angles):
        w.set_model_angle(angle)
        wait_for(lambda: settled(w) and bool(w.canvas.contours))
        points = stroke_points(w, k, len(angles), whole=whole)

        def draw():
            return mouse_drag(w.canvas, [(p.x(), p.y()) for p in points])
        out.append(dict(until_shown(w, draw, new_stroke=True), angle=angle))
        QTest.keyClick(w.canvas, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)
        wait_for(lambda: settled(w) and bool(w.canvas.contours))
    return out


def pct(values, q: float) -> float:
    """The q-quantile (nearest rank) of values."""
    v = sorted(values)
    return v[min(len(v) - 1, max(0, int(round(q * len(v) + 0.5)) - 1))] if v else float("nan")


def write_pen_up(results: list[dict]) -> None:
    """The "## Desktop app: pen-up to full frame" section of docs/performance.md."""
    rows = []
    for r in results:
        sharp, first = [x["sharp_ms"] for x in r["rows"]], [x["to_view_ms"] for x in r["rows"]]
        refused = f" ({r['skipped']} of {len(UNSEEN)} skipped by the app, left out)" if r.get("skipped") else ""
        rows.append(f"| {r['case']} ({r['views']} views) | {r['stroke']}{refused} | {'other core busy' if r['busy'] else 'quiet'} | "
                    f"{r['load'][0]:.1f} | {_s(med(first))} / {_s(pct(first, 0.9))} | "
                    f"{_s(med(sharp))} | {_s(pct(sharp, 0.9))} | {_s(max(sharp))} | "
                    f"{_s(med([x['pipeline_ms'] for x in r['rows']]))} | "
                    f"{_s(med([x['render_ms'] for x in r['rows']]))} | {max(x['worst_gap_ms'] for x in r['rows']):.0f} ms |")
    body = textwrap.dedent(f"""\
        `python benchmarks/ui_latency_bench.py --pen-up`, {date.today().isoformat()}, {cpu_name()},
        {os.cpu_count()} cores shared with other sessions (load: the 1-minute load average when the run
        began). The app offscreen with real mouse events: at each of {len(UNSEEN)} angles that no input
        view has and nothing showed before ({", ".join(f"{a:g}" for a in UNSEEN)} degrees), the model is
        turned there, then a contour stroke is drawn {STROKE_OFFSET_PX} px outside its outline (on the outline of
        the figure grown by that much: along a twelfth of it, or in a window of its own along all of it), then
        undone. First frame: from the mouse release to the canvas's first frame with the stroke
        (median / 90th percentile): a stroke still solving after `PREVIEW_AFTER_S` (0.08 s) shows
        the model of its next solve round at half the resolution while its last rounds run (the
        whole outline; a twelfth of it is solved sooner). Full frame: to the full-resolution frame
        of the model rebuilt with the stroke (frames up to 1 MP, as here, come without a
        half-resolution draft of it first). Pipeline and render: medians of the rebuild in the
        worker and of its canvas frame's render. UI gap: the longest the UI thread did not run its
        2 ms timer. The bench's stroke runs above time the first frame at 22.5 degrees, an angle
        already shown and solved; the wait is mostly the rebuild (the stroke solve), which the
        other core's load doubles.

        | case | stroke | cores | load | first frame | full frame: median | 90th percentile | worst | pipeline | render | UI gap |
        | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |
        """) + "\n".join(rows) + "\n"
    replace_section(REPO / "docs" / "performance.md", "## Desktop app: pen-up to full frame", body,
                    "# Performance")


def med(values) -> float:
    return statistics.median(values) if values else float("nan")


def run_case(w, case: Path, a) -> dict:
    t0 = time.perf_counter()
    if not w.open_project(case / "project.json"):
        raise SystemExit(w.error_dialog.text())
    if a.mode:
        w.set_mode(a.mode)
    wait_for(lambda: settled(w), 120)
    if w.result is None:
        raise SystemExit(f"no model: {w.error}")
    from toonstudio.ui.app import settle_heap
    settle_heap()                              # as `toonstudio gui` does once it is up
    load = [os.getloadavg()[0]]
    print(f"case {case.name}: {len(w.doc.project.views)} views, first model in {time.perf_counter() - t0:.2f} s, "
          f"mode {w.mode}, cpus {os.cpu_count()}, load {load[0]:.2f}")

    axis = bench_axis(w, a.repeats)
    print("axis drags: worst UI-thread gap per edit (ms):", " ".join(f"{r['worst_gap_ms']:.0f}" for r in axis))
    print("  release -> new model on the canvas (ms):", " ".join(f"{r['edit_to_view_ms']:.0f}" for r in axis))
    print("  release -> everything settled, orbit preview too (ms):", " ".join(f"{r['settled_ms']:.0f}" for r in axis))
    print("  of which pipeline (ms):", " ".join(f"{r['pipeline_ms']:.0f}" for r in axis),
          "; last canvas render (ms):", " ".join(f"{r['render_ms']:.0f}" for r in axis))
    print(f"  worst gap {max(r['worst_gap_ms'] for r in axis):.0f} ms (target <= 100)")
    out = {"case": case.name, "views": len(w.doc.project.views), "axis": axis}
    runs = [("alone", "contour strokes, each alone", lambda: bench_strokes(w, a.strokes)),
            ("sequence", "contour strokes, one after the other", lambda: bench_strokes(w, a.sequence, keep=True)),
            ("undo", "undo of each", lambda: bench_undo(w, a.sequence))]
    for key, title, fn in runs:
        rows = fn() if (a.strokes if key == "alone" else a.sequence) > 0 else []
        out[key] = rows
        if not rows:
            continue
        print(f"{title}: release -> updated view (ms):", " ".join(f"{r['to_view_ms']:.0f}" for r in rows))
        print("  release -> full-resolution view (ms):", " ".join(f"{r['sharp_ms']:.0f}" for r in rows))
        print("  of which pipeline (ms):", " ".join(f"{r['pipeline_ms']:.0f}" for r in rows),
              "; canvas render (ms):", " ".join(f"{r['render_ms']:.0f}" for r in rows))
        print("  stroke solve (ms):", " ".join(f"{1000 * r['stages_s'].get('strokes', 0):.0f}" for r in rows),
              "; strokes reused:", " ".join(str(r["reused"]) for r in rows),
              "; report, after the view (ms):", " ".join(f"{1000 * r['stages_s'].get('report', 0):.0f}" for r in rows))
        print(f"  median {med([r['to_view_ms'] for r in rows]):.0f} ms (target <= 300); worst UI gap "
              f"{max(r['worst_gap_ms'] for r in rows):.0f} ms; errors: {[r['error'] for r in rows if r['error']]}")
    load.append(os.getloadavg()[0])
    out["load"] = load
    return out


def _s(ms: float) -> str:
    return f"{ms / 1000:.2f} s" if ms >= 1000 else f"{ms:.0f} ms"


def _cell(rows) -> str:
    if not rows:
        return "-"
    sharp = med([r["sharp_ms"] for r in rows])
    return (f"{_s(med([r['to_view_ms'] for r in rows]))} (full resolution {_s(sharp)}; pipeline "
            f"{_s(med([r['pipeline_ms'] for r in rows]))}, render {_s(med([r['render_ms'] for r in rows]))})")


def write_docs(results: list[dict], a) -> None:
    import PySide6
    spot, bruno = results
    lo = min(x for r in results for x in r["load"])
    hi = max(x for r in results for x in r["load"])
    both = lambda f: f"| {f(spot)} | {f(bruno)} |"      # noqa: E731
    worst = lambda key: lambda r: f"{max(x['worst_gap_ms'] for x in r[key]):.0f} ms" if r[key] else "-"   # noqa: E731
    intro = textwrap.fill(
        f"Measured {date.today().isoformat()} on the {os.cpu_count()}-core VM (\"{cpu_name()}\", Python "
        f"{platform.python_version()}, PySide6 {PySide6.__version__}, Mesa llvmpipe through EGL), shared with other "
        f"engineers' jobs (load average {lo:.1f} to {hi:.1f} during the run), with `python "
        f"benchmarks/ui_latency_bench.py --repeats {a.repeats} --strokes {a.strokes} --sequence {a.sequence}"
        f"{' --busy` (the other core kept busy)' if a.busy else '`'}: spot "
        "(8 views of 768 x 768 px, fill, jitter) and the bundled Bruno (6 views of 512 x 512) in one process, one "
        "after the other. The app runs offscreen with its real event loop and is driven by real QTest mouse events "
        "at 60 Hz. The mode is lines (the default) and the outline overlay is on. \"Alone\": each stroke on the "
        f"unrefined model, undone before the next. \"After others\": {a.sequence} strokes kept, each on the model "
        "the earlier ones made; then each is undone.", 118)
    body = f"""
{intro}

| | spot, 8 x 768² | Bruno, 6 x 512² | target |
|---|---|---|---|
| worst UI-thread gap, axis drags and their rebuilds ({a.repeats} each) {both(worst("axis"))} <= 100 ms |
| worst UI-thread gap, contour strokes and their rebuilds {both(lambda r: f"{max(x['worst_gap_ms'] for x in r['alone'] + r['sequence'] + r['undo']):.0f} ms")} <= 100 ms |
| axis drag: release -> first frame of the new model on the canvas, median {both(lambda r: _s(med([x['edit_to_view_ms'] for x in r['axis']])))} |
| contour stroke alone: release -> first frame of the updated reprojected view, median {both(lambda r: _cell(r['alone']))} <= 300 ms |
| contour stroke after others: release -> first frame of the updated view, median {both(lambda r: _cell(r['sequence']))} <= 300 ms |
| undo of a stroke: Ctrl+Z -> the earlier model on the canvas, median {both(lambda r: _s(med([x['to_view_ms'] for x in r['undo']])) if r['undo'] else '-')} |

"Pipeline" is the worker's time until the model is made; "render" is the canvas job in the render process (the
changed parts received and tessellated, the draft and the full frame, the outline). The gap is the longest interval
between ticks of a 2 ms precise QTimer in the UI thread, from the mouse press until the new model is on the canvas.
On this shared machine the medians move by about 60 ms from run to run.

What happens after a stroke:
- The stroke list is an undoable edit, rebuilt at once (no debounce: it is one discrete edit).
- The pipeline remembers the base reconstruction (hull, sections, parts) of its last 4 inputs and the refined models
  of its last 8 stroke lists. An interactive rebuild (`RebuildRequest(report=False)`, the GUI's) starts from the
  longest remembered prefix of the stroke list and solves only the strokes after it; strokes apply one after the
  other, so the control points are the full run's (tests/test_pipeline_incremental.py checks 1e-9). Conflict warnings
  (a later stroke undoing an earlier one) are checked over all the strokes on the final model, after the view.
- The model goes to the canvas first; the report's per-view IoU (the deformed model's silhouette in every input view,
  0.1 to 1.5 s here) follows in the same worker job once the frame is on the canvas, so that it does not take the
  cores from the render (2 runs each with and without the wait, stroke alone: Bruno 0.26 and 0.47 s against 0.35 and
  0.48 s, spot 0.80 and 1.42 s against 0.62 and 1.04 s; within this noise), cancellable, and only updates the status
  bar and the stroke list.
- The render process gets the model as the parts that changed (the others are the same objects as in a model it
  holds), keeps the last 4 models and interns surfaces by content, so the renderer's mesh and contour caches hit for
  the parts the stroke did not move.
- A model with parts the render process has not drawn yet is drawn first at half the resolution (its new parts
  tessellated and their contours sampled half as finely, the other parts on the full frame's meshes and contour
  grids, a quarter of the pixels, and in lines mode the hidden-line ID and depth buffers not supersampled: at
  384 x 384 LineStyle would take 2x, the full frame's 768 x 768 buffers), shown scaled with its outline, and then at
  full resolution. "First frame" in the table is the first of the two. In lines mode the outline comes from the line
  drawing's own ID buffer (plus the hull fragments it leaves out), not from another mask render.
- Each part's contour grid remembers the chained contours of its last 4 view directions, so after a stroke only
  the moved parts' contours are chained again (the others are the same read-only curves).
- The stroke solver keeps its state (section grids, and each part's contour generator per view, section by section)
  between interactive runs on one reconstruction: a stroke searches only the sections of the parts it reaches that no
  earlier stroke searched since they last moved. The control points are those of a fresh state, exactly
  (tests/test_pipeline_incremental.py).
- Undo of a stroke shows the remembered result of the earlier snapshot, and the window remembers its last 8 canvas
  frames by model and camera, so the earlier frame is back without a render (an angle seen before, too).

What keeps the UI thread free:
- GL runs in a render process (`ui/render_process.py`, `python -m toonstudio.ui.render_process` on a socket pair), not
  in a thread: moderngl holds the GIL inside every GL call, and one draw of a fine tessellation on llvmpipe took 100
  to 340 ms. The GUI side only pickles the request and waits on the socket with the GIL released.
- The outline overlay is simplified to 0.3 px (Douglas-Peucker) before it is painted (7,855 points -> 521 for spot;
  35-75 ms -> 8 ms). It is the mask's outline, which is what contour strokes grab.
- Render requests that equal the last one are dropped: a drag that only moves a handle re-renders nothing.
- The rebuild worker thread runs 8 nice levels below the UI thread (`TOONSTUDIO_WORKER_NICE`) and the render process
  4 below (per-thread `setpriority` on Linux), so the cores go to the UI first.
- Once the app is up, `gc.freeze()` takes the modules and widgets out of the collector's full passes (45 -> 25 ms).

Before the changes of 2026-12-14 (incremental strokes, the report after the frame, only the changed parts to the
render process, the draft frame), 4 runs alternating with 6 of the new code at load 3 to 8 gave, per run, the median
latency of a stroke alone: spot 1.13 to 1.63 s before, 0.43 to 1.42 s after; Bruno 0.57 to 0.93 s before, 0.26 to
0.48 s after. A stroke after others: spot 1.71 to 3.10 s before (every stroke solved again: the 6th took 1.5 to 3 s),
0.42 to 0.89 s after; Bruno 1.02 to 2.11 s before, 0.25 to 0.70 s after. The time beyond the stroke solve (the
other engineers' share aside): spot 0.84 to 1.27 s before, 0.21 to 0.47 s after; Bruno 0.33 to 0.56 s before, 0.09
to 0.18 s after.

Stroke latency, second round (2026-12-14, spot, `--case spot --repeats 4`, 2 runs of each alternating, load 0.7 to
1.1): before the draft and contour changes, median of a stroke alone 509 and 434 ms, after them 372 and 425 ms; after
others 465 and 454 ms, then 440 and 482 ms. Two shortcuts were measured and not taken: tessellating (or sampling
contours of) a moved part on its old samples, as 9 strokes make them, leaves gaps of 1.07 to 6 times adaptive_params'
own spacing on the moved surface (the body 1.07 to 1.63: chords up to 0.27 px off instead of 0.1), and saves 2 to 4 ms
(the preview grid) per part; and ending the interactive solve at a residual, which would make the GUI's model differ
from the CLI's for the same strokes.

Third round (2026-12-14, session 3). In one process, the 9 strokes alone on spot as the app runs them (the pipeline,
then the draft as the render process makes it), median over strokes of the best of 3, 2 runs of each alternating at
load 0.8 to 0.9: the pipeline 126 and 126 ms before, 98 and 100 after; the draft 122 and 126 ms before, 77 and 86
after; the first draft after a full frame (a stroke right after a rebuild) 412 and 443 ms before, 79 and 60 after,
and the full frame after it 169 and 153 ms before, 105 and 104 after. In the app (`--case spot --repeats 2`, 2 runs
alternating, load 1.0 to 1.2): a stroke alone 417 and 369 ms before, 239 and 279 after; after others 264 and 384 ms
before, 238 and 203 after. Three full runs of the final code (`--repeats 6`, load 0.7 to 1.1): spot alone 221, 206
and 244 ms, after others 207, 209 and 213 ms; one of them had a single 112 ms UI-thread gap (Bruno, a stroke alone),
not seen in 3 more runs. What changed, the models bit for bit the same:
- numpy 2.4 reduces an (n, 3) array along n about 10x slower than column by column (2.3 against 0.2 ms for the
  body's 57,000 control points), and np.cross spends most of a small call moving axes (23 against 8 us): bounding
  boxes, extents and pole tests per column, and a plain cross product (`nurbs/arrays.py`), on every round and frame;
- a part's grid mesh is watertight by construction (both ends at poles), so `Mesh.closed_outward` checks only the
  sign of the volume (the weld and edge sorts took 24 ms for the body at draft density, 53 at full), and its
  shading normals are computed when a mode first lights it (lines and mask never do: 20 ms for the body);
- the line drawing's ID buffer gives the canvas's mask (20 to 40 ms of mask render a frame), and the ledge test's
  step pieces are remembered per surface (7 ms a frame);
- the draft reuses the full frame's meshes and contour grids of the parts the stroke did not move (the first draft
  after a rebuild tessellated every part again);
- the solver's generators are cached per section and its state is carried between runs (above);
- a NurbsSurface pickles without its derived copies of the net (5.0 -> 1.8 MB for the body).
What a spot stroke still costs: the solve, 3 to 4 match-and-solve rounds (the generator search on the moved parts,
about 1.2 ms a small part and 10 ms for the body, the silhouette window, matching) and 7 to 12 ms solves; the draft,
the moved parts' tessellation and contour grids (25 ms), the visible-contour tests of every part (15 ms) and the
ID/depth render (25 ms).

Zoomed in (more than 1.5 display pixels per frame pixel), the canvas shows the frame's picture scaled at once and,
120 ms after the last zoom or pan step, asks for the visible region (plus a tenth around it to pan into) rendered at
the display's resolution, at most 4096 px a side, with its outline; the density goes up in steps of sqrt(2) so that
zooming within a step reuses the tessellation, and parts that project outside the region are culled (lines and mask
modes). On Bruno at 6.6x a first detail render took 1.4 s (every visible part tessellated finer), later ones 0.12 s.
"""
    replace_section(REPO / "docs" / "performance.md", busy_heading("## Desktop app", a.busy), body, "# Performance")
    print("wrote the Desktop app section of docs/performance.md")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=6)
    p.add_argument("--strokes", type=int, default=9, help="strokes measured alone")
    p.add_argument("--sequence", type=int, default=6, help="strokes measured one after the other, then undone")
    p.add_argument("--style", default="fill", choices=["fill", "lines", "rgba"])
    p.add_argument("--mode", default=None, help="render mode of the reprojected view (default: the app's)")
    p.add_argument("--cases", default=str(Path(tempfile.gettempdir()) / "toonstudio-bench-cases"))
    p.add_argument("--case", default="both", choices=["both", "spot", "bruno"])
    p.add_argument("--sample", action="store_true", help="the bundled sample only (--case bruno)")
    p.add_argument("--no-docs", action="store_true", help="do not write docs/performance.md")
    p.add_argument("--json", help="write the raw numbers here")
    p.add_argument("--pen-up", action="store_true",
                   help="pen-up to full frame at unseen angles, quiet and busy, into docs/performance.md")
    add_busy_option(p)
    a = p.parse_args()

    os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
    scratch = Path(tempfile.mkdtemp(prefix="toonstudio-ui-bench-"))
    os.environ["TOONSTUDIO_CONFIG_DIR"] = str(scratch / "config")
    os.environ["TOONSTUDIO_DATA_DIR"] = str(scratch / "data")
    from toonstudio.resources import sample_project
    which = "bruno" if a.sample else a.case
    cases = []
    if which in ("both", "spot"):
        cases.append(make_spot_case(Path(a.cases), a.style))
    if which in ("both", "bruno"):
        cases.append(sample_project().parent)

    from toonstudio.ui.app import application, create_window
    application()
    if a.pen_up:
        from toonstudio import pipeline
        from toonstudio.ui.scheduling import RESULTS
        results = []
        for on in (False, True):
            with busy(on):
                for case, whole in itertools.product(cases, (False, True)):
                    # the runs before would give back their models, and their solver state at these angles
                    for cache in (RESULTS, pipeline._REFINED_CACHE, pipeline._CONTOURS):
                        cache.clear()
                    w = create_window(autosave=False, remember_geometry=False)
                    w.resize(1280, 820)
                    w.show()
                    if not w.open_project(case / "project.json") or not wait_for(lambda: settled(w), 120) \
                            or w.result is None:
                        raise SystemExit(f"{case}: no model: {w.error}")
                    load = os.getloadavg()[0]
                    rows = bench_pen_up(w, whole=whole)
                    stroke = "the whole outline" if whole else "a twelfth of the outline"
                    skipped = [x["angle"] for x in rows if x["stroke_status"] == "skipped"]
                    if skipped:                 # the app skipped the stroke (e.g. a scribble): no solve to time
                        print(f"{case.name}, {stroke}: the app skipped the strokes at {skipped} degrees; left out")
                        rows = [x for x in rows if x["stroke_status"] != "skipped"]
                    sharp, first = [x["sharp_ms"] for x in rows], [x["to_view_ms"] for x in rows]
                    print(f"{case.name}, {stroke}, {'busy' if on else 'quiet'}: pen-up -> first frame (ms):",
                          " ".join(f"{x:.0f}" for x in first), f"median {med(first):.0f}, p90 {pct(first, 0.9):.0f}",
                          "; full frame:", " ".join(f"{x:.0f}" for x in sharp),
                          f"median {med(sharp):.0f}, p90 {pct(sharp, 0.9):.0f}",
                          "; pipeline:", " ".join(f"{x['pipeline_ms']:.0f}" for x in rows),
                          "; render:", " ".join(f"{x['render_ms']:.0f}" for x in rows),
                          "; stroke solve:", " ".join(f"{1000 * x['stages_s'].get('strokes', 0):.0f}" for x in rows),
                          "; reused:", " ".join(str(x["reused"]) for x in rows))
                    results.append({"case": case.name, "views": len(w.doc.project.views), "busy": on,
                                    "stroke": stroke, "skipped": len(skipped), "load": [load], "rows": rows})
                    w._close_confirmed = True
                    w.close()
        if a.json:
            Path(a.json).write_text(json.dumps(results, indent=1))
        if not a.no_docs:
            write_pen_up(results)
        return
    results = []
    with busy(a.busy):
        for case in cases:              # a window each; they share the render process
            w = create_window(autosave=False, remember_geometry=False)
            w.resize(1280, 820)
            w.show()
            results.append(run_case(w, case, a))
            w._close_confirmed = True
            w.close()
    if a.json:
        Path(a.json).write_text(json.dumps(results, indent=1))
    if which == "both" and not a.no_docs:
        write_docs(results, a)


if __name__ == "__main__":
    main()
