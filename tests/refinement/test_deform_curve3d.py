"""§3.2: a 3D curve from its drawings in several views, against a known 3D NURBS curve."""
import numpy as np
import pytest

from toonstudio.refinement.curve3d import CurveDrawing, SurfacePrior, curve_from_drawings
from toonstudio.core.frame import ViewFrame
from toonstudio.nurbs import NurbsCurve, NurbsSurface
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


def test_lines_along_a_row_do_not_overflow_the_solver():
    """Two straight drawings along one image row (issue #5's repro): every pairing reprojects
    exactly, and the damping update overflowed on the gain ratio of a step that gained nearly
    nothing for 21 and 31 points."""
    for m in (11, 21, 26, 31):
        xs = np.linspace(-50.0, 50.0, m)
        ds = [CurveDrawing(f, np.column_stack([f.axis_x + xs, np.full(m, 300.0)]))
              for f in (ViewFrame(0.0, 256.0, 476.16, 200.0), ViewFrame(90.0, 246.0, 480.16, 204.0))]
        result = curve_from_drawings(ds)
        assert np.all(np.isfinite(result.curve.control_points))
        assert max(result.residual_px) < 0.5


def cylinder(radius=0.5, z0=0.0, z1=2.0, nu=64, rows=40):
    """A closed vertical cylinder about the z axis: periodic u, clamped v."""
    th = np.arange(nu) / nu * 2 * np.pi
    z = np.linspace(z0, z1, rows)
    P = np.stack([np.broadcast_to(radius * np.cos(th)[:, None], (nu, rows)),
                  np.broadcast_to(radius * np.sin(th)[:, None], (nu, rows)),
                  np.broadcast_to(z, (nu, rows))], -1)
    return NurbsSurface(3, 3, kn.periodic_uniform(nu, 3), kn.clamped_uniform(rows, 3), P, periodic_u=True)


def test_a_belt_along_a_row_gets_its_depth_from_the_surface():
    """A quarter circle round a cylinder at one height, from the front (-y, seen at 0 degrees) to
    the right (+x): both drawings lie along a row, so they pair up any way at all. Paired by arc
    length they make the chord through the inside; with the surface, the belt on it."""
    s = cylinder()
    r = float(np.linalg.norm(s.evaluate([0.0], [1.0])[0][:2]))    # the spline's own radius at z = 1
    a = np.linspace(-np.pi / 2, 0.0, 200)
    true = np.column_stack([r * np.cos(a), r * np.sin(a), np.ones_like(a)])
    frames = [ViewFrame(0.0, 200.0, 300.0, 100.0), ViewFrame(90.0, 190.0, 310.0, 110.0)]
    ds = [CurveDrawing(f, f.project(true)[np.r_[0:199:3, 199]]) for f in frames]
    chord = curve_from_drawings(ds)
    _, _, off = chord.curve.closest_point(true)
    assert off.max() * 100 > 5.0                                  # the arc-length pairing's chord
    prior = SurfacePrior([s], heights=(0.5, 1.5))
    result = curve_from_drawings(ds, surface=prior)
    _, _, off = result.curve.closest_point(true)
    assert off.max() * 100 < 0.5, off.max() * 100
    assert max(result.residual_px) < 0.1


def test_the_surface_does_not_pull_a_curve_that_the_drawings_fix():
    """A curve 10 px off the cylinder that rises as it turns: the heights pair the drawings, and the
    surface term moves the curve by a small fraction of a pixel."""
    s = cylinder()
    r = float(np.linalg.norm(s.evaluate([0.0], [1.0])[0][:2])) + 0.1
    a = np.linspace(-np.pi / 2, 0.0, 200)
    true = np.column_stack([r * np.cos(a), r * np.sin(a), np.linspace(0.8, 1.2, 200)])
    frames = [ViewFrame(0.0, 200.0, 300.0, 100.0), ViewFrame(90.0, 190.0, 310.0, 110.0)]
    ds = [CurveDrawing(f, f.project(true)[np.r_[0:199:3, 199]]) for f in frames]
    result = curve_from_drawings(ds, surface=SurfacePrior([s], heights=(0.3, 1.7)))
    _, _, off = result.curve.closest_point(true)
    assert off.max() * 100 < 0.1, off.max() * 100
