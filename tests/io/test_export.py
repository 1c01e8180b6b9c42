"""Exports read back by other programs' readers: 3dm by rhino3dm (OpenNURBS), STEP and IGES by
Open CASCADE, evaluated against our own surfaces; glb by the Khronos glTF-Validator and trimesh;
obj and stl by trimesh."""
import json
import os
import shutil
import struct
import subprocess
from pathlib import Path

import numpy as np
import pytest

from toonstudio.core.frame import ViewFrame
from toonstudio.core.model import Model, ModelView, Part, part_colors
from toonstudio.io.export import ExportOptions, export_meshes, export_model
from toonstudio.io.gltf import srgb_to_linear
from toonstudio.nurbs import NurbsSurface
from toonstudio.nurbs.knots import clamped_uniform, periodic_uniform

ROOT = Path(__file__).resolve().parents[2]
#: the Khronos glTF-Validator (npm's gltf-validator), where .ci/run installs it
GLTF_VALIDATOR = Path(os.environ.get("TOONSTUDIO_GLTF_VALIDATOR", ROOT / ".ci" / "node" / "node_modules"))


def ball(name: str, centre, radius: float, rational: bool = False, seed: int = 0) -> Part:
    """A closed part like a reconstructed one: periodic cubic rings (8 unique points) around z,
    clamped cubic along z, both end rows collapsed to poles; rational with random weights."""
    rng = np.random.default_rng(seed)
    nu, nv = 8, 7
    t = 2 * np.pi * np.arange(nu) / nu
    phi = np.linspace(0, np.pi, nv)
    r = radius * np.sin(phi) * (1 + 0.1 * rng.standard_normal(nv))
    pts = np.stack([np.outer(np.cos(t), r), np.outer(np.sin(t), r),
                    np.broadcast_to(-radius * np.cos(phi), (nu, nv))], axis=-1) + np.asarray(centre, float)
    weights = rng.uniform(0.5, 2.0, (nu, nv)) if rational else None
    surface = NurbsSurface(3, 3, periodic_uniform(nu, 3), clamped_uniform(nv, 3), pts, weights, periodic_u=True)
    return Part(name, surface, (float(pts[..., 2].min()), float(pts[..., 2].max())))


@pytest.fixture(scope="module")
def model() -> Model:
    parts = (ball("body", (0, 0, 1.0), 1.0), ball("head", (0, 0, 2.6), 0.6, rational=True, seed=1),
             ball("hand_left", (1.2, 0.3, 1.4), 0.25, seed=2))
    return Model("tester", parts, (ModelView(ViewFrame(0.0, 256.0, 480.0, 100.0), 512, 512),))


def samples(n: int = 400, seed: int = 7) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return rng.random(n), rng.random(n)


# ---- NURBS ------------------------------------------------------------------------------------

def test_3dm_reads_back_as_the_same_surfaces_named_coloured_on_a_layer(model, tmp_path):
    rhino3dm = pytest.importorskip("rhino3dm")
    path = tmp_path / "m.3dm"
    assert export_model(model, "3dm", path) == [path]
    doc = rhino3dm.File3dm.Read(str(path))
    assert [o.Attributes.Name for o in doc.Objects] == [p.name for p in model.parts]
    us, vs = samples()
    for obj, part in zip(doc.Objects, model.parts):
        srf = obj.Geometry
        assert isinstance(srf, rhino3dm.NurbsSurface) and srf.IsValid
        assert srf.IsPeriodic(0) and not srf.IsPeriodic(1), "the seam stays periodic"
        assert srf.IsRational == part.surface.rational
        theirs = np.array([[(p := srf.PointAt(u, v)).X, p.Y, p.Z] for u, v in zip(us, vs)])
        assert np.abs(theirs - part.surface.evaluate(us, vs)).max() < 1e-9
        assert obj.Attributes.ObjectColor[:3] == tuple(round(255 * c) for c in part_colors(model.parts)[part.name])
        assert doc.Layers[obj.Attributes.LayerIndex].Name == "tester"


def _occt_faces(shape):
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS
    explorer, faces = TopExp_Explorer(shape, TopAbs_FACE), []
    while explorer.More():
        faces.append(TopoDS.Face(explorer.Current()))
        explorer.Next()
    return faces


def _count(shape, kind) -> int:
    from OCP.TopExp import TopExp_Explorer
    explorer, n = TopExp_Explorer(shape, kind), 0
    while explorer.More():
        n += 1
        explorer.Next()
    return n


