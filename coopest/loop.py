"""The co-simulation block diagram, written once (SPEC §2, ARCHITECTURE.md):

observe (SUMO step) → physics + estimation (1 kHz substeps) → network + consensus (beacon
rounds) → apply (friction caps) → record.

The loop knows roles, never SUMO details: `traffic` is any object with the adapter's
`step()` (friction events included) and `apply_friction_caps()` interface.
"""

from __future__ import annotations

import hashlib
import math
import time
from collections import defaultdict
from collections.abc import Sequence

import numpy as np
from tqdm import tqdm

from coopest.checks import steps_per
from coopest.config import Experiment
from coopest.consensus.cooperation import Cooperation
from coopest.ego import Ego
from coopest.fleet import Fleet
from coopest.network.radio import Radio
from coopest.observation import EGO_ID
from coopest.onboard import Onboard
from coopest.recording import (
    EDGES_SCHEMA,
    EGO_SCHEMA,
    NETWORK_SCHEMA,
    VEHICLES_SCHEMA,
    RunFolder,
    sim_time,
)
from coopest.road import segment_ids

ROLE_EGO, ROLE_CONNECTED, ROLE_UNCONNECTED = "ego", "connected", "unconnected"


def connected_share_draw(vehicle_ids: Sequence[str], seed: int) -> np.ndarray:
    """A uniform [0, 1) number per vehicle id, fixed by (seed, id) alone, so a vehicle's role
    does not depend on departure order or on the other vehicles."""
    out = np.empty(len(vehicle_ids))
    for i, v in enumerate(vehicle_ids):
        digest = hashlib.blake2b(f"{seed}:{v}".encode(), digest_size=8).digest()
        out[i] = int.from_bytes(digest, "little") / 2.0**64
    return out


def _lie(payload: dict[str, np.ndarray], lying_theta: np.ndarray) -> None:
    """Lying broadcasters (sensors.faults kind = lying) send a fixed θ instead of their own;
    with information weighting they keep their Ω and send q = θ_lie·Ω."""
    liars = ~np.isnan(lying_theta)
    if not liars.any():
        return
    if "theta" in payload:
        payload["theta"][liars] = lying_theta[liars]
    if "q" in payload:
        payload["q"][liars] = lying_theta[liars] * payload["omega"][liars]


