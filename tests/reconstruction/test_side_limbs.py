"""Limbs beside the body (reconstruction.side_limbs): figures of an ellipsoid body with capsule
arms that hang along it, drawn exactly (an ellipsoid's shadow is an ellipse, a capsule's a
stadium), in 8 views."""
import numpy as np
import pytest

from tests.reconstruction.test_reconstruct import ellipsoid_silhouette
from toonstudio.core.frame import ViewFrame
from toonstudio.reconstruction.build import ReconstructionSettings, reconstruct_parts
from toonstudio.reconstruction.side_limbs import _blend, _rows_kept, rounded

SIZE = 384
ANGLES = [0, 45, 90, 135, 180, 225, 270, 315]
BODY = ((0.0, 0.0, 1.0), (0.34, 0.26, 0.45))
HEAD = ((0.0, 0.0, 1.68), (0.25, 0.24, 0.25))
LEGS = [((x, 0.0, 0.36), (0.1, 0.1, 0.34)) for x in (0.15, -0.15)]
#: capsules (top, bottom, radius): arms that touch the waist halfway down, or the shoulders at their top
ELBOWS = [((s * 0.37, 0.0, 1.30), (s * 0.45, 0.0, 0.70), 0.085) for s in (1, -1)]
SHOULDERS = [((s * 0.30, 0.0, 1.30), (s * 0.46, 0.0, 0.75), 0.075) for s in (1, -1)]
#: arms held out from the waist, at 45 degrees, their tops inside the body: their axes lead across the chest
HELD_OUT = [((s * 0.26, 0.0, 1.12), (s * 0.60, 0.0, 0.78), 0.07) for s in (1, -1)]


def capsule_silhouette(frame, top, bottom, radius, size=SIZE):
    """Exact silhouette of a capsule: the points within `radius` of its axis's projection."""
    e = frame.direction
    a, b = (np.array([frame.axis_x + frame.scale * (p[0] * e[0] + p[1] * e[1]), frame.baseline_y - frame.scale * p[2]])
            for p in (top, bottom))
    c = np.arange(size) + 0.5
    q = np.stack(np.meshgrid(c, c), axis=-1) - a
    d = b - a
    t = np.clip((q @ d) / max(d @ d, 1e-12), 0.0, 1.0)          # an axis seen end-on projects to a point
    return np.linalg.norm(q - t[..., None] * d, axis=-1) <= frame.scale * radius


def figure(arms):
    frames = [ViewFrame(a, SIZE / 2, 0.95 * SIZE, 150.0) for a in ANGLES]
    sils = [np.any([ellipsoid_silhouette(f, c, ax, SIZE) for c, ax in (BODY, HEAD, *LEGS)]
                   + [capsule_silhouette(f, *arm) for arm in arms], axis=0) for f in frames]
    return frames, sils


def build(frames, sils, **settings):
    return reconstruct_parts(sils, frames, ReconstructionSettings(**settings), lambda *a: None)[0]


def surface_points(part, n=400):
    s = part.surface
    us = np.linspace(*s.domain_u, n, endpoint=False)
    return s.evaluate_grid(us, np.linspace(*s.domain_v, n)).reshape(-1, 3)


def section(parts, z, near=(0.0, 0.0), dz=0.01):
    """The surface points (k, 2) at height z of the part whose points there lie nearest `near`."""
    best = None
    for p in parts:
        pts = surface_points(p)
        at = pts[np.abs(pts[:, 2] - z) < dz, :2]
        if len(at) and (best is None or np.linalg.norm(at.mean(0) - near) < np.linalg.norm(best.mean(0) - near)):
            best = at
    return best


def built_with_two_arms(arms):
    """(frames, silhouettes, parts) of the figure with these arms; its parts hold one part an arm."""
    frames, sils = figure(arms)
    parts = build(frames, sils)
    found = [p for p in parts if abs(surface_points(p, 60)[:, 0].mean()) > 0.3]
    assert len(found) == 2, [p.name for p in parts]
    return frames, sils, parts, found


def test_arms_touching_the_waist_are_one_tube_each_and_the_body_is_round():
    frames, sils, parts, arms = built_with_two_arms(ELBOWS)
    for arm in arms:
        pts = surface_points(arm)
        x, y, z = np.ptp(pts, axis=0)
        assert z > 0.85 * (1.30 - 0.70 + 2 * 0.085), z          # one part across where it touches
        assert z > 3 * max(x, y) and y < 2.6 * 0.085, (x, y, z)   # a tube, not a slab as deep as the body
    body = section(parts, 1.0)
    a, b = BODY[1][:2]
    diagonal = np.array([1.0, 1.0]) / np.sqrt(2)
    ellipse = np.hypot(a * diagonal[0], b * diagonal[1])          # the ellipse's support along it
    # where an arm hides the body's side in a view the side is a guess: within 12 % here
    assert abs(np.ptp(body[:, 0]) - 2 * a) < 0.12 * 2 * a and abs(np.ptp(body[:, 1]) - 2 * b) < 0.12 * 2 * b
    assert (body @ diagonal).max() < 1.06 * ellipse, (body @ diagonal).max() / ellipse
    # without: the three-quarter views push the body's corners out to the arms
    boxy = section(build(frames, sils, limbs="off"), 1.0)
    assert (boxy @ diagonal).max() > 1.15 * ellipse


