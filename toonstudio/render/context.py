"""The one place that creates OpenGL contexts.

A context belongs to the thread that created it: make it current, render and
release it from that thread only (Renderer enforces this). Create one Renderer
per thread if you need rendering in several threads.
"""
from __future__ import annotations

import moderngl

INSTALL_HINT = "install Mesa EGL/GL on Debian: apt-get install libegl1 libgl1-mesa-dri"


class RenderUnavailable(RuntimeError):
    """No usable OpenGL 3.3+ context could be created."""


def create_context(require: int = 330) -> moderngl.Context:
    """Headless GL context: EGL first (works without a display), else the platform default."""
    errors = []
    for kwargs in ({"backend": "egl"}, {}):
        try:
            return moderngl.create_standalone_context(require=require, **kwargs)
        except Exception as exc:  # glcontext raises plain Exceptions
            errors.append(f"{kwargs.get('backend', 'default')}: {exc}".replace("\n", " "))
    raise RenderUnavailable(f"no OpenGL {require // 100}.{require % 100 // 10} context "
                            f"({'; '.join(errors)}); {INSTALL_HINT}")
