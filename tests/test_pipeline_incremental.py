"""The GUI's interactive rebuilds: strokes added one at a time are solved one at a time, and
the report's IoU comes in a second step; both must give what a full run gives."""
from dataclasses import replace

import numpy as np
import pytest

from toonstudio import pipeline
from toonstudio.reconstruction.raster import ModelRaster
from toonstudio.refinement.apply import outline_loops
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


def test_the_contour_solver_state_carried_between_runs_changes_nothing_but_the_work(bruno, monkeypatch):
    """apply_strokes can start from the solver state an earlier call left (the pipeline keeps one
    per reconstruction): on the model that call made, or synced back to another (an undo), the
    control points are a fresh state's exactly, and sections searched before are not searched
    again."""
    from toonstudio.core import contours
    from toonstudio.refinement.apply import apply_strokes
    from toonstudio.refinement.strokes import parse_strokes

    project, model = bruno
    # a and b apart on the outline: b searches parts that a searched and did not move
    a, b = parse_strokes([contour_stroke(model, "a", 22.5, 0.5), contour_stroke(model, "b", 22.5, 0.25)])
    searched = []
    extremes = contours.ContourGrid._extremes             # each grid's share of a search

    def counting(self, view_dirs, sections=None):
        searched.append(self.vs.size if sections is None else len(sections))
        return extremes(self, view_dirs, sections)

    monkeypatch.setattr(contours.ContourGrid, "_extremes", counting)
    first = apply_strokes(model, [a], conflicts=False)
    assert first.contours is not None
    for start in (first.model, model):            # the next stroke, and a stroke after an undo
        searched.clear()
        fresh = apply_strokes(start, [b], conflicts=False)
        fresh_work = sum(searched)
        searched.clear()
        carried = apply_strokes(start, [b], conflicts=False, contours=first.contours)
        assert max_control_point_difference(fresh.model, carried.model) == 0.0
        assert max_control_point_difference(fresh.model, start) > 0.01, "stroke b moved the model"
        assert sum(searched) < fresh_work, (sum(searched), fresh_work)
        first = carried


def test_the_conflict_check_measures_on_the_refinements_solver_state(bruno, monkeypatch):
    """complete_report's conflict check starts from the contour solver state that the strokes'
    solve left (its grids and generators), not from a new one, and finds what a new one finds."""
    from toonstudio.refinement import apply
    from toonstudio.refinement.strokes import parse_strokes

    project, model = bruno
    strokes = [contour_stroke(model, "k1", 67.5, 0.2), contour_stroke(model, "k2", 67.5, 0.5)]
    made = []

    class Counted(apply.ModelContours):
        def __init__(self, *args, **kwargs):
            made.append(1)
            super().__init__(*args, **kwargs)

    monkeypatch.setattr(apply, "ModelContours", Counted)
    pipeline._REFINED_CACHE.clear()
    pipeline._CONTOURS.clear()
    full = pipeline.run(pipeline.RebuildRequest(with_strokes(project, strokes), project.settings))
    assert len(made) == 1, "the strokes' solve made one; the conflict check made none"
    fresh = apply.stroke_conflicts(full.model, parse_strokes(strokes), full.report["strokes"], full.refine)
    assert len(made) == 2
    assert [r.get("final_residual_px") for r in full.report["strokes"]] == \
        [next((round(c.final_px, 4) for c in fresh if c.id == s["id"]), None) for s in strokes]


def test_the_remembered_models_key_a_stroke_by_all_it_says(bruno):
    """Strokes key the remembered models exactly: the same stroke parsed again has the same key;
    one point moved by a rounding, or another pen pressure, another key."""
    from toonstudio.refinement.strokes import parse_strokes

    _, model = bruno
    raw = contour_stroke(model, "s", 22.5, 0.2)
    nudged = dict(raw, points=[[x + 1e-9 * (k == 3), y] for k, (x, y) in enumerate(raw["points"])])
    pressed = dict(raw, pressure=[0.5] * len(raw["points"]))
    a, b, c, d = (parse_strokes([s])[0] for s in (raw, dict(raw, id="t"), nudged, pressed))
    assert pipeline._stroke_key(a) == pipeline._stroke_key(parse_strokes([raw])[0])
    assert len({pipeline._stroke_key(s) for s in (a, b, c, d)}) == 4


def test_the_newest_strokes_solve_rounds_are_handed_out_on_the_earlier_strokes_model(bruno):
    """run(preview=...) hands out the model after each solve round of the stroke it solves (the
    app's first look): the parts that stroke leaves alone are the earlier strokes' own. A run
    that solves nothing hands out nothing."""
    project, model = bruno
    strokes = [contour_stroke(model, "p1", 60.0, 0.1), contour_stroke(model, "p2", 60.0, 0.5)]
    pipeline._REFINED_CACHE.clear()
    first = pipeline.run(pipeline.RebuildRequest(with_strokes(project, strokes[:1]), project.settings, report=False))
    request = pipeline.RebuildRequest(with_strokes(project, strokes), project.settings, report=False)
    seen = []
    second = pipeline.run(request, preview=seen.append)
    assert second.report["strokes_reused"] == 1
    assert len(seen) == second.report["strokes"][-1]["iterations"] >= 1
    kept = [i for i, (a, b) in enumerate(zip(first.model.parts, second.model.parts)) if a.surface is b.surface]
    assert kept and len(kept) < len(first.model.parts)
    assert all(seen[0].parts[i].surface is first.model.parts[i].surface for i in kept)
    assert max_control_point_difference(seen[0], first.model) > 0.01, "the round moved the parts it solved"
    again = []
    assert pipeline.run(request, preview=again.append).model is second.model and again == []
