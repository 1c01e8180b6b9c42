"""UI tests drive the real widgets offscreen with real mouse and key events (pytest-qt)."""
import os
import shutil

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import pytest  # noqa: E402
from PySide6.QtCore import Qt  # noqa: E402

from toonstudio.resources import sample_project  # noqa: E402

MODEL_TIMEOUT_MS = 60_000


@pytest.fixture
def ui_env(tmp_path, monkeypatch):
    """Settings and recovery files in the test's own folders."""
    monkeypatch.setenv("TOONSTUDIO_CONFIG_DIR", str(tmp_path / "config"))
    monkeypatch.setenv("TOONSTUDIO_DATA_DIR", str(tmp_path / "data"))
    return tmp_path


def _copy_sample(folder):
    src = sample_project().parent
    dst = folder / "bruno"
    shutil.copytree(src / "views", dst / "views")
    shutil.copy2(src / "project.json", dst / "project.json")
    return dst / "project.json"


@pytest.fixture
def sample_copy(tmp_path):
    """The bundled sample copied into tmp_path: a test may change or save it."""
    return _copy_sample(tmp_path)


@pytest.fixture(scope="session")
def shared_sample(tmp_path_factory):
    """One copy for the tests that never write files. The app's result cache is shared by its
    windows, so after the first of them the model is there at once."""
    return _copy_sample(tmp_path_factory.mktemp("shared"))


def close_window(w):
    w._close_confirmed = True
    w.close()
    w.shutdown()


@pytest.fixture
def make_window(qtbot, ui_env):
    from toonstudio.ui.app import create_window

    made = []

    def make(**kwargs):
        w = create_window(**kwargs)
        qtbot.addWidget(w, before_close_func=lambda w: setattr(w, "_close_confirmed", True))
        w.resize(1200, 800)
        w.show()
        qtbot.waitExposed(w)
        made.append(w)
        return w

    yield make
    for w in made:
        close_window(w)


@pytest.fixture
def window(make_window):
    return make_window()


def wait_settled(qtbot, w, timeout=MODEL_TIMEOUT_MS):
    """Until the newest edit has its model (or its error) on screen and every render is done."""
    qtbot.waitUntil(lambda: (w.result is not None or w.error is not None) and not w.rebuilding
                    and w.renderer.idle(), timeout=timeout)
    qtbot.wait(30)          # deliver the last queued render result


def _open(window, path, qtbot):
    assert window.open_project(path)
    wait_settled(qtbot, window)
    assert window.result is not None, window.error
    return window


@pytest.fixture
def opened(window, shared_sample, qtbot):
    """A window with the sample open and its model built (the sample's files are read-only)."""
    return _open(window, shared_sample, qtbot)


@pytest.fixture
def opened_private(window, sample_copy, qtbot):
    """A window with a private copy of the sample open: the test may change its files."""
    return _open(window, sample_copy, qtbot)


def type_value(qtbot, spin, text):
    """Type `text` into a spin box and press Enter, as an artist would."""
    spin.setFocus()
    spin.selectAll()
    qtbot.keyClicks(spin, text)
    qtbot.keyClick(spin, Qt.Key.Key_Return)


def undo(qtbot, w):
    qtbot.keyClick(w, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)


def send_pen(canvas, kind, pos, buttons, pressure: float = 0.6, pointer=None, tilt=None):
    """Send a QTabletEvent of `kind` at widget position `pos` from a stylus (its pen end, or
    `pointer`, e.g. QPointingDevice.PointerType.Eraser); with `tilt` (x, y degrees) from a stylus
    that reports its tilt. Returns the event (its isAccepted())."""
    from PySide6.QtGui import QInputDevice, QPointingDevice, QTabletEvent
    from PySide6.QtWidgets import QApplication

    caps = QInputDevice.Capability.Position | QInputDevice.Capability.Pressure
    if tilt is not None:
        caps |= QInputDevice.Capability.XTilt | QInputDevice.Capability.YTilt
    device = QPointingDevice("test pen", 7 if tilt is None else 8, QInputDevice.DeviceType.Stylus,
                             pointer or QPointingDevice.PointerType.Pen, caps, 1, 2)
    x_tilt, y_tilt = tilt if tilt is not None else (0.0, 0.0)
    ev = QTabletEvent(kind, device, pos, canvas.mapToGlobal(pos), pressure, float(x_tilt), float(y_tilt), 0.0, 0.0, 0.0,
                      Qt.KeyboardModifier.NoModifier, Qt.MouseButton.LeftButton, buttons)
    QApplication.sendEvent(canvas, ev)
    send_pen.device = device            # Qt keeps a pointer to it: keep it alive
    return ev


def pen_stroke(canvas, points, pressures=None, tilts=None):
    """A stroke of the pen through widget positions `points`: press, moves, release (at pressure
    0), with the pen's pressure and tilt per point (default 0.6, no tilt). Returns the press event."""
    from PySide6.QtGui import QTabletEvent
    T = QTabletEvent.Type
    pressures = pressures or [0.6] * len(points)
    tilts = tilts or [None] * len(points)
    press = send_pen(canvas, T.TabletPress, points[0], Qt.MouseButton.LeftButton, pressures[0], tilt=tilts[0])
    for p, f, t in zip(points[1:], pressures[1:], tilts[1:]):
        send_pen(canvas, T.TabletMove, p, Qt.MouseButton.LeftButton, f, tilt=t)
    send_pen(canvas, T.TabletRelease, points[-1], Qt.MouseButton.NoButton, 0.0, tilt=tilts[-1])
    return press

