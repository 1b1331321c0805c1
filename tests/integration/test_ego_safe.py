"""The safe ego MPC in SUMO (model.md §14): lateral hypotheses carried out by SUMO's continuous
lane change, speed to sight, the friction preview — judged over the whole run (smallest gap
from the vehicles table, passed or stopped), not at a fixed time."""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from coopest.checks import load_experiment
from coopest.sim.sumo import SumoSimulation
from tests.claims import share
from tests.conftest import run_cli

pytestmark = pytest.mark.long

OBSTACLE = "experiments/icy_obstacle.toml"
V_REF = 30.0
LENGTH_M = 5.0  # SUMO's default vType: the ego and the obstacle
WIDTH_M = 1.8
LANE_WIDTH_M = 3.2  # the built-in highway's
STEP_S = 0.1
ALONE = ("fleet.density_veh_per_km=0", "record.interval_s=0.1")  # nobody else on the road


def run(tmp_path: Path, name: str, *overrides: str, experiment: str = OBSTACLE):
    """summary, ego table, vehicles table of one `coopest run`."""
    out = tmp_path / name
    sets = [arg for key in overrides for arg in ("--set", key)]
    proc = run_cli("run", experiment, *sets, "--out", str(out), "--quiet")
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    return summary, pd.read_parquet(out / "ego.parquet"), pd.read_parquet(out / "vehicles.parquet")


def outcome(vehicles: pd.DataFrame) -> tuple[float, str]:
    """The smallest bumper-to-bumper gap [m] between the ego and the obstacle over the run,
    from their positions (front bumpers, eastbound) whenever they overlap laterally, and how
    the run ended: `passed` (the ego's rear beyond the obstacle's front), `stopped` (standing
    behind it) or `moving` (neither)."""
    ego = vehicles[vehicles["vehicle"] == "ego"].set_index("t")
    obstacle = vehicles[vehicles["vehicle"] == "obstacle"].set_index("t")
    both = ego.join(obstacle[["x", "y"]].add_suffix("_obstacle"), how="inner")
    beside = (both["y"] - both["y_obstacle"]).abs() < WIDTH_M
    behind = both["x_obstacle"] - LENGTH_M - both["x"]
    ahead = both["x"] - LENGTH_M - both["x_obstacle"]
    gap = np.maximum(behind, ahead)[beside].min() if beside.any() else np.inf
    last = both.iloc[-1]
    if last["x"] - LENGTH_M > last["x_obstacle"]:
        return gap, "passed"
    return gap, "stopped" if last["speed"] < 0.1 else "moving"


def test_on_a_dry_road_the_ego_goes_round_the_stopped_car_without_braking(tmp_path):
    """A car stands in the ego's lane, both other lanes are free: the ego changes lane and
    passes it, never slower than v_ref/2, and SUMO's lane change carries out the lateral speed
    the plan commands, v = vy + ay·Δt — to SUMO's rounding: it splits the lane width W into
    n = ⌈W/(v·Δt)⌉ steps, so the speed it moves at lies in (v·m/(m + 1), v] with m = W/(v·Δt)."""
    summary, ego, vehicles = run(
        tmp_path, "dry", *ALONE, "mpc.mu_source=dry", "scenario.duration_s=55",
        'road.segments=[{edge = "e3", surface = "dry"}]',
    )  # fmt: skip
    gap, end = outcome(vehicles)
    assert end == "passed" and gap > 0 and not summary["ego_collision"]
    assert ego["vx"].min() >= 0.5 * V_REF
    assert ego["hypothesis"].isin(["left", "right"]).any()
    assert summary["friction_violations"] == 0 and summary["mpc_infeasible_share"] <= 0.02
    changing = ego[(ego["vy"].abs() > 0.05) & (ego["vy"].abs().shift(-1) > 0.05)]
    commanded = (changing["vy"] + changing["ay"] * STEP_S).abs().to_numpy()
    got = ego["vy"].shift(-1)[changing.index].abs().to_numpy()
    steps = LANE_WIDTH_M / (commanded * STEP_S)
    assert len(changing) > 10
    assert (got <= commanded + 1e-9).all() and (got > commanded * steps / (steps + 1)).all()


