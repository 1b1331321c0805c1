"""The fleet's maps as one store (coopest/mapping/store.py) against one map per holder kept
with the reference merge: same maps after any deliveries (claims of changes included), same
fusion sums (plain, and robust with trimming: model.md §15), bounded size."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coopest.mapping import bits
from coopest.mapping.entries import (
    Entries,
    FusionModel,
    concat,
    current,
    entries,
    entry_weights,
    fuse,
    merge,
    no_entries,
    pooled,
    take,
)
from coopest.mapping.store import Store
from tests.unit.test_mapping_entries import (
    POOL,
    ROBUST_POOL,
    assert_same,
    newest_claims,
    version,
)

HALF_LIFE_S = 60.0
MODEL = FusionModel(half_life_s=HALF_LIFE_S)
SLOTS = 70  # more than one 64-bit word of holders
ROWS = 4  # a tiny store: growing, compaction and index rebuilds happen all the time


def versions_of_pool(pool: list[dict] = POOL) -> tuple[Entries, np.ndarray]:
    """Every prefix version of every pool visit, each with its own vid."""
    parts = [version(v, k) for v in pool for k in range(1, len(v["phi"]) + 1)]
    return concat(parts), np.arange(len(parts))


VERSIONS, VIDS = versions_of_pool()
ROBUST_VERSIONS, ROBUST_VIDS = versions_of_pool(ROBUST_POOL)


def receivers_of(slots_per_version: list[list[int]], width: int) -> np.ndarray:
    out = np.zeros((len(slots_per_version), width), dtype=np.uint64)
    for i, slots in enumerate(slots_per_version):
        bits.set_bits(out, np.full(len(slots), i), np.array(slots, dtype=np.int64))
    return out


def by_key(e: Entries) -> Entries:
    return merge(e, no_entries())  # the reference's key order


def check_against(
    store: Store,
    reference: dict[int, Entries],
    t: float,
    model: FusionModel = MODEL,
    slots: list[int] | None = None,
    whole: bool = False,
) -> None:
    """Every holder's map equals the current entries of what it was delivered (its reference
    map), and the store's per-(holder, cell) sums give that map's fusion: of the holders
    `slots` (default all), read pair by pair (`cell_sums`, which computes only the pairs read)
    or, `whole`, from the whole array (`fused`, which computes every pair left waiting)."""
    decay = store.decay_factor(t)
    empty = np.setdiff1d(np.arange(SLOTS), list(reference))
    assert not store.held[empty].any() and not bits.column(store.holders, empty).any()
    for slot in reference if slots is None else slots:
        held = current(reference[slot], model.claims_needed)
        assert_same(by_key(store.held_by(slot)), by_key(held))
        assert store.held[slot] == len(held.cell)
        fused = fuse(held, t, model)
        columns = store.columns(fused.cell)
        if whole:
            sums, weighing = (a[slot, columns] for a in store.fused())
        else:
            sums, weighing = store.cell_sums(np.full(len(fused.cell), slot), columns)
        np.testing.assert_allclose(decay * sums[:, 0], fused.information, rtol=1e-9)
        theta, sd = pooled(*(decay * sums[:, 1:4].T), weighing)
        np.testing.assert_allclose(theta, fused.theta, rtol=1e-9)
        np.testing.assert_allclose(sd, fused.sd, rtol=1e-6)
        check_claim_evidence(store, held, slot, t, model)


def check_claim_evidence(store: Store, held: Entries, slot: int, t: float, model) -> None:
    """`claim_evidence` of one holder (its source id is its slot: the pools' sources 0 … 5
    are holders too, so its own claims are met) in each cell, by enumeration of its map: the
    newest of the claims of its F + 1 newest claiming sources that is another source's, that
    entry's θ and ω, and the fusion of its entries from visits begun before it."""
    theta, omega = entry_weights(held.a, held.b, held.kappa, held.n, model)
    decay = 2.0 ** (-(t - held.last) / model.half_life_s)
    cells = np.unique(held.cell)
    got = store.claim_evidence(np.full(len(cells), slot), store.columns(cells),
                               np.full(len(cells), slot), t)  # fmt: skip
    for i, cell in enumerate(cells):
        newest = newest_claims(held, cell)
        kept = sorted(newest.items(), key=lambda sc: -sc[1])[: model.claims_needed - 1]
        others = [start for source, start in kept if source != slot]
        if not others:
            assert np.isnan(got[0][i]) and got[1][i] == 0 and got[3][i] == 0
            continue
        k = np.flatnonzero((held.cell == cell) & (held.start == others[0]) & held.claim)
        assert len(k) == 1
        assert got[0][i] == theta[k[0]] and got[1][i] == omega[k[0]]
        before = (held.cell == cell) & (held.start < others[0])
        w = np.sum(decay[before] * omega[before])
        np.testing.assert_allclose(got[3][i], w, rtol=1e-9, atol=1e-300)
        if w > 0:
            np.testing.assert_allclose(
                got[2][i], np.sum(decay[before] * omega[before] * theta[before]) / w, rtol=1e-9
            )


