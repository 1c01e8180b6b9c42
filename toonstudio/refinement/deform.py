"""Minimal-displacement deformation of NURBS surfaces under linear point constraints (paper §3.1).

A surface point is linear in the control points, S(u, v) = sum_ij R_ij(u, v) P_ij, so moving the
net by D changes it by sum_ij R_ij D_ij. Every constraint here is one scalar equation on that
change, seen along a direction c:

    c_e . sum_ij R_ij(u_e, v_e) D_ij = r_e

A 3D point constraint is three of them (c = x, y, z); a projected constraint in a view is two
(c = the view's image right and image down, scaled to pixels). Stacking them gives J d = r over
the control points that the constraints touch (only those move), and the solution minimises
sum |D_ij|^2 (the paper's minimal displacement):

    d = W^-1 J^T mu,   (J W^-1 J^T + lambda I) mu = r

W counts how many control points an unknown stands for: a pole row (a collapsed end row, as the
reconstruction's caps are) is one unknown, so poles stay closed. The Tikhonov term lambda (a small
fraction of the mean diagonal) keeps duplicate or conflicting constraints from making the system
singular; for consistent constraints a few steps of iterative refinement remove its bias, so
constraints are met to rounding. For conflicting ones the solution is the damped least-squares
compromise, never NaN.

The smooth variants (in the manner of Hu, Ding, Yang and Tai 2001) minimise
|D|^2 + alpha E(D), E a discrete membrane (first differences) or thin-plate (second differences)
energy of the displacement on the control net, over the touched control points grown by `ring`
more in each direction; the rest of the net stays fixed. They are solved as a sparse KKT system, split
by coordinate classes and reduced to the control points (SurfaceDeformer._smooth).

Everything works on a `SurfaceDeformer`, which keeps what does not change between solves (pole
rows, the surface's shape); basis rows come from the kernel's span and basis routines.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass, field

import cv2
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.linalg.lapack import dpbtrf, dpbtrs
from scipy.sparse.csgraph import reverse_cuthill_mckee

from toonstudio.refinement.strokes import ENERGIES
from toonstudio.nurbs import NurbsSurface
from toonstudio.nurbs.arrays import norms
from toonstudio.nurbs.power import local_basis

__all__ = ["Energy", "Solution", "SurfaceDeformer", "move_points", "closest_points",
           "min_norm_single_point", "MINIMAL"]


@dataclass(frozen=True)
class Energy:
    """What a deformation minimises.

    kind: "minimal" (sum of squared control-point displacements, the paper's §3.1), "membrane" or
    "thin_plate" (plus `alpha` times that energy of the displacement, Hu et al. 2001).
    ring: for the smooth kinds, how many control points beyond the touched ones may move.
    damping: Tikhonov weight, relative to the mean diagonal of the constraint system.
    """

    kind: str = "minimal"
    alpha: float = 10.0
    ring: int = 6
    damping: float = 1e-9

    def __post_init__(self):
        if self.kind not in ENERGIES:
            raise ValueError(f"energy: expected one of {', '.join(ENERGIES)}, got {self.kind!r}")
        if not (self.alpha >= 0 and self.ring >= 0 and self.damping > 0):
            raise ValueError("energy: alpha and ring must be >= 0, damping > 0")


MINIMAL = Energy()


@dataclass
class Solution:
    """A solve's result: the displacement of the whole net and how well the constraints are met."""

    displacement: np.ndarray            # (nu, nv, 3)
    residual: np.ndarray                # (E,) J d - r after the solve, in the constraints' units
    moved: int                          # control points that moved
    warnings: list[str] = field(default_factory=list)


class SurfaceDeformer:
    """Solves constrained displacements of one surface's control net.

    Build one per surface; `solve` does not modify the surface, `apply` returns a new one.
    """

    def __init__(self, surface: NurbsSurface):
        self.surface = surface
        self.shape = surface.shape
        self.pole_rows = surface.pole_rows()
        self._weights = surface.weights.ravel() if surface.rational else None

    # ------------------------------------------------------------ basis rows
    def rows(self, u, v) -> tuple[np.ndarray, np.ndarray]:
        """Local basis rows at paired parameters: (flat control indices (m, K), values (m, K)).

        S(u_k, v_k) = sum_j values[k, j] * P.reshape(-1, 3)[indices[k, j]], K = (p+1)(q+1).
        """
        s = self.surface
        nu, nv = self.shape
        out = []
        for d, t in enumerate((u, v)):
            vals, cols = local_basis((s.knots_u, s.knots_v)[d], (s.degree_u, s.degree_v)[d], (nu, nv)[d],
                                     (s.periodic_u, s.periodic_v)[d], t)
            out.append((cols, vals[0]))
        (iu, bu), (iv, bv) = out
        if iu.shape[0] != iv.shape[0]:
            raise ValueError("u and v must have the same length")
        idx = (iu[:, :, None] * nv + iv[:, None, :]).reshape(iu.shape[0], -1)
        vals = (bu[:, :, None] * bv[:, None, :]).reshape(iu.shape[0], -1)
        if self._weights is not None:
            vals = vals * self._weights[idx]
            vals /= vals.sum(1, keepdims=True)
        return idx, vals

    # -------------------------------------------------------------- unknowns
    def _unknowns(self, nodes: np.ndarray):
        """Unknowns for flat control indices: sorted keys (N,) and how many nodes each stands for."""
        nu, nv = self.shape
        uniq = _sorted_unique(self._key_of(nodes), nu * nv + nv)
        return uniq, np.where(uniq >= nu * nv, nu, 1).astype(float)

    def _key_of(self, nodes: np.ndarray) -> np.ndarray:
        nu, nv = self.shape
        keys = nodes.copy()
        for j in self.pole_rows:
            keys[nodes % nv == j] = nu * nv + j
        return keys

    def _region(self, nodes: np.ndarray, ring: int) -> np.ndarray:
        """Flat control indices of `nodes` grown by `ring` in u (wrapping if periodic) and v: a
        dilation of the net's mask by a (2 ring + 1)-square, periodic u padded by its wrap."""
        nu, nv = self.shape
        mask = np.zeros((nu, nv), np.uint8)
        mask.ravel()[nodes] = 1
        if ring <= 0:
            return np.flatnonzero(mask)
        pad = min(ring, nu - 1) if self.surface.periodic_u else 0      # shifts past nu - 1 repeat
        if pad:
            mask = np.concatenate([mask[nu - pad:], mask, mask[:pad]])
        grown = cv2.dilate(mask, np.ones((2 * ring + 1, 2 * ring + 1), np.uint8),
                           borderType=cv2.BORDER_CONSTANT, borderValue=0)
        return np.flatnonzero(grown[pad:pad + nu])

    # ----------------------------------------------------------------- solve
    def solve(self, u, v, point_of_eq, directions, rhs, energy: Energy = MINIMAL) -> Solution:
        """Displacement meeting  directions[e] . dS(u[p], v[p]) = rhs[e]  with p = point_of_eq[e].

        u, v (m,) paired parameters; point_of_eq (E,) ints into them; directions (E, 3); rhs (E,).
        """
        nu, nv = self.shape
        directions = np.asarray(directions, float).reshape(-1, 3)
        rhs = np.asarray(rhs, float).ravel()
        point_of_eq = np.asarray(point_of_eq, int).ravel()
        E = rhs.size
        zero = np.zeros((nu, nv, 3))
        if E == 0:
            return Solution(zero, rhs.copy(), 0)
        if not (np.all(np.isfinite(rhs)) and np.all(np.isfinite(directions))):
            raise ValueError("constraints must be finite")
        idx, vals = self.rows(u, v)
        idx, vals = idx[point_of_eq], vals[point_of_eq]                 # (E, K)
        erow, enode, evals = np.repeat(np.arange(E), idx.shape[1]), idx.ravel(), vals.ravel()
        touched = _sorted_unique(enode, nu * nv)
        nodes = touched if energy.kind == "minimal" else self._region(touched, energy.ring)
        keys, counts = self._unknowns(nodes)
        N = keys.size
        col = np.searchsorted(keys, self._key_of(enode))
        # A: scalar basis rows over the unknowns (duplicates, i.e. pole nodes, summed)
        A = sp.csr_matrix((evals, (erow, col)), shape=(E, N))
        A.sum_duplicates()
        warnings: list[str] = []
        winv = 1.0 / counts
        classes = _orthogonal_classes(directions)
        groups = _coordinate_groups(directions) if energy.kind == "minimal" and classes is None else None
        if energy.kind != "minimal":
            d = self._smooth(A, directions, classes, keys, counts, nodes, rhs, energy, idx)
        elif classes is not None:
            d = self._min_norm_classes(A, winv, directions, rhs, classes, energy.damping)
        elif groups is not None:
            # equations on disjoint sets of coordinates (several views' image rights, all in the
            # horizontal plane, and their rows, all along z) make independent systems
            d = np.zeros((3, N))
            for coords, eqs in groups:
                Ag = A[eqs]
                J = sp.hstack([Ag.multiply(directions[eqs, c:c + 1]) for c in coords], format="csr")
                dg = self._min_norm(J, np.tile(winv, len(coords)), rhs[eqs], energy.damping)
                d[list(coords)] = dg.reshape(len(coords), N)
            d = d.ravel()
        else:
            # J[e, c*N + k] = A[e, k] * directions[e, c]  (coordinate-major unknowns)
            J = sp.hstack([A.multiply(directions[:, c:c + 1]) for c in range(3)], format="csr")
            d = self._min_norm(J, np.tile(winv, 3), rhs, energy.damping)
        dxyz = d.reshape(3, N).T
        residual = ((A @ dxyz) * directions).sum(1) - rhs
        full = np.zeros((nu * nv + nv, 3))                               # pole keys past nu*nv
        full[keys] = dxyz
        disp = full[:nu * nv].reshape(nu, nv, 3)
        for j in self.pole_rows:
            disp[:, j] = full[nu * nv + j]
        if not np.all(np.isfinite(disp)):                                # never hand out NaN
            warnings.append("the constraint system was degenerate; nothing was moved")
            return Solution(zero, -rhs, 0, warnings)
        moved = (disp[..., 0] != 0) | (disp[..., 1] != 0) | (disp[..., 2] != 0)
        return Solution(disp, residual, int(np.count_nonzero(moved)), warnings)

    def _min_norm_classes(self, A, winv, directions, rhs, classes, damping) -> np.ndarray:
        """Minimal displacement when the constraint directions fall into mutually orthogonal
        classes (x/y/z for 3D points; image right/down for one view): the system splits into one
        scalar system per class, G_a = |c_a|^2 A_a W^-1 A_a^T, and classes that constrain the same
        points share one factorisation."""
        labels, dirs = classes
        N = A.shape[1]
        d = np.zeros((N, 3))
        factors: dict[bytes, tuple] = {}
        for a, c in enumerate(dirs):
            eqs = np.flatnonzero(labels == a)
            Aa = A[eqs]
            key = Aa.indptr.tobytes() + Aa.indices.tobytes() + Aa.data.tobytes()
            if key not in factors:
                factors[key] = _factor((Aa.multiply(winv[None, :]).tocsr() @ Aa.T).tocsc(), damping)
            solve, apply = factors[key]
            c2 = float(c @ c)
            mu = _refined(solve, apply, rhs[eqs] / c2)
            d += (winv * (Aa.T @ mu))[:, None] * c[None, :]
        return d.T.ravel()

    @staticmethod
    def _min_norm(J, winv, rhs, damping) -> np.ndarray:
        G = (J.multiply(winv[None, :]).tocsr() @ J.T).tocsc()
        solve, apply = _factor(G, damping)
        return winv * (J.T @ _refined(solve, apply, rhs))

    def _smooth(self, A, directions, classes, keys, counts, nodes, rhs, energy: Energy, idx) -> np.ndarray:
        """The smooth energies' displacement (coordinate-major, (3N,)): the damped KKT system

            [[M3, J^T], [J, -lam I]] [d; y] = [0; r],   M3 = I_3 (x) (W + alpha Q),

        refined against the undamped one (_refined). M3 treats the three coordinates alike, so when
        the directions fall into orthogonal classes c_a (an image's columns and rows; x, y and z),
        J M3^-1 J^T is block diagonal and d = sum_a c_a phi_a / |c_a| splits into one scalar system
        per class, with B_a = |c_a| A_a for J; otherwise one system over all 3N unknowns, B = J.
        Each block is solved by eliminating its multipliers: y = (B phi - g) / lam turns
        [[M, B^T], [B, -lam I]] [phi; y] = [f; g] into (M + B^T B / lam) phi = f + B^T g / lam, an
        N x N symmetric positive definite system in place of the (3N + E)-square indefinite one.
        Blocks with the same B (a 3D point's x, y and z) share one factorisation.

        A class's equations that ask for no move (rhs 0: a view's rows where a match is along its
        row) do not widen its region: the block's unknowns are the nodes that its other equations
        touch (idx (E, K): the equations' control indices), grown by the ring, where M's principal
        submatrix is the energy with the rest held at zero. Its no-move equations hold the net in
        that region and drop out where they touch none of it; a block with no move asked has
        phi = 0. (A view's rows are then solved near the few flat matches that move them.)"""
        E, N = rhs.size, keys.size
        M = _diagonal_plus(counts, energy.alpha, self._energy_matrix(energy.kind, nodes, keys))
        if classes is None:
            J = sp.hstack([A.multiply(directions[:, c:c + 1]) for c in range(3)], format="csr")
            lam = energy.damping * max(float((J.data ** 2).sum()) / E, 1e-300)
            blocks = [(np.arange(E), J, sp.block_diag([M, M, M], format="csr"), None)]
        else:
            labels, dirs = classes
            scales = [float(np.linalg.norm(c)) for c in dirs]
            eqs_of = [np.flatnonzero(labels == a) for a in range(len(dirs))]
            rows = [A[eqs] for eqs in eqs_of]
            lam = energy.damping * max(sum(float(((Aa.data * n) ** 2).sum()) for Aa, n in zip(rows, scales)) / E, 1e-300)
            blocks = []
            for a, eqs in enumerate(eqs_of):
                Ma, pos = M, None
                g = rhs[eqs] != 0
                if not g.all():
                    sub = keys[:0]
                    if g.any():
                        moving = _sorted_unique(idx[eqs][g].ravel(), self.shape[0] * self.shape[1])
                        sub = self._unknowns(self._region(moving, energy.ring))[0]
                    if sub.size < N:
                        pos = np.searchsorted(keys, sub)
                        Aa = rows[a][:, pos].tocsr()
                        keep = np.flatnonzero(np.diff(Aa.indptr) > 0)
                        eqs, rows[a], Ma = eqs[keep], Aa[keep], M[pos][:, pos]
                blocks.append((eqs, rows[a] * scales[a], Ma, pos))          # B_a = |c_a| A_a
        # (an equation a block dropped asks for no move: its multiplier stays 0 in solve and apply)
        blocks = [(eqs, B, B.T.tocsr(), Mb, pos) for eqs, B, Mb, pos in blocks]
        # Blocks with the same B share a factorisation (a 3D point's x, y and z), and so do blocks
        # whose A rows are the same and whose scales |c_a| differ by rounding only (a view's image
        # right and down on the same points: |c| = scale (e_x, e_y, 0) is scale to 1e-16): the
        # factorisation only starts _refined, which iterates against each block's own B.
        factors: dict[bytes, list] = {}
        cholesky = []                                 # per block, None where it needs none
        for a, (eqs, B, Bt, Mb, pos) in enumerate(blocks):
            if not rhs[eqs].any():
                # a block with no right-hand side (a view's rows where every match is along its
                # row) has phi = 0 and y = 0, and so do its refinement steps: no factorisation
                cholesky.append(None)
                continue
            Aa, scale = (B, 1.0) if classes is None else (rows[a], scales[a])
            key = (b"" if pos is None else pos.tobytes()) + Aa.indptr.tobytes() + Aa.indices.tobytes() + Aa.data.tobytes()
            same = next((f for s, f in factors.get(key, ()) if abs(s - scale) <= 1e-12 * s), None)
            if same is None:
                same = _cholesky((Mb + (Bt @ B) / lam).tocsr())
                factors.setdefault(key, []).append((scale, same))
            cholesky.append(same)
        ends = np.cumsum([Mb.shape[0] for _, _, _, Mb, _ in blocks])

        def split(x):
            return np.split(x[:ends[-1]], ends[:-1]), x[ends[-1]:]

        def solve(b):                                 # the damped system, block by block
            f, g = split(b)
            phi, y = [], np.zeros(E)
            for (eqs, B, Bt, _, _), factor, fb in zip(blocks, cholesky, f):
                if factor is None:                    # f and g are zero there (see above)
                    p = np.zeros_like(fb)
                else:
                    p = factor.solve(fb + Bt @ g[eqs] / lam)
                    y[eqs] = (B @ p - g[eqs]) / lam
                phi.append(p)
            return np.concatenate(phi + [y])

        def apply(x):                                 # the undamped system
            phi, y = split(x)
            top, bottom = [], np.zeros(E)
            for (eqs, B, Bt, Mb, _), p in zip(blocks, phi):
                top.append(Mb @ p + Bt @ y[eqs])
                bottom[eqs] = B @ p
            return np.concatenate(top + [bottom])

        phi, _ = split(_refined(solve, apply, np.concatenate([np.zeros(ends[-1]), rhs])))
        if classes is None:
            return phi[0]
        whole = []
        for (_, _, _, _, pos), p in zip(blocks, phi):
            if pos is not None:                       # a block's own region, in the whole one
                full = np.zeros(N)
                full[pos] = p
                p = full
            whole.append(p)
        return sum(np.outer(c / np.linalg.norm(c), p) for c, p in zip(classes[1], whole)).ravel()

    def _energy_matrix(self, kind: str, nodes: np.ndarray, keys: np.ndarray) -> sp.csr_matrix:
        """Q (N, N) over the unknowns: D^T D of difference operators on the whole net, with the
        nodes outside the region held at zero. Differences are scaled by the net's mean spacing in
        u and in v, so the energy does not depend on how finely each direction is sampled."""
        nu, nv = self.shape
        pts = self.surface.control_points
        hu, hv = (float(norms(np.diff(pts, axis=a)).mean()) or 1.0 for a in (0, 1))
        # the operators' squared scales, h = sqrt(hu hv): (h/hu)^2 and (h/hv)^2 for the membrane;
        # (h/hu)^4, 2 (h^2 / (hu hv))^2 and (h/hv)^4 for the thin plate's uu, uv and vv terms
        weights = (hv / hu, hu / hv) if kind == "membrane" else ((hv / hu) ** 2, 2.0, (hu / hv) ** 2)
        # T maps unknowns to nodes: a node's own unknown, or a pole unknown to its whole row; only
        # the rows and columns of those nodes count: Q = T^T D^T D T
        unknown = np.full(nu * nv, -1)
        own = np.flatnonzero(keys < nu * nv)
        unknown[keys[own]] = own
        for k in np.flatnonzero(keys >= nu * nv):
            unknown[np.arange(nu) * nv + (keys[k] - nu * nv)] = k
        node = np.flatnonzero(unknown >= 0)
        iu, iv = np.divmod(node, nv)
        rows, cols, vals = [], [], []
        for w, ((cu, wu), (cv, wv)) in zip(weights, _difference_grams(kind, nu, nv, self.surface.periodic_u,
                                                                          self.surface.periodic_v)):
            # D^T D = kron(P_u, P_v): node (i, j) meets (i', j') with weight P_u[i, i'] P_v[j, j']
            other = (cu[iu][:, :, None] * nv + cv[iv][:, None, :]).reshape(node.size, -1)
            value = (w * wu[iu][:, :, None] * wv[iv][:, None, :]).reshape(node.size, -1)
            mate = unknown[other]
            keep = (mate >= 0) & (value != 0)
            rows.append(np.broadcast_to(unknown[node][:, None], keep.shape)[keep])
            cols.append(mate[keep])
            vals.append(value[keep])
        N = keys.size
        return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(N, N))

    # ----------------------------------------------------------------- apply
    def apply(self, displacement: np.ndarray) -> NurbsSurface:
        """A new surface with the net moved by displacement (nu, nv, 3)."""
        s = self.surface
        return NurbsSurface(s.degree_u, s.degree_v, s.knots_u, s.knots_v,
                            s.control_points + displacement, s.weights if s.rational else None,
                            s.periodic_u, s.periodic_v)


