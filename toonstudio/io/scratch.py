"""The bytes of a file that a library writes only to a path (rhino3dm, Open CASCADE).

It writes into a private temporary folder and the bytes are read back, so that the caller
writes them atomically (core.atomic) and a failure never leaves half a file at the target.
"""
from __future__ import annotations

import os
import tempfile
from typing import Callable


def bytes_written_by(write: Callable[[str], object], suffix: str) -> bytes:
    """Call write(path) on a fresh path ending in suffix and return what it wrote. A write that
    returns False, or writes nothing, raises RuntimeError."""
    with tempfile.TemporaryDirectory(prefix="toonstudio-") as folder:
        path = os.path.join(folder, "export" + suffix)
        ok = write(path)
        if ok is False or not os.path.isfile(path):
            raise RuntimeError(f"the {suffix} writer failed (it wrote no file)")
        with open(path, "rb") as fh:
            return fh.read()
