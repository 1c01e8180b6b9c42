"""Drawings that disagree, in the app (issue 13): each view's pixels that the other views carve
away in red over its drawing (a toggle), a warning badge on the tab of each view the report warns
about, and Auto-align Views (calibrate_project in the background, with progress and Cancel, one
undo step)."""
import json

import numpy as np
import pytest
from PySide6.QtWidgets import QPushButton

from tests.ui.conftest import type_value, undo, wait_settled
from toonstudio import pipeline
from toonstudio.io.project import load_project
from toonstudio.resources import sample_project
from toonstudio.ui.auto_align import AlignJob
from toonstudio.ui.panels import ViewBar

MOVED_VIEW = 1      # the sample's 45 degree view, its axis_x moved 20 px: views 1, 2 and 5 (from 1) disagree
ALIGN_TIMEOUT_MS = 60_000


@pytest.fixture
def misaligned(sample_copy):
    """The sample copied, with MOVED_VIEW's axis 20 px off."""
    data = json.loads(sample_copy.read_text())
    data["views"][MOVED_VIEW]["axis_x"] += 20
    sample_copy.write_text(json.dumps(data))
    return sample_copy


def _open(w, path, qtbot):
    assert w.open_project(path)
    wait_settled(qtbot, w)
    assert w.result is not None and w.reported is not None, w.error
    return w


def rgb(image) -> np.ndarray:
    """A QImage as an (H, W, 3) uint8 array."""
    image = image.convertToFormat(image.Format.Format_RGB888)
    a = np.frombuffer(image.constBits(), np.uint8).reshape(image.height(), image.bytesPerLine())
    return a[:, :3 * image.width()].reshape(image.height(), image.width(), 3).copy()


def red_pixels(w, view: int) -> np.ndarray:
    """The canvas pixels (widget coordinates, (N, 2) x, y) that turn red when view's Disagreement
    layer is on: a grab with the toggle on against one with it off."""
    w.show_input_view(view)
    toggle = w.calibration.disagreement
    toggle.setChecked(True)
    on = rgb(w.canvas.grab().toImage()).astype(int)
    toggle.setChecked(False)
    off = rgb(w.canvas.grab().toImage()).astype(int)
    toggle.setChecked(True)
    changed = np.abs(on - off).sum(axis=2) > 30
    redness = lambda a: np.minimum(a[..., 0] - a[..., 1], a[..., 0] - a[..., 2])     # noqa: E731
    assert (redness(on) > redness(off) + 5)[changed].all(), "every pixel the layer changes is redder"
    ys, xs = np.nonzero(changed & (redness(on) > 60))
    return np.stack([xs, ys], axis=1)


def test_the_tab_badges_follow_the_warnings(qtbot):
    bar = ViewBar(["lines"])
    qtbot.addWidget(bar)
    views = load_project(sample_project()).views[:3]
    bar.set_views(views)
    bar.set_warnings({1: "view 2 (b.png): the other views carve away 4.7 % of this drawing"})
    assert [bar.tabs.tabIcon(i).isNull() for i in range(4)] == [True, False, True, True]
    assert "carve away 4.7 %" in bar.tabs.tabToolTip(1) and views[1].image in bar.tabs.tabToolTip(1)
    bar.set_views(views)                          # an edit relabels the tabs: the badge stays
    assert not bar.tabs.tabIcon(1).isNull()
    bar.set_warnings({})
    assert bar.tabs.tabIcon(1).isNull() and bar.tabs.tabToolTip(1) == f"{views[1].image} (key 2)"


def test_align_job_is_cancelled_at_its_next_progress_point(qtbot, sample_copy):
    job = AlignJob(load_project(sample_copy))
    seen, outcome = [], []
    job.progressed.connect(lambda f: (seen.append(f), job.cancel()))
    job.succeeded.connect(lambda *_: outcome.append("succeeded"))
    job.cancelled.connect(lambda: outcome.append("cancelled"))
    with qtbot.waitSignal(job.finished, timeout=ALIGN_TIMEOUT_MS):
        job.start()
    qtbot.waitUntil(lambda: bool(outcome), timeout=1000)
    assert outcome == ["cancelled"] and seen == [0.0]


def test_align_job_says_why_it_failed(qtbot, sample_copy):
    project = load_project(sample_copy)
    (sample_copy.parent / "views" / "view_02.png").unlink()       # gone since the project was opened
    job = AlignJob(project)
    with qtbot.waitSignal(job.failed, timeout=ALIGN_TIMEOUT_MS) as failed:
        job.start()
    job.wait()
    assert "view_02.png" in failed.args[0]


