"""Toon mode: flat tones (Renderer.render_shaded with tones) under the lines mode's drawing."""
import cv2
import numpy as np
import pytest
from render_shapes import nurbs_sphere, one_part_model

from toonstudio.render.camera import ViewCamera
from toonstudio.render.model_views import camera_for
from toonstudio.render.primitives import uv_sphere

SCALE = 80.0


def lum(img):
    return img[..., :3].astype(float).mean(-1)


@pytest.fixture(scope="module")
def balls():
    """Two overlapping balls, two parts: one outline round both, a boundary where they cross."""
    return one_part_model([nurbs_sphere(0.9, (-0.45, 0.0, 1.3)), nurbs_sphere(0.7, (0.6, -0.3, 1.3))], scale=SCALE)


@pytest.mark.parametrize("angle", [0.0, 40.0, 130.0])
def test_toon_inks_what_lines_mode_draws_over_flat_tones(model_renderer, balls, angle):
    cam = camera_for(balls, angle)
    toon = model_renderer.render(balls, cam, "toon")
    ink = model_renderer.render_lines(balls, cam).image
    inked, bare = lum(ink) < 60, lum(ink) > 250
    assert inked.sum() > 300
    assert np.median(lum(toon)[inked]) < 60                         # the drawing's lines are inked
    dark = lum(toon) < 60
    assert (dark & bare).sum() <= 0.02 * dark.sum()                 # and nothing else is
    mask = model_renderer.render(balls, cam, "mask") > 0
    far = ~(cv2.dilate(mask.astype(np.uint8), np.ones((9, 9), np.uint8)) > 0)
    assert np.all(toon[far] == 255)                                 # clean white paper
    calm = (cv2.erode(mask.astype(np.uint8), np.ones((7, 7), np.uint8)) > 0) & ~(
        cv2.dilate(inked.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0)
    _, counts = np.unique(toon[calm][:, :3], axis=0, return_counts=True)
    assert np.sort(counts)[::-1][:3].sum() >= 0.97 * calm.sum()     # three flat tones, one colour


def test_toon_transparent(model_renderer, balls):
    img = model_renderer.render(balls, camera_for(balls, 0), "toon", transparent=True)
    assert img[0, 0, 3] == 0 and img[150, 90, 3] == 255


def test_two_tones_and_their_check(renderer):
    cam = ViewCamera(160, 160, 80, 150, 60.0, 0.0)
    s = [uv_sphere(radius=1.0, center=(0, 0, 1))]
    img = renderer.render_shaded(s, cam, background=None, tones=2)
    assert img[0, 0, 3] == 0 and img[80, 80, 3] == 255
    inside = img[60:100, 60:100, :3].reshape(-1, 3)
    assert len(np.unique(inside, axis=0)) <= 6                      # 2 tones (+ AA between them)
    with pytest.raises(ValueError):
        renderer.render_shaded(s, cam, tones=5)


def test_over_is_porter_duff_over_straight_alpha():
    from toonstudio.render.model_views import over

    rng = np.random.default_rng(3)
    top = rng.integers(0, 256, (40, 50, 4), dtype=np.uint8)
    top[rng.random((40, 50)) < 0.7, 3] = 0                       # mostly no ink, as a line drawing
    bottom = rng.integers(0, 256, (40, 50, 4), dtype=np.uint8)
    bottom[:5, :, 3] = 0                                         # a transparent band
    bottom[:5, :, :3] = 0
    t, b = top / 255.0, bottom / 255.0
    a = t[..., 3:] + b[..., 3:] * (1 - t[..., 3:])
    rgb = np.where(a > 0, (t[..., :3] * t[..., 3:] + b[..., :3] * b[..., 3:] * (1 - t[..., 3:]))
                   / np.where(a > 0, a, 1), 0)
    want = np.round(np.concatenate([rgb, a], -1) * 255)
    got = over(top, bottom)
    seen = want[..., 3] > 0                                     # a colour under alpha 0 is no colour
    assert seen[:5].sum() < seen.sum() and np.abs(got[..., 3] - want[..., 3]).max() <= 1
    assert np.abs(got[seen].astype(float) - want[seen]).max() <= 1
    no_ink = top[..., 3] == 0
    np.testing.assert_array_equal(got[no_ink], bottom[no_ink])
