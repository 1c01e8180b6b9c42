"""§3.1 minimal displacement under point constraints, against closed forms and dense least squares."""
import numpy as np
import pytest

from toonstudio.refinement.deform import Energy, SurfaceDeformer, closest_points, move_points
from toonstudio.nurbs import NurbsSurface
from toonstudio.nurbs import knots as kn


def cylinder(nu=40, nv=30, radius=1.0, height=2.0, pole=False):
    th = np.arange(nu) / nu * 2 * np.pi
    z = np.linspace(0, height, nv)
    r = np.full(nv, radius)
    if pole:
        r[-1] = 0.0
    P = np.stack([np.cos(th)[:, None] * r, np.sin(th)[:, None] * r, np.broadcast_to(z, (nu, nv))], -1)
    return NurbsSurface(3, 3, kn.periodic_uniform(nu, 3), kn.clamped_uniform(nv, 3), P, periodic_u=True)


def dense_rows(surface, u, v):
    """R (m, nu*nv) from the kernel's dense basis matrices (a different code path from deform)."""
    bu = surface.basis(0, np.asarray(u, float))[0]
    bv = surface.basis(1, np.asarray(v, float))[0]
    return np.einsum("mi,mj->mij", bu, bv).reshape(len(u), -1)


def test_single_point_is_met_and_equals_the_closed_form():
    s = cylinder()
    u, v = 0.3141, 0.4321
    target = s.evaluate([u], [v])[0] + [0.07, -0.03, 0.05]
    moved, sol = move_points(s, [u], [v], [target])
    assert np.abs(moved.evaluate([u], [v])[0] - target).max() < 1e-9
    R = dense_rows(s, [u], [v])[0]
    delta = target - s.evaluate([u], [v])[0]
    closed = (R[:, None] * delta[None, :] / np.sum(R ** 2)).reshape(s.shape + (3,))
    assert np.abs(sol.displacement - closed).max() < 1e-12
    assert np.abs(moved.control_points - s.control_points - closed).max() < 1e-12
    assert sol.moved == 16


def test_many_points_equal_the_dense_minimum_norm_solution():
    s = cylinder(nu=12, nv=9)
    rng = np.random.default_rng(1)
    u, v = rng.random(15), rng.random(15)
    targets = s.evaluate(u, v) + 0.02 * rng.normal(size=(15, 3))
    moved, sol = move_points(s, u, v, targets)
    assert np.abs(moved.evaluate(u, v) - targets).max() < 1e-9
    R = dense_rows(s, u, v)
    D = np.linalg.lstsq(R, targets - s.evaluate(u, v), rcond=None)[0]   # minimum norm
    assert np.abs(sol.displacement.reshape(-1, 3) - D).max() < 1e-9


def test_projected_constraints_move_only_within_the_view_plane():
    s = cylinder()
    t = np.radians(30)
    right, down = np.array([np.cos(t), np.sin(t), 0.0]), np.array([0.0, 0.0, -1.0])
    u, v = np.array([0.1, 0.12]), np.array([0.5, 0.55])
    rhs = np.array([0.05, 0.0, 0.04, 0.01])
    sol = SurfaceDeformer(s).solve(u, v, [0, 0, 1, 1], [right, down, right, down], rhs)
    assert np.abs(sol.residual).max() < 1e-12
    depth = np.array([-np.sin(t), np.cos(t), 0.0])
    assert np.abs(sol.displacement @ depth).max() < 1e-12


def test_a_pole_stays_closed():
    s = cylinder(pole=True)
    u, v = 0.2, 0.97
    target = s.evaluate([u], [v])[0] + [0.0, 0.0, 0.1]
    moved, sol = move_points(s, [u], [v], [target])
    assert np.abs(moved.evaluate([u], [v])[0] - target).max() < 1e-9
    top = moved.control_points[:, -1]
    assert np.ptp(top, axis=0).max() == 0.0
    assert np.abs(top[0] - s.control_points[0, -1]).max() > 1e-6      # the pole moved, as one