def test_the_views_the_others_disagree_with_are_red_and_badged(window, misaligned, qtbot):
    w = _open(window, misaligned, qtbot)
    badged = {i for i in range(len(w.doc.project.views)) if not w.viewbar.tabs.tabIcon(i).isNull()}
    assert badged == {0, MOVED_VIEW, 4} and len(w.reported.report["consistency"]["warnings"]) == 3
    tip = w.viewbar.tabs.tabToolTip(MOVED_VIEW)
    assert f"view {MOVED_VIEW + 1} (views/view_01.png): the other views carve away" in tip
    assert "this view disagrees most" in tip
    assert f"view {MOVED_VIEW + 1} disagrees most" in w.viewbar.tabs.tabToolTip(0)
    assert w.viewbar.tabs.tabIcon(len(w.doc.project.views)).isNull(), "no badge on the Model tab"

    red = red_pixels(w, MOVED_VIEW)
    mask = w.reported.consistency[MOVED_VIEW].unexplained
    assert w.calibration.disagreement.isEnabled() and "4.7 %" in w.calibration.disagreement.text()
    c = w.canvas
    assert len(red) > 0.5 * mask.sum() * c.zoom ** 2
    image_xy = ((red + 0.5 - (c.offset.x(), c.offset.y())) / c.zoom).astype(int)       # at the pixels' centres
    assert mask[image_xy[:, 1], image_xy[:, 0]].mean() > 0.95, "red where the other views carve the drawing away"
    assert len(red_pixels(w, 2)) < len(red) / 10, "view 3 is hardly carved"
    w.show_model_view()
    assert not w.canvas._layers, "the Model tab has no disagreement layer"


def test_the_sample_as_it_is_shows_no_disagreement(opened):
    w = opened
    for i in range(len(w.doc.project.views)):
        assert len(red_pixels(w, i)) == 0
        assert w.viewbar.tabs.tabIcon(i).isNull()
    assert not w.calibration.disagreement.isEnabled() and w.calibration.disagreement.isChecked()


def _progress_dialog(w, qtbot):
    w.act_align.trigger()
    assert w.align_job is not None and not w.act_align.isEnabled(), "one Auto-align at a time"
    qtbot.waitUntil(lambda: w.align_dialog is not None and w.align_dialog.isVisible(), timeout=5000)
    return w.align_dialog


def test_auto_align_can_be_cancelled_and_changes_nothing(window, misaligned, qtbot):
    w = _open(window, misaligned, qtbot)
    before, steps = w.doc.project, w.doc.undo_stack.count()
    dialog = _progress_dialog(w, qtbot)
    qtbot.waitUntil(lambda: dialog.value() > 0, timeout=ALIGN_TIMEOUT_MS)     # under way
    cancel = dialog.findChild(QPushButton)
    assert cancel.text() == "Cancel"
    cancel.click()
    qtbot.waitUntil(lambda: w.align_job is None, timeout=ALIGN_TIMEOUT_MS)
    assert w.doc.project is before and w.doc.undo_stack.count() == steps and not w.doc.dirty
    assert "cancelled" in w.statusBar().currentMessage() and w.act_align.isEnabled()


def test_auto_align_is_one_undo_step_and_rebuilds(window, misaligned, qtbot):
    w = _open(window, misaligned, qtbot)
    before, steps = w.doc.project, w.doc.undo_stack.count()
    _progress_dialog(w, qtbot)
    qtbot.waitUntil(lambda: w.align_job is None, timeout=ALIGN_TIMEOUT_MS)
    after = w.doc.project
    assert w.doc.undo_stack.count() == steps + 1 and w.doc.undo_stack.undoText() == "Auto-align views"
    moved = after.views[MOVED_VIEW].axis_x - before.views[MOVED_VIEW].axis_x
    assert -25 < moved < -15, "the axis moved back"
    assert after.views[0] == before.views[0], "view 1's frame stays"
    assert len(after.extra["calibration_history"]) == 1
    assert "Auto-aligned" in w.statusBar().currentMessage()
    wait_settled(qtbot, w)
    assert w.reported.model.views[MOVED_VIEW].frame.axis_x == after.views[MOVED_VIEW].axis_x, "rebuilt"
    assert len(red_pixels(w, MOVED_VIEW)) == 0
    assert all(w.viewbar.tabs.tabIcon(i).isNull() for i in range(len(after.views))), "the badges are gone"

    w.doc.undo_stack.undo()
    assert [v.to_dict() for v in w.doc.project.views] == [v.to_dict() for v in before.views]
    assert "calibration_history" not in w.doc.project.extra
    w.doc.undo_stack.redo()
    assert [v.to_dict() for v in w.doc.project.views] == [v.to_dict() for v in after.views]


