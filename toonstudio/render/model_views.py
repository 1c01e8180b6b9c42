"""Rendering a reconstructed model in the frame of one of its views: the CLI's and the GUI's renderer."""
from __future__ import annotations

import cv2
import numpy as np

from toonstudio.core.mesh import model_meshes
from toonstudio.render.camera import ViewCamera
from toonstudio.render.renderer import Renderer

MODES = ("mask", "shaded", "toon")


def angle_label(angle_deg: float) -> str:
    """File-name form of an angle: one decimal, as in mask_22.5.png."""
    return f"{float(angle_deg):.1f}"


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
    """A Renderer plus the tessellation of one model at a time. Use from one thread only."""

    def __init__(self, renderer: Renderer | None = None):
        self.renderer = renderer or Renderer()
        self._key = None
        self._meshes = []

    def meshes(self, model, px_per_unit: float):
        key = (id(model), round(px_per_unit, 3))
        if key != self._key:
            self._meshes, self._key = model_meshes(model, px_per_unit), key
        return self._meshes

    def render(self, model, camera: ViewCamera, mode: str = "shaded", transparent: bool = False) -> np.ndarray:
        """(H, W) uint8 for mode 'mask', else (H, W, 4) RGBA uint8."""
        meshes = self.meshes(model, camera.scale)
        background = None if transparent else (1, 1, 1, 1)
        if mode == "mask":
            return self.renderer.render_mask(meshes, camera)
        if mode == "shaded":
            return self.renderer.render_shaded(meshes, camera, background=background)
        if mode == "toon":
            return self.renderer.render_toon(meshes, camera, background=background)
        raise ValueError(f"--mode: unknown mode {mode!r}; choose one of {', '.join(MODES)}")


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
