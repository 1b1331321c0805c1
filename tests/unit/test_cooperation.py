"""Cooperation schemes (model.md §7) with synthetic per-vehicle estimates: no plant needed."""

import dataclasses
import math

import numpy as np
import pytest

from coopest import config
from coopest.checks import load_experiment
from coopest.consensus import weight_matrix
from coopest.consensus.inputs import segment_ids
from coopest.consensus.schemes import (
    SCHEMES,
    DiffusionRows,
    PaperRows,
    Places,
    Scheme,
    disagreement,
    scheme_of,
)
from coopest.errors import BadInput
from coopest.network.graph import connected_components, path_graph, ring_lattice
from coopest.network.radio import Radio

PERIOD = 0.1


def experiment(**dotted) -> config.Experiment:
    """The default experiment with ideal radio, no link filter, plain weighting, and `dotted`
    keys replaced (e.g. ``**{"network.range_m": 120.0}``)."""
    keys = {"network.radio": "ideal", "consensus.scheme": "diffusion",
            "consensus.link_filter": "none", "consensus.weighting": "plain",
            "estimator.mu0": 0.9, **dotted}  # fmt: skip
    return config.replace(config.Experiment(), **keys)


def setup(**dotted):
    exp = experiment(**dotted)
    return scheme_of(exp), Radio.of(exp.network)


def fleet(theta, p) -> DiffusionRows:
    """Diffusion rows whose whole information comes from data (no prior kept apart)."""
    theta = np.array(theta, dtype=float)
    n = len(theta)
    return DiffusionRows(theta, np.array(p, dtype=float), theta.copy(), np.zeros(n),
                         np.full(n, -1))  # fmt: skip


def everywhere(n: int, segments=None) -> Places:
    """All vehicles on road edge 0, or on the edges `segments`."""
    edge = np.zeros(n, dtype=np.int64) if segments is None else np.asarray(segments)
    return Places.on_edges(edge, np.zeros(n))


def one_round(coop, radio, k, rows, positions, rng, segments=None, adjacency=None):
    t = k * PERIOD
    payload = coop.beacon(t, rows)
    uids = np.arange(len(positions))
    links = radio.exchange(t, uids, positions, rng, adjacency=adjacency, payload=payload)
    return coop.round(t, rows, links, everywhere(len(positions), segments))


def test_every_registered_scheme_has_the_interface():
    for name, cls in SCHEMES.items():
        scheme = cls.of(experiment(**{"consensus.scheme": name}))
        assert isinstance(scheme, Scheme), name
        rows = scheme.new_rows(3)
        assert all(len(column) == 3 for column in rows)
        np.testing.assert_array_equal(scheme.estimate(rows), scheme.estimate(rows)[0])
        # only the map needs the routes ahead (the loop computes them for it alone)
        assert scheme.looks_ahead == (name == "map"), name


def line(n, gap=20.0):
    return np.column_stack([np.arange(n) * gap, np.zeros(n)])


@pytest.mark.parametrize(
    ("weighting", "expected", "tol"), [("plain", 1.3, 1e-9), ("information", 2.0, 1e-3)]
)
def test_information_weighting_lets_braking_vehicles_outvote_cruising_ones(
    weighting, expected, tol
):
    """3 braking cars (θ̂ = 2, small P) and 7 cruising (θ̂ = 1, P large):
    plain averaging gives 1.3, consensus on (1/P, θ̂/P) gives ≈ 2.0."""
    coop, radio = setup(**{"consensus.weighting": weighting})
    state = fleet([2.0] * 3 + [1.0] * 7, [1e-3] * 3 + [1e2] * 7)
    positions = line(10, gap=60.0)  # a 540 m line: not all within 300 m of each other
    rng = np.random.default_rng(0)
    for k in range(300):
        result = one_round(coop, radio, k, state, positions, rng)
    np.testing.assert_allclose(state.theta, expected, atol=tol)
    assert result.components == 1 and result.disagreement < tol
    if weighting == "information":  # P: the inverse of the average information
        np.testing.assert_allclose(state.p, 1 / np.mean([1e3] * 3 + [1e-2] * 7), rtol=1e-6)


