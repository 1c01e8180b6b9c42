"""In-betweens (toonstudio.animation.inbetween) and the skinned glTF (toonstudio.animation.gltf)."""
import json
import os
import shutil
import struct
import subprocess
from pathlib import Path

import numpy as np
import pytest

from toonstudio.animation import quat
from toonstudio.animation.frames import animate
from toonstudio.animation.gltf import Y_UP, animation_glb
from toonstudio.animation.inbetween import ease, frame_times, interpolate
from toonstudio.animation.rig import REST, Pose, build_rig, euler_matrix, part_transforms
from tests.animation.figure import figure

WAVE = Pose({"arm_right": (0.0, -70.0, 10.0), "head": (15.0, 0.0, 0.0)}, (0.0, 0.0, 0.05))
UP = Pose({"arm_right": (0.0, -120.0, 0.0), "arm_left": (0.0, 40.0, 0.0)})
ROOT = Path(__file__).resolve().parents[2]
VALIDATOR = Path(os.environ.get("TOONSTUDIO_GLTF_VALIDATOR", ROOT / ".ci" / "node" / "node_modules"))


def test_the_first_and_last_frames_are_the_keys_and_the_via_key_is_passed():
    rig = build_rig(figure())
    times = frame_times(25, "in-out")
    frames = interpolate(rig, [REST, WAVE, UP], times)
    for part in ("arm_right", "arm_left", "head"):
        assert np.allclose(frames[0][0][part], np.eye(3), atol=1e-12)
        assert np.allclose(frames[-1][0][part], euler_matrix(UP.rotation(part)), atol=1e-12)
        assert np.allclose(frames[12][0][part], euler_matrix(WAVE.rotation(part)), atol=1e-9)   # t = 0.5
    assert np.allclose(frames[12][1], WAVE.translation) and np.allclose(frames[-1][1], 0)


def test_slerp_turns_at_a_constant_speed_about_one_axis():
    rig = build_rig(figure())
    frames = interpolate(rig, [REST, UP], np.linspace(0, 1, 11))
    q = quat.from_matrix(np.stack([f[0]["arm_right"] for f in frames]))
    steps = [np.degrees(2 * np.arccos(min(1.0, abs(float(np.dot(a, b)))))) for a, b in zip(q, q[1:])]
    assert np.allclose(steps, 12.0, atol=1e-6)


@pytest.mark.parametrize("keys", [[REST, UP], [REST, WAVE, UP, REST]])
def test_in_betweens_are_continuous(keys):
    model = figure()
    animation = animate(model, build_rig(model), keys, 25, "in-out")
    centres = np.array([[p.surface.control_points.reshape(-1, 3).mean(0) for p in m.parts] for m in animation.models])
    steps = np.linalg.norm(np.diff(centres, axis=0), axis=2)
    moving = steps.mean(axis=0) > 1e-6
    assert moving.any()
    if len(keys) == 2:          # one move: no part's step over twice its mean step
        assert np.all(steps.max(axis=0)[moving] <= 2 * steps.mean(axis=0)[moving]), steps.max(0) / steps.mean(0)
    else:                       # through keys a part may rest and go again: no step over twice its neighbours'
        around = (steps[:-2] + steps[2:]) / 2
        assert np.all(steps[1:-1] <= 2 * around + 1e-9), (steps[1:-1] / np.maximum(around, 1e-12)).max()
    first = {p.name: p.surface.control_points for p in animation.models[0].parts}
    assert all(np.allclose(first[p.name], p.surface.control_points) for p in model.parts)


def test_easing_is_slow_at_the_ends_and_keeps_them():
    t = np.linspace(0, 1, 101)
    for kind in ("linear", "in", "out", "in-out"):
        e = ease(t, kind)
        assert e[0] == 0 and e[-1] == 1 and np.all(np.diff(e) >= 0)
    assert ease(0.1, "in-out") < 0.1 and ease(0.9, "in-out") > 0.9


def _glb(data: bytes):
    length = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20:20 + length])
    return doc, data[20 + length + 8:]


