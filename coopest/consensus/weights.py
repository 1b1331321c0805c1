"""Consensus weight designs W over an undirected graph and their convergence conditions
(model.md §7; paper eqs. 3, 5–7, 18; Xiao & Boyd, Systems & Control Letters 53, 2004).

Every design returns a symmetric W with W·1 = 1 and 1ᵀW = 1ᵀ: off-diagonal weights on the
graph's edges, self-weights w_ii = 1 − Σ_j w_ij. W is a canonical CSR matrix whose pattern is
the graph's edges plus the whole diagonal (an edge is stored even when its weight is zero), so
its off-diagonal entries, read row by row, are the graph's entries in the same order.

Designs that need global knowledge (`best_constant`, `fdla`) are computed per connected
component: on a disconnected graph the whole-graph λ_{n−1}(L) is 0, and what must converge is
each component towards its own average. ρ is likewise taken per component (ρ(W − 11ᵀ/n) of
the whole matrix would be 1 on any disconnected graph).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph

from coopest.network.graph import connected_components

WEIGHT_DESIGNS = ("constant", "max_degree", "best_constant", "metropolis", "fdla")
TOLERANCE = 1e-9  # of the convergence conditions (eqs. 5–7)


def weight_matrix(
    adjacency: sp.spmatrix | np.ndarray, design: str, alpha: float | None = None
) -> sp.csr_matrix:
    """Consensus weights W over the graph `adjacency` (symmetric, no self-loops; its nonzero
    pattern is the edge set) for one of the designs:

    - ``constant``: W = I − αL, edge weight `alpha` (paper eq. 18);
    - ``max_degree``: α = 1/(d_max + 1);
    - ``best_constant``: α* = 2/(λ1(L) + λ_{n−1}(L)), per connected component;
    - ``metropolis``: w_ij = 1/(1 + max(d_i, d_j));
    - ``fdla``: fastest symmetric weights, the Xiao–Boyd SDP min ‖W − 11ᵀ/n‖₂ solved with
      cvxpy (Clarabel, SCS as fallback), per connected component.
    """
    a = _canonical_adjacency(adjacency)
    n = a.shape[0]
    rows = np.repeat(np.arange(n), np.diff(a.indptr))
    cols = a.indices
    degree = np.diff(a.indptr)
    if design == "constant":
        if alpha is None or not alpha > 0:
            raise ValueError(f"the constant design needs an edge weight alpha > 0, got {alpha}")
        w = np.full(a.nnz, float(alpha))
    elif design == "max_degree":
        w = np.full(a.nnz, 1.0 / (degree.max(initial=0) + 1))
    elif design == "best_constant":
        w = _best_constant_alpha(a)[rows]
    elif design == "metropolis":
        w = 1.0 / (1.0 + np.maximum(np.repeat(degree, degree), degree[cols]))
    elif design == "fdla":
        w = _fdla_weights(a, rows, cols)
    else:
        raise ValueError(f"unknown weight design {design!r}; one of {', '.join(WEIGHT_DESIGNS)}")
    return _with_self_weights(a, rows, w)


@dataclass(frozen=True)
class Convergence:
    """The convergence conditions of x(k+1) = W x(k) (paper eqs. 5–7), per component."""

    column_sum_error: float  # max |1ᵀW − 1ᵀ|            (eq. 5)
    row_sum_error: float  # max |W·1 − 1|                 (eq. 6)
    rho: float  # max over components of ρ(W_c − 11ᵀ/n_c)  (eq. 7)

    @property
    def converges(self) -> bool:
        return (
            self.column_sum_error <= TOLERANCE
            and self.row_sum_error <= TOLERANCE
            and self.rho < 1 - TOLERANCE
        )


def convergence(weights: sp.spmatrix) -> Convergence:
    """Check eqs. 5–7 for W; ρ from an eigen-decomposition of each connected component of the
    graph of W (its stored off-diagonal pattern)."""
    w = sp.csr_matrix(weights)
    return Convergence(
        column_sum_error=float(np.abs(np.asarray(w.sum(axis=0)).ravel() - 1).max(initial=0)),
        row_sum_error=float(np.abs(np.asarray(w.sum(axis=1)).ravel() - 1).max(initial=0)),
        rho=convergence_rate(w),
    )


def convergence_rate(weights: sp.spmatrix) -> float:
    """ρ(W − 11ᵀ/n) per connected component of the graph of W, the largest of them: the
    asymptotic factor by which each iteration shrinks the disagreement (eq. 7). Dense
    eigenvalues per component: meant for checks and fixed graphs, not for every round."""
    w = sp.csr_matrix(weights)
    count, labels = connected_components(w)
    rho = 0.0
    for c in range(count):  # per component of a fixed graph, not per vehicle
        nodes = np.flatnonzero(labels == c)
        block = w[nodes][:, nodes].toarray() - 1.0 / len(nodes)
        if np.allclose(block, block.T, rtol=0, atol=1e-12):
            eig = np.linalg.eigvalsh((block + block.T) / 2)
        else:
            eig = np.linalg.eigvals(block)
        rho = max(rho, float(np.abs(eig).max()))
    return rho


# --------------------------------------------------------------------------------------------


def _canonical_adjacency(adjacency: sp.spmatrix | np.ndarray) -> sp.csr_matrix:
    a = sp.csr_matrix(adjacency, dtype=float)
    if a.shape[0] != a.shape[1]:
        raise ValueError(f"adjacency must be square, got {a.shape}")
    if not a.has_canonical_format:
        a = a.copy()
        a.sum_duplicates()
    if np.any(a.data != 1.0):  # the pattern is the edge set: no stored zeros, a link counts once
        a = a.copy()
        a.eliminate_zeros()
        a.data[:] = 1.0
    if np.any(a.diagonal() != 0):
        raise ValueError("adjacency has self-loops")
    t = a.T.tocsr()
    t.sort_indices()
    if not (np.array_equal(a.indptr, t.indptr) and np.array_equal(a.indices, t.indices)):
        raise ValueError("adjacency must be symmetric")
    return a


def _with_self_weights(a: sp.csr_matrix, rows: np.ndarray, w: np.ndarray) -> sp.csr_matrix:
    """Canonical CSR W with off-diagonal weights `w` on the entries of `a` (row-major order)
    and self-weights 1 − Σ_j w_ij inserted at their sorted place in each row."""
    n, nnz = a.shape[0], a.nnz
    vertices = np.arange(n)
    # entry keys are ascending in a canonical matrix: the diagonal goes where its key would
    diag_at = np.searchsorted(rows * n + a.indices, vertices * (n + 1)) + vertices
    off = np.ones(nnz + n, dtype=bool)
    off[diag_at] = False
    indices = np.empty(nnz + n, dtype=a.indices.dtype)
    data = np.empty(nnz + n)
    indices[off], data[off] = a.indices, w
    indices[diag_at], data[diag_at] = vertices, 1.0 - row_sums(a.indptr, w)
    return sp.csr_matrix((data, indices, a.indptr + np.arange(n + 1)), shape=(n, n))


def row_sums(indptr: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Σ of `values` over each row of a CSR structure `indptr` (0 for an empty row)."""
    out = np.zeros(len(indptr) - 1)
    nonempty = np.flatnonzero(np.diff(indptr))
    if len(nonempty):
        out[nonempty] = np.add.reduceat(values, indptr[nonempty])
    return out


