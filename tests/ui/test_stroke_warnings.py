"""The stroke list shows the rebuild's warnings about a stroke, and the energy strokes minimise is
a project setting chosen under the list, as an undoable edit."""
from PySide6.QtCore import Qt

from tests.ui.conftest import wait_settled
from toonstudio.refinement.apply import pick_surface_point
from toonstudio.refinement.strokes import refine_settings_of
from toonstudio.ui.strokes_panel import COL_RESIDUAL, WARNING_COLOR


def test_a_stroke_undone_by_a_later_one_is_marked_in_the_stroke_list(opened, qtbot):
    """Added one at a time, as the stroke tools do: the second rebuild solves only the second
    stroke, and its report step still finds that it undid the first."""
    w = opened
    f = w.result.model.views[0].frame
    _, _, _, xyz = pick_surface_point(w.result.model, f, (f.axis_x, 300.0))
    out = xyz + [0.0, -12.0 / f.scale, 0.0]                      # 12 px forward
    w._add_stroke({"id": "s1", "kind": "point3d", "source": xyz.tolist(), "target": out.tolist()})
    wait_settled(qtbot, w)
    w._add_stroke({"id": "s2", "kind": "point3d", "source": out.tolist(), "target": xyz.tolist()})
    qtbot.waitUntil(lambda: "views" in w.result.report and len(w.result.report["strokes"]) == 2, timeout=60_000)
    assert w.result.report.get("strokes_reused") == 1
    first, second = (w.strokes_panel.tree.topLevelItem(k) for k in (0, 1))
    assert first.foreground(COL_RESIDUAL).color() == WARNING_COLOR
    assert "s1: a later stroke conflicts" in first.toolTip(COL_RESIDUAL) == first.toolTip(0)
    final = {r["id"]: r for r in w.result.report["strokes"]}["s1"]["final_residual_px"]
    assert final > 10.0 and first.text(COL_RESIDUAL) == f"{final:.2f} px"   # where the model is now
    assert second.foreground(COL_RESIDUAL).color() != WARNING_COLOR and not second.toolTip(0)


def test_the_stroke_energy_is_chosen_under_the_list_and_undone(opened, qtbot):
    w = opened
    combo = w.strokes_panel.energy
    assert combo.currentData() == refine_settings_of(w.doc.project).energy == "thin_plate"
    steps = w.doc.undo_stack.count()
    combo.setFocus()
    qtbot.keyClick(combo, Qt.Key.Key_End)                        # the last choice: minimal
    assert refine_settings_of(w.doc.project).energy == "minimal"
    assert w.doc.undo_stack.count() == steps + 1
    qtbot.keyClick(w, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)
    assert refine_settings_of(w.doc.project).energy == "thin_plate"
    assert combo.currentData() == "thin_plate"
    wait_settled(qtbot, w)


def test_arrow_keys_in_the_stroke_list_move_in_the_list_and_its_columns_show_their_text(opened, qtbot):
    from toonstudio.ui.strokes_panel import COL_WHERE

    w = opened
    w.set_model_angle(90.0)
    f = w.result.model.views[0].frame
    for sid, row in (("a", 280.0), ("b", 320.0)):
        w._add_stroke({"id": sid, "kind": "contour", "angle_deg": 90.0, "frame_of_view": 0,
                       "points": [[f.axis_x + 60.0, row], [f.axis_x + 62.0, row + 20.0]]})
    tree = w.strokes_panel.tree
    qtbot.waitUntil(lambda: tree.topLevelItemCount() == 2)
    tree.setFocus()
    tree.setCurrentItem(tree.topLevelItem(0))
    for key in (Qt.Key.Key_Right, Qt.Key.Key_Right, Qt.Key.Key_Left, Qt.Key.Key_Down):
        qtbot.keyClick(tree, key)
        assert w.model_angle == 90.0                              # the model did not turn
    assert tree.currentItem() is tree.topLevelItem(1)             # Down went down the list
    where = tree.topLevelItem(0).text(COL_WHERE)
    assert tree.columnWidth(COL_WHERE) >= tree.fontMetrics().horizontalAdvance(where)
    qtbot.keyClick(w.canvas, Qt.Key.Key_Right)                    # elsewhere Right still turns it
    assert w.model_angle != 90.0
