"""#17.5: a view the model cannot match is reported, not passed over with exit 0: a drawing off
its calibration, and line art on a transparent ground (whose alpha is the ink, not the figure)."""
import shutil

import cv2
import numpy as np
import pytest

from toonstudio import pipeline
from toonstudio.io.project import load_project
from toonstudio.reconstruction.images import load_image
from toonstudio.reconstruction.silhouette import silhouette_mask
from toonstudio.resources import sample_project


@pytest.fixture
def sample(tmp_path):
    shutil.copytree(sample_project().parent, tmp_path / "bruno")
    return load_project(tmp_path / "bruno" / "project.json")


def _warnings(project):
    return pipeline.run(pipeline.RebuildRequest(project)).report["warnings"]


def test_the_sample_matches_every_view(sample):
    assert _warnings(sample) == []


def test_a_drawing_moved_off_its_calibration_is_reported(sample):
    moved = sample.with_view(2, axis_x=sample.views[2].axis_x + 25)
    warnings = _warnings(moved)             # the hull it cuts narrows the model in the other views too
    assert any(w.startswith(f"views[2] ({sample.views[2].image}, {sample.views[2].angle_deg:g} deg): the model "
                            "matches this drawing at IoU 0.") and "calibration" in w for w in warnings), warnings


def test_line_art_on_a_transparent_ground_is_read_as_the_figure(sample):
    """The outline of view 1 alone, opaque on a transparent ground: read as the figure it encloses
    (reconstruction.silhouette), so the model matches it and nothing is warned of."""
    path = sample.image_path(1)
    figure = silhouette_mask(load_image(path))
    ink = figure & ~cv2.erode(figure.astype(np.uint8), np.ones((7, 7), np.uint8)).astype(bool)
    rgba = np.zeros((*figure.shape, 4), np.uint8)
    rgba[..., 3] = ink * 255                                # opaque black outline, transparent elsewhere
    cv2.imwrite(str(path), rgba)
    warnings = _warnings(sample)
    assert not any(w.startswith("views[1]") for w in warnings), warnings
