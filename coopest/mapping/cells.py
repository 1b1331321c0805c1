"""Map cells (model.md §12): (edge, lane, bin = ⌊lane position / cell length⌋).

A cell is one int64, packed so that sorting the ids sorts by edge, then bin, then lane: the
cells of one edge between two bins are one contiguous range of sorted ids, whatever the lanes
(`route_cells`), which is how the cells ahead of a vehicle are found.

    cell = edge · 2⁴⁰ + bin · 2⁸ + (lane + 1)        lane + 1 = 0: the lanes of the edge merged

Junction (internal) lanes are not mapped: a vehicle there, or on no lane, is in NO_CELL.
"""

from __future__ import annotations

import numba
import numpy as np

from coopest.physics.numeric import jitable

NO_CELL = -1
MERGED = -1  # lane index of a cell that merges the lanes of its edge (map.by_lane = false)
_LANE_BITS = 8
_BIN_BITS = 32
_EDGE_SHIFT = _LANE_BITS + _BIN_BITS
_MAX_EDGE = 1 << (63 - _EDGE_SHIFT)


@jitable
def _bin_key(edge, bins):
    """The smallest id of a cell of `edge` in bin `bins`, any lane (arrays or, compiled,
    scalars): the cells of an edge from bin b to bin c are the sorted ids in
    [_bin_key(edge, b), _bin_key(edge, c + 1))."""
    return (edge << _EDGE_SHIFT) | (bins << _LANE_BITS)


@jitable
def _bin_of(cell):
    """The bin of a cell id (arrays or, compiled, scalars)."""
    return (cell >> _LANE_BITS) & ((1 << _BIN_BITS) - 1)


def cell_ids(
    edge: np.ndarray,
    lane: np.ndarray,
    pos: np.ndarray,
    internal: np.ndarray,
    cell_length_m: float,
    by_lane: bool,
) -> np.ndarray:
    """The cell of each vehicle at edge index `edge`, lane index `lane`, lane position `pos`
    [m]; NO_CELL where `internal` (a junction lane) or the edge is < 0 (no lane)."""
    edge = np.asarray(edge, dtype=np.int64)
    mapped = ~np.asarray(internal, dtype=bool) & (edge >= 0)
    bins = np.floor_divide(np.maximum(np.asarray(pos, dtype=float), 0.0), cell_length_m)
    lanes = np.asarray(lane, dtype=np.int64) if by_lane else np.full(len(edge), MERGED)
    cells = pack(np.where(mapped, edge, 0), np.where(mapped, bins, 0), np.where(mapped, lanes, 0))
    return np.where(mapped, cells, NO_CELL)


def pack(edge: np.ndarray, bins: np.ndarray, lane: np.ndarray) -> np.ndarray:
    """Cell ids of (edge index, bin, lane index or MERGED); ValueError beyond the id's range."""
    edge = np.asarray(edge, dtype=np.int64)
    bins = np.asarray(bins, dtype=np.int64)
    code = np.asarray(lane, dtype=np.int64) + 1
    if edge.size and (edge.min() < 0 or edge.max() >= _MAX_EDGE):
        raise ValueError(f"edge indices must lie in [0, {_MAX_EDGE})")
    if bins.size and (bins.min() < 0 or bins.max() >= 1 << _BIN_BITS):
        raise ValueError("cell bins must lie in [0, 2³²): the cell length is too small")
    if code.size and (code.min() < 0 or code.max() >= 1 << _LANE_BITS):
        raise ValueError(f"lane indices must lie in [-1, {(1 << _LANE_BITS) - 1})")
    return _bin_key(edge, bins) | code


def cell_edge(cell: np.ndarray) -> np.ndarray:
    return np.asarray(cell, dtype=np.int64) >> _EDGE_SHIFT


def cell_bin(cell: np.ndarray) -> np.ndarray:
    return _bin_of(np.asarray(cell, dtype=np.int64))


def cell_lane(cell: np.ndarray) -> np.ndarray:
    """Lane index of each cell (MERGED for a cell over all lanes of its edge)."""
    return (np.asarray(cell, dtype=np.int64) & ((1 << _LANE_BITS) - 1)) - 1


