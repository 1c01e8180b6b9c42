"""toonstudio pose and toonstudio inbetween end to end on the analytic figure (in process)."""
import json

import cv2
import numpy as np
import pytest

from toonstudio.animation.register import PosedMasks
from toonstudio.animation.rig import Pose, build_rig
from toonstudio.cli import main
from toonstudio.io.model_json import save_model
from tests.animation.figure import FRAME, SIZE, figure


@pytest.fixture
def project(tmp_path):
    model = figure()
    save_model(model, tmp_path / "model.json")
    masks = PosedMasks(model, build_rig(model))
    cv2.imwrite(str(tmp_path / "rest.png"), np.where(masks.mask(Pose(), FRAME, SIZE, SIZE), 0, 255).astype(np.uint8))
    key = masks.mask(Pose({"arm_right": (0.0, -45.0, 0.0)}), FRAME, SIZE, SIZE)
    cv2.imwrite(str(tmp_path / "key.png"), np.where(key, 0, 255).astype(np.uint8))
    view = {"image": "rest.png", "angle_deg": 0.0, "axis_x": FRAME.axis_x, "baseline_y": FRAME.baseline_y,
            "scale": FRAME.scale}
    (tmp_path / "project.json").write_text(json.dumps({"format": "toonstudio-project", "version": 1,
                                                       "name": "figure", "views": [view]}))
    return tmp_path


@pytest.mark.slow
def test_pose_stores_the_key_and_inbetween_draws_and_exports_it(project, capsys):
    p = str(project / "project.json")
    assert main(["--json", "pose", p, "--keyframe", str(project / "key.png"), "--angle", "0", "--name", "raise",
                 "--model", str(project / "model.json"), "--out", str(project / "posed")]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["ious"][0] > 0.97 and (project / "posed" / "model.json").is_file()
    stored = json.loads((project / "project.json").read_text())
    assert stored["rig"]["root"] == "body" and "raise" in stored["poses"]
    assert abs(stored["poses"]["raise"]["rotations_deg"]["arm_right"][1] + 45) < 5
    assert main(["--json", "inbetween", p, "--from", "rest", "--to", "raise", "--frames", "5", "--svg",
                 "--model", str(project / "model.json"), "--out", str(project / "frames"),
                 "--gltf", str(project / "frames" / "raise.glb")]) == 0      # in the folder it makes
    out = json.loads(capsys.readouterr().out)
    assert out["largest_step_ratio"] <= 2.0
    names = {f.name for f in (project / "frames").iterdir()}
    assert {"lines_000.png", "lines_004.png", "lines_000.svg", "lines.gif", "lines_contact_sheet.png"} <= names
    assert (project / "frames" / "raise.glb").stat().st_size > 1000


def test_bad_options_and_missing_poses_are_named(project, capsys):
    p = str(project / "project.json")
    model = str(project / "model.json")
    assert main(["pose", p, "--keyframe", str(project / "nope.png"), "--angle", "0", "--name", "x",
                 "--model", model, "--out", str(project / "o")]) == 1
    assert "--keyframe: no such drawing" in capsys.readouterr().err
    cv2.imwrite(str(project / "white.png"), np.full((SIZE, SIZE), 255, np.uint8))
    assert main(["pose", p, "--keyframe", str(project / "white.png"), "--angle", "0", "--name", "x",
                 "--model", model, "--out", str(project / "o")]) == 1
    assert f"{project / 'white.png'}: empty silhouette" in capsys.readouterr().err
    assert main(["pose", p, "--keyframe", str(project / "key.png"), "--angle", "400", "--name", "x",
                 "--model", model, "--out", str(project / "o")]) == 2
    assert "--angle: 400 is out of range" in capsys.readouterr().err
    assert main(["inbetween", p, "--from", "rest", "--to", "wave", "--frames", "3", "--model", model,
                 "--out", str(project / "f")]) == 1
    assert "no rig yet" in capsys.readouterr().err
    data = json.loads((project / "project.json").read_text())
    data["rig"] = {"root": "body", "joints": [{"part": "head", "parent": "tail", "pivot": [0, 0, 1]}]}
    (project / "project.json").write_text(json.dumps(data))
    assert main(["inbetween", p, "--from", "rest", "--to", "rest", "--frames", "3", "--model", model,
                 "--out", str(project / "f")]) == 1
    assert "rig.joints[0].parent" in capsys.readouterr().err
    assert main(["info", p]) == 1                     # info reads the rig too (it said all was well)
    assert "rig.joints[0].parent" in capsys.readouterr().err


@pytest.mark.parametrize("args, status, error", [
    (("--seconds", "inf"), 2, "--seconds: inf is out of range"),
    (("--seconds", "nan"), 2, "--seconds: nan is out of range"),
    (("--frames", "3", "--angle", "nan"), 2, "--angle: nan is out of range"),
    (("--frames", "3", "--svg", "--mode", "toon"), 2, "--svg: SVG contours come with --mode lines"),
    (("--frames", "3", "--gltf", "NOWHERE/a.glb"), 1, "--gltf: cannot write a.glb: the folder"),
    (("--frames", "3", "--gltf", "EXISTING"), 1, "already exists (--force replaces it)"),
])
def test_inbetween_checks_its_options_before_it_draws(project, capsys, args, status, error):
    (project / "old.glb").write_bytes(b"mine")
    args = [{"NOWHERE/a.glb": str(project / "nowhere" / "a.glb"), "EXISTING": str(project / "old.glb")}.get(a, a)
            for a in args]
    assert main(["inbetween", str(project / "project.json"), "--from", "rest", "--to", "rest", *args,
                 "--model", str(project / "model.json"), "--out", str(project / "f")]) == status
    assert error in capsys.readouterr().err
    assert not (project / "f").exists() and (project / "old.glb").read_bytes() == b"mine"
