"""Render jobs: canvas and orbit frames, and every export. No Qt here.

Each job is a small frozen, picklable dataclass, called with a `RenderContext` where the GL context
lives (the render process, see `render_process`). It returns plain values: numpy images and
polylines; `RenderedView.model` is re-attached on the GUI side.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import cv2
import numpy as np

from toonstudio.nurbs.arrays import bounds
from toonstudio.render import model_views
from toonstudio.render.camera import ViewCamera
from toonstudio.render.model_views import angle_label, camera_for, contact_sheet


def available_modes() -> tuple[str, ...]:
    """The renderer's modes in the order the UI offers them (lines first when the renderer has it)."""
    order = ("lines", "toon", "shaded", "mask")
    have = set(model_views.MODES)
    return tuple(m for m in order if m in have) + tuple(m for m in model_views.MODES if m not in order)


#: holes in an outline smaller than this share of the frame are the slits where two parts meet
MIN_HOLE_FRACTION = 1e-3


def mask_contours(mask: np.ndarray, min_hole_fraction: float = MIN_HOLE_FRACTION) -> list[np.ndarray]:
    """Boundaries of a (H, W) uint8/bool mask as closed (N, 2) polylines (last point = first) in continuous pixel
    coordinates (pixel centres at +0.5): outer outlines, and holes larger than min_hole_fraction
    of the frame (the hairline slits where two parts meet are not contours anyone would draw)."""
    m = (np.asarray(mask) > 0).astype(np.uint8)
    found, hierarchy = cv2.findContours(m, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    if hierarchy is None:
        return []
    min_hole = min_hole_fraction * m.size
    out = []
    for c, (_, _, _, parent) in zip(found, hierarchy[0]):
        if len(c) < 3 or (parent >= 0 and cv2.contourArea(c) < min_hole):
            continue
        xy = c[:, 0, :].astype(np.float64) + 0.5
        out.append(np.vstack([xy, xy[:1]]))           # closed: back to the first point
    return out


def simplified(polyline: np.ndarray, tolerance_px: float = 0.3) -> np.ndarray:
    """Douglas-Peucker to within tolerance_px: the canvas draws the same line from far fewer
    points (7,855 -> 521 for spot at 768 px; painting it takes 8 ms instead of 35 to 75)."""
    pts = np.asarray(polyline, dtype=np.float32).reshape(-1, 1, 2)
    if len(pts) < 3:
        return np.asarray(polyline, dtype=np.float64)
    return cv2.approxPolyDP(pts, tolerance_px, False).reshape(-1, 2).astype(np.float64)


def stroke_outline(mr, model, camera: ViewCamera, min_hole_px: float | None = None,
                   mask: np.ndarray | None = None, reuse_px: float | None = None) -> list[np.ndarray]:
    """The model's silhouette outline in `camera`, as polylines: exactly what a contour stroke can
    grab (refinement.contour_deform matches only contour-generator points on the outline, not folds
    inside it; the lines mode draws those). From the mask render, which is cheap once the model
    is tessellated, or from `mask` (H, W) when the caller has it (a line drawing's coverage).
    min_hole_px: the smallest hole kept, in pixels (default: mask_contours'). reuse_px: as
    ModelRenderer.render's."""
    if mask is None:
        mask = mr.render(model, camera, "mask", reuse_px=reuse_px)
    return mask_contours(mask) if min_hole_px is None else mask_contours(mask, min_hole_px / mask.size)


class RenderContext:
    """What a job gets: one ModelRenderer per slot, all sharing one Renderer (one GL context), so
    the canvas and the orbit preview keep their own contour caches."""

    def __init__(self):
        self._renderer = None
        self._per_slot: dict[str, model_views.ModelRenderer] = {}
        self.slot = ""

    def model_renderer(self, model=None) -> model_views.ModelRenderer:
        if self._renderer is None:
            from toonstudio.render.renderer import Renderer
            self._renderer = Renderer()
        mr = self._per_slot.get(self.slot)
        if mr is None:
            mr = self._per_slot[self.slot] = model_views.ModelRenderer(self._renderer)
        return mr

    def close(self) -> None:
        self._per_slot.clear()
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


@dataclass(frozen=True)
class RenderedView:
    """A canvas frame: the picture ((H, W) or (H, W, 4) uint8, or None) and the apparent contours.
    draft: a first frame at half the resolution (`ViewRender.drafted`); the full one follows."""

    image: np.ndarray | None
    contours: list
    camera: ViewCamera
    mode: str
    model: object
    seconds: float
    draft: bool = False


CULLED_MODES = ("lines", "mask")


@dataclass(frozen=True)
class ViewRender:
    """The model seen by `camera` in `mode`, plus its apparent contours when asked.
    cull: in lines and mask modes, draw only the parts that can reach the camera's frame
    (`parts_in_frame`; shaded and toon colour the parts by their index, so they draw them all).
    draft: when the render process has not drawn some of the model's parts yet (a stroke moved
    them), it sends `drafted()`'s frame first. min_hole_px: holes in the outline smaller than
    this are left out (pixels of this camera; None: mask_contours' share of the frame), so that a
    zoomed-in region leaves out what its whole frame would."""

    model: object
    camera: ViewCamera
    mode: str
    contours: bool = True
    image: bool = True
    cull: bool = False
    draft: bool = False
    min_hole_px: float | None = None
    #: the line drawing's ID/depth buffers at this many times the pixels (None: LineStyle's choice)
    supersample: int | None = None
    #: parts tessellated (and contours sampled) for this finer scale keep those (ModelRenderer.render)
    reuse_px: float | None = None
    #: the lines' width and shortest piece (output pixels), as a share of LineStyle's
    line_scale: float = 1.0

    def drafted(self) -> "ViewRender":
        """This view at half the resolution: a quarter of the pixels, and the lines' hidden-line
        buffers not supersampled (LineStyle would take 2x at this size: the full frame's buffer
        size), and lines half as wide and as short (shown scaled up, they are the full frame's). New
        parts are tessellated and their contours sampled half as finely; the others keep the full
        frame's (a first stroke after a rebuild would tessellate all of them again)."""
        c = self.camera
        w = max(1, c.width // 2)
        k = w / c.width
        h = max(1, round(c.height * k))
        return replace(self, camera=ViewCamera(w, h, c.axis_x * k, c.baseline_y * k, c.scale * k,
                                               c.angle_deg, c.elevation_deg), draft=False, supersample=1,
                       reuse_px=self.reuse_px or c.scale, line_scale=k)

    def __call__(self, ctx) -> RenderedView:
        t0 = time.perf_counter()
        mr = ctx.model_renderer(self.model)
        model = parts_in_frame(self.model, self.camera) if self.cull and self.mode in CULLED_MODES else self.model
        style = mr.line_style
        mr.line_style = replace(style, supersample=self.supersample or style.supersample,
                                line_width=style.line_width * self.line_scale,
                                min_stroke_px=style.min_stroke_px * self.line_scale)
        mask = None
        try:
            if self.image and self.mode == "lines":
                drawing = mr.render_lines(model, self.camera, reuse_px=self.reuse_px)
                picture, mask = drawing.image, drawing.coverage     # the mask, when it has it
            elif self.image:
                picture = mr.render(model, self.camera, self.mode, reuse_px=self.reuse_px)
            else:
                picture = None
        finally:
            mr.line_style = style
        lines = ([simplified(c) for c in stroke_outline(mr, model, self.camera, self.min_hole_px, mask, self.reuse_px)]
                 if self.contours else [])
        return RenderedView(picture, lines, self.camera, self.mode, None, time.perf_counter() - t0)


def parts_in_frame(model, camera: ViewCamera):
    """The model without the parts that project wholly outside the camera's frame.

    A NURBS surface lies in the convex hull of its control points (NURBS Book, property P4.4 of
    surfaces, positive weights), so a part whose control points project outside the frame is
    outside it; and in an orthographic view only what projects into the frame can hide anything
    there, so the picture is the same. A zoomed-in view then tessellates only what it shows."""
    keep = []
    for part in model.parts:
        xy = camera.project(part.surface.control_points[..., :3])
        lo, hi = bounds(xy)
        if hi[0] >= 0 and hi[1] >= 0 and lo[0] <= camera.width and lo[1] <= camera.height:
            keep.append(part)
    return replace(model, parts=tuple(keep))


def detail_camera(base: ViewCamera, x0: float, y0: float, width: int, height: int, zoom: float) -> ViewCamera:
    """The part of `base`'s frame from (x0, y0) (base pixels) rendered `zoom` times as finely,
    as a width x height picture: a zoomed-in canvas renders at its display's resolution."""
    return ViewCamera(int(width), int(height), (base.axis_x - x0) * zoom, (base.baseline_y - y0) * zoom,
                      base.scale * zoom, base.angle_deg, base.elevation_deg)


def detail_rect(base: ViewCamera, detail: ViewCamera) -> tuple[float, float, float, float]:
    """(x0, y0, width, height) in `base`'s pixels of what `detail` (a detail_camera) shows."""
    zoom = detail.scale / base.scale
    return (base.axis_x - detail.axis_x / zoom, base.baseline_y - detail.baseline_y / zoom,
            detail.width / zoom, detail.height / zoom)


def orbit_camera(model, yaw_deg: float, elevation_deg: float, width: int, height: int) -> ViewCamera:
    """A camera that frames the whole model, turning about the world's vertical axis."""
    pts = np.concatenate([p.surface.control_points[..., :3].reshape(-1, 3) for p in model.parts])
    z_lo, z_hi = float(pts[:, 2].min()), float(pts[:, 2].max())
    radius = max(float(np.hypot(pts[:, 0], pts[:, 1]).max()), (z_hi - z_lo) / 2, 1e-6)
    half = math.hypot(radius, (z_hi - z_lo) / 2)
    scale = 0.45 * min(width, height) / max(radius, (z_hi - z_lo) / 2 + 0.15 * half)
    return ViewCamera(width, height, width / 2, height / 2 + scale * (z_lo + z_hi) / 2, scale,
                      yaw_deg, elevation_deg)


@dataclass(frozen=True)
class OrbitRender:
    model: object
    yaw_deg: float
    elevation_deg: float
    width: int
    height: int

    def __call__(self, ctx) -> np.ndarray:
        mr = ctx.model_renderer(self.model)
        cam = orbit_camera(self.model, self.yaw_deg, self.elevation_deg, self.width, self.height)
        return mr.render(self.model, cam, "shaded", transparent=True)


# ---- exports ------------------------------------------------------------------------------

@dataclass(frozen=True)
class Export:
    """One export. kind: a model format (io.export.FORMATS, written with `options`, by default
    replacing the file), png, svg, turntable or contact_sheet."""

    kind: str
    model: object
    path: Path
    camera: ViewCamera | None = None
    mode: str = "shaded"
    transparent: bool = False
    frames: int = 36
    frame_of_view: int = 0
    size: tuple[int, int] | None = None
    input_angles: tuple[float, ...] = field(default_factory=tuple)
    options: object = None

    def __call__(self, ctx) -> Path:
        from toonstudio.io.export import FORMATS, ExportOptions, export_model
        path = Path(self.path)
        if self.kind in FORMATS:
            export_model(self.model, self.kind, path, self.options or ExportOptions(force=True))
            return path
        mr = ctx.model_renderer(self.model)
        if self.kind == "png":
            from toonstudio.render.images import write_png
            write_png(path, mr.render(self.model, self.camera, self.mode, self.transparent))
        elif self.kind == "svg":
            from toonstudio.render.svg import write_svg
            write_svg(path, mr.render_lines(self.model, self.camera), [p.name for p in self.model.parts],
                      title=f"{self.model.name} at {self.camera.angle_deg:g} deg")
        elif self.kind == "turntable":
            from toonstudio.render.turntable import turntable_angles, write_video
            frames = [mr.render(self.model, camera_for(self.model, a, self.frame_of_view, self.size), self.mode)
                      for a in turntable_angles(self.frames)]
            write_video(path, frames)
        elif self.kind == "contact_sheet":
            from toonstudio.render.images import write_png
            inputs = {round(a % 360, 3) for a in self.input_angles}
            tiles = []
            for k in range(8):
                a = 45.0 * k
                img = mr.render(self.model, camera_for(self.model, a, self.frame_of_view), self.mode)
                tiles.append((f"{angle_label(a)} deg", img, round(a, 3) in inputs))
            write_png(path, contact_sheet(tiles))
        else:
            raise ValueError(f"unknown export kind {self.kind!r}")
        return path

