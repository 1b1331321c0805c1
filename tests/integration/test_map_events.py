"""Friction events under the map (model.md §12, "Changes of the road"), on real SUMO over
several seeds: at T a dry kilometre of the highway (e1) turns icy and the icy one (e3) thaws;
the union map learns each changed cell once two vehicles whose data claim the change have
crossed it, which bounds the time the fleet needs: the bound is computed from each run's own
traffic (when the second connected vehicle that entered the cell after T left it), not from
what the map printed."""

import numpy as np
import pandas as pd
import pytest

from tests import claims
from tests.conftest import run_cli

pytestmark = [pytest.mark.sumo, pytest.mark.long]

EVENT_S = 15.0
DURATION_S = 40.0
CELL_M = 50.0  # map.cell_length_m
CARRY_S = 1.0  # map.carry_period_s
MAP_ROWS_S = 1.0  # record.map_interval_s below
ROWS_S = 0.5  # record.interval_s below
SEEDS = (1, 2, 3, 4)
EVENTS = f"""
[scenario]
name = "map_events"
duration_s = {DURATION_S}
net = "highway"

[fleet]
density_veh_per_km = 10.0
flow_veh_per_h = 1200.0

[[road.events]]
t_s = {EVENT_S}
edge = "e1"
mu = 0.1

[[road.events]]
t_s = {EVENT_S}
edge = "e3"
mu = 0.9

[record]
interval_s = {ROWS_S}
map_interval_s = {MAP_ROWS_S}
edges = false
"""
# (edge, kilometre of the highway it covers eastbound, when a cell's union μ̂ shows the change)
CHANGES = (
    ("e1", 1, lambda mu: mu <= 0.3 * 1.3),  # frozen: warns (model.md §12, warned entries)
    ("e3", 3, lambda mu: mu >= 0.5),  # thawed: no longer low friction
)


def cell_times(folder) -> pd.DataFrame:
    """Per changed cell: `learned` [s after T] (first map row showing the change, inf: never),
    `first_row` [s after T] (the first recorded row of a connected vehicle in the cell at or
    after T) and `bound` [s after T]: the second connected vehicle that entered the cell after T has
    left it (its last row in the cell + one recording interval), + the carry period in which
    its claim is published, + the map's recording interval."""
    cells = pd.read_parquet(folder / "map.parquet")
    vehicles = pd.read_parquet(folder / "vehicles.parquet")
    vehicles = vehicles[vehicles["role"] != "unconnected"]
    out = []
    for edge, km, shows_change in CHANGES:
        rows = vehicles[vehicles["lane"].str.startswith(f"{edge}_")]
        lane = rows["lane"].str.rsplit("_", n=1).str[1].astype(int)
        cell_bin = ((rows["x"] - 1000.0 * km) // CELL_M).astype(int)  # eastbound: along x
        after = cells[(cells["edge"] == edge) & (cells["t"] >= EVENT_S)]
        for (k, b), cell in after.groupby(["lane", after["start_m"] // CELL_M]):
            mine = rows[(lane == k) & (cell_bin == int(b))]
            visits = mine.groupby("vehicle")["t"].agg(["min", "max"])
            exits = np.sort(visits.loc[visits["min"] > EVENT_S, "max"].to_numpy()) + ROWS_S
            shown = cell.loc[shows_change(cell["mu_union"]), "t"]
            driven = mine.loc[mine["t"] >= EVENT_S, "t"]
            out.append(
                {
                    "edge": edge,
                    "learned": shown.min() - EVENT_S if len(shown) else np.inf,
                    "first_row": driven.min() - EVENT_S if len(driven) else np.inf,
                    "bound": exits[1] - EVENT_S + CARRY_S + MAP_ROWS_S
                    if len(exits) > 1
                    else np.nan,
                }
            )
    return pd.DataFrame(out)


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[int, pd.DataFrame]:
    base = tmp_path_factory.mktemp("events")
    (base / "events.toml").write_text(EVENTS)
    out = {}
    for seed in SEEDS:
        folder = base / f"seed{seed}"
        proc = run_cli("run", str(base / "events.toml"), "--seed", str(seed), "--out",
                       str(folder), "--quiet")  # fmt: skip
        assert proc.returncode == 0, proc.stderr
        out[seed] = cell_times(folder)
    return out


def changed_cells(runs, edge: str) -> list[pd.DataFrame]:
    return [cells[cells["edge"] == edge] for cells in runs.values()]


@pytest.mark.parametrize("edge", ["e1", "e3"], ids=["freeze", "thaw"])
def test_no_cell_shows_a_change_before_a_vehicle_has_driven_it_since(runs, edge):
    """Causality: the map learns from the vehicles' data only (not from the road truth), so a
    cell shows the change no earlier than the first row of a vehicle in it after T (minus one
    recording interval: the vehicle may have entered just after the previous row)."""
    for cells in changed_cells(runs, edge):
        assert (cells["learned"] >= cells["first_row"] - ROWS_S).all(), cells
        assert np.isfinite(cells["learned"]).mean() >= 0.5  # and it does learn most of them


@pytest.mark.parametrize("edge", ["e1", "e3"], ids=["freeze", "thaw"])
def test_the_fleet_learns_a_change_of_the_road_within_two_crossings(runs, edge):
    """model.md §12: two claims of a change supersede a cell's older entries, so the union map
    should show the change once the second vehicle that drove the cell after T has left it
    (and published its claim): the median over the changed cells of the learn time ≤ the
    median of their two-crossing bounds, on every seed."""
    margins = []
    for cells in changed_cells(runs, edge):
        crossed = cells[cells["bound"].notna()]
        assert len(crossed) >= 30  # most of the 60 cells of the kilometre were crossed twice
        margins.append(np.median(crossed["bound"]) - np.median(crossed["learned"]))
    assert min(margins) >= 0.0, claims.mean(margins)
