"""Calibration: the views' angles, axes, baselines and scales that make the drawings agree best.

A hand-made turn-around has approximate angles (the paper's Tootuff: guesses of 0, 55, 90, 125)
and axes marked by hand; every error makes the views carve away part of each other's drawings
(`consistency`). Holding view 0's frame fixed, each other view's frame is moved by coordinate
descent on the drawn pixels the hull leaves out (`consistency.unexplained_total`), with steps that
halve from coarse to fine, on images shrunk at first (`_LEVEL_HEIGHTS`) and at full size at the
end. A view 180 degrees from one already placed is its mirror image, which pins its axis
directly: it starts there (`_mirrored_axis`).

Some moves barely change the misfit: a profile's angle, and view 0's own (all the others turned
together), for a left-right symmetric figure, whose outline is the same at t + d and t - d; a
mirrored pair's axes moved together. There the misfit is an even valley, flat and noisy at the
bottom, and descent stops anywhere in it: a last scan takes each to the middle of its valley's
walls (`_middle_of_flat`). Those valleys are even only when everything else is right: all the
views turned together turn about the world's vertical axis, which moves the figure sideways in
view 0 unless the axis passes through the figure's middle (so the frames are centred, `_centred`,
before each round of angle scans), and an axis, a baseline or a scale found while the turn was
off moves the turn's valley too (cow: half a pixel on one view's axis, 0.2 degrees). The scans
are repeated in rounds (`_VALLEYS`), each from the last one's frames. Each trial moves one view
(and its partner): the hull of the others is kept and clipped by the moved views alone (`_Misfit`).
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, replace
from typing import Callable

import cv2
import numpy as np

from toonstudio.core.frame import ViewFrame
from toonstudio.reconstruction.consistency import unexplained_total
from toonstudio.reconstruction.hull import (_box_half_size, _clip_by_view, _rows_to_slices, _runs, _view_order,
                                              compute_hull)

__all__ = ["CalibrationBounds", "calibrate_frames", "propose_angles", "PARAMETERS"]

#: what `--only` can name, and the frame fields each moves
PARAMETERS = {"angles": ("angle_deg",), "axes": ("axis_x", "baseline_y"), "scales": ("scale",)}
#: first steps, halved down to the last (angle in degrees, the rest in pixels of the view,
#: scale as a share)
_FIRST = {"angle_deg": 4.0, "axis_x": 8.0, "baseline_y": 4.0, "scale": 0.04}
_LAST = {"angle_deg": 0.125, "axis_x": 0.25, "baseline_y": 0.25, "scale": 0.00125}
#: the images are shrunk to about this height while the steps are over a few pixels
_COARSE_HEIGHT = 256
#: the height (rows) the images are shrunk to at each step size, the last for the rest
_LEVEL_HEIGHTS = (256, 256, 256, 384, 384, 100000)
#: the final scan of each angle for the middle of a flat misfit (`_middle_of_flat`)
FLAT_SPAN_DEG, FLAT_STEP_DEG, FLAT_LEVELS = 5.0, 1.0, (0.2, 0.35, 0.5, 0.7)
#: the final scans, in turn: (field, span each side, step); three rounds (with two, cow's turn of
#: all the views stayed up to 0.4 degrees off, docs/accuracy.md)
_VALLEYS = (("angle_deg", FLAT_SPAN_DEG, FLAT_STEP_DEG), ("axis_x", 4.0, 1.0)) * 3
#: sweeps over the views at one step size, at most (until one makes nothing better)
_SWEEPS = 3


@dataclass(frozen=True)
class CalibrationBounds:
    """How far calibration may move each view from where the project puts it."""

    angle_deg: float = 15.0
    axis_px: float = 40.0
    scale_share: float = 0.1


def _shrunk(silhouettes: list[np.ndarray], frames: list[ViewFrame], factor: float):
    """The silhouettes resized by `factor` (area-averaged, then thresholded) and frames to match."""
    if factor == 1.0:
        return silhouettes, frames
    sils = [cv2.resize(s.astype(np.float32), None, fx=factor, fy=factor, interpolation=cv2.INTER_AREA) >= 0.5
            for s in silhouettes]
    # pixel (c, r) covers [c, c + 1): a continuous position x maps to x * factor
    return sils, [replace(f, axis_x=f.axis_x * factor, baseline_y=f.baseline_y * factor, scale=f.scale * factor)
                  for f in frames]


def _row_middles(sil: np.ndarray) -> np.ndarray:
    """Each row's middle (H,): halfway between its first pixel's left and its last pixel's right
    edge; NaN in empty rows."""
    filled = sil.any(axis=1)
    first = np.argmax(sil, axis=1)
    last = sil.shape[1] - np.argmax(sil[:, ::-1], axis=1)
    return np.where(filled, (first + last) / 2.0, np.nan)


def _mirrored_axis(middles: np.ndarray, frame: ViewFrame, placed_middles: np.ndarray, placed: ViewFrame) -> float:
    """The axis_x of a view 180 degrees from a placed one: its silhouette is the placed one's mirror
    about the axis, so each row's middle sits as far to one side of its axis as the placed row's
    middle to the other side of the placed axis (rows matched by height). The median over the
    rows both have; the view's own axis when they share none."""
    rows = np.arange(len(middles))
    q = np.floor(placed.baseline_y - placed.scale * frame.height_of_row(rows + 0.5)).astype(int)
    ok = (q >= 0) & (q < len(placed_middles))
    mid = middles[ok] + (placed_middles[q[ok]] - placed.axis_x) * frame.scale / placed.scale
    mid = mid[np.isfinite(mid)]
    return float(np.median(mid)) if len(mid) else frame.axis_x


