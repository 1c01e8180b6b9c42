"""Offscreen OpenGL renderer for triangle meshes in project view frames.

All images are numpy arrays with row 0 at the top, as in the drawings.
"""
from __future__ import annotations

import contextlib
import threading
import weakref

import cv2
import moderngl

import numpy as np

from toonstudio.core.model import part_color

from .camera import ViewCamera
from .context import create_context
from .mesh import Mesh, bounding_sphere

#: Key light direction in view space (right, up, toward viewer): upper left, in front.
LIGHT_VIEW = np.array([-0.45, 0.55, 0.70]) / np.linalg.norm([-0.45, 0.55, 0.70])

_VERTEX = """
#version 330
uniform mat4 mvp;
uniform mat3 to_view;          // world -> view space (right, up, toward viewer)
uniform vec3 view_dir;         // world, unit: view depth = view_dir . p (as _GEOMETRY_VERTEX's)
in vec3 in_pos;
in vec3 in_normal;
out vec3 v_pos;
out vec3 v_normal;
out float v_depth;
void main() {
    gl_Position = mvp * vec4(in_pos, 1.0);
    v_pos = to_view * in_pos;
    v_normal = to_view * in_normal;
    v_depth = dot(view_dir, in_pos);
}
"""

_FRAGMENT = """
#version 330
uniform vec3 light;            // view space, unit, toward the light
uniform vec4 color;
uniform int part_id;
uniform int tones;             // 0: smooth Lambert + ambient + rim; 2 or 3: flat toon tones
uniform bool tone_aa;          // tones' edges anti-aliased in the shader (a pass of one sample a pixel)
uniform bool two_sided;        // false for closed, outward-wound meshes drawn with culling (lit_normals)
in vec3 v_pos;
in vec3 v_normal;
in float v_depth;
layout(location = 0) out vec4 f_color;
layout(location = 1) out vec2 f_geometry;    // view depth (world units), part id + 1: as _GEOMETRY_FRAGMENT's
void main() {
    vec3 n = normalize(v_normal);
    if (two_sided) {
        // Double-sided and winding-independent: flip the given normal if it points away
        // from the viewer relative to the triangle's own plane (robust at silhouettes).
        vec3 g = cross(dFdx(v_pos), dFdy(v_pos));
        if (g.z < 0.0) g = -g;
        if (dot(n, g) < 0.0) n = -n;
    }
    float lambert = max(dot(n, light), 0.0);
    vec3 rgb;
    if (tones == 0) {
        float rim = pow(1.0 - clamp(n.z, 0.0, 1.0), 3.0);
        rgb = color.rgb * (0.35 + 0.65 * lambert) + 0.25 * rim;
    } else {
        // flat tones (shadow below 0.3, highlight above 0.93); with tone_aa each edge is
        // anti-aliased over the pixel it crosses (fwidth: lambert's change to the next pixel)
        float px = tone_aa ? max(fwidth(lambert), 1e-6) : 1e-6;
        rgb = mix(color.rgb * 0.6, color.rgb, clamp(0.5 + (lambert - 0.3) / px, 0.0, 1.0));
        if (tones >= 3)
            rgb = mix(rgb, mix(color.rgb, vec3(1.0), 0.4), clamp(0.5 + (lambert - 0.93) / px, 0.0, 1.0));
    }
    f_color = vec4(clamp(rgb, 0.0, 1.0), color.a);
    f_geometry = vec2(v_depth, float(part_id + 1));
}
"""

_GOURAUD_VERTEX = """
#version 330
uniform mat4 mvp;
uniform mat3 to_view;
uniform vec3 light;
uniform vec4 color;
in vec3 in_pos;
in vec3 in_normal;
out vec3 v_rgb;
void main() {
    // the shaded colour pass for closed, outward-wound meshes (lit_normals): the same Lambert,
    // ambient and rim terms per vertex (the meshes' chords are a few pixels, and supersampling
    // averages four samples per pixel), so the fragment stage only writes a colour
    gl_Position = mvp * vec4(in_pos, 1.0);
    vec3 n = normalize(to_view * in_normal);         // Mesh.lit_normals: on their faces' side
    float lambert = max(dot(n, light), 0.0);
    float rim = pow(1.0 - clamp(n.z, 0.0, 1.0), 3.0);
    v_rgb = clamp(color.rgb * (0.35 + 0.65 * lambert) + 0.25 * rim, 0.0, 1.0);
}
"""

_GOURAUD_FRAGMENT = """
#version 330
uniform vec4 color;
in vec3 v_rgb;
out vec4 f_color;
void main() { f_color = vec4(v_rgb, color.a); }
"""

