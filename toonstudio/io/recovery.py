"""Recovery files: the unsaved project of a running session, offered again after a crash.

A session is told apart by a random id, never by its process id (a PID namespace or a wrap-around
gives the next session the crashed one's pid): it writes `recovery-<id>.json` and holds an
exclusive `fcntl.flock` on `recovery-<id>.lock` for as long as it runs. The kernel drops the lock
when the process ends, however it ends, so a recovery file whose lock nobody holds is an orphan to
offer. A restored orphan is adopted: its lock is taken and the file stays until this session's
own recovery file or a save has replaced it, so a second crash loses nothing.
"""
from __future__ import annotations

import fcntl
import json
import os
import time
import uuid
from dataclasses import dataclass
from pathlib import Path

from toonstudio.core.atomic import write_text_atomic
from toonstudio.core.files import read_bytes_limited
from toonstudio.io.project import MAX_PROJECT_BYTES, Project, parse_project

FORMAT = "toonstudio-recovery"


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


def _lock_path(file: Path) -> Path:
    return file.with_suffix(".lock")


def _try_lock(file: Path) -> int | None:
    """An fd holding the exclusive lock of recovery file `file`, or None if a live session holds it."""
    fd = os.open(_lock_path(file), os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o600)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        return None
    return fd


def _unlock(file: Path, fd: int) -> None:
    _lock_path(file).unlink(missing_ok=True)     # while still held: no one can take a lock file being removed
    os.close(fd)


def find_recoveries(folder) -> list[Recovery]:
    """Recovery files whose session is no longer running, newest first."""
    out = []
    for f in sorted(Path(folder).glob("recovery-*.json")):
        try:
            fd = _try_lock(f)
            if fd is None:
                continue                        # a running session's (this one's, or another's)
            _unlock(f, fd)
            data = json.loads(read_bytes_limited(f, MAX_PROJECT_BYTES))
            if data.get("format") != FORMAT:
                continue
            original = Path(data["path"]) if data.get("path") else None
            project = parse_project(data["project"], original or f, Path(data["folder"]), check_images=False,
                                    allow_outside=True)       # an unsaved project's drawings are anywhere
            out.append(Recovery(f, float(data.get("saved_at", f.stat().st_mtime)), original, project))
        except (OSError, ValueError, KeyError, TypeError):
            continue        # an unreadable recovery file is not worth a dialog
    return sorted(out, key=lambda r: -r.saved_at)


def remove_recovery(recovery: Recovery) -> None:
    """Delete an orphan recovery file the user chose to discard."""
    recovery.file.unlink(missing_ok=True)
    _lock_path(recovery.file).unlink(missing_ok=True)


class RecoverySession:
    """This session's recovery file, and the lock that says the session is alive."""

    def __init__(self, folder):
        self.folder = Path(folder)
        self.id = uuid.uuid4().hex
        self.file = self.folder / f"recovery-{self.id}.json"
        self._locks: dict[Path, int] = {}          # recovery file -> its lock fd: our own, and adopted ones

    def write(self, project: Project, path: Path | None) -> None:
        """Write the project (opened from `path`, None when untitled) atomically; then the
        adopted files it replaces go. Raises OSError (a read-only or full folder)."""
        self.folder.mkdir(parents=True, exist_ok=True)
        if self.file not in self._locks:
            fd = _try_lock(self.file)
            if fd is None:                          # a uuid4 is never in use: a broken folder
                raise OSError(f"cannot lock {_lock_path(self.file)}")
            self._locks[self.file] = fd
        data = {"format": FORMAT, "version": 2, "session": self.id, "saved_at": time.time(),
                "path": str(path) if path else None, "folder": str(project.folder),
                "project": project.to_dict()}
        write_text_atomic(self.file, json.dumps(data, indent=1))
        self._drop_adopted()

    def adopt(self, recovery: Recovery) -> None:
        """A restored recovery file is this session's until a write or a save replaces it."""
        fd = _try_lock(recovery.file)
        if fd is not None:
            self._locks[recovery.file] = fd

    def discard(self) -> None:
        """The work is saved (or the session closes cleanly): remove every file this session holds."""
        for file, fd in list(self._locks.items()):
            file.unlink(missing_ok=True)
            _unlock(file, fd)
            del self._locks[file]

    def _drop_adopted(self) -> None:
        for file, fd in list(self._locks.items()):
            if file != self.file:
                file.unlink(missing_ok=True)
                _unlock(file, fd)
                del self._locks[file]
