"""Cooperation schemes (SPEC §7) with synthetic per-vehicle estimates: no plant needed."""

import numpy as np
import pytest

from coopest.config import ConsensusConfig, EstimatorConfig, NetworkConfig
from coopest.consensus import weight_matrix
from coopest.consensus.cooperation import Cooperation, disagreement
from coopest.errors import BadInput
from coopest.network.graph import connected_components, path_graph, ring_lattice
from coopest.network.radio import Radio

PERIOD = 0.1
ESTIMATOR = EstimatorConfig()


def fleet(theta, p):
    return {"theta_coop": np.array(theta, dtype=float), "P_coop": np.array(p, dtype=float)}


def setup(scheme="diffusion", weighting="plain", link_filter="none", radio="ideal", **net):
    consensus = ConsensusConfig(scheme=scheme, weighting=weighting, link_filter=link_filter)
    network = NetworkConfig(radio=radio, **net)
    return Cooperation(consensus, ESTIMATOR, network, theta0=1.0), Radio(network)


def one_round(coop, radio, k, state, positions, rng, segments=None, adjacency=None):
    t = k * PERIOD
    payload = coop.beacon(t, state)
    uids = np.arange(len(positions))
    links = radio.exchange(t, uids, positions, rng, adjacency=adjacency, payload=payload)
    return coop.round(t, state, links, segments)


def line(n, gap=20.0):
    return np.column_stack([np.arange(n) * gap, np.zeros(n)])


@pytest.mark.parametrize(
    ("weighting", "expected", "tol"), [("plain", 1.3, 1e-9), ("information", 2.0, 1e-3)]
)
def test_information_weighting_lets_braking_vehicles_outvote_cruising_ones(
    weighting, expected, tol
):
    """BACKGROUND §0.7: 3 braking cars (θ̂ = 2, small P) and 7 cruising (θ̂ = 1, P large):
    plain averaging gives 1.3, consensus on (1/P, θ̂/P) gives ≈ 2.0."""
    coop, radio = setup(weighting=weighting)
    state = fleet([2.0] * 3 + [1.0] * 7, [1e-3] * 3 + [1e2] * 7)
    positions = line(10, gap=60.0)  # a 540 m line: not all within 300 m of each other
    rng = np.random.default_rng(0)
    for k in range(300):
        result = one_round(coop, radio, k, state, positions, rng)
    np.testing.assert_allclose(state["theta_coop"], expected, atol=tol)
    assert result.components == 1 and result.disagreement < tol
    if weighting == "information":  # P: the inverse of the average information
        np.testing.assert_allclose(state["P_coop"], 1 / np.mean([1e3] * 3 + [1e-2] * 7), rtol=1e-6)


@pytest.mark.parametrize(("scheme", "weighting"), [("diffusion", "plain"), ("paper", "plain")])
def test_component_averages_are_preserved_every_round_on_switching_graphs(scheme, weighting):
    coop, radio = setup(scheme=scheme, weighting=weighting, range_m=120.0)
    rng = np.random.default_rng(1)
    n = 25
    state = fleet(rng.uniform(1, 3, n), np.full(n, 1.0))
    state.update(coop.new_state(n))
    key = coop.consensus_key
    components_seen = set()
    for k in range(40):
        positions = rng.uniform(0, 600, (n, 2))  # a new graph every round
        if scheme == "paper":
            coop.beacon(k * PERIOD, state)  # (window handling happens in beacon)
        before = state[key].copy()
        t = k * PERIOD
        payload = {"theta": state[key].copy()}
        links = radio.exchange(t, np.arange(n), positions, rng, payload=payload)
        result = coop.round(t, state, links)
        labels = result.labels
        np.testing.assert_allclose(
            np.bincount(labels, state[key]), np.bincount(labels, before), atol=1e-12, rtol=0
        )
        components_seen.add(result.components)
    assert max(components_seen) > 1  # the graphs really were disconnected at times


def test_diffusion_uses_the_same_w_as_the_weight_design_on_a_fixed_ring():
    coop, radio = setup(topology="ring", degree=2)
    rng = np.random.default_rng(2)
    state = fleet(rng.uniform(1, 3, 5), np.ones(5))
    expected = weight_matrix(ring_lattice(5, 2), "metropolis") @ state["theta_coop"]
    result = one_round(coop, radio, 0, state, line(5, gap=1000.0), rng)
    np.testing.assert_allclose(state["theta_coop"], expected, rtol=1e-14)
    np.testing.assert_array_equal(result.degree, 2)
    assert result.stats["used_links"] == 5 and result.stats["mean_degree"] == 2.0


