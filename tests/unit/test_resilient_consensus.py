"""W-MSR (coopest/consensus/resilient.py, model.md §15): the edges it keeps against a
per-vehicle enumeration of its definition; with F liars on a (2F + 1)-robust graph the honest
values stay within their range and agree (LeBlanc et al. 2013), without it the liars win; in
the loop, liars cannot move honest vehicles under `paper` and `diffusion`."""

import dataclasses

import numpy as np
import pandas as pd
import pytest
import scipy.sparse as sp
from hypothesis import given
from hypothesis import strategies as st

from coopest.consensus.resilient import kept_edges
from coopest.consensus.schemes import _Mixing
from coopest.consensus.weights import weight_matrix
from tests.scripted_runs import constant_traffic, experiment, record


def brute_force_kept(adjacency: np.ndarray, own: np.ndarray, value: np.ndarray, f: int):
    """Per receiver i, its neighbours in index order with the values they sent: drop the f
    largest of those above own[i] and the f smallest of those below (equal values: the later
    edge counts as the larger)."""
    kept = []
    e = 0
    for i in range(len(own)):
        edges = list(range(e, e + int(adjacency[i].sum())))
        e += len(edges)
        ranked = sorted(edges, key=lambda k: (value[k], k))
        above = [k for k in ranked if value[k] > own[i]]
        below = [k for k in ranked if value[k] < own[i]]
        dropped = set(above[len(above) - min(f, len(above)) :]) | set(below[:f])
        kept += [k not in dropped for k in edges]
    return np.array(kept, dtype=bool)


@given(st.integers(0, 10_000), st.integers(0, 3))
def test_kept_edges_are_the_per_vehicle_definition(seed, f):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 12))
    adjacency = np.triu(rng.random((n, n)) < 0.5, 1)
    adjacency = adjacency | adjacency.T
    graph = sp.csr_matrix(adjacency.astype(float))
    own = rng.integers(0, 5, n).astype(float)  # small integers: many ties
    value = rng.integers(0, 5, graph.nnz).astype(float)
    np.testing.assert_array_equal(
        kept_edges(graph.indptr, own, value, f), brute_force_kept(adjacency, own, value, f)
    )


@pytest.mark.parametrize("f", [-1, -3])
def test_a_negative_f_is_refused(f):
    with pytest.raises(ValueError, match="W-MSR"):
        kept_edges(np.array([0, 1, 2]), np.zeros(2), np.array([1.0, -1.0]), f)


def complete_mixing(n: int) -> _Mixing:
    graph = sp.csr_matrix(np.ones((n, n)) - np.eye(n))
    return _Mixing.of(weight_matrix(graph, "metropolis", None), graph)


@pytest.mark.parametrize("f", [1, 2])
def test_w_msr_on_information_pairs_is_the_per_vehicle_definition(f):
    """Information-weighted diffusion with W-MSR (model.md §15): per iteration each receiver
    ranks the θ = q/Ω its neighbours hold (none where Ω = 0: never left out) against its own
    θ̂ (first the estimate given, then its combined q/Ω), leaves out both numbers of each pair
    dropped, and keeps their weight on its own pair."""
    rng = np.random.default_rng(10 + f)
    n = 8
    adjacency = np.triu(rng.random((n, n)) < 0.7, 1)
    adjacency = adjacency | adjacency.T
    graph = sp.csr_matrix(adjacency.astype(float))
    mixing = _Mixing.of(weight_matrix(graph, "metropolis", None), graph)
    with pytest.raises(dataclasses.FrozenInstanceError):  # one round's W, read-only
        mixing.weights = None
    w = mixing.weights.toarray()
    omega = rng.uniform(0.5, 2.0, n)
    q = omega * rng.uniform(1.0, 3.0, n)
    held_omega, held_q = omega[mixing.graph_indices], q[mixing.graph_indices]
    held_omega[:3] = 0.0  # links that hold no information yet
    theta = rng.uniform(1.0, 3.0, n)  # the own estimates: not the q/Ω of the pairs
    got = mixing.apply_pairs(omega, q, held_omega, held_q, 2, f, theta)

    own, pair, held = theta, np.array([omega, q]), np.array([held_omega, held_q])
    for _ in range(2):
        sent = np.full(len(held[0]), np.nan)
        sent[held[0] > 0] = held[1][held[0] > 0] / held[0][held[0] > 0]
        kept = brute_force_kept(adjacency, own, sent, f)
        new, e = np.zeros_like(pair), 0
        for i in range(n):
            self_weight = w[i, i]
            for j in np.flatnonzero(adjacency[i]):
                if kept[e]:
                    new[:, i] += w[i, j] * held[:, e]
                else:
                    self_weight += w[i, j]
                e += 1
            new[:, i] += self_weight * pair[:, i]
        pair, held = new, new[:, mixing.graph_indices]
        own = np.where(pair[0] > 0, pair[1] / pair[0], own)
    np.testing.assert_allclose(got, pair, rtol=1e-12)


