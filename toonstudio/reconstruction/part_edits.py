"""The artist's edits of the parts (issue 12.5): rename, merge, split; the project's `part_edits`.

The reconstruction names its parts by where they are (`build.part_names`: "part_h07_left") or
by their drawings (`views[i].parts`), so a name stays with its part across rebuilds. The edits
are a list applied in order to the parts the reconstruction made, before the strokes: each edit
names its parts as they are at that point (a part made by an earlier split or merge, or renamed by
an earlier rename, goes by its new name), so the app appends one edit per action and the list
reads as what the artist did. An edit whose part the model no longer has (the drawings changed)
is skipped with a warning naming the field, never an error.

A part is one surface lofted through horizontal sections and closed by pole caps
(`build.capped_loft`): cubic in v, z linear in v over its z_range, each cap the first or last
Bezier piece in v. So the edits keep the surfaces exactly and join them as the loft does:
- split at height h: the surface is cut by knot insertion (NURBS Book §5.3: v(h - cap) and
  v(h + cap) made degree-fold knots, where it falls into exact pieces), and each piece is closed
  at h by a cap [section, section, centroid, centroid] of half a slice, so the two parts meet at
  the plane z = h as the reconstruction's own parts meet.
- merge a with b, one above the other: a without its top cap, a straight piece from its top
  section to b's bottom section (as the loft joins sections that step), and b without its bottom
  cap: one surface. Parts that share heights (an ear beside a head, a limb beside the body) are
  not one stack of sections, so they are left apart (a warning says so).
- rename: the part's name; its colour follows the name (`core.model.part_colors`: the name's
  own colour unless a part it touches already has one like it).
"""
from __future__ import annotations

import re
from dataclasses import dataclass, replace
from typing import Sequence

import numpy as np

from toonstudio.core.errors import ProjectError
from toonstudio.core.model import Part
from toonstudio.reconstruction.parts import join_slices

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
    """How the parts were sliced (`build.build_parts`): the slice spacing `dz`, world units. A
    part's pole caps reach half a slice beyond its end sections."""

    dz: float
    join: int = 0        # slices a part goes on into the one it meets (`parts.overlapped`)

    @classmethod
    def of(cls, settings, scale: float) -> "LoftGrid":
        """From ReconstructionSettings and view 0's scale (pixels per world unit)."""
        return cls(settings.slice_step_px / scale, join_slices(settings.slice_step_px))


def v_of(part: Part, z) -> np.ndarray:
    """The v of height z on the part: z runs linearly in v over its z_range (`build.capped_loft`
    spaces every piece's rows evenly in v and z alike)."""
    lo, hi = part.z_range
    return (np.asarray(z, float) - lo) / (hi - lo)


def _iso_rings(part: Part, vs: np.ndarray) -> np.ndarray:
    """The control points (len(vs), nu, 3) of the iso-v curves S(u, v) (NURBS Book §4.4)."""
    s = part.surface
    bv = np.asarray(s.basis(1, vs)[0])                                  # (m, nv)
    w = s.weights
    num = np.einsum("mj,ijc->mic", bv, s.control_points * w[..., None])
    return num / np.einsum("mj,ij->mi", bv, w)[..., None]


def sections_at(part: Part, zs) -> np.ndarray:
    """The part's sections' control points (len(zs), nu, 2) at heights zs."""
    return _iso_rings(part, np.clip(v_of(part, zs), 0.0, 1.0))[..., :2]


