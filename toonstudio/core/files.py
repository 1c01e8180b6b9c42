"""Reading input files with bounded work: only regular files, only up to a size.

A FIFO would block a plain `open()` for ever and `/dev/zero` never ends, so a file is opened
without blocking (`O_NONBLOCK`: a FIFO opens at once), checked with `fstat` on the descriptor that
is then read (no window for a swap), and read no further than the limit.
"""
from __future__ import annotations

import errno
import os
import stat
from typing import BinaryIO


class FileReadError(ValueError):
    """A file that cannot be read as input; `reason` says why in words, never a temporary path."""

    def __init__(self, path, reason: str):
        self.path, self.reason = os.fspath(path), reason
        super().__init__(f"{self.path}: {reason}")


_REASONS = {errno.ENOENT: "file not found", errno.ELOOP: "a symbolic link loop, not a file",
            errno.EACCES: "permission denied", errno.EPERM: "permission denied",
            errno.ENOTDIR: "file not found (a folder on its path is a file)",
            errno.ENAMETOOLONG: "the path is too long for this system", errno.EISDIR: "a folder, not a file"}


def _kind(mode: int) -> str | None:
    """What a non-regular file is, in words; None for a regular file."""
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "a folder, not a file"
    if stat.S_ISFIFO(mode):
        return "a named pipe (FIFO), not a file"
    if stat.S_ISSOCK(mode):
        return "a socket, not a file"
    return "a device, not a file"


def describe_unusable(path) -> str | None:
    """Why `path` cannot be read as an input file (not found, a folder, a FIFO, a device, a link
    loop...), or None when it is a regular file. Never opens it."""
    try:
        return _kind(os.stat(path).st_mode)
    except OSError as exc:
        return _REASONS.get(exc.errno, exc.strerror or str(exc))


def open_limited(path, limit_bytes: int) -> BinaryIO:
    """Regular file `path` opened for reading, after checking on its descriptor that it is one
    and at most `limit_bytes` long. Raises FileReadError naming the file for anything else:
    missing, a folder, a FIFO, a device, a symbolic link loop, too big."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    except OSError as exc:
        raise FileReadError(path, _REASONS.get(exc.errno, exc.strerror or str(exc))) from None
    st = os.fstat(fd)
    kind = _kind(st.st_mode)
    if kind is None and st.st_size > limit_bytes:
        kind = f"too large ({st.st_size:,} bytes; the limit is {limit_bytes:,})"
    if kind is not None:
        os.close(fd)
        raise FileReadError(path, kind)
    return os.fdopen(fd, "rb")


def read_limited(path, fh: BinaryIO, limit_bytes: int, head: bytes = b"") -> bytes:
    """`head` and the rest of open file `fh`, at most `limit_bytes` in all (a file that grows
    while it is read stops there too)."""
    try:
        data = head + fh.read(limit_bytes + 1 - len(head))
    except OSError as exc:
        raise FileReadError(path, f"cannot read: {exc.strerror or exc}") from None
    if len(data) > limit_bytes:
        raise FileReadError(path, f"too large (over the limit of {limit_bytes:,} bytes)")
    return data


def read_bytes_limited(path, limit_bytes: int) -> bytes:
    """The contents of regular file `path`, at most `limit_bytes` long (see open_limited)."""
    with open_limited(path, limit_bytes) as fh:
        return read_limited(path, fh, limit_bytes)
