"""The artist's edits of the parts (issue 12.5): rename, merge, split; the project's `part_edits`.

The reconstruction names its parts by where they are (`build.part_names`: "part_h07_left") or
by their drawings (`views[i].parts`), so a name stays with its part across rebuilds. The edits
are a list applied in order to the parts the reconstruction made, before the strokes: each edit
names its parts as they are at that point (a part made by an earlier split or merge, or renamed by
an earlier rename, goes by its new name), so the app appends one edit per action and the list
reads as what the artist did. An edit whose part the model no longer has (the drawings changed)
is skipped with a warning naming the field, never an error.

A part is one surface lofted through horizontal sections (`build.capped_loft`), so its sections
are its iso-v curves: the control points of S(u, v0) are sum_j N_j(v0) P_ij (NURBS Book §4.4,
the iso-curve of a tensor-product surface), and v is proportional to z between the pole caps.
- split at height h: the sections below h - cap and above h + cap are lofted again as two parts,
  each closed by its own pole cap at h (cap: half a slice), so they meet at the plane z = h as
  the reconstruction's own parts meet.
- merge a with b: the sections of both, one part above the other, lofted as one surface (a
  straight piece joins them where they step, `build.abrupt_steps`). Parts that share heights
  (an ear beside a head, a limb beside the body) are not one stack of sections, so they are not
  merged (a warning says so).
- rename: the part's name; its colour is its name's (`core.model.part_color`).
"""
from __future__ import annotations

import re
from dataclasses import dataclass, replace
from typing import Sequence

import numpy as np

from toonstudio.core.errors import ProjectError
from toonstudio.core.model import Part

#: a part's name: letters, digits, _ and -
PART_NAME = re.compile(r"[A-Za-z0-9_-]{1,64}")
OPS = ("rename", "merge", "split")
FIELD = "part_edits"


@dataclass(frozen=True)
class PartEdit:
    """One edit. op "rename": `part` -> `to`; "merge": `part` and `with_` -> one part named
    `part`; "split": `part` at `height` (world units, z up) into `names` (lower, upper)."""

    op: str
    part: str
    to: str = ""
    with_: str = ""
    height: float = 0.0
    names: tuple[str, str] = ("", "")

    def to_dict(self) -> dict:
        if self.op == "rename":
            return {"op": "rename", "part": self.part, "to": self.to}
        if self.op == "merge":
            return {"op": "merge", "part": self.part, "with": self.with_}
        return {"op": "split", "part": self.part, "height": self.height, "names": list(self.names)}


def split_names(part: str) -> tuple[str, str]:
    """The default names of a split's two parts."""
    return f"{part}_lower", f"{part}_upper"


def _name(path, where: str, value) -> str:
    if not isinstance(value, str) or not PART_NAME.fullmatch(value):
        raise ProjectError(path, where, f"expected a part name (letters, digits, _ and -, up to 64), got {value!r}")
    return value


def parse_part_edits(raw, path="project.json") -> tuple[PartEdit, ...]:
    """Validate a decoded `part_edits` list (None: no edits). Raises ProjectError naming `path`
    and the field. Whether the parts exist is the model's business (`apply_part_edits`)."""
    if raw is None:
        return ()
    if not isinstance(raw, list):
        raise ProjectError(path, FIELD, f"expected a list of edits, got {type(raw).__name__}")
    out = []
    for i, e in enumerate(raw):
        where = f"{FIELD}[{i}]"
        if not isinstance(e, dict):
            raise ProjectError(path, where, f"expected an object, got {e!r}")
        op = e.get("op")
        if op not in OPS:
            raise ProjectError(path, f"{where}.op", f"expected one of {', '.join(OPS)}, got {op!r}")
        if "part" not in e:
            raise ProjectError(path, f"{where}.part", "missing")
        part = _name(path, f"{where}.part", e["part"])
        if op == "rename":
            if "to" not in e:
                raise ProjectError(path, f"{where}.to", "missing")
            out.append(PartEdit("rename", part, to=_name(path, f"{where}.to", e["to"])))
        elif op == "merge":
            if "with" not in e:
                raise ProjectError(path, f"{where}.with", "missing")
            other = _name(path, f"{where}.with", e["with"])
            if other == part:
                raise ProjectError(path, f"{where}.with", f"a part cannot merge with itself ({part!r})")
            out.append(PartEdit("merge", part, with_=other))
        else:
            if "height" not in e:
                raise ProjectError(path, f"{where}.height", "missing")
            h = e["height"]
            if isinstance(h, bool) or not isinstance(h, (int, float)) or not np.isfinite(h) or abs(h) > 1e7:
                raise ProjectError(path, f"{where}.height", f"expected a finite number (world units), got {h!r}")
            names = e.get("names", list(split_names(part)))
            if not isinstance(names, list) or len(names) != 2:
                raise ProjectError(path, f"{where}.names", f"expected [lower, upper], got {names!r}")
            lower, upper = (_name(path, f"{where}.names[{k}]", n) for k, n in enumerate(names))
            if lower == upper:
                raise ProjectError(path, f"{where}.names", f"the two parts need different names, got {lower!r} twice")
            out.append(PartEdit("split", part, height=float(h), names=(lower, upper)))
    return tuple(out)


