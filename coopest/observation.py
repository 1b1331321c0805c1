"""What a traffic source reports after each step: every vehicle's state as arrays.

Pure data (no SUMO import), shared by the SUMO adapter and scripted traffic.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

# Vehicles that coopest itself puts into a scenario
EGO_ID = "ego"
OBSTACLE_ID = "obstacle"


class Collision(NamedTuple):
    """One collision reported by SUMO in the last step."""

    collider: str
    victim: str
    collider_type: str
    victim_type: str
    collider_speed: float  # [m/s]
    victim_speed: float  # [m/s]
    kind: str  # SUMO's collision type: collision, frontal, side, ...
    lane: str
    pos: float  # [m] along `lane`


@dataclass(frozen=True)
class Observation:
    """Every vehicle in the network after one SUMO step, as arrays in `ids` order."""

    t: float  # [s] since the start of the run
    ids: tuple[str, ...]
    x: np.ndarray  # [m]
    y: np.ndarray  # [m]
    speed: np.ndarray  # [m/s]
    accel: np.ndarray  # [m/s²] SUMO's acceleration over the last step
    lane_id: tuple[str, ...]
    lane: np.ndarray  # row in SumoSimulation.road (NO_LANE = -1 when on no known lane)
    lane_index: np.ndarray  # lane number on its edge, 0 = rightmost
    edge: np.ndarray  # index into `edge_ids`
    lane_pos: np.ndarray  # [m] along the lane
    road_edge: np.ndarray  # edge index for road segments: a junction lane counts as the next edge
    road_pos: np.ndarray  # [m] along road_edge (0 on junction lanes)
    vtype: tuple[str, ...]
    mu_true: np.ndarray  # true peak friction under each vehicle [-] (NaN when on no lane)
    departed: tuple[str, ...]  # entered the network in this step
    arrived: tuple[str, ...]  # left it in this step
    teleport_start: tuple[str, ...]
    teleport_end: tuple[str, ...]
    collisions: tuple[Collision, ...]  # collisions that began in this step
    edge_ids: tuple[str, ...]  # edge names (shared by every observation)

    @property
    def edge_id(self) -> np.ndarray:
        """SUMO edge id of each vehicle."""
        return np.asarray(self.edge_ids, dtype=object)[self.edge]


@dataclass(frozen=True)
class EgoPose:
    """Where one vehicle is on its road: the frame of the ego's MPC."""

    heading_rad: float  # SUMO angle: 0 = north, clockwise
    lateral_offset_m: float  # from the lane centre, left positive
    lane_index: int  # 0 = rightmost
    lane_width_m: float
    lanes: int  # lanes of the edge
    length_m: float
    width_m: float
    on_junction: bool  # on an internal junction lane (its lane index is not the road's)

    @property
    def road_y(self) -> float:
        """Lateral position across the road from its right edge [m]."""
        return (self.lane_index + 0.5) * self.lane_width_m + self.lateral_offset_m
