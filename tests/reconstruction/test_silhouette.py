"""Reading drawings and extracting silhouettes, against toonbench's reference rule and by construction."""
import math
import struct
import zipfile
import zlib

import cv2
import numpy as np
import pytest

from toonstudio.reconstruction.images import ImageError, load_image
from toonstudio.reconstruction.silhouette import SilhouetteError, silhouette_mask



def iou(a, b):
    return float((a & b).sum() / max((a | b).sum(), 1))


# ----------------------------------------------------------------------------- benchmark cases

@pytest.mark.parametrize("style", ["fill", "lines", "rgba"])
def test_benchmark_styles_match_reference(spot_cases, toonbench, style):
    views = sorted((spot_cases[style] / "views").glob("view_*.png"))
    assert len(views) == 8
    for p in views:
        img = load_image(p)
        ours = silhouette_mask(img)
        ref = toonbench.silhouette_of(cv2.imread(str(p), cv2.IMREAD_UNCHANGED))
        assert ours.shape == ref.shape and ours.dtype == bool
        assert iou(ours, ref) >= 0.995, (style, p.name, iou(ours, ref))


def test_line_art_boundary_is_the_stroke_centre_line(spot_cases):
    """The lines style draws a 5 px stroke centred on the true silhouette's boundary pixels."""
    gt = cv2.imread(str(spot_cases["lines"] / "gt" / "mask_0.0.png"), cv2.IMREAD_GRAYSCALE) > 127
    ours = silhouette_mask(load_image(spot_cases["lines"] / "views" / "view_00.png"))
    assert iou(ours, gt) >= 0.99


# ----------------------------------------------------------------------------- by construction

def ring_drawing(radius=60, thickness=3, size=200, gap_at_deg=None, gap_px=2):
    """A circle outline on white paper, optionally with a gap of gap_px pixels (along the stroke)."""
    img = np.full((size, size), 255, np.uint8)
    c = size / 2
    cv2.circle(img, (int(c), int(c)), radius, 0, thickness)
    if gap_at_deg is not None:
        t = math.radians(gap_at_deg)
        p = np.array([c + radius * math.cos(t), c + radius * math.sin(t)])
        tangent = np.array([-math.sin(t), math.cos(t)])
        yy, xx = np.mgrid[0:size, 0:size]
        along = (xx + 0.5 - p[0]) * tangent[0] + (yy + 0.5 - p[1]) * tangent[1]
        near = np.hypot(xx + 0.5 - p[0], yy + 0.5 - p[1]) < thickness + 4
        # clear every pixel whose centre lies in a band gap_px wide across the stroke
        img[near & (np.abs(along) < gap_px / 2)] = 255
    return img


@pytest.mark.parametrize("where", [0, 30, 45, 90, 200])
@pytest.mark.parametrize("thickness", [1, 3])
def test_two_pixel_gap_does_not_leak(where, thickness):
    img = ring_drawing(thickness=thickness, gap_at_deg=where, gap_px=2)
    # the gap really is open: without closing the interior leaks out
    leaked = silhouette_mask(img, gap_px=0)
    assert leaked.sum() < 0.3 * math.pi * 60 ** 2
    sil = silhouette_mask(img, gap_px=2)
    assert sil.sum() == pytest.approx(math.pi * 60 ** 2, rel=0.05)


@pytest.mark.parametrize("gap", [1, 3, 4, 6])
@pytest.mark.parametrize("where", [0, 30, 45, 60])
def test_gap_up_to_gap_px_does_not_leak(gap, where):
    for thickness in (1, 3):
        img = ring_drawing(thickness=thickness, gap_at_deg=where, gap_px=gap)
        assert silhouette_mask(img, gap_px=gap).sum() == pytest.approx(math.pi * 60 ** 2, rel=0.05)


def test_gap_closing_keeps_a_closed_outline_as_is():
    img = ring_drawing(thickness=3)
    assert np.array_equal(silhouette_mask(img, gap_px=0), silhouette_mask(img, gap_px=2))


