"""Orthogonal collocation of periodic orbits on a mesh of [0, 1].

The orbit x(t) of period T is written in scaled time s = t / T in [0, 1], where it solves
x'(s) = T f(x(s), p). The mesh 0 = tau_0 < ... < tau_ntst = 1 has ntst intervals; on each,
x is the polynomial of degree ncol through ncol + 1 equidistant nodes (the end nodes shared
with the neighbours, so the profile is continuous), and the differential equation holds
exactly at the ncol Gauss-Legendre points of the interval. For smooth orbits the error is
O(h^ncol) in the profile and O(h^(2 ncol)) at the mesh points, in the period and in the
parameter (de Boor and Swartz superconvergence).

Unknowns: the node values U ((ntst*ncol + 1) x n, node 0 at s = 0, the last at s = 1),
then T, then the continuation parameter lam. Equations: ntst*ncol*n collocation
equations, n periodicity equations U[0] = U[-1], an integral phase condition
int <x - x_ref, x_ref'> ds = 0 against a reference orbit, and one border row (the
pseudo-arclength condition, or a fixed parameter) supplied by the caller.

The Jacobian is assembled block-wise from f_x at the collocation points. It is factorised
by condensation (`CondensedCore`, `CondensedLU`): in each interval the unknowns of its
ncol later nodes are eliminated with the interval's block (`BlockSolver`: its inverse,
batched over the intervals, for blocks up to INVERSE_ROWS rows, its LU for larger ones),
which leaves a small system in the mesh points, T and lam (the collocation's
multiple-shooting form) for the periodicity, phase and border rows, factorised dense up to
DENSE_MAX unknowns and sparse beyond. The same
elimination gives the monodromy matrix (the collocation discretisation of the variational
equation, with the same accuracy as the orbit). On an orbit of the 66-state gear (20
intervals of 4 points) this took a sixth of the time of a sparse LU (scipy's splu) of the
whole matrix, with a componentwise backward error of 7e-10 against splu's 1e-7.

On y' = lam y, m-point Gauss-Legendre collocation is the Gauss Runge-Kutta method: over an
interval of length h it multiplies y by R(lam T h), R the (m, m) Pade approximant of e^z.
|R(z)| -> 1 as z -> -infinity (R -> (-1)^m), so a stiff mode that the mesh does not resolve
gives a multiplier prod_j R(lam T h_j) near +-1 instead of exp(lam T) ~ 0
(`discrete_multipliers`), which the continuation recognises and sets aside.

States may carry scales (an FMU's nominal values): the inner products, the phase condition
and the corrector's tests then measure state i in units of scales[i], so that a tire force
in newtons does not swamp an angle in radians.
"""
from __future__ import annotations

import functools
import math
import warnings
from dataclasses import dataclass, field
from functools import cached_property
from typing import Optional

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .system import EvaluationError, ExtendedSystem

Array = np.ndarray
# Mesh adaptation floors its monitor at this fraction of the mean, so that where the orbit
# is nearly flat an interval stays within about 1 / MONITOR_FLOOR of the uniform width.
MONITOR_FLOOR = 0.1
# Collocation blocks (ncol n rows) up to this size are inverted explicitly (`BlockSolver`).
INVERSE_ROWS = 40
# A condensed system up to this size is factorised dense (under 1 ms; scipy's sparse LU
# costs about as much in setting up its matrix alone), a larger one sparse.
DENSE_MAX = 200
_getrf, _getrs = sla.get_lapack_funcs(("getrf", "getrs"), dtype=float)


def stability_function(z: Array, m: int) -> Array:
    """R(z) = P(z) / P(-z), the (m, m) Pade approximant of e^z: the stability function of
    m-point Gauss-Legendre collocation, P(z) = sum_j (2m - j)! m! / ((2m)! j! (m - j)!) z^j."""
    j = np.arange(m + 1)
    c = np.array([math.factorial(2 * m - k) * math.factorial(m)
                  / (math.factorial(2 * m) * math.factorial(k) * math.factorial(m - k)) for k in j])
    z = np.asarray(z, dtype=complex)
    return np.polynomial.polynomial.polyval(z, c) / np.polynomial.polynomial.polyval(-z, c)