def test_same_segment_keeps_two_segments_apart():
    """Two segments (dry θ ≈ 1, icy θ ≈ 3) all within range: filtered, each segment agrees on
    its own average; unfiltered, everyone drifts to the global average."""
    rng = np.random.default_rng(3)
    theta = np.r_[rng.uniform(0.9, 1.1, 6), rng.uniform(2.8, 3.2, 6)]
    segments = np.repeat([4, 7], 6)
    positions = rng.uniform(0, 200, (12, 2))
    for link_filter in ("same_segment", "none"):
        coop, radio = setup(link_filter=link_filter)
        state = fleet(theta, np.ones(12))
        for k in range(60):
            result = one_round(coop, radio, k, state, positions, rng, segments=segments)
        if link_filter == "same_segment":
            np.testing.assert_allclose(state["theta_coop"][:6], theta[:6].mean())
            np.testing.assert_allclose(state["theta_coop"][6:], theta[6:].mean())
            assert result.components == 2
        else:
            np.testing.assert_allclose(state["theta_coop"], theta.mean())


def test_same_segment_needs_the_segments():
    coop, radio = setup(link_filter="same_segment")
    state = fleet([1.0, 2.0], [1.0, 1.0])
    links = radio.exchange(
        0.0, np.arange(2), line(2), np.random.default_rng(0), payload=coop.beacon(0.0, state)
    )
    with pytest.raises(ValueError, match="segment"):
        coop.round(0.0, state, links)


def test_a_link_is_used_only_when_it_delivered_both_ways():
    """Nakagami losses are independent per direction: W must stay symmetric and doubly
    stochastic, so the average is preserved even when one direction of a link is lost."""
    coop, radio = setup(radio="nakagami", range_m=100.0)
    rng = np.random.default_rng(4)
    n = 40
    positions = rng.uniform(0, 400, (n, 2))
    state = fleet(rng.uniform(1, 3, n), np.ones(n))
    one_way = 0
    for k in range(20):
        before = state["theta_coop"].sum()
        result = one_round(coop, radio, k, state, positions, rng)
        w = result.weights.toarray()
        np.testing.assert_allclose(w, w.T, atol=0)
        np.testing.assert_allclose(w.sum(axis=0), 1.0, atol=1e-12)
        assert state["theta_coop"].sum() == pytest.approx(before, abs=1e-11)
        got = result.links.received
        heard = set(zip(got.src.tolist(), got.dst.tolist(), strict=True))
        one_way += sum((d, s) not in heard for s, d in heard)
        adjacency = result.weights.copy()
        adjacency.setdiag(0)
        adjacency.eliminate_zeros()
        assert set(zip(*adjacency.nonzero(), strict=True)) <= heard
    assert one_way > 0


def test_late_values_are_used_one_round_later():
    """Latency beyond the round period: the first round has nothing to combine, the next
    combines the values sent the round before."""
    coop, radio = setup(latency_ms=(150.0, 150.0), max_age_s=0.3)
    state = fleet([1.0, 3.0], [1.0, 1.0])
    rng = np.random.default_rng(0)
    first = one_round(coop, radio, 0, state, line(2), rng)
    np.testing.assert_array_equal(state["theta_coop"], [1.0, 3.0])
    assert first.stats["used_links"] == 0 and first.components == 2
    state["theta_coop"][:] = [1.5, 2.5]  # the estimators moved on since they sent
    one_round(coop, radio, 1, state, line(2), rng)
    # w = 1/2: own current value and the neighbour's value of the round before
    np.testing.assert_allclose(state["theta_coop"], [(1.5 + 3.0) / 2, (2.5 + 1.0) / 2])


def test_messages_too_old_are_never_combined():
    coop, radio = setup(latency_ms=(350.0, 350.0), max_age_s=0.25)
    state = fleet([1.0, 3.0], [1.0, 1.0])
    rng = np.random.default_rng(0)
    for k in range(6):
        result = one_round(coop, radio, k, state, line(2), rng)
        assert result.stats["used_links"] == 0
    np.testing.assert_array_equal(state["theta_coop"], [1.0, 3.0])
    assert result.stats["expired"] == 2


def test_information_weighting_respects_bounds_and_clamps():
    est = EstimatorConfig(theta_min=0.8, theta_max=20.0, p_min=1e-6, p_max=1e4)
    consensus = ConsensusConfig(
        weighting="information", link_filter="none", weights="constant", alpha=0.9
    )
    network = NetworkConfig(radio="ideal")
    coop, radio = Cooperation(consensus, est, network, 1.0), Radio(network)
    rng = np.random.default_rng(5)
    n = 8
    state = fleet(rng.uniform(0.8, 20, n), 10 ** rng.uniform(-6, 4, n))
    for k in range(5):  # α = 0.9 on a complete graph of 8: negative self-weights, W oscillates
        one_round(coop, radio, k, state, rng.uniform(0, 100, (n, 2)), rng)
        assert np.all((state["theta_coop"] >= 0.8) & (state["theta_coop"] <= 20.0))
        assert np.all((state["P_coop"] >= 1e-6) & (state["P_coop"] <= 1e4))


