"""Part colours: a part's name picks its colour, and parts that touch never look alike."""
from types import SimpleNamespace

from toonstudio.core.model import ALIKE, PALETTE, part_color, part_colors


def part(name, height, below=(), above=()):
    return SimpleNamespace(name=name, z_range=(0.0, height), below=tuple(below), above=tuple(above))


def named(colour: int, prefix: str, count: int = 1) -> list[str]:
    """`count` part names whose own colour (`part_color`) is PALETTE[colour]."""
    return [n for n in (f"{prefix}{k}" for k in range(10_000)) if part_color(n) == PALETTE[colour]][:count]


def alike(a, b) -> bool:
    i, j = PALETTE.index(a), PALETTE.index(b)
    return i == j or (i, j) in ALIKE


def test_parts_that_touch_get_colours_apart_and_the_tallest_keeps_its_own():
    body = named(0, "body")[0]                               # skin
    small = named(0, "leg", 2) + named(7, "ear")             # skin, skin, and brown (like skin)
    parts = [part(body, 2.0, below=(1, 2)), part(small[0], 0.5, above=(0,)), part(small[1], 0.5),
             part(small[2], 0.5, below=(0,))]                # links either way round count
    colours = part_colors(parts)
    assert colours[body] == PALETTE[0]
    assert not any(alike(colours[n], colours[body]) for n in small), colours


def test_parts_that_touch_nothing_keep_their_own_colour_and_others_do_not_move():
    body, arm, leg = named(2, "body")[0], named(2, "arm")[0], named(2, "leg")[0]
    parts = [part(body, 2.0, below=(1,)), part(leg, 0.5)]
    before = part_colors(parts)
    assert before[body] == PALETTE[2] and before[leg] != PALETTE[2]
    after = part_colors(parts + [part(arm, 1.0)])            # a new part that touches nothing
    assert after[arm] == PALETTE[2]                           # the body's too: they do not touch
    assert after[body] == before[body] and after[leg] == before[leg]
