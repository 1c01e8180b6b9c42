"""A rig from the model's parts, poses, and the posed model (issue 16, item 1).

A joint sits between each pair of touching parts and pivots at the centre of their junction:
the mean of the surface samples of either part that lie within `contact_tol` of the other
(where the parts' surfaces cross, or where one's cap meets the other), moved PIVOT_DEPTH of the
junction's radius into the parent. The hierarchy is the
spanning tree of the contacts that keeps the strongest (most samples) and is rooted at the
biggest part (by the volume of its bounding box): Prim's algorithm from the root.

A pose is one rotation per joint, Euler angles in degrees about the world axes x, y, z at rest
(R = Rz Ry Rx, the order in which they apply being x first), plus the root's translation. A part's
rigid transform is its parent's times its joint's rotation about the pivot (forward kinematics).
The model as reconstructed is the pose with no rotation, `REST`.

Posing moves the NURBS control points, not the surface: a NURBS surface's points are affine
combinations of its control points, so a rigid motion of the net moves the surface rigidly
(The NURBS Book, §4.4, affine invariance). Near a junction the control points blend their own
part's transform with the neighbour's, half and half up to the junction's radius `blend[0]` and
fading to their own at `blend[1]` (a smoothstep of the distance to the pivot), on both sides, so
that the two surfaces at the junction move alike and do not crack. The blend is linear (LBS) or
dual-quaternion (Kavan et al. 2008; see quat.py), which keeps a joint's volume where LBS
collapses it at large angles.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Mapping

import numpy as np
from scipy.spatial import cKDTree

from toonstudio.core.model import Model
from toonstudio.nurbs import NurbsSurface
from toonstudio.nurbs.arrays import bounds

from . import quat

BLENDS = ("dq", "linear")
#: the default joint limits, degrees, on each axis
LIMIT_DEG = 150.0
#: the pivot sits this many junction radii inside the parent from the junction's centre, along
#: the child: under the crease, where an animator puts a shoulder or a hip (on the limb's medial
#: axis, as skeleton embedding does: Baran and Popovic, *Automatic rigging and animation of 3D
#: characters*, SIGGRAPH 2007), so that a raised limb turns about its root instead of sliding
PIVOT_DEPTH = 0.5
#: the blend's inner and outer radii, in junction radii
BLEND = (1.0, 2.5)
#: surface samples per part (around x along) for contacts and pivots
_SAMPLES = 48


class RigError(ValueError):
    """A rig or pose that cannot be used; `where` names the field (e.g. "rig.joints[2].pivot")."""

    def __init__(self, where: str, reason: str):
        self.where, self.reason = where, reason
        super().__init__(f"{where}: {reason}")


@dataclass(frozen=True)
class Joint:
    """The joint that moves part `part` relative to part `parent`, about `pivot` (world, rest).

    limits_deg: ((lo, hi),) * 3 about x, y, z; an axis with lo == hi == 0 is locked.
    blend: (inner, outer) radii in world units of the blend about the pivot.
    """

    part: str
    parent: str
    pivot: tuple[float, float, float]
    limits_deg: tuple[tuple[float, float], ...] = ((-LIMIT_DEG, LIMIT_DEG),) * 3
    blend: tuple[float, float] = (0.1, 0.25)

    def to_dict(self) -> dict:
        return {"part": self.part, "parent": self.parent, "pivot": [round(float(c), 6) for c in self.pivot],
                "limits_deg": [list(map(float, lim)) for lim in self.limits_deg], "blend": list(map(float, self.blend))}


@dataclass(frozen=True)
class Rig:
    """Joints in hierarchy order (every parent before its children), rooted at part `root`."""

    root: str
    joints: tuple[Joint, ...]

    def joint(self, part: str) -> Joint:
        for j in self.joints:
            if j.part == part:
                return j
        raise KeyError(part)

    def to_dict(self) -> dict:
        return {"root": self.root, "joints": [j.to_dict() for j in self.joints]}

    @classmethod
    def from_dict(cls, d, where: str = "rig") -> "Rig":
        """A rig from the project file; RigError names the field that is wrong."""
        if not isinstance(d, Mapping):
            raise RigError(where, "expected an object with root and joints")
        root = _name(d.get("root"), f"{where}.root")
        joints, seen = [], {root}
        raw = d.get("joints", [])
        if not isinstance(raw, list):
            raise RigError(f"{where}.joints", "expected a list")
        for i, j in enumerate(raw):
            at = f"{where}.joints[{i}]"
            if not isinstance(j, Mapping):
                raise RigError(at, "expected an object")
            part, parent = _name(j.get("part"), f"{at}.part"), _name(j.get("parent"), f"{at}.parent")
            if part in seen:
                raise RigError(f"{at}.part", f"part {part!r} has a joint already (or is the root)")
            if parent not in seen:
                raise RigError(f"{at}.parent", f"{parent!r} is not the root or a part of an earlier joint")
            seen.add(part)
            pivot = _numbers(j.get("pivot"), 3, f"{at}.pivot")
            limits = j.get("limits_deg", [[-LIMIT_DEG, LIMIT_DEG]] * 3)
            if not isinstance(limits, list) or len(limits) != 3:
                raise RigError(f"{at}.limits_deg", "expected three [lo, hi] pairs (x, y, z)")
            lims = tuple(_numbers(lim, 2, f"{at}.limits_deg[{k}]") for k, lim in enumerate(limits))
            for k, (lo, hi) in enumerate(lims):
                if not -180 <= lo <= hi <= 180:
                    raise RigError(f"{at}.limits_deg[{k}]", f"expected -180 <= lo <= hi <= 180, got {[lo, hi]}")
            blend = _numbers(j.get("blend", [0.1, 0.25]), 2, f"{at}.blend")
            if not 0 <= blend[0] < blend[1]:
                raise RigError(f"{at}.blend", f"expected 0 <= inner < outer, got {list(blend)}")
            joints.append(Joint(part, parent, pivot, lims, blend))
        return cls(root, tuple(joints))

    def check_model(self, model: Model, where: str = "rig") -> None:
        """RigError unless every part the rig names is in the model and every part has a place."""
        names = [p.name for p in model.parts]
        for i, j in enumerate(self.joints):
            for key in ("part", "parent"):
                if getattr(j, key) not in names:
                    raise RigError(f"{where}.joints[{i}].{key}", f"the model has no part {getattr(j, key)!r}")
        if self.root not in names:
            raise RigError(f"{where}.root", f"the model has no part {self.root!r}")
        loose = set(names) - {self.root} - {j.part for j in self.joints}
        if loose:
            raise RigError(f"{where}.joints", f"parts without a joint: {sorted(loose)} (build the rig again)")


@dataclass(frozen=True)
class Pose:
    """Rotations (joint part -> Euler x, y, z degrees; missing joints stay at rest) and the
    root's translation in world units. `residual`: what registration left (1 - IoU), if any."""

    rotations_deg: Mapping[str, tuple[float, float, float]] = field(default_factory=dict)
    translation: tuple[float, float, float] = (0.0, 0.0, 0.0)
    residual: float | None = None
    extra: Mapping = field(default_factory=dict, compare=False)

    def rotation(self, part: str) -> tuple[float, float, float]:
        return tuple(self.rotations_deg.get(part, (0.0, 0.0, 0.0)))

    def to_dict(self) -> dict:
        d = dict(self.extra)
        d["rotations_deg"] = {k: [round(float(a), 4) for a in v] for k, v in self.rotations_deg.items()}
        d["translation"] = [round(float(c), 6) for c in self.translation]
        if self.residual is not None:
            d["residual"] = round(float(self.residual), 6)
        return d

    @classmethod
    def from_dict(cls, d, where: str = "pose") -> "Pose":
        if not isinstance(d, Mapping):
            raise RigError(where, "expected an object with rotations_deg and translation")
        rot = d.get("rotations_deg", {})
        if not isinstance(rot, Mapping):
            raise RigError(f"{where}.rotations_deg", "expected an object: joint part -> [x, y, z] degrees")
        rotations = {_name(k, f"{where}.rotations_deg"): _numbers(v, 3, f"{where}.rotations_deg.{k}")
                     for k, v in rot.items()}
        translation = _numbers(d.get("translation", [0, 0, 0]), 3, f"{where}.translation")
        residual = d.get("residual")
        if residual is not None:
            residual = _numbers([residual], 1, f"{where}.residual")[0]
        extra = {k: v for k, v in d.items() if k not in ("rotations_deg", "translation", "residual")}
        return cls(rotations, translation, residual, extra)


