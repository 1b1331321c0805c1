"""What a cooperation scheme is given about the vehicles besides the radio (model.md §7, §12):
where each one is, and what its own estimator learnt in the last step. One element per fleet
row; pure data, filled by the loop from the traffic and the on-board state."""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

_CELL_BITS = 32  # segment id = road edge · 2**32 + cell along it


class Places(NamedTuple):
    """Where each vehicle is, and its route ahead as a CSR: the upcoming edges of vehicle i
    are route_edge[route_indptr[i]:route_indptr[i + 1]], in driving order, starting with its
    current edge when it is on one; route_start is the distance [m] from the vehicle to the
    start of each of them along its route (−lane position for the current edge, > 0 for the
    next ones; on a junction lane the first is the edge it leads to, at the junction lane's
    remaining length). The route is empty for schemes that do not look ahead."""

    road_edge: np.ndarray  # int: the edge it counts as (a junction lane: the edge it leads to)
    road_pos: np.ndarray  # [m] its position along that edge (0 on junction lanes)
    edge: np.ndarray  # int: the edge of its lane (-1 on no lane)
    lane: np.ndarray  # int: lane index on the edge, 0 = rightmost
    pos: np.ndarray  # [m] position along the lane
    internal: np.ndarray  # bool: on a junction (internal) lane or on no lane
    route_indptr: np.ndarray  # (n + 1,) int
    route_edge: np.ndarray  # int edge indices
    route_start: np.ndarray  # [m]

    @classmethod
    def on_edges(cls, edge: np.ndarray, pos: np.ndarray) -> Places:
        """Vehicles on lane 0 of the edges `edge` at positions `pos` [m], no route ahead."""
        edge, pos = np.asarray(edge, dtype=np.int64), np.asarray(pos, dtype=float)
        lane, internal = np.zeros(len(edge), dtype=np.int64), np.zeros(len(edge), dtype=bool)
        return cls(edge, pos, edge, lane, pos, internal, *no_route(len(edge)))


def no_route(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The route fields of :class:`Places` for n vehicles with no route ahead."""
    return np.zeros(n + 1, dtype=np.int64), np.empty(0, dtype=np.int64), np.empty(0)


def segment_ids(places: Places, cell_length_m: float) -> np.ndarray:
    """Road-segment id of every vehicle (``link_filter = "same_segment"``): the edge it counts
    as, cut into cells of `cell_length_m` along it when that is > 0. Integer ids; two vehicles
    share a segment exactly when their ids are equal."""
    edge = places.road_edge.astype(np.int64)
    if cell_length_m <= 0:
        return edge
    cell = np.floor_divide(places.road_pos, cell_length_m).astype(np.int64)
    return (edge << _CELL_BITS) + np.clip(cell, 0, (1 << _CELL_BITS) - 1)


class OwnData(NamedTuple):
    """What the on-board estimator learnt in the last SUMO step, one element per fleet row:
    the least-squares sums of the step's block of samples of f = θ·φ as the estimator used
    them — weighted by w = 1/m², bias-compensated and normalised by the nominal noise variance
    σ_f² (model.md §11: I = Σw(φ² − d)/σ_f², J = Σw(φf − b)/σ_f²), zero for a block it did not
    use — the local estimate at the end of the step, the residual scale κ, and whether the
    estimate's change detector alarmed in the step (§11)."""

    a: np.ndarray  # A: Σ w·φ² (the step's information)
    b: np.ndarray  # Σ w·φ·f
    n: np.ndarray  # int: number of samples
    theta_local: np.ndarray  # θ̂_local at the end of the step
    theta_local_sd: np.ndarray  # its standard deviation (NaN when the estimator has none)
    residual_scale: np.ndarray  # κ: the estimator's running residual variance ratio
    alarm: np.ndarray  # bool: the CUSUM alarmed on the step's block (the estimate restarted)


class RoadGeometry(NamedTuple):
    """The road a scheme's table describes: edge ids and lengths [m] by edge index, and the
    true friction (mean over [start_m, end_m] of lane number `lane` of edge index `edge`;
    lane −1: every lane), for the truth beside the estimates (map.parquet)."""

    edge_ids: tuple[str, ...]
    edge_length: np.ndarray
    mean_friction: Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray]
