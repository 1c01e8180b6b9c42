"""§3.3 contour strokes, checked on renders by the GL mask renderer (independent of the solver's
own CPU silhouette), and the strokes' contour generator (core.contours.ContourGrid.extreme_points)
against every root that core.contours.contour_points finds."""
import numpy as np
import pytest

from toonstudio.refinement.contour_deform import ContourSettings, ContourTarget, ModelContours, deform_to_contours
from toonstudio.core.frame import ViewFrame
from toonstudio.core.model import Model, ModelView, Part
from toonstudio.refinement.stroke_curve import StrokeCurve
from toonstudio.refinement import apply as apply_module
from toonstudio.refinement.apply import apply_strokes
from toonstudio.refinement.strokes import ContourStroke, Point3DStroke, PointStroke
from toonstudio.nurbs import NurbsSurface
from toonstudio.nurbs import knots as kn

SIZE, SCALE, AXIS, BASE = 256, 80.0, 128.0, 236.0


def cylinder_model(radius=0.6, z0=0.2, z1=2.4, nu=100, rows=80):
    """A closed cylinder, as the reconstruction makes parts: periodic u, pole rows at both ends."""
    th = np.arange(nu) / nu * 2 * np.pi
    z = np.concatenate([[z0], np.linspace(z0 + 0.02, z1 - 0.02, rows - 2), [z1]])
    r = np.full(rows, radius)
    r[0] = r[-1] = 0.0
    P = np.stack([np.cos(th)[:, None] * r, np.sin(th)[:, None] * r, np.broadcast_to(z, (nu, rows))], -1)
    s = NurbsSurface(3, 3, kn.periodic_uniform(nu, 3), kn.clamped_uniform(rows, 3), P, periodic_u=True)
    view = ModelView(ViewFrame(0.0, AXIS, BASE, SCALE), SIZE, SIZE)
    return Model("cyl", (Part("part_00", s, (z0, z1)),), (view,))


@pytest.fixture(scope="module")
def mask_renderer():
    from toonstudio.render.model_views import ModelRenderer, camera_for

    r = ModelRenderer()
    return lambda model, angle: r.render(model, camera_for(model, angle), "mask") > 127


def right_edge(mask, rows):
    """The outline's column on each image row: one past the last inside pixel centre (+-0.5 px)."""
    out = []
    for r in rows:
        cols = np.flatnonzero(mask[r])
        out.append(cols[-1] + 1.0 if cols.size else np.nan)
    return np.array(out)


def bulge(model, angle, height_px=8.0, r0=90, r1=170):
    """A stroke leaving the right outline at row r0 and rejoining it at r1, height_px further out."""
    f = model.views[0].frame
    t = np.radians(angle)
    s = model.parts[0].surface
    us = np.linspace(0, 1, 720, endpoint=False)
    edge = f.axis_x + f.scale * (s.evaluate_grid(us, np.array([0.5]))[:, 0, :2] @ [np.cos(t), np.sin(t)]).max()
    rows = np.linspace(r0, r1, 120)
    cols = edge + height_px * np.sin(np.pi * (rows - r0) / (r1 - r0)) ** 2
    return np.column_stack([cols, rows]), edge


def test_a_bulging_stroke_moves_the_outline_onto_it_and_leaves_90_degrees_alone(mask_renderer):
    model = cylinder_model()
    points, edge = bulge(model, 0.0)
    stroke = ContourStroke("b", 0.0, 0, tuple(map(tuple, points)))
    result = apply_strokes(model, [stroke])
    rep = result.reports[0]
    assert rep.status == "applied" and rep.residual_px < 1.0, rep.to_dict()
    before0, after0 = mask_renderer(model, 0.0), mask_renderer(result.model, 0.0)
    rows = np.arange(92, 169)
    want = np.interp(rows + 0.5, points[:, 1], points[:, 0])
    got = right_edge(after0, rows)
    assert np.nanmax(np.abs(got - want)) <= 1.0
    assert np.abs(right_edge(before0, rows) - edge).max() <= 1.0            # it did have to move
    assert (want - edge).max() > 7.0
    # at 90 degrees the bulge points at the viewer: the outline moves by less than a pixel
    b90, a90 = mask_renderer(model, 90.0), mask_renderer(result.model, 90.0)
    for r in range(40, 230):
        c0, c1 = np.flatnonzero(b90[r]), np.flatnonzero(a90[r])
        if c0.size or c1.size:
            assert c0.size and c1.size
            assert abs(c0[0] - c1[0]) < 1 and abs(c0[-1] - c1[-1]) < 1
    assert np.all(np.isfinite(result.model.parts[0].surface.control_points))


