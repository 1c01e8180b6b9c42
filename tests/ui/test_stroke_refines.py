"""Refine by drawing: a contour stroke in a reprojected view pulls the model's outline there."""
import numpy as np
from PySide6.QtCore import QPointF, Qt

from tests.ui.conftest import wait_settled
from toonstudio import pipeline


def distance_to_polylines(points, polylines) -> np.ndarray:
    """Each point's distance to the nearest segment of any polyline."""
    segs = np.concatenate([np.stack([p[:-1], p[1:]], 1) for p in polylines if len(p) >= 2])
    a, b = segs[:, 0][None], segs[:, 1][None]
    q = np.asarray(points, float)[:, None]
    ab = b - a
    t = np.clip(((q - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-12), 0, 1)
    return np.linalg.norm(q - (a + t[..., None] * ab), axis=-1).min(1)


def densify(polyline, step=0.5):
    p = np.asarray(polyline, float)
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    s = np.concatenate([[0], np.cumsum(seg)])
    t = np.arange(0, s[-1], step)
    return np.column_stack([np.interp(t, s, p[:, 0]), np.interp(t, s, p[:, 1])])


def outline_side(contours, row_lo, row_hi):
    """Points of the rightmost outline between two rows (the body's right flank)."""
    pts = np.concatenate([densify(c) for c in contours if len(c) >= 2])
    band = pts[(pts[:, 1] >= row_lo) & (pts[:, 1] <= row_hi)]
    rows = np.arange(row_lo, row_hi, 4.0)
    return np.array([[band[np.abs(band[:, 1] - r) < 3][:, 0].max(), r] for r in rows])


def draw(qtbot, w, points) -> None:
    """A mouse stroke on the canvas through frame points (k, 2)."""
    pts = [w.canvas.to_widget(QPointF(*p)).toPoint() for p in points]
    qtbot.mousePress(w.canvas, Qt.MouseButton.LeftButton, pos=pts[0])
    for p in pts[1:]:
        qtbot.mouseMove(w.canvas, p)
    qtbot.mouseRelease(w.canvas, Qt.MouseButton.LeftButton, pos=pts[-1])


def test_a_contour_stroke_in_a_reprojected_view_pulls_the_outline_toward_it(opened, qtbot):
    w = opened
    w.set_model_angle(22.5)
    w.set_tool("contour")
    wait_settled(qtbot, w)
    before_model, before = w.result.model, [np.asarray(c) for c in w.canvas.contours]
    before_picture = w.canvas._picture
    flank = outline_side(before, 300, 340)
    target = flank + [10.0, 0.0]                       # 10 px outside the outline
    d0 = distance_to_polylines(target, before)
    assert d0.min() > 6
    draw(qtbot, w, target)
    assert w.doc.project.extra.get("strokes") or getattr(w.doc.project, "strokes", None)
    qtbot.waitUntil(lambda: w.result.model is not before_model, timeout=60_000)
    wait_settled(qtbot, w)
    after = [np.asarray(c) for c in w.canvas.contours]
    d1 = distance_to_polylines(target, after)
    assert np.median(d1) < 0.5 * np.median(d0), (np.median(d0), np.median(d1))
    residual = w.strokes_panel.tree.topLevelItem(0).text(4)
    reported = {r["id"]: r for r in w.result.report["strokes"]}["s1"]["residual_px"]
    assert residual == f"{reported:.2f} px", "the stroke list shows the pipeline's residual"
    canvas_ticket = w._tickets.get("canvas")
    qtbot.keyClick(w, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)   # and the stroke can be undone
    assert w.canvas._picture is before_picture and w._tickets.get("canvas") == canvas_ticket, \
        "undo shows the earlier model's frame at once, without a render"
    assert all(np.array_equal(a, b) for a, b in zip(w.canvas.contours, before))
    wait_settled(qtbot, w)
    assert w.result.model is before_model and w.strokes_panel.tree.topLevelItemCount() == 0


def test_a_long_stroke_solve_shows_a_first_look_then_its_model(opened, qtbot, monkeypatch):
    """A stroke still solving after PREVIEW_AFTER_S (none here) shows the model of its first solve
    round, at half the resolution and marked as on its way, then the rebuilt model's full frame.
    A stroke drawn on over a first look leaves it up until the next one's. Undone while its
    first look is up, the canvas goes back to the model before it. (The solve's later rounds wait
    here until the first look is on the canvas.)"""
    import threading
    from toonstudio.ui import worker
    monkeypatch.setattr(worker, "PREVIEW_AFTER_S", 0.0)
    w = opened
    gate = threading.Event()
    solve = w.worker._run

    def held(request, progress, cancelled, preview):
        def first_look(model):
            preview(model)
            gate.wait(30)
        return solve(request, progress, cancelled, first_look)
    monkeypatch.setattr(w.worker, "_run", held)
    w.set_model_angle(30.0)
    w.set_tool("contour")
    wait_settled(qtbot, w)
    before_model, before = w.result.model, [np.asarray(c) for c in w.canvas.contours]
    frames = []
    w.canvasRendered.connect(lambda out: frames.append((out, w.result.model, w.canvas.rebuilding)))
    target = outline_side(before, 260, 330) + [12.0, 0.0]
    draw(qtbot, w, target)
    qtbot.waitUntil(lambda: bool(frames), timeout=60_000)
    first, model_then, rebuilding = frames[0]
    assert first.model is not before_model and model_then is before_model and rebuilding, \
        "a first look at a model still being refined, marked as on its way"
    full_width = w._canvas_job.camera.width
    assert first.camera.width == full_width // 2
    d = [np.median(distance_to_polylines(target, c)) for c in (before, [np.asarray(c) for c in w.canvas.contours])]
    assert d[1] < 0.5 * d[0], d                                 # the first round: most of the way there
    c = w.canvas
    c.zoom_at(c.to_widget(QPointF(256, 200)), 5.0 / c.zoom)
    assert w._detail_job is None, "no sharp region of the model before over its first look"
    gate.set()
    qtbot.waitUntil(lambda: w.result.model is not before_model, timeout=60_000)
    wait_settled(qtbot, w)
    assert w._detail_job.model is w.result.model
    c.fit()
    last = frames[-1][0]
    assert last.model is w.result.model is not first.model and last.camera.width == full_width
    assert not w.canvas.rebuilding
    after, picture = [np.asarray(c) for c in w.canvas.contours], w.canvas._picture

    # a stroke drawn on over a first look: that first look stands until the next one's
    gate.clear()
    frames.clear()
    rest = w.result.model
    draw(qtbot, w, outline_side(after, 250, 300) + [10.0, 0.0])
    qtbot.waitUntil(lambda: bool(frames), timeout=60_000)
    look, gen = w.canvas._picture, w.worker.generation
    draw(qtbot, w, outline_side(after, 340, 400) + [10.0, 0.0])
    qtbot.waitUntil(lambda: not w._debounce.isActive() and w.worker.generation > gen, timeout=10_000)
    assert w.canvas._picture is look, "the first look stays while the next stroke is drawn"
    gate.set()
    wait_settled(qtbot, w)
    assert len(w.result.report["strokes"]) == 3 and not w.canvas.rebuilding
    assert all(out.model is not rest for out, _, _ in frames), "never the model before both strokes again"
    after, picture = [np.asarray(c) for c in w.canvas.contours], w.canvas._picture

    gate.clear()
    frames.clear()
    draw(qtbot, w, outline_side(after, 200, 240) + [10.0, 0.0])
    qtbot.waitUntil(lambda: bool(frames), timeout=60_000)       # its first look
    assert frames[0][0].model is not w.result.model and w.canvas._picture is not picture
    qtbot.keyClick(w, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)
    assert w.canvas._picture is picture and all(np.array_equal(a, b) for a, b in zip(w.canvas.contours, after))
    gate.set()
    wait_settled(qtbot, w)
    assert w.canvas._picture is picture and frames[-1][0].model is w.result.model


def test_a_multiview_curve_becomes_a_3d_curve_shown_in_every_view(opened, qtbot):
    w = opened
    w.set_tool("curve")
    for key, y in ((Qt.Key.Key_1, 130.0), (Qt.Key.Key_3, 134.0)):        # front and side, across the head
        qtbot.keyClick(w.canvas, key)
        v = w.doc.project.views[w.current_view]
        xs = np.linspace(v.axis_x - 40, v.axis_x + 40, 12)
        draw(qtbot, w, [(x, y) for x in xs])
    qtbot.keyClick(w.canvas, Qt.Key.Key_Return)
    stroke = w.doc.project.extra["strokes"][-1]
    assert stroke["kind"] == "curve" and len(stroke["drawings"]) == 2
    qtbot.waitUntil(lambda: stroke["id"] in getattr(w.result, "curves", {}), timeout=60_000)
    wait_settled(qtbot, w)
    w.set_model_angle(60.0)
    shown = [s for s in w.canvas._strokes if s.reprojected]
    assert len(shown) == 1 and len(shown[0].points) == 160
    report = {r["id"]: r for r in w.result.report["strokes"]}[stroke["id"]]
    assert report["status"] == "applied", report


def test_a_stroke_only_edit_reuses_the_base_reconstruction(shared_sample):
    from toonstudio.io.project import load_project
    from toonstudio.ui.strokes import with_strokes

    p = load_project(shared_sample)
    base = pipeline.run(pipeline.RebuildRequest(p, p.settings))
    stroke = {"id": "s1", "kind": "point", "angle_deg": 0.0, "frame_of_view": 0, "from": [256, 200],
              "to": [258, 200], "enabled": True}
    refined = pipeline.run(pipeline.RebuildRequest(with_strokes(p, [stroke]), p.settings))
    assert "hull" not in refined.report["timings_s"] and "base_cached" in refined.report["timings_s"]
    untouched = [a for a, b in zip(base.model.parts, refined.model.parts) if a.surface is b.surface]
    assert len(untouched) >= len(base.model.parts) - 2, "the parts a stroke does not touch are the same objects"
    moved = p.with_view(1, axis_x=p.views[1].axis_x + 1)
    assert "hull" in pipeline.run(pipeline.RebuildRequest(moved, moved.settings)).report["timings_s"]


def test_strokes_added_means_the_same_project_with_strokes_appended(shared_sample):
    from toonstudio.io.project import load_project
    from toonstudio.ui.document import snapshot_key, strokes_added
    from toonstudio.ui.strokes import with_strokes

    p = load_project(shared_sample)
    s1, s2 = ({"id": f"s{k}", "kind": "point", "angle_deg": 0.0, "frame_of_view": 0, "from": [256, 200 + k],
               "to": [258, 200 + k], "enabled": True} for k in (1, 2))
    key = lambda strokes, project=p: snapshot_key(with_strokes(project, strokes))      # noqa: E731
    assert strokes_added(key([]), key([s1])) and strokes_added(key([s1]), key([s1, s2]))
    assert not strokes_added(key([s1]), key([s1])), "nothing added"
    assert not strokes_added(key([s1, s2]), key([s1])) and not strokes_added(key([s1]), key([s2, s1]))
    assert not strokes_added(key([s1]), key([{**s1, "enabled": False}, s2])), "an earlier stroke changed"
    moved = p.with_view(1, axis_x=p.views[1].axis_x + 1)
    assert not strokes_added(key([s1]), key([s1, s2], moved)), "another edit besides"
