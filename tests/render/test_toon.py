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


def porter_duff_over(top, bottom):
    """(H, W, 4) float 0..255: straight-alpha RGBA top over bottom, by the formula."""
    t, b = top / 255.0, bottom / 255.0
    a = t[..., 3:] + b[..., 3:] * (1 - t[..., 3:])
    rgb = np.where(a > 0, (t[..., :3] * t[..., 3:] + b[..., :3] * b[..., 3:] * (1 - t[..., 3:]))
                   / np.where(a > 0, a, 1), 0)
    return np.round(np.concatenate([rgb, a], -1) * 255)


def test_ink_goes_over_an_image_by_porter_duff_on_its_inked_pixels():
    """The toon frame's compositing (lines._compose over the tones): straight-alpha over."""
    from toonstudio.render.lines import _compose

    rng = np.random.default_rng(3)
    ink = rng.integers(0, 256, (40, 50)).astype(np.uint8)
    ink[rng.random((40, 50)) < 0.7] = 0                          # mostly no ink, as a line drawing
    bottom = rng.integers(0, 256, (40, 50, 4), dtype=np.uint8)
    bottom[:5, :, 3] = 0                                         # a transparent band
    bottom[:5, :, :3] = 0
    color = (30, 60, 90)
    want = porter_duff_over(np.dstack([np.broadcast_to(color, (40, 50, 3)), ink]), bottom)
    got = _compose(ink, color, bottom.copy())
    seen = want[..., 3] > 0                                     # a colour under alpha 0 is no colour
    assert seen[:5].sum() < seen.sum() and np.abs(got[..., 3] - want[..., 3]).max() <= 1
    assert np.abs(got[seen].astype(float) - want[seen]).max() <= 1
    np.testing.assert_array_equal(got[ink == 0], bottom[ink == 0])

@pytest.mark.parametrize("size", [None, (1280, 720)], ids=["supersampled", "one-sample"])
def test_toon_draws_its_tones_in_the_line_drawings_own_pass(model_renderer, balls, monkeypatch, size):
    """One GL pass gives the tones and the hidden-line buffers (issue 19.5): toon mode draws no
    separate geometry pass, its lines are the lines mode's drawing bit for bit, and the buffers
    are render_geometry's, in the 2x supersampled frame as in the full-size one."""
    from toonstudio.render.lines import scaled_camera
    from toonstudio.render.model_views import TOON_COLOR

    cam = camera_for(balls, 40.0, 0, size)
    drawing = model_renderer.render_lines(balls, cam, transparent=True)
    renderer = model_renderer.renderer
    meshes = model_renderer.meshes(balls, cam.scale)
    k = 2 if size is None else 1
    cam_k = scaled_camera(cam, k)
    ids, depth, origin = renderer.render_geometry(meshes, cam_k, crop=True, align=k)
    tones, ids2, depth2, origin2 = renderer.render_toon(meshes, cam_k, TOON_COLOR, k, align=k)
    assert origin2 == origin and np.array_equal(ids2, ids) and np.array_equal(depth2, depth)
    assert tones.shape == (cam.height, cam.width, 4)
    monkeypatch.setattr(renderer, "render_geometry", None)            # toon must not call it
    shared = model_renderer.render_lines(balls, cam, fill=(TOON_COLOR, (1, 1, 1, 1)))
    assert [s.xy.tolist() for s in shared.strokes] == [s.xy.tolist() for s in drawing.strokes]
    toon = model_renderer.render(balls, cam, "toon")
    np.testing.assert_array_equal(toon, shared.image)
    assert np.abs(toon - porter_duff_over(drawing.image, tones)).max() <= 1     # the lines over the tones


def test_fill_only_meshes_are_in_the_tones_not_in_the_buffers(renderer):
    """render_toon's fill_only (the hull fragments a line drawing leaves out) is painted, but its
    pixels keep the IDs and depth of what lies behind it, or the background."""
    cam = ViewCamera(160, 160, 80, 150, 60.0, 0.0)
    big, small = uv_sphere(radius=1.0, center=(0, 0, 1)), uv_sphere(radius=0.3, center=(0, -1.2, 1))
    alone = renderer.render_geometry([big], cam, crop=True)
    red = (0.9, 0.2, 0.2)
    toon = lambda meshes, color, **kw: renderer.render_toon(meshes, cam, color, background=None, **kw)  # noqa: E731
    tones, ids, depth, origin = toon([big], red, fill_only=[small])
    assert origin == alone[2] and np.array_equal(ids, alone[0]) and np.array_equal(depth, alone[1])
    only = toon([small], red)[0][..., 3] > 0                                 # where small is painted
    assert only.sum() > 500 and (ids >= 0).sum() > 5000
    assert np.array_equal(tones[~only], toon([big], red)[0][~only])          # the rest is big's
    assert np.all(tones[only][:, 3] > 0)                                     # small is painted


def test_tones_of_closed_meshes_lit_per_vertex_match_the_per_pixel_ones(renderer):
    """Closed meshes get their tones from n . l per vertex, thresholded per pixel; a mesh of
    mixed winding (not closed as wound) is lit per pixel. The tones agree but for pixels on a
    tone edge, which moves by a fraction of a pixel."""
    from toonstudio.render.mesh import Mesh

    cam = ViewCamera(200, 200, 100, 190, 80.0, 30.0, 10.0)
    s = uv_sphere(n_lat=48, n_lon=96, center=(0, 0, 1))
    tri = s.triangles.copy()
    flip = np.random.default_rng(0).random(len(tri)) < 0.5
    tri[flip] = tri[flip][:, ::-1]
    mixed = Mesh("mixed", s.vertices, s.normals, tri)
    assert s.closed_outward and not mixed.closed_outward
    for msaa in (0, 4):
        vertex = renderer.render_shaded([s], cam, colors=[(0.9, 0.6, 0.4)], msaa=msaa, tones=3).astype(int)
        pixel = renderer.render_shaded([mixed], cam, colors=[(0.9, 0.6, 0.4)], msaa=msaa, tones=3).astype(int)
        off = np.abs(vertex - pixel).max(-1) > 8
        edges = cv2.dilate((cv2.Laplacian(lum(pixel.astype(np.uint8)), cv2.CV_64F) != 0).astype(np.uint8),
                           np.ones((3, 3), np.uint8)) > 0
        assert off.sum() < 0.01 * (pixel[..., :3] < 250).any(-1).sum()
        assert not (off & ~edges).any()
