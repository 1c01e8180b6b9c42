"""Key poses in the app (issue 16, item 4): the timeline's pose shown on the Model tab, posing by
dragging a part, registering a keyframe drawing in the background, and the in-between player.
A mixin of MainWindow (ui/main_window.py), like StrokeTools; the widgets are ui/animation_panel.py.

Every change is one undo step through `Document.edit`: a drag turns the joint of the part under
the cursor about the line of sight (a drag on `rest` makes a new key pose), a registration adds
the pose it found. The Model tab shows `shown_model()`: the rest model posed by the chosen key,
or the player's frame.
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import replace

import numpy as np
from PySide6.QtCore import QTimer
from scipy.spatial.transform import Rotation

from toonstudio.animation.frames import animate
from toonstudio.animation.register import load_keyframe, register
from toonstudio.animation.rig import (REST, Pose, Rig, RigError, Skin, check_pose, edited_rig, keyframe_entry,
                                      part_transforms, posed_model, rig_and_poses, with_pose)
from toonstudio.io.project import PART_NAME
from toonstudio.render.model_views import camera_for
from toonstudio.ui.auto_align import BackgroundJob, progress_dialog
from toonstudio.ui.document import same_project
from toonstudio.ui.scheduling import for_artist

FPS = 25
#: in-between frames from one key to the next (one second)
SEGMENT_FRAMES = 25
#: a press this near (pixels of the frame) to a part's surface picks it
PICK_PX = 8.0


def part_at(model, camera, xy, radius_px: float = PICK_PX) -> str | None:
    """The part under frame pixel xy: of the surface samples within radius_px of it, the nearest
    to the viewer's (None when no part is that near)."""
    best = (math.inf, None)
    for part in model.parts:
        s = part.surface
        pts = s.evaluate_grid(np.linspace(*s.domain_u, 48), np.linspace(*s.domain_v, 48)).reshape(-1, 3)
        near = np.hypot(*(camera.project(pts) - xy).T) <= radius_px
        if near.any():
            best = min(best, (float(camera.depth(pts[near]).min()), part.name), key=lambda b: b[0])
    return best[1]


def turned(rig: Rig, pose: Pose, part: str, camera, start, end) -> Pose:
    """`pose` with the joint of `part` turned about the camera's line of sight by the angle the
    drag start -> end (frame pixels) sweeps about the joint's pivot as the pose places it. The
    turn is about the world's view direction, made a turn in the parent's frame (R' = Rp^-1 Rv
    Rp R), its Euler angles clipped to the joint's limits."""
    joint = rig.joint(part)
    T = part_transforms(rig, pose)
    parent = T[joint.parent]
    pivot = camera.project(parent[:3, :3] @ np.asarray(joint.pivot) + parent[:3, 3])[0]
    (ax, ay), (bx, by) = np.subtract(start, pivot), np.subtract(end, pivot)
    # image rows go down, so an angle by atan2 in the image turns the right way about the view direction
    sweep = math.atan2(by, bx) - math.atan2(ay, ax)
    Rp = Rotation.from_matrix(parent[:3, :3])
    R = Rp.inv() * Rotation.from_rotvec(sweep * camera.view_direction) * Rp * \
        Rotation.from_euler("xyz", pose.rotation(part), degrees=True)
    lo, hi = np.array(joint.limits_deg).T
    angles = np.clip(R.as_euler("xyz", degrees=True), lo, hi)
    return replace(pose, rotations_deg={**pose.rotations_deg, part: tuple(round(float(a), 4) for a in angles)},
                   residual=None)


