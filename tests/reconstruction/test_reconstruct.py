"""Reconstruction from silhouettes to NURBS parts, against analytic shapes and the exact hull."""
import cv2
import numpy as np
import pytest

from toonstudio.core.frame import ViewFrame
from toonstudio.reconstruction.hull import HullError, compute_hull, hull_mask
from toonstudio.core.model import Model, ModelView
from toonstudio.reconstruction.raster import iou, model_mask, part_height_table
from toonstudio.reconstruction.build import (ReconstructionSettings, abrupt_steps, build_parts, capped_loft, fit_sections,
                                             shape_steps,
                                         slice_heights)
from toonstudio.reconstruction.sections import known_directions
from toonstudio.nurbs import NurbsCurve, knots

SIZE, SCALE = 240, 80.0
EGG = (0.1, -0.05, 1.2), (0.8, 0.55, 1.0)   # centre, axes


def ellipsoid_silhouette(frame, centre, axes, size=SIZE):
    """Exact silhouette of an axis-aligned ellipsoid: its shadow is an ellipse."""
    t = np.radians(frame.angle_deg)
    half_width = np.sqrt((axes[0] * np.cos(t)) ** 2 + (axes[1] * np.sin(t)) ** 2)
    cx = frame.axis_x + frame.scale * (centre[0] * np.cos(t) + centre[1] * np.sin(t))
    cy = frame.baseline_y - frame.scale * centre[2]
    c = np.arange(size) + 0.5
    dx = (c[None, :] - cx) / (frame.scale * half_width)
    dy = (c[:, None] - cy) / (frame.scale * axes[2])
    return dx ** 2 + dy ** 2 <= 1.0


def build(frames, sils, **settings):
    parts, _ = build_parts(sils, frames, ReconstructionSettings(**settings), lambda *a: None)
    views = tuple(ModelView(f, s.shape[1], s.shape[0]) for f, s in zip(frames, sils))
    return Model("test", tuple(parts), views)


@pytest.fixture(scope="module")
def egg():
    frames = [ViewFrame(a, SIZE / 2 + 3 * i, 0.9 * SIZE, SCALE * (1 - 0.02 * i))
              for i, a in enumerate([0, 45, 90, 150])]
    sils = [ellipsoid_silhouette(f, *EGG) for f in frames]
    return frames, sils, build(frames, sils)


def test_one_convex_blob_gives_one_part(egg):
    _, _, model = egg
    assert len(model.parts) == 1
    assert model.parts[0].surface.periodic_u and model.parts[0].surface.shape[0] == 100


def test_section_curves_touch_every_outline_and_stay_inside_the_hull(egg):
    """Each fitted section reaches every view's run ends within half a pixel (a pixel for the
    slivers at the tips, under 10 px across, whose spline overshoots are cut), and stays inside
    its hull polygon within half a pixel (the fit's error; the section itself is inside)."""
    frames, sils, _ = egg
    hull = compute_hull(sils, frames, heights=slice_heights(frames[0], SIZE, 1.0))
    polys = [p for comps in hull.slices for p in comps]
    ctrl = fit_sections(polys, known_directions([f.angle_deg for f in frames]), ReconstructionSettings())
    e = np.array([f.direction for f in frames])
    worst_touch = worst_out = 0.0
    for poly, c in zip(polys, ctrl):
        pts = NurbsCurve.closed_uniform(c, 3).evaluate(np.linspace(0, 1, 600, endpoint=False))
        ends = np.r_[(pts @ e.T).max(0) - (poly @ e.T).max(0), (poly @ e.T).min(0) - (pts @ e.T).min(0)]
        # a view's outline is the hull's where the polygon has an edge along it; where other
        # views cut that strip away (near the tips), the hull keeps only a corner there
        proj = np.sort(np.c_[poly @ e.T, -(poly @ e.T)], axis=0)
        ends = ends[proj[-1] - proj[-2] < 1e-9]
        sliver = np.ptp(poly, axis=0).min() * frames[0].scale < 10
        worst_touch = max(worst_touch, np.abs(ends).max() * frames[0].scale / (2 if sliver else 1))
        outside = ~np.array([cv2.pointPolygonTest(poly.astype(np.float32), tuple(p), False) >= 0 for p in pts])
        if outside.any():
            worst_out = max(worst_out, _distance_to_polygon(pts[outside], poly).max() * frames[0].scale)
    assert worst_touch < 0.5 and worst_out < 0.5


