"""Stroke tools, as a part of the main window: contour, multiview-curve and point strokes drawn on
the canvas become undoable edits of the project's stroke list, and the stroke list's actions."""
from __future__ import annotations

from PySide6.QtCore import QPointF

from toonstudio.ui import strokes as stroke_data


class StrokeTools:
    """Mixed into MainWindow (which provides doc, canvas, strokes_panel, canvas_frame...)."""

    def _stroke_drawn(self, kind: str, payload) -> None:
        if kind == "pose":
            self._pose_dragged(*payload)
            return
        p = self.doc.project
        if p is None:
            return
        frame, angle = self.canvas_frame()
        angle = round(float(angle), 6)
        if kind == "curve":
            self.pending_curve = [d for d in self.pending_curve
                                  if not (d["frame_of_view"] == frame and stroke_data.same_angle(d["angle_deg"], angle))]
            self.pending_curve.append({"angle_deg": angle, "frame_of_view": frame, "points": payload})
            n = len(self.pending_curve)
            self._status(f"Multiview curve: drawn in {n} view{'s' if n > 1 else ''}. "
                         + ("Press Enter to finish, or draw it in another view." if n > 1 else
                            "Draw the same curve in another view, then press Enter."), 0)
            self._show_strokes()
            return
        strokes = stroke_data.get_strokes(p)
        sid = stroke_data.next_id(strokes)
        if kind == "contour":
            stroke = {"id": sid, "kind": "contour", "angle_deg": angle, "frame_of_view": frame,
                      "points": payload, "enabled": True}
            pressure = self.canvas.stroke_pressure
            if pressure is not None and len(pressure) == len(payload):
                stroke["pressure"] = pressure        # the pen's, per point (kept in the stroke's extra)
            tilt = self.canvas.stroke_tilt
            if tilt is not None and len(tilt) == len(payload):
                stroke["tilt"] = tilt                # the pen's [x, y] tilt in degrees, per point (extra too)
        else:
            a, b = payload
            stroke = {"id": sid, "kind": "point", "angle_deg": angle, "frame_of_view": frame,
                      "from": a, "to": b, "enabled": True}
        self._add_stroke(stroke)

    def _add_stroke(self, stroke: dict) -> None:
        p = self.doc.project
        if self.showing_model and self.result is not None and self.shown_model() is not self.result.model:
            # a key pose (or the player's frame) is shown, and strokes shape the rest model
            self._status(f"Stroke not added: strokes shape the rest pose; choose rest on the timeline "
                         f"to draw on the model (the canvas shows {self.pose_name!r})", 10000)
            return
        strokes = stroke_data.get_strokes(p) + [stroke]
        try:
            stroke_data.check(p, strokes)
        except ValueError as exc:
            self._status(f"Stroke not added: {exc}", 8000)
            return
        self.doc.edit(stroke_data.with_strokes(p, strokes), f"Add {stroke['kind']} stroke {stroke['id']}")
        self._schedule_rebuild(0)       # one discrete edit: no need to wait for more

    def finish_curve(self) -> None:
        if len(self.pending_curve) < 2:
            if self.pending_curve:
                self._status("A multiview curve needs drawings in at least two views")
            return
        strokes = stroke_data.get_strokes(self.doc.project)
        stroke = {"id": stroke_data.next_id(strokes), "kind": "curve", "drawings": self.pending_curve,
                  "enabled": True}
        self.pending_curve = []
        self.statusBar().clearMessage()
        self._add_stroke(stroke)

    def _follow_views(self, project) -> None:
        """On every project change (edit, undo, redo): the pending curve's drawings made on an
        input view follow that view's angle, as the strokes drawn on it do."""
        before, self._views = getattr(self, "_views", ()), project.views if project is not None else ()
        if len(before) == len(self._views):
            for i, (a, b) in enumerate(zip(before, self._views)):
                if not stroke_data.same_angle(a.angle_deg, b.angle_deg):
                    stroke_data.follow_angle(self.pending_curve, i, a, b.angle_deg)

    def cancel_stroke(self) -> None:
        self.canvas.cancel_live()
        if self.pending_curve:
            self.pending_curve = []
            self.statusBar().clearMessage()
            self._show_strokes()

    def _stroke_enabled(self, sid: str, on: bool) -> None:
        p = self.doc.project
        strokes = stroke_data.get_strokes(p)
        for s in strokes:
            if str(s.get("id")) == sid:
                s["enabled"] = on
        self.doc.edit(stroke_data.with_strokes(p, strokes), f"{'Enable' if on else 'Disable'} stroke {sid}")
        self._schedule_rebuild(0)

    def _strokes_one_side(self, ids, one_side: bool) -> None:
        """Apply strokes to their own side only ("mirror": false) or mirrored again (the default)."""
        p = self.doc.project
        strokes = stroke_data.get_strokes(p)
        for s in strokes:
            if str(s.get("id")) in ids:
                s.pop("mirror", None)
                if one_side:
                    s["mirror"] = False
        names = ", ".join(ids)
        self.doc.edit(stroke_data.with_strokes(p, strokes),
                      f"Apply {names} to one side only" if one_side else f"Mirror {names}")
        self._schedule_rebuild(0)

    def _show_strokes(self) -> None:
        """The canvas's strokes and pending curve as they are now, and the actions they enable."""
        self.canvas.set_strokes(self._canvas_strokes())
        self._update_stroke_actions()

    def _update_stroke_actions(self) -> None:
        """Delete Stroke with strokes selected, Finish Curve with a curve's drawings pending."""
        has = self.doc.project is not None
        self.act_delete.setEnabled(has and bool(self.selected_strokes))
        self.act_finish_curve.setEnabled(has and bool(self.pending_curve))

    def _stroke_visibility(self, sid: str, shown: bool) -> None:
        (self.hidden_strokes.discard if shown else self.hidden_strokes.add)(sid)
        self._show_strokes()

    def _stroke_selection(self, ids) -> None:
        self.selected_strokes = set(ids)
        self._show_strokes()

    def _stroke_activated(self, sid: str) -> None:
        for s in stroke_data.get_strokes(self.doc.project):
            if str(s.get("id")) == sid and stroke_data.drawings_of(s):
                d = stroke_data.drawings_of(s)[0]
                frame, angle = d.get("frame_of_view", 0), float(d["angle_deg"])
                views = self.doc.project.views
                if frame < len(views) and stroke_data.same_angle(views[frame].angle_deg, angle) and frame != 0:
                    self.show_input_view(frame)
                else:
                    self.set_model_angle(angle)
                return

    def _erase_at(self, x: float, y: float) -> None:
        """The pen's eraser end over the canvas: the stroke under it is deleted (one undo step)."""
        sid = self.canvas.stroke_at(QPointF(x, y))
        if sid is not None:
            self.delete_strokes([sid])

    def delete_selected_strokes(self) -> None:
        self.delete_strokes(self.strokes_panel.selected_ids())

    def delete_strokes(self, ids) -> None:
        p = self.doc.project
        if p is None or not ids:
            return
        ids = set(ids)
        strokes = [s for s in stroke_data.get_strokes(p) if str(s.get("id")) not in ids]
        self.selected_strokes -= ids
        self.doc.edit(stroke_data.with_strokes(p, strokes), f"Delete {len(ids)} stroke(s)")
        self._schedule_rebuild(0)
