"""Key poses in the app (#16.4): the timeline, Register Keyframe (one undo step; Cancel changes
nothing), posing by dragging a part (one undo step a drag) and the in-between player."""
import json
from dataclasses import replace

import numpy as np
import pytest
from PIL import Image
from PySide6.QtCore import QPoint, QPointF, Qt
from PySide6.QtWidgets import QPushButton

from toonstudio.animation.register import PosedMasks
from toonstudio.animation.rig import Pose, part_transforms
from toonstudio.render.model_views import camera_for
from toonstudio.ui.pose_tools import part_at

from tests.ui.conftest import MODEL_TIMEOUT_MS, _open, undo, wait_settled

ARM = "part_h08_left"          # the sample's left arm: a joint on the torso (the rig's root)


def _keyframe(w, tmp_path, rotation=(0.0, -40.0, 0.0)) -> str:
    """A drawing of the sample with its left arm turned, black on white in view 1's frame at 0 degrees."""
    rig, _ = w.rig_and_poses()
    v = w.result.model.views[0]
    mask = PosedMasks(w.result.model, rig).mask(Pose({ARM: rotation}), v.frame, v.width, v.height)
    path = tmp_path / "key.png"
    Image.fromarray(np.where(mask, 0, 255).astype(np.uint8)).save(path)
    return str(path)


def _with_poses(w, poses: dict) -> None:
    p = w.doc.project
    w.doc.edit(replace(p, extra={**p.extra, "poses": poses}), "poses")


def test_the_timeline_lists_the_projects_poses_rest_first(make_window, sample_copy, qtbot):
    doc = json.loads(sample_copy.read_text())
    doc["poses"] = {"wave": {"rotations_deg": {ARM: [0, -60, 0]}}, "step": {"rotations_deg": {}}}
    sample_copy.write_text(json.dumps(doc))
    w = _open(make_window(), sample_copy, qtbot)
    timeline = w.animation_panel.timeline
    assert [timeline.item(i).text() for i in range(timeline.count())] == ["rest", "wave", "step"]
    assert w.animation_panel.selected_names() == ["rest"]
    item = timeline.item(1)
    qtbot.mouseClick(timeline.viewport(), Qt.MouseButton.LeftButton, pos=timeline.visualItemRect(item).center())
    assert w.pose_name == "wave" and w.showing_model
    wait_settled(qtbot, w)
    assert w._last_canvas.model is w.shown_model() is not w.result.model     # the posed model on screen
    undo(qtbot, w)                      # nothing to undo: the poses came with the file
    assert w.animation_panel.names() == ["rest", "wave", "step"]


def _drag(qtbot, canvas, a, b) -> None:
    pa, pb = (canvas.to_widget(QPointF(*p)).toPoint() for p in (a, b))
    qtbot.mousePress(canvas, Qt.MouseButton.LeftButton, pos=pa)
    for t in np.linspace(0, 1, 6)[1:]:
        qtbot.mouseMove(canvas, QPoint(round(pa.x() + t * (pb.x() - pa.x())), round(pa.y() + t * (pb.y() - pa.y()))))
    qtbot.mouseRelease(canvas, Qt.MouseButton.LeftButton, pos=pb)


def test_dragging_a_part_turns_its_joint_and_undo_takes_it_back(opened, qtbot):
    w = opened
    w.show_model_view()
    w.set_tool("pose")
    wait_settled(qtbot, w)
    rig, _ = w.rig_and_poses()
    model, camera = w.result.model, camera_for(w.result.model, 0.0, 0)
    arm = next(p for p in model.parts if p.name == ARM)
    s = arm.surface
    pts = s.evaluate_grid(np.linspace(*s.domain_u, 24), np.linspace(*s.domain_v, 24)).reshape(-1, 3)
    pivot = camera.project(rig.joint(ARM).pivot)[0]
    xy = camera.project(pts)
    order = np.argsort(-np.hypot(*(xy - pivot).T))          # the arm's far end first
    start = next(xy[i] for i in order if part_at(model, camera, xy[i]) == ARM)
    turn = np.radians(-30.0)                                 # up, on the screen (rows go down)
    c, s_ = np.cos(turn), np.sin(turn)
    end = pivot + np.array([[c, -s_], [s_, c]]) @ (start - pivot)
    before, steps, result = w.doc.project, w.doc.undo_stack.count(), w.result
    _drag(qtbot, w.canvas, start, end)
    assert not w.rebuilding, "a pose's edit needs no rebuild"
    assert w.doc.undo_stack.count() == steps + 1, "one drag, one undo step"
    poses = w.doc.project.extra["poses"]
    assert list(poses) == ["pose_1"] and w.pose_name == "pose_1" and "rig" in w.doc.project.extra
    _, stored = w.rig_and_poses()
    T = part_transforms(rig, stored["pose_1"])[ARM]
    tip = camera.project(T[:3, :3] @ arm.surface.control_points.reshape(-1, 3).mean(0) + T[:3, 3])[0]
    rest_tip = camera.project(arm.surface.control_points.reshape(-1, 3).mean(0))[0]
    swept = np.degrees(np.arctan2(*(tip - pivot)[::-1]) - np.arctan2(*(rest_tip - pivot)[::-1]))
    assert swept == pytest.approx(-30.0, abs=1.0), "the arm follows the cursor about its pivot"
    wait_settled(qtbot, w)
    assert w._last_canvas.model is w.shown_model() is not w.result.model and w.result is result
    undo(qtbot, w)
    assert "poses" not in w.doc.project.extra and w.doc.project is before
    assert w.animation_panel.names() == ["rest"] and w.pose_name == "rest"