def _cut(part: Part, v: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The part's control net and knots in v below and above `v`, exactly (NURBS Book §5.3:
    `v` inserted until it is a degree-fold knot, where the surface falls into two whose nets share
    the control row at v). Returns (net below, its knots up to v, net above, its knots after v)."""
    s, p = part.surface, part.surface.degree_v
    kv = np.asarray(s.knots_v)
    have = int(np.isclose(kv, v, rtol=0, atol=1e-12).sum())
    if have < p:
        s = s.insert_knot_v(v, p - have)
        kv = np.asarray(s.knots_v)
    r = int(np.flatnonzero(np.isclose(kv, v, rtol=0, atol=1e-12))[-1])
    net = s.control_points
    return net[:, :r - p + 1], kv[:r + 1], net[:, r - p:], kv[r + 1:]


def _rows(a: np.ndarray, b: np.ndarray, xy: Sequence[np.ndarray]) -> np.ndarray:
    """Rows (nu, 2, 3) between control rows a and b (nu, 3) at a third and two thirds of the way
    up, z even (so v stays proportional to z), with the given xy (nu, 2) each."""
    return np.stack([np.concatenate([x, np.full((len(x), 1), a[0, 2] + f * (b[0, 2] - a[0, 2]))], 1)
                     for f, x in zip((1 / 3, 2 / 3), xy)], axis=1)


def _pole(row: np.ndarray, z: float) -> np.ndarray:
    return np.concatenate([np.broadcast_to(row[:, :2].mean(0), (len(row), 2)), np.full((len(row), 1), z)], 1)


def _surface(like: Part, net: np.ndarray, knots_v: np.ndarray):
    from toonstudio.nurbs import NurbsSurface
    s = like.surface
    return NurbsSurface(s.degree_u, s.degree_v, s.knots_u, knots_v, net, periodic_u=s.periodic_u)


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
    """The part cut exactly at h - cap and h + cap (`_cut`), each piece closed at h by a cubic
    Bezier cap [section, section, centroid, centroid] as `build.capped_loft` closes a part."""
    node = by_name[e.part]
    taken = [n for n in e.names if n in by_name and n != e.part]
    if taken:
        return f"{where}.names: the model already has a part {taken[0]!r}; the split is skipped"
    part, cap = node.part, grid.dz / 2
    lo, hi = part.z_range
    if not lo + grid.dz <= e.height <= hi - grid.dz:
        return (f"{where}.height: {e.height:g} is outside part {e.part!r}, which can be split between "
                f"{lo + grid.dz:.4g} and {hi - grid.dz:.4g}; the split is skipped")
    if part.surface.rational or part.surface.degree_v != 3:
        return f"{where}: part {e.part!r} is not a cubic loft as reconstructed; the split is skipped"
    h = e.height
    below, knots_below, _, _ = _cut(part, float(v_of(part, h - cap)))
    _, _, above, knots_above = _cut(part, float(v_of(part, h + cap)))
    end, top = below[:, -1], _pole(below[:, -1], h)
    net = np.concatenate([below, _rows(end, top, (end[:, :2], top[:, :2])), top[:, None]], 1)
    # v of the lower piece: z from lo to h; of the upper: z from h to hi
    knots = np.r_[knots_below * (hi - lo) / (h - lo), [1.0] * 4]
    lower = _Node(Part(e.names[0], _surface(part, net, knots), (lo, h)), [], [])
    start, bottom = above[:, 0], _pole(above[:, 0], h)
    net = np.concatenate([bottom[:, None], _rows(bottom, start, (bottom[:, :2], start[:, :2])), above], 1)
    first = cap / (hi - h)
    knots = np.r_[[0.0] * 4, [first] * 3, (lo - h + knots_above * (hi - lo)) / (hi - h)]
    upper = _Node(Part(e.names[1], _surface(part, net, knots), (h, hi)), [], [])
    lower.below, lower.above = list(node.below), [upper]
    upper.below, upper.above = [lower], list(node.above)
    _swap(nodes, node, lower, upper)
    k = nodes.index(node)
    nodes[k:k + 1] = [lower, upper]
    return None


def reaches_into(lower: Part, upper: Part, touching: bool, grid: LoftGrid) -> bool:
    """Whether `lower` goes on a few slices into `upper`, the part it meets (touching: upper is
    among lower's `above`; `parts.overlapped`): a merge cuts it back there."""
    return touching and upper.z_range[0] < lower.z_range[1] <= upper.z_range[0] + grid.dz * (grid.join + 1)


def merge_problem(lower: Part, upper: Part, touching: bool, grid: LoftGrid) -> str | None:
    """Why two parts (lower starting below upper) cannot merge into one surface, or None: they
    share heights (an ear beside a head), or their sections differ."""
    if lower.z_range[1] > upper.z_range[0] + grid.dz / 2 and not reaches_into(lower, upper, touching, grid):
        return (f"share heights ({lower.name} z {lower.z_range[0]:.4g} to {lower.z_range[1]:.4g}, {upper.name} "
                f"{upper.z_range[0]:.4g} to {upper.z_range[1]:.4g}): only a part above another merges into one "
                "surface")
    sa, sb = lower.surface, upper.surface
    if sa.rational or sb.rational or sa.shape[0] != sb.shape[0] or sa.degree_v != 3 or sb.degree_v != 3 \
            or not np.array_equal(sa.knots_u, sb.knots_u):
        return "have different sections"
    return None


def _merge(nodes, by_name, e: PartEdit, where: str, grid: LoftGrid) -> str | None:
    """The lower part without its top cap, a straight piece from its top section to the upper
    part's bottom section, and the upper part without its bottom cap: one surface, the two
    parts' own elsewhere (each cap is the first or last Bezier piece in v, `build.capped_loft`)."""
    if e.with_ not in by_name:
        return f"{where}.with: the model has no part {e.with_!r} (it has {_listed(nodes)}); the edit is skipped"
    first, second = by_name[e.part], by_name[e.with_]
    a, b = sorted((first, second), key=lambda n: n.part.z_range[0])
    pa, pb = a.part, b.part
    problem = merge_problem(pa, pb, b in a.above, grid)
    if problem:
        return f"{where}: parts {e.part!r} and {e.with_!r} {problem}; the merge is skipped"
    sa, sb = pa.surface, pb.surface
    if reaches_into(pa, pb, b in a.above, grid):
        body_a, knots_a, _, _ = _cut(pa, float(v_of(pa, pb.z_range[0])))
    else:
        body_a, knots_a = sa.control_points[:, :-3], np.asarray(sa.knots_v)[:-4]
    body_b = sb.control_points[:, 3:]
    end, start = body_a[:, -1], body_b[:, 0]
    lo, hi = pa.z_range[0], pb.z_range[1]
    ka = (pa.z_range[0] - lo + knots_a * (pa.z_range[1] - pa.z_range[0])) / (hi - lo)
    kb = (pb.z_range[0] - lo + np.asarray(sb.knots_v)[4:] * (pb.z_range[1] - pb.z_range[0])) / (hi - lo)
    net = np.concatenate([body_a, _rows(end, start, (end[:, :2] + (start[:, :2] - end[:, :2]) / 3,
                                                     end[:, :2] + 2 * (start[:, :2] - end[:, :2]) / 3)), body_b], 1)
    merged = _Node(Part(e.part, _surface(first.part, net, np.r_[ka, kb]), (lo, hi)), [], [])
    pair = (a, b)
    merged.below = [m for m in dict.fromkeys(a.below + b.below) if all(m is not p for p in pair)]
    merged.above = [m for m in dict.fromkeys(a.above + b.above) if all(m is not p for p in pair)]
    for old in pair:
        _swap(nodes, old, merged, merged)
    k = nodes.index(first)
    nodes[k] = merged
    nodes.remove(second)
    for n in nodes:                                 # a link to both became two links to the merged part
        n.below[:] = list(dict.fromkeys(n.below))
        n.above[:] = list(dict.fromkeys(n.above))
    return None
