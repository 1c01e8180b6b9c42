"""Drawings that disagree (reconstruction.consistency, reconstruction.calibration) on figures of
ellipsoids, whose silhouettes are exact ellipses."""
import json
from dataclasses import replace

import cv2
import numpy as np

from toonstudio.core.frame import ViewFrame
from toonstudio.reconstruction.calibration import _centred, calibrate_frames
from toonstudio.reconstruction.consistency import consistency_report, unexplained_total, view_consistency
from tests.reconstruction.test_reconstruct import ellipsoid_silhouette

SIZE = 320
ANGLES = [0, 45, 90, 135, 180, 225, 270, 315]
# a lopsided figure, so that no view is a mirror of another but its opposite
FIGURE = [((0.0, 0.0, 1.0), (0.7, 0.45, 0.8)), ((0.35, -0.3, 1.9), (0.3, 0.25, 0.3)),
          ((-0.3, 0.2, 0.3), (0.2, 0.3, 0.3))]
ARM = ((0.0, -0.75, 1.3), (0.12, 0.3, 0.12))      # drawn in one view only: another pose


def frames_at(angles, axes=None):
    return [ViewFrame(a, SIZE / 2 if axes is None else axes[i], 0.92 * SIZE, 90.0) for i, a in enumerate(angles)]


def draw(frames, figure=FIGURE):
    return [np.any([ellipsoid_silhouette(f, c, a, SIZE) for c, a in figure], axis=0) for f in frames]


def test_drawings_that_agree_leave_nothing_unexplained():
    frames = frames_at(ANGLES)
    sils = draw(frames)
    views = view_consistency(sils, frames)
    report = consistency_report(views, sils, frames, [f"v{i}.png" for i in range(len(frames))])
    assert all(v.fraction == 0.0 for v in views) and report["warnings"] == []


def test_a_view_in_another_pose_is_ranked_first_and_its_limb_is_red():
    frames = frames_at(ANGLES)
    sils = draw(frames)
    odd = 2
    arm = ellipsoid_silhouette(frames[odd], *ARM, SIZE)
    sils[odd] = sils[odd] | arm
    views = view_consistency(sils, frames)
    report = consistency_report(views, sils, frames, [f"v{i}.png" for i in range(len(frames))])
    assert report["ranking"][0]["view"] == odd, report["ranking"][:3]
    red = views[odd].unexplained
    assert (red & arm).sum() > 0.8 * (arm & ~draw([frames[odd]])[0]).sum()
    assert (red & ~arm).sum() < 0.05 * red.sum()
    assert any(w.startswith(f"views[{odd}]") for w in report["warnings"])


def test_axes_off_are_warned_about_and_calibration_puts_them_back():
    """Axes up to 8 px off. (Angles are measured on the benchmark, docs/accuracy.md: on a figure of
    ellipsoids the outlines barely change with the angle, which silhouettes then cannot pin.)"""
    true = frames_at(ANGLES)
    sils = draw(true)
    rng = np.random.default_rng(3)
    given = [true[0]] + [replace(f, axis_x=f.axis_x + rng.uniform(-8, 8)) for f in true[1:]]
    report = consistency_report(view_consistency(sils, given), sils, given, [""] * len(given))
    assert report["warnings"]
    fixed, before, after = calibrate_frames(sils, given, ("axes",))
    true = _centred(sils, true)      # silhouettes do not tell where along view 0's sight the axis is
    assert after < 0.25 * before and after <= unexplained_total(sils, true) + 0.002
    assert fixed[0] == given[0] and all(f.angle_deg == g.angle_deg for f, g in zip(fixed, given))
    axis_err = max(abs(f.axis_x - t.axis_x) for f, t in zip(fixed, true))
    assert axis_err <= 1.5, [round(f.axis_x - t.axis_x, 2) for f, t in zip(fixed, true)]


def test_an_angle_past_360_or_below_0_calibrates_as_its_turn_does():
    """-45 is 315: calibration (which threw an IndexError on it) moves it as it moves 315, and
    keeps it on its own turn (near -45, not near 315)."""
    true = frames_at(ANGLES)
    sils = draw(true)
    rng = np.random.default_rng(3)
    given = [true[0]] + [replace(f, axis_x=f.axis_x + rng.uniform(-8, 8)) for f in true[1:]]
    fixed, before, after = calibrate_frames(sils, given, ("angles", "axes"))
    turned = [replace(f, angle_deg=f.angle_deg - 360.0) if f.angle_deg > 180 else f for f in given]
    turned[3] = replace(turned[3], angle_deg=turned[3].angle_deg + 720.0)
    again, before2, after2 = calibrate_frames(sils, turned, ("angles", "axes"))
    assert (before2, after2) == (before, after) and after < 0.5 * before
    for f, g, t in zip(fixed, again, turned):
        assert abs(g.angle_deg - t.angle_deg) < 20 and abs((g.angle_deg - f.angle_deg) % 360.0) < 1e-9
        assert g.axis_x == f.axis_x


