"""Calibration's parts against independent truth: the quick misfit against `unexplained_total`
(which draws every hull), and the valley scans against misfits whose valleys are known."""
from dataclasses import replace

import numpy as np
import pytest

from toonstudio.core.frame import ViewFrame
from toonstudio.reconstruction.calibration import (_descend, _Misfit, _middle_of_flat, _valley_middle, CalibrationBounds,
                                                   calibrate_frames)
from toonstudio.reconstruction.consistency import unexplained_total
from toonstudio.reconstruction.hull import compute_hull, drawn_inside, hull_mask
from tests.reconstruction.test_consistency import ANGLES, draw, frames_at


def test_drawn_inside_counts_what_the_mask_covers():
    """Counted from row sums, the drawn pixels the hull covers are those of its mask, in views at
    other scales and axes than the hull's slices (rows of several slices, slices of no row)."""
    frames = frames_at(ANGLES)
    sils = draw(frames)
    hull = compute_hull(sils, frames)
    rng = np.random.default_rng(1)
    for f, s in zip(frames, sils):
        seen = replace(f, axis_x=f.axis_x + rng.uniform(-5, 5), scale=f.scale * rng.uniform(0.8, 1.3))
        prefix = np.zeros((s.shape[0], s.shape[1] + 1), np.int64)
        prefix[:, 1:] = np.cumsum(s, axis=1)
        assert drawn_inside(hull, seen, prefix) == int((s & (hull_mask(hull, seen, seen.angle_deg, *s.shape[::-1]) > 0)).sum())


def test_the_kept_hull_gives_the_whole_misfit():
    """A trial that moves a view (and its opposite) clips the kept hull of the others: the same
    misfit as the hull of all views drawn in every view, move after move, drawings of any size."""
    true = frames_at(ANGLES)
    sils = draw(true)
    sils[3] = np.pad(sils[3], ((0, 17), (0, 29)))           # a drawing of another size
    misfit = _Misfit(sils)
    frames = list(true)
    rng = np.random.default_rng(2)
    for i in (1, 1, 2, 5, 2):
        moved = frozenset([i, (i + 4) % 8])
        for k in moved:
            frames[k] = replace(frames[k], angle_deg=frames[k].angle_deg + rng.uniform(-3, 3),
                                axis_x=frames[k].axis_x + rng.uniform(-4, 4), baseline_y=frames[k].baseline_y + rng.uniform(-2, 2))
        assert misfit(frames, moved) == pytest.approx(unexplained_total(sils, frames), abs=1e-12)
    assert misfit(frames) == pytest.approx(unexplained_total(sils, frames), abs=1e-12)


def _w_valley(d, walls=2.0):
    """An even valley about 0, flat at the bottom (with a bump in the middle, as views exactly
    opposite give, and a ripple of noise) and walls from 2 on, rising by `walls` times the
    square of the distance (line art's are shallow beside its large least misfit)."""
    d = np.asarray(d, float)
    return 19.4 + 0.3 * np.exp(-(d / 0.4) ** 2) + 0.05 * np.sin(7.3 * d) + walls * np.maximum(np.abs(d) - 2.0, 0) ** 2


@pytest.mark.parametrize("walls", [0.3, 2.0])
def test_the_valley_middle_is_between_its_walls(walls):
    """Scanned off centre, the valley's middle comes out at its centre; the least sample (beside
    the bump) is far off, and with shallow walls so is the old rule (the middle of what is within
    5 % of the least on a scan of 3 degrees each side: all of it)."""
    centre = 1.7
    x = np.arange(-5.0, 5.01, 0.5)
    y = _w_valley(x - centre, walls)
    assert _valley_middle(x, y) == pytest.approx(centre, abs=0.1)
    assert abs(x[np.argmin(y)] - centre) > 0.4
    y[:3] = np.nan                               # out of bounds on the left
    assert _valley_middle(x, y) == pytest.approx(centre, abs=0.1)
    if walls < 1:
        old = np.arange(-3.0, 3.01, 0.25)
        flat = old[_w_valley(old - centre, walls) <= _w_valley(old - centre, walls).min() * 1.05]
        assert abs((flat.min() + flat.max()) / 2 - centre) > 1.0