def test_gap_closing_leaves_narrow_notches_outside():
    """A filled figure with a 2 px slot cut into it: the slot stays background."""
    img = np.full((120, 120), 255, np.uint8)
    img[20:100, 20:100] = 0
    img[20:80, 59:61] = 255  # a slot 2 px wide, open at the top
    a = silhouette_mask(img, gap_px=0)
    b = silhouette_mask(img, gap_px=2)
    assert not a[20:80, 59:61].any()
    assert np.array_equal(a, b)


def test_filled_figure_and_line_art_centre_line():
    fill = np.full((200, 200), 255, np.uint8)
    cv2.circle(fill, (100, 100), 60, 0, -1)
    s = silhouette_mask(fill)
    assert np.array_equal(s, fill < 128)
    ring = ring_drawing(radius=60, thickness=5)  # stroke radii ~57.5 to 62.5
    s = silhouette_mask(ring)
    assert s.sum() == pytest.approx(math.pi * 60.5 ** 2, rel=0.02)


def test_alpha_rule_and_opaque_alpha():
    bgra = np.zeros((50, 60, 4), np.uint8)
    bgra[..., :3] = 255
    bgra[10:40, 15:45, 3] = 128
    bgra[12:20, 20:30, 3] = 127  # below the threshold: outside even though it is inside the figure
    s = silhouette_mask(bgra)
    assert s.sum() == 30 * 30 - 8 * 10
    opaque = np.full((50, 60, 4), 255, np.uint8)
    opaque[10:40, 15:45, :3] = 0  # fully opaque alpha: the ink rule applies
    assert silhouette_mask(opaque).sum() == 30 * 30


def test_line_art_on_a_transparent_ground_is_a_drawing_not_a_mask():
    """Opaque ink outlining a figure on a transparent ground: the figure, not the ink (IoU 0.06
    with the alpha rule alone)."""
    bgra = np.zeros((120, 120, 4), np.uint8)
    cv2.circle(bgra, (60, 60), 40, (0, 0, 0, 255), 3)
    disc = np.zeros((120, 120), np.uint8)
    cv2.circle(disc, (60, 60), 40, 1, -1)
    assert iou(silhouette_mask(bgra), disc > 0) > 0.95
    assert iou(bgra[..., 3] >= 128, disc > 0) < 0.2                  # what the alpha rule alone gives


def test_empty_and_all_border_silhouettes_raise():
    with pytest.raises(SilhouetteError, match="empty"):
        silhouette_mask(np.full((40, 40), 255, np.uint8))
    with pytest.raises(SilhouetteError, match="empty"):
        silhouette_mask(np.zeros((40, 40, 4), np.uint8))
    with pytest.raises(SilhouetteError, match="all four image borders"):
        silhouette_mask(np.zeros((40, 40), np.uint8))  # dark paper
    frame = np.full((40, 40), 255, np.uint8)
    frame[0, :] = frame[-1, :] = frame[:, 0] = frame[:, -1] = 0  # a border line round the sheet
    with pytest.raises(SilhouetteError, match="all four image borders"):
        silhouette_mask(frame)
    with pytest.raises(ValueError):
        silhouette_mask(np.zeros((4, 4), np.float32))


# ----------------------------------------------------------------------------- files

def figure_bgr():
    img = np.full((30, 40, 3), 255, np.uint8)
    img[5:25, 10:30] = (20, 40, 60)
    return img


@pytest.mark.parametrize("ext", [".png", ".jpg", ".tif", ".bmp"])
def test_cv2_formats(tmp_path, ext):
    p = tmp_path / f"fig{ext}"
    assert cv2.imwrite(str(p), figure_bgr())
    img = load_image(p)
    assert img.dtype == np.uint8 and img.shape == (30, 40, 3)
    assert silhouette_mask(img).sum() == 400


