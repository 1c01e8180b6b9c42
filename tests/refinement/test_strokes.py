"""Strokes in the project file: parsing, validation errors, round trips, and applying them."""
import json
from dataclasses import replace

import cv2
import numpy as np
import pytest

from toonstudio import pipeline
from toonstudio.core.frame import ViewFrame
from toonstudio.refinement.apply import apply_strokes, outline_loops, pick_surface_point
from toonstudio.refinement.strokes import (ContourStroke, CurveStroke, Drawing, Point3DStroke, PointStroke,
                                     RefineSettings, StrokeError, parse_strokes, strokes_of, strokes_to_list)
from toonstudio.io.project import ProjectError, load_project, save_project

ISSUE_EXAMPLES = [
    {"id": "s1", "kind": "contour", "angle_deg": 22.5, "frame_of_view": 0,
     "points": [[412.0, 300.5], [415.2, 310.0]], "enabled": True},
    {"id": "s2", "kind": "curve", "drawings": [{"angle_deg": 0, "frame_of_view": 0, "points": [[0, 0], [1, 1]]},
                                               {"angle_deg": 90, "frame_of_view": 0, "points": [[0, 0], [1, 2]]}],
     "enabled": True},
    {"id": "s3", "kind": "point", "angle_deg": 30, "frame_of_view": 0, "from": [400, 220], "to": [430, 215],
     "enabled": True},
    {"id": "s4", "kind": "point3d", "source": [0.1, 0.0, 1.2], "target": [0.1, -0.1, 1.25], "enabled": True},
]


def test_the_issue_examples_parse_and_round_trip():
    strokes = parse_strokes(ISSUE_EXAMPLES, "project.json", 2)
    assert [type(s) for s in strokes] == [ContourStroke, CurveStroke, PointStroke, Point3DStroke]
    s1, s2, s3, s4 = strokes
    assert s1.angle_deg == 22.5 and s1.points[1] == (415.2, 310.0) and not s1.is_closed
    assert isinstance(s2.drawings[1], Drawing) and s2.drawings[1].angle_deg == 90
    assert s3.from_ == (400.0, 220.0) and s3.to == (430.0, 215.0)
    assert s4.target == (0.1, -0.1, 1.25)
    back = strokes_to_list(strokes)
    assert parse_strokes(back, "project.json", 2) == strokes
    assert json.loads(json.dumps(back))[2]["from"] == [400.0, 220.0]


def test_unknown_fields_are_kept():
    raw = [dict(ISSUE_EXAMPLES[0], color="red", pressure=[0.2, 0.9])]
    (s,) = parse_strokes(raw, "project.json", 1)
    assert s.extra == {"color": "red", "pressure": [0.2, 0.9]}
    assert strokes_to_list([s])[0]["color"] == "red"


@pytest.mark.parametrize("stroke, where, reason", [
    ({"kind": "blob"}, "strokes[0].kind", "expected one of contour, curve, point, point3d"),
    ({"kind": "contour", "angle_deg": 0}, "strokes[0].points", "missing"),
    ({"kind": "contour", "angle_deg": "x", "points": [[0, 0], [1, 1]]}, "strokes[0].angle_deg", "expected a number"),
    ({"kind": "contour", "angle_deg": 0, "points": [[0, 0]]}, "strokes[0].points", "at least 2 points"),
    ({"kind": "contour", "angle_deg": 0, "points": [[0, 0], [1]]}, "strokes[0].points[1]", "expected [x, y]"),
    ({"kind": "contour", "angle_deg": 0, "frame_of_view": 3, "points": [[0, 0], [1, 1]]},
     "strokes[0].frame_of_view", "no view 3"),
    ({"kind": "contour", "angle_deg": 0, "points": [[0, 0], [1, 1]], "capture_px": -1},
     "strokes[0].capture_px", "greater than 0"),
    ({"kind": "curve", "drawings": [{"angle_deg": 0, "points": [[0, 0], [1, 1]]}]},
     "strokes[0].drawings", "at least 2 drawings"),
    ({"kind": "point", "angle_deg": 0, "from": [1, 2], "to": [1, 2, 3]}, "strokes[0].to", "expected [x, y]"),
    ({"kind": "point3d", "source": [0, 0, 0], "target": [0, 0, float("nan")]}, "strokes[0].target[2]", "finite"),
    ({"kind": "point3d", "source": [0, 0, 0], "target": [0, 0, 1], "enabled": "yes"}, "strokes[0].enabled",
     "true or false"),
    # values that would overflow the solvers or run them out of memory
    ({"kind": "contour", "angle_deg": 0, "points": [[10 ** 400, 0], [1, 1]]}, "strokes[0].points[0][0]",
     "out of range"),
    ({"kind": "point3d", "source": [0, 0, 0], "target": [0, 1e300, 1]}, "strokes[0].target[1]", "out of range"),
    ({"kind": "curve", "n_ctrl": 10 ** 7, "drawings": [{"angle_deg": 0, "points": [[0, 0], [1, 1]]},
                                                       {"angle_deg": 90, "points": [[0, 0], [1, 1]]}]},
     "strokes[0].n_ctrl", "from 4 to 500"),
])
def test_errors_name_the_file_and_the_field(stroke, where, reason):
    with pytest.raises(StrokeError) as err:
        parse_strokes([stroke], "project.json", 2)
    assert str(err.value).startswith(f"project.json: {where}: ")
    assert reason in str(err.value)
    assert isinstance(err.value, ProjectError)