@pytest.mark.parametrize("kind", ["membrane", "thin_plate"])
def test_smooth_variants_meet_the_constraints_with_a_smoother_net(kind):
    s = cylinder()
    u, v = np.array([0.25, 0.26]), np.array([0.5, 0.52])
    targets = s.evaluate(u, v) + [[0.1, 0.0, 0.0], [0.1, 0.0, 0.0]]
    minimal, sol0 = move_points(s, u, v, targets)
    smooth, sol1 = move_points(s, u, v, targets, Energy(kind, alpha=10.0, ring=8))
    assert np.abs(smooth.evaluate(u, v) - targets).max() < 1e-9
    assert sol1.moved > sol0.moved

    def bending(d):
        d = d.reshape(s.shape + (3,))
        return (np.diff(d, 2, axis=0) ** 2).sum() + (np.diff(d, 2, axis=1) ** 2).sum()

    assert bending(sol1.displacement) < 0.5 * bending(sol0.displacement)


def test_conflicting_and_duplicate_constraints_compromise_without_nan():
    s = cylinder()
    u, v = [0.4, 0.4, 0.4], [0.3, 0.3, 0.3]
    p = s.evaluate([0.4], [0.3])[0]
    targets = [p + [0.1, 0, 0], p + [0.1, 0, 0], p + [-0.1, 0, 0]]   # a duplicate and a conflict
    moved, sol = move_points(s, u, v, targets)
    assert np.all(np.isfinite(moved.control_points))
    got = moved.evaluate([0.4], [0.3])[0]
    assert np.allclose(got, p + [0.1 / 3, 0, 0], atol=1e-6)            # the least-squares mean
    assert np.abs(sol.residual).max() > 0.05


def test_rational_surface():
    rng = np.random.default_rng(3)
    s0 = cylinder(nu=10, nv=8)
    s = NurbsSurface(3, 3, s0.knots_u, s0.knots_v, s0.control_points, 0.5 + rng.random(s0.shape), True, False)
    u, v = [0.3, 0.7], [0.4, 0.6]
    targets = s.evaluate(u, v) + 0.05
    moved, _ = move_points(s, u, v, targets)
    assert np.abs(moved.evaluate(u, v) - targets).max() < 1e-9


def points_near_the_cylinder(n: int, seed: int) -> np.ndarray:
    """n points (n, 3) scattered about the unit cylinder's side, 30 % in and out of it."""
    rng = np.random.default_rng(seed)
    th, z = rng.random(n) * 2 * np.pi, 0.3 + 1.4 * rng.random(n)
    r = 1.0 + 0.3 * rng.normal(size=n)
    return np.stack([r * np.cos(th), r * np.sin(th), z], 1)


def test_closest_points_lie_on_the_surface_normal():
    s = cylinder()
    pts = points_near_the_cylinder(20, seed=4)
    u, v, xyz, dist = closest_points(s, pts)
    d = s.derivatives(u, v, 1)
    diff = pts - xyz
    assert np.abs((diff * d["Su"]).sum(1)).max() < 1e-9
    assert np.abs((diff * d["Sv"]).sum(1)).max() < 1e-9
    # the control polygon of a uniform periodic cubic circle has a slightly smaller radius
    assert np.allclose(dist, np.abs(np.hypot(pts[:, 0], pts[:, 1]) - np.hypot(*xyz[:, :2].T)), atol=1e-9)