@pytest.mark.parametrize(("scheme", "key"), [("diffusion", "theta"), ("paper", "consensus")])
def test_component_averages_are_preserved_every_round_on_switching_graphs(scheme, key):
    coop, radio = setup(**{"consensus.scheme": scheme, "network.range_m": 120.0})
    rng = np.random.default_rng(1)
    n = 25
    state = coop.new_rows(n)
    getattr(state, key)[:] = rng.uniform(1, 3, n)
    components_seen = set()
    for k in range(40):
        positions = rng.uniform(0, 600, (n, 2))  # a new graph every round
        t = k * PERIOD
        payload = coop.beacon(t, state)  # (a paper window may close here)
        before = getattr(state, key).copy()
        links = radio.exchange(t, np.arange(n), positions, rng, payload=payload)
        result = coop.round(t, state, links, everywhere(n))
        labels = result.labels
        after = getattr(state, key)
        np.testing.assert_allclose(
            np.bincount(labels, after), np.bincount(labels, before), atol=1e-12, rtol=0
        )
        components_seen.add(result.components)
    assert max(components_seen) > 1  # the graphs really were disconnected at times


def test_diffusion_uses_the_same_w_as_the_weight_design_on_a_fixed_ring():
    coop, radio = setup(**{"network.topology": "ring", "network.degree": 2})
    rng = np.random.default_rng(2)
    state = fleet(rng.uniform(1, 3, 5), np.ones(5))
    expected = weight_matrix(ring_lattice(5, 2), "metropolis") @ state.theta
    result = one_round(coop, radio, 0, state, line(5, gap=1000.0), rng)
    np.testing.assert_allclose(state.theta, expected, rtol=1e-14)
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
        coop, radio = setup(**{"consensus.link_filter": link_filter})
        state = fleet(theta, np.ones(12))
        for k in range(60):
            result = one_round(coop, radio, k, state, positions, rng, segments=segments)
        if link_filter == "same_segment":
            np.testing.assert_allclose(state.theta[:6], theta[:6].mean())
            np.testing.assert_allclose(state.theta[6:], theta[6:].mean())
            assert result.components == 2
        else:
            np.testing.assert_allclose(state.theta, theta.mean())


def test_a_vehicle_restarts_its_bank_when_it_enters_another_segment_and_only_then():
    """Same-segment diffusion (model.md §11): entering another segment, the bank restarts
    from its estimate with P0; staying, or placed for the first time (segment −1), it keeps
    its data."""
    coop, radio = setup(**{"consensus.link_filter": "same_segment"})
    state = fleet([1.0, 2.0, 3.0, 4.0], [0.5, 0.5, 0.5, 0.5])
    now = segment_ids(everywhere(4, [4, 4, 9, 1]), coop.k.segment_length_m)
    was = segment_ids(everywhere(4, [4, 4, 4, 0]), coop.k.segment_length_m)
    state.segment[...] = [-1, *was[1:]]  # new; stays on edge 4; from 4 to 9; from 0 (id 0) to 1
    assert was[3] == 0
    positions = line(4, gap=400.0)  # out of range of each other
    one_round(coop, radio, 0, state, positions, np.random.default_rng(0), segments=[4, 4, 9, 1])
    p0 = coop.k.p0
    np.testing.assert_array_equal(state.segment, now)
    np.testing.assert_array_equal(state.omega_prior, [0.0, 0.0, 1.0 / p0, 1.0 / p0])
    np.testing.assert_array_equal(state.p, [0.5, 0.5, p0, p0])
    np.testing.assert_array_equal(state.theta_prior[2:], [3.0, 4.0])


def test_a_link_is_used_only_when_it_delivered_both_ways():
    """Nakagami losses are independent per direction: W must stay symmetric and doubly
    stochastic, so the average is preserved even when one direction of a link is lost."""
    coop, radio = setup(**{"network.radio": "nakagami", "network.range_m": 100.0})
    rng = np.random.default_rng(4)
    n = 40
    positions = rng.uniform(0, 400, (n, 2))
    state = fleet(rng.uniform(1, 3, n), np.ones(n))
    one_way = 0
    for k in range(20):
        before = state.theta.sum()
        result = one_round(coop, radio, k, state, positions, rng)
        w = result.weights.toarray()
        np.testing.assert_allclose(w, w.T, atol=0)
        np.testing.assert_allclose(w.sum(axis=0), 1.0, atol=1e-12)
        assert state.theta.sum() == pytest.approx(before, abs=1e-11)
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
    coop, radio = setup(**{"network.latency_ms": (150.0, 150.0), "network.max_age_s": 0.3})
    state = fleet([1.0, 3.0], [1.0, 1.0])
    rng = np.random.default_rng(0)
    first = one_round(coop, radio, 0, state, line(2), rng)
    np.testing.assert_array_equal(state.theta, [1.0, 3.0])
    assert first.stats["used_links"] == 0 and first.components == 2
    state.theta[:] = [1.5, 2.5]  # the estimators moved on since they sent
    one_round(coop, radio, 1, state, line(2), rng)
    # w = 1/2: own current value and the neighbour's value of the round before
    np.testing.assert_allclose(state.theta, [(1.5 + 3.0) / 2, (2.5 + 1.0) / 2])


