import os

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")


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


def pytest_addoption(parser):
    parser.addoption("--update-goldens", action="store_true", default=False,
                     help="rewrite the reference images in tests/golden/ from the current renders")
