import json

import cv2
import numpy as np
import pytest

from toonstudio.io.project import ProjectError, load_project, save_project


def write_case(tmp_path, views=None, **top):
    (tmp_path / "views").mkdir(exist_ok=True)
    drawing = np.full((48, 40), 255, np.uint8)
    cv2.ellipse(drawing, (20, 24), (10, 16), 0, 0, 360, 0, -1)       # a figure: `info` reads the drawings
    for name in ("a.png", "b.png"):
        cv2.imwrite(str(tmp_path / "views" / name), drawing)
    doc = {"format": "toonstudio-project", "version": 1, "name": "t",
           "views": views if views is not None else [
               {"image": "views/a.png", "angle_deg": 0, "axis_x": 10, "baseline_y": 20, "scale": 2.5},
               {"image": "views/b.png", "angle_deg": 90.0, "axis_x": 11.5, "baseline_y": 21}]}
    doc.update(top)
    path = tmp_path / "project.json"
    path.write_text(json.dumps(doc))
    return path


def test_load_reads_fields_and_defaults_scale(tmp_path):
    p = load_project(write_case(tmp_path))
    assert [v.angle_deg for v in p.views] == [0.0, 90.0]
    assert p.views[0].scale == 2.5 and p.views[1].scale == 1.0
    assert p.image_path(1) == (tmp_path / "views" / "b.png").resolve()


def test_unknown_fields_survive_round_trip(tmp_path):
    path = write_case(tmp_path, settings={"gap_px": 3}, future={"x": [1, 2]})
    doc = json.loads(path.read_text())
    doc["views"][0]["parts"] = {"head": "views/a.png"}
    path.write_text(json.dumps(doc))
    p = load_project(path)
    out = tmp_path / "again.json"
    save_project(p, out)
    again = json.loads(out.read_text())
    assert again["future"] == {"x": [1, 2]} and again["settings"] == {"gap_px": 3}
    assert again["views"][0]["parts"] == {"head": "views/a.png"}
    assert load_project(out) == p


@pytest.mark.parametrize("mutate, field", [
    (lambda d: d["views"][1].update(angle_deg="ninety"), "views[1].angle_deg"),
    (lambda d: d["views"][1].update(angle_deg=360.0), "views[1].angle_deg"),
    (lambda d: d["views"][0].update(image="views/missing.png"), "views[0].image"),
    (lambda d: d["views"][0].pop("axis_x"), "views[0].axis_x"),
    (lambda d: d["views"][0].update(scale=0), "views[0].scale"),
    (lambda d: d["views"][0].update(baseline_y=float("nan")), "views[0].baseline_y"),
    (lambda d: d["views"][1].update(angle_deg=10 ** 400), "views[1].angle_deg"),          # would overflow
    (lambda d: d["views"][1].update(scale=1e300), "views[1].scale"),
    (lambda d: d.update(format="something-else"), "format"),
    (lambda d: d.update(version=2), "version"),
    (lambda d: d.update(views=[]), "views"),
])
def test_validation_errors_name_file_and_field(tmp_path, mutate, field):
    path = write_case(tmp_path)
    doc = json.loads(path.read_text())
    mutate(doc)
    path.write_text(json.dumps(doc))
    with pytest.raises(ProjectError) as err:
        load_project(path)
    assert str(path) in str(err.value) and f"{field}:" in str(err.value)


def test_a_huge_whole_number_is_told_by_its_size_not_cut_to_16_digits(tmp_path):
    path = write_case(tmp_path)
    doc = json.loads(path.read_text())
    doc["views"][1]["scale"] = 10 ** 400
    path.write_text(json.dumps(doc))
    with pytest.raises(ProjectError, match=r"views\[1\]\.scale: a number of 401 digits is out of range"):
        load_project(path)


def test_odd_files_and_paths_name_the_file(tmp_path):
    path = tmp_path / "project.json"
    path.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(ProjectError, match="project.json: not a project: its JSON is nested too deeply"):
        load_project(path)
    path = write_case(tmp_path, views=[{"image": "v" * 5000 + ".png", "angle_deg": 0, "axis_x": 1, "baseline_y": 1},
                                       {"image": "views/b.png", "angle_deg": 90, "axis_x": 1, "baseline_y": 1}])
    with pytest.raises(ProjectError, match=r"project.json: views\[0\].image: the path is too long for this system"):
        load_project(path)


def test_malformed_json_names_the_line(tmp_path):
    path = tmp_path / "project.json"
    path.write_text('{"format": "toonstudio-project",\n "version": 1,,}')
    with pytest.raises(ProjectError, match=r"project.json: line 2"):
        load_project(path)


