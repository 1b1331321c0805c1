"""Every summary key recomputed from the run's own tables (recorded at every SUMO step), by
an independent implementation of its definition (docs/results.md, model.md §10)."""

import json
import math

import numpy as np
import pandas as pd
import pytest

from tests.conftest import run_cli
from tests.sumo_scenarios import EDGES, Departure, straight_road

G = 9.81
MU_S = 0.9
STEP = 0.1
EVERY_STEP = ["--set", f"record.interval_s={STEP}"]


def run(tmp_path, name, *args) -> tuple[dict, dict[str, pd.DataFrame]]:
    out = tmp_path / name
    proc = run_cli("run", *args, *EVERY_STEP, "--out", str(out), "--quiet")
    assert proc.returncode == 0, proc.stderr
    tables = {p.stem: pd.read_parquet(p) for p in out.glob("*.parquet")}
    return json.loads((out / "summary.json").read_text()), tables


def from_tables(tables: dict[str, pd.DataFrame]) -> dict:
    """The summary keys from the tables alone.

    A connected vehicle is in the fleet from its first row to its last, and again after an
    absence (a teleport takes it off the network: back, it joins anew). Its errors count at
    every row with a true friction (a vehicle on no lane is left out)."""
    vehicles = tables["vehicles"]
    rows = vehicles[vehicles["role"] != "unconnected"].sort_values(["vehicle", "t"])
    absent = rows.groupby("vehicle")["t"].diff()
    join = (absent.isna() | (absent > 1.5 * STEP)).cumsum()
    on_road = rows["mu_true"].notna()
    out = {
        "vehicles_total": vehicles["vehicle"].nunique(),
        "connected_total": int(join.max()) if len(join) else 0,
        "duration_s": vehicles["t"].max(),
    }
    for bank in ("local", "coop"):
        theta = rows[f"theta_{bank}"]
        theta_error = (theta - rows["theta_true"]).abs().where(on_road, 0.0)
        mu_error = (MU_S / theta - rows["mu_true"]).where(on_road, 0.0)
        out[f"je_{bank}_mean"] = (theta_error.groupby(join).sum() * STEP).mean()
        out[f"je_mu_{bank}_mean"] = (mu_error.abs().groupby(join).sum() * STEP).mean()
        out[f"rmse_mu_{bank}"] = math.sqrt((mu_error**2).sum() / on_road.sum())
        sd = rows[f"mu_{bank}_sd"]
        with_sd = on_road & sd.notna()
        covered = (MU_S / theta - rows["mu_true"]).abs() <= 1.96 * sd
        out[f"coverage95_{bank}"] = (covered & with_sd).sum() / with_sd.sum()
        if bank == "coop":
            wrong = (sd <= 0.05) & ((MU_S / theta - rows["mu_true"]).abs() > 0.1)
            out["confidently_wrong_share"] = (wrong & with_sd).sum() / with_sd.sum()
    low = on_road & (rows["mu_true"] <= 0.3)
    over = rows["mu_coop"] > 1.1 * rows["mu_true"]
    out["overestimate_share_low_mu"] = (low & over).sum() / low.sum() if low.any() else None
    out |= warnings_from(rows, join)
    network = tables["network"]
    out["unstable_weight_rounds"] = int((network["min_self_weight"] <= 0).sum())
    cells = tables.get("map")
    if cells is not None:
        last = cells[cells["t"] == cells["t"].max()]
        out["map_cells_known"] = len(last)
        out["map_rmse_mu"] = math.sqrt(((last["mu_union"] - last["mu_true"]) ** 2).mean())
    ego = tables.get("ego")
    if ego is not None:
        commanded = np.hypot(ego["ax_cmd"], ego["ay_cmd"])
        out |= {
            "min_gap_m": ego["min_gap"].min(),
            "friction_violations": int((commanded > ego["mu_true"] * G + 1e-9).sum()),
            "mpc_solve_ms_p50": ego["solve_ms"].quantile(0.5),
            "mpc_solve_ms_p95": ego["solve_ms"].quantile(0.95),
            "mpc_infeasible": int((ego["status"] != "optimal").sum()),
            "mpc_infeasible_share": (ego["status"] != "optimal").mean(),
            "ego_collision": bool(ego["collision"].any()),
        }
    return out


