"""The rows of map.parquet (coopest/mapping/table.py) against the maps themselves: the union
merged and fused by the reference functions, the holders counted one vehicle at a time."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coopest.mapping.cells import MERGED, cell_bin, cell_edge, cell_lane
from coopest.mapping.entries import fuse, merge
from coopest.mapping.scheme import MapScheme
from coopest.mapping.table import map_rows, median_min_max
from tests.unit.test_mapping_scheme import CELL_M, EDGE_M, ICE, MU_S, Ring, Run, constants, radio


def mean_mu_true(edge, lane, start, end):
    """The ring's truth averaged over each cell (μ = 0.1 on the ice, 0.9 elsewhere)."""
    x0 = edge * EDGE_M + start
    x1 = edge * EDGE_M + end
    overlap = np.clip(np.minimum(x1, ICE[1]) - np.maximum(x0, ICE[0]), 0.0, None)
    share = overlap / (x1 - x0)
    return share * 0.1 + (1 - share) * 0.9


@pytest.mark.parametrize("by_lane", [True, False])
def test_map_rows_are_the_union_and_the_holders_views(by_lane):
    road = Ring(n=30, seed=11, edges=8, informative=0.3)
    k = constants(by_lane=by_lane)
    run = Run(MapScheme(k), road, radio("range", ideal=False))
    for _ in range(120):
        run.step()
    scheme, rows, t = run.scheme, run.rows, road.t
    edge_ids = tuple(f"r{i}" for i in range(8))
    table = map_rows(t, scheme, rows, edge_ids, np.full(8, EDGE_M), mean_mu_true)
    maps = [scheme.store.held_by(slot) for slot in rows.slot]
    union = fuse(merge(*maps), t, k.model)
    known = union.information > k.min_information
    np.testing.assert_array_equal(np.unique(table["cell"]).size, known.sum())
    assert known.sum() > 20
    cells = union.cell[known]
    theta = np.clip(union.theta[known], k.theta_min, k.theta_max)
    np.testing.assert_allclose(table["mu_union"], MU_S / theta, rtol=1e-9)
    # sd of μ = μs·sd(θ)/θ² (the model error is in each entry's weight: entries.fuse)
    np.testing.assert_allclose(table["sd_union"], MU_S * union.sd[known] / theta**2, rtol=1e-6)
    np.testing.assert_array_equal(table["sources"], union.sources[known])
    np.testing.assert_allclose(table["age_s"], t - union.newest[known])
    for i, cell in enumerate(cells):  # each vehicle's own view of the cell, one at a time
        views = []
        for held in maps:
            f = fuse(held, t, k.model)
            j = np.flatnonzero(f.cell == cell)
            if len(j) and f.information[j[0]] > k.min_information:
                views.append(MU_S / np.clip(f.theta[j[0]], k.theta_min, k.theta_max))
        assert table["holders"][i] == len(views)
        if views:
            assert table["mu_median"][i] == pytest.approx(np.median(views), rel=1e-9)
            assert table["mu_min"][i] == pytest.approx(min(views), rel=1e-9)
            assert table["mu_max"][i] == pytest.approx(max(views), rel=1e-9)
        else:
            assert np.isnan(table["mu_median"][i])
    lane = cell_lane(cells)
    assert (lane == MERGED).all() != by_lane
    parts = zip(cell_edge(cells), lane, cell_bin(cells), strict=True)
    name = [f"r{e}{'' if ln == MERGED else f'_{ln}'}:{b}" for e, ln, b in parts]
    assert table["cell"] == name
    np.testing.assert_allclose(table["end_m"] - table["start_m"], CELL_M)
    on_ice = table["mu_true"] < 0.2
    assert on_ice.any() and (~on_ice).any()
    np.testing.assert_allclose(table["mu_union"][on_ice], 0.1, rtol=0.1)
    assert set(table["t"]) == {t}


@settings(max_examples=80)
@given(
    st.integers(1, 12).flatmap(
        lambda rows: st.lists(
            st.lists(
                st.one_of(st.just(np.nan), st.floats(0.01, 1.5)), min_size=rows, max_size=rows
            ).filter(lambda column: not all(np.isnan(column))),
            min_size=1,
            max_size=6,
        )
    )
)
def test_median_min_max_are_numpys_nanquantile_to_the_last_bit(columns):
    """The table's holders' median, min and max of μ̂ (NaN where a vehicle does not hold the
    cell) equal numpy's nanquantile bit for bit, even and odd counts, repeats included."""
    values = np.array(columns, dtype=float).T
    expected = np.nanquantile(values, [0.5, 0.0, 1.0], axis=0)
    assert np.array_equal(median_min_max(values), expected)
