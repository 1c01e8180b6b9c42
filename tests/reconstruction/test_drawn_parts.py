"""Parts drawn on their own (paper Fig. 7): a figure of ellipsoids whose arms touch its body in some views."""
import json

import cv2
import numpy as np
import pytest

from toonstudio import pipeline
from toonstudio.io.project import ProjectError, load_project
from toonstudio.reconstruction.raster import iou, model_mask
from tests.reconstruction.test_reconstruct import ellipsoid_silhouette
from toonstudio.core.frame import ViewFrame

SIZE = 240
PARTS = {"body": ((0.0, 0.0, 1.0), (0.45, 0.3, 0.8)),
         "arm_left": ((0.62, 0.0, 1.2), (0.15, 0.15, 0.45)),
         "arm_right": ((-0.62, 0.0, 1.2), (0.15, 0.15, 0.45))}
ANGLES = [0, 60, 120]
HELD = [20, 40, 90, 150]


def frame(angle):
    return ViewFrame(angle, SIZE / 2, 0.95 * SIZE, 90.0)


def drawing(angle, names):
    return np.any([ellipsoid_silhouette(frame(angle), *PARTS[n], SIZE) for n in names], axis=0)


def write_project(folder, with_parts: bool):
    views = []
    for i, a in enumerate(ANGLES):
        cv2.imwrite(str(folder / f"v{i}.png"), np.where(drawing(a, PARTS), 0, 255).astype(np.uint8))
        view = {"image": f"v{i}.png", "angle_deg": a, "axis_x": SIZE / 2, "baseline_y": 0.95 * SIZE, "scale": 90.0}
        if with_parts:
            view["parts"] = {}
            for name in PARTS:
                cv2.imwrite(str(folder / f"v{i}_{name}.png"), np.where(drawing(a, [name]), 0, 255).astype(np.uint8))
                view["parts"][name] = f"v{i}_{name}.png"
        views.append(view)
    path = folder / "project.json"
    path.write_text(json.dumps({"format": "toonstudio-project", "version": 1, "name": "fig", "views": views}))
    return path


def held_out(model):
    return np.mean([iou(model_mask(model, frame(a), SIZE, SIZE) > 0, drawing(a, PARTS)) for a in HELD])


def test_drawn_parts_are_named_and_beat_the_figure_alone(tmp_path):
    (tmp_path / "a").mkdir(), (tmp_path / "b").mkdir()
    whole = pipeline.run(pipeline.RebuildRequest(load_project(write_project(tmp_path / "a", False)))).model
    parted = pipeline.run(pipeline.RebuildRequest(load_project(write_project(tmp_path / "b", True)))).model
    assert sorted(p.name for p in parted.parts) == sorted(PARTS)
    assert held_out(parted) > held_out(whole) + 0.01, (held_out(parted), held_out(whole))


def test_a_part_a_view_does_not_draw_is_bounded_by_the_figure(tmp_path):
    path = write_project(tmp_path, True)
    data = json.loads(path.read_text())
    del data["views"][1]["parts"]["arm_left"]
    path.write_text(json.dumps(data))
    model = pipeline.run(pipeline.RebuildRequest(load_project(path))).model
    assert "arm_left" in [p.name for p in model.parts]
    assert held_out(model) > 0.9


@pytest.mark.parametrize("parts, field", [("arm.png", "views[0].parts"), ({"a b": "v0.png"}, "views[0].parts"),
                                          ({"arm": "missing.png"}, "views[0].parts.arm")])
def test_bad_part_entries_name_the_field(tmp_path, parts, field):
    path = write_project(tmp_path, False)
    data = json.loads(path.read_text())
    data["views"][0]["parts"] = parts
    path.write_text(json.dumps(data))
    with pytest.raises(ProjectError, match=field.replace("[", r"\[").replace("]", r"\]")):
        load_project(path)