def test_duplicate_ids_are_refused():
    raw = [ISSUE_EXAMPLES[3], dict(ISSUE_EXAMPLES[3])]
    with pytest.raises(StrokeError, match=r"strokes\[1\]\.id: 's4' is also the id of strokes\[0\]"):
        parse_strokes(raw, "project.json", 1)


def test_outline_loops_follow_the_boundary_between_pixel_centres():
    yy, xx = np.mgrid[0:200, 0:200] + 0.5
    disk = (xx - 100) ** 2 + (yy - 90) ** 2 <= 60 ** 2
    disk[80:100, 95:105] = False                                 # a hole
    loops = outline_loops(disk)
    assert len(loops) == 2
    outer = max(loops, key=len)
    r = np.hypot(outer[:, 0] - 100, outer[:, 1] - 90)
    assert np.abs(r - 60).max() < 0.6


# ------------------------------------------------------------------ applying
def ellipsoid_project(tmp_path, strokes=None, settings=None, axis=(0.0, 0.0, 1.2), size=240, scale=80.0,
                      load=True):
    """A 4-view project of an axis-aligned ellipsoid, drawn as filled silhouettes."""
    views = []
    for i, a in enumerate([0, 45, 90, 150]):
        f = ViewFrame(a, size / 2, 0.9 * size, scale)
        t = np.radians(a)
        hw = np.hypot(0.8 * np.cos(t), 0.55 * np.sin(t))
        c = np.arange(size) + 0.5
        cx = f.axis_x + scale * (axis[0] * np.cos(t) + axis[1] * np.sin(t))
        cy = f.baseline_y - scale * axis[2]
        inside = ((c[None] - cx) / (scale * hw)) ** 2 + ((c[:, None] - cy) / (scale * 1.0)) ** 2 <= 1
        cv2.imwrite(str(tmp_path / f"v{i}.png"), np.where(inside, 0, 255).astype(np.uint8))
        views.append({"image": f"v{i}.png", "angle_deg": a, "axis_x": size / 2, "baseline_y": 0.9 * size,
                      "scale": scale})
    doc = {"format": "toonstudio-project", "version": 1, "name": "egg", "views": views}
    if strokes is not None:
        doc["strokes"] = strokes
    if settings is not None:
        doc["settings"] = settings
    (tmp_path / "project.json").write_text(json.dumps(doc))
    return load_project(tmp_path / "project.json") if load else None


@pytest.fixture(scope="module")
def egg_model(tmp_path_factory):
    project = ellipsoid_project(tmp_path_factory.mktemp("egg"))
    return pipeline.run(pipeline.RebuildRequest(project, project.settings)).model


def test_point3d_stroke_moves_the_nearest_surface_point_exactly(egg_model):
    s = Point3DStroke("p", (0.8, 0.0, 1.2), (0.9, 0.05, 1.25))
    result = apply_strokes(egg_model, [s])
    rep = result.reports[0]
    assert rep.status == "applied" and rep.residual_px < 1e-6
    assert rep.details["source_off_px"] < 2.0


