import numpy as np

from scipy.spatial import ConvexHull

from toonstudio.reconstruction.parts import (PartTrack, absorb_slivers, convex_overlap, drop_ghosts, overlapped,
                                             track_parts)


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


def test_legs_go_on_into_the_torso_they_meet_and_the_torso_not_into_the_legs():
    legs = [square(-2, 0), square(2, 0)]
    torso = [square(0, 0, 3)]
    slices = [legs] * 4 + [torso] * 6
    parts = track_parts(slices)
    carried, out, sources = overlapped(parts, slices, 3)
    for leg in carried[:2]:
        assert [s for s, _ in leg.members] == list(range(7))     # three slices into the torso
        for s, k in leg.members[4:]:
            assert np.allclose(out[s][k], slices[0][leg.members[0][1]])   # its end section, inside the torso
            assert sources[s, k] == leg.members[3]                         # carried from there
    assert carried[2].members == parts[2].members                # a leg's section is under half the torso's
    assert [len(comps) for comps in out] == [2] * 4 + [3] * 3 + [1] * 3
    assert len(sources) == 6


def test_a_split_ends_the_part_and_starts_two():
    slices = [[square(0, 0, 3)], [square(-2, 0), square(2, 0)]]
    parts = track_parts(slices)
    assert len(parts) == 3 and parts[0].above == (1, 2) and parts[1].below == (0,)


def test_small_fragments_beside_a_torso_do_not_break_it():
    torso = square(0, 0, 3)
    slices = [[torso], [torso, square(3.5, 0, 0.4)], [torso, square(3.5, 0, 0.4)], [torso],
              [square(0.5, 0, 3), square(-3.2, 0, 0.5)], [square(0, 0, 3.1)]]
    parts = track_parts(slices)
    assert parts[0].members == tuple((s, 0) for s in range(6))  # one torso, bottom to top
    assert parts[1].members == ((1, 1), (2, 1)) and parts[1].below == () and parts[1].above == ()
    assert parts[2].members == ((4, 1),) and parts[2].above == (0,)  # the arm ends in the torso


def disc(cx, r, n=48):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.stack([cx + r * np.cos(t), r * np.sin(t)], 1)


def merged(*polys):
    """The slice component where convex pieces have merged: the convex hull of their union (CCW)."""
    pts = np.vstack(polys)
    return pts[ConvexHull(pts).vertices]


def test_the_dominant_component_goes_on_through_merges_and_splits():
    """A tall cylinder (r 3) with two arm cylinders (r 1) beside it that merge into it for ten
    slices: the body stays one part bottom to top, each arm is one part that ends in the body,
    and the body's cap-free run covers every slice."""
    body, left, right = disc(0, 3), disc(-4.5, 1), disc(4.5, 1)
    slices = ([[body]] * 10 + [[left, body, right]] * 20 + [[merged(left, body, right)]] * 10
              + [[body]] * 20)
    parts = track_parts(slices)
    assert len(parts) == 3
    torso = max(parts, key=lambda p: len(p.members))
    assert [s for s, _ in torso.members] == list(range(60))               # continuous, no gaps
    arms = [p for p in parts if p is not torso]
    assert all([s for s, _ in p.members] == list(range(10, 30)) for p in arms)
    assert all(p.above == (parts.index(torso),) and p.below == () for p in arms)


def test_flicker_between_merged_and_apart_does_not_cut_parts():
    """Head (r 3) and ear (r 1.5) whose slices flicker between apart and merged (the exact hull
    of a drawing does this where the ear meets the head): two parts, the ear going on through
    the merged slices (sharing the merged component); two legs that merge, part for one slice
    and merge again: two legs and one torso."""
    head, ear = disc(0, 3), disc(5, 1.5)
    flicker = [[head, ear], [merged(head, ear)]] * 3
    parts = track_parts([[head, ear]] * 5 + flicker + [[head, ear]] * 5)
    assert len(parts) == 2
    head_part, ear_part = parts
    assert head_part.members == tuple((s, 0) for s in range(16))
    assert ear_part.members == tuple((s, 0 if s in (6, 8, 10) else 1) for s in range(16))

    legs, torso = [disc(-1.5, 1), disc(1.5, 1)], merged(disc(-1.5, 1), disc(1.5, 1))
    parts = track_parts([legs] * 6 + [[torso], legs] + [[torso]] * 6)
    assert len(parts) == 3
    assert parts[0].members == tuple((s, 0) for s in range(8))             # through the torso at 6
    assert parts[1].members == tuple((s, 0 if s == 6 else 1) for s in range(8))
    assert [s for s, _ in parts[2].members] == list(range(6, 14))          # the torso, continuous
    assert parts[2].below == (0, 1)


