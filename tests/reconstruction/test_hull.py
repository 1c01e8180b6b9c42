"""The exact visual hull (paper §2) against independent truth: analytic solids, shapely, toonbench."""
import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from toonstudio.core.frame import ViewFrame
from toonstudio.reconstruction.hull import (HullError, compute_hull, hull_mask, polygon_area,
                                  silhouette_runs)


# A unit sphere seen by every view: scale 400 px/unit, so the equator row's run is exactly
# [axis - 400, axis + 400) in pixel edges, i.e. u in [-1, 1]; the sphere's centre sits on the
# centre of row 500 (continuous row 500.5).
S, AX, BL, ZC, N = 400.0, 500.0, 1000.5, 1.25, 1000


def sphere_silhouette(radius=1.0):
    c = np.arange(N) + 0.5
    cy = BL - S * ZC
    return (c[None, :] - AX) ** 2 + (c[:, None] - cy) ** 2 <= (S * radius) ** 2


def sphere_views(angles):
    sil = sphere_silhouette()
    return [sil] * len(angles), [ViewFrame(a, AX, BL, S) for a in angles]


def is_convex_ccw(p):
    d = np.roll(p, -1, axis=0) - p
    cross = d[:, 0] * np.roll(d[:, 1], -1) - d[:, 1] * np.roll(d[:, 0], -1)
    return bool(np.all(cross > 0))


# ----------------------------------------------------------------------------- frame

def test_frame_conventions():
    f = ViewFrame(90.0, 384.0, 691.2, 2.0)
    assert np.allclose(f.direction, [0, 1])
    assert np.allclose(f.view_dir, [-1, 0, 0])
    p = np.array([[0.0, 1.0, 0.5], [3.0, -2.0, 0.0]])
    assert np.allclose(f.project(p), [[386.0, 690.2], [380.0, 691.2]])
    # moving along the view direction does not move the image point
    assert np.allclose(f.project(p + 5 * f.view_dir), f.project(p))
    assert f.row_of_height(0.0) == 691
    assert f.height_of_row(691) == pytest.approx((691.2 - 691.5) / 2.0)
    for r in (0, 10, 690, 691, 700):
        assert f.row_of_height(f.height_of_row(r)) == r
    with pytest.raises(ValueError):
        ViewFrame(0, 0, 0, 0.0)


def test_runs_all_rows_at_once():
    sil = np.array([[0, 1, 1, 0, 1], [0, 0, 0, 0, 0], [1, 1, 1, 1, 1]], bool)
    row, c0, c1, ptr = silhouette_runs(sil)
    assert list(zip(row, c0, c1)) == [(0, 1, 3), (0, 4, 5), (2, 0, 5)]
    assert list(ptr) == [0, 2, 2, 3]


# ----------------------------------------------------------------------------- analytic

@pytest.mark.parametrize("n", [2, 3, 4, 6, 8])
def test_sphere_slices_are_circumscribed_regular_polygons(n):
    """n views over 180 degrees: every slice is a regular 2n-gon around the circle of the
    row's half-run w, of area 2n w^2 tan(pi / 2n); at the equator w = r exactly."""
    angles = [180.0 * k / n for k in range(n)]
    sils, frames = sphere_views(angles)
    hull = compute_hull(sils, frames)
    row, c0, c1, ptr = silhouette_runs(sils[0])
    k = math.tan(math.pi / (2 * n))
    for z, comps in zip(hull.heights, hull.slices):
        r = frames[0].row_of_height(z)
        (i,) = range(ptr[r], ptr[r + 1])
        w = (c1[i] - c0[i]) / 2 / S
        assert len(comps) == 1
        poly = comps[0]
        assert polygon_area(poly) == pytest.approx(2 * n * w * w * k, rel=1e-9)
    eq = int(np.argmin(np.abs(hull.heights - ZC)))
    assert hull.heights[eq] == pytest.approx(ZC, abs=1e-12)
    (poly,) = hull.slices[eq]
    assert len(poly) == 2 * n
    assert is_convex_ccw(poly)
    assert polygon_area(poly) == pytest.approx(2 * n * k, rel=1e-12)
    assert np.allclose(np.hypot(poly[:, 0], poly[:, 1]), 1 / math.cos(math.pi / (2 * n)), rtol=1e-12)