def test_messages_too_old_are_never_combined():
    coop, radio = setup(**{"network.latency_ms": (350.0, 350.0), "network.max_age_s": 0.25})
    state = fleet([1.0, 3.0], [1.0, 1.0])
    rng = np.random.default_rng(0)
    for k in range(6):
        result = one_round(coop, radio, k, state, line(2), rng)
        assert result.stats["used_links"] == 0
    np.testing.assert_array_equal(state.theta, [1.0, 3.0])
    assert result.stats["expired"] == 2


def test_information_weighting_respects_bounds_and_clamps():
    coop, radio = setup(
        **{"consensus.weighting": "information", "consensus.weights": "constant",
           "consensus.alpha": 0.9, "estimator.theta_min": 0.8, "estimator.theta_max": 20.0,
           "estimator.p_min": 1e-6, "estimator.p_max": 1e4}
    )  # fmt: skip
    rng = np.random.default_rng(5)
    n = 8
    state = fleet(rng.uniform(0.8, 20, n), 10 ** rng.uniform(-6, 4, n))
    for k in range(5):  # α = 0.9 on a complete graph of 8: negative self-weights, W oscillates
        one_round(coop, radio, k, state, rng.uniform(0, 100, (n, 2)), rng)
        assert np.all((state.theta >= 0.8) & (state.theta <= 20.0))
        assert np.all((state.p >= 1e-6) & (state.p <= 1e4))


def test_paper_scheme_window_timing():
    """Windows of 0.5 s at 10 Hz: x iterates on the window's initial LSPI values; at the
    boundary (t = 0.5) the output is the consensus value reached, LSPI restarts from it with
    P = P0 and x restarts from the LSPI values of that moment."""
    coop, radio = setup(
        **{"consensus.scheme": "paper", "consensus.window_hz": 2.0, "estimator.p0": 123.0,
           "network.topology": "path"}
    )  # fmt: skip
    n = 3
    lspi_start = np.array([1.0, 2.0, 6.0])
    state = coop.new_rows(n)
    state.theta_lspi[:], state.p_lspi[:] = lspi_start, 0.5
    w = weight_matrix(path_graph(n), "metropolis").toarray()
    rng = np.random.default_rng(0)
    positions = line(n)
    x = lspi_start.copy()
    for k in range(5):  # rounds at 0.0 … 0.4: one window
        one_round(coop, radio, k, state, positions, rng)
        state.theta_lspi[:] = 1.5 + k  # LSPI keeps adapting meanwhile
        x = w @ x
        np.testing.assert_allclose(state.consensus, x)
        np.testing.assert_array_equal(coop.estimate(state), 1.0)  # no output before 0.5 s
        np.testing.assert_array_equal(state.p_lspi, 0.5)  # LSPI not reset inside a window
    lspi_at_boundary = np.array([4.0, 5.0, 7.0])
    state.theta_lspi[:] = lspi_at_boundary
    payload = coop.beacon(0.5, state)
    np.testing.assert_allclose(coop.estimate(state), x)  # the consensus value of the window
    np.testing.assert_allclose(state.theta_lspi, x)  # LSPI restarts from it
    np.testing.assert_array_equal(state.p_lspi, 123.0)  # with P0
    np.testing.assert_allclose(state.prior_lspi, x)  # its prior: θ_p = x, ω_p = 1/P0
    np.testing.assert_array_equal(state.prior_weight_lspi, 1.0 / 123.0)
    np.testing.assert_array_equal(state.consensus, lspi_at_boundary)
    np.testing.assert_array_equal(payload["theta"], lspi_at_boundary)  # x is what is sent
    links = radio.exchange(0.5, np.arange(n), positions, rng, payload=payload)
    coop.round(0.5, state, links, everywhere(n))
    np.testing.assert_allclose(state.consensus, w @ lspi_at_boundary)
    np.testing.assert_allclose(coop.estimate(state), x)  # held until the next boundary