def _mirror_images(a: np.ndarray, fa: ViewFrame, b: np.ndarray, fb: ViewFrame) -> bool:
    """Whether two silhouettes have the same widths at the same heights, in world units (to 3 % of
    the widest), as a view and its opposite do: then they are one outline, mirrored, and pin each
    other's axis and angle."""
    rows = np.arange(a.shape[0])
    q = np.floor(fb.baseline_y - fb.scale * fa.height_of_row(rows + 0.5)).astype(int)
    ok = (q >= 0) & (q < b.shape[0])
    wa = a.sum(axis=1)[ok] / fa.scale
    wb = b.sum(axis=1)[q[ok]] / fb.scale
    drawn = (wa > 0) | (wb > 0)
    if not drawn.any():
        return False
    return float(np.median(np.abs(wa - wb)[drawn])) <= 0.03 * max(wa.max(), wb.max())


def _partners(frames: list[ViewFrame]) -> dict[int, int]:
    """For views about 180 degrees (within 20) from an earlier view, that view: {later: earlier}."""
    out = {}
    for i in range(1, len(frames)):
        for j in range(i):
            if j not in out and abs(((frames[i].angle_deg - frames[j].angle_deg) % 360.0) - 180.0) < 20.0:
                out[i] = j
                break
    return out


