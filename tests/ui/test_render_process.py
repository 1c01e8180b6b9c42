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
