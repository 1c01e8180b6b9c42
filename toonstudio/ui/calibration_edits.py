"""Calibration edits for MainWindow: a view's angle, axis, baseline and scale (typed, dragged on
the canvas or on the dial), and the project settings edited from the panels (gap, mirror
symmetry, stroke energy); each is an undo step through `Document.edit`."""
from __future__ import annotations

from dataclasses import replace

from toonstudio.io.project import Project
from toonstudio.ui import strokes as stroke_data


def with_setting(project: Project, name: str, value) -> Project:
    """The project with settings[name] = value (None removes the setting)."""
    extra = dict(project.extra)
    settings = dict(extra.get("settings") or {})
    if value is None:
        settings.pop(name, None)
    else:
        settings[name] = value
    extra["settings"] = settings
    return replace(project, extra=extra)

class CalibrationEdits:
    """MainWindow's edits of the calibration and of the settings the panels show."""

    # ---- edits -----------------------------------------------------------------------------
    def _edit_view(self, index: int, name: str, value: float, merge_key=None) -> bool:
        p = self.doc.project
        if p is None or not 0 <= index < len(p.views):
            return False
        if name == "angle_deg":
            value = float(value) % 360.0
            for j, v in enumerate(p.views):
                if j != index and abs((v.angle_deg - value + 180) % 360 - 180) < 1e-6:
                    self._status(f"View {j + 1} is already at {value:g}°; two views cannot share an angle")
                    self._refresh_calibration()
                    return False
        if name == "scale" and not value > 0:
            return False
        label = {"angle_deg": "angle", "axis_x": "axis", "baseline_y": "baseline", "scale": "scale"}[name]
        return self.doc.edit(stroke_data.with_view(p, index, **{name: float(value)}),
                             f"Change {label} of view {index + 1}", merge_key)

    def _field_edited(self, name: str, value: float, edit_number: int) -> None:
        if self.showing_model:                  # the Model tab's angle field turns the model
            self.set_model_angle(value)
            return
        self._edit_view(self.current_view, name, value, ("spin", name, self.current_view, edit_number))

    def _handle_dragged(self, which: str, value: float, serial: int) -> None:
        p = self.doc.project
        if p is None or self.showing_model:
            return
        i = self.current_view
        key = (which, i, serial)
        if which == "axis":
            self._edit_view(i, "axis_x", value, key)
        elif which == "baseline":
            self._edit_view(i, "baseline_y", value, key)
        elif which == "height" and self.reference_height:
            scale = (p.views[i].baseline_y - value) / self.reference_height
            if scale > 1e-3:
                self._edit_view(i, "scale", scale, key)

    def _gap_edited(self, value: float) -> None:
        p = self.doc.project
        if p is not None:
            self.doc.edit(with_setting(p, "gap_px", float(value)), "Change gap", ("gap",))

    def _symmetry_edited(self, value, edit_number: int) -> None:
        p = self.doc.project
        if p is not None:
            setting = {"front_angle_deg": float(value) % 360.0} if isinstance(value, float) else value
            self.doc.edit(with_setting(p, "symmetry", setting), "Change mirror symmetry", ("symmetry", edit_number))

    def _energy_chosen(self, energy: str) -> None:
        p = self.doc.project
        if p is not None:
            self.doc.edit(with_setting(p, "energy", energy), "Change stroke smoothness")

    def _silhouette_toggled(self, on: bool) -> None:
        self.show_silhouette = on
        self._refresh_canvas()

    def _contours_toggled(self, on: bool) -> None:
        self.show_contours = on
        self._refresh_canvas()

