"""Lines mode: NURBS apparent contours drawn with hidden lines removed, against analytic truth."""
from dataclasses import replace

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from render_shapes import nurbs_sphere, one_part_model

from toonstudio.render.lines import LineStyle, Stroke, boundary_mask, fragment_parts
from toonstudio.render.model_views import camera_for
from toonstudio.render.svg import lines_svg, read_svg_paths

C = np.array([0.0, 0.0, 1.4])
R = 1.0
SCALE = 80.0


def ink_of(img):
    """(H, W) ink coverage in [0, 1] of a black-on-white RGBA drawing."""
    return 1.0 - img[..., :3].astype(float).mean(-1) / 255


def densify(xy, step=0.25):
    """Points every `step` px along a polyline (m, 2), so that segments are checked, not only vertices."""
    out = [xy[:1]]
    for a, b in zip(xy[:-1], xy[1:]):
        n = max(1, int(np.ceil(np.hypot(*(b - a)) / step)))
        out.append(a + (b - a) * (np.arange(1, n + 1) / n)[:, None])
    return np.vstack(out)


def centre_px(cam, c=C):
    return cam.project(np.asarray(c)[None])[0]


def polar(img, cam, c=C):
    h, w = img.shape[:2]
    cy, cx = np.mgrid[0:h, 0:w] + 0.5
    cc = centre_px(cam, c)
    return np.hypot(cx - cc[0], cy - cc[1]), np.arctan2(cy - cc[1], cx - cc[0])


@pytest.mark.parametrize("angle,elevation", [(0, 0), (37, 0), (120, 25), (250, -40), (10, 89)])
def test_sphere_outline_lies_on_its_circle(model_renderer, angle, elevation):
    """The sphere's drawn outline: stroke centre within 1 px of the analytic circle, all ink in a
    band of the stroke's width around it, no gaps, no other ink."""
    model = one_part_model([nurbs_sphere(R, C)], height=400, baseline_y=300, scale=SCALE)
    cam = camera_for(model, angle, 0, None, elevation)
    img = model_renderer.render(model, cam, "lines")
    assert img.shape == (400, 256, 4) and img.dtype == np.uint8
    ink = ink_of(img)
    rad, th = polar(img, cam)
    r_px = R * SCALE
    assert ink[np.abs(rad - r_px) > 3].max() < 0.02              # line_width 2: half 1 + AA
    bins = ((th + np.pi) / (2 * np.pi) * 180).astype(int) % 180
    ring = np.abs(rad - r_px) < 3
    for b in range(180):
        sel = ring & (bins == b)
        assert ink[sel].sum() > 0.8, f"gap in the outline at bin {b}"
        centre = (ink[sel] * rad[sel]).sum() / ink[sel].sum()
        assert abs(centre - r_px) <= 1.0, (b, centre)


@pytest.mark.parametrize("width", [1.0, 2.0, 4.0])
def test_line_width_is_settable(model_renderer, width):
    model = one_part_model([nurbs_sphere(R, C)], scale=SCALE)
    cam = camera_for(model, 30)
    drawing = model_renderer.render_lines(model, cam, replace(LineStyle(), line_width=width))
    ink = ink_of(drawing.image)
    measured = ink.sum() / (2 * np.pi * R * SCALE)               # ink area per unit length
    assert abs(measured - width) <= 0.2 * width + 0.15, measured


def test_transparent_background(model_renderer):
    model = one_part_model([nurbs_sphere(R, C)], scale=SCALE)
    img = model_renderer.render(model, camera_for(model, 0), "lines", transparent=True)
    assert img[0, 0, 3] == 0
    drawn = img[..., 3] > 0
    assert drawn.sum() > 500 and np.all(img[drawn][:, :3] == 0)