def gauss_legendre(m: int) -> tuple[Array, Array]:
    """The m Gauss-Legendre points and weights on [0, 1]."""
    z, w = np.polynomial.legendre.leggauss(m)
    return 0.5 * (z + 1.0), 0.5 * w


class LagrangeBasis:
    """The Lagrange polynomials on the given nodes of [0, 1], in monomial form (on ncol + 1
    equidistant nodes the Vandermonde matrix has condition number 7e2 for ncol = 4, 3e5 for
    ncol = 7)."""

    def __init__(self, nodes: Array) -> None:
        self.nodes = np.asarray(nodes, dtype=float)
        # coef[k, l]: coefficient of s^k in L_l(s)
        self.coef = np.linalg.inv(np.vander(self.nodes, increasing=True))

    def values(self, s: Array, derivative: int = 0) -> Array:
        """Matrix [L_l^(derivative)(s_i)], shape (len(s), ncol + 1)."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        deg = self.coef.shape[0] - 1
        k = np.arange(deg + 1)
        factor = np.ones(deg + 1)  # k (k-1) ... (k-d+1)
        for d in range(derivative):
            factor = factor * (k - d)
        powers = np.clip(k - derivative, 0, None)
        return (factor * s[:, None] ** powers) @ self.coef


@dataclass
class Evaluation:
    """What one assembly at u gives: the residual and, with the Jacobian, the collocation
    blocks, their columns of T and lam, f, f_x and f_lam at the collocation points and
    int_0^1 f_x ds over the orbit (whose eigenvalues `discrete_multipliers` takes); the
    sparse Jacobian (without the phase and border rows) on demand. A chord matrix made of
    other values than the orbit's own (`Collocation.linearisation`) has no residual."""

    residual: Optional[Array]
    # (ntst, ncol*n, (ncol+1)*n): d(collocation) / d(nodes of the interval)
    blocks: Optional[Array] = None
    params: Optional[Array] = None  # (ntst, ncol*n, 2): d(collocation) / d(T, lam)
    f: Optional[Array] = None       # (ntst*ncol, n) at the collocation points
    f_x: Optional[Array] = None     # (ntst*ncol, n, n)
    f_lam: Optional[Array] = None   # (ntst*ncol, n)
    mean_jacobian: Optional[Array] = None
    coll: Optional["Collocation"] = field(default=None, repr=False)

    @cached_property
    def jacobian(self) -> Optional[sp.csr_matrix]:
        return None if self.blocks is None else self.coll.sparse_jacobian(self)


@dataclass(frozen=True)
class _Reference:
    """What ncol-point collocation on the reference interval [0, 1] is made of, whatever the
    mesh: the Lagrange basis on ncol + 1 equidistant nodes, the Gauss-Legendre points with the
    basis and its derivative there, and ncol + 1 Gauss points (which integrate the product of
    two profiles, of degree 2 ncol, exactly) with int_0^1 L_l L_k ds."""

    basis: LagrangeBasis
    gauss_basis: LagrangeBasis  # through the collocation points
    zc: Array
    wc: Array
    Lc: Array
    Dc: Array
    wq: Array
    Lq: Array
    Dq: Array
    product_weights: Array

    @staticmethod
    @functools.lru_cache(maxsize=None)
    def of(ncol: int) -> "_Reference":
        basis = LagrangeBasis(np.linspace(0.0, 1.0, ncol + 1))
        zc, wc = gauss_legendre(ncol)
        zq, wq = gauss_legendre(ncol + 1)
        Lq = basis.values(zq)
        return _Reference(basis, LagrangeBasis(zc), zc, wc, basis.values(zc),
                          basis.values(zc, 1), wq, Lq, basis.values(zq, 1),
                          np.einsum("m,ml,mk->lk", wq, Lq, Lq))


