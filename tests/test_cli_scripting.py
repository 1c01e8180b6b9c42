"""The command for scripts: `export`, exit statuses (1 the work, 2 usage), --json, --quiet, and a
closed pipe."""
import json
import os
import subprocess
import sys

import pytest

from tests.io.test_export import ball
from toonstudio.core.frame import ViewFrame
from toonstudio.core.model import Model, ModelView
from toonstudio.io.model_json import save_model
from toonstudio.resources import sample_project


@pytest.fixture
def model_path(tmp_path):
    model = Model("tester", (ball("body", (0, 0, 1.0), 1.0), ball("head", (0, 0, 2.6), 0.6, seed=1)),
                  (ModelView(ViewFrame(0.0, 256.0, 480.0, 100.0), 512, 512),))
    save_model(model, tmp_path / "model.json")
    return tmp_path / "model.json"


def test_export_writes_refuses_to_overwrite_and_forces(model_path, tmp_path, cli):
    out = tmp_path / "m.glb"
    run = cli("export", model_path, "--out", out)              # the format from the suffix
    assert run.returncode == 0 and f"wrote {out}" in run.stdout and out.read_bytes()[:4] == b"glTF"
    before = out.read_bytes()
    run = cli("export", model_path, "--format", "glb", "--out", out, "--segments", "12,6")
    assert run.returncode == 1 and "already exists (--force replaces it)" in run.stderr
    assert out.read_bytes() == before
    run = cli("export", model_path, "--out", out, "--segments", "12,6", "--force")
    assert run.returncode == 0 and len(out.read_bytes()) < len(before)


@pytest.mark.parametrize("args,fragment", [
    (("--out", "m.3dm", "--tolerance", "0.01"), "--tolerance"),
    (("--out", "m.obj", "--segments", "12"), "--segments"),
    (("--out", "m.obj", "--segments", "1,1"), "--segments"),
    (("--out", "m.step", "--up", "y"), "--up"),
    (("--out", "m.ply"), "--format"),
])
def test_usage_errors_exit_2(model_path, tmp_path, args, fragment, cli):
    run = cli("export", model_path, "--out", tmp_path / args[1], *args[2:])
    assert run.returncode == 2 and fragment in run.stderr and "Traceback" not in run.stderr, run.stderr
    assert not list(tmp_path.glob("m.*"))


def test_failures_in_the_work_exit_1(tmp_path, cli):
    (tmp_path / "model.json").write_text("{}")
    run = cli("export", tmp_path / "model.json", "--out", tmp_path / "m.3dm")
    assert run.returncode == 1 and "model.json" in run.stderr
    run = cli("info", tmp_path / "missing.json")
    assert run.returncode == 1 and "missing.json" in run.stderr


def test_step_without_the_cad_extra_says_how_to_install_it(model_path, tmp_path, cli, monkeypatch):
    from toonstudio.io import step
    monkeypatch.setattr(step, "occt_available", lambda: False)
    run = cli("export", model_path, "--out", tmp_path / "m.step")
    assert run.returncode == 1 and "pip install 'toonstudio[cad]'" in run.stderr


def test_json_gives_one_object_and_quiet_gives_nothing(model_path, tmp_path, cli):
    run = cli("--json", "export", model_path, "--out", tmp_path / "m.stl", "--split")
    doc = json.loads(run.stdout)
    assert run.returncode == doc["status"] == 0 and doc["command"] == "export" and doc["format"] == "stl"
    assert doc["files"] == [str(tmp_path / f"m-{p}.stl") for p in ("body", "head")]
    run = cli("export", model_path, "--out", tmp_path / "m.stl", "--split", "--json")   # after the command too
    doc = json.loads(run.stdout)
    assert run.returncode == doc["status"] == 1 and "already exists" in doc["error"]
    run = cli("info", sample_project(), "--json")
    doc = json.loads(run.stdout)
    assert doc["project"] == "Bruno" and [v["angle_deg"] for v in doc["views"]][:2] == [0.0, 45.0]
    assert all(v["silhouette_px"] > 1000 for v in doc["views"])
    run = cli("--quiet", "export", model_path, "--out", tmp_path / "q.obj")
    assert run.returncode == 0 and run.stdout == run.stderr == "" and (tmp_path / "q.mtl").is_file()


@pytest.mark.slow
def test_a_closed_pipe_ends_the_command_quietly():
    """`toonstudio info P | head -1`: the reader has gone when the command writes."""
    read, write = os.pipe()
    os.close(read)
    run = subprocess.run([sys.executable, "-m", "toonstudio", "info", str(sample_project())], stdout=write,
                         stderr=subprocess.PIPE, text=True, timeout=120)
    os.close(write)
    assert run.returncode == 141 and run.stderr == "", run.stderr


@pytest.mark.parametrize("args, error", [
    (("render", "MODEL", "--size", "-5x5"), "argument --size: expected one argument"),
    (("render", "MODEL"), "the following arguments are required: --out"),
    (("bogus",), "argument COMMAND: invalid choice: 'bogus'"),
])
def test_json_gives_its_object_for_usage_errors_too(model_path, args, error, capsys):
    from toonstudio.cli import main

    with pytest.raises(SystemExit) as stop:
        main(["--json", *[str(model_path) if a == "MODEL" else a for a in args]])
    doc = json.loads(capsys.readouterr().out)
    assert stop.value.code == doc["status"] == 2 and doc["error"].startswith(error)
    assert doc["command"] == (None if args[0] == "bogus" else args[0])


def test_export_names_the_file_asked_for_and_refuses_parts_that_share_a_file(model_path, tmp_path, cli):
    run = cli("export", model_path, "--out", tmp_path / "nowhere" / "m.obj")
    assert run.returncode == 1 and "cannot write m.obj: the folder" in run.stderr     # not its .mtl
    run = cli("export", model_path, "--out", tmp_path / "m.obj")
    run = cli("export", model_path, "--out", tmp_path / "m.obj")
    assert run.returncode == 1 and f"{tmp_path / 'm.obj'} already exists" in run.stderr
    run = cli("export", model_path, "--out", tmp_path / "big.stl", "--segments", "4096,4096")
    assert run.returncode == 2 and "34 million vertices, over the 8 million" in run.stderr
    doc = json.loads(model_path.read_text())
    doc["parts"][1]["name"] = "body"
    model_path.write_text(json.dumps(doc))
    run = cli("export", model_path, "--out", tmp_path / "s.stl", "--split")
    assert run.returncode == 1 and "parts 'body' and 'body' would both be written to s-body.stl" in run.stderr
    assert not list(tmp_path.glob("s*.stl"))
