"""The Parts panel (issue 12.5): the model's parts with their colours; rename in place, merge and
split through the panel's dialogs, each one undo step that edits the project's part_edits and
rebuilds; undo brings the parts back; the edits are saved with the project."""
import json

from PySide6.QtCore import Qt
from PySide6.QtWidgets import QApplication, QLineEdit

from tests.reconstruction.test_part_edits import BODY, LEFT, RIGHT, write_project
from tests.ui.conftest import undo, wait_settled
from toonstudio.core.model import part_color
from toonstudio.ui.part_tools import with_part_edit
from toonstudio.ui.parts_panel import COL_NAME


def names(w):
    panel = w.parts_panel
    return [panel.tree.topLevelItem(k).text(COL_NAME) for k in range(panel.tree.topLevelItemCount())]


def settle(qtbot, w, expected):
    qtbot.waitUntil(lambda: sorted(names(w)) == sorted(expected), timeout=60_000)
    wait_settled(qtbot, w)


def test_rename_split_merge_and_undo_through_the_parts_panel(window, tmp_path, qtbot):
    w, panel = window, window.parts_panel
    path = write_project(tmp_path)
    assert w.open_project(path)
    settle(qtbot, w, [BODY, LEFT, RIGHT])
    item = panel.tree.topLevelItem(names(w).index(BODY))
    colour = item.icon(COL_NAME).pixmap(14, 14).toImage().pixelColor(7, 7)
    assert abs(colour.redF() - part_color(BODY)[0]) < 0.01 and abs(colour.blueF() - part_color(BODY)[2]) < 0.01
    steps = w.doc.undo_stack.count()

    # rename in place: select, Rename, type the new name, Enter
    panel.select(BODY)
    qtbot.mouseClick(panel.rename_button, Qt.MouseButton.LeftButton)
    editor = QApplication.focusWidget()
    assert isinstance(editor, QLineEdit)
    editor.selectAll()
    qtbot.keyClicks(editor, "torso")
    qtbot.keyClick(editor, Qt.Key.Key_Return)
    settle(qtbot, w, ["torso", LEFT, RIGHT])
    assert w.doc.project.extra["part_edits"] == [{"op": "rename", "part": BODY, "to": "torso"}]

    # a taken name is refused in the panel, with no edit
    panel.select("torso")
    panel.start_rename()
    editor = QApplication.focusWidget()
    editor.selectAll()
    qtbot.keyClicks(editor, LEFT)
    qtbot.keyClick(editor, Qt.Key.Key_Return)
    qtbot.wait(50)
    assert "torso" in names(w) and w.doc.undo_stack.count() == steps + 1 and "is taken" in panel.warnings.text()

    # split at a height through the dialog
    panel.select("torso")
    qtbot.mouseClick(panel.split_button, Qt.MouseButton.LeftButton)
    dlg = panel.dialog
    assert dlg.objectName() == "splitDialog" and dlg.isVisible()
    dlg.setDoubleValue(1.1)
    dlg.accept()
    settle(qtbot, w, ["torso_lower", "torso_upper", LEFT, RIGHT])
    lower = next(p for p in w.result.model.parts if p.name == "torso_lower")
    upper = next(p for p in w.result.model.parts if p.name == "torso_upper")
    assert abs(lower.z_range[1] - 1.1) < 1e-9 and abs(upper.z_range[0] - 1.1) < 1e-9

    # merge the upper piece back into the lower through the dialog
    panel.select("torso_lower")
    qtbot.mouseClick(panel.merge_button, Qt.MouseButton.LeftButton)
    dlg = panel.dialog
    assert dlg.objectName() == "mergeDialog" and dlg.comboBoxItems() == [RIGHT, LEFT, "torso_upper"]  # touching first
    # a leg cannot merge with the other, beside it at the same heights: not offered (the merge was refused)
    assert panel.merge_candidates(RIGHT) == ["torso_lower", "torso_upper"]
    dlg.setTextValue("torso_upper")
    dlg.accept()
    settle(qtbot, w, ["torso_lower", LEFT, RIGHT])
    assert w.doc.undo_stack.count() == steps + 3
    assert [e["op"] for e in w.doc.project.extra["part_edits"]] == ["rename", "split", "merge"]

    # saved with the project
    w.doc.save()
    saved = json.loads(path.read_text())["part_edits"]
    assert saved[1] == {"op": "split", "part": "torso", "height": 1.1}

    # undo, step by step (Ctrl+Z in the window, active again once the dialog has gone)
    w.activateWindow()
    qtbot.waitUntil(lambda: QApplication.activeWindow() is w)
    undo(qtbot, w)
    settle(qtbot, w, ["torso_lower", "torso_upper", LEFT, RIGHT])
    undo(qtbot, w)
    settle(qtbot, w, ["torso", LEFT, RIGHT])
    undo(qtbot, w)
    settle(qtbot, w, [BODY, LEFT, RIGHT])
    assert "part_edits" not in w.doc.project.extra


def test_an_edit_whose_part_is_gone_is_listed_as_a_warning(window, tmp_path, qtbot):
    w = window
    assert w.open_project(write_project(tmp_path, [{"op": "rename", "part": "part_h30", "to": "hat"}]))
    settle(qtbot, w, [BODY, LEFT, RIGHT])
    label = w.parts_panel.warnings
    assert label.isVisibleTo(w.parts_panel) and label.text().startswith("Not applied: part_edits[0] (rename part_h30)")
    assert label.toolTip().startswith("part_edits[0].part: the model has no part 'part_h30'")
    assert "part_edits[0].part" in w.error_label.text()          # among the report's warnings


def test_a_rename_renames_the_part_in_the_rig_and_the_poses_too(tmp_path):
    from toonstudio.io.project import load_project
    project = load_project(write_project(tmp_path))
    rig = {"root": BODY, "joints": [{"part": LEFT, "parent": BODY, "pivot": [0, 0, 0.6]},
                                    {"part": RIGHT, "parent": BODY, "pivot": [0, 0, 0.6]}]}
    poses = {"kick": {"rotations_deg": {LEFT: [10, 0, 0]}, "translation": [0, 0, 0]}}
    project = project.__class__(project.name, project.views, project.folder,
                                dict(project.extra, rig=rig, poses=poses))
    body = with_part_edit(project, {"op": "rename", "part": BODY, "to": "torso"}).extra
    assert body["rig"]["root"] == "torso" and [j["parent"] for j in body["rig"]["joints"]] == ["torso"] * 2
    leg = with_part_edit(project, {"op": "rename", "part": LEFT, "to": "leg"}).extra
    assert leg["rig"]["joints"][0]["part"] == "leg" and leg["poses"]["kick"]["rotations_deg"] == {"leg": [10, 0, 0]}
    assert leg["part_edits"] == [{"op": "rename", "part": LEFT, "to": "leg"}] and project.extra["rig"] == rig
