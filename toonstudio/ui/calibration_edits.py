"""Calibration edits for MainWindow: a view's angle, axis, baseline and scale (typed, dragged on
the canvas or on the dial, or all views' at once by Auto-align), and the project settings edited
from the panels (gap, robust hull, mirror symmetry, stroke energy); each is an undo step through
`Document.edit`."""
from __future__ import annotations

from dataclasses import replace

from toonstudio.io.project import Project
from toonstudio.ui import strokes as stroke_data
from toonstudio.ui.auto_align import AlignJob, progress_dialog
from toonstudio.ui.document import same_project
from toonstudio.ui.scheduling import for_artist


#: the settings the View panel edits, as the Edit menu's undo item names them
SETTING_NAMES = {"gap_px": "gap", "hull_tolerance_px": "hull tolerance", "hull_vote": "hull vote"}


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

    def _setting_edited(self, name: str, value, edit_number: int) -> None:
        """The panel's project settings; one edit of a field (its arrow steps, or a typed value)
        is one undo step."""
        p = self.doc.project
        if p is not None:
            self.doc.edit(with_setting(p, name, value), f"Change {SETTING_NAMES[name]}", (name, edit_number))

    def _symmetry_edited(self, value, edit_number: int) -> None:
        p = self.doc.project
        if p is not None:
            setting = {"front_angle_deg": float(value) % 360.0} if isinstance(value, float) else value
            self.doc.edit(with_setting(p, "symmetry", setting), "Change mirror symmetry", ("symmetry", edit_number))

    def _energy_chosen(self, energy: str) -> None:
        p = self.doc.project
        if p is not None:
            self.doc.edit(with_setting(p, "energy", energy), "Change stroke smoothness")

    def _display_toggled(self, name: str, on: bool) -> None:
        """The panel's toggles of what the canvas shows: show_silhouette, show_contours, show_disagreement."""
        setattr(self, f"show_{name}", on)
        self._refresh_canvas()

    # ---- auto-align ------------------------------------------------------------------------
    def auto_align(self, propose: bool = False) -> None:
        """Align every view to the others (ui/auto_align.py: angles, axes, baselines and scales;
        view 1's frame stays), or with `propose` give the views the angles their drawings agree
        on in their order (for drawings that came without them), in the background, under a
        window-modal progress dialog with Cancel. The new frames are one undo step, and the model
        rebuilds; a failure or a cancel leaves the project as it was."""
        p = self.doc.project
        if p is None or len(p.views) < 2 or self.align_job is not None:
            return
        job = self.align_job = AlignJob(p, self, propose)
        title = "Propose Angles" if propose else "Auto-align"
        self.align_dialog = progress_dialog(
            self, job, "alignProgress", "Propose Angles" if propose else "Auto-align Views",
            "Finding the angles the drawings agree on, in their order…" if propose else
            "Aligning the views' angles, axes, baselines and scales so that the drawings agree…")
        self.align_dialog.canceled.connect(lambda: self._status(f"Stopping {title}…", 0))
        job.succeeded.connect(lambda result: self._aligned(p, *result, title))
        job.failed.connect(lambda message: self.show_error(
            f"{title} failed", f"{for_artist(message)}\n\nThe views are as they were."))
        job.cancelled.connect(lambda: self._status(f"{title} cancelled: the views are as they were", 8000))
        job.finished.connect(self._align_ended)
        self._update_title()
        job.start()

    def _aligned(self, started: Project, project: Project, change: dict, title: str) -> None:
        moved = [r for r in change["views"] if r["old"] != r["new"]]
        if not same_project(self.doc.project, started):
            self.show_error(f"{title} not applied", "The project changed while the views were being aligned; "
                            f"run {title} again.")
        elif not moved:
            self._status(f"{title}: the views already agree as well as it can make them", 8000)
        elif change["unexplained_after"] > change["unexplained_before"]:
            # proposed from the drawings alone: where the angles given fit better, they stay
            angles = ", ".join(f"{r['new']['angle_deg']:g}°" for r in change["views"])
            self.show_error(f"{title} not applied", f"The angles proposed ({angles}) fit the drawings worse than "
                            f"the ones the views have: the other views would carve away "
                            f"{100 * change['unexplained_after']:.2f} % of the drawings, where they carve "
                            f"{100 * change['unexplained_before']:.2f} % now. The views are as they were.")
        else:
            self.doc.edit(project, "Propose angles" if title == "Propose Angles" else "Auto-align views")
            done = "Proposed angles for" if title == "Propose Angles" else "Auto-aligned"
            self._status(f"{done} {len(moved)} views: the other views carved away "
                         f"{100 * change['unexplained_before']:.2f} % of the drawings, now "
                         f"{100 * change['unexplained_after']:.2f} % (Undo takes it back)", 15000)

    def _align_ended(self) -> None:
        self.align_dialog.hide()                # close() would emit canceled
        self.align_dialog.deleteLater()
        self.align_job.deleteLater()
        self.align_job = self.align_dialog = None
        self._update_title()