@pytest.mark.parametrize("fmt", ["step", "iges"])
def test_step_and_iges_read_back_by_open_cascade_as_the_same_surfaces(model, tmp_path, fmt):
    pytest.importorskip("OCP")
    from OCP.BRep import BRep_Tool
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.IGESControl import IGESControl_Reader
    from OCP.STEPControl import STEPControl_Reader
    from OCP.TopAbs import TopAbs_SOLID

    path = tmp_path / f"m.{fmt}"
    export_model(model, fmt, path)
    reader = STEPControl_Reader() if fmt == "step" else IGESControl_Reader()
    assert reader.ReadFile(str(path)) == IFSelect_RetDone
    reader.TransferRoots()
    shape = reader.OneShape()
    faces = _occt_faces(shape)
    assert len(faces) == len(model.parts), "one B-spline face a part"
    if fmt == "step":
        assert _count(shape, TopAbs_SOLID) == len(model.parts), "each part closed by its poles: a solid"
    us, vs = samples()
    for face, part in zip(faces, model.parts):
        srf = BRep_Tool.Surface_s(face)
        assert srf.IsUPeriodic() or fmt == "iges"      # IGES 128 has no periodic flag to keep
        theirs = np.array([[(p := srf.Value(float(u), float(v))).X(), p.Y(), p.Z()] for u, v in zip(us, vs)])
        assert np.abs(theirs - part.surface.evaluate(us, vs)).max() < 1e-9
    text = path.read_bytes()
    assert all(p.name.encode() in text for p in model.parts), "the parts' names are in the file"


def test_step_without_open_cascade_says_how_to_install_it(model, tmp_path, monkeypatch):
    from toonstudio.io import step
    monkeypatch.setattr(step, "occt_available", lambda: False)
    with pytest.raises(step.CadUnavailable, match=r"pip install 'toonstudio\[cad\]'"):
        export_model(model, "step", tmp_path / "m.step")
    assert not (tmp_path / "m.step").exists()


# ---- meshes -----------------------------------------------------------------------------------

def test_glb_is_valid_gltf_with_coloured_materials_named_nodes_and_a_y_up_root(model, tmp_path):
    trimesh = pytest.importorskip("trimesh")
    path = tmp_path / "m.glb"
    export_model(model, "glb", path)
    data = path.read_bytes()
    magic, version, length = struct.unpack_from("<4sII", data)
    assert (magic, version, length) == (b"glTF", 2, len(data))
    doc = json.loads(data[20:20 + struct.unpack_from("<I", data, 12)[0]])
    root = doc["nodes"][doc["scenes"][0]["nodes"][0]]
    assert root["rotation"] == pytest.approx([-np.sqrt(0.5), 0, 0, np.sqrt(0.5)])
    assert [doc["nodes"][i]["name"] for i in root["children"]] == [p.name for p in model.parts]
    for mesh, part in zip(doc["meshes"], model.parts):
        material = doc["materials"][mesh["primitives"][0]["material"]]
        expected = [srgb_to_linear(c) for c in part_colors(model.parts)[part.name]] + [1.0]
        assert material["pbrMetallicRoughness"]["baseColorFactor"] == pytest.approx(expected, abs=1e-6)
    scene = trimesh.load(path)
    assert sorted(scene.geometry) == sorted(p.name for p in model.parts)
    lo, hi = scene.bounds
    assert hi[1] - lo[1] > hi[2] - lo[2], "the figure stands along +y"


def test_glb_passes_the_khronos_gltf_validator(model, tmp_path):
    node = shutil.which("node")
    if node is None or not (GLTF_VALIDATOR / "gltf-validator").is_dir():
        pytest.skip("the Khronos glTF-Validator (node, npm's gltf-validator) is not installed; .ci/run installs it")
    path = tmp_path / "m.glb"
    export_model(model, "glb", path)
    script = ("const v = require('gltf-validator'); const fs = require('fs');"
              "v.validateBytes(new Uint8Array(fs.readFileSync(process.argv[1])))"
              ".then(r => console.log(JSON.stringify(r.issues)));")
    run = subprocess.run([node, "-e", script, str(path)], capture_output=True, text=True, timeout=120,
                         env={**os.environ, "NODE_PATH": str(GLTF_VALIDATOR)})
    assert run.returncode == 0, run.stderr
    issues = json.loads(run.stdout)
    assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, issues["messages"]