def test_two_orthogonal_views_give_steinmetz_solid():
    sils, frames = sphere_views([0.0, 90.0])
    hull = compute_hull(sils, frames)
    assert hull.volume() == pytest.approx(16 / 3, rel=0.005)
    # slices are squares
    eq = int(np.argmin(np.abs(hull.heights - ZC)))
    assert len(hull.slices[eq][0]) == 4
    assert polygon_area(hull.slices[eq][0]) == pytest.approx(4.0, rel=1e-12)


def test_many_views_approach_the_sphere():
    sils, frames = sphere_views([180.0 * k / 32 for k in range(32)])
    v = compute_hull(sils, frames).volume()
    assert v == pytest.approx(4 / 3 * math.pi, rel=0.005)
    assert v > 4 / 3 * math.pi * (1 - 2 / S)  # the hull contains the object (up to pixels)


def blob_image(seed, h=60, w=80):
    """An asymmetric silhouette of a few discs, with holes between them."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:h, 0:w] + 0.5
    m = np.zeros((h, w), bool)
    for _ in range(5):
        cx, cy, r = rng.uniform(15, w - 15), rng.uniform(15, h - 15), rng.uniform(4, 12)
        m |= (xx - cx) ** 2 + (yy - cy) ** 2 <= r * r
    return m


def test_views_180_degrees_apart_add_nothing():
    a, b = blob_image(1), blob_image(2)
    ax = 41.0
    fa, fb = ViewFrame(0, ax, 55.0, 10.0), ViewFrame(70, ax, 55.0, 10.0)
    # the view at 180 degrees sees the mirror image about the axis column
    mirror = np.zeros_like(a)
    cols = np.arange(a.shape[1])
    src = (2 * int(ax) - 1 - cols)
    ok = (src >= 0) & (src < a.shape[1])
    mirror[:, cols[ok]] = a[:, src[ok]]
    fm = ViewFrame(180, ax, 55.0, 10.0)
    h2 = compute_hull([a, b], [fa, fb])
    h3 = compute_hull([a, b, mirror], [fa, fb, fm])
    assert np.allclose(h2.areas(), h3.areas(), rtol=1e-9, atol=1e-12)
    assert [len(s) for s in h2.slices] == [len(s) for s in h3.slices]


# ----------------------------------------------------------------------------- errors

def test_views_that_do_not_overlap_raise():
    m = np.zeros((50, 100), bool)
    m[10:40, 5:20] = True  # left of the axis in both views: at 180 degrees that is the right
    f0, f180 = ViewFrame(0, 50, 45, 10), ViewFrame(180, 50, 45, 10)
    with pytest.raises(HullError, match="do not intersect"):
        compute_hull([m, m], [f0, f180])


def test_views_without_common_heights_raise():
    a = np.zeros((50, 50), bool)
    b = np.zeros((50, 50), bool)
    a[5:15, 10:40] = True
    b[30:45, 10:40] = True
    frames = [ViewFrame(0, 25, 48, 10), ViewFrame(90, 25, 48, 10)]
    with pytest.raises(HullError, match="empty"):
        compute_hull([a, b], frames)
    with pytest.raises(HullError, match="empty"):
        compute_hull([a, b], frames, heights=0.05)


def test_bad_inputs():
    m = np.ones((5, 5), bool)
    with pytest.raises(HullError):
        compute_hull([], [])
    with pytest.raises(HullError):
        compute_hull([m], [])
    with pytest.raises(TypeError):
        compute_hull([m], [(0, 2, 5, 1)])


# ----------------------------------------------------------------------------- heights

def test_height_step_and_explicit_heights():
    sils, frames = sphere_views([0.0, 60.0, 120.0])
    h = compute_hull(sils, frames, heights=0.1)
    assert np.allclose(np.diff(h.heights), 0.1)
    assert h.heights.min() > ZC - 1 and h.heights.max() < ZC + 1
    assert all(len(s) == 1 for s in h.slices)
    z = np.array([ZC, ZC + 5.0, ZC - 0.5])  # the middle one is above the sphere: empty
    h = compute_hull(sils, frames, heights=z)
    assert np.array_equal(h.heights, z)
    assert [len(s) for s in h.slices] == [1, 0, 1]
    assert h.areas()[0] == pytest.approx(6 * math.tan(math.pi / 6), rel=1e-12)


# ----------------------------------------------------------------------------- vs shapely

def shapely_slice(sils, frames, z):
    from shapely.geometry import Polygon
    from shapely.ops import unary_union
    region = None
    for sil, f in zip(sils, frames):
        r = f.row_of_height(z)
        if r < 0 or r >= sil.shape[0]:
            return None
        row = sil[r].astype(np.int8)
        d = np.diff(np.concatenate([[0], row, [0]]))
        e, nrm = f.direction, np.array([-f.direction[1], f.direction[0]])
        strips = []
        for c0, c1 in zip(np.nonzero(d == 1)[0], np.nonzero(d == -1)[0]):
            u0, u1 = (c0 - f.axis_x) / f.scale, (c1 - f.axis_x) / f.scale
            strips.append(Polygon([u0 * e - 1e3 * nrm, u1 * e - 1e3 * nrm, u1 * e + 1e3 * nrm, u0 * e + 1e3 * nrm]))
        if not strips:
            return None
        band = unary_union(strips)
        region = band if region is None else region.intersection(band)
    return region


@pytest.mark.slow
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), nviews=st.integers(2, 5),
       angles=st.lists(st.floats(0, 360, allow_nan=False), min_size=5, max_size=5))
def test_slices_match_shapely(seed, nviews, angles):
    pytest.importorskip("shapely")
    t = np.radians(angles[:nviews])
    # parallel views only: the hull is unbounded along the view direction (cut by a box)
    assume(np.abs(np.sin(t[:, None] - t[None, :])).max() > 0.05)
    rng = np.random.default_rng(seed)
    sils, frames = [], []
    for i in range(nviews):
        m = rng.random((6, 30)) < 0.6
        m[:, :2] = False
        sils.append(m)
        frames.append(ViewFrame(angles[i], 15.0 + rng.uniform(-2, 2), 5.5, 3.0 + rng.uniform(0, 1)))
    try:
        hull = compute_hull(sils, frames)
    except HullError:
        hull = None
    total = 0.0
    heights = hull.heights if hull is not None else frames[0].height_of_row(np.arange(6))
    for i, z in enumerate(heights):
        ref = shapely_slice(sils, frames, z)
        ref_area = 0.0 if ref is None else ref.area
        total += ref_area
        if hull is None:
            continue
        comps = hull.slices[i]
        assert sum(polygon_area(p) for p in comps) == pytest.approx(ref_area, rel=1e-7, abs=1e-9)
        for p in comps:
            assert polygon_area(p) > 0 and is_convex_ccw(p)
        if ref is not None:
            geoms = [g for g in getattr(ref, "geoms", [ref]) if g.area > 1e-9]
            assert len([p for p in comps if polygon_area(p) > 1e-9]) == len(geoms)
    if hull is None:
        assert total == pytest.approx(0.0, abs=1e-9)


# ----------------------------------------------------------------------------- raster

def test_hull_mask_reproduces_the_input_views():
    a, b = blob_image(3), blob_image(4)
    frames = [ViewFrame(0, 40.0, 55.0, 1.0), ViewFrame(90, 40.0, 55.0, 1.0)]
    hull = compute_hull([a, b], frames)
    m = hull_mask(hull, frames[0], 0.0, a.shape[1], a.shape[0]) > 0
    # the exact hull seen from an input view is that view's silhouette, on every row where the
    # other view is nonempty too (two orthogonal views: each slice is runs x runs)
    assert not (m & ~a).any()
    rows = b.any(axis=1) & a.any(axis=1)
    assert np.array_equal(m[rows], a[rows])


def test_hull_mask_matches_toonbench_limit(spot_cases, toonbench):
    from toonstudio.reconstruction.images import load_image
    from toonstudio.reconstruction.silhouette import silhouette_mask
    case = spot_cases["fill"]
    proj = json.loads((case / "project.json").read_text())
    info = json.loads((case / "case.json").read_text())
    frames = [ViewFrame.from_view(v) for v in proj["views"]]
    sils = [silhouette_mask(load_image(case / v["image"])) for v in proj["views"]]
    hull = compute_hull(sils, frames)
    angles = info["heldout"] + info["train"]
    ref = toonbench.exact_hull_masks(str(case), angles)
    h, w = sils[0].shape
    for a in angles:
        ours = hull_mask(hull, frames[0], a, w, h)
        gt = toonbench.gt(str(case), a)
        ours_iou, ref_iou = toonbench.iou(ours, gt), toonbench.iou(ref[a], gt)
        assert abs(ours_iou - ref_iou) <= 0.002, (a, ours_iou, ref_iou)
        assert toonbench.iou(ours, ref[a]) >= 0.999, a
    held = np.mean([toonbench.iou(hull_mask(hull, frames[0], a, w, h), toonbench.gt(str(case), a))
                    for a in info["heldout"]])
    assert held > 0.9


def test_hull_mask_in_another_frame():
    """Rows of a frame with twice the resolution take the nearest slice."""
    sils, frames = sphere_views([0.0, 90.0])
    hull = compute_hull(sils, frames)
    f2 = ViewFrame(0.0, 2 * AX + 300, 2 * BL, 2 * S)
    m = hull_mask(hull, f2, 45.0, 2 * N + 600, 2 * N) > 0
    # the Steinmetz solid seen at 45 degrees: the square's diagonal, sqrt(2) wide at the equator
    r_eq = f2.row_of_height(ZC)
    width = m[r_eq].sum() / f2.scale
    assert width == pytest.approx(2 * math.sqrt(2), abs=2 / f2.scale)
    assert not m[: f2.row_of_height(ZC + 1.01)].any() and not m[f2.row_of_height(ZC - 1.01):].any()


# ----------------------------------------------------------------------------- sub-pixel runs

def _square_half_widths(hull):
    """Half-widths of axis-aligned square slices (two orthogonal views of a sphere)."""
    return np.array([np.abs(polys[0]).max(0).mean() if polys else np.nan for polys in hull.slices])


def test_subpixel_runs_follow_a_round_outline_more_closely():
    scale, size = 60.0, 200
    frames = [ViewFrame(a, 100.0, 170.0, scale) for a in (0.0, 90.0)]
    c = np.arange(size) + 0.5
    sil = (c[None, :] - 100.0) ** 2 + (c[:, None] - (170.0 - scale * 1.2)) ** 2 <= scale ** 2
    z = 1.2 + np.linspace(-0.8, 0.8, 97)  # away from the poles, between row centres too
    truth = np.sqrt(1.0 - (z - 1.2) ** 2)
    err = {}
    for sigma in (0.0, 3.0):
        hull = compute_hull([sil, sil], frames, heights=z, subpixel_sigma=sigma)
        err[sigma] = np.abs(_square_half_widths(hull) - truth) * scale  # px
    assert err[0.0].max() < 1.5 and err[3.0].max() < 0.6, (err[0.0].max(), err[3.0].max())
    assert err[3.0].mean() < 0.5 * err[0.0].mean()


def test_subpixel_runs_keep_vertical_edges_and_own_rows_exact():
    sil = np.zeros((100, 120), bool)
    sil[20:80, 30:90] = True
    frames = [ViewFrame(0.0, 60.0, 90.0, 10.0), ViewFrame(90.0, 60.0, 90.0, 10.0)]
    z = frames[0].height_of_row(np.arange(30, 70))  # rows well inside the box
    exact = compute_hull([sil, sil], frames, heights=z)
    smooth = compute_hull([sil, sil], frames, heights=z, subpixel_sigma=3.0)
    for a, b in zip(exact.slices, smooth.slices):
        assert len(a) == len(b) == 1
        assert np.allclose(np.sort(a[0], axis=0), np.sort(b[0], axis=0), atol=1e-6)
