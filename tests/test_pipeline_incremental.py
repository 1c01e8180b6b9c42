"""The GUI's interactive rebuilds: strokes added one at a time are solved one at a time, and
the report's IoU comes in a second step; both must give what a full run gives."""
from dataclasses import replace

import numpy as np
import pytest

from toonstudio import pipeline
from toonstudio.core.raster import ModelRaster
from toonstudio.core.refine import outline_loops
from toonstudio.io.project import load_project
from toonstudio.resources import sample_project


@pytest.fixture(scope="module")
def bruno():
    project = load_project(sample_project())
    return project, pipeline.run(pipeline.RebuildRequest(project, project.settings)).model


def contour_stroke(model, sid: str, angle: float, where: float) -> dict:
    """A contour stroke 6 px outside the base model's outline at `angle`, over a twelfth of it
    starting at fraction `where` of the outline."""
    v = model.views[0]
    mask = ModelRaster(model).mask(replace(v.frame, angle_deg=angle), v.width, v.height)
    loop = max(outline_loops(mask), key=len)
    n = len(loop)
    seg = loop[int(where * n): int(where * n) + n // 12: 2]
    out = seg - loop.mean(0)
    out /= np.linalg.norm(out, axis=1, keepdims=True)
    return {"id": sid, "kind": "contour", "angle_deg": angle, "frame_of_view": 0,
            "points": np.round(seg + 6 * out, 2).tolist(), "enabled": True}


def with_strokes(project, strokes):
    return replace(project, extra={**project.extra, "strokes": list(strokes)})


def max_control_point_difference(a, b) -> float:
    assert [p.name for p in a.parts] == [p.name for p in b.parts]
    return max(float(np.abs(p.surface.control_points - q.surface.control_points).max())
               for p, q in zip(a.parts, b.parts))


def test_strokes_added_one_at_a_time_give_the_full_rebuilds_model(bruno):
    project, model = bruno
    strokes = [contour_stroke(model, "s1", 22.5, 0.2), contour_stroke(model, "s2", 22.5, 0.6),
               contour_stroke(model, "s3", 90.0, 0.4)]
    full = pipeline.run(pipeline.RebuildRequest(with_strokes(project, strokes), project.settings))
    assert "strokes_reused" not in full.report, "the CLI's full run solves every stroke"

    pipeline._REFINED_CACHE.clear()
    steps = [pipeline.run(pipeline.RebuildRequest(with_strokes(project, strokes[:n]), project.settings,
                                                  report=False)) for n in (1, 2, 3)]
    assert [s.report.get("strokes_reused", 0) for s in steps] == [0, 1, 2]
    last = steps[-1]
    assert max_control_point_difference(full.model, model) > 0.01, "the strokes moved the model"
    assert max_control_point_difference(full.model, last.model) <= 1e-9
    assert [r["residual_px"] for r in last.report["strokes"]] == [r["residual_px"] for r in full.report["strokes"]]

    assert "views" not in last.report, "the interactive run leaves the IoU for later"
    completed = pipeline.complete_report(last)
    assert completed.model is last.model
    assert completed.report["views"] == full.report["views"]

    # undo of the last stroke: the remembered model, no solve
    undone = pipeline.run(pipeline.RebuildRequest(with_strokes(project, strokes[:2]), project.settings,
                                                  report=False))
    assert undone.model is steps[1].model and "strokes" not in undone.report["timings_s"]


def test_a_cancelled_stroke_solve_is_not_remembered(bruno):
    project, model = bruno
    strokes = [contour_stroke(model, "c1", 45.0, 0.3), contour_stroke(model, "c2", 45.0, 0.7)]
    pipeline._REFINED_CACHE.clear()
    request = pipeline.RebuildRequest(with_strokes(project, strokes), project.settings, report=False)
    seen = []

    def cancel_in_the_second_stroke(stage, fraction):
        seen.append((stage, fraction))

    with pytest.raises(pipeline.Cancelled):
        pipeline.run(request, cancel_in_the_second_stroke, lambda: ("strokes", 0.5) in seen)
    again = pipeline.run(request)
    assert again.report.get("strokes_reused", 0) == 0, "the half-solved list was not remembered"
    full = pipeline.run(replace(request, report=True))
    assert max_control_point_difference(full.model, again.model) <= 1e-9
