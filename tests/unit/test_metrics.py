"""The summary's counting rules (coopest/metrics.py, docs/results.md) against brute force."""

import math

import numpy as np
import pytest

from coopest.metrics import (
    CONFLICT_DRAC_MPS2,
    CONFLICT_TTC_S,
    _quantile_of_counts,
    conflict_counts,
    counted_in,
)
from coopest.traffic import Conflicts


def random_conflicts(rng: np.random.Generator, n: int) -> Conflicts:
    """n logged conflicts among six vehicles, values on both sides of the thresholds, and each
    encounter logged by both vehicles about half the time (as SUMO's ssm device does when both
    carry it)."""
    names = np.array([f"v{i}" for i in range(6)], dtype=object)
    pairs = rng.choice(6, size=(n, 2), replace=True)
    pairs[:, 1] = (pairs[:, 0] + 1 + pairs[:, 1] % 5) % 6  # never a vehicle with itself
    measure = rng.choice(np.array(["TTC", "DRAC", "PET"], dtype=object), n)
    value = np.where(measure == "DRAC", rng.uniform(1, 6, n), rng.uniform(0.2, 3, n))
    t = np.round(rng.uniform(0, 100, n), 1)
    both = rng.random(n) < 0.5
    rows = [np.arange(n), np.flatnonzero(both)]
    take = np.concatenate(rows)
    vehicle = np.concatenate([names[pairs[:, 0]], names[pairs[both, 1]]])
    foe = np.concatenate([names[pairs[:, 1]], names[pairs[both, 0]]])
    text = np.full(len(take), "", dtype=object)
    return Conflicts(
        t[take], vehicle, foe, measure[take], value[take], text, text,
        np.zeros(len(take)), np.zeros(len(take)),
    )  # fmt: skip


@pytest.mark.parametrize("seed", range(5))
def test_conflicts_are_distinct_encounters_beyond_the_thresholds(seed):
    """conflicts_ttc / conflicts_drac: encounters (the pair, unordered, and the time of the
    extreme) with TTC < 1.5 s / DRAC > 3.4 m/s², each once however many vehicles logged it; NaN
    for a measure that was not logged (model.md §13)."""
    rng = np.random.default_rng(seed)
    c = random_conflicts(rng, 80)
    expected = {}
    for key, measure, beyond in (
        ("conflicts_ttc", "TTC", lambda v: v < 1.5),
        ("conflicts_drac", "DRAC", lambda v: v > 3.4),
    ):
        seen = set()
        for t, a, b, m, v in zip(c.t, c.vehicle, c.foe, c.measure, c.value, strict=True):
            if m == measure and beyond(v):
                seen.add((frozenset((a, b)), t))
        expected[key] = len(seen)
    assert (CONFLICT_TTC_S, CONFLICT_DRAC_MPS2) == (1.5, 3.4)
    assert conflict_counts(c, ("TTC", "DRAC", "PET")) == expected
    assert 0 < expected["conflicts_ttc"] < np.sum(c.measure == "TTC")  # both sides, repeats
    only_ttc = conflict_counts(c, ("TTC",))
    assert only_ttc["conflicts_ttc"] == expected["conflicts_ttc"]
    assert math.isnan(only_ttc["conflicts_drac"])
    none = conflict_counts(Conflicts.empty(), ("TTC", "DRAC"))
    assert none == {"conflicts_ttc": 0, "conflicts_drac": 0}
    # SUMO writes its measures rounded (2 decimals by default): values exactly at the
    # thresholds occur, and are not beyond them
    text = np.array(["a", "b"], dtype=object)
    at = Conflicts(
        np.array([1.0, 2.0]), text, text[::-1], np.array(["TTC", "DRAC"], dtype=object),
        np.array([1.5, 3.4]), text, text, np.zeros(2), np.zeros(2),
    )  # fmt: skip
    assert conflict_counts(at, ("TTC", "DRAC")) == {"conflicts_ttc": 0, "conflicts_drac": 0}


@pytest.mark.parametrize("seed", range(5))
def test_the_quantile_of_counts_is_the_inverted_cdf_of_the_values(seed):
    """beacon_bytes_p95: the lowest size whose cumulative share of the beacons reaches 0.95,
    numpy's inverted-CDF quantile of the sizes written out one per beacon."""
    rng = np.random.default_rng(seed)
    counts = rng.integers(0, 5, 300) * (rng.random(300) < 0.3)
    values = np.repeat(np.arange(len(counts)), counts)
    for q in (0.05, 0.5, 0.95, 1.0):
        expected = np.quantile(values, q, method="inverted_cdf")
        assert _quantile_of_counts(counts, q) == expected
    assert math.isnan(_quantile_of_counts(np.zeros(4, dtype=np.int64), 0.95))


@pytest.mark.parametrize("seed", range(3))
def test_counts_added_batch_by_batch_are_the_counts_of_all_values(seed):
    """The beacon sizes of every round counted in as they come, the largest growing over the
    run (a map's beacons fill up), are the bincount of all of them at once."""
    rng = np.random.default_rng(seed)
    batches = [rng.integers(0, 16 + 40 * k, rng.integers(1, 30)) for k in range(12)]
    counts = np.zeros(0, dtype=np.int64)
    for batch in batches:
        counts = counted_in(counts, batch)
    np.testing.assert_array_equal(counts, np.bincount(np.concatenate(batches)))