deliveries = st.lists(
    st.lists(
        st.tuples(st.integers(0, len(VIDS) - 1), st.lists(st.integers(0, SLOTS - 1), max_size=8)),
        min_size=1,
        max_size=6,
        unique_by=lambda d: d[0],
    ),
    min_size=1,
    max_size=6,
)


def deliver_and_check(rounds, model: FusionModel, versions: Entries, vids: np.ndarray) -> Store:
    store = Store(model, slots=SLOTS, rows=ROWS)
    reference: dict[int, Entries] = {}
    for t, delivered in enumerate(rounds):
        index = np.array([v % len(vids) for v, _ in delivered])
        store.receive(
            take(versions, index), vids[index], receivers_of([s for _, s in delivered], store.width)
        )
        for v, slots in zip(index, (s for _, s in delivered), strict=True):
            for slot in set(slots):
                reference[slot] = merge(reference.get(slot, no_entries()), take(versions, [v]))
        # half the holders are read each round (the others' pairs wait, changing again), and
        # every third round the whole array is read
        read = [slot for slot in reference if (slot + t) % 2 == 0]
        check_against(store, reference, float(t), model, read, whole=t % 3 == 2)
    check_against(store, reference, float(len(rounds) - 1), model)
    return store


@settings(max_examples=60)
@given(deliveries)
def test_deliveries_give_every_holder_the_merge_of_what_it_received(rounds):
    store = deliver_and_check(rounds, MODEL, VERSIONS, VIDS)
    # one row per version: every vid once
    assert len(np.unique(store.vid)) == store.size
    assert len(store.live()) == len(store)


robust_deliveries = st.lists(
    st.lists(
        st.tuples(st.integers(0, len(ROBUST_VIDS) - 1),
                  st.lists(st.integers(0, SLOTS - 1), max_size=8)),
        min_size=1,
        max_size=30,
        unique_by=lambda d: d[0],
    ),
    min_size=1,
    max_size=6,
)  # fmt: skip


@pytest.mark.parametrize("trim", [1, 2])
@settings(max_examples=40, deadline=None)  # the first example compiles the kernels
@given(rounds=robust_deliveries)
def test_with_trimming_every_holder_fuses_its_map_robustly(trim, rounds):
    """The robust sums the store keeps up to date against the reference's robust fusion of
    each holder's map, claims needing F + 2 sources."""
    deliver_and_check(rounds, FusionModel(half_life_s=HALF_LIFE_S, trim_sources=trim),
                      ROBUST_VERSIONS, ROBUST_VIDS)  # fmt: skip


def test_forgetting_dropping_and_leaving():
    store = Store(MODEL, slots=SLOTS, rows=ROWS)
    finals = np.array([np.flatnonzero(VERSIONS.start == v["start"])[-1] for v in POOL])
    everyone = [list(range(SLOTS))] * len(finals)
    store.receive(take(VERSIONS, finals), VIDS[finals], receivers_of(everyone, store.width))
    reference = {slot: merge(take(VERSIONS, finals)) for slot in range(SLOTS)}
    check_against(store, reference, 1.0)
    first, second = store.vid[0], store.vid[1]
    store.forget(np.array([0, 0, 1]), np.array([3, 65, 3]))  # slots 3 and 65 drop rows
    for slot, vids in ((3, [first, second]), (65, [first])):
        reference[slot] = merge(take(VERSIONS, finals[~np.isin(VIDS[finals], vids)]))
    check_against(store, reference, 1.0)
    live = store.live()
    oldest = live[np.argmin(store.entries.last[live])]
    gone = store.column_of("key")[oldest]
    store.drop(np.array([oldest]))
    for slot in reference:
        held = reference[slot]
        key = (held.source.astype(np.int64) << 32) | np.rint(held.start * 1000).astype(np.int64)
        reference[slot] = take(held, key != gone)
    check_against(store, reference, 1.0)
    store.free(np.array([5, 66]))
    reference[5] = reference[66] = no_entries()
    check_against(store, reference, 1.0)
    store.free(np.arange(SLOTS))
    assert len(store) == 0 and not store.sums.any() and not store.held.any()


