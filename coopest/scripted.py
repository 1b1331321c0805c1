"""Scripted traffic: vehicles on straight parallel lanes that follow prescribed accelerations.

A traffic source with the SUMO adapter's interface for studies of the estimation core on
prescribed manoeuvres (the seed paper's Simulink set-up: a fixed group of vehicles, known
excitation) and for tests of the loop that must not depend on a traffic model. Road friction
is given per stretch of road along x; the stretches are the road segments of
``consensus.link_filter = "same_segment"``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from coopest.observation import Observation


class ScriptedTraffic:
    """`n` vehicles, vehicle i on lane i at x0[i], speed v0[i], acceleration accel(t)[i].

    `boundaries_m` splits the road along x into stretches with peak friction `mu[k]` on
    stretch k (x < boundaries_m[0] is stretch 0, and so on).
    """

    def __init__(
        self,
        step_length_s: float,
        accel: Callable[[float], np.ndarray],
        x0: Sequence[float],
        v0: Sequence[float],
        mu: Sequence[float],
        boundaries_m: Sequence[float] = (),
        lane_spacing_m: float = 3.2,
    ):
        if len(mu) != len(boundaries_m) + 1:
            raise ValueError("need one friction value per road stretch")
        self.dt = step_length_s
        self.accel = accel
        self.x = np.asarray(x0, dtype=float).copy()
        self.v = np.asarray(v0, dtype=float).copy()
        self.mu = np.asarray(mu, dtype=float)
        self.boundaries = np.asarray(boundaries_m, dtype=float)
        n = len(self.x)
        self.ids = tuple(f"v{i}" for i in range(n))
        self.y = lane_spacing_m * np.arange(n, dtype=float)
        self.edge_ids = tuple(f"stretch{k}" for k in range(len(self.mu)))
        self.t = 0.0

    def step(self) -> Observation:
        """Advance Δt with the acceleration at the start of the step (speeds stay ≥ 0)."""
        a = np.asarray(self.accel(self.t), dtype=float)
        a = np.where(self.v + a * self.dt < 0.0, -self.v / self.dt, a)
        self.x += self.v * self.dt + 0.5 * a * self.dt**2
        self.v += a * self.dt
        self.t += self.dt
        stretch = np.searchsorted(self.boundaries, self.x, side="right")
        starts = np.concatenate([[0.0], self.boundaries])
        n = len(self.ids)
        return Observation(
            t=self.t,
            ids=self.ids,
            x=self.x.copy(),
            y=self.y,
            speed=self.v.copy(),
            accel=a,
            lane_id=tuple(f"stretch{k}_{i}" for i, k in enumerate(stretch)),
            lane=stretch,
            lane_index=np.arange(n),
            edge=stretch,
            lane_pos=self.x - starts[stretch],
            road_edge=stretch,
            road_pos=self.x - starts[stretch],
            vtype=("scripted",) * n,
            mu_true=self.mu[stretch],
            departed=self.ids if self.t <= self.dt * 1.5 else (),
            arrived=(),
            teleport_start=(),
            teleport_end=(),
            collisions=(),
            edge_ids=self.edge_ids,
        )

    def apply_friction_caps(self, ids, mu_true) -> None:
        """The script sets the accelerations: nothing to cap."""
