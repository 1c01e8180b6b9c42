"""Reading turn-around drawings from disk.

``load_image(path)`` returns a uint8 array in OpenCV channel order:
(H, W) gray, (H, W, 3) BGR or (H, W, 4) BGRA. PNG, JPEG, TIFF, BMP, WebP and GIF (its first
frame) go through OpenCV (``IMREAD_UNCHANGED``, deeper images reduced to 8 bits), PSD through
psd-tools' composite, and OpenRaster (.ora) and Krita (.kra) files, zips that both keep the
flattened picture as ``mergedimage.png`` (as the OpenRaster specification asks, and Krita
writes into its own files too), through it.
``load_layers(path)`` returns a Krita .kra file's paint layers, each as (H, W, 4) BGRA uint8 of
the canvas's size, for drawings whose layers are the character's parts.
Every failure raises ``ImageError`` naming the file and the reason.

The work is bounded before any is done: only a regular file (never a FIFO or a device) of at
most MAX_FILE_BYTES is read, its header's size is checked before the rest is read, a PSD's
layers are checked against the pixel limit before psd-tools composites them, and a .kra's layers
against MAX_LAYER_PIXELS before their tiles are decoded.
"""
from __future__ import annotations

import io
import os
import re
import warnings
import xml.etree.ElementTree as ET
import zipfile
import zlib
from typing import NamedTuple

import cv2
import numpy as np

from toonstudio.core.files import FileReadError, open_limited, read_limited

# decoders report to us through ImageError, not by printing to stderr
cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)

__all__ = ["ImageError", "ImageLayer", "load_image", "load_layers", "read_image_bytes", "decode_image",
           "MAX_SIDE", "MAX_PIXELS", "MAX_LAYER_PIXELS", "MAX_FILE_BYTES", "SUPPORTED_EXTENSIONS"]

#: the largest accepted image side, pixels
MAX_SIDE = 16384
#: the largest accepted pixel count
MAX_PIXELS = 100_000_000
#: the largest image file read: MAX_PIXELS of 16-bit RGBA, uncompressed, and some metadata
MAX_FILE_BYTES = 8 * MAX_PIXELS + (16 << 20)
#: the most pixels the layers of one file may hold together (each layer is the canvas's size)
MAX_LAYER_PIXELS = 4 * MAX_PIXELS
#: how much of a file is read first, for its header
_HEAD_BYTES = 1 << 16

_CV2_EXT = {".png", ".jpg", ".jpeg", ".jpe", ".tif", ".tiff", ".bmp", ".dib", ".webp", ".gif"}
#: zipped layered formats -> their name: the merged image is read
_ZIP_EXT = {".ora": "OpenRaster", ".kra": "Krita"}
SUPPORTED_EXTENSIONS = tuple(sorted(_CV2_EXT | {".psd"} | set(_ZIP_EXT)))
#: what reading a damaged zip archive raises
_ZIP_ERRORS = (zipfile.BadZipFile, zipfile.LargeZipFile, OSError, EOFError, RuntimeError,
               NotImplementedError, zlib.error)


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
    except _ZIP_ERRORS as exc:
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


class ImageLayer(NamedTuple):
    """A paint layer: its name and its pixels, (H, W, 4) BGRA uint8 of the canvas's size with the
    layer's drawing at its offset (transparent, or the layer's default pixel, elsewhere)."""
    name: str
    image: np.ndarray


#: Krita's tiled pixel data (KisTiledDataManager::read, version 2): this header, then per tile
#: "x,y,LZF,<size>" and <size> bytes
_KRA_HEADER = re.compile(rb"VERSION (\d{1,9})\nTILEWIDTH (\d{1,9})\nTILEHEIGHT (\d{1,9})\n"
                         rb"PIXELSIZE (\d{1,9})\nDATA (\d{1,9})\n")
_KRA_TILE_HEADER = re.compile(rb"(-?\d{1,10}),(-?\d{1,10}),LZF,(\d{1,9})\n")
_KRA_TILE = 64
_KRA_TILE_BYTES = _KRA_TILE * _KRA_TILE * 4
#: the largest maindoc.xml read
_KRA_XML_BYTES = 16 << 20