REST = Pose()


def poses_from_dict(d, where: str = "poses") -> dict[str, Pose]:
    """The project's `poses` object (name -> pose); `rest` is always there."""
    if d is None:
        d = {}
    if not isinstance(d, Mapping):
        raise RigError(where, "expected an object: pose name -> pose")
    poses = {"rest": REST}
    for name, p in d.items():
        poses[_name(name, where)] = Pose.from_dict(p, f"{where}.{name}")
    return poses


def rig_and_poses(extra: Mapping, model: Model, build: bool = False) -> tuple[Rig, dict[str, Pose]]:
    """A project's rig (its `extra["rig"]`, checked against the model; built from the model when
    there is none and `build`) and key poses, each checked against the rig. RigError names the field."""
    rig, poses = stored_rig_and_poses(extra)
    if rig is not None:
        rig.check_model(model)
    elif build:
        rig = _checked(build_rig(model), poses)
    else:
        raise RigError("rig", "the project has no rig yet: register a key pose first (toonstudio pose)")
    return rig, poses


def stored_rig_and_poses(extra: Mapping) -> tuple[Rig | None, dict[str, Pose]]:
    """A project's rig (None when it has none) and key poses as stored, each pose checked against
    the rig: all that can be checked without a model. RigError names the field."""
    poses = poses_from_dict(extra.get("poses"))
    return (_checked(Rig.from_dict(extra["rig"]), poses) if "rig" in extra else None), poses


