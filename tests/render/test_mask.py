"""render_mask samples pixel centres exactly; checked against CPU rasterisers."""
import cv2
import numpy as np
import pytest

from toonstudio.render.camera import ViewCamera
from toonstudio.render.mesh import Mesh
from toonstudio.render.primitives import box, torus, uv_sphere
from toonstudio.render.reference import reference_mask

ANGLES = [0.0, 17.0, 45.0, 90.0, 133.0, 250.0]
SHAPES = {
    "sphere": lambda: uv_sphere(radius=1.0, center=(0.1, 0.2, 1.1), n_lat=24, n_lon=48),
    "box": lambda: box(size=(1.2, 0.8, 1.6), center=(0.0, 0.1, 0.9)),
    "torus": lambda: torus(major=0.8, minor=0.3, center=(0, 0, 1.0), n_major=48, n_minor=24),
}


def cv2_mask(meshes, cam):
    """The accuracy benchmark's ground truth: cv2.fillConvexPoly, shift=4, centres at +0.5."""
    mask = np.zeros((cam.height, cam.width), np.uint8)
    for m in meshes:
        pts = np.round((cam.project(m.vertices)[m.triangles] - 0.5) * 16).astype(np.int32)
        for tri in pts:
            cv2.fillConvexPoly(mask, tri, 255, lineType=cv2.LINE_8, shift=4)
    return mask


def iou(a, b):
    a, b = a > 0, b > 0
    return (a & b).sum() / (a | b).sum()


def boundary_band(mask, width=1):
    """Pixels within `width` px (8-neighbourhood) of the mask's boundary."""
    k = np.ones((2 * width + 1, 2 * width + 1), np.uint8)
    m = (mask > 0).astype(np.uint8)
    return cv2.dilate(m, k) != cv2.erode(m, k)


def camera(angle, elevation=0.0):
    return ViewCamera(320, 240, 160.3, 220.7, 100.0, angle, elevation)


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("angle", ANGLES)
def test_mask_matches_exact_centre_sampling(renderer, shape, angle):
    meshes, cam = [SHAPES[shape]()], camera(angle)
    gl, ref = renderer.render_mask(meshes, cam), reference_mask(meshes, cam)
    assert gl.dtype == np.uint8 and gl.shape == (240, 320) and set(np.unique(gl)) <= {0, 255}
    assert (gl > 0).sum() > 5000
    assert iou(gl, ref) >= 0.999
    diff = gl != ref
    assert not (diff & ~boundary_band(ref)).any(), "differences off the boundary"
    assert diff.sum() <= 6          # only exact edge ties / 1/256-px vertex snapping


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("angle", [0.0, 45.0, 133.0])
def test_mask_vs_cv2_fillconvexpoly(renderer, shape, angle):
    """cv2.fillConvexPoly is not a centre sampler: it includes the span end pixels nearest to
    each edge (~0.5 px extra on every side). So the GL mask is inside it, and they differ only
    in a one-pixel ring on the boundary, whose size is about half the perimeter."""
    meshes, cam = [SHAPES[shape]()], camera(angle, elevation=10.0)
    gl, cv = renderer.render_mask(meshes, cam), cv2_mask(meshes, cam)
    assert ((gl > 0) & (cv == 0)).sum() <= 3
    extra = (cv > 0) & (gl == 0)
    assert not (extra & ~boundary_band(gl)).any(), "cv2 extra pixels off the boundary"
    contours, _ = cv2.findContours((gl > 0).astype(np.uint8), cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
    perimeter = sum(cv2.arcLength(c, True) for c in contours)
    assert extra.sum() < 0.9 * perimeter
    assert iou(gl, cv) >= 1 - 1.0 * perimeter / (gl > 0).sum()


def test_mask_ignores_winding_and_unions_meshes(renderer):
    cam = camera(30.0)
    a = uv_sphere("a", 0.6, (-0.6, 0, 1.0), 16, 32)
    b = box("b", (0.8, 0.8, 0.8), (0.7, 0.0, 0.8))
    flipped = Mesh("a_flipped", a.vertices, a.normals, a.triangles[:, ::-1])
    both = renderer.render_mask([a, b], cam)
    np.testing.assert_array_equal(renderer.render_mask([flipped, b], cam), both)
    np.testing.assert_array_equal(both, np.maximum(renderer.render_mask([a], cam), renderer.render_mask([b], cam)))


def test_mask_row_order_and_tie_rule(renderer):
    """A square whose corners are pixel centres: centres on left and bottom edges are inside."""
    cam = ViewCamera(7, 7, 0, 7, 1.0, 0.0)                 # column = x, row = 7 - z
    v = np.array([[1.5, 0, 7 - 4.5], [4.5, 0, 7 - 4.5], [4.5, 0, 7 - 1.5], [1.5, 0, 7 - 1.5]])
    quad = Mesh("quad", v, np.tile([0.0, -1.0, 0.0], (4, 1)), [[0, 1, 2], [0, 2, 3]])
    expect = np.zeros((7, 7), np.uint8)
    expect[2:5, 1:4] = 255                                 # rows 2..4 (bottom edge row 4), columns 1..3
    np.testing.assert_array_equal(renderer.render_mask([quad], cam), expect)
    np.testing.assert_array_equal(reference_mask([quad], cam), expect)
    # move it up by 2 rows: the image moves up (row 0 is the top)
    up = Mesh("up", v + [0, 0, 2], quad.normals, quad.triangles)
    np.testing.assert_array_equal(renderer.render_mask([up], cam), np.roll(expect, -2, axis=0))


def test_mask_random_tie_heavy_triangles_match_reference(renderer):
    rng = np.random.default_rng(3)
    cam = ViewCamera(16, 16, 0, 16, 1.0, 0.0)
    for _ in range(200):
        p = rng.integers(0, 33, (3, 2)) / 2.0              # on the half-pixel grid: many exact ties
        tri = Mesh("t", np.c_[p[:, 0], np.zeros(3), 16 - p[:, 1]], np.zeros((3, 3)), [[0, 1, 2]])
        np.testing.assert_array_equal(renderer.render_mask([tri], cam), reference_mask([tri], cam))


def test_empty_and_offscreen(renderer):
    cam = camera(0.0)
    assert renderer.render_mask([], cam).max() == 0
    far = uv_sphere(center=(100.0, 0.0, 0.0))
    assert renderer.render_mask([far], cam).max() == 0
