"""Render outputs and plumbing: SVG, turntables, contact sheets, the render CLI, mesh density and caches."""
import subprocess
import sys
import xml.dom.minidom

import numpy as np
import pytest
from render_shapes import nurbs_sphere, one_part_model

from toonstudio.core.mesh import MESH_MAX_CHORD_PX, MESH_TOL_PX, MeshCache, model_meshes, part_mesh, tessellation_level
from toonstudio.render.lines import Stroke, boundary_dots, boundary_polylines
from toonstudio.render.model_views import camera_for
from toonstudio.render.svg import lines_svg, path_data, read_svg_paths, simplify
from toonstudio.render.turntable import render_turntable, turntable_angles, write_video


def test_simplify_keeps_shape_within_tolerance():
    t = np.linspace(0, np.pi, 400)
    xy = np.stack([100 + 50 * np.cos(t), 100 + 50 * np.sin(t)], 1)
    s = simplify(xy, 0.05)
    assert 10 < len(s) < 100 and np.array_equal(s[[0, -1]], xy[[0, -1]])
    r = np.hypot(*(s - 100).T)
    assert np.abs(r - 50).max() < 1e-4                     # kept points are original points
    # every dropped point lies within tolerance of the chord that replaces it
    near = np.linalg.norm(xy[None] - s[:, None], axis=-1)               # (kept, all)
    assert near.min(1).max() < 1e-4                                     # (to float32 rounding)
    kept = near.argmin(1).tolist()
    assert kept == sorted(kept) and kept[0] == 0 and kept[-1] == len(xy) - 1
    worst = 0.0
    for i, j in zip(kept[:-1], kept[1:]):
        a, b, q = xy[i], xy[j], xy[i:j + 1]
        t = np.clip(((q - a) @ (b - a)) / ((b - a) @ (b - a)), 0, 1)
        worst = max(worst, np.linalg.norm(q - (a + t[:, None] * (b - a)), axis=1).max())
    assert 0.01 < worst <= 0.05 + 1e-4                     # within tol (float32 rounding), and tol was used


def test_svg_document_and_bezier_paths():
    xy = np.array([[10.0, 10], [20, 12], [30, 10], [40, 15]])
    strokes = [Stroke(0, xy), Stroke(2, xy + 5)]
    text = lines_svg(strokes, 64, 48, 1.5, part_names=["head", "x", "arm & hand"], bezier=True, title="a <b>")
    doc = xml.dom.minidom.parseString(text)
    svg = doc.documentElement
    assert svg.getAttribute("viewBox") == "0 0 64 48" and svg.getAttribute("width") == "64"
    groups = [g.getAttribute("id") for g in doc.getElementsByTagName("g") if g.getAttribute("id")]
    assert groups == ["head", "arm & hand"]
    assert 'stroke-width="1.5"' in text
    pts = read_svg_paths(text)
    assert len(pts) == 2 and np.allclose(pts[0][0], xy[0]) and np.allclose(pts[0][-1], xy[-1])
    assert path_data(xy).startswith("M10,10 L20,12")


def test_boundary_polylines_chain_the_cracks_around_a_square():
    ids = np.zeros((20, 30), np.int32)
    ids[5:12, 8:20] = 1                                    # a 12 x 7 px square of part 1 in part 0
    dots = boundary_dots(ids, np.ones(ids.shape), 0.1, 1)
    (loop,) = boundary_polylines(dots)
    assert len(dots) == 2 * (12 + 7) and len(loop) == len(dots) + 1 and np.array_equal(loop[0], loop[-1])
    assert {tuple(p) for p in loop} == {tuple(p) for p in dots}
    assert np.abs(np.diff(loop, axis=0)).sum(1).max() <= 1.0 + 1e-9        # neighbours along the chain
    # every point lies on the square's outline: columns 8 .. 20, rows 5 .. 12 (pixel edges)
    x, y = loop.T
    on_side = np.minimum.reduce([np.abs(x - 8), np.abs(x - 20), np.abs(y - 5), np.abs(y - 12)])
    assert on_side.max() == 0 and x.min() >= 8 and x.max() <= 20 and y.min() >= 5 and y.max() <= 12
    assert boundary_polylines(np.zeros((0, 2))) == []