def test_cli_info_prints_views_and_fails_cleanly(tmp_path, cli):
    path = write_case(tmp_path)
    ok = cli("info", path)
    assert ok.returncode == 0 and "views/b.png" in ok.stdout and "11.5" in ok.stdout
    doc = json.loads(path.read_text())
    doc["views"][0]["angle_deg"] = None
    path.write_text(json.dumps(doc))
    bad = cli("info", path)
    assert bad.returncode == 1
    assert bad.stderr.count("\n") == 1 and "views[0].angle_deg" in bad.stderr and "Traceback" not in bad.stderr


def test_a_utf8_bom_is_read_like_plain_utf8(tmp_path):
    path = write_case(tmp_path, name="Bärchen")
    plain = load_project(path)
    path.write_bytes(b"\xef\xbb\xbf" + path.read_text().encode("utf-8"))   # as Notepad writes it
    with_bom = load_project(path)
    assert with_bom == plain and with_bom.name == "Bärchen"


def test_a_lone_surrogate_is_refused_where_it_is(tmp_path):
    """#17.6: JSON's \\ud800 escape reads as a lone surrogate, which no UTF-8 file can hold: refused
    on load, naming the field, not an orjson TypeError after the whole reconstruction."""
    path = write_case(tmp_path)
    path.write_text(path.read_text().replace('"name": "t"', '"name": "bad \\ud800 name"'))
    with pytest.raises(ProjectError, match="project.json: name: not valid Unicode text \\(a lone surrogate at character 4\\)"):
        load_project(path)


@pytest.mark.parametrize("image", ["ABS", "../outside.png", "views/../../outside.png", "views/link.png"])
def test_images_outside_the_project_folder_are_refused_without_telling_whether_they_exist(tmp_path, image):
    """#17.7: an absolute path, a `..` or a symbolic link that leaves the project's folder is
    refused before the file is looked at, with the same words whether it exists or not."""
    project_dir = tmp_path / "project"
    project_dir.mkdir()
    outside = tmp_path / "outside.png"
    (project_dir / "views").mkdir()
    (project_dir / "views" / "link.png").symlink_to(outside)
    image = str(outside) if image == "ABS" else image
    messages = []
    for exists in (False, True):
        if exists:
            cv2.imwrite(str(outside), np.full((8, 8), 255, np.uint8))
        path = write_case(project_dir, views=[{"image": image, "angle_deg": 0, "axis_x": 1, "baseline_y": 1},
                                              {"image": "views/b.png", "angle_deg": 90, "axis_x": 1, "baseline_y": 1}])
        with pytest.raises(ProjectError) as err:
            load_project(path)
        messages.append(str(err.value))
    assert messages[0] == messages[1] == (f"{path}: views[0].image: {image!r} is outside the project's folder; copy it "
                                          "in (the app's Save As does), or set settings.allow_outside_images to true")
    allowed = write_case(project_dir, views=[{"image": image, "angle_deg": 0, "axis_x": 1, "baseline_y": 1},
                                             {"image": "views/b.png", "angle_deg": 90, "axis_x": 1, "baseline_y": 1}],
                         settings={"allow_outside_images": True})
    assert load_project(allowed).image_path(0) == outside.resolve()


def test_links_and_dots_that_stay_inside_are_fine_and_the_setting_is_a_boolean(tmp_path):
    (tmp_path / "views").mkdir()
    (tmp_path / "views" / "alias.png").symlink_to(tmp_path / "views" / "a.png")
    path = write_case(tmp_path, views=[{"image": "views/../views/alias.png", "angle_deg": 0, "axis_x": 1, "baseline_y": 1},
                                       {"image": "./views/b.png", "angle_deg": 90, "axis_x": 1, "baseline_y": 1}])
    assert load_project(path).image_path(0) == (tmp_path / "views" / "a.png").resolve()
    path = write_case(tmp_path, settings={"allow_outside_images": "yes"})
    with pytest.raises(ProjectError, match="settings.allow_outside_images: expected true or false, got 'yes'"):
        load_project(path)


def test_a_saved_project_keeps_its_fields_order(tmp_path):
    """Saving (calibrate --write, the app) moved the fields the project does not parse, such as
    "license", to the top of the file."""
    path = write_case(tmp_path)
    doc = json.loads(path.read_text())
    doc["license"] = "CC0-1.0"
    path.write_text(json.dumps(doc))
    save_project(load_project(path), tmp_path / "again.json")
    assert list(json.loads((tmp_path / "again.json").read_text())) == ["format", "version", "name", "views", "license"]
