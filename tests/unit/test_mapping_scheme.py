"""The `map` scheme (coopest/mapping/scheme.py) on synthetic traffic: vehicles on a ring road
whose friction is known per place, regression data f = θ·φ + noise on board, the real radio.
"""

import math

import numpy as np
import pytest

from coopest.consensus.inputs import OwnData, Places
from coopest.fleet import append_rows, take_rows
from coopest.mapping import bits
from coopest.mapping.cells import NO_CELL, cell_bin, cell_edge, pack
from coopest.mapping.entries import concat, entries, entry_weights, fuse, pooled, take
from coopest.mapping.inputs import ENTRY_BYTES, HEADER_BYTES, MapConstants
from coopest.mapping.scheme import CellViews, MapScheme, _views_of_cells
from coopest.network.radio import Radio, RadioConstants
from coopest.physics.numeric import c_exp2

EDGE_M = 500.0
CELL_M = 50.0
DT = 0.1
ICE = (1500.0, 2000.0)  # [m] along the ring: θ = 9 (μ = 0.1) there, θ = 1 (μ = 0.9) elsewhere
MU_S = 0.9
NOISE_SD = 0.02  # sd of the noise of f per sample (its variance is the residual scale κ)


def theta_at(x: np.ndarray) -> np.ndarray:
    return np.where((x >= ICE[0]) & (x < ICE[1]), 9.0, 1.0)


