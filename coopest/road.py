"""Road truth (model.md §3): the true peak friction μ_true at (lane, position along the lane).

Pure numpy, no SUMO. The adapter (`coopest.sim.sumo`) reads every lane's friction once at start
and hands it to :class:`RoadTruth`, together with the experiment's friction segments; timed
friction events later replace a lane's friction with :meth:`RoadTruth.set_lane_mu`.

Lookup is vectorised over vehicles: the lanes are laid end to end on one global axis (lane k
occupies [offset_k, offset_k + length_k]) on which μ_true is piecewise constant, so one
`searchsorted` over the breakpoints answers every vehicle at once, whatever the number of
segments.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence

import numpy as np

from coopest.config import FrictionSegment, friction_of
from coopest.errors import BadInput

NO_LANE = -1  # lane row of a vehicle that is on no known lane (μ_true is NaN there)


class RoadTruth:
    """μ_true per lane and position: lane friction, overridden by segments (later ones win).

    Parameters
    ----------
    lane_ids : SUMO lane ids (internal junction lanes included).
    lane_edges : the edge id of each lane.
    lane_length : length of each lane [m].
    lane_mu : each lane's friction as SUMO has it (lanes without a `friction` attribute have
        SUMO's default 1.0, and keep it).
    segments : friction overrides of stretches of edges/lanes ([[road.segments]]), applied in
        order (a later segment wins where they overlap).
    lane_road_edges : the edge each lane counts as for road segments (default: its own edge);
        the adapter maps a junction lane to the edge it leads to.

    Junction (internal) lanes are the lanes whose id starts with ':' (SUMO's convention).
    """

    def __init__(
        self,
        lane_ids: Sequence[str],
        lane_edges: Sequence[str],
        lane_length: Sequence[float],
        lane_mu: Sequence[float],
        segments: Sequence[FrictionSegment] = (),
        lane_road_edges: Sequence[str] | None = None,
    ):
        self.lane_ids = tuple(lane_ids)
        self.lane_row = {lane: k for k, lane in enumerate(self.lane_ids)}
        self.edge_ids = tuple(dict.fromkeys(lane_edges))
        self.edge_row = {edge: k for k, edge in enumerate(self.edge_ids)}
        self.lane_edge = np.array([self.edge_row[e] for e in lane_edges], dtype=np.int64)
        self.lane_number = np.array([int(lane.rsplit("_", 1)[1]) for lane in self.lane_ids])
        self.lane_road_edge = np.array(
            [self.edge_row[e] for e in (lane_road_edges or lane_edges)], dtype=np.int64
        )
        self.lane_on_junction = np.array([lane.startswith(":") for lane in self.lane_ids])
        self.lane_length = np.asarray(lane_length, dtype=float)
        # lane k starts at offset_k on the global axis; 1 m of padding keeps lanes apart
        self._offset = np.concatenate(([0.0], np.cumsum(self.lane_length + 1.0)[:-1]))
        # per lane: starts [m] along the lane and μ on [start_i, start_{i+1})
        self._pieces: list[tuple[list[float], list[float]]] = [
            ([0.0], [float(mu)]) for mu in lane_mu
        ]
        for i, seg in enumerate(segments):
            key = f"road.segments[{i}]"
            for lane in self.lanes_of(seg.edge, seg.lane, key):
                self._paint(lane, seg.start_m, seg.end_m, friction_of(seg))
        self._compile()
        self._lane_at = {  # (edge, lane number) → lane row
            (int(e), int(k)): row
            for row, (e, k) in enumerate(zip(self.lane_edge, self.lane_number, strict=True))
        }
        self.edge_length = np.zeros(len(self.edge_ids))  # [m] the longest lane of each edge
        np.maximum.at(self.edge_length, self.lane_edge, self.lane_length)

    # ---------------------------------------------------------------------------- lanes

    def lanes_of(self, edge: str, lane: int = -1, key: str = "edge") -> np.ndarray:
        """Rows of the lanes of `edge` (all of them for `lane` = -1), or BadInput naming `key`."""
        if edge not in self.edge_row:
            raise BadInput(f"{key}.edge: {edge!r} is not an edge of the network")
        rows = np.flatnonzero(self.lane_edge == self.edge_row[edge])
        if lane < 0:
            return rows
        rows = rows[self.lane_number[rows] == lane]
        if not len(rows):
            raise BadInput(f"{key}.lane: edge {edge!r} has no lane {lane}")
        return rows

    def rows(self, lane_ids: Sequence[str]) -> np.ndarray:
        """Row of each lane id (NO_LANE for an unknown or empty id)."""
        get = self.lane_row.get
        return np.fromiter((get(lane, NO_LANE) for lane in lane_ids), np.int64, len(lane_ids))

    # ---------------------------------------------------------------------------- lookup

    def mu(self, lane: np.ndarray, pos: np.ndarray) -> np.ndarray:
        """μ_true [-] at lane rows `lane` and positions `pos` [m] along them (NaN off-lane)."""
        lane = np.asarray(lane, dtype=np.int64)
        on = lane != NO_LANE
        safe = np.where(on, lane, 0)
        key = self._offset[safe] + np.clip(pos, 0.0, self.lane_length[safe])
        out = self._value[np.searchsorted(self._start, key, side="right") - 1]
        return np.where(on, out, np.nan)

    def mean_mu(
        self,
        edge: np.ndarray,
        lane: np.ndarray,
        start_m: np.ndarray,
        end_m: np.ndarray,
        samples: int = 21,
    ) -> np.ndarray:
        """Mean μ_true [-] over [start_m, end_m] of lane number `lane` of each edge index
        `edge` (lane −1: over every lane of the edge), from `samples` points along it."""
        edge, lane = np.asarray(edge, dtype=np.int64), np.asarray(lane, dtype=np.int64)
        fraction = (np.arange(samples) + 0.5) / samples
        pos = start_m[:, None] + (end_m - start_m)[:, None] * fraction[None, :]
        pairs = list(zip(edge.tolist(), lane.tolist(), strict=True))
        rows_of = {
            (e, k): np.flatnonzero(self.lane_edge == e)
            if k < 0
            else np.array([self._lane_at[(e, k)]])
            for e, k in set(pairs)
        }
        count = np.array([len(rows_of[pair]) for pair in pairs], dtype=np.int64)
        out = np.empty(len(edge))
        for r in np.unique(count):  # cells over r lanes: one (cells, r · samples) lookup
            at = np.flatnonzero(count == r)
            rows = np.repeat(np.array([rows_of[pairs[i]] for i in at]), samples, axis=1)
            out[at] = self.mu(rows, np.tile(pos[at], (1, r))).mean(axis=1)
        return out

    def set_lane_mu(self, rows: np.ndarray, mu: float) -> None:
        """A timed event: the whole of each lane in `rows` now has friction `mu` (segments that
        covered part of those lanes no longer apply)."""
        for k in rows:
            self._pieces[k] = ([0.0], [float(mu)])
        self._compile()

    # ---------------------------------------------------------------------------- build

    def _paint(self, lane: int, start: float, end: float, mu: float) -> None:
        """Set μ on [start, end) of one lane, keeping the value that was there after `end`
        (positions are clipped to the lane, so a stretch reaching past its end covers the end)."""
        length = self.lane_length[lane]
        if start > length:
            return
        end = end if end <= length else math.inf
        starts, values = self._pieces[lane]
        resume = values[bisect.bisect_right(starts, end) - 1]
        lo = [(s, v) for s, v in zip(starts, values, strict=True) if s < start]
        hi = [(s, v) for s, v in zip(starts, values, strict=True) if s > end]
        tail = [(end, resume)] if math.isfinite(end) else []
        pieces = [*lo, (start, mu), *tail, *hi]
        self._pieces[lane] = ([s for s, _ in pieces], [v for _, v in pieces])

    def _compile(self) -> None:
        counts = np.array([len(s) for s, _ in self._pieces])
        local = np.fromiter((s for starts, _ in self._pieces for s in starts), float, counts.sum())
        self._start = np.repeat(self._offset, counts) + local
        self._value = np.fromiter(
            (v for _, values in self._pieces for v in values), float, counts.sum()
        )
