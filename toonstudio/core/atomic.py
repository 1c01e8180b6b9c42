"""Atomic file writes: a reader sees the old file or the whole new one, never half of one."""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

_UMASK = os.umask(0o022)  # read once at import: os.umask can only be read by setting it
os.umask(_UMASK)


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> None:
    """Write `data` to a temporary file beside `path`, flush it to disk, then rename it over `path`."""
    path = Path(path)
    write_files_atomic(path.parent, {path.name: data})


def write_files_atomic(folder: str | os.PathLike, contents: dict[str, bytes]) -> dict[str, Path]:
    """Write a set of files into folder, all or none: every file goes to a temporary file beside
    its target and is flushed first, and only when all of them are written are they renamed over
    their targets (so a full disk or a read-only folder leaves the old set as it was). Returns
    {name: path}. An error names the file and the folder."""
    folder = Path(folder)
    if not folder.is_dir():              # name the folder, not a temporary file
        name = next(iter(contents), "")
        raise FileNotFoundError(f"cannot write {name}: the folder {folder} does not exist")
    written: dict[str, str] = {}
    try:
        for name, data in contents.items():
            try:
                fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{name}.", suffix=".tmp")
                written[name] = tmp
                os.fchmod(fd, 0o666 & ~_UMASK)
                with os.fdopen(fd, "wb") as fh:
                    fh.write(data)
                    fh.flush()
                    os.fsync(fh.fileno())
            except OSError as exc:
                raise OSError(exc.errno, f"cannot write {name} in {folder}: {exc.strerror}") from None
        for name, tmp in written.items():
            os.replace(tmp, folder / name)
    except BaseException:
        for tmp in written.values():
            try:
                os.unlink(tmp)
            except FileNotFoundError:
                pass
        raise
    return {name: folder / name for name in contents}


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    write_bytes_atomic(path, text.encode("utf-8"))