def test_surface_slices_are_horizontal_and_follow_the_true_shape(egg):
    """The slices of the surface are horizontal, and nearer the true ellipses than the hull's
    polygons are (the support function interpolated between the views)."""
    frames, sils, model = egg
    surface = model.parts[0].surface
    hull = compute_hull(sils, frames, heights=slice_heights(frames[0], SIZE, 1.0))
    vs, zs = part_height_table(surface)
    lo, hi = model.parts[0].z_range
    (cx, cy, cz), (ax, ay, az) = EGG
    ours, hulls = [], []
    for z, polys in zip(hull.heights, hull.slices):
        if not polys or not lo + 0.05 < z < hi - 0.05:  # the pole caps round the ends off
            continue
        (poly,) = polys
        v = np.interp(z, zs, vs)
        pts = surface.evaluate_grid(np.linspace(0, 1, 400, endpoint=False), np.array([v]))[:, 0]
        assert np.allclose(pts[:, 2], z, atol=1e-9)  # control rows are horizontal
        k = np.sqrt(max(1 - ((z - cz) / az) ** 2, 1e-12))
        radial = lambda p: np.abs(np.hypot((p[:, 0] - cx) / (ax * k), (p[:, 1] - cy) / (ay * k)) - 1) * k
        ours.append(radial(pts[:, :2]).max())
        hulls.append(radial(poly).max())
    assert np.median(ours) < 0.25 * np.median(hulls)


def _distance_to_polygon(points, poly):
    a, b = poly, np.roll(poly, -1, axis=0)
    ab = b - a
    t = np.clip(((points[:, None] - a) * ab).sum(-1) / (ab * ab).sum(-1), 0, 1)
    closest = a + t[..., None] * ab
    return np.linalg.norm(points[:, None] - closest, axis=-1).min(1)


def test_model_reprojects_onto_every_input_view(egg):
    frames, sils, model = egg
    for f, s in zip(frames, sils):
        assert iou(model_mask(model, f, SIZE, SIZE), s) >= 0.99


def test_held_out_angles_beat_the_exact_hull_against_the_truth(egg):
    frames, sils, model = egg
    hull = compute_hull(sils, frames)
    for angle in (22.5, 67.5, 120.0, 200.0):
        f = ViewFrame(angle, frames[0].axis_x, frames[0].baseline_y, frames[0].scale)
        ours = model_mask(model, f, SIZE, SIZE)
        exact_hull = hull_mask(hull, frames[0], angle, SIZE, SIZE)
        truth = ellipsoid_silhouette(f, *EGG)
        assert iou(ours, truth) >= iou(exact_hull, truth) + 0.01  # rounder than the hull, nearer the truth
        assert iou(ours, truth) >= 0.98


def test_two_blobs_give_two_parts_and_a_merge_gives_three():
    frames = [ViewFrame(a, SIZE / 2, 0.9 * SIZE, SCALE) for a in (0, 90)]
    legs = [((-0.6, 0, 0.6), (0.3, 0.3, 0.6)), ((0.6, 0, 0.6), (0.3, 0.3, 0.6))]
    sils = [np.any([ellipsoid_silhouette(f, c, a) for c, a in legs], axis=0) for f in frames]
    assert len(build(frames, sils).parts) == 2
    body = ((0.0, 0.0, 1.6), (0.95, 0.4, 0.6))
    sils = [s | ellipsoid_silhouette(f, *body) for f, s in zip(frames, sils)]
    model = build(frames, sils)
    big = [p for p in model.parts if p.z_range[1] - p.z_range[0] > 0.3]
    assert len(big) == 3
    torso = max(big, key=lambda p: p.z_range[1])
    legs_idx = {model.parts.index(p) for p in big if p is not torso}
    assert set(torso.below) >= legs_idx


