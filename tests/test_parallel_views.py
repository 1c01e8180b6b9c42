"""Two drawings start as front + side, and views that are all parallel are refused (#17.5): the
hull would have no depth (the sample at 0 and 180 degrees took 30 s for a 370 MB OBJ)."""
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
def test_parallel_views_are_a_problem_only_when_every_view_is_parallel(angles):
    frames = [pipeline.ViewFrame(a, 0.0, 0.0, 1.0) for a in angles]
    assert "parallel" in pipeline.parallel_views_problem(frames)
    assert pipeline.parallel_views_problem(frames + [pipeline.ViewFrame(angles[0] + 3, 0.0, 0.0, 1.0)]) is None


def test_parallel_views_are_refused_before_any_work():
    with pytest.raises(pipeline.ViewError, match=r"views: all views \(0, 180 deg\) are parallel.*no depth"):
        pipeline.run(pipeline.RebuildRequest(_views(0, 4)))              # 0 and 180 degrees


@pytest.mark.slow
def test_front_and_side_make_a_model_with_depth():
    solid = pipeline.run(pipeline.RebuildRequest(_views(0, 2)))
    assert _depth_over_width(solid.model) < 3


def test_the_cli_refuses_parallel_views_naming_the_project(tmp_path, cli):
    project = _views(0, 4)
    project = replace(project, views=tuple(replace(v, image=str(project.image_path(i)))
                                           for i, v in enumerate(project.views)),
                      extra={**project.extra, "settings": {"allow_outside_images": True}})
    save_project(project, tmp_path / "flat.json")
    for command in (["info"], ["reconstruct", "--out", tmp_path / "out"]):
        run = cli(command[0], tmp_path / "flat.json", *command[1:])
        assert run.returncode == 1 and f"{tmp_path / 'flat.json'}: views: all views (0, 180 deg)" in run.stderr
    assert not (tmp_path / "out").exists()
