"""Interior contours (issue 12.4): the regions ink closes inside a line-art figure, as part candidates.

The synthetic drawings are made of filled ellipses whose outlines are inked the way an artist
draws them: the union's outline, then the outline of a part where it lies in front of the others;
circles are ornaments (eyes, a button). What must be found, and what must not, is known from
the ellipses themselves.
"""
import json
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from toonstudio.core.frame import ViewFrame
from toonstudio.reconstruction.regions import RegionKind, find_regions, match_regions, part_drawing
from toonstudio.reconstruction.silhouette import silhouette_mask

SIZE = 400


def ellipse(cx, cy, ax, ay, angle=0.0):
    """A filled ellipse, (SIZE, SIZE) bool."""
    m = np.zeros((SIZE, SIZE), np.uint8)
    cv2.ellipse(m, ((cx, cy), (2 * ax, 2 * ay), angle), 1, -1)
    return m.astype(bool)


def line_art(back_to_front, circles=()):
    """Line art of filled shapes listed back to front: the union's outline and each shape's
    outline where no later shape covers it, 3 px; `circles` (cx, cy, r) drawn 2 px on top."""
    union = np.any(back_to_front, axis=0).astype(np.uint8)
    img = np.full((SIZE, SIZE), 255, np.uint8)
    cs, _ = cv2.findContours(union, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    cv2.drawContours(img, cs, -1, 0, 3)
    for k, shape in enumerate(back_to_front):
        lines = np.zeros_like(img)
        cs, _ = cv2.findContours(shape.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        cv2.drawContours(lines, cs, -1, 1, 3)
        covered = np.any(back_to_front[k + 1:], axis=0) if k + 1 < len(back_to_front) else np.zeros_like(shape)
        img[(lines > 0) & ~covered & (union > 0)] = 0
    for cx, cy, r in circles:
        cv2.circle(img, (cx, cy), r, 0, 2)
    return img


BODY = ellipse(200, 220, 80, 110)
HEAD = ellipse(200, 90, 55, 50)
ARM = ellipse(250, 200, 22, 80, -25)         # in front of the body, reaching out of it at the bottom right
EYES = [(180, 80, 11), (220, 80, 11)]
BUTTON = (165, 285, 15)


def region_of(regions, point):
    k = regions.at(*point)
    assert k is not None, f"no region at {point}"
    return regions.regions[k]


def iou(a, b):
    return float((a & b).sum()) / float((a | b).sum())


def test_an_arm_drawn_across_the_body_is_a_region_and_the_circles_are_not_parts():
    img = line_art([BODY, HEAD, ARM], EYES + [BUTTON])
    regions = find_regions(img)
    arm = region_of(regions, (250, 200))
    body = region_of(regions, (160, 220))
    head = region_of(regions, (200, 110))
    assert len({arm.index, body.index, head.index}) == 3
    assert arm.kind is body.kind is head.kind is RegionKind.OUTLINE
    # the arm region is the arm less its line: within the ellipse, most of it
    assert iou(regions.mask(arm.index), ARM) > 0.8
    for cx, cy, r in EYES + [BUTTON]:
        inner = region_of(regions, (cx, cy))
        assert inner.kind is RegionKind.ENCLOSED and not inner.counts, (cx, cy)
        assert inner.area_px < np.pi * r * r
    # the others that count are pieces of the body seen between the arm and the head
    for r in regions.regions:
        if r.counts and r.index not in (arm.index, body.index, head.index):
            pix = regions.mask(r.index)
            assert (pix & BODY & ~ARM & ~HEAD).sum() > 0.9 * pix.sum(), r


def test_the_regions_make_part_drawings_the_silhouette_rule_reads_back():
    img = line_art([BODY, HEAD, ARM], EYES + [BUTTON])
    regions = find_regions(img)
    arm = region_of(regions, (250, 200)).index
    part = silhouette_mask(part_drawing(regions, [arm]))
    assert iou(part, silhouette_mask(line_art([ARM]))) > 0.96   # as if the arm were drawn alone
    assert iou(part, ARM) > 0.96                 # its boundary is the centre line of its lines
    head = region_of(regions, (200, 110)).index
    head_part = silhouette_mask(part_drawing(regions, [head]))
    assert head_part[80, 180] and head_part[80, 220]   # the eyes' holes are filled
    both = silhouette_mask(part_drawing(regions, [head], add_to=part))
    assert iou(both, part | head_part) > 0.99
    whole = silhouette_mask(img)
    assert not (part & ~whole).any()             # never outside the figure


def test_a_line_between_the_legs_and_the_chin_separate_regions():
    legs = [ellipse(170, 300, 28, 80), ellipse(230, 300, 28, 80)]
    body = ellipse(200, 190, 75, 80)
    head = ellipse(200, 80, 50, 45)
    img = line_art([legs[0], legs[1], body, head])
    regions = find_regions(img)
    found = {region_of(regions, p).index for p in [(165, 330), (235, 330), (200, 190), (200, 80)]}
    assert len(found) == 4
    assert all(region_of(regions, p).kind is RegionKind.OUTLINE for p in [(165, 330), (235, 330)])


def test_an_enclosed_ring_that_separates_the_figure_counts_and_a_pupil_does_not():
    body = ellipse(200, 200, 150, 150)
    img = line_art([body])
    cv2.circle(img, (200, 200), 100, 0, 3)       # a ring round a big disc
    cv2.circle(img, (200, 200), 60, 0, 3)
    cv2.circle(img, (200, 70), 14, 0, 2)        # an eye with a pupil, outside the ring
    cv2.circle(img, (200, 70), 4, 0, 2)
    regions = find_regions(img)
    assert region_of(regions, (200, 120)).kind is RegionKind.SEPARATES     # the ring
    assert region_of(regions, (200, 200)).kind is RegionKind.ENCLOSED      # the disc inside it
    assert region_of(regions, (209, 70)).kind is RegionKind.ENCLOSED       # the eye's white


def _view(angle, x_of_arms):
    """A figure seen at `angle`: body, and arms at world x = +-x_of_arms (u = x cos t)."""
    t = np.radians(angle)
    arms = [ellipse(200 + 100 * x * np.cos(t), 200, 20, 70) for x in (-x_of_arms, x_of_arms)]
    return line_art([BODY] + arms, [BUTTON])


def test_candidates_match_across_views_by_height_and_side():
    frames = [ViewFrame(a, 200.0, 380.0, 100.0) for a in (0.0, 180.0, 90.0)]
    # views 0 and 180: both arms stick out (x = +-1.0 world units); at 90 they are both on the
    # axis, in front of the body: an enclosed region like a button, but over the arms' heights
    views = [find_regions(_view(a, 1.0)) for a in (0.0, 180.0)]
    views.append(find_regions(line_art([BODY, ellipse(200, 200, 20, 70)], [BUTTON])))
    match = match_regions(views, frames)
    left0 = match.candidate(0, region_of(views[0], (100, 200)).index)
    right0 = match.candidate(0, region_of(views[0], (300, 200)).index)
    left180 = match.candidate(1, region_of(views[1], (300, 200)).index)   # seen from behind: mirrored
    assert left0.track == left180.track != right0.track
    side = match.candidate(2, region_of(views[2], (200, 200)).index)
    assert side.kind is RegionKind.ENCLOSED and side.counted and side.track in (left0.track, right0.track)
    for v, view in enumerate(views):
        button = match.candidate(v, region_of(view, BUTTON[:2]).index)
        assert not button.counted and button.track is None
    assert left0.heights[0] == pytest.approx((380 - 270) / 100, abs=0.03)


def test_a_region_covered_by_a_part_drawing_gives_its_match_the_name():
    frames = [ViewFrame(a, 200.0, 380.0, 100.0) for a in (0.0, 180.0)]
    views = [find_regions(_view(a, 1.0)) for a in (0.0, 180.0)]
    arm = region_of(views[0], (100, 200)).index
    drawn = {"arm_left": silhouette_mask(part_drawing(views[0], [arm]))}
    match = match_regions(views, frames, [drawn, {}])
    assert match.candidate(0, arm).assigned == "arm_left"
    other = match.candidate(1, region_of(views[1], (300, 200)).index)
    assert other.assigned is None and other.name == "arm_left"
    assert match.candidate(1, region_of(views[1], (100, 200)).index).name is None


# ---- the bundled sample ---------------------------------------------------------------------

SAMPLE = Path(__file__).resolve().parents[2] / "toonstudio" / "data" / "samples"


@pytest.fixture(scope="module")
def sample():
    sys.path.insert(0, str(SAMPLE))
    try:
        import make_sample
    finally:
        sys.path.remove(str(SAMPLE))
    project = json.loads((SAMPLE / "bruno" / "project.json").read_text())
    frames = [ViewFrame(v["angle_deg"], v["axis_x"], v["baseline_y"], v["scale"]) for v in project["views"]]
    views = [find_regions(cv2.imread(str(SAMPLE / "bruno" / v["image"]), cv2.IMREAD_UNCHANGED))
             for v in project["views"]]
    return make_sample, frames, views, match_regions(views, frames)


ARMS_AND_LEGS = {5: "left arm", 6: "right arm", 7: "left leg", 8: "right leg"}


def test_on_the_sample_every_visible_arm_and_leg_is_a_counted_region(sample):
    make_sample, frames, views, match = sample
    for v, (frame, regions) in enumerate(zip(frames, views)):
        truth = make_sample.front_parts(frame.angle_deg, frame.axis_x, frame.baseline_y, frame.scale)
        seen = 0
        for part, what in ARMS_AND_LEGS.items():
            visible = truth == part
            if visible.sum() < 0.25 * max((truth == p).sum() for p in ARMS_AND_LEGS):
                continue                                    # hidden behind the body or the other leg
            seen += 1
            hits = np.bincount(regions.labels[visible & (regions.labels >= 0)])
            best = int(hits.argmax())
            cand = match.candidate(v, best)
            assert cand.counted, (v, what, cand)
            region = regions.mask(best)
            assert (region & visible).sum() > 0.95 * region.sum(), (v, what)   # the part's own pixels
            drawn = silhouette_mask(part_drawing(regions, [best], complete=False))   # and most of them
            assert iou(drawn, visible) > 0.8, (v, what, iou(drawn, visible))
        assert seen >= 2, v                                 # an arm and a leg at least, in every view


def test_on_the_sample_the_ornamental_circles_are_not_candidates(sample):
    make_sample, frames, views, match = sample
    checked = 0
    for v, (frame, regions) in enumerate(zip(frames, views)):
        t = np.radians(frame.angle_deg)
        view_dir = np.array([-np.sin(t), np.cos(t), 0.0])
        for point, normal, _ in make_sample.FEATURES:
            n = np.asarray(normal, float) / np.linalg.norm(normal)
            if n @ view_dir >= -0.6:
                continue                                    # not drawn in this view
            col = frame.axis_x + frame.scale * (point[0] * np.cos(t) + point[1] * np.sin(t))
            row = frame.baseline_y - frame.scale * point[2]
            k = regions.at(int(col), int(row))
            assert k is None or not match.candidate(v, k).counted, (v, point)
            checked += 1
    assert checked >= 6
