"""Part tessellation: exact positions, and shading normals without the slices' ripple."""
import numpy as np
import pytest

from toonstudio.core.mesh import MESH_MAX_CHORD_PX, adaptive_grid, part_mesh
from toonstudio.core.model import Part
from toonstudio.reconstruction.build import JUMP_PX, capped_loft
from toonstudio.nurbs import knots

SCALE = 80.0


def rippled_cylinder(seed=0):
    """A unit cylinder lofted from one section a pixel (as a reconstruction is), each section's
    radius off by up to 0.3 px, as the slices of a visual hull are."""
    n, step = 48, 1 / SCALE
    th = 2 * np.pi * np.arange(n) / n
    zs = np.arange(0.0, 2.0, step)
    r = 1.0 + np.random.default_rng(seed).uniform(-0.3, 0.3, len(zs)) / SCALE
    rings = r[:, None, None] * np.stack([np.cos(th), np.sin(th)], 1)[None]
    return capped_loft(rings, zs, step / 2, knots.periodic_uniform(n, 3), 1.0, JUMP_PX / SCALE)


def test_positions_are_the_surface_and_normals_lose_the_ripple():
    s = rippled_cylinder()
    mesh = part_mesh(Part("cyl", s, (0.0, 2.0)), SCALE)
    us, vs = adaptive_grid(s, SCALE, max_chord_px=MESH_MAX_CHORD_PX)        # part_mesh's grid
    grid = s.evaluate_grid(us, vs)
    keep = np.ones(grid.shape[:2], bool)
    keep[1:, 0] = keep[1:, -1] = False                             # each pole is one vertex
    assert np.abs(mesh.vertices - grid[keep]).max() < 1e-5         # the surface's own points
    side = (grid[keep][:, 2] > 0.2) & (grid[keep][:, 2] < 1.8)     # away from the caps
    raw = np.abs(s.normals_grid(us, vs)[keep][side, 2])            # the side is vertical: n_z = 0
    shade = np.abs(mesh.normals[side, 2])
    assert np.median(shade) < 0.3 * np.median(raw), (np.median(shade), np.median(raw))


def test_grid_meshes_are_closed_as_the_weld_finds_them_and_light_only_when_asked():
    """A part's grid mesh claims to be watertight without welding; the weld-and-edge test agrees,
    and reversing the winding flips closed_outward. Its normals are computed on first use."""
    from toonstudio.core.mesh import Mesh, _closed_and_wound

    cyl = rippled_cylinder()
    mesh = part_mesh(Part("cyl", cyl, (0.0, 2.0)), SCALE)
    assert mesh.watertight and mesh.closed_outward
    assert _closed_and_wound(mesh.vertices, mesh.triangles)
    welded = Mesh("w", mesh.vertices, mesh.normals, mesh.triangles)                 # not told
    assert welded.closed_outward
    assert not Mesh("in", mesh.vertices, mesh.normals, mesh.triangles[:, ::-1], watertight=True).closed_outward

    fresh = part_mesh(Part("cyl", cyl, (0.0, 2.0)), SCALE)
    assert "normals" not in fresh.__dict__
    np.testing.assert_array_equal(fresh.normals, mesh.normals)
    assert fresh.normals.shape == fresh.vertices.shape and not fresh.normals.flags.writeable


def test_lit_normals_turn_each_normal_to_its_faces_side():
    """Normals reversed at some vertices (as a reconstruction's near its caps) come back outward;
    the others are left as they are."""
    from toonstudio.core.mesh import Mesh
    from toonstudio.render.primitives import uv_sphere

    s = uv_sphere(n_lat=24, n_lon=48)
    flip = np.random.default_rng(1).random(len(s.vertices)) < 0.2
    mixed = Mesh("mixed", s.vertices, np.where(flip[:, None], -s.normals, s.normals), s.triangles)
    assert mixed.closed_outward and mixed.normal_sign == 0
    np.testing.assert_array_equal(mixed.lit_normals, s.normals)
    np.testing.assert_array_equal(Mesh("in", s.vertices, -s.normals, s.triangles).lit_normals, s.normals)
    assert not mixed.lit_normals.flags.writeable


def test_a_mesh_cannot_be_changed_after_it_is_made():
    import pytest

    from toonstudio.core.mesh import Mesh

    m = Mesh("t", [[0, 0, 0], [1, 0, 0], [0, 1, 0]], lambda: [[0, 0, 1]] * 2, [[0, 1, 2]])
    with pytest.raises(AttributeError):
        m.vertices = np.zeros((3, 3))
    with pytest.raises(ValueError, match="normals"):       # a lazy normal array is checked when made
        m.normals


def test_a_draft_takes_the_finer_mesh_a_part_already_has():
    """MeshCache.part_mesh(reuse_px=...): the mesh made for the finer scale when cached (a draft
    frame on the parts a stroke did not move), else one for the scale asked."""
    from toonstudio.core.mesh import MeshCache

    cache = MeshCache()
    drawn, moved = Part("drawn", rippled_cylinder(1), (0.0, 2.0)), Part("moved", rippled_cylinder(2), (0.0, 2.0))
    fine = cache.part_mesh(drawn, SCALE)
    assert cache.part_mesh(drawn, SCALE / 2, reuse_px=SCALE) is fine
    coarse = cache.part_mesh(moved, SCALE / 2, reuse_px=SCALE)
    assert len(coarse.vertices) < len(fine.vertices)
    assert cache.part_mesh(moved, SCALE / 2) is coarse


