"""Keyframe registration (toonstudio.animation.register) on the analytic figure."""
import time

import numpy as np
from scipy.spatial.transform import Rotation

from toonstudio.animation.register import (Keyframe, PosedMasks, RegistrationError, RegistrationSettings, fill_triangles,
                                          register)
from toonstudio.animation.rig import REST, Pose, build_rig
from tests.animation.figure import FRAME, SIZE, figure


def test_the_scanline_union_is_the_pixel_centre_rule():
    rng = np.random.default_rng(3)
    xy = rng.uniform(-5, 45, size=(30, 2))
    tris = rng.integers(0, 30, size=(12, 3))
    mask = fill_triangles(xy, tris, 40, 36)
    r, c = np.mgrid[0:36, 0:40]
    centres = np.stack([c.ravel() + 0.5, r.ravel() + 0.5], 1)
    truth = np.zeros(len(centres), bool)
    for t in tris:                                   # barycentric signs, either winding
        a, b, d = xy[t]
        cross = lambda p, q, x: (q[0] - p[0]) * (x[:, 1] - p[1]) - (q[1] - p[1]) * (x[:, 0] - p[0])  # noqa: E731
        s = np.stack([cross(a, b, centres), cross(b, d, centres), cross(d, a, centres)])
        truth |= np.all(s >= 0, axis=0) | np.all(s <= 0, axis=0)
    truth = truth.reshape(36, 40)
    assert (mask != truth).sum() <= 3, (mask != truth).sum()     # only centres on an edge may differ


def test_registration_recovers_a_raised_arm_from_one_drawing():
    model = figure()
    rig = build_rig(model)
    masks = PosedMasks(model, rig)
    true = Pose({"arm_right": (0.0, -35.0, 0.0)})
    drawing = masks.mask(true, FRAME, SIZE, SIZE)
    start = time.perf_counter()
    result = register(model, rig, [Keyframe(drawing, FRAME)], masks=masks)
    seconds = time.perf_counter() - start
    assert result.ious[0] > 0.98, result
    arm = Rotation.from_euler("xyz", result.pose.rotation("arm_right"), degrees=True).apply([1, 0, 0])
    truth = Rotation.from_euler("xyz", (0, -35, 0), degrees=True).apply([1, 0, 0])
    assert np.degrees(np.arccos(np.clip(arm @ truth, -1, 1))) < 3.0, result.pose
    for part in ("arm_left", "head", "leg_left", "leg_right"):      # what the drawing shows at rest stays
        assert np.abs(result.pose.rotation(part)).max() < 10, result.pose
    assert seconds < 15, seconds


def test_registration_that_cannot_match_says_so_with_its_residual():
    model = figure()
    rig = build_rig(model)
    blob = np.zeros((SIZE, SIZE), bool)
    blob[5:40, 100:150] = True                       # nothing like the figure
    try:
        register(model, rig, [Keyframe(blob, FRAME)], REST, RegistrationSettings(scan_deg=(-90, 90), steps_deg=(8.0,)))
    except RegistrationError as exc:
        assert exc.residual > 0.15 and "did not converge" in str(exc)
    else:
        raise AssertionError("a drawing of something else was registered")


def test_a_keyframe_with_part_layers_pins_the_parts_the_figure_cannot():
    """An arm turned 30 degrees about the line of sight and crossing the body: with the arm's own
    silhouette as a layer, the registration matches that layer too (parts' IoU in the misfit)."""
    model = figure()
    rig = build_rig(model)
    masks = PosedMasks(model, rig)
    true = Pose({"arm_right": (0.0, -30.0, 0.0)})
    whole = masks.mask(true, FRAME, SIZE, SIZE)
    arm = masks.mask(true, FRAME, SIZE, SIZE, part="arm_right")
    assert 0 < arm.sum() < whole.sum()                             # the part's mask is the part's
    plain = register(model, rig, [Keyframe(whole, FRAME)], masks=masks)
    layered = register(model, rig, [Keyframe(whole, FRAME, {"arm_right": arm, "not_a_part": arm})], masks=masks)
    posed = lambda r: masks.mask(r.pose, FRAME, SIZE, SIZE, part="arm_right")       # noqa: E731
    from toonstudio.animation.register import _iou
    assert _iou(posed(layered), arm) > 0.9 and _iou(posed(layered), arm) >= _iou(posed(plain), arm) - 0.02
