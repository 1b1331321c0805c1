"""Consensus weight designs and convergence conditions (model.md §7, paper eqs. 5–7, 18;
Xiao & Boyd 2004)."""

import dataclasses

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy.linalg import null_space

from coopest.consensus import weight_matrix
from coopest.consensus.weights import (
    WEIGHT_DESIGNS,
    convergence,
    convergence_rate,
)
from coopest.network.graph import (
    complete_graph,
    connected_components,
    edge_list_graph,
    path_graph,
    ring_lattice,
)


def random_connected_graph(seed, n, p):
    """A random spanning tree plus each other pair with probability p."""
    rng = np.random.default_rng(seed)
    tree = [(i, int(rng.integers(0, i))) for i in range(1, n)]
    extra = [(i, j) for i in range(n) for j in range(i) if rng.random() < p]
    return edge_list_graph(n, tree + extra)


def random_graph(seed, n, p):
    """Possibly disconnected."""
    rng = np.random.default_rng(seed)
    return edge_list_graph(n, [(i, j) for i in range(n) for j in range(i) if rng.random() < p])


def laplacian_spectrum(adjacency):
    a = adjacency.toarray()
    return np.linalg.eigvalsh(np.diag(a.sum(1)) - a)


def dense_rho(w):
    """ρ(W − 11ᵀ/n) of a connected graph's W, from its eigen-decomposition."""
    n = w.shape[0]
    return np.abs(np.linalg.eigvals(w.toarray() - 1.0 / n)).max()


def design_alpha(scheme, adjacency):
    """A convergent α for the constant design: half the bound 2/λ1."""
    return 1.0 / laplacian_spectrum(adjacency)[-1] if scheme == "constant" else None


graphs = st.tuples(st.integers(0, 2**32 - 1), st.integers(2, 11), st.floats(0.0, 0.7))


@pytest.mark.parametrize("scheme", WEIGHT_DESIGNS)
@settings(max_examples=12, deadline=None)
@given(graph=graphs)
@example(graph=(145941, 9, 0.25))  # FDLA evens out the extreme eigenvalues: power iteration stalls
def test_every_design_is_doubly_stochastic_and_contracts_at_rho(scheme, graph):
    adjacency = random_connected_graph(*graph)
    n = adjacency.shape[0]
    w = weight_matrix(adjacency, scheme, design_alpha(scheme, adjacency))
    assert w.format == "csr" and w.has_canonical_format
    dense = w.toarray()
    np.testing.assert_allclose(dense.sum(axis=1), 1.0, atol=1e-12)  # W1 = 1      (eq. 6)
    np.testing.assert_allclose(dense.sum(axis=0), 1.0, atol=1e-12)  # 1ᵀW = 1ᵀ    (eq. 5)
    np.testing.assert_allclose(dense, dense.T, atol=1e-12)  # every design is symmetric
    off_graph = (adjacency.toarray() == 0) & ~np.eye(n, dtype=bool)
    assert np.all(dense[off_graph] == 0)

    rho = dense_rho(w)
    assert convergence_rate(w) == pytest.approx(rho, abs=1e-9)
    assert rho < 1 - 1e-6
    # measured contraction per iteration of a disagreement vector, exactly: W maps 1⊥ into
    # itself (eqs. 5–6), so the largest factor by which one iteration shrinks a disagreement
    # is the largest singular value of W on an orthonormal basis Q of 1⊥; the vector that
    # attains it contracts by exactly that factor
    q = null_space(np.ones((1, n)))
    _, singular, vt = np.linalg.svd(q.T @ dense @ q)
    assert singular[0] == pytest.approx(rho, abs=1e-9)
    worst = q @ vt[0]
    assert worst.sum() == pytest.approx(0.0, abs=1e-12)
    assert np.linalg.norm(worst) == pytest.approx(1.0)
    shrunk = dense @ worst
    assert shrunk.sum() == pytest.approx(0.0, abs=1e-9)  # still a disagreement
    assert np.linalg.norm(shrunk) == pytest.approx(rho, abs=1e-9)
    # and none shrinks by less: random disagreements keep at most ρ of their norm
    rng = np.random.default_rng(graph[0])
    e = q @ rng.normal(size=(n - 1, 20))
    assert np.all(np.linalg.norm(dense @ e, axis=0) <= rho * np.linalg.norm(e, axis=0) + 1e-9)


