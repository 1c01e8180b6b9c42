"""Edit > Preferences: the autosave interval, the theme, the default render mode, the onion
skin's opacity and the stroke stabiliser, kept in the app's QSettings under `preferences/` and applied at once (and to
every window made later)."""
from __future__ import annotations

from PySide6.QtCore import QCoreApplication
from PySide6.QtWidgets import QApplication, QComboBox, QDialog, QDialogButtonBox, QFormLayout, QSpinBox

from toonstudio.ui.app import apply_palette
from toonstudio.ui.canvas import MAX_STABILISER
from toonstudio.ui.render_jobs import available_modes

THEMES = ("system", "light", "dark")
DEFAULTS = {"autosave_minutes": 2, "theme": "system", "render_mode": None, "onion_opacity": 35, "stabiliser": 0}


def _tr(text: str) -> str:
    return QCoreApplication.translate("PreferencesDialog", text)


#: the whole-number preferences' ranges, as the dialog offers them
RANGES = {"autosave_minutes": (1, 120), "onion_opacity": (5, 95), "stabiliser": (0, MAX_STABILISER)}


def stored(settings) -> dict:
    """The preferences saved in `settings` (only those set and readable: the others keep the
    app's defaults; a number out of its range is brought into it). A hand-edited "abc" must not
    keep the app from starting."""
    prefs = {}
    for key, default in DEFAULTS.items():
        value = settings.value(f"preferences/{key}")
        if value is None:
            continue
        if key in RANGES:
            try:
                number = int(float(value))
            except (TypeError, ValueError, OverflowError):
                continue
            lo, hi = RANGES[key]
            prefs[key] = min(max(number, lo), hi)
        else:
            prefs[key] = str(value)
    return prefs


def current(window) -> dict:
    """The preferences in force in `window`."""
    autosave = window.autosave
    return {"autosave_minutes": max(1, round(autosave.interval / 60_000)) if autosave else DEFAULTS["autosave_minutes"],
            "theme": QApplication.instance().property("toonstudio_theme") or "system",
            "render_mode": window.mode, "onion_opacity": window.viewbar.opacity.value(),
            "stabiliser": window.canvas.stabiliser}


def apply(window, prefs: dict) -> None:
    """Put `prefs` (any of DEFAULTS' keys) into effect in `window` and the application."""
    if "autosave_minutes" in prefs and window.autosave is not None:
        window.autosave.interval = max(1, int(prefs["autosave_minutes"])) * 60_000
        window.autosave.timer.setInterval(window.autosave.interval)
    if prefs.get("theme") in THEMES:
        apply_palette(QApplication.instance(), prefs["theme"])
    if prefs.get("render_mode") in available_modes():
        window.set_mode(prefs["render_mode"])
    if "onion_opacity" in prefs:
        window.viewbar.opacity.setValue(int(prefs["onion_opacity"]))
    if "stabiliser" in prefs:
        window.canvas.stabiliser = int(prefs["stabiliser"])


def save(settings, prefs: dict) -> None:
    for key, value in prefs.items():
        settings.setValue(f"preferences/{key}", value)
    settings.sync()


class PreferencesDialog(QDialog):
    def __init__(self, window):
        super().__init__(window)
        self.window_ = window
        self.setObjectName("preferencesDialog")
        self.setWindowTitle(_tr("Preferences"))
        prefs = current(window)
        self.autosave = QSpinBox(minimum=RANGES["autosave_minutes"][0], maximum=RANGES["autosave_minutes"][1],
                                 value=prefs["autosave_minutes"], suffix=_tr(" min"))
        self.autosave.setToolTip(_tr("How often unsaved work is written to the recovery file"))
        self.theme = QComboBox()
        for name, text in zip(THEMES, (_tr("System"), _tr("Light"), _tr("Dark"))):
            self.theme.addItem(text, name)
        self.theme.setCurrentIndex(THEMES.index(prefs["theme"]))
        self.mode = QComboBox()
        self.mode.addItems(list(available_modes()))
        self.mode.setCurrentText(prefs["render_mode"])
        self.mode.setToolTip(_tr("How the reprojected model is drawn when the app starts"))
        self.opacity = QSpinBox(minimum=RANGES["onion_opacity"][0], maximum=RANGES["onion_opacity"][1],
                                value=prefs["onion_opacity"], suffix=" %")
        self.opacity.setToolTip(_tr("Opacity of the drawing overlaid on the model (the onion skin)"))
        self.stabiliser = QSpinBox(minimum=RANGES["stabiliser"][0], maximum=RANGES["stabiliser"][1],
                                   value=prefs["stabiliser"])
        self.stabiliser.setSpecialValueText(_tr("Off"))
        self.stabiliser.setToolTip(_tr("Smooth the pen's line while drawing: each point is the mean of this many "
                                       "earlier positions and its own (the line lags behind the pen and catches up "
                                       "when it lifts)"))
        form = QFormLayout(self)
        form.addRow(_tr("Autosave every"), self.autosave)
        form.addRow(_tr("Theme"), self.theme)
        form.addRow(_tr("Default render mode"), self.mode)
        form.addRow(_tr("Onion-skin opacity"), self.opacity)
        form.addRow(_tr("Stroke stabiliser"), self.stabiliser)
        buttons = QDialogButtonBox(QDialogButtonBox.StandardButton.Ok | QDialogButtonBox.StandardButton.Cancel)
        buttons.accepted.connect(self.accept)
        buttons.rejected.connect(self.reject)
        form.addRow(buttons)

    def values(self) -> dict:
        return {"autosave_minutes": self.autosave.value(), "theme": self.theme.currentData(),
                "render_mode": self.mode.currentText(), "onion_opacity": self.opacity.value(),
                "stabiliser": self.stabiliser.value()}

    def accept(self) -> None:
        prefs = self.values()
        save(self.window_.settings, prefs)
        apply(self.window_, prefs)
        super().accept()
