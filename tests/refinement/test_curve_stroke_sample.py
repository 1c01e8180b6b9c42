"""§3.2 curve strokes on the bundled sample (issue #5): drawings of one 3D curve in the front
(view 0, 0 degrees) and side (view 2, 90 degrees) views, across Bruno's torso at image row 300.

The truth is independent of the curve solver: points of the model's own surface, the front-right
quarter of the torso's horizontal section at that height. Their projections, each resampled at
2 px in its own view (so the two drawings share no parametrisation), are what an artist would
draw. The model is measured by its silhouette IoU against the input drawings at the input angles.
"""
from dataclasses import replace

import numpy as np
import pytest

from toonstudio import pipeline
from toonstudio.refinement.contour_deform import ContourSettings, ModelContours
from toonstudio.reconstruction.raster import iou
from toonstudio.refinement.apply import apply_strokes, outline_loops, pick_surface_point
from toonstudio.refinement.strokes import ContourStroke, CurveStroke, Drawing
from toonstudio.io.project import load_project
from toonstudio.resources import sample_project

pytestmark = pytest.mark.slow   # the sample reconstructed, and curve strokes solved on it

ROW = 300.0


@pytest.fixture(scope="module")
def sample():
    project = load_project(sample_project())
    result = pipeline.run(pipeline.RebuildRequest(project))
    return result.model, result.silhouettes


@pytest.fixture(scope="module")
def base_ious(sample):
    return input_ious(*sample)


def input_ious(model, silhouettes):
    """IoU (per input view) of the model's silhouette against the input drawing."""
    state = ModelContours(model, ContourSettings(sections_per_row=2))
    return np.array([iou(state.mask(v.frame, v.width, v.height), s) for v, s in zip(model.views, silhouettes)])


_TORSO: dict = {}


def torso_index(model):
    """The part under the belly: view 0's axis column at ROW (remembered per model)."""
    key = id(model.parts[0].surface)
    if key not in _TORSO:
        _TORSO[key] = pick_surface_point(model, model.views[0].frame, (model.views[0].frame.axis_x, ROW))[0]
    return _TORSO[key]


def torso_section(model, row, n=400):
    """Points (n, 3) of the torso's horizontal section at the height of image row `row` of view 0,
    in the order of the surface's u: on every u line of the surface, Newton on v for that height."""
    s = model.parts[torso_index(model)].surface
    z0 = (model.views[0].frame.baseline_y - row) / model.views[0].frame.scale
    (u0, u1), (v0, v1) = s.domain_u, s.domain_v
    u = np.linspace(u0, u1, n, endpoint=False)
    vs = np.linspace(v0, v1, 2 * s.shape[1])
    v = vs[np.argmin(np.abs(s.evaluate_grid(u, vs)[..., 2] - z0), axis=1)]
    for _ in range(20):
        d = s.derivatives(u, v, 1)
        v = np.clip(v - (d["S"][:, 2] - z0) / d["Sv"][:, 2], v0, v1)
    p = s.evaluate(u, v)
    assert np.abs(p[:, 2] - z0).max() < 1e-9
    return p


def torso_quarter(model):
    """The front-right quarter of the section at ROW, from the front middle (x = 0, y < 0) round to
    the right flank (y = 0, x > 0), as a belt would run: (k, 3)."""
    p = torso_section(model, ROW)
    k = np.flatnonzero((p[:, 0] >= 0) & (p[:, 1] <= 0))
    k = np.roll(k, -int(np.argmax(np.diff(np.concatenate([k, k[:1] + len(p)])) > 1)) - 1)  # one run
    p = p[k]
    return p if p[0, 0] < p[-1, 0] else p[::-1]


def torso_front_line(model, rows=np.arange(270.0, 331.0, 3.0)):
    """The torso's front middle line (x = 0, y < 0) from image row 270 down to 330 of view 0: on
    each section, where the front crosses x = 0 (linear between section points). (k, 3)."""
    out = []
    for row in rows:
        p = torso_section(model, row, 600)
        q = np.roll(p, -1, axis=0)
        k = np.flatnonzero((np.sign(p[:, 0]) != np.sign(q[:, 0])) & (p[:, 1] + q[:, 1] < 0))[0]
        a = p[k, 0] / (p[k, 0] - q[k, 0])
        out.append(p[k] + a * (q[k] - p[k]))
    return np.array(out)


def resampled(points, step=2.0):
    """A polyline (k, 2) resampled at `step` px of arc length, as a stylus would report it."""
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    s = np.linspace(0.0, cum[-1], max(int(cum[-1] / step), 1) + 1)
    return np.column_stack([np.interp(s, cum, points[:, 0]), np.interp(s, cum, points[:, 1])])


