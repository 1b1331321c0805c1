"""Friction-aware traffic on real SUMO (model.md §13): advisories, SUMO's ssm device read back,
collisions by kind, and a user's own scenario."""

import json
import math
import xml.etree.ElementTree as ET
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pandas as pd
import pytest

from coopest.physics.wheel import GRAVITY
from tests.claims import mean
from tests.conftest import ROOT, run_cli

pytestmark = [pytest.mark.sumo, pytest.mark.long]

HIGHWAY = str(ROOT / "experiments" / "icy_highway.toml")
ICE_MU = 0.1  # e3 and w3 of sumo_nets/highway
SIGHT_M, BRAKE_MARGIN = 150.0, 0.9  # advisory.sight_m, road.brake_margin defaults
SEEDS = (1, 2, 3)
SETTINGS = ("scenario.duration_s=100", "record.ssm=true", "record.interval_s=0.5")


def advisory_speed(mu: float) -> float:
    """v_S = √(2·η·μ·g·S) (model.md §13)."""
    return math.sqrt(2 * BRAKE_MARGIN * mu * GRAVITY * SIGHT_M)


def run(tmp, name: str, *settings: str, experiment: str = HIGHWAY) -> dict:
    out = tmp / name
    done = run_cli("run", experiment, "--out", str(out), *(f"--set={s}" for s in settings))
    assert done.returncode == 0, done.stderr[-2000:]
    return {"out": out, "summary": json.loads((out / "summary.json").read_text())}


@pytest.fixture(scope="module")
def highway(tmp_path_factory):
    """The icy highway, advisory off and on at 100 % penetration, on every seed (two runs at
    a time, one SUMO per process)."""
    tmp = tmp_path_factory.mktemp("advisory")
    points = [(seed, on) for seed in SEEDS for on in (False, True)]

    def one(point):
        seed, on = point
        return run(tmp, f"s{seed}-{on}", *SETTINGS, f"scenario.seed={seed}",
                   f"advisory.enabled={str(on).lower()}")  # fmt: skip

    with ThreadPoolExecutor(max_workers=2) as pool:
        return dict(zip(points, pool.map(one, points), strict=True))


def ice_entries(vehicles: pd.DataFrame, after_s: float) -> pd.DataFrame:
    """The first recorded row on the ice of every connected vehicle that reached it after
    `after_s` (by then the fleet's map knows the ice)."""
    connected = vehicles[vehicles["role"] == "connected"]
    on_ice = connected[connected["mu_true"] <= 1.5 * ICE_MU]
    first = on_ice.sort_values("t").groupby("vehicle").head(1)
    seen_dry = connected[connected["mu_true"] > 0.5].groupby("vehicle")["t"].min()
    first = first[first["vehicle"].map(seen_dry) < first["t"]]  # came onto the ice from dry road
    return first[first["t"] > after_s]


def test_advised_vehicles_reach_the_ice_below_the_advisory_speed_and_are_released_after(highway):
    limit = advisory_speed(ICE_MU) + 1.0  # μ̂ of the map is within ~0.01 of the ice's 0.1
    shares = {}
    for on in (False, True):
        vehicles = pd.read_parquet(highway[(1, on)]["out"] / "vehicles.parquet")
        entries = ice_entries(vehicles, after_s=20.0)
        assert len(entries) >= 30, len(entries)
        shares[on] = float((entries["speed"] <= limit).mean())
        if on:
            assert entries["advised"].mean() >= 0.95
            # past the ice (the last eastbound / the last two westbound kilometres): released
            lane_edge = vehicles["lane"].str.split("_").str[0]
            past = vehicles[lane_edge.isin(["e5", "w1", "w0"]) & (vehicles["role"] == "connected")]
            was_advised = past["vehicle"].isin(vehicles.loc[vehicles["advised"], "vehicle"])
            after = past[was_advised]
            assert len(after) >= 50
            # released as soon as the vehicle knows of nothing below the dry assumption here
            # or ahead (some of its map's dry cells may look low to it: model.md §13)
            dry = 0.8  # road.dry_mu
            knows_low = (after["mu_coop"] < dry) | (after["mu_ahead"] < dry)
            assert (~knows_low).sum() >= 50
            assert not after.loc[~knows_low, "advised"].any()
            assert after["speed"].median() > limit + 5.0  # and back at highway speed
    assert shares[True] >= 0.9, shares
    assert shares[False] <= 0.5, shares  # the advisory is what slows them


