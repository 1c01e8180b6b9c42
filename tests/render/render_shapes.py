"""NURBS test surfaces with known contour generators (shared by the render and contour tests)."""
from __future__ import annotations

import numpy as np

from toonstudio.nurbs import NurbsSurface
from toonstudio.nurbs import knots as kn

S2 = np.sqrt(0.5)


def nurbs_sphere(radius=1.0, center=(0.0, 0.0, 0.0), axes=(1.0, 1.0, 1.0)) -> NurbsSurface:
    """Exact rational (bi-quadratic) sphere or ellipsoid, shaped like a model part.

    u: a periodic 8-point circle counter-clockwise about +z (double knots at the quarters);
    v: a clamped 5-point semicircle from the south pole (v = 0) to the north pole (v = 1), so
    both v-ends are collapsed control rows and Su x Sv points outward (NURBS Book §8.5).
    axes scales x, y, z (an affine map of the control points is exact for NURBS).
    """
    circ = np.array([[1, 0], [1, 1], [0, 1], [-1, 1], [-1, 0], [-1, -1], [0, -1], [1, -1]], float)
    wc = np.array([1, S2] * 4)
    prof = np.array([[0, -1], [1, -1], [1, 0], [1, 1], [0, 1]], float)
    wv = np.array([1, S2, 1, S2, 1])
    p = np.zeros((8, 5, 3))
    p[..., :2] = circ[:, None, :] * prof[None, :, 0, None]
    p[..., 2] = prof[None, :, 1]
    p = radius * p * np.asarray(axes, float) + np.asarray(center, float)
    ku = kn.periodic_extend([0, .25, .25, .5, .5, .75, .75, 1, 1], 2)
    kv = np.array([0, 0, 0, .5, .5, 1, 1, 1.0])
    return NurbsSurface(2, 2, ku, kv, p, wc[:, None] * wv[None, :], periodic_u=True)


def cubic_blob(seed=0, n_u=24, n_v=12, radius=1.0, wobble=0.15) -> NurbsSurface:
    """Non-rational bicubic part: periodic in u, poles at both v-ends, a wobbly section shape.

    Like the reconstruction's parts (cubic, uniform periodic u, clamped v with collapsed end
    rows), but smooth and generic: its contour generator has folds and several pieces.
    """
    rng = np.random.default_rng(seed)
    t = 2 * np.pi * np.arange(n_u) / n_u
    z = np.linspace(-1, 1, n_v)
    r = np.sqrt(np.clip(1 - z ** 2, 0, None))
    k = rng.normal(size=(3,)) * wobble
    shape = 1 + k[0] * np.cos(2 * t[:, None] + 3 * z[None, :]) + k[1] * np.sin(3 * t[:, None] - z[None, :]) \
        + k[2] * np.cos(t[:, None] + 2 * z[None, :])
    p = np.zeros((n_u, n_v, 3))
    p[..., 0] = radius * r[None, :] * shape * np.cos(t)[:, None]
    p[..., 1] = radius * r[None, :] * shape * np.sin(t)[:, None]
    p[..., 2] = radius * z[None, :] * (1 + 0.1 * np.cos(t)[:, None])
    p[:, 0] = p[:, 0].mean(0)
    p[:, -1] = p[:, -1].mean(0)
    return NurbsSurface(3, 3, kn.periodic_uniform(n_u, 3), kn.clamped_uniform(n_v, 3), p, periodic_u=True)


def one_part_model(surfaces, width=256, height=256, axis_x=128.0, baseline_y=228.0, scale=80.0, names=None):
    """A Model of the given closed surfaces (one part each) with a single view frame at 0 degrees."""
    from toonstudio.core.frame import ViewFrame
    from toonstudio.core.model import Model, ModelView, Part

    parts = []
    for i, s in enumerate(surfaces):
        z = s.evaluate_grid(np.linspace(*s.domain_u, 9), np.linspace(*s.domain_v, 9))[..., 2]
        parts.append(Part(names[i] if names else f"part_{i:02d}", s, (float(z.min()), float(z.max()))))
    view = ModelView(ViewFrame(0.0, axis_x, baseline_y, scale), width, height)
    return Model("test", tuple(parts), (view,))
