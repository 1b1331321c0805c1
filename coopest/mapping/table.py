"""The rows of `map.parquet` (model.md §12): what the fleet knows of each cell at one time.

One row per *known* cell of the union map (every vehicle's entries merged: per key the newest
version anyone holds), with its geometry, the truth beside it, the union's fused estimate, and
how the vehicles' own maps see it: `holders` (vehicles for which the cell is known in their
map) and the median, min and max of their fused μ̂. A vehicle's open visit is not an entry of
its map yet, so it counts here once the visit is finished (or published in a beacon and heard).
Beside the columns, `unfused_cells`: the union's cells with entries that robust fusion leaves
unknown, for want of 2F + 1 sources (model.md §15; the recorder does not write it).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from coopest.mapping.cells import cell_bounds, cell_edge, cell_lane, cell_names
from coopest.mapping.entries import fuse

if TYPE_CHECKING:
    from coopest.mapping.scheme import MapRows, MapScheme

# mu_true(edge index, lane index or cells.MERGED, start_m, end_m) → mean μ_true over each cell
CellTruth = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray]


def map_rows(
    t: float,
    scheme: MapScheme,
    rows: MapRows,
    edge_ids: tuple[str, ...],
    edge_length: np.ndarray,
    mu_true: CellTruth,
) -> dict[str, np.ndarray | list[str]]:
    """The map table's columns at time t [s]: t, cell, edge, lane, start_m, end_m, mu_true,
    holders, mu_median, mu_min, mu_max, mu_union, sd_union, sources, age_s (one element per
    known cell, cells ascending), and the number `unfused_cells` (module docstring).
    `edge_length` [m] is indexed by edge index."""
    k, store = scheme.k, scheme.store
    union, _ = store.union()
    fused = fuse(union, t, k.model)
    known = (fused.information > k.min_information) & np.isfinite(fused.theta)
    cells = fused.cell[known]
    theta = np.clip(fused.theta[known], k.theta_min, k.theta_max)
    sums = store.fused()[0][np.ix_(rows.slot, store.columns(cells))]  # (vehicle, cell, STATS)
    w = sums[..., 1]
    holds = (store.decay_factor(t) * sums[..., 0] > k.min_information) & (w > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        theta_held = np.clip(sums[..., 2] / w, k.theta_min, k.theta_max)
    mu_held = np.where(holds, k.mu_s / theta_held, np.nan)
    holders = holds.sum(axis=0)
    some = holders > 0
    quantile = np.full((3, len(cells)), np.nan)
    if some.any():  # (with no connected vehicle there are no rows to sort)
        quantile[:, some] = median_min_max(mu_held[:, some])
    edge, lane = cell_edge(cells), cell_lane(cells)
    start, end = cell_bounds(cells, k.cell_length_m, edge_length)
    return {
        "t": np.full(len(cells), float(t)),
        "cell": cell_names(cells, edge_ids),
        "edge": [edge_ids[e] for e in edge],
        "lane": lane,
        "start_m": start,
        "end_m": end,
        "mu_true": np.asarray(mu_true(edge, lane, start, end), dtype=float),
        "holders": holders,
        "mu_median": quantile[0],
        "mu_min": quantile[1],
        "mu_max": quantile[2],
        "mu_union": k.mu_s / theta,
        "sd_union": k.mu_s * fused.sd[known] / theta**2,
        "sources": fused.sources[known],
        "age_s": t - fused.newest[known],
        "unfused_cells": int(np.count_nonzero(~fused.fusable)),
    }


def median_min_max(values: np.ndarray) -> np.ndarray:
    """(3, columns): each column's median, min and max over its non-NaN values (at least one
    per column), as ``np.nanquantile(values, [0.5, 0, 1], axis=0)`` gives them to the last bit
    (its linear method: the two middle values m_lo, m_hi of an even count give
    m_hi − (m_hi − m_lo)·0.5), without its per-column Python loop."""
    ordered = np.sort(values, axis=0)  # NaN last
    count = np.count_nonzero(~np.isnan(values), axis=0)
    column = np.arange(values.shape[1])
    low, high = ordered[(count - 1) // 2, column], ordered[count // 2, column]
    median = np.where(count % 2 == 1, low, high - (high - low) * 0.5)
    return np.stack([median, ordered[0], ordered[count - 1, column]])
