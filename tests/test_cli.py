"""The command line end to end: the main job on the bundled sample, and every kind of bad input."""
import json
import os
import shutil
import subprocess
import sys

import cv2
import numpy as np
import pytest

from toonstudio.reconstruction.raster import iou
from toonstudio.resources import sample_project

SAMPLE = sample_project().parent


def toonstudio(*args):
    """The command in a process of its own: exit status, output and all (the end-to-end runs)."""
    return subprocess.run([sys.executable, "-m", "toonstudio", *map(str, args)],
                          capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def reconstructed(tmp_path_factory):
    out = tmp_path_factory.mktemp("sample") / "out"
    run = toonstudio("reconstruct", SAMPLE / "project.json", "--out", out)
    assert run.returncode == 0, run.stderr
    return out, run


def test_reconstruct_writes_model_meshes_and_report(reconstructed):
    trimesh = pytest.importorskip("trimesh")
    out, run = reconstructed
    report = json.loads((out / "report.json").read_text())
    model = json.loads((out / "model.json").read_text())
    assert model["format"] == "toonstudio-model" and len(model["parts"]) == report["parts"] > 1
    assert len(model["provenance"]["inputs"]) == 6 and all(len(i["sha256"]) == 64 for i in model["provenance"]["inputs"])
    # 0.985: the sample's arms rise past its torso's shelf for a few slices at the shoulders; those
    # slivers go (issue 11), and the rounded legs part where the 45-degree drawing sees them overlap
    assert all(v["iou"] >= 0.985 for v in report["views"]), report["views"]
    assert set(report["timings_s"]) >= {"silhouettes", "hull", "sections", "parts"}
    assert any("views[0]" in n and "views[4]" in n for n in report["notes"])  # 0 and 180 degrees
    for stage in ("silhouettes", "visual hull", "sections", "parts"):
        assert f"{stage}..." in run.stderr
    scene = trimesh.load(out / "model.glb")
    names = sorted(g for g in scene.geometry)
    assert names == sorted(p["name"] for p in model["parts"])
    obj = trimesh.load(out / "model.obj", force="mesh", process=False)
    assert len(obj.faces) == sum(len(g.faces) for g in scene.geometry.values())
    objects = [line[2:] for line in (out / "model.obj").read_text().splitlines() if line.startswith("o ")]
    assert sorted(objects) == names
    # model.obj keeps world coordinates, z up (the shared benchmark's normals.py reads it so):
    # its heights are the parts' own
    top = max(p["z_range"][1] for p in model["parts"])
    assert abs(obj.bounds[1][2] - top) < 0.02 * top and obj.bounds[0][2] > -0.02 * top
    # the GLB's root node turns z-up into glTF's y-up: the character stands along +y
    lo, hi = scene.bounds
    assert hi[1] - lo[1] > 1.5 * max(hi[0] - lo[0], hi[2] - lo[2]) * 0.5


def test_mask_render_lines_up_with_the_drawings(reconstructed, tmp_path):
    from toonstudio.reconstruction.images import load_image
    from toonstudio.reconstruction.silhouette import silhouette_mask

    out, _ = reconstructed
    run = toonstudio("render", out / "model.json", "--angles", "0,22.5", "--mode", "mask", "--out", tmp_path)
    assert run.returncode == 0, run.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mask_0.0.png", "mask_22.5.png"]
    mask = cv2.imread(str(tmp_path / "mask_0.0.png"), cv2.IMREAD_GRAYSCALE)
    sil = silhouette_mask(load_image(SAMPLE / "views" / "view_00.png"))
    assert iou(mask, sil) >= 0.985                        # the shoulders' slivers: see above
    truth = cv2.imread(str(SAMPLE / "gt" / "mask_22.5.png"), cv2.IMREAD_GRAYSCALE)
    assert iou(cv2.imread(str(tmp_path / "mask_22.5.png"), cv2.IMREAD_GRAYSCALE), truth) >= 0.9


@pytest.fixture
def sample_copy(tmp_path):
    dst = tmp_path / "bruno"
    shutil.copytree(SAMPLE, dst)
    return dst


def edit_project(folder, change):
    path = folder / "project.json"
    doc = json.loads(path.read_text())
    change(doc)
    path.write_text(json.dumps(doc))
    return path


def expect_clean_failure(folder, *fragments, run_cli=toonstudio):
    out = folder / "out"
    out.mkdir(exist_ok=True)
    (out / "model.json").write_text("previous good model")
    run = run_cli("reconstruct", folder / "project.json", "--out", out)
    assert run.returncode == 1, "a failure in the work, not a usage error"
    lines = [line for line in run.stderr.splitlines() if not line.endswith("...")]
    assert len(lines) == 1 and "Traceback" not in run.stderr, run.stderr
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    assert (out / "model.json").read_text() == "previous good model"  # nothing half-written
    assert sorted(p.name for p in out.iterdir()) == ["model.json"]


@pytest.mark.slow
def test_corrupt_image_names_the_view_and_file(sample_copy):
    (sample_copy / "views" / "view_02.png").write_bytes(b"\x89PNG\r\n\x1a\n this is not a picture")
    expect_clean_failure(sample_copy, "views[2]", "view_02.png")


def test_unsupported_image_format(sample_copy, cli):
    (sample_copy / "views" / "view_01.gif").write_bytes(b"GIF89a")
    edit_project(sample_copy, lambda d: d["views"][1].update(image="views/view_01.gif"))
    expect_clean_failure(sample_copy, "views[1]", "view_01.gif", run_cli=cli)


def test_empty_silhouette(sample_copy, cli):
    cv2.imwrite(str(sample_copy / "views" / "view_03.png"), np.full((512, 512), 255, np.uint8))
    expect_clean_failure(sample_copy, "views[3]", "empty", run_cli=cli)


def test_absurd_image_size(sample_copy, cli):
    # a valid PNG header claiming 100000 x 100000 pixels
    import struct
    import zlib
    ihdr = struct.pack(">IIBBBBB", 100000, 100000, 8, 0, 0, 0, 0)
    chunk = b"IHDR" + ihdr
    png = b"\x89PNG\r\n\x1a\n" + struct.pack(">I", len(ihdr)) + chunk + struct.pack(">I", zlib.crc32(chunk))
    (sample_copy / "views" / "view_04.png").write_bytes(png)
    expect_clean_failure(sample_copy, "views[4]", "too large", run_cli=cli)


def test_views_that_do_not_intersect(sample_copy, cli):
    edit_project(sample_copy, lambda d: d["views"][2].update(axis_x=d["views"][2]["axis_x"] + 300))
    expect_clean_failure(sample_copy, f"{sample_copy / 'project.json'}: ", "hull is empty", run_cli=cli)


def test_info_reads_every_drawing_as_reconstruct_does(sample_copy, cli):
    run = cli("info", sample_copy / "project.json")
    assert run.returncode == 0 and "silhouette px" in run.stdout, run.stderr
    (sample_copy / "views" / "view_02.png").write_bytes(b"\x89PNG\r\n\x1a\n this is not a picture")
    run = cli("info", sample_copy / "project.json", "--debug")             # --debug after the command too
    assert run.returncode == 1 and "views[2]" in run.stderr and "view_02.png" in run.stderr, run.stderr
    edit_project(sample_copy, lambda d: d.update(views=d["views"][:1]))
    run = cli("info", sample_copy / "project.json")
    assert run.returncode == 1 and "at least 2 views" in run.stderr and "Traceback" not in run.stderr


def test_bad_settings_and_malformed_project(sample_copy, cli):
    edit_project(sample_copy, lambda d: d.update(settings={"section_ctrl": 2}))
    expect_clean_failure(sample_copy, "project.json", "settings.section_ctrl", run_cli=cli)
    (sample_copy / "project.json").write_text("{ not json")
    expect_clean_failure(sample_copy, "project.json", "not valid JSON", run_cli=cli)


def test_render_rejects_bad_arguments(reconstructed, tmp_path, cli):
    out, _ = reconstructed
    for args, fragment in [(("--angles", "a,b"), "--angles"), (("--angles", "0", "--size", "9x"), "--size"),
                           (("--angles", "0", "--frame-of-view", "9"), "--frame-of-view")]:
        run = cli("render", out / "model.json", "--out", tmp_path / "r", *args)
        assert run.returncode == 2 and fragment in run.stderr and "Traceback" not in run.stderr, "usage"
    run = cli("render", tmp_path / "missing.json", "--angles", "0", "--out", tmp_path / "r")
    assert run.returncode == 1 and "missing.json" in run.stderr
    assert not (tmp_path / "r").exists()


def test_contact_sheet_without_angles_shows_every_45_degrees_and_the_inputs(reconstructed, tmp_path):
    out, _ = reconstructed
    doc = json.loads((out / "model.json").read_text())
    doc["views"][5]["angle_deg"] = -160.0                 # an input angle off the 45-degree grid (= 200)
    model = tmp_path / "model.json"
    model.write_text(json.dumps(doc))
    run = toonstudio("render", model, "--mode", "mask", "--contact-sheet", "--size", "64x64", "--out", tmp_path / "r")
    assert run.returncode == 0, run.stderr
    angles = [0, 45, 90, 135, 180, 200, 225, 270, 315]
    inputs = {0, 45, 90, 135, 180, 200}
    assert sorted(p.name for p in (tmp_path / "r").iterdir()) == sorted(
        [f"mask_{a:.1f}.png" for a in angles] + ["mask_contact_sheet.png"])
    sheet = cv2.imread(str(tmp_path / "r" / "mask_contact_sheet.png"))          # BGR
    assert sheet.shape == (3 * (256 + 28), 4 * 256, 3)                          # 9 tiles, 4 columns
    blue = (sheet[..., 0] > 150) & (sheet[..., 2] < 80)                         # the input frames
    for i, a in enumerate(angles):
        r, c = divmod(i, 4)
        frame = blue[r * 284:r * 284 + 256, c * 256:(c + 1) * 256]
        assert frame[:, :3].mean() > 0.9 if a in inputs else not frame.any(), a


def test_turntable_mp4_from_the_command_line(reconstructed, tmp_path):
    imageio = pytest.importorskip("imageio.v3")
    out, _ = reconstructed
    run = toonstudio("render", out / "model.json", "--mode", "shaded", "--turntable", "5", "--turntable-video", "mp4",
                     "--size", "64x48", "--out", tmp_path)
    assert run.returncode == 0, run.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["shaded_turntable.mp4"] + [f"shaded_turntable_{k:03d}.png" for k in range(5)])
    assert imageio.imread(tmp_path / "shaded_turntable.mp4", index=None, plugin="FFMPEG").shape == (5, 48, 64, 3)


