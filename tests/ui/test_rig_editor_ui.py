"""The rig's joint editor in the Animation panel (#16.1): moving a pivot, re-parenting (a cycle
refused), locking an axis and setting a limit are each one undo step of the project's `rig`,
checked as the project reader checks it, and posing honours a locked axis and a limit."""
from dataclasses import replace

import numpy as np
import pytest
from PySide6.QtCore import Qt

from toonstudio.animation.rig import Pose, Rig, RigError, edited_rig
from toonstudio.render.model_views import camera_for
from toonstudio.ui.pose_tools import turned

from tests.ui.conftest import type_value, undo, wait_settled

ARM = "part_h08_left"          # the sample's left arm: a joint on the torso (the rig's root)


def _editor(w, part=ARM):
    editor = w.animation_panel.joint_editor
    assert editor.isEnabled()
    editor.joint.setCurrentText(part)
    assert editor.current() == part
    return editor


def _stored(w) -> Rig:
    return Rig.from_dict(w.doc.project.extra["rig"])


def test_moving_a_pivot_is_one_undo_step(opened, qtbot):
    w = opened
    editor = _editor(w)
    built = w.rig_and_poses()[0].joint(ARM).pivot
    before, steps = w.doc.project, w.doc.undo_stack.count()
    type_value(qtbot, editor.pivot[0], f"{built[0] + 0.05:.3f}")
    assert w.doc.undo_stack.count() == steps + 1
    assert _stored(w).joint(ARM).pivot[0] == pytest.approx(built[0] + 0.05, abs=1e-3)
    assert _stored(w).joint(ARM).pivot[1:] == pytest.approx(built[1:], abs=1e-3)
    assert w.doc.undo_stack.undoText() == f"Move the pivot of joint {ARM}"
    assert not w.rebuilding, "a rig's edit needs no rebuild"
    undo(qtbot, w)
    assert w.doc.project is before and "rig" not in w.doc.project.extra
    assert editor.pivot[0].value() == pytest.approx(built[0], abs=1e-3), "the field follows the undo"


def test_re_parenting_and_a_cycle_refused(opened, qtbot):
    w = opened
    rig = w.rig_and_poses()[0]
    other = next(j.part for j in rig.joints if j.part != ARM and j.parent == rig.root)
    editor = _editor(w)
    steps = w.doc.undo_stack.count()
    assert w.edit_joint(ARM, "parent", other)
    assert _stored(w).joint(ARM).parent == other and w.doc.undo_stack.count() == steps + 1
    assert w.rig_and_poses()[0].joint(ARM).parent == other
    # the other part may not now hang from the arm: the arm hangs from it
    editor.joint.setCurrentText(other)
    combo = editor.parent_part
    combo.setCurrentText(ARM)
    combo.activated.emit(combo.currentIndex())
    assert w.doc.undo_stack.count() == steps + 1, "a cycle is refused"
    message = w.statusBar().currentMessage()
    assert "cycle" in message and ARM in message
    assert combo.currentText() == rig.root, "the combo box shows the parent kept"
    undo(qtbot, w)
    assert "rig" not in w.doc.project.extra and w.rig_and_poses()[0].joint(ARM).parent == rig.root


def test_a_cycle_through_the_library_is_refused():
    rig = Rig("body", (Rig.from_dict({"root": "body", "joints": [
        {"part": "arm", "parent": "body", "pivot": [0, 0, 0]},
        {"part": "hand", "parent": "arm", "pivot": [0, 0, 1]}]}).joints))
    with pytest.raises(RigError, match="cycle"):
        edited_rig(rig, "arm", parent="hand")
    with pytest.raises(RigError, match="cycle"):
        edited_rig(rig, "arm", parent="arm")
    with pytest.raises(RigError, match=r"limits_deg\[1\]"):
        edited_rig(rig, "arm", limits_deg=[[-10, 10], [20, 10], [0, 0]])
    moved = edited_rig(Rig.from_dict({"root": "body", "joints": [
        {"part": "arm", "parent": "body", "pivot": [0, 0, 0]},
        {"part": "leg", "parent": "body", "pivot": [0, 0, 0]}]}), "arm", parent="leg")
    assert [j.part for j in moved.joints] == ["leg", "arm"], "parents first, as the reader asks"