def ball_model(radius=0.9, zc=1.4, nu=100, rows=60):
    """A closed ball, as the reconstruction makes parts (periodic u, pole rows at both ends)."""
    th = np.arange(nu) / nu * 2 * np.pi
    phi = np.linspace(0, np.pi, rows)
    r, z = radius * np.sin(phi), zc - radius * np.cos(phi)
    r[0] = r[-1] = 0.0
    P = np.stack([np.cos(th)[:, None] * r, np.sin(th)[:, None] * r, np.broadcast_to(z, (nu, rows))], -1)
    s = NurbsSurface(3, 3, kn.periodic_uniform(nu, 3), kn.clamped_uniform(rows, 3), P, periodic_u=True)
    view = ModelView(ViewFrame(0.0, AXIS, BASE, SCALE), SIZE, SIZE)
    return Model("ball", (Part("part_00", s, (zc - radius, zc + radius)),), (view,))


def ear_stroke(mask, r0=60.0, r1=120.0, height_px=20.0):
    """(k, 2): a bump leaving the right outline of `mask` at row r0, height_px out at its middle,
    back on the outline at row r1 (an ear drawn on a head in the front view, paper Fig. 12)."""
    rows = np.linspace(r0, r1, 150)
    base = np.interp(rows, np.arange(SIZE) + 0.5, right_edge(mask, range(SIZE)))
    return np.column_stack([base + height_px * np.sin(np.pi * (rows - r0) / (r1 - r0)) ** 2, rows])


def test_a_stroke_outside_the_silhouette_pulls_the_outline_out_to_it(mask_renderer):
    """Paper Fig. 12: one stroke in the front view, up to 20 px outside the outline, adds an ear."""
    model = ball_model()
    before0 = mask_renderer(model, 0.0)
    points = ear_stroke(before0)
    result = apply_strokes(model, [ContourStroke("ear", 0.0, 0, tuple(map(tuple, points)))])
    rep = result.reports[0]
    assert rep.status == "applied" and rep.residual_px < 1.0, rep.to_dict()
    after0 = mask_renderer(result.model, 0.0)
    rows = np.arange(62, 119)
    want = np.interp(rows + 0.5, points[:, 1], points[:, 0])
    assert (want - right_edge(before0, rows)).max() > 19.0                 # it was outside
    assert np.abs(right_edge(after0, rows) - want).max() <= 1.5
    below = np.arange(125, 190)                                              # the rest stays
    assert np.abs(right_edge(after0, below) - right_edge(before0, below)).max() <= 1.0
    # at 90 degrees the ear points at the viewer: the outline moves by a pixel at most
    b90, a90 = mask_renderer(model, 90.0), mask_renderer(result.model, 90.0)
    assert np.array_equal(b90.any(1), a90.any(1))
    for r in np.flatnonzero(b90.any(1)):
        c0, c1 = np.flatnonzero(b90[r]), np.flatnonzero(a90[r])
        assert abs(c0[0] - c1[0]) <= 1 and abs(c0[-1] - c1[-1]) <= 1


def test_each_solve_round_hands_out_its_model_on_the_way_to_the_stroke(mask_renderer):
    """apply_strokes' preview, the GUI's first look at a large stroke: the model after each solve
    round of the last stroke. A 30 px ear takes three rounds; each model's outline is nearer the
    stroke than the one before, and the last is the model returned. With a point stroke last,
    none is handed out."""
    model = ball_model()
    before0 = mask_renderer(model, 0.0)
    points = ear_stroke(before0, height_px=30.0)
    ear = ContourStroke("ear", 0.0, 0, tuple(map(tuple, points)))
    seen = []
    result = apply_strokes(model, [ear], preview=seen.append)
    assert len(seen) == result.reports[0].details["iterations"] == 3
    rows = np.arange(62, 119)
    want = np.interp(rows + 0.5, points[:, 1], points[:, 0])
    off = [np.abs(right_edge(mask_renderer(m, 0.0), rows) - want).max() for m in [model] + seen]
    assert off[0] > 29.0 and all(a > b for a, b in zip(off, off[1:])), off
    assert off[1] < off[0] / 2                                   # the first round: most of the way
    assert np.array_equal(seen[-1].parts[0].surface.control_points, result.model.parts[0].surface.control_points)
    late = []
    apply_strokes(model, [ear, PointStroke("p", 0.0, 0, (200.0, 120.0), (205.0, 120.0))], preview=late.append)
    assert late == []