def test_obj_has_its_materials_and_stands_y_up_unless_asked_for_z(model, tmp_path):
    trimesh = pytest.importorskip("trimesh")
    export_model(model, "obj", tmp_path / "m.obj")
    assert (tmp_path / "m.mtl").is_file()
    scene = trimesh.load(tmp_path / "m.obj", group_material=False, split_object=True)
    meshes = export_meshes(model)
    colours = {tuple(np.round(np.asarray(g.visual.material.diffuse[:3]) / 255, 2)) for g in scene.geometry.values()}
    assert colours == {tuple(np.round(c, 2)) for c in part_colors(model.parts).values()}
    merged = trimesh.load(tmp_path / "m.obj", force="mesh", process=False)
    assert len(merged.faces) == sum(len(m.triangles) for m in meshes)
    world = np.concatenate([m.vertices for m in meshes])
    lo, hi = world.min(0), world.max(0)
    assert np.allclose(merged.bounds, [[lo[0], lo[2], -hi[1]], [hi[0], hi[2], -lo[1]]], atol=1e-5), \
        "world z is up, along y"
    export_model(model, "obj", tmp_path / "z.obj", ExportOptions(up="z"))
    kept = trimesh.load(tmp_path / "z.obj", force="mesh", process=False)
    assert np.allclose(kept.bounds, [lo, hi], atol=1e-5)


def test_stl_is_binary_closed_and_outward_merged_or_a_file_a_part(model, tmp_path):
    trimesh = pytest.importorskip("trimesh")
    meshes = export_meshes(model)
    export_model(model, "stl", tmp_path / "m.stl")
    data = (tmp_path / "m.stl").read_bytes()
    count = struct.unpack_from("<I", data, 80)[0]
    assert count == sum(len(m.triangles) for m in meshes) and len(data) == 84 + 50 * count, "binary STL"
    merged = trimesh.load(tmp_path / "m.stl")
    assert merged.is_watertight and merged.volume > 0
    files = export_model(model, "stl", tmp_path / "s.stl", ExportOptions(split=True))
    assert [f.name for f in files] == [f"s-{p.name}.stl" for p in model.parts]
    for f, mesh in zip(files, meshes):
        part = trimesh.load(f)
        assert part.is_watertight and part.volume > 0 and len(part.faces) == len(mesh.triangles)


def test_density_follows_the_chord_tolerance_or_the_segments(model):
    coarse, fine = (export_meshes(model, tolerance=t) for t in (0.01, 0.0025))
    for c, f in zip(coarse, fine):
        assert 2.5 < len(f.triangles) / len(c.triangles) < 6, "a quarter of the tolerance: about 4x the triangles"
    body = model.parts[0].surface
    (mesh, *_), nu, nv = export_meshes(model, segments=(24, 12)), 24, 12
    assert len(mesh.vertices) == nu * (nv - 2) + 2, "rings of 24 between two poles"
    assert np.allclose(mesh.vertices[0], body.evaluate(0.0, 0.0), atol=1e-6)


@pytest.mark.parametrize("fmt,options,message", [
    ("3dm", ExportOptions(tolerance=0.1), "--tolerance"),
    ("step", ExportOptions(up="y"), "--up"),
    ("glb", ExportOptions(up="z"), "--up"),
    ("obj", ExportOptions(split=True), "--split"),
    ("ply", ExportOptions(), "--format"),
])
def test_options_that_do_not_apply_are_refused(model, tmp_path, fmt, options, message):
    with pytest.raises(ValueError, match=message):
        export_model(model, fmt, tmp_path / "m", options)


@pytest.mark.parametrize("kwargs", [{"tolerance": 0.0}, {"tolerance": float("nan")}, {"segments": (2, 10)},
                                    {"tolerance": 0.1, "segments": (8, 8)}, {"up": "x"}])
def test_bad_option_values_are_refused(kwargs):
    with pytest.raises(ValueError, match="--"):
        ExportOptions(**kwargs)


def test_existing_files_are_kept_unless_forced(model, tmp_path):
    for name in ("m.obj", "m.mtl"):
        (tmp_path / name).write_text("mine")
    with pytest.raises(FileExistsError, match="--force"):
        export_model(model, "obj", tmp_path / "m.obj")
    assert (tmp_path / "m.obj").read_text() == (tmp_path / "m.mtl").read_text() == "mine"
    export_model(model, "obj", tmp_path / "m.obj", ExportOptions(force=True))
    assert (tmp_path / "m.obj").read_text().startswith("# toonstudio")
    assert sorted(os.listdir(tmp_path)) == ["m.mtl", "m.obj"], "no temporary files left"
