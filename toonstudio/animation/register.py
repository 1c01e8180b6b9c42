"""2D/3D registration of a keyframe drawing: the pose whose model matches its silhouette (issue 16, item 2).

The cost of a pose is the silhouette misfit, the mean over the keyframes of 1 - IoU between the
drawing's silhouette (reconstruction/silhouette.py) and the posed model's mask in the keyframe's
frame, plus a prior toward the rest pose (`prior_weight` per squared radian of every joint
rotation about a keyframe's line of sight, `depth_prior` per squared radian about the axes in
its image plane, `translation_prior` per squared model height of the root's translation). A
keyframe whose layers draw the model's parts (a Krita .kra with layers named after them) also
scores each part's mask against its layer: a keyframe's misfit is then 1 - the mean of the
figure's IoU and its parts'. A
drawing shows a turn about its line of sight in full; a turn about an axis in its image plane
moves the part in depth, which its silhouette shows only as foreshortening, if at all (a limb's
twist about its own axis). What the drawings cannot tell stays at rest.

The posed model is not the reconstructed one: its rows are no longer horizontal, so the CPU
raster (reconstruction/raster.py, which reads each part as a stack of horizontal slices) does not
hold. Each part is sampled instead on a fixed parameter grid (`core.mesh.adaptive_grid` at rest,
at each mask scale), whose basis matrices are computed once, so a pose costs two sparse products
a part; its triangles are filled by `fill_triangles`, a scanline union that matches the GL mask
render's pixel-centre rule (render.Renderer.render_mask) without its round trip to the GPU.

The search starts with a scan of the rotations a drawing shows best: each joint in turn (root
to leaves) turned about the first keyframe's line of sight over `scan_deg`, on masks a quarter
of the keyframe's size, the best kept. It goes on with a coarse-to-fine pattern search (compass search: Kolda, Lewis and Torczon,
*Optimization by direct search*, SIAM Review 45(3), 2003, §3): every free joint axis and the
root's translation is tried a step either way in turn, a move kept as soon as it helps, until a
sweep finds none; then the step halves. The large steps are scored on masks a quarter or half of the keyframe's size, the
small ones at full size. A move that takes a joint's Euler angles out of its limits is not
made; a joint with a locked axis turns about its free world axes instead.
"""
from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field, replace
from typing import Callable, Mapping, Sequence

import numpy as np
from scipy.spatial.transform import Rotation

from toonstudio.core.frame import ViewFrame
from toonstudio.core.mesh import adaptive_grid
from toonstudio.core.model import Model, ModelView

from .rig import REST, Pose, Rig, Skin, part_transforms

__all__ = ["Keyframe", "load_keyframe", "RegistrationSettings", "Registration", "RegistrationError", "PosedMasks", "register"]


class RegistrationError(ValueError):
    """Registration that did not converge; `residual` is what it reached (1 - IoU)."""

    def __init__(self, message: str, residual: float | None = None):
        self.residual = residual
        super().__init__(message)


@dataclass(frozen=True)
class Keyframe:
    """A keyframe drawing's silhouette (H, W) bool and its frame (angle_deg is the view's angle);
    `parts`: the silhouettes (H, W) bool of the model's parts its layers draw, by part name."""

    silhouette: np.ndarray
    frame: ViewFrame
    parts: Mapping[str, np.ndarray] = field(default_factory=dict)


def load_keyframe(path, view: ModelView, angle_deg: float, gap_px: int, part_names: Sequence[str] = ()) -> Keyframe:
    """The keyframe of a drawing `path` drawn in `view`'s pixel frame at `angle_deg`: its
    silhouette by the project's rule (gap_px: the outline gap), and in a Krita .kra, the
    silhouettes of its layers named after the model's parts (`part_names`). ValueError when its
    size is not the view's."""
    from toonstudio.reconstruction.images import load_image, load_layers
    from toonstudio.reconstruction.silhouette import SilhouetteError, silhouette_mask

    try:
        sil = silhouette_mask(load_image(path), int(gap_px))
    except SilhouetteError as exc:
        raise SilhouetteError(f"{path}: {exc}") from None
    if sil.shape != (view.height, view.width):
        raise ValueError(f"{path}: the keyframe is {sil.shape[1]}x{sil.shape[0]}, the view's frame "
                         f"{view.width}x{view.height}: draw it in that view's frame")
    parts = {}
    if str(path).lower().endswith(".kra"):
        parts = {layer.name: silhouette_mask(layer.image, int(gap_px)) for layer in load_layers(path)
                 if layer.name in part_names}
    return Keyframe(sil, replace(view.frame, angle_deg=float(angle_deg)), parts)