def test_point_stroke_drags_the_visible_point_within_the_view_plane(egg_model):
    f = egg_model.views[0].frame
    frame = ViewFrame(30.0, f.axis_x, f.baseline_y, f.scale)
    src = (f.axis_x + 20.0, f.baseline_y - f.scale * 1.2)
    hit = pick_surface_point(egg_model, frame, src)
    assert hit is not None
    i, u, v, xyz = hit
    assert xyz @ frame.view_dir < 0                            # the near side, facing the viewer
    s = PointStroke("d", 30.0, 0, src, (src[0] + 6.0, src[1] - 4.0))
    result = apply_strokes(egg_model, [s])
    rep = result.reports[0]
    assert rep.status == "applied" and rep.residual_px < 1e-6
    moved = result.model.parts[i].surface.evaluate([u], [v])[0]
    assert np.allclose(frame.project(moved[None])[0], s.to, atol=1e-6)
    assert abs((moved - xyz) @ frame.view_dir) < 1e-9           # depth unchanged


def test_point_stroke_off_the_model_is_skipped(egg_model):
    result = apply_strokes(egg_model, [PointStroke("x", 0.0, 0, (2.0, 2.0), (5.0, 5.0))])
    assert result.reports[0].status == "skipped"
    assert result.model is egg_model


def test_curve_stroke_puts_the_surface_through_the_3d_curve(egg_model):
    f = egg_model.views[0].frame
    # a short curve just off the egg's front, drawn in two views
    pts3 = np.array([[0.0, -0.6, 1.0 + 0.02 * k] for k in range(11)])
    drawings = [Drawing(a, 0, tuple(map(tuple, ViewFrame(a, f.axis_x, f.baseline_y, f.scale).project(pts3))))
                for a in (0.0, 90.0)]
    result = apply_strokes(egg_model, [CurveStroke("c", tuple(drawings), n_ctrl=4)])
    rep = result.reports[0]
    assert rep.status == "applied", rep.to_dict()
    assert rep.residual_px < 0.05 and max(rep.details["reprojection_px"]) < 0.01
    assert "c" in result.curves


def test_point_strokes_are_smooth_by_default(egg_model):
    s = Point3DStroke("p", (0.8, 0.0, 1.2), (0.95, 0.0, 1.2))
    a = apply_strokes(egg_model, [s], RefineSettings(energy="minimal")).model.parts[0].surface.control_points
    b = apply_strokes(egg_model, [s]).model.parts[0].surface.control_points
    base = egg_model.parts[0].surface.control_points
    moved_a = np.count_nonzero(np.abs(a - base).sum(-1) > 1e-12)
    moved_b = np.count_nonzero(np.abs(b - base).sum(-1) > 1e-12)
    assert moved_b > moved_a


def test_disabled_strokes_are_reported_and_not_applied(egg_model):
    s = Point3DStroke("p", (0.8, 0.0, 1.2), (0.9, 0.0, 1.2), enabled=False)
    result = apply_strokes(egg_model, [s])
    assert result.reports[0].status == "disabled" and result.model is egg_model


# ------------------------------------------------------------------ the pipeline
def test_reconstruct_applies_the_project_strokes_and_reports_residuals(tmp_path):
    strokes = [{"id": "pull", "kind": "point3d", "source": [0.8, 0.0, 1.2], "target": [0.9, 0.0, 1.2]},
               {"id": "far", "kind": "contour", "angle_deg": 0, "points": [[5, 5], [6, 30]]},
               {"id": "off", "kind": "point3d", "source": [0.8, 0.0, 1.2], "target": [0.9, 0.0, 1.2],
                "enabled": False}]
    project = ellipsoid_project(tmp_path, strokes)
    assert [s.id for s in strokes_of(project)] == ["pull", "far", "off"]
    result = pipeline.run(pipeline.RebuildRequest(project, project.settings))
    reps = {r["id"]: r for r in result.report["strokes"]}
    assert reps["pull"]["status"] == "applied" and reps["pull"]["residual_px"] < 1e-6
    assert reps["far"]["status"] == "skipped" and reps["far"]["warnings"]
    assert reps["off"]["status"] == "disabled"
    assert "strokes" in result.report["timings_s"]
    assert all(v["iou"] > 0.97 for v in result.report["views"])
    # moving a view's axis rebuilds, and the stroke is applied again to the new model
    moved = project.with_view(1, axis_x=project.views[1].axis_x + 1.0)
    again = pipeline.run(pipeline.RebuildRequest(moved, moved.settings))
    assert {r["id"]: r for r in again.report["strokes"]}["pull"]["residual_px"] < 1e-6


