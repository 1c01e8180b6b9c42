"""Image output shared by all render code."""
from __future__ import annotations

import cv2
import numpy as np

from toonstudio.core.atomic import write_bytes_atomic


def write_png(path, array) -> None:
    """Write `png_bytes(array)` to path, atomically: beside the target, then renamed over it."""
    write_bytes_atomic(path, png_bytes(array))


def png_bytes(array) -> bytes:
    """The PNG file of (H,W) gray, (H,W,3) RGB or (H,W,4) RGBA uint8/uint16 (bool -> 0/255)."""
    a = np.asarray(array)
    if a.dtype == bool:
        a = a.astype(np.uint8) * 255
    if a.dtype not in (np.uint8, np.uint16) or a.ndim not in (2, 3) or (a.ndim == 3 and a.shape[2] not in (1, 3, 4)):
        raise ValueError(f"write_png: unsupported array {a.dtype} {a.shape}")
    if a.ndim == 3 and a.shape[2] in (3, 4):
        a = cv2.cvtColor(a, cv2.COLOR_RGB2BGR if a.shape[2] == 3 else cv2.COLOR_RGBA2BGRA)
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(a))
    if not ok:
        raise OSError("PNG encoding failed")
    return buf.tobytes()