@dataclass(frozen=True)
class RegistrationSettings:
    prior_weight: float = 5e-3          # per rad^2 of joint rotation about a keyframe's line of sight
    depth_prior: float = 5e-2           # per rad^2 of joint rotation about an axis in its image plane
    translation_prior: float = 1e-2     # per (model height)^2 of root translation
    #: the in-plane scan: every joint turned about the first keyframe's line of sight by these
    scan_deg: tuple[float, ...] = tuple(range(-150, 151, 15))
    steps_deg: tuple[float, ...] = (8.0, 4.0, 2.0, 1.0, 0.5)
    #: mask size (a share of the keyframe's) for the scan and for the steps, but at least
    #: coarse_px across; the residual is at full size
    coarse_factors: tuple[float, float] = (0.25, 0.5)
    coarse_px: tuple[int, int] = (192, 384)
    #: the root's translation step at an 8 degree step, a share of the model's height (it scales with the step)
    translation_step: float = 0.02
    max_sweeps: int = 8
    max_residual: float = 0.15          # registration over this (1 - IoU) did not converge
    blend: str = "dq"


@dataclass(frozen=True)
class Registration:
    pose: Pose
    residual: float                     # mean 1 - IoU over the keyframes
    ious: tuple[float, ...]
    evaluations: int
    seconds: float


def fill_triangles(xy: np.ndarray, triangles: np.ndarray, width: int, height: int) -> np.ndarray:
    """The union of triangles, (height, width) bool: pixel (c, r) is inside when its centre
    (c + 0.5, r + 0.5) is in a triangle. xy (N, 2) pixel positions, triangles (T, 3) indices.

    Every triangle is cut by the rows whose centres it spans, each cut an interval of columns;
    the intervals go into a per-row difference array (+1 at the start, -1 past the end) whose
    running sum counts the triangles over each pixel, so overlaps add rather than cancel (a
    polygon fill's even-odd rule would)."""
    P = xy[triangles]                                           # (T, 3, 2)
    P = np.take_along_axis(P, np.argsort(P[..., 1], axis=1)[..., None], axis=1)   # top to bottom
    (x0, y0), (x1, y1), (x2, y2) = (P[:, i].T for i in range(3))
    slope = lambda xa, ya, xb, yb: (xb - xa) / np.where(yb > ya, yb - ya, 1.0)    # noqa: E731
    k02, k01, k12 = slope(x0, y0, x2, y2), slope(x0, y0, x1, y1), slope(x1, y1, x2, y2)
    r0 = np.clip(np.ceil(y0 - 0.5), 0, height).astype(np.int64)
    r1 = np.clip(np.floor(y2 - 0.5), -1, height - 1).astype(np.int64)
    n = np.maximum(r1 - r0 + 1, 0)
    t = np.repeat(np.arange(len(P)), n)                         # the triangle of each cut
    rows = np.repeat(r0, n) + np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n)
    yc = rows + 0.5
    x_long = x0[t] + (yc - y0[t]) * k02[t]
    upper = yc < y1[t]
    x_short = np.where(upper, x0[t] + (yc - y0[t]) * k01[t], x1[t] + (yc - y1[t]) * k12[t])
    c0 = np.clip(np.ceil(np.minimum(x_long, x_short) - 0.5), 0, width).astype(np.int64)
    c1 = np.clip(np.floor(np.maximum(x_long, x_short) - 0.5) + 1, 0, width).astype(np.int64)
    keep = c1 > c0
    out = np.zeros((height, width), bool)
    if not keep.any():
        return out
    rows, c0, c1 = rows[keep], c0[keep], c1[keep]
    top, left = rows.min(), c0.min()                            # only the box the cuts cover
    h, w = rows.max() + 1 - top, c1.max() + 1 - left
    flat = (rows - top) * w
    diff = np.bincount(flat + c0 - left, minlength=h * w) - np.bincount(flat + c1 - left, minlength=h * w)
    out[top:top + h, left:left + w - 1] = np.cumsum(diff.reshape(h, w)[:, :-1], axis=1) > 0
    return out