def reference_energy(surface, d, kind):
    """The discrete energy of a displacement d (nu, nv) or (nu, nv, 3), from its statement (deform's module
    doc and `_energy_matrix`): first (membrane) or second differences (thin plate: uu, 2 uv, vv)
    of d on the net, scaled by the mean net spacings hu, hv (h = sqrt(hu hv)); periodic
    directions wrap."""
    P = surface.control_points
    hu = np.linalg.norm(np.diff(P, axis=0), axis=-1).mean()
    hv = np.linalg.norm(np.diff(P, axis=1), axis=-1).mean()
    h2 = hu * hv

    def diff(a, axis, periodic):
        return np.roll(a, -1, axis) - a if periodic else np.diff(a, axis=axis)

    du = lambda a: diff(a, 0, surface.periodic_u)                  # noqa: E731
    dv = lambda a: diff(a, 1, surface.periodic_v)                  # noqa: E731
    if kind == "membrane":
        return (h2 / hu ** 2) * (du(d) ** 2).sum() + (h2 / hv ** 2) * (dv(d) ** 2).sum()
    return ((h2 / hu ** 2) ** 2 * (du(du(d)) ** 2).sum() + 2 * (h2 / (hu * hv)) ** 2 * (dv(du(d)) ** 2).sum()
            + (h2 / hv ** 2) ** 2 * (dv(dv(d)) ** 2).sum())


@pytest.mark.parametrize("periodic", [True, False])
@pytest.mark.parametrize("kind", ["membrane", "thin_plate"])
def test_energy_matrix_is_the_quadratic_form_of_the_discrete_energy(kind, periodic):
    """Q over the unknowns against the energy summed directly on a small net, for random
    displacements of a region (the rest held at zero) and for a pure twist d = u v, which only
    the thin plate's Du Dv term sees."""
    P = cylinder(nu=9, nv=7, height=3.0, pole=True).control_points
    P[:, 0, :2] = 0.0                                               # poles at both ends, as parts have
    knots_u = kn.periodic_uniform(9, 3) if periodic else kn.clamped_uniform(9, 3)
    s = NurbsSurface(3, 3, knots_u, kn.clamped_uniform(7, 3), P, periodic_u=periodic)
    deformer = SurfaceDeformer(s)
    assert list(deformer.pole_rows) == [0, 6]
    nu, nv = s.shape
    rng = np.random.default_rng(8)
    for nodes in (np.arange(nu * nv), np.flatnonzero(rng.random(nu * nv) < 0.5)):
        keys, _ = deformer._unknowns(nodes)
        Q = deformer._energy_matrix(kind, nodes, keys).toarray()
        assert np.allclose(Q, Q.T, atol=1e-12)
        for trial in range(3):
            x = rng.normal(size=keys.size)
            full = np.zeros((nu * nv + nv))
            full[keys] = x
            d = full[:nu * nv].reshape(nu, nv)
            for j in deformer.pole_rows:                            # a pole unknown moves its whole row
                d[:, j] = full[nu * nv + j]
            assert x @ Q @ x == pytest.approx(reference_energy(s, d, kind), rel=1e-10)
    twist = np.outer(np.arange(nu), np.arange(nv)).astype(float)
    twist[:, deformer.pole_rows] = 0.0                              # the pole rows stay at zero
    keys, _ = deformer._unknowns(np.arange(nu * nv))
    x = np.where(keys < nu * nv, twist.ravel()[np.minimum(keys, nu * nv - 1)], 0.0)
    Q = deformer._energy_matrix(kind, np.arange(nu * nv), keys).toarray()
    assert x @ Q @ x == pytest.approx(reference_energy(s, twist, kind), rel=1e-10)


