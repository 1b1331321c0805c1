"""The run's metrics (model.md §10), integrated at every SUMO step from the loop's snapshots;
:meth:`Metrics.finish` is the summary (summary.json, docs/results.md).

Estimation errors count only connected vehicles whose estimator ran in the step (on a lane
with a known friction): a vehicle on no lane — parked off the road at a stop, or between the
lanes of a teleport — has no true friction to compare with and is left out of the sums and of
the exposure, while it keeps its place in the fleet.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from coopest.physics.wheel import GRAVITY
from coopest.snapshot import StepSnapshot
from coopest.traffic import EGO_ID, Conflicts

if TYPE_CHECKING:
    from coopest.config import Experiment

# Je_i = ∫|θ̂_i − θ*_i| dt (paper eq. 36) of each vehicle, in θ and in μ units
PER_VEHICLE = ("je_local", "je_coop", "je_mu_local", "je_mu_coop")
# model.md §12: a low-friction entry goes from μ_true ≥ HIGH_MU onto μ_true ≤ LOW_MU; it is
# warned when mu_ahead ≤ WARN_FACTOR·LOW_MU held for metrics.warn_lead_s before; on low
# friction, mu_coop > OVERESTIMATE·μ_true is the dangerous overestimate
HIGH_MU, LOW_MU, WARN_FACTOR, OVERESTIMATE = 0.5, 0.3, 1.3, 1.1
# model.md §13: a conflict is an encounter with TTC below / DRAC above these
CONFLICT_TTC_S, CONFLICT_DRAC_MPS2 = 1.5, 3.4


def conflict_counts(c: Conflicts, measures: tuple[str, ...]) -> dict:
    """conflicts_ttc, conflicts_drac: distinct encounters (the pair of vehicles and the time of
    the extreme; both vehicles log an encounter when both carry the device) beyond the
    thresholds; NaN for a measure that was not logged (model.md §13)."""
    out = {}
    for key, measure, beyond in (
        ("conflicts_ttc", "TTC", c.value < CONFLICT_TTC_S),
        ("conflicts_drac", "DRAC", c.value > CONFLICT_DRAC_MPS2),
    ):
        pick = (c.measure == measure) & beyond
        encounters = {
            (*sorted((a, b)), round(float(t), 3))
            for a, b, t in zip(c.vehicle[pick], c.foe[pick], c.t[pick], strict=True)
        }
        out[key] = len(encounters) if measure in measures else math.nan
    return out


class _Traffic:
    """Trips and exposure (model.md §13): travel time of every vehicle that arrived, arrivals,
    vehicle-kilometres and vehicle-hours driven."""

    def __init__(self) -> None:
        self.departed_at: dict[str, float] = {}
        self.travel_s: list[float] = []
        self.metres = 0.0
        self.seconds = 0.0

    def observe(self, s: StepSnapshot) -> None:
        obs = s.obs
        for v in obs.departed:
            self.departed_at[v] = obs.t
        for v in obs.arrived:
            if v in self.departed_at:
                self.travel_s.append(obs.t - self.departed_at.pop(v))
        self.metres += float(obs.speed.sum()) * s.dt
        self.seconds += len(obs.ids) * s.dt

    def summary(self, duration_s: float) -> dict:
        return {
            "travel_time_mean_s": float(np.mean(self.travel_s)) if self.travel_s else math.nan,
            "arrived": len(self.travel_s),
            "throughput_veh_per_h": len(self.travel_s) / duration_s * 3600 if duration_s else 0.0,
            "vehicle_km": self.metres / 1000.0,
            "vehicle_hours": self.seconds / 3600.0,
        }


class _Warnings:
    """Low-friction entries and how long before each the vehicle's mu_ahead warned of it."""

    def __init__(self, warn_lead_s: float):
        self.warn_lead_s = warn_lead_s
        self.leads: list[float] = []  # [s] per entry (0: no warning at all)
        self._last_mu = np.full(64, np.nan)  # by uid: μ_true of its last step on a lane
        self._since = np.full(64, np.nan)  # by uid: since when mu_ahead has warned [s]

    def observe(self, t: float, uid: np.ndarray, mu_true: np.ndarray, mu_ahead: np.ndarray):
        if len(uid) and uid.max() >= len(self._last_mu):
            more = np.full(max(uid.max() + 1, 2 * len(self._last_mu)) - len(self._last_mu), np.nan)
            self._last_mu = np.concatenate([self._last_mu, more])
            self._since = np.concatenate([self._since, more])
        last, since = self._last_mu[uid], self._since[uid]
        entered = (last >= HIGH_MU) & (mu_true <= LOW_MU)
        self.leads.extend(np.nan_to_num(t - since[entered], nan=0.0).tolist())
        warns = mu_ahead <= WARN_FACTOR * LOW_MU
        self._since[uid] = np.where(warns, np.where(np.isnan(since), t, since), np.nan)
        self._last_mu[uid] = np.where(np.isfinite(mu_true), mu_true, last)

    def summary(self) -> dict:
        leads = np.asarray(self.leads)
        warned = leads >= self.warn_lead_s
        return {
            "low_mu_entries": len(leads),
            "warned_share": float(warned.mean()) if len(leads) else math.nan,
            "warn_lead_s_median": float(np.median(leads)) if len(leads) else math.nan,
        }


