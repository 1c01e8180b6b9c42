"""Drawings as WebP, GIF (the first frame) and Krita .kra (its merged image), next to PNG."""
import zipfile

import cv2
import numpy as np
import pytest
from PIL import Image

from tests.reconstruction.test_silhouette import figure_bgr
from toonstudio.reconstruction.images import ImageError, load_image
from toonstudio.reconstruction.silhouette import silhouette_mask


def test_lossless_webp_reads_as_the_png_does(tmp_path):
    assert cv2.imwrite(str(tmp_path / "fig.webp"), figure_bgr(), [cv2.IMWRITE_WEBP_QUALITY, 101])
    img = load_image(tmp_path / "fig.webp")
    assert np.array_equal(img, figure_bgr())
    assert silhouette_mask(img).sum() == 400


def test_gif_reads_its_first_frame_with_its_transparency(tmp_path):
    first = np.zeros((30, 40, 4), np.uint8)
    first[5:25, 10:30] = (60, 40, 20, 255)                      # RGBA: a figure on a transparent ground
    second = np.zeros_like(first)
    second[0:10, 0:10] = (200, 0, 0, 255)
    frames = [Image.fromarray(f, "RGBA") for f in (first, second)]
    frames[0].save(tmp_path / "fig.gif", save_all=True, append_images=frames[1:], disposal=2)
    img = load_image(tmp_path / "fig.gif")
    assert img.shape[:2] == (30, 40)
    mask = silhouette_mask(img)
    assert mask.sum() == 400 and mask[5:25, 10:30].all(), "the first frame, its figure by alpha"


def make_kra(path, merged: bytes | None):
    """A .kra as Krita writes one: mimetype first and stored, maindoc.xml, the layers' tiles, and
    mergedimage.png (the flattened picture)."""
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("mimetype", "application/x-krita", compress_type=zipfile.ZIP_STORED)
        z.writestr("maindoc.xml", '<DOC><IMAGE width="40" height="30" name="fig"><layers>'
                                  '<layer name="ink" filename="layer2"/></layers></IMAGE></DOC>')
        z.writestr("fig/layers/layer2", b"VERSION 2\nTILEWIDTH 64\nTILEHEIGHT 64\nPIXELSIZE 4\nDATA 0\n")
        if merged is not None:
            z.writestr("mergedimage.png", merged)


def test_kra_reads_its_merged_image(tmp_path):
    make_kra(tmp_path / "fig.kra", cv2.imencode(".png", figure_bgr())[1].tobytes())
    img = load_image(tmp_path / "fig.kra")
    assert np.array_equal(img, figure_bgr())


@pytest.mark.parametrize("merged,reason", [(None, "not a valid Krita file"), (b"not a png", "corrupt")])
def test_a_broken_kra_is_named(tmp_path, merged, reason):
    make_kra(tmp_path / "bad.kra", merged)
    with pytest.raises(ImageError, match=f"bad.kra.*{reason}"):
        load_image(tmp_path / "bad.kra")
    (tmp_path / "zip.kra").write_bytes(b"PK\x03\x04 no zip")
    with pytest.raises(ImageError, match="corrupt Krita file"):
        load_image(tmp_path / "zip.kra")
