"""Road truth lookup (coopest/road.py) against a brute-force per-point evaluation."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coopest.config import FrictionSegment
from coopest.consensus.inputs import Places, segment_ids
from coopest.errors import BadInput
from coopest.road import NO_LANE, RoadTruth

LANES = ("a_0", "a_1", ":j_0_0", "b_0")
EDGES = ("a", "a", ":j_0", "b")
LENGTH = (100.0, 100.0, 5.0, 200.0)
MU = (0.9, 0.9, 0.5, 1.0)  # b has SUMO's default friction


def road(segments=()):
    return RoadTruth(LANES, EDGES, LENGTH, MU, segments, lane_road_edges=("a", "a", "b", "b"))


def brute_force(segments, lane, pos):
    """μ at one point: the lane's friction, then every segment in order (later wins)."""
    length = LENGTH[lane]
    pos = min(max(pos, 0.0), length)
    mu = MU[lane]
    for seg in segments:
        lanes = [k for k, e in enumerate(EDGES) if e == seg.edge]
        lanes = [k for k in lanes if seg.lane < 0 or LANES[k].endswith(f"_{seg.lane}")]
        if lane in lanes and seg.start_m <= pos < seg.end_m:
            mu = seg.mu
    return mu


def test_lane_friction_without_segments():
    r = road()
    lane = r.rows(["a_0", "a_1", ":j_0_0", "b_0", "b_0"])
    got = r.mu(lane, np.array([0.0, 100.0, 2.0, 0.0, 250.0]))
    np.testing.assert_array_equal(got, [0.9, 0.9, 0.5, 1.0, 1.0])


def test_a_later_segment_wins_and_the_lane_resumes_after_a_segment():
    segs = (
        FrictionSegment(edge="a", lane=-1, start_m=20.0, end_m=60.0, mu=0.1),
        FrictionSegment(edge="a", lane=1, start_m=40.0, end_m=80.0, mu=0.3),
    )
    r = road(segs)
    pos = np.array([10.0, 20.0, 50.0, 70.0, 90.0])
    np.testing.assert_allclose(r.mu(np.zeros(5, int), pos), [0.9, 0.1, 0.1, 0.9, 0.9])
    np.testing.assert_allclose(r.mu(np.ones(5, int), pos), [0.9, 0.1, 0.3, 0.3, 0.9])


# positions on a 1 cm grid, so that queries often fall exactly on a segment boundary (the
# global axis cannot resolve differences far below its ulp, which no road needs)
metres = st.integers(0, 22000).map(lambda cm: cm / 100)
segment_st = st.builds(
    lambda edge, lane, a, width, mu: FrictionSegment(
        edge=edge, lane=lane, start_m=a, end_m=a + width, mu=mu
    ),
    st.sampled_from(["a", "b"]),
    st.sampled_from([-1, 0, 1]),
    metres,
    st.one_of(st.integers(50, 15000).map(lambda cm: cm / 100), st.just(float("inf"))),
    st.floats(0.05, 1.2),
)


@settings(max_examples=60, deadline=None)
@given(
    segs=st.lists(segment_st, max_size=6),
    lane=st.lists(st.integers(0, 3), min_size=1, max_size=30),
    pos=st.lists(st.integers(-1000, 26000).map(lambda cm: cm / 100), min_size=30, max_size=30),
)
def test_lookup_equals_brute_force(segs, lane, pos):
    segs = [s for s in segs if not (s.edge == "b" and s.lane == 1)]  # b has one lane
    r = road(segs)
    lane = np.array(lane)
    pos = np.array(pos[: len(lane)])
    expected = [brute_force(segs, k, p) for k, p in zip(lane, pos, strict=True)]
    np.testing.assert_allclose(r.mu(lane, pos), expected)


cell_st = st.tuples(
    st.sampled_from([("a", -1), ("a", 0), ("a", 1), ("b", -1), ("b", 0)]), metres, metres
)


@settings(max_examples=60, deadline=None)
@given(segs=st.lists(segment_st, max_size=6), cells=st.lists(cell_st, min_size=1, max_size=20))
def test_mean_mu_is_the_mean_of_the_brute_force_at_its_sample_points(segs, cells):
    """The map table's truth beside each cell: the mean over the cell's lanes (every lane of
    the edge for lane −1) of μ at the 21 midpoints of [start, end], cells of one and of several
    lanes mixed."""
    segs = [s for s in segs if not (s.edge == "b" and s.lane == 1)]
    r = road(segs)
    points = (np.arange(21) + 0.5) / 21
    expected = []
    for (edge, lane), start, end in cells:
        lanes = [k for k, e in enumerate(EDGES) if e == edge]
        lanes = [k for k in lanes if lane < 0 or LANES[k].endswith(f"_{lane}")]
        expected.append(
            np.mean(
                [brute_force(segs, k, start + (end - start) * f) for k in lanes for f in points]
            )
        )
    got = r.mean_mu(
        np.array([r.edge_row[edge] for (edge, _), _, _ in cells]),
        np.array([lane for (_, lane), _, _ in cells]),
        np.array([start for _, start, _ in cells]),
        np.array([end for _, _, end in cells]),
    )
    np.testing.assert_allclose(got, expected, rtol=1e-12)


def test_an_event_replaces_the_whole_lane_and_only_that_lane():
    r = road((FrictionSegment(edge="a", lane=-1, start_m=0.0, end_m=50.0, mu=0.1),))
    r.set_lane_mu(r.lanes_of("a", 0), 0.25)
    pos = np.array([10.0, 90.0])
    np.testing.assert_allclose(r.mu(np.zeros(2, int), pos), [0.25, 0.25])
    np.testing.assert_allclose(r.mu(np.ones(2, int), pos), [0.1, 0.9])


def test_off_lane_and_unknown_lanes():
    r = road()
    lane = r.rows(["a_0", "", "nowhere_0"])
    np.testing.assert_array_equal(lane, [0, NO_LANE, NO_LANE])
    mu = r.mu(lane, np.zeros(3))
    assert mu[0] == 0.9 and np.isnan(mu[1:]).all()


def test_unknown_edge_or_lane_names_the_key():
    with pytest.raises(BadInput, match=r"road\.segments\[0\]\.edge: 'zz'"):
        road((FrictionSegment(edge="zz", mu=0.1),))
    with pytest.raises(BadInput, match=r"road\.segments\[0\]\.lane: edge 'b' has no lane 3"):
        road((FrictionSegment(edge="b", lane=3, mu=0.1),))


def test_segment_ids_cut_edges_into_cells_and_count_junction_lanes_as_the_next_edge():
    r = road()
    lane = r.rows(["a_0", "a_1", "a_0", ":j_0_0", "b_0", "b_0"])
    pos = np.array([10.0, 99.0, 101.0, 3.0, 0.0, 150.0])
    places = Places.on_edges(r.lane_road_edge[lane], np.where(r.lane_on_junction[lane], 0.0, pos))
    by_edge = segment_ids(places, 0.0)
    assert by_edge[0] == by_edge[1] == by_edge[2] != by_edge[3]
    assert by_edge[3] == by_edge[4] == by_edge[5]  # the junction lane leads onto b
    by_cell = segment_ids(places, 100.0)
    assert by_cell[0] == by_cell[1] != by_cell[2]
    assert by_cell[3] == by_cell[4] != by_cell[5]
    assert by_cell.dtype.kind == "i"
    some = Places.on_edges(places.road_edge[[5, 0]], places.road_pos[[5, 0]])
    np.testing.assert_array_equal(segment_ids(some, 100.0), by_cell[[5, 0]])
