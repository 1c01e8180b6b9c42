"""Mirror symmetry about a vertical plane: free views, the plane found from the drawings, and
exactly symmetric parts.

A character symmetric about the vertical plane that faces the front view at angle phi (the plane
through the vertical axis with normal e_phi, the front view's image right) has at angle t the
same silhouette, pixel for pixel, as at 2 phi + 180 - t: reflecting in that plane maps the view
direction of t onto that of its partner and leaves the image unchanged. So every drawing is
also a drawing at its partner angle (`mirrored_angle`).

The parts are made symmetric in the character's own frame (`aligned`), where the plane is
y = 0 and the reflection is y -> -y: the sections' samples start on the plane's front-back
direction there (`sections.support_sections` samples from normal +x), so the reflection maps
control point i of a section to control point `mirror_index`(i) of the mirrored one, and a
part's mirror is a permutation and a negation, exact in floating point.
"""
from __future__ import annotations

import math
from dataclasses import replace
from functools import lru_cache

import numpy as np

from toonstudio.core.frame import ViewFrame
from toonstudio.core.model import Part
from toonstudio.nurbs import NurbsSurface
from toonstudio.nurbs.fit import fit_closed_curves_uniform

__all__ = ["mirrored_angle", "with_mirrored_views", "aligned", "rotated_parts", "mirror_index", "symmetrize",
           "detect_front_angle", "SymmetryEstimate"]

#: two views closer than this (degrees, modulo 180) carry the same silhouette information
SAME_VIEW_DEG = 0.5
#: misfits closer than this to the least are as good (a flat bottom: few views, round figures)
FLAT = 1e-4
#: a part and its mirror agree to this share of the model's size when the hull is symmetric
PAIR_TOL = 1e-6


def mirrored_angle(angle_deg: float, front_deg: float) -> float:
    """The angle (degrees, [0, 360)) whose silhouette equals the one at `angle_deg`."""
    return (2.0 * front_deg + 180.0 - angle_deg) % 360.0


def with_mirrored_views(silhouettes: list, frames: list[ViewFrame], front_deg: float) -> tuple[list, list]:
    """The views plus each one's mirrored partner (the same silhouette at `mirrored_angle`),
    leaving out partners within SAME_VIEW_DEG (modulo 180) of a view already there."""
    sils, out = list(silhouettes), list(frames)
    for sil, frame in zip(silhouettes, frames):
        angle = mirrored_angle(frame.angle_deg, front_deg)
        if all(min((angle - f.angle_deg) % 180.0, 180.0 - (angle - f.angle_deg) % 180.0) >= SAME_VIEW_DEG
               for f in out):
            sils.append(sil)
            out.append(replace(frame, angle_deg=angle))
    return sils, out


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


def symmetrize(parts: list[Part], front_deg: float, samples: int) -> tuple[list[Part], list[str]]:
    """Parts made exactly symmetric about the plane facing `front_deg`: a part that is its own
    mirror becomes the mean of itself and its mirror; a pair (a, b) becomes (m, mirror of m)
    with m the mean of a and b's mirror, so b's control points are a's mirrored to rounding.

    Parts must come from `build_parts` with symmetry (samples: the sections' sample count).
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
        for b in range(a, len(parts)):
            if (partner[b] is None and nets[b].shape == net.shape
                    and np.array_equal(parts[b].surface.knots_v, parts[a].surface.knots_v)
                    and np.abs(nets[b] - mirrored).max() <= PAIR_TOL * size):
                partner[a], partner[b] = b, a
                break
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


class SymmetryEstimate:
    """What `detect_front_angle` found: the plane's front angle (degrees, [0, 180)), how far the
    drawings are from symmetric about it (`misfit`: how far the mirrored views cut into the
    drawings' own extents, over the figure's mean half-width), and whether that is close
    enough to use."""

    #: drawings of a symmetric character misfit by under this; a lopsided one by several times it
    ACCEPT = 0.01

    def __init__(self, front_deg: float, misfit: float):
        self.front_deg, self.misfit = front_deg, misfit

    @property
    def accepted(self) -> bool:
        return self.misfit <= self.ACCEPT

    def describe(self) -> str:
        verdict = "symmetric" if self.accepted else f"not symmetric enough to use (misfit over {self.ACCEPT:g})"
        return f"mirror plane facing {self.front_deg:.1f} deg, misfit {self.misfit:.4f}: {verdict}"


def _row_extents(silhouettes: list, frames: list[ViewFrame], rows: int = 32) -> tuple[np.ndarray, np.ndarray]:
    """Support values (R, 2V) of the figure's horizontal slices at R heights every view covers,
    along the views' rights e_t then lefts -e_t, in world units about the axis; and those
    directions (2V,) in radians. From each view's outermost silhouette pixels in the row."""
    tops, bottoms = [], []
    for sil, f in zip(silhouettes, frames):
        filled = np.flatnonzero(sil.any(axis=1))
        if not len(filled):
            return np.zeros((0, 2 * len(frames))), np.zeros(2 * len(frames))
        tops.append(f.height_of_row(filled[-1] + 0.5))
        bottoms.append(f.height_of_row(filled[0] + 0.5))
    z = np.linspace(max(tops), min(bottoms), rows + 2)[1:-1]
    h = np.empty((rows, 2 * len(frames)))
    for v, (sil, f) in enumerate(zip(silhouettes, frames)):
        r = np.clip(f.row_of_height(z), 0, sil.shape[0] - 1)
        cols = [np.flatnonzero(sil[k]) for k in r]
        h[:, v] = [(c[-1] + 1 - f.axis_x) / f.scale if len(c) else np.nan for c in cols]
        h[:, len(frames) + v] = [(f.axis_x - c[0]) / f.scale if len(c) else np.nan for c in cols]
    t = np.radians([f.angle_deg for f in frames])
    return h[np.isfinite(h).all(axis=1)], np.r_[t, t + math.pi]