@pytest.mark.slow
def test_gui_screenshot_refuses_bad_options_and_exits_cleanly_when_it_cannot_write(tmp_path, cli):
    """A failing QA screenshot exits with status 2 (bad options) or 1 (the write) and one line, not an abort from threads still
    running (SIGABRT: status -6 here). Options are refused before the app starts (checked in
    this process); the write that fails once the window and its threads run, in a process."""
    project = SAMPLE / "project.json"
    cases = [(("--screenshot", tmp_path / "a.png", "--angle", "nan"), "--angle"),
             (("--screenshot", tmp_path / "shot.txt"), "expected a .png file"),
             (("--screenshot", tmp_path / "none" / "a.png"), "does not exist")]
    for args, fragment in cases:
        run = cli("gui", project, *args)
        assert run.returncode == 2 and fragment in run.stderr and "Traceback" not in run.stderr, (args, run)
        assert len(run.stderr.splitlines()) == 1, run.stderr
    run = toonstudio("gui", project, "--screenshot", "/proc/toonstudio-shot.png")
    assert run.returncode == 1 and "cannot write the screenshot" in run.stderr and "Traceback" not in run.stderr, run
    assert not list(tmp_path.iterdir())


def test_a_path_the_terminal_cannot_show_does_not_fail_the_run(reconstructed, tmp_path):
    out, _ = reconstructed
    target = tmp_path / "sortie é"
    run = subprocess.run([sys.executable, "-m", "toonstudio", "render", str(out / "model.json"), "--angles", "0",
                          "--mode", "mask", "--size", "64x64", "--out", str(target)], capture_output=True,
                         text=True, timeout=300, env={**os.environ, "PYTHONIOENCODING": "ascii"})
    assert run.returncode == 0, run.stderr
    assert (target / "mask_0.0.png").is_file() and "sortie \\xe9" in run.stdout