def test_closed_strokes_open_the_gap_between_overlapping_parts(mask_renderer):
    """Two balls (two parts) overlapping in the front view, drawn as two smaller discs 8 px apart:
    each part's hidden inner extremes cover the gap, and are pulled back to their own disc."""
    s = ball_model(radius=0.6, zc=1.2).parts[0].surface

    def ball_at(dx):
        P = s.control_points
        P[..., 0] += dx
        return NurbsSurface(3, 3, s.knots_u, s.knots_v, P, periodic_u=True)

    model = Model("two", (Part("a", ball_at(-0.5), (0.6, 1.8)), Part("b", ball_at(0.5), (0.6, 1.8))),
                  ball_model().views)
    t = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    strokes = [ContourStroke(f"disc{k}", 0.0, 0, tuple(zip(AXIS + SCALE * (cx + 0.45 * np.cos(t)),
                                                          BASE - SCALE * (1.2 + 0.45 * np.sin(t)))), closed=True)
               for k, cx in enumerate((-0.5, 0.5))]
    before = mask_renderer(model, 0.0)
    after = mask_renderer(apply_strokes(model, strokes).model, 0.0)
    for r in range(126, 155):                            # the rows within 0.18 of the centres
        half = 0.45 * np.sqrt(1 - ((BASE - r - 0.5) / SCALE - 1.2) ** 2 / 0.45 ** 2)
        want = AXIS + SCALE * np.array([-0.5 - half, -0.5 + half, 0.5 - half, 0.5 + half])
        assert np.flatnonzero(np.diff(before[r].astype(int))).size == 2          # one run before
        ends = np.flatnonzero(np.diff(np.r_[0, after[r].astype(int), 0]))       # run starts, ends
        assert ends.size == 4 and np.abs(ends - want).max() <= 1.5, (r, ends, want)


def test_an_inward_stroke_cuts_the_outline_in(mask_renderer):
    model = cylinder_model()
    points, edge = bulge(model, 30.0, height_px=-6.0)
    stroke = ContourStroke("in", 30.0, 0, tuple(map(tuple, points)))
    result = apply_strokes(model, [stroke])
    after = mask_renderer(result.model, 30.0)
    rows = np.arange(95, 166)
    want = np.interp(rows + 0.5, points[:, 1], points[:, 0])
    assert np.nanmax(np.abs(right_edge(after, rows) - want)) <= 1.0


def test_a_stroke_far_from_any_contour_is_reported_and_skipped():
    model = cylinder_model()
    far = ((10.0, 20.0), (12.0, 60.0), (11.0, 90.0))
    result = apply_strokes(model, [ContourStroke("far", 0.0, 0, far)])
    rep = result.reports[0]
    assert rep.status == "skipped"
    assert any("no apparent contour" in w for w in rep.warnings)
    assert result.model.parts[0].surface is model.parts[0].surface


def test_conflicting_strokes_converge_with_a_warning():
    model = cylinder_model()
    out, _ = bulge(model, 0.0, 8.0)
    inward, _ = bulge(model, 0.0, -8.0)
    strokes = [ContourStroke("out", 0.0, 0, tuple(map(tuple, out))),
               ContourStroke("in", 0.0, 0, tuple(map(tuple, inward))),
               Point3DStroke("p1", (0.0, -0.6, 1.3), (0.0, -0.7, 1.3)),
               Point3DStroke("p2", (0.0, -0.6, 1.3), (0.0, -0.5, 1.3))]
    result = apply_strokes(model, strokes)                   # never raises
    assert all(np.all(np.isfinite(p.surface.control_points)) for p in result.model.parts)
    assert [r.status for r in result.reports] == ["applied"] * 4
    assert any("conflicts" in w for w in result.reports[0].warnings)       # "in" undid "out"
    assert any("conflicts" in w for w in result.warnings)
    for r in result.reports:
        assert r.residual_px is not None and np.isfinite(r.residual_px)