def part_edits_of(project) -> tuple[PartEdit, ...]:
    """The part edits of a Project (its `part_edits` field, kept in `extra`)."""
    return parse_part_edits(project.extra.get(FIELD), getattr(project, "name", "project") or "project")


@dataclass(frozen=True)
class LoftGrid:
    """How the parts were lofted (`build.build_parts`): slice spacing `dz` (world units), control
    rows per section, and the step (world units) over which sections join by a straight piece."""

    dz: float
    rows_per_ring: float
    jump: float

    @classmethod
    def of(cls, settings, scale: float) -> "LoftGrid":
        """From ReconstructionSettings and view 0's scale (pixels per world unit)."""
        from toonstudio.reconstruction.build import JUMP_PX
        return cls(settings.slice_step_px / scale, settings.slice_step_px / settings.row_spacing_px, JUMP_PX / scale)


def _body_heights(part: Part, dz: float) -> tuple[np.ndarray, float, float]:
    """The part's section heights between its caps, about `dz` apart, and its v at both ends."""
    kv = np.asarray(part.surface.knots_v)
    v_a, v_b = float(kv[4]), float(kv[-5])          # the caps are the first and last Bezier pieces
    za, zb = (float(z) for z in _iso_rings(part, np.array([v_a, v_b]))[..., 2].mean(axis=1))
    k = max(2, int(round((zb - za) / dz)) + 1)
    return np.linspace(za, zb, k), v_a, v_b


def _iso_rings(part: Part, vs: np.ndarray) -> np.ndarray:
    """The control points (len(vs), nu, 3) of the iso-v curves S(u, v) (NURBS Book §4.4)."""
    s = part.surface
    bv = np.asarray(s.basis(1, vs)[0])                                  # (m, nv)
    w = s.weights
    num = np.einsum("mj,ijc->mic", bv, s.control_points * w[..., None])
    return num / np.einsum("mj,ij->mi", bv, w)[..., None]


def sections_at(part: Part, zs: np.ndarray, dz: float) -> np.ndarray:
    """The part's sections (len(zs), nu, 2) at heights zs between its caps."""
    heights, v_a, v_b = _body_heights(part, dz)
    dense = np.linspace(v_a, v_b, 4 * len(heights) + 1)
    z_of_v = _iso_rings(part, dense)[..., 2].mean(axis=1)
    vs = np.interp(zs, z_of_v, dense) if z_of_v[-1] > z_of_v[0] else np.full(len(zs), v_a)
    return _iso_rings(part, vs)[..., :2]


def _loft(rings: np.ndarray, zs: np.ndarray, like: Part, grid: LoftGrid):
    from toonstudio.reconstruction.build import capped_loft
    return capped_loft(rings, zs, grid.dz / 2, np.asarray(like.surface.knots_u), grid.rows_per_ring, grid.jump)


@dataclass(eq=False)
class _Node:
    """A part while edits are applied: its neighbours held as nodes, not indices."""

    part: Part
    below: list
    above: list


def _nodes(parts: Sequence[Part]) -> list[_Node]:
    nodes = [_Node(p, [], []) for p in parts]
    for n, p in zip(nodes, parts):
        n.below = [nodes[i] for i in p.below if 0 <= i < len(nodes)]
        n.above = [nodes[i] for i in p.above if 0 <= i < len(nodes)]
    return nodes


def _listed(nodes: list[_Node]) -> str:
    names = [n.part.name for n in nodes]
    return ", ".join(names[:12]) + (f" and {len(names) - 12} more" if len(names) > 12 else "")


def apply_part_edits(parts: Sequence[Part], edits: Sequence[PartEdit], grid: LoftGrid) -> tuple[list[Part], list[dict]]:
    """The parts with the edits applied in order, and one report entry per edit: {"edit": i,
    "op", "part", "status": "applied" or "skipped", "warning" (when skipped)}. An edit that
    cannot be applied (no such part, a new name already taken, a height outside the part, parts
    that are not one above the other) is skipped; the edits after it go on."""
    nodes = _nodes(parts)
    report = []
    for i, e in enumerate(edits):
        where = f"{FIELD}[{i}]"
        by_name = {n.part.name: n for n in nodes}
        problem = None
        if e.part not in by_name:
            problem = f"{where}.part: the model has no part {e.part!r} (it has {_listed(nodes)}); the edit is skipped"
        elif e.op == "rename":
            if e.to in by_name and e.to != e.part:
                problem = f"{where}.to: the model already has a part {e.to!r}; the rename is skipped"
            else:
                by_name[e.part].part = replace(by_name[e.part].part, name=e.to)
        elif e.op == "merge":
            problem = _merge(nodes, by_name, e, where, grid)
        else:
            problem = _split(nodes, by_name, e, where, grid)
        entry = {"edit": i, "op": e.op, "part": e.part, "status": "skipped" if problem else "applied"}
        if problem:
            entry["warning"] = problem
        report.append(entry)
    index = {id(n): k for k, n in enumerate(nodes)}
    out = [replace(n.part, below=tuple(index[id(m)] for m in n.below if id(m) in index),
                   above=tuple(index[id(m)] for m in n.above if id(m) in index)) for n in nodes]
    return out, report