@pytest.mark.parametrize("scheme", WEIGHT_DESIGNS)
@settings(max_examples=10, deadline=None)
@given(graph=graphs)
def test_iterations_preserve_every_component_average_and_obey_rho(scheme, graph):
    adjacency = random_graph(*graph)
    n = adjacency.shape[0]
    alpha = 0.9 / max(laplacian_spectrum(adjacency)[-1], 1.0)
    w = weight_matrix(adjacency, scheme, alpha)
    _, labels = connected_components(adjacency)
    rng = np.random.default_rng(graph[0])
    x0 = rng.uniform(1, 3, n)
    target = (np.bincount(labels, x0) / np.bincount(labels))[labels]
    rho = convergence_rate(w)
    x = x0
    for k in range(1, 31):
        x = w @ x
        means = np.bincount(labels, x) / np.bincount(labels)
        np.testing.assert_allclose(means[labels], target, atol=1e-12, rtol=0)
        # symmetric W: ‖x(k) − x̄‖ ≤ ρᵏ ‖x(0) − x̄‖ on each component
        assert np.linalg.norm(x - target) <= rho**k * np.linalg.norm(x0 - target) + 1e-12


@settings(max_examples=15, deadline=None)
@given(graph=graphs)
def test_fdla_is_at_least_as_fast_as_every_other_design(graph):
    adjacency = random_connected_graph(*graph)
    lam = laplacian_spectrum(adjacency)
    rho_fdla = dense_rho(weight_matrix(adjacency, "fdla"))
    for scheme in ("max_degree", "best_constant", "metropolis"):
        assert rho_fdla <= dense_rho(weight_matrix(adjacency, scheme)) + 1e-6
    for alpha in np.linspace(0.05, 1.95, 12) / lam[-1]:  # constant α over its admissible range
        assert rho_fdla <= dense_rho(weight_matrix(adjacency, "constant", alpha)) + 1e-6


@settings(max_examples=25, deadline=None)
@given(graph=graphs)
def test_constant_and_best_constant_rho_match_the_laplacian_formulas(graph):
    """ρ(α) = max(|1 − αλ_{n−1}|, |1 − αλ1|); α* = 2/(λ1 + λ_{n−1}) gives
    (λ1 − λ_{n−1})/(λ1 + λ_{n−1}) (Xiao & Boyd 2004)."""
    adjacency = random_connected_graph(*graph)
    lam = laplacian_spectrum(adjacency)
    lam1, lam_n1 = lam[-1], lam[1]
    alpha = 0.37
    expected = max(abs(1 - alpha * lam_n1), abs(1 - alpha * lam1))
    assert dense_rho(weight_matrix(adjacency, "constant", alpha)) == pytest.approx(expected)
    best = dense_rho(weight_matrix(adjacency, "best_constant"))
    assert best == pytest.approx((lam1 - lam_n1) / (lam1 + lam_n1), abs=1e-9)


def test_metropolis_converges_on_switching_graphs_that_are_only_jointly_connected():
    """Each round's graph is a random part of a connected graph and is itself disconnected;
    over every 4 rounds the union is connected (Xiao, Boyd, Lall 2005)."""
    rng = np.random.default_rng(7)
    n = 14
    union = random_connected_graph(3, n, 0.15).tocoo()
    edges = [(i, j) for i, j in zip(union.row, union.col, strict=True) if i < j]
    x = rng.uniform(1, 3, n)
    average = x.mean()
    for k in range(400):
        part = k % 4
        chosen = [e for idx, e in enumerate(edges) if idx % 4 == part and rng.random() < 0.8]
        if k % 4 == 3:  # the leftovers of this block, so the union over the block is connected
            chosen = [e for idx, e in enumerate(edges) if idx % 4 == part]
        adjacency = edge_list_graph(n, chosen)
        assert connected_components(adjacency)[0] > 1
        x = weight_matrix(adjacency, "metropolis") @ x
        assert x.mean() == pytest.approx(average, abs=1e-12)
    assert np.abs(x - average).max() < 1e-6