def test_paper_scheme_window_timing():
    """Windows of 0.5 s at 10 Hz: x iterates on the window's initial LSPI values; at the
    boundary (t = 0.5) the output is the consensus value reached, LSPI restarts from it with
    P = P0 and x restarts from the LSPI values of that moment."""
    consensus = ConsensusConfig(
        scheme="paper", weighting="plain", link_filter="none", window_hz=2.0
    )
    network = NetworkConfig(radio="ideal", topology="path")
    est = EstimatorConfig(p0=123.0)
    coop, radio = Cooperation(consensus, est, network, theta0=1.0), Radio(network)
    n = 3
    lspi_start = np.array([1.0, 2.0, 6.0])
    state = {"theta_coop": lspi_start.copy(), "P_coop": np.full(n, 0.5), **coop.new_state(n)}
    w = weight_matrix(path_graph(n), "metropolis").toarray()
    rng = np.random.default_rng(0)
    positions = line(n)
    x = lspi_start.copy()
    for k in range(5):  # rounds at 0.0 … 0.4: one window
        one_round(coop, radio, k, state, positions, rng)
        state["theta_coop"][:] = 1.5 + k  # LSPI keeps adapting meanwhile
        x = w @ x
        np.testing.assert_allclose(state["theta_consensus"], x)
        np.testing.assert_array_equal(coop.estimate(state), 1.0)  # no output before 0.5 s
        np.testing.assert_array_equal(state["P_coop"], 0.5)  # LSPI not reset inside a window
    lspi_at_boundary = np.array([4.0, 5.0, 7.0])
    state["theta_coop"][:] = lspi_at_boundary
    coop.beacon(0.5, state)
    np.testing.assert_allclose(coop.estimate(state), x)  # the consensus value of the window
    np.testing.assert_allclose(state["theta_coop"], x)  # LSPI restarts from it
    np.testing.assert_array_equal(state["P_coop"], 123.0)  # with P0
    np.testing.assert_array_equal(state["theta_consensus"], lspi_at_boundary)
    links = radio.exchange(0.5, np.arange(n), positions, rng, payload={"theta": lspi_at_boundary})
    coop.round(0.5, state, links)
    np.testing.assert_allclose(state["theta_consensus"], w @ lspi_at_boundary)
    np.testing.assert_allclose(coop.estimate(state), x)  # held until the next boundary


def test_paper_beacon_sends_the_consensus_state():
    consensus = ConsensusConfig(scheme="paper", link_filter="none")
    coop = Cooperation(consensus, ESTIMATOR, NetworkConfig(), theta0=1.2)
    state = {"theta_coop": np.array([2.0, 3.0]), "P_coop": np.ones(2), **coop.new_state(2)}
    np.testing.assert_array_equal(state["theta_window"], 1.2)
    np.testing.assert_array_equal(coop.beacon(0.0, state)["theta"], [2.0, 3.0])


def test_paper_windows_need_a_beacon_round():
    consensus = ConsensusConfig(scheme="paper", window_hz=20.0)
    with pytest.raises(BadInput, match=r"^consensus\.window_hz"):
        Cooperation(consensus, ESTIMATOR, NetworkConfig(beacon_hz=10.0), theta0=1.0)


def test_several_iterations_per_round():
    consensus = ConsensusConfig(weighting="plain", link_filter="none", iterations_per_round=4)
    network = NetworkConfig(radio="ideal", topology="path")
    coop, radio = Cooperation(consensus, ESTIMATOR, network, 1.0), Radio(network)
    state = fleet([1.0, 2.0, 6.0], np.ones(3))
    w = weight_matrix(path_graph(3), "metropolis").toarray()
    expected = np.linalg.matrix_power(w, 4) @ state["theta_coop"]
    one_round(coop, radio, 0, state, line(3), np.random.default_rng(0))
    np.testing.assert_allclose(state["theta_coop"], expected)


def test_disagreement_is_the_largest_deviation_from_a_component_mean():
    x = np.array([1.0, 3.0, 10.0, 10.5, 7.0])
    labels = np.array([0, 0, 1, 1, 2])
    assert disagreement(x, labels) == pytest.approx(1.0)
    assert disagreement(np.empty(0), np.empty(0, dtype=int)) == 0.0


def test_round_statistics_describe_the_used_graph():
    coop, radio = setup(range_m=50.0)
    positions = np.array([[0.0, 0.0], [30.0, 0.0], [60.0, 0.0], [500.0, 0.0]])
    state = fleet([1.0, 2.0, 3.0, 4.0], np.ones(4))
    result = one_round(coop, radio, 0, state, positions, np.random.default_rng(0))
    stats = result.stats
    assert stats["vehicles"] == 4 and stats["links_in_range"] == 4 and stats["dropped"] == 0
    assert stats["components"] == connected_components(result.weights)[0] == 2
    assert stats["min_degree"] == 0 and stats["mean_degree"] == pytest.approx(1.0)
    np.testing.assert_array_equal(result.degree, [1, 2, 1, 0])