@dataclass(frozen=True, eq=False)
class _Patch:
    """The triangles of one part that the same transforms move: their vertices' rows of the
    surface's basis (n, m) over the control points `support` (m,) that reach them."""

    part: str
    influences: tuple[int, ...]         # columns of the part's skin weights
    basis: object                       # scipy.sparse (n, m)
    support: np.ndarray
    triangles: np.ndarray               # (T, 3) into the patch's n vertices


def _patches(part, skin_part, scale: float) -> list[_Patch]:
    """A part's grid (`core.mesh.adaptive_grid` for `scale` px a unit) cut into patches by the
    influences that weigh on their vertices (through the control points in their support)."""
    from scipy import sparse

    s = part.surface
    us, vs = adaptive_grid(s, scale, tol_px=0.5)
    bu, bv = s.basis(0, us, sparse=True)[0].tocsr(), s.basis(1, vs, sparse=True)[0].tocsr()
    nu, nv = len(us), len(vs)
    i0, j0 = np.meshgrid(np.arange(nu), np.arange(nv - 1), indexing="ij")
    ids = np.arange(nu * nv).reshape(nu, nv)
    a, b, c, e = ids[i0, j0], ids[(i0 + 1) % nu, j0], ids[(i0 + 1) % nu, j0 + 1], ids[i0, j0 + 1]
    tris = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, e], -1).reshape(-1, 3)])
    basis = sparse.kron(bu, bv, format="csr")                  # vertex (i, j) -> control point (a, b)
    weighs = skin_part.weights > 0                              # (N, K)
    reach = (abs(basis) @ weighs.astype(float)) > 0             # (V, K): the influences on each vertex
    code = reach @ (1 << np.arange(reach.shape[1]))             # as bits
    tri_code = np.bitwise_or.reduce(code[tris], axis=1)
    out = []
    for key in np.unique(tri_code):
        t = tris[tri_code == key]
        verts, local = np.unique(t, return_inverse=True)
        rows = basis[verts]
        support = np.unique(rows.indices)
        out.append(_Patch(part.name, tuple(int(k) for k in range(reach.shape[1]) if key >> k & 1),
                          rows[:, support], support, local.reshape(-1, 3)))
    return out