def test_cancelled_registration_changes_nothing(opened, qtbot, tmp_path):
    w = opened
    path = _keyframe(w, tmp_path)
    before, steps = w.doc.project, w.doc.undo_stack.count()
    assert w.register_keyframe(path, 0.0, "wave")
    dialog = w.register_dialog
    assert dialog.isVisible() and dialog.objectName() == "registerProgress"
    dialog.findChild(QPushButton).click()                   # Cancel
    qtbot.waitUntil(lambda: w.register_job is None, timeout=MODEL_TIMEOUT_MS)
    assert w.doc.project is before and w.doc.undo_stack.count() == steps
    assert "cancelled" in w.statusBar().currentMessage()


def test_a_bad_name_or_drawing_is_refused(opened, qtbot, tmp_path):
    w = opened
    assert not w.register_keyframe(_keyframe(w, tmp_path), 0.0, "rest")
    w.error_dialog.close()
    assert w.register_keyframe(str(tmp_path / "missing.png"), 0.0, "wave")
    qtbot.waitUntil(lambda: w.register_job is None, timeout=MODEL_TIMEOUT_MS)
    assert "missing.png" in w.error_dialog.text() and "poses" not in w.doc.project.extra


@pytest.mark.slow
def test_registering_a_keyframe_adds_its_pose_as_one_undo_step(opened, qtbot, tmp_path):
    w = opened
    path = _keyframe(w, tmp_path)
    steps = w.doc.undo_stack.count()
    assert w.register_keyframe(path, 0.0, "wave")
    qtbot.waitUntil(lambda: w.register_job is None, timeout=MODEL_TIMEOUT_MS)
    assert w.doc.undo_stack.count() == steps + 1
    stored = w.doc.project.extra["poses"]["wave"]
    assert stored["rotations_deg"][ARM][1] == pytest.approx(-40.0, abs=3.0)
    assert stored["keyframes"][0]["iou"] > 0.97
    assert w.animation_panel.names() == ["rest", "wave"] and w.pose_name == "wave"
    assert w.doc.undo_stack.undoText() == "Register key pose wave"
    w.act_undo.trigger()
    assert "poses" not in w.doc.project.extra and w.animation_panel.names() == ["rest"]


def test_the_player_shows_frames_that_change_over_time(opened, qtbot):
    w = opened
    _with_poses(w, {"wave": Pose({ARM: (0.0, -90.0, 0.0)}).to_dict()})
    w.choose_pose("wave")
    wait_settled(qtbot, w)
    shown = []
    w.canvasRendered.connect(lambda out: shown.append(out.model))
    qtbot.mouseClick(w.animation_panel.play_button, Qt.MouseButton.LeftButton)
    assert w.animation_panel.play_button.text() == "Pause" and w._play_timer.isActive()
    qtbot.waitUntil(lambda: len({id(m) for m in shown}) >= 3, timeout=10_000)
    frames = w._playing[1].models
    assert all(any(m is f for f in frames) for m in shown), "the player's in-betweens are what the canvas shows"
    qtbot.mouseClick(w.animation_panel.play_button, Qt.MouseButton.LeftButton)   # pause
    assert not w._play_timer.isActive() and w.animation_panel.play_button.text() == "Play"
    paused = w.shown_model()
    qtbot.wait(200)
    assert w.shown_model() is paused
    w.choose_pose("rest")
    assert w.shown_model() is w.result.model


def test_the_player_pauses_on_an_input_view_and_strokes_wait_for_the_rest_pose(opened, qtbot):
    """A stroke drawn over a key pose was checked against the rest model (and skipped as far from
    any outline); the player went on playing behind a drawing."""
    w = opened
    _with_poses(w, {"wave": Pose({ARM: (0.0, -90.0, 0.0)}).to_dict()})
    w.choose_pose("wave")
    wait_settled(qtbot, w)
    steps = w.doc.undo_stack.count()
    w._add_stroke({"id": "s9", "kind": "point", "angle_deg": w.model_angle, "frame_of_view": 0,
                   "from": [250.0, 200.0], "to": [255.0, 200.0], "enabled": True})
    assert w.doc.undo_stack.count() == steps and "strokes shape the rest pose" in w.statusBar().currentMessage()
    qtbot.mouseClick(w.animation_panel.play_button, Qt.MouseButton.LeftButton)
    assert w._play_timer.isActive()
    qtbot.keyClick(w.canvas, Qt.Key.Key_2)
    assert not w._play_timer.isActive() and w.animation_panel.play_button.text() == "Play"


def test_redoing_a_new_key_pose_shows_it_again(opened, qtbot):
    """Redo brought a pose back into the project but left rest chosen: it looked like nothing."""
    w = opened
    _with_poses(w, {"wave": Pose({ARM: (0.0, -90.0, 0.0)}).to_dict()})
    assert w.pose_name == "wave"                           # made by an edit: shown
    w.doc.undo_stack.undo()
    assert w.pose_name == "rest"
    w.doc.undo_stack.redo()
    assert w.pose_name == "wave" and w.animation_panel.selected_names() == ["wave"]