@pytest.mark.parametrize("elevation", [0.0, 25.0])
def test_svg_has_the_part_boundary_where_two_parts_meet(model_renderer, elevation):
    # two unit spheres, centres 1.2 apart on the z axis, cross in the circle z = 1.6, radius 0.8
    model = one_part_model([nurbs_sphere(1.0, (0, 0, 1.0)), nurbs_sphere(1.0, (0, 0, 2.2))],
                           width=256, height=256, axis_x=128, baseline_y=240, scale=60)
    camera = camera_for(model, 30.0, 0, None, elevation)
    drawing = model_renderer.render_lines(model, camera)
    text = lines_svg(drawing.strokes, 256, 256, boundaries=drawing.boundaries)
    group = text[text.index('<g id="part-boundaries">'):]
    pts = np.concatenate(read_svg_paths(group[:group.index("</g>")]))
    t = np.linspace(0, 2 * np.pi, 4000)
    circle = camera.project(np.stack([0.8 * np.cos(t), 0.8 * np.sin(t), np.full_like(t, 1.6)], 1))
    dist = np.linalg.norm(pts[:, None] - circle[None], axis=2).min(1)
    assert dist.max() <= 1.0, dist.max()
    # it spans the visible (front) half of the junction: nearly the circle's full width
    assert np.ptp(pts[:, 0]) >= 0.85 * 2 * 0.8 * 60
    assert len(read_svg_paths(text)) == len(drawing.strokes) + len(read_svg_paths(group[:group.index("</g>")]))


def test_turntable_frames_and_gif(model_renderer, tmp_path):
    imageio = pytest.importorskip("imageio.v3")
    model = one_part_model([nurbs_sphere(1.0, (0.3, 0, 1.4))], width=96, height=96, axis_x=48, baseline_y=90, scale=30)
    result = render_turntable(model_renderer, model, 6, tmp_path, "shaded", start_deg=10)
    assert result["angles"] == [10, 70, 130, 190, 250, 310]
    assert [p.name for p in result["frames"]] == [f"shaded_turntable_{k:03d}.png" for k in range(6)]
    frames = imageio.imread(result["video"], index=None)
    assert frames.shape[:3] == (6, 96, 96)
    # the off-axis sphere moves across the frames
    cols = [np.nonzero(f[..., :3].min(-1).min(0) < 200)[0].mean() for f in frames]
    assert np.ptp(cols) > 10
    with pytest.raises(ValueError, match="--turntable"):
        turntable_angles(0)


def test_turntable_mp4_has_every_frame(model_renderer, tmp_path):
    imageio = pytest.importorskip("imageio.v3")
    model = one_part_model([nurbs_sphere(1.0, (0.3, 0, 1.4))], width=96, height=80, axis_x=48, baseline_y=76, scale=25)
    result = render_turntable(model_renderer, model, 7, tmp_path, "toon", video="mp4")
    assert result["video"].name == "toon_turntable.mp4"
    frames = imageio.imread(result["video"], index=None, plugin="FFMPEG")
    assert frames.shape == (7, 80, 96, 3)
    # each decoded frame is its PNG (H.264 is lossy: compare the mean difference)
    for png, frame in zip(result["frames"], frames):
        assert np.abs(imageio.imread(png)[..., :3].astype(float) - frame).mean() < 6
    # odd sizes are padded by one pixel (H.264 wants even sizes)
    write_video(tmp_path / "odd.mp4", [np.zeros((9, 11, 3), np.uint8)] * 3)
    assert imageio.imread(tmp_path / "odd.mp4", index=None, plugin="FFMPEG").shape == (3, 10, 12, 3)


def test_mp4_without_imageio_ffmpeg_says_what_to_install(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)      # import fails as if not installed
    with pytest.raises(RuntimeError, match="imageio-ffmpeg"):
        write_video(tmp_path / "t.mp4", [np.zeros((8, 8, 3), np.uint8)] * 2)
    assert not list(tmp_path.iterdir())


def test_tessellation_follows_pixel_size_and_is_cached():
    s = nurbs_sphere(1.0, (0, 0, 1))
    model = one_part_model([s])
    small, big = part_mesh(model.parts[0], 20), part_mesh(model.parts[0], 200)
    assert len(big.triangles) > 5 * len(small.triangles)
    # at the requested size, edges are at most MESH_MAX_CHORD_PX long and their midpoints about MESH_TOL_PX off
    for m, px in ((small, 20), (big, 200)):
        v = m.vertices[m.triangles].astype(float)                      # (T, 3, 3)
        edges = np.roll(v, -1, axis=1) - v
        assert np.linalg.norm(edges, axis=2).max() * px <= MESH_MAX_CHORD_PX * np.sqrt(2) + 0.5   # quad diagonals
        mid = 0.5 * (v + np.roll(v, -1, axis=1)) - (0, 0, 1)
        assert (1 - np.linalg.norm(mid, axis=2)).max() * px <= 2 * MESH_TOL_PX + 0.05   # diagonals: 2 tol
    cache = MeshCache()
    a = model_meshes(model, 100, cache)[0]
    assert model_meshes(model, 101, cache)[0] is a          # same zoom level: same mesh
    assert tessellation_level(100) >= 100 and tessellation_level(100) < 100 * 2 ** 0.25
    assert model_meshes(model, 160, cache)[0] is not a
    s.control_points = s.control_points * 1.1                # an edit invalidates
    assert model_meshes(model, 100, cache)[0] is not a
    assert model_meshes(model, 100, None)[0] is not model_meshes(model, 100, None)[0]


