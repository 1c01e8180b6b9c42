import cv2
import numpy as np
import pytest

from toonstudio.render.camera import ViewCamera
from toonstudio.render.mesh import Mesh
from toonstudio.render.primitives import box, uv_sphere
from toonstudio.core.model import PALETTE
from toonstudio.render.renderer import light_direction

CENTER, RADIUS = np.array([0.0, 0.0, 1.0]), 1.0


def sphere_normals(cam):
    """(H,W,3) world normal of the sphere seen at each pixel centre, NaN off the sphere."""
    r, c = np.mgrid[0:cam.height, 0:cam.width] + 0.5
    cc = cam.project(CENTER[None])[0]
    u, v = (c - cc[0]) / (cam.scale * RADIUS), -(r - cc[1]) / (cam.scale * RADIUS)
    w = np.sqrt(np.where(u * u + v * v < 1, 1 - u * u - v * v, np.nan))
    b = cam.basis
    return u[..., None] * b[0] + v[..., None] * b[1] - w[..., None] * b[2]


@pytest.mark.parametrize("angle,elevation", [(0.0, 0.0), (60.0, 20.0), (200.0, -15.0)])
def test_sphere_brighter_facing_the_light(renderer, angle, elevation):
    cam = ViewCamera(256, 256, 128, 228, 100.0, angle, elevation)
    sphere = uv_sphere(radius=RADIUS, center=CENTER, n_lat=48, n_lon=96)
    img = renderer.render_shaded([sphere], cam, colors=[(0.8, 0.8, 0.8)])
    assert img.shape == (256, 256, 4) and img.dtype == np.uint8
    lum = img[..., :3].astype(float).mean(-1)
    n = sphere_normals(cam)
    ndotl = n @ light_direction(cam)
    inner = np.isfinite(ndotl) & (np.abs(n @ cam.view_direction) > 0.3)   # away from the rim light
    lit, dark = inner & (ndotl > 0.8), inner & (ndotl < 0.1)
    assert lit.sum() > 200 and dark.sum() > 200
    assert lum[lit].mean() > lum[dark].mean() + 80
    # brightness increases with n . l over the facing part
    bins = np.digitize(ndotl[inner], [0.2, 0.4, 0.6, 0.8])
    means = [lum[inner][bins == k].mean() for k in range(5)]
    assert np.all(np.diff(means) > 10), means
    assert lum[0, 0] == 255 and img[0, 0, 3] == 255                # default white opaque background


def test_transparent_background_and_colours(renderer):
    cam = ViewCamera(128, 128, 64, 114, 50.0, 0.0)
    sphere = uv_sphere(radius=RADIUS, center=CENTER)
    img = renderer.render_shaded([sphere], cam, background=None)
    assert img[0, 0, 3] == 0 and img[5, 120, 3] == 0
    assert img[64, 64, 3] == 255
    edge = (img[..., 3] > 0) & (img[..., 3] < 255)
    assert edge.sum() > 50                                          # anti-aliased silhouette
    # straight (not premultiplied) alpha: edge colours are as bright as the neighbouring interior
    assert img[..., :3][edge].mean() > 0.6 * img[..., :3][img[..., 3] == 255].mean()
    red = renderer.render_shaded([sphere], cam, colors={"sphere": (255, 0, 0)}, background=(0, 0, 1, 1))
    assert tuple(red[0, 0]) == (0, 0, 255, 255)
    assert red[64, 64, 0] > 150 and red[64, 64, 1] < 100
    default = renderer.render_shaded([sphere], cam)
    hue = default[64, 64, :3].astype(float)
    assert np.argmax(hue) == np.argmax(PALETTE[0])


def test_part_ids_and_depth_separate_meshes(renderer):
    cam = ViewCamera(200, 120, 100, 110, 40.0, 0.0)
    left = uv_sphere("left", 0.8, (-1.2, 0.0, 1.2))
    right = box("right", (1.2, 1.2, 1.6), (1.2, 0.5, 1.0))
    for msaa in (4, 0):
        img, ids, depth = renderer.render_shaded([left, right], cam, msaa=msaa,
                                                 return_part_ids=True, return_depth=True)
        assert ids.dtype == np.int32 and ids.shape == (120, 200) and depth.dtype == np.float32
        assert set(np.unique(ids)) == {-1, 0, 1}
        for k, m in enumerate((left, right)):
            mask = renderer.render_mask([m], cam) > 0
            assert ((ids == k) == mask).mean() > 0.999
        assert np.all(np.isinf(depth[ids < 0])) and np.all(np.isfinite(depth[ids >= 0]))
        c = np.round(cam.project([[-1.2, 0.0, 1.2]])[0]).astype(int)
        assert depth[c[1], c[0]] == pytest.approx(-0.8, abs=0.01)   # sphere front: y = -0.8
        assert np.allclose(depth[ids == 1], 0.5 - 0.6, atol=1e-4)   # box front face y = -0.1
        if msaa == 0:
            assert np.all(img[ids < 0][:, :3] == 255)
    only_ids = renderer.render_shaded([left, right], cam, return_part_ids=True)
    assert len(only_ids) == 2 and np.array_equal(only_ids[1], ids)


