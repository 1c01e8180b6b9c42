"""Zoomed in, the reprojected view is rendered again at the display's resolution, and stays true
to the frame's picture."""
import numpy as np
from PySide6.QtCore import QPointF

from tests.ui.conftest import wait_settled
from tests.ui.test_stroke_refines import distance_to_polylines
from toonstudio.render.model_views import camera_for
from toonstudio.ui.render_jobs import detail_camera, detail_rect, parts_in_frame


def test_a_detail_camera_sees_its_region_magnified(opened):
    model = opened.result.model
    base = camera_for(model, 22.5, 0)
    cam = detail_camera(base, 100.0, 40.0, 600, 500, 4.0)
    pts = np.concatenate([p.surface.control_points[..., :3].reshape(-1, 3) for p in model.parts])
    assert np.allclose(cam.project(pts), (base.project(pts) - [100.0, 40.0]) * 4.0)
    assert np.allclose(detail_rect(base, cam), (100.0, 40.0, 150.0, 125.0))


def test_culling_keeps_the_picture_of_a_zoomed_in_region(opened):
    from toonstudio.ui.render_jobs import RenderContext
    model = opened.result.model
    cam = detail_camera(camera_for(model, 22.5, 0), 200.0, 60.0, 400, 400, 4.0)    # the head
    culled = parts_in_frame(model, cam)
    assert 0 < len(culled.parts) < len(model.parts) / 2
    ctx = RenderContext()
    try:
        mr = ctx.model_renderer()
        assert np.array_equal(mr.render(model, cam, "mask"), mr.render(culled, cam, "mask"))
    finally:
        ctx.close()


def test_zooming_in_renders_the_visible_region_sharp_at_the_display_resolution(opened, qtbot):
    w = opened
    w.set_mode("mask")
    w.set_model_angle(22.5)
    wait_settled(qtbot, w)
    c = w.canvas
    assert c.zoom * c.devicePixelRatioF() < 1.5 and c.detail_rect is None, "fitted, the frame's picture will do"
    with qtbot.waitSignal(w.detailRendered, timeout=30_000) as sig:
        c.zoom_at(c.to_widget(QPointF(256, 200)), 5.0 / c.zoom)
    out = sig.args[0]
    density = c.zoom * c.devicePixelRatioF()
    assert density <= out.camera.scale / w._last_canvas.camera.scale < density * 1.42
    rect = c.detail_rect
    assert rect.contains(c.visible_rect())
    assert out.image.shape[:2] == (out.camera.height, out.camera.width) and out.camera.width >= c.width() * 0.9

    # the same mask as the frame's picture, only finer: sampled at the frame's pixel centres it
    # matches it
    base = w._last_canvas.image
    base = np.frombuffer(base.constBits(), np.uint8).reshape(base.height(), base.bytesPerLine())[:, :base.width()]
    z = out.camera.scale / w._last_canvas.camera.scale
    cols = np.arange(int(np.ceil(rect.left())), int(rect.right()))
    rows = np.arange(int(np.ceil(rect.top())), int(rect.bottom()))
    fine = out.image[((rows + 0.5 - rect.top()) * z).astype(int)[:, None],
                     ((cols + 0.5 - rect.left()) * z).astype(int)[None, :]] > 127
    coarse = base[rows[:, None], cols[None, :]] > 127
    iou = (fine & coarse).sum() / max((fine | coarse).sum(), 1)
    assert coarse.any() and iou > 0.995         # 2 px off: 0.986

    # its outline, in the frame's pixels, runs along the frame's outline, sharper (where a part
    # barely meets the next it may open a slit the frame's pixels do not show)
    fine_outline = [c * (rect.width() / out.camera.width) + (rect.x(), rect.y()) for c in out.contours]
    inner = rect.adjusted(2, 2, -2, -2)
    pts = np.concatenate([c for c in fine_outline])
    pts = pts[(pts[:, 0] > inner.left()) & (pts[:, 0] < inner.right()) &
              (pts[:, 1] > inner.top()) & (pts[:, 1] < inner.bottom())]
    assert len(pts) > 50
    assert np.percentile(distance_to_polylines(pts, c.contours), 95) < 1.0

    # a pan within the region renders nothing new
    before = w.renderer._ticket
    c.pan(3, 2)
    qtbot.wait(250)
    assert w.renderer._ticket == before
