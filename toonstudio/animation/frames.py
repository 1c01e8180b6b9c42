"""In-between frames as drawings: PNGs (and SVGs), a GIF or MP4 preview and a contact sheet.

Every frame poses the model (rig.Skin, made once) and draws it with the same ModelRenderer in
one view's frame, as a turntable does (render/turntable.py), the frames written into a staging
folder and renamed into place together.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Callable

import numpy as np

from toonstudio.core.atomic import make_folder, staged_files
from toonstudio.core.model import Model

from .inbetween import frame_times, interpolate
from .rig import Pose, Rig, Skin, part_transforms, posed_model

MODES = ("lines", "toon", "shaded")
MAX_FRAMES = 3600


@dataclass(frozen=True)
class Animation:
    """The in-betweens of some key poses: the posed models, one a frame."""

    models: Sequence[Model]
    times: np.ndarray                    # the eased time of each frame, 0 to 1


class PosedFrames(Sequence):
    """The frames' posed models, each made when first asked for and kept: the app's player asks
    for one a tick (about 9 ms for the sample) where making them all first held the window up to a
    second."""

    def __init__(self, model: Model, skin: Skin, transforms: list, blend: str):
        self._model, self._skin, self._transforms, self._blend = model, skin, transforms, blend
        self._made: dict[int, Model] = {}

    def __len__(self) -> int:
        return len(self._transforms)

    def __getitem__(self, k):
        if isinstance(k, slice):
            return [self[i] for i in range(*k.indices(len(self)))]
        k = range(len(self))[k]                      # negative indices; IndexError past the end
        if k not in self._made:
            self._made[k] = posed_model(self._model, self._skin.posed_points(self._transforms[k], self._blend))
        return self._made[k]


def animate(model: Model, rig: Rig, keys: Sequence[Pose], frames: int, ease: str = "in-out",
            blend: str = "dq") -> Animation:
    """The posed models of `frames` in-betweens from keys[0] to keys[-1] through the others
    (PosedFrames: each posed when first used)."""
    if not 2 <= frames <= MAX_FRAMES:
        raise ValueError(f"--frames: from 2 to {MAX_FRAMES}, got {frames}")
    times = frame_times(frames, ease)
    transforms = [part_transforms(rig, Pose({}, tuple(shift)), rotations)
                  for rotations, shift in interpolate(rig, keys, times)]
    return Animation(PosedFrames(model, Skin(model, rig), transforms, blend), times)


def check_frame_options(mode: str, svg: bool) -> None:
    """ValueError naming the option, for a mode render_frames does not draw or SVGs not in lines."""
    if mode not in MODES:
        raise ValueError(f"--mode: choose one of {', '.join(MODES)}, not {mode!r}")
    if svg and mode != "lines":
        raise ValueError("--svg: SVG contours come with --mode lines")


def render_frames(renderer, animation: Animation, out_dir, mode: str = "lines", angle_deg: float = 0.0,
                  frame_of_view: int = 0, size=None, svg: bool = False, video: str = "gif", fps: float = 25.0,
                  sheet_columns: int = 5, progress: Callable[[float], None] | None = None,
                  key_names: tuple[str, str] = ("first key", "last key")) -> dict:
    """Draw every frame into out_dir: <mode>_NNN.png (and .svg in lines mode with `svg`), the
    preview <mode>.gif or .mp4 (video "none": none) and <mode>_contact_sheet.png (its first and
    last tiles labelled with key_names).

    renderer: a render.model_views.ModelRenderer. Returns {"frames", "svgs", "video", "sheet"}.
    """
    from toonstudio.render.images import write_png
    from toonstudio.render.model_views import camera_for, contact_sheet
    from toonstudio.render.turntable import write_video

    check_frame_options(mode, svg)
    out = make_folder(out_dir)
    n = len(animation.models)
    digits = max(3, len(str(n - 1)))
    images, paths, svgs, tiles = [], [], [], []
    with staged_files(out, f"{mode}_inbetween") as stage:
        for k, model in enumerate(animation.models):
            camera = camera_for(model, angle_deg, frame_of_view, size)
            name = f"{mode}_{k:0{digits}d}"
            if mode == "lines":
                drawing = renderer.render_lines(model, camera)
                image = drawing.image
                if svg:
                    from toonstudio.render.svg import write_svg
                    write_svg(stage / f"{name}.svg", drawing, [p.name for p in model.parts],
                              title=f"{model.name} frame {k}")
                    svgs.append(out / f"{name}.svg")
            else:
                image = renderer.render(model, camera, mode)
            write_png(stage / f"{name}.png", image)
            paths.append(out / f"{name}.png")
            if video != "none":
                images.append(image)
            label = f"frame {k} = {key_names[0]}" if k == 0 else f"frame {k} = {key_names[1]}" if k == n - 1 else f"frame {k}"
            tiles.append((label, image, False))
            if progress is not None:
                progress((k + 1) / n)
        video_path = None
        if video != "none":
            video_path = out / f"{mode}.{video}"
            write_video(stage / video_path.name, images, fps)
        sheet = out / f"{mode}_contact_sheet.png"
        write_png(stage / sheet.name, contact_sheet(tiles, columns=min(sheet_columns, n)))
    return {"frames": paths, "svgs": svgs, "video": video_path, "sheet": sheet}