class _Misfit:
    """`unexplained_total` of these silhouettes (H_i, W_i) bool under frames, quicker, for
    frames that differ from the last ones in a few views (`moved`) only.

    The hull is clipped view by view (hull.compute_hull), in any order: the polygons clipped by
    every view that did not move are kept, and each trial clips them by the moved views alone.
    The drawn pixels the hull covers are counted from each row's running count of drawn pixels
    rather than drawn (as hull.drawn_inside, every view at once). Slices are at every row centre
    of view 0 (never moved).
    """

    def __init__(self, silhouettes: list[np.ndarray]):
        self.silhouettes = silhouettes
        self.runs = [_runs(s) for s in silhouettes]
        self.widths = np.array([s.shape[1] for s in silhouettes])
        self.first_row = np.cumsum([0] + [s.shape[0] for s in silhouettes])    # of each view in `prefix`
        # every view's rows, one after the other, each row's running count of drawn pixels
        # (0 first), padded on the right with the row's total
        self.prefix = np.zeros((self.first_row[-1], int(self.widths.max()) + 1), np.int64)
        for k, sil in enumerate(silhouettes):
            rows = self.prefix[self.first_row[k]:self.first_row[k + 1]]
            np.cumsum(sil, axis=1, out=rows[:, 1:sil.shape[1] + 1])
            rows[:, sil.shape[1] + 1:] = rows[:, sil.shape[1], None]
        self.drawn = max(int(self.prefix[:, -1].sum()), 1)
        self.kept = None          # (moved views, the other views' frames, polygons clipped by them)
        self.row_maps = {}        # (view, baseline_y, scale) -> each slice's first row and row count

    def __call__(self, frames: list[ViewFrame], moved: frozenset = frozenset()) -> float:
        z = frames[0].height_of_row(np.arange(self.silhouettes[0].shape[0]) + 0.0)
        rows = [np.where((r := f.row_of_height(z)) < 0, -1, np.where(r < run.height, r, -1))
                for f, run in zip(frames, self.runs)]
        others = tuple(f if k not in moved else None for k, f in enumerate(frames))
        if self.kept is None or self.kept[0] != moved or self.kept[1] != others:
            big = _box_half_size(self.silhouettes, frames)
            box = np.array([[-big, -big], [big, -big], [big, big], [-big, big]])
            sid = np.arange(len(z))
            V, n = np.broadcast_to(box, (len(z), 4, 2)).copy(), np.full(len(z), 4, np.int64)
            for k in _view_order(frames):
                if k not in moved and len(n):
                    V, n, sid = _clip_by_view(V, n, sid, self.runs[k], frames[k], rows[k], self._min_area(frames))
            self.kept = (moved, others, (V, n, sid))
        V, n, sid = self.kept[2]
        for k in sorted(moved):
            if len(n):
                V, n, sid = _clip_by_view(V, n, sid, self.runs[k], frames[k], rows[k], self._min_area(frames))
        if not len(n):
            return 1.0
        return 1.0 - self._covered(V, sid, frames, z) / self.drawn

    def _row_map(self, k: int, frame: ViewFrame, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """View k's rows that show each slice (as hull_mask picks them: the slice nearest a row's
        centre height): (S,) first row and (S,) how many, consecutive."""
        key = (k, frame.baseline_y, frame.scale)
        if key not in self.row_maps:
            rows, slices = _rows_to_slices(z, frame, self.silhouettes[k].shape[0])
            count = np.bincount(slices, minlength=len(z))
            first = np.zeros(len(z), np.int64)
            if len(rows):
                np.minimum.at(first := np.full(len(z), rows.max() + 1, np.int64), slices, rows)
            self.row_maps[key] = (first, count)
        return self.row_maps[key]

    def _covered(self, V: np.ndarray, sid: np.ndarray, frames: list[ViewFrame], z: np.ndarray) -> int:
        """The drawn pixels, over every view, that the polygons V (P, K, 2) of slices sid (P,)
        cover: `hull.drawn_inside` of each view, in one batch."""
        t = np.radians([f.angle_deg for f in frames])
        u = V @ np.stack([np.cos(t), np.sin(t)])                                   # (P, K, m)
        axis = np.array([f.axis_x for f in frames])
        scale = np.array([f.scale for f in frames])
        eps = 1e-7
        lo = np.ceil(axis + scale * u.min(axis=1) - 0.5 - eps).astype(np.int64)    # (P, m)
        hi = np.floor(axis + scale * u.max(axis=1) - 0.5 + eps).astype(np.int64)
        maps = [self._row_map(k, f, z) for k, f in enumerate(frames)]
        first = np.stack([m[0][sid] for m in maps], axis=1) + self.first_row[:-1]  # (P, m): rows in `prefix`
        count = np.stack([m[1][sid] for m in maps], axis=1)
        lo, hi = np.maximum(lo, 0), np.minimum(hi, self.widths - 1)
        count = np.where(hi >= lo, count, 0).ravel()
        total = int(count.sum())
        if total == 0:
            return 0
        pick = np.repeat(np.arange(len(count)), count)
        row = first.ravel()[pick] + (np.arange(total) - np.repeat(np.cumsum(count) - count, count))
        a, b = lo.ravel()[pick], hi.ravel()[pick]
        stride = self.prefix.shape[1] + 2
        o = np.lexsort((a, row))
        row, a, b = row[o], a[o], b[o]
        reach = np.maximum.accumulate(row * stride + b) - row * stride             # the furthest end so far in the row
        new = np.ones(total, bool)
        new[1:] = (row[1:] != row[:-1]) | (a[1:] > reach[:-1] + 1)
        start = np.flatnonzero(new)
        stop = np.append(start[1:], total) - 1
        return int((self.prefix[row[start], reach[stop] + 1] - self.prefix[row[start], a[start]]).sum())

    @staticmethod
    def _min_area(frames):
        return 1e-10 / max(f.scale for f in frames) ** 2


def calibrate_frames(silhouettes: list[np.ndarray], frames: list[ViewFrame], only: tuple[str, ...] = tuple(PARAMETERS),
                     bounds: CalibrationBounds = CalibrationBounds(),
                     progress: Callable[[float], None] | None = None,
                     valleys: bool = True) -> tuple[list[ViewFrame], float, float]:
    """Frames that make the views agree best, view 0's kept: (frames, unexplained share before, after).

    silhouettes: (H_i, W_i) bool; only: which of PARAMETERS to move. progress(fraction) is called
    as the steps shrink (it may raise to cancel). A view about 180 degrees from an earlier one whose
    silhouette is its mirror image takes its angle (plus 180) and its axis (`_mirrored_axis`) from
    it: only the earlier one's are searched. valleys: after the descent, the flat misfits'
    valleys are scanned for their middles (`_middle_of_flat`); off for a first guess
    (`propose_angles`), whose spacing the scans could jump.
    """
    given = list(frames)
    frames = [replace(f, angle_deg=f.angle_deg % 360.0) for f in given]      # -90 and 270 alike
    fields = [f for name in only for f in PARAMETERS[name]]
    start = list(frames)
    middles = [_row_middles(s) for s in silhouettes]
    partners = {i: j for i, j in _partners(frames).items() if _mirror_images(silhouettes[i], frames[i], silhouettes[j], frames[j])}

    def coupled(fr: list[ViewFrame]) -> list[ViewFrame]:
        fr = list(fr)
        for i, j in partners.items():
            if "angle_deg" in fields and abs(_turn(fr[j].angle_deg + 180.0 - start[i].angle_deg)) <= bounds.angle_deg:
                fr[i] = replace(fr[i], angle_deg=(fr[j].angle_deg + 180.0) % 360.0)
            if "axis_x" in fields:
                axis = _mirrored_axis(middles[i], fr[i], middles[j], fr[j])
                if abs(axis - start[i].axis_x) <= bounds.axis_px:
                    fr[i] = replace(fr[i], axis_x=axis)
        return fr

    def moving(i: int) -> frozenset:
        """View i and the views that follow it (its mirror partners)."""
        return frozenset([i] + [k for k, j in partners.items() if j == i])

    before = unexplained_total(silhouettes, list(frames))
    current = coupled(frames)
    levels = int(math.ceil(math.log2(_FIRST["angle_deg"] / _LAST["angle_deg"]))) + 1
    tallest = max(s.shape[0] for s in silhouettes)
    for level in range(levels):
        if progress is not None:
            progress(0.8 * level / levels)
        factor = min(1.0, _LEVEL_HEIGHTS[min(level, len(_LEVEL_HEIGHTS) - 1)] / tallest)
        misfit = _Misfit(_shrunk(silhouettes, current, factor)[0])

        def cost(fr: list[ViewFrame], moved=frozenset()) -> float:
            return misfit(_shrunk([], fr, factor)[1], moved)

        current = _descend(current, cost, fields, {k: v / 2 ** level for k, v in _FIRST.items()}, start, bounds,
                           coupled, partners, moving)
    if progress is not None:
        progress(0.8)
    misfit = _Misfit(silhouettes)
    for k, (name, span, step) in enumerate(_VALLEYS if valleys else ()):
        if progress is not None:
            progress(0.8 + 0.2 * k / len(_VALLEYS))
        if name == "angle_deg" and "axis_x" in fields:  # turn all the views about the figure's middle
            current = _centred(silhouettes, current)
        if name in fields:
            current = _middle_of_flat(misfit, current, start, bounds, coupled, partners, moving, name, span, step)
    if valleys:                                     # the other fields follow what the valleys moved
        rest = [f for f in fields if f not in {name for name, _, _ in _VALLEYS}]
        current = _descend(current, misfit, rest, _LAST, start, bounds, coupled, partners, moving, pairs=True)
    if progress is not None:
        progress(1.0)
    if "axis_x" in fields:
        current = _centred(silhouettes, current)
    after = unexplained_total(silhouettes, current)
    if not after < before:
        return given, before, before
    # each angle on its view's own turn: -90 moved by 0.5 degrees is -89.5, not 270.5
    return [replace(c, angle_deg=g.angle_deg + _turn(c.angle_deg - f.angle_deg))
            for c, g, f in zip(current, given, frames)], before, after


def _descend(current, cost, fields, steps, start, bounds, coupled, partners, moving, pairs=False) -> list[ViewFrame]:
    """Coordinate descent at one step size (steps: by field): each view's each field moved a
    step either way while that lowers cost(frames, moved views), in up to _SWEEPS sweeps.

    pairs: a view's baseline and scale are also moved together with its mirror partners'. A view
    and its mirror image show the same heights, so moving one alone carves the other; on jittered
    line art the pair can sit a row off together (cow: the true frames' misfit lower, but no
    single move down to it)."""
    best = cost(current)
    for _ in range(_SWEEPS):
        improved = False
        for i in range(1, len(current)):
            for name in fields:
                if name in ("axis_x", "angle_deg") and i in partners:
                    continue
                together = sorted(moving(i)) if pairs and name in ("baseline_y", "scale") else [i]
                for views, sign in itertools.product([[i]] + ([together] if len(together) > 1 else []), (1.0, -1.0)):
                    trial = list(current)
                    for k in views:
                        trial[k] = _moved(trial[k], name, sign * steps[name])
                    if not all(_within(trial[k], start[k], bounds) for k in views):
                        continue
                    trial = coupled(trial)
                    value = cost(trial, moving(i))
                    if value < best:
                        best, current, improved = value, trial, True
                        break
        if not improved:
            break
    return current


def _middle_of_flat(misfit, frames, start, bounds, coupled, partners, moving, name="angle_deg",
                    span=FLAT_SPAN_DEG, step=FLAT_STEP_DEG) -> list[ViewFrame]:
    """Each searched angle (or other field `name`) moved to the middle of its misfit's valley
    (`_valley_middle`), scanned `span` each side in steps of `step`, and further on a side that
    has not risen half as much as the other (up to twice, by half the span).

    A view along a left-right symmetric figure's axis (its profile) sees the same outline,
    mirrored, at t + d and t - d: the misfit is even about the true angle and flat near it, and
    descent stops anywhere on the flat. Its walls are steep and placed well: their midpoints are
    the valley's centre. A mirrored pair's axes, moved together, have such a flat too: the
    pair's strips, shifted across the hull, carve the other views only where it is thin."""
    current = list(frames)
    pinned = moving(0)                              # view 0 and its mirror partners
    for i in range(0 if name == "angle_deg" else 1, len(current)):
        if i in partners:
            continue
        # i = 0: every view but view 0's pair turned together, as if view 0 were turned back
        views = [k for k in range(len(current)) if k not in pinned] if i == 0 else [i]
        moved = frozenset(views) | frozenset().union(*(moving(k) for k in views))

        def shifted(fr: list[ViewFrame], d: float) -> list[ViewFrame]:
            return [replace(f, **{name: getattr(f, name) + d}) if k in views else f for k, f in enumerate(fr)]

        seen: dict[int, float] = {}

        def at(k: int) -> float:
            if k not in seen:
                trial = shifted(current, k * step)
                inside = all(_within(trial[j], start[j], bounds) for j in views)
                seen[k] = misfit(coupled(trial), moved) if inside else np.nan
            return seen[k]

        lo, hi = -int(round(span / step)), int(round(span / step))
        for _ in range(2):
            ks = np.arange(lo, hi + 1)
            y = np.array([at(k) for k in ks])
            if not np.isfinite(y).any():            # nowhere within the bounds (--max-angle 0)
                break
            left, right = y[np.isfinite(y)][[0, -1]] - np.nanmin(y)
            if right < 0.5 * left and np.isfinite(y[-1]):
                hi += int(round(span / step / 2))
            elif left < 0.5 * right and np.isfinite(y[0]):
                lo -= int(round(span / step / 2))
            else:
                break
        ks = np.arange(lo, hi + 1)
        middle = _valley_middle(ks * step, np.array([at(k) for k in ks]))
        if middle is not None:
            current = coupled(shifted(current, middle))
    return current


def _valley_middle(x: np.ndarray, y: np.ndarray) -> float | None:
    """The middle of the valley of samples y (N,) at x (N,) increasing (NaN: out of bounds; the
    finite run round the least is used): the median over levels of the midpoint of the valley's
    outer walls at that level (where the samples first drop to it from the left and last rise
    from it to the right, linear between samples). Walls, not the least sample's neighbours:
    noise and the dip either side of a profile leave bumps inside. The levels are FLAT_LEVELS
    shares above the least sample of the least itself (the rounding of drawings that agree: the
    noise's scale) or of the rise to the lower end, whichever is less: just above the noise on a
    sharp valley's walls, and below both ends on a shallow one. None when fewer than 3 samples."""
    least = int(np.nanargmin(y)) if np.isfinite(y).any() else 0
    bad = ~np.isfinite(y)
    first = max([j + 1 for j in range(least) if bad[j]], default=0)
    last = min([j for j in range(least, len(y)) if bad[j]], default=len(y)) - 1
    x, y = x[first:last + 1], y[first:last + 1]
    if len(y) < 3:
        return None
    middles = []
    for q in FLAT_LEVELS:
        level = y.min() + q * min(y.min(), min(y[0], y[-1]) - y.min())
        below = np.flatnonzero(y <= level)
        j, k = below[0], below[-1]
        if j == 0 or k == len(y) - 1:
            continue
        left = x[j - 1] + (x[j] - x[j - 1]) * (y[j - 1] - level) / (y[j - 1] - y[j])
        right = x[k] + (x[k + 1] - x[k]) * (level - y[k]) / (y[k + 1] - y[k])
        middles.append((left + right) / 2)
    return float(np.median(middles)) if middles else None


def _centred(silhouettes: list[np.ndarray], frames: list[ViewFrame]) -> list[ViewFrame]:
    """The frames with the world moved along view 0's line of sight so that the axis passes through
    the middle of the model's depth there (the benchmark's convention, the axis through the
    bounding box's centre). Silhouettes cannot tell where along that line the axis is: moving it
    shifts every other view's axis by scale * depth * sin(t - t0) and changes no hull but its place."""
    hull = compute_hull(silhouettes, frames)
    if hull.verts is None or not len(hull.counts):
        return frames
    t0 = math.radians(frames[0].angle_deg)
    depth = np.array([-math.sin(t0), math.cos(t0)])
    along = np.concatenate([hull.verts[k, :n] for k, n in enumerate(hull.counts)]) @ depth
    middle = (along.min() + along.max()) / 2
    return [replace(f, axis_x=f.axis_x + f.scale * middle * math.sin(math.radians(f.angle_deg) - t0)) for f in frames]


def _moved(frame: ViewFrame, name: str, step: float) -> ViewFrame:
    if name == "scale":
        return replace(frame, scale=frame.scale * (1.0 + step))
    return replace(frame, **{name: getattr(frame, name) + step})


def _turn(degrees: float) -> float:
    """An angle difference brought into [-180, 180)."""
    return (degrees + 180.0) % 360.0 - 180.0


def _within(frame: ViewFrame, start: ViewFrame, bounds: CalibrationBounds) -> bool:
    return (abs(_turn(frame.angle_deg - start.angle_deg)) <= bounds.angle_deg
            and abs(frame.axis_x - start.axis_x) <= bounds.axis_px
            and abs(frame.baseline_y - start.baseline_y) <= bounds.axis_px
            and abs(frame.scale / start.scale - 1.0) <= bounds.scale_share)


def propose_angles(silhouettes: list[np.ndarray], frames: list[ViewFrame],
                   progress: Callable[[float], None] | None = None) -> tuple[list[float], float]:
    """Angles (degrees) for drawings in turn-around order that come without them, and their misfit.

    Turn-arounds are drawn round the whole turn, over half of it (front to back) or every 45
    degrees: each of these spacings is calibrated (angles and axes, on images shrunk to
    _COARSE_HEIGHT rows, within half a step of it), and the one the drawings agree with best is
    proposed, to the nearest half degree, for the artist to accept or change. frames: the views'
    first calibration (axes, baselines and scales); their angles are not read. View 0 is at 0;
    two drawings are a front and a side (0, 90). progress(fraction) as in `calibrate_frames`.
    """
    n = len(silhouettes)
    if n < 3:
        return [0.0, 90.0][:n], 0.0
    spacings = sorted(step for step in {360.0 / n, 45.0, 180.0 / (n - 1)} if step * (n - 1) < 360.0)
    factor = min(1.0, _COARSE_HEIGHT / max(s.shape[0] for s in silhouettes))
    sils, small = _shrunk(silhouettes, frames, factor)
    best = None
    for k, step in enumerate(spacings):
        guess = [replace(f, angle_deg=j * step) for j, f in enumerate(small)]
        report = None if progress is None else (lambda f, k=k: progress((k + f) / len(spacings)))
        fitted, _, after = calibrate_frames(sils, guess, ("angles", "axes"),
                                            CalibrationBounds(angle_deg=step / 2, axis_px=20 * factor), report,
                                            valleys=False)
        if best is None or after < best[1]:
            best = ([round(2 * f.angle_deg) / 2 % 360.0 for f in fitted], after)
    return best