def test_blas_runs_one_thread_unless_the_user_chose():
    """Importing toonstudio keeps BLAS single-threaded for its small matrices (issue 19.1), before
    numpy loads, so the app, the CLI and scripts using the library run alike: fresh interpreters
    import it under each environment; the last one asks OpenBLAS itself after a stroke's solver
    (scipy's LAPACK) has loaded."""
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS")}
    code = ("import os, sys\n"
            "import toonstudio\n"
            "print(os.environ.get('OPENBLAS_NUM_THREADS'), os.environ.get('MKL_NUM_THREADS'))\n"
            "assert 'numpy' not in sys.modules\n")
    for given, want in (({}, "1 1"), ({"OPENBLAS_NUM_THREADS": "2"}, "2 None"), ({"OMP_NUM_THREADS": "3"}, "None None")):
        out = subprocess.run([sys.executable, "-c", code], env={**env, **given}, capture_output=True, text=True, check=True)
        assert out.stdout.strip() == want
    # numpy's OpenBLAS and scipy's (which the stroke solvers' banded Cholesky runs on), asked
    probe = ("import ctypes, toonstudio, numpy, toonstudio.refinement.deform\n"
             "for path in sorted({l.split()[-1] for l in open('/proc/self/maps') if 'openblas' in l.lower()}):\n"
             "    lib = ctypes.CDLL(path)\n"
             "    for name in ('openblas_get_num_threads', 'scipy_openblas_get_num_threads',\n"
             "                 'scipy_openblas_get_num_threads64_'):\n"
             "        if hasattr(lib, name): print(getattr(lib, name)())\n")
    if not os.path.exists("/proc/self/maps"):         # where the loaded libraries are listed
        pytest.skip("no /proc/self/maps to find the BLAS libraries in")
    threads = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True,
                             check=True).stdout.split()
    if not threads:
        pytest.skip("numpy and scipy run on a BLAS other than OpenBLAS here")
    assert set(threads) == {"1"}