def test_at_zero_penetration_the_advisory_changes_nothing(tmp_path):
    tables = []
    for on in (False, True):
        out = run(tmp_path, f"p0-{on}", "scenario.duration_s=60", "fleet.penetration=0",
                  f"advisory.enabled={str(on).lower()}")["out"]  # fmt: skip
        tables.append(pd.read_parquet(out / "vehicles.parquet"))
    off, on = tables
    assert not on["advised"].any()
    pd.testing.assert_frame_equal(off, on)


def test_advisory_lowers_collisions_and_ttc_conflicts_over_seeds(highway):
    def harm(seed: int, on: bool) -> float:
        s = highway[(seed, on)]["summary"]
        return s["collisions_lane"] + s["conflicts_ttc"]

    off = [harm(seed, False) for seed in SEEDS]
    on = [harm(seed, True) for seed in SEEDS]
    assert sum(off) > 0, off  # the ice is dangerous without advice
    change = mean([b - a for a, b in zip(off, on, strict=True)])
    assert change.value < 0, f"on − off: {change}; off {off}, on {on}"
    assert all(b <= a for a, b in zip(off, on, strict=True)), (off, on)


def test_conflicts_table_agrees_with_sumos_own_ssm_log(highway):
    out = highway[(1, False)]["out"]
    table = pd.read_parquet(out / "conflicts.parquet")
    rows = []  # SUMO's log read with the standard library (coopest reads it with sumolib)
    for conflict in ET.parse(out / "ssm.xml").getroot().iter("conflict"):
        for measure, element in (("TTC", "minTTC"), ("DRAC", "maxDRAC"), ("PET", "PET")):
            for extreme in conflict.iter(element):
                if extreme.get("value") == "NA":
                    continue
                x, y = map(float, extreme.get("position").split(","))
                t, value = round(float(extreme.get("time")), 3), float(extreme.get("value"))
                rows.append((t, conflict.get("ego"), conflict.get("foe"), measure, value, x, y))
    assert len(rows) > 0
    sumo = pd.DataFrame(rows, columns=["t", "vehicle", "foe", "measure", "value", "x", "y"])
    key = ["t", "vehicle", "foe", "measure"]
    mine = table[[*key, "value", "x", "y"]].sort_values(key).reset_index(drop=True)
    pd.testing.assert_frame_equal(mine, sumo.sort_values(key).reset_index(drop=True))
    # the lane of each conflict is a lane of its edge, on the carriageway of its direction
    assert (table["lane"].str.rsplit("_", n=1).str[0] == table["edge"]).all()
    eastbound = table["edge"].str.startswith("e")
    assert (table.loc[eastbound, "y"] < 0).all() and (table.loc[~eastbound, "y"] > 0).all()
    # the summary counts each pair of vehicles once at TTC < 1.5 s
    low = table[(table["measure"] == "TTC") & (table["value"] < 1.5)]
    pairs = {
        (*sorted((a, b)), t) for a, b, t in zip(low["vehicle"], low["foe"], low["t"], strict=True)
    }
    assert highway[(1, False)]["summary"]["conflicts_ttc"] == len(pairs)


def test_collisions_table_splits_lane_and_junction_collisions(highway):
    for (seed, on), r in highway.items():
        table = pd.read_parquet(r["out"] / "collisions.parquet")
        s = r["summary"]
        assert len(table) == s["collisions"], (seed, on)
        junction = (table["kind"] == "junction") | table["lane"].str.startswith(":")
        assert (table["junction"] == junction).all()
        assert s["collisions_junction"] == int(junction.sum())
        assert s["collisions_lane"] == int((~junction).sum())
        on_lane = table[~table["junction"]]
        assert np.all(on_lane["mu_true"] <= 1.5 * ICE_MU), on_lane  # the ice, not dry road


def test_travel_time_and_throughput_follow_the_vehicles_table(highway):
    r = highway[(1, False)]
    s = r["summary"]
    vehicles = pd.read_parquet(r["out"] / "vehicles.parquet")
    # vehicle-km: ∫ Σ v dt sampled every 0.5 s against every 0.1 s in the summary
    sampled = vehicles.groupby("t")["speed"].sum().sum() * 0.5 / 1000
    assert s["vehicle_km"] == pytest.approx(sampled, rel=0.02)
    # arrivals: the vehicles recorded before the last 5 s and never again (they left)
    last_seen = vehicles.groupby("vehicle")["t"].max()
    gone = int((last_seen < 95).sum())
    assert abs(s["arrived"] - gone) <= 0.05 * gone + 5, (s["arrived"], gone)
    assert s["throughput_veh_per_h"] == pytest.approx(s["arrived"] / 100 * 3600)
    # a trip over the whole 6 km at up to 36 m/s takes longer than 160 s: those in 100 s began
    # inside the network, so the mean is below the duration and above the shortest drive
    assert 0 < s["travel_time_mean_s"] < 100


