"""Communication graphs (model.md §6): range graph against brute force, fixed topologies,
components."""

import dataclasses
import itertools

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.sparse import csgraph

from coopest.network import range_graph
from coopest.network.graph import (
    complete_graph,
    connected_components,
    directed_links,
    edge_list_graph,
    fixed_topology,
    link_components,
    path_graph,
    range_links,
    ring_lattice,
)


def brute_force_pairs(positions, radius):
    return {
        (i, j)
        for i, j in itertools.combinations(range(len(positions)), 2)
        if (positions[i, 0] - positions[j, 0]) ** 2 + (positions[i, 1] - positions[j, 1]) ** 2
        <= radius**2
    }


def edge_set(adjacency):
    coo = adjacency.tocoo()
    return {(int(i), int(j)) for i, j in zip(coo.row, coo.col, strict=True) if i < j}


def assert_adjacency(adjacency, n):
    """Symmetric 0/1, no self-loops, canonical CSR over n vertices."""
    assert adjacency.format == "csr"
    assert adjacency.shape == (n, n)
    assert adjacency.has_canonical_format
    assert set(np.unique(adjacency.data)) <= {1.0}
    assert not adjacency.diagonal().any()
    assert (adjacency != adjacency.T).nnz == 0


coordinates = st.floats(-2000, 2000, allow_nan=False, allow_infinity=False, width=32)


@settings(max_examples=60, deadline=None)
@given(
    positions=st.integers(0, 40).flatmap(lambda n: arrays(float, (n, 2), elements=coordinates)),
    radius=st.floats(0, 1500, allow_nan=False),
)
def test_range_graph_equals_brute_force_pairs(positions, radius):
    adjacency = range_graph(positions, radius)
    assert_adjacency(adjacency, len(positions))
    assert edge_set(adjacency) == brute_force_pairs(positions, radius)


def test_range_graph_on_a_dense_random_fleet():
    rng = np.random.default_rng(3)
    positions = rng.uniform(0, 3000, (400, 2))
    adjacency = range_graph(positions, 300.0)
    assert_adjacency(adjacency, 400)
    assert edge_set(adjacency) == brute_force_pairs(positions, 300.0)


def test_range_graph_links_coincident_points_but_not_a_point_with_itself():
    adjacency = range_graph(np.zeros((3, 2)), 0.0)
    assert edge_set(adjacency) == {(0, 1), (0, 2), (1, 2)}


def test_directed_links_are_both_directions_with_their_distances():
    rng = np.random.default_rng(4)
    positions = rng.uniform(0, 500, (30, 2))
    links = range_links(positions, 200.0)
    pairs = brute_force_pairs(positions, 200.0)
    expected = sorted({(j, i) for i, j in pairs} | pairs)  # (dst, src) order
    assert list(zip(links.dst.tolist(), links.src.tolist(), strict=True)) == expected
    np.testing.assert_allclose(
        links.distance, np.linalg.norm(positions[links.dst] - positions[links.src], axis=1)
    )


