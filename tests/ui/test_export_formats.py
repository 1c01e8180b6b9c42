"""The Export dialog writes every model format the command does, with the mesh options, and asks
before it replaces a file."""
import struct

import pytest
from PySide6.QtCore import Qt
from PySide6.QtWidgets import QDialogButtonBox


def test_the_dialog_exports_nurbs_and_meshes_and_asks_before_replacing(opened, qtbot, tmp_path):
    rhino3dm = pytest.importorskip("rhino3dm")
    w = opened
    qtbot.keyClick(w.canvas, Qt.Key.Key_E, Qt.KeyboardModifier.ControlModifier)
    dlg = w.export_window
    kinds = [dlg.kind.itemData(i) for i in range(dlg.kind.count())]
    assert {"3dm", "step", "iges", "glb", "obj", "stl", "json"} <= set(kinds)
    export = dlg.findChild(QDialogButtonBox).button(QDialogButtonBox.StandardButton.Ok)

    dlg.kind.setCurrentIndex(kinds.index("stl"))
    assert dlg.tolerance.isEnabled() and dlg.up.isEnabled() and dlg.up.currentText() == "z"
    dlg.tolerance.setValue(1.0)
    dlg.path.setText(str(tmp_path / "m.stl"))
    with qtbot.waitSignal(w.exported, timeout=60_000):
        qtbot.mouseClick(export, Qt.MouseButton.LeftButton)
    coarse = struct.unpack_from("<I", (tmp_path / "m.stl").read_bytes(), 80)[0]

    w.export_dialog()
    dlg = w.export_window
    qtbot.waitUntil(dlg.isVisible)
    dlg.kind.setCurrentIndex(kinds.index("stl"))
    dlg.tolerance.setValue(0.1)
    dlg.path.setText(str(tmp_path / "m.stl"))
    export = dlg.findChild(QDialogButtonBox).button(QDialogButtonBox.StandardButton.Ok)
    with qtbot.assertNotEmitted(dlg.exportChosen):
        qtbot.mouseClick(export, Qt.MouseButton.LeftButton)
    assert dlg.isVisible() and "press Export again to replace it" in dlg.problem.text()
    with qtbot.waitSignal(w.exported, timeout=60_000):
        qtbot.mouseClick(export, Qt.MouseButton.LeftButton)
    fine = struct.unpack_from("<I", (tmp_path / "m.stl").read_bytes(), 80)[0]
    assert fine > 2 * coarse, "a tenth of the tolerance: many more triangles"

    with qtbot.waitSignal(w.exported, timeout=60_000):
        w.export("3dm", tmp_path / "m.3dm")
    doc = rhino3dm.File3dm.Read(str(tmp_path / "m.3dm"))
    assert sorted(o.Attributes.Name for o in doc.Objects) == sorted(p.name for p in w.result.model.parts)