def test_paper_rows_start_at_the_prior():
    coop, _ = setup(**{"consensus.scheme": "paper", "estimator.mu0": 0.75})
    rows = coop.new_rows(2)
    assert isinstance(rows, PaperRows)
    for column in (rows.theta_lspi, rows.prior_lspi, rows.consensus, rows.window_estimate):
        np.testing.assert_allclose(column, 0.9 / 0.75)
    p0 = coop.k.p0
    np.testing.assert_array_equal(rows.p_lspi, [p0, p0])
    np.testing.assert_array_equal(rows.prior_weight_lspi, [1.0 / p0, 1.0 / p0])  # ω_p = 1/P0
    np.testing.assert_allclose(coop.adapted_bank(rows).theta, 0.9 / 0.75)


def test_diffusion_rows_start_at_the_prior_on_no_segment():
    coop, _ = setup(**{"estimator.mu0": 0.75, "estimator.p0": 50.0})
    rows = coop.new_rows(2)
    assert isinstance(rows, DiffusionRows)
    for column in (rows.theta, rows.theta_prior):
        np.testing.assert_allclose(column, 0.9 / 0.75)
    np.testing.assert_array_equal(rows.p, [50.0, 50.0])
    np.testing.assert_array_equal(rows.omega_prior, [1 / 50.0, 1 / 50.0])
    np.testing.assert_array_equal(rows.segment, [-1, -1])  # −1: before the first round


def test_paper_windows_need_a_beacon_round():
    with pytest.raises(BadInput, match=r"^consensus\.window_hz"):
        load_experiment(None, ["consensus.scheme=paper", "consensus.window_hz=20"])


def test_several_iterations_per_round():
    coop, radio = setup(**{"consensus.iterations_per_round": 4, "network.topology": "path"})
    state = fleet([1.0, 2.0, 6.0], np.ones(3))
    w = weight_matrix(path_graph(3), "metropolis").toarray()
    expected = np.linalg.matrix_power(w, 4) @ state.theta
    one_round(coop, radio, 0, state, line(3), np.random.default_rng(0))
    np.testing.assert_allclose(state.theta, expected)


def test_disagreement_is_the_largest_deviation_from_a_component_mean():
    x = np.array([1.0, 3.0, 10.0, 10.5, 7.0])
    labels = np.array([0, 0, 1, 1, 2])
    assert disagreement(x, labels) == pytest.approx(1.0)
    assert disagreement(np.empty(0), np.empty(0, dtype=int)) == 0.0


@pytest.mark.parametrize("scheme", ["diffusion", "paper"])
def test_a_beacon_is_a_header_and_eight_bytes_per_number(scheme):
    """model.md §6: 16 bytes of header and one 8-byte number per payload field."""
    coop, _ = setup(**{"consensus.scheme": scheme})
    payload = coop.beacon(0.0, coop.new_rows(3))
    assert len(payload) == 1  # θ̂ (diffusion, plain) or the window's x (paper)
    np.testing.assert_array_equal(coop.message_bytes(payload), [24, 24, 24])
    info, _ = setup(**{"consensus.weighting": "information"})
    pair = info.beacon(0.0, info.new_rows(2))  # the information pair (Ω, q)
    np.testing.assert_array_equal(info.message_bytes(pair), [32, 32])
    assert len(coop.message_bytes({})) == 0


def test_a_round_without_vehicles_has_empty_statistics():
    coop, radio = setup()
    stats = one_round(coop, radio, 0, fleet([], []), np.empty((0, 2)), None).stats
    assert stats["vehicles"] == stats["used_links"] == stats["min_degree"] == 0
    assert math.isnan(stats["mean_degree"]) and math.isnan(stats["min_self_weight"])


def test_round_statistics_describe_the_used_graph():
    coop, radio = setup(**{"network.range_m": 50.0})
    positions = np.array([[0.0, 0.0], [30.0, 0.0], [60.0, 0.0], [500.0, 0.0]])
    state = fleet([1.0, 2.0, 3.0, 4.0], np.ones(4))
    result = one_round(coop, radio, 0, state, positions, np.random.default_rng(0))
    stats = result.stats
    with pytest.raises(dataclasses.FrozenInstanceError):  # a round's result is read-only
        result.t = 1.0
    assert stats["vehicles"] == 4 and stats["links_in_range"] == 4 and stats["dropped"] == 0
    assert stats["components"] == connected_components(result.weights)[0] == 2
    assert stats["min_degree"] == 0 and stats["mean_degree"] == pytest.approx(1.0)
    np.testing.assert_array_equal(result.degree, [1, 2, 1, 0])
    assert stats["used_links"] == 2 and isinstance(stats["used_links"], int)  # 0 – 1 – 2
    assert stats["min_self_weight"] == pytest.approx(result.weights.diagonal().min())
    assert stats["min_self_weight"] == pytest.approx(1.0 / 3.0)  # Metropolis: 1 − 2·(1/3)
