"""The render queue: one QThread that hands render jobs, newest first per slot, to the render backend.

Requests go into named slots ("canvas", "orbit", "export", ...). Each slot keeps only its newest
request, so a burst of edits renders once. The thread passes each job to the backend (by default
the render process that owns the GL context, see `render_process`) and returns the result as a
queued signal carrying plain values (a job may answer twice: a draft frame, then the full one).
The GUI thread never waits on it and never runs GL.
"""
from __future__ import annotations

import threading
import time
from typing import Callable

from PySide6.QtCore import QThread, Signal

Job = Callable[[object], object]


class RenderService(QThread):
    #: slot, ticket, result of the job
    done = Signal(str, int, object)
    #: slot, ticket, one-line message
    failed = Signal(str, int, str)

    def __init__(self, parent=None, backend_factory=None):
        super().__init__(parent)
        from toonstudio.ui.render_process import make_backend
        self._factory = backend_factory or make_backend
        self._lock = threading.Condition()
        self._pending: dict[str, tuple[int, Job]] = {}
        self._ticket = 0
        self._latest: dict[str, int] = {}
        self._stopping = False
        self._running_slot: str | None = None
        self.last_seconds: dict[str, float] = {}

    # ---- GUI thread ------------------------------------------------------------------------
    def request(self, slot: str, job: Job) -> int:
        """Queue `job` in `slot`, replacing an older request there. Returns its ticket."""
        with self._lock:
            self._ticket += 1
            self._pending[slot] = (self._ticket, job)
            self._latest[slot] = self._ticket
            self._lock.notify()
            return self._ticket

    def withdraw(self, slot: str) -> None:
        """Forget what `slot` asked for: a queued job is dropped, a running one's result will not
        be current (the slot is served otherwise, e.g. from frames already made)."""
        with self._lock:
            self._ticket += 1
            self._pending.pop(slot, None)
            self._latest[slot] = self._ticket

    def is_current(self, slot: str, ticket: int) -> bool:
        return self._latest.get(slot) == ticket

    def idle(self) -> bool:
        with self._lock:
            return not self._pending and self._running_slot is None

    def stop(self, timeout_ms: int = 10000) -> None:
        with self._lock:
            self._stopping = True
            self._pending.clear()
            self._lock.notify()
        self.wait(timeout_ms)

    # ---- render queue thread ---------------------------------------------------------------
    def run(self) -> None:  # noqa: D102 - QThread entry point
        backend = self._factory()
        try:
            while True:
                with self._lock:
                    while not self._pending and not self._stopping:
                        self._lock.wait()
                    if self._stopping:
                        return
                    # canvas first: it is what the artist looks at
                    slot = "canvas" if "canvas" in self._pending else next(iter(self._pending))
                    ticket, job = self._pending.pop(slot)
                    self._running_slot = slot
                t0 = time.perf_counter()
                try:
                    result = backend.run(slot, job, lambda first: self.done.emit(slot, ticket, first))
                except Exception as exc:  # noqa: BLE001 - reported to the UI, the queue lives on
                    from toonstudio.ui.worker import describe_error
                    self.failed.emit(slot, ticket, describe_error(exc))
                else:
                    self.last_seconds[slot] = time.perf_counter() - t0
                    self.done.emit(slot, ticket, result)
                finally:
                    with self._lock:
                        self._running_slot = None
        finally:
            backend.close()
