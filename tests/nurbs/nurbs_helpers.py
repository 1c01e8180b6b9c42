"""Random test objects shared by the NURBS kernel tests."""

import numpy as np
from toonstudio.nurbs import knots as kn


def random_clamped_knots(rng, n_ctrl, degree):
    """Clamped knots on [0, 1] with random interior knots (one may repeat)."""
    interior = np.sort(rng.random(n_ctrl - degree - 1))
    if degree >= 2 and interior.size >= 2 and rng.random() < 0.5:
        interior[1] = interior[0]
    return np.concatenate([np.zeros(degree + 1), interior, np.ones(degree + 1)])


def random_periodic_knots(rng, n_ctrl, degree):
    """Periodic knots with random positive intervals over one period [0, 1]."""
    gaps = rng.random(n_ctrl) + 0.2
    return kn.periodic_extend(np.concatenate([[0.0], np.cumsum(gaps) / gaps.sum()]), degree)


def random_rational_curve(rng, n_ctrl, degree, dim=3, periodic=False):
    from toonstudio.nurbs import NurbsCurve

    knots = (random_periodic_knots if periodic else random_clamped_knots)(rng, n_ctrl, degree)
    return NurbsCurve(degree, knots, rng.normal(size=(n_ctrl, dim)), 0.5 + rng.random(n_ctrl), periodic)


def random_rational_surface(rng, shape=(6, 5), degrees=(3, 2), periodic=(False, False)):
    from toonstudio.nurbs import NurbsSurface

    knots = [(random_periodic_knots if per else random_clamped_knots)(rng, n, p)
             for n, p, per in zip(shape, degrees, periodic)]
    return NurbsSurface(degrees[0], degrees[1], knots[0], knots[1], rng.normal(size=shape + (3,)),
                        0.5 + rng.random(shape), periodic[0], periodic[1])