def load_layers(path) -> list[ImageLayer]:
    """The paint layers of a Krita .kra drawing, top first, those inside groups included (a group
    adds no offset: Krita stores its layers' offsets in the canvas's frame). Every paint layer
    is read whether shown or hidden; its opacity, blending mode and masks are not applied.

    Only 8-bit RGBA paint layers (and groups) are read; any other layer or colour space is
    refused. Raises ImageError naming the file as load_image does, and the layer where one is
    at fault: a missing or corrupt tile, an unsupported layer, layers that hold more than
    MAX_LAYER_PIXELS pixels together (their canvas-sized images, or their tiles).
    """
    path = os.fspath(path)
    if os.path.splitext(path)[1].lower() != ".kra":
        raise ImageError(path, "layers are read from Krita .kra files only")
    data = read_image_bytes(path)
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as z:
            return _kra_layers(path, z)
    except _ZIP_ERRORS as exc:
        raise ImageError(path, f"corrupt Krita file (not a readable zip archive: {exc})")


def _local(tag: str) -> str:
    return tag.rpartition("}")[2]                 # Krita's maindoc.xml has a default namespace


def _kra_layers(path, z: zipfile.ZipFile) -> list[ImageLayer]:
    try:
        info = z.getinfo("maindoc.xml")
    except KeyError:
        raise ImageError(path, "not a valid Krita file (no maindoc.xml in the archive)") from None
    if info.file_size > _KRA_XML_BYTES:
        raise ImageError(path, f"maindoc.xml too large ({info.file_size:,} bytes)")
    try:
        image = next(e for e in ET.fromstring(z.read(info)) if _local(e.tag) == "IMAGE")
        w, h = int(image.get("width", "")), int(image.get("height", ""))
    except (ET.ParseError, StopIteration, ValueError) as exc:
        raise ImageError(path, f"corrupt Krita file (maindoc.xml has no readable image: {exc})") from None
    _check_size(path, w, h)
    layers = [layer for e in image if _local(e.tag) == "layers"
              for layer in _kra_paint_layers(path, e, image.get("colorspacename", "RGBA"))]
    if len(layers) * w * h > MAX_LAYER_PIXELS:
        raise ImageError(path, f"too many layers for the canvas ({len(layers)} of {w}x{h} pixels; the "
                               f"limit is {MAX_LAYER_PIXELS // 1_000_000} Mpx in all)")
    entries = []
    for name, filename, _ in layers:
        location = f"{image.get('name', '')}/layers/{filename}"
        try:
            entries.append(z.getinfo(location))
        except KeyError:
            raise ImageError(path, f"not a valid Krita file (layer {name!r} has no pixel data: "
                                   f"{location} is missing)") from None
    if sum(info.file_size for info in entries) > MAX_FILE_BYTES:
        raise ImageError(path, f"layer data too large (over {MAX_FILE_BYTES:,} bytes)")
    out, tiles = [], 0
    for (name, _, offset), info in zip(layers, entries):
        blob = z.read(info)
        head = _KRA_HEADER.match(blob)
        if head is None or int(head[1]) != 2:
            raise ImageError(path, f"layer {name!r} is not in Krita's tiled format (version 2)")
        if (int(head[2]), int(head[3]), int(head[4])) != (_KRA_TILE, _KRA_TILE, 4):
            raise ImageError(path, f"layer {name!r} has {int(head[2])}x{int(head[3])} tiles of "
                                   f"{int(head[4])} bytes a pixel (64x64 tiles of 4 are read)")
        tiles += int(head[5])
        if tiles * _KRA_TILE * _KRA_TILE > MAX_LAYER_PIXELS:
            raise ImageError(path, f"layers too large (at least {tiles} tiles of 64x64 pixels; the "
                                   f"limit is {MAX_LAYER_PIXELS // 1_000_000} Mpx in all)")
        try:
            fill = z.getinfo(info.filename + ".defaultpixel")
        except KeyError:
            fill = None
        canvas = np.empty((h, w, 4), np.uint8)
        canvas[:] = np.frombuffer(z.read(fill), np.uint8) if fill and fill.file_size == 4 else 0  # as Krita
        _kra_paint_tiles(path, name, blob, head.end(), int(head[5]), canvas, *offset)
        out.append(ImageLayer(name, canvas))
    return out


