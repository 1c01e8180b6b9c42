import os

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

# The tests run as `toonstudio` runs: importing it keeps BLAS to one thread (issue 19.1), before
# numpy loads. With the other core busy, threaded OpenBLAS spun up to 1.7 s on the section-fit
# operator tests.
import toonstudio  # noqa: E402,F401 - no numpy yet


import importlib.util
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1].parent / "shared" / "bench"
TOONBENCH = BENCH / "toonbench.py"


@pytest.fixture(scope="session")
def toonbench():
    """The shared accuracy benchmark's module (../shared/bench/toonbench.py), an independent reference."""
    if not TOONBENCH.exists():
        pytest.skip(f"benchmark not found at {TOONBENCH}")
    pytest.importorskip("trimesh")
    pytest.importorskip("shapely")
    spec = importlib.util.spec_from_file_location("toonbench", TOONBENCH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


#: Fixtures that make a test end to end, and so `slow` (pyproject.toml): a window of the desktop
#: app, the bundled sample reconstructed, the CLI's reconstruction of it, the shared benchmark.
END_TO_END_FIXTURES = frozenset({"make_window", "shared_sample", "bruno", "reconstructed", "sample_model_path",
                                 "toonbench"})


def pytest_collection_modifyitems(config, items):
    """Mark the end-to-end tests `slow`, so that `pytest -m "not slow"` is a quick subset."""
    for item in items:
        if END_TO_END_FIXTURES.intersection(item.fixturenames):
            item.add_marker(pytest.mark.slow)


def pytest_addoption(parser):
    parser.addoption("--update-goldens", action="store_true", default=False,
                     help="rewrite the reference images in tests/golden/ from the current renders")


@pytest.fixture(scope="session")
def spot_cases(tmp_path_factory, toonbench):
    """The shared benchmark's spot case in each drawing style ({style: case folder}), made once
    per session by toonbench's make-case (the three in parallel) for every module that needs one.
    """
    import subprocess
    import sys

    root = tmp_path_factory.mktemp("spot_cases")
    out, procs = {}, {}
    for style in ("fill", "lines", "rgba"):
        out[style] = root / style
        procs[style] = subprocess.Popen([sys.executable, str(TOONBENCH), "make-case",
                                         str(BENCH / "meshes" / "spot.obj"), str(out[style]), "--style", style],
                                        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    for style, p in procs.items():
        _, err = p.communicate()
        assert p.returncode == 0, err.decode()
    return out


@pytest.fixture
def cli(capsys):
    """The command run in this process (`cli.main`, as `python -m toonstudio` calls it): for the
    runs that stop at a check, where a new interpreter would only add its start-up. Returns
    (returncode, stdout, stderr) like subprocess.run."""
    import subprocess

    from toonstudio import cli as module

    def run(*args):
        capsys.readouterr()
        code = module.main([str(a) for a in args])
        out, err = capsys.readouterr()
        return subprocess.CompletedProcess(args, code, out, err)

    return run