def test_flat_misfits_are_centred_view_by_view_and_all_together():
    """Each view's angle has an even valley about its true angle, anywhere on whose flat descent
    may have stopped; the scans (view 0's turn first: all the others together, then each view,
    the far side scanned further) take every angle to within 0.1 degree."""
    true = [0.0, 45.0, 90.0, 135.0]
    start = [ViewFrame(a, 100.0, 200.0, 50.0) for a in true]
    stopped = [start[0]] + [replace(f, angle_deg=f.angle_deg + d) for f, d in zip(start[1:], (1.8, -1.9, 3.5))]

    def misfit(frames, moved=frozenset()):
        return float(sum(_w_valley(f.angle_deg - t) for f, t in zip(frames[1:], true[1:])))

    fitted = _middle_of_flat(misfit, stopped, start, CalibrationBounds(), lambda fr: list(fr), {}, lambda i: frozenset([i]))
    assert fitted[0] == start[0]
    assert max(abs(f.angle_deg - t) for f, t in zip(fitted, true)) < 0.1, [f.angle_deg for f in fitted]


# left-right symmetric about y = 0, so that view 0 (looking along y) is its profile: a body, a head
# and four legs; turning every other view together barely changes the misfit (an even valley)
FOUR_LEGS = [((0.0, 0.0, 1.2), (0.8, 0.3, 0.35)), ((0.85, 0.0, 1.45), (0.22, 0.14, 0.2))] + [
    ((x, y, 0.45), (0.07, 0.06, 0.45)) for x in (-0.55, 0.55) for y in (-0.22, 0.22)]


def test_a_profile_in_view_0_and_the_axis_off_the_middle_still_give_the_angles_back():
    """Every view but view 0's pair turned 2 degrees, the world's axis 9 px along view 0's line of
    sight from the figure's middle (which moves no hull) and each axis off by up to 3 px: the
    turn's valley is even only about the figure's middle, and every angle comes back within 0.3
    degree (with the scans about the world's axis and two rounds, 0.78)."""
    true = frames_at(ANGLES)
    sils = draw(true, FOUR_LEGS)
    rng = np.random.default_rng(5)
    given = [f if k % 4 == 0 else replace(f, angle_deg=f.angle_deg + 2.0, axis_x=f.axis_x + 9.0 * np.sin(np.radians(f.angle_deg))
                                          + rng.uniform(-3, 3)) for k, f in enumerate(true)]
    fitted, before, after = calibrate_frames(sils, given, ("angles", "axes"))
    assert after < before
    assert max(abs(f.angle_deg - t.angle_deg) for f, t in zip(fitted, true)) < 0.3, [f.angle_deg for f in fitted]


def test_a_mirrored_pair_s_baselines_move_together_where_one_alone_would_carve_the_other():
    """A misfit that rises steeply with the difference of a view's and its mirror partner's
    baselines and falls with their mean towards 0.5 px lower: every single step goes up, so only
    moving the pair together gets there."""
    frames = [ViewFrame(a, 100.0, 200.0, 50.0) for a in (0.0, 90.0, 270.0)]

    def misfit(fr, moved=frozenset()):
        b1, b2 = fr[1].baseline_y - 200.0, fr[2].baseline_y - 200.0
        return 10 * abs(b1 - b2) + abs(b1 + b2 - 1.0)

    def descend(pairs):
        return _descend(frames, misfit, ["baseline_y"], {"baseline_y": 0.25}, frames, CalibrationBounds(),
                        lambda fr: list(fr), {2: 1}, lambda i: frozenset([i, 2]) if i == 1 else frozenset([i]), pairs)

    assert [f.baseline_y for f in descend(True)] == [200.0, 200.5, 200.5]
    assert [f.baseline_y for f in descend(False)] == [200.0, 200.0, 200.0]