def test_a_contour_stroke_is_fitted_once_for_its_solve_and_the_conflict_check(monkeypatch):
    """The conflict check measures every stroke again on the final model: with the fit it
    already has, not a second one (nor a third for the next run over the same strokes)."""
    fits = []

    class CountedFit(StrokeCurve):
        def __init__(self, points, closed=False):
            fits.append(len(points))
            super().__init__(points, closed=closed)

    monkeypatch.setattr(apply_module, "StrokeCurve", CountedFit)
    apply_module._stroke_curve.cache_clear()
    model = cylinder_model()
    out, _ = bulge(model, 0.0, 8.0)
    inward, _ = bulge(model, 0.0, -8.0)
    strokes = [ContourStroke("out", 0.0, 0, tuple(map(tuple, out))),
               ContourStroke("in", 0.0, 0, tuple(map(tuple, inward)))]
    first = apply_strokes(model, strokes)
    assert any("conflicts" in w for w in first.reports[0].warnings)    # the check measured them
    again = apply_strokes(model, strokes)
    assert len(fits) == 2
    assert [r.residual_px for r in again.reports] == [r.residual_px for r in first.reports]
    apply_module._stroke_curve.cache_clear()                 # no counted fits for later tests


def test_conflicting_strokes_solved_together_compromise(mask_renderer):
    """The front view asks the right outline for a 6 px bulge; the back view sees the same outline
    (mirrored) and asks for none. Both cannot be met: the residuals add up to at least the
    conflict, the outline stays between the two requests, and the kept round is no worse than
    the start (each stroke alone is met to half a pixel)."""
    model = cylinder_model()
    f = model.views[0].frame
    out, edge = bulge(model, 0.0, 6.0)
    flat = np.column_stack([np.full(len(out), 2 * f.axis_x - edge), out[:, 1]])
    targets = [ContourTarget(f, SIZE, SIZE, StrokeCurve(out)),
               ContourTarget(ViewFrame(180.0, f.axis_x, f.baseline_y, f.scale), SIZE, SIZE, StrokeCurve(flat))]
    new, outs = deform_to_contours(model, targets)
    assert np.all(np.isfinite(new.parts[0].surface.control_points))
    assert [o.status for o in outs] == ["applied"] * 2
    for alone in targets:
        assert deform_to_contours(model, [alone])[1][0].residual_px < 1.0
    res = [o.residual_px for o in outs]
    assert sum(res) >= 3.0, res                              # the conflict: the bulge's RMS is 3.7 px
    assert np.mean(res) <= np.mean([o.initial_px for o in outs]) + 1e-9
    rows = np.arange(92, 169)
    want = np.interp(rows + 0.5, out[:, 1], out[:, 0])
    got = right_edge(mask_renderer(new, 0.0), rows)
    assert np.all(got >= edge - 1.0) and np.all(got <= want + 1.0)
    back = mask_renderer(new, 180.0)
    mirrored = np.array([2 * f.axis_x - np.flatnonzero(back[r])[0] for r in rows])
    assert np.abs(mirrored - got).max() <= 1.0               # one outline, seen from both sides


def lumpy_cylinder(seed=0):
    """The cylinder with radial noise: horizontal sections whose rims are not known in closed form."""
    s = cylinder_model().parts[0].surface
    P = s.control_points
    P[:, 1:-1, :2] *= 1 + 0.05 * np.random.default_rng(seed).normal(size=P[:, 1:-1, :1].shape)
    return NurbsSurface(3, 3, s.knots_u, s.knots_v, P, periodic_u=True)


