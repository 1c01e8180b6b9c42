"""Two drawings start as front + side, and views that are all parallel are reported as a model
without depth (in the report, its notes and the CLI's summary)."""
from dataclasses import replace

import numpy as np
import pytest

from toonstudio import pipeline
from toonstudio.io.project import load_project, save_project
from toonstudio.resources import sample_project
from toonstudio.ui.project_files import project_from_drawings

SAMPLE = load_project(sample_project())


def _views(*indices):
    """The sample with only these views (their drawings and calibration)."""
    return replace(SAMPLE, views=tuple(SAMPLE.views[i] for i in indices))


def _depth_over_width(model) -> float:
    """The model's extent along y (depth at angle 0) over its extent along x."""
    pts = np.concatenate([p.surface.control_points.reshape(-1, p.surface.control_points.shape[-1])[:, :3]
                          for p in model.parts])
    ext = pts.max(0) - pts.min(0)
    return ext[1] / ext[0]


def test_two_drawings_start_as_front_and_side_more_are_spread_evenly():
    folder = sample_project().parent / "views"
    two = project_from_drawings([folder / "view_00.png", folder / "view_02.png"])
    assert [v.angle_deg for v in two.views] == [0.0, 90.0]
    four = project_from_drawings([folder / f"view_0{k}.png" for k in range(4)])
    assert [v.angle_deg for v in four.views] == [0.0, 90.0, 180.0, 270.0]


@pytest.mark.parametrize("angles", [(0.0, 180.0), (90.0, 270.0, 450.0)])
def test_parallel_view_warnings_only_when_every_view_is_parallel(angles):
    frames = [pipeline.ViewFrame(a, 0.0, 0.0, 1.0) for a in angles]
    assert len(pipeline.parallel_view_warnings(frames)) == 1
    assert pipeline.parallel_view_warnings(frames + [pipeline.ViewFrame(angles[0] + 3, 0.0, 0.0, 1.0)]) == []


@pytest.mark.slow
def test_parallel_views_make_a_model_without_depth_and_say_so():
    flat = pipeline.run(pipeline.RebuildRequest(_views(0, 4)))          # 0 and 180 degrees
    assert _depth_over_width(flat.model) > 10, "the claim is true: the hull is a slab"
    (warning,) = flat.report["warnings"]
    assert "no depth" in warning and "parallel" in warning and warning in flat.report["notes"]
    solid = pipeline.run(pipeline.RebuildRequest(_views(0, 2)))         # front + side
    assert _depth_over_width(solid.model) < 3
    assert solid.report["warnings"] == [] and not any("no depth" in n for n in solid.report["notes"])


@pytest.mark.slow
def test_the_cli_prints_the_no_depth_warning(tmp_path, capsys, monkeypatch):
    """`toonstudio reconstruct` on the slab, in this process and without writing its meshes (a
    slab's are large and say nothing here): the summary carries the note."""
    from toonstudio import cli

    project = _views(0, 4)
    project = replace(project, views=tuple(replace(v, image=str(project.image_path(i)))
                                           for i, v in enumerate(project.views)))
    save_project(project, tmp_path / "flat.json")
    saved = []
    monkeypatch.setattr(cli, "limit_blas_threads", lambda: None)
    monkeypatch.setattr(pipeline, "save_reconstruction", lambda result, out: saved.append(out) or {})
    assert cli.main(["reconstruct", str(tmp_path / "flat.json"), "--out", str(tmp_path / "out")]) == 0
    assert [o.folder for o in saved] == [tmp_path / "out"]
    out = capsys.readouterr().out
    assert any(line.startswith("note: the model has no depth") for line in out.splitlines()), out
