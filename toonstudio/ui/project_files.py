"""File work behind the GUI's File menu, free of Qt: new projects from drawings, cutting a model
sheet into views, and making a project portable (its drawings copied beside it) on Save As."""
from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

from toonstudio.core.atomic import write_bytes_atomic
from toonstudio.reconstruction.images import SUPPORTED_EXTENSIONS, load_image
from toonstudio.io.project import Project, View

#: the world height a new project's figures get (world units), as in the bundled sample
DEFAULT_FIGURE_HEIGHT = 2.0


def is_drawing(path) -> bool:
    return Path(path).suffix.lower() in SUPPORTED_EXTENSIONS


def drop_kind(paths) -> str:
    """What dropped files are: "project" (one .json), "sheet" (one drawing, a model sheet to cut)
    or "views" (several drawings). Raises ValueError for anything else, such as a project
    together with drawings."""
    paths = [str(p) for p in paths]
    if not paths:
        raise ValueError("nothing was dropped")
    projects = [p for p in paths if p.lower().endswith(".json")]
    others = [Path(p).name for p in paths if not p.lower().endswith(".json") and not is_drawing(p)]
    if others:
        raise ValueError(f"not a drawing or a project: {', '.join(others)}")
    if projects and len(paths) > 1:
        raise ValueError(f"drop a project file ({Path(projects[0]).name}) on its own, or drawings only")
    return "project" if projects else "sheet" if len(paths) == 1 else "views"


def figure_mask(image: np.ndarray) -> np.ndarray:
    """A cheap guess of the figure's pixels (alpha, else dark ink) for the first calibration."""
    if image.ndim == 3 and image.shape[2] == 4 and image[..., 3].min() < 255:
        return image[..., 3] >= 128
    gray = image if image.ndim == 2 else cv2.cvtColor(image[..., :3], cv2.COLOR_BGR2GRAY)
    return gray < 128


def guess_view(image_file: str, image: np.ndarray, angle_deg: float) -> View:
    """A first calibration: the axis through the middle of the figure, the baseline under its
    feet, the scale that makes it DEFAULT_FIGURE_HEIGHT tall. The artist refines all three."""
    h, w = image.shape[:2]
    mask = figure_mask(image)
    rows, cols = np.flatnonzero(mask.any(1)), np.flatnonzero(mask.any(0))
    if len(rows) == 0:
        return View(image_file, float(angle_deg), w / 2, 0.95 * h, 0.45 * h / DEFAULT_FIGURE_HEIGHT)
    top, bottom = int(rows[0]), int(rows[-1]) + 1
    axis = (int(cols[0]) + int(cols[-1]) + 1) / 2
    return View(image_file, float(angle_deg), float(axis), float(bottom),
                max(bottom - top, 1) / DEFAULT_FIGURE_HEIGHT)


def free_angle(angles) -> float:
    """An angle for one more view: the first free multiple of 45°, else the middle of the widest gap."""
    taken = sorted({round(a % 360.0, 6) for a in angles})
    for k in range(8):
        if round(45.0 * k, 6) not in taken:
            return 45.0 * k
    gaps = [((taken[(i + 1) % len(taken)] - a) % 360 or 360, a) for i, a in enumerate(taken)]
    width, start = max(gaps)
    return round((start + width / 2) % 360.0, 3)


def default_angles(n: int) -> list[float]:
    """Angles (degrees) for n new views in the order given: front and side (0, 90) for two, as
    turn-arounds are usually drawn (0 and 180 would be parallel views, a hull with no depth),
    else evenly spread around the turn."""
    return [0.0, 90.0] if n == 2 else [360.0 * k / n for k in range(n)]


def project_from_drawings(paths, name: str = "untitled") -> Project:
    """A new project with one view per drawing, at `default_angles` in the order given.

    Raises ImageError (naming the file) if any drawing cannot be read; nothing is created then.
    """
    paths = [Path(p).resolve() for p in paths]
    if not paths:
        raise ValueError("no drawings given")
    images = [load_image(p) for p in paths]          # all or nothing
    folder = Path(os.path.commonpath([str(p.parent) for p in paths]))
    views = tuple(guess_view(os.path.relpath(p, folder).replace(os.sep, "/"), img, angle)
                  for p, img, angle in zip(paths, images, default_angles(len(paths))))
    return Project(name=name, views=views, folder=folder)


def crop_sheet(sheet_path, rects, out_dir) -> list[Path]:
    """Cut a model sheet into view drawings. rects: (x, y, w, h) in image pixels, clipped to the
    sheet. Writes out_dir/view_NN.png (atomically) and returns their paths."""
    image = load_image(sheet_path)
    h, w = image.shape[:2]
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for k, (x, y, rw, rh) in enumerate(rects):
        x0, y0 = max(0, int(round(x))), max(0, int(round(y)))
        x1, y1 = min(w, int(round(x + rw))), min(h, int(round(y + rh)))
        if x1 - x0 < 2 or y1 - y0 < 2:
            raise ValueError(f"crop {k + 1} is empty after clipping to the sheet ({w}x{h} px)")
        ok, buf = cv2.imencode(".png", np.ascontiguousarray(image[y0:y1, x0:x1]))
        if not ok:
            raise OSError(f"could not encode crop {k + 1}")
        path = out / f"view_{k:02d}.png"
        write_bytes_atomic(path, buf.tobytes())
        written.append(path)
    return written


def staging_folder(base) -> Path:
    """A fresh folder for the crops of an unsaved project (they are copied on Save As)."""
    Path(base).mkdir(parents=True, exist_ok=True)
    return Path(tempfile.mkdtemp(prefix="sheet-", dir=base))


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _copy_atomic(src: Path, dst: Path) -> None:
    fd, tmp = tempfile.mkstemp(dir=dst.parent, prefix=f".{dst.name}.", suffix=".tmp")
    os.close(fd)
    try:
        shutil.copyfile(src, tmp)
        os.replace(tmp, dst)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def portable_copy(project: Project, target) -> Project:
    """The project as saved at `target`: drawings (the views' and their parts') outside target's
    folder are copied into `views/` there (same-named different files get a numbered name),
    paths become relative."""
    folder = Path(target).resolve().parent

    def portable(src: Path) -> str:
        if src.is_relative_to(folder):
            return src.relative_to(folder).as_posix()
        dest_dir = folder / "views"
        dest_dir.mkdir(parents=True, exist_ok=True)
        stem, suffix, n = src.stem, src.suffix, 1
        dest = dest_dir / src.name
        while dest.exists() and _digest(dest) != _digest(src):
            n += 1
            dest = dest_dir / f"{stem}_{n}{suffix}"
        if not dest.exists():
            _copy_atomic(src, dest)
        return dest.relative_to(folder).as_posix()

    views = tuple(replace(v, image=portable(project.image_path(i)),
                          parts={name: portable(project.image_path(i, name)) for name in v.parts})
                  for i, v in enumerate(project.views))
    return replace(project, views=views, folder=folder)
