"""The co-simulation block diagram, written once (model.md §2, docs/architecture.md):

    traffic step → fleet (who joins, who left) → on-board physics + estimation (1 kHz substeps)
    → beacon round (radio + cooperation scheme) → ego MPC → advisories → friction caps → publish

Each block is one role with its own state; the loop only passes what one role produces to the
next. What a step produced is published as a :class:`~coopest.snapshot.StepSnapshot` to the
observers (the metrics, and the recorder when there is a run folder), which never feed back.
The loop knows roles, never SUMO details: `traffic` is any :class:`~coopest.traffic.Traffic`.
"""

from __future__ import annotations

import math
import time
from collections import defaultdict
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING, Protocol

import numpy as np
from tqdm import tqdm

from coopest.advisory import Advisory
from coopest.consensus.inputs import OwnData, Places, RoadGeometry, no_route
from coopest.consensus.schemes import scheme_of
from coopest.ego import Belief, Ego
from coopest.fleet import Admission, Fleet, FleetRows
from coopest.metrics import Metrics
from coopest.network.radio import Radio
from coopest.onboard import Onboard
from coopest.recording import Recorder, RunFolder
from coopest.snapshot import StepSnapshot
from coopest.traffic import EGO_ID, Observation, Traffic

if TYPE_CHECKING:
    from coopest.config import Experiment


class Observer(Protocol):
    def observe(self, snapshot: StepSnapshot) -> None: ...