#: the most entries a banded factor may hold (32 MB): a wider system goes to SuperLU's sparse LU
BAND_MAX = 1 << 22


def _cholesky(K: sp.csr_matrix):
    """A factorisation of the symmetric positive definite K (n, n), CSR, with .solve(b): LAPACK's
    banded Cholesky (BandedCholesky) in the reverse Cuthill-McKee order of K's graph where that
    band holds at most BAND_MAX entries, else SuperLU's sparse LU. A scalar system of the smooth
    energies is a control net's region whose nodes couple to those a few apart, so that order makes
    it a narrow band (spot's body, 8530 unknowns: 146 wide), factorised in half SuperLU's time. The
    3N systems of views that are not orthogonal couple each node's three coordinates: three times
    the unknowns in a band three times as wide (spot's body: 305), where SuperLU takes 0.6 of the
    time and 100 MB less."""
    n = K.shape[0]
    K.sum_duplicates()
    order = reverse_cuthill_mckee(K, symmetric_mode=True)
    where = np.empty(n, np.int64)
    where[order] = np.arange(n)
    rows = where[np.repeat(np.arange(n), np.diff(K.indptr))]
    cols = where[K.indices]
    low = rows >= cols
    width = int((rows - cols).max(initial=0))
    if (width + 1) * n > BAND_MAX:
        return spla.splu(K.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    band = np.zeros((width + 1, n))
    band[(rows - cols)[low], cols[low]] = K.data[low]              # band[i - j, j] = K[i, j]
    return BandedCholesky(band, order)


class BandedCholesky:
    """The Cholesky factor of a banded symmetric positive definite matrix (LAPACK dpbtrf), given
    in lower band storage (width + 1, n) of its unknowns in the order `order` (n,)."""

    def __init__(self, band: np.ndarray, order: np.ndarray):
        self.order = order
        self.factor, info = dpbtrf(band, lower=1, overwrite_ab=1)
        if info != 0:
            raise ValueError("the smooth energy's system is not positive definite")

    def solve(self, b: np.ndarray) -> np.ndarray:
        x = np.empty_like(b)
        x[self.order] = dpbtrs(self.factor, b[self.order], lower=1)[0]
        return x


def _factor(G: sp.csc_matrix, damping: float):
    """(solve, apply) for the damped system G + lambda I, lambda = damping * mean diag(G)."""
    lam = damping * max(float(G.diagonal().mean()), 1e-300)
    # sparse LU even where G is dense: a dense Cholesky's threaded BLAS stalls when the cores are shared
    lu = spla.splu((G + lam * sp.identity(G.shape[0], format="csc")).tocsc(), permc_spec="MMD_AT_PLUS_A")
    return lu.solve, (lambda x: G @ x)


def _sorted_unique(values: np.ndarray, size: int) -> np.ndarray:
    """np.unique of non-negative ints (k,) below `size`, by marking them (no sort)."""
    present = np.zeros(size, bool)
    present[values] = True
    return np.flatnonzero(present)


def _diagonal_plus(diagonal: np.ndarray, alpha: float, Q: sp.csr_matrix) -> sp.csr_matrix:
    """diag(diagonal) + alpha Q for Q (N, N) in canonical CSR with every diagonal entry stored:
    scipy's sum of the two (the same sums, explicit zeros dropped), without its conversions
    (a dia matrix to CSR, a scaled copy, a merge: 0.6 ms a solve); Q is overwritten."""
    rows = np.repeat(np.arange(Q.shape[0]), np.diff(Q.indptr))
    on = np.flatnonzero(Q.indices == rows)
    if on.size != Q.shape[0]:
        return sp.diags(diagonal) + alpha * Q
    Q.data *= alpha
    Q.data[on] += diagonal
    Q.eliminate_zeros()
    return Q


def _refined(solve, apply, rhs: np.ndarray) -> np.ndarray:
    """Solve the damped system, then refine against the undamped one while that converges:
    consistent constraints end up met to rounding, inconsistent ones keep the damped answer."""
    mu = solve(rhs)
    err = rhs - apply(mu)
    norm = float(np.linalg.norm(err))
    scale = float(np.linalg.norm(rhs)) + 1e-300
    for _ in range(4):
        if norm <= 1e-15 * scale:
            break
        trial = mu + solve(err)
        terr = rhs - apply(trial)
        tnorm = float(np.linalg.norm(terr))
        if not tnorm < 0.5 * norm:
            break
        mu, err, norm = trial, terr, tnorm
    return mu


def _coordinate_groups(directions: np.ndarray):
    """[(coordinates, equation indices)] when the equations fall into groups acting on disjoint
    sets of coordinates (e.g. x, y for image columns and z for rows), else None."""
    supp = np.abs(directions) > 0
    keys, labels = np.unique(supp, axis=0, return_inverse=True)
    labels = labels.ravel()
    if len(keys) < 2 or np.any(keys.sum(0) > 1):
        return None
    return [(tuple(np.flatnonzero(k)), np.flatnonzero(labels == i)) for i, k in enumerate(keys)]


def _orthogonal_classes(directions: np.ndarray):
    """(labels (E,), class directions (k, 3)) when the distinct directions are mutually
    orthogonal (k <= 3), else None. The distinct rows (to 12 decimals) in np.unique's order
    (lexicographic), found one at a time: there are at most 4 to look for."""
    r = np.round(directions, 12)
    labels = np.full(len(r), -1)
    found = []
    while len(found) <= 3:
        rest = np.flatnonzero(labels < 0)
        if rest.size == 0:
            break
        x = r[rest[0]]
        same = rest[(r[rest, 0] == x[0]) & (r[rest, 1] == x[1]) & (r[rest, 2] == x[2])]
        labels[same] = len(found)
        found.append(x)
    if len(found) > 3:
        return None
    order = sorted(range(len(found)), key=lambda k: tuple(found[k]))
    rank = np.empty(len(found), np.int64)
    rank[order] = np.arange(len(found))
    dirs, labels = np.array([found[k] for k in order]).reshape(-1, 3), rank[labels]
    gram = dirs @ dirs.T
    off = gram - np.diag(np.diag(gram))
    if np.any(np.abs(off) > 1e-12 * np.max(np.diag(gram))) or np.any(np.diag(gram) <= 0):
        return None
    return labels.ravel(), dirs


#: nets a stroke solve may meet: every part's (a cache smaller than the parts cycles and always misses)
GRAMS_KEPT = 64


@functools.lru_cache(maxsize=GRAMS_KEPT)
def _difference_grams(kind: str, nu: int, nv: int, periodic_u: bool, periodic_v: bool) -> tuple:
    """The energy's difference operators on an nu x nv net, unscaled: D = kron(A_u, A_v) for u and
    v (membrane) or uu, uv and vv (thin plate), so D^T D = kron(A_u^T A_u, A_v^T A_v). Each factor
    as padded rows: (columns (n, k), values (n, k)), zero-valued where a row has fewer than k."""
    def padded(A):
        G = (A.T @ A).tocsr()
        counts = np.diff(G.indptr)
        k = int(counts.max())
        slot = np.arange(G.nnz) - np.repeat(G.indptr[:-1], counts)      # each entry's place in its row
        row = np.repeat(np.arange(G.shape[0]), counts)
        cols, vals = np.zeros((G.shape[0], k), np.int64), np.zeros((G.shape[0], k))
        cols[row, slot], vals[row, slot] = G.indices, G.data
        return cols, vals
    Du, Dv = _difference(nu, periodic_u), _difference(nv, periodic_v)
    Iu, Iv = sp.identity(nu, format="csr"), sp.identity(nv, format="csr")
    if kind == "membrane":
        pairs = [(Du, Iv), (Iu, Dv)]
    else:
        pairs = [(_difference2(nu, periodic_u), Iv), (Du, Dv), (Iu, _difference2(nv, periodic_v))]
    return tuple((padded(a), padded(b)) for a, b in pairs)


def _difference(n: int, periodic: bool) -> sp.csr_matrix:
    rows = n if periodic else n - 1
    r = np.arange(rows)
    return sp.csr_matrix((np.concatenate([-np.ones(rows), np.ones(rows)]),
                          (np.concatenate([r, r]), np.concatenate([r, (r + 1) % n]))), shape=(rows, n))


def _difference2(n: int, periodic: bool) -> sp.csr_matrix:
    rows = n if periodic else n - 2
    r = np.arange(rows)
    off = 0 if not periodic else -1
    return sp.csr_matrix((np.concatenate([np.ones(rows), -2 * np.ones(rows), np.ones(rows)]),
                          (np.tile(r, 3), np.concatenate([(r + off) % n, (r + off + 1) % n, (r + off + 2) % n]))),
                         shape=(rows, n))


def move_points(surface: NurbsSurface, u, v, targets, energy: Energy = MINIMAL,
                deformer: SurfaceDeformer | None = None) -> tuple[NurbsSurface, Solution]:
    """§3.1: the least-moved surface through targets (m, 3) at parameters (u, v) (m,)."""
    deformer = deformer or SurfaceDeformer(surface)
    u = np.atleast_1d(np.asarray(u, float))
    v = np.atleast_1d(np.asarray(v, float))
    targets = np.asarray(targets, float).reshape(-1, 3)
    current = surface.evaluate(u, v)
    m = u.size
    point_of_eq = np.repeat(np.arange(m), 3)
    directions = np.tile(np.eye(3), (m, 1))
    sol = deformer.solve(u, v, point_of_eq, directions, (targets - current).ravel(), energy)
    return deformer.apply(sol.displacement), sol


def min_norm_single_point(surface: NurbsSurface, u: float, v: float, target) -> np.ndarray:
    """The closed form for one point constraint on a net without poles (Piegl and Tiller §11.5):
    D_ij = R_ij (T - S(u, v)) / sum_kl R_kl^2. Returns the displacement (nu, nv, 3)."""
    idx, vals = SurfaceDeformer(surface).rows([u], [v])
    delta = np.asarray(target, float) - surface.evaluate([u], [v])[0]
    disp = np.zeros((surface.shape[0] * surface.shape[1], 3))
    np.add.at(disp, idx[0], vals[0][:, None] * delta[None, :] / np.sum(vals[0] ** 2))
    return disp.reshape(surface.shape + (3,))


# ------------------------------------------------------------------ closest points
def _param_grid(surface: NurbsSurface, per_span: int = 2) -> tuple[np.ndarray, np.ndarray]:
    (u0, u1), (v0, v1) = surface.domain_u, surface.domain_v
    nu, nv = surface.shape
    mu = max(8, per_span * nu)
    us = u0 + (u1 - u0) * (np.arange(mu) + 0.5) / mu
    mv = max(8, per_span * nv)
    vs = np.linspace(v0, v1, mv)
    return us, vs


STARTS = 3   # grid samples a foot point is sought from: at a sharp section corner the nearest one
             # can lie on the other side, where Newton settles on a foot point that is not nearest


def closest_points(surface: NurbsSurface, points, iterations: int = 12):
    """Closest surface point to each of points (k, 3): (u (k,), v (k,), xyz (k, 3), distance (k,)).

    A grid of two samples per control span in each direction gives the starts (the STARTS nearest
    samples; the nearest foot point found wins), then Newton steps on the foot-point conditions
    (S - p).Su = (S - p).Sv = 0, with u wrapped (periodic) or clamped and v clamped; a step that
    does not descend is halved. A point is done once its step is below 1e-13 of the domain (Newton
    converges quadratically: 4 or 5 steps), or once no step descends.
    """
    from scipy.spatial import cKDTree      # here: contour strokes do not need scipy.spatial (70 ms of import)

    P = np.asarray(points, float).reshape(-1, 3)
    us, vs = _param_grid(surface)
    grid = surface.evaluate_grid(us, vs).reshape(-1, 3)
    _, nearest = cKDTree(grid).query(P, k=STARTS)
    iu, iv = np.divmod(nearest.T.ravel(), vs.size)
    u, v, S, dist = _foot_points(surface, np.tile(P, (STARTS, 1)), us[iu], vs[iv], iterations)
    best = np.argmin(dist.reshape(STARTS, -1), axis=0) * len(P) + np.arange(len(P))
    return u[best], v[best], S[best], dist[best]


def _foot_points(surface: NurbsSurface, P: np.ndarray, u: np.ndarray, v: np.ndarray, iterations: int):
    """Newton from the starts u, v (k,) towards the foot points of P (k, 3); see closest_points."""
    u, v = u.copy(), v.copy()
    (u0, u1), (v0, v1) = surface.domain_u, surface.domain_v
    done_below = 1e-13 * max(u1 - u0, v1 - v0)

    def wrap(u, v):
        u = u0 + np.mod(u - u0, u1 - u0) if surface.periodic_u else np.clip(u, u0, u1)
        return u, np.clip(v, v0, v1)

    S = surface.evaluate(u, v)
    dist2 = ((S - P) ** 2).sum(-1)
    active = np.arange(len(P))
    for _ in range(iterations):
        if active.size == 0:
            break
        ua, va, Pa = u[active], v[active], P[active]
        d = surface.derivatives(ua, va, 2)
        Su, Sv, r = d["Su"], d["Sv"], Pa - d["S"]
        a, b, c = (Su * Su).sum(-1), (Su * Sv).sum(-1), (Sv * Sv).sum(-1)
        # Newton on the foot-point conditions; Gauss-Newton where the Hessian is not positive
        ha, hb, hc = a - (r * d["Suu"]).sum(-1), b - (r * d["Suv"]).sum(-1), c - (r * d["Svv"]).sum(-1)
        newton = (ha > 0) & (ha * hc - hb * hb > 1e-12 * a * c)
        a, b, c = np.where(newton, ha, a), np.where(newton, hb, b), np.where(newton, hc, c)
        gu, gv = (Su * r).sum(-1), (Sv * r).sum(-1)
        det = a * c - b * b
        ok = det > 1e-300
        safe = np.where(ok, det, 1.0)
        du = np.where(ok, (c * gu - b * gv) / safe, 0.0)
        dv = np.where(ok, (a * gv - b * gu) / safe, 0.0)
        step = np.ones(active.size)
        improved = np.zeros(active.size, bool)
        for _ in range(8):
            nu_, nv_ = wrap(ua + step * du, va + step * dv)
            S2 = surface.evaluate(nu_, nv_)
            d2 = ((S2 - Pa) ** 2).sum(-1)
            better = (d2 <= dist2[active] * (1 + 1e-12)) & ~improved
            idx = active[better]
            u[idx], v[idx], S[idx], dist2[idx] = nu_[better], nv_[better], S2[better], d2[better]
            improved |= better
            if improved.all():
                break
            step = np.where(improved, step, step * 0.5)
        active = active[improved & (np.abs(du) + np.abs(dv) >= done_below)]
    return u, v, S, np.sqrt(dist2)