class CoSimulation:
    """One experiment's loop over a traffic source, writing tables into `folder`."""

    def __init__(self, exp: Experiment, traffic, folder: RunFolder | None = None):
        self.exp = exp
        self.traffic = traffic
        self.dt = exp.scenario.step_length_s
        self.n_steps = round(exp.scenario.duration_s / self.dt)
        self.round_every = steps_per(1.0 / exp.network.beacon_hz, self.dt, "network.beacon_hz")
        self.record_every = steps_per(exp.record.interval_s, self.dt, "record.interval_s")
        sensors_seed, radio_seed, faults_seed = np.random.SeedSequence(exp.scenario.seed).spawn(3)
        self.sensor_rng = np.random.default_rng(sensors_seed)
        self.radio_rng = np.random.default_rng(radio_seed)
        self.faults_rng = np.random.default_rng(faults_seed)
        self.onboard = Onboard(exp)
        self.radio = Radio(exp.network)
        self.coop = Cooperation(exp.consensus, exp.estimator, exp.network, exp.theta0)
        self.fleet = Fleet()
        self.ego = None
        if exp.ego.enabled:
            self.ego = Ego(exp, traffic, self.dt)
            self.ego_every = steps_per(1.0 / exp.mpc.rate_hz, self.dt, "mpc.rate_hz")
        self.mu_s = exp.tyre.mu_s
        self.step_index = 0
        self._present: tuple[str, ...] = ()  # vehicle ids of the last observation
        self.collisions = 0
        self.vehicles_seen: set[str] = set()
        self._unconnected: set[str] = set()  # drawn unconnected: never join (SPEC §2 roles)
        self._finished = {k: [] for k in ("je_local", "je_coop", "je_mu_local", "je_mu_coop")}
        self._sq = {"local": 0.0, "coop": 0.0}
        self._exposure = 0.0
        self.meta: dict = self.ego.meta if self.ego is not None else {}
        self.timings: dict[str, float] = defaultdict(float)  # [s] per part of the step (bench)
        fmt = exp.record.format
        if folder is not None:
            self.vehicles_table = folder.table("vehicles", VEHICLES_SCHEMA, fmt)
            self.network_table = folder.table("network", NETWORK_SCHEMA, fmt)
            self.edges_table = (
                folder.table("edges", EDGES_SCHEMA, fmt) if exp.record.edges else None
            )
            self.ego_table = folder.table("ego", EGO_SCHEMA, fmt) if self.ego else None
        else:
            self.vehicles_table = self.network_table = self.edges_table = self.ego_table = None

    # ---------------------------------------------------------------- fleet bookkeeping

    def _sync_fleet(self, obs, obs_row: dict[str, int]) -> None:
        """Drop vehicles that left, add connected vehicles that appeared (with the prior)."""
        fleet = self.fleet
        gone = [v for v in fleet.ids if v not in obs_row]
        for name in self._finished:
            if gone:
                self._finished[name].extend(fleet[name][fleet.rows(gone)].tolist())
        fleet.remove(gone)
        # new, or back from a teleport (a returning vehicle starts again from the prior)
        new = [v for v in obs.ids if v not in fleet and v not in self._unconnected]
        if not new:
            return
        self.vehicles_seen.update(new)
        draw = connected_share_draw(new, self.exp.scenario.seed)
        penetration = self.exp.fleet.penetration
        connected = [u < penetration or v == EGO_ID for v, u in zip(new, draw, strict=True)]
        self._unconnected.update(v for v, c in zip(new, connected, strict=True) if not c)
        joining = [v for v, c in zip(new, connected, strict=True) if c]
        if not joining:
            return
        idx = np.fromiter((obs_row[v] for v in joining), dtype=np.int64)
        v_start = np.maximum(obs.speed[idx] - obs.accel[idx] * self.dt, 0.0)
        theta_true = self.mu_s / obs.mu_true[idx]
        n = len(joining)
        columns = self.onboard.new_state(n, v_start, theta_true, self.exp.theta0)
        self.onboard.assign_faults(columns, joining, self.faults_rng)
        columns.update(self.coop.new_state(n))
        for name in (*self._finished, "exposure_s"):
            columns[name] = np.zeros(n)
        fleet.add(joining, columns)

    # ---------------------------------------------------------------- one SUMO step

    def step(self) -> None:
        k = self.step_index
        clock = time.perf_counter
        if self.ego is not None:
            self.ego.before_step((k + 1) * self.dt, self._present)
        tick = clock()
        obs = self.traffic.step()
        t = obs.t
        t0 = t - self.dt  # the step integrated below is [t0, t]
        tock = clock()
        self.timings["sumo"] += tock - tick
        obs_row = {v: i for i, v in enumerate(obs.ids)}
        self._present = obs.ids
        self._sync_fleet(obs, obs_row)
        self.collisions += len(obs.collisions)

        fleet = self.fleet
        idx = fleet.positions_in(obs_row)
        theta_true = self.mu_s / obs.mu_true[idx]
        if len(fleet):
            v_start = np.maximum(obs.speed[idx] - obs.accel[idx] * self.dt, 0.0)
            self.onboard.advance(
                fleet.columns, v_start, obs.accel[idx], theta_true, t0, self.dt, self.sensor_rng
            )
            self._accumulate_errors(theta_true)
        tick = clock()
        self.timings["physics"] += tick - tock

        round_now = (k + 1) % self.round_every == 0
        record_now = (k + 1) % self.record_every == 0
        degree = np.zeros(len(fleet), dtype=np.int32)
        if round_now and len(fleet):
            degree = self._beacon_round(t, obs, idx, record_now)
        tock = clock()
        if self.ego is not None and EGO_ID in obs_row and (k + 1) % self.ego_every == 0:
            self._drive_ego(t, obs, obs_row[EGO_ID])
        tick = clock()
        self.timings["mpc"] += tick - tock
        tock = tick
        self.traffic.apply_friction_caps(obs.ids, obs.mu_true)
        tick = clock()
        self.timings["sumo"] += tick - tock
        if record_now and self.vehicles_table is not None:
            self._record_vehicles(t, obs, idx, theta_true, degree)
        self.timings["record"] += clock() - tick
        self.step_index += 1

    def _accumulate_errors(self, theta_true: np.ndarray) -> None:
        """Je_i = ∫|θ̂_i − θ*_i| dt (paper eq. 36), in θ and in μ units, plus RMSE sums."""
        c, dt, mu_s = self.fleet.columns, self.dt, self.mu_s
        mu_true = mu_s / theta_true
        for bank, theta in (("local", c["theta_local"]), ("coop", self.coop.estimate(c))):
            c[f"je_{bank}"] += np.abs(theta - theta_true) * dt
            err_mu = mu_s / theta - mu_true
            c[f"je_mu_{bank}"] += np.abs(err_mu) * dt
            self._sq[bank] += float(np.sum(err_mu**2)) * dt
        c["exposure_s"] += dt
        self._exposure += len(theta_true) * dt

    def _beacon_round(self, t: float, obs, idx: np.ndarray, record_now: bool) -> np.ndarray:
        """One beacon round: broadcast, radio, consensus (SPEC §6–§7); returns the degrees."""
        fleet = self.fleet
        positions = np.column_stack([obs.x[idx], obs.y[idx]])
        segments = segment_ids(obs, idx, self.exp.consensus.segment_length_m)
        tick = time.perf_counter()
        payload = self.coop.beacon(t, fleet.columns)  # first: closes a `paper` window
        _lie(payload, fleet["lying_theta"])
        links = self.radio.exchange(t, fleet.uid, positions, self.radio_rng, payload=payload)
        tock = time.perf_counter()
        result = self.coop.round(t, fleet.columns, links, segments)
        self.timings["graph"] += tock - tick
        self.timings["consensus"] += time.perf_counter() - tock
        if self.network_table is not None:
            self.network_table.append({"t": sim_time(t), **result.stats})
        if record_now and self.edges_table is not None:
            ids = np.asarray(fleet.ids, dtype=object)
            self.edges_table.append(
                {
                    "t": sim_time(t),
                    "src": ids[links.src],
                    "dst": ids[links.dst],
                    "distance": links.distance,
                    "delivered": links.delivered,
                }
            )
        return result.degree

    def _drive_ego(self, t: float, obs, row: int) -> None:
        (ego,) = self.fleet.rows([EGO_ID])
        c = self.fleet.columns
        theta_coop = self.coop.estimate(c)[ego]
        record = self.ego.control(t, obs, row, float(c["theta_local"][ego]), float(theta_coop))
        if self.ego_table is not None:
            self.ego_table.append({**record, "t": sim_time(t)})

    def _record_vehicles(self, t, obs, idx, theta_true, degree) -> None:
        n = len(obs.ids)
        role = np.full(n, ROLE_UNCONNECTED, dtype=object)
        role[idx] = ROLE_CONNECTED
        if self.ego is not None and EGO_ID in self.fleet:
            role[idx[self.fleet.rows([EGO_ID])]] = ROLE_EGO
        est = {k: np.full(n, np.nan) for k in ("theta_local", "theta_coop")}
        deg = np.full(n, -1, dtype=np.int32)
        c = self.fleet.columns
        est["theta_local"][idx] = c["theta_local"]
        est["theta_coop"][idx] = self.coop.estimate(c)
        deg[idx] = degree
        self.vehicles_table.append(
            {
                "t": sim_time(t),
                "vehicle": np.asarray(obs.ids, dtype=object),
                "role": role,
                "x": obs.x,
                "y": obs.y,
                "speed": obs.speed,
                "accel": obs.accel,
                "lane": np.asarray(obs.lane_id, dtype=object),
                "mu_true": obs.mu_true,
                "theta_true": self.mu_s / obs.mu_true,
                "theta_local": est["theta_local"],
                "theta_coop": est["theta_coop"],
                "mu_local": self.mu_s / est["theta_local"],
                "mu_coop": self.mu_s / est["theta_coop"],
                "degree": np.where(deg < 0, None, deg),
            }
        )

    # ---------------------------------------------------------------- whole run

    def run(self, progress: bool = True) -> dict:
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
        return self.summary()

    def summary(self) -> dict:
        c = self.fleet.columns
        je = {
            k: np.array(v + (c[k].tolist() if len(self.fleet) else []))
            for k, v in self._finished.items()
        }
        exposure = self._exposure

        def mean(a: np.ndarray) -> float:
            return float(a.mean()) if a.size else math.nan

        return {
            "experiment": self.exp.scenario.name,
            "seed": self.exp.scenario.seed,
            "vehicles_total": len(self.vehicles_seen),
            "connected_total": int(je["je_local"].size),
            "duration_s": self.n_steps * self.dt,
            "je_local_mean": mean(je["je_local"]),
            "je_coop_mean": mean(je["je_coop"]),
            "je_mu_local_mean": mean(je["je_mu_local"]),
            "je_mu_coop_mean": mean(je["je_mu_coop"]),
            "rmse_mu_local": math.sqrt(self._sq["local"] / exposure) if exposure else math.nan,
            "rmse_mu_coop": math.sqrt(self._sq["coop"] / exposure) if exposure else math.nan,
            "collisions": self.collisions,
            **self._ego_summary(),
        }

    def _ego_summary(self) -> dict:
        """The ego keys of summary.json (SPEC §10); NaN (null in JSON) without an ego."""
        ego = self.ego
        solve = np.asarray(ego.solve_ms if ego is not None else [])
        return {
            "min_gap_m": ego.min_gap if ego is not None and ego.solve_ms else math.nan,
            "friction_violations": ego.violations if ego is not None else 0,
            "mpc_solve_ms_p50": float(np.percentile(solve, 50)) if solve.size else math.nan,
            "mpc_solve_ms_p95": float(np.percentile(solve, 95)) if solve.size else math.nan,
            "mpc_infeasible": ego.infeasible if ego is not None else 0,
            "ego_collision": bool(ego.collided) if ego is not None else False,
        }