def write_project(folder, angles, angle_off=(), axis_off=()):
    """A project of the figure's drawings at `angles`, with (view, offset) errors in its frames."""
    true = frames_at(angles)
    views = []
    for i, (f, sil) in enumerate(zip(true, draw(true))):
        cv2.imwrite(str(folder / f"v{i}.png"), np.where(sil, 0, 255).astype(np.uint8))
        views.append({"image": f"v{i}.png", "angle_deg": f.angle_deg + dict(angle_off).get(i, 0.0),
                      "axis_x": f.axis_x + dict(axis_off).get(i, 0.0), "baseline_y": f.baseline_y, "scale": f.scale})
    path = folder / "project.json"
    path.write_text(json.dumps({"format": "toonstudio-project", "version": 1, "name": "figure", "views": views}))
    return path, true, views


def test_reconstruct_prints_a_warning_for_a_view_the_others_carve(tmp_path, cli):
    path, _, _ = write_project(tmp_path, ANGLES, axis_off=[(1, 10.0)])
    (tmp_path / "model").mkdir()
    (tmp_path / "model" / "consistency_9.png").write_bytes(b"a view an earlier project had")
    run = cli("reconstruct", str(path), "--out", str(tmp_path / "model"))
    assert run.returncode == 0 and "warning: views[" in run.stdout and "carve away" in run.stdout
    assert (tmp_path / "model" / "consistency_1.png").is_file()
    assert not (tmp_path / "model" / "consistency_9.png").exists()


def test_calibrate_writes_the_project_and_keeps_the_old_values(tmp_path, cli):
    path, true, views = write_project(tmp_path, ANGLES[:4], angle_off=[(2, 3.0)], axis_off=[(1, 6.0)])
    run = cli("calibrate", str(path), "--only", "axes")
    assert run.returncode == 0 and "->" in run.stdout and json.loads(path.read_text())["views"] == views   # not written
    run = cli("calibrate", str(path), "--write")
    saved = json.loads(path.read_text())
    assert run.returncode == 0 and saved["calibration_history"][0]["views"][1]["axis_x"] == views[1]["axis_x"]
    assert abs(saved["views"][1]["axis_x"] - true[1].axis_x) < abs(views[1]["axis_x"] - true[1].axis_x)


def test_calibrate_leaves_drawings_that_agree_as_they_are(tmp_path, cli):
    """Three views that agree but for a 3 px bulge on 40 rows of one: the misfit is all but flat
    (2e-5 of the drawn pixels), and moving a view 2 px to explain it would only lose accuracy."""
    path, _, views = write_project(tmp_path, [-40, 0, 40])
    drawn = cv2.imread(str(tmp_path / "v1.png"), cv2.IMREAD_GRAYSCALE) < 128
    bulge = cv2.dilate(drawn.astype(np.uint8), np.ones((1, 7), np.uint8)).astype(bool)
    bulge[:100] = bulge[140:] = False
    cv2.imwrite(str(tmp_path / "v1.png"), np.where(drawn | bulge, 0, 255).astype(np.uint8))
    run = cli("--json", "calibrate", str(path), "--write")
    doc = json.loads(run.stdout)
    assert run.returncode == 0 and doc["unexplained_after"] == doc["unexplained_before"] > 0
    assert [v["new"] for v in doc["views"]] == [v["old"] for v in doc["views"]]
    assert json.loads(path.read_text())["views"] == views


def test_calibrate_refuses_bad_bounds_and_a_history_that_is_not_a_list(tmp_path, cli):
    path, _, _ = write_project(tmp_path, ANGLES[:4], axis_off=[(1, 6.0)])
    for option, value in (("--max-angle", "nan"), ("--max-axis", "-1"), ("--max-scale", "0.95")):
        run = cli("calibrate", str(path), option, value)
        assert run.returncode == 2 and f"{option}: {value} is out of range" in run.stderr, run.stderr
    doc = json.loads(path.read_text())
    path.write_text(json.dumps(dict(doc, calibration_history={"a": 1})))
    before = path.read_text()
    run = cli("calibrate", str(path), "--write")
    assert run.returncode == 1 and f"{path}: calibration_history: expected a list, got dict" in run.stderr
    assert path.read_text() == before


def _other_views_iou(frames, sils, skip, **settings):
    from toonstudio.reconstruction.raster import iou, model_mask
    from tests.reconstruction.test_reconstruct import build

    model = build(frames, sils, **settings)
    return min(iou(model_mask(model, f, SIZE, SIZE) > 0, s) for i, (f, s) in enumerate(zip(frames, sils)) if i != skip)


def test_the_vote_keeps_what_one_drawing_left_out():
    """View 2 is drawn without the head: the exact hull loses the head in every view; with a vote
    of 1 (all but one view contain it) the others get it back."""
    frames = frames_at(ANGLES)
    sils = draw(frames)
    sils[2] = draw([frames[2]], [FIGURE[0], FIGURE[2]])[0]
    plain, voted = _other_views_iou(frames, sils, 2), _other_views_iou(frames, sils, 2, hull_vote=1)
    consistent = _other_views_iou(frames, draw(frames), 2)
    assert plain < consistent - 0.02 and voted > consistent - 0.01, (plain, voted, consistent)


