"""A stroke's `mirror` flag: false applies it to its own side only while symmetry is on; it is
checked, kept in `extra` and written back."""
import json

import numpy as np
import pytest

from toonstudio.refinement.apply import apply_strokes, outline_loops
from toonstudio.refinement.strokes import RefineSettings, StrokeError, parse_strokes, strokes_to_list
from toonstudio.reconstruction.raster import model_mask
from tests.reconstruction.test_reconstruct import SCALE, SIZE, build
from tests.reconstruction.test_symmetry import figure, frames_at, silhouettes

CONTOUR = {"id": "s1", "kind": "contour", "angle_deg": 0.0, "points": [[0, 0], [1, 1]]}


def test_the_flag_round_trips_through_extra():
    (s,) = parse_strokes([dict(CONTOUR, mirror=False)], "project.json", 1)
    assert s.extra == {"mirror": False}
    back = strokes_to_list([s])
    assert back[0]["mirror"] is False and parse_strokes(json.loads(json.dumps(back)), "project.json", 1)[0].extra == s.extra


@pytest.mark.parametrize("value", ["no", 0, None])
def test_a_flag_that_is_not_true_or_false_is_named(value):
    with pytest.raises(StrokeError, match=r"^project.json: strokes\[0\].mirror: expected true or false"):
        parse_strokes([dict(CONTOUR, mirror=value)], "project.json", 1)


def test_a_one_side_contour_stroke_moves_only_its_own_side():
    """The right leg's outline pulled out at 0 degrees with symmetry on: mirrored, both legs
    reach out as much; with "mirror": false the left leg stays where it was."""
    frames = frames_at([0, 45, 90])
    model = build(frames, silhouettes(frames, figure(0.0)), symmetry=0.0)
    leg = silhouettes(frames[:1], [figure(0.0)[1]])[0]                  # the leg at -x
    loop = max(outline_loops(leg), key=len)
    outer = loop[loop[:, 0] < np.median(loop[:, 0])] - [4.0, 0.0]
    raw = dict(CONTOUR, points=outer.tolist())

    def reach(extra):
        (stroke,) = parse_strokes([dict(raw, **extra)], "project.json", 3)
        moved = apply_strokes(model, [stroke], RefineSettings(mirror_front_deg=0.0)).model
        row = (model_mask(moved, frames[0], SIZE, SIZE) > 0)[int(0.95 * SIZE - SCALE * 0.9 * 0.45)]
        cols = np.flatnonzero(row)
        return np.array([SIZE / 2 - cols[0], cols[-1] + 1 - SIZE / 2])   # to the left, to the right

    before = reach({"enabled": False})
    both, one = reach({}) - before, reach({"mirror": False}) - before
    assert both[0] > 2.5 and abs(both[1] - both[0]) <= 1.0, both
    assert one[0] > 2.5 and abs(one[1]) < 1.0, one
