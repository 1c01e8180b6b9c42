"""Part drawings made from a project's interior-contour regions (issue 12.4), for the CLI's
`regions` command and the app's Regions tool alike.

`project_regions` finds every view's regions (reconstruction/regions.py) and matches them, the
views' part drawings naming the regions they cover; `assign_regions` makes the drawing of a part
from regions of one view, added to the part's drawing there if it has one, and returns the
project that names it in the view's `parts` with the PNG to write beside the project
(`write_part_drawing`, atomically). Nothing here is Qt.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import cv2
import numpy as np

from toonstudio.core.atomic import write_bytes_atomic
from toonstudio.core.frame import ViewFrame
from toonstudio.io.project import Project
from toonstudio.reconstruction.images import load_image
from toonstudio.reconstruction.part_edits import PART_NAME
from toonstudio.reconstruction.regions import (
    RegionMatch, ViewRegions, find_regions, match_regions, part_drawing, track_members)
from toonstudio.reconstruction.silhouette import silhouette_mask

__all__ = ["Assignment", "project_regions", "view_regions", "assign_regions", "assign_across", "write_part_drawing",
           "part_image_name", "parse_assignment", "unassigned_regions"]


def view_regions(project: Project, index: int, gap_px: float | None = None) -> ViewRegions:
    """The regions of view `index`'s drawing (gap_px: the project's setting when None)."""
    gap = project.settings.gap_px if gap_px is None else gap_px
    return find_regions(load_image(project.image_path(index)), gap)


def _part_masks(project: Project, index: int, gap_px: float) -> dict[str, np.ndarray]:
    view = project.views[index]
    return {name: silhouette_mask(load_image(project.image_path(index, name)), gap_px) for name in view.parts}


def project_regions(project: Project, gap_px: float | None = None) -> tuple[list[ViewRegions], RegionMatch]:
    """Every view's regions and their match across the views (match_regions), the regions its
    part drawings cover carrying those parts' names."""
    gap = project.settings.gap_px if gap_px is None else gap_px
    views = [view_regions(project, i, gap) for i in range(len(project.views))]
    frames = [ViewFrame(v.angle_deg, v.axis_x, v.baseline_y, v.scale) for v in project.views]
    parts = [_part_masks(project, i, gap) for i in range(len(project.views))]
    return views, match_regions(views, frames, parts)


def part_image_name(index: int, part: str) -> str:
    """Where a part drawing made from regions goes, relative to the project: views/v<view>_<part>.png."""
    return f"views/v{index}_{part}.png"


def _free_name(folder: Path, image: str) -> str:
    """`image`, or where a file the project does not name is already there, image-2, -3...: a new
    part drawing never replaces a file it did not make."""
    stem, suffix = image[:-len(Path(image).suffix)], Path(image).suffix
    k = 1
    while (folder / image).exists():
        k += 1
        image = f"{stem}-{k}{suffix}"
    return image


@dataclass(frozen=True)
class Assignment:
    """The result of assigning regions: the project naming the drawing, the drawing's path
    (relative to the project's folder, as in the view's `parts`), its PNG bytes (None: the
    drawing is dropped from the view and its file goes), and the file's bytes before (None when
    there was no file)."""

    project: Project
    image: str
    png: bytes | None
    previous_png: bytes | None


def assign_regions(project: Project, index: int, regions: Sequence[int], part: str,
                   found: ViewRegions | None = None, gap_px: float | None = None) -> Assignment:
    """Make `part`'s drawing in view `index` from `regions` (indices into its ViewRegions) added to
    the drawing it has there; the view's `parts` then names it. Raises ValueError for a bad part
    name, a view or region that does not exist."""
    if not PART_NAME.fullmatch(part):
        raise ValueError(f"{part!r} is not a part name (letters, digits, _ and -, at most 64)")
    if not 0 <= index < len(project.views):
        raise ValueError(f"no view {index} (the project has views 0 to {len(project.views) - 1})")
    gap = project.settings.gap_px if gap_px is None else gap_px
    found = found if found is not None else view_regions(project, index, gap)
    bad = [r for r in regions if not 0 <= r < len(found.regions)]
    if bad or not regions:
        raise ValueError(f"view {index}: no region {bad[0] if bad else '(none given)'} "
                         f"(it has regions 0 to {len(found.regions) - 1})")
    view = project.views[index]
    image = view.parts.get(part)
    so_far = None
    if image is not None:
        so_far = silhouette_mask(load_image(project.image_path(index, part)), gap)
        if Path(image).suffix.lower() != ".png":     # a painted .kra or .psd stays as it is
            image = None
    image = image or _free_name(project.folder, part_image_name(index, part))
    target = project.folder / image
    previous = target.read_bytes() if target.is_file() else None
    drawing = part_drawing(found, list(regions), so_far)
    ok, png = cv2.imencode(".png", drawing)
    if not ok:
        raise RuntimeError("could not encode the part drawing as PNG")
    parts = dict(view.parts)
    parts[part] = image
    return Assignment(project.with_view(index, parts=parts), image, png.tobytes(), previous)


