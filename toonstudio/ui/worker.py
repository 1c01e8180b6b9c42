"""The background rebuild: one QThread that runs `pipeline.run` on immutable project snapshots.

The GUI thread only calls `submit` (which never blocks) and receives queued signals. Every job gets
a generation number; a newer `submit` makes the running job's `cancelled()` true, so it stops at its
next stage, and results of any generation but the latest are dropped by the receiver
(`is_current`). The worker never touches widgets or GL.

A request with `report=False` (the app's) is answered in two steps: `succeeded` with the model as
soon as it is made, then, still in this thread and still cancellable, `reported` with the same
model and the report's per-view IoU (`pipeline.complete_report`). The second step waits until the
GUI says the model is on screen (`model_shown`, at most REPORT_WAIT_S), so that it does not take
the cores from the render of the first frame. A job still solving a large stroke once it has run
PREVIEW_AFTER_S hands out its model after the stroke's next solve round (`previewed`, once), for a
first look while the rest of its rounds run.
"""
from __future__ import annotations

import os
import sys
import threading
import time

from PySide6.QtCore import QThread, Signal

from toonstudio import pipeline


#: how much nicer than the UI thread background work runs (Linux: per thread; elsewhere ignored)
BACKGROUND_NICE = int(os.environ.get("TOONSTUDIO_WORKER_NICE", 8))
#: the longest the report step waits for the model to be on screen
REPORT_WAIT_S = 3.0
#: how long a job runs before a stroke's solve round is shown while the next ones run. A stroke
#: along spot's whole outline takes 0.1 to 0.2 s to its first round's model, then two more rounds
#: of 0.1 s each; one along a twelfth of it is done in about 0.07 s, before a first look's frame
#: would be.
PREVIEW_AFTER_S = 0.08


def lower_priority(nice: int = BACKGROUND_NICE) -> None:
    """Make the calling thread yield the CPU to the UI thread when the cores are busy. On Linux a
    thread is a task with its own nice value; QThread.setPriority has no effect there under the
    default scheduler."""
    try:
        tid = threading.get_native_id()
        os.setpriority(os.PRIO_PROCESS, tid, min(19, os.getpriority(os.PRIO_PROCESS, tid) + nice))
    except (AttributeError, OSError):
        pass


def describe_error(exc: BaseException) -> str:
    """One line for the status bar and dialogs."""
    if isinstance(exc, (ValueError, OSError, RuntimeError)):
        return str(exc)
    return f"internal error ({type(exc).__name__}): {exc}"


class RebuildWorker(QThread):
    """Runs the latest submitted `RebuildRequest`; older ones are skipped or cancelled."""

    #: generation, stage name, fraction of that stage (0..1)
    progressed = Signal(int, str, float)
    #: generation, Reconstruction, seconds spent in the pipeline
    succeeded = Signal(int, object, float)
    #: generation, one-line message
    failed = Signal(int, str)
    #: generation, the Reconstruction of `succeeded` with its report completed
    reported = Signal(int, object)
    #: generation, a Model still being refined (pipeline.run's preview); its `succeeded` follows
    previewed = Signal(int, object)
    #: generation (a superseded job stopped early)
    cancelled = Signal(int)

    def __init__(self, parent=None, run_pipeline=None, complete_report=None):
        super().__init__(parent)
        self._run = run_pipeline or pipeline.run
        self._complete = complete_report or pipeline.complete_report
        self._lock = threading.Condition()
        self._generation = 0
        self._pending: tuple[int, object] | None = None
        self._stopping = False
        self._busy = False
        self._shown = threading.Event()

    # ---- GUI thread ------------------------------------------------------------------------
    def submit(self, request: pipeline.RebuildRequest) -> int:
        """Queue `request` (superseding anything older) and return its generation. Never blocks
        on a running job."""
        with self._lock:
            self._generation += 1
            self._pending = (self._generation, request)
            self._lock.notify()
            return self._generation

    def cancel_all(self) -> None:
        """Drop the pending job and stop the running one at its next stage."""
        with self._lock:
            self._generation += 1
            self._pending = None

    def model_shown(self, generation: int) -> None:
        """The model of `generation` is on screen: its report step may start."""
        if generation == self._generation:
            self._shown.set()

    def is_current(self, generation: int) -> bool:
        return generation == self._generation

    @property
    def generation(self) -> int:
        return self._generation

    @property
    def busy(self) -> bool:
        """True while a job is queued or running."""
        with self._lock:
            return self._busy or self._pending is not None

    def stop(self, timeout_ms: int = 10000) -> None:
        """Ask the thread to finish and wait for it (application exit only)."""
        with self._lock:
            self._stopping = True
            self._generation += 1
            self._pending = None
            self._lock.notify()
        self.wait(timeout_ms)

    # ---- worker thread ---------------------------------------------------------------------
    def run(self) -> None:  # noqa: D102 - QThread entry point
        lower_priority()
        while True:
            with self._lock:
                while self._pending is None and not self._stopping:
                    self._lock.wait()
                if self._stopping:
                    return
                generation, request = self._pending
                self._pending = None
                self._busy = True
            try:
                self._run_one(generation, request)
            finally:
                with self._lock:
                    self._busy = False
            self._warm_up()

    def _warm_up(self) -> None:
        """Once the first model is out, import the stroke solvers (the pipeline imports them only
        for a project with strokes: scipy, 0.3 s), so that the first stroke does not wait for them."""
        if self._run is pipeline.run and "toonstudio.refinement.apply" not in sys.modules:
            import toonstudio.refinement.apply  # noqa: F401

    def _run_one(self, generation: int, request) -> None:
        def stale() -> bool:
            return self._stopping or generation != self._generation

        def progress(stage: str, fraction: float) -> None:
            self.progressed.emit(generation, stage, float(fraction))

        previewed = False

        def preview(model) -> None:
            nonlocal previewed
            if not previewed and not stale() and time.perf_counter() - t0 >= PREVIEW_AFTER_S:
                previewed = True
                self.previewed.emit(generation, model)

        t0 = time.perf_counter()
        try:
            result = self._run(request, progress, stale, preview)
        except pipeline.Cancelled:
            self.cancelled.emit(generation)
            return
        except Exception as exc:  # noqa: BLE001 - every failure becomes a message in the UI
            self.failed.emit(generation, describe_error(exc))
            return
        if stale():
            self.cancelled.emit(generation)
            return
        self._shown.clear()
        self.succeeded.emit(generation, result, time.perf_counter() - t0)
        if getattr(request, "report", True):
            return
        waited = time.perf_counter()
        while not self._shown.wait(0.02) and time.perf_counter() - waited < REPORT_WAIT_S:
            if stale():
                self.cancelled.emit(generation)
                return
        try:
            result = self._complete(result, stale)
        except pipeline.Cancelled:
            self.cancelled.emit(generation)
            return
        except Exception as exc:  # noqa: BLE001 - the model stands; the report could not be made
            self.failed.emit(generation, describe_error(exc))
            return
        if not stale():
            self.reported.emit(generation, result)