def _kra_paint_layers(path, layers, colorspace: str):
    """(name, file name, (x, y) offset) of the paint layers under a <layers> element, depth
    first, groups opened; `colorspace` is the image's, for layers that name none."""
    for el in layers:
        if _local(el.tag) != "layer":
            continue
        name, kind = el.get("name", "No Name"), el.get("nodetype", "")
        space = el.get("colorspacename", colorspace)
        if kind == "grouplayer":
            for sub in el:
                if _local(sub.tag) == "layers":
                    yield from _kra_paint_layers(path, sub, colorspace)
        elif kind != "paintlayer":
            raise ImageError(path, f"layer {name!r} is a {kind or 'untyped'} layer; only paint layers "
                                   f"and groups are read (convert it to a paint layer in Krita, or delete it)")
        elif space != "RGBA":
            raise ImageError(path, f"layer {name!r} is in colour space {space!r}; only 8-bit RGBA "
                                   f"paint layers are read (Image > Convert Image Color Space)")
        else:
            try:
                offset = int(el.get("x", "0")), int(el.get("y", "0"))
            except ValueError:
                raise ImageError(path, f"corrupt Krita file (layer {name!r} has a bad offset)") from None
            yield name, el.get("filename", name), offset


def _kra_paint_tiles(path, name: str, blob: bytes, pos: int, count: int, canvas: np.ndarray,
                     dx: int, dy: int) -> None:
    """Paint a layer's `count` tiles from blob[pos:] into `canvas`, the layer offset by (dx, dy);
    tiles off the canvas are skipped undecoded."""
    h, w = canvas.shape[:2]
    seen = set()
    for _ in range(count):
        m = _KRA_TILE_HEADER.match(blob, pos)
        if m is None:
            raise ImageError(path, f"corrupt layer {name!r} (a bad or missing tile header at byte {pos})")
        tx, ty, size = int(m[1]), int(m[2]), int(m[3])
        body, pos = blob[m.end():m.end() + size], m.end() + size
        if len(body) != size or (tx, ty) in seen:
            raise ImageError(path, f"corrupt layer {name!r} (tile {tx},{ty} is cut short or repeated)")
        seen.add((tx, ty))
        x0, y0 = tx + dx, ty + dy
        cx0, cy0, cx1, cy1 = max(x0, 0), max(y0, 0), min(x0 + _KRA_TILE, w), min(y0 + _KRA_TILE, h)
        if cx0 >= cx1 or cy0 >= cy1:
            continue
        tile = _kra_tile(body)
        if tile is None:
            raise ImageError(path, f"corrupt layer {name!r} (tile {tx},{ty} does not decode to 64x64 pixels)")
        canvas[cy0:cy1, cx0:cx1] = tile[cy0 - y0:cy1 - y0, cx0 - x0:cx1 - x0]


def _kra_tile(body: bytes):
    """A tile's (64, 64, 4) BGRA pixels from its stored bytes, or None if they are corrupt: a flag
    byte, then the pixels as they are (0) or LZF-compressed in planes, every pixel's first byte,
    then every second... (1; KisTileCompressor2::decompressTileData and delinearizeColors)."""
    if body[:1] == b"\0" and len(body) == _KRA_TILE_BYTES + 1:
        return np.frombuffer(body, np.uint8, offset=1).reshape(_KRA_TILE, _KRA_TILE, 4)
    if body[:1] == b"\1":
        planes = _lzf_decompress(body, 1, _KRA_TILE_BYTES)
        if planes is not None:
            return np.frombuffer(planes, np.uint8).reshape(4, _KRA_TILE, _KRA_TILE).transpose(1, 2, 0)
    return None


def _lzf_decompress(src: bytes, start: int, size: int):
    """src[start:] decompressed, if it is LZF data of exactly `size` bytes; else None. The format
    is liblzf's (lzf_d.c), which Krita's kis_lzf_compression.cpp also writes: a control byte
    c < 32 is followed by c + 1 literal bytes; otherwise it is a back reference of length
    (c >> 5) + 2 (where c >> 5 is 7, the next byte is added to it) to the byte
    ((c & 31) << 8) + next byte + 1 back, which may overlap the bytes it writes."""
    out = bytearray()
    i, n = start, len(src)
    try:
        while i < n:
            c = src[i]
            i += 1
            if c < 32:
                out += src[i:i + c + 1]
                i += c + 1
                continue
            length = c >> 5
            if length == 7:
                length += src[i]
                i += 1
            back = ((c & 31) << 8) + src[i] + 1
            i += 1
            length += 2
            ref = len(out) - back
            if ref < 0:
                return None
            if back >= length:
                out += out[ref:ref + length]
            else:                                  # overlapping: the last `back` bytes repeated
                out += (out[ref:] * (length // back + 1))[:length]
            if len(out) > size:
                return None
    except IndexError:                             # a reference cut off at the end
        return None
    return bytes(out) if len(out) == size and i == n else None