class PoseTools:
    """MainWindow's key poses: the timeline's choice, drags, registration and the player."""

    def _setup_poses(self) -> None:
        """State and wiring (after the widgets and actions are made)."""
        self.pose_name = "rest"
        self._poses_seen = (None, ["rest"])         # (the project's file, its pose names) last shown
        self.register_job = self.register_dialog = None
        self._rigged = (None, None, None)            # (model, project's rig and poses as JSON, (rig, poses))
        self._posed = (None, None)                   # ((model, rig, pose) JSON key, the posed model)
        self._orbit_model = None                     # the key pose's model the orbit preview was asked for
        self._playing = None                         # (key names, Animation, start time) once played
        self._play_frame = None                      # the player's frame shown, or None
        self._play_k = 0                             # and its number
        self._play_timer = QTimer(self)
        self._play_timer.setInterval(round(1000 / FPS))
        self._play_timer.timeout.connect(self._next_frame)
        panel = self.animation_panel
        panel.poseChosen.connect(self.choose_pose)
        panel.registerRequested.connect(self.register_keyframe_dialog)
        panel.playToggled.connect(self.play)
        panel.joint_editor.jointEdited.connect(self.edit_joint)
        self.doc.changed.connect(self._refresh_poses)
        self.resultShown.connect(lambda _: self._after_frame("rig", self._refresh_rig))   # 25-50 ms for spot
        self.doc.changed.connect(lambda _: self.stop_playing())      # its frames are of the project before

    # ---- the rig and the poses -------------------------------------------------------------
    def rig_and_poses(self):
        """(rig, poses) of the project for the model built (the rig built from it while the project
        has none), made once per model and rig; RigError when they do not fit."""
        r, p = self.result, self.doc.project
        if r is None or p is None:
            raise RigError("rig", "the model is not built yet")
        key = json.dumps([p.extra.get("rig"), p.extra.get("poses")], sort_keys=True)
        model, known, made = self._rigged
        if model is not r.model or known != key:
            made = rig_and_poses(p.extra, r.model, build=True)
            self._rigged = (r.model, key, made)
        return made

    def _refresh_poses(self, project=None) -> None:
        names = ["rest", *((self.doc.project.extra.get("poses") or {}) if self.doc.project else {})]
        seen, self._poses_seen = self._poses_seen, (self.doc.path, names)
        added = [n for n in names if n not in seen[1]] if seen[0] == self.doc.path else []
        if len(added) == 1:                         # an edit (or its redo) made it: show it
            self.pose_name = added[0]
            if self.showing_model:
                self._refresh_canvas()
        elif self.pose_name not in names:
            self.pose_name = "rest"
        self.animation_panel.set_poses(names, self.pose_name)
        self._refresh_rig()
        self._refresh_orbit()

    def _refresh_rig(self, part: str | None = None) -> None:
        """The joint editor shows the project's rig (as built, while the project has none)."""
        try:
            rig = self.rig_and_poses()[0]
        except RigError:
            rig = None
        self.animation_panel.joint_editor.set_rig(rig, part)

    def edit_joint(self, part: str, what: str, value) -> bool:
        """One undo step setting the joint of `part`'s `what` ("pivot", "parent" or "limits_deg") to
        `value`, checked as the project reader checks a rig (a parent that would make a cycle, limits
        out of order, a key pose outside the new limits are refused, saying why). Returns whether
        the rig changed."""
        self.stop_playing()
        labels = {"pivot": "Move the pivot of", "parent": "Re-parent", "limits_deg": "Set the limits of"}
        try:
            rig, poses = self.rig_and_poses()
            new = edited_rig(rig, part, **{what: value})
            new.check_model(self.result.model)
            for name, pose in poses.items():
                check_pose(new, pose, f"poses.{name}")
        except RigError as exc:
            self._status(f"Cannot change the joint of {part}: {for_artist(str(exc))}", 10000)
            self._refresh_rig(part)                    # the fields back as the rig is
            return False
        if what == "limits_deg":
            old = rig.joint(part).limits_deg
            locked = [k for k in range(3) if new.joint(part).limits_deg[k] == (0.0, 0.0) != old[k]]
            if locked:
                labels[what] = f"Lock {'xyz'[locked[0]]} of"
        p = self.doc.project
        changed = self.doc.edit(replace(p, extra={**p.extra, "rig": new.to_dict()}), f"{labels[what]} joint {part}")
        self._refresh_rig(part)
        return changed

    def choose_pose(self, name: str) -> None:
        """Show key pose `name` on the Model tab."""
        self.stop_playing()
        self.pose_name = name
        self.animation_panel.set_poses(self.animation_panel.names(), name)
        self._refresh_orbit()
        if self.showing_model:
            self._refresh_canvas()
        else:
            self.show_model_view()

    def shown_model(self):
        """The model the canvas shows: on the Model tab the player's frame or the chosen key pose's
        model, else the rest model (None before the first build)."""
        if self.result is None or not self.showing_model:
            return None if self.result is None else self.result.model
        return self._play_frame if self._play_frame is not None else self.key_model()

    def key_model(self):
        """The rest model posed by the key chosen on the timeline (made once per model, rig and pose)."""
        if self.result is None or self.pose_name == "rest":
            return None if self.result is None else self.result.model
        try:
            rig, poses = self.rig_and_poses()
        except RigError:
            return self.result.model
        pose = poses.get(self.pose_name, REST)
        key = json.dumps([id(self.result.model), rig.to_dict(), pose.to_dict()])
        if self._posed[0] != key:
            skin = Skin(self.result.model, rig)
            self._posed = (key, posed_model(self.result.model, skin.posed_points(part_transforms(rig, pose))))
        return self._posed[1]

    def _refresh_orbit(self) -> None:
        """The orbit preview shows the chosen key pose: ask for it when that changed."""
        if self.key_model() is not self._orbit_model:
            self._orbit_model = self.key_model()
            self._request_orbit()

    # ---- posing by dragging ----------------------------------------------------------------
    def _pose_dragged(self, start, end) -> None:
        """A drag of the pose tool on the Model tab: one undo step turning the joint of the part
        under its start (ui/canvas.py sends it on release)."""
        self.stop_playing()
        if not self.showing_model or self.result is None:
            self._status("Pose on the Model tab: drag a part to turn it about its joint")
            return
        try:
            rig, poses = self.rig_and_poses()
        except RigError as exc:
            self._status(f"Cannot pose: {for_artist(str(exc))}", 8000)
            return
        model = self.shown_model()
        camera = camera_for(model, self.model_angle, 0)
        part = part_at(model, camera, start)
        if part is None or part == rig.root:
            self._status("Drag a limb or the head: " + ("the root part moves them all"
                                                        if part else "there is no part there"))
            return
        self.animation_panel.joint_editor.set_rig(rig, part)     # the dragged part's joint to edit
        name = self.pose_name if self.pose_name != "rest" else _free_name(poses, "pose")
        pose = turned(rig, poses.get(name, REST), part, camera, start, end)
        p = self.doc.project
        if self.doc.edit(replace(p, extra=with_pose(p.extra, rig, name, pose)), f"Pose {part} in {name}"):
            self.choose_pose(name)

    # ---- registering a keyframe ------------------------------------------------------------
    def register_keyframe_dialog(self) -> None:
        from toonstudio.ui.animation_panel import KeyframeDialog
        if self.result is None:
            self.show_error("No model yet", self.error or "The model is not built yet.")
            return
        names = self.animation_panel.names()
        dialog = self.keyframe_window = KeyframeDialog(self, _free_name(names, "key"), self.model_angle,
                                                       str(self.doc.project.folder))
        dialog.chosen.connect(self.register_keyframe)
        dialog.open()

    def register_keyframe(self, path, angle_deg: float, name: str) -> bool:
        """Register the drawing `path` (drawn in view 1's frame at angle_deg) as key pose `name`, in
        the background under a progress dialog with Cancel; the pose (and the rig, the first
        time) is one undo step. Returns whether it started."""
        p, r = self.doc.project, self.result
        if p is None or r is None or self.register_job is not None:
            return False
        if not PART_NAME.fullmatch(name) or name == "rest":
            self.show_error("Register Keyframe", f"Name the pose with letters, digits, _ and - (not rest), "
                            f"not {name!r}.")
            return False
        model = r.model

        def work(progress):
            rig, _ = rig_and_poses(p.extra, model, build=True)
            key = load_keyframe(path, model.views[0], angle_deg, p.settings.gap_px, [q.name for q in model.parts])
            found = register(model, rig, [key], progress=progress)
            pose = replace(found.pose, extra={"keyframes": [keyframe_entry(path, p.folder, angle_deg, found.ious[0])]})
            return replace(p, extra=with_pose(p.extra, rig, name, pose)), found.residual

        job = self.register_job = BackgroundJob(work, self)
        self.register_dialog = progress_dialog(self, job, "registerProgress", "Register Keyframe",
                                               f"Finding the pose of {name!r} that matches the drawing…")
        job.succeeded.connect(lambda result: self._registered(p, name, *result))
        job.failed.connect(lambda message: self.show_error(
            "Registration failed", f"{for_artist(message)}\n\nThe poses are as they were."))
        job.cancelled.connect(lambda: self._status("Registration cancelled: the poses are as they were", 8000))
        job.finished.connect(self._register_ended)
        job.start()
        return True

    def _registered(self, started, name: str, project, residual: float) -> None:
        if not same_project(self.doc.project, started):
            self.show_error("Registration not applied", "The project changed while the keyframe was being "
                            "registered; register it again.")
            return
        self.doc.edit(project, f"Register key pose {name}")
        self.choose_pose(name)
        self._status(f"Key pose {name!r}: the model matches the drawing at IoU {1 - residual:.3f} "
                     "(Undo takes it back)", 15000)

    def _register_ended(self) -> None:
        self.register_dialog.hide()             # close() would emit canceled
        self.register_dialog.deleteLater()
        self.register_job.deleteLater()
        self.register_job = self.register_dialog = None

    # ---- the player ------------------------------------------------------------------------
    def play(self, on: bool = True) -> None:
        """Play (on) the in-betweens through the keys selected on the timeline (one: from rest to
        it), a second a key, looping, at 25 fps; or pause on the frame shown."""
        if not on:
            self._play_timer.stop()
            self.animation_panel.set_playing(False)
            return
        names = self.animation_panel.selected_names()
        names = names if len(names) > 1 else ["rest", *names] if names and names[0] != "rest" else []
        try:
            rig, poses = self.rig_and_poses()
        except RigError as exc:
            names, why = [], for_artist(str(exc))
        else:
            why = "choose a key pose other than rest (or two or more keys) on the timeline"
        if len(names) < 2:
            self._status(f"Nothing to play: {why}", 8000)
            self.animation_panel.set_playing(False)
            return
        if self._playing is not None and self._playing[0] == names and self._play_frame is not None:
            animation = self._playing[1]                # resume where it paused
            k = self._play_k
        else:
            animation, k = animate(self.result.model, rig, [poses[n] for n in names],
                                   SEGMENT_FRAMES * (len(names) - 1) + 1), 0
        self._playing = (names, animation, time.monotonic() - k / FPS)
        self.animation_panel.set_playing(True)
        if not self.showing_model:
            self.show_model_view()
        self._next_frame()
        self._play_timer.start()

    def _next_frame(self) -> None:
        """The frame due by the clock, once the last one is on screen (frames the renders could not
        keep up with are left out)."""
        if self._frame_due():
            return
        _, animation, start = self._playing
        k = int((time.monotonic() - start) * FPS) % len(animation.models)
        if animation.models[k] is not self._play_frame:
            self._play_frame, self._play_k = animation.models[k], k
            self._refresh_canvas()

    def stop_playing(self) -> None:
        """Back to the chosen key pose."""
        self.play(False)
        self._playing = None
        if self._play_frame is not None:
            self._play_frame = None
            self._refresh_canvas()


def _free_name(taken, stem: str) -> str:
    """stem_1, stem_2, ...: the first not taken."""
    n = 1
    while f"{stem}_{n}" in taken:
        n += 1
    return f"{stem}_{n}"
