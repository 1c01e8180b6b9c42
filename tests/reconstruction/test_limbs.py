"""Limbs found in the drawings (reconstruction.limbs): a figure of ellipsoids with its arms held out."""
import numpy as np

from toonstudio.core.frame import ViewFrame
from toonstudio.reconstruction.build import ReconstructionSettings, reconstruct_parts
from toonstudio.reconstruction.limbs import limb_drawings
from tests.reconstruction.test_reconstruct import ellipsoid_silhouette

SIZE = 320
FIGURE = [((0.0, 0.0, 1.0), (0.35, 0.25, 0.5)), ((0.0, 0.0, 1.72), (0.25, 0.25, 0.25)),
          ((0.65, 0.0, 1.25), (0.38, 0.09, 0.09)), ((-0.65, 0.0, 1.25), (0.38, 0.09, 0.09)),
          ((0.15, 0.0, 0.35), (0.11, 0.11, 0.35)), ((-0.15, 0.0, 0.35), (0.11, 0.11, 0.35))]
ANGLES = [0, 45, 90, 135, 180, 225, 270, 315]


def setup(figure=FIGURE):
    frames = [ViewFrame(a, SIZE / 2, 0.95 * SIZE, 130.0) for a in ANGLES]
    return frames, [np.any([ellipsoid_silhouette(f, c, ax, SIZE) for c, ax in figure], axis=0) for f in frames]


def build(frames, sils, **settings):
    return reconstruct_parts(sils, frames, ReconstructionSettings(**settings), lambda *a: None)[0]


def extent(part):
    pts = part.surface.control_points.reshape(-1, 3)
    return np.ptp(pts, axis=0)


def test_arms_held_out_become_tubes_of_their_own_and_the_body_no_shelf():
    frames, sils = setup()
    parts = build(frames, sils)
    limbs = [p for p in parts if p.name.startswith("limb_")]
    assert len(limbs) == 2, [p.name for p in parts]
    for limb in limbs:
        x, y, z = extent(limb)
        assert x > 2.5 * max(y, z), (x, y, z)                        # longer than it is thick
    widest = max(extent(p)[0] for p in parts if not p.name.startswith("limb_"))
    assert widest < 0.9, widest                                     # the body stops at the shoulders
    fused = build(frames, sils, limbs="off")
    assert max(extent(p)[0] for p in fused) > 1.8             # without: a shelf from hand to hand


def test_a_figure_without_horizontal_limbs_has_none():
    frames, sils = setup([FIGURE[0], FIGURE[1], FIGURE[4], FIGURE[5]])
    assert limb_drawings(sils, frames) is None
