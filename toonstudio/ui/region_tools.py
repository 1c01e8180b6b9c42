"""The Regions tool (issue 12.4), as a part of the main window: on an input view's tab it tints the
regions the line art closes inside the outline (part candidates in their track's colour, those
a part drawing already covers in the part's colour; ornaments are left untinted), and a click on
a candidate assigns it to a part. The part's name is asked once (the matched part offered) and
later clicks add to it; Shift+click asks again. With "Regions in All Views" on, a click also
assigns the region's matches in the other views. Tools > Assign the Rest to a Part… gives every
view's regions that have no part yet to one part (the body), since a figure with part drawings
is made of its parts alone. Each click is one undo step that writes the
part drawings beside the project atomically (io/region_parts.py, as `toonstudio regions
--assign` does) and names them in the views' `parts`; undo puts the files and the entries back.
"""
from __future__ import annotations

import json
import threading

import numpy as np
from PySide6.QtCore import Qt
from PySide6.QtWidgets import QInputDialog

from toonstudio.core.model import part_color, part_colors
from toonstudio.io.region_parts import (
    assign_across, assign_regions, project_regions, unassigned_regions, write_part_drawing)
from toonstudio.reconstruction.part_edits import PART_NAME
from toonstudio.ui.commands import ProjectCommand
from toonstudio.ui.qimages import to_qimage

#: the tints' opacity: candidates, and regions a part drawing covers
CANDIDATE_ALPHA, ASSIGNED_ALPHA = 90, 150
#: candidates without a part take these colours, by track
TRACK_COLORS = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
                (140, 86, 75), (227, 119, 194), (255, 187, 120), (188, 189, 34), (23, 190, 207)]


class AssignRegionsCommand(ProjectCommand):
    """One click of the Regions tool: the project before and after (the views' `parts`) and the
    part drawings written, each (image relative to the project, its new PNG, its PNG before or None)."""

    def __init__(self, document, before, after, files, text: str):
        super().__init__(document, before, after, text)
        self.files = files

    def redo(self) -> None:
        for image, png, _ in self.files:
            write_part_drawing(self.after, image, png)
        super().redo()

    def undo(self) -> None:
        for image, _, old in reversed(self.files):
            write_part_drawing(self.before, image, old)
        super().undo()