def _swap(nodes: list[_Node], old: _Node, below_new: _Node | None, above_new: _Node | None) -> None:
    """Point the neighbours' links to `old` at its replacements: the parts below it at
    `below_new`, those above at `above_new` (None: drop the link)."""
    for n in nodes:
        for links, new in ((n.above, below_new), (n.below, above_new)):
            if any(m is old for m in links):
                links[:] = [m for m in links if m is not old] + ([new] if new is not None and new not in links else [])


def _split(nodes, by_name, e: PartEdit, where: str, grid: LoftGrid) -> str | None:
    node = by_name[e.part]
    taken = [n for n in e.names if n in by_name and n != e.part]
    if taken:
        return f"{where}.names: the model already has a part {taken[0]!r}; the split is skipped"
    part, cap = node.part, grid.dz / 2
    heights, _, _ = _body_heights(part, grid.dz)
    lo, hi = heights[0] + cap, heights[-1] - cap
    if not lo <= e.height <= hi:
        return (f"{where}.height: {e.height:g} is outside part {e.part!r}, which can be split between "
                f"{lo:.4g} and {hi:.4g}; the split is skipped")
    if part.surface.rational:
        return f"{where}: part {e.part!r} is rational (a refined surface); the split is skipped"
    z_low = np.r_[heights[heights < e.height - cap - grid.dz / 2], e.height - cap]
    z_high = np.r_[e.height + cap, heights[heights > e.height + cap + grid.dz / 2]]
    pieces = []
    for zs, name in ((z_low, e.names[0]), (z_high, e.names[1])):
        surface = _loft(sections_at(part, zs, grid.dz), zs, part, grid)
        pieces.append(_Node(Part(name, surface, (float(zs[0] - cap), float(zs[-1] + cap))), [], []))
    lower, upper = pieces
    lower.below, lower.above = list(node.below), [upper]
    upper.below, upper.above = [lower], list(node.above)
    _swap(nodes, node, lower, upper)
    k = nodes.index(node)
    nodes[k:k + 1] = [lower, upper]
    return None


def _merge(nodes, by_name, e: PartEdit, where: str, grid: LoftGrid) -> str | None:
    if e.with_ not in by_name:
        return f"{where}.with: the model has no part {e.with_!r} (it has {_listed(nodes)}); the edit is skipped"
    first, second = by_name[e.part], by_name[e.with_]
    a, b = sorted((first, second), key=lambda n: n.part.z_range[0])
    if a.part.z_range[1] > b.part.z_range[0] + grid.dz:
        return (f"{where}: parts {e.part!r} and {e.with_!r} share heights ({a.part.name} z {a.part.z_range[0]:.4g} to "
                f"{a.part.z_range[1]:.4g}, {b.part.name} {b.part.z_range[0]:.4g} to {b.part.z_range[1]:.4g}): "
                "only a part above another merges into one surface; the merge is skipped")
    if any(n.part.surface.rational for n in (a, b)) or \
            a.part.surface.control_points.shape[0] != b.part.surface.control_points.shape[0]:
        return f"{where}: parts {e.part!r} and {e.with_!r} have different sections; the merge is skipped"
    za, _, _ = _body_heights(a.part, grid.dz)
    zb, _, _ = _body_heights(b.part, grid.dz)
    zb = zb[zb > za[-1] + grid.dz / 2]
    zs = np.r_[za, zb]
    rings = np.concatenate([sections_at(a.part, za, grid.dz), sections_at(b.part, zb, grid.dz)]) if len(zb) \
        else sections_at(a.part, za, grid.dz)
    cap = grid.dz / 2
    merged = _Node(Part(e.part, _loft(rings, zs, first.part, grid), (float(zs[0] - cap), float(zs[-1] + cap))),
                   [], [])
    pair = (a, b)
    merged.below = [m for m in dict.fromkeys(a.below + b.below) if all(m is not p for p in pair)]
    merged.above = [m for m in dict.fromkeys(a.above + b.above) if all(m is not p for p in pair)]
    for old in pair:
        _swap(nodes, old, merged, merged)
    k = nodes.index(first)
    nodes[k] = merged
    nodes.remove(second)
    for n in nodes:                                 # a link to both became two links to the merged part
        n.below[:] = list({id(m): m for m in n.below}.values())
        n.above[:] = list({id(m): m for m in n.above}.values())
    return None