@pytest.mark.parametrize("f", [1, 2])
def test_with_f_liars_on_a_robust_graph_the_honest_stay_in_their_range_and_agree(f):
    """K_n with n = 4F + 1 is (2F + 1)-robust. F liars send anything each iteration (far
    outside, or inside the honest range to split it); the honest stay within the range of
    their initial values and their spread shrinks; with F = 0 the liars drag them out."""
    n = 4 * f + 1
    mixing = complete_mixing(n)
    liars = np.arange(f)
    honest = np.arange(f, n)
    rng = np.random.default_rng(f)
    start = rng.uniform(2.0, 5.0, n)
    for trim, outside in ((f, False), (0, True)):
        x = start.copy()
        low, high = start[honest].min(), start[honest].max()
        for _ in range(200):
            sent = x[mixing.graph_indices].copy()
            lie = rng.choice([-100.0, 100.0, low, high])
            from_liar = np.isin(mixing.graph_indices, liars)
            sent[from_liar] = lie + rng.normal(0.0, 1.0, from_liar.sum())
            x = mixing.apply(x, sent, 1, trim)
            x[liars] = 0.0  # whatever the liars hold
            if not outside:
                assert low - 1e-12 <= x[honest].min() and x[honest].max() <= high + 1e-12
        spread = np.ptp(x[honest])
        if outside:
            assert x[honest].min() < low - 1.0 or x[honest].max() > high + 1.0
        else:
            assert spread < 1e-3 * (high - low)


N = 9  # K_9 is 5-robust: F = 2
LIARS = (0, 4)
THETA_LIE = 3.0
THETA0 = 1.0


@pytest.mark.parametrize("scheme", ["paper", "diffusion"])
def test_in_the_loop_two_liars_cannot_move_the_honest_with_f_2(tmp_path, scheme):
    """Nine cruising vehicles on a complete graph (ideal radio, local estimators gated off,
    plain weighting), vehicles 0 and 4 broadcast θ = 3: with consensus.resilient_f = 2 every
    honest θ̂_coop stays at θ0, with 0 it is pulled towards the lie."""
    liars = ", ".join(f'"v{i}"' for i in LIARS)
    final = {}
    for f in (0, 2):
        exp = experiment(
            1, 3.0, N, "network.topology=complete", "network.radio=ideal",
            f"consensus.scheme={scheme}", "consensus.weights=metropolis",
            "consensus.weighting=plain", "consensus.link_filter=none",
            f"consensus.resilient_f={f}", "estimator.phi_min=1e9", "record.interval_s=0.1",
            f'sensors.faults=[{{kind = "lying", vehicles = [{liars}], value = {THETA_LIE}}}]',
        )  # fmt: skip
        traffic = constant_traffic(0.0, np.zeros(N), np.full(N, 20.0), (0.9,))
        out = record(exp, traffic, tmp_path / f"run{f}")
        vehicles = pd.read_parquet(out / "vehicles.parquet")
        honest = vehicles[~vehicles["vehicle"].isin([f"v{i}" for i in LIARS])]
        final[f] = honest[honest["t"] == honest["t"].max()]["theta_coop"].to_numpy()
    np.testing.assert_allclose(final[2], THETA0, rtol=1e-12)  # weights sum to 1 ± rounding
    assert (final[0] > THETA0 + 0.3).all()