def test_views_that_do_not_intersect_fail_clearly():
    frames = [ViewFrame(a, SIZE / 2, 200, SCALE) for a in (0, 60, 120)]
    sils = [ellipsoid_silhouette(f, (0, 0, 1), (0.3, 0.3, 0.5)) for f in frames]
    sils[1] = np.roll(sils[1], 90, axis=1)  # one view drawn far off its marked axis
    with pytest.raises(HullError, match="empty|intersect"):
        build(frames, sils)


def test_settings_are_validated():
    with pytest.raises(ValueError, match="settings.section_ctrl"):
        ReconstructionSettings(section_ctrl=2)
    with pytest.raises(ValueError, match="settings.slice_step_px"):
        ReconstructionSettings(slice_step_px=0)
    # values that would run a reconstruction out of memory, or overflow, are refused up front
    for name, value in (("section_samples", 10 ** 9), ("gap_px", 1e9), ("gap_px", 10 ** 400),
                        ("smoothing", float("inf")), ("min_area_px", float("nan"))):
        with pytest.raises(ValueError, match=rf"settings\.{name}: .* is out of range"):
            ReconstructionSettings(**{name: value})
    with pytest.raises(ValueError, match="settings.section_ctrl: expected a whole number"):
        ReconstructionSettings(section_ctrl=50.5)
    assert ReconstructionSettings(section_ctrl=120.0).section_ctrl == 120


def test_part_surface_caps_and_steps_do_not_bulge():
    """Sections of control radius 1 at z 0..9 and 2 at z 10..19 (a part that a merge widens):
    the surface stays within radius 1 up to z 9 and within 2 everywhere (an interpolant through
    the step, or into a pole, rings past the sections), its poles are the end centroids half a
    slice beyond, and its height is linear in v."""
    n = 40
    th = 2 * np.pi * np.arange(n) / n
    circle = np.stack([np.cos(th), np.sin(th)], 1) + (0.3, -0.2)
    rings = np.concatenate([np.repeat(circle[None], 10, 0), np.repeat(2 * circle[None] - (0.3, -0.2), 10, 0)])
    zs = np.arange(20.0)
    surface = capped_loft(rings, zs, 0.5, knots.periodic_uniform(n, 3), 1.0, jump=0.5)
    vs = np.linspace(0, 1, 801)
    pts = surface.evaluate_grid(np.linspace(0, 1, 200, endpoint=False), vs)        # (u, v, 3)
    assert np.allclose(pts[..., 2], -0.5 + 20 * vs[None], atol=1e-9)               # z linear in v
    radius = np.linalg.norm(pts[..., :2] - (0.3, -0.2), axis=-1)
    assert radius.max() <= 2 + 1e-9
    assert radius[:, pts[0, :, 2] <= 9].max() <= 1 + 1e-9
    assert np.allclose(pts[:, 0, :2], (0.3, -0.2)) and np.allclose(pts[:, -1, :2], (0.3, -0.2))
    sections = [surface.evaluate_grid(np.linspace(0, 1, 200, endpoint=False), np.array([(z + 0.5) / 20]))[:, 0]
                for z in (3, 15)]                    # the sections are interpolated exactly
    ring_curves = [NurbsCurve.closed_uniform(np.c_[r, np.full(n, z)], 3).evaluate(np.linspace(0, 1, 200, endpoint=False))
                   for r, z in ((rings[3], 3.0), (rings[15], 15.0))]
    for got, want in zip(sections, ring_curves):
        assert np.abs(got - want).max() < 1e-9