class RegionTools:
    """Mixed into MainWindow (which provides doc, canvas, current_view, showing_model, _status...)."""

    def _setup_regions(self) -> None:
        self.region_part: str | None = None     # the part the next click adds to
        self.regions_across = True
        self._regions_cache: tuple[str, tuple] | None = None
        self._regions_layer_cache: tuple | None = None
        self._regions_finding: str | None = None      # the drawings' key being looked at in the background
        self._waiting_click = None                    # (key, view, x, y, modifiers): a click made meanwhile
        self.canvas.picked.connect(self._region_picked)
        self.regionsFound.connect(self._regions_found)

    def _regions_key(self, project) -> str:
        stats = []
        for i, v in enumerate(project.views):
            for part in (None, *v.parts):
                try:
                    st = project.image_path(i, part).stat()
                    stats.append([st.st_mtime_ns, st.st_size])
                except OSError:
                    stats.append(None)
        return json.dumps([str(project.folder), [v.to_dict() for v in project.views], stats], default=str)

    def project_regions(self, wait: bool = True):
        """(views' ViewRegions, RegionMatch) of the project as it is, made once per change of its
        drawings; None when a drawing cannot be read (the rebuild says why). Without `wait`, a
        change of the drawings is looked at in a background thread (0.25 to 0.75 s for the
        sample: the UI thread must not stall) and None is returned until it is done; the canvas
        is then drawn again (`_regions_found`)."""
        p = self.doc.project
        if p is None:
            return None
        key = self._regions_key(p)
        if self._regions_cache is not None and self._regions_cache[0] == key:
            return self._regions_cache[1]
        if not wait:
            if self._regions_finding != key:
                self._regions_finding = key
                threading.Thread(target=self._find_regions, args=(key, p), daemon=True).start()
            return None
        try:
            self._regions_cache = (key, project_regions(p))
        except (OSError, ValueError) as exc:
            self._status(f"Regions: {exc}", 8000)
            return None
        return self._regions_cache[1]

    def _find_regions(self, key: str, project) -> None:
        """In a background thread: the regions of `project` (a snapshot), handed to the UI thread."""
        try:
            found = project_regions(project)
        except (OSError, ValueError) as exc:
            found = exc
        try:
            self.regionsFound.emit(key, found)
        except (RuntimeError, TypeError):    # the window was closed meanwhile: nothing to show it in
            pass                             # (seen as a TypeError, in a test, while the window was destroyed)

    def _regions_found(self, key: str, found) -> None:
        if key != self._regions_finding:
            return                                       # the drawings changed since: stale
        self._regions_finding = None
        if isinstance(found, Exception):
            self._status(f"Regions: {found}", 8000)
            return
        self._regions_cache = (key, found)
        if self.canvas.tool == "regions":
            self._refresh_canvas()
        click, self._waiting_click = self._waiting_click, None
        if click is not None and click[0] == key and click[1] == self.current_view and self.canvas.tool == "regions":
            self._region_picked(*click[2:])             # the click made while they were being found

    def _regions_layer(self, i: int):
        """View i's regions, tinted (a QImage), or None (also while they are being found)."""
        found = self.project_regions(wait=False)
        if found is None or i >= len(found[0]):
            return None
        views, match = found
        colours = part_colors(self.result.model.parts) if self.result is not None else {}   # the model's
        key = (id(views[i]), id(match), tuple(colours.items()))
        if self._regions_layer_cache is not None and self._regions_layer_cache[0] == key:
            return self._regions_layer_cache[1]
        regions = views[i]
        lut = np.zeros((len(regions.regions) + 1, 4), np.uint8)      # index -1 (ink, paper) last
        for c in match.views[i]:
            if c.assigned is not None:
                rgb = tuple(int(255 * v) for v in colours.get(c.assigned) or part_color(c.assigned))
                lut[c.region] = (*rgb, ASSIGNED_ALPHA)
            elif c.counted:
                lut[c.region] = (*TRACK_COLORS[(c.track or 0) % len(TRACK_COLORS)], CANDIDATE_ALPHA)
        layer = to_qimage(np.ascontiguousarray(lut[regions.labels]))
        self._regions_layer_cache = (key, layer)
        return layer

    def _region_picked(self, x: float, y: float, modifiers: int) -> None:
        p = self.doc.project
        if p is None or self.showing_model:
            self._status("Regions: click a region on an input view's tab")
            return
        found = self.project_regions(wait=False)
        if found is None:
            if self._regions_finding is not None:     # applied once they are found
                self._waiting_click = (self._regions_finding, self.current_view, x, y, modifiers)
                self._status("Regions: finding the regions in the drawings… (the click counts once they are found)")
            return
        views, match = found
        i = self.current_view
        k = views[i].at(int(np.floor(x)), int(np.floor(y)))
        if k is None:
            self._status("Regions: no region there (a line, or outside the figure)")
            return
        cand = match.candidate(i, k)
        if not cand.counted:
            self._status(f"Regions: region {k} is an ornament (closed inside by ink, meeting no outline), "
                         "not a part")
            return
        if self.doc.path is None:
            self._status("Regions: save the project first; the part drawings are written beside it", 8000)
            return
        shift = bool(modifiers & Qt.KeyboardModifier.ShiftModifier.value)
        if self.region_part is None or shift:
            name = self._ask_part_name(cand.name or cand.assigned)
            if name is None:
                return
            self.region_part = name
        self.assign_region(i, k, self.region_part)

    def _ask_part_name(self, offer: str | None) -> str | None:
        names = list(dict.fromkeys([n for n in (offer, self.region_part) if n] + self.doc.project.part_names))
        name, ok = QInputDialog.getItem(self, "Assign Region to Part",
                                        "Part (later clicks add to it; Shift+click to choose another):",
                                        names or ["body"], 0, True)
        name = name.strip()
        if not ok or not name:
            return None
        if not PART_NAME.fullmatch(name):
            self._status(f"Regions: {name!r} is not a part name (letters, digits, _ and -)", 8000)
            return None
        return name

    def assign_region(self, view: int, region: int, part: str) -> bool:
        """Region `region` of view `view` (and, with regions_across, its matches in the other
        views) to `part`: one undo step. Returns whether it was done."""
        p = self.doc.project
        views, match = self.project_regions()
        try:
            steps = (assign_across(p, views, match, view, [region], part) if self.regions_across else
                     [assign_regions(p, view, [region], part, found=views[view])])
        except (OSError, ValueError) as exc:
            self._status(f"Regions: {exc}", 8000)
            return False
        where = f"{len(steps)} views" if len(steps) > 1 else f"view {view + 1}"
        if not self._push_assignments(p, steps, f"Assign region {region} of view {view + 1} to {part} ({where})"):
            return False
        self._status(f"Regions: added to part {part} in {where}; click more to add to it, Shift+click for another part")
        return True

    def assign_rest(self, part: str | None = None) -> bool:
        """Every view's regions that no part has yet (the rest of the figure, its ornaments too) to
        `part` (asked when None): one undo step. Returns whether it was done."""
        p = self.doc.project
        found = self.project_regions() if p is not None else None
        if found is None:
            return False
        if self.doc.path is None:
            self._status("Regions: save the project first; the part drawings are written beside it", 8000)
            return False
        part = part or self._ask_part_name("body")
        if part is None:
            return False
        views, match = found
        steps = []
        try:
            for v in range(len(views)):
                ks = unassigned_regions(match, v)
                if ks:
                    steps.append(assign_regions(steps[-1].project if steps else p, v, ks, part, found=views[v]))
        except (OSError, ValueError) as exc:
            self._status(f"Regions: {exc}", 8000)
            return False
        if not steps:
            self._status("Regions: every region has a part already")
            return False
        if not self._push_assignments(p, steps, f"Assign the rest to {part} ({len(steps)} views)"):
            return False
        self._status(f"Regions: the rest of the figure is part {part} in {len(steps)} views")
        return True

    def _push_assignments(self, p, steps, text: str) -> bool:
        """Write the steps' part drawings, then push them as one undo step (nothing pushed, and
        the files as they were, when a write fails)."""
        files = [(s.image, s.png, s.previous_png) for s in steps]
        after = steps[-1].project
        written = []
        try:                                    # written before the undo step, so a failure leaves none
            for image, png, old in files:
                write_part_drawing(after, image, png)
                written.append((image, old))
        except OSError as exc:
            for image, old in reversed(written):
                write_part_drawing(p, image, old)
            self._status(f"Regions: cannot write the part drawing: {exc}", 8000)
            return False
        self.doc.undo_stack.push(AssignRegionsCommand(self.doc, p, after, files, text))
        self._refresh_canvas()
        self._schedule_rebuild(0)
        return True