def test_max_degree_alpha_one_over_dmax_oscillates_on_two_vehicles():
    """model.md §7: α = 1/d_max gives ρ = 1 on 2 cars; the 1/(d_max + 1) design does not."""
    two = complete_graph(2)
    assert convergence_rate(weight_matrix(two, "constant", alpha=1.0)) == pytest.approx(1.0)
    assert convergence_rate(weight_matrix(two, "max_degree")) == pytest.approx(0.0, abs=1e-12)
    assert convergence_rate(weight_matrix(two, "metropolis")) == pytest.approx(0.0)


def test_six_car_path_table_values():
    """Xiao & Boyd's comparison on a 6-car platoon (path graph)."""
    path = path_graph(6)
    # the table's max-degree column is α = 1/d_max; the max_degree design uses 1/(d_max + 1)
    assert convergence_rate(weight_matrix(path, "constant", 0.5)) == pytest.approx(0.866, abs=1e-3)
    slower = 1 - (2 - 2 * np.cos(np.pi / 6)) / 3  # 1 − λ_{n−1}/3
    assert convergence_rate(weight_matrix(path, "max_degree")) == pytest.approx(slower)
    assert convergence_rate(weight_matrix(path, "best_constant")) == pytest.approx(0.866, abs=1e-3)
    assert convergence_rate(weight_matrix(path, "metropolis")) == pytest.approx(0.911, abs=1e-3)
    assert convergence_rate(weight_matrix(path, "fdla")) == pytest.approx(0.866, abs=1e-3)


def test_alpha_designed_for_a_path_diverges_when_the_cars_bunch_up():
    """α* = 0.5 of the 6-car path gives ρ = 2, 3, 4 on K6, K8, K10."""
    for n, rho in ((6, 2.0), (8, 3.0), (10, 4.0)):
        assert convergence_rate(weight_matrix(complete_graph(n), "constant", 0.5)) == pytest.approx(
            rho
        )


def test_disconnected_graph_and_isolated_vehicles():
    adjacency = edge_list_graph(5, [(0, 1), (2, 3)])  # vehicle 4 alone
    for scheme in WEIGHT_DESIGNS:
        w = weight_matrix(adjacency, scheme, 0.4)
        assert w[4, 4] == pytest.approx(1.0)
        assert convergence(w).converges
    empty = weight_matrix(sp.csr_matrix((0, 0)), "metropolis")
    assert empty.shape == (0, 0)
    none = convergence(empty)
    assert (none.column_sum_error, none.row_sum_error, none.rho) == (0.0, 0.0, 0.0)


def test_a_lone_vehicle_before_the_others_leaves_their_components_designed():
    """Components are designed one by one in the order of their first vehicle: a vehicle on
    its own (W = 1 for it) must not end the design of those after it."""
    adjacency = edge_list_graph(5, [(1, 2), (2, 3), (3, 4)])  # vehicle 0 alone, then a path
    path = path_graph(4)
    for scheme in WEIGHT_DESIGNS:
        w = weight_matrix(adjacency, scheme, 0.4)
        assert w[0, 0] == 1.0 and w[0].nnz == 1
        np.testing.assert_allclose(
            w[1:, 1:].toarray(), weight_matrix(path, scheme, 0.4).toarray(), atol=1e-7
        )


def test_convergence_of_a_w_that_is_not_symmetric():
    """Eqs. 5–7 for W = 0.4·11ᵀ/3 + 0.6·I + e·(P − Pᵀ), P the cyclic shift of three, e = 0.06:
    doubly stochastic, not symmetric but close to it entry by entry, ρ(W − 11ᵀ/3) =
    |0.6 ± i·e·√3| = √0.3708 (its symmetric part would give 0.6); and a row-stochastic W that
    is not column-stochastic."""
    shift = np.roll(np.eye(3), 1, axis=1)
    w = 0.4 / 3 + 0.6 * np.eye(3) + 0.06 * (shift - shift.T)
    turning = convergence(sp.csr_matrix(w))
    assert turning.column_sum_error < 1e-15 and turning.row_sum_error < 1e-15
    assert turning.rho == pytest.approx(np.sqrt(0.3708), abs=1e-12) and turning.converges
    with pytest.raises(dataclasses.FrozenInstanceError):
        turning.rho = 0.0
    rows_only = convergence(sp.csr_matrix(np.array([[1.0, 0.0], [0.5, 0.5]])))
    assert (rows_only.row_sum_error, rows_only.column_sum_error) == (0.0, 0.5)
    assert not rows_only.converges