class Collocation:
    """The discretisation of periodic orbits of an n-dimensional system on a fixed mesh."""

    def __init__(self, n: int, ntst: int, ncol: int, mesh: Array | None = None,
                 scales: Array | None = None) -> None:
        if ntst < 2 or not 1 <= ncol <= 7:
            raise ValueError(f"need ntst >= 2 and 1 <= ncol <= 7, got {ntst}, {ncol}")
        self.n, self.ntst, self.ncol = int(n), int(ntst), int(ncol)
        self.scales = np.ones(self.n) if scales is None else np.asarray(scales, dtype=float)
        if self.scales.shape != (self.n,) or not np.all(self.scales > 0):
            raise ValueError(f"need {self.n} positive state scales, got {self.scales}")
        self.mesh = np.linspace(0.0, 1.0, ntst + 1) if mesh is None else np.asarray(mesh, float)
        if self.mesh.shape != (ntst + 1,) or np.any(np.diff(self.mesh) <= 0):
            raise ValueError("the mesh must increase from 0 to 1 with ntst + 1 points")
        self.h = np.diff(self.mesh)
        ref = _Reference.of(self.ncol)  # a new mesh (every few points of a family) reuses it
        self.basis, self.gauss_basis, self.zc, self.wc = ref.basis, ref.gauss_basis, ref.zc, ref.wc
        self.Lc, self.Dc, self.wq, self.Lq, self.Dq = ref.Lc, ref.Dc, ref.wq, ref.Lq, ref.Dq
        self.n_nodes = ntst * ncol + 1
        self.size = self.n_nodes * n + 2          # unknowns: nodes, T, lam
        self.iT, self.ilam = self.n_nodes * n, self.n_nodes * n + 1
        self.node_index = ncol * np.arange(ntst)[:, None] + np.arange(ncol + 1)[None, :]
        self.mesh_nodes = ncol * np.arange(ntst + 1)                 # the nodes at mesh points
        self.interior_nodes = self.node_index[:, 1:-1]               # (ntst, ncol - 1)
        self.times = (self.mesh[:-1, None] + self.h[:, None] * self.basis.nodes[None, :-1]
                      ).ravel()
        self.times = np.append(self.times, 1.0)   # scaled time of every node
        self._pattern()
        # int_0^1 L_l L_k ds on each interval, and int_0^1 L_node ds
        self._local_weights = self.h[:, None, None] * ref.product_weights[None]
        self.node_weights = self._by_node(self._local_weights.sum(axis=2))
        # |unknown| and |residual row| in units of the scales (nodes and collocation rows
        # per state; T, lam, phase and border rows as they are)
        per_node = np.tile(1.0 / self.scales, self.n_nodes)
        self.unknown_scale = np.concatenate([per_node, [1.0, 1.0]])
        self.row_scale = per_node  # ntst*ncol collocation rows and the periodicity row

    # --- layout ------------------------------------------------------------------------
    def _pattern(self) -> None:
        """Row and column indices of the collocation blocks in the Jacobian."""
        n, ncol = self.n, self.ncol
        start = (ncol * n * np.arange(self.ntst))[:, None, None]    # interval j's first row
        shape = (self.ntst, ncol * n, (ncol + 1) * n)
        self._block_rows = np.broadcast_to(start + np.arange(ncol * n)[:, None], shape).ravel()
        self._block_cols = np.broadcast_to(start + np.arange((ncol + 1) * n), shape).ravel()
        self.n_colloc = self.ntst * ncol * n

    def _by_node(self, values: Array) -> Array:
        """Per node, the sum of per-interval values (ntst, ncol + 1, ...) at its nodes: a mesh
        point is the last node of one interval and the first of the next."""
        out = np.empty((self.n_nodes, *values.shape[2:]))
        out[:-1] = values[:, :-1].reshape(-1, *values.shape[2:])
        out[-1] = 0.0
        out[self.mesh_nodes[1:]] += values[:, -1]
        return out

    def _weigh(self, nodes: Array) -> Array:
        """W Y for node values Y (n_nodes, n), where int_0^1 <x, y> ds = X . (W Y), states
        measured in their scales: <x, y> = sum_i x_i y_i / scales_i^2."""
        local = self._local_weights @ nodes[self.node_index]          # (ntst, ncol + 1, n)
        return self._by_node(local) / self.scales ** 2

    def nodes(self, u: Array) -> Array:
        return u[: self.iT].reshape(self.n_nodes, self.n)

    def pack(self, nodes: Array, T: float, lam: float) -> Array:
        return np.concatenate([np.asarray(nodes, float).ravel(), [T, lam]])

    # --- inner products ----------------------------------------------------------------
    def weighted(self, v: Array) -> Array:
        """The row w with w . u = <v, u>: int <v_x, u_x> ds + v_T u_T + v_lam u_lam."""
        return np.concatenate([self._weigh(self.nodes(v)).ravel(), v[self.iT:]])

    def inner(self, v: Array, u: Array) -> float:
        return float(self.weighted(v) @ u)

    def phase_row(self, ref_nodes: Array) -> Array:
        """The row r with r . u = int <x, x_ref'> ds (zero on T and lam)."""
        xr = ref_nodes[self.node_index]                               # (ntst, ncol+1, n)
        dref = np.einsum("ml,jln->jmn", self.Dq, xr)                  # h cancels with ds
        contrib = np.einsum("m,ml,jmn->jln", self.wq, self.Lq, dref)
        return np.concatenate([(self._by_node(contrib) / self.scales ** 2).ravel(), [0.0, 0.0]])

    def mean(self, nodes: Array) -> Array:
        """int_0^1 x ds, per state."""
        return self.node_weights @ nodes

    def deviation_inner(self, a: Array, b: Array) -> float:
        """int <x_a - mean(x_a), x_b - mean(x_b)> ds of two orbits (node arrays): negative
        when b is a's oscillation turned over, as after passing through zero amplitude."""
        da, db = a - self.mean(a), b - self.mean(b)
        return float(np.sum(da * self._weigh(db)))

    # --- profiles ----------------------------------------------------------------------
    def evaluate_profile(self, nodes: Array, s: Array) -> Array:
        """x(s) at scaled times s in [0, 1], shape (len(s), n)."""
        s = np.clip(np.atleast_1d(np.asarray(s, float)), 0.0, 1.0)
        j = np.clip(np.searchsorted(self.mesh, s, side="right") - 1, 0, self.ntst - 1)
        local = (s - self.mesh[j]) / self.h[j]
        L = self.basis.values(local)                                  # (len(s), ncol+1)
        return np.einsum("il,iln->in", L, nodes[self.node_index[j]])

    def extrema(self, nodes: Array) -> tuple[Array, Array]:
        """Max and min over the orbit of each state, of the piecewise polynomial itself:
        at the nodes, and at the critical points of the intervals next to the best node."""
        hi, lo = nodes.max(axis=0), nodes.min(axis=0)
        if self.ncol == 1:
            return hi, lo
        # the intervals next to each state's best node (both ends of the orbit where it is
        # the first or last node, one point): per state 4 candidates for max, 4 for min
        k = np.stack([np.argmax(nodes, axis=0), np.argmin(nodes, axis=0)])       # (2, n)
        first = np.maximum(k - 1, 0) // self.ncol
        second = np.minimum(k, self.n_nodes - 2) // self.ncol
        end = (k == 0) | (k == self.n_nodes - 1)
        j = np.stack([first, second, np.where(end, 0, first),
                      np.where(end, self.ntst - 1, first)], axis=-1)             # (2, n, 4)
        states = np.arange(self.n)[None, :, None, None]
        values = nodes[self.node_index[j], states]                        # (2, n, 4, ncol + 1)
        c = np.einsum("kl,...l->...k", self.basis.coef, values)                # monomials in s
        top, bottom = _critical_values(c.reshape(-1, self.ncol + 1))
        hi = np.maximum(hi, top.reshape(2, self.n, 4)[0].max(axis=1))
        lo = np.minimum(lo, bottom.reshape(2, self.n, 4)[1].min(axis=1))
        return hi, lo

    def interpolate_to(self, other: "Collocation", nodes: Array) -> Array:
        """This orbit's node values on the nodes of another discretisation."""
        return self.evaluate_profile(nodes, other.times)

    def adapted_mesh(self, nodes: Array) -> Array:
        """A mesh that equidistributes the local error estimate h_j^(ncol+1) |x^(ncol+1)|.

        x^(ncol) is constant on each interval (the profile is a polynomial of degree ncol);
        its jumps between neighbouring intervals, over the distance of their midpoints,
        estimate x^(ncol+1) at the mesh points (periodically)."""
        ncol = self.ncol
        lead = np.einsum("l,jln->jn", self.basis.coef[ncol], nodes[self.node_index])
        d = math.factorial(ncol) * lead / self.h[:, None] ** ncol         # x^(ncol), per interval
        jump = np.linalg.norm(d - np.roll(d, 1, axis=0), axis=1)        # at tau_j, j = 0..ntst-1
        dist = 0.5 * (self.h + np.roll(self.h, 1))
        e = jump / dist
        theta = (0.5 * (e + np.roll(e, -1))) ** (1.0 / (ncol + 1))
        if not np.all(np.isfinite(theta)) or theta.max() == 0.0:
            return self.mesh.copy()
        theta = np.maximum(theta, MONITOR_FLOOR * np.mean(theta))
        cumulative = np.concatenate([[0.0], np.cumsum(self.h * theta)])
        targets = np.linspace(0.0, cumulative[-1], self.ntst + 1)
        mesh = np.interp(targets, cumulative, self.mesh)
        mesh[0], mesh[-1] = 0.0, 1.0
        return mesh

    # --- equations ---------------------------------------------------------------------
    def assemble(self, ext: ExtendedSystem, u: Array, jacobian: bool = True) -> Evaluation:
        """Residual of the collocation and periodicity equations at u and, if asked, their
        linearisation (the caller adds the phase and border rows, which are linear)."""
        n = self.n
        X = self.nodes(u)
        T, lam = float(u[self.iT]), float(u[self.ilam])
        Xj = X[self.node_index]                                       # (ntst, ncol+1, n)
        Xc = (self.Lc @ Xj).reshape(-1, n)                            # collocation points
        dX = (self.Dc @ Xj) / self.h[:, None, None]
        if not jacobian:
            F = ext.f_many(Xc, lam)
            return Evaluation(self._residual(X, dX, T, F))
        F, A, Fl = linearise(ext, Xc, lam)
        return self.linearisation(T, F, A, Fl, self._residual(X, dX, T, F))

    def _residual(self, X: Array, dX: Array, T: float, F: Array) -> Array:
        return np.concatenate([(dX - T * F.reshape(dX.shape)).ravel(), X[0] - X[-1]])

    def linearisation(self, T: float, F: Array, A: Array, Fl: Array,
                      residual: Optional[Array] = None) -> Evaluation:
        """The Evaluation of f, f_x and f_lam at the collocation points (rows of F, A, Fl) for
        the period T; without a residual, a chord matrix built from other values than the
        orbit's own (carried over from another mesh, extrapolated)."""
        n, ncol, ntst = self.n, self.ncol, self.ntst
        # block[j, k, a, l, b] = Dc[k, l] / h_j delta_ab - T Lc[k, l] A[j, k, a, b]
        blocks = (np.einsum("kl,ab->kalb", self.Dc, np.eye(n))[None]
                  / self.h[:, None, None, None, None]
                  - T * np.einsum("kl,jkab->jkalb", self.Lc, A.reshape(ntst, ncol, n, n)))
        blocks = blocks.reshape(ntst, ncol * n, (ncol + 1) * n)
        params = np.stack([-F.reshape(ntst, ncol * n), -T * Fl.reshape(ntst, ncol * n)], axis=2)
        mean_jacobian = np.einsum("j,k,jkab->ab", self.h, self.wc, A.reshape(ntst, ncol, n, n))
        return Evaluation(residual, blocks, params, F, A, Fl, mean_jacobian, self)

    def sparse_jacobian(self, core: Evaluation) -> sp.csr_matrix:
        """The collocation and periodicity rows of the Jacobian as a sparse matrix."""
        n, nc = self.n, self.n_colloc
        per = np.arange(n)
        rows = np.concatenate([self._block_rows, np.arange(nc), np.arange(nc),
                               nc + per, nc + per])
        cols = np.concatenate([self._block_cols, np.full(nc, self.iT), np.full(nc, self.ilam),
                               per, self.iT - n + per])
        vals = np.concatenate([core.blocks.ravel(), core.params[:, :, 0].ravel(),
                               core.params[:, :, 1].ravel(), np.ones(n), -np.ones(n)])
        return sp.csr_matrix((vals, (rows, cols)), shape=(nc + n, self.size))

    def carry(self, source: "Collocation", values: Array) -> Array:
        """Values at the collocation points of `source` (rows), interpolated to these points:
        the polynomial through the ncol points of each of source's intervals (O(h^ncol))."""
        s = (self.mesh[:-1, None] + self.h[:, None] * self.zc[None, :]).ravel()
        j = np.clip(np.searchsorted(source.mesh, s, side="right") - 1, 0, source.ntst - 1)
        w = source.gauss_basis.values((s - source.mesh[j]) / source.h[j])  # (points, ncol)
        points = source.ncol * j[:, None] + np.arange(source.ncol)[None, :]
        return np.einsum("ik,ik...->i...", w, values[points])

    def factor(self, core: Evaluation, phase: Array, border: Array) -> "CondensedLU":
        """The matrix [core Jacobian; phase; border], factorised by condensation."""
        return CondensedCore(self, core).bordered(phase, border)

    def monodromy(self, blocks: Array) -> Array:
        """Monodromy matrix: on each interval the linearised collocation equations give the
        end node from the start node (v_end = P_j v_start); M = P_(ntst-1) ... P_0."""
        n = self.n
        return _chain(-np.linalg.solve(blocks[:, :, n:], blocks[:, :, :n])[:, -n:, :])

    @cached_property
    def reduced_pattern(self) -> tuple[Array, Array]:
        """Rows and columns of the condensed system's sparse part, in the order of
        `CondensedLU`'s values: m_(j+1), G_j m_j, E_j (T, lam), the periodicity, then the
        two dense rows."""
        n, ntst = self.n, self.ntst
        size = (ntst + 1) * n + 2
        eq = np.arange(ntst * n).reshape(ntst, n)                    # interval j's n rows
        first = (n * np.arange(ntst))[:, None] + np.arange(n)[None, :]  # columns of m_j
        per = ntst * n + np.arange(n)
        rows = [eq.ravel(), np.repeat(eq.ravel(), n), np.repeat(eq.ravel(), 2), per, per,
                np.repeat([size - 2, size - 1], size)]
        cols = [(first + n).ravel(), np.tile(first, (1, n)).reshape(ntst, n, n).ravel(),
                np.tile([size - 2, size - 1], ntst * n), np.arange(n), ntst * n + np.arange(n),
                np.tile(np.arange(size), 2)]
        return np.concatenate(rows), np.concatenate(cols)

    def discrete_multipliers(self, eigenvalues: Array, T: float) -> Array:
        """What this mesh makes of exp(lam T) for a mode x' = lam x: prod_j R(lam T h_j)."""
        z = np.asarray(eigenvalues, dtype=complex)[:, None] * (T * self.h)[None, :]
        return np.prod(stability_function(z, self.ncol), axis=1)