def test_a_failed_auto_align_says_why_and_changes_nothing(window, misaligned, qtbot, monkeypatch):
    w = _open(window, misaligned, qtbot)
    before = w.doc.project

    def broken(project, progress=None, propose=False):
        raise pipeline.ViewError("views[2]: the drawing cannot be read")
    monkeypatch.setattr(pipeline, "calibrate_project", broken)
    w.act_align.trigger()
    qtbot.waitUntil(lambda: w.align_job is None, timeout=ALIGN_TIMEOUT_MS)
    assert w.error_dialog.isVisible() and w.error_dialog.windowTitle() == "Auto-align failed"
    assert "view 3: the drawing cannot be read" in w.error_dialog.text()
    assert w.doc.project is before and w.doc.undo_stack.count() == 0
    w.error_dialog.done(0)


def test_the_robust_hull_settings_are_undoable_edits_and_rebuild(window, misaligned, qtbot):
    w = _open(window, misaligned, qtbot)
    settings = lambda: w.doc.project.extra.get("settings", {})       # noqa: E731
    panel = w.calibration
    assert panel.tolerance.value() == 0 and panel.vote.currentData() == 0
    type_value(qtbot, panel.tolerance, "3")
    assert settings()["hull_tolerance_px"] == 3 and w.doc.undo_stack.undoText() == "Change hull tolerance"
    panel.vote.setCurrentIndex(panel.vote.findData(1))
    panel.vote.activated.emit(panel.vote.currentIndex())
    assert settings()["hull_vote"] == 1 and w.doc.undo_stack.count() == 2
    wait_settled(qtbot, w)
    assert {k: w.reported.report["robust_hull"][k] for k in ("hull_tolerance_px", "hull_vote")} == \
        {"hull_tolerance_px": 3, "hull_vote": 1}, "the rebuild used them"
    undo(qtbot, w)
    assert "hull_vote" not in settings() and panel.vote.currentData() == 0
    undo(qtbot, w)
    assert "hull_tolerance_px" not in settings() and panel.tolerance.value() == 0
    w.act_redo.trigger()
    assert settings()["hull_tolerance_px"] == 3 and panel.tolerance.value() == 3


def test_propose_angles_is_one_undo_step(window, sample_copy, qtbot):
    """The sample's views from 0 to 180 degrees given the wrong angles (each view 30 degrees
    further round than drawn, in their order): Propose Angles gives them back the drawn ones, as
    one undo step. (Its sixth view, at 270 after 180, follows none of the spacings proposed.)"""
    data = json.loads(sample_copy.read_text())
    data["views"] = data["views"][:5]
    drawn = [v["angle_deg"] for v in data["views"]]
    for i, v in enumerate(data["views"]):
        v["angle_deg"] = (v["angle_deg"] + 30 * i) % 360
    sample_copy.write_text(json.dumps(data))
    w = _open(window, sample_copy, qtbot)
    before, steps = w.doc.project, w.doc.undo_stack.count()
    w.act_propose.trigger()
    qtbot.waitUntil(lambda: w.align_job is None, timeout=ALIGN_TIMEOUT_MS)
    got = [v.angle_deg for v in w.doc.project.views]
    assert max(abs(((g - a + 180) % 360) - 180) for g, a in zip(got, drawn)) <= 3, got
    assert w.doc.undo_stack.count() == steps + 1 and w.doc.undo_stack.undoText() == "Propose angles"
    w.doc.undo_stack.undo()
    assert [v.to_dict() for v in w.doc.project.views] == [v.to_dict() for v in before.views]


def test_proposed_angles_that_fit_worse_than_the_given_ones_are_not_applied(window, sample_copy, qtbot):
    """The sample as it is (6 views, angles that agree): the angles proposed from the drawings alone
    carve away more of them (6.25 % against 0.16 %), and they were applied as an undo step."""
    w = _open(window, sample_copy, qtbot)
    before, steps = w.doc.project, w.doc.undo_stack.count()
    w.act_propose.trigger()
    qtbot.waitUntil(lambda: w.align_job is None, timeout=ALIGN_TIMEOUT_MS)
    assert w.doc.project is before and w.doc.undo_stack.count() == steps
    assert w.error_dialog.windowTitle() == "Propose Angles not applied" and "fit the drawings worse" in w.error_dialog.text()
