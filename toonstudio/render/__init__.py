"""OpenGL rendering of triangle meshes in project view frames (headless, EGL first).

    from toonstudio.render import Renderer, ViewCamera
    r = Renderer()                                   # one per thread
    cam = ViewCamera(width, height, axis_x, baseline_y, scale, angle_deg, elevation_deg=0)
    mask = r.render_mask(meshes, cam)                # (H,W) uint8, pixel-centre coverage
    rgba = r.render_shaded(meshes, cam)              # (H,W,4) uint8, MSAA
    tones = r.render_shaded(meshes, cam, tones=3)    # (H,W,4) uint8, flat toon tones

The modes of a reconstructed model (lines, toon with its outline) are drawn by
`toonstudio.render.model_views.ModelRenderer`.
"""
from toonstudio.core.model import PALETTE

from .camera import ViewCamera
from .context import RenderUnavailable, create_context
from .images import write_png
from .mesh import Mesh
from .reference import reference_mask
from .renderer import Renderer, light_direction

__all__ = ["Mesh", "PALETTE", "Renderer", "RenderUnavailable", "ViewCamera", "create_context",
           "light_direction", "reference_mask", "write_png"]