def _checked(rig: Rig, poses: Mapping[str, Pose]) -> Rig:
    """`rig`, once every key pose is checked against it (RigError naming the pose)."""
    for name, pose in poses.items():
        check_pose(rig, pose, f"poses.{name}")
    return rig


def with_pose(extra: Mapping, rig: Rig, name: str, pose: Pose) -> dict:
    """A project's `extra` with the rig and the key pose `name` stored (replacing one of that name)."""
    return {**dict(extra), "rig": rig.to_dict(), "poses": {**dict(extra.get("poses") or {}), name: pose.to_dict()}}


def keyframe_entry(image, folder, angle_deg: float, iou: float) -> dict:
    """A registered pose's record of one keyframe drawing: its path (relative to the project's
    folder when it can be), its angle and the IoU the pose reached."""
    import os
    try:
        image = os.path.relpath(os.path.realpath(image), os.path.realpath(folder))
    except ValueError:                            # another drive
        image = os.path.realpath(image)
    return {"image": image, "angle_deg": float(angle_deg), "iou": round(float(iou), 5)}


def check_pose(rig: Rig, pose: Pose, where: str = "pose") -> None:
    """RigError for a rotation of a joint the rig does not have, or outside its limits."""
    for part, angles in pose.rotations_deg.items():
        try:
            j = rig.joint(part)
        except KeyError:
            raise RigError(f"{where}.rotations_deg.{part}", "the rig has no joint of that part") from None
        for k, (a, (lo, hi)) in enumerate(zip(angles, j.limits_deg)):
            if not lo - 1e-6 <= a <= hi + 1e-6:
                raise RigError(f"{where}.rotations_deg.{part}[{k}]", f"{a:g} is outside the limits [{lo:g}, {hi:g}]")


