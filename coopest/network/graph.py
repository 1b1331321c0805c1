"""Communication graphs (model.md §6): the range graph of a beacon round, fixed topologies, and
their connected components.

Every graph is an undirected adjacency over n vehicles: a symmetric 0/1
``scipy.sparse.csr_matrix`` without self-loops, in canonical form (indices sorted within each
row, no duplicates), so that its entries can be read in row-major order (receiver, sender).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numba
import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph
from scipy.spatial import cKDTree


@dataclass(frozen=True)
class DirectedLinks:
    """Directed links src → dst of a graph, one per ordered pair, sorted by (dst, src).

    `src`, `dst` are vertex indices (int64), `distance` is ‖p_dst − p_src‖ [m].
    """

    src: np.ndarray
    dst: np.ndarray
    distance: np.ndarray

    def __len__(self) -> int:
        return len(self.src)


def range_graph(positions: np.ndarray, radius: float) -> sp.csr_matrix:
    """Adjacency of the points within `radius` [m] of each other (‖p_i − p_j‖ ≤ R, model.md §6).

    `positions` has shape (N, 2) [m]. Built with a k-d tree (O(N log N + pairs)); returns the
    symmetric 0/1 adjacency without self-loops, in canonical CSR form.
    """
    positions = _as_positions(positions)
    pairs = cKDTree(positions).query_pairs(float(radius), output_type="ndarray")
    return _adjacency_from_pairs(len(positions), pairs[:, 0], pairs[:, 1])


def directed_links(adjacency: sp.csr_matrix, positions: np.ndarray) -> DirectedLinks:
    """Both directions of every edge of a canonical adjacency, with the distance of each."""
    positions = _as_positions(positions)
    n = adjacency.shape[0]
    if len(positions) != n:
        raise ValueError(f"{len(positions)} positions for a graph of {n} vertices")
    x, y = np.ascontiguousarray(positions.T)
    src, dst, distance = _links_of(adjacency.indptr, adjacency.indices, x, y)
    return DirectedLinks(src=src, dst=dst, distance=distance)


def range_links(positions: np.ndarray, radius: float) -> DirectedLinks:
    """The directed links in range (both directions of every pair of `range_graph`)."""
    return directed_links(range_graph(positions, radius), positions)


def ring_lattice(n: int, degree: int) -> sp.csr_matrix:
    """Ring lattice: vertex i linked to the `degree`/2 nearest vertices on each side.

    `degree` must be even; with n ≤ degree every vertex reaches every other (complete graph).
    """
    if degree < 0 or degree % 2:
        raise ValueError(f"ring lattice degree must be even and ≥ 0, got {degree}")
    i = np.arange(n)
    hops = np.arange(1, degree // 2 + 1)
    a = np.repeat(i, len(hops))
    b = (a + np.tile(hops, n)) % max(n, 1)
    return _adjacency_from_pairs(n, *_unique_pairs(n, a, b))


def path_graph(n: int) -> sp.csr_matrix:
    """Path (platoon) 0 – 1 – … – n−1."""
    i = np.arange(max(n - 1, 0))
    return _adjacency_from_pairs(n, i, i + 1)


def complete_graph(n: int) -> sp.csr_matrix:
    """Every vertex linked to every other."""
    a, b = np.triu_indices(n, 1)
    return _adjacency_from_pairs(n, a, b)


def edge_list_graph(n: int, edges: Sequence[tuple[int, int]] | np.ndarray) -> sp.csr_matrix:
    """Undirected graph of an explicit edge list over vertices 0…n−1 (duplicates merged)."""
    e = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    if e.size and (e.min() < 0 or e.max() >= n):
        raise ValueError(f"edge endpoints must lie in [0, {n})")
    if np.any(e[:, 0] == e[:, 1]):
        raise ValueError("an edge joins a vertex to itself")
    return _adjacency_from_pairs(n, *_unique_pairs(n, e[:, 0], e[:, 1]))


def fixed_topology(
    topology: str, n: int, degree: int = 2, edges: Sequence[tuple[int, int]] = ()
) -> sp.csr_matrix:
    """The fixed graph `topology` (``ring`` lattice of `degree`, ``path``, ``complete``, or
    the explicit undirected `edges`) over n vehicles, vertex k being the k-th connected vehicle
    in departure (uid) order.

    While the fleet is still filling up, a ring lattice over n ≤ degree vehicles is complete and
    edges to vehicles not yet present are left out (the experiment checks refuse a fleet that
    can never have them).
    """
    if topology == "ring":
        return ring_lattice(n, degree)
    if topology == "path":
        return path_graph(n)
    if topology == "complete":
        return complete_graph(n)
    if topology == "edges":
        pairs = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
        if np.any(pairs < 0):
            raise ValueError("edge endpoints must be vehicle indices ≥ 0")
        return edge_list_graph(n, pairs[pairs.max(axis=1, initial=-1) < n])
    raise ValueError(f"{topology!r} is not a fixed topology")


def connected_components(adjacency: sp.spmatrix) -> tuple[int, np.ndarray]:
    """Number of connected components and the component label of every vertex."""
    count, labels = csgraph.connected_components(adjacency, directed=False)
    return int(count), labels


def link_components(n: int, src: np.ndarray, dst: np.ndarray) -> tuple[int, np.ndarray]:
    """`connected_components` of the graph over n vertices whose edges are the links
    src_k — dst_k (either direction, repeats allowed), by union–find over the links without
    building the matrix; labels numbered as scipy's: in the order of each component's lowest
    vertex."""
    labels = np.empty(n, dtype=np.int32)
    count = _union_find(np.asarray(src, dtype=np.int64), np.asarray(dst, dtype=np.int64), labels)
    return int(count), labels


# --------------------------------------------------------------------------------------------


def _as_positions(positions: np.ndarray) -> np.ndarray:
    p = np.asarray(positions, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"positions must have shape (N, 2), got {p.shape}")
    return p


def _unique_pairs(n: int, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each undirected pair once, without self-loops."""
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    keys = np.unique((lo * n + hi)[lo != hi])
    return keys // n, keys % n