def test_on_ice_with_the_friction_preview_the_ego_changes_lane_or_stops_and_never_collides(
    tmp_path,
):
    """The icy-obstacle road with nobody else on it, μ̂ = the true friction along the path:
    whatever the ego decides, it ends past the car or standing behind it, never touching it,
    and never asks the road for more than it has."""
    summary, ego, vehicles = run(tmp_path, "ice", *ALONE, "mpc.mu_source=oracle_preview")
    gap, end = outcome(vehicles)
    assert end in ("passed", "stopped") and gap > 0, (end, gap)
    assert not summary["ego_collision"] and summary["friction_violations"] == 0
    assert summary["mpc_infeasible_share"] <= 0.02
    on_ice = ego[ego["mu_true"] < 0.5]
    assert on_ice["vx"].max() < 0.7 * V_REF  # it slowed before the ice (speed to sight)


def test_lane_change_runs_sumo_s_continuous_lane_change_and_no_sublane_model(tmp_path):
    """--lanechange.duration = ego.lane_change_duration_s with an ego that changes lanes, and
    only then (it applies to every vehicle of the run); the sublane model only for sublane."""
    for lateral, resolution in (("lane_change", 0), ("sublane", 0.4)):
        exp = load_experiment(
            OBSTACLE, [f'ego.lateral="{lateral}"', "ego.lane_change_duration_s=2.5",
                       f"scenario.lateral_resolution_m={resolution}"],
        )  # fmt: skip
        with SumoSimulation(exp, tmp_path / lateral) as sim:
            flags = dict(zip(sim.command[1::2], sim.command[2::2], strict=False))
        assert flags.get("--lanechange.duration") == ("2.5" if lateral == "lane_change" else None)
        assert flags.get("--lateral-resolution") == ("0.4" if lateral == "sublane" else None)


@pytest.mark.parametrize(
    ("key", "value"), [("ego.lane", "3"), ("ego.obstacle_lane", "7")]
)  # fmt: skip
def test_a_lane_beyond_the_edge_exits_2_naming_the_key(tmp_path, key, value):
    proc = run_cli(
        "run", OBSTACLE, "--set", f"{key}={value}", "--set", "scenario.duration_s=1",
        "--out", str(tmp_path / "bad"), "--quiet",
    )  # fmt: skip
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and key in lines[0] and "lanes" in lines[0], proc.stderr


# ------------------------------------------------------------------ the study, seeds 1–10

SOURCES = ("dry", "cooperative", "oracle_preview")


@pytest.fixture(scope="module")
def study(tmp_path_factory) -> pd.DataFrame:
    """experiments/icy_obstacle_sources.toml on seeds 1–10 for three μ̂ sources: one row per
    run with its summary, smallest gap to the obstacle and how it ended."""
    out = tmp_path_factory.mktemp("study") / "sweep"
    proc = run_cli(
        "sweep", "experiments/icy_obstacle_sources.toml",
        "--set", f"sweep.seeds={list(range(1, 11))}",
        "--set", f'sweep."mpc.mu_source"={json.dumps(list(SOURCES))}',
        "--workers", "2", "--out", str(out), "--quiet", timeout=1800,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    runs = pd.read_parquet(out / "sweep.parquet")
    ends = [outcome(pd.read_parquet(out / run / "vehicles.parquet")) for run in runs["run_dir"]]
    runs["gap"], runs["end"] = zip(*ends, strict=True)
    return runs


@pytest.mark.parametrize("source", ["oracle_preview", "cooperative"])
def test_the_ego_never_collides_on_seeds_1_to_10_with_the_preview_or_the_fleets_estimate(
    study, source
):
    """Judged over the whole run: no collision SUMO reports, a positive gap to the obstacle
    whenever beside it, and at the end past it or standing behind it. With the fleet's estimate
    under the map scheme (model.md §12) the ego knows the icy cells the fleet has driven before
    its own wheels are on them; under diffusion it did not, and collided on seeds 3 and 9."""
    runs = study[study["mpc.mu_source"] == source]
    assert len(runs) == 10
    report = runs[["replicate", "ego_collision", "gap", "end", "mpc_infeasible_share"]]
    assert not runs["ego_collision"].any(), report.to_string()
    assert (runs["gap"] > 0).all() and runs["end"].isin(["passed", "stopped"]).all()


def test_with_the_dry_road_belief_the_ego_collides_or_violates_the_true_circle_on_most(study):
    """Paper eq. 24: planning with μ̂ = road.dry_mu on ice commands accelerations the road
    cannot give; on most seeds (the lower end of the 95 % interval above one half) the ego
    collides or its commands leave the true friction circle."""
    runs = study[study["mpc.mu_source"] == "dry"]
    bad = share(runs["ego_collision"] | (runs["friction_violations"] > 0))
    assert bad.low > 0.5, bad