def drawn(model, curve3d, views=(0, 2)):
    """The curve's drawings in the given input views, each resampled in its own pixel frame."""
    out = []
    for k in views:
        f = model.views[k].frame
        out.append(Drawing(f.angle_deg, k, tuple(map(tuple, resampled(f.project(curve3d))))))
    return tuple(out)


def pixels_to(model, points):
    """Distance (k,) in view 0 pixels from each point (k, 3) to the torso's surface."""
    from toonstudio.refinement.deform import closest_points

    return closest_points(model.parts[torso_index(model)].surface, points)[3] * model.views[0].frame.scale


def test_the_front_middle_line_drawn_on_the_surface_is_rebuilt_and_changes_nothing(sample, base_ious):
    model, sils = sample
    truth = torso_front_line(model)
    assert pixels_to(model, truth).max() < 0.01                       # the truth is on the surface
    result = apply_strokes(model, [CurveStroke("middle", drawn(model, truth))])
    rep = result.reports[0]
    assert rep.status == "applied" and not rep.warnings, rep.to_dict()
    c3 = result.curves["middle"]
    _, _, off = c3.curve.closest_point(truth)
    assert off.max() * model.views[0].frame.scale < 1.0, off.max()    # the 3D curve is the true one
    assert rep.initial_px < 1.0 and rep.max_residual_px < 1.0, rep.to_dict()
    assert pixels_to(result.model, c3.sample(200)).max() < 1.0        # the surface passes through it
    drop = base_ious - input_ious(result.model, sils)
    assert drop.max() < 0.002, drop


def test_a_belt_drawn_on_the_surface_leaves_the_model_unchanged(sample, base_ious):
    """Both drawings of a belt round the belly and the flank run along image row 300: they do not
    say which point of one is which of the other (a point has the same height in every view), so
    the surface settles it. The 3D curve must lie on the surface, and the model stay as it was."""
    model, sils = sample
    truth = torso_quarter(model)
    # on the surface; at the torso's corners (the hull keeps them there) the fitted section turns
    # so sharply that the foot-point search can settle under half a pixel off
    assert pixels_to(model, truth).max() < 0.5
    result = apply_strokes(model, [CurveStroke("belt", drawn(model, truth))])
    rep = result.reports[0]
    assert rep.status == "applied", rep.to_dict()
    c3 = result.curves["belt"]
    _, _, off = c3.curve.closest_point(truth)
    # 6 control points (one per 12 px of the longer drawing) cut the torso's round corner (radius
    # about 4 px) by up to 5 px; with n_ctrl=12 it is 1.3 px. The rest follows the surface.
    assert off.max() * model.views[0].frame.scale < 6.0, off.max()
    assert np.median(off) * model.views[0].frame.scale < 1.0
    assert rep.initial_px < 1.5, rep.to_dict()                       # it was drawn on the surface
    assert pixels_to(result.model, c3.sample(200)).max() < 1.0
    drop = base_ious - input_ious(result.model, sils)
    assert drop.max() < 0.002, drop


def test_a_line_drawn_off_the_belly_in_the_side_view_pulls_it_out_locally(sample, base_ious):
    model, sils = sample
    truth = torso_front_line(model)
    target = truth - [0.0, 10.0 / model.views[2].frame.scale, 0.0]   # 10 px in front, side view
    result = apply_strokes(model, [CurveStroke("bulge", drawn(model, target))])
    rep = result.reports[0]
    assert rep.status == "applied", rep.to_dict()
    c3 = result.curves["bulge"]
    _, _, miss = c3.curve.closest_point(target)
    assert miss.max() * model.views[0].frame.scale < 1.0
    assert rep.initial_px > 8.0 and rep.residual_px < 0.5 and rep.max_residual_px < 1.0, rep.to_dict()
    # the surface moves near the curve only: the belly, and parts that come out to it there
    for p, q in zip(model.parts, result.model.parts):
        moved = np.linalg.norm(q.surface.control_points - p.surface.control_points, axis=-1) > 1e-9
        where = p.surface.control_points[moved]
        assert np.abs(where[:, 2] - truth[:, 2].mean()).max(initial=0.0) < 0.3, p.name   # 60 px
        assert where[:, 1].max(initial=-1.0) < 0.0, p.name                                # the front only
    assert np.linalg.norm(result.model.parts[torso_index(model)].surface.control_points
                          - model.parts[torso_index(model)].surface.control_points, axis=-1).max() > 0.03
    drop = base_ious - input_ious(result.model, sils)
    assert drop[[0, 4]].max() < 0.002                                 # front and back: the same
    assert drop[2] > 0.0                                              # the side view sees the bulge