# a figure on two legs whose gap shows in the profiles (90 and 270 degrees) only
LEGGED = [((0.0, 0.0, 0.95), (0.35, 0.7, 0.4)), ((0.1, 0.75, 1.5), (0.2, 0.2, 0.25)),
          ((0.0, -0.45, 0.35), (0.15, 0.15, 0.35)), ((0.0, 0.45, 0.35), (0.15, 0.15, 0.35))]


def test_the_vote_does_not_let_an_odd_view_fill_its_opposite(monkeypatch):
    """View 2 (a profile) is drawn in another pose: no head, and something hanging between the
    legs. Its opposite, view 6, sees along the same lines and alone still carves the gap between
    the legs: a vote of every left-out view (keep what one view alone leaves out) fills it, and
    view 6 loses 0.02 of IoU. Only the left-out set whose kept views agree votes: every view but
    the odd one matches its drawing as in the consistent case."""
    from toonstudio.reconstruction import hull as hull_module
    from toonstudio.reconstruction.build import slice_heights

    frames = frames_at(ANGLES)
    true = draw(frames, LEGGED)
    sils = list(true)
    sils[2] = draw([frames[2]], [LEGGED[0], ((0.0, 0.0, 0.35), (0.12, 0.35, 0.2))] + LEGGED[2:])[0]

    def ious(drawn):
        hull = hull_module.voted_hull(drawn, frames, slice_heights(frames[0], SIZE, 1.0), 1)
        masks = [hull_module.hull_mask(hull, f, f.angle_deg, SIZE, SIZE) > 0 for f in frames]
        return [float((m & s).sum() / (m | s).sum()) for m, s in zip(masks, true)]

    consistent, voted = ious(true), ious(sils)
    assert all(v > c - 0.01 for i, (v, c) in enumerate(zip(voted, consistent)) if i != 2), (voted, consistent)
    monkeypatch.setattr(hull_module, "VOTE_MARGIN", np.inf)       # every left-out view votes
    per_point = ious(sils)
    assert per_point[6] < consistent[6] - 0.015, (per_point, consistent)


def test_the_tolerance_forgives_an_axis_a_few_pixels_off():
    """View 1's axis 3 px off carves a band off the other drawings; a 3 px tolerance (every view's
    rows widened) keeps them whole, at the price of a model as much wider in every view."""
    from toonstudio.reconstruction.raster import model_mask
    from tests.reconstruction.test_reconstruct import build

    frames = frames_at(ANGLES)
    sils = draw(frames)
    given = list(frames)
    given[1] = replace(frames[1], axis_x=frames[1].axis_x + 3)

    def missed(**settings):
        model = build(given, sils, **settings)
        return sum(int((s & ~(model_mask(model, f, SIZE, SIZE) > 0)).sum()) for i, (f, s) in enumerate(zip(given, sils))
                   if i != 1)
    plain, tolerant = missed(), missed(hull_tolerance_px=3)
    assert tolerant < 0.3 * plain, (plain, tolerant)


def test_angles_are_proposed_for_drawings_that_came_without_them(tmp_path, cli):
    """Drawings at 0, 55, 90 and 125 degrees (the paper's Tootuff guesses), given as 0, 90, 180
    and 270: the proposal (on images shrunk to 256 rows) finds them to a few degrees, for
    Auto-align or the artist to finish (spot at 768 px: 0, 56, 91, 124.5)."""
    angles = [0, 55, 90, 125]
    path, true, views = write_project(tmp_path, angles, angle_off=[(i, 90 * i - a) for i, a in enumerate(angles)])
    assert [v["angle_deg"] for v in views] == [0, 90, 180, 270]
    run = cli("calibrate", str(path), "--propose-angles", "--write")
    saved = [v["angle_deg"] for v in json.loads(path.read_text())["views"]]
    assert run.returncode == 0 and max(abs(s - a) for s, a in zip(saved, angles)) <= 6.0, saved


def test_the_consistency_image_is_the_silhouette_in_grey_with_the_unexplained_pixels_red():
    from toonstudio.pipeline import consistency_png

    rng = np.random.default_rng(5)
    sil = rng.random((40, 30)) < 0.6
    unexplained = sil & (rng.random((40, 30)) < 0.2)
    img = cv2.imdecode(np.frombuffer(consistency_png(sil, unexplained), np.uint8), cv2.IMREAD_UNCHANGED)
    assert img.shape == (40, 30, 3)
    np.testing.assert_array_equal(img[~sil], np.full(((~sil).sum(), 3), 255))
    np.testing.assert_array_equal(img[sil & ~unexplained], np.full(((sil & ~unexplained).sum(), 3), 190))
    np.testing.assert_array_equal(img[unexplained], np.tile([0, 0, 255], (unexplained.sum(), 1)))     # BGR red
