"""The render process gets a stroke's model as the parts that changed, and renders what the GUI
side would render itself."""
from dataclasses import replace

import numpy as np

from toonstudio.nurbs import NurbsSurface
from toonstudio.render.model_views import camera_for
from toonstudio.ui.render_jobs import ViewRender
from toonstudio.ui.render_process import InProcessBackend, ProcessBackend


def grown(model, index: int, factor: float):
    """The model with part `index` scaled about its control points' centre (a new Part)."""
    part = model.parts[index]
    s = part.surface
    pts = s.control_points
    centre = pts.reshape(-1, 3).mean(0)
    srf = NurbsSurface(s.degree_u, s.degree_v, s.knots_u, s.knots_v, centre + factor * (pts - centre),
                       s.weights, s.periodic_u, s.periodic_v)
    parts = list(model.parts)
    parts[index] = replace(part, surface=srf)
    return replace(model, parts=tuple(parts))


def test_a_changed_part_goes_alone_and_renders_as_the_whole_model_would(opened):
    m0 = opened.result.model
    big = max(range(len(m0.parts)), key=lambda i: np.ptp(m0.parts[i].surface.control_points[..., 2]))
    m1 = grown(m0, big, 1.3)
    m2 = grown(m1, big, 0.8)
    cam = camera_for(m0, 22.5, 0)
    local = InProcessBackend()
    remote = ProcessBackend()
    sent = []
    send = remote.conn.send
    remote.conn.send = lambda msg: (sent.append(msg[0] if msg else msg), send(msg))[1]
    try:
        for m in (m0, m1):
            job = ViewRender(m, cam, "mask", contours=True)
            got, want = remote.run("canvas", job), local.run("canvas", job)
            assert np.array_equal(got.image, want.image)
            assert got.model is m
        assert sent == ["model", "job", "delta", "job"]
        assert not np.array_equal(remote.run("canvas", ViewRender(m0, cam, "mask")).image, got.image)

        # a base the render process does not hold (here: never sent): it asks, and gets it whole
        remote._sent[id(m2)] = remote._sent.pop(id(m1))       # pretend m1's key was m2's base
        m3 = grown(m1, big, 1.1)
        sent.clear()
        job = ViewRender(m3, cam, "mask", contours=False)
        assert np.array_equal(remote.run("canvas", job).image, local.run("canvas", job).image)
        assert sent[-2:] == ["model", "job"]
    finally:
        remote.close()
        local.close()


def test_a_model_with_new_parts_gets_a_half_resolution_frame_first(opened):
    m0 = opened.result.model
    m1 = grown(m0, 0, 1.2)
    cam = camera_for(m0, 22.5, 0)
    remote = ProcessBackend()
    try:
        remote.run("canvas", ViewRender(m0, cam, "mask", draft=True))
        first = []
        job = ViewRender(m1, cam, "mask", draft=True)
        full = remote.run("canvas", job, first.append)
        assert len(first) == 1 and first[0].draft and not full.draft and first[0].model is m1
        assert first[0].image.shape == (cam.height // 2, cam.width // 2) and full.image.shape == (cam.height, cam.width)
        # the draft is the same picture, coarser: sampled at its pixel centres the full one agrees
        half = full.image[1::2, 1::2] > 127
        draft = first[0].image > 127
        assert (half & draft).sum() / (half | draft).sum() > 0.98
        again = []
        remote.run("canvas", replace(job, camera=camera_for(m0, 30.0, 0)), again.append)
        assert not again, "its parts are drawn now: no draft"
        remote.run("canvas", ViewRender(grown(m1, 0, 1.1), cam, "mask"), again.append)
        assert not again, "only jobs that ask for one"
    finally:
        remote.close()


def test_a_lines_draft_is_the_full_drawing_at_half_the_resolution(opened):
    """The draft's hidden-line buffers are not supersampled (LineStyle would take 2x at half the
    size: the full frame's buffer size); its ink still follows the full drawing's within 1 px, and
    its lines are half as wide: scaled up to the frame, as wide as the full drawing's."""
    import cv2

    m0 = opened.result.model
    m1 = grown(m0, 0, 1.2)
    cam = camera_for(m0, 22.5, 0)
    job = ViewRender(m1, cam, "lines")
    assert job.drafted().supersample == 1 and job.supersample is None
    local = InProcessBackend()
    try:
        draft, full = local.run("canvas", job.drafted()), local.run("canvas", job)
        style = local.context.model_renderer().line_style
        assert style.supersample is None and style.line_width == 2.0      # put back
    finally:
        local.close()
    h, w = draft.image.shape[:2]
    ink_draft = draft.image[..., 0] < 128
    ink_full = (full.image[:2 * h, :2 * w, 0] < 128).reshape(h, 2, w, 2).any((1, 3))
    near = lambda a: cv2.dilate(a.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0     # noqa: E731
    assert ink_draft.sum() > 500
    assert (ink_draft & near(ink_full)).sum() / ink_draft.sum() > 0.9
    assert (ink_full & near(ink_draft)).sum() / ink_full.sum() > 0.9
    ink = lambda image: (255 - image[..., 0].astype(float)).sum() / 255                   # noqa: E731
    assert 0.8 < 4 * ink(draft.image) / ink(full.image) < 1.25, "scaled up: as much ink as the full frame"
