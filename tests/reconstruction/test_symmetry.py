"""Mirror symmetry (reconstruction.symmetry) on figures of spheres, whose silhouettes are exact discs."""
import math

import numpy as np
import pytest

from toonstudio.core.frame import ViewFrame
from toonstudio.reconstruction.build import ReconstructionSettings, SettingsError, build_parts
from toonstudio.reconstruction.raster import iou
from toonstudio.core.mirror import aligned, mirror_index, mirrored_angle, rotated_parts
from toonstudio.reconstruction.symmetry import detect_front_angle
from tests.reconstruction.test_reconstruct import SIZE, SCALE, build, ellipsoid_silhouette

FRONT = 30.0


def figure(front_deg=FRONT, lopsided=0.0):
    """Spheres (centre, radius) of a figure symmetric about the plane facing front_deg: two legs,
    a body set back from the axis, a head in front; `lopsided` moves the left leg out."""
    c, s = math.cos(math.radians(front_deg)), math.sin(math.radians(front_deg))
    right = np.array([c, s])          # e_front: the plane's normal
    back = np.array([-s, c])
    def at(side, depth, z):
        xy = side * right + depth * back
        return (xy[0], xy[1], z)
    return [(at(0.45 + lopsided, 0.1, 0.45), 0.3), (at(-0.45, 0.1, 0.45), 0.3),
            (at(0.0, 0.2, 1.15), 0.55), (at(0.0, -0.3, 1.75), 0.3)]


def silhouettes(frames, spheres, size=SIZE):
    return [np.any([ellipsoid_silhouette(f, centre, (r, r, r), size) for centre, r in spheres], axis=0)
            for f in frames]


def frames_at(angles, size=SIZE):
    return [ViewFrame(a, size / 2, 0.95 * size, SCALE * 0.9 * size / SIZE) for a in angles]


def reflect(points, front_deg):
    """Points (..., 3) reflected in the vertical plane with normal e_front."""
    n = np.array([math.cos(math.radians(front_deg)), math.sin(math.radians(front_deg)), 0.0])
    return points - 2 * (points @ n)[..., None] * n


def test_a_symmetric_figure_draws_the_same_at_the_mirrored_angle():
    assert mirrored_angle(45, 0) == 135 and mirrored_angle(0, 0) == 180 and mirrored_angle(100, 30) == 140
    spheres = figure()
    for t in (0, 45, 100):
        a, b = silhouettes(frames_at([t, mirrored_angle(t, FRONT)]), spheres)
        assert iou(a, b) > 0.998
    a, b = silhouettes(frames_at([45, mirrored_angle(45, FRONT)]), figure(lopsided=0.2))
    assert iou(a, b) < 0.97


def test_the_symmetric_model_is_mirrored_exactly_with_paired_names():
    frames = frames_at([0, 45, 90])
    model = build(frames, silhouettes(frames, figure()), symmetry=FRONT)
    nets = {p.name: p.surface.control_points for p in model.parts}
    legs = sorted(n for n in nets if n.endswith(("_left", "_right")) or "_left_" in n or "_right_" in n)
    assert len(legs) == 2 and {n.replace("left", "right") for n in legs} == {legs[0].replace("left", "right")}
    index = mirror_index(100, 400)
    for name, net in nets.items():
        partner = nets[name.replace("left", "#").replace("right", "left").replace("#", "right")]
        assert np.abs(reflect(net, FRONT)[index] - partner).max() <= 1e-12, name
    free = build(frames, silhouettes(frames, figure()))
    leg_nets = [p.surface.control_points for p in free.parts if p.name.startswith("part_h02")]
    assert (leg_nets[0].shape != leg_nets[1].shape                                     # not by chance
            or np.abs(reflect(leg_nets[0], FRONT)[index] - leg_nets[1]).max() > 1e-3)


def test_symmetry_makes_three_drawings_as_good_as_six():
    spheres = figure()
    held = frames_at([22.5, 67.5, 120, 160, 200, 250, 300, 340])
    truth = silhouettes(held, spheres)

    def held_out_iou(angles, **settings):
        frames = frames_at(angles)
        model = build(frames, silhouettes(frames, spheres), **settings)
        from toonstudio.reconstruction.raster import model_mask
        return np.mean([iou(model_mask(model, f, SIZE, SIZE) > 0, t) for f, t in zip(held, truth)])

    three, mirrored = held_out_iou([0, 45, 90]), held_out_iou([0, 45, 90], symmetry=FRONT)
    six = held_out_iou([0, 45, 90, 135, 150, 170])
    assert mirrored > three + 0.01 and mirrored > six - 0.005, (three, mirrored, six)