def edited_rig(rig: Rig, part: str, *, pivot=None, parent: str | None = None, limits_deg=None) -> Rig:
    """`rig` with the joint of `part` moved to `pivot`, hung from `parent` or given `limits_deg`
    (three [lo, hi] pairs; [0, 0] locks an axis), its joints reordered so that every parent comes
    before its children, and checked by the project reader's rules (Rig.from_dict). RigError names
    what is wrong: a parent that would make a cycle (the part itself or one of the parts hanging
    from it), a limit out of order, a part the rig has no joint of."""
    index = next((i for i, j in enumerate(rig.joints) if j.part == part), None)
    if index is None:
        raise RigError("rig.joints", f"no joint moves part {part!r}" + (" (it is the root)" if part == rig.root else ""))
    at = f"rig.joints[{index}]"
    joint = rig.joints[index]
    if parent is not None and parent != joint.parent:
        known = {rig.root, *(j.part for j in rig.joints)}
        if parent not in known:
            raise RigError(f"{at}.parent", f"the rig has no part {parent!r}")
        below = {part}
        for j in rig.joints:                       # hierarchy order: a child's parent comes first
            if j.parent in below:
                below.add(j.part)
        if parent in below:
            what = "itself" if parent == part else f"{parent!r}, which hangs from it"
            raise RigError(f"{at}.parent", f"{part!r} cannot hang from {what}: that would make a cycle")
        joint = replace(joint, parent=parent)
    if pivot is not None:
        joint = replace(joint, pivot=tuple(float(c) for c in pivot))
    if limits_deg is not None:
        joint = replace(joint, limits_deg=tuple(tuple(float(a) for a in lim) for lim in limits_deg))
    joints = [*rig.joints[:index], joint, *rig.joints[index + 1:]]
    ordered, placed = [], {rig.root}
    while len(ordered) < len(joints):              # parents first, otherwise in the order they were
        j = next(j for j in joints if j.part not in placed and j.parent in placed)
        ordered.append(j)
        placed.add(j.part)
    return Rig.from_dict(Rig(rig.root, tuple(ordered)).to_dict())


def _name(value, where: str) -> str:
    if not isinstance(value, str) or not value:
        raise RigError(where, f"expected a name, got {value!r}")
    return value


def _numbers(value, n: int, where: str) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise RigError(where, f"expected {n} numbers, got {value!r}")
    out = []
    for v in value:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise RigError(where, f"expected {n} finite numbers, got {value!r}")
        out.append(float(v))
    return tuple(out)


# ------------------------------------------------------------------ building the rig

def _samples(surface) -> np.ndarray:
    (u0, u1), (v0, v1) = surface.domain_u, surface.domain_v
    us = np.linspace(u0, u1, _SAMPLES, endpoint=not surface.periodic_u)
    return surface.evaluate_grid(us, np.linspace(v0, v1, _SAMPLES)).reshape(-1, 3)


def _listed_junction(small: np.ndarray, big: np.ndarray, tol: float) -> np.ndarray:
    """The samples of `small`, the smaller (by bounding box) of two parts that the hull's part
    graph lists as touching, in the band 2 tol deep at its end facing `big` (its top when it is
    the lower one)."""
    z = small[:, 2]
    if z.mean() < big[:, 2].mean():
        return small[z >= z.max() - 2 * tol]
    return small[z <= z.min() + 2 * tol]