def test_project_with_strokes_saves_them_back(tmp_path):
    project = ellipsoid_project(tmp_path, [ISSUE_EXAMPLES[3]], {"correct": False})
    save_project(project, tmp_path / "again.json")
    doc = json.loads((tmp_path / "again.json").read_text())
    assert doc["strokes"] == [ISSUE_EXAMPLES[3]] and doc["settings"] == {"correct": False}


def test_bad_strokes_and_settings_are_refused_on_load(tmp_path):
    ellipsoid_project(tmp_path, [{"id": "s", "kind": "point3d", "source": [0, 0], "target": [0, 0, 0]}],
                      load=False)
    with pytest.raises(ProjectError, match=r"project\.json: strokes\[0\]\.source: expected \[x, y, z\], got"):
        load_project(tmp_path / "project.json")
    ellipsoid_project(tmp_path, [], {"correct": "yes"}, load=False)
    with pytest.raises(ProjectError, match=r"project\.json: settings\.correct: expected true or false"):
        load_project(tmp_path / "project.json")


def test_correct_setting_runs_the_correction(tmp_path):
    project = ellipsoid_project(tmp_path, None, {"correct": True})
    result = pipeline.run(pipeline.RebuildRequest(project, project.settings))
    corr = result.report["correction"]
    assert len(corr["views"]) == 4 and all(v["residual_px"] is not None for v in corr["views"])
    assert all(v["iou"] > 0.98 for v in result.report["views"])


def egg_side_stroke(sid, off_px):
    """A contour stroke along the right side of the egg's outline at 0 degrees, `off_px` outside it
    (inside if negative): the ellipse of semi-axes 64 x 80 px about (120, 120), widened."""
    t = np.linspace(-0.6, 0.6, 25)
    pts = np.column_stack([120.0 + (64.0 + off_px) * np.cos(t), 0.9 * 240 - 80.0 * 1.2 + 80.0 * np.sin(t)])
    return {"id": sid, "kind": "contour", "angle_deg": 0.0, "points": np.round(pts, 3).tolist()}


@pytest.mark.slow                     # the pipeline end to end, five times
def test_conflicts_are_warned_alike_stroke_by_stroke_and_all_at_once(tmp_path):
    """The GUI solves only the strokes added since its remembered model; the conflict check (in
    its deferred report step) must still see the whole list: a stroke that undoes an earlier one
    is warned about as in the CLI."""
    strokes = [egg_side_stroke("out", 8.0),
               {"id": "p1", "kind": "point3d", "source": [0.0, -0.55, 1.2], "target": [0.0, -0.65, 1.2]},
               egg_side_stroke("in", -8.0),                   # undoes "out"
               {"id": "p2", "kind": "point3d", "source": [0.0, -0.65, 1.2], "target": [0.0, -0.5, 1.2]}]
    project = ellipsoid_project(tmp_path, strokes)
    full = pipeline.run(pipeline.RebuildRequest(project, project.settings))
    pipeline._REFINED_CACHE.clear()
    for n in range(1, len(strokes) + 1):
        step = replace(project, extra={**project.extra, "strokes": strokes[:n]})
        last = pipeline.run(pipeline.RebuildRequest(step, step.settings, report=False))
    assert last.report["strokes_reused"] == 3, "the last rebuild solved only the last stroke"
    last = pipeline.complete_report(last)            # the GUI's deferred report step
    again = pipeline.complete_report(last).report
    assert (again["strokes"], again["notes"]) == (last.report["strokes"], last.report["notes"]), "warned once"
    got, want = ({r["id"]: r for r in x.report["strokes"]} for x in (last, full))
    assert [r["status"] for r in want.values()] == ["applied"] * 4
    for sid in ("out", "p1"):                                     # undone by "in" and by "p2"
        assert any("conflicts" in w for w in want[sid]["warnings"]), want[sid]
        assert want[sid]["final_residual_px"] > want[sid]["residual_px"] + 1.0
    assert not any("conflicts" in w for sid in ("in", "p2") for w in want[sid]["warnings"])
    for sid in want:
        assert got[sid]["warnings"] == want[sid]["warnings"], sid
        assert got[sid].get("final_residual_px") == want[sid].get("final_residual_px"), sid
        assert all(np.isfinite(got[sid][k]) for k in ("residual_px", "initial_px"))
    assert [w for w in last.report["notes"] if "conflicts" in w] == \
           [w for w in full.report["notes"] if "conflicts" in w] != []
