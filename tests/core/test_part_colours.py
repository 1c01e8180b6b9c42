"""Part colours: a part's name picks its colour, and parts that touch never look alike."""
from types import SimpleNamespace

import numpy as np

from toonstudio.core.model import ALIKE, PALETTE, part_color, part_colors


def part(name, height, below=(), above=(), x=0.0):
    """A part standing on z = 0 whose control net fills the box [x, x + 1] x [0, 1] x [0, height]."""
    net = np.array([[x, 0.0, 0.0], [x + 1.0, 1.0, height]])
    return SimpleNamespace(name=name, z_range=(0.0, height), below=tuple(below), above=tuple(above),
                           surface=SimpleNamespace(control_points=net))


def named(colour: int, prefix: str, count: int = 1) -> list[str]:
    """`count` part names whose own colour (`part_color`) is PALETTE[colour]."""
    return [n for n in (f"{prefix}{k}" for k in range(10_000)) if part_color(n) == PALETTE[colour]][:count]


def alike(a, b) -> bool:
    i, j = PALETTE.index(a), PALETTE.index(b)
    return i == j or (i, j) in ALIKE


def test_parts_that_touch_get_colours_apart_and_the_tallest_keeps_its_own():
    body = named(0, "body")[0]                               # skin
    small = named(0, "leg", 2) + named(7, "ear")             # skin, skin, and brown (like skin)
    parts = [part(body, 2.0, below=(1, 2)), part(small[0], 0.5, above=(0,), x=5), part(small[1], 0.5, x=10),
             part(small[2], 0.5, below=(0,), x=15)]          # links either way round count
    colours = part_colors(parts)
    assert colours[body] == PALETTE[0]
    assert not any(alike(colours[n], colours[body]) for n in small), colours


def test_parts_that_touch_nothing_keep_their_own_colour_and_others_do_not_move():
    body, arm, leg = named(2, "body")[0], named(2, "arm")[0], named(2, "leg")[0]
    parts = [part(body, 2.0, below=(1,)), part(leg, 0.5, x=5)]
    before = part_colors(parts)
    assert before[body] == PALETTE[2] and before[leg] != PALETTE[2]
    after = part_colors(parts + [part(arm, 1.0, x=10)])      # a new part that touches nothing
    assert after[arm] == PALETTE[2]                           # the body's too: they do not touch
    assert after[body] == before[body] and after[leg] == before[leg]


def test_a_limb_beside_the_body_that_no_link_names_still_gets_a_colour_of_its_own():
    body, arm = named(4, "body")[0], named(4, "arm")[0]
    beside = part_colors([part(body, 2.0), part(arm, 1.0, x=0.8)])          # the nets' boxes overlap
    assert beside[body] == PALETTE[4] and not alike(beside[arm], beside[body]), beside
    apart = part_colors([part(body, 2.0), part(arm, 1.0, x=1.2)])
    assert apart[arm] == PALETTE[4]
