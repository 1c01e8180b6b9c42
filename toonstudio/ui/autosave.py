"""Nothing lost: every 2 minutes an unsaved project is written to this session's recovery file
(io/recovery.py), and the next start offers to restore the files a crashed session left behind.

A failed write (a read-only or full data folder) is never silent: `failed` carries the message
for the status bar's indicator, and the write is retried every RETRY_MS until it succeeds
(`recovered` then clears the indicator). Saving or a clean exit deletes the session's files.
"""
from __future__ import annotations

import os
from pathlib import Path

from PySide6.QtCore import QObject, QTimer, Signal

from toonstudio.io.recovery import Recovery, RecoverySession

INTERVAL_MS = 120_000
#: how soon a failed autosave is tried again
RETRY_MS = 10_000


def interval_ms() -> int:
    """The autosave period; TOONSTUDIO_AUTOSAVE_MS overrides the 2 minutes (tests, benchmarks)."""
    try:
        return max(50, int(os.environ.get("TOONSTUDIO_AUTOSAVE_MS", INTERVAL_MS)))
    except ValueError:
        return INTERVAL_MS


class Autosave(QObject):
    """Writes the document's snapshot to this session's recovery file while it is dirty."""

    #: an autosave failed (the message); it is retried every RETRY_MS
    failed = Signal(str)
    #: an autosave succeeded after a failure
    recovered = Signal()

    def __init__(self, document, folder, interval: int | None = None, parent=None):
        super().__init__(parent)
        self.document = document
        self.session = RecoverySession(folder)
        self.last_error: str | None = None
        self.interval = interval or interval_ms()
        self.timer = QTimer(self)
        self.timer.setInterval(self.interval)
        self.timer.timeout.connect(self.save_now)
        self.timer.start()
        document.dirtyChanged.connect(self._dirty_changed)

    @property
    def file(self) -> Path:
        return self.session.file

    def save_now(self) -> bool:
        """Write the recovery file now if there is something unsaved. True when written."""
        doc = self.document
        if doc.project is None or not doc.dirty:
            return False
        try:
            self.session.write(doc.project, doc.path)
        except OSError as exc:
            self._fail(f"autosave failed: {exc.strerror or exc} ({self.session.folder})")
            return False
        if self.last_error is not None:
            self.last_error = None
            self.timer.setInterval(self.interval)
            self.recovered.emit()
        return True

    def adopt(self, recovery: Recovery) -> None:
        """Restored work stays in its recovery file until the next autosave or a save replaces it."""
        self.session.adopt(recovery)

    def discard(self) -> None:
        """Remove this session's recovery files (after a save, or on a clean exit)."""
        try:
            self.session.discard()
        except OSError as exc:
            self._fail(f"could not remove the recovery file: {exc.strerror or exc}")

    def _fail(self, message: str) -> None:
        self.last_error = message
        self.timer.setInterval(min(RETRY_MS, self.interval))
        self.failed.emit(message)

    def _dirty_changed(self, dirty: bool) -> None:
        if not dirty:
            self.discard()
