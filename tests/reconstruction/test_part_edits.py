"""Part edits (issue 12.5): the project's `part_edits` parsed, kept, and applied to the rebuilt model.

The figure is a body on two legs: the reconstruction makes three parts, the legs below the body
(part_h02_left, part_h02_right, part_h09). Geometry is checked against the unedited parts' own
sections (iso-curves), which a split or a merge must keep.
"""
import json

import cv2
import numpy as np
import pytest

from tests.reconstruction.test_reconstruct import ellipsoid_silhouette
from toonstudio import pipeline
from toonstudio.cli import main as cli_main
from toonstudio.core.errors import ProjectError
from toonstudio.core.frame import ViewFrame
from toonstudio.io.project import load_project, parse_project, save_project
from toonstudio.reconstruction.build import ReconstructionSettings, build_parts
from toonstudio.reconstruction.part_edits import LoftGrid, apply_part_edits, parse_part_edits, sections_at

SIZE, SCALE = 160, 70.0
FIGURE = {"body": ((0, 0, 1.0), (0.4, 0.3, 0.45)), "leg_l": ((0.2, 0, 0.3), (0.13, 0.13, 0.36)),
          "leg_r": ((-0.2, 0, 0.3), (0.13, 0.13, 0.36))}
ANGLES = (0, 60, 120)
BODY, LEFT, RIGHT = "part_h09", "part_h02_left", "part_h02_right"


def frames():
    return [ViewFrame(a, SIZE / 2, 0.95 * SIZE, SCALE) for a in ANGLES]


def silhouettes():
    return [np.any([ellipsoid_silhouette(f, *e, SIZE) for e in FIGURE.values()], axis=0) for f in frames()]


@pytest.fixture(scope="module")
def base():
    parts, _ = build_parts(silhouettes(), frames(), ReconstructionSettings(), lambda *a: None)
    return parts, LoftGrid.of(ReconstructionSettings(), SCALE)


def write_project(folder, edits=None):
    views = []
    for i, (f, s) in enumerate(zip(frames(), silhouettes())):
        cv2.imwrite(str(folder / f"v{i}.png"), np.where(s, 0, 255).astype(np.uint8))
        views.append({"image": f"v{i}.png", "angle_deg": f.angle_deg, "axis_x": f.axis_x,
                      "baseline_y": f.baseline_y, "scale": f.scale})
    data = {"format": "toonstudio-project", "version": 1, "name": "legs", "views": views}
    if edits is not None:
        data["part_edits"] = edits
    path = folder / "project.json"
    path.write_text(json.dumps(data))
    return path


def edited(base, edits):
    parts, grid = base
    return apply_part_edits(parts, parse_part_edits(edits), grid)


def by_name(parts):
    return {p.name: p for p in parts}


# ---- the file --------------------------------------------------------------------------------
@pytest.mark.parametrize("edits, message", [
    ({"op": "rename"}, "part_edits: expected a list of edits, got dict"),
    (["x"], "part_edits[0]: expected an object, got 'x'"),
    ([{"op": "glue", "part": "a"}], "part_edits[0].op: expected one of rename, merge, split, got 'glue'"),
    ([{"op": "rename", "to": "b"}], "part_edits[0].part: missing"),
    ([{"op": "rename", "part": "a"}], "part_edits[0].to: missing"),
    ([{"op": "rename", "part": "a", "to": "two words"}], "part_edits[0].to: expected a part name"),
    ([{"op": "merge", "part": "a", "with": "a"}], "part_edits[0].with: a part cannot merge with itself ('a')"),
    ([{"op": "split", "part": "a"}], "part_edits[0].height: missing"),
    ([{"op": "split", "part": "a", "height": "high"}], "part_edits[0].height: expected a finite number"),
    ([{"op": "split", "part": "a", "height": 1, "names": ["b", "b"]}], "part_edits[0].names: the two parts"),
    ([{"op": "split", "part": "a", "height": 1, "names": ["b"]}], "part_edits[0].names: expected [lower, upper]"),
])
def test_bad_edits_are_refused_naming_the_file_and_the_field(tmp_path, edits, message):
    path = write_project(tmp_path, edits)
    with pytest.raises(ProjectError) as err:
        load_project(path)
    assert str(err.value).startswith(f"{path}: {message}"), str(err.value)


