"""The ego vehicle (SPEC §8): inserted into SUMO, observed like every vehicle, driven by the
adaptive MPC through speed and sublane commands.

The MPC works in the ego's road frame: x along its heading (the ego at x = 0), y across the
road from its right edge; surrounding vehicles within sensing range are projected into that
frame with their speed along the heading (constant-velocity prediction in the MPC).
"""

from __future__ import annotations

import math

import numpy as np

from coopest.config import Experiment
from coopest.observation import EgoPose, Observation
from coopest.physics.wheel import GRAVITY

EGO_ID = "ego"
OBSTACLE_ID = "obstacle"
EGO_VTYPE = "coopest_ego"
DRY_MU = 0.8  # mpc.mu_source = "dry" (SPEC §8)


class Ego:
    """Inserts the ego (and the obstacle of the experiment) and commands the ego each step."""

    def __init__(self, exp: Experiment, traffic, dt: float):
        self.exp = exp
        self.cfg = exp.ego
        self.traffic = traffic
        self.dt = dt
        from coopest.control import mpc  # cvxpy is imported only when there is an ego

        self._limit = mpc.limit_to_friction_circle
        self.mpc = mpc.EgoMpc(exp.mpc, dt)
        self.inserted = False
        self.obstacle_placed = not self.cfg.obstacle_edge
        self.prev_y: float | None = None
        self.min_gap = math.inf
        self.solve_ms: list[float] = []
        self.infeasible = 0
        self.violations = 0
        self.collided = False

    @property
    def meta(self) -> dict:
        return {
            "ego_speed_mode": self.cfg.speed_mode,
            "ego_lane_change_mode": self.cfg.lane_change_mode,
            "ego_mu_source": self.exp.mpc.mu_source,
        }

    def before_step(self, t_next: float) -> None:
        """Insert the obstacle at the start and the ego at its departure time."""
        cfg, traffic = self.cfg, self.traffic
        if not self.obstacle_placed:
            traffic.insert_vehicle(
                OBSTACLE_ID,
                (cfg.obstacle_edge,),
                depart_pos=cfg.obstacle_pos_m,
                depart_speed=cfg.obstacle_speed_mps,
                lane=cfg.obstacle_lane,
            )
            traffic.set_speed(OBSTACLE_ID, cfg.obstacle_speed_mps)
            traffic.set_lane_change_mode(OBSTACLE_ID, 0)
            self.obstacle_placed = True
        if not self.inserted and t_next >= cfg.depart_s - 1e-9:
            route = cfg.route or traffic.main_route()
            traffic.copy_vtype("DEFAULT_VEHTYPE", EGO_VTYPE, cfg.max_speed_lat_mps)
            traffic.insert_vehicle(
                EGO_ID,
                route,
                type_id=EGO_VTYPE,
                depart_pos=cfg.depart_pos_m,
                depart_speed=cfg.depart_speed_mps,
                lane=cfg.lane,
            )
            traffic.set_speed_mode(EGO_ID, cfg.speed_mode)
            traffic.set_lane_change_mode(EGO_ID, cfg.lane_change_mode)
            self.inserted = True

    def mu_hat(self, mu_true: float, theta_local: float, theta_coop: float) -> float:
        """μ̂ of the experiment's source (SPEC §8)."""
        source, mu_s = self.exp.mpc.mu_source, self.exp.tyre.mu_s
        if source == "dry":
            return DRY_MU
        if source == "oracle":
            return mu_true
        return mu_s / (theta_local if source == "local" else theta_coop)

    def control(
        self, t: float, obs: Observation, row: int, theta_local: float, theta_coop: float
    ) -> dict:
        """Solve the MPC for the ego at observation row `row`, command SUMO, return the
        ego-table row."""
        pose: EgoPose = self.traffic.pose(EGO_ID)
        mu_true = float(obs.mu_true[row])
        mu_hat = self.mu_hat(mu_true, theta_local, theta_coop)
        v = float(obs.speed[row])
        y = pose.road_y
        vy = 0.0 if self.prev_y is None else (y - self.prev_y) / self.dt
        self.prev_y = y
        others = self._surroundings(obs, row, pose)
        lane_w = pose.lane_width_m
        y_ref = (min(self.cfg.lane, pose.lanes - 1) + 0.5) * lane_w
        centres = others[:, :4].copy()  # the MPC models vehicle centres, the ego's at x = 0
        centres[:, 0] += (pose.length_m - others[:, 4]) / 2
        result = self.mpc.solve(
            np.array([0.0, y, v, vy]),
            mu_hat,
            y_ref,
            self.cfg.v_ref_mps,
            centres,
            (0.0, pose.lanes * lane_w),
        )
        ax, ay = self._limit(result.ax, result.ay, mu_true)
        self.traffic.set_speed(EGO_ID, max(0.0, v + ax * self.dt))
        self.traffic.change_sublane(EGO_ID, vy * self.dt + 0.5 * ay * self.dt**2)

        gap, ttc = _gap_and_ttc(others, pose, v)
        self.min_gap = min(self.min_gap, gap)
        self.solve_ms.append(result.solve_ms)
        self.infeasible += result.status != "optimal"
        commanded = math.hypot(result.ax, result.ay)
        self.violations += commanded > mu_true * GRAVITY + 1e-9
        collision = any(EGO_ID in (c.collider, c.victim) for c in obs.collisions)
        self.collided |= collision
        return {
            "t": t,
            "x": float(obs.x[row]),
            "y": float(obs.y[row]),
            "vx": v,
            "vy": vy,
            "ax_cmd": result.ax,
            "ay_cmd": result.ay,
            "ax": ax,
            "ay": ay,
            "mu_hat": mu_hat,
            "mu_true": mu_true,
            "mu_source": self.exp.mpc.mu_source,
            "solve_ms": result.solve_ms,
            "status": result.status,
            "min_gap": gap,
            "ttc": ttc,
            "collision": collision,
        }

    def _surroundings(self, obs: Observation, row: int, pose: EgoPose) -> np.ndarray:
        """(n, 5) rows x, y, vx, vy, length of the vehicles within sensing range, in the ego's
        road frame (x of the ego's front bumper = 0; SUMO positions are front bumpers)."""
        h = pose.heading_rad
        ahead = np.array([math.sin(h), math.cos(h)])  # SUMO angle: 0 = north, clockwise
        left = np.array([-ahead[1], ahead[0]])
        d = np.column_stack([obs.x - obs.x[row], obs.y - obs.y[row]])
        near = np.hypot(d[:, 0], d[:, 1]) <= self.exp.mpc.sensing_range_m
        near[row] = False
        d = d[near]
        lengths = self.traffic.lengths([obs.vtype[i] for i in np.flatnonzero(near)])
        return np.column_stack(
            [d @ ahead, pose.road_y + d @ left, obs.speed[near], np.zeros(len(d)), lengths]
        )


def _gap_and_ttc(others: np.ndarray, pose: EgoPose, v: float) -> tuple[float, float]:
    """Bumper-to-bumper gap to the nearest vehicle ahead that overlaps the ego's lateral
    extent, and the time to collision with it (inf when not closing)."""
    half_width = pose.lane_width_m / 2
    rear = others[:, 0] - others[:, 4]
    ahead = (others[:, 0] > 0) & (np.abs(others[:, 1] - pose.road_y) < half_width)
    if not ahead.any():
        return math.inf, math.inf
    k = np.argmin(np.where(ahead, rear, np.inf))
    gap = float(rear[k])
    closing = v - others[k, 2]
    return gap, gap / closing if closing > 0 else math.inf