def test_hidden_lines_are_removed(model_renderer):
    """A small sphere in front of a big one: the big outline behind the small disc is not drawn;
    the small sphere's outline is drawn all round, also where it lies over the big sphere."""
    front_c = np.array([0.9, -1.5, 1.2])                         # viewer at 0 deg looks along +y
    model = one_part_model([nurbs_sphere(R, C), nurbs_sphere(0.6, front_c)], scale=SCALE)
    cam = camera_for(model, 0)
    ink = ink_of(model_renderer.render(model, cam, "lines"))
    rad_f, th_f = polar(ink[..., None], cam, front_c)
    rad_b, _ = polar(ink[..., None], cam, C)
    inside_front = rad_f < 0.6 * SCALE - 3
    assert ink[inside_front].max() < 0.02                      # no hidden line shows through
    ring_f = np.abs(rad_f - 0.6 * SCALE) < 2.5
    bins = ((th_f + np.pi) / (2 * np.pi) * 90).astype(int) % 90
    assert all(ink[ring_f & (bins == b)].sum() > 0.8 for b in range(90))
    back_visible = (np.abs(rad_b - SCALE) < 2.5) & (rad_f > 0.6 * SCALE + 3)
    assert ink[back_visible].sum() > 0.8 * 2 * (2 * np.pi * SCALE) * 0.7


def test_part_boundary_where_parts_meet(model_renderer):
    """Two spheres crossing at the same depth: their visible intersection curve is drawn."""
    model = one_part_model([nurbs_sphere(R, C), nurbs_sphere(0.7, C + (0.9, 0, 0))], scale=SCALE)
    cam = camera_for(model, 0)
    ink = ink_of(model_renderer.render(model, cam, "lines"))
    x0 = (1 - 0.49 + 0.81) / 1.8                                # plane of the intersection circle
    col = cam.project(np.array([[x0, 0, 0]]))[0, 0]
    half = np.sqrt(1 - x0 ** 2) * SCALE
    row_c = centre_px(cam)[1]
    rows = np.arange(int(row_c - 0.8 * half), int(row_c + 0.8 * half))
    band = ink[rows][:, int(col) - 3:int(col) + 4]
    assert np.all(band.sum(1) > 0.8)
    without = model_renderer.render_lines(model, cam, replace(LineStyle(), boundaries=False)).image
    assert ink_of(without)[rows][:, int(col) - 3:int(col) + 4].sum(1).max() < 0.1


def test_edited_surface_is_drawn_anew(model_renderer):
    s = nurbs_sphere(R, C)
    model = one_part_model([s], scale=SCALE)
    cam = camera_for(model, 0)
    a = model_renderer.render(model, cam, "lines")
    s.control_points = (s.control_points - C) * 0.5 + C                 # edited in place
    b = model_renderer.render(model, cam, "lines")
    rad, _ = polar(b, cam)
    assert np.abs(a.astype(int) - b).max() > 100
    assert ink_of(b)[np.abs(rad - 0.5 * SCALE) < 2].sum() > 0.8 * 2 * np.pi * 0.5 * SCALE


@settings(max_examples=12, deadline=None)
@given(st.floats(0, 360), st.floats(-60, 60), st.booleans())
def test_sphere_svg_is_a_circle(model_renderer, angle, elevation, bezier):
    """The SVG of a sphere at any angle: every path point within 0.5 px of the right circle,
    and the paths go all the way round."""
    model = one_part_model([nurbs_sphere(R, C)], height=400, baseline_y=300, scale=SCALE)
    cam = camera_for(model, angle, 0, None, elevation)
    drawing = model_renderer.render_lines(model, cam)
    text = lines_svg(drawing.strokes, drawing.width, drawing.height, drawing.line_width, bezier=bezier)
    assert 'viewBox="0 0 256 400"' in text
    pts = np.vstack([densify(p) for p in read_svg_paths(text)])
    cc = centre_px(cam)
    rad = np.hypot(pts[:, 0] - cc[0], pts[:, 1] - cc[1])
    assert np.abs(rad - R * SCALE).max() <= 0.5
    th = np.sort(np.arctan2(pts[:, 1] - cc[1], pts[:, 0] - cc[0]))
    gaps = np.diff(np.r_[th, th[0] + 2 * np.pi])
    assert gaps.max() < np.radians(1)


