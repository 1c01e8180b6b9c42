"""§3.2: a 3D curve from its drawings in several views, against a known 3D NURBS curve."""
import numpy as np
import pytest

from toonstudio.core.curve3d import CurveDrawing, curve_from_drawings
from toonstudio.core.frame import ViewFrame
from toonstudio.nurbs import NurbsCurve
from toonstudio.nurbs import knots as kn


def known_curve(seed=5, n=7):
    rng = np.random.default_rng(seed)
    P = np.column_stack([0.3 * rng.normal(size=n), 0.3 * rng.normal(size=n), np.linspace(0.5, 1.5, n)])
    return NurbsCurve(3, kn.clamped_uniform(n, 3), P)


def drawings(curve, angles, seed=0, m=60):
    """Exact projections, sampled at different parameters in every view, in differing frames."""
    rng = np.random.default_rng(seed)
    out = []
    for i, a in enumerate(angles):
        frame = ViewFrame(a, 200 + 7 * i, 300 - 3 * i, 100 * (1 + 0.1 * i))
        t = np.sort(np.concatenate([[0, 1], rng.random(m)]))
        out.append(CurveDrawing(frame, frame.project(curve.evaluate(t))))
    return out


def test_three_exact_projections_give_back_the_curve():
    true = known_curve()
    result = curve_from_drawings(drawings(true, [0, 60, 130]), n_ctrl=7)
    _, _, dist = result.curve.closest_point(true.evaluate(np.linspace(0, 1, 400)))
    assert dist.max() < 1e-6
    _, _, back = true.closest_point(result.curve.evaluate(np.linspace(0, 1, 400)))
    assert back.max() < 1e-6
    assert max(result.residual_px) < 1e-6
    assert not result.warnings


def test_default_resolution_approximates_to_a_small_fraction_of_a_pixel():
    true = known_curve(seed=2)
    result = curve_from_drawings(drawings(true, [10, 80, 200], m=120))
    _, _, dist = result.curve.closest_point(true.evaluate(np.linspace(0, 1, 400)))
    assert dist.max() * 100 < 0.05                 # px at 100 px per unit
    assert len(result.fits) == 3 and all(f.dimension == 2 for f in result.fits)


def test_a_reversed_drawing_is_turned_round():
    true = known_curve(seed=3)
    ds = drawings(true, [0, 90])
    ds[1] = CurveDrawing(ds[1].frame, ds[1].points[::-1])
    result = curve_from_drawings(ds, n_ctrl=7)
    assert any("reversed" in w for w in result.warnings)
    _, _, dist = result.curve.closest_point(true.evaluate(np.linspace(0, 1, 200)))
    assert dist.max() < 1e-6


def test_parallel_views_warn_and_stay_finite():
    true = known_curve(seed=4)
    result = curve_from_drawings(drawings(true, [30, 210]), n_ctrl=7)
    assert any("parallel" in w for w in result.warnings)
    assert np.all(np.isfinite(result.curve.control_points))
    assert max(result.residual_px) < 1e-3          # it still reprojects onto both drawings


def test_noisy_drawings_reproject_within_the_noise():
    true = known_curve(seed=6)
    rng = np.random.default_rng(9)
    ds = [CurveDrawing(d.frame, d.points + rng.normal(scale=0.5, size=d.points.shape))
          for d in drawings(true, [0, 45, 100], m=150)]
    result = curve_from_drawings(ds)
    assert max(result.residual_px) < 0.7
    _, _, dist = result.curve.closest_point(true.evaluate(np.linspace(0, 1, 200)))
    assert dist.max() * 100 < 2.0


def test_needs_two_drawings():
    true = known_curve()
    with pytest.raises(ValueError, match="at least 2 views"):
        curve_from_drawings(drawings(true, [0]))