_TOON_VERTEX = """
#version 330
uniform mat4 mvp;
uniform mat3 to_view;
uniform vec3 view_dir;
uniform vec3 light;
in vec3 in_pos;
in vec3 in_normal;
out float v_lambert;
out float v_depth;
void main() {
    // the toon tones of closed, outward-wound meshes (lit_normals): n . l per vertex, thresholded
    // per pixel. The chords stay within MESH_TOL_PX of the surface, so n . l is off its per-pixel
    // value by about theta^2 / 8 for a chord turning by theta, and a tone edge moves by a fraction
    // of a pixel; the fragment stage interpolates two values instead of a normal and a position
    // (the G-buffer pass at 1280x720 for spot: 26 -> 19 ms)
    gl_Position = mvp * vec4(in_pos, 1.0);
    v_lambert = dot(normalize(to_view * in_normal), light);
    v_depth = dot(view_dir, in_pos);
}
"""

_TOON_FRAGMENT = """
#version 330
uniform vec4 color;
uniform int part_id;
uniform int tones;             // 2 or 3, as _FRAGMENT's
uniform bool tone_aa;
in float v_lambert;
in float v_depth;
layout(location = 0) out vec4 f_color;
layout(location = 1) out vec2 f_geometry;
void main() {
    float lambert = max(v_lambert, 0.0);
    float px = tone_aa ? max(fwidth(lambert), 1e-6) : 1e-6;
    vec3 rgb = mix(color.rgb * 0.6, color.rgb, clamp(0.5 + (lambert - 0.3) / px, 0.0, 1.0));
    if (tones >= 3)
        rgb = mix(rgb, mix(color.rgb, vec3(1.0), 0.4), clamp(0.5 + (lambert - 0.93) / px, 0.0, 1.0));
    f_color = vec4(clamp(rgb, 0.0, 1.0), color.a);
    f_geometry = vec2(v_depth, float(part_id + 1));
}
"""

_MASK_VERTEX = """
#version 330
uniform mat4 mvp;
in vec3 in_pos;
void main() { gl_Position = mvp * vec4(in_pos, 1.0); }
"""

_MASK_FRAGMENT = """
#version 330
out float f_mask;
void main() { f_mask = 1.0; }
"""


_GEOMETRY_VERTEX = """
#version 330
uniform mat4 mvp;
uniform vec3 view_dir;         // world, unit: view depth = view_dir . p
in vec3 in_pos;
out float v_depth;
void main() {
    gl_Position = mvp * vec4(in_pos, 1.0);
    v_depth = dot(view_dir, in_pos);
}
"""

_GEOMETRY_FRAGMENT = """
#version 330
uniform int part_id;
in float v_depth;
out vec2 f_geometry;           // view depth (world units), part id + 1
void main() { f_geometry = vec2(v_depth, float(part_id + 1)); }
"""


_STROKE_VERTEX = """
#version 330
uniform vec2 size;             // framebuffer width, height (pixels)
uniform float reach;           // half width + 1 px of feather: how far a quad extends
in vec4 in_seg;                // per instance: a (column, row), b (column, row), image pixels
flat out vec2 v_a;
flat out vec2 v_b;
void main() {
    // image (column, row) -> window (x, y up)
    vec2 a = vec2(in_seg.x, size.y - in_seg.y), b = vec2(in_seg.z, size.y - in_seg.w);
    vec2 t = b - a;
    float len = length(t);
    t = len > 1e-6 ? t / len : vec2(1.0, 0.0);
    vec2 n = vec2(-t.y, t.x);
    int i = gl_VertexID;       // triangle strip: (a - t) +- n, (b + t) +- n
    vec2 p = ((i & 2) == 0 ? a - reach * t : b + reach * t) + ((i & 1) == 0 ? -reach : reach) * n;
    v_a = a;
    v_b = b;
    gl_Position = vec4(2.0 * p / size - 1.0, 0.0, 1.0);
}
"""

_STROKE_FRAGMENT = """
#version 330
uniform float half_width;
flat in vec2 v_a;
flat in vec2 v_b;
out float f_ink;
void main() {
    // coverage of a round-capped stroke (a capsule): distance from the pixel centre to the segment
    vec2 p = gl_FragCoord.xy, t = v_b - v_a;
    float h = clamp(dot(p - v_a, t) / max(dot(t, t), 1e-12), 0.0, 1.0);
    float d = length(p - v_a - h * t);
    f_ink = clamp(half_width + 0.5 - d, 0.0, 1.0);
}
"""


#: render_shaded's supersampled framebuffer is the figure's rectangle rounded up to this many pixels
SSAA_TILE_PX = 256


