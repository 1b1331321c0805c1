"""Map cells (model.md §12): the cells on a vehicle's route ahead against a brute force."""

import numpy as np
import pytest

from coopest.mapping.cells import cell_bin, cell_edge, pack, route_cells

CELL_M, PREVIEW_M = 50.0, 1000.0


def brute_force(indptr, edge, start, cells, current):
    """Every (vehicle, index, distance) by its definition: the cell of the route's edge starts
    within (0, preview] of the vehicle, or with `current` ends ahead of it and starts within
    reach; vehicles in order, then their route edges, then the cells in sorted order."""
    found = []
    for i in range(len(indptr) - 1):
        for j in range(indptr[i], indptr[i + 1]):
            for at, cell in enumerate(cells):
                d = start[j] + cell_bin(cell) * CELL_M
                ahead = d + CELL_M > 0 if current else d > 0
                if cell_edge(cell) == edge[j] and ahead and d <= PREVIEW_M:
                    found.append((i, at, d))
    return found


@pytest.mark.parametrize("current", [False, True])
@pytest.mark.parametrize("seed", range(5))
def test_route_cells_are_the_cells_of_the_route_in_reach(seed, current):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(0, 12))
    edges_per_vehicle = rng.integers(0, 4, n)
    indptr = np.concatenate([[0], np.cumsum(edges_per_vehicle)])
    edge = rng.integers(0, 5, indptr[-1])
    # a route's first edge starts behind the vehicle (it is on it), the next ones after it
    start = np.concatenate(
        [np.cumsum(np.r_[-rng.uniform(0, 600), rng.uniform(200, 700, k - 1)]) if k else []
         for k in edges_per_vehicle]
    )  # fmt: skip
    # sorted cell ids with repeats, by lane and with the lanes merged
    cells = np.sort(
        pack(rng.integers(0, 5, 300), rng.integers(0, 14, 300), rng.integers(-1, 3, 300))
    )
    vehicle, index, distance = route_cells(indptr, edge, start, cells, CELL_M, PREVIEW_M, current)
    expected = brute_force(indptr, edge, start, cells, current)
    assert len(expected) > 100  # not a vacuous comparison
    assert list(zip(vehicle.tolist(), index.tolist(), distance.tolist(), strict=True)) == expected
