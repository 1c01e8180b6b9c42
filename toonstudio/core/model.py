"""The reconstructed character: one NURBS surface per part, plus the frames of the input views."""
from __future__ import annotations

import re
import zlib
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from toonstudio.core.frame import ViewFrame
from toonstudio.nurbs import NurbsSurface

#: Default part colours (RGB 0..1), picked by a hash of the part's name (`part_color`): the
#: renders and the exported materials share them.
PALETTE = [(0.95, 0.75, 0.55), (0.45, 0.65, 0.90), (0.90, 0.45, 0.45), (0.55, 0.80, 0.50),
           (0.85, 0.70, 0.95), (0.95, 0.85, 0.40), (0.50, 0.80, 0.80), (0.80, 0.60, 0.45)]
#: Pairs of palette colours that look alike side by side (`part_colors`): the two skin tones, 15
#: apart in CIELAB; the next closest pairs are 29 to 31 apart (blue and lavender, red and brown)
ALIKE = frozenset({(0, 7), (7, 0)})


def part_color(name: str) -> tuple[float, float, float]:
    """The palette colour of a part: its name's CRC-32, so a part keeps its colour across
    rebuilds for as long as it keeps its name, whatever other parts come and go."""
    return PALETTE[_hashed(name)]


def _hashed(name: str) -> int:
    return zlib.crc32(name.encode("utf-8")) % len(PALETTE)


def part_colors(parts) -> dict[str, tuple[float, float, float]]:
    """{name: colour} for a model's parts: each its name's colour (`part_color`) unless a part
    it touches already has that colour or one like it (ALIKE), then the next in the palette that
    is like none of theirs. Parts touch when one lists the other in `below` or `above` (either
    way), or when their control nets' bounding boxes overlap (a limb beside the body, which the
    segmentation does not link). Taller parts choose first (then by name), so a small part that
    touches the body changes colour rather than the body. Two parts that touch never look like
    one, and a part keeps its colour across rebuilds while it keeps its name and its neighbours
    theirs."""
    parts = list(parts)
    # coordinate-major copies: numpy 2.4 reduces a length-3 last axis 15 times slower (cow: 8 -> 0.5
    # ms a call, and the shaded renders call this every frame)
    nets = [p.surface.control_points.reshape(-1, 3).T.copy() for p in parts]
    lo = np.array([n.min(axis=1) for n in nets]).reshape(-1, 3)
    hi = np.array([n.max(axis=1) for n in nets]).reshape(-1, 3)
    overlap = np.all((lo[:, None] <= hi[None]) & (lo[None] <= hi[:, None]), axis=2)
    touching: list[set[int]] = [set(np.flatnonzero(row)) - {i} for i, row in enumerate(overlap)]
    for i, p in enumerate(parts):
        for j in (*p.below, *p.above):
            if 0 <= j < len(parts) and j != i:
                touching[i].add(j)
                touching[j].add(i)
    chosen: dict[int, int] = {}
    taller_first = sorted(range(len(parts)), key=lambda i: (parts[i].z_range[0] - parts[i].z_range[1], parts[i].name))
    for i in taller_first:
        taken = {chosen[j] for j in touching[i] if j in chosen}
        own = _hashed(parts[i].name)
        free = [c for c in ((own + k) % len(PALETTE) for k in range(len(PALETTE)))
                if c not in taken and all((c, t) not in ALIKE for t in taken)]
        chosen[i] = free[0] if free else own
    return {p.name: PALETTE[chosen[i]] for i, p in enumerate(parts)}


@dataclass(frozen=True)
class Part:
    """A body part: a surface closed in u (around) whose v runs bottom to top.

    `z_range` (lo, hi) are the heights of its pole caps; `below` and `above` index the parts it
    touches at its ends (the coarse segmentation's graph).
    """

    name: str
    surface: NurbsSurface
    z_range: tuple[float, float]
    below: tuple[int, ...] = ()
    above: tuple[int, ...] = ()

    def to_dict(self, arrays: bool = False) -> dict:
        return {"name": self.name, "z_range": list(self.z_range), "below": list(self.below),
                "above": list(self.above), "surface": self.surface.to_dict(arrays)}

    @classmethod
    def from_dict(cls, d: Mapping) -> "Part":
        """The part of a `to_dict` document; ValueError or TypeError naming the bad field."""
        surface = d["surface"]
        try:
            surface = NurbsSurface.from_dict(surface)
        except KeyError as exc:
            raise KeyError(f"surface.{exc.args[0]}") from None
        except (TypeError, ValueError) as exc:                    # surface.degree_u: ..., surface: ...
            raise type(exc)(f"surface{'.' if re.match(r'[a-z_]+: ', str(exc)) else ': '}{exc}") from None
        z = d["z_range"]
        if not (isinstance(z, list) and len(z) == 2 and all(_is_number(t) for t in z)):
            raise ValueError(f"z_range: expected [low, high], got {z!r}")
        return cls(str(d["name"]), surface, (float(z[0]), float(z[1])), _indices(d, "below"), _indices(d, "above"))


def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _indices(d: Mapping, key: str) -> tuple[int, ...]:
    """d[key] (missing: none) as part indices, or a ValueError naming the key."""
    value = d.get(key, [])
    if not (isinstance(value, list) and all(isinstance(i, int) and not isinstance(i, bool) for i in value)):
        raise ValueError(f"{key}: expected a list of part indices, got {value!r}")
    return tuple(value)


@dataclass(frozen=True)
class ModelView:
    """An input view as the model remembers it: its frame, image size and file identity."""

    frame: ViewFrame
    width: int
    height: int
    image: str = ""
    sha256: str = ""

    def to_dict(self) -> dict:
        f = self.frame
        return {"image": self.image, "sha256": self.sha256, "width": self.width, "height": self.height,
                "angle_deg": f.angle_deg, "axis_x": f.axis_x, "baseline_y": f.baseline_y, "scale": f.scale}

    @classmethod
    def from_dict(cls, d: Mapping) -> "ModelView":
        return cls(ViewFrame.from_view(d), int(d["width"]), int(d["height"]),
                   str(d.get("image", "")), str(d.get("sha256", "")))


@dataclass(frozen=True)
class Model:
    name: str
    parts: tuple[Part, ...]
    views: tuple[ModelView, ...]
    provenance: Mapping[str, Any] = field(default_factory=dict, compare=False)

    @property
    def control_point_count(self) -> int:
        return sum(int(np.prod(p.surface.control_points.shape[:2])) for p in self.parts)

    def to_dict(self, arrays: bool = False) -> dict:
        """Plain JSON; ``arrays=True`` keeps the surfaces' numpy arrays (NurbsSurface.to_dict)."""
        return {"format": "toonstudio-model", "version": 1, "name": self.name,
                "views": [v.to_dict() for v in self.views], "parts": [p.to_dict(arrays) for p in self.parts],
                "provenance": dict(self.provenance)}