def test_sample_reads_cleanly(model_renderer, bruno):
    """The bundled sample in lines mode: an outline close to the mask's, no specks, white paper."""
    model = bruno.model
    for angle, elevation in [(0, 0), (22.5, 0), (90, 0), (200, 15)]:
        cam = camera_for(model, angle, 0, None, elevation)
        img = model_renderer.render(model, cam, "lines")
        ink = ink_of(img) > 0.5
        n, lab, stats, _ = cv2.connectedComponentsWithStats(ink.astype(np.uint8), connectivity=8)
        assert n > 1
        for i in np.flatnonzero(stats[1:, cv2.CC_STAT_AREA] < 6) + 1:   # no specks: small bits
            near = cv2.dilate((lab == i).astype(np.uint8), np.ones((7, 7), np.uint8)) > 0
            assert (ink & near & (lab != i)).any(), (angle, stats[i])    # only beside a line
        mask = (model_renderer.render(model, cam, "mask") > 0).astype(np.uint8)
        edge = mask > cv2.erode(mask, np.ones((3, 3), np.uint8))
        near_ink = cv2.dilate(ink.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
        assert near_ink[edge].mean() > 0.97, near_ink[edge].mean()  # the outline is drawn...
        far = ~(cv2.dilate(mask.astype(np.uint8), np.ones((9, 9), np.uint8)) > 0)
        assert np.all(img[far][:, :3] == 255)                       # ...and nothing off the figure


def test_fragments_and_boundary_mask():
    ids = np.array([[0, 0, 1, 1], [0, 0, 1, 1], [-1, -1, -1, -1]])
    depth = np.array([[1.0, 1, 1, 5], [1, 1, 1, 1], [np.inf] * 4])
    b = boundary_mask(ids, depth, 0.5)
    assert b.tolist() == [[False, True, False, False], [False, True, False, False], [False] * 4]
    s = Stroke(0, np.array([[0, 0], [3, 4]], float))
    assert s.length == 5


def test_sample_fragments_are_slivers(bruno):
    frag = fragment_parts(bruno.model)
    model = bruno.model
    scale = model.views[0].frame.scale
    tall = np.array([(p.z_range[1] - p.z_range[0]) * scale for p in model.parts])
    assert np.all(tall[frag] < 3.5) and np.all(tall[~frag] >= 3.5)
    assert (~frag).sum() >= 3                                       # legs, body and more remain


@pytest.mark.parametrize("angle", [0, 37, 120])
def test_no_line_where_one_part_runs_on_into_the_next(model_renderer, angle):
    """An egg cut into two parts at z 1.4 that share the sections next to the cut (as a part
    bridged across a merge shares the merged sections with its neighbour), each lofted with pole
    caps half a slice beyond: the surface runs on smoothly there, so nothing is drawn across the
    junction (no boundary, no cap rim), and the outline goes on past it."""
    from toonstudio.reconstruction.build import JUMP_PX, capped_loft
    from toonstudio.nurbs import knots

    n, step = 48, 1 / SCALE                                     # a slice a pixel, as drawings give
    th = 2 * np.pi * np.arange(n) / n
    zs = np.arange(0.45, 2.35, step)
    r = np.sqrt(np.clip(1 - (zs - 1.4) ** 2, 0, None))
    rings = r[:, None, None] * np.stack([0.8 * np.cos(th), 0.6 * np.sin(th)], 1)[None]
    lower = zs <= 1.4 + 1e-9
    parts = [capped_loft(rings[m], zs[m], step / 2, knots.periodic_uniform(n, 3), 1.0, JUMP_PX / SCALE)
             for m in (lower | np.roll(lower, 1), ~lower | np.roll(~lower, -1))]
    model = one_part_model(parts, height=256, baseline_y=240, scale=SCALE)
    cam = camera_for(model, angle)
    ink = ink_of(model_renderer.render(model, cam, "lines"))
    row = int(cam.project(np.array([[0, 0, 1.4 + step / 2]]))[0, 1])
    mask = model_renderer.render(model, cam, "mask") > 0
    band = mask[row - 4:row + 5]
    inner = cv2.erode(mask.astype(np.uint8), np.ones((13, 13), np.uint8))[row - 4:row + 5] > 0
    assert inner.any(axis=1).all()
    assert ink[row - 4:row + 5][inner].max() < 0.1                 # no junction line
    edge = band & ~(cv2.erode(mask.astype(np.uint8), np.ones((3, 3), np.uint8))[row - 4:row + 5] > 0)
    assert ink[row - 4:row + 5][edge].mean() > 0.5                  # the outline goes on past it


def test_a_step_ledge_inside_the_figure_is_not_drawn_but_its_shoulders_are(model_renderer):
    """A wide cylinder (radius 1) under a narrow one (0.5) as one lofted part, sections a pixel
    apart: the ledge between them is a straight step piece (reconstruction.build.capped_loft). Seen
    side-on, its rim in front of the narrow cylinder is a line across the figure: not drawn; the
    shoulders beside the narrow cylinder are the outline: drawn."""
    from toonstudio.reconstruction.build import JUMP_PX, capped_loft
    from toonstudio.nurbs import knots

    n, step = 48, 1 / SCALE
    th = 2 * np.pi * np.arange(n) / n
    zs = np.arange(0.2, 2.4, step)
    r = np.where(zs < 1.2, 1.0, 0.5)
    rings = r[:, None, None] * np.stack([np.cos(th), np.sin(th)], 1)[None]
    model = one_part_model([capped_loft(rings, zs, step / 2, knots.periodic_uniform(n, 3), 1.0, JUMP_PX / SCALE)],
                           height=256, baseline_y=240, scale=SCALE)
    cam = camera_for(model, 30)
    ink = ink_of(model_renderer.render(model, cam, "lines"))
    x0 = cam.project(np.zeros((1, 3)))[0, 0]
    row = int(cam.project(np.array([[0, 0, 1.2]]))[0, 1])
    cols = np.arange(ink.shape[1]) + 0.5 - x0
    band = ink[row - 3:row + 4]
    front = np.abs(cols) < 0.4 * SCALE
    shoulders = (np.abs(cols) > 0.6 * SCALE) & (np.abs(cols) < 0.9 * SCALE)
    assert band[:, front].max() < 0.1
    assert band[:, shoulders].max(axis=0).min() > 0.5


def test_outline_gaps_close_the_figure_outline():
    """A disc's coverage with strokes along its upper half only: the gap strokes run along the
    lower half (every 4 degrees reached within 1.5 px) and lie on the circle within 1 px."""
    from toonstudio.render.lines import outline_gaps

    size, rad, k = 160, 50.0, 2
    yy, xx = np.mgrid[0:size * k, 0:size * k] + 0.5
    inside = np.hypot(xx / k - 80, yy / k - 80) < rad
    depth = np.where(inside, 1.0, np.inf).astype(np.float32)
    ids = np.where(inside, 0, -1).astype(np.int32)
    t = np.linspace(np.pi, 2 * np.pi, 200)                          # rows grow downwards: the top
    upper = Stroke(3, np.stack([80 + rad * np.cos(t), 80 + rad * np.sin(t)], 1))
    gaps = outline_gaps(ids, depth, k, (0, 0), [3], [upper], size, size, 6.0)
    assert gaps and all(g.part == 3 for g in gaps)
    pts = np.vstack([densify(g.xy) for g in gaps])
    assert np.abs(np.hypot(pts[:, 0] - 80, pts[:, 1] - 80) - rad).max() < 1.0
    want = np.deg2rad(np.arange(4, 180, 4))
    probe = np.stack([80 + rad * np.cos(want), 80 + rad * np.sin(want)], 1)
    assert np.linalg.norm(probe[:, None] - pts[None], axis=2).min(axis=1).max() < 1.5


def with_a_fragment(model):
    """The model and a part 2 px tall beside its last one (a slice or two of the hull, as the
    sample's slivers were before they were absorbed)."""
    last = model.parts[-1]
    lo, hi = last.z_range
    mid, half = (lo + hi) / 2, 1.0 / model.views[0].frame.scale
    net = last.surface.control_points.copy()
    net[..., 2] = mid + (net[..., 2] - mid) * (2 * half / (hi - lo))
    net[..., 0] += 0.3
    s = last.surface
    flat = type(s)(s.degree_u, s.degree_v, s.knots_u, s.knots_v, net, s.weights if s.rational else None,
                   s.periodic_u, s.periodic_v)
    return replace(model, parts=model.parts + (replace(last, name="fragment", surface=flat,
                                                        z_range=(mid - half, mid + half)),))


def test_line_drawing_coverage_is_the_mask(model_renderer, bruno):
    """At output resolution the hidden-line buffers' coverage, plus the fragments they leave out,
    is the mask render: the canvas outlines the figure from it without another render."""
    model = with_a_fragment(bruno.model)
    assert fragment_parts(model).tolist() == [False] * len(bruno.model.parts) + [True]
    for angle in (0.0, 67.5):
        cam = camera_for(model, angle)
        one = model_renderer.render_lines(model, cam, replace(model_renderer.line_style, supersample=1))
        np.testing.assert_array_equal(one.coverage, model_renderer.render(model, cam, "mask"))
        two = model_renderer.render_lines(model, cam, replace(model_renderer.line_style, supersample=2))
        assert two.coverage is None


def test_lines_mode_leaves_the_normals_uncomputed(model_renderer, bruno):
    """The line drawing and the mask never light a mesh, so new surfaces' normals wait for a
    shaded frame."""
    fresh = tuple(replace(p, surface=type(p.surface).from_dict(p.surface.to_dict())) for p in bruno.model.parts)
    model = replace(bruno.model, parts=fresh)
    cam = camera_for(model, 30.0)
    model_renderer.render(model, cam, "lines")
    model_renderer.render(model, cam, "mask")
    meshes = model_renderer.meshes(model, cam.scale)
    assert not any("normals" in m.__dict__ for m in meshes)
    model_renderer.render(model, cam, "shaded")
    assert all("normals" in m.__dict__ for m in meshes if len(m.triangles))


def _runs(xy, vis, closed=False, min_px=1.0):
    """`_visible_runs` of one polyline: its runs' points."""
    from toonstudio.render.lines import _visible_runs

    one = np.array([0])
    return [run for _, run in _visible_runs(one, np.array([len(xy)]), np.array([closed]), xy, vis, min_px)]


def test_visibility_flicker_of_single_samples_is_cleaned_before_runs_are_cut():
    """One sample of flipped visibility (depth-test noise along a rim) neither splits a visible
    run in two nor makes a stroke of its own; two samples in a row are a real change."""
    xy = np.c_[np.arange(40.0) * 2, np.zeros(40)]
    vis = np.ones(40, bool)
    vis[[10, 25]] = False                                   # two isolated hidden samples
    (run,) = _runs(xy, vis)
    assert np.array_equal(run, xy)
    vis = np.zeros(40, bool)
    vis[[5, 20]] = True                                     # isolated visible samples
    vis[30:] = True
    (run,) = _runs(xy, vis)
    assert np.array_equal(run, xy[30:])
    vis = np.ones(40, bool)
    vis[10:12] = False                                      # a real gap of two samples stays
    assert [len(r) for r in _runs(xy, vis)] == [10, 28]
    ring = np.vstack([xy, xy[:1]])                          # closed: the run ends on the first point again
    vis = np.ones(40, bool)
    vis[0] = False                                          # hidden only at the seam: one flicker
    vis[17] = False
    (run,) = _runs(xy, vis, closed=True)
    assert np.array_equal(run, ring)


def test_visible_runs_of_lines_laid_end_to_end_stay_apart():
    """Runs never join two lines; a closed line's run across its seam is one run that starts after
    its first hidden point; short runs (extent under min_px) and single points are dropped."""
    from toonstudio.render.lines import _visible_runs

    a = np.c_[np.arange(10.0), np.zeros(10)]                # open, all visible
    b = np.c_[np.cos(np.arange(12) * np.pi / 6), np.sin(np.arange(12) * np.pi / 6)] * 20 + 50   # closed
    c = np.c_[np.zeros(6), np.arange(6.0) * 0.1]            # open, all visible, 0.5 px tall
    xy = np.vstack([a, b, c])
    vis = np.ones(len(xy), bool)
    vis[10 + 4:10 + 6] = False                              # b hidden at its points 4 and 5
    runs = _visible_runs(np.array([0, 10, 22]), np.array([10, 12, 6]), np.array([False, True, False]),
                         xy, vis, 2.0)
    assert [line for line, _ in runs] == [0, 1]
    assert np.array_equal(runs[0][1], a)
    assert np.array_equal(runs[1][1], b[np.r_[6:12, 0:4]])  # from point 6 round to point 3


@pytest.mark.parametrize("px", [1.0, 2.0, 3.0])
def test_within_is_the_chamfer_distance_transform_thresholded(px):
    """lines._within (one dilation) marks exactly the pixels OpenCV's 3x3 chamfer distance puts
    within px of the mask, which the outline tests used to take from distanceTransform."""
    from toonstudio.render.lines import _within

    rng = np.random.default_rng(int(px * 10))
    for density in (0.0, 0.002, 0.02, 0.2):
        mask = (rng.random((50, 70)) < density).astype(np.uint8)
        want = cv2.distanceTransform((mask == 0).astype(np.uint8), cv2.DIST_L2, 3) <= px
        np.testing.assert_array_equal(_within(mask, px) == 1, want)