def lofted(radius_at, seed=0):
    """A part lofted as a reconstruction is (one section a pixel, control rows every 3, pole
    caps) from sections of radius radius_at(z) (K,) -> (K,) over z in (-1, 1), each off by up to
    0.3 px as the slices of a visual hull are."""
    n, step = 48, 1 / SCALE
    th = 2 * np.pi * np.arange(n) / n
    zs = np.arange(-1 + step / 2, 1, step)
    r = radius_at(zs) + np.random.default_rng(seed).uniform(-0.3, 0.3, len(zs)) / SCALE
    rings = r[:, None, None] * np.stack([np.cos(th), np.sin(th)], 1)[None]
    return capped_loft(rings, zs, step / 2, knots.periodic_uniform(n, 3), 1 / 3, JUMP_PX / SCALE)


def test_a_lofted_ball_is_shaded_with_a_ball_s_normals_up_to_its_poles():
    """The shading smooths the ripple without bending a dome: beyond 30 degrees of latitude the
    normals stay within 2.8 degrees of the sphere's on average (2.0; 3.4 when one Gaussian in rows
    smoothed the whole net, caps included), within 10 everywhere."""
    ball = lofted(lambda z: np.sqrt(np.maximum(1 - z * z, 0.0)))
    mesh = part_mesh(Part("ball", ball, (-1.0, 1.0)), SCALE)
    v, n = mesh.vertices.astype(float), mesh.normals.astype(float)
    off = np.degrees(np.arccos(np.clip((n * v).sum(1) / np.linalg.norm(v, axis=1), -1, 1)))
    high = np.abs(v[:, 2]) >= 0.5
    assert off[high].mean() < 2.8 and off.max() < 10.0, (off[high].mean(), off.max())


def test_normals_turn_across_a_ledge_without_a_crease():
    """Where the loft breaks at a step of the hull (a straight ledge between two pieces), the
    raw normals turn by some 100 degrees from one grid row to the next; the shading normals turn
    by at most 30 degrees a row and 6 degrees a pixel, and away from the ledge a side stays
    vertical."""
    from toonstudio.core.mesh import _shading_normals

    stepped = lofted(lambda z: np.where(z < 0.0, 1.0, 1.15))
    rows, _ = knots.c0_joins(stepped.knots_v, 3)
    assert len(rows) == 4                                          # two caps and the ledge's two joins
    us, vs = adaptive_grid(stepped, SCALE, max_chord_px=MESH_MAX_CHORD_PX)
    z = stepped.evaluate_grid(us, vs)[0, :, 2]
    ledge = (z[:-1] > -0.2) & (z[1:] < 0.2)

    def turns(n):                                                  # between grid rows (nu, nv - 1), degrees
        return np.degrees(np.arccos(np.clip((n[:, 1:] * n[:, :-1]).sum(-1), -1, 1)))
    assert turns(stepped.normals_grid(us, vs))[:, ledge].max() > 80.0
    shade = _shading_normals(stepped, us, vs)
    turn = turns(shade)[:, ledge]
    assert turn.max() < 30.0 and (turn / np.maximum(np.diff(z)[ledge] * SCALE, 1.0)).max() < 6.0
    side = (np.abs(z) > 0.3) & (np.abs(z) < 0.8)
    assert np.median(np.abs(shade[:, side, 2])) < 0.01


def sphere_zone(radius=1.0, n=64, half_deg=70.0):
    """A sphere between latitudes +-half_deg, periodic in u: the u-circle a cubic B-spline through
    n control points (off the circle by under 1e-5 of the radius), the meridian an exact rational
    quadratic arc."""
    from toonstudio.nurbs import NurbsSurface

    h = np.radians(half_deg)
    rho = 3 / (2 + np.cos(2 * np.pi / n))                     # puts the curve's knot points on the circle
    th = 2 * np.pi * np.arange(n) / n
    ring = rho * np.c_[np.cos(th), np.sin(th)]                 # (n, 2)
    r, z = radius * np.array([np.cos(h), 1 / np.cos(h), np.cos(h)]), radius * np.array([-np.sin(h), 0, np.sin(h)])
    pts = np.concatenate([ring[:, None, :] * r[None, :, None], np.broadcast_to(z, (n, 3))[..., None]], -1)
    weights = np.broadcast_to([1.0, np.cos(h), 1.0], (n, 3))
    return NurbsSurface(3, 2, knots.periodic_uniform(n, 3), [0, 0, 0, 1, 1, 1], pts, weights, periodic_u=True)


@pytest.mark.parametrize("tol_px", [0.1, 0.25, 0.5])
def test_chords_stay_within_the_tolerance_of_a_sphere(tol_px):
    """part_mesh's chords along the grid lines are at most tol_px off an exact sphere (and no finer
    than they need be: sqrt(8 R tol_px) long, or max_chord_px); across a cell (its diagonal) the
    two directions' errors add up, to at most twice that."""
    radius, max_chord_px = 1.5, 12.0
    mesh = part_mesh(Part("zone", sphere_zone(radius), (-1.0, 1.0)), SCALE, tol_px, max_chord_px)
    p, tri = mesh.vertices.astype(float), mesh.triangles
    off_px = lambda q: (radius - np.linalg.norm(q, axis=-1)) * SCALE      # noqa: E731  inward, px
    assert np.abs(off_px(p)).max() < 1e-3
    edges = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    mid = off_px(p[edges].mean(1))
    assert mid.max() <= 2.05 * tol_px
    ring = np.abs(p[edges[:, 0], 2] - p[edges[:, 1], 2]) < 1e-6                    # along u
    meridian = np.abs(np.arctan2(p[edges[:, 0], 1], p[edges[:, 0], 0])
                      - np.arctan2(p[edges[:, 1], 1], p[edges[:, 1], 0])) < 1e-6   # along v
    need = min(tol_px, max_chord_px ** 2 / (8 * radius * SCALE))
    for along in (ring, meridian):
        assert 0.6 * need <= mid[along].max() <= 1.05 * tol_px
