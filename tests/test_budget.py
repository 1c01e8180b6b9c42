"""#17.4: work that passes validation but would take minutes is estimated up front and refused
over the budget (60 s, 2 GB; a turntable 10 min), naming what and how to go ahead (--no-budget)."""
import time
from dataclasses import replace

import pytest

from tests.render.render_shapes import nurbs_sphere, one_part_model
from toonstudio import pipeline
from toonstudio.io.model_json import save_model
from toonstudio.io.project import load_project, save_project
from toonstudio.reconstruction.build import ReconstructionSettings
from toonstudio.resources import sample_project

SAMPLE = load_project(sample_project())
LIMITS = ReconstructionSettings(slice_step_px=0.25, section_ctrl=1000, section_samples=20000)   # 144 s, 7 GB here


def test_settings_at_their_limits_are_refused_before_the_work():
    t = time.perf_counter()
    with pytest.raises(pipeline.BudgetError, match=r"the sections \(slice_step_px 0.25, section_samples 20000, "
                                                   r"section_ctrl 1000\) would take about \d+ s and 6.9 GB.*--no-budget"):
        pipeline.run(pipeline.RebuildRequest(SAMPLE, LIMITS))
    assert time.perf_counter() - t < 10, "refused up front"


def test_a_curve_stroke_with_500_control_points_is_refused():
    stroke = {"id": "belt", "kind": "curve", "n_ctrl": 500,
              "drawings": [{"angle_deg": 0, "points": [[200, 300], [300, 300]]},
                           {"angle_deg": 90, "points": [[200, 300], [300, 300]]}]}
    project = replace(SAMPLE, extra={**SAMPLE.extra, "strokes": [stroke]})
    with pytest.raises(pipeline.BudgetError, match=r"curve stroke belt \(n_ctrl 500\) would take about 825 s, over"):
        pipeline.run(pipeline.RebuildRequest(project))


@pytest.mark.parametrize("rows", [512, 768, 2048])
def test_the_defaults_are_well_within_the_budget(rows):
    """The sample (512 rows) and spot (768) take 0.4 to 1.6 s; a 2048-row drawing too is fine."""
    pipeline.check_budget(pipeline.work_estimate(ReconstructionSettings(), rows))


def test_the_cli_says_how_to_go_ahead_and_no_budget_does(tmp_path, cli, monkeypatch):
    project = replace(SAMPLE, extra={**SAMPLE.extra, "settings": {"slice_step_px": 0.25, "section_ctrl": 1000,
                                                                  "section_samples": 20000}})
    project = replace(project, folder=tmp_path)
    for i, v in enumerate(SAMPLE.views):
        (tmp_path / v.image).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / v.image).write_bytes(SAMPLE.image_path(i).read_bytes())
    save_project(project, tmp_path / "p.json")
    run = cli("reconstruct", tmp_path / "p.json", "--out", tmp_path / "out")
    assert run.returncode == 1 and f"{tmp_path / 'p.json'}: the sections" in run.stderr and "--no-budget" in run.stderr
    assert not (tmp_path / "out").exists() and not (tmp_path / ".out.lock").exists(), "nothing left behind"
    asked = []
    monkeypatch.setattr(pipeline, "run", lambda request, progress: asked.append(request) or 1 / 0)
    cli("reconstruct", tmp_path / "p.json", "--out", tmp_path / "out", "--no-budget")
    assert [r.budget for r in asked] == [False]


def test_a_turntable_of_hours_is_refused(tmp_path, cli):
    save_model(one_part_model([nurbs_sphere(1.0, (0, 0, 1.4))], width=64, height=64, axis_x=32, baseline_y=60,
                               scale=20), tmp_path / "model.json")
    run = cli("render", tmp_path / "model.json", "--turntable", "3600", "--size", "4096x4096",
              "--turntable-video", "none", "--out", tmp_path / "r")
    assert run.returncode == 2 and "3600 frames of 4096x4096 would take about 84 min" in run.stderr, run.stderr
    assert "--no-budget" in run.stderr and not (tmp_path / "r").exists()


def test_a_point_stroke_dragged_off_the_picture_is_refused():
    """#17.5: 1e6 px passes the stroke's own checks, and wrote a 166 MB OBJ."""
    stroke = {"id": "far", "kind": "point", "angle_deg": 30, "from": [256, 200], "to": [256 + 1e6, 200]}
    project = replace(SAMPLE, extra={**SAMPLE.extra, "strokes": [stroke]})
    with pytest.raises(pipeline.ViewError, match=r"strokes: far: drags the surface 1000000 px, farther than the "
                                                 r"diagonal of views\[0\] \(724 px\)"):
        pipeline.run(pipeline.RebuildRequest(project))


def test_a_3d_point_stroke_moved_off_the_picture_is_refused():
    """A 3D move of 1e6 world units is 2e8 px in views[0] (200 px a unit): refused like a 2D drag,
    where it reconstructed into a 163 MB OBJ."""
    stroke = {"id": "far3d", "kind": "point3d", "source": [0.1, 0.0, 1.2], "target": [1e6, 0.0, 0.0]}
    project = replace(SAMPLE, extra={**SAMPLE.extra, "strokes": [stroke]})
    with pytest.raises(pipeline.ViewError, match=r"strokes: far3d: drags the surface 199999980 px, farther than the "
                                                 r"diagonal of views\[0\] \(724 px\)"):
        pipeline.run(pipeline.RebuildRequest(project))