def _critical_values(c: Array) -> tuple[Array, Array]:
    """Per row of c (monomial coefficients in s), the largest and the smallest value of the
    polynomial at its real critical points in (0, 1) (-inf and inf where it has none): what
    np.polynomial's polyroots and polyval compute row by row (the roots of the derivative as
    the eigenvalues of its rotated companion matrix, the values by Horner's rule), for all
    rows at once."""
    d = c[:, 1:] * np.arange(1, c.shape[1])        # the derivatives
    roots = np.full((len(c), d.shape[1] - 1), np.nan, dtype=complex)
    regular = d[:, -1] != 0
    if d.shape[1] == 2:
        roots[regular, 0] = -d[regular, 0] / d[regular, 1]
    elif np.any(regular):
        m = d.shape[1] - 1
        companion = np.zeros((np.count_nonzero(regular), m, m))
        companion[:, np.arange(1, m), np.arange(m - 1)] = 1.0
        companion[:, :, -1] -= d[regular, :-1] / d[regular, -1:]
        roots[regular] = np.linalg.eigvals(companion[:, ::-1, ::-1])
    for i in np.flatnonzero(~regular):  # a lower degree: np.polynomial's own
        r = np.polynomial.polynomial.polyroots(d[i])
        roots[i, : r.size] = r
    x = roots.real
    inside = (np.abs(roots.imag) < 1e-12) & (x > 0.0) & (x < 1.0)
    values = c[:, -1:] + 0.0 * x
    for k in range(2, c.shape[1] + 1):
        values = c[:, -k, None] + values * x
    return (np.where(inside, values, -np.inf).max(axis=1, initial=-np.inf),
            np.where(inside, values, np.inf).min(axis=1, initial=np.inf))


