import threading

import pytest

from toonstudio.render.camera import ViewCamera
from toonstudio.render.primitives import box
from toonstudio.render.renderer import Renderer


def test_renderer_rejects_other_threads(renderer):
    cam, m = ViewCamera(32, 32, 16, 30, 10, 0), box()
    errors = []

    def work():
        try:
            renderer.render_mask([m], cam)
        except RuntimeError as exc:
            errors.append(exc)

    t = threading.Thread(target=work)
    t.start()
    t.join()
    assert len(errors) == 1 and "thread" in str(errors[0]) and "one Renderer per thread" in str(errors[0])
    assert renderer.render_mask([m], cam).max() == 255               # still fine in its own thread


def test_renderer_per_thread_works():
    out = {}

    def work():
        with Renderer() as r:
            out["mask"] = r.render_mask([box()], ViewCamera(32, 32, 16, 30, 10, 0))

    t = threading.Thread(target=work)
    t.start()
    t.join()
    assert out["mask"].max() == 255


def test_closed_renderer_raises():
    r = Renderer()
    r.close()
    with pytest.raises(RuntimeError, match="closed"):
        r.render_mask([box()], ViewCamera(8, 8, 4, 6, 2, 0))
