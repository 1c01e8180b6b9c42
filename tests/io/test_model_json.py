"""model.json: a round trip is exact, and a hand-edited or damaged file gets one line naming the
file and the field (never a GL error from a view of no pixels)."""
import copy
import json

import numpy as np
import pytest

from toonstudio import pipeline
from toonstudio.io.model_json import ModelFileError, load_model, save_model
from toonstudio.io.project import load_project
from toonstudio.resources import sample_project


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    project = load_project(sample_project())
    model = pipeline.run(pipeline.RebuildRequest(project, project.settings)).model
    path = tmp_path_factory.mktemp("model") / "model.json"
    save_model(model, path)
    return model, path


def test_round_trip_is_exact(saved):
    model, path = saved
    back = load_model(path)
    assert [p.name for p in back.parts] == [p.name for p in model.parts] and back.views == model.views
    for p, q in zip(model.parts, back.parts):
        np.testing.assert_array_equal(p.surface.control_points, q.surface.control_points)
        assert (p.below, p.above, p.z_range) == (q.below, q.above, q.z_range)


@pytest.mark.parametrize("edit, where", [
    (lambda d: d["views"][0].update(width=0), "views[0]: 0x512 is out of range"),
    (lambda d: d["views"][1].update(height=10 ** 6), "views[1]: 512x1000000 is out of range"),
    (lambda d: d["parts"][3].pop("surface"), "parts[3]: missing 'surface'"),
    (lambda d: d["parts"].__setitem__(2, "x"), "parts[2]: expected an object"),
    (lambda d: d["parts"][0].update(below=[999]), "parts[0].below: part indices are 0 to"),
    (lambda d: d.update(views=[]), "views: expected a non-empty list"),
    (lambda d: d.update(version=0), "version: 0 is not a version"),
    (lambda d: d["parts"][1]["surface"].update(periodic_u="no"), "parts[1]: periodic_u: expected true or false"),
])
def test_a_damaged_file_names_the_field(saved, tmp_path, edit, where):
    _, path = saved
    doc = json.loads(path.read_text())
    edit(doc)
    bad = tmp_path / "model.json"
    bad.write_text(json.dumps(doc))
    with pytest.raises(ModelFileError) as err:
        load_model(bad)
    assert str(err.value).startswith(f"{bad}: {where}")
