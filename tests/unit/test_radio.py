"""DSRC radio (model.md §6): Nakagami reception probability, delivery statistics, latency,
maximum message age and the message store keyed by stable uids."""

import dataclasses

import numpy as np
import pytest
from scipy.special import gammaincc

from coopest.config import NetworkConfig
from coopest.network.graph import complete_graph, path_graph, ring_lattice
from coopest.network.radio import Radio, RadioConstants, delivery_probability

PERIOD = 0.1  # s, the default beacon round


def test_nakagami_probability_matches_the_gamma_tail():
    """Reception ⇔ Gamma(m, Ω/m) power above the threshold, Ω = (R/d)²: P = Q(m, m·u)."""
    d = np.linspace(0, 600, 61)
    for m in (1, 2, 3, 5):
        u = (d / 300.0) ** 2
        np.testing.assert_allclose(delivery_probability(d, 300.0, m), gammaincc(m, m * u))


def test_nakagami_m3_table_values():
    """Published values of P(d) for m = 3 and m = 1 at d/R = 0.25 … 1.5 (three decimals)."""
    x = np.array([0.25, 0.5, 0.75, 1.0, 1.25, 1.5])
    np.testing.assert_allclose(
        delivery_probability(x, 1.0, 3), [0.999, 0.959, 0.761, 0.423, 0.154, 0.036], atol=6e-4
    )
    np.testing.assert_allclose(delivery_probability(x, 1.0, 1), np.exp(-(x**2)))


def pairs_at(distances, spacing=10_000.0):
    """Vehicle pairs far from each other, the two of pair k at distances[k] apart."""
    k = len(distances)
    base = np.column_stack([np.arange(k) * spacing, np.zeros(k)])
    other = base + np.column_stack([np.zeros(k), distances])
    return np.vstack([base, other])


def test_empirical_delivery_ratio_matches_the_model_within_3_standard_errors():
    levels = np.array([30.0, 100.0, 150.0, 200.0, 240.0, 270.0, 300.0])
    per_level = 300
    distances = np.repeat(levels, per_level)
    positions = pairs_at(distances)
    net = NetworkConfig(range_m=300.0, radio="nakagami", nakagami_m=3)
    radio = Radio.of(net)
    rng = np.random.default_rng(11)
    uids = np.arange(len(positions))
    hits = np.zeros(len(levels))
    trials = np.zeros(len(levels))
    for k in range(4):
        links = radio.exchange(k * PERIOD, uids, positions, rng)
        assert len(links.src) == 2 * len(distances)  # every pair in range, both directions
        level = np.searchsorted(levels, np.round(links.distance, 6))
        np.add.at(hits, level, links.delivered)
        np.add.at(trials, level, 1)
    p = delivery_probability(levels, 300.0, 3)
    observed = hits / trials
    standard_error = np.sqrt(p * (1 - p) / trials)
    assert np.all(np.abs(observed - p) <= 3 * np.maximum(standard_error, 1e-3))


def test_the_two_directions_of_a_link_are_independent():
    distances = np.full(2000, 300.0)  # P ≈ 0.42
    positions = pairs_at(distances)
    radio = Radio.of(NetworkConfig(range_m=300.0))
    links = radio.exchange(0.0, np.arange(len(positions)), positions, np.random.default_rng(2))
    delivered = {
        (s, d): ok
        for s, d, ok in zip(links.src.tolist(), links.dst.tolist(), links.delivered, strict=True)
    }
    k = len(distances)
    forward = np.array([delivered[(i, i + k)] for i in range(k)])
    backward = np.array([delivered[(i + k, i)] for i in range(k)])
    p = delivery_probability(300.0, 300.0, 3)
    both = np.mean(forward & backward)
    assert abs(both - p * p) <= 3 * np.sqrt(p * p * (1 - p * p) / k)


def test_ideal_radio_delivers_every_link_in_range_and_nothing_beyond():
    positions = np.array([[0.0, 0.0], [299.0, 0.0], [601.0, 0.0]])
    links = Radio.of(NetworkConfig(radio="ideal")).exchange(
        0.0, np.arange(3), positions, np.random.default_rng(0), payload={"theta": np.arange(3.0)}
    )
    assert links.delivered.all()
    assert links.stats == {
        "vehicles": 3,
        "links_in_range": 2,
        "delivered": 2,
        "dropped": 0,
        "late": 0,
        "expired": 0,
        "received": 2,
    }
    got = links.received
    assert list(zip(got.src.tolist(), got.dst.tolist(), strict=True)) == [(1, 0), (0, 1)]
    np.testing.assert_array_equal(got.values["theta"], [1.0, 0.0])  # what the sender sent
    np.testing.assert_array_equal(got.stamp, [0.0, 0.0])