def test_edits_round_trip_with_the_fields_toonstudio_does_not_know(tmp_path):
    edits = [{"op": "split", "part": BODY, "height": 1.1, "names": ["hips", "chest"], "by": "anna"},
             {"op": "merge", "part": "hips", "with": LEFT}, {"op": "rename", "part": "chest", "to": "torso"}]
    path = write_project(tmp_path, edits)
    save_project(load_project(path), tmp_path / "again.json")
    assert json.loads((tmp_path / "again.json").read_text())["part_edits"] == edits
    assert [e.to_dict()["op"] for e in parse_part_edits(edits)] == ["split", "merge", "rename"]


# ---- the edits' effect -----------------------------------------------------------------------
def test_the_figure_has_the_parts_the_tests_name(base):
    parts, _ = base
    assert sorted(p.name for p in parts) == sorted([BODY, LEFT, RIGHT])


def test_a_split_makes_two_parts_that_meet_at_the_height_and_keep_the_surface(base):
    parts, report = edited(base, [{"op": "split", "part": BODY, "height": 1.1}])
    assert report[0]["status"] == "applied"
    assert [p.name for p in parts] == [RIGHT, LEFT, BODY + "_lower", BODY + "_upper"]
    lower, upper = parts[2], parts[3]
    whole = by_name(base[0])[BODY]
    assert lower.z_range == pytest.approx((whole.z_range[0], 1.1))
    assert upper.z_range == pytest.approx((1.1, whole.z_range[1]))
    dz = base[1].dz
    for piece, zs in ((lower, [whole.z_range[0] + dz, 0.8, 1.1 - dz / 2]), (upper, [1.1 + dz / 2, 1.3])):
        zs = np.array(zs)
        gap = np.abs(sections_at(piece, zs) - sections_at(whole, zs)).max()
        assert gap < 1e-9, gap            # the part's own surface, cut exactly
        top = piece.surface.evaluate_grid(np.linspace(0, 1, 7, endpoint=False), np.array([0.0, 1.0]))[..., 2]
        assert np.allclose(top, piece.z_range, atol=1e-9)     # closed by poles at the ends: at 1.1 both meet
    # the legs touch the lower piece, the two pieces each other
    assert parts[0].above == (2,) and parts[1].above == (2,)
    assert set(lower.below) == {0, 1} and lower.above == (3,) and upper.below == (2,) and upper.above == ()


def test_a_merge_of_a_split_gives_the_part_back(base):
    parts, report = edited(base, [{"op": "split", "part": BODY, "height": 1.1},
                                  {"op": "merge", "part": BODY + "_lower", "with": BODY + "_upper"}])
    assert [r["status"] for r in report] == ["applied", "applied"]
    merged, whole = by_name(parts)[BODY + "_lower"], by_name(base[0])[BODY]
    assert len(parts) == 3 and merged.z_range == pytest.approx(whole.z_range)
    zs = np.linspace(whole.z_range[0] + base[1].dz, whole.z_range[1] - base[1].dz, 41)
    far = np.abs(zs - 1.1) >= base[1].dz / 2          # the same surface but for the slice at the joint
    assert np.abs(sections_at(merged, zs[far]) - sections_at(whole, zs[far])).max() < 1e-9
    assert np.abs(sections_at(merged, [1.1]) - sections_at(whole, [1.1])).max() < 0.2 / SCALE   # 0.2 px