def linearise(ext: ExtendedSystem, X: Array, lam: float) -> tuple[Array, Array, Array]:
    """f, f_x and f_lam at the rows of X. A system with `linearise_many(X, p) -> (f, f_x,
    f_p)` gives them in one call (several FMU instances in parallel, say), counted and
    checked here as ExtendedSystem counts and checks its calls; otherwise f, f_x and f_lam
    at one point, then the next: a model that keeps the linearisation of its last point (an
    FMU's Jacobian cache) computes it once a point."""
    batch = getattr(ext.system, "linearise_many", None)
    if not callable(batch):
        at_points = [(ext.f(x, lam), ext.jac_x(x, lam), ext.jac_lam(x, lam)) for x in X]
        return tuple(np.array([a[k] for a in at_points]) for k in range(3))
    p = ext.params(lam)
    m, n = X.shape
    ext.nfev += m
    ext.njev += m
    try:
        F, A, P = (np.asarray(v, dtype=float) for v in batch(X, p))
    except Exception as exc:  # any model failure is a failed evaluation, as in ExtendedSystem
        raise EvaluationError(f"linearise_many raised {type(exc).__name__}: {exc} at "
                              f"p = {p[ext.index]:.10g}") from exc
    if F.shape != (m, n) or A.shape != (m, n, n) or P.shape != (m, n, p.size):
        raise EvaluationError(f"linearise_many returned shapes {F.shape}, {A.shape}, {P.shape}")
    if not (np.all(np.isfinite(F)) and np.all(np.isfinite(A)) and np.all(np.isfinite(P))):
        raise EvaluationError(f"linearise_many returned non-finite values at "
                              f"p = {p[ext.index]:.10g}")
    return F, A, P[:, :, ext.index]