def test_the_strokes_generator_is_the_outermost_roots_of_core_contours():
    """ContourGrid.extreme_points (what contour strokes match) against contour_points (every root
    on every section): per view and section, its two roots are the ones that project furthest
    left and right, and they are converged to |n.d| <= 1e-9."""
    from toonstudio.core.contours import ACCEPT, contour_points

    s = lumpy_cylinder()
    state = ModelContours(Model("lumpy", (Part("p", s, (0.2, 2.4)),), cylinder_model().views))
    grid = state.grids[0]
    angles = (0.0, 37.0, 90.0, 200.0)
    frames = [ViewFrame(a, AXIS, BASE, SCALE) for a in angles]
    found = grid.extreme_points(np.array([f.view_dir for f in frames]), 0.0, tol=ACCEPT)
    for f, cp in zip(frames, found):
        d = f.view_dir
        assert np.abs(cp.normal @ d).max() <= 1e-9 and cp.residual.max() <= 1e-9
        ref = contour_points(s, d, vs=grid.vs, per_span=8)
        assert np.abs(ref.normal @ d).max() <= 1e-9
        secs = np.unique(ref.section)
        assert np.array_equal(np.unique(cp.section), secs)
        off = []
        for j in secs:
            theirs = f.project(ref.xyz[ref.section == j])[:, 0]
            mine = np.sort(f.project(cp.xyz[cp.section == j])[:, 0])
            assert mine.size == 2
            off.append(np.abs(mine - [theirs.min(), theirs.max()]))
        # where two bumps of a section's outline lie within one sample of each other, the root
        # next to the extreme sample can be the inner one: off by the bump's depth
        off = np.concatenate(off)
        assert np.mean(off < 1e-6) > 0.97 and off.max() < 0.1, (np.mean(off < 1e-6), off.max())


def test_a_moved_grid_is_the_grid_of_the_moved_surface():
    from toonstudio.core.contours import ContourGrid

    s = cylinder_model().parts[0].surface
    grid = ContourGrid(s, per_span=3)
    lumpy = lumpy_cylinder()
    moved, fresh = grid.moved(lumpy), ContourGrid(lumpy, grid.vs, us=grid.us)
    assert moved.surface is lumpy and moved.outward == fresh.outward == 1.0
    assert np.allclose(moved.S, fresh.S, atol=1e-13) and np.allclose(moved.N, fresh.N, atol=1e-12)
    d = np.array([[1.0, 0.3, 0.0]])
    a, b = moved.extreme_points(d)[0], fresh.extreme_points(d)[0]
    assert np.allclose(a.xyz, b.xyz, atol=1e-12)
    other = NurbsSurface(3, 3, kn.periodic_uniform(50, 3), s.knots_v, s.control_points[::2], periodic_u=True)
    with pytest.raises(ValueError, match="knots"):
        grid.moved(other)


@pytest.mark.parametrize("rows, lip", [(80, 2.5), (107, 4.0), (40, 1.0)])
def test_outward_sign_of_a_part_with_a_flat_cap(rows, lip):
    """A closed cylinder whose last row before the top pole flares out (as the hull's flat caps
    make): u turns counter-clockwise about +z and v runs up, so Su x Sv points out."""
    from toonstudio.core.contours import ContourGrid, outward_sign

    th = np.arange(100) / 100 * 2 * np.pi
    z = np.concatenate([[0.0], np.linspace(0.01, 1.79, rows - 3), [1.795, 1.8]])
    r = np.full(rows, 0.3)
    r[0], r[1], r[-2], r[-1] = 0.0, 0.05, 0.3 * lip, 0.0
    P = np.stack([np.cos(th)[:, None] * r, np.sin(th)[:, None] * r, np.broadcast_to(z, (100, rows))], -1)
    s = NurbsSurface(3, 3, kn.periodic_uniform(100, 3), kn.clamped_uniform(rows, 3), P, periodic_u=True)
    assert outward_sign(s) == 1.0 and ContourGrid(s).outward == 1.0
    flipped = NurbsSurface(3, 3, s.knots_u, s.knots_v, P[::-1], periodic_u=True)
    assert outward_sign(flipped) == -1.0


def test_moved_outline_points_silhouette_is_exact_for_undeformed_parts():
    from toonstudio.reconstruction.raster import model_mask

    model = cylinder_model()
    f = model.views[0].frame
    mine = ModelContours(model, ContourSettings(sections_per_row=2)).mask(f, SIZE, SIZE)
    ref = model_mask(model, f, SIZE, SIZE) > 127
    assert (mine != ref).sum() <= 0.01 * ref.sum()