def test_double_sided_lighting_is_winding_independent(renderer):
    cam = ViewCamera(160, 160, 80, 150, 60.0, 40.0, 10.0)
    s = uv_sphere(radius=RADIUS, center=CENTER, n_lat=24, n_lon=48)
    rng = np.random.default_rng(0)
    tri = s.triangles.copy()
    flip = rng.random(len(tri)) < 0.5
    tri[flip] = tri[flip][:, ::-1]
    mixed = Mesh("mixed", s.vertices, s.normals, tri)                 # inconsistent winding
    inward = Mesh("inward", s.vertices, -s.normals, s.triangles)      # normals point inside
    assert s.closed_outward and not mixed.closed_outward
    ref = renderer.render_shaded([s], cam, colors=[PALETTE[0]], msaa=0).astype(int)
    for m in (mixed, inward):
        img = renderer.render_shaded([m], cam, colors=[PALETTE[0]], msaa=0).astype(int)
        assert np.abs(img - ref).max() <= 2, m.name


def test_closed_meshes_with_some_normals_reversed_light_as_outward_ones(renderer):
    """A closed mesh whose normals point inward at some vertices (a reconstruction's near its
    caps) is lit one-sided with Mesh.lit_normals: per vertex in the default frame, as the
    outward-normal mesh is."""
    cam = ViewCamera(160, 160, 80, 150, 60.0, 40.0, 10.0)
    s = uv_sphere(radius=RADIUS, center=CENTER, n_lat=24, n_lon=48)
    flip = np.random.default_rng(2).random(len(s.vertices)) < 0.15
    mixed = Mesh("mixed", s.vertices, np.where(flip[:, None], -s.normals, s.normals), s.triangles)
    assert mixed.normal_sign == 0
    for msaa in (4, 0):
        ref = renderer.render_shaded([s], cam, colors=[PALETTE[0]], msaa=msaa).astype(int)
        img = renderer.render_shaded([mixed], cam, colors=[PALETTE[0]], msaa=msaa).astype(int)
        assert np.abs(img - ref).max() <= 1, msaa


def test_no_holes_or_speckles(renderer):
    """Interior of a shaded sphere is smooth: no background-coloured or outlier pixels."""
    cam = ViewCamera(300, 300, 150, 280, 120.0, 25.0, 15.0)
    s = uv_sphere(radius=RADIUS, center=CENTER, n_lat=40, n_lon=80)
    img, ids = renderer.render_shaded([s], cam, background=(0, 1, 0, 1), return_part_ids=True)
    inner = ids == 0
    inner = cv2.erode(inner.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    g = img[..., :3].astype(float)
    assert not np.any((img[..., 1] > 200) & (img[..., 0] < 50) & inner)      # no background holes
    med = cv2.medianBlur(img[..., :3], 3).astype(float)
    assert np.abs(g - med)[inner].max() < 12                                    # no speckles


def test_part_ids_are_indices_into_the_given_list(renderer):
    cam = ViewCamera(120, 80, 60, 75, 25.0, 0.0)
    empty = Mesh("empty", np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3), int))
    a, b = uv_sphere("a", 0.6, (-1.0, 0, 1.0)), uv_sphere("b", 0.6, (1.0, 0, 1.0))
    img, ids = renderer.render_shaded([a, empty, b], cam, colors=[(1, 0, 0), (0, 1, 0), (0, 0, 1)],
                                      return_part_ids=True)
    assert set(np.unique(ids)) == {-1, 0, 2}
    left, right = cam.project([[-1.0, 0, 1.0], [1.0, 0, 1.0]]).astype(int)
    assert ids[left[1], left[0]] == 0 and ids[right[1], right[0]] == 2
    assert img[right[1], right[0], 2] > 150 and img[right[1], right[0], 0] < 60     # b keeps its colour


def test_render_package_imports_no_qt():
    """Render code must stay usable headless (CLI, tests): no Qt import."""
    import subprocess
    import sys
    code = ("import sys, toonstudio.render, toonstudio.render.renderer; "
            "bad = [m for m in sys.modules if m.startswith('PySide6')]; assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_default_anti_aliased_shading_matches_per_pixel(renderer):
    """The default frame (4 samples, per-vertex lighting of closed meshes) agrees with the exact
    per-pixel shading away from the outline, and anti-aliases the outline."""
    cam = ViewCamera(200, 200, 100, 190, 80.0, 30.0, 10.0)
    s = uv_sphere(radius=RADIUS, center=CENTER, n_lat=64, n_lon=128)
    exact = renderer.render_shaded([s], cam, msaa=0).astype(int)
    default = renderer.render_shaded([s], cam).astype(int)
    mask = renderer.render_mask([s], cam) > 0
    inner = cv2.erode(mask.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    assert np.abs(default - exact)[inner].max() <= 6
    ring = mask ^ inner
    lum = default[..., :3].mean(-1)
    assert ((lum > 10) & (lum < 245) & ~inner & (cv2.dilate(mask.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0)).sum() > 100
    assert ring.any()