def _chain(P: Array) -> Array:
    """P[-1] ... P[1] P[0]."""
    M = np.eye(P.shape[1])
    for Pj in P:
        M = Pj @ M
    return M


class BlockSolver:
    """Solves with every block K_j of a stack (ntst, m, m) at once. Small blocks are
    inverted (one batched call) so that a solve is one batched product; larger ones are
    LU-factorised and solved block by block, as scipy loops over a batch in Python (about 20
    us a block), which costs less than the inverse's extra 4/3 m^3 flops from m = 40 on."""

    def __init__(self, K: Array) -> None:
        with warnings.catch_warnings():  # a singular block shows as non-finite values below
            warnings.simplefilter("ignore", sla.LinAlgWarning)
            try:
                self.inverse = np.linalg.inv(K) if K.shape[1] <= INVERSE_ROWS else None
            except np.linalg.LinAlgError:
                raise np.linalg.LinAlgError("singular collocation block") from None
            self.lu = None if self.inverse is not None else sla.lu_factor(K, check_finite=False)

    def solve(self, B: Array) -> Array:
        """K_j^-1 B_j for B of shape (ntst, m, k)."""
        if self.inverse is not None:
            return self.inverse @ B
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", sla.LinAlgWarning)
            return sla.lu_solve(self.lu, B, check_finite=False)