def test_pruning_keeps_the_newest_entries_of_a_holder_over_the_limit():
    store = Store(MODEL, slots=SLOTS, rows=ROWS)
    finals = np.array([np.flatnonzero(VERSIONS.start == v["start"])[-1] for v in POOL])
    store.receive(take(VERSIONS, finals), VIDS[finals], receivers_of([[1, 2]] * 10, store.width))
    store.receive(
        take(VERSIONS, finals[:4]), VIDS[finals[:4]], receivers_of([[7]] * 4, store.width)
    )
    store.prune(max_entries=5, keep=3)
    assert store.held[1] == store.held[2] == 3
    assert store.held[7] == 4  # not over the limit: untouched
    newest = np.sort(VERSIONS.last[finals])[-3:]
    np.testing.assert_array_equal(np.sort(store.held_by(1).last), newest)
    store.receive(take(VERSIONS, finals), VIDS[finals], receivers_of([[2]] * 10, store.width))
    store.prune(max_entries=5, keep=2, early=3)  # holder 2 is over: 7 (4 > 3) goes too
    assert store.held[2] == store.held[7] == 2 and store.held[1] == 3


def test_the_union_is_the_merge_of_every_map():
    store = Store(MODEL, slots=SLOTS, rows=ROWS)
    rng = np.random.default_rng(4)
    reference: dict[int, Entries] = {}
    for _ in range(20):
        index = rng.choice(len(VIDS), 5, replace=False)
        slots = [list(rng.choice(SLOTS, 3)) for _ in index]
        store.receive(take(VERSIONS, index), VIDS[index], receivers_of(slots, store.width))
        for v, ss in zip(index, slots, strict=True):
            for s in ss:
                reference[s] = merge(reference.get(s, no_entries()), take(VERSIONS, [v]))
    union, rows = store.union()
    assert_same(by_key(union), merge(*reference.values()))
    assert_same(take(store.entries, rows), union)


def test_sums_survive_rebasing_and_forgetting_to_exactly_zero():
    store = Store(FusionModel(half_life_s=1.0), slots=4)  # t_ref must move during the run
    e = entries(cell=[7], source=[1], start=[0.0], a=[2.0], b=[6.0], kappa=[1.0], n=[5],
                first=[0.1], last=[0.5])  # fmt: skip
    store.receive(e, np.array([0]), receivers_of([[0, 1]], store.width))
    store.rebase(1000.0)
    assert store.t_ref == 1000.0
    sums, _ = store.cell_sums(np.array([0]), store.columns(np.array([7])))
    assert sums[0, 2] / sums[0, 1] == pytest.approx(3.0, rel=1e-12)
    later = e._replace(start=np.array([999.0]), last=np.array([999.5]), first=np.array([999.1]))
    store.receive(later, np.array([1]), receivers_of([[0]], store.width))
    information = store.cell_sums(np.array([0]), store.columns(np.array([7])))[0][0, 0]
    assert store.decay_factor(1000.0) * information == pytest.approx(2.0 * 2**-0.5, rel=1e-12)
    store.forget(np.array([0, 1]), np.array([0, 0]))
    assert not store.sums[0].any() and store.held[0] == 0


def test_two_claims_make_a_holder_forget_the_cell_before_them_and_refuse_it_later():
    """Dry entries, then two sources claim ice: the holder keeps only what ended after the
    older claim, refuses a dry entry of before it that arrives late, and keeps a later one."""
    store = Store(MODEL, slots=4)
    dry = [(s, 10.0 * s) for s in range(4)]  # (source, start)
    old = entries(cell=[7] * 4, source=[s for s, _ in dry], start=[t for _, t in dry],
                  a=[50.0] * 4, b=[50.0] * 4, kappa=[1.0] * 4, n=[100] * 4,
                  first=[t + 0.1 for _, t in dry], last=[t + 1.0 for _, t in dry])  # fmt: skip
    store.receive(take(old, [0, 1, 2]), np.arange(3), receivers_of([[0]] * 3, store.width))
    ice = entries(cell=[7, 7], source=[5, 6], start=[35.0, 38.0], a=[5.0, 5.0], b=[45.0, 45.0],
                  kappa=[1.0, 1.0], n=[100, 100], first=[35.1, 38.1], last=[36.0, 39.0],
                  claim=[True, True])  # fmt: skip
    store.receive(take(ice, [0]), np.array([10]), receivers_of([[0]], store.width))
    assert store.held[0] == 4  # one claim changes nothing
    store.receive(take(ice, [1]), np.array([11]), receivers_of([[0]], store.width))
    assert store.since_of(np.array([0]), store.columns(np.array([7])))[0] == 35.0
    np.testing.assert_array_equal(np.sort(store.held_by(0).source), [5, 6])
    store.receive(take(old, [3]), np.array([3]), receivers_of([[0]], store.width))
    np.testing.assert_array_equal(np.sort(store.held_by(0).source), [5, 6])  # ended at 31 s
    late = take(old, [3])._replace(start=np.array([40.0]), first=np.array([40.1]),
                                   last=np.array([41.0]))  # fmt: skip
    store.receive(late, np.array([4]), receivers_of([[0]], store.width))
    np.testing.assert_array_equal(np.sort(store.held_by(0).source), [3, 5, 6])