def light_direction(camera: ViewCamera) -> np.ndarray:
    """(3,) world-space unit vector toward the key light used for `camera`."""
    b = camera.basis
    return LIGHT_VIEW[0] * b[0] + LIGHT_VIEW[1] * b[1] - LIGHT_VIEW[2] * b[2]


def _screen_box(meshes, camera: ViewCamera, margin: float, align: int = 1):
    """(x0, y0, x1, y1) ints: the pixel rectangle (columns x0..x1-1, rows y0..y1-1, clipped to
    the frame) holding the meshes with triangles, each bounded by both its projected bounding
    sphere and its projected bounding box (`Mesh.box_corners`; for spot's parts at 1280x720 the
    rectangle is then 50 to 75 % of the spheres'), grown by margin px, its corner rounded down
    and far side up to multiples of align; None if no mesh has triangles."""
    live = [m for m in meshes if len(m.triangles)]
    if not live:
        return None
    c = camera.project(np.array([m.bounding_sphere[0] for m in live]))
    r = np.array([m.bounding_sphere[1] for m in live])[:, None] * camera.scale + margin
    corners = camera.project(np.concatenate([m.box_corners for m in live])).reshape(len(live), 8, 2)
    lo = np.maximum(c - r, corners.min(1) - margin).min(0)
    hi = np.minimum(c + r, corners.max(1) + margin).max(0)
    a = max(1, int(align))
    w, h = camera.width, camera.height
    x0 = int(np.clip(np.floor(lo[0] / a) * a, 0, w))
    y0 = int(np.clip(np.floor(lo[1] / a) * a, 0, h))
    x1 = int(np.clip(np.ceil(hi[0] / a) * a, x0, w))
    y1 = int(np.clip(np.ceil(hi[1] / a) * a, y0, h))
    return x0, y0, x1, y1


def _rgba(c) -> tuple[float, float, float, float]:
    c = [float(x) for x in c]
    if max(c) > 1.0:                       # 0..255 given
        c = [x / 255.0 for x in c]
    return tuple(c + [1.0] * (4 - len(c)))


def _part_colors(meshes, colors):
    """Per-mesh RGBA from None (`part_color`), a sequence, or a dict name -> colour."""
    out = []
    for i, m in enumerate(meshes):
        c = None
        if isinstance(colors, dict):
            c = colors.get(m.name)
        elif colors is not None:
            c = colors[i]
        out.append(_rgba(part_color(m.name) if c is None else c))
    return out