@pytest.mark.parametrize(("n", "degree"), [(5, 2), (8, 4), (9, 6), (3, 2)])
def test_ring_lattice_links_the_nearest_vertices_on_each_side(n, degree):
    adjacency = ring_lattice(n, degree)
    assert_adjacency(adjacency, n)
    hops = {min((i - j) % n, (j - i) % n) for i, j in edge_set(adjacency)}
    assert hops == set(range(1, degree // 2 + 1))
    assert np.all(np.diff(adjacency.indptr) == degree)


@pytest.mark.parametrize("degree", [1, 3, -2])
def test_ring_lattice_refuses_an_odd_or_negative_degree(degree):
    with pytest.raises(ValueError, match="even and ≥ 0"):
        ring_lattice(6, degree)


def test_ring_lattice_of_degree_zero_has_no_edges():
    adjacency = ring_lattice(6, 0)
    assert adjacency.shape == (6, 6) and adjacency.nnz == 0


def test_ring_lattice_over_too_few_vertices_is_complete():
    assert edge_set(ring_lattice(4, 6)) == edge_set(complete_graph(4))


def test_path_complete_and_edge_list():
    assert edge_set(path_graph(4)) == {(0, 1), (1, 2), (2, 3)}
    assert edge_set(complete_graph(4)) == set(itertools.combinations(range(4), 2))
    adjacency = edge_list_graph(5, [(3, 1), (1, 3), (0, 4)])
    assert_adjacency(adjacency, 5)
    assert edge_set(adjacency) == {(1, 3), (0, 4)}
    for graph in (path_graph(0), complete_graph(1), ring_lattice(1, 2)):
        assert graph.nnz == 0


def test_edge_list_refuses_bad_endpoints():
    with pytest.raises(ValueError):
        edge_list_graph(3, [(0, 3)])
    with pytest.raises(ValueError):
        edge_list_graph(3, [(1, 1)])


def test_fixed_topology_follows_its_arguments():
    assert edge_set(fixed_topology("ring", 5, degree=2)) == edge_set(ring_lattice(5, 2))
    assert edge_set(fixed_topology("path", 4)) == {(0, 1), (1, 2), (2, 3)}
    assert edge_set(fixed_topology("complete", 3)) == {(0, 1), (0, 2), (1, 2)}
    edges = ((0, 1), (1, 4), (2, 3))
    # while vehicle 4 has not departed, its edge is left out
    assert edge_set(fixed_topology("edges", 4, edges=edges)) == {(0, 1), (2, 3)}
    assert edge_set(fixed_topology("edges", 5, edges=edges)) == {(0, 1), (1, 4), (2, 3)}
    with pytest.raises(ValueError):
        fixed_topology("edges", 5, edges=((2, 2),))
    with pytest.raises(ValueError):
        fixed_topology("range", 5)


def test_connected_components_against_union_find():
    rng = np.random.default_rng(5)
    positions = rng.uniform(0, 2000, (60, 2))
    adjacency = range_graph(positions, 150.0)
    parent = list(range(60))

    def root(i):
        while parent[i] != i:
            i = parent[i]
        return i

    for i, j in edge_set(adjacency):
        parent[root(i)] = root(j)
    roots = [root(i) for i in range(60)]
    count, labels = connected_components(adjacency)
    assert count == len(set(roots))
    for i, j in itertools.combinations(range(60), 2):
        assert (labels[i] == labels[j]) == (roots[i] == roots[j])


@pytest.mark.parametrize("seed", range(6))
def test_link_components_are_scipys_components_of_the_links_either_way(seed):
    """One-way links, repeats, isolated vertices: the same count and the same labels as
    scipy's components of the undirected graph of the links."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 300))
    m = int(rng.integers(0, 2 * n))
    src, dst = rng.integers(0, n, m), rng.integers(0, n, m)
    graph = sp.csr_matrix((np.ones(m), (dst, src)), shape=(n, n))
    expected_count, expected = csgraph.connected_components(graph, directed=False)
    count, labels = link_components(n, src, dst)
    assert count == expected_count
    np.testing.assert_array_equal(labels, expected)


def test_link_components_of_no_vertex_and_of_no_link():
    for n in (0, 4):
        count, labels = link_components(n, np.empty(0), np.empty(0))
        assert count == n and labels.tolist() == list(range(n))


def test_directed_links_need_one_position_per_vertex():
    with pytest.raises(ValueError):
        directed_links(path_graph(3), np.zeros((2, 2)))


def test_negative_endpoints_are_refused_with_their_own_message():
    with pytest.raises(ValueError, match=r"lie in \[0, 3\)"):
        edge_list_graph(3, [(-1, 0)])
    with pytest.raises(ValueError, match="indices ≥ 0"):
        fixed_topology("edges", 3, edges=((-1, 0),))


def test_the_ring_topology_has_degree_two_unless_told():
    assert edge_set(fixed_topology("ring", 6)) == edge_set(ring_lattice(6, 2))


def test_positions_must_be_points_in_the_plane():
    for bad in (np.zeros(3), np.zeros((3, 3))):
        with pytest.raises(ValueError, match=r"shape \(N, 2\)"):
            range_graph(bad, 10.0)


def test_a_graph_beyond_the_int16_vertex_range_keeps_its_indices():
    """Above 32 767 vertices the adjacency is sorted in int32 (int16 would wrap round)."""
    n = 40_000
    adjacency = path_graph(n)
    assert_adjacency(adjacency, n)
    assert edge_set(adjacency) == {(i, i + 1) for i in range(n - 1)}


def test_directed_links_are_frozen():
    links = range_links(np.array([[0.0, 0.0], [3.0, 4.0]]), 10.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        links.src = links.dst


def test_a_self_loop_is_refused_on_a_one_vehicle_fleet_too():
    with pytest.raises(ValueError, match="itself"):
        fixed_topology("edges", 1, edges=((0, 0),))
