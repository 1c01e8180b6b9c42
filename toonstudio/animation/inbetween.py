"""In-betweens: the poses between key poses (issue 16, item 3).

Between two keys every joint's rotation is interpolated by slerp (Shoemake, *Animating rotation
with quaternion curves*, SIGGRAPH 1985, §3): the shortest arc at constant angular speed, so a
joint turns once, about one axis. Through more keys it follows Shoemake's spherical spline
(`squad`, §6, with the inner control quaternions of Shoemake's "Quaternion calculus for
animation", SIGGRAPH 1987 course notes; its inner slerps keep the arc of the keys' signs, not
the shorter one, or a spline through a turn over 90 degrees jumps to the other side): C1 at the keys, so a limb does not stop and restart at a
key in passing. The root's translation goes along a Catmull-Rom spline through the keys (linear
between two). Easing reparametrises time: the keys sit at equal spacing of the eased time.
The first frame is the first key and the last frame the last key, exactly.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from . import quat
from .rig import Pose, Rig, euler_matrix

EASES = ("linear", "in", "out", "in-out")


def ease(t: np.ndarray, kind: str = "in-out") -> np.ndarray:
    """Eased time in [0, 1]: linear; in (t^2, slow start); out (1 - (1 - t)^2); in-out (the
    smoothstep 3t^2 - 2t^3, slow at both ends, whose speed peaks at 1.5 times the mean)."""
    t = np.clip(np.asarray(t, float), 0.0, 1.0)
    if kind == "linear":
        return t
    if kind == "in":
        return t * t
    if kind == "out":
        return 1 - (1 - t) ** 2
    if kind == "in-out":
        return t * t * (3 - 2 * t)
    raise ValueError(f"--ease: choose one of {', '.join(EASES)}, not {kind!r}")


def _squad_inner(q_prev: np.ndarray, q: np.ndarray, q_next: np.ndarray) -> np.ndarray:
    """Shoemake's inner quaternion s_i = q_i exp(-(log(q_i^-1 q_{i+1}) + log(q_i^-1 q_{i-1})) / 4)."""
    inv = quat.conjugate(q)
    return quat.multiply(q, quat.exp(-(quat.log(quat.multiply(inv, q_next)) + quat.log(quat.multiply(inv, q_prev))) / 4))


def _aligned(qs: np.ndarray) -> np.ndarray:
    """Keys on one side of the quaternion sphere, each the nearer of +-q to the one before."""
    qs = qs.copy()
    for i in range(1, len(qs)):
        if np.dot(qs[i], qs[i - 1]) < 0:
            qs[i] = -qs[i]
    return qs


def interpolate(rig: Rig, keys: Sequence[Pose], times: np.ndarray) -> list[tuple[dict[str, np.ndarray], np.ndarray]]:
    """The rotations (joint part -> (3, 3)) and root translation (3,) at eased times in [0, 1],
    the keys at equal spacing: time k / (K - 1) is key k."""
    if len(keys) < 2:
        raise ValueError("in-betweens need two key poses at least")
    n = len(keys) - 1
    q = {j.part: _aligned(quat.from_matrix(np.stack([euler_matrix(k.rotation(j.part)) for k in keys])))
         for j in rig.joints}
    inner = {}
    for part, qs in q.items():                      # ends repeat: the spline starts and stops tangent to the chord
        ext = np.concatenate([qs[:1], qs, qs[-1:]])
        inner[part] = np.stack([_squad_inner(ext[i], ext[i + 1], ext[i + 2]) for i in range(len(qs))])
    shifts = np.array([k.translation for k in keys], float)
    frames = []
    for t in np.asarray(times, float):
        s = min(int(t * n), n - 1)                  # the segment, and the time within it
        u = t * n - s
        rotations = {}
        for part, qs in q.items():
            if n == 1:
                r = quat.slerp(qs[0], qs[1], u)
            else:                                    # squad(q_s, q_s+1, s_s, s_s+1; u)
                a = quat.slerp(qs[s], qs[s + 1], u)
                b = quat.slerp(inner[part][s], inner[part][s + 1], u, shortest=False)
                r = quat.slerp(a, b, 2 * u * (1 - u), shortest=False)
            rotations[part] = quat.to_matrix(r)
        p0, p1 = shifts[max(s - 1, 0)], shifts[min(s + 2, n)]
        a, b = shifts[s], shifts[s + 1]
        m0, m1 = (b - p0) / 2, (p1 - a) / 2           # Catmull-Rom tangents (the ends: one-sided)
        h = np.array([2 * u ** 3 - 3 * u ** 2 + 1, u ** 3 - 2 * u ** 2 + u, -2 * u ** 3 + 3 * u ** 2, u ** 3 - u ** 2])
        shift = h[0] * a + h[1] * m0 + h[2] * b + h[3] * m1 if n > 1 else a + (b - a) * u
        frames.append((rotations, shift))
    return frames


def frame_times(frames: int, kind: str = "in-out") -> np.ndarray:
    """`frames` eased times from 0 to 1, both ends included."""
    if int(frames) != frames or frames < 2:
        raise ValueError(f"--frames: at least 2 frames, got {frames!r}")
    return ease(np.linspace(0.0, 1.0, int(frames)), kind)