class CondensedCore:
    """The collocation blocks of one linearisation with the ncol later nodes of each interval
    eliminated: K_j, the block's columns of those nodes (`BlockSolver`), G_j = K_j^-1 (the
    block's columns of the first node) and E_j = K_j^-1 (its columns of T and lam). The
    later nodes of interval j are then g_j - G_j m_j - E_j (T, lam), with m_j its first
    node and g_j = K_j^-1 (its right-hand side); the last of them is m_(j+1), and -G_j^end
    is the interval's factor of the monodromy matrix."""

    def __init__(self, coll: Collocation, core: Evaluation) -> None:
        n = coll.n
        self.coll = coll
        self.blocks = BlockSolver(core.blocks[:, :, n:])
        GE = self.blocks.solve(np.concatenate([core.blocks[:, :, :n], core.params], axis=2))
        if not np.all(np.isfinite(GE)):
            raise np.linalg.LinAlgError("singular collocation block")
        self.G, self.E = GE[:, :, :n], GE[:, :, n:]

    def monodromy(self) -> Array:
        """The monodromy matrix of `Collocation.monodromy`, from the same elimination."""
        return _chain(-self.G[:, -self.coll.n:, :])

    def bordered(self, phase: Array, border: Array) -> "CondensedLU":
        return CondensedLU(self, np.vstack([phase, border]))