def run_rounds(net, rounds, positions, uids=None, seed=0, payload_of=None):
    radio = Radio.of(net)
    rng = np.random.default_rng(seed)
    n = len(positions)
    uids = np.arange(n) if uids is None else uids
    out = []
    for k in range(rounds):
        t = k * PERIOD
        payload = {"theta": uids * 1000.0 + k} if payload_of is None else payload_of(k)
        out.append(radio.exchange(t, uids, positions, rng, payload=payload))
    return out


def test_latency_beyond_the_round_period_arrives_next_round_with_the_old_value():
    net = NetworkConfig(radio="ideal", latency_ms=(150.0, 150.0), max_age_s=0.3)
    positions = np.array([[0.0, 0.0], [50.0, 0.0]])
    rounds = run_rounds(net, 3, positions)
    assert len(rounds[0].received) == 0 and rounds[0].late == 2
    for k in (1, 2):
        got = rounds[k].received
        np.testing.assert_allclose(got.stamp, [(k - 1) * PERIOD] * 2)  # sent the round before
        np.testing.assert_array_equal(got.values["theta"], np.array([1000.0, 0.0]) + k - 1)


def test_latency_within_the_round_period_arrives_in_the_same_round():
    net = NetworkConfig(radio="ideal", latency_ms=(20.0, 100.0))
    rounds = run_rounds(net, 3, np.array([[0.0, 0.0], [50.0, 0.0]]))
    for k, links in enumerate(rounds):
        assert links.late == 0
        np.testing.assert_allclose(links.received.stamp, k * PERIOD)


def test_a_latency_of_exactly_one_period_arrives_in_the_same_round():
    net = NetworkConfig(radio="ideal", latency_ms=(100.0, 100.0))
    for k, links in enumerate(run_rounds(net, 4, np.array([[0.0, 0.0], [50.0, 0.0]]))):
        assert links.late == 0 and len(links.received) == 2
        np.testing.assert_allclose(links.received.stamp, k * PERIOD)


def test_the_deliveries_are_the_generators_next_uniforms_and_a_fixed_latency_draws_nothing():
    """Each round draws one uniform per candidate link, in link order, and delivers where it
    is below P(d); a latency interval then draws too, a fixed latency does not."""
    positions = np.random.default_rng(4).uniform(0, 400, (12, 2))
    net = NetworkConfig(range_m=300.0, nakagami_m=3, latency_ms=(50.0, 50.0))
    rng = np.random.default_rng(2)
    for links in run_rounds(net, 4, positions, seed=2):
        p = delivery_probability(links.distance, 300.0, 3)
        np.testing.assert_array_equal(links.delivered, rng.random(len(p)) < p)


def test_messages_older_than_max_age_are_discarded():
    positions = np.array([[0.0, 0.0], [50.0, 0.0]])
    # 250 ms: sent at t, arrives in the round at t + 0.2 (age 0.2 ≤ 0.25): used
    net = NetworkConfig(radio="ideal", latency_ms=(250.0, 250.0), max_age_s=0.25)
    ok = run_rounds(net, 4, positions)
    assert [len(r.received) for r in ok] == [0, 0, 2, 2]
    np.testing.assert_allclose(ok[3].received.stamp, 0.1)
    # 350 ms: arrives in the round at t + 0.3, older than max age 0.25 s: discarded
    net = NetworkConfig(radio="ideal", latency_ms=(350.0, 350.0), max_age_s=0.25)
    old = run_rounds(net, 6, positions)
    assert all(len(r.received) == 0 for r in old)
    assert sum(r.expired for r in old) == 2 * 3  # rounds 0-2 expire at rounds 3-5