class PosedMasks:
    """Masks of a model posed by a rig, on the CPU (module docstring).

    Each part's grid is cut into patches by the transforms that move them (`_patches`): the far
    side of the body moves with the body alone, its shoulder with the body and the arm. A patch's
    mask is kept until one of its transforms changes, so a move of one joint fills again only the
    triangles near it and on its side of the hierarchy.
    """

    def __init__(self, model: Model, rig: Rig, blend: str = "dq"):
        self.skin, self.rig, self.blend = Skin(model, rig), rig, blend
        self.scale = max(v.frame.scale for v in model.views) if model.views else 100.0
        self._model = model
        self._weights = {p.name: p.surface.weights.reshape(-1) for p in model.parts}
        self._patches: dict[float, list[_Patch]] = {}
        self._cache: dict[tuple, np.ndarray] = {}
        self._rest: dict[_Patch, np.ndarray] = {}
        self.height = float(np.ptp(np.concatenate([p.surface.control_points.reshape(-1, 3)[:, 2]
                                                   for p in model.parts])))

    def patches(self, factor: float) -> list[_Patch]:
        if factor not in self._patches:
            self._patches[factor] = [q for p in self._model.parts
                                     for q in _patches(p, self.skin.parts[p.name], self.scale * factor)]
        return self._patches[factor]

    def _vertices(self, patch: _Patch, T: dict) -> np.ndarray:
        w = self._weights[patch.part][patch.support, None]
        if len(patch.influences) == 1:                   # rigid: its vertices at rest, moved
            if patch not in self._rest:
                hom = patch.basis @ np.concatenate([self.skin.parts[patch.part].points[patch.support] * w, w], axis=1)
                self._rest[patch] = hom[:, :3] / hom[:, 3:]
            M = T[self.skin.parts[patch.part].influences[patch.influences[0]]]
            return self._rest[patch] @ M[:3, :3].T + M[:3, 3]
        pts = self.skin.posed_part(patch.part, T, self.blend, patch.support)
        hom = patch.basis @ np.concatenate([pts * w, w], axis=1)
        return hom[:, :3] / hom[:, 3:]

    def mask(self, pose: Pose, frame: ViewFrame, width: int, height: int, factor: float = 1.0,
             part: str | None = None) -> np.ndarray:
        """(round(height * factor), round(width * factor)) bool: the posed model (or one `part` of
        it) at frame.angle_deg, in `frame` scaled by factor."""
        w, h = max(1, round(width * factor)), max(1, round(height * factor))
        k = w / width
        small = ViewFrame(frame.angle_deg, frame.axis_x * k, frame.baseline_y * k, frame.scale * k)
        T = part_transforms(self.rig, pose)
        inside = np.zeros((h, w), bool)
        view = (factor, small, w, h)
        for n, patch in enumerate(self.patches(factor)):
            if part is not None and patch.part != part:
                continue
            names = self.skin.parts[patch.part].influences
            key = (view, n)
            moved = np.stack([T[names[i]] for i in patch.influences]).tobytes()
            hit = self._cache.get(key)
            if hit is None or hit[0] != moved:
                xy = small.project(self._vertices(patch, T))
                hit = self._cache[key] = (moved, fill_triangles(xy, patch.triangles, w, h))
            inside |= hit[1]
        return inside


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.count_nonzero(a | b)
    return 1.0 if union == 0 else np.count_nonzero(a & b) / union


def _shrunk(silhouette: np.ndarray, factor: float) -> np.ndarray:
    import cv2

    if factor == 1.0:
        return silhouette
    h, w = silhouette.shape
    small = cv2.resize(silhouette.astype(np.float32), (max(1, round(w * factor)), max(1, round(h * factor))),
                       interpolation=cv2.INTER_AREA)
    return small >= 0.5


