"""The Regions tool (issue 12.4): on a view's tab the line art's regions are tinted, a click on a
candidate assigns it to a part (asked once, then added to; Shift+click asks again), in the views
that match it too, as one undo step that writes the part drawings beside the project; an
ornament is refused; undo takes the files and the entries back."""
import numpy as np
from PySide6.QtCore import QPointF, Qt
from PySide6.QtWidgets import QInputDialog

from tests.ui.conftest import undo, wait_settled
from toonstudio.reconstruction.images import load_image
from toonstudio.reconstruction.silhouette import silhouette_mask


def _centre(w, view, lateral, z):
    """Widget position of the region of `view` over height z nearest `lateral` (world units)."""
    views, match = w.project_regions()
    rows = [c for c in match.views[view] if c.heights[0] <= z <= c.heights[1]]
    cand = min(rows, key=lambda c: (round(abs(c.lateral - lateral), 2), c.area_px))   # the inner of nested ones
    region = views[view].regions[cand.region]
    mask = views[view].mask(cand.region)
    ys, xs = np.nonzero(mask)
    k = int(np.argmin((xs - region.centroid_px[0]) ** 2 + (ys - region.centroid_px[1]) ** 2))  # a pixel of it
    return cand, w.canvas.to_widget(QPointF(xs[k] + 0.5, ys[k] + 0.5)).toPoint()


def test_the_regions_are_found_without_stalling_the_ui_thread(window, sample_copy, qtbot):
    """#14.7: finding the regions takes 0.25 to 0.75 s; the canvas is drawn at once without them,
    and again with them when they are found."""
    import time
    w = window
    assert w.open_project(sample_copy)
    wait_settled(qtbot, w)
    w.show_input_view(0)
    t = time.perf_counter()
    w.set_tool("regions")
    assert time.perf_counter() - t < 0.2
    assert not w.canvas._layers                                        # not yet
    qtbot.waitUntil(lambda: any(not layer.isNull() for layer in w.canvas._layers), timeout=30_000)


def test_clicks_on_regions_make_parts_in_every_view_and_undo_takes_them_back(window, sample_copy, qtbot, monkeypatch):
    w = window
    assert w.open_project(sample_copy)
    wait_settled(qtbot, w)
    w.show_input_view(0)
    w.set_tool("regions")
    tinted = lambda: any(not layer.isNull() for layer in w.canvas._layers)     # noqa: E731
    qtbot.waitUntil(tinted, timeout=30_000)                            # found in the background
    asked = []

    def ask(parent, title, label, items, current, editable):
        asked.append(list(items))
        return (["arm_left", "legs"][len(asked) - 1], True)

    monkeypatch.setattr(QInputDialog, "getItem", staticmethod(ask))
    steps = w.doc.undo_stack.count()
    folder = sample_copy.parent

    _, at = _centre(w, 0, 0.45, 1.0)
    qtbot.mouseClick(w.canvas, Qt.MouseButton.LeftButton, pos=at)
    p = w.doc.project
    where = [i for i, v in enumerate(p.views) if "arm_left" in v.parts]
    assert len(where) >= 4 and 0 in where and w.doc.undo_stack.count() == steps + 1
    part = silhouette_mask(load_image(folder / p.views[0].parts["arm_left"]))
    assert 2000 < part.sum() < 4000

    # the belly button is an ornament: refused, no undo step, nothing asked
    button, at = _centre(w, 0, 0.0, 1.05)
    assert not button.counted
    qtbot.mouseClick(w.canvas, Qt.MouseButton.LeftButton, pos=at)
    assert w.doc.undo_stack.count() == steps + 1 and len(asked) == 1
    assert "ornament" in w.statusBar().currentMessage()

    # the next click adds to the part; Shift+click asks for another
    _, at = _centre(w, 0, -0.45, 1.0)
    qtbot.mouseClick(w.canvas, Qt.MouseButton.LeftButton, pos=at)
    assert len(asked) == 1 and w.doc.undo_stack.count() == steps + 2
    both = silhouette_mask(load_image(folder / w.doc.project.views[0].parts["arm_left"]))
    assert both.sum() > 1.8 * part.sum()
    _, at = _centre(w, 0, 0.17, 0.4)
    qtbot.mouseClick(w.canvas, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.ShiftModifier, at)
    assert len(asked) == 2 and "legs" in w.doc.project.views[0].parts
    assert "arm_left" in asked[1]                                        # the parts so far are offered
    _, at = _centre(w, 0, -0.17, 0.4)
    qtbot.mouseClick(w.canvas, Qt.MouseButton.LeftButton, pos=at)       # the other leg, to the same part
    assert len(asked) == 2 and w.doc.undo_stack.count() == steps + 4
    wait_settled(qtbot, w)
    assert {"arm_left", "legs"} <= {pt.name.replace("_1", "").replace("_2", "") for pt in w.result.model.parts}

    assert w.assign_rest("body")               # the rest of the figure, in every view
    assert all("body" in v.parts for v in w.doc.project.views)
    wait_settled(qtbot, w)
    assert {"arm_left", "legs"} <= {pt.name.replace("_1", "").replace("_2", "") for pt in w.result.model.parts}
    assert min(v["iou"] for v in w.result.report["views"]) > 0.98     # the whole figure again

    undo(qtbot, w)
    assert all("body" not in v.parts for v in w.doc.project.views)
    undo(qtbot, w)
    undo(qtbot, w)                                     # the legs go: their entries and their files
    assert all("legs" not in v.parts for v in w.doc.project.views)
    assert not (folder / "views" / "v0_legs.png").exists()
    undo(qtbot, w)                                     # the second arm leaves the drawing as it was
    again = silhouette_mask(load_image(folder / w.doc.project.views[0].parts["arm_left"]))
    assert np.array_equal(again, part)
    undo(qtbot, w)
    assert all(not v.parts for v in w.doc.project.views)
    assert not (folder / "views" / "v0_arm_left.png").exists()


def test_a_click_made_while_the_regions_are_found_counts_once_they_are(window, sample_copy, qtbot, monkeypatch):
    """The second of two quick clicks only said "finding the regions…" and was lost."""
    from toonstudio.io.region_parts import project_regions

    w = window
    assert w.open_project(sample_copy)
    wait_settled(qtbot, w)
    w.show_input_view(0)
    views, match = project_regions(w.doc.project)                     # where to click, found apart
    cand = min((c for c in match.views[0] if c.heights[0] <= 1.0 <= c.heights[1] and c.counted),
               key=lambda c: abs(c.lateral - 0.45))
    ys, xs = np.nonzero(views[0].mask(cand.region))
    at = w.canvas.to_widget(QPointF(xs[len(xs) // 2] + 0.5, ys[len(ys) // 2] + 0.5)).toPoint()
    monkeypatch.setattr(QInputDialog, "getItem", staticmethod(lambda *a: ("arm_left", True)))
    steps = w.doc.undo_stack.count()
    w.set_tool("regions")
    qtbot.mouseClick(w.canvas, Qt.MouseButton.LeftButton, pos=at)      # before they are found
    assert w.doc.undo_stack.count() == steps and "the click counts" in w.statusBar().currentMessage()
    qtbot.waitUntil(lambda: w.doc.undo_stack.count() == steps + 1, timeout=30_000)
    assert "arm_left" in w.doc.project.views[0].parts