def laplacian_eigenvalues(a: sp.spmatrix) -> np.ndarray:
    """Eigenvalues of L = D − A in ascending order (dense: small fixed graphs)."""
    lap = csgraph.laplacian(a).toarray()
    return np.linalg.eigvalsh(lap)


def _best_constant_alpha(a: sp.csr_matrix) -> np.ndarray:
    """α* = 2/(λ1(L_c) + λ_{n−1}(L_c)) of each vertex's component (Xiao–Boyd order:
    λ1 largest, λ_{n−1} the smallest nonzero one)."""
    count, labels = connected_components(a)
    alpha = np.zeros(a.shape[0])
    for c in range(count):  # per component of a fixed graph, not per vehicle
        nodes = np.flatnonzero(labels == c)
        if len(nodes) < 2:
            continue
        lam = laplacian_eigenvalues(a[nodes][:, nodes])
        alpha[nodes] = 2.0 / (lam[-1] + lam[1])
    return alpha


def _fdla_weights(a: sp.csr_matrix, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """Xiao–Boyd fastest distributed linear averaging weights of every entry of `a`:
    minimise ‖I − B·diag(w)·Bᵀ − 11ᵀ/n‖₂ over the edge weights w of each component
    (B = incidence matrix); W is symmetric, so this norm is ρ(W − 11ᵀ/n)."""
    n = a.shape[0]
    upper = rows < cols
    u, v = rows[upper], cols[upper]  # each edge once, sorted by (u, v)
    edge_w = np.zeros(len(u))
    count, labels = connected_components(a)
    for c in range(count):  # per component of a fixed graph, not per vehicle
        nodes = np.flatnonzero(labels == c)
        if len(nodes) < 2:
            continue
        local = np.full(n, -1)
        local[nodes] = np.arange(len(nodes))
        sel = np.flatnonzero(labels[u] == c)
        incidence = np.zeros((len(nodes), len(sel)))
        incidence[local[u[sel]], np.arange(len(sel))] = 1.0
        incidence[local[v[sel]], np.arange(len(sel))] = -1.0
        edge_w[sel] = _solve_fdla(incidence)
    lo, hi = np.minimum(rows, cols), np.maximum(rows, cols)
    return edge_w[np.searchsorted(u * n + v, lo * n + hi)]


def _solve_fdla(incidence: np.ndarray) -> np.ndarray:
    """min s subject to −sI ⪯ I − B·diag(w)·Bᵀ − 11ᵀ/n ⪯ sI (two n×n PSD cones: an order of
    magnitude faster than the 2n×2n cone of sigma_max; ≈ 0.2 s at n = 30, 4 s at n = 60)."""
    import cvxpy as cp  # here, not at the top: a second of every run's start, for fdla only

    n, m = incidence.shape
    w, s = cp.Variable(m), cp.Variable()
    gap = np.eye(n) - incidence @ cp.diag(w) @ incidence.T - np.full((n, n), 1.0 / n)
    gap = (gap + gap.T) / 2  # symmetric by construction; this lets cvxpy see it
    eye = np.eye(n)
    problem = cp.Problem(cp.Minimize(s), [gap << s * eye, gap >> -s * eye])
    for solver in (cp.CLARABEL, cp.SCS):
        try:
            problem.solve(solver=solver)
        except cp.error.SolverError:
            continue
        if problem.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) and w.value is not None:
            return np.asarray(w.value, dtype=float)
    raise RuntimeError(f"fdla: the SDP solvers failed on a {n}-vertex component ({problem.status})")
