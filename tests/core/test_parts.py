import numpy as np

from toonstudio.core.parts import convex_overlap, track_parts
from toonstudio.core.polyline import polygon_area, resample_closed


def square(cx, cy, h=1.0):
    return np.array([[cx - h, cy - h], [cx + h, cy - h], [cx + h, cy + h], [cx - h, cy + h]], float)


def test_convex_overlap_separating_axis():
    assert convex_overlap(square(0, 0), square(1.5, 1.5))
    assert not convex_overlap(square(0, 0), square(2.5, 0))
    tri = np.array([[0, 0], [4, 0], [0, 4]], float)
    assert not convex_overlap(tri, square(3, 3, 0.9))  # boxes overlap, the shapes do not
    assert convex_overlap(tri, square(1, 1, 0.5))


def test_two_legs_merge_into_a_torso_then_an_arm_splits_off():
    legs = [square(-2, 0), square(2, 0)]
    torso = [square(0, 0, 3)]
    torso_and_arm = [square(0, 0, 3), square(6, 0, 1)]
    slices = [legs, legs, torso, torso, torso_and_arm, torso_and_arm, []]
    parts = track_parts(slices)
    members = [p.members for p in parts]
    assert members[0] == ((0, 0), (1, 0)) and members[1] == ((0, 1), (1, 1))
    assert members[2] == ((2, 0), (3, 0), (4, 0), (5, 0))  # the torso goes on past the arm
    assert members[3] == ((4, 1), (5, 1))  # the arm starts a part of its own
    assert parts[2].below == (0, 1) and parts[0].above == (2,) and parts[1].above == (2,)
    assert parts[3].below == ()


def test_a_split_ends_the_part_and_starts_two():
    slices = [[square(0, 0, 3)], [square(-2, 0), square(2, 0)]]
    parts = track_parts(slices)
    assert len(parts) == 3 and parts[0].above == (1, 2) and parts[1].below == (0,)


def test_resample_closed_is_uniform_and_keeps_the_shape():
    poly = square(0, 0, 2.0)
    pts = resample_closed(poly, 64)
    steps = np.linalg.norm(np.diff(np.vstack([pts, pts[:1]]), axis=0), axis=1)
    assert np.allclose(steps, 16 / 64, atol=1e-12)  # corners fall on samples: 16 / 64 divides each side
    assert abs(np.abs(pts).max(1).min() - 2.0) < 1e-12  # every point lies on the square
    assert abs(polygon_area(pts) - 16.0) < 1e-9


def test_small_fragments_beside_a_torso_do_not_break_it():
    torso = square(0, 0, 3)
    slices = [[torso], [torso, square(3.5, 0, 0.4)], [torso, square(3.5, 0, 0.4)], [torso],
              [square(0.5, 0, 3), square(-3.2, 0, 0.5)], [square(0, 0, 3.1)]]
    parts = track_parts(slices)
    assert parts[0].members == tuple((s, 0) for s in range(6))  # one torso, bottom to top
    assert parts[1].members == ((1, 1), (2, 1)) and parts[1].below == () and parts[1].above == ()
    assert parts[2].members == ((4, 1),) and parts[2].above == (0,)  # the arm ends in the torso
