"""Reading turn-around drawings from disk.

``load_image(path)`` returns a uint8 array in OpenCV channel order:
(H, W) gray, (H, W, 3) BGR or (H, W, 4) BGRA. PNG, JPEG, TIFF, BMP, WebP and GIF (its first
frame) go through OpenCV (``IMREAD_UNCHANGED``, deeper images reduced to 8 bits), PSD through
psd-tools' composite, and OpenRaster (.ora) and Krita (.kra) files, zips that both keep the
flattened picture as ``mergedimage.png`` (as the OpenRaster specification asks, and Krita
writes into its own files too), through it.
Every failure raises ``ImageError`` naming the file and the reason.

The work is bounded before any is done: only a regular file (never a FIFO or a device) of at
most MAX_FILE_BYTES is read, its header's size is checked before the rest is read, and a PSD's
layers are checked against the pixel limit before psd-tools composites them.
"""
from __future__ import annotations

import io
import os
import re
import warnings
import zipfile

import cv2
import numpy as np

from toonstudio.core.files import FileReadError, open_limited, read_limited

# decoders report to us through ImageError, not by printing to stderr
cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)

__all__ = ["ImageError", "load_image", "read_image_bytes", "decode_image", "MAX_SIDE", "MAX_PIXELS",
           "MAX_FILE_BYTES", "SUPPORTED_EXTENSIONS"]

#: the largest accepted image side, pixels
MAX_SIDE = 16384
#: the largest accepted pixel count
MAX_PIXELS = 100_000_000
#: the largest image file read: MAX_PIXELS of 16-bit RGBA, uncompressed, and some metadata
MAX_FILE_BYTES = 8 * MAX_PIXELS + (16 << 20)
#: how much of a file is read first, for its header
_HEAD_BYTES = 1 << 16

_CV2_EXT = {".png", ".jpg", ".jpeg", ".jpe", ".tif", ".tiff", ".bmp", ".dib", ".webp", ".gif"}
#: zipped layered formats -> their name: the merged image is read
_ZIP_EXT = {".ora": "OpenRaster", ".kra": "Krita"}
SUPPORTED_EXTENSIONS = tuple(sorted(_CV2_EXT | {".psd"} | set(_ZIP_EXT)))


class ImageError(ValueError):
    """An image could not be read; the message names the file and the reason."""

    def __init__(self, path, reason: str):
        self.path = os.fspath(path)
        self.reason = reason
        super().__init__(f"{self.path}: {reason}")


def _check_size(path, w: int, h: int) -> None:
    if w <= 0 or h <= 0:
        raise ImageError(path, f"empty image ({w}x{h} pixels)")
    if w > MAX_SIDE or h > MAX_SIDE or w * h > MAX_PIXELS:
        raise ImageError(path, f"image too large ({w}x{h} pixels; the limit is {MAX_SIDE} px a side "
                               f"and {MAX_PIXELS // 1_000_000} Mpx)")


def _header_size(data: bytes):
    """(w, h) from the file header without decoding the pixels, or None if unknown. Raises
    ImageError for a header whose size Pillow refuses outright (a decompression bomb)."""
    if data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR" and len(data) >= 24:
        return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    try:
        from PIL import Image
    except ImportError:  # pragma: no cover - pillow comes with psd-tools
        return None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            with Image.open(io.BytesIO(data)) as im:
                return im.size
    except Image.DecompressionBombError as exc:     # its message has the pixel count, not the sides
        pixels = re.search(r"\((\d+) pixels\)", str(exc))
        count = f"{int(pixels[1]):,} pixels" if pixels else f"over {2 * Image.MAX_IMAGE_PIXELS:,} pixels"
        raise ImageError("", f"image too large ({count}; the limit is {MAX_SIDE} px a side "
                             f"and {MAX_PIXELS // 1_000_000} Mpx)") from None
    except Exception:  # noqa: BLE001 - any header failure (or a header past the first bytes): let the decoder decide
        return None


def _to_uint8(path, img: np.ndarray) -> np.ndarray:
    """Any decoded array -> uint8 (H, W), (H, W, 3) or (H, W, 4)."""
    if img.dtype == np.uint8:
        out = img
    elif img.dtype == np.uint16:
        out = ((img.astype(np.uint32) + 128) // 257).astype(np.uint8)
    elif img.dtype == np.bool_:
        out = img.astype(np.uint8) * 255
    elif np.issubdtype(img.dtype, np.floating):
        f = np.nan_to_num(img.astype(np.float64))
        if f.size and f.max() > 1.0:  # not a 0..1 image: assume 0..255
            f = f / 255.0
        out = np.clip(np.rint(f * 255.0), 0, 255).astype(np.uint8)
    elif np.issubdtype(img.dtype, np.integer):
        info = np.iinfo(img.dtype)
        f = (img.astype(np.float64) - info.min) / (info.max - info.min)
        out = np.clip(np.rint(f * 255.0), 0, 255).astype(np.uint8)
    else:
        raise ImageError(path, f"unsupported pixel type {img.dtype}")
    if out.ndim == 3:
        n = out.shape[2]
        if n == 1:
            out = out[..., 0]
        elif n == 2:  # gray + alpha
            bgr = cv2.cvtColor(np.ascontiguousarray(out[..., 0]), cv2.COLOR_GRAY2BGR)
            out = np.dstack([bgr, out[..., 1]])
        elif n > 4:
            out = out[..., :4]
        elif n not in (3, 4):
            raise ImageError(path, f"unsupported channel count {n}")
    elif out.ndim != 2:
        raise ImageError(path, f"unsupported image shape {img.shape}")
    _check_size(path, out.shape[1], out.shape[0])
    return np.ascontiguousarray(out)


def _decode_cv2(path, data: bytes) -> np.ndarray:
    _check_header(path, data)
    buf = np.frombuffer(data, dtype=np.uint8)
    try:
        img = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)
    except cv2.error as exc:
        raise ImageError(path, f"corrupt or undecodable image data ({exc.msg.strip() if hasattr(exc, 'msg') else exc})")
    if img is None:
        raise ImageError(path, "corrupt or undecodable image data")
    return _to_uint8(path, img)


