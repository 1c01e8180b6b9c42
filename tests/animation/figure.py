"""An analytic figure for the animation tests: ellipsoid parts shaped like a reconstruction's
(bicubic, periodic around, clamped along with collapsed poles), a body with a head, two arms held
out along x and two legs, each part overlapping the body as limbs found in drawings do."""
from __future__ import annotations

import numpy as np

from toonstudio.core.frame import ViewFrame
from toonstudio.core.model import Model, ModelView, Part
from toonstudio.nurbs import NurbsSurface
from toonstudio.nurbs import knots as kn

SIZE = 240
FRAME = ViewFrame(0.0, SIZE / 2, 0.95 * SIZE, 0.4 * SIZE)
#: name -> (centre, semi-axes); the arms' long axis is x
PARTS = {"body": ((0.0, 0.0, 1.0), (0.35, 0.25, 0.5)), "head": ((0.0, 0.0, 1.72), (0.25, 0.25, 0.25)),
         "arm_right": ((0.62, 0.0, 1.25), (0.38, 0.09, 0.09)), "arm_left": ((-0.62, 0.0, 1.25), (0.38, 0.09, 0.09)),
         "leg_right": ((0.15, 0.0, 0.35), (0.11, 0.11, 0.35)), "leg_left": ((-0.15, 0.0, 0.35), (0.11, 0.11, 0.35))}


def ellipsoid(centre, axes, along_x: bool = False, n_u: int = 16, n_v: int = 14) -> NurbsSurface:
    """A bicubic ellipsoid-like part (its control net on the ellipsoid: a little inside it)."""
    t = 2 * np.pi * np.arange(n_u) / n_u
    s = np.linspace(-1, 1, n_v)
    r = np.sqrt(np.clip(1 - s ** 2, 0, None))
    p = np.zeros((n_u, n_v, 3))
    a, b, c = (axes[1], axes[2], axes[0]) if along_x else axes
    p[..., 0], p[..., 1], p[..., 2] = a * r * np.cos(t)[:, None], b * r * np.sin(t)[:, None], c * s[None, :]
    if along_x:                                  # the long axis z -> x: (x, y, z) -> (z, x, y)
        p = p[..., [2, 0, 1]]
    p += np.asarray(centre, float)
    return NurbsSurface(3, 3, kn.periodic_uniform(n_u, 3), kn.clamped_uniform(n_v, 3), p, periodic_u=True)


def figure() -> Model:
    parts = []
    for name, (centre, axes) in PARTS.items():
        s = ellipsoid(centre, axes, along_x=name.startswith("arm"))
        z = s.control_points[..., 2]
        parts.append(Part(name, s, (float(z.min()), float(z.max()))))
    return Model("figure", tuple(parts), (ModelView(FRAME, SIZE, SIZE),))
