"""§3.2 curve strokes under the default energy (RefineSettings.energy): a curve drawn off a
cylinder pulls the surface out along it as one smooth bump, not a ribbed ridge.

The truth is analytic: a curve in the plane x = 0 in front of the cylinder (radius 0.6, 48 px),
offset outward by 10 px * sin^2 over heights 0.9 to 1.7. The surface's section by that plane (where
its x changes sign, independent of the solver's parametrisation) must follow that offset."""
from dataclasses import replace

import numpy as np

from tests.refinement.test_deform_contour import SCALE, cylinder_model
from toonstudio.refinement.apply import apply_strokes
from toonstudio.refinement.strokes import CurveStroke, Drawing, RefineSettings

Z0, Z1, RADIUS, BUMP_PX = 0.9, 1.7, 0.6, 10.0


def bump_px(z):
    return BUMP_PX * np.sin(np.pi * (z - Z0) / (Z1 - Z0)) ** 2


def drawing(model, curve, angle):
    """The curve (k, 3) drawn at `angle` in view 0's frame, resampled every 2 px as a stylus would."""
    p = replace(model.views[0].frame, angle_deg=angle).project(curve)
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    s = np.linspace(0.0, cum[-1], int(cum[-1] / 2.0) + 1)
    return Drawing(angle, 0, tuple(zip(np.interp(s, cum, p[:, 0]), np.interp(s, cum, p[:, 1]))))


def front_profile_px(surface, z):
    """How far (px) in front of the cylinder the surface crosses the plane x = 0 at heights z (k,)."""
    G = surface.evaluate_grid(np.linspace(*surface.domain_u, 1441), np.linspace(*surface.domain_v, 3000))
    a, b = G[:-1], G[1:]
    iu, iv = np.nonzero((np.sign(a[..., 0]) != np.sign(b[..., 0])) & (a[..., 1] + b[..., 1] < 0))
    w = (a[iu, iv, 0] / (a[iu, iv, 0] - b[iu, iv, 0]))[:, None]
    p = a[iu, iv] + w * (b[iu, iv] - a[iu, iv])
    p = p[np.argsort(p[:, 2])]
    return (-np.interp(z, p[:, 2], p[:, 1]) - RADIUS) * SCALE


def pulled(energy=None):
    model = cylinder_model(radius=RADIUS)
    z = np.linspace(Z0, Z1, 200)
    curve = np.column_stack([np.zeros_like(z), -(RADIUS + bump_px(z) / SCALE), z])
    stroke = CurveStroke("c", (drawing(model, curve, 0.0), drawing(model, curve, 90.0)))
    return apply_strokes(model, [stroke], RefineSettings() if energy is None else RefineSettings(energy=energy))


def test_a_curve_off_a_cylinder_pulls_out_one_smooth_bump():
    result = pulled()
    rep = result.reports[0]
    assert rep.status == "applied" and rep.residual_px < 0.1 and rep.max_residual_px < 0.5, rep.to_dict()
    z = np.arange(Z0 + 0.05, Z1 - 0.05, 1.0 / SCALE)             # 1 px apart
    d = front_profile_px(result.model.parts[0].surface, z)
    assert np.abs(d - bump_px(z)).max() < 1.0
    # second differences: the truth's are 0.05 px; the minimum-norm solve's ribs reach 10 px
    assert np.abs(np.diff(d, 2)).max() < 0.2
    slope = np.diff(d)
    slope = slope[np.abs(slope) > 0.01]
    assert np.count_nonzero(np.diff(np.sign(slope))) == 1       # up, then down: no corrugation


def test_the_minimum_norm_energy_ribs_the_same_bump():
    """What the default avoids (the paper's §3.1 minimum norm): the same stroke, met as closely at
    the curve's samples, leaves the surface corrugated between them."""
    result = pulled("minimal")
    z = np.arange(Z0 + 0.05, Z1 - 0.05, 1.0 / SCALE)
    d = front_profile_px(result.model.parts[0].surface, z)
    assert np.abs(np.diff(d, 2)).max() > 1.0