def warnings_from(rows: pd.DataFrame, join: pd.Series) -> dict:
    """Low-friction entries (from μ_true ≥ 0.5 at the last row on a lane onto ≤ 0.3) and for
    each how long mu_ahead had shown ≤ 0.39 without a break up to the row before the entry."""
    leads = []
    for _, life in rows.groupby(join):
        mu, t = life["mu_true"].to_numpy(), life["t"].to_numpy()
        warns = (life["mu_ahead"] <= 0.3 * 1.3).to_numpy()
        last_on_lane, since = np.nan, np.nan
        for k in range(len(t)):
            if last_on_lane >= 0.5 and mu[k] <= 0.3:
                leads.append(0.0 if np.isnan(since) else t[k] - since)
            since = (t[k] if np.isnan(since) else since) if warns[k] else np.nan
            last_on_lane = mu[k] if np.isfinite(mu[k]) else last_on_lane
    leads = np.array(leads)
    return {
        "low_mu_entries": len(leads),
        "warned_share": (leads >= 3.0).mean() if len(leads) else None,
        "warn_lead_s_median": np.median(leads) if len(leads) else None,
    }


def assert_summary_is_the_tables(summary: dict, tables: dict[str, pd.DataFrame]) -> None:
    expected = from_tables(tables)
    for key, value in expected.items():
        if value is None:
            assert summary[key] is None, key
        else:
            assert summary[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key


def test_summary_of_the_default_experiment_is_its_tables(tmp_path):
    summary, tables = run(
        tmp_path, "default", "--set", "scenario.duration_s=20", "--set",
        "fleet.density_veh_per_km=6", "--seed", "4",
    )  # fmt: skip
    assert summary["connected_total"] > 20 and summary["je_local_mean"] > 0
    assert_summary_is_the_tables(summary, tables)


def test_ego_summary_is_its_table(tmp_path):
    summary, tables = run(
        tmp_path, "ego", "icy_obstacle", "--set", "scenario.duration_s=70",
        "--set", "mpc.mu_source=dry", "--seed", "3",
    )  # fmt: skip
    gaps = tables["ego"]["min_gap"]
    assert gaps.iloc[-1] != gaps.min()  # the closest approach is not the last step
    assert_summary_is_the_tables(summary, tables)


def test_parked_and_teleported_vehicles_leave_the_summary_finite(tmp_path):
    """A bus parks off the road for 30 s (no lane: no true friction); a follower queues behind
    a car stopped on B and is teleported past the car stopped on C. Every key stays finite,
    the parked rows count nowhere (nor in the map), the teleported follower counts twice (it
    joins anew)."""
    departures = [
        Departure("blocker_c", 0.0, stop_edge="C", stop_pos_m=8.0, stop_s=1000.0),
        Departure("blocker_b", 2.0, stop_edge="B", stop_pos_m=200.0, stop_s=1000.0),
        Departure("bus", 5.0, stop_edge="A", stop_pos_m=300.0, stop_s=30.0, parking=True),
        Departure("follower", 20.0),
    ]
    cfg = straight_road(tmp_path / "road", departures, 10.0, (400.0, 400.0, 8.0, 400.0))
    ice = "road.segments=[" + ", ".join(f'{{edge="{e}", mu=0.1}}' for e in EDGES[:2]) + "]"
    summary, tables = run(
        tmp_path, "run", "--set", f'scenario.sumocfg="{cfg}"', "--set", ice,
        "--set", "scenario.duration_s=110",
    )  # fmt: skip
    vehicles = tables["vehicles"]
    bus = vehicles[vehicles["vehicle"] == "bus"]
    parked = bus[bus["lane"] == ""]
    assert len(parked) > 200 and parked["mu_true"].isna().all()
    held = parked["theta_local"].to_numpy()
    assert np.all(held == held[0])  # its estimator is held while it is off the road
    follower = vehicles[vehicles["vehicle"] == "follower"]
    assert (np.diff(follower["t"]) > 1.0).sum() == 1  # one teleport
    for key in ("je_local_mean", "je_coop_mean", "rmse_mu_local", "rmse_mu_coop", "map_rmse_mu"):
        assert summary[key] is not None and math.isfinite(summary[key]), key
    cells = tables["map"]  # nothing of the parked bus reaches the map: no cell without a lane
    assert len(cells) and cells["mu_true"].notna().all() and (cells["lane"] >= 0).all()
    assert summary["connected_total"] == vehicles["vehicle"].nunique() + 1
    assert_summary_is_the_tables(summary, tables)


def test_constant_weights_that_cannot_converge_on_a_range_graph_are_counted(tmp_path):
    """α = 0.5 on range graphs: any vehicle with 2 or more neighbours gets a self-weight ≤ 0
    (paper eq. 18 needs α < 1/d_max), which no check can know before the run: every such
    round is in the network table and counted in the summary, never silent."""
    summary, tables = run(
        tmp_path, "constant", "--set", "scenario.duration_s=10", "--set",
        "consensus.scheme=diffusion", "--set", "consensus.weights=constant",
        "--set", "consensus.alpha=0.5", "--set", "consensus.link_filter=none",
    )  # fmt: skip
    assert summary["unstable_weight_rounds"] > 50
    assert_summary_is_the_tables(summary, tables)


def test_without_connected_vehicles_every_estimation_key_is_null(tmp_path):
    """penetration = 0 (the low end of a penetration sweep): traffic but no fleet; the keys
    that average over connected vehicles are undefined (null), the counts are 0."""
    summary, tables = run(
        tmp_path, "none", "--set", "scenario.duration_s=5", "--set", "fleet.penetration=0",
    )  # fmt: skip
    assert summary["vehicles_total"] == tables["vehicles"]["vehicle"].nunique() > 50
    assert (tables["vehicles"]["role"] == "unconnected").all()
    assert summary["connected_total"] == summary["low_mu_entries"] == 0
    assert summary["map_cells_known"] == summary["change_alarms"] == 0
    for key in ("je_local_mean", "je_coop_mean", "je_mu_local_mean", "je_mu_coop_mean",
                "rmse_mu_local", "rmse_mu_coop", "coverage95_local", "coverage95_coop",
                "confidently_wrong_share", "warned_share", "map_rmse_mu"):  # fmt: skip
        assert summary[key] is None, key


def test_a_self_weight_of_exactly_zero_is_counted_unstable(tmp_path):
    """Three cars within range of each other, α = 0.5 = 1/d_max: each self-weight is
    1 − 2·α = 0 exactly once all three are on the road (paper eq. 18 needs α < 1/d_max):
    those rounds count, the earlier ones (fewer neighbours) do not."""
    departures = [Departure(f"car{i}", 2.0 * i) for i in range(3)]
    cfg = straight_road(tmp_path / "road", departures)
    summary, tables = run(
        tmp_path, "three", "--set", f'scenario.sumocfg="{cfg}"', "--set",
        "scenario.duration_s=15", "--set", "consensus.scheme=diffusion", "--set",
        "consensus.weights=constant", "--set", "consensus.alpha=0.5", "--set",
        "consensus.link_filter=none",
    )  # fmt: skip
    weights = tables["network"]["min_self_weight"]
    assert (weights == 0).sum() > 50 and (weights > 0).any() and not (weights < 0).any()
    assert summary["unstable_weight_rounds"] == (weights == 0).sum()
    assert_summary_is_the_tables(summary, tables)
