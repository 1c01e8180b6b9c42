"""Starting the desktop app: `toonstudio gui [PROJECT]`, and the QA screenshot hook.

    toonstudio gui PROJECT --screenshot out.png [--angle A] [--mode lines] [--size 1280x800] [--zoom 4]

opens the window offscreen, waits for the rebuild and the render, saves a screenshot and exits
(status 0 with a model, 1 when the project or the rebuild failed; the screenshot is saved anyway
once the window is up, so the failure can be seen).
"""
from __future__ import annotations

import math
import os
import sys
import time
from pathlib import Path

APP_NAME = "toonstudio"
#: the freedesktop id: packaging/<APP_ID>.desktop and .metainfo.xml
APP_ID = "io.github.toonstudio.Toonstudio"


def _needs_display_check() -> bool:
    return (sys.platform.startswith("linux") and not os.environ.get("QT_QPA_PLATFORM")
            and not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"))


def config_dir() -> Path | None:
    env = os.environ.get("TOONSTUDIO_CONFIG_DIR")
    return Path(env) if env else None


def data_dir() -> Path:
    """Where recovery files and cut model sheets go ($TOONSTUDIO_DATA_DIR overrides)."""
    env = os.environ.get("TOONSTUDIO_DATA_DIR")
    if env:
        return Path(env)
    from PySide6.QtCore import QStandardPaths
    return Path(QStandardPaths.writableLocation(QStandardPaths.StandardLocation.AppLocalDataLocation))


def make_settings():
    """QSettings for recent files and the window geometry ($TOONSTUDIO_CONFIG_DIR overrides)."""
    from PySide6.QtCore import QSettings
    folder = config_dir()
    if folder is not None:
        folder.mkdir(parents=True, exist_ok=True)
        return QSettings(str(folder / "toonstudio.ini"), QSettings.Format.IniFormat)
    return QSettings(APP_NAME, APP_NAME)


def dark_palette():
    from PySide6.QtGui import QColor, QPalette
    p = QPalette()
    roles = QPalette.ColorRole
    for role, rgb in ((roles.Window, (45, 45, 48)), (roles.WindowText, (225, 225, 225)),
                      (roles.Base, (30, 30, 32)), (roles.AlternateBase, (50, 50, 54)),
                      (roles.Text, (225, 225, 225)), (roles.Button, (55, 55, 60)),
                      (roles.ButtonText, (225, 225, 225)), (roles.Highlight, (42, 130, 218)),
                      (roles.HighlightedText, (255, 255, 255)), (roles.ToolTipBase, (60, 60, 64)),
                      (roles.ToolTipText, (230, 230, 230)), (roles.PlaceholderText, (140, 140, 140)),
                      (roles.Mid, (90, 90, 96)), (roles.Dark, (25, 25, 27)), (roles.Light, (80, 80, 86)),
                      (roles.Link, (90, 160, 240))):
        p.setColor(role, QColor(*rgb))
    for role in (roles.WindowText, roles.Text, roles.ButtonText):
        p.setColor(QPalette.ColorGroup.Disabled, role, QColor(120, 120, 120))
    return p


def color_scheme(app) -> str:
    """'dark' or 'light': $TOONSTUDIO_COLOR_SCHEME, else what the system says."""
    forced = os.environ.get("TOONSTUDIO_COLOR_SCHEME", "").lower()
    if forced in ("dark", "light"):
        return forced
    from PySide6.QtCore import Qt
    return "dark" if app.styleHints().colorScheme() == Qt.ColorScheme.Dark else "light"


def apply_palette(app, theme: str | None = None) -> str:
    """Follow the system's light or dark scheme (Fusion, with an explicit dark palette, so it is
    dark on every platform that reports a dark scheme), or the Preferences' theme: `theme`
    ('light', 'dark' or 'system') is kept for the next calls."""
    if theme is not None:
        app.setProperty("toonstudio_theme", theme)
    chosen = app.property("toonstudio_theme")
    scheme = chosen if chosen in ("dark", "light") else color_scheme(app)
    app.setPalette(dark_palette() if scheme == "dark" else app.style().standardPalette())
    return scheme


def app_icon():
    """The app icon at every size shipped (PNGs: no SVG icon engine needed)."""
    from PySide6.QtGui import QIcon

    from toonstudio.resources import ICON_SIZES, icon_path
    icon = QIcon()
    for size in ICON_SIZES:
        icon.addFile(str(icon_path(size)))
    return icon


def application():
    """The QApplication (created once), named and styled for toonstudio."""
    from PySide6.QtWidgets import QApplication
    app = QApplication.instance()
    if app is None:
        app = QApplication([sys.argv[0] if sys.argv else APP_NAME])
    app.setOrganizationName(APP_NAME)
    app.setApplicationName(APP_NAME)
    app.setApplicationDisplayName("toonstudio")
    app.setDesktopFileName(APP_ID)                 # a Wayland dock finds the .desktop file's icon
    app.setWindowIcon(app_icon())
    if app.style().name().lower() != "fusion":
        app.setStyle("Fusion")
        app.styleHints().colorSchemeChanged.connect(lambda _scheme: apply_palette(app))
    apply_palette(app)
    return app


def create_window(autosave: bool = True, remember_geometry: bool = True):
    from toonstudio.ui.main_window import MainWindow
    application()
    return MainWindow(make_settings(), data_dir(), autosave=autosave, remember_geometry=remember_geometry)


def settle_heap() -> None:
    """Collect once and freeze what is alive (modules, Qt wrappers, the window): the collector's
    full passes then skip those objects, so they pause the UI thread for about half as long
    (45 -> 25 ms measured with the 8-view benchmark case open)."""
    import gc
    gc.collect()
    gc.freeze()


def wait_until_settled(window, timeout_s: float = 120.0) -> bool:
    """Process events until the window has a model (or an error) and every render is done."""
    from PySide6.QtCore import QCoreApplication, QEventLoop
    deadline = time.monotonic() + timeout_s
    quiet_since = None
    while time.monotonic() < deadline:
        QCoreApplication.processEvents(QEventLoop.ProcessEventsFlag.AllEvents, 20)
        settled = (window.doc.project is None or
                   ((window.result is not None or window.error is not None) and not window.rebuilding
                    and window.renderer.idle()))
        if settled:
            quiet_since = quiet_since or time.monotonic()
            if time.monotonic() - quiet_since > 0.15:    # let the last queued results arrive
                return True
        else:
            quiet_since = None
        time.sleep(0.005)
    return False


def save_screenshot(window, path) -> None:
    """Grab the window and write a PNG atomically (QSaveFile)."""
    from PySide6.QtCore import QIODevice, QSaveFile
    pixmap = window.grab()
    f = QSaveFile(str(path))
    if not f.open(QIODevice.OpenModeFlag.WriteOnly) or not pixmap.save(f, "PNG") or not f.commit():
        raise OSError(f"{path}: cannot write the screenshot ({f.errorString()})")


def _screenshot(window, opened: bool, screenshot: str, timeout_s: float, zoom: float | None) -> int:
    """The QA hook, once the project is open (or failed to open): wait for the model, save the
    screenshot (of the error too); 0 with a model, else 1."""
    status = 0
    if not opened:
        status = 1
        print(f"toonstudio: error: {window.error_dialog.text()}", file=sys.stderr)
    else:
        window.error_dialog = None
    ok = wait_until_settled(window, timeout_s)
    if ok and zoom is not None:
        window.zoom_view(zoom)
        ok = wait_until_settled(window, timeout_s)
    save_screenshot(window, screenshot)
    if not ok:
        print(f"toonstudio: error: the rebuild did not finish within {timeout_s:g} s", file=sys.stderr)
        status = 1
    elif window.error is not None:
        print(f"toonstudio: error: {window.error}", file=sys.stderr)
        status = 1
    print(f"wrote {screenshot}")
    return status


def run(project: str | None = None, screenshot: str | None = None, angle: float | None = None,
        mode: str | None = None, size: tuple[int, int] | None = None, timeout_s: float = 180.0,
        zoom: float | None = None) -> int:
    """The `gui` command. Returns the exit status. zoom: the screenshot's canvas zoomed in that
    many times about its centre, once the model is shown. size: the window's (width, height)."""
    if zoom is not None and not 0.05 <= zoom <= 40:
        raise ValueError(f"--zoom: expected a factor from 0.05 to 40, got {zoom:g}")
    if angle is not None and not math.isfinite(angle):
        raise ValueError(f"--angle: expected a finite number of degrees, got {angle:g}")
    if screenshot:
        shot = Path(screenshot)
        if shot.suffix.lower() != ".png":
            raise ValueError(f"--screenshot: {screenshot}: expected a .png file")
        if not shot.parent.is_dir():
            raise ValueError(f"--screenshot: {screenshot}: the folder {shot.parent} does not exist")
        os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
    elif _needs_display_check():
        raise RuntimeError("no display for the desktop app (DISPLAY and WAYLAND_DISPLAY are unset); "
                           "run it in a desktop session, or use --screenshot / QT_QPA_PLATFORM=offscreen")
    import importlib.util
    if importlib.util.find_spec("PySide6") is None:
        raise RuntimeError("the desktop app needs PySide6; pip install PySide6-Essentials")
    from toonstudio.ui.render_jobs import available_modes
    if mode is not None and mode not in available_modes():
        raise ValueError(f"--mode: unknown mode {mode!r}; choose one of {', '.join(available_modes())}")
    app = application()
    window = create_window(autosave=not screenshot, remember_geometry=not screenshot)
    if size:
        window.resize(*size)
    window.show()
    try:
        opened = window.open_project(project) if project else True    # if not, its error dialog says why
        if mode:
            window.set_mode(mode)
        if angle is not None:
            window.set_model_angle(float(angle))
        if screenshot:
            return _screenshot(window, opened, screenshot, timeout_s, zoom)
    finally:
        if screenshot:            # the worker and render threads stop before Python lets go of them
            window._close_confirmed = True
            window.close()
    from PySide6.QtCore import QTimer
    settle_heap()
    QTimer.singleShot(0, window.offer_recovery)
    return app.exec()