def test_arms_that_meet_the_shoulders_go_on_up_into_them_and_leave_no_cape():
    frames, sils, parts, arms = built_with_two_arms(SHOULDERS)
    for arm in arms:
        top = surface_points(arm)[:, 2].max()
        assert top > 1.25, top                                    # up to the shoulder, past the armpit
    true_width = 2 * BODY[1][0] * np.sqrt(1 - ((1.2 - 1.0) / BODY[1][2]) ** 2)
    chest = section(parts, 1.2)
    assert np.ptp(chest[:, 0]) < 1.1 * true_width, (np.ptp(chest[:, 0]), true_width)
    cape = section(build(frames, sils, limbs="off"), 1.2)
    assert np.ptp(cape[:, 0]) > 1.25 * true_width                 # without: one shelf from arm to arm


def test_arms_whose_axes_lead_into_the_chest_are_not_carried_across_it():
    """Past its end a limb goes on only beside the body: these arms end where they go into it."""
    frames, sils = figure(HELD_OUT)
    arms = [p for p in build(frames, sils) if 0.68 < surface_points(p, 60)[:, 2].min() < 0.74]
    assert len(arms) == 2
    for arm in arms:
        pts = surface_points(arm)
        # the capsule's top is at z 1.19, x 0.19 from the middle; carried on along its axis for
        # three widths, the arm crossed the chest to the middle, up to z 1.45
        assert pts[:, 2].max() < 1.25 and np.abs(pts[:, 0]).min() > 0.08, (pts[:, 2].max(), np.abs(pts[:, 0]).min())


def test_hands_on_the_chest_that_the_profile_hides_are_not_as_deep_as_the_chest():
    """Front and profile only: the profile sees the hands inside the chest's outline, so the hull
    makes each as deep as the chest. A hand's own sections' depth is no drawn outline
    (`grazing_edges`), nor is that of the sections it goes on with into the chest
    (`parts.overlapped`): held, those made it a slab as deep as the chest."""
    frames = [ViewFrame(a, SIZE / 2, 0.95 * SIZE, 150.0) for a in (0, 90)]
    hands = [((s * 0.33, 0.0, 1.2), (0.04, 0.04, 0.064)) for s in (1, -1)]
    sils = [np.any([ellipsoid_silhouette(f, c, ax, SIZE) for c, ax in (BODY, HEAD, *LEGS, *hands)], axis=0)
            for f in frames]
    found = [p for p in build(frames, sils) if abs(abs(surface_points(p, 60)[:, 0].mean()) - 0.33) < 0.02]
    assert len(found) == 2
    for hand in found:
        x, y, _ = np.ptp(surface_points(hand), axis=0)
        assert y < 1.5 * x < 0.15, (x, y)                   # as deep as wide; pinned, 0.44 (the chest's)


def test_a_figure_without_arms_beside_it_is_built_as_before():
    frames, sils = figure([])
    with_limbs, without = build(frames, sils), build(frames, sils, limbs="off")
    assert [p.name for p in with_limbs] == [p.name for p in without]
    for p, q in zip(with_limbs, without):
        assert np.array_equal(p.surface.control_points, q.surface.control_points)


def test_legs_standing_apart_are_no_limbs_beside_the_body_and_both_are_built():
    # capsule legs apart under the body and arms held out level: the hull leaves slivers between
    # the legs that the torso's track runs down through, and no leg ends beside the body there;
    # taking a leg out of the drawings as a limb took the other, behind it in the profiles, too
    frames = [ViewFrame(a, SIZE / 2, 0.95 * SIZE, 150.0) for a in ANGLES]
    arms = [((s * 0.28, 0.0, 1.25), (s * 1.03, 0.0, 1.25), 0.09) for s in (1, -1)]
    legs = [((x, 0.0, 0.6), (x, 0.0, 0.1), 0.1) for x in (0.15, -0.15)]
    sils = [np.any([ellipsoid_silhouette(f, (0.0, 0.0, 1.0), (0.35, 0.25, 0.5), SIZE),
                    ellipsoid_silhouette(f, (0.0, 0.0, 1.72), (0.25, 0.25, 0.25), SIZE)]
                   + [capsule_silhouette(f, *c) for c in arms + legs], axis=0) for f in frames]
    parts = build(frames, sils)
    for x in (0.15, -0.15):
        at = section(parts, 0.3, near=(x, 0.0))
        assert at is not None and np.linalg.norm(at.mean(0) - (x, 0.0)) < 0.03, [p.name for p in parts]
        assert np.ptp(at[:, 0]) == pytest.approx(0.2, abs=0.03)


def test_a_slab_is_cut_round_and_a_blend_is_the_minkowski_combination():
    slab = np.array([[-0.1, -0.5], [0.1, -0.5], [0.1, 0.5], [-0.1, 0.5]])
    r = rounded(slab)
    assert np.isclose(np.ptp(r[:, 0]), 0.2) and np.isclose(np.ptp(r[:, 1]), 0.2)
    square = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
    mixed = _blend(square, 3 * square + 10.0, 0.25)                # (0.75 + 0.75) square, moved by 2.5
    assert np.allclose(mixed.min(0), 2.5 - 1.5, atol=1e-9) and np.allclose(mixed.max(0), 2.5 + 1.5, atol=1e-9)


def test_rows_that_the_limbs_take_whole_are_given_back_to_the_body():
    """A view that sees the limbs across the whole body over a few rows (an arm and its hand in
    front of the waist, 5 views at uneven angles) would leave the body's drawing with no row
    there, and the body with a hole through it: those rows get the silhouette between the body's
    ends above and below."""
    sil = np.zeros((20, 20), bool)
    sil[2:18, 5:15] = True
    sil[9:11, :] = True                                   # a limb across the body and beyond it
    sil[18, 2:4] = True                                   # a limb's tip below the body
    body = sil.copy()
    body[9:11] = False
    body[18] = False
    kept = _rows_kept(body, sil)
    expected = body.copy()
    expected[9:11, 5:15] = True
    assert np.array_equal(kept, expected)                 # the tip below the body stays out
