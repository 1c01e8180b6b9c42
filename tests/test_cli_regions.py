"""`toonstudio regions` (issue 12.4): the sample's interior-contour regions listed per view, and
part drawings made from them with --assign, one region (or its matches in every view) at a time."""
import io
import json
import shutil
from contextlib import redirect_stdout

import numpy as np
import pytest

from toonstudio.cli import main
from toonstudio.io.project import load_project
from toonstudio.reconstruction.images import load_image
from toonstudio.reconstruction.silhouette import silhouette_mask
from toonstudio.resources import sample_project


def regions_json(*args):
    out = io.StringIO()
    with redirect_stdout(out):
        status = main(["--json", "regions", *map(str, args)])
    return status, json.loads(out.getvalue())


@pytest.fixture
def project(tmp_path):
    shutil.copytree(sample_project().parent, tmp_path / "bruno")
    return tmp_path / "bruno" / "project.json"


def _region_at(result, view, lateral, z):
    """The region of `view` whose heights hold z and whose centre is nearest `lateral` (world units)."""
    rows = [r for r in result["regions"] if r["view"] == view and r["heights"][0] <= z <= r["heights"][1]]
    return min(rows, key=lambda r: abs(r["lateral"] - lateral))


def test_the_sample_lists_arms_and_legs_as_candidates_and_the_belly_button_as_an_ornament(project):
    status, result = regions_json(project)
    assert status == 0
    for view in range(6):
        mine = [r for r in result["regions"] if r["view"] == view]
        arms = [r for r in mine if r["candidate"] and 0.7 < r["heights"][0] < 0.8 and r["heights"][1] > 1.2]
        legs = [r for r in mine if r["candidate"] and 0.05 < r["heights"][0] < 0.12 and 0.6 < r["heights"][1] < 0.7]
        assert arms and legs, view
    front = [r for r in result["regions"] if r["view"] == 0]
    button = [r for r in front if 0.95 < r["heights"][0] < 1.0 and r["heights"][1] < 1.15]
    assert len(button) == 1 and not button[0]["candidate"] and button[0]["kind"] == "enclosed"
    # the two front arms are in different tracks; each has its mirror image at 180 degrees
    left = _region_at(result, 0, 0.45, 1.0)
    right = _region_at(result, 0, -0.45, 1.0)
    assert left["track"] != right["track"]
    assert _region_at(result, 4, -0.45, 1.0)["track"] == left["track"]


def test_assign_writes_the_part_drawing_and_names_it_in_the_view(project):
    _, before = regions_json(project)
    arm = _region_at(before, 0, 0.45, 1.0)["region"]
    status, result = regions_json(project, "--assign", f"0:{arm}=arm_left")
    assert status == 0
    p = load_project(project)
    assert p.views[0].parts == {"arm_left": "views/v0_arm_left.png"}
    assert str(project.parent / "views" / "v0_arm_left.png") in result["files"]
    part = silhouette_mask(load_image(p.image_path(0, "arm_left")))
    assert 2000 < part.sum() < 4000 and part[:, :256].sum() == 0     # one arm, on the image's right
    again = [r for r in result["regions"] if r["view"] == 0 and r["region"] == arm][0]
    assert again["assigned"] == "arm_left"
    mirrored = _region_at(result, 4, -0.45, 1.0)
    assert mirrored["assigned"] is None and mirrored["name"] == "arm_left"      # offered by the match


def test_a_new_part_drawing_does_not_replace_a_file_the_project_does_not_name(project):
    mine = project.parent / "views" / "v0_arm_left.png"
    mine.write_bytes(b"the artist's own file")
    _, before = regions_json(project)
    arm = _region_at(before, 0, 0.45, 1.0)["region"]
    assert regions_json(project, "--assign", f"0:{arm}=arm_left")[0] == 0
    assert load_project(project).views[0].parts == {"arm_left": "views/v0_arm_left-2.png"}
    assert mine.read_bytes() == b"the artist's own file"


def test_a_few_clicks_make_the_arms_and_legs_parts_in_every_view(project):
    _, before = regions_json(project)
    clicks = {"arm_left": (0.45, 1.0), "arm_right": (-0.45, 1.0), "leg_left": (0.17, 0.4), "leg_right": (-0.17, 0.4)}
    args = []
    for name, (lateral, z) in clicks.items():
        args += ["--assign", f"0:{_region_at(before, 0, lateral, z)['region']}={name}"]
    status, result = regions_json(project, "--across", *args)
    assert status == 0
    p = load_project(project)
    views_with = {name: [i for i, v in enumerate(p.views) if name in v.parts] for name in clicks}
    # each in the front and back views at least, and in every view where the drawing shows it whole
    for name, where in views_with.items():
        assert {0, 4} <= set(where), (name, where)
    assert len(views_with["arm_left"]) == 6 and len(views_with["leg_left"]) == 6
    for name, where in views_with.items():
        for i in where:
            part = silhouette_mask(load_image(p.image_path(i, name)))
            whole = silhouette_mask(load_image(p.image_path(i)))
            assert not (part & ~whole).any() and 0.02 < part.sum() / whole.sum() < 0.2, (name, i)
    status, result = regions_json(project, "--across", "--assign", "0:rest=body")
    assert status == 0
    p = load_project(project)
    assert all("body" in v.parts for v in p.views)
    ornaments = [r for r in result["regions"] if not r["candidate"]]
    assert all(r["assigned"] == "body" for r in ornaments)     # the belly button went with the rest
    status, result = regions_json(project, "--across", "--assign", "0:rest=hat")    # nothing left: said
    assert status == 1 and "no region of any view is left without a part" in result["error"]
    assert load_project(project) == p


def test_bad_assignments_are_named(project):
    out = io.StringIO()
    with redirect_stdout(out):
        assert main(["regions", str(project), "--assign", "0-5=arm"]) == 2
        assert main(["regions", str(project), "--assign", "0:99=arm"]) == 1
        assert main(["regions", str(project), "--assign", "0:1=no good"]) == 1
        assert main(["regions", str(project), "--assign", "9:1=arm"]) == 1
        assert main(["regions", str(project), "--across"]) == 2             # --across without --assign
    assert "parts" not in json.loads(project.read_text())["views"][0]
    assert np.all([not (project.parent / "views" / f"v0_{n}.png").exists() for n in ("arm", "no good")])