def register(model: Model, rig: Rig, keyframes: Sequence[Keyframe], init: Pose = REST,
             settings: RegistrationSettings = RegistrationSettings(), masks: PosedMasks | None = None,
             progress: Callable[[float], None] | None = None) -> Registration:
    """The pose of `model` (the rest pose) under `rig` whose masks best match the keyframes.

    Starts from `init`; see the module docstring for the cost and the search. Raises
    RegistrationError when the residual stays over settings.max_residual (naming it).
    progress(share done) is called after each joint's scan and every step size, and may raise
    to cancel.
    """
    if not keyframes:
        raise ValueError("register: no keyframe")
    start = time.perf_counter()
    masks = masks or PosedMasks(model, rig, settings.blend)
    frame = keyframes[0].frame
    view_axes = np.array([[*frame.direction, 0.0], frame.view_dir, [0.0, 0.0, 1.0]])   # right, sight, up
    limits = {j.part: np.array(j.limits_deg, float) for j in rig.joints}
    # a joint turns about the first keyframe's axes, unless an axis of its own is locked: then
    # about its free world axes
    axes = {j.part: view_axes if all(hi > lo for lo, hi in j.limits_deg)
            else np.eye(3)[[k for k in range(3) if j.limits_deg[k][1] > j.limits_deg[k][0]]] for j in rig.joints}
    turns = {j.part: Rotation.from_euler("xyz", init.rotation(j.part), degrees=True) for j in rig.joints}
    shift = np.array(init.translation, float)
    sights = np.array([k.frame.view_dir for k in keyframes])
    evaluations = 0

    def euler(r: Rotation) -> np.ndarray:
        with warnings.catch_warnings():              # gimbal lock: any of the equivalent angles will do
            warnings.simplefilter("ignore", UserWarning)
            return r.as_euler("xyz", degrees=True)

    def allowed(part: str, r: Rotation) -> bool:
        a, (lo, hi) = euler(r), limits[part].T
        return bool(np.all((a >= lo - 1e-6) & (a <= hi + 1e-6)))

    def pose_of(turns, shift) -> Pose:
        angles = {k: tuple(round(float(a), 4) for a in euler(r)) for k, r in turns.items()}
        return Pose({k: a for k, a in angles.items() if any(a)}, tuple(float(c) for c in shift))

    names = {p.name for p in model.parts}

    def shrunk_targets(factor: float) -> list:
        """Each keyframe's silhouette at `factor`, and its parts' (those the model has)."""
        return [(_shrunk(k.silhouette, factor), {n: _shrunk(m, factor) for n, m in k.parts.items() if n in names})
                for k in keyframes]

    def misfit(pose: Pose, factor: float) -> tuple[float, list[float]]:
        nonlocal evaluations
        evaluations += 1
        ious, scores = [], []
        for k, (target, part_targets) in zip(keyframes, targets):
            w, h = k.silhouette.shape[1], k.silhouette.shape[0]
            ious.append(_iou(masks.mask(pose, k.frame, w, h, factor), target))
            scores.append(np.mean([ious[-1]] + [_iou(masks.mask(pose, k.frame, w, h, factor, name), t)
                                                 for name, t in part_targets.items()]))
        return 1.0 - float(np.mean(scores)), ious

    def cost(turns, shift, factor) -> float:
        w = np.array([r.as_rotvec() for r in turns.values()]).reshape(-1, 3)     # (J, 3) radians
        seen = float(np.mean(np.sum((w @ sights.T) ** 2, axis=0)))
        prior = settings.prior_weight * seen + settings.depth_prior * (float(np.sum(w ** 2)) - seen)
        prior += settings.translation_prior * float(np.sum(shift ** 2)) / masks.height ** 2
        return misfit(pose_of(turns, shift), factor)[0] + prior

    side = max(max(k.silhouette.shape) for k in keyframes)
    factors = [min(1.0, max(f, px / side)) for f, px in zip(settings.coarse_factors, settings.coarse_px)]
    factor = factors[0]
    targets = shrunk_targets(factor)
    best = cost(turns, shift, factor)
    stages = len(rig.joints) + len(settings.steps_deg)
    for done, j in enumerate(rig.joints, 1):         # the scan about the line of sight
        base = turns[j.part]
        for turn in settings.scan_deg:
            r = Rotation.from_rotvec(np.radians(turn) * frame.view_dir) * base
            if turn and allowed(j.part, r):
                c = cost({**turns, j.part: r}, shift, factor)
                if c < best - 1e-9:
                    best, turns = c, {**turns, j.part: r}
        if progress is not None:
            progress(done / stages)
    steps = settings.steps_deg
    for n, step in enumerate(steps):
        factor = factors[1]
        targets = shrunk_targets(factor)
        best = cost(turns, shift, factor)
        move = step / 8.0 * settings.translation_step * masks.height
        for _ in range(settings.max_sweeps):    # a sweep: every move in turn, kept when it helps
            improved = False
            for part, r in list(turns.items()):
                for axis in axes[part]:
                    for sign in (-1.0, 1.0):
                        trial = Rotation.from_rotvec(np.radians(sign * step) * axis) * turns[part]
                        if not allowed(part, trial):
                            continue
                        c = cost({**turns, part: trial}, shift, factor)
                        if c < best - 1e-9:
                            best, turns, improved = c, {**turns, part: trial}, True
                            break
            for axis in view_axes:
                for sign in (-1.0, 1.0):
                    trial = shift + sign * move * axis
                    c = cost(turns, trial, factor)
                    if c < best - 1e-9:
                        best, shift, improved = c, trial, True
                        break
            if not improved:
                break
        if progress is not None:
            progress((len(rig.joints) + n + 1) / stages)
    pose = pose_of(turns, shift)
    targets = shrunk_targets(1.0)
    residual, ious = misfit(pose, 1.0)
    result = Registration(replace(pose, residual=residual), residual, tuple(ious), evaluations,
                          time.perf_counter() - start)
    if residual > settings.max_residual:
        raise RegistrationError(f"registration did not converge: the posed model's silhouette is off by "
                                f"{residual:.3f} (1 - IoU; at most {settings.max_residual:g})", residual)
    return result