def _check_header(path, head: bytes) -> None:
    try:
        size = _header_size(head)
    except ImageError as exc:
        raise ImageError(path, exc.reason) from None
    if size is not None:
        _check_size(path, *size)


def _load_psd(path, data: bytes) -> np.ndarray:
    try:
        from psd_tools import PSDImage
    except ImportError as exc:  # pragma: no cover
        raise ImageError(path, f"reading PSD needs psd-tools ({exc})")
    try:
        psd = PSDImage.open(io.BytesIO(data))
    except Exception as exc:  # noqa: BLE001 - psd-tools raises many kinds
        raise ImageError(path, f"corrupt or undecodable PSD data ({type(exc).__name__}: {exc})")
    _check_size(path, int(psd.width), int(psd.height))
    for layer in psd.descendants():              # compositing decodes every layer whole
        w, h = int(layer.width), int(layer.height)
        if w > MAX_SIDE or h > MAX_SIDE or w * h > MAX_PIXELS:
            raise ImageError(path, f"layer {layer.name!r} too large ({w}x{h} pixels; the limit is "
                                   f"{MAX_SIDE} px a side and {MAX_PIXELS // 1_000_000} Mpx)")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            pil = psd.composite()
    except Exception as exc:  # noqa: BLE001
        raise ImageError(path, f"could not composite the PSD layers ({type(exc).__name__}: {exc})")
    if pil is None:
        raise ImageError(path, "empty image (the PSD has no composite)")
    return _from_pil(path, pil)


def _from_pil(path, pil) -> np.ndarray:
    mode = pil.mode
    if mode in ("1", "L", "I;16", "I", "F"):
        a = np.asarray(pil)
        if mode == "I":
            a = np.clip(a, 0, 65535).astype(np.uint16)
        return _to_uint8(path, a)
    if mode == "LA":
        pil = pil.convert("RGBA")
    elif mode not in ("RGB", "RGBA"):
        pil = pil.convert("RGBA" if "A" in mode or "transparency" in pil.info else "RGB")
    a = np.asarray(pil)
    code = cv2.COLOR_RGBA2BGRA if a.shape[2] == 4 else cv2.COLOR_RGB2BGR
    return _to_uint8(path, cv2.cvtColor(np.ascontiguousarray(a), code))


def _load_merged(path, data: bytes, kind: str) -> np.ndarray:
    """The mergedimage.png of a zipped layered file (kind: OpenRaster or Krita)."""
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as z:
            try:
                info = z.getinfo("mergedimage.png")
            except KeyError:
                raise ImageError(path, f"not a valid {kind} file (no mergedimage.png in the archive)")
            if info.file_size > 4 * MAX_PIXELS + (1 << 20):
                raise ImageError(path, f"image too large (mergedimage.png is {info.file_size} bytes)")
            data = z.read(info)
    except ImageError:
        raise
    except (zipfile.BadZipFile, OSError, EOFError, RuntimeError, zipfile.LargeZipFile) as exc:
        raise ImageError(path, f"corrupt {kind} file (not a readable zip archive: {exc})")
    try:
        return _decode_cv2(path, data)
    except ImageError as exc:
        raise ImageError(path, f"{exc.reason} (in mergedimage.png)")


def read_image_bytes(path) -> bytes:
    """The bytes of a drawing's file, read only after the checks that bound the work: a
    supported extension, a regular file (not a FIFO, a device or a folder) of at most
    MAX_FILE_BYTES, and, where its first bytes tell, a pixel size within the limits."""
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    try:
        fh = open_limited(path, MAX_FILE_BYTES)
    except FileReadError as exc:
        raise ImageError(path, exc.reason) from None
    with fh:
        if ext not in SUPPORTED_EXTENSIONS:
            raise ImageError(path, f"unsupported image type {ext or '(no extension)'!r}; "
                                   f"supported: {', '.join(SUPPORTED_EXTENSIONS)}")
        try:
            head = fh.read(_HEAD_BYTES)
            if not head:
                raise ImageError(path, "empty file (0 bytes)")
            if ext not in _ZIP_EXT:              # a zip's header says nothing of the picture
                _check_header(path, head)
            return read_limited(path, fh, MAX_FILE_BYTES, head)
        except FileReadError as exc:
            raise ImageError(path, exc.reason) from None
        except OSError as exc:
            raise ImageError(path, f"cannot read the file ({exc.strerror or exc})") from None


def decode_image(path, data: bytes) -> np.ndarray:
    """Decode the bytes `read_image_bytes(path)` returned (see load_image)."""
    ext = os.path.splitext(os.fspath(path))[1].lower()
    if ext == ".psd":
        return _load_psd(path, data)
    if ext in _ZIP_EXT:
        return _load_merged(path, data, _ZIP_EXT[ext])
    return _decode_cv2(path, data)


def load_image(path) -> np.ndarray:
    """Read a drawing. Returns uint8 (H, W) gray, (H, W, 3) BGR or (H, W, 4) BGRA.

    Raises ImageError (a ValueError) naming the file for: a missing file, a folder, a FIFO or a
    device, an unsupported extension, corrupt or undecodable data, an absurd size (> MAX_SIDE
    px a side or > MAX_PIXELS pixels, a PSD layer too) and an empty (zero-size) image.
    """
    return decode_image(path, read_image_bytes(path))