class Metrics:
    """Observer of the loop: integrates the errors and the ego's figures (module docstring)."""

    def __init__(self, exp: Experiment):
        self.experiment = exp.scenario.name
        self.seed = exp.scenario.seed
        self.mu_s = exp.tyre.mu_s
        self.steps = 0
        self.dt = exp.scenario.step_length_s
        self.collisions = 0
        self.collisions_junction = 0
        self.vehicles_seen = 0
        self._traffic = _Traffic()
        self._advised_uids: set[int] = set()
        self._advised_s = 0.0  # ∫ (vehicles advised) dt
        self._ssm_measures = exp.record.ssm_measures if exp.record.ssm else ()
        self._conflicts = conflict_counts(Conflicts.empty(), self._ssm_measures)
        self._per_vehicle = np.zeros((64, len(PER_VEHICLE)))  # by fleet uid (dense, not reused)
        self._joined = 0  # uids 0 … joined − 1 have joined the fleet
        self._squared = {"local": 0.0, "coop": 0.0}  # ∫ Σ_i (μ̂_i − μ_i)² dt
        self._exposure = 0.0  # ∫ (number of vehicles estimating) dt
        self._covered = {"local": 0.0, "coop": 0.0}  # ∫ (|μ̂ − μ| ≤ 1.96·sd(μ̂)) dt
        self._with_sd = {"local": 0.0, "coop": 0.0}  # ∫ (vehicles whose estimate has an sd) dt
        self._confidently_wrong = 0.0  # ∫ (sd(μ̂_coop) ≤ 0.05 and |μ̂_coop − μ| > 0.1) dt
        self._alarms = 0
        self._warnings = _Warnings(exp.metrics.warn_lead_s)
        self._on_low_mu = 0.0  # ∫ (vehicles on μ_true ≤ LOW_MU) dt
        self._overestimated = 0.0  # ∫ (… with mu_coop > OVERESTIMATE·μ_true) dt
        self._beacon_sizes = np.zeros(0, dtype=np.int64)  # beacons sent, by size [bytes]
        self._map_cells: dict | None = None
        self._unstable_rounds = 0  # rounds whose W has a self-weight ≤ 0 (α ≥ 1/d_max)
        self._gaps: list[float] = []
        self._solve_ms: list[float] = []
        self._violations = 0
        self._not_optimal = 0
        self._ego_collided = False

    def observe(self, s: StepSnapshot) -> None:
        dt = s.dt
        self.steps += 1
        self.collisions += len(s.obs.collisions)
        self.collisions_junction += sum(c.at_junction for c in s.obs.collisions)
        self._traffic.observe(s)
        self._advised_uids.update(s.uid[s.advised].tolist())
        self._advised_s += float(s.advised.sum()) * dt
        self.vehicles_seen = s.vehicles_seen
        self._ego_collided |= any(EGO_ID in (c.collider, c.victim) for c in s.obs.collisions)
        self._grow(s.uid)
        active = s.estimating
        uid, theta_true = s.uid[active], s.theta_true[active]
        mu_true = self.mu_s / theta_true
        self._alarms += int(s.alarms.sum())
        self._warnings.observe(s.t, s.uid, self.mu_s / s.theta_true, s.mu_ahead)
        low = mu_true <= LOW_MU
        self._on_low_mu += float(low.sum()) * dt
        over = self.mu_s / s.theta_coop[active] > OVERESTIMATE * mu_true
        self._overestimated += float((low & over).sum()) * dt
        if s.beacon_bytes is not None and len(s.beacon_bytes):
            self._beacon_sizes = counted_in(self._beacon_sizes, s.beacon_bytes)
        if s.map_cells is not None:
            self._map_cells = s.map_cells
        if s.round is not None and s.round.stats["min_self_weight"] <= 0:
            self._unstable_rounds += 1
        banks = (
            ("local", s.theta_local[active], s.theta_local_sd[active]),
            ("coop", s.theta_coop[active], s.theta_coop_sd[active]),
        )
        for bank, theta, sd in banks:
            err_mu = self.mu_s / theta - mu_true
            sd_mu = self.mu_s * sd / theta**2  # model.md §11
            known = np.isfinite(sd_mu)
            self._with_sd[bank] += float(known.sum()) * dt
            self._covered[bank] += float(np.sum(np.abs(err_mu[known]) <= 1.96 * sd_mu[known])) * dt
            if bank == "coop":
                wrong = (sd_mu[known] <= 0.05) & (np.abs(err_mu[known]) > 0.1)
                self._confidently_wrong += float(wrong.sum()) * dt
            self._per_vehicle[uid, PER_VEHICLE.index(f"je_{bank}")] += (
                np.abs(theta - theta_true) * dt
            )
            self._per_vehicle[uid, PER_VEHICLE.index(f"je_mu_{bank}")] += np.abs(err_mu) * dt
            self._squared[bank] += float(np.sum(err_mu**2)) * dt
        self._exposure += len(theta_true) * dt
        if s.ego is not None:
            self._gaps.append(s.ego.min_gap)
            self._solve_ms.append(s.ego.solve_ms)
            self._not_optimal += s.ego.status != "optimal"
            commanded = math.hypot(s.ego.ax_cmd, s.ego.ay_cmd)
            self._violations += commanded > s.ego.mu_true * GRAVITY + 1e-9

    def conflicts(self, conflicts: Conflicts) -> None:
        """The run's ssm conflicts, once it has ended."""
        self._conflicts = conflict_counts(conflicts, self._ssm_measures)

    def per_vehicle(self, uid: np.ndarray) -> dict[str, np.ndarray]:
        """Each vehicle's Je so far (PER_VEHICLE), for the fleet uids `uid`."""
        values = self._per_vehicle[np.asarray(uid, dtype=np.int64)]
        return {name: values[:, k].copy() for k, name in enumerate(PER_VEHICLE)}

    def _map_summary(self) -> dict:
        """map_cells_known, map_rmse_mu: the union map against the cell truth at the end;
        map_cells_unfused: its cells left unknown for want of sources (model.md §15)."""
        cells = self._map_cells
        if cells is None:
            return {"map_cells_known": 0, "map_rmse_mu": math.nan, "map_cells_unfused": 0}
        error = np.asarray(cells["mu_union"]) - np.asarray(cells["mu_true"])
        rmse = float(np.sqrt(np.mean(error**2))) if len(error) else math.nan
        return {"map_cells_known": len(error), "map_rmse_mu": rmse,
                "map_cells_unfused": int(cells["unfused_cells"])}  # fmt: skip

    def _grow(self, uid: np.ndarray) -> None:
        if not len(uid):
            return
        self._joined = max(self._joined, int(uid.max()) + 1)
        missing = self._joined - len(self._per_vehicle)
        if missing > 0:
            extra = np.zeros((max(missing, len(self._per_vehicle)), len(PER_VEHICLE)))
            self._per_vehicle = np.vstack([self._per_vehicle, extra])

    def finish(self) -> dict:
        """The summary keys (docs/results.md); NaN (null in JSON) where undefined."""
        per_vehicle = self._per_vehicle[: self._joined]
        exposure = self._exposure
        solve = np.asarray(self._solve_ms)

        def mean(name: str) -> float:
            return float(per_vehicle[:, PER_VEHICLE.index(name)].mean()) if self._joined else nan

        def rmse(bank: str) -> float:
            return math.sqrt(self._squared[bank] / exposure) if exposure else nan

        def percentile(q: float) -> float:
            return float(np.percentile(solve, q)) if solve.size else nan

        def share(part: float, whole: float) -> float:
            return part / whole if whole else nan

        nan = math.nan
        return {
            "experiment": self.experiment,
            "seed": self.seed,
            "vehicles_total": self.vehicles_seen,
            "connected_total": self._joined,
            "duration_s": self.steps * self.dt,
            **{f"{name}_mean": mean(name) for name in PER_VEHICLE},
            "rmse_mu_local": rmse("local"),
            "rmse_mu_coop": rmse("coop"),
            "overestimate_share_low_mu": share(self._overestimated, self._on_low_mu),
            **self._warnings.summary(),
            **self._map_summary(),
            "beacon_bytes_p95": _quantile_of_counts(self._beacon_sizes, 0.95),
            "coverage95_local": share(self._covered["local"], self._with_sd["local"]),
            "coverage95_coop": share(self._covered["coop"], self._with_sd["coop"]),
            "confidently_wrong_share": share(self._confidently_wrong, self._with_sd["coop"]),
            "change_alarms": self._alarms,
            "unstable_weight_rounds": self._unstable_rounds,
            "collisions": self.collisions,
            "collisions_lane": self.collisions - self.collisions_junction,
            "collisions_junction": self.collisions_junction,
            **self._conflicts,
            **self._traffic.summary(self.steps * self.dt),
            "advised_vehicles": len(self._advised_uids),
            "advised_time_s": self._advised_s,
            "advised_time_mean_s": share(self._advised_s, len(self._advised_uids)),
            "min_gap_m": min(self._gaps) if self._gaps else nan,
            "friction_violations": self._violations,
            "mpc_solve_ms_p50": percentile(50),
            "mpc_solve_ms_p95": percentile(95),
            "mpc_infeasible": self._not_optimal,
            "mpc_infeasible_share": self._not_optimal / solve.size if solve.size else nan,
            "ego_collision": self._ego_collided,
        }


def counted_in(counts: np.ndarray, values) -> np.ndarray:
    """`counts` (how often each value 0, 1, 2, … occurred) with the integers `values` counted
    in, grown to the largest value."""
    more = np.bincount(np.asarray(values, dtype=np.int64))
    if len(more) > len(counts):
        counts = np.pad(counts, (0, len(more) - len(counts)))
    counts[: len(more)] += more
    return counts


def _quantile_of_counts(counts: np.ndarray, q: float) -> float:
    """The q-quantile of values 0, 1, 2, … that occurred `counts` times (the lowest value
    whose cumulative share reaches q); NaN when nothing occurred."""
    total = counts.sum()
    if not total:
        return math.nan
    return float(np.searchsorted(np.cumsum(counts), q * total))