def test_superseded_and_forgotten_versions_are_compacted_away():
    """Every prefix of every visit delivered in turn to the same holders: the older versions
    lose all their holders, and the store compacts them away while the maps stay right."""
    store = Store(MODEL, slots=SLOTS, rows=ROWS)
    everyone = list(range(0, SLOTS, 3))
    reference: dict[int, Entries] = {}
    longest = max(len(v["phi"]) for v in POOL)
    for k in range(1, longest + 1):
        index = np.flatnonzero(VERSIONS.n == k)
        store.receive(
            take(VERSIONS, index), VIDS[index], receivers_of([everyone] * len(index), store.width)
        )
        for slot in everyone:
            reference[slot] = merge(reference.get(slot, no_entries()), take(VERSIONS, index))
        check_against(store, reference, float(k))
        assert store.size <= 2 * len(store) + ROWS + len(index)  # tombstones do not pile up
    assert len(store) == len(current(reference[everyone[0]]).cell) < len(POOL)  # 2 claims
    store.free(np.array(everyone))
    assert len(store) == 0
    index = np.flatnonzero(VERSIONS.n == 1)
    store.receive(take(VERSIONS, index), VIDS[index], receivers_of([[1]] * len(index), store.width))
    reference = {1: merge(take(VERSIONS, index))}
    check_against(store, reference, 1.0)
    assert store.size == len(index)  # the old rows are gone
    assert len(store) == len(current(reference[1]).cell)


@settings(max_examples=60)
@given(
    st.lists(st.lists(st.integers(0, SLOTS - 1), max_size=SLOTS), max_size=30),
    st.lists(st.integers(-1, 4), min_size=2 * 64, max_size=2 * 64),
)
def test_each_slot_takes_its_first_memberships_up_to_its_limit(rows, limits):
    """bits.first_members (the beacon's choice of what to forward) against a walk set by set."""
    words = receivers_of(rows, width=2)
    limit = np.array(limits, dtype=np.int64)
    expected, left = [], limit.copy()
    for row, members in enumerate(rows):
        for slot in sorted(set(members)):
            if left[slot] > 0:
                expected.append((row, slot))
                left[slot] -= 1
    at, slot = bits.first_members(words, limit)
    assert list(zip(at.tolist(), slot.tolist(), strict=True)) == expected
    assert np.array_equal(limit, left)


@settings(max_examples=60)
@given(
    st.lists(st.tuples(st.integers(0, 2**64 - 1), st.integers(0, 2**64 - 1)), min_size=1),
    st.lists(st.integers(0, 2**64 - 1), min_size=2, max_size=2),
    st.data(),
)
def test_the_compiled_set_operations_are_their_numpy_expressions(rows, mask, data):
    """bits.missing, bits.unions, bits.set_bits (and sets), bits.meeting and bits.remove (the
    beacon's offers, the receivers of each version delivered, who heard a beacon, the rows a
    leaving vehicle held, store-carry-forward) against the numpy expressions they replace, on
    repeated and unordered row indices."""
    words = np.array(rows, dtype=np.uint64)
    minus = words[::-1].copy()
    index = np.array(data.draw(st.lists(st.integers(0, len(rows) - 1))), dtype=np.int64)
    offers = words[index] & ~minus[index]
    kept, sets = bits.missing(words, minus, index)
    assert np.array_equal(kept, index[offers.any(axis=1)])
    assert np.array_equal(sets, offers[offers.any(axis=1)])
    if len(index):
        starts = np.unique(data.draw(st.lists(st.integers(0, len(index) - 1)))).astype(np.int64)
        starts = np.union1d([0], starts)
        expected_unions = np.bitwise_or.reduceat(words[index], starts)
        assert np.array_equal(bits.unions(words, index, starts), expected_unions)
    slots = np.array(data.draw(st.lists(st.integers(0, 2 * 64 - 1), min_size=len(index),
                                        max_size=len(index))), dtype=np.int64)  # fmt: skip
    expected_bits = words.copy()
    np.bitwise_or.at(
        expected_bits, (index, slots // 64), np.uint64(1) << (slots % 64).astype(np.uint64)
    )
    got = words.copy()
    bits.set_bits(got, index, slots)
    assert np.array_equal(got, expected_bits)
    built = bits.sets(index, slots, len(rows), 2)
    assert np.array_equal(built | words, expected_bits)
    mask = np.array(mask, dtype=np.uint64)
    assert np.array_equal(bits.meeting(words, mask), np.flatnonzero((words & mask).any(axis=1)))
    expected = words.copy()
    expected[index] &= ~mask
    bits.remove(words, index, mask)
    assert np.array_equal(words, expected)