def _read(doc, blob, k):
    acc = doc["accessors"][k]
    view = doc["bufferViews"][acc["bufferView"]]
    dtype = {5126: np.float32, 5123: np.uint16, 5125: np.uint32}[acc["componentType"]]
    width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}[acc["type"]]
    return np.frombuffer(blob, dtype, acc["count"] * width, view["byteOffset"]).reshape(acc["count"], width)


def test_the_gltf_carries_the_rig_and_plays_the_poses(tmp_path):
    model = figure()
    rig = build_rig(model)
    times = frame_times(9, "linear")
    data = animation_glb(model, rig, [REST, WAVE], times, fps=25.0)
    doc, blob = _glb(data)
    (skin,) = doc["skins"]
    assert len(skin["joints"]) == len(model.parts)
    (anim,) = doc["animations"]
    assert len(anim["channels"]) == len(rig.joints) + 1
    # the last frame: every joint's world matrix times its inverse bind matrix is the part's
    # transform of rig.part_transforms, in glTF's y-up frame
    ibm = _read(doc, blob, skin["inverseBindMatrices"]).reshape(-1, 4, 4).transpose(0, 2, 1)
    local = {}
    for k, node in enumerate(doc["nodes"][:len(skin["joints"])]):
        M = np.eye(4)
        M[:3, 3] = node["translation"]
        local[k] = M
    for ch in anim["channels"]:
        out = _read(doc, blob, anim["samplers"][ch["sampler"]]["output"])[-1]
        node = ch["target"]["node"]
        if ch["target"]["path"] == "rotation":
            local[node][:3, :3] = quat.to_matrix(np.r_[out[3], out[:3]])
        else:
            local[node][:3, 3] = out
    parents = {c: k for k, n in enumerate(doc["nodes"]) for c in n.get("children", [])}

    def world(k):
        return local[k] if k not in parents else world(parents[k]) @ local[k]
    T = part_transforms(rig, WAVE)
    C = np.eye(4)
    C[:3, :3] = Y_UP
    for k, name in enumerate([rig.root] + [j.part for j in rig.joints]):
        assert doc["nodes"][k]["name"] == f"joint_{name}"
        assert np.allclose(world(k) @ ibm[k], C @ T[name] @ C.T, atol=1e-5), name
    for mesh in doc["meshes"]:
        w = _read(doc, blob, mesh["primitives"][0]["attributes"]["WEIGHTS_0"])
        assert np.allclose(w.sum(axis=1), 1.0, atol=1e-6)
    trimesh = pytest.importorskip("trimesh")
    path = tmp_path / "wave.glb"
    path.write_bytes(data)
    scene = trimesh.load(path)
    assert len(scene.geometry) == len(model.parts)
    node = shutil.which("node")
    if node is None or not (VALIDATOR / "gltf-validator").is_dir():
        pytest.skip("the Khronos glTF-Validator (node, npm's gltf-validator) is not installed")
    script = ("const v = require('gltf-validator'); const fs = require('fs');"
              "v.validateBytes(new Uint8Array(fs.readFileSync(process.argv[1])))"
              ".then(r => console.log(JSON.stringify(r.issues)));")
    run = subprocess.run([node, "-e", script, str(path)], capture_output=True, text=True, timeout=120,
                         env={**os.environ, "NODE_PATH": str(VALIDATOR)})
    issues = json.loads(run.stdout)
    assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, issues["messages"]


def test_frames_are_posed_when_first_asked_for_and_kept():
    """The app's player asks for a frame a tick: posing them all first held its window (up to a
    second). Each frame is still the model posed at its eased time."""
    from toonstudio.animation.rig import Skin, posed_model

    model = figure()
    rig = build_rig(model)
    animation = animate(model, rig, [REST, WAVE, UP], 9)
    frames = animation.models
    assert len(frames) == 9 and frames._made == {}
    fourth = frames[4]
    assert frames[4] is fourth and frames[-5] is fourth and list(frames._made) == [4]
    rotations, shift = interpolate(rig, [REST, WAVE, UP], animation.times)[4]
    want = posed_model(model, Skin(model, rig).posed_points(part_transforms(rig, Pose({}, tuple(shift)), rotations), "dq"))
    for a, b in zip(fourth.parts, want.parts):
        np.testing.assert_array_equal(a.surface.control_points, b.surface.control_points)
    with pytest.raises(IndexError):
        frames[9]
