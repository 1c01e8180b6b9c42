"""Mirror symmetry about a vertical plane, exact on the parts' control points.

A character symmetric about the vertical plane that faces the front view at angle phi (the plane
through the vertical axis with normal e_phi, the front view's image right) has at angle t the
same silhouette, pixel for pixel, as at 2 phi + 180 - t: reflecting in that plane maps the view
direction of t onto that of its partner and leaves the image unchanged (`mirrored_angle`).

Parts are made symmetric in the character's own frame (`aligned`), where the plane is y = 0 and
the reflection is y -> -y: a symmetric reconstruction samples its sections from normal +x there
(reconstruction.sections), so the reflection maps control point i of a section to control point
`mirror_index`(i) of the mirrored one, and a part's mirror is a permutation and a negation,
exact in floating point.
"""
from __future__ import annotations

import math
from dataclasses import replace
from functools import lru_cache

import numpy as np

from toonstudio.core.model import Part
from toonstudio.nurbs import NurbsSurface
from toonstudio.nurbs.fit import fit_closed_curves_uniform

__all__ = ["mirrored_angle", "reflected", "aligned", "rotated_parts", "mirror_index", "symmetrize"]

#: a part and its mirror agree to this share of the model's size when the hull is symmetric
PAIR_TOL = 1e-6


def mirrored_angle(angle_deg: float, front_deg: float) -> float:
    """The angle (degrees, [0, 360)) whose silhouette equals the one at `angle_deg`."""
    return (2.0 * front_deg + 180.0 - angle_deg) % 360.0


def reflected(point, front_deg: float) -> tuple[float, float, float]:
    """A world point (3,) reflected in the vertical plane with normal e_front."""
    p = np.asarray(point, float)
    n = np.array([math.cos(math.radians(front_deg)), math.sin(math.radians(front_deg)), 0.0])
    return tuple(float(x) for x in p - 2 * (p @ n) * n)


def aligned(front_deg: float) -> float:
    """The rotation (degrees) that takes world angles into the character's frame: a view at
    angle t is at t - aligned there, and the plane's front-back direction e_(phi + 90) is +x."""
    return front_deg + 90.0


def _rotate(points: np.ndarray, degrees: float) -> np.ndarray:
    """Points (..., 3) turned by `degrees` about the vertical axis."""
    c, s = math.cos(math.radians(degrees)), math.sin(math.radians(degrees))
    out = points.copy()
    out[..., 0] = c * points[..., 0] - s * points[..., 1]
    out[..., 1] = s * points[..., 0] + c * points[..., 1]
    return out


def rotated_parts(parts: list[Part], degrees: float) -> list[Part]:
    """The parts turned by `degrees` about the vertical axis (a NURBS turns with its control points)."""
    return [_with_net(p, _rotate(p.surface.control_points, degrees)) for p in parts]


@lru_cache(maxsize=8)
def mirror_index(n_ctrl: int, samples: int, degree: int = 3) -> np.ndarray:
    """(n_ctrl,) int: control point i of a closed uniform section fitted to samples taken from
    normal +x on becomes control point mirror_index[i] under y -> -y (the samples' order
    reverses about the first one). Read off the fit's operator: reversing the samples permutes
    its rows."""
    rng = np.random.default_rng(0)
    loop = rng.normal(size=(samples, 2))
    flipped = loop[(-np.arange(samples)) % samples] * [1.0, -1.0]
    a = fit_closed_curves_uniform(loop[None], n_ctrl, degree)[0]
    b = fit_closed_curves_uniform(flipped[None], n_ctrl, degree)[0] * [1.0, -1.0]
    i = np.arange(n_ctrl)
    for shift in range(n_ctrl):
        if np.allclose(b[(shift - i) % n_ctrl], a, atol=1e-9):
            return (shift - i) % n_ctrl
    raise ValueError(f"no mirror pairing for {n_ctrl} control points from {samples} samples")


def _mirror_net(net: np.ndarray, index: np.ndarray) -> np.ndarray:
    """A control net (n_u, n_v, 3) in the character's frame reflected in y = 0, u reindexed."""
    out = net[index].copy()
    out[..., 1] = -out[..., 1]
    return out


def symmetrize(parts: list[Part], front_deg: float, samples: int, tol: float = PAIR_TOL) -> tuple[list[Part], list[str]]:
    """Parts made exactly symmetric about the plane facing `front_deg`: a part that is its own
    mirror becomes the mean of itself and its mirror; a pair (a, b) becomes (m, mirror of m)
    with m the mean of a and b's mirror, so b's control points are a's mirrored to rounding.

    Parts must come from `build_parts` with symmetry (samples: the sections' sample count); tol:
    how far (a share of the model's size) a part may be from its partner's mirror (looser after a
    deformation, whose two sides agree only to the solver's accuracy).
    Returns the parts and the names of those with no mirror partner (left as they are).
    """
    turn = aligned(front_deg)
    nets = [_rotate(p.surface.control_points, -turn) for p in parts]
    size = max(float(np.ptp(np.concatenate([n.reshape(-1, 3) for n in nets]), axis=0).max()), 1e-300)
    partner = [None] * len(parts)
    for a, net in enumerate(nets):
        if partner[a] is not None:
            continue
        mirrored = _mirror_net(net, mirror_index(net.shape[0], samples, parts[a].surface.degree_u))
        gaps = {b: float(np.abs(nets[b] - mirrored).max()) for b in range(a, len(parts))
                if partner[b] is None and nets[b].shape == net.shape
                and np.array_equal(parts[b].surface.knots_v, parts[a].surface.knots_v)}
        nearest = min(gaps, key=gaps.get, default=None)     # itself, or the part across the plane
        if nearest is not None and gaps[nearest] <= tol * size:
            partner[a], partner[nearest] = nearest, a
    out = list(parts)
    for a, b in enumerate(partner):
        if b is None or b < a:
            continue
        index = mirror_index(nets[a].shape[0], samples, parts[a].surface.degree_u)
        mean = 0.5 * (nets[a] + _mirror_net(nets[b], index))
        out[a] = _with_net(parts[a], _rotate(mean, turn))
        if b != a:
            out[b] = _with_net(parts[b], _rotate(_mirror_net(mean, index), turn))
    return out, [p.name for p, b in zip(parts, partner) if b is None]


def _with_net(part: Part, net: np.ndarray) -> Part:
    s = part.surface
    surface = NurbsSurface(s.degree_u, s.degree_v, s.knots_u, s.knots_v, net, s.weights,
                           periodic_u=s.periodic_u, periodic_v=s.periodic_v)
    return replace(part, surface=surface)
