"""The one thread that owns the GL context. Every render and every export runs here.

Requests go into named slots ("canvas", "orbit", "export", ...). Each slot keeps only its newest
request, so a burst of edits renders once; results come back as queued signals carrying plain
values (QImage copies and numpy arrays), never GL objects. The GUI thread never waits on it.
"""
from __future__ import annotations

import threading
import time
from typing import Callable

from PySide6.QtCore import QThread, Signal

from toonstudio.render.model_views import ModelRenderer

Job = Callable[["RenderContext"], object]


class RenderContext:
    """What a job gets: one ModelRenderer per slot, all sharing this thread's Renderer, so the
    canvas and the orbit preview do not evict each other's tessellation."""

    def __init__(self):
        self._renderer = None
        self._per_slot: dict[str, ModelRenderer] = {}
        self._models: dict[str, object] = {}
        self.slot = ""

    def model_renderer(self, model=None) -> ModelRenderer:
        if self._renderer is None:
            from toonstudio.render.renderer import Renderer
            self._renderer = Renderer()
        mr = self._per_slot.get(self.slot)
        if mr is None:
            mr = self._per_slot[self.slot] = ModelRenderer(self._renderer)
        if model is not None:
            # ModelRenderer caches by id(model): keep the model alive so its id is not reused
            self._models[self.slot] = model
        return mr

    def close(self):
        self._per_slot.clear()
        self._models.clear()
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


class RenderService(QThread):
    #: slot, ticket, result of the job
    done = Signal(str, int, object)
    #: slot, ticket, one-line message
    failed = Signal(str, int, str)

    def __init__(self, parent=None):
        super().__init__(parent)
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

    # ---- render thread ---------------------------------------------------------------------
    def run(self) -> None:  # noqa: D102 - QThread entry point
        context = RenderContext()
        try:
            while True:
                with self._lock:
                    while not self._pending and not self._stopping:
                        self._lock.wait()
                    if self._stopping:
                        return
                    slot = next(iter(self._pending))
                    ticket, job = self._pending.pop(slot)
                    self._running_slot = slot
                context.slot = slot
                t0 = time.perf_counter()
                try:
                    result = job(context)
                except Exception as exc:  # noqa: BLE001 - reported to the UI, the thread lives on
                    from toonstudio.ui.worker import describe_error
                    self.failed.emit(slot, ticket, describe_error(exc))
                else:
                    self.last_seconds[slot] = time.perf_counter() - t0
                    self.done.emit(slot, ticket, result)
                finally:
                    with self._lock:
                        self._running_slot = None
        finally:
            context.close()