def random_city(folder) -> tuple[str, list[str]]:
    """A user's own scenario coopest did not design: a netgenerate random network with
    traffic lights, cars and trucks from randomTrips.py; returns its .sumocfg and the ids of
    every third of its edges longer than 60 m (for the ice)."""
    import sumolib

    from coopest.sim import nets

    folder.mkdir()
    net = [nets.binary("netgenerate"), "--rand", "--rand.iterations", "40", "--seed", "5",
           "--rand.min-distance", "120", "--default.lanenumber", "2", "--default.speed", "16",
           "--tls.guess", "true", "-o", "rand.net.xml"]  # fmt: skip
    nets.run_tool(net, folder)
    for prefix, vclass, period in (("car", "passenger", "0.7"), ("truck", "truck", "4")):
        trips = [*nets.tool("randomTrips.py"), "-n", "rand.net.xml", "-o", f"{prefix}.trips.xml",
                 "--prefix", prefix, "--vehicle-class", vclass, "--period", period,
                 "--end", "90", "--seed", "11", "--validate"]  # fmt: skip
        nets.run_tool(trips, folder)
    (folder / "city.sumocfg").write_text(
        '<configuration><input><net-file value="rand.net.xml"/>'
        '<route-files value="car.trips.xml,truck.trips.xml"/></input></configuration>'
    )
    edges = sumolib.net.readNet(str(folder / "rand.net.xml")).getEdges()
    long = sorted(e.getID() for e in edges if e.getLength() > 60)
    return str(folder / "city.sumocfg"), long[::3]


def test_a_users_scenario_with_ice_runs_with_advisories_and_ssm(tmp_path):
    cfg, icy = random_city(tmp_path / "city")
    sight = 30.0  # city streets: a short sight distance makes the advice bind below 16 m/s
    experiment = tmp_path / "city.toml"
    segments = "".join(f'[[road.segments]]\nedge = "{e}"\nsurface = "ice"\n\n' for e in icy)
    experiment.write_text(
        f'[scenario]\nname = "city"\nduration_s = 120.0\nsumocfg = "{cfg}"\n\n'
        "[fleet]\npenetration = 0.5\n\n"
        f"[advisory]\nenabled = true\nsight_m = {sight}\n\n"
        "[record]\ninterval_s = 1.0\nssm = true\n\n" + segments
    )
    r = run(tmp_path, "run", experiment=str(experiment))
    s, out = r["summary"], r["out"]
    vehicles = pd.read_parquet(out / "vehicles.parquet")
    assert vehicles["vehicle"].str.startswith("truck").any()
    conflicts = pd.read_parquet(out / "conflicts.parquet")
    collisions = pd.read_parquet(out / "collisions.parquet")
    assert list(conflicts.columns) == ["t", "vehicle", "foe", "measure", "value", "edge", "lane",
                                       "x", "y"]  # fmt: skip
    assert len(conflicts) > 0 and set(conflicts["measure"]) <= {"TTC", "DRAC", "PET"}
    assert s["collisions_lane"] + s["collisions_junction"] == s["collisions"] == len(collisions)
    assert s["advised_vehicles"] > 0
    # on the ice, advised vehicles keep to the speed to sight (those that learn of an icy
    # street on entering it brake gently down to it); unaware ones do not
    ice = vehicles[(vehicles["mu_true"] <= 0.15) & (vehicles["speed"] > 0.5)]
    advised = ice[ice["advised"]]
    unaware = ice[ice["role"] == "unconnected"]
    assert len(advised) >= 20 and len(unaware) >= 20, (len(advised), len(unaware))
    v_sight = math.sqrt(2 * BRAKE_MARGIN * 0.1 * GRAVITY * sight)
    assert advised["speed"].quantile(0.75) <= v_sight + 0.5, advised["speed"].describe()
    assert unaware["speed"].quantile(0.75) > v_sight + 2.0, unaware["speed"].describe()
