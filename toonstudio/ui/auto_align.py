"""Auto-align views in the background: `pipeline.calibrate_project` on a project snapshot, in a
thread of its own (several seconds: 7 to 9 s on the sample), cancellable at its progress points.
The thread never touches the project or the widgets; the window applies what it sends."""
from __future__ import annotations

import threading

from PySide6.QtCore import QThread, Signal

from toonstudio import pipeline
from toonstudio.ui.worker import describe_error, lower_priority


class AlignJob(QThread):
    """Calibrates `project`'s views (view 0's frame kept) once, then ends; with `propose`, proposes
    their angles from the drawings in their order instead (calibrate_project's propose)."""

    #: the share of the work done, 0..1
    progressed = Signal(float)
    #: the calibrated project and what changed (calibrate_project's: views' old and new values)
    succeeded = Signal(object, object)
    #: one-line message
    failed = Signal(str)
    #: cancel() stopped it: nothing was changed
    cancelled = Signal()

    def __init__(self, project, parent=None, propose: bool = False):
        super().__init__(parent)
        self.project, self.propose = project, propose
        self._cancel = threading.Event()

    def cancel(self) -> None:
        """Stop at the next progress point (any thread)."""
        self._cancel.set()

    def run(self) -> None:  # noqa: D102 - QThread entry point
        lower_priority()

        def progress(fraction: float) -> None:
            if self._cancel.is_set():
                raise pipeline.Cancelled()
            self.progressed.emit(float(fraction))

        try:
            project, change = pipeline.calibrate_project(self.project, progress=progress, propose=self.propose)
        except pipeline.Cancelled:
            self.cancelled.emit()
            return
        except Exception as exc:  # noqa: BLE001 - every failure becomes a message in the UI
            self.failed.emit(describe_error(exc))
            return
        if self._cancel.is_set():
            self.cancelled.emit()
        else:
            self.succeeded.emit(project, change)
