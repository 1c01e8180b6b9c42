import cv2
import numpy as np
import pytest

from toonstudio.render.camera import ViewCamera
from toonstudio.render.primitives import box, torus, uv_sphere


def scene():
    return [uv_sphere("head", 0.5, (0, 0, 1.6)), torus("ring", 0.6, 0.2, (0, 0, 0.9)),
            box("body", (0.6, 0.4, 0.8), (0, 0, 0.4))]


@pytest.mark.parametrize("angle", [0.0, 30.0, 120.0])
def test_toon_outlines_silhouette_and_flat_tones(renderer, angle):
    cam = ViewCamera(400, 400, 200, 380, 160.0, angle, 15.0)
    meshes = scene()
    img = renderer.render_toon(meshes, cam, line_width=2.0)
    assert img.shape == (400, 400, 4) and img.dtype == np.uint8
    lum = img[..., :3].astype(float).mean(-1)
    mask = renderer.render_mask(meshes, cam) > 0
    k = np.ones((3, 3), np.uint8)
    ring = (cv2.dilate(mask.astype(np.uint8), k) > 0) & ~(cv2.erode(mask.astype(np.uint8), k) > 0)
    assert np.median(lum[ring]) < 40                        # silhouette is inked
    far = ~(cv2.dilate(mask.astype(np.uint8), np.ones((9, 9), np.uint8)) > 0)
    assert np.all(img[far] == 255)                          # clean white background
    # flat tones: away from lines, almost every pixel is one of few colours per part
    _, ids = renderer.render_shaded(meshes, cam, msaa=0, return_part_ids=True)
    ink = lum < 100
    calm = ~(cv2.dilate(ink.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0)
    for part in range(3):
        sel = (ids == part) & calm & (cv2.erode((ids == part).astype(np.uint8), np.ones((7, 7), np.uint8)) > 0)
        colours, counts = np.unique(img[sel][:, :3], axis=0, return_counts=True)
        top3 = np.sort(counts)[::-1][:3].sum()
        assert top3 >= 0.97 * sel.sum(), (part, len(colours))


def test_toon_has_no_speckles(renderer):
    """Ink forms long strokes: no tiny isolated dark blobs, no holes in the fill."""
    cam = ViewCamera(400, 400, 200, 380, 160.0, 30.0, 15.0)
    img = renderer.render_toon(scene(), cam)
    ink = (img[..., :3].astype(float).mean(-1) < 80).astype(np.uint8)
    n, _, stats, _ = cv2.connectedComponentsWithStats(ink, connectivity=8)
    areas = stats[1:, cv2.CC_STAT_AREA]
    assert n > 1 and areas.min() >= 15, sorted(areas)[:10]
    fill = renderer.render_mask(scene(), cam) > 0
    holes = (img[..., :3].min(-1) == 255) & (cv2.erode(fill.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0)
    assert not holes.any()


def test_toon_transparent_and_options(renderer):
    cam = ViewCamera(160, 160, 80, 150, 60.0, 0.0)
    s = [uv_sphere(radius=1.0, center=(0, 0, 1))]
    img = renderer.render_toon(s, cam, background=None, tones=2, outline_color=(255, 0, 0))
    assert img[0, 0, 3] == 0 and img[80, 80, 3] == 255
    ring_px = img[(img[..., 3] == 255) & (img[..., 0] > 200) & (img[..., 1] < 60)]
    assert len(ring_px) > 100                                         # red outline
    inside = img[60:100, 60:100, :3].reshape(-1, 3)
    assert len(np.unique(inside, axis=0)) <= 6                        # 2 tones (+ AA between them)
    thin = renderer.render_toon(s, cam, line_width=1.0)
    thick = renderer.render_toon(s, cam, line_width=4.0)
    dark = lambda a: (a[..., :3].astype(float).mean(-1) < 50).sum()   # noqa: E731  (ink, not shadow)
    assert 2.5 * dark(thin) < dark(thick)
    with pytest.raises(ValueError):
        renderer.render_toon(s, cam, tones=5)


def test_toon_drops_outline_specks(renderer):
    """An outline piece spanning less than min_outline_px output px is left out, a longer one kept."""
    cam = ViewCamera(400, 400, 200, 380, 160.0, 0.0)
    # in front of the head (the viewer is at -y): a 2.4 px cube and a 12.8 px one
    meshes = scene() + [box("speck", (0.015,) * 3, (-0.2, -0.6, 1.6)), box("patch", (0.08,) * 3, (0.2, -0.6, 1.6))]
    at = [tuple(np.round(cam.project(np.array([[x, -0.6, 1.6]]))[0]).astype(int)) for x in (-0.2, 0.2)]

    def ink_near(img, xy, r=4):
        x, y = xy
        return (img[y - r:y + r + 1, x - r:x + r + 1, :3].max(-1) < 60).sum()

    clean = renderer.render_toon(meshes, cam)
    raw = renderer.render_toon(meshes, cam, min_outline_px=0)
    assert ink_near(clean, at[0]) == 0 and ink_near(raw, at[0]) > 0       # the speck: dropped
    assert ink_near(clean, at[1], 8) > 20                                  # the patch: outlined
    far = np.ones(clean.shape[:2], bool)
    for x, y in at:
        far[y - 12:y + 13, x - 12:x + 13] = False
    assert np.array_equal(clean[far], raw[far])                            # nothing else changes