def cell_bounds(
    cell: np.ndarray, cell_length_m: float, edge_length: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(start_m, end_m) of each cell along its lane; the last cell of an edge ends with the
    edge when `edge_length` (per edge index) is given."""
    start = cell_bin(cell) * cell_length_m
    end = start + cell_length_m
    if edge_length is not None:
        end = np.minimum(end, np.asarray(edge_length, dtype=float)[cell_edge(cell)])
    return start.astype(float), end.astype(float)


def cell_names(cell: np.ndarray, edge_ids: tuple[str, ...]) -> list[str]:
    """Readable cell names: "e3_1:12" (edge e3, lane 1, bin 12) or "e3:12" (lanes merged)."""
    names = []
    for e, lane, b in zip(cell_edge(cell), cell_lane(cell), cell_bin(cell), strict=True):
        lane_part = "" if lane == MERGED else f"_{lane}"
        names.append(f"{edge_ids[e]}{lane_part}:{b}")
    return names


def ranges(low: np.ndarray, high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every index of the ranges [low_i, high_i), and the range i of each (ranges in order)."""
    size = np.maximum(np.asarray(high, dtype=np.int64) - np.asarray(low, dtype=np.int64), 0)
    which = np.repeat(np.arange(len(size)), size)
    offset = np.arange(size.sum()) - np.repeat(np.cumsum(size) - size, size)
    return np.repeat(np.asarray(low, dtype=np.int64), size) + offset, which


def route_cells(
    route_indptr: np.ndarray,
    route_edge: np.ndarray,
    route_start: np.ndarray,
    sorted_cells: np.ndarray,
    cell_length_m: float,
    preview_m: float,
    current: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The cells of `sorted_cells` (ascending, repeats allowed) on each vehicle's route ahead,
    on any lane: those starting within (0, preview_m] of the vehicle, and with `current` also
    the cell it is in (every cell that ends ahead of it). The route is a CSR of upcoming edges
    with their start distances from the vehicle (coopest.consensus.inputs.Places).
    Returns (vehicle, index into sorted_cells, distance [m] to the cell's start), grouped by
    vehicle."""
    return _route_cells(
        np.asarray(route_indptr, dtype=np.int64),
        np.asarray(route_edge, dtype=np.int64),
        np.asarray(route_start, dtype=float),
        np.asarray(sorted_cells, dtype=np.int64),
        float(cell_length_m),
        float(preview_m),
        bool(current),
    )


@numba.njit(cache=True)
def _route_cells(indptr, edge, start, sorted_cells, cell_length_m, preview_m, current):
    """route_cells in two passes over the route edges: each edge's range of sorted cells
    between its first and last bin in reach (a contiguous range of the sorted ids, whatever
    the lanes: module docstring), then the pairs."""
    low = np.zeros(len(edge), dtype=np.int64)
    high = np.zeros(len(edge), dtype=np.int64)
    for j in range(len(edge)):
        behind = -start[j] / cell_length_m  # the vehicle's position in bins along the edge
        first = max(np.floor(behind) + (0.0 if current else 1.0), 0.0)
        last = min(np.floor((preview_m - start[j]) / cell_length_m), (1 << _BIN_BITS) - 2.0)
        if last >= first:
            low[j] = np.searchsorted(sorted_cells, _bin_key(edge[j], np.int64(first)))
            high[j] = np.searchsorted(sorted_cells, _bin_key(edge[j], np.int64(last) + 1))
    total = 0
    for j in range(len(edge)):
        total += high[j] - low[j]
    vehicle = np.empty(total, dtype=np.int64)
    index = np.empty(total, dtype=np.int64)
    distance = np.empty(total)
    k = 0
    for i in range(len(indptr) - 1):
        for j in range(indptr[i], indptr[i + 1]):
            for at in range(low[j], high[j]):
                vehicle[k], index[k] = i, at
                distance[k] = start[j] + _bin_of(sorted_cells[at]) * cell_length_m
                k += 1
    return vehicle, index, distance