def test_sixteen_bit_gray_alpha_and_gray(tmp_path):
    p = tmp_path / "deep.png"
    deep = np.full((10, 12), 65535, np.uint16)
    deep[2:8, 3:9] = 0
    deep[0, 0] = 32896  # 128 * 257
    cv2.imwrite(str(p), deep)
    img = load_image(p)
    assert img.dtype == np.uint8 and img.shape == (10, 12)
    assert img[0, 0] == 128 and img[5, 5] == 0 and img[9, 9] == 255
    from PIL import Image
    la = np.zeros((10, 12, 2), np.uint8)
    la[..., 1] = 0
    la[2:8, 3:9, 1] = 255
    Image.fromarray(la, "LA").save(tmp_path / "la.png")
    img = load_image(tmp_path / "la.png")
    assert img.shape == (10, 12, 4)
    assert silhouette_mask(img).sum() == 36


def test_psd_is_read(tmp_path):
    psd_tools = pytest.importorskip("psd_tools")
    from PIL import Image
    rgba = np.zeros((24, 32, 4), np.uint8)
    rgba[4:20, 6:26] = (200, 90, 40, 255)
    psd = psd_tools.PSDImage.frompil(Image.fromarray(rgba, "RGBA"))
    p = tmp_path / "fig.psd"
    psd.save(str(p))
    img = load_image(p)
    assert img.shape[:2] == (24, 32) and img.dtype == np.uint8
    assert img.ndim == 3
    # BGR order
    assert tuple(img[10, 10, :3]) == (40, 90, 200)
    assert silhouette_mask(img).sum() == 16 * 20


def make_ora(path, png_bytes=None, with_merged=True):
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("mimetype", "image/openraster", compress_type=zipfile.ZIP_STORED)
        z.writestr("stack.xml", '<image w="40" h="30"><stack><layer src="data/a.png"/></stack></image>')
        if png_bytes is None:
            png_bytes = cv2.imencode(".png", figure_bgr())[1].tobytes()
        z.writestr("data/a.png", png_bytes)
        if with_merged:
            z.writestr("mergedimage.png", png_bytes)


def test_ora_is_read(tmp_path):
    p = tmp_path / "fig.ora"
    make_ora(p)
    img = load_image(p)
    assert img.shape == (30, 40, 3)
    assert silhouette_mask(img).sum() == 400


def png_header(w, h):
    chunk = lambda t, d: struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xFFFFFFFF)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(b"\x00" * 16)) + chunk(b"IEND", b""))


def test_file_errors_name_the_file_and_reason(tmp_path):
    cases = {
        "missing.png": (None, "not found"),
        "notes.xyz": (b"hello", "unsupported"),
        "broken.png": (b"\x89PNG\r\n\x1a\n this is not really a png", "corrupt"),
        "garbage.jpg": (bytes(range(256)) * 4, "corrupt"),
        "empty.png": (b"", "empty"),
        "zero.png": (png_header(0, 10), "empty image"),
        "wide.png": (png_header(20000, 1), "too large"),
        "huge.png": (png_header(12000, 9000), "too large"),  # 108 Mpx: refused before decoding
        "broken.psd": (b"8BPS" + b"\x00" * 30, "corrupt"),
        "broken.ora": (b"PK\x03\x04 not a zip", "corrupt"),
    }
    for name, (data, reason) in cases.items():
        p = tmp_path / name
        if data is not None:
            p.write_bytes(data)
        with pytest.raises(ImageError) as e:
            load_image(p)
        assert name in str(e.value) and reason in str(e.value), str(e.value)
        assert isinstance(e.value, ValueError)
    p = tmp_path / "nomerged.ora"
    make_ora(p, with_merged=False)
    with pytest.raises(ImageError, match="mergedimage.png"):
        load_image(p)
    p = tmp_path / "badmerged.ora"
    make_ora(p, png_bytes=b"not a png")
    with pytest.raises(ImageError, match="badmerged.ora.*corrupt"):
        load_image(p)
