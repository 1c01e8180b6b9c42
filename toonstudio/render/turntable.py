"""Turntables: N frames of a model over 360 degrees, as a PNG sequence and an animated GIF or MP4.

Every frame is the same `ModelRenderer` render in one view's frame, so meshes, contour grids
and uploaded buffers are made once and reused for all the angles.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from toonstudio.core.atomic import check_replaceable, make_folder, staged_files
from toonstudio.render.images import write_png
from toonstudio.render.model_views import camera_for

VIDEO_FORMATS = ("gif", "mp4", "none")
MAX_FRAMES = 3600
#: the most bytes of RGB frames an animation may hold in memory while it is written
MAX_VIDEO_BYTES = 2 << 30
#: pixels a second a turntable renders and writes (3600 frames of 4096 x 4096 took about 85 min),
#: and the longest it may take unless asked to go over (#17.4)
PX_PER_S = 1.2e7
BUDGET_S = 600.0


def turntable_angles(n: int, start_deg: float = 0.0) -> list[float]:
    """n angles, evenly over 360 degrees from start_deg (which is the first)."""
    if int(n) != n or not 1 <= n <= MAX_FRAMES:
        raise ValueError(f"--turntable: the number of frames must be a whole number from 1 to {MAX_FRAMES}, "
                         f"got {n!r}")
    return [float(start_deg) + 360.0 * k / int(n) for k in range(int(n))]


def _rgb_over_white(image: np.ndarray) -> np.ndarray:
    if image.ndim == 2:
        return np.repeat(image[..., None], 3, axis=2)
    if image.shape[2] == 3:
        return image
    a = image[..., 3:4].astype(np.float32) / 255
    return (image[..., :3] * a + 255 * (1 - a) + 0.5).astype(np.uint8)


def write_video(path, frames: list[np.ndarray], fps: float = 12.0) -> None:
    """Write RGB (or RGBA, composited over white) frames as an animated GIF (looping) or an MP4.

    GIF goes through Pillow (imageio's plugin, one adaptive palette per frame); MP4 needs the
    imageio-ffmpeg package. Written beside the target and renamed over it.
    """
    import imageio.v3 as iio

    path = Path(path)
    check_replaceable(path)
    ext = path.suffix.lower()
    rgb = np.stack([_rgb_over_white(f) for f in frames])
    tmp = path.with_name(f".{path.stem}.tmp{ext}")
    try:
        if ext == ".gif":
            iio.imwrite(tmp, rgb, duration=int(round(1000 / fps)), loop=0)
        elif ext == ".mp4":
            try:
                import imageio_ffmpeg  # noqa: F401
            except ImportError:
                raise RuntimeError("MP4 turntables need the imageio-ffmpeg package "
                                   "(pip install imageio-ffmpeg); use --turntable-video gif") from None
            h, w = rgb.shape[1:3]
            if h % 2 or w % 2:        # H.264 wants even sizes
                rgb = np.pad(rgb, ((0, 0), (0, h % 2), (0, w % 2), (0, 0)), mode="edge")
            import imageio.v2 as iio2
            iio2.mimwrite(tmp, list(rgb), format="FFMPEG", fps=fps, codec="libx264", macro_block_size=2)
        else:
            raise ValueError(f"unsupported video format {ext!r}; use .gif or .mp4")
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def check_turntable(frames: int, width: int, height: int, video: str, budget: bool = True) -> None:
    """Raise ValueError for a turntable that cannot be made: an unknown video format, an animation
    over MAX_VIDEO_BYTES, or (budget) one estimated to take over BUDGET_S."""
    if video not in VIDEO_FORMATS:
        raise ValueError(f"--turntable-video: choose one of {', '.join(VIDEO_FORMATS)}, not {video!r}")
    need = frames * width * height * 3
    if video != "none" and need > MAX_VIDEO_BYTES:
        raise ValueError(f"--turntable: {frames} frames of {width}x{height} need "
                         f"{need / 2 ** 30:.1f} GB for the {video} (at most {MAX_VIDEO_BYTES / 2 ** 30:g}); "
                         "use fewer frames, a smaller --size, or --turntable-video none")
    seconds = frames * width * height / PX_PER_S
    if budget and seconds > BUDGET_S:
        raise ValueError(f"--turntable: {frames} frames of {width}x{height} would take about "
                         f"{seconds / 60:.0f} min, over the budget of {BUDGET_S / 60:g} min; use fewer frames or "
                         "a smaller --size, or run with --no-budget to go ahead")


def render_turntable(renderer, model, n: int, out_dir, mode: str = "shaded", frame_of_view: int = 0,
                     size=None, elevation_deg: float = 0.0, start_deg: float = 0.0, transparent: bool = False,
                     video: str = "gif", fps: float = 12.0, line_style=None, budget: bool = True) -> dict:
    """Render n frames over 360 degrees into out_dir: <mode>_turntable_NNN.png and a GIF/MP4.

    renderer: a ModelRenderer. Returns {"frames": [paths], "video": path or None, "angles": [...]}.
    budget: refuse a turntable estimated to take over BUDGET_S (--no-budget: False).
    """
    angles = turntable_angles(n, start_deg)
    first = camera_for(model, angles[0], frame_of_view, size, elevation_deg)
    check_turntable(len(angles), first.width, first.height, video, budget)
    out = make_folder(out_dir)
    frames, paths = [], []
    digits = max(3, len(str(len(angles) - 1)))
    video_path = None
    with staged_files(out, f"{mode}_turntable") as stage:      # all the frames, or none
        for k, a in enumerate(angles):
            camera = camera_for(model, a, frame_of_view, size, elevation_deg)
            if mode == "lines" and line_style is not None:
                image = renderer.render_lines(model, camera, line_style, transparent).image
            else:
                image = renderer.render(model, camera, mode, transparent)
            name = f"{mode}_turntable_{k:0{digits}d}.png"
            write_png(stage / name, image)
            paths.append(out / name)
            if video != "none":                    # the animation needs them all; the PNGs do not
                frames.append(image)
        if video != "none":
            video_path = out / f"{mode}_turntable.{video}"
            write_video(stage / video_path.name, frames, fps)
    return {"frames": paths, "video": video_path, "angles": angles}
