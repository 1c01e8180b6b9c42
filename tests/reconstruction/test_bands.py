"""Bands (reconstruction.parts.split_bands): a head with an ear each side whose outlines meet the
head's in every view over a band of heights, drawn exactly in 8 views (an ellipsoid's shadow is
an ellipse). The hull's slice there is one convex component across ears and head."""
import numpy as np
import pytest

import toonstudio.reconstruction.build as build_module
from tests.reconstruction.test_reconstruct import ellipsoid_silhouette
from tests.reconstruction.test_side_limbs import section, surface_points
from toonstudio.core.frame import ViewFrame
from toonstudio.core.model import Model, ModelView
from toonstudio.reconstruction.build import ReconstructionSettings, reconstruct_parts
from toonstudio.reconstruction.raster import iou, model_mask

SIZE = 384
HEAD = ((0.0, 0.0, 1.0), (0.3, 0.3, 0.3))
#: flat ears, 0.4 tall: their outlines in the front view meet the head's for |z - 1| < 0.115
EARS = [((s * 0.4, 0.0, 1.0), (0.15, 0.03, 0.2)) for s in (1, -1)]


def head_and_ears():
    frames = [ViewFrame(a, SIZE / 2, 0.95 * SIZE, 150.0) for a in range(0, 360, 45)]
    sils = [np.any([ellipsoid_silhouette(f, c, ax, SIZE) for c, ax in (HEAD, *EARS)], axis=0) for f in frames]
    parts = reconstruct_parts(sils, frames, ReconstructionSettings(), lambda *a: None)[0]
    return frames, sils, parts


@pytest.fixture(scope="module")
def banded():
    return head_and_ears()


def test_each_ear_is_one_part_through_the_band_and_the_head_stays_round(banded):
    frames, sils, parts = banded
    for side in (1, -1):                                    # one part through the band, the ear's
        ears = [p for p in parts if side * surface_points(p, 60)[:, 0].mean() > 0.25]
        through = [p for p in ears if p.z_range[0] < 0.85 and p.z_range[1] > 1.15]
        assert len(through) == 1, [(p.name, p.z_range) for p in ears]
    head = section(parts, 1.0)
    assert np.ptp(head[:, 0]) < 1.1 * 2 * HEAD[1][0], np.ptp(head[:, 0])
    model = Model("bands", tuple(parts), tuple(ModelView(f, SIZE, SIZE) for f in frames))
    for f, s in zip(frames, sils):                          # the cells cover the hull's component
        assert iou(model_mask(model, f, SIZE, SIZE), s) >= 0.99


def test_without_the_cut_the_head_swallows_the_ears_in_the_band(monkeypatch):
    monkeypatch.setattr(build_module, "split_bands", lambda slices, overlaps, dz, overlap: (slices, overlaps))
    _, _, parts = head_and_ears()
    bar = section(parts, 1.0)
    assert np.ptp(bar[:, 0]) > 1.5 * 2 * HEAD[1][0], np.ptp(bar[:, 0])
