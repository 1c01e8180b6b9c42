"""Issue 14.1 on the bundled sample: a contour stroke 10 px outside the right leg at 45 degrees
(view 2), then view 2's axis moved 11 px. With the minimal displacement the leg grew saw-tooth
fins: matches on some sections and not their neighbours moved neighbouring control rows apart,
the displacement's second difference across sections (along v) 22 px with the stroke alone, 26 px
after the axis move (the displacement itself 12 and 25 px). The contour strokes' membrane energy
keeps it to 6 and 10 px."""
from dataclasses import replace

import numpy as np
import pytest

from toonstudio import pipeline
from toonstudio.io.project import load_project
from toonstudio.refinement.contour_deform import silhouette_mask
from toonstudio.resources import sample_project

pytestmark = pytest.mark.slow      # the sample reconstructed four times


def rebuilt(project):
    return pipeline.run(pipeline.RebuildRequest(project, project.settings)).model


def leg_stroke(model) -> dict:
    v = model.views[1]
    mask = silhouette_mask(model, v.frame, v.width, v.height) > 0
    points = [[float(np.flatnonzero(mask[row]).max()) + 10.0, row + 0.5] for row in range(340, 440, 4)]
    return {"id": "s1", "kind": "contour", "angle_deg": 45.0, "frame_of_view": 1, "points": points}


def roughness_px(deformed, base) -> float:
    """The largest second difference across sections (along v) of the control points'
    displacement, in pixels of view 0."""
    d = [a.surface.control_points - b.surface.control_points for a, b in zip(deformed.parts, base.parts)]
    return max(float(np.abs(x[:, 2:] - 2 * x[:, 1:-1] + x[:, :-2]).max()) for x in d) * base.views[0].frame.scale


@pytest.mark.parametrize("axis_move_px", [0.0, 11.0])
def test_a_stroke_after_an_axis_move_deforms_smoothly_across_sections(axis_move_px):
    project = load_project(sample_project())
    stroke = leg_stroke(rebuilt(project))
    moved = project.with_view(1, axis_x=project.views[1].axis_x + axis_move_px)
    base, deformed = rebuilt(moved), rebuilt(replace(moved, extra={**moved.extra, "strokes": [stroke]}))
    assert roughness_px(deformed, base) < 12.0