def box(x0, x1, y0, y1):
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], float)


def test_a_sliver_between_a_leg_and_the_torso_joins_the_bigger_one():
    slices = ([[box(-3, -2, 0, 1)]] * 20 + [[box(-3, 2, 0, 1)]] * 2 + [[box(-3, 2, -1, 2)]] * 20)
    tracks = [PartTrack(tuple((s, 0) for s in range(20)), (), (1,)),
              PartTrack(((20, 0), (21, 0)), (0,), (2,)),
              PartTrack(tuple((s, 0) for s in range(22, 42)), (1,), ())]
    leg, torso = absorb_slivers(tracks, slices, dz=0.1, min_side=0.5)
    assert torso.members == tuple((s, 0) for s in range(20, 42))     # the sliver is the torso's bottom
    assert leg.members == tracks[0].members and leg.above == (1,) and torso.below == (0,)


def test_a_sliver_beside_the_torso_goes_and_leaves_no_link_behind():
    torso = [box(-2, 2, -1, 1)]
    slices = [torso] * 10 + [torso + [box(2.5, 2.7, 0, 0.2)]] * 2 + [torso] * 10
    tracks = [PartTrack(tuple((s, 0) for s in range(22)), (), (1,)),
              PartTrack(((10, 1), (11, 1)), (0,), (0,))]
    (only,) = absorb_slivers(tracks, slices, dz=0.1, min_side=0.5)
    assert only.members == tracks[0].members and only.below == () and only.above == ()


def test_parts_that_are_no_slivers_stay_as_they_are():
    slices = [[box(-3, -2, 0, 1), box(2, 3, 0, 1)]] * 20
    tracks = [PartTrack(tuple((s, k) for s in range(20)), (), ()) for k in (0, 1)]
    assert absorb_slivers(tracks, slices, dz=0.1, min_side=0.5) == tracks


def test_the_ghosts_of_two_balls_seen_from_two_sides_go():
    """Two boxes on a diagonal, seen along x and along y: each view's two runs make four slice
    components, the boxes and two ghosts at the other corners (smaller, as a third view would cut
    them). Every view sees each ghost covered by a box, so the ghosts go and the boxes stay."""
    a, b = box(0, 1, 0, 1), box(2, 3, 2, 3)
    ghost1, ghost2 = box(2.2, 2.8, 0.2, 0.8), box(0.2, 0.8, 2.2, 2.8)
    slices = [[a, b, ghost1, ghost2]] * 5
    tracks = [PartTrack(tuple((s, k) for s in range(5)), (), ()) for k in range(4)]
    kept = drop_ghosts(tracks, slices, np.eye(2), tol=1e-9)
    assert [t.members for t in kept] == [tracks[0].members, tracks[1].members]


def test_a_part_that_one_view_needs_stays():
    """A third box off the diagonal sticks out in the x view: needed, though y sees it covered."""
    a, b, c = box(0, 1, 0, 1), box(2, 3, 2, 3), box(4, 5, 0.2, 0.8)
    slices = [[a, b, c]] * 5
    tracks = [PartTrack(tuple((s, k) for s in range(5)), (), ()) for k in range(3)]
    assert drop_ghosts(tracks, slices, np.eye(2), tol=1e-9) == tracks


def test_of_two_ghosts_that_cover_each_other_one_stays_and_links_pass_through():
    same = box(0, 1, 0, 1)
    slices = [[same, same.copy()]] * 4 + [[box(-1, 2, -1, 2)]] * 4
    tracks = [PartTrack(tuple((s, 0) for s in range(4)), (), (2,)),
              PartTrack(tuple((s, 1) for s in range(4)), (), (2,)),
              PartTrack(tuple((s, 0) for s in range(4, 8)), (0, 1), ())]
    kept = drop_ghosts(tracks, slices, np.eye(2), tol=1e-9)
    assert len(kept) == 2 and kept[1].below == (0,) and kept[0].above == (1,)