def build_rig(model: Model, contact_tol: float | None = None) -> Rig:
    """The rig of a model: a joint for each contact the hierarchy keeps (module docstring).

    Parts the hull's part graph lists as touching (Part.below/above: one part's end cap meets the
    other) meet at the smaller one's end (`_listed_junction`) and are kept first; other parts
    touch where their surfaces come within contact_tol (world units; by default 2 % of the model's
    height) of each other: limbs and drawn parts, whose surfaces cross.
    Raises RigError for a model without parts or with a part that touches no other.
    """
    if not model.parts:
        raise RigError("rig", "the model has no parts")
    pts = [_samples(p.surface) for p in model.parts]
    allpts = np.concatenate(pts)
    tol = contact_tol or 0.02 * float(np.ptp(allpts[:, 2]))
    trees: dict[int, cKDTree] = {}
    lo, hi = (np.array(b) for b in zip(*(bounds(p) for p in pts)))     # numpy reduces (n, 3) slowly
    volume = [float(np.prod(h - l)) for l, h in zip(lo, hi)]              # of the bounding boxes
    listed = {tuple(sorted((i, j))) for i, p in enumerate(model.parts) for j in (*p.below, *p.above)
              if 0 <= j < len(model.parts) and j != i}
    contacts = {}                                  # (i, j) -> (strength, pivot, radius)
    for i in range(len(pts)):
        for j in range(i + 1, len(pts)):
            if (i, j) in listed:
                small, big = (i, j) if volume[i] <= volume[j] else (j, i)
                close, strength = _listed_junction(pts[small], pts[big], tol), 1e9
            elif np.any(lo[i] > hi[j] + tol) or np.any(lo[j] > hi[i] + tol):
                continue                           # boxes farther apart than tol: no sample is near
            else:
                for k in (i, j):
                    if k not in trees:
                        trees[k] = cKDTree(pts[k])
                near_i = np.isfinite(trees[j].query(pts[i], distance_upper_bound=tol)[0])
                near_j = np.isfinite(trees[i].query(pts[j], distance_upper_bound=tol)[0])
                close = np.concatenate([pts[i][near_i], pts[j][near_j]])
                strength = len(close)
            if len(close) >= 3:
                centre = close.mean(axis=0)
                radius = max(float(np.sqrt(((close - centre) ** 2).sum(1).mean())), tol)
                contacts[i, j] = contacts[j, i] = (strength, centre, radius)
    root = int(np.argmax(volume))
    placed, joints = {root}, []
    while len(placed) < len(pts):                  # Prim: the strongest contact out of the tree
        best = max(((s, a, b) for (a, b), (s, _, _) in contacts.items() if a in placed and b not in placed),
                   default=None)
        if best is None:
            loose = sorted(model.parts[k].name for k in range(len(pts)) if k not in placed)
            raise RigError("rig", f"parts that touch no other: {loose}")
        _, a, b = best
        _, centre, radius = contacts[a, b]
        inward = centre - pts[b].mean(axis=0)            # along the child, into the parent
        pivot = centre + PIVOT_DEPTH * radius * inward / (np.linalg.norm(inward) or 1.0)
        joints.append(Joint(model.parts[b].name, model.parts[a].name, tuple(float(c) for c in pivot),
                            blend=(BLEND[0] * radius, BLEND[1] * radius)))
        placed.add(b)
    return Rig(model.parts[root].name, tuple(joints))


# ------------------------------------------------------------------ posing

def euler_matrix(angles_deg) -> np.ndarray:
    """R = Rz(c) Ry(b) Rx(a) for angles (a, b, c) in degrees about the world axes."""
    a, b, c = np.radians(np.asarray(angles_deg, float))
    rx = np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
    ry = np.array([[math.cos(b), 0, math.sin(b)], [0, 1, 0], [-math.sin(b), 0, math.cos(b)]])
    rz = np.array([[math.cos(c), -math.sin(c), 0], [math.sin(c), math.cos(c), 0], [0, 0, 1]])
    return rz @ ry @ rx


def part_transforms(rig: Rig, pose: Pose, rotations: Mapping[str, np.ndarray] | None = None) -> dict[str, np.ndarray]:
    """Each part's rigid transform (4, 4) in `pose`, by forward kinematics down the hierarchy.
    rotations: joint part -> (3, 3) matrices to use instead of the pose's Euler angles (in-betweens)."""
    root = np.eye(4)
    root[:3, 3] = pose.translation
    T = {rig.root: root}
    for j in rig.joints:
        R = rotations[j.part] if rotations is not None and j.part in rotations else euler_matrix(pose.rotation(j.part))
        local = np.eye(4)
        local[:3, :3] = R
        local[:3, 3] = np.asarray(j.pivot) - R @ np.asarray(j.pivot)
        T[j.part] = T[j.parent] @ local
    return T


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


@dataclass(frozen=True)
class PartSkin:
    """One part's control points at rest (N, 3), the parts that move them (itself first) and the
    weights (N, K), rows summing to one."""

    points: np.ndarray
    influences: tuple[str, ...]
    weights: np.ndarray