@pytest.mark.parametrize("kind", ["membrane", "thin_plate"])
def test_the_smooth_solves_m_is_scipys_sum_bit_for_bit(kind):
    """M = diag(counts) + alpha Q summed in place (deform._diagonal_plus) has the arrays of
    scipy's sum, explicit zeros dropped alike; a Q without a stored diagonal entry takes scipy's
    sum itself."""
    import scipy.sparse as sp

    from toonstudio.refinement.deform import _diagonal_plus

    P = cylinder(nu=12, nv=9, height=3.0, pole=True).control_points
    s = NurbsSurface(3, 3, kn.periodic_uniform(12, 3), kn.clamped_uniform(9, 3), P, periodic_u=True)
    deformer = SurfaceDeformer(s)
    rng = np.random.default_rng(2)
    for nodes in (np.arange(12 * 9), np.flatnonzero(rng.random(12 * 9) < 0.4)):
        keys, counts = deformer._unknowns(nodes)
        want = sp.diags(counts) + 10.0 * deformer._energy_matrix(kind, nodes, keys)
        got = _diagonal_plus(counts, 10.0, deformer._energy_matrix(kind, nodes, keys))
        for a in ("indptr", "indices", "data"):
            assert np.array_equal(getattr(got, a), getattr(want, a)), a
    Q = sp.csr_matrix(np.array([[2.0, 1.0], [1.0, 0.0]]))           # no stored (1, 1) entry
    assert np.array_equal(_diagonal_plus(np.ones(2), 3.0, Q).toarray(), [[7.0, 3.0], [3.0, 1.0]])


def test_energy_checks_its_settings_and_solve_its_constraints():
    Energy("thin_plate", alpha=0.5, ring=0, damping=1e-12)                 # all allowed
    for bad in (dict(alpha=-1.0), dict(ring=-1), dict(damping=0.0)):
        with pytest.raises(ValueError, match="energy"):
            Energy("membrane", **bad)
    deformer = SurfaceDeformer(cylinder(nu=10, nv=8))
    none = deformer.solve([], [], [], np.zeros((0, 3)), [])
    assert none.displacement.shape == (10, 8, 3) and not none.displacement.any() and none.moved == 0
    for rhs, direction in (([np.nan], [1.0, 0, 0]), ([0.1], [np.inf, 0, 0])):
        with pytest.raises(ValueError, match="finite"):
            deformer.solve([0.3], [0.4], [0], [direction], rhs)


@pytest.mark.parametrize("periodic", [True, False])
def test_the_smooth_region_is_the_touched_nodes_grown_by_ring(periodic):
    """A square neighbourhood of `ring` nodes in u (wrapping when periodic) and in v."""
    s = cylinder(nu=12, nv=10)
    if not periodic:
        s = NurbsSurface(3, 3, kn.clamped_uniform(12, 3), s.knots_v, s.control_points)
    deformer = SurfaceDeformer(s)
    nu, nv = s.shape
    touched = np.array([0 * nv + 4, 5 * nv + 9, 11 * nv + 0])
    for ring in (0, 1, 2):
        got = set(deformer._region(touched, ring).tolist())
        want = set()
        for t in touched:
            i, j = divmod(int(t), nv)
            for di in range(-ring, ring + 1):
                for dj in range(-ring, ring + 1):
                    ii, jj = (i + di) % nu if periodic else i + di, j + dj
                    if 0 <= ii < nu and 0 <= jj < nv:
                        want.add(ii * nv + jj)
        assert got == want, ring


def test_a_pole_row_is_one_unknown_standing_for_its_whole_row():
    """Minimal displacement summed over every node of the net: a pole row's single unknown moves
    nu nodes, so it weighs nu times (dense weighted minimum-norm reference)."""
    s = cylinder(nu=8, nv=7, pole=True)
    nu, nv = s.shape
    u, v = np.array([0.2, 0.6, 0.45]), np.array([0.97, 0.9, 0.99])
    targets = s.evaluate(u, v) + [[0.0, 0.0, 0.05], [0.02, 0.0, 0.0], [0.0, -0.03, 0.01]]
    moved, sol = move_points(s, u, v, targets)
    assert np.abs(moved.evaluate(u, v) - targets).max() < 1e-9
    R = dense_rows(s, u, v).reshape(len(u), nu, nv)
    own = R[:, :, :-1].reshape(len(u), -1)
    A = np.hstack([own, R[:, :, -1].sum(1, keepdims=True)])             # the pole row's column
    w = np.r_[np.ones(own.shape[1]), nu]
    X = (A / w).T @ np.linalg.solve((A / w) @ A.T, targets - s.evaluate(u, v))
    want = np.zeros((nu, nv, 3))
    want[:, :-1] = X[:-1].reshape(nu, nv - 1, 3)
    want[:, -1] = X[-1]
    assert np.abs(sol.displacement - want).max() < 1e-9


