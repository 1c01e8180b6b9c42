"""numpy images to QImage, for the canvas and the previews."""
from __future__ import annotations

import numpy as np
from PySide6.QtGui import QImage


def to_qimage(a: np.ndarray) -> QImage:
    """(H, W) gray, (H, W, 3) RGB or (H, W, 4) RGBA uint8 -> a QImage that owns its pixels."""
    a = np.ascontiguousarray(a)
    h, w = a.shape[:2]
    if a.ndim == 2:
        fmt = QImage.Format.Format_Grayscale8
    elif a.shape[2] == 4:
        fmt = QImage.Format.Format_RGBA8888
    elif a.shape[2] == 3:
        fmt = QImage.Format.Format_RGB888
    else:
        raise ValueError(f"to_qimage: unsupported array {a.shape}")
    return QImage(a.data, w, h, a.strides[0], fmt).copy()


def tinted_mask(mask: np.ndarray, rgba: tuple[int, int, int, int]) -> QImage:
    """A bool mask (H, W) as a translucent colour layer."""
    out = np.zeros(mask.shape + (4,), np.uint8)
    out[mask] = rgba
    return to_qimage(out)


def rgb_of(image: np.ndarray) -> np.ndarray:
    """An OpenCV-order image (gray, BGR or BGRA) as gray, RGB or RGBA for to_qimage."""
    if image.ndim == 2:
        return image
    if image.shape[2] == 4:
        return image[..., [2, 1, 0, 3]]
    return image[..., ::-1]