def assign_across(project: Project, views: Sequence[ViewRegions], match: RegionMatch, index: int,
                  regions: Sequence[int], part: str) -> list[Assignment]:
    """`regions` of view `index` and their matches in the other views (track_members: those not
    partly hidden) to `part`, one Assignment per view in the order made, each on the project of the
    one before (the last one's project names them all).

    A view that matches a region only with a smaller one (the part partly hidden there) draws
    none of it; and if the part has a drawing there already (an earlier click), that drawing is
    dropped from the view (an Assignment whose png is None: the file goes): it would lack the
    hidden piece and carve it away, where without it the whole figure bounds the part."""
    first = assign_regions(project, index, regions, part, found=views[index] if 0 <= index < len(views) else None)
    by_view: dict[int, list[int]] = {}
    hidden: set[int] = set()
    for r in regions:
        kept = track_members(match, index, r)
        for v, k in kept:
            by_view.setdefault(v, [])
            if k not in by_view[v]:
                by_view[v].append(k)
        hidden |= {v for v, _ in track_members(match, index, r, min_share=0.0)} - {v for v, _ in kept}
    done, project = [first], first.project
    for v, ks in by_view.items():
        if v == index:
            continue
        a = assign_regions(project, v, ks, part, found=views[v])
        done.append(a)
        project = a.project
    for v in sorted(hidden - set(by_view)):
        image = project.views[v].parts.get(part)
        if image is None:
            continue
        target = project.folder / image
        parts = {n: i for n, i in project.views[v].parts.items() if n != part}
        a = Assignment(project.with_view(v, parts=parts), image, None,
                       target.read_bytes() if target.is_file() else None)
        done.append(a)
        project = a.project
    return done


def write_part_drawing(project: Project, image: str, png: bytes | None) -> None:
    """Write a part drawing beside the project, atomically (its folder made when missing), or
    remove it when `png` is None."""
    target = project.folder / image
    if png is None:
        target.unlink(missing_ok=True)
        return
    target.parent.mkdir(parents=True, exist_ok=True)
    write_bytes_atomic(target, png)


def unassigned_regions(match: RegionMatch, index: int) -> list[int]:
    """The regions of view `index` that are no part's (ornaments too): the rest of the figure, to
    give to one part such as the body. Left out: those a part drawing of the view covers, and
    those matched to a part of other views (its name offered): the part partly hidden, which
    --across leaves undrawn in this view, so that the whole figure bounds it."""
    return [c.region for c in match.views[index] if c.assigned is None and c.name is None]


_ASSIGN = re.compile(r"(\d+):(rest|\d+(?:,\d+)*)=(.+)")


def parse_assignment(text: str) -> tuple[int, list[int] | None, str]:
    """`VIEW:REGION[,REGION...]=PART` -> (view, regions, part); `VIEW:rest=PART` -> (view, None,
    part), the view's unassigned regions. Raises ValueError naming --assign."""
    m = _ASSIGN.fullmatch(text.strip())
    if not m:
        raise ValueError(f"--assign: expected VIEW:REGION[,REGION...]=PART or VIEW:rest=PART "
                         f"(e.g. 0:5=arm_left), got {text!r}")
    regions = None if m.group(2) == "rest" else [int(r) for r in m.group(2).split(",")]
    return int(m.group(1)), regions, m.group(3)