def test_receivers_use_the_newest_fresh_value_and_never_go_back_in_time():
    """Random latency up to 2.5 periods reorders messages: what a receiver uses must still
    be the newest it got, fresh, and exactly what its sender sent then."""
    net = NetworkConfig(radio="nakagami", range_m=300.0, latency_ms=(0.0, 250.0), max_age_s=0.3)
    rng = np.random.default_rng(9)
    positions = rng.uniform(0, 400, (12, 2))
    uids = np.arange(100, 112)
    rounds = run_rounds(net, 40, positions, uids=uids, seed=3)
    last_stamp = {}
    for k, links in enumerate(rounds):
        t = k * PERIOD
        got = links.received
        assert np.all(np.diff(got.dst * 12 + got.src) > 0)  # sorted by (dst, src), unique
        assert np.all(got.stamp <= t + 1e-12) and np.all(t - got.stamp <= 0.3 + 1e-9)
        sent_round = np.round(got.stamp / PERIOD)
        np.testing.assert_array_equal(got.values["theta"], uids[got.src] * 1000.0 + sent_round)
        for s, d, stamp in zip(got.src, got.dst, got.stamp, strict=True):
            assert stamp > last_stamp.get((s, d), -1.0)
            last_stamp[(s, d)] = stamp
    assert sum(r.late for r in rounds) > 0  # the test did exercise late messages


def test_outcome_does_not_depend_on_the_row_order():
    net = NetworkConfig(radio="nakagami", latency_ms=(0.0, 180.0))
    rng = np.random.default_rng(5)
    positions = rng.uniform(0, 500, (15, 2))
    uids = np.arange(15) * 3 + 7
    perm = rng.permutation(15)
    theta = rng.uniform(1, 2, 15)
    a = run_rounds(net, 5, positions, uids, seed=1, payload_of=lambda k: {"theta": theta + k})
    b = run_rounds(
        net, 5, positions[perm], uids[perm], seed=1, payload_of=lambda k: {"theta": theta[perm] + k}
    )
    for la, lb in zip(a, b, strict=True):
        ga, gb = la.received, lb.received
        assert np.all(np.diff(gb.dst * 15 + gb.src) > 0)
        links_a = set(zip(uids[ga.src], uids[ga.dst], ga.values["theta"], strict=True))
        links_b = set(zip(uids[perm][gb.src], uids[perm][gb.dst], gb.values["theta"], strict=True))
        assert links_a == links_b
        assert la.stats == lb.stats


def test_what_arrives_is_sorted_by_receiver_row_whatever_the_uid_order():
    links = Radio.of(NetworkConfig(radio="ideal")).exchange(
        0.0, np.array([1, 0]), np.zeros((2, 2)), np.random.default_rng(0),
        payload={"theta": np.array([10.0, 20.0])},
    )  # fmt: skip
    got = links.received
    assert (got.dst.tolist(), got.src.tolist()) == ([0, 1], [1, 0])
    np.testing.assert_array_equal(got.values["theta"], [20.0, 10.0])
    with pytest.raises(dataclasses.FrozenInstanceError):  # a round's outcome is read-only
        links.n = 3
    with pytest.raises(dataclasses.FrozenInstanceError):
        got.src = got.dst


@pytest.mark.parametrize(("uids", "stay"), [([0, 1, 2], [1, 2]), ([4, 7, 9], [0, 1])])
def test_messages_of_departed_vehicles_are_dropped_and_rows_may_move(uids, stay):
    """The smallest uid leaves (the others move up a row), or the largest: a round's uid → row
    table ends at the largest uid present, so larger uids read as absent, never as another
    vehicle's. What was sent at t = 0 arrives now, between the two that stayed only."""
    net = NetworkConfig(radio="ideal", latency_ms=(150.0, 150.0), max_age_s=0.3)
    radio = Radio.of(net)
    rng = np.random.default_rng(0)
    uids = np.array(uids)
    positions = np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 0.0]])
    theta = uids.astype(float)
    radio.exchange(0.0, uids, positions, rng, payload={"theta": theta})
    links = radio.exchange(
        PERIOD, uids[stay], positions[stay], rng, payload={"theta": np.array([99.0, 99.0])}
    )
    got = links.received
    assert list(zip(got.src.tolist(), got.dst.tolist(), strict=True)) == [(1, 0), (0, 1)]
    np.testing.assert_array_equal(got.values["theta"], theta[stay][::-1])


def test_the_latency_is_read_in_milliseconds_and_must_be_an_interval_from_zero():
    radio = RadioConstants.of(NetworkConfig(latency_ms=(20.0, 150.0), beacon_hz=10.0))
    assert radio.latency_s == (0.02, 0.15) and radio.period_s == 0.1
    for bad in ((-0.5, 10.0), (30.0, 20.0)):
        with pytest.raises(ValueError, match="latency"):
            RadioConstants.of(NetworkConfig(latency_ms=bad))


