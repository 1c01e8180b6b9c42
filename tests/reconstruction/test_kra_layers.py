"""A Krita .kra drawing's paint layers, read from Krita's tiled pixel data (load_layers)."""
import zipfile

import numpy as np
import pytest

from toonstudio.reconstruction import images
from toonstudio.reconstruction.images import ImageError, load_layers

W, H = 150, 100


def lzf_compress(data: bytes) -> bytes:
    """liblzf's format, greedily: the latest earlier occurrence of the next 3 bytes, up to 8192
    back, extended to at most 264 bytes (overlapping runs included), else a literal byte."""
    out, literal, last, i = bytearray(), bytearray(), {}, 0

    def flush():
        for k in range(0, len(literal), 32):
            out.append(len(literal[k:k + 32]) - 1)
            out.extend(literal[k:k + 32])
        literal.clear()

    while i < len(data):
        key = data[i:i + 3]
        ref = last.get(key)
        last[key] = i
        if ref is None or len(key) < 3 or i - ref > 8192:
            literal.append(data[i])
            i += 1
            continue
        n = 3
        while n < 264 and i + n < len(data) and data[ref + n] == data[i + n]:
            n += 1
        flush()
        back = i - ref - 1
        out.extend([(7 << 5) | (back >> 8), n - 9] if n - 2 >= 7 else [((n - 2) << 5) | (back >> 8)])
        out.append(back & 255)
        i += n
    flush()
    return bytes(out)


def tile_bytes(tile: np.ndarray, compressed: bool) -> bytes:
    """A (64, 64, 4) BGRA tile as Krita stores it: flag 1 and the LZF-compressed planes (every
    pixel's B, then every G, R, A), or flag 0 and the pixels as they are."""
    if compressed:
        return b"\1" + lzf_compress(tile.reshape(-1, 4).T.tobytes())
    return b"\0" + tile.tobytes()


def paint_device(tiles: dict, compressed: bool) -> bytes:
    """Krita's tiled pixel data: {(x, y) of a tile's corner: (64, 64, 4) BGRA}."""
    out = b"VERSION 2\nTILEWIDTH 64\nTILEHEIGHT 64\nPIXELSIZE 4\nDATA %d\n" % len(tiles)
    for (x, y), tile in tiles.items():
        body = tile_bytes(tile, compressed)
        out += b"%d,%d,LZF,%d\n" % (x, y, len(body)) + body
    return out


