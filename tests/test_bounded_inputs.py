"""#17.3 and #17.6: every input path gets bounded work and a message that says what it is. A
FIFO never hangs (each FIFO case runs in a process of its own, under a timeout), /dev/zero and a
sparse 6 GB drawing are refused before they are read, a PSD layer cannot escape the pixel limit."""
import json
import os
import subprocess
import sys
import textwrap

import cv2
import numpy as np
import pytest

from toonstudio.core.files import FileReadError, read_bytes_limited
from toonstudio.io.model_json import ModelFileError, load_model
from toonstudio.io.project import ProjectError, load_project
from toonstudio.reconstruction import images
from toonstudio.reconstruction.images import ImageError, load_image


def _png(path, shape=(64, 64)):
    cv2.imwrite(str(path), np.full(shape, 255, np.uint8))
    return path


def _project(folder, image="a.png"):
    _png(folder / "b.png")
    path = folder / "project.json"
    path.write_text(json.dumps({"format": "toonstudio-project", "version": 1, "views": [
        {"image": image, "angle_deg": 0, "axis_x": 32, "baseline_y": 60},
        {"image": "b.png", "angle_deg": 90, "axis_x": 32, "baseline_y": 60}]}))
    return path


def _in_child(code: str, *args, timeout=60):
    """Run `code` in a new interpreter; a hang fails the test at the timeout instead of for ever."""
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code), *map(str, args)], capture_output=True,
                          text=True, timeout=timeout)


@pytest.mark.parametrize("reader", ["project", "model", "image", "info", "render"])
def test_a_fifo_is_refused_at_once_not_waited_on(tmp_path, reader):
    fifo = tmp_path / ("drawing.png" if reader == "image" else "file.json")
    os.mkfifo(fifo)
    code = {
        "project": "from toonstudio.io.project import load_project as f",     # the app's Open too
        "model": "from toonstudio.io.model_json import load_model as f",
        "image": "from toonstudio.reconstruction.images import load_image as f",
    }.get(reader)
    if code:
        run = _in_child(code + "\nimport sys\ntry:\n    f(sys.argv[1])\nexcept ValueError as e:\n    print(e)", fifo,
                        timeout=30)
        assert run.stdout.strip() == f"{fifo}: a named pipe (FIFO), not a file", run.stderr
    else:
        cmd = ["info", fifo] if reader == "info" else ["render", fifo, "--angles", "0", "--out", tmp_path / "r"]
        run = subprocess.run([sys.executable, "-m", "toonstudio", *map(str, cmd)], capture_output=True, text=True,
                             timeout=60)
        assert run.returncode == 1 and f"{fifo}: a named pipe (FIFO), not a file" in run.stderr, run.stderr


def test_a_fifo_drawing_in_a_project_is_named_for_what_it_is(tmp_path):
    os.mkfifo(tmp_path / "a.png")
    with pytest.raises(ProjectError, match=r"views\[0\]\.image: a named pipe \(FIFO\), not a file"):
        load_project(_project(tmp_path))


def test_devices_folders_and_link_loops_are_not_called_missing(tmp_path):
    (tmp_path / "loop.json").symlink_to(tmp_path / "loop.json")
    (tmp_path / "dir.json").mkdir()
    for path, reason in [("/dev/zero", "a device, not a file"), (tmp_path / "dir.json", "a folder, not a file"),
                         (tmp_path / "loop.json", "a symbolic link loop, not a file"),
                         (tmp_path / "none.json", "file not found")]:
        with pytest.raises(ModelFileError) as err:
            load_model(path)
        assert str(err.value) == f"{path}: {reason}"
        with pytest.raises(ProjectError, match=reason):
            load_project(path)


def test_a_file_past_the_limit_is_not_read(tmp_path):
    big = tmp_path / "model.json"
    with open(big, "wb") as fh:
        fh.truncate(6 << 30)                         # 6 GB, sparse: nothing to read if it is not read
    with pytest.raises(FileReadError, match="too large \\(6,442,450,944 bytes; the limit is 1,073,741,824\\)"):
        read_bytes_limited(big, 1 << 30)
    with pytest.raises(ModelFileError, match="too large"):
        load_model(big)


def test_a_sparse_6_gb_drawing_is_refused_by_its_size_before_it_is_read(tmp_path):
    path = _png(tmp_path / "huge.png")
    with open(path, "r+b") as fh:
        fh.truncate(6 << 30)
    with pytest.raises(ImageError, match="huge.png: too large \\(6,442,450,944 bytes"):
        load_image(path)


def test_an_image_header_is_checked_before_the_rest_is_read(tmp_path, monkeypatch):
    path = _png(tmp_path / "wide.png", (4, 20000))
    with open(path, "ab") as fh:
        fh.write(b"\0" * (1 << 20))                  # a megabyte after the header
    reads = []
    real = images.read_limited
    monkeypatch.setattr(images, "read_limited", lambda *a: reads.append(a) or real(*a))
    with pytest.raises(ImageError, match="image too large \\(20000x4 pixels"):
        load_image(path)
    assert reads == [], "refused on the first 64 KB"


def test_a_65500_square_jpeg_is_reported_as_it_is(tmp_path):
    ok, buf = cv2.imencode(".jpg", np.zeros((16, 16), np.uint8))
    data = bytearray(buf.tobytes())
    sof = data.index(b"\xff\xc0")
    data[sof + 5:sof + 9] = (65500).to_bytes(2, "big") * 2      # height, width
    (tmp_path / "big.jpg").write_bytes(bytes(data))
    with pytest.raises(ImageError) as err:
        load_image(tmp_path / "big.jpg")
    assert "4,290,250,000 pixels" in str(err.value) and "16385" not in str(err.value)


def test_a_psd_layer_cannot_escape_the_pixel_limit(tmp_path, monkeypatch):
    """A 512 px canvas holding a 2000 px layer, under limits of 1024 px and 1 Mpx (the issue's
    case, 20000 px under the real ones, scaled down): refused before psd-tools composites it."""
    psd_tools = pytest.importorskip("psd_tools")
    from PIL import Image
    from psd_tools.api.layers import PixelLayer

    psd = psd_tools.PSDImage.new("RGBA", (512, 512))
    psd.append(PixelLayer.frompil(Image.new("RGBA", (2000, 2000), (0, 0, 0, 255)), psd, "huge", -100, -100))
    psd.save(tmp_path / "sheet.psd")
    monkeypatch.setattr(images, "MAX_SIDE", 1024)
    monkeypatch.setattr(images, "MAX_PIXELS", 1_000_000)
    with pytest.raises(ImageError, match="sheet.psd: layer 'huge' too large \\(2000x2000 pixels"):
        load_image(tmp_path / "sheet.psd")