class Skin:
    """The blend weights of a model's control points under a rig (module docstring)."""

    def __init__(self, model: Model, rig: Rig):
        rig.check_model(model)
        self.model, self.rig = model, rig
        self.parts: dict[str, PartSkin] = {}
        for part in model.parts:
            P = part.surface.control_points.reshape(-1, 3)
            names, cols = [part.name], [None]
            for j in rig.joints:
                if part.name in (j.part, j.parent):
                    d = np.linalg.norm(P - np.asarray(j.pivot), axis=1)
                    inner, outer = j.blend
                    names.append(j.parent if part.name == j.part else j.part)
                    cols.append(0.5 * (1.0 - _smoothstep((d - inner) / max(outer - inner, 1e-12))))
            others = np.stack(cols[1:], axis=1) if len(cols) > 1 else np.zeros((len(P), 0))
            total = others.sum(axis=1, keepdims=True)
            others = np.where(total > 0.5, others * 0.5 / np.maximum(total, 1e-12), others)
            weights = np.concatenate([1.0 - others.sum(axis=1, keepdims=True), others], axis=1)
            self.parts[part.name] = PartSkin(P, tuple(names), weights)

    def posed_points(self, transforms: Mapping[str, np.ndarray], blend: str = "dq") -> dict[str, np.ndarray]:
        """Each part's posed control points (N, 3) for the parts' transforms (4, 4)."""
        return {name: self.posed_part(name, transforms, blend) for name in self.parts}

    def posed_part(self, name: str, transforms: Mapping[str, np.ndarray], blend: str = "dq",
                   index: np.ndarray | None = None) -> np.ndarray:
        """Part `name`'s posed control points (N, 3), or those at `index` (n,) only."""
        ps = self.parts[name]
        T = np.stack([transforms[n] for n in ps.influences])
        if index is None:
            return blend_points(ps.points, ps.weights, T, blend)
        return blend_points(ps.points[index], ps.weights[index], T, blend)


def blend_points(points: np.ndarray, weights: np.ndarray, T: np.ndarray, blend: str = "dq") -> np.ndarray:
    """Points (N, 3) moved by transforms T (K, 4, 4) with weights (N, K): by T[0] alone where its
    weight is one, by the linear or dual-quaternion blend of all elsewhere."""
    if blend not in BLENDS:
        raise ValueError(f"blend: choose one of {', '.join(BLENDS)}, not {blend!r}")
    out = points @ T[0, :3, :3].T + T[0, :3, 3]
    mixed = np.flatnonzero(weights[:, 0] < 1.0)
    if len(mixed):
        P, W = points[mixed], weights[mixed]
        if blend == "linear":
            out[mixed] = np.einsum("nk,nki->ni", W, np.einsum("kij,nj->nki", T[:, :3, :3], P) + T[:, :3, 3])
        else:
            R, t = quat.blend_dual(*quat.dual_from_transform(T), W)
            out[mixed] = np.einsum("nij,nj->ni", R, P) + t
    return out


def posed_model(model: Model, points: Mapping[str, np.ndarray]) -> Model:
    """The model with each part's control points replaced by points[name] (N, 3); z_range follows."""
    parts = []
    for part in model.parts:
        s = part.surface
        P = np.asarray(points[part.name], float).reshape(s.control_points.shape)
        surface = NurbsSurface(s.degree_u, s.degree_v, s.knots_u, s.knots_v, P, s.weights, s.periodic_u, s.periodic_v)
        parts.append(replace(part, surface=surface, z_range=(float(P[..., 2].min()), float(P[..., 2].max()))))
    return replace(model, parts=tuple(parts))


def pose_model(model: Model, rig: Rig, pose: Pose, blend: str = "dq", skin: Skin | None = None) -> Model:
    """The model in `pose` (a new Model; the given one is the rest pose)."""
    skin = skin or Skin(model, rig)
    return posed_model(model, skin.posed_points(part_transforms(rig, pose), blend))