def test_straight_lines_across_the_torso_in_both_views_do_not_blow_it_up(sample, base_ious):
    """The issue's repro: a line across the belly at row 300 in the front view, from axis_x - 50 to
    axis_x + 50, and the same in the side view. Both run along a row, so the drawings alone do
    not say which point of one view is which of the other, and pairing them by arc length made a
    chord through the body (56 px deep) that the surface was pulled in onto: the input-angle IoU
    fell by up to 0.10, or the solver overflowed. The lines end inside the outline (the torso is
    +-67 px wide in the front view, +-58 px in the side view), so no curve on the surface has
    these drawings: the nearest one runs round two sides of the square they span, inside the
    surface (4 px and more since the sections are rounded, 7.6 px before). The surface is dented onto it, locally: with a target every 2 px along a
    row, the minimum-norm solve had more constraints than control points there and threw control
    points 22 000 px away (the thin fin across the whole image)."""
    model, sils = sample
    drawings = []
    for k in (0, 2):
        f = model.views[k].frame
        xs = f.axis_x + np.linspace(-50.0, 50.0, 21)
        drawings.append(Drawing(f.angle_deg, k, tuple((float(x), ROW) for x in xs)))
    result = apply_strokes(model, [CurveStroke("line", tuple(drawings))])
    rep = result.reports[0]
    assert rep.status == "applied" and max(rep.details["reprojection_px"]) < 0.5, rep.to_dict()
    assert rep.initial_px > 3.0 and rep.residual_px < 0.5, rep.to_dict()
    depth = pixels_to(model, result.curves["line"].sample(200))
    assert depth.max() < 20.0, depth.max()                           # not through the middle
    scale = model.views[0].frame.scale
    z = (model.views[0].frame.baseline_y - ROW) / scale
    for p, q in zip(model.parts, result.model.parts):
        move = np.linalg.norm(q.surface.control_points - p.surface.control_points, axis=-1)
        assert move.max() * scale < 40.0, (p.name, move.max() * scale)
        assert np.abs(p.surface.control_points[move > 1e-9][:, 2] - z).max(initial=0.0) < 0.2   # 40 px
    drop = base_ious - input_ious(result.model, sils)
    assert drop.max() < 0.006, drop         # a dent of a few px across the round belly (it was 0.10)


@pytest.mark.parametrize("case", ["heights apart", "same angle", "one drawing", "opposite views"])
def test_degenerate_drawings_are_skipped_with_a_warning(sample, case):
    model, _ = sample
    truth = torso_quarter(model)
    front, side = drawn(model, truth)
    if case == "heights apart":                  # the side drawing 60 px higher: no common point
        side = replace(side, points=tuple((x, y - 60.0) for x, y in side.points))
        drawings = (front, side)
    elif case == "same angle":
        drawings = (front, replace(front, points=front.points[::-1][::-1]))
    elif case == "one drawing":
        drawings = (front,)
    else:
        back = model.views[4].frame
        drawings = (front, Drawing(back.angle_deg, 4, tuple(map(tuple, resampled(back.project(truth))))))
    result = apply_strokes(model, [CurveStroke("bad", drawings)])
    rep = result.reports[0]
    assert rep.status == "skipped" and rep.warnings, rep.to_dict()
    assert result.model is model
    assert all(x is None or np.isfinite(x) for x in (rep.residual_px, rep.initial_px))


def test_a_curve_stroke_undone_by_a_later_one_is_warned_about(sample):
    """The bulge pulled out, then a curve drawn on the belly where it was: the bulge stroke is
    undone (warned, with its final residual); an outline stroke elsewhere leaves it alone."""
    model, sils = sample
    truth = torso_front_line(model)
    bulge = CurveStroke("bulge", drawn(model, truth - [0.0, 10.0 / model.views[2].frame.scale, 0.0]))
    back = CurveStroke("back", drawn(model, truth))
    head = max(outline_loops(sils[0]), key=len)
    head = head[head[:, 1] < head[:, 1].min() + 40][::3]            # the top 40 px of the outline
    elsewhere = ContourStroke("head", 0.0, 0, tuple(map(tuple, head + [0.0, -4.0])))
    undone = apply_strokes(model, [bulge, back])
    rep = undone.reports[0]
    assert any("bulge: a later stroke conflicts" in w for w in undone.warnings), undone.warnings
    assert rep.details["final_residual_px"] > 3.0 > 0.25 > rep.residual_px, rep.to_dict()   # warned over 1 px
    kept = apply_strokes(model, [bulge, elsewhere])
    assert [r.status for r in kept.reports] == ["applied", "applied"], kept.reports[1].to_dict()
    assert not any("conflicts" in w for w in kept.warnings), kept.warnings