@pytest.mark.slow
def test_a_reconstruction_imports_no_scipy(tmp_path):
    """A cold `reconstruct` loads no scipy (issue 19.2): the surfaces' grid products are summed in
    numpy until scipy.sparse is loaded (nurbs.basis.GATHER_LIMIT), and there is no scipy.spatial
    (the hull's ConvexHull is the vote's, 0.3-0.5 s of start-up), scipy.ndimage or scipy.linalg.
    One fresh interpreter reconstructs the sample."""
    code = ("import sys\n"
            "from toonstudio.cli import main\n"
            f"assert main(['reconstruct', {str(SAMPLE / 'project.json')!r}, '--out', {str(tmp_path / 'out')!r}, '--quiet']) == 0\n"
            "print(' '.join(sorted({m.split('.')[1] for m in sys.modules if m.startswith('scipy.')})))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=300)
    public = {name for name in out.stdout.split() if not name.startswith("_")}
    assert public <= {"version"}, public


def test_a_second_run_into_the_same_out_is_refused_at_once_and_leftovers_go(sample_copy, cli, tmp_path):
    """#17.2: the output folder is locked from before the reconstruction; a killed run's staged
    set and an older toonstudio's temporaries are removed by the next run."""
    from toonstudio.core.atomic import OutputFolder

    out = tmp_path / "out"
    with OutputFolder(out):
        run = cli("reconstruct", sample_copy / "project.json", "--out", out)
    assert run.returncode == 1 and f"another toonstudio is writing {out}" in run.stderr, run.stderr
    assert "silhouettes..." not in run.stderr, "refused before the work, not after it"
    out.mkdir()
    (out / ".model.glb.k2j4.tmp").write_bytes(b"x" * 1000)
    (tmp_path / ".out.new-abcd").mkdir()
    (tmp_path / ".out.new-abcd" / "model.obj").write_bytes(b"half")
    run = cli("reconstruct", sample_copy / "project.json", "--out", out)
    assert run.returncode == 0, run.stderr
    views = len(json.loads((sample_copy / "project.json").read_text())["views"])
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["model.glb", "model.json", "model.mtl", "model.obj", "report.json"] + [f"consistency_{i}.png" for i in range(views)])
    assert sorted(p.name for p in tmp_path.iterdir()) == [".out.lock", "bruno", "out"]


def test_the_summary_escapes_control_characters_in_names(capsys):
    """A project named with a newline and an ESC sequence must not drive the terminal."""
    from types import SimpleNamespace

    from toonstudio.cli import _print_summary

    report = {"project": "Bru\nno\x1b[31m", "parts": 1, "control_points": 4, "total_s": 0.1, "strokes": [],
              "views": [{"view": 0, "angle_deg": 0.0, "iou": 0.99, "image": "v\x07.png"}], "notes": [], "warnings": []}
    _print_summary(SimpleNamespace(result={}, quiet=False, json=False), SimpleNamespace(report=report), {})
    out = capsys.readouterr().out
    assert out.startswith("Bru\\nno\\x1b[31m: 1 parts") and "v\\x07.png" in out and "\x1b" not in out


def test_the_demos_contact_sheet_is_written_with_its_set_or_nothing_is(tmp_path, cli, monkeypatch):
    """A failure (or Ctrl-C) while the sheet renders used to leave the model's set without it."""
    from toonstudio.render import model_views

    def fails(*args):
        raise RuntimeError("the GPU went away")

    monkeypatch.setattr(model_views.ModelRenderer, "render", fails)
    run = cli("demo", "--out", tmp_path / "demo")
    assert run.returncode == 1 and "GPU" in run.stderr and not (tmp_path / "demo").exists()


def test_a_project_file_alone_opens_the_app():
    """`toonstudio PROJECT.json`, as the README (and a file manager's Open With) has it."""
    from toonstudio.cli import _opening_a_project, build_parser

    parser = build_parser()
    assert _opening_a_project(parser, ["bear.json"]) == ["gui", "bear.json"]
    assert _opening_a_project(parser, ["--debug", "bear.JSON"]) == ["--debug", "gui", "bear.JSON"]
    for argv in (["info", "bear.json"], ["notes.txt"], [], ["--version"]):
        assert _opening_a_project(parser, argv) == argv