def test_mesh_cache_is_bounded():
    model = one_part_model([nurbs_sphere(1.0)])
    cache = MeshCache(max_vertices=1)
    model_meshes(model, 50, cache)
    model_meshes(model, 100, cache)
    assert len(cache._items) == 1


def toonstudio(*args):
    return subprocess.run([sys.executable, "-m", "toonstudio", *map(str, args)], capture_output=True, text=True,
                          timeout=300)


@pytest.fixture(scope="module")
def sample_model_path(tmp_path_factory, bruno):
    from toonstudio.io.model_json import save_model

    path = tmp_path_factory.mktemp("model") / "model.json"
    save_model(bruno.model, path)
    return path


def test_cli_render_lines_svg_sheet_turntable(sample_model_path, tmp_path, cli):
    out = tmp_path / "r"
    run = toonstudio("render", sample_model_path, "--angles", "0,22.5", "--mode", "lines", "--svg", "--elevation", "10",
                     "--line-width", "1.5", "--contact-sheet", "--turntable", "4", "--size", "96x96", "--out", out)
    assert run.returncode == 0, run.stderr
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted(["lines_0.0_e10.0.png", "lines_0.0_e10.0.svg", "lines_22.5_e10.0.png", "lines_22.5_e10.0.svg",
                            "lines_contact_sheet_e10.0.png", "lines_turntable.gif"]
                           + [f"lines_turntable_{k:03d}.png" for k in range(4)])
    svg = (out / "lines_0.0_e10.0.svg").read_text()
    assert 'viewBox="0 0 96 96"' in svg and 'stroke-width="1.5"' in svg and "<path" in svg
    run = cli("render", sample_model_path, "--turntable", "3", "--mode", "mask", "--turntable-video", "none",
              "--size", "64x64", "--out", tmp_path / "t")
    assert run.returncode == 0, run.stderr
    assert sorted(p.name for p in (tmp_path / "t").iterdir()) == [f"mask_turntable_{k:03d}.png" for k in range(3)]
    run = cli("render", sample_model_path, "--angles=-0,0,360,0", "--mode", "mask", "--size", "64x64",
              "--out", tmp_path / "a")
    assert run.returncode == 0, run.stderr              # -0 is 0, given twice: one file; 360 has its own
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == ["mask_0.0.png", "mask_360.0.png"]


@pytest.mark.parametrize("args,fragment", [
    (("--mode", "shaded", "--svg", "--angles", "0"), "--svg"),
    (("--angles", "0", "--line-width", "0"), "--line-width"),
    (("--angles", "0", "--elevation", "100"), "--elevation"),
    (("--turntable", "0",), "--turntable"),
    (("--turntable", "1000000",), "from 1 to 3600"),
    (("--turntable", "3600", "--size", "8192x8192"), "GB for the gif"),      # refused before it renders
    (("--angles", "nan"), "--angles: nan is out of range"),
    (("--angles", "0,inf"), "--angles: inf is out of range"),
    (("--angles", "0,,90"), "--angles: expected numbers separated by commas, got '0,,90'"),   # was 0 and 90
    (("--angles", "0,0.04", "--mode", "mask"), "would both be written as mask_0.0.png"),
    ((), "--angles"),
])
def test_cli_render_rejects_bad_flags(sample_model_path, tmp_path, args, fragment, cli):
    run = cli("render", sample_model_path, "--out", tmp_path / "r", *args)
    assert run.returncode == 2 and fragment in run.stderr and "Traceback" not in run.stderr, run.stderr


def test_contact_sheet_marks_input_angles(model_renderer, bruno):
    from toonstudio.render.model_views import contact_sheet

    model = bruno.model
    tiles = [(f"{a} deg", model_renderer.render(model, camera_for(model, a, 0, (64, 64)), "lines"), a in (0, 45))
             for a in (0, 22.5, 45)]
    sheet = contact_sheet(tiles, columns=3, tile_px=64)
    assert sheet.shape == (64 + 28, 3 * 64, 3)
    blue = ((sheet[..., 2] > 150) & (sheet[..., 0] < 80))[:64]        # frames (labels may overflow)
    assert blue[:, :64].any() and not blue[:, 64:128].any() and blue[:, 128:].any()


def test_contour_cache_reuses_and_bounds():
    from toonstudio.render.lines import ContourCache

    s = nurbs_sphere(1.0)
    cache = ContourCache(max_bytes=1)
    g = cache.grid(s, 100)
    assert cache.grid(s, 101) is g                         # same level
    assert cache.grid(s, 300) is not g and len(cache._items) == 1
    s.control_points = s.control_points * 1.01
    assert cache.grid(s, 300) is not cache.grid(nurbs_sphere(1.0), 300)
