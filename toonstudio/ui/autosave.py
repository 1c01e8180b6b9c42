"""Nothing lost: every 2 minutes an unsaved project is written to a recovery file, and the next start
offers to restore recovery files that a crashed session left behind.

Each session writes its own `recovery-<pid>.json` (atomically), so two running instances never
overwrite each other; a recovery file whose process is gone is an orphan to offer. Saving or a
clean exit deletes the session's file.
"""
from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

from PySide6.QtCore import QObject, QTimer

from toonstudio.core.atomic import write_text_atomic
from toonstudio.io.project import Project, parse_project

INTERVAL_MS = 120_000
FORMAT = "toonstudio-recovery"


def interval_ms() -> int:
    """The autosave period; TOONSTUDIO_AUTOSAVE_MS overrides the 2 minutes (tests, benchmarks)."""
    try:
        return max(50, int(os.environ.get("TOONSTUDIO_AUTOSAVE_MS", INTERVAL_MS)))
    except ValueError:
        return INTERVAL_MS


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except OSError:
        return False
    return True


@dataclass(frozen=True)
class Recovery:
    file: Path
    saved_at: float
    original: Path | None        # the project file it was opened from, None when untitled
    project: Project

    @property
    def title(self) -> str:
        when = time.strftime("%Y-%m-%d %H:%M", time.localtime(self.saved_at))
        where = str(self.original) if self.original else "an untitled project"
        return f"{self.project.name!r} ({where}), autosaved {when}"


def find_recoveries(folder) -> list[Recovery]:
    """Recovery files left by sessions that are no longer running, newest first."""
    out = []
    for f in sorted(Path(folder).glob("recovery-*.json")):
        try:
            data = json.loads(f.read_text(encoding="utf-8"))
            if data.get("format") != FORMAT or _alive(int(data.get("pid", -1))):
                continue
            original = Path(data["path"]) if data.get("path") else None
            project = parse_project(data["project"], original or f, Path(data["folder"]), check_images=False)
            out.append(Recovery(f, float(data.get("saved_at", f.stat().st_mtime)), original, project))
        except (OSError, ValueError, KeyError, TypeError):
            continue        # an unreadable recovery file is not worth a dialog
    return sorted(out, key=lambda r: -r.saved_at)


class Autosave(QObject):
    """Writes the document's snapshot to this session's recovery file while it is dirty."""

    def __init__(self, document, folder, interval: int | None = None, parent=None):
        super().__init__(parent)
        self.document = document
        self.folder = Path(folder)
        self.file = self.folder / f"recovery-{os.getpid()}.json"
        self.last_error: str | None = None
        self.timer = QTimer(self)
        self.timer.setInterval(interval or interval_ms())
        self.timer.timeout.connect(self.save_now)
        self.timer.start()
        document.dirtyChanged.connect(self._dirty_changed)

    def save_now(self) -> bool:
        """Write the recovery file now if there is something unsaved. True when written."""
        doc = self.document
        if doc.project is None or not doc.dirty:
            return False
        data = {"format": FORMAT, "version": 1, "pid": os.getpid(), "saved_at": time.time(),
                "path": str(doc.path) if doc.path else None, "folder": str(doc.project.folder),
                "project": doc.project.to_dict()}
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            write_text_atomic(self.file, json.dumps(data, indent=1))
        except OSError as exc:
            self.last_error = f"autosave failed: {exc}"
            return False
        self.last_error = None
        return True

    def discard(self) -> None:
        """Remove this session's recovery file (after a save, or on a clean exit)."""
        try:
            self.file.unlink()
        except FileNotFoundError:
            pass
        except OSError as exc:
            self.last_error = f"could not remove {self.file}: {exc}"

    def _dirty_changed(self, dirty: bool) -> None:
        if not dirty:
            self.discard()
