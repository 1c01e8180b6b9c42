"""The desktop bundle's pieces agree: the freedesktop id, the icons, and the bundled program's
entry point, which also runs toonstudio modules as `python -m` does (the render process)."""
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from toonstudio import __version__
from toonstudio.resources import ICON_SIZES, icon_path

ROOT = Path(__file__).resolve().parents[1]
PACKAGING = ROOT / "packaging"


def test_the_desktop_file_metainfo_and_app_share_one_id_and_the_icons_exist():
    pytest.importorskip("PySide6")
    from toonstudio.ui.app import APP_ID
    desktop = (PACKAGING / f"{APP_ID}.desktop").read_text()
    assert f"Icon={APP_ID}\n" in desktop and "Exec=toonstudio gui %f\n" in desktop
    metainfo = (PACKAGING / f"{APP_ID}.metainfo.xml").read_text()
    assert f"<id>{APP_ID}</id>" in metainfo and f"<launchable type=\"desktop-id\">{APP_ID}.desktop<" in metainfo
    assert re.search(rf'<release version="{re.escape(__version__)}"', metainfo), "the release is this version"
    assert icon_path().read_text().lstrip().startswith("<?xml")
    for size in ICON_SIZES:
        data = icon_path(size).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and int.from_bytes(data[16:20], "big") == size


@pytest.mark.parametrize("args", [["--version"], ["-m", "toonstudio.__main__", "--version"]])
def test_the_bundle_entry_point_runs_the_command_and_modules(args):
    run = subprocess.run([sys.executable, str(PACKAGING / "entry.py"), *args], capture_output=True, text=True,
                         timeout=120, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert run.returncode == 0 and run.stdout.strip() == f"toonstudio {__version__}", run