def test_tessellation_has_a_row_at_every_joint():
    """A mesh of a part cuts no corner at its caps and steps: the curvature-adaptive grid has a
    row at the end sections and both sides of the step (z 0, 9, 10, 19), which an adaptive
    preview of 65 rows would miss."""
    from toonstudio.core.mesh import adaptive_grid

    n = 40
    th = 2 * np.pi * np.arange(n) / n
    circle = np.stack([np.cos(th), np.sin(th)], 1)
    rings = np.concatenate([np.repeat(circle[None], 10, 0), np.repeat(2 * circle[None], 10, 0)])
    surface = capped_loft(rings, np.arange(20.0), 0.5, knots.periodic_uniform(n, 3), 1.0, jump=0.5)
    _, vs = adaptive_grid(surface, 80.0)
    z = surface.evaluate_grid(np.zeros(1), vs)[0, :, 2]
    for section in (0.0, 9.0, 10.0, 19.0):
        assert np.abs(z - section).min() < 1e-9


def test_part_names_follow_the_parts_and_survive_a_new_part_elsewhere():
    """Legs and torso are named by where they are; a ball added at their feet (a new part, the
    first to start) leaves their names, and so their colours, as they were."""
    from toonstudio.core.model import part_colors

    frames = [ViewFrame(a, SIZE / 2, 0.95 * SIZE, SCALE) for a in (0, 45, 90, 135)]
    blobs = [((-0.6, 0, 0.8), (0.3, 0.3, 0.6)), ((0.6, 0, 0.8), (0.3, 0.3, 0.6)),
             ((0.0, 0.0, 1.8), (0.95, 0.4, 0.6))]
    ball = ((0.0, -0.7, 0.15), (0.12, 0.12, 0.12))

    def parts(shapes):
        sils = [np.any([ellipsoid_silhouette(f, c, a) for c, a in shapes], axis=0) for f in frames]
        return build(frames, sils).parts

    old, new = parts(blobs), parts([ball] + blobs)
    before, after = [p.name for p in old], [p.name for p in new]
    assert before == ["part_h05_right", "part_h05_left", "part_h12"]    # 240 px = 3 units high
    assert after[0] == "part_h01_front" and after[1:] == before
    colours = part_colors(new)
    assert [colours[n] for n in before] == list(part_colors(old).values())


def test_sections_step_by_their_shapes_not_by_their_samples():
    """A ring whose samples slid 3 places along it, the same circle, does not step; one grown by 5
    steps by 5 (to the control polygon's chord error); the loft is cut at the growth only."""
    n = 100
    phi = 2 * np.pi * np.arange(n) / n
    circle = 50.0 * np.stack([np.cos(phi), np.sin(phi)], 1)
    slid, grown = np.roll(circle, 3, axis=0), circle * 55.0 / 50.0
    steps = shape_steps(np.stack([circle, slid, grown]), 4.0, 8)
    assert np.abs(circle - slid).max() > 9.0 and steps[0] < 1e-9
    assert steps[1] == pytest.approx(5.0, abs=0.03)
    # the samples slide 5 places (16 px) at one height, the ring grows at another
    rings = np.stack([circle] * 6 + [np.roll(circle, 5, axis=0)] * 6 + [grown] * 6)
    surface = capped_loft(rings, np.arange(len(rings), dtype=float), 0.5, knots.periodic_uniform(n, 3), 1.0, 4.0)
    triple = np.count_nonzero(np.diff(surface.knots_v) == 0)
    assert triple == 2 * 3 + 2 * 2 + 2 * 2          # the ends, the caps' joins, one straight piece's


def test_only_abrupt_steps_break_the_loft():
    """A level surface steps several pixels a slice, smoothly: it is lofted through. A merge steps
    tens of pixels at once, between slices that barely move: there the loft is cut."""
    ramp = np.linspace(5.0, 9.0, 12)                       # a back's top: 5 to 9 px a slice
    assert not abrupt_steps(ramp, 4.0).any()
    merge = np.r_[np.full(5, 0.5), 40.0, np.full(5, 0.5)]
    assert abrupt_steps(merge, 4.0).tolist() == [False] * 5 + [True] + [False] * 5
    assert not abrupt_steps(np.r_[np.full(5, 0.5), 3.0, np.full(5, 0.5)], 4.0).any()   # under jump
    assert abrupt_steps(np.full(6, 20.0), 4.0).all()       # a run of steps far over jump: a shelf