def _adjacency_from_pairs(n: int, a: np.ndarray, b: np.ndarray) -> sp.csr_matrix:
    """Canonical symmetric 0/1 CSR adjacency of undirected pairs (a_k, b_k), a_k ≠ b_k, each
    pair given once (`_sorted_adjacency`: linear time)."""
    m = len(a)
    index = np.int32 if 2 * m < 2**31 else np.int64
    indptr, indices = np.zeros(n + 1, dtype=index), np.empty(2 * m, dtype=index)
    _sorted_adjacency(np.asarray(a, dtype=np.int64), np.asarray(b, dtype=np.int64), indptr, indices)
    return sp.csr_matrix((np.ones(2 * m), indices, indptr), shape=(n, n))


@numba.njit(cache=True)
def _sorted_adjacency(a, b, indptr, indices) -> None:
    """Fill the CSR `indptr`, `indices` of the symmetric adjacency of the pairs (a_k, b_k),
    columns ascending within each row, in two linear passes: each vertex's neighbours in any
    order, then every vertex v, in ascending order, written into the rows of its neighbours
    (the graph is symmetric: the rows holding v are v's neighbours)."""
    n = len(indptr) - 1
    for k in range(len(a)):
        indptr[a[k] + 1] += 1
        indptr[b[k] + 1] += 1
    for v in range(n):
        indptr[v + 1] += indptr[v]
    neighbours = np.empty(len(indices), dtype=np.int64)
    fill = indptr[:-1].copy()
    for k in range(len(a)):
        neighbours[fill[a[k]]] = b[k]
        fill[a[k]] += 1
        neighbours[fill[b[k]]] = a[k]
        fill[b[k]] += 1
    fill[:] = indptr[:-1]
    for v in range(n):
        for j in range(indptr[v], indptr[v + 1]):
            u = neighbours[j]
            indices[fill[u]] = v
            fill[u] += 1


@numba.njit(cache=True)
def _links_of(indptr, indices, x, y):
    """(src, dst, ‖p_dst − p_src‖) of every entry of a CSR adjacency, row (dst) by row."""
    src = np.empty(len(indices), dtype=np.int64)
    dst = np.empty(len(indices), dtype=np.int64)
    distance = np.empty(len(indices))
    for i in range(len(indptr) - 1):
        for k in range(indptr[i], indptr[i + 1]):
            j = indices[k]
            src[k], dst[k] = j, i
            dx, dy = x[i] - x[j], y[i] - y[j]
            distance[k] = np.sqrt(dx * dx + dy * dy)
    return src, dst, distance


@numba.njit(cache=True)
def _union_find(src, dst, labels) -> int:
    """Component labels of the links' graph into `labels` (scipy's numbering: by lowest
    vertex); returns their number."""
    n = len(labels)
    parent = np.arange(n)
    for k in range(len(src)):
        i, j = src[k], dst[k]
        while parent[i] != i:  # path halving
            parent[i] = parent[parent[i]]
            i = parent[i]
        while parent[j] != j:
            parent[j] = parent[parent[j]]
            j = parent[j]
        if i != j:
            parent[max(i, j)] = min(i, j)  # a component's root is its lowest vertex
    count = 0
    for v in range(n):
        if parent[v] == v:
            labels[v] = count
            count += 1
        else:
            labels[v] = labels[parent[v]]
    return count
