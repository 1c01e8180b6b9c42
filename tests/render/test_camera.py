import numpy as np
import pytest

from toonstudio.render.camera import ViewCamera

ANGLES = [0.0, 30.0, 90.0, 145.0, 270.0, -60.0]


def viewport(cam, clip):
    """GL viewport transform of clip coordinates -> (column, row) in image convention."""
    ndc = clip[:, :3] / clip[:, 3:4]
    return np.stack([(ndc[:, 0] + 1) / 2 * cam.width, cam.height - (ndc[:, 1] + 1) / 2 * cam.height], 1)


@pytest.mark.parametrize("angle", ANGLES)
def test_project_matches_convention(angle):
    cam = ViewCamera(640, 480, 310.5, 401.25, 123.0, angle)
    rng = np.random.default_rng(1)
    p = rng.uniform(-1.5, 1.5, (50, 3))
    t = np.radians(angle)
    expect = np.stack([310.5 + 123.0 * (p[:, 0] * np.cos(t) + p[:, 1] * np.sin(t)), 401.25 - 123.0 * p[:, 2]], 1)
    np.testing.assert_allclose(cam.project(p), expect, atol=1e-9)


@pytest.mark.parametrize("angle", ANGLES)
@pytest.mark.parametrize("elevation", [0.0, 25.0, -40.0])
def test_mvp_agrees_with_project(angle, elevation):
    cam = ViewCamera(800, 600, 377.0, 512.5, 150.0, angle, elevation)
    rng = np.random.default_rng(2)
    p = rng.uniform(-2, 2, (100, 3))
    near, far = cam.depth_range(np.zeros(3), 2 * np.sqrt(3))
    clip = np.c_[p, np.ones(len(p))] @ cam.mvp((near, far)).T
    np.testing.assert_allclose(viewport(cam, clip), cam.project(p), atol=1e-4)
    # depth: nearer (smaller view_direction . p) -> smaller NDC z, all inside (-1, 1)
    z = clip[:, 2] / clip[:, 3]
    assert np.all(np.abs(z) < 1)
    assert np.all(np.diff(z[np.argsort(cam.depth(p))]) > 0)


def test_mvp_float32_matches_to_1e4_px():
    cam = ViewCamera(1920, 1080, 960.3, 1000.7, 400.0, 37.0, 10.0)
    p = np.random.default_rng(3).uniform(-1, 1, (200, 3)).astype(np.float32)
    m = cam.mvp(cam.depth_range(np.zeros(3), 2.0)).astype(np.float32)
    clip = (np.c_[p, np.ones(len(p), np.float32)] @ m.T).astype(np.float64)
    np.testing.assert_allclose(viewport(cam, clip), cam.project(p), atol=1e-3)   # float32 at 1920 px


def test_view_direction():
    np.testing.assert_allclose(ViewCamera(10, 10, 5, 5, 1, 0).view_direction, [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(ViewCamera(10, 10, 5, 5, 1, 90).view_direction, [-1, 0, 0], atol=1e-12)
    # nearer points have smaller view_direction . p
    cam = ViewCamera(10, 10, 5, 5, 1, 30)
    assert cam.depth([-cam.view_direction])[0] < cam.depth([cam.view_direction])[0]


def test_elevation_tilts_about_axis_point():
    flat = ViewCamera(400, 300, 200, 250, 100, 20)
    up = ViewCamera(400, 300, 200, 250, 100, 20, elevation_deg=30)
    down = ViewCamera(400, 300, 200, 250, 100, 20, elevation_deg=-30)
    origin = np.zeros((1, 3))
    for cam in (flat, up, down):
        np.testing.assert_allclose(cam.project(origin), [[200, 250]], atol=1e-12)
    near = -flat.view_direction[None] * 0.5          # a point toward the viewer
    # seen from above a nearer point drops lower in the image (larger row); from below it rises
    assert up.project(near)[0, 1] > 250 + 20
    assert down.project(near)[0, 1] < 250 - 20
    np.testing.assert_allclose(up.project(near)[0, 1], 250 + 100 * 0.5 * np.sin(np.radians(30)))
    # looking from above: view direction points down
    assert up.view_direction[2] < 0 and down.view_direction[2] > 0
    # columns are unchanged by elevation
    p = np.random.default_rng(4).uniform(-1, 1, (20, 3))
    np.testing.assert_allclose(up.project(p)[:, 0], flat.project(p)[:, 0])
    np.testing.assert_allclose(np.linalg.norm(up.basis, axis=1), 1.0)
    np.testing.assert_allclose(up.basis @ up.basis.T, np.eye(3), atol=1e-12)


def test_depth_range_encloses_sphere():
    cam = ViewCamera(100, 100, 50, 50, 10, 75, 15)
    c, r = np.array([0.3, -0.2, 1.0]), 0.8
    near, far = cam.depth_range(c, r)
    d = cam.depth(c[None])[0]
    assert near < d - r and far > d + r and far - near < 2 * r * 1.01