@pytest.mark.parametrize("front", [0.0, FRONT, 113.0])
def test_the_plane_is_found_within_a_degree(front):
    frames = frames_at([0, 45, 90], 768)
    found = detect_front_angle(silhouettes(frames, figure(front), 768), frames)
    assert found.accepted and min(abs(found.front_deg - front) % 180, 180 - abs(found.front_deg - front) % 180) < 1.0


def test_a_lopsided_figure_is_refused():
    frames = frames_at([0, 45, 90, 135])
    found = detect_front_angle(silhouettes(frames, figure(lopsided=0.25)), frames)
    assert not found.accepted and "not symmetric" in found.describe()


def test_the_setting_takes_the_project_forms_and_names_bad_ones():
    assert ReconstructionSettings.from_mapping({"symmetry": {"front_angle_deg": 30}}).symmetry == 30.0
    assert ReconstructionSettings.from_mapping({"symmetry": "auto"}).symmetry == "auto"
    assert ReconstructionSettings.from_mapping({"symmetry": "off"}).symmetry is None
    assert ReconstructionSettings().symmetry is None
    for bad in ("left", {"front": 3}, float("nan"), True, 1e300, {"front_angle_deg": -400}):
        with pytest.raises(SettingsError) as err:
            ReconstructionSettings.from_mapping({"symmetry": bad})
        assert err.value.field == "symmetry"


def test_parts_turn_with_their_control_points():
    frames = frames_at([0, 90])
    parts, _ = build_parts(silhouettes(frames, figure()), frames, ReconstructionSettings(), lambda *a: None)
    turned = rotated_parts(rotated_parts(parts, aligned(FRONT)), -aligned(FRONT))
    for a, b in zip(parts, turned):
        assert np.allclose(a.surface.control_points, b.surface.control_points, atol=1e-12)


def test_a_contour_stroke_on_one_side_moves_the_other_side_as_much():
    """An outline stroke pulling the right leg out at 0 degrees moves the left leg out by the same
    amount, and the model stays exactly symmetric."""
    from toonstudio.refinement.apply import apply_strokes, outline_loops
    from toonstudio.refinement.strokes import ContourStroke, RefineSettings

    frames = frames_at([0, 45, 90])
    sils = silhouettes(frames, figure(0.0))
    model = build(frames, sils, symmetry=0.0)
    front = frames[0]
    leg = silhouettes([front], [figure(0.0)[1]])[0]                  # the leg at -x: its outline
    loop = max(outline_loops(leg), key=len)
    outer = loop[loop[:, 0] < np.median(loop[:, 0])]
    stroke = ContourStroke("leg", 0.0, 0, tuple(map(tuple, outer - [4.0, 0.0])))
    settings = RefineSettings(mirror_front_deg=0.0)
    moved = apply_strokes(model, [stroke], settings).model
    free = apply_strokes(model, [stroke], RefineSettings()).model
    from toonstudio.reconstruction.raster import model_mask
    def widths(m):
        mask = model_mask(m, front, SIZE, SIZE) > 0
        rows = mask[int(0.95 * SIZE - SCALE * 0.9 * 0.45)]
        cols = np.flatnonzero(rows)
        return SIZE / 2 - cols[0], cols[-1] + 1 - SIZE / 2        # reach to the left, to the right
    before, after, alone = widths(model), widths(moved), widths(free)
    assert after[0] - before[0] > 2.5 and abs((after[1] - before[1]) - (after[0] - before[0])) <= 1.0, (before, after)
    assert alone[1] - before[1] < 1.0                                # without the mirror only one side moves
    index = mirror_index(100, 400)
    nets = {p.name: p.surface.control_points for p in moved.parts}
    for name, net in nets.items():
        partner = nets[name.replace("left", "#").replace("right", "left").replace("#", "right")]
        assert np.abs(reflect(net, 0.0)[index] - partner).max() <= 1e-12, name


def test_after_a_stroke_legs_near_the_plane_keep_their_partners():
    """The mirror pairs a part with the nearest mirrored part, itself included: a leg close to the
    plane stays a leg (with a loose tolerance it used to pair with itself and move onto the plane)."""
    from toonstudio.core.mirror import symmetrize

    frames = frames_at([0, 45, 90])
    spheres = [((0.22, 0.1, 0.45), 0.18), ((-0.22, 0.1, 0.45), 0.18), ((0.0, 0.2, 1.1), 0.5)]
    model = build(frames, silhouettes(frames, spheres), symmetry=0.0)
    again, alone = symmetrize(list(model.parts), 0.0, 400, tol=0.5)
    assert alone == []
    for a, b in zip(model.parts, again):
        assert np.abs(a.surface.control_points - b.surface.control_points).max() < 1e-9, a.name
