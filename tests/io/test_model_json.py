"""model.json: a round trip is exact, and a hand-edited or damaged file gets one line naming the
file and the field (never a GL error from a view of no pixels)."""

import numpy as np
import orjson
import pytest

from toonstudio import pipeline
from toonstudio.io.model_json import ModelFileError, load_model, save_model
from toonstudio.io.project import load_project
from toonstudio.resources import sample_project

pytestmark = pytest.mark.slow          # every test reads the bundled sample's reconstruction


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    project = load_project(sample_project())
    model = pipeline.run(pipeline.RebuildRequest(project, project.settings)).model
    path = tmp_path_factory.mktemp("model") / "model.json"
    save_model(model, path)
    return model, path


@pytest.fixture(scope="module")
def saved_doc(saved):
    """The saved sample's document, parsed once (10 MB: json's parse and dump took 1 s a test)."""
    return orjson.loads(saved[1].read_bytes())


def test_round_trip_is_exact(saved):
    model, path = saved
    back = load_model(path)
    assert [p.name for p in back.parts] == [p.name for p in model.parts] and back.views == model.views
    for p, q in zip(model.parts, back.parts):
        np.testing.assert_array_equal(p.surface.control_points, q.surface.control_points)
        assert (p.below, p.above, p.z_range) == (q.below, q.above, q.z_range)


def _far(points, x=1e300):
    """The control points with one moved to x (1e300: finite, but a render of it overflows)."""
    points = [list(row) for row in points]
    points[0][0] = [x, *points[0][0][1:]]
    return points


@pytest.mark.parametrize("edit, where", [
    (lambda d: d["views"][0].update(width=0), "views[0]: 0x512 is out of range"),
    (lambda d: d["views"][1].update(height=10 ** 6), "views[1]: 512x1000000 is out of range"),
    (lambda d: d["parts"][3].pop("surface"), "parts[3]: missing 'surface'"),
    (lambda d: d["parts"].__setitem__(2, "x"), "parts[2]: expected an object"),
    (lambda d: d["parts"][0].update(below=[999]), "parts[0].below: part indices are 0 to"),
    (lambda d: d.update(views=[]), "views: expected a non-empty list"),
    (lambda d: d.update(version=0), "version: 0 is not a version"),
    (lambda d: d["parts"][1]["surface"].update(periodic_u="no"), "parts[1]: surface.periodic_u: expected true or false"),
    (lambda d: d["parts"][1].update(surface=None), "parts[1]: surface: expected an object, got NoneType"),
    (lambda d: d["parts"][1]["surface"].update(degree_v="3"), "parts[1]: surface.degree_v: expected a whole number"),
    (lambda d: d["parts"][1]["surface"].update(degree_v=2.5), "parts[1]: surface.degree_v: expected a whole number"),
    (lambda d: d["parts"][1]["surface"]["control_points"][0].pop(), "parts[1]: surface.control_points: expected a regular"),
    (lambda d: d["parts"][1]["surface"].update(knots_u="x"), "parts[1]: surface.knots_u: expected a regular"),
    (lambda d: d["parts"][0].update(above="x"), "parts[0]: above: expected a list of part indices"),
    (lambda d: d["parts"][0].update(z_range=[1]), "parts[0]: z_range: expected [low, high]"),
    (lambda d: d.update(provenance="x"), "provenance: expected an object"),
    (lambda d: d["views"][0].update(axis_x=1e300), "views[0].axis_x: 1e+300 is out of range"),    # #17.6
    (lambda d: d["parts"][1]["surface"].update(control_points=_far(d["parts"][1]["surface"]["control_points"])),
     "parts[1].surface: a coordinate of 1e+300 is out of range"),                               # #17.5
    (lambda d: d["parts"][1]["surface"].update(control_points=_far(d["parts"][1]["surface"]["control_points"], 9e6)),
     "parts[1].surface: a coordinate of 9e+06 is out of range"),       # a 70 s, 1.9 GB render
])
def test_a_damaged_file_names_the_field(saved_doc, tmp_path, edit, where):
    doc = orjson.loads(orjson.dumps(saved_doc))                    # edits must not touch the shared one
    edit(doc)
    bad = tmp_path / "model.json"
    bad.write_bytes(orjson.dumps(doc))
    with pytest.raises(ModelFileError) as err:
        load_model(bad)
    assert str(err.value).startswith(f"{bad}: {where}")


def test_numpy_arrays_write_the_bytes_tolist_wrote_and_every_float_reads_back(saved):
    """model.json goes through orjson's OPT_SERIALIZE_NUMPY (issue 19.3): the same bytes as the
    former tolist() path, and floats of any magnitude (random bit patterns, -0.0, subnormals) come
    back exactly."""
    import orjson

    from toonstudio.core.model import Model, Part
    from toonstudio.io.model_json import model_json
    from toonstudio.nurbs import NurbsSurface

    model, _ = saved
    bits = np.random.default_rng(6).integers(0, 2**63, size=(8, 5, 3), dtype=np.uint64)
    pts = bits.view(np.float64) * np.where(np.arange(3) == 1, -1.0, 1.0)
    pts = np.where(np.isfinite(pts), pts, 0.5)
    pts[0, 0] = [-0.0, 5e-324, 0.1 + 0.2]
    odd = model.parts[0].surface
    odd = NurbsSurface(odd.degree_u, 3, odd.knots_u, [0, 0, 0, 0, 0.3, 1 / 3, 1, 1, 1, 1],
                       np.resize(pts, (odd.shape[0], 6, 3)), periodic_u=odd.periodic_u)
    model = Model(model.name, model.parts + (Part("odd", odd, (0.0, 1.0)),), model.views, model.provenance)
    data = model_json(model)
    assert data == orjson.dumps(model.to_dict(), option=orjson.OPT_APPEND_NEWLINE)
    # decoded as load_model decodes (which then refuses coordinates past 1e7: #17.5)
    back = Part.from_dict(orjson.loads(data)["parts"][-1]).surface
    for a, b in ((odd.control_points, back.control_points), (odd.knots_v, back.knots_v), (odd.weights, back.weights)):
        assert np.asarray(a).tobytes() == np.asarray(b).tobytes()


def test_nan_in_the_text_is_named_as_not_json(saved, tmp_path):
    _, path = saved
    bad = tmp_path / "nan.json"
    bad.write_bytes(path.read_bytes().replace(b'"z_range":[', b'"z_range":[NaN,', 1))
    with pytest.raises(ModelFileError, match=r"nan.json: cannot read a model: .*\(NaN and Infinity are not numbers in JSON\)"):
        load_model(bad)