class CondensedLU:
    """[core Jacobian; phase; border] solved through `CondensedCore`: the condensed system in
    the mesh points m_0 ... m_ntst and (T, lam) has the rows m_(j+1) + G_j^end m_j +
    E_j^end (T, lam) = g_j^end, the periodicity m_0 - m_ntst, and the two dense rows with
    the interior nodes substituted; an LU of it (size (ntst + 1) n + 2, dense up to
    DENSE_MAX)."""

    def __init__(self, core: CondensedCore, rows: Array) -> None:
        coll = self.coll = core.coll
        self.core = core
        n, ntst, ncol = coll.n, coll.ntst, coll.ncol
        nodes = rows[:, : coll.iT].reshape(2, coll.n_nodes, n)
        # the dense rows' weights of the interior nodes, as g_j's interior part is laid out
        self.interior = nodes[:, coll.interior_nodes].reshape(2, ntst * (ncol - 1) * n)
        inner = self.interior.reshape(2, ntst, (ncol - 1) * n)
        mesh = nodes[:, coll.mesh_nodes].copy()                       # (2, ntst + 1, n)
        mesh[:, :-1] -= np.einsum("rjk,jkn->rjn", inner, core.G[:, :-n, :])
        tail = rows[:, coll.iT:] - np.einsum("rjk,jkt->rt", inner, core.E[:, :-n, :])
        size = (ntst + 1) * n + 2
        r, c = coll.reduced_pattern
        vals = np.concatenate([np.ones(ntst * n), core.G[:, -n:, :].ravel(),
                               core.E[:, -n:, :].ravel(), np.ones(n), -np.ones(n),
                               mesh.ravel()[: (ntst + 1) * n], tail[0],
                               mesh.ravel()[(ntst + 1) * n:], tail[1]])
        if size <= DENSE_MAX:
            M = np.zeros((size, size))
            M[r, c] = vals  # the pattern has each entry once
            self.dense = _getrf(M, overwrite_a=True)[:2]
            if not np.all(np.isfinite(self.dense[0])) or np.any(np.diag(self.dense[0]) == 0.0):
                raise np.linalg.LinAlgError("singular condensed collocation system")
        else:
            self.dense = None
            self.lu = spla.splu(sp.csc_matrix((vals, (r, c)), shape=(size, size)))

    def solve(self, b: Array) -> Array:
        coll, core = self.coll, self.core
        n, ntst, ncol, nc = coll.n, coll.ntst, coll.ncol, coll.n_colloc
        g = core.blocks.solve(b[:nc].reshape(ntst, ncol * n, 1))[:, :, 0]
        rhs = np.concatenate([g[:, -n:].ravel(), b[nc:nc + n],
                              b[nc + n:] - self.interior @ g[:, :-n].ravel()])
        z = self.lu.solve(rhs) if self.dense is None else _getrs(*self.dense, rhs)[0]
        mesh, t = z[:-2].reshape(ntst + 1, n), z[-2:]
        y = g - (core.G @ mesh[:-1, :, None])[:, :, 0] - core.E @ t
        x = np.empty(coll.size)
        X = x[: coll.iT].reshape(coll.n_nodes, n)
        X[coll.mesh_nodes] = mesh
        X[coll.interior_nodes] = y[:, :-n].reshape(ntst, ncol - 1, n)
        x[coll.iT:] = t
        return x