def test_two_views_constraints_equal_the_dense_minimum_norm_solution():
    """Image rights of two views (in the horizontal plane) and image rows (along z): the solver
    splits them by coordinates; the answer is the minimum-norm one of the whole system."""
    s = cylinder(nu=12, nv=9)
    rng = np.random.default_rng(9)
    m = 4
    u, v = rng.random(m), 0.2 + 0.6 * rng.random(m)
    rights = [np.array([np.cos(t), np.sin(t), 0.0]) for t in np.radians([30.0, 75.0])]
    down = np.array([0.0, 0.0, -1.0])
    point_of_eq = np.repeat(np.arange(m), 3)
    directions = np.array([d for k in range(m) for d in (rights[k % 2], rights[(k + 1) % 2], down)])
    rhs = 0.02 * rng.normal(size=len(point_of_eq))
    sol = SurfaceDeformer(s).solve(u, v, point_of_eq, directions, rhs)
    assert np.abs(sol.residual).max() < 1e-10
    R = dense_rows(s, u, v)[point_of_eq]                                 # (E, nodes)
    J = np.hstack([R * directions[:, c:c + 1] for c in range(3)])        # coordinate-major
    d = np.linalg.lstsq(J, rhs, rcond=None)[0]
    assert np.abs(sol.displacement.reshape(-1, 3) - d.reshape(3, -1).T).max() < 1e-10


def test_closest_points_converge_in_a_few_newton_steps():
    s = cylinder()
    pts = points_near_the_cylinder(30, seed=10)
    u, v, xyz, dist = closest_points(s, pts, iterations=5)
    d = s.derivatives(u, v, 1)
    assert np.abs(((pts - xyz) * d["Su"]).sum(1)).max() < 1e-9
    assert np.abs(((pts - xyz) * d["Sv"]).sum(1)).max() < 1e-9


def test_a_membrane_block_without_right_hand_side_is_not_factorised(monkeypatch):
    """A view's columns pulled (with column-only companions, so the two blocks differ) while its
    rows are held: the rows' block has phi = 0 and needs no factorisation; the columns are met and
    nothing moves along z or the view direction."""
    import toonstudio.refinement.deform as deform

    s = cylinder()
    t = np.radians(20)
    right, down = np.array([np.cos(t), np.sin(t), 0.0]), np.array([0.0, 0.0, -1.0])
    u, v = np.array([0.1, 0.1, 0.12, 0.11]), np.array([0.5, 0.55, 0.6, 0.45])
    point_of_eq = [0, 0, 1, 1, 2, 3]                                      # 2 and 3: companions
    directions = [right, down, right, down, right, right]
    rhs = np.array([0.05, 0.0, 0.04, 0.0, 0.045, 0.03])
    factorised = []
    factor = deform._cholesky
    monkeypatch.setattr(deform, "_cholesky", lambda K: factorised.append(K.shape) or factor(K))
    sol = SurfaceDeformer(s).solve(u, v, point_of_eq, directions, rhs, Energy("membrane", alpha=10.0, ring=4))
    assert len(factorised) == 1
    assert np.abs(sol.residual).max() < 1e-10
    depth = np.array([-np.sin(t), np.cos(t), 0.0])
    assert np.abs(sol.displacement[..., 2]).max() == 0.0
    assert np.abs(sol.displacement @ depth).max() < 1e-12
    assert sol.moved > 16


