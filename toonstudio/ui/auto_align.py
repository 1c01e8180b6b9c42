"""Long jobs in the background: a piece of work on a project snapshot (Auto-align's
`pipeline.calibrate_project`, 7 to 9 s on the sample; a keyframe's registration) in a thread of
its own, cancellable at its progress points, under a window-modal progress dialog with Cancel.
The thread never touches the project or the widgets; the window applies what it sends."""
from __future__ import annotations

import threading
from typing import Callable

from PySide6.QtCore import Qt, QThread, Signal
from PySide6.QtWidgets import QProgressDialog, QWidget

from toonstudio import pipeline
from toonstudio.ui.worker import describe_error, lower_priority


class BackgroundJob(QThread):
    """Runs work(progress) once, then ends; progress(share done) raises pipeline.Cancelled once
    cancel() was called."""

    #: the share of the work done, 0..1
    progressed = Signal(float)
    #: what the work returned
    succeeded = Signal(object)
    #: one-line message
    failed = Signal(str)
    #: cancel() stopped it: nothing was changed
    cancelled = Signal()

    def __init__(self, work: Callable[[Callable[[float], None]], object], parent=None):
        super().__init__(parent)
        self.work = work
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
            result = self.work(progress)
        except pipeline.Cancelled:
            self.cancelled.emit()
            return
        except Exception as exc:  # noqa: BLE001 - every failure becomes a message in the UI
            self.failed.emit(describe_error(exc))
            return
        if self._cancel.is_set():
            self.cancelled.emit()
        else:
            self.succeeded.emit(result)


class AlignJob(BackgroundJob):
    """Calibrates `project`'s views (view 0's frame kept); with `propose`, proposes their angles
    from the drawings in their order instead (calibrate_project's propose). Succeeds with
    (the calibrated project, what changed: the views' old and new values)."""

    def __init__(self, project, parent=None, propose: bool = False):
        super().__init__(lambda progress: pipeline.calibrate_project(project, progress=progress, propose=propose),
                         parent)


def progress_dialog(parent: QWidget, job: BackgroundJob, name: str, title: str, text: str) -> QProgressDialog:
    """A window-modal progress dialog for `job` (shown now); its Cancel cancels the job. Hide it
    when the job ends (close() would emit canceled)."""
    dialog = QProgressDialog(text, "Cancel", 0, 100, parent)
    dialog.setObjectName(name)
    dialog.setWindowTitle(title)
    dialog.setWindowModality(Qt.WindowModality.WindowModal)
    dialog.setAutoReset(False)
    dialog.setAutoClose(False)
    dialog.setMinimumDuration(0)
    dialog.canceled.connect(job.cancel)
    job.progressed.connect(lambda fraction: dialog.setValue(round(100 * fraction)))
    dialog.show()
    return dialog