def test_a_merge_joins_a_leg_and_the_body_into_one_part(base):
    parts, report = edited(base, [{"op": "merge", "part": BODY, "with": LEFT}])
    assert report[0]["status"] == "applied"
    assert sorted(p.name for p in parts) == sorted([BODY, RIGHT])
    merged, leg, body = by_name(parts)[BODY], by_name(base[0])[LEFT], by_name(base[0])[BODY]
    assert merged.z_range == pytest.approx((leg.z_range[0], body.z_range[1]))
    for part, z in ((leg, 0.2), (body, 1.2)):
        assert np.abs(sections_at(merged, [z]) - sections_at(part, [z])).max() < 1e-9
    right = parts.index(by_name(parts)[RIGHT])
    assert merged.below == (right,) and parts[right].above == (parts.index(merged),)   # the other leg still touches it


def test_a_rename_and_a_stale_edit_warn_naming_the_field_and_go_on(base):
    parts, report = edited(base, [{"op": "rename", "part": "part_h30", "to": "hat"},
                                  {"op": "rename", "part": BODY, "to": "torso"},
                                  {"op": "rename", "part": LEFT, "to": "torso"},
                                  {"op": "merge", "part": LEFT, "with": RIGHT},
                                  {"op": "split", "part": "torso", "height": 5.0}])
    assert [r["status"] for r in report] == ["skipped", "applied", "skipped", "skipped", "skipped"]
    assert report[0]["warning"].startswith("part_edits[0].part: the model has no part 'part_h30'")
    assert report[2]["warning"].startswith("part_edits[2].to: the model already has a part 'torso'")
    assert report[3]["warning"].startswith("part_edits[3]: parts 'part_h02_left' and 'part_h02_right' share heights")
    assert report[4]["warning"].startswith("part_edits[4].height: 5 is outside part 'torso'")
    assert sorted(p.name for p in parts) == sorted(["torso", LEFT, RIGHT])
    assert by_name(parts)["torso"].surface is by_name(base[0])[BODY].surface


def test_reconstruct_honours_the_edits_in_the_model_and_its_meshes(tmp_path, capsys):
    edits = [{"op": "split", "part": BODY, "height": 1.1, "names": ["hips", "chest"]},
             {"op": "rename", "part": LEFT, "to": "leg_left"}, {"op": "rename", "part": "gone", "to": "x"}]
    path = write_project(tmp_path, edits)
    assert cli_main(["reconstruct", str(path), "--out", str(tmp_path / "out")]) == 0
    printed = capsys.readouterr().out
    assert "warning: part_edits[2].part: the model has no part 'gone'" in printed
    model = json.loads((tmp_path / "out" / "model.json").read_text())
    names = sorted(p["name"] for p in model["parts"])
    assert names == sorted(["hips", "chest", "leg_left", RIGHT])
    assert model["provenance"]["part_edits"][0]["names"] == ["hips", "chest"]
    obj = (tmp_path / "out" / "model.obj").read_text()
    assert sorted(line[2:] for line in obj.splitlines() if line.startswith("o ")) == names
    glb = (tmp_path / "out" / "model.glb").read_bytes()
    assert all(f'"name":"{n}"'.encode() in glb.replace(b" ", b"") for n in names)
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert report["parts"] == 4 and [e["status"] for e in report["part_edits"]] == ["applied", "applied", "skipped"]
    # the GUI's run (report later, models remembered) makes the same model
    gui = pipeline.run(pipeline.RebuildRequest(load_project(path), report=False)).model
    assert sorted(p.name for p in gui.parts) == names


def test_without_edits_the_model_and_its_provenance_are_as_before(tmp_path):
    model = pipeline.run(pipeline.RebuildRequest(load_project(write_project(tmp_path)))).model
    assert "part_edits" not in model.provenance
    assert sorted(p.name for p in model.parts) == sorted([BODY, LEFT, RIGHT])
    assert parse_project({"format": "toonstudio-project", "version": 1, "views": [
        {"image": "a.png", "angle_deg": 0, "axis_x": 0, "baseline_y": 0}], "part_edits": []},
        tmp_path / "p.json", check_images=False).extra["part_edits"] == []
