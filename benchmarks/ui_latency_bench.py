"""How responsive the desktop app stays while it rebuilds: UI-thread event latency and stroke latency.

On an 8-view 768 x 768 case of the shared benchmark (spot, made by toonbench make-case), the app
runs offscreen with its real event loop, driven by real mouse events (QTest):

* axis drags: a 60 Hz drag of view 2's axis, then the debounced rebuild in the worker and the
  renders in the render process. A 2 ms precise QTimer in the UI thread records every tick; the
  worst gap between ticks, from the first mouse press until the new model is on the canvas, is how
  long the UI thread could not react. Target: <= 100 ms.
* contour strokes: in the reprojected view at 22.5 degrees, a stroke drawn just outside the
  apparent contour; the time from the mouse release to the canvas showing the model rebuilt with
  that stroke. Target: median <= 300 ms.

    python benchmarks/ui_latency_bench.py [--repeats 6] [--strokes 9] [--style fill] [--mode lines]
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

from common import make_spot_case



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
    """Run callables one per interval inside the event loop (a 60 Hz mouse)."""
    from PySide6.QtCore import QTimer
    done = []
    for k, step in enumerate(steps):
        QTimer.singleShot(k * interval_ms, step)
    QTimer.singleShot(len(steps) * interval_ms, lambda: done.append(True))
    wait_for(lambda: bool(done))


def settled(w) -> bool:
    return (w.result is not None or w.error is not None) and not w.rebuilding and w.renderer.idle()


def mouse_drag(widget, points, button=None):
    from PySide6.QtCore import QPoint, Qt
    from PySide6.QtTest import QTest
    button = button or Qt.MouseButton.LeftButton
    pts = [QPoint(round(x), round(y)) for x, y in points]
    steps = [lambda: QTest.mousePress(widget, button, Qt.KeyboardModifier.NoModifier, pts[0])]
    steps += [lambda p=p: QTest.mouseMove(widget, p) for p in pts[1:]]
    steps += [lambda: QTest.mouseRelease(widget, button, Qt.KeyboardModifier.NoModifier, pts[-1])]
    play(steps)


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
        mouse_drag(w.canvas, path)
        t_release = time.perf_counter()
        wait_for(lambda: w.result is not before and bool(shown) and settled(w))
        gaps = probe.stop()
        w.canvasRendered.disconnect()
        out.append({"worst_gap_ms": 1000 * max(gaps), "p99_gap_ms": 1000 * sorted(gaps)[int(0.99 * len(gaps))],
                    "drag_ms": 1000 * (t_release - t0), "edit_to_view_ms": 1000 * (shown[0] - t_release),
                    "settled_ms": 1000 * (time.perf_counter() - t_release),
                    "pipeline_ms": 1000 * (w.last_rebuild_seconds or float("nan")),
                    "render_ms": 1000 * w.renderer.last_seconds.get("canvas", float("nan")), "ticks": len(gaps)})
    return out


def bench_strokes(w, n: int) -> list[dict]:
    """Each stroke alone on the unrefined model (undone after it is measured)."""
    import numpy as np
    from PySide6.QtCore import QPointF, Qt
    from PySide6.QtTest import QTest
    w.set_model_angle(22.5)
    w.set_tool("contour")
    wait_for(lambda: settled(w) and bool(w.canvas.contours))
    out = []
    for k in range(n):
        contours = sorted(w.canvas.contours, key=len, reverse=True)
        if not contours:
            raise RuntimeError("no apparent contours on the canvas")
        c = np.asarray(contours[0], float)
        m = len(c)
        start = (k * m // max(n, 1) + m // 7) % m
        seg = c[[(start + j) % m for j in range(0, max(8, m // 12), max(1, m // 240))]]
        centre = c.mean(0)
        outward = seg - centre
        outward /= np.linalg.norm(outward, axis=1, keepdims=True) + 1e-9
        target = seg + 6.0 * outward                       # 6 px outside the outline
        points = [w.canvas.to_widget(QPointF(*p)) for p in target]
        before = w.result
        shown = []
        w.canvasRendered.connect(lambda out, b=before: shown.append(time.perf_counter())
                                 if w.result is not b else None)
        probe = Probe()
        probe.start()
        mouse_drag(w.canvas, [(p.x(), p.y()) for p in points])
        t_release = time.perf_counter()
        ok = wait_for(lambda: bool(shown) and settled(w) and bool(w.canvas.contours), 60)
        gaps = probe.stop()
        pipeline_ms = 1000 * (w.last_rebuild_seconds or float("nan"))
        stages = dict(w.result.report.get("timings_s", {})) if w.result is not None else {}
        render_ms = 1000 * w.renderer.last_seconds.get("canvas", float("nan"))
        w.canvasRendered.disconnect()
        QTest.keyClick(w.canvas, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)   # one stroke at a time
        wait_for(lambda: settled(w) and bool(w.canvas.contours))
        out.append({"stroke_to_view_ms": 1000 * (shown[0] - t_release) if ok and shown else float("nan"),
                    "pipeline_ms": pipeline_ms, "render_ms": render_ms, "stages_s": stages,
                    "worst_gap_ms": 1000 * max(gaps), "points": len(points), "error": w.error})
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=6)
    p.add_argument("--strokes", type=int, default=9)
    p.add_argument("--style", default="fill", choices=["fill", "lines", "rgba"])
    p.add_argument("--mode", default=None, help="render mode of the reprojected view (default: the app's)")
    p.add_argument("--cases", default=str(Path(tempfile.gettempdir()) / "toonstudio-bench-cases"))
    p.add_argument("--sample", action="store_true", help="use the bundled sample (6 views, 512 px) instead")
    p.add_argument("--json", help="write the raw numbers here")
    a = p.parse_args()

    os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
    scratch = Path(tempfile.mkdtemp(prefix="toonstudio-ui-bench-"))
    os.environ["TOONSTUDIO_CONFIG_DIR"] = str(scratch / "config")
    os.environ["TOONSTUDIO_DATA_DIR"] = str(scratch / "data")
    if a.sample:
        from toonstudio.resources import sample_project
        case = sample_project().parent
    else:
        case = make_spot_case(Path(a.cases), a.style)

    from toonstudio.ui.app import application, create_window, settle_heap
    application()
    w = create_window(autosave=False, remember_geometry=False)
    w.resize(1280, 820)
    w.show()
    t0 = time.perf_counter()
    if not w.open_project(case / "project.json"):
        raise SystemExit(w.error_dialog.text())
    if a.mode:
        w.set_mode(a.mode)
    wait_for(lambda: settled(w), 120)
    if w.result is None:
        raise SystemExit(f"no model: {w.error}")
    settle_heap()                              # as `toonstudio gui` does once it is up
    print(f"case {case.name}: {len(w.doc.project.views)} views, first model in {time.perf_counter() - t0:.2f} s, "
          f"mode {w.mode}, cpus {os.cpu_count()}, load {os.getloadavg()[0]:.2f}")

    axis = bench_axis(w, a.repeats)
    worst = max(r["worst_gap_ms"] for r in axis)
    print("axis drags: worst UI-thread gap per edit (ms):", " ".join(f"{r['worst_gap_ms']:.0f}" for r in axis))
    print("  release -> new model on the canvas (ms):", " ".join(f"{r['edit_to_view_ms']:.0f}" for r in axis))
    print("  release -> everything settled, orbit preview too (ms):", " ".join(f"{r['settled_ms']:.0f}" for r in axis))
    print("  of which pipeline (ms):", " ".join(f"{r['pipeline_ms']:.0f}" for r in axis),
          "; last canvas render (ms):", " ".join(f"{r['render_ms']:.0f}" for r in axis))
    print(f"  worst gap {worst:.0f} ms (target <= 100)")

    if a.strokes <= 0:
        return
    strokes = bench_strokes(w, a.strokes)
    lat = [r["stroke_to_view_ms"] for r in strokes]
    med = statistics.median(lat)
    print("contour strokes: release -> updated view (ms):", " ".join(f"{x:.0f}" for x in lat))
    print("  of which pipeline (ms):", " ".join(f"{r['pipeline_ms']:.0f}" for r in strokes),
          "; canvas render (ms):", " ".join(f"{r['render_ms']:.0f}" for r in strokes))
    print("  pipeline stages (ms): strokes", " ".join(f"{1000 * r['stages_s'].get('strokes', 0):.0f}" for r in strokes),
          "; report", " ".join(f"{1000 * r['stages_s'].get('report', 0):.0f}" for r in strokes))
    print(f"  median {med:.0f} ms (target <= 300); worst UI gap during strokes "
          f"{max(r['worst_gap_ms'] for r in strokes):.0f} ms; errors: {[r['error'] for r in strokes if r['error']]}")
    if a.json:
        Path(a.json).write_text(json.dumps({"axis": axis, "strokes": strokes, "load": os.getloadavg()}, indent=1))
    w._close_confirmed = True
    w.close()


if __name__ == "__main__":
    main()