def _drag_turn(w, degrees: float) -> Pose:
    """The pose the pose tool makes of rest by a drag that sweeps `degrees` about the arm's pivot
    on the Model tab at angle 0."""
    rig, _ = w.rig_and_poses()
    camera = camera_for(w.result.model, 0.0, 0)
    pivot = camera.project(rig.joint(ARM).pivot)[0]
    start = pivot + np.array([40.0, 0.0])
    t = np.radians(degrees)
    end = pivot + 40.0 * np.array([np.cos(t), np.sin(t)])
    return turned(rig, Pose(), ARM, camera, start, end)


def test_locking_an_axis_and_setting_a_limit_are_honoured_by_posing(opened, qtbot):
    w = opened
    free = _drag_turn(w, -30.0).rotation(ARM)
    k = int(np.argmax(np.abs(free)))                  # the axis the drag turns about (the line of sight)
    assert abs(free[k]) == pytest.approx(30.0, abs=1.0)
    editor = _editor(w)
    before, steps = w.doc.project, w.doc.undo_stack.count()
    qtbot.mouseClick(editor.lock[k], Qt.MouseButton.LeftButton)
    assert w.doc.undo_stack.count() == steps + 1
    assert _stored(w).joint(ARM).limits_deg[k] == (0.0, 0.0)
    assert not editor.lo[k].isEnabled() and not editor.hi[k].isEnabled()
    assert w.doc.undo_stack.undoText() == f"Lock {'xyz'[k]} of joint {ARM}"
    assert _drag_turn(w, -30.0).rotation(ARM)[k] == 0.0, "a locked axis does not turn"
    undo(qtbot, w)
    assert w.doc.project is before and not editor.lock[k].isChecked()
    # a limit of 10 degrees on that axis
    side = editor.hi[k] if free[k] > 0 else editor.lo[k]
    type_value(qtbot, side, "10" if free[k] > 0 else "-10")
    assert w.doc.undo_stack.count() == steps + 1
    assert _stored(w).joint(ARM).limits_deg[k] == ((-150.0, 10.0) if free[k] > 0 else (-10.0, 150.0))
    assert abs(_drag_turn(w, -30.0).rotation(ARM)[k]) == pytest.approx(10.0), "clipped to the limit"
    undo(qtbot, w)
    assert w.doc.project is before


def test_a_limit_a_key_pose_breaks_is_refused(opened, qtbot):
    w = opened
    p = w.doc.project
    w.doc.edit(replace(p, extra={**p.extra, "poses": {"wave": Pose({ARM: (0.0, -40.0, 0.0)}).to_dict()}}), "poses")
    steps = w.doc.undo_stack.count()
    editor = _editor(w)
    qtbot.mouseClick(editor.lock[1], Qt.MouseButton.LeftButton)
    assert w.doc.undo_stack.count() == steps and "rig" not in w.doc.project.extra
    assert "poses.wave" in w.statusBar().currentMessage()
    assert not editor.lock[1].isChecked(), "the box shows the limits kept"


def test_the_rig_follows_a_rebuild_after_its_frame(opened, qtbot, monkeypatch):
    """A rebuilt model's canvas frame comes first, and is painted, the joint editor's rig (25 to
    50 ms of the UI thread for spot) after it: the rig does not take the cores from the render the
    artist waits for, nor hold back the frame's paint."""
    w = opened
    events = []
    w.canvasRendered.connect(lambda out: events.append(("frame", out.model)))
    w.canvas.painted.connect(lambda: events.append(("paint", None)))
    refresh = w._refresh_rig
    monkeypatch.setattr(w, "_refresh_rig", lambda *a: (events.append(("rig", w.result.model)), refresh(*a)))
    w._edit_view(2, "axis_x", w.doc.project.views[2].axis_x + 0.75)
    wait_settled(qtbot, w)
    new = w.result.model
    assert ("frame", new) in events and ("rig", new) in events
    frame, rig = events.index(("frame", new)), events.index(("rig", new))
    assert frame < rig and any(e[0] == "paint" for e in events[frame:rig])
    assert _editor(w).isEnabled()


def test_the_joint_editor_fits_under_the_canvas_of_a_1280_by_800_window(opened, qtbot):
    w = opened
    w.resize(1280, 800)
    qtbot.waitUntil(lambda: w.width() == 1280)
    qtbot.wait(50)                                 # the docks' layouts settle
    scroll = w.animation_panel.findChild(object, "jointEditorScroll")
    assert scroll.horizontalScrollBar().maximum() == 0, "nothing to scroll to"
    editor = w.animation_panel.joint_editor
    for spin in (*editor.pivot, *editor.lo, *editor.hi):
        assert spin.visibleRegion().boundingRect().size() == spin.size(), spin.objectName()