class Timings:
    """Wall time spent in each part of the step [s], accumulated (coopest bench)."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = defaultdict(float)

    @contextmanager
    def part(self, name: str) -> Iterator[None]:
        start = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[name] += time.perf_counter() - start


def steps_per(period_s: float, step_s: float) -> int:
    """SUMO steps in one period (a whole multiple of the step, checked by coopest.checks)."""
    steps = round(period_s / step_s)
    if steps < 1 or abs(period_s / step_s - steps) > 1e-9:
        raise ValueError(f"period {period_s:g} s is not a multiple of the step {step_s:g} s")
    return steps


class CoSimulation:
    """One experiment's loop over a traffic source, writing tables into `folder` (if any)."""

    def __init__(self, exp: Experiment, traffic: Traffic, folder: RunFolder | None = None):
        self.exp = exp
        self.traffic = traffic
        self.dt = exp.scenario.step_length_s
        self.n_steps = round(exp.scenario.duration_s / self.dt)
        self.round_every = steps_per(1.0 / exp.network.beacon_hz, self.dt)
        self.record_every = steps_per(exp.record.interval_s, self.dt)
        self.ego_every = steps_per(1.0 / exp.mpc.rate_hz, self.dt)
        self.map_every = steps_per(exp.record.map_interval_s, self.dt)
        sensors_seed, radio_seed, faults_seed = np.random.SeedSequence(exp.scenario.seed).spawn(3)
        self.sensor_rng = np.random.default_rng(sensors_seed)
        self.radio_rng = np.random.default_rng(radio_seed)
        self.faults_rng = np.random.default_rng(faults_seed)
        self.mu_s = exp.tyre.mu_s
        self.onboard = Onboard(exp)
        self.radio = Radio.of(exp.network)
        self.scheme = scheme_of(exp)
        self.ego = Ego(exp, traffic, self.dt) if exp.ego.enabled else None
        self.advisory = Advisory(exp)
        self.admission = Admission(exp.scenario.seed, exp.fleet.penetration, always=(EGO_ID,))
        self.fleet = Fleet(self._new_rows([], np.empty(0)))
        self.metrics = Metrics(exp)
        self.observers: list[Observer] = [self.metrics]
        self.recorder = Recorder(folder, exp) if folder is not None else None
        if self.recorder is not None:
            self.observers.append(self.recorder)
        self.meta: dict = self.ego.meta if self.ego is not None else {}
        self.timings = Timings()
        self.step_index = 0
        self._present: tuple[str, ...] = ()  # vehicle ids of the last observation
        self._internal_edges: np.ndarray | None = None  # per edge index (and −1): a junction

    # ---------------------------------------------------------------- one SUMO step

    def step(self) -> StepSnapshot:
        """One SUMO step through every block; returns what it published."""
        k = self.step_index + 1
        part = self.timings.part
        with part("sumo"):
            if self.ego is not None:
                self.ego.before_step(k * self.dt, self._present)
            obs = self.traffic.step()
        self._present = obs.ids
        obs_row = {v: i for i, v in enumerate(obs.ids)}
        with part("physics"):
            self._update_fleet(obs, obs_row)
            rows = self.fleet.positions_in(obs_row)
            theta_true = self.mu_s / obs.mu_true[rows]
            estimating = np.isfinite(theta_true)
            alarms_before = self.fleet.onboard.alarms_local.copy()
            self._advance_onboard(obs, rows, theta_true, estimating)
        with part("map"):
            places = self._places(obs, rows)
            self.scheme.adapt(obs.t, self.fleet.cooperation, self._own_data(), places)
        round_result, beacon_bytes = None, None
        if k % self.round_every == 0 and len(self.fleet):
            round_result, beacon_bytes = self._beacon_round(obs.t, obs, rows, places)
        onboard, cooperation = self.fleet.onboard, self.fleet.cooperation
        theta_local = onboard.theta_local.copy()
        theta_coop = self.scheme.estimate(cooperation).copy()
        theta_coop_sd = self.scheme.estimate_sd(cooperation, onboard.residual_scale)
        mu_ahead, ahead_m = (a.copy() for a in self.scheme.ahead(cooperation))
        ego_row = self.fleet.row_of([EGO_ID])[0] if EGO_ID in self.fleet else None
        ego_step = None
        if ego_row is not None:
            with part("mpc"):
                belief = Belief(
                    float(theta_local[ego_row]),
                    float(theta_coop[ego_row]),
                    float(mu_ahead[ego_row]),
                    float(ahead_m[ego_row]),
                )
                ego_step = self.ego.drive(
                    obs.t, obs, obs_row[EGO_ID], belief, plan=k % self.ego_every == 0
                )
        with part("sumo"):
            advised = self._advise(obs, rows, theta_coop, mu_ahead, ahead_m, ego_row)
            self.traffic.apply_friction_caps(obs.ids, obs.mu_true)
        snapshot = StepSnapshot(
            t=obs.t,
            dt=self.dt,
            obs=obs,
            vehicle_ids=tuple(self.fleet.ids),
            uid=self.fleet.uid,
            fleet_rows=rows,
            theta_true=theta_true,
            estimating=estimating,
            theta_local=theta_local,
            theta_coop=theta_coop,
            theta_local_sd=onboard.theta_local_sd.copy(),
            theta_coop_sd=np.array(theta_coop_sd, dtype=float),
            alarms=onboard.alarms_local - alarms_before,
            mu_ahead=mu_ahead,
            ahead_m=ahead_m,
            fault=self.fleet.faults.kind,
            advised=advised,
            degree=(
                round_result.degree
                if round_result is not None
                else np.zeros(len(self.fleet), dtype=np.int32)
            ),
            round=round_result,
            beacon_bytes=beacon_bytes,
            map_cells=(
                self._map_cells(obs) if k % self.map_every == 0 or k == self.n_steps else None
            ),
            ego_row=ego_row,
            ego=ego_step,
            record=k % self.record_every == 0,
            vehicles_seen=len(self.admission.seen),
        )
        with part("record"):
            for observer in self.observers:
                observer.observe(snapshot)
        self.step_index = k
        return snapshot

    def _new_rows(self, vehicle_ids: list[str], v_start: np.ndarray) -> FleetRows:
        """The initial rows of joining vehicles in every role, at the prior."""
        return FleetRows(
            onboard=self.onboard.new_rows(v_start, self.exp.theta0),
            faults=self.onboard.new_faults(vehicle_ids, self.faults_rng),
            cooperation=self.scheme.new_rows(len(vehicle_ids)),
        )

    def _update_fleet(self, obs: Observation, obs_row: dict[str, int]) -> None:
        """Drop the vehicles that left, add the connected vehicles that appeared. A vehicle
        teleported by SUMO leaves and joins again from the prior — also when SUMO puts it back
        within the same step, so that it never left the id list."""
        fleet = self.fleet
        teleported = set(obs.teleport_start) | set(obs.teleport_end)
        fleet.remove([v for v in fleet.ids if v not in obs_row or v in teleported])
        joining = self.admission.joining(obs.ids, fleet)
        if joining:
            idx = np.fromiter((obs_row[v] for v in joining), dtype=np.int64)
            v_start = np.maximum(obs.speed[idx] - obs.accel[idx] * self.dt, 0.0)
            fleet.add(joining, self._new_rows(joining, v_start))

    def _advance_onboard(
        self, obs: Observation, rows: np.ndarray, theta_true: np.ndarray, estimating: np.ndarray
    ) -> None:
        """Physics and estimation of the step [t − Δt, t] on every connected vehicle on a lane."""
        fleet = self.fleet
        if not len(fleet):
            return
        self.onboard.advance(
            fleet.onboard,
            fleet.faults,
            v0=np.maximum(obs.speed[rows] - obs.accel[rows] * self.dt, 0.0),
            a_sumo=obs.accel[rows],
            theta_true=theta_true,
            t0=obs.t - self.dt,
            dt=self.dt,
            rng=self.sensor_rng,
            bank=self.scheme.adapted_bank(fleet.cooperation),
            active=estimating,
        )

    def _places(self, obs: Observation, rows: np.ndarray) -> Places:
        """Where every connected vehicle is, and its route ahead when the scheme looks ahead."""
        if self._internal_edges is None or len(self._internal_edges) != len(obs.edge_ids):
            self._internal_edges = np.array([e.startswith(":") for e in obs.edge_ids] + [True])
        edge = np.where(obs.lane[rows] < 0, -1, obs.edge[rows])
        internal = self._internal_edges[edge]  # index −1: no lane
        pos = obs.lane_pos[rows]
        ids = self.fleet.ids
        route = (
            self.traffic.routes_ahead(ids, pos, internal, self.exp.map.preview_m)
            if self.scheme.looks_ahead
            else no_route(len(ids))
        )
        return Places(
            obs.road_edge[rows], obs.road_pos[rows], edge, obs.lane_index[rows], pos, internal,
            *route,
        )  # fmt: skip

    def _own_data(self) -> OwnData:
        """What every connected vehicle's estimator learnt in the step (model.md §11)."""
        s = self.fleet.onboard
        return OwnData(
            s.step_a, s.step_b, s.step_n, s.theta_local, s.theta_local_sd, s.residual_scale,
            s.step_alarm,
        )  # fmt: skip

    def _beacon_round(self, t: float, obs: Observation, rows: np.ndarray, places: Places):
        """One beacon round (model.md §6–§7): broadcast, radio, the scheme's combination."""
        fleet, scheme = self.fleet, self.scheme
        with self.timings.part("graph"):
            payload = scheme.beacon(t, fleet.cooperation)  # first: may close a `paper` window
            liars = ~np.isnan(fleet.faults.lying_theta)
            if liars.any():
                scheme.forge(payload, liars, fleet.faults.lying_theta)
            positions = np.column_stack([obs.x[rows], obs.y[rows]])
            links = self.radio.exchange(t, fleet.uid, positions, self.radio_rng, payload=payload)
        with self.timings.part("consensus"):
            return scheme.round(t, fleet.cooperation, links, places), scheme.message_bytes(payload)

    def _advise(
        self,
        obs: Observation,
        rows: np.ndarray,
        theta_coop: np.ndarray,
        mu_ahead: np.ndarray,
        ahead_m: np.ndarray,
        ego_row: int | None,
    ) -> np.ndarray:
        """The advisories of the connected vehicles (the ego excepted) applied to the traffic
        for the next step (model.md §13); returns which vehicle is advised, by fleet row."""
        if not self.advisory.enabled:
            return np.zeros(len(rows), dtype=bool)
        first_low = self.scheme.first_below(self.fleet.cooperation, self.advisory.dry_mu)
        ahead = (first_low, (mu_ahead, ahead_m))
        advice = self.advisory.advise(obs.speed[rows], self.mu_s / theta_coop, ahead)
        advised = advice.advised
        if ego_row is not None:
            advised[ego_row] = False
        which = np.flatnonzero(advised)
        self.traffic.apply_advisories(
            [self.fleet.ids[i] for i in which],
            advice.max_speed[which],
            advice.headway_factor[which],
            self.advisory.max_tau_s,
        )
        return advised

    def _map_cells(self, obs: Observation) -> dict | None:
        """The scheme's table of what the fleet knows (map.parquet), with the truth beside it."""
        traffic = self.traffic
        road = RoadGeometry(obs.edge_ids, traffic.edge_lengths(), traffic.mean_friction)
        return self.scheme.table(obs.t, self.fleet.cooperation, road)

    # ---------------------------------------------------------------- whole run

    def run(self, progress: bool = True) -> dict:
        """Every step of the experiment; returns the summary."""
        bar = tqdm(
            total=self.n_steps,
            unit="step",
            disable=not progress,
            dynamic_ncols=True,
            desc=self.exp.scenario.name,
        )
        with bar:
            for _ in range(self.n_steps):
                self.step()
                bar.update()
                if self.step_index % 50 == 0:
                    sim_t = self.step_index * self.dt
                    elapsed = bar.format_dict["elapsed"] or math.nan
                    bar.set_postfix(t=f"{sim_t:.0f}s", rtf=f"{sim_t / elapsed:.1f}", refresh=False)
        conflicts = self.traffic.finish()
        self.metrics.conflicts(conflicts)
        if self.recorder is not None:
            self.recorder.conflicts(conflicts)
        return self.summary()

    def summary(self) -> dict:
        return self.metrics.finish()

    def connected_vehicles(self) -> dict[str, np.ndarray]:
        """The connected vehicles present now, by fleet row: `vehicle` (ids), `theta_local`,
        `theta_coop` and each one's Je so far (`je_local`, `je_coop`, `je_mu_local`,
        `je_mu_coop`; model.md §10)."""
        fleet = self.fleet
        return {
            "vehicle": np.asarray(fleet.ids, dtype=object),
            "theta_local": fleet.onboard.theta_local.copy(),
            "theta_coop": self.scheme.estimate(fleet.cooperation).copy(),
            **self.metrics.per_vehicle(fleet.uid),
        }
