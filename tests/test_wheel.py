"""The wheel runs: `python -m build` makes an sdist and a wheel from it, carrying the sample and the
icons as package data; a fresh venv installed from the wheel alone runs `toonstudio demo`."""
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.slow          # a build, a venv and an install of every dependency


def test_a_fresh_venv_installed_from_the_wheel_runs_the_demo(tmp_path):
    pytest.importorskip("build")
    subprocess.run([sys.executable, "-m", "build", "--outdir", str(tmp_path / "dist"), str(ROOT)],
                   check=True, capture_output=True, timeout=600)
    wheel, = (tmp_path / "dist").glob("toonstudio-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    assert {"toonstudio/data/samples/bruno/project.json", "toonstudio/data/icons/toonstudio.svg",
            "toonstudio/data/icons/toonstudio-256.png"} <= names
    assert not any("__pycache__" in n for n in names)
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=300)
    subprocess.run([venv / "bin" / "pip", "install", "-q", str(wheel)], check=True, capture_output=True, timeout=1200)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "TOONSTUDIO_RESOURCES")}
    where = subprocess.run([venv / "bin" / "python", "-c", "import toonstudio; print(toonstudio.__file__)"],
                           cwd=tmp_path, env=env, capture_output=True, text=True, check=True)
    assert Path(where.stdout.strip()).is_relative_to(venv), "the installed wheel, not this checkout"
    run = subprocess.run([venv / "bin" / "toonstudio", "demo", "--out", str(tmp_path / "demo")], cwd=tmp_path,
                         env=env, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    for name in ("model.json", "model.glb", "model.obj", "model.mtl", "contact_sheet.png"):
        assert (tmp_path / "demo" / name).stat().st_size > 100, name