def assert_weights_as_of(adjacency: sp.csr_matrix, graph: sp.csr_matrix) -> None:
    """Every weight design gives `adjacency` the weights of `graph` (the same edge set)."""
    for scheme in WEIGHT_DESIGNS:
        np.testing.assert_allclose(
            weight_matrix(adjacency, scheme, 0.4).toarray(),
            weight_matrix(graph, scheme, 0.4).toarray(),
            atol=1e-7,
        )


def test_duplicate_entries_of_the_adjacency_are_one_link():
    """A CSR adjacency may store a link twice (not canonical): it is one link."""
    path = path_graph(3)
    twice = sp.csr_matrix(
        (np.ones(6), np.array([1, 1, 0, 2, 1, 1]), np.array([0, 2, 4, 6])), shape=(3, 3)
    )  # row 0 holds 0 → 1 twice, row 2 holds 2 → 1 twice
    assert not twice.has_canonical_format
    for adjacency in (twice, 2.0 * path):  # nor do the stored values weigh a link
        assert_weights_as_of(adjacency, path)


def test_stored_zeros_of_the_adjacency_are_not_links():
    """A sparse adjacency may store explicit zeros: they are not edges."""
    path = path_graph(3)
    coo = path.tocoo()
    rows = np.concatenate([coo.row, [0, 2]])
    cols = np.concatenate([coo.col, [2, 0]])
    data = np.concatenate([coo.data, [0.0, 0.0]])
    with_zeros = sp.csr_matrix((data, (rows, cols)), shape=(3, 3))
    assert with_zeros.nnz == 6
    only_zeros = sp.csr_matrix((np.zeros(2), ([0, 1], [1, 0])), shape=(2, 2))
    assert only_zeros.nnz == 2
    np.testing.assert_array_equal(weight_matrix(only_zeros, "metropolis").toarray(), np.eye(2))
    assert_weights_as_of(with_zeros, path)


def test_weight_matrix_refuses_bad_adjacency_and_unknown_designs():
    with pytest.raises(ValueError, match="symmetric"):
        weight_matrix(sp.csr_matrix(np.array([[0, 1], [0, 0]])), "metropolis")
    with pytest.raises(ValueError, match="self-loops"):
        weight_matrix(sp.csr_matrix(np.eye(2)), "metropolis")
    cycle = sp.csr_matrix(np.roll(np.eye(3), 1, axis=1))  # 0 → 1 → 2 → 0: one link a row
    with pytest.raises(ValueError, match="symmetric"):
        weight_matrix(cycle, "metropolis")
    with pytest.raises(ValueError, match="square"):
        weight_matrix(sp.csr_matrix(np.zeros((2, 3))), "metropolis")
    for alpha in (None, 0.0, -0.5):
        with pytest.raises(ValueError, match="alpha"):
            weight_matrix(path_graph(3), "constant", alpha)
    with pytest.raises(ValueError, match="unknown"):
        weight_matrix(path_graph(3), "push_sum")


def test_weights_follow_the_edge_pattern_even_when_zero():
    """W's pattern is the graph plus the diagonal: off-diagonal entries align with the
    adjacency's entries (the cooperation relies on it)."""
    adjacency = ring_lattice(7, 4)
    for scheme in WEIGHT_DESIGNS:
        w = weight_matrix(adjacency, scheme, 0.1)
        rows = np.repeat(np.arange(7), np.diff(w.indptr))
        off = w.indices != rows
        np.testing.assert_array_equal(w.indices[off], adjacency.indices)
        assert np.all(w.indices[~off] == np.arange(7))