def test_remembered_mask_runs_follow_a_moved_part():
    """ModelContours remembers each part's silhouette runs per window while its surface stays: after
    one part moves, the mask (whole or windowed) is exactly a fresh ModelContours' of the new
    model, and parts beside the window add nothing to it."""
    from dataclasses import replace

    model = cylinder_model()
    ball = ball_model().parts[0]
    shifted = NurbsSurface(3, 3, ball.surface.knots_u, ball.surface.knots_v,
                           ball.surface.control_points + [1.1, 0.0, 0.0], periodic_u=True)
    two = replace(model, parts=(model.parts[0], replace(ball, name="part_01", surface=shifted)))
    f = two.views[0].frame
    state = ModelContours(two)
    windows = [None, (20, 30, 140, 200), (190, 40, 256, 120)]      # all; the cylinder's; the ball's
    before = [state.mask(f, SIZE, SIZE, w) for w in windows]
    assert before[0].sum() > before[1].sum() > 0 and before[2].any()
    moved = replace(two, parts=(replace(two.parts[0], surface=lumpy_cylinder()), two.parts[1]))
    state.sync(moved)
    fresh = ModelContours(moved)
    for w, old in zip(windows, before):
        got = state.mask(f, SIZE, SIZE, w)
        assert np.array_equal(got, fresh.mask(f, SIZE, SIZE, w))
        if w is not None and w[0] >= 190:                    # beside the cylinder: only the ball
            assert np.array_equal(got, old)
    assert not np.array_equal(state.mask(f, SIZE, SIZE, windows[1]), before[1])


def test_nearest_stroke_samples_are_exactly_the_k_d_trees():
    """StrokeCurve's nearest-sample search (NearestSample, numpy) finds what scipy's k-d tree
    finds, distance and index, bit for bit: near the stroke, far from it, for short strokes
    (fewer samples than one run), long ones, and a closed loop that crosses itself (points near
    its seam and between its branches)."""
    from scipy.spatial import cKDTree

    from toonstudio.refinement.stroke_curve import NearestSample

    rng = np.random.default_rng(3)
    t = np.linspace(0.0, 2 * np.pi, 3000, endpoint=False)
    loop = 300.0 + 200.0 * np.column_stack([np.cos(t), np.sin(3 * t) + 0.1 * np.cos(t)])   # closed, crossing itself
    walks = [np.cumsum(rng.normal(scale=0.5, size=(n, 2)), axis=0) for n in (1, 2, 31, 32, 33, 96, 97, 500, 4000)]
    for samples in walks + [loop]:
        n = len(samples)
        for spread in (0.3, 5.0, 80.0):
            points = samples[rng.integers(n, size=400)] + rng.normal(scale=spread, size=(400, 2))
            distance, index = NearestSample(samples).query(points)
            want_distance, want_index = cKDTree(samples).query(points)
            assert np.array_equal(index, want_index) and np.array_equal(distance, want_distance), (n, spread)
    assert NearestSample(samples).query(np.zeros((0, 2)))[1].shape == (0,)


@pytest.mark.slow
def test_a_contour_stroke_needs_no_scipy_spatial():
    """A contour stroke's solve imports no scipy.spatial (0.1 s of a cold run's start-up): one
    fresh interpreter reconstructs the sample and pushes its right outline out."""
    import subprocess
    import sys

    code = ("import sys\n"
            "import numpy as np\n"
            "from toonstudio import pipeline\n"
            "from toonstudio.io.project import load_project\n"
            "from toonstudio.resources import sample_project\n"
            "from toonstudio.refinement.apply import apply_strokes\n"
            "from toonstudio.refinement.contour_deform import ModelContours\n"
            "from toonstudio.refinement.strokes import ContourStroke, RefineSettings\n"
            "project = load_project(sample_project())\n"
            "model = pipeline.run(pipeline.RebuildRequest(project, project.settings)).model\n"
            "view = model.views[0]\n"
            "mask = ModelContours(model).mask(view.frame, view.width, view.height)\n"
            "rows = np.arange(150, 231)\n"
            "cols = [np.flatnonzero(mask[r])[-1] + 4.0 for r in rows]\n"
            "stroke = ContourStroke('b', 0.0, 0, tuple(zip(cols, (rows + 0.5).tolist())))\n"
            "result = apply_strokes(model, [stroke], RefineSettings(hold_views=False))\n"
            "assert result.reports[0].status == 'applied', result.reports[0]\n"
            "print('scipy.spatial' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=300)
    assert out.stdout.split() == ["False"], out.stdout
