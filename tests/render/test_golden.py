"""Golden images: small renders of the bundled sample in every mode, compared explicitly.

A pixel differs when any channel is off by more than the mode's threshold; a case fails when
more pixels differ than the mode allows. On failure the actual, expected and diff images are
written to golden-failures/<case>/ at the repository root (named in the message). After an
intended change, rewrite the references with `pytest tests/render/test_golden.py --update-goldens`
and look at them before committing.
"""
from pathlib import Path

import cv2
import numpy as np
import pytest

from toonstudio.reconstruction.raster import iou
from toonstudio.render.images import write_png
from toonstudio.render.model_views import angle_label, camera_for

ROOT = Path(__file__).resolve().parents[2]
GOLDEN = ROOT / "tests" / "golden"
FAILURES = ROOT / "golden-failures"
SIZE = (128, 128)

#: mode -> (per-pixel threshold on the largest channel difference, allowed share of differing pixels)
TOLERANCE = {"mask": (127, 0.004), "shaded": (32, 0.01), "toon": (80, 0.02), "lines": (96, 0.02)}
#: (angle, elevation): two input angles (0, 135), two held-out ones, one from above
VIEWS = [(0.0, 0.0), (22.5, 0.0), (135.0, 0.0), (200.0, 0.0), (30.0, 20.0)]
CASES = [(m, a, e) for m in TOLERANCE for a, e in VIEWS]


def read_png_rgba(path):
    """A golden PNG as RGBA (write_png takes RGB(A); OpenCV reads BGR(A))."""
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    return cv2.cvtColor(img, cv2.COLOR_GRAY2RGBA if img.ndim == 2 else cv2.COLOR_BGRA2RGBA)


def case_name(mode, angle, elevation):
    return f"bruno_{mode}_{angle_label(angle)}" + (f"_e{angle_label(elevation)}" if elevation else "")


def as_rgba(img):
    img = np.asarray(img)
    if img.ndim == 2:
        return np.dstack([img] * 3 + [np.full_like(img, 255)])
    return img


def compare(name, actual, expected, threshold, allowed):
    """Explicit comparison; on failure writes actual/expected/diff PNGs and returns a message."""
    if expected.shape != actual.shape:
        return f"{name}: size {actual.shape} != golden {expected.shape}"
    diff = np.abs(actual.astype(np.int16) - expected.astype(np.int16)).max(-1)
    bad = diff > threshold
    limit = int(round(allowed * bad.size))
    if bad.sum() <= limit:
        return None
    folder = FAILURES / name
    folder.mkdir(parents=True, exist_ok=True)
    write_png(folder / "actual.png", actual)
    write_png(folder / "expected.png", expected)
    vis = np.dstack([np.clip(diff * 4, 0, 255).astype(np.uint8)] * 3)
    vis[bad] = (255, 0, 0)
    write_png(folder / "diff.png", vis)
    return (f"{name}: {int(bad.sum())} pixels differ by more than {threshold} (allowed {limit}); "
            f"actual, expected and diff images are in {folder}. If the change is intended, run "
            f"pytest tests/render/test_golden.py --update-goldens and review tests/golden/.")


@pytest.mark.parametrize("mode,angle,elevation", CASES, ids=[case_name(*c) for c in CASES])
def test_golden(request, model_renderer, bruno, mode, angle, elevation):
    name = case_name(mode, angle, elevation)
    camera = camera_for(bruno.model, angle, 0, SIZE, elevation)
    actual = as_rgba(model_renderer.render(bruno.model, camera, mode))
    path = GOLDEN / f"{name}.png"
    if request.config.getoption("--update-goldens"):
        GOLDEN.mkdir(parents=True, exist_ok=True)
        write_png(path, actual)
        return
    if not path.exists():
        pytest.fail(f"no golden image {path}; create it with pytest tests/render/test_golden.py --update-goldens")
    expected = as_rgba(read_png_rgba(path))
    message = compare(name, actual, expected, *TOLERANCE[mode])
    if message:
        pytest.fail(message)


def test_comparison_is_explicit(tmp_path, monkeypatch):
    """A handful of changed pixels passes, more fails and leaves the three images behind."""
    monkeypatch.setattr(__import__(__name__), "FAILURES", tmp_path)
    a = np.full((128, 128, 4), 200, np.uint8)
    b = a.copy()
    b[:5, :5] = 0                                                 # 25 pixels: within 1 %
    assert compare("t", b, a, 32, 0.01) is None
    b[:20, :20] = 0                                               # 400 pixels: too many
    msg = compare("t", b, a, 32, 0.01)
    assert msg and str(tmp_path / "t") in msg
    assert all((tmp_path / "t" / f).exists() for f in ("actual.png", "expected.png", "diff.png"))
    b = a + 20                                                    # everywhere, under the threshold
    assert compare("t", b, a, 32, 0.01) is None


def test_mask_matches_the_input_silhouettes(model_renderer, bruno):
    """Independent truth: at every input angle, in that view's own frame, the mask render equals
    the silhouette extracted from the drawing to IoU >= 0.985 (the sample's 45-degree drawing is
    wider than the other views allow at the shoulders; the rounded sections leave the hull's
    corner there)."""
    model = bruno.model
    for i, view in enumerate(model.views):
        camera = camera_for(model, view.frame.angle_deg, i)
        mask = model_renderer.render(model, camera, "mask")
        assert mask.shape == bruno.silhouettes[i].shape
        assert iou(mask, bruno.silhouettes[i]) >= 0.985, (i, iou(mask, bruno.silhouettes[i]))
