"""Rendering a reconstructed model in the frame of one of its views: the CLI's and the GUI's renderer."""
from __future__ import annotations

import cv2
import numpy as np

from toonstudio.core.mesh import MESH_CACHE, MeshCache, model_meshes
from toonstudio.core.model import part_colors
from toonstudio.render.camera import ViewCamera
from toonstudio.render.lines import ContourCache, LineDrawing, LineStyle, draw_lines
from toonstudio.render.renderer import Renderer

MODES = ("mask", "shaded", "toon", "lines")
#: The toon mode's one fill colour: per-part colours would patch the figure where parts meet.
TOON_COLOR = (0.95, 0.75, 0.55)


def angle_label(angle_deg: float) -> str:
    """File-name form of an angle: one decimal, as in mask_22.5.png (-0.0 is 0.0)."""
    text = f"{float(angle_deg):.1f}"
    return "0.0" if text == "-0.0" else text


def sheet_angles(model, step_deg: float = 45.0) -> list[float]:
    """A layout check's angles: every step_deg from 0 plus the model's input angles, in [0, 360),
    sorted, without repeats (to 1e-3 degrees)."""
    angles = [k * step_deg for k in range(int(np.ceil(360.0 / step_deg - 1e-9)))]
    angles += [v.frame.angle_deg % 360.0 for v in model.views]
    return sorted({round(float(a), 3) % 360.0 for a in angles})


def camera_for(model, angle_deg: float, frame_of_view: int = 0, size: tuple[int, int] | None = None,
               elevation_deg: float = 0.0) -> ViewCamera:
    """A camera in view `frame_of_view`'s pixel frame, optionally resized to size (W, H).

    Resizing keeps the aspect of the world: the frame is scaled by the smaller of the two ratios
    and centred along the other.
    """
    if not 0 <= frame_of_view < len(model.views):
        raise ValueError(f"--frame-of-view: the model has views 0 to {len(model.views) - 1}, "
                         f"not {frame_of_view}")
    view = model.views[frame_of_view]
    f = view.frame
    if size is None:
        return ViewCamera(view.width, view.height, f.axis_x, f.baseline_y, f.scale, angle_deg, elevation_deg)
    w, h = size
    k = min(w / view.width, h / view.height)
    dx, dy = (w - k * view.width) / 2, (h - k * view.height) / 2
    return ViewCamera(w, h, f.axis_x * k + dx, f.baseline_y * k + dy, f.scale * k, angle_deg, elevation_deg)


class ModelRenderer:
    """A Renderer plus cached tessellations and contour grids of the models it draws.

    The CLI, the GUI and the QA tests render through this class. Use it from one thread only
    (it owns a thread-bound Renderer unless given one).
    """

    def __init__(self, renderer: Renderer | None = None, mesh_cache: MeshCache | None = MESH_CACHE):
        self.renderer = renderer or Renderer()
        self.mesh_cache = mesh_cache
        self.contour_cache = ContourCache()
        self.line_style = LineStyle()

    def meshes(self, model, px_per_unit: float, reuse_px: float | None = None):
        """One mesh per part, tessellated for px_per_unit (cached per surface and zoom level), or
        for reuse_px where that mesh is cached."""
        return model_meshes(model, px_per_unit, self.mesh_cache, reuse_px)

    def render(self, model, camera: ViewCamera, mode: str = "shaded", transparent: bool = False,
               reuse_px: float | None = None) -> np.ndarray:
        """(H, W) uint8 for mode 'mask', else (H, W, 4) RGBA uint8. reuse_px: the parts already
        tessellated (and their contours sampled) for this finer scale keep those (a draft frame, on
        the full frame's parts that a stroke did not move); the others are made for the camera's."""
        if mode not in MODES:
            raise ValueError(f"--mode: unknown mode {mode!r}; choose one of {', '.join(MODES)}")
        if mode == "lines":
            return self.render_lines(model, camera, transparent=transparent, reuse_px=reuse_px).image
        meshes = self.meshes(model, camera.scale, reuse_px)
        background = None if transparent else (1, 1, 1, 1)
        if mode == "mask":
            return self.renderer.render_mask(meshes, camera)
        if mode == "shaded":
            return self.renderer.render_shaded(meshes, camera, part_colors(model.parts), background=background)
        # toon: flat tones under the lines mode's drawing, so that both modes draw the same lines;
        # one pass gives the tones and the drawing's hidden-line buffers
        return self.render_lines(model, camera, reuse_px=reuse_px, fill=(TOON_COLOR, background)).image

    def render_lines(self, model, camera: ViewCamera, style: LineStyle | None = None,
                     transparent: bool = False, reuse_px: float | None = None,
                     fill: tuple | None = None) -> LineDrawing:
        """The line drawing (image and visible contour strokes) of the model in `camera`
        (reuse_px: as render's; fill: draw_lines')."""
        return draw_lines(self.renderer, model, self.meshes(model, camera.scale, reuse_px), camera,
                          style or self.line_style, None if transparent else (1, 1, 1, 1),
                          self.contour_cache, reuse_px, fill)


def contact_sheet(tiles: list[tuple[str, np.ndarray, bool]], columns: int = 4, tile_px: int = 256) -> np.ndarray:
    """A labelled grid (H, W, 3) RGB of (label, RGBA or gray image, is_input_angle) tiles.

    Input angles are framed in blue and marked "input", so layout staff see which views were drawn.
    """
    rows = -(-len(tiles) // columns)
    label_h = 28
    sheet = np.full((rows * (tile_px + label_h), columns * tile_px, 3), 255, np.uint8)
    for i, (label, img, is_input) in enumerate(tiles):
        if img.ndim == 2:
            img = np.dstack([img] * 3 + [np.full_like(img, 255)])
        rgb = img[..., :3].astype(np.float32)
        alpha = img[..., 3:4].astype(np.float32) / 255.0
        over_white = (rgb * alpha + 255.0 * (1 - alpha)).astype(np.uint8)
        h, w = over_white.shape[:2]
        k = tile_px / max(h, w)
        small = cv2.resize(over_white, (max(1, round(w * k)), max(1, round(h * k))), interpolation=cv2.INTER_AREA)
        r, c = divmod(i, columns)
        y0, x0 = r * (tile_px + label_h), c * tile_px
        oy, ox = (tile_px - small.shape[0]) // 2, (tile_px - small.shape[1]) // 2
        sheet[y0 + oy:y0 + oy + small.shape[0], x0 + ox:x0 + ox + small.shape[1]] = small
        text = f"{label}  input" if is_input else label
        cv2.putText(sheet, text, (x0 + 8, y0 + tile_px + 20), cv2.FONT_HERSHEY_SIMPLEX, 0.55,
                    (30, 90, 200) if is_input else (40, 40, 40), 1, cv2.LINE_AA)
        if is_input:
            cv2.rectangle(sheet, (x0 + 1, y0 + 1), (x0 + tile_px - 2, y0 + tile_px - 2), (30, 90, 200), 2)
    return sheet