class Renderer:
    """Owns one GL context, its framebuffers and the uploaded mesh buffers.

    Use it only from the thread that created it (GL contexts are thread-bound).
    Mesh buffers are cached per Mesh object and freed once the Mesh is gone.
    """

    def __init__(self, ctx: moderngl.Context | None = None):
        self._owner = threading.get_ident()
        self.ctx = ctx or create_context()
        self.info = dict(self.ctx.info)
        self.max_samples = self.ctx.max_samples
        with self.ctx:
            self._prog = self.ctx.program(vertex_shader=_VERTEX, fragment_shader=_FRAGMENT)
            self._mask_prog = self.ctx.program(vertex_shader=_MASK_VERTEX, fragment_shader=_MASK_FRAGMENT)
            self._geo_prog = self.ctx.program(vertex_shader=_GEOMETRY_VERTEX, fragment_shader=_GEOMETRY_FRAGMENT)
            self._stroke_prog = self.ctx.program(vertex_shader=_STROKE_VERTEX, fragment_shader=_STROKE_FRAGMENT)
            self._gouraud_prog = self.ctx.program(vertex_shader=_GOURAUD_VERTEX, fragment_shader=_GOURAUD_FRAGMENT)
            self._toon_prog = self.ctx.program(vertex_shader=_TOON_VERTEX, fragment_shader=_TOON_FRAGMENT)
        #: how render_shaded anti-aliases with 4 samples: "ssaa" (2x2 supersampling) on llvmpipe,
        #: whose MSAA triangle setup costs twice the single-sampled one, else "msaa"
        self.aa_method = "ssaa" if "llvmpipe" in self.info.get("GL_RENDERER", "").lower() else "msaa"
        self._meshes: dict[int, tuple] = {}     # id(mesh) -> (weakref, buffers, {prog: vao})
        self._fbos: dict[str, tuple] = {}       # kind -> (key, framebuffer)

    # ---- housekeeping -------------------------------------------------------------------
    def _check_thread(self):
        if threading.get_ident() != self._owner:
            raise RuntimeError("Renderer used from a thread other than the one that created it; "
                               "GL contexts are bound to their creating thread: create one Renderer per thread")
        if self.ctx is None:
            raise RuntimeError("Renderer is closed")

    def close(self):
        """Release all GL objects and the context (owner thread only)."""
        if self.ctx is None:
            return
        self._check_thread()
        with self.ctx:
            for _, bufs, vaos in self._meshes.values():
                for o in (*vaos.values(), *bufs):
                    o.release()
            for _, fbo in self._fbos.values():
                self._release_fbo(fbo)
        self._meshes, self._fbos = {}, {}
        self.ctx.release()
        self.ctx = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    @staticmethod
    def _release_fbo(fbo):
        for a in (*fbo.color_attachments, fbo.depth_attachment):
            if a is not None:
                a.release()
        fbo.release()

    def _vao(self, mesh: Mesh, prog) -> moderngl.VertexArray:
        for key in [k for k, (ref, _, _) in self._meshes.items() if ref() is None]:
            _, bufs, vaos = self._meshes.pop(key)
            for o in (*vaos.values(), *bufs):
                o.release()
        entry = self._meshes.get(id(mesh))
        if entry is None or entry[0]() is not mesh:
            bufs = [self.ctx.buffer(mesh.vertices), self.ctx.buffer(mesh.triangles)]
            entry = self._meshes[id(mesh)] = (weakref.ref(mesh), bufs, {})
        _, bufs, vaos = entry
        if prog.glo not in vaos:
            content = [(bufs[0], "3f", "in_pos")]
            if prog in (self._prog, self._gouraud_prog, self._toon_prog):     # lit: the normals too
                if len(bufs) == 2:            # uploaded (and computed, see Mesh) when first lit; a
                    # closed, outward-wound mesh is lit one-sided, its normals on their faces' side
                    bufs.append(self.ctx.buffer(mesh.lit_normals if mesh.closed_outward else mesh.normals))
                content.append((bufs[2], "3f", "in_normal"))
            vaos[prog.glo] = self.ctx.vertex_array(prog, content, bufs[1], index_element_size=4)
        return vaos[prog.glo]

    def _fbo(self, kind: str, w: int, h: int, samples: int = 0) -> moderngl.Framebuffer:
        key = (w, h, samples)
        if kind in self._fbos and self._fbos[kind][0] == key:
            return self._fbos[kind][1]
        if kind in self._fbos:
            self._release_fbo(self._fbos.pop(kind)[1])
        rb = self.ctx.renderbuffer
        if kind in ("mask", "ink"):
            fbo = self.ctx.framebuffer([rb((w, h), 1)])
        elif kind == "geometry":      # view depth, part id + 1 (float32: ids are exact below 2^24)
            fbo = self.ctx.framebuffer([rb((w, h), 2, dtype="f4")], self.ctx.depth_renderbuffer((w, h)))
        elif kind in ("msaa", "color", "ssaa"):     # "ssaa": 2x the frame, box-filtered on the CPU
            fbo = self.ctx.framebuffer([rb((w, h), 4, samples=samples)],
                                       self.ctx.depth_renderbuffer((w, h), samples=samples))
        else:  # "gbuffer" textures: colour; geometry (view depth, part id + 1) as "geometry"'s
            tex = [self.ctx.texture((w, h), c, dtype=d) for c, d in ((4, "f1"), (2, "f4"))]
            for t in tex:
                t.filter = (moderngl.NEAREST, moderngl.NEAREST)
            fbo = self.ctx.framebuffer(tex, self.ctx.depth_renderbuffer((w, h)))
        self._fbos[kind] = (key, fbo)
        return fbo

    @staticmethod
    def _read(fbo, attachment, components, dtype, np_dtype) -> np.ndarray:
        w, h = fbo.size
        raw = fbo.read(components=components, attachment=attachment, dtype=dtype)
        a = np.frombuffer(raw, np_dtype).reshape(h, w, components)[::-1]   # GL row 0 is the bottom
        return np.array(a[..., 0] if components == 1 else a)               # writable copy

    def _draw(self, fbo, meshes, camera, colors, background, tones, colour_only=False, fill_only=(),
              tone_aa=False):
        """Draw meshes into fbo, its colour cleared to RGBA background (a G-buffer's geometry to
        zeros: part id 0 = background). colour_only: fbo has one colour attachment, so closed
        outward-wound meshes may be lit per vertex. fill_only: meshes drawn after the
        others into the colour only (colors covers both), not into the G-buffer's geometry.
        tone_aa: the tones' edges anti-aliased by the shader."""
        meshes, fill_only = list(meshes), list(fill_only)
        mvp = camera.mvp(camera.depth_range(*bounding_sphere(meshes + fill_only)))
        b = camera.basis
        to_view = np.stack([b[0], b[1], -b[2]])
        fbo.use()
        self.ctx.enable(moderngl.DEPTH_TEST)
        self.ctx.disable(moderngl.BLEND)
        on, off = (True,) * 4, (False,) * 4
        gbuffer = len(fbo.color_attachments) > 1
        if gbuffer:                                    # fbo.clear writes one value to every attachment
            fbo.color_mask = (off, on)
            fbo.clear(0.0, 0.0, 0.0, 0.0)
            fbo.color_mask = (on, off)
        fbo.clear(*background, depth=1.0)
        if gbuffer:
            fbo.color_mask = (on, on)
        p = self._prog
        p["mvp"].write(mvp.T.astype("f4").tobytes())
        p["to_view"].write(to_view.T.astype("f4").tobytes())
        p["view_dir"].value = tuple(float(x) for x in camera.view_direction)
        p["light"].value = tuple(LIGHT_VIEW)
        p["tones"].value = tones
        p["tone_aa"].value = tone_aa
        fast = (colour_only and tones == 0) or tones > 0     # closed meshes: per vertex
        if fast:
            q = self._gouraud_prog if tones == 0 else self._toon_prog
            q["mvp"].write(mvp.T.astype("f4").tobytes())
            q["to_view"].write(to_view.T.astype("f4").tobytes())
            q["light"].value = tuple(LIGHT_VIEW)
            if tones > 0:
                q["view_dir"].value = tuple(float(x) for x in camera.view_direction)
                q["tones"].value, q["tone_aa"].value = tones, tone_aa
        for i, (m, c) in enumerate(zip(meshes + fill_only, _part_colors(meshes + fill_only, colors))):
            if i == len(meshes) and gbuffer:
                fbo.color_mask = (on, off)
            if len(m.triangles) == 0:
                continue
            # culling hidden back faces halves llvmpipe's (expensive, MSAA) triangle setup; the
            # front faces of a closed outward mesh, lit with its lit_normals, need no per-pixel flip
            one_sided = m.closed_outward
            (self.ctx.enable if one_sided else self.ctx.disable)(moderngl.CULL_FACE)
            if fast and one_sided:
                q["color"].value = c
                if tones > 0:
                    q["part_id"].value = i
                self._vao(m, q).render(moderngl.TRIANGLES)
                continue
            p["color"].value, p["part_id"].value = c, i
            p["two_sided"].value = not one_sided
            self._vao(m, p).render(moderngl.TRIANGLES)
        if gbuffer:
            fbo.color_mask = (on, on)

    def _supersampled(self, meshes, camera, colors, bg, tones) -> np.ndarray:
        """render_shaded's 2x2 supersampled frame (H, W, 4) uint8 (inside `with self.ctx`): drawn
        at twice the size and box-filtered (the mean of each 2x2 block). Only the rectangle of the
        meshes' projected bounds is drawn, read back and filtered (about a third of a 1280x720
        frame of spot); the rest of the frame is the background. It is drawn into a framebuffer
        of its own size (rounded up to SSAA_TILE_PX, so a turntable reuses it), through a viewport
        offset to put it there, and cleared whole: llvmpipe clears a scissored rectangle pixel by
        pixel (9 ms for 1264 x 1120 against 2.8 ms for a framebuffer of that size, issue 19.5).
        The filter runs on the CPU (`cv2.resize`, INTER_AREA: 1.5 ms for spot's rectangle at
        1280x720, and the 2x readback 1.8 ms); a fullscreen LINEAR-fetch pass on llvmpipe took
        7 to 20 ms plus its readback."""
        w, h = camera.width, camera.height
        x0, y0, x1, y1 = _screen_box(meshes, camera, 2) or (0, 0, 0, 0)
        image = _filled(h, w, bg)
        bw, bh = 2 * (x1 - x0), 2 * (y1 - y0)
        if bw == 0 or bh == 0:
            return image
        t = SSAA_TILE_PX
        big = self._fbo("ssaa", -(-bw // t) * t, -(-bh // t) * t)
        # the frame's GL rectangle (2 x0, 2 (h - y1)) .. is the framebuffer's (0, 0) ..
        big.viewport = (-2 * x0, -2 * (h - y1), 2 * w, 2 * h)
        try:
            self._draw(big, meshes, camera, colors, bg, tones=tones, colour_only=True)
        finally:
            big.viewport = (0, 0, *big.size)
        fh = big.size[1]
        samples = _read_box(big, 0, (0, fh - bh, bw, fh), 4, "f1", np.uint8)
        image[y0:y1, x0:x1] = cv2.resize(samples, (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA)
        return image

    # ---- public API -------------------------------------------------------------------------
    def render_mask(self, meshes, camera: ViewCamera) -> np.ndarray:
        """(H,W) uint8 silhouette: 255 iff the pixel centre is covered by a triangle (no MSAA)."""
        self._check_thread()
        with self.ctx:
            fbo = self._fbo("mask", camera.width, camera.height)
            fbo.use()
            self.ctx.disable(moderngl.DEPTH_TEST | moderngl.CULL_FACE | moderngl.BLEND)
            fbo.clear(0.0, 0.0, 0.0, 0.0)
            meshes = [m for m in meshes if len(m.triangles)]
            mvp = camera.mvp(camera.depth_range(*bounding_sphere(meshes)))
            self._mask_prog["mvp"].write(mvp.T.astype("f4").tobytes())
            for m in meshes:
                self._vao(m, self._mask_prog).render(moderngl.TRIANGLES)   # no culling: any winding
            return self._read(fbo, 0, 1, "f1", np.uint8)

    def render_strokes(self, segments, width: int, height: int, line_width: float = 2.0) -> np.ndarray:
        """Anti-aliased round-capped strokes -> (H, W) uint8 ink coverage (255 = full).

        segments (S, 4) float: a column, a row, b column, b row in continuous image pixels
        (a = b gives a round dot). Each segment is drawn as one instanced quad whose fragments
        take the coverage clamp(line_width / 2 + 0.5 - distance to the segment, 0, 1), merged
        with MAX blending: exact stroke widths (any float), round joins and caps, no
        supersampling needed.
        """
        self._check_thread()
        seg = np.ascontiguousarray(np.asarray(segments, dtype=np.float32).reshape(-1, 4))
        w, h = int(width), int(height)
        box = stroke_box(seg, line_width, w, h)   # the strokes' rectangle: only it is cleared, drawn and read
        with self.ctx, _scissor(self._fbo("ink", w, h), box) as fbo:
            fbo.use()
            fbo.clear(0.0, 0.0, 0.0, 0.0)
            if len(seg):
                self.ctx.disable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
                self.ctx.enable(moderngl.BLEND)
                self.ctx.blend_equation = moderngl.MAX
                self.ctx.blend_func = moderngl.ONE, moderngl.ONE
                p = self._stroke_prog
                p["size"].value = (float(width), float(height))
                p["half_width"].value = float(line_width) / 2
                p["reach"].value = float(line_width) / 2 + 1.0
                buf = self.ctx.buffer(seg.tobytes())
                try:
                    vao = self.ctx.vertex_array(p, [(buf, "4f/i", "in_seg")])
                    vao.render(moderngl.TRIANGLE_STRIP, vertices=4, instances=len(seg))
                    vao.release()
                finally:
                    buf.release()
                    self.ctx.blend_equation = moderngl.FUNC_ADD
                    self.ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
                    self.ctx.disable(moderngl.BLEND)
            ink = np.zeros((h, w), np.uint8)
            ink[box[1]:box[3], box[0]:box[2]] = _read_box(fbo, 0, box, 1, "f1", np.uint8)[..., 0]
            return ink

    def render_geometry(self, meshes, camera: ViewCamera, crop: bool = False, align: int = 1):
        """Part IDs and view depth at pixel centres, without shading: what hidden-line tests need.

        Returns (ids (H,W) int32 mesh index, -1 = background; depth (H,W) float32 view depth in
        world units, inf = background). One single-sampled pass into a two-channel float target
        (8 bytes a pixel to read back, half of render_shaded's G-buffer, and no colour).
        With crop=True only the rectangle holding the meshes' projected bounding spheres is read
        back (its corner rounded down and its size up to multiples of `align`), and the result
        is (ids, depth, (x0, y0)): the arrays cover image columns x0.. and rows y0.. .
        """
        self._check_thread()
        meshes = list(meshes)
        w, h = camera.width, camera.height
        x0, y0, x1, y1 = 0, 0, w, h
        live = [m for m in meshes if len(m.triangles)]
        if crop and live:
            x0, y0, x1, y1 = _screen_box(live, camera, 2, align)
        with self.ctx, _scissor(self._fbo("geometry", w, h), (x0, y0, x1, y1)) as fbo:
            fbo.use()                                 # only the rectangle read back is cleared and drawn
            self.ctx.enable(moderngl.DEPTH_TEST)
            self.ctx.disable(moderngl.BLEND)
            fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
            if live:
                mvp = camera.mvp(camera.depth_range(*bounding_sphere(live)))
                p = self._geo_prog
                p["mvp"].write(mvp.T.astype("f4").tobytes())
                p["view_dir"].value = tuple(float(x) for x in camera.view_direction)
                for i, m in enumerate(meshes):
                    if len(m.triangles) == 0:
                        continue
                    p["part_id"].value = i
                    (self.ctx.enable if m.closed_outward else self.ctx.disable)(moderngl.CULL_FACE)
                    self._vao(m, p).render(moderngl.TRIANGLES)
            ids, depth = _ids_and_depth(_read_box(fbo, 0, (x0, y0, x1, y1), 2, "f4", np.float32))
        return (ids, depth, (x0, y0)) if crop else (ids, depth)

    def render_toon(self, meshes, camera: ViewCamera, color, k: int = 1, background=(1, 1, 1, 1),
                    fill_only=(), align: int = 1):
        """Flat toon tones (render_shaded's tones=3, in one colour) and the hidden-line buffers of
        one pass: the toon mode's fill and its line drawing's part IDs and depth (issue 19.5).

        camera: k times the output's pixels. meshes are drawn into the IDs, depth and tones,
        fill_only (hull fragments, which the line drawing leaves out) into the tones only.
        Returns (image (H/k, W/k, 4) uint8 straight alpha, each pixel the mean of its k x k
        samples (with k = 1 the shader anti-aliases the tones' edges instead); ids, depth, origin: `render_geometry(meshes, camera, crop=True, align=align)`'s,
        the same values when fill_only is empty).
        """
        self._check_thread()
        meshes, fill_only = list(meshes), list(fill_only)
        w, h = camera.width, camera.height
        bg = (0.0, 0.0, 0.0, 0.0) if background is None else _rgba(background)
        live = [m for m in meshes if len(m.triangles)]
        box = _screen_box(live, camera, 2, align) if live else (0, 0, w, h)
        fill_box = _screen_box(live + [m for m in fill_only if len(m.triangles)], camera, 2, k) or (0, 0, 0, 0)
        with self.ctx, _scissor(self._fbo("gbuffer", w, h), _union(box, fill_box)) as g:
            self._draw(g, meshes, camera, [color] * (len(meshes) + len(fill_only)), bg, tones=3,
                       fill_only=fill_only, tone_aa=k == 1)
            ids, depth = _ids_and_depth(_read_box(g, 1, box, 2, "f4", np.float32))
            tones = _read_box(g, 0, fill_box, 4, "f1", np.uint8)
        image = _filled(h // k, w // k, bg)
        x0, y0, x1, y1 = (c // k for c in fill_box)
        if x1 > x0 and y1 > y0:
            image[y0:y1, x0:x1] = tones if k == 1 else cv2.resize(tones, (x1 - x0, y1 - y0),
                                                                   interpolation=cv2.INTER_AREA)
        if background is None and k > 1:
            image = _unpremultiply(image)
        return image, ids, depth, box[:2]

    def render_shaded(self, meshes, camera: ViewCamera, colors=None, background=(1, 1, 1, 1), msaa=4,
                      return_part_ids=False, return_depth=False, tones=0):
        """Lambert + ambient + rim shading -> (H,W,4) uint8 RGBA (straight alpha).

        tones: 0 for that smooth shading, or 2 (shadow, base) or 3 (+ highlight) flat toon tones
        (the toon mode's fill; its outline is the line drawing, `ModelRenderer`).
        colors: None (PALETTE), per-mesh sequence or {mesh.name: colour}; RGB(A) in 0..1 or 0..255.
        background: RGBA, or None for transparent. msaa: samples per pixel (0 = off, clamped to
        max_samples); with 4 or more, `aa_method` "ssaa" draws at 2x2 the size and box-filters
        (4 samples, also shaded per sample: on llvmpipe this costs less than 4x MSAA, whose
        triangle setup is per sample), "msaa" uses a multisampled framebuffer. Anti-aliased
        frames light closed, outward-wound meshes per vertex (Gouraud: the model's
        chords are a few pixels), the rest and msaa=0 frames per pixel.
        return_part_ids adds (H,W) int32 mesh index (-1 = background); return_depth adds (H,W)
        float32 view depth in world units (inf = background); both sampled at pixel centres (by
        `render_geometry` after an anti-aliased frame, from the same G-buffer pass with msaa=0).
        Returns the image, or a tuple (image, [part_ids], [depth]) when extras are requested.
        """
        self._check_thread()
        if tones not in (0, 2, 3):
            raise ValueError("tones must be 0, 2 or 3")
        w, h = camera.width, camera.height
        bg = (0.0, 0.0, 0.0, 0.0) if background is None else _rgba(background)
        samples = min(int(msaa), self.max_samples)
        extras = return_part_ids or return_depth
        with self.ctx:
            if samples > 1 or not extras:
                color = self._fbo("color", w, h)
                if samples >= 4 and self.aa_method == "ssaa":   # 2x2 supersampling, box filter
                    image = self._supersampled(meshes, camera, colors, bg, tones)
                else:
                    target = self._fbo("msaa", w, h, samples) if samples > 1 else color
                    # anti-aliased frames light closed meshes per vertex; msaa=0 stays per pixel
                    self._draw(target, meshes, camera, colors, bg, tones=tones, colour_only=samples > 1)
                    if target is not color:
                        self.ctx.copy_framebuffer(color, target)     # MSAA resolve
                    image = self._read(color, 0, 4, "f1", np.uint8)
            if extras and samples <= 1:          # one G-buffer pass gives colour and geometry
                g = self._fbo("gbuffer", w, h)
                self._draw(g, meshes, camera, colors, bg, tones=tones)
                ids, depth = _ids_and_depth(self._read(g, 1, 2, "f4", np.float32))
                image = self._read(g, 0, 4, "f1", np.uint8)
        if extras and samples > 1:               # after an anti-aliased colour pass: ids + depth only
            ids, depth = self.render_geometry(meshes, camera)
        if background is None:
            image = _unpremultiply(image)
        if not extras:
            return image
        out = [image]
        if return_part_ids:
            out.append(ids)
        if return_depth:
            out.append(depth)
        return tuple(out)


def stroke_box(segments, line_width: float, width: int, height: int) -> tuple[int, int, int, int]:
    """(x0, y0, x1, y1): the pixel rectangle `Renderer.render_strokes` draws segments (S, 4) into,
    clipped to the frame (width, height); ink is 0 outside it. (0, 0, 0, 0) for no segments."""
    seg = np.asarray(segments, dtype=np.float32).reshape(-1, 4)
    if not len(seg):
        return 0, 0, 0, 0
    ends, reach = seg.reshape(-1, 2), float(line_width) / 2 + 2.0
    lo, hi = np.floor(ends.min(0) - reach), np.ceil(ends.max(0) + reach)
    w, h = int(width), int(height)
    return (int(np.clip(lo[0], 0, w)), int(np.clip(lo[1], 0, h)), int(np.clip(hi[0], 0, w)),
            int(np.clip(hi[1], 0, h)))


@contextlib.contextmanager
def _scissor(fbo, box):
    """Within the block, fbo's clears and draws touch only the image rectangle box (x0, y0, x1,
    y1) (rows from the top, as the images'; GL's scissor counts them from the bottom)."""
    x0, y0, x1, y1 = box
    fbo.scissor = (x0, fbo.size[1] - y1, x1 - x0, y1 - y0)
    try:
        yield fbo
    finally:
        fbo.scissor = None


def _filled(h: int, w: int, rgba) -> np.ndarray:
    """(h, w, 4) uint8, every pixel the colour rgba (0..1), filled as one uint32 a pixel (numpy's
    broadcast of a 4-vector into an image takes four times as long: 6.6 against 1.8 ms at 1280x720)."""
    pixel = np.round(np.asarray(rgba, float) * 255).astype(np.uint8)
    return np.full((h, w), pixel.view(np.uint32)[0], np.uint32).view(np.uint8).reshape(h, w, 4)


def _union(a, b):
    """The smallest rectangle (x0, y0, x1, y1) holding rectangles a and b."""
    return min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3])


def _read_box(fbo, attachment, box, components, dtype, np_dtype) -> np.ndarray:
    """(y1 - y0, x1 - x0, components) of an attachment over the image rectangle box (x0, y0, x1,
    y1), row 0 at the top."""
    x0, y0, x1, y1 = box
    if x1 <= x0 or y1 <= y0:
        return np.zeros((max(y1 - y0, 0), max(x1 - x0, 0), components), np_dtype)
    raw = fbo.read(viewport=(x0, fbo.size[1] - y1, x1 - x0, y1 - y0), components=components,
                   attachment=attachment, dtype=dtype)
    return np.frombuffer(raw, np_dtype).reshape(y1 - y0, x1 - x0, components)[::-1]


def _ids_and_depth(geometry: np.ndarray):
    """(ids int32, -1 = background; depth float32, inf = background) of a geometry attachment's
    (H, W, 2) (view depth, part id + 1)."""
    ids = geometry[..., 1].astype(np.int32) - 1
    return ids, np.where(ids < 0, np.float32(np.inf), geometry[..., 0])


def _unpremultiply(image: np.ndarray) -> np.ndarray:
    """MSAA-resolved RGBA on a transparent background is premultiplied; make it straight alpha."""
    a = image[..., 3:4].astype(np.float32)
    rgb = np.where(a > 0, image[..., :3] * (255.0 / np.maximum(a, 1)), 0)
    return np.concatenate([np.clip(rgb + 0.5, 0, 255).astype(np.uint8), image[..., 3:4]], -1)
