"""The bundled sample is made reproducibly by its script, and is a fair test of the pipeline."""
import json
import subprocess
import sys

import cv2
import numpy as np
import pytest

from toonstudio.resources import resources_dir, sample_project

pytestmark = pytest.mark.slow          # the sample made by its script, and reconstructed


def test_sample_is_rebuilt_pixel_for_pixel(tmp_path):
    script = resources_dir() / "samples" / "make_sample.py"
    subprocess.run([sys.executable, str(script), str(tmp_path)], check=True, capture_output=True)
    shipped = sample_project().parent
    assert json.loads((tmp_path / "project.json").read_text()) == json.loads((shipped / "project.json").read_text())
    files = sorted(p.relative_to(shipped) for p in shipped.rglob("*.png"))
    assert len(files) == 6 + 14
    for rel in files:
        a = cv2.imread(str(shipped / rel), cv2.IMREAD_UNCHANGED)
        b = cv2.imread(str(tmp_path / rel), cv2.IMREAD_UNCHANGED)
        assert np.array_equal(a, b), rel


def test_model_of_the_sample_matches_its_truth_at_held_out_angles():
    from toonstudio import pipeline
    from toonstudio.reconstruction.hull import compute_hull, hull_mask
    from toonstudio.reconstruction.raster import iou
    from toonstudio.io.project import load_project
    from toonstudio.render.model_views import ModelRenderer, camera_for

    project = load_project(sample_project())
    result = pipeline.run(pipeline.RebuildRequest(project))
    case = json.loads((sample_project().parent / "case.json").read_text())
    frames = pipeline.frames_of(project)
    hull = compute_hull(list(result.silhouettes), frames)
    h, w = result.silhouettes[0].shape
    renderer = ModelRenderer()
    ours, limit = [], []
    for angle in case["heldout"]:
        truth = cv2.imread(str(sample_project().parent / "gt" / f"mask_{angle:.1f}.png"), cv2.IMREAD_GRAYSCALE)
        ours.append(iou(renderer.render(result.model, camera_for(result.model, angle), "mask"), truth))
        limit.append(iou(hull_mask(hull, frames[0], angle, w, h), truth))
    assert np.mean(ours) >= np.mean(limit) - 0.01
    assert all(o >= l - 0.02 for o, l in zip(ours, limit)), (ours, limit)
    train = []  # and it reprojects onto the drawings (line art: the benchmark's bar is 0.985)
    for angle in case["train"]:
        truth = cv2.imread(str(sample_project().parent / "gt" / f"mask_{angle:.1f}.png"), cv2.IMREAD_GRAYSCALE)
        train.append(iou(renderer.render(result.model, camera_for(result.model, angle), "mask"), truth))
    assert np.mean(train) >= 0.985 and min(train) >= 0.98, train