def test_equations_asking_for_no_move_do_not_widen_their_blocks_region():
    """Columns pulled near v = 0.4 with their rows held there (rhs 0), and one row pulled at
    v = 0.5: the rows' block is solved over the ring around that pull only (z moves nowhere else),
    the held rows in it hold the net, and every equation is met. A block whose equations all ask
    for no move is not solved: phi = 0."""
    s = cylinder(nu=40, nv=60)
    t = np.radians(20)
    right, down = np.array([np.cos(t), np.sin(t), 0.0]), np.array([0.0, 0.0, -1.0])
    energy = Energy("membrane", alpha=10.0, ring=3)
    d = SurfaceDeformer(s)
    u, v = np.array([0.1, 0.1, 0.11, 0.1]), np.array([0.4, 0.42, 0.38, 0.5])
    point_of_eq = np.array([0, 1, 2, 0, 1, 2, 3])
    directions = np.array([right] * 3 + [down] * 4)
    rhs = np.array([0.05, 0.04, 0.045, 0.0, 0.0, 0.0, 0.03])
    sol = d.solve(u, v, point_of_eq, directions, rhs, energy)
    assert np.abs(sol.residual).max() < 1e-10
    columns = d.rows([0.1], [0.5])[0][0] % s.shape[1]                # the row pull's control columns
    moved = np.flatnonzero(np.any(sol.displacement[..., 2] != 0, axis=0))
    assert moved.min() >= columns.min() - 3 and moved.max() <= columns.max() + 3
    held = d.solve(u[:3], v[:3], point_of_eq[:6], directions[:6], rhs[:6], energy)
    assert not np.any(held.displacement[..., 2]) and np.abs(held.residual).max() < 1e-10


def test_the_smooth_systems_factorisation_solves_a_control_net_system_as_a_dense_solve_does(monkeypatch):
    """A thin-plate energy on a periodic 40 x 15 net plus random basis-row constraints, the shape
    of the smooth solves' systems: factorised as a band (reverse Cuthill-McKee order), or by
    SuperLU when the band would hold more than BAND_MAX entries, it solves it as numpy's dense
    solve does; a matrix that is not positive definite is refused."""
    import scipy.sparse as sp
    import toonstudio.refinement.deform as deform

    rng = np.random.default_rng(3)
    nu, nv = 40, 15
    du = sp.diags([1.0, -2.0, 1.0], [-1, 0, 1], shape=(nu, nu)).tolil()
    du[0, nu - 1] = du[nu - 1, 0] = 1.0                                  # periodic in u
    dv = sp.diags([1.0, -2.0, 1.0], [0, 1, 2], shape=(nv - 2, nv))
    D = sp.vstack([sp.kron(du.tocsr(), sp.identity(nv)), sp.kron(sp.identity(nu), dv)])
    rows = rng.integers(0, nu - 3, 60)[:, None] * nv + rng.integers(0, nv - 3, 60)[:, None]
    cols = (rows + (np.arange(4)[:, None] * nv + np.arange(4)[None, :]).ravel()[None, :]).ravel()
    B = sp.csr_matrix((rng.random(cols.size), (np.repeat(np.arange(60), 16), cols)), shape=(60, nu * nv))
    K = (sp.identity(nu * nv) + 10.0 * (D.T @ D) + 1e3 * (B.T @ B)).tocsr()
    b = rng.normal(size=nu * nv)
    dense = np.linalg.solve(K.toarray(), b)
    banded = deform._cholesky(K.copy())
    assert isinstance(banded, deform.BandedCholesky) and banded.factor.shape[0] < nu * nv // 4   # narrow
    assert np.abs(banded.solve(b) - dense).max() < 1e-9 * np.abs(dense).max()
    with pytest.raises(ValueError, match="positive definite"):
        deform._cholesky((K - sp.diags(np.r_[1e9, np.zeros(nu * nv - 1)])).tocsr())     # K[0, 0] < 0
    monkeypatch.setattr(deform, "BAND_MAX", 10 * nu * nv)
    sparse = deform._cholesky(K.copy())
    assert not isinstance(sparse, deform.BandedCholesky)
    assert np.abs(sparse.solve(b) - dense).max() < 1e-9 * np.abs(dense).max()