def pattern(seed: int) -> np.ndarray:
    """A 64x64 BGRA tile with flat areas, gradients and noise: literals, short and long
    back references."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[:64, :64]
    tile = np.zeros((64, 64, 4), np.uint8)
    tile[(xx - 30) ** 2 + (yy - 34) ** 2 < 500] = (*rng.integers(0, 256, 3), 255)
    tile[..., 1] += (xx // 3).astype(np.uint8)
    tile[40:50, 5:60] = rng.integers(0, 256, (10, 55, 4))
    return tile


def placed(tiles: dict, dx: int, dy: int, fill=(0, 0, 0, 0)) -> np.ndarray:
    """The canvas a layer of `tiles` at offset (dx, dy) should read as."""
    canvas = np.empty((H, W, 4), np.uint8)
    canvas[:] = fill
    for (x, y), tile in tiles.items():
        rows, cols = np.arange(64) + y + dy, np.arange(64) + x + dx
        r, c = (rows >= 0) & (rows < H), (cols >= 0) & (cols < W)
        canvas[np.ix_(rows[r], cols[c])] = tile[np.ix_(r, c)]
    return canvas


HEAD = {(0, 0): pattern(1), (64, 64): pattern(2), (-64, 0): pattern(3)}   # the last partly off the canvas
INK = {(128, 64): pattern(4), (640, 0): pattern(5)}                      # the last wholly off it


def write_kra(path, layers_xml: str, files: dict) -> None:
    """A .kra as Krita writes one, with its namespace and DOCTYPE; files: {name: bytes} under
    fig/layers/."""
    doc = ("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<!DOCTYPE DOC PUBLIC '-//KDE//DTD krita 2.0//EN' "
           "'http://www.calligra.org/DTD/krita-2.0.dtd'>\n<DOC xmlns=\"http://www.calligra.org/DTD/krita\" "
           "syntaxVersion=\"2.0\" editor=\"Krita\" kritaVersion=\"5.2.2\">\n"
           f" <IMAGE name=\"fig\" width=\"{W}\" height=\"{H}\" colorspacename=\"RGBA\" mime=\"application/x-kra\">\n"
           f"  <layers>{layers_xml}</layers>\n </IMAGE>\n</DOC>\n")
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("mimetype", "application/x-krita", compress_type=zipfile.ZIP_STORED)
        z.writestr("maindoc.xml", doc)
        for name, data in files.items():
            z.writestr(f"fig/layers/{name}", data)


def layer(name, filename, x=0, y=0, kind="paintlayer", space="RGBA", inner=""):
    return (f'<layer name="{name}" filename="{filename}" nodetype="{kind}" colorspacename="{space}" '
            f'x="{x}" y="{y}" visible="1" opacity="255">{inner}</layer>')


def test_paint_layers_read_back_pixel_exact_in_the_canvas_frame(tmp_path):
    stack = (layer("Ink", "layer4").replace('visible="1"', 'visible="0"')
             + layer("Body", "layer2", x=7, y=9, kind="grouplayer",
                     inner="<layers>" + layer("Head", "layer3", x=10, y=-20) + "</layers>")
             + layer("Paper", "layer1"))
    write_kra(tmp_path / "fig.kra", stack, {
        "layer4": paint_device(INK, compressed=False),
        "layer3": paint_device(HEAD, compressed=True),
        "layer1": paint_device({}, compressed=True),
        "layer1.defaultpixel": bytes([255, 255, 255, 255]),
    })
    got = load_layers(tmp_path / "fig.kra")
    assert [lay.name for lay in got] == ["Ink", "Head", "Paper"], "top first, the group opened"
    assert all(lay.image.shape == (H, W, 4) and lay.image.dtype == np.uint8 for lay in got)
    assert np.array_equal(got[0].image, placed(INK, 0, 0)), "raw tiles, one cropped, one off the canvas"
    assert np.array_equal(got[1].image, placed(HEAD, 10, -20)), "LZF tiles at the layer's offset, not the group's"
    assert np.array_equal(got[1].image[:44, :10], HEAD[-64, 0][20:, 54:]), "so does the tile left of its origin"
    assert (got[2].image == 255).all(), "a layer without tiles is its default pixel"


def test_real_liblzf_data_decodes():
    # python-lzf 0.2.6 (liblzf 3.6) output for these inputs: literals, a long overlapping reference
    made = {b"\x03abca\xe0i\x02\x01bc": b"abcabcabcabc" * 10,
            b"\x1f" + bytes(range(32)) + b"\x08" + bytes(range(32, 40)) + b"\x00\xe0Z\x00\ttoonstudio\xe0\x1d\t\x01io":
                bytes(range(40)) + bytes(100) + b"toonstudio" * 5}
    for packed, data in made.items():
        assert images._lzf_decompress(packed, 0, len(data)) == data
        assert images._lzf_decompress(packed[:-1], 0, len(data)) is None


def test_a_corrupt_tile_names_the_file_the_layer_and_the_tile(tmp_path):
    good = paint_device({(64, 0): pattern(1)}, compressed=True)
    write_kra(tmp_path / "bad.kra", layer("Head", "layer2"), {"layer2": good[:-5] + b"\xff" * 5})
    with pytest.raises(ImageError, match=r"bad\.kra: corrupt layer 'Head' \(tile 64,0 does not decode"):
        load_layers(tmp_path / "bad.kra")
    write_kra(tmp_path / "short.kra", layer("Head", "layer2"), {"layer2": good[:-100]})
    with pytest.raises(ImageError, match=r"short\.kra: corrupt layer 'Head' \(tile 64,0 is cut short"):
        load_layers(tmp_path / "short.kra")


@pytest.mark.parametrize("xml,reason", [
    (layer("Head", "layer2", space="RGBA16"), "layer 'Head' is in colour space 'RGBA16'; only 8-bit RGBA"),
    (layer("Head", "layer2", space="GRAYA"), "layer 'Head' is in colour space 'GRAYA'"),
    (layer("Logo", "layer2", kind="shapelayer"), "layer 'Logo' is a shapelayer layer; only paint layers"),
    (layer("Head", "layer9"), r"layer 'Head' has no pixel data: fig/layers/layer9 is missing"),
])
def test_unsupported_layers_are_refused_by_name(tmp_path, xml, reason):
    write_kra(tmp_path / "bad.kra", xml, {"layer2": paint_device({}, compressed=True)})
    with pytest.raises(ImageError, match=rf"bad\.kra: .*{reason}"):
        load_layers(tmp_path / "bad.kra")


def test_tiles_of_another_size_are_refused(tmp_path):
    write_kra(tmp_path / "bad.kra", layer("Head", "layer2"),
              {"layer2": b"VERSION 2\nTILEWIDTH 64\nTILEHEIGHT 64\nPIXELSIZE 8\nDATA 0\n"})
    with pytest.raises(ImageError, match="layer 'Head' has 64x64 tiles of 8 bytes a pixel"):
        load_layers(tmp_path / "bad.kra")


def test_layers_are_held_to_the_pixel_limit_before_decoding(tmp_path, monkeypatch):
    monkeypatch.setattr(images, "MAX_LAYER_PIXELS", W * H)      # room for one canvas
    write_kra(tmp_path / "two.kra", layer("A", "layer2") + layer("B", "layer2"),
              {"layer2": paint_device({}, compressed=True)})
    with pytest.raises(ImageError, match=r"two\.kra: too many layers for the canvas \(2 of 150x100"):
        load_layers(tmp_path / "two.kra")
    write_kra(tmp_path / "tiles.kra", layer("A", "layer2"), {"layer2": paint_device(HEAD | INK, compressed=True)})
    with pytest.raises(ImageError, match=r"tiles\.kra: layers too large \(at least 5 tiles of 64x64"):
        load_layers(tmp_path / "tiles.kra")


def test_only_kra_files_have_layers_read(tmp_path):
    (tmp_path / "fig.png").write_bytes(b"")
    with pytest.raises(ImageError, match=r"fig\.png: layers are read from Krita \.kra files only"):
        load_layers(tmp_path / "fig.png")
    (tmp_path / "zip.kra").write_bytes(b"PK\x03\x04 no zip")
    with pytest.raises(ImageError, match="corrupt Krita file"):
        load_layers(tmp_path / "zip.kra")
