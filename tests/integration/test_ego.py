"""The ego vehicle in SUMO: inserted, driven by the MPC through speed and sublane commands."""

import json

import pandas as pd

from tests.conftest import run_cli

EGO = [
    "--set", "scenario.lateral_resolution_m=0.4", "--set", "ego.enabled=true",
    "--set", 'ego.route=["e0", "e1", "e2"]', "--set", "ego.lane=1",
    "--set", "ego.depart_speed_mps=25", "--set", "ego.v_ref_mps=30",
    "--set", "fleet.density_veh_per_km=1",
    "--set", 'road.segments=[{edge = "e3", surface = "dry"}]',
]  # fmt: skip


def test_on_a_dry_road_the_ego_settles_to_v_ref_and_the_lane_centre(tmp_path):
    out = tmp_path / "ego"
    proc = run_cli("run", *EGO, "--set", "scenario.duration_s=40", "--out", str(out), "--quiet")
    assert proc.returncode == 0, proc.stderr
    ego = pd.read_parquet(out / "ego.parquet")
    assert len(ego) == 400 and (ego["status"] == "optimal").all()
    late = ego[ego["t"] > 30]
    assert (late["vx"] - 30.0).abs().max() < 0.3
    assert late["y"].std() < 0.05 and late["vy"].abs().max() < 0.05  # centred, not weaving
    summary = json.loads((out / "summary.json").read_text())
    assert summary["friction_violations"] == 0 and not summary["ego_collision"]
    assert summary["mpc_solve_ms_p50"] > 0
    meta = json.loads((out / "meta.json").read_text())
    assert meta["ego_speed_mode"] == 0 and meta["ego_mu_source"] == "cooperative"
    vehicles = pd.read_parquet(out / "vehicles.parquet")
    assert set(vehicles.loc[vehicles["vehicle"] == "ego", "role"]) == {"ego"}


def _obstacle_run(tmp_path, source: str) -> tuple[dict, pd.DataFrame]:
    out = tmp_path / source
    proc = run_cli(
        "run", "experiments/icy_obstacle.toml", "--set", f"mpc.mu_source={source}",
        "--out", str(out), "--quiet",
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    return json.loads((out / "summary.json").read_text()), pd.read_parquet(out / "ego.parquet")


def test_icy_obstacle_needs_the_learned_friction(tmp_path):
    """Paper eq. 24: believing in a dry road on ice commands the impossible and collides; the
    true (oracle) or the fleet's cooperative μ̂ stops in time within the friction circle."""
    for source in ("oracle", "cooperative"):
        summary, ego = _obstacle_run(tmp_path, source)
        assert not summary["ego_collision"] and summary["min_gap_m"] > 0, source
        assert summary["friction_violations"] == 0, source
        assert (ego["mu_hat"][ego["mu_true"] < 0.2] < 0.2).mean() > 0.9  # it knew the ice
    summary, ego = _obstacle_run(tmp_path, "dry")
    commanded = (ego["ax_cmd"] ** 2 + ego["ay_cmd"] ** 2) ** 0.5
    assert (commanded > ego["mu_true"] * 9.81 + 1e-6).sum() == summary["friction_violations"] > 0
    assert summary["ego_collision"]