def _supports(h: np.ndarray, theta: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Support values (R, M) along directions `at` (M,) of the polygons {x : x . e_k <= h_k}
    (R, K) with normals theta (K,): in 2D the bound is met by two of the constraints, so it is the
    least of a_k h_k + b_l h_l over the pairs whose normals' cone holds the direction
    (e = a e_k + b e_l, a, b >= 0)."""
    gap = np.sin(theta[None, :] - theta[:, None])                                  # (K, K): sin(l - k)
    a = np.sin(theta[None, None, :] - at[:, None, None]) / np.where(np.abs(gap) > 1e-9, gap, np.nan)
    b = np.sin(at[:, None, None] - theta[None, :, None]) / np.where(np.abs(gap) > 1e-9, gap, np.nan)
    ok = (a >= -1e-12) & (b >= -1e-12)                                              # (M, K, K)
    bound = h[:, None, :, None] * a[None] + h[:, None, None, :] * b[None]            # (R, M, K, K)
    bound = np.where(ok[None], bound, np.inf).min(axis=(2, 3))
    alone = np.abs(np.cos(at[:, None] - theta[None, :]) - 1) < 1e-12                # a constraint along it
    return np.minimum(bound, np.where(alone[None], h[:, None, :], np.inf).min(axis=2))


def detect_front_angle(silhouettes: list, frames: list[ViewFrame]) -> SymmetryEstimate:
    """The front angle of the mirror plane the drawings agree with best.

    For a plane facing phi, each view's row extents are also those of its mirrored view
    (`mirrored_angle`). For a symmetric figure and the right phi, the slice these bound
    together still reaches every drawn extent; a wrong phi or a lopsided figure makes the
    mirrored extents cut into the drawn ones. The misfit is the mean cut over the figure's mean
    half-width, over a 2-degree grid of phi and then a 0.1-degree one about the best (where
    few views leave the misfit flat about its least, the middle of the flat).
    """
    h, theta = _row_extents(silhouettes, frames)
    if not len(h):
        return SymmetryEstimate(0.0, math.inf)
    scale = max(float(np.abs(h).mean()), 1e-300)
    V = len(frames)
    t = np.radians([f.angle_deg for f in frames])

    def misfit(front_deg: float) -> float:
        mirrored = np.radians(2.0 * front_deg + 180.0) - t
        normals = np.r_[theta, mirrored, mirrored + math.pi]
        values = np.concatenate([h, h], axis=1)                 # a mirrored view's right is the drawing's
        return float((h - _supports(values, normals, theta)).mean() / scale)

    grid = np.arange(0.0, 180.0, 2.0)
    best = float(grid[np.argmin([misfit(a) for a in grid])])
    fine = best + np.arange(-2.0, 2.0001, 0.1)
    values = np.array([misfit(a) for a in fine])
    best = float(fine[values <= values.min() + FLAT].mean())   # the middle of a flat bottom
    return SymmetryEstimate(best % 180.0, misfit(best))