def test_a_message_exactly_max_age_old_is_used_and_one_round_older_is_not():
    """Sent at t, 250 ms latency: it arrives in the round at t + 0.2, when it is max_age =
    0.2 s old (the float times t + 0.2 − t are within a nanosecond of 0.2): still used."""
    positions = np.array([[0.0, 0.0], [50.0, 0.0]])
    net = NetworkConfig(radio="ideal", latency_ms=(250.0, 250.0), max_age_s=0.2)
    rounds = run_rounds(net, 6, positions)
    assert [len(r.received) for r in rounds] == [0, 0, 2, 2, 2, 2]
    assert all(r.expired == 0 for r in rounds)
    net = NetworkConfig(radio="ideal", latency_ms=(250.0, 250.0), max_age_s=0.199)
    assert all(len(r.received) == 0 for r in run_rounds(net, 6, positions))


def test_fixed_topology_ignores_the_range_with_the_ideal_radio():
    net = NetworkConfig(topology="ring", degree=2, radio="ideal", range_m=10.0)
    positions = np.column_stack([np.arange(6) * 1000.0, np.zeros(6)])
    links = Radio.of(net).exchange(0.0, np.arange(6), positions, np.random.default_rng(0))
    ring = ring_lattice(6, 2).tocoo()
    assert set(zip(links.src.tolist(), links.dst.tolist(), strict=True)) == set(
        zip(ring.col.tolist(), ring.row.tolist(), strict=True)
    )
    assert links.delivered.all()
    np.testing.assert_allclose(np.sort(links.distance)[:10], 1000.0)


def test_a_fixed_topology_follows_the_number_of_vehicles():
    net = NetworkConfig(topology="ring", degree=2, radio="ideal")
    radio = Radio.of(net)
    rng = np.random.default_rng(0)
    for n in (6, 6, 5, 7):
        links = radio.exchange(0.0, np.arange(n), np.zeros((n, 2)), rng)
        ring = ring_lattice(n, 2).tocoo()
        assert set(zip(links.src.tolist(), links.dst.tolist(), strict=True)) == set(
            zip(ring.col.tolist(), ring.row.tolist(), strict=True)
        )


def test_fixed_topology_is_over_the_vehicles_in_uid_order():
    net = NetworkConfig(topology="path", radio="ideal")
    uids = np.array([30, 10, 20])  # rows hold uids 30, 10, 20: the path is 10 – 20 – 30
    links = Radio.of(net).exchange(0.0, uids, np.zeros((3, 2)), np.random.default_rng(0))
    pairs = {(int(uids[s]), int(uids[d])) for s, d in zip(links.src, links.dst, strict=True)}
    assert pairs == {(10, 20), (20, 10), (20, 30), (30, 20)}


def test_an_explicit_adjacency_overrides_the_topology():
    links = Radio.of(NetworkConfig(radio="ideal")).exchange(
        0.0, np.arange(4), np.zeros((4, 2)), np.random.default_rng(0), adjacency=path_graph(4)
    )
    assert len(links.src) == 6
    links = Radio.of(NetworkConfig(radio="ideal")).exchange(
        0.0, np.arange(4), np.zeros((4, 2)), np.random.default_rng(0), adjacency=complete_graph(4)
    )
    assert len(links.received) == 12


@pytest.mark.parametrize("uids", [[1, 1], [-1, 3], [5, -2], [3, 2**32], [1, 2, 2**32]])
def test_uids_must_be_distinct_and_in_0_to_2_32(uids):
    with pytest.raises(ValueError, match="uids"):
        Radio.of(NetworkConfig()).exchange(
            0.0, np.array(uids), np.zeros((len(uids), 2)), np.random.default_rng(0)
        )


def test_messages_in_flight_when_every_vehicle_has_left_reach_nobody():
    net = NetworkConfig(radio="ideal", latency_ms=(150.0, 150.0), max_age_s=0.3)
    radio = Radio.of(net)
    rng = np.random.default_rng(0)
    radio.exchange(0.0, np.arange(2), np.zeros((2, 2)), rng, payload={"theta": np.ones(2)})
    empty = radio.exchange(
        PERIOD, np.empty(0, dtype=np.int64), np.empty((0, 2)), rng, payload={"theta": np.empty(0)}
    )
    got = empty.received
    assert len(got) == 0 and len(got.stamp) == 0 and len(got.values["theta"]) == 0


def test_no_vehicles_is_an_empty_round():
    links = Radio.of(NetworkConfig()).exchange(
        0.0, np.empty(0, dtype=np.int64), np.empty((0, 2)), np.random.default_rng(0)
    )
    assert links.stats["links_in_range"] == 0 and len(links.received) == 0
