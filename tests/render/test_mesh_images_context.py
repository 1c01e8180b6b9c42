import gc
import os

import cv2
import moderngl
import numpy as np
import pytest

from toonstudio.render.camera import ViewCamera
from toonstudio.render.context import RenderUnavailable, create_context
from toonstudio.render.images import write_png
from toonstudio.render.mesh import Mesh
from toonstudio.render.primitives import box, torus, uv_sphere


def test_mesh_conversion_and_validation():
    m = Mesh("t", [[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 0, 1]] * 3, [[0, 1, 2]])
    assert m.vertices.dtype == np.float32 and m.normals.dtype == np.float32 and m.triangles.dtype == np.uint32
    assert m.vertices.shape == (3, 3) and m.triangles.shape == (1, 3)
    with pytest.raises(ValueError):
        m.vertices[0, 0] = 5                         # read-only: cached GPU buffers stay valid
    with pytest.raises(ValueError):
        Mesh("bad", m.vertices, m.normals, [[0, 1, 3]])
    with pytest.raises(ValueError):
        Mesh("bad", m.vertices, m.normals[:2], [[0, 1, 2]])
    with pytest.raises(Exception):
        m.name = "x"                                 # frozen
    assert not m.closed_outward                      # a single triangle is open


def test_closed_outward():
    for m in (uv_sphere(), torus(), box()):
        assert m.closed_outward
        assert not Mesh("in", m.vertices, m.normals, m.triangles[:, ::-1]).closed_outward
        assert not Mesh("open", m.vertices, m.normals, m.triangles[1:]).closed_outward
        t = m.triangles.copy()
        t[0] = t[0, ::-1]                                          # one face wound the other way
        assert not Mesh("mixed", m.vertices, m.normals, t).closed_outward
        twice = np.vstack([m.triangles, m.triangles])              # every edge used twice each way
        assert not Mesh("twice", m.vertices, m.normals, twice).closed_outward


def test_write_png_roundtrip_and_atomic(tmp_path):
    rgba = np.zeros((5, 7, 4), np.uint8)
    rgba[..., 0], rgba[..., 3] = 200, 128            # red, half transparent
    write_png(tmp_path / "a.png", rgba)
    back = cv2.imread(str(tmp_path / "a.png"), cv2.IMREAD_UNCHANGED)
    np.testing.assert_array_equal(back[..., [2, 1, 0, 3]], rgba)      # stored RGBA, not BGRA
    rgb = rgba[..., :3].copy()
    write_png(tmp_path / "b.png", rgb)
    np.testing.assert_array_equal(cv2.imread(str(tmp_path / "b.png"))[..., ::-1], rgb)
    write_png(tmp_path / "c.png", np.eye(4, dtype=bool))
    assert cv2.imread(str(tmp_path / "c.png"), cv2.IMREAD_UNCHANGED)[0, 0] == 255
    write_png(tmp_path / "a.png", rgb)               # overwrite in place
    assert cv2.imread(str(tmp_path / "a.png"), cv2.IMREAD_UNCHANGED).shape == (5, 7, 3)
    with pytest.raises(ValueError):
        write_png(tmp_path / "d.png", np.zeros((4, 4), np.float32))
    assert sorted(os.listdir(tmp_path)) == ["a.png", "b.png", "c.png"]   # no temp files left
    umask = os.umask(0o022)
    os.umask(umask)
    assert os.stat(tmp_path / "a.png").st_mode & 0o777 == 0o666 & ~umask      # not mkstemp's 0600


def test_create_context_fallback_and_error(monkeypatch):
    calls = []

    def fake(require=330, **kw):
        calls.append(kw.get("backend"))
        raise Exception("no display\nsecond line")

    monkeypatch.setattr(moderngl, "create_standalone_context", fake)
    with pytest.raises(RenderUnavailable) as info:
        create_context()
    assert calls == ["egl", None]                                     # EGL first, then default
    msg = str(info.value)
    assert "\n" not in msg and "apt-get install libegl1 libgl1-mesa-dri" in msg
    assert isinstance(info.value, RuntimeError)


def test_create_context_is_gl_33_plus():
    ctx = create_context()
    try:
        assert ctx.version_code >= 330
    finally:
        ctx.release()


def test_vbo_cache_per_mesh_and_release(renderer):
    cam = ViewCamera(32, 32, 16, 30, 10, 0)
    m = box()
    renderer.render_shaded([m], cam)
    n = len(renderer._meshes)
    renderer.render_mask([m], cam)
    renderer.render_shaded([m], cam)
    assert len(renderer._meshes) == n                                 # reused, not re-uploaded
    del m
    gc.collect()
    renderer.render_mask([box()], cam)                                # purges the dead entry
    assert len(renderer._meshes) == n