class Ring:
    """n vehicles on a one-way ring of `edges` edges of EDGE_M with `lanes` lanes, at constant
    speeds; `informative` is the share of steps in which a vehicle's samples are informative
    (20 samples φ ~ U(0.02, 0.3), f = θ(x)·φ + N(0, noise_sd), by default NOISE_SD)."""

    def __init__(
        self, n: int, seed: int, edges: int = 8, lanes: int = 2, informative=0.5,
        event: tuple[float, float] = (math.inf, 1.0), noise_sd: float = NOISE_SD,
    ):  # fmt: skip
        self.event = event  # (t [s], θ): from t on, θ everywhere (a friction event)
        self.noise_sd = noise_sd
        self.rng = np.random.default_rng(seed)
        self.edges, self.lanes = edges, lanes
        self.length = edges * EDGE_M
        self.x = np.sort(self.rng.uniform(0.0, self.length, n))
        self.lane = self.rng.integers(0, lanes, n)
        self.speed = self.rng.uniform(20.0, 30.0, n)
        self.informative = informative
        self.t = 0.0

    def advance(self) -> None:
        self.t = round(self.t + DT, 6)
        self.x = np.mod(self.x + self.speed * DT, self.length)

    def places(self, internal: np.ndarray | None = None) -> Places:
        n = len(self.x)
        edge = (self.x // EDGE_M).astype(np.int64)
        pos = self.x - edge * EDGE_M
        ahead = self.edges  # the route: the next `edges` edges around the ring
        vehicle = np.repeat(np.arange(n), ahead)
        j = np.tile(np.arange(ahead), n)
        return Places(
            road_edge=edge,
            road_pos=pos,
            edge=edge,
            lane=self.lane.copy(),
            pos=pos,
            internal=np.zeros(n, dtype=bool) if internal is None else internal,
            route_indptr=np.arange(n + 1) * ahead,
            route_edge=(edge[vehicle] + j) % self.edges,
            route_start=j * EDGE_M - pos[vehicle],
        )

    def own(self, active: np.ndarray | None = None) -> OwnData:
        n = len(self.x)
        phi = self.rng.uniform(0.02, 0.3, (n, 20))
        theta = theta_at(self.x) if self.t < self.event[0] else np.full(n, self.event[1])
        f = theta[:, None] * phi + self.rng.normal(0.0, self.noise_sd, (n, 20))
        on = self.rng.random(n) < self.informative
        if active is not None:
            on &= active
        m2 = 1.0 + phi**2
        count = np.where(on, 20, 0)
        sums = [np.where(on, np.sum(v / m2, axis=1), 0.0) for v in (phi**2, phi * f)]
        # the sums are not normalised by the noise: κ is its variance
        kappa = np.full(n, self.noise_sd**2)
        return OwnData(*sums, count, np.full(n, 1.0), np.full(n, np.nan), kappa,
                       np.zeros(n, dtype=bool))  # fmt: skip

    def positions(self) -> np.ndarray:
        angle = 2 * math.pi * self.x / self.length
        radius = self.length / (2 * math.pi) + 3.2 * self.lane
        return np.column_stack([radius * np.cos(angle), radius * np.sin(angle)])

    def cells(self) -> np.ndarray:
        edge = (self.x // EDGE_M).astype(np.int64)
        return pack(edge, np.floor((self.x - edge * EDGE_M) / CELL_M), self.lane)


def constants(**overrides) -> MapConstants:
    base = {"cell_length_m": CELL_M, "mu_s": MU_S, "message_max_age_s": 0.3,
            "min_information": 1e-3}  # fmt: skip
    return MapConstants(**{**base, **overrides}).checked()


def radio(topology: str = "complete", ideal: bool = True, range_m: float = 300.0) -> Radio:
    return Radio(RadioConstants(topology, range_m, 2, (), ideal, 3, (0.0, 0.0), 0.3, DT))


class Run:
    """The loop's calls on the map scheme, step after step (adapt every step, a beacon round
    every step at 10 Hz); keeps, per cell, the central batch sums of every visit."""

    def __init__(self, scheme: MapScheme, road: Ring, radio_: Radio, seed: int = 0):
        self.scheme, self.road, self.radio = scheme, road, radio_
        self.rows = scheme.new_rows(len(road.x))
        self.uid = np.arange(len(road.x))
        self.rng = np.random.default_rng(seed)
        self.visits: dict[tuple[int, int], list] = {}  # (vehicle, visit no.) → [cell, A, b]
        self.visit_no = np.zeros(len(road.x), dtype=np.int64)
        self.last_cell = np.full(len(road.x), NO_CELL)

    def step(self, active=None, liars=None, lie=None, tamper=None):
        """One step; `tamper(own, cell)` may replace what the estimators learnt in it."""
        road = self.road
        road.advance()
        places = road.places()
        own = road.own(active)
        cell = road.cells()
        if tamper is not None:
            own = tamper(own, cell)
        self.visit_no += cell != self.last_cell
        self.last_cell = cell
        for i in np.flatnonzero(own.n > 0):
            v = self.visits.setdefault((i, self.visit_no[i]), [cell[i], 0.0, 0.0])
            v[1] += own.a[i]
            v[2] += own.b[i]
        self.scheme.adapt(road.t, self.rows, own, places)
        payload = self.scheme.beacon(road.t, self.rows)
        if liars is not None:
            self.scheme.forge(payload, liars, lie)
        links = self.radio.exchange(road.t, self.uid, road.positions(), self.rng, payload=payload)
        self.scheme.round(road.t, self.rows, links, places)
        return self.scheme.knowledge(self.rows)

    def leave(self, keep: np.ndarray) -> None:
        """Vehicles not in `keep` leave (the fleet compacts the rows)."""
        self.rows = take_rows(self.rows, keep)
        road = self.road
        road.x, road.lane, road.speed = road.x[keep], road.lane[keep], road.speed[keep]
        self.uid, self.last_cell = self.uid[keep], self.last_cell[keep]
        self.visit_no = self.visit_no[keep]

    def join(self, x: list[float]) -> None:
        """Vehicles join at positions x, lane 0, 25 m/s."""
        n = len(x)
        self.rows = append_rows(self.rows, self.scheme.new_rows(n))
        road = self.road
        road.x = np.append(road.x, x)
        road.lane = np.append(road.lane, np.zeros(n, dtype=np.int64))
        road.speed = np.append(road.speed, np.full(n, 25.0))
        self.uid = np.append(self.uid, self.uid.max() + 1 + np.arange(n))
        self.last_cell = np.append(self.last_cell, np.full(n, NO_CELL))
        self.visit_no = np.append(self.visit_no, np.zeros(n, dtype=np.int64))

    def central(self, min_information: float) -> dict[int, tuple[float, float]]:
        """Per cell (θ̂, information) of one batch least squares over every visit."""
        out: dict[int, list[float]] = {}
        for cell, a, b in self.visits.values():
            if a >= min_information:
                acc = out.setdefault(cell, [0.0, 0.0])
                acc[0] += a
                acc[1] += b
        return {cell: (b / a, a) for cell, (a, b) in out.items()}


def lossy_late_radio() -> Radio:
    """Nakagami losses on every link and latencies up to 2.5 rounds: late, lost, stale."""
    return Radio(RadioConstants("complete", 400.0, 2, (), False, 3, (0.0, 0.25), 0.3, DT))


@pytest.mark.parametrize(
    ("net", "carry"), [(radio, {}), (lossy_late_radio, {"hazard_mu": 10.0})]
)  # with losses, every entry is carried (re-offered each second) until everyone has it
def test_with_every_entry_delivered_each_map_is_the_central_batch_estimate(net, carry):
    road = Ring(n=8, seed=1, edges=4, informative=0.6)
    # no model error: the weights are the information (model.md §12)
    k = constants(half_life_s=1e12, min_information=1e-9, model_sd=0.0, **carry)
    run = Run(MapScheme(k), road, net())
    for _ in range(150):
        run.step()
    for _ in range(60):  # no more data: every visit is finished and forwarded
        run.step(active=np.zeros(8, dtype=bool))
    central = run.central(1e-9)
    assert len(central) > 40
    store = run.scheme.store
    cells = np.array(sorted(central))
    expected = np.array([central[c] for c in cells])
    for slot in run.rows.slot:
        sums, _ = store.cell_sums(np.full(len(cells), slot), store.columns(cells))
        np.testing.assert_allclose(sums[:, 2] / sums[:, 1], expected[:, 0], rtol=1e-9)
        np.testing.assert_allclose(sums[:, 0], expected[:, 1], rtol=1e-9)
    # and the estimates are those of the road, within their noise
    truth = theta_at(cell_edge(cells) * EDGE_M + cell_bin(cells) * CELL_M)
    assert np.all(np.abs(expected[:, 0] - truth) < 0.05 * truth)


def test_what_a_vehicle_knows_of_its_cell_and_the_cells_ahead_is_its_map():
    road = Ring(n=40, seed=2, edges=8, informative=0.3)
    k = constants()
    run = Run(MapScheme(k), road, radio("range", ideal=False))
    for _ in range(200):
        knowledge = run.step()
    store, rows, places = run.scheme.store, run.rows, road.places()
    decay = store.decay_factor(road.t)
    cells, columns = store.sorted_cells()
    checked = 0
    mu_first, first_m = run.scheme.first_below(rows, 0.8)  # the advisory's nearest low cell
    for i in range(len(road.x)):
        # brute force: every known cell of its map that starts within (0, preview] ahead
        best = (math.inf, math.nan)
        first = (math.inf, math.inf)  # (distance, μ̂) of the nearest with μ̂ < 0.8
        for cell, column in zip(cells, columns, strict=True):
            a, w, t = store.sums[rows.slot[i], column, :3]
            if not decay * a > k.min_information:
                continue
            start = cell_edge(cell) * EDGE_M + cell_bin(cell) * CELL_M
            distance = (start - road.x[i]) % road.length
            if 0 < distance <= k.preview_m:
                mu = MU_S / np.clip(t / w, k.theta_min, k.theta_max)
                best = min(best, (mu, distance))
                first = min(first, (distance, mu)) if mu < 0.8 else first
        if math.isfinite(first[0]):
            assert first_m[i] == pytest.approx(first[0], rel=1e-9)
            assert mu_first[i] == pytest.approx(first[1], rel=1e-12)
        else:
            assert math.isnan(first_m[i]) and math.isnan(mu_first[i])
        if math.isfinite(best[0]):
            checked += 1
            assert knowledge.mu_ahead[i] == pytest.approx(best[0], rel=1e-12)
            assert knowledge.ahead_m[i] == pytest.approx(best[1], rel=1e-9)
        else:
            assert math.isnan(knowledge.mu_ahead[i]) and math.isnan(knowledge.ahead_m[i])
    assert checked > 30
    upstream = ((ICE[0] - road.x) % road.length > 100) & ((ICE[0] - road.x) % road.length < 900)
    assert upstream.sum() > 3
    assert np.all(knowledge.mu_ahead[upstream] < 0.3 * 1.3)  # warned of the ice ahead
    on_ice = (road.x >= ICE[0] + CELL_M) & (road.x < ICE[1]) & knowledge.known
    assert on_ice.sum() > 3
    np.testing.assert_allclose(knowledge.mu[on_ice], 0.1, rtol=0.05)
    unknown = ~knowledge.known
    np.testing.assert_array_equal(knowledge.theta[unknown], rows.theta_local[unknown])
    assert places.edge.shape == knowledge.mu.shape


def test_beacons_carry_at_most_the_limit_own_fresh_entries_first_and_are_sized():
    road = Ring(n=30, seed=3, edges=4, informative=0.8)
    k = constants(entries_per_beacon=5)
    run = Run(MapScheme(k), road, radio())
    for _ in range(60):
        run.step()
    scheme = run.scheme
    scheme.beacon(road.t + DT, run.rows)
    sender, sent, _ = scheme.sent()
    count = np.bincount(sender, minlength=30)
    assert count.max() == 5
    np.testing.assert_array_equal(scheme.beacon_bytes, HEADER_BYTES + ENTRY_BYTES * count)
    assert HEADER_BYTES + ENTRY_BYTES * 24 <= 1000  # a full default beacon fits in 1 kB
    own = sent.source == run.rows.holder[sender]
    for i in range(30):  # own entries before the others in every beacon
        flags = own[sender == i]
        assert not np.any(~flags[:-1] & flags[1:])


def test_liars_send_their_lie_with_the_largest_information():
    road = Ring(n=20, seed=4, edges=4, informative=0.6)
    run = Run(MapScheme(constants()), road, radio())
    for _ in range(60):
        run.step()
    scheme, rows = run.scheme, run.rows
    liars = np.zeros(20, dtype=bool)
    liars[[3, 11]] = True
    lie = np.where(liars, 1.0, np.nan)  # "dry", also on the ice
    road.advance()
    places = road.places()
    scheme.adapt(road.t, rows, road.own(), places)
    payload = scheme.beacon(road.t, rows)
    live = ~scheme.store.column_of("dead")
    largest = scheme.store.entries.a[live].max()
    before, _, honest = scheme.sent()
    honest = honest[~liars[before]]
    scheme.forge(payload, liars, lie)
    sender, sent, vid = scheme.sent()
    own = sent.source == rows.holder[sender]
    lies = liars[sender] & own
    np.testing.assert_allclose(sent.b[lies] / sent.a[lies], 1.0)
    np.testing.assert_array_equal(sent.a[lies], largest)
    for i in np.flatnonzero(liars):  # each claims its current visit
        assert np.count_nonzero((sender == i) & (sent.start == rows.start[i]) & own) == 1
    np.testing.assert_array_equal(vid[~liars[sender]], honest)  # the others' are untouched
    links = run.radio.exchange(road.t, run.uid, road.positions(), run.rng, payload=payload)
    scheme.round(road.t, rows, links, places)
    store = scheme.store
    forged = np.isin(store.vid, vid[lies])
    assert forged.sum() == lies.sum()
    assert np.all(store.holders[forged].any(axis=1))  # the honest vehicles took the lies


def test_the_cloud_delivers_after_its_latency_and_v2v_is_off():
    road = Ring(n=30, seed=5, edges=8, informative=0.5)
    k = constants(exchange="cloud", cloud_upload_s=2.0, cloud_latency_s=3.0, cloud_download_s=2.0)
    run = Run(MapScheme(k), road, radio())
    first_known = np.full(30, np.nan)
    for _ in range(150):
        run.step()
        holders = run.scheme.store
        others = [
            np.any(holders.held_by(s).source != run.rows.holder[i])
            for i, s in enumerate(run.rows.slot)
        ]
        fresh = np.isnan(first_known) & np.array(others)
        first_known[fresh] = road.t
        assert np.all(run.scheme.beacon_bytes == 0)
    # the first entry any vehicle finishes is at t ≥ 0.1 s; nobody hears of another's before
    # it was uploaded and published, and everyone has within upload + latency + download
    assert np.nanmin(first_known) >= k.cloud_latency_s
    first_finished = CELL_M / road.speed.min()
    bound = first_finished + k.cloud_upload_s + k.cloud_latency_s + k.cloud_download_s
    assert np.all(first_known <= bound)


def test_vehicles_that_leave_free_their_maps_and_joining_ones_start_empty():
    road = Ring(n=12, seed=6, edges=4, informative=0.6)
    run = Run(MapScheme(constants()), road, radio())
    for _ in range(50):
        run.step()
    scheme = run.scheme
    gone = run.rows.slot[[0, 5]].copy()
    keep = np.ones(12, dtype=bool)
    keep[[0, 5]] = False
    run.leave(keep)
    run.join([10.0, 20.0, 30.0])
    run.step(active=np.zeros(13, dtype=bool))
    present = scheme._slot_holder >= 0
    assert set(scheme._slot_holder[present]) == set(run.rows.holder)
    assert len(set(run.rows.slot)) == 13 and set(gone) <= set(run.rows.slot)  # slots reused
    for slot in run.rows.slot[-3:]:  # the new vehicles know what they heard in one round
        assert scheme.store.held[slot] == len(scheme.store.held_by(slot).cell)
    assert np.isfinite(scheme.estimate(run.rows)).all()


def test_junction_lanes_and_no_lane_add_nothing():
    road = Ring(n=6, seed=7, edges=4, informative=1.0)
    scheme = MapScheme(constants())
    rows = scheme.new_rows(6)
    for _ in range(30):
        road.advance()
        places = road.places(internal=np.ones(6, dtype=bool))
        scheme.adapt(road.t, rows, road.own(), places)
        scheme.beacon(road.t, rows)
    assert len(scheme.store) == 0 and (rows.cell == NO_CELL).all()
    np.testing.assert_array_equal(scheme.estimate(rows), rows.theta_local)


@pytest.mark.parametrize(
    ("key", "value"),
    [("cell_length_m", 0.0), ("half_life_s", -1.0), ("preview_m", -1.0),
     ("entries_per_beacon", 0), ("exchange", "satellite"), ("max_entries", 0)],
)  # fmt: skip
def test_constants_the_map_cannot_use_raise_naming_them(key, value):
    with pytest.raises(ValueError, match=key if key != "exchange" else "exchange"):
        MapScheme(MapConstants(**{key: value}))


def test_memory_per_vehicle_is_bounded_over_a_simulated_hour():
    """An hour of traffic in 3 s steps and rounds: the entries a vehicle holds never exceed
    max_entries, and the store's memory levels off once its entries reach max_age_s."""
    road = Ring(n=12, seed=8, edges=8, informative=0.5)
    k = constants(max_entries=200, max_age_s=900.0, cell_length_m=10.0, message_max_age_s=3.0)
    scheme = MapScheme(k)
    rows = scheme.new_rows(12)
    net = Radio(RadioConstants("complete", 300.0, 2, (), True, 3, (0.0, 0.0), 3.0, 3.0))
    rng = np.random.default_rng(0)
    sizes, held = [], []
    for step in range(1200):
        road.t = 3.0 * (step + 1)
        road.x = np.mod(road.x + 3.0 * road.speed, road.length)
        places = road.places()
        scheme.adapt(road.t, rows, road.own(), places)
        payload = scheme.beacon(road.t, rows)
        links = net.exchange(road.t, np.arange(12), road.positions(), rng, payload=payload)
        scheme.round(road.t, rows, links, places)
        held.append(scheme.store.held.max())
        sizes.append(scheme.store.nbytes)
    assert max(held) <= k.max_entries
    assert max(held[600:]) > 0.8 * k.max_entries  # the limit is reached and holds
    assert max(sizes[600:]) <= 1.05 * max(sizes[300:600])  # memory levels off


def test_fused_cells_cover_the_truth_with_their_95_percent_intervals():
    """Over five seeds, the truth lies within θ̂ ± 1.96·sd for 95 % of the known cells (a
    binomial 99.9 % band around it), whether the cell is dry or icy."""
    inside, total = 0, 0
    for seed in range(5):
        road = Ring(n=30, seed=20 + seed, edges=8, informative=0.3)
        k = constants(model_sd=0.0)  # the ring's data have no model error
        run = Run(MapScheme(k), road, radio("range", ideal=False), seed=seed)
        for _ in range(100):
            run.step()
        union, _ = run.scheme.store.union()
        fused = fuse(union, road.t, k.model)
        known = fused.information > k.min_information
        truth = theta_at(cell_edge(fused.cell) * EDGE_M + cell_bin(fused.cell) * CELL_M)
        z = np.abs(fused.theta - truth)[known] / fused.sd[known]
        inside += int(np.count_nonzero(z <= 1.96))
        total += int(known.sum())
    assert total > 500
    band = 3.3 * math.sqrt(0.95 * 0.05 / total)
    assert abs(inside / total - 0.95) <= band


def late_cells(after: float, changed: str, seed: int) -> tuple[int, list]:
    """At T the whole ring freezes (θ = `after` = 9) or thaws (1): (the `changed` cells, dry
    or icy before T, that two vehicles entered and left after T; those of them the union map
    shows changed later than the bound of the test below)."""
    event_s, k = 15.0, constants()
    road = Ring(n=16, seed=seed, edges=4, lanes=1, informative=0.6, event=(event_s, after),
                noise_sd=1.0)  # fmt: skip
    run = Run(MapScheme(k), road, radio())
    middle = np.arange(0.0, road.length, CELL_M) + CELL_M / 2  # of every cell of the ring
    icy = (middle >= ICE[0]) & (middle < ICE[1])
    edge = (middle // EDGE_M).astype(np.int64)
    cells = pack(edge, (middle - edge * EDGE_M) // CELL_M, np.zeros_like(edge))
    cells = cells[icy if changed == "icy" else ~icy]
    shows = (lambda theta: theta >= MU_S / (0.3 * 1.3)) if changed == "dry" else (
        lambda theta: theta <= MU_S / 0.5)  # fmt: skip
    entered, exits, learned = {}, {c: [] for c in cells}, {}
    before = road.cells()
    while road.t < event_s + 40.0:
        run.step()
        now, t = road.cells(), road.t
        for i in np.flatnonzero(now != before):
            if before[i] in exits and entered.get(i, -1.0) >= event_s:
                exits[before[i]].append(t)  # left a cell it had entered after T
            entered[i] = t
        before = now
        if t > event_s:
            union, _ = run.scheme.store.union()
            fused = fuse(union, t, k.model)
            known = (fused.information > k.min_information) & shows(fused.theta)
            for cell in np.intersect1d(fused.cell[known], cells):
                learned.setdefault(cell, t)
    crossed = [c for c in cells if len(exits[c]) >= 2]
    assert len(crossed) >= 0.9 * len(cells)
    bound = {c: exits[c][1] + k.carry_period_s + DT for c in crossed}
    return len(crossed), [(c, learned.get(c), bound[c]) for c in crossed
                          if learned.get(c, math.inf) > bound[c]]  # fmt: skip


@pytest.mark.parametrize(("after", "changed"), [(9.0, "dry"), (1.0, "icy")], ids=["freeze", "thaw"])
def test_a_changed_cell_is_learned_once_two_vehicles_have_crossed_it_since(after, changed):
    """model.md §12, changes of the road, over six seeds: at T the whole ring freezes or thaws.
    Every vehicle hears every other (ideal radio) and has driven the ring before T, so a
    crossing after T claims the change and the second claim supersedes the cell's older
    entries: the map shows the change (frozen: μ̂ ≤ 0.39, what warns; thawed: μ̂ ≥ 0.5) once
    the second vehicle that entered the cell after T has left it, plus the carry period in which
    its claim travels — for at least 19 of 20 cells (a vehicle whose visit straddles T claims
    too, and its mixed entry stays until a later claim). The data are noisy (σ = 1), so an entry
    of either surface weighs about as much as one of the other: the map's mixture of old and new
    entries inflates its fused sd, which hid the second claim in 45 of 60 thawed cells when the
    claim test used that sd (model.md §12)."""
    crossed, late = 0, []
    for seed in range(1, 7):
        count, late_here = late_cells(after, changed, seed)
        crossed += count
        late += late_here
    assert crossed >= 50
    assert len(late) <= crossed / 20, late


def test_a_vehicle_corroborates_a_claim_only_when_it_cannot_test_it_and_its_data_agree():
    """model.md §12, changes of the road: another source's claim of a change of a vehicle's
    cell, agreeing with the vehicle's own data there, makes it claim too only when it holds no
    entry of the cell from before the claim (it cannot test the change) or when its data
    disagree with those old entries, though not with its whole map; with old entries that agree
    with its data it claims nothing."""
    road = Ring(n=16, seed=5, edges=4, informative=0.8)
    run = Run(MapScheme(constants()), road, radio())
    for _ in range(80):
        run.step()
    scheme, rows, store = run.scheme, run.rows, run.scheme.store
    _, omega_own = entry_weights(rows.a, rows.b, rows.kappa, rows.n, scheme.k.model)
    checked = 0
    for i in np.flatnonzero((rows.n > 0) & (omega_own > 0) & ~rows.claim):
        slot, cell = rows.slot[i], rows.cell[i]
        held = store.held_by(slot)
        old = np.flatnonzero((held.cell == cell) & (held.start < rows.start[i]))
        column = store.columns(np.array([cell]))
        told = store.claim_evidence(np.array([slot]), column, rows.holder[[i]], road.t)[1][0] > 0
        if not len(old) or told or scheme._claims(rows)[i]:
            continue  # (told: it holds a claim of the cell already)
        checked += 1
        truth = theta_at(np.array([road.x[i]]))[0]
        receivers = bits.sets(np.zeros(1, dtype=np.int64), np.array([slot]), 1, store.width)
        claim = entries(cell=[cell], source=[1000 + checked], start=[rows.start[i]], a=[5.0],
                        b=[5.0 * truth], kappa=[1e-3], n=[100], first=[rows.start[i]],
                        last=[road.t], claim=[True])  # fmt: skip
        store.receive(claim, np.array([10**9 + 2 * checked]), receivers, road.t)
        assert not scheme._claims(rows)[i]  # its old entries agree with its data
        mine = np.flatnonzero(bits.column(store.holders, np.array([slot]))[:, 0])
        older = mine[(store.entries.cell[mine] == cell)
                     & (store.entries.start[mine] < rows.start[i])]  # fmt: skip
        store.forget(older, np.full(len(older), slot))
        assert scheme._claims(rows)[i]  # it holds none: it cannot test the claim
        start = rows.start[i] - 1.0  # an old entry of the other surface, of little information
        stale = claim._replace(source=np.array([2000 + checked]), start=np.array([start]),
                               a=np.array([5e-4]), b=np.array([5e-4 * (10.0 - truth)]),
                               first=np.array([start]), last=np.array([start + 0.5]),
                               claim=np.array([False]))  # fmt: skip
        store.receive(stale, np.array([10**9 + 2 * checked + 1]), receivers, road.t)
        assert not scheme._cell_views(rows).disagrees[i]  # its data still agree with its whole map
        assert scheme._claims(rows)[i]  # but not with its old entry
    assert checked >= 3


@pytest.mark.parametrize("quiet_after", [False, True])
def test_a_change_alarm_restarts_the_open_visit_and_its_last_version_replaces_the_sent_ones(
    quiet_after,
):
    """model.md §12, changes of the road: vehicle 0 enters a cell with a block of great
    information and a wrong θ (the transient onto a new surface), and its estimator alarms three
    steps later. Its entry of the visit then holds only the data from the alarm on, its n
    counts every sample, and the other vehicles end with that version instead of the transient
    one it sent before the alarm, also when after the alarm it gathers less than
    map.min_information (`quiet_after`)."""
    road = Ring(n=40, seed=3, edges=4, informative=1.0)
    run = Run(MapScheme(constants()), road, radio())
    for _ in range(150):  # the vehicles' maps know the cells of the ring
        run.step()
    visit = {"cell": None, "steps": 0, "a": 0.0, "b": 0.0, "n": 0, "done": False}

    def tamper(own, cell):
        if visit["done"]:
            return own
        if visit["cell"] is None and cell[0] != run.last_cell[0]:
            visit["cell"] = cell[0]  # vehicle 0 enters a new cell: the transient block
        if visit["cell"] is None:
            return own
        if cell[0] != visit["cell"]:
            visit["done"] = True
            return own
        a, b, n, alarm = own.a.copy(), own.b.copy(), own.n.copy(), own.alarm.copy()
        k = visit["steps"]
        if k == 0:
            a[0] = visit["transient"] = 1e3 * own.a[0]
            b[0] = 5.0 * a[0]  # θ = 5: far from the ring's θ = 1 or 9
        elif k == 3:
            alarm[0] = True
            if quiet_after:
                a[0], b[0] = 1e-4, 1e-4 * theta_at(road.x[:1])[0]
        elif k > 3 and quiet_after:
            a[0] = b[0] = n[0] = 0
        if k >= 3:
            visit["a"], visit["b"] = visit["a"] + a[0], visit["b"] + b[0]
        visit["n"] += n[0]
        visit["steps"] += 1
        return own._replace(a=a, b=b, n=n, alarm=alarm)

    sent_before_alarm = []
    while not visit["done"]:
        run.step(tamper=tamper)
        sender, versions, _ = run.scheme.sent()
        if visit["steps"] <= 3:
            sent_before_alarm += [take(versions, (sender == 0) & (versions.cell == visit["cell"]))]
    for _ in range(3):  # the finished visit's last version goes out and arrives
        run.step()
    transient = concat(sent_before_alarm)
    assert len(transient.a) and transient.a.min() >= visit["transient"]  # it was sent
    assert transient.claim.all()  # claiming a change
    store, rows = run.scheme.store, run.rows
    for i in range(len(road.x)):
        held = store.held_by(rows.slot[i])
        mine = held.cell == visit["cell"]
        mine &= held.source == rows.holder[0]
        assert np.count_nonzero(mine) == 1, i  # the visit's one entry, in every map
        assert held.n[mine][0] == visit["n"]
        assert held.a[mine][0] == pytest.approx(visit["a"], rel=1e-12)
        assert held.b[mine][0] == pytest.approx(visit["b"], rel=1e-12)
        assert not held.claim[mine][0]  # the data from the alarm on agree with the map


def cell_views_in_numpy(sums, weighing, row, rows, decay, t_ref, constants):
    """The reference of MapScheme._cell_views: entries.entry_weights and entries.pooled over
    the fleet, the map's sums gathered as Store.cell_sums gives them."""
    known_row = row >= 0
    sums = np.where(known_row[:, None], sums[np.where(known_row, row, 0), :4], 0.0)
    weighing = np.where(known_row, weighing[np.where(known_row, row, 0)], 0).astype(np.int64)
    theta_map, sd_map = pooled(*(decay * sums[:, 1:4].T), weighing)
    with np.errstate(divide="ignore"):
        var_map_entries = 1.0 / (decay * sums[:, 1])
    model = constants.model
    theta_own, omega_own = entry_weights(rows["a"], rows["b"], rows["kappa"], rows["n"], model)
    visiting = (rows["n"] > 0) & (omega_own > 0)
    last = np.where(visiting, rows["last"], 0.0)
    w = np.where(visiting, c_exp2((last - t_ref) / model.half_life_s), 0.0)
    sums += (w * np.stack([rows["a"], omega_own, omega_own * theta_own,
                           omega_own * theta_own**2])).T  # fmt: skip
    theta, sd = pooled(*(decay * sums[:, 1:4].T), weighing + visiting)
    known = (decay * sums[:, 0] > constants.min_information) & np.isfinite(theta)
    with np.errstate(divide="ignore", invalid="ignore"):
        var_own = 1.0 / omega_own
        apart = (theta_own - theta_map) ** 2 > constants.change_z**2 * (var_own + var_map_entries)
    finite = (
        np.isfinite(theta_own) & np.isfinite(theta_map) & np.isfinite(var_own + var_map_entries)
    )
    disagrees = visiting & apart & finite
    return theta_map, sd_map, theta, sd, known, visiting, theta_own, var_own, disagrees


@pytest.mark.parametrize("seed", range(5))
def test_the_compiled_cell_views_are_their_numpy_expression(seed):
    """Bit for bit, on fleets with cells held and not (row −1), visits with no samples, no or
    implausible information (κ < 0, more than n samples can give, θ far outside [θ1, θ2]),
    cells of one or many weighing entries, and a map on either side of the visit."""
    rng = np.random.default_rng(seed)
    c = MapConstants(trim_sources=0)
    m, table = 400, 60
    sums = np.column_stack([rng.uniform(0, 50, table), rng.uniform(0, 40, table)])
    theta_cells = rng.uniform(0.8, 12, table)
    sums = np.column_stack([sums, sums[:, 1] * theta_cells,
                            sums[:, 1] * theta_cells**2 * rng.uniform(1, 1.2, table)])  # fmt: skip
    sums[rng.random(table) < 0.1, 1:] = 0.0  # cells whose entries do not weigh
    weighing = rng.integers(0, 8, table).astype(float)
    row = np.where(rng.random(m) < 0.2, -1, rng.integers(0, table, m))
    a = np.where(rng.random(m) < 0.15, 0.0, rng.uniform(0, 30, m))
    n = np.where(rng.random(m) < 0.1, 0, rng.integers(1, 400, m))
    kappa = np.where(rng.random(m) < 0.05, -1.0, rng.uniform(0, 2, m))
    a[rng.random(m) < 0.05] = 1e9  # beyond what n samples can give
    theta_visit = np.where(rng.random(m) < 0.05, 80.0, rng.uniform(0.8, 12, m))
    rows = {"a": a, "b": a * theta_visit, "kappa": kappa, "n": n,
            "last": rng.uniform(0, 300, m)}  # fmt: skip
    decay, t_ref = 2.0 ** -rng.uniform(0, 1), float(rng.uniform(0, 200))
    got = _views_of_cells(
        sums, weighing, row, a, rows["b"], kappa, n, rows["last"], decay, t_ref,
        c.half_life_s, c.theta_min, c.theta_max, c.model_sd, c.min_information, c.change_z**2,
    )  # fmt: skip
    want = cell_views_in_numpy(sums, weighing, row, rows, decay, t_ref, c)
    for name, g, w in zip(CellViews._fields, got, want, strict=True):
        np.testing.assert_array_equal(g, w, err_msg=name)  # NaN where NaN, else the same bits
    assert 0 < want[8].sum() < m and 0 < want[5].sum() < m  # both sides of every branch
