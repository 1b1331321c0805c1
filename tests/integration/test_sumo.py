"""The SUMO adapter on real SUMO (libsumo: one simulation at a time, closed before the next)."""

import gzip
import math
import subprocess
import sys
from contextlib import contextmanager
from pathlib import Path

import libsumo
import numpy as np
import pytest

from coopest import config
from coopest.errors import BadInput
from coopest.physics.wheel import GRAVITY
from coopest.sim import nets
from coopest.sim.sumo import SumoSimulation, sumo_command
from tests.conftest import make_city_scenario

pytestmark = pytest.mark.sumo

ICE = 0.1  # μ of the highway's icy edge e3
DRY = 0.9


def experiment(*overrides: str) -> config.Experiment:
    return config.load(None, list(overrides))


@contextmanager
def simulation(tmp_path: Path, *overrides: str, **kwargs):
    sim = SumoSimulation(experiment(*overrides), tmp_path / "work", **kwargs)
    try:
        yield sim
    finally:
        sim.close()


def advance(sim: SumoSimulation, steps: int):
    """`steps` SUMO steps with friction caps, as the loop does; the observations."""
    out = []
    for _ in range(steps):
        obs = sim.step()
        sim.apply_friction_caps(obs.ids, obs.mu_true)
        out.append(obs)
    return out


# ------------------------------------------------------------------------------ networks


@pytest.mark.parametrize("net", ["highway", "ring", "interchange"])
def test_builtin_net_loads_and_runs(tmp_path, net):
    with simulation(tmp_path, f'scenario.net="{net}"') as sim:
        observations = advance(sim, 100)
        known_edges = set(libsumo.edge.getIDList())
    last = observations[-1]
    assert len(last.ids) > 50
    assert np.isfinite(last.x).all() and np.isfinite(last.y).all()
    assert (last.mu_true > 0).all() and np.isfinite(last.mu_true).all()
    assert set(last.edge_id) <= known_edges
    assert last.t == pytest.approx(10.0)


@pytest.mark.parametrize("net", ["highway", "ring", "interchange"])
def test_committed_network_is_what_its_sources_build(tmp_path, net):
    committed = nets.builtin_net(net)
    recipe = nets.RECIPES[net]
    if net == "ring":
        nets.write_ring_sources(tmp_path, nets.RING_DEFAULT_LENGTH_M)
        for source in recipe.sources:
            assert (tmp_path / source).read_text() == (committed.parent / source).read_text()
    else:
        for source in recipe.sources:
            (tmp_path / source).write_bytes((committed.parent / source).read_bytes())
    built = recipe.build(tmp_path)

    def body(path: Path) -> str:  # netconvert dates the header comment
        text = path.read_text()
        return text[text.index("-->") :]

    assert body(built) == body(committed)


def test_interchange_has_curves_junctions_and_traffic_lights(tmp_path):
    with simulation(tmp_path, 'scenario.net="interchange"') as sim:
        observations = advance(sim, 150)
        lights = libsumo.trafficlight.getIDList()
    headings = set()
    on_junction = False
    for obs in observations[1:]:
        on_junction |= any(lane.startswith(":") for lane in obs.lane_id)
    first, last = observations[50], observations[-1]
    common = sorted(set(first.ids) & set(last.ids))
    row0 = {v: i for i, v in enumerate(first.ids)}
    row1 = {v: i for i, v in enumerate(last.ids)}
    for v in common:
        dx = last.x[row1[v]] - first.x[row0[v]]
        dy = last.y[row1[v]] - first.y[row0[v]]
        if math.hypot(dx, dy) > 50:
            headings.add(round(math.degrees(math.atan2(dy, dx)) / 15))
    assert len(lights) == 2
    assert on_junction
    assert len(headings) > 4  # vehicles drive in many directions, not along one straight road


def test_ring_vehicles_circulate_with_constant_count(tmp_path):
    with simulation(tmp_path, 'scenario.net="ring"', "scenario.duration_s=150") as sim:
        observations = advance(sim, 1500)
        lap = sum(libsumo.lane.getLength(f"r{k}_0") for k in range(4))
        driven = max(libsumo.vehicle.getDistance(v) for v in observations[-1].ids)
    counts = {len(obs.ids) for obs in observations}
    assert counts == {len(observations[0].departed)}
    assert not any(obs.arrived for obs in observations)
    assert lap == pytest.approx(nets.RING_DEFAULT_LENGTH_M)
    assert driven > lap  # at least one full lap, still on the road


def test_ring_of_a_given_length_is_built_at_run_time(tmp_path):
    overrides = ('scenario.net="ring"', "scenario.ring_length_m=1200", "fleet.vehicles=40")
    with simulation(tmp_path, *overrides) as sim:
        first = sim.step()
        lanes = [libsumo.lane.getLength(f"r{k}_{i}") for k in range(4) for i in range(3)]
    assert sum(lanes) == pytest.approx(3 * 1200.0)
    assert len(first.departed) == 40


# ------------------------------------------------------------------------------ road truth


def test_highway_mu_true_shows_the_icy_stretch(tmp_path):
    with simulation(tmp_path) as sim:
        obs = advance(sim, 20)[-1]
    edge = obs.edge_id
    assert (edge == "e3").sum() > 10
    np.testing.assert_allclose(obs.mu_true[edge == "e3"], ICE)
    normal = np.isin(edge, ["e0", "e1", "e2", "e4", "e5"])
    np.testing.assert_allclose(obs.mu_true[normal], DRY)


def test_segments_override_lane_friction(tmp_path):
    overrides = (
        "road.segments=[{edge='e1', lane=1, start_m=200.0, end_m=600.0, mu=0.3}, "
        "{edge='e2', surface='snow'}]",
    )
    with simulation(tmp_path, *overrides) as sim:
        obs = advance(sim, 5)[-1]
        whole_edge = [libsumo.lane.getFriction(f"e2_{i}") for i in range(3)]
        partial = libsumo.lane.getFriction("e1_1")
    lane, pos = np.asarray(obs.lane_id), obs.lane_pos
    in_stretch = (lane == "e1_1") & (pos >= 200) & (pos < 600)
    assert in_stretch.sum() > 3
    np.testing.assert_allclose(obs.mu_true[in_stretch], 0.3)
    np.testing.assert_allclose(obs.mu_true[(lane == "e1_1") & ~in_stretch], DRY)
    np.testing.assert_allclose(obs.mu_true[obs.edge_id == "e2"], 0.25)
    assert whole_edge == [0.25] * 3  # a segment over whole lanes is SUMO's lane friction too
    assert partial == DRY


def test_timed_friction_events_take_effect(tmp_path):
    overrides = (
        "road.events=[{t_s=2.0, edge='e1', mu=0.15}, {t_s=3.0, edge='e4', lane=0, surface='snow'}]",
    )
    with simulation(tmp_path, *overrides) as sim:
        before = advance(sim, 19)[-1]  # t = 1.9 s
        mu_before = libsumo.lane.getFriction("e1_0")
        after = advance(sim, 11)[-1]  # t = 3.0 s
        mu_after = [libsumo.lane.getFriction(k) for k in ("e1_0", "e1_2", "e4_0", "e4_1")]
    assert mu_before == DRY
    np.testing.assert_allclose(before.mu_true[before.edge_id == "e1"], DRY)
    assert mu_after == [0.15, 0.15, 0.25, DRY]
    np.testing.assert_allclose(after.mu_true[after.edge_id == "e1"], 0.15)
    lane = np.asarray(after.lane_id)
    np.testing.assert_allclose(after.mu_true[lane == "e4_0"], 0.25)
    np.testing.assert_allclose(after.mu_true[lane == "e4_1"], DRY)


# ------------------------------------------------------------------------------ friction caps


def brake_to_stop(tmp_path, edge: str, *overrides: str):
    """A lone vehicle at 25 m/s told to stop on `edge`: its accelerations while braking and
    the distance it needed."""
    with simulation(tmp_path, "fleet.density_veh_per_km=0", *overrides) as sim:
        sim.insert_vehicle("probe", [edge, "e5"], depart_pos=100.0, depart_speed=25.0, lane=1)
        obs = advance(sim, 2)[-1]
        start = obs.lane_pos[0]
        sim.set_speed("probe", 0.0)
        accel, mu = [], []
        while obs.speed[0] > 0:
            prev_mu = obs.mu_true[0]  # the caps in force during the next step
            obs = advance(sim, 1)[-1]
            accel.append(obs.accel[0])
            mu.append(prev_mu)
        return np.array(accel), np.array(mu), obs.lane_pos[0] - start


def test_braking_on_ice_never_exceeds_the_friction_limit(tmp_path):
    eta = config.RoadConfig().brake_margin
    accel, mu, distance = brake_to_stop(tmp_path, "e3")
    np.testing.assert_allclose(mu, ICE)
    limit = eta * ICE * GRAVITY
    assert accel.min() >= -limit - 1e-9
    assert accel.min() == pytest.approx(-limit)  # it does brake as hard as the road allows
    # stopping distance v²/(2a) of the friction-limited deceleration (± one step of travel)
    assert distance == pytest.approx(25.0**2 / (2 * limit), abs=25.0 * 0.1)


def test_braking_on_dry_road_uses_the_vtype_deceleration(tmp_path):
    accel, mu, distance = brake_to_stop(tmp_path, "e1")
    decel = config.VehicleTypeConfig().decel_mps2
    np.testing.assert_allclose(mu, DRY)
    assert accel.min() == pytest.approx(-decel)
    assert distance == pytest.approx(25.0**2 / (2 * decel), abs=25.0 * 0.1)


def test_caps_follow_the_road_and_are_restored_on_dry_road(tmp_path):
    vt, eta = config.VehicleTypeConfig(), config.RoadConfig().brake_margin
    with simulation(tmp_path, "fleet.density_veh_per_km=0") as sim:
        sim.insert_vehicle("probe", ["e3", "e4", "e5"], depart_pos=900.0, depart_speed=20.0)
        advance(sim, 2)
        on_ice = _limits("probe")
        obs = advance(sim, 80)[-1]  # 8 s at 20 m/s: well onto e4
        edge = obs.edge_id[0]
        on_dry = _limits("probe")
    ice_cap = eta * ICE * GRAVITY
    assert on_ice == pytest.approx([ice_cap] * 4)
    assert edge == "e4"
    dry_cap = eta * DRY * GRAVITY
    expected = [vt.accel_mps2, vt.decel_mps2, min(vt.emergency_decel_mps2, dry_cap), vt.decel_mps2]
    assert on_dry == pytest.approx(expected)


def _limits(v: str) -> list[float]:
    get = libsumo.vehicle
    return [get.getAccel(v), get.getDecel(v), get.getEmergencyDecel(v), get.getApparentDecel(v)]


def approach_stopped_leader(tmp_path, *overrides: str):
    """A follower at 25 m/s heading for a vehicle stopped 300 m into e3."""
    base = ("fleet.density_veh_per_km=0", "scenario.collision_action='warn'")
    with simulation(tmp_path, *base, *overrides) as sim:
        sim.insert_vehicle("leader", ["e3", "e4", "e5"], depart_pos=300.0, lane=1)
        sim.insert_vehicle("follower", ["e2", "e3", "e4", "e5"], depart_pos=800.0, lane=1,
                           depart_speed=25.0)  # fmt: skip
        advance(sim, 1)
        sim.set_speed("leader", 0.0)
        for v in ("leader", "follower"):
            sim.set_lane_change_mode(v, 0)  # both stay in lane 1
        collisions, accel_on_ice, mu = [], [], 1.0
        for obs in advance(sim, 600):
            row = obs.ids.index("follower")
            if mu < 0.5:
                accel_on_ice.append(obs.accel[row])
            mu = obs.mu_true[row]
            collisions += obs.collisions
    return collisions, np.array(accel_on_ice)


def test_a_stopped_vehicle_on_ice_is_hit_and_the_collision_is_recorded_once(tmp_path):
    collisions, accel_on_ice = approach_stopped_leader(tmp_path)
    assert [(c.collider, c.victim) for c in collisions] == [("follower", "leader")]
    assert accel_on_ice.min() >= -0.9 * ICE * GRAVITY - 1e-9


def test_the_same_approach_on_dry_road_stops_in_time(tmp_path):
    collisions, _ = approach_stopped_leader(tmp_path, "road.segments=[{edge='e3', mu=0.9}]")
    assert collisions == []


# ------------------------------------------------------------------------------ scenarios


def test_a_foreign_sumocfg_scenario_runs(tmp_path):
    """A scenario coopest did not design: a netgenerate grid with traffic lights, gzipped,
    cars and trucks from randomTrips.py, no lane friction set anywhere."""
    cfg = make_city_scenario(tmp_path / "city")
    overrides = (f'scenario.sumocfg="{cfg}"',)
    with simulation(tmp_path, *overrides) as sim:
        observations = advance(sim, 100)
        blocker = observations[-1].ids[0]
        sim.set_speed(blocker, 0.0)  # a breakdown: whoever queues behind it gets teleported
        observations += advance(sim, 1100)
        lights = libsumo.trafficlight.getIDList()
    arrived = {v for obs in observations for v in obs.arrived}
    teleported = {v for obs in observations for v in obs.teleport_start}
    types = {t for obs in observations for t in obs.vtype}
    assert lights and len(arrived) > 20 and teleported
    assert len(types) >= 2  # cars and trucks
    for obs in observations:
        np.testing.assert_array_equal(obs.mu_true, 1.0)  # SUMO's default friction, kept


def test_same_seed_same_traffic_other_seed_other_traffic(tmp_path):
    def trace(seed: int, folder: str):
        with simulation(tmp_path / folder, f"scenario.seed={seed}") as sim:
            obs = advance(sim, 100)[-1]
        return obs.ids, obs.x, obs.speed

    a, b, c = trace(1, "a"), trace(1, "b"), trace(2, "c")
    assert a[0] == b[0]
    np.testing.assert_array_equal(a[1], b[1])
    np.testing.assert_array_equal(a[2], b[2])
    assert a[0] != c[0] or not np.array_equal(a[2], c[2])


def test_traci_backend_reads_the_same_as_libsumo(tmp_path):
    overrides = ('scenario.net="interchange"', "fleet.flow_veh_per_h=1500")
    runs = {}
    for backend in ("libsumo", "traci"):
        with simulation(tmp_path / backend, *overrides, backend=backend) as sim:
            runs[backend] = advance(sim, 60)
    for a, b in zip(runs["libsumo"], runs["traci"], strict=True):
        assert a.ids == b.ids and a.lane_id == b.lane_id
        for name in ("x", "y", "speed", "accel", "lane_pos", "mu_true"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_gui_runs_the_same_command_in_sumo_gui(tmp_path):
    s = experiment('scenario.collision_action="remove"', "scenario.lateral_resolution_m=0.8")
    headless = sumo_command(s.scenario, Path("n.net.xml"), Path("r.rou.xml"), Path("log"))
    gui = sumo_command(s.scenario, Path("n.net.xml"), Path("r.rou.xml"), Path("log"), gui=True)
    assert Path(gui[0]).name == "sumo-gui" and Path(headless[0]).name == "sumo"
    assert gui[1:] == [*headless[1:], "--start", "true", "--quit-on-end", "true"]
    flags = dict(zip(headless[1::2], headless[2::2], strict=True))
    assert flags["--collision.action"] == "remove"
    assert flags["--lateral-resolution"] == "0.8"
    assert flags["--seed"] == "1" and flags["--step-length"] == "0.1"


def test_an_ego_on_the_main_route_is_commanded_through_traci(tmp_path):
    overrides = (
        'scenario.net="ring"',
        "scenario.lateral_resolution_m=0.8",
        "scenario.duration_s=60",
        "fleet.density_veh_per_km=0",
    )
    with simulation(tmp_path, *overrides) as sim:
        route = sim.main_route()
        sim.insert_vehicle("ego", route, depart_pos=10.0, depart_speed=20.0, lane=1)
        obs = advance(sim, 1)[-1]
        assert "ego" in obs.departed
        sim.set_speed_mode("ego", 0)
        sim.set_lane_change_mode("ego", 0)
        sim.set_speed("ego", 15.0)
        lateral0 = libsumo.vehicle.getLateralLanePosition("ego")
        sim.change_sublane("ego", 0.5)
        obs = advance(sim, 30)[-1]
        row = obs.ids.index("ego")
        lateral = libsumo.vehicle.getLateralLanePosition("ego")
    assert route[:4] == ("r0", "r1", "r2", "r3")
    assert len(route) * nets.RING_DEFAULT_LENGTH_M / 4 > 60 * 50.0  # outlasts the run
    assert obs.speed[row] == pytest.approx(15.0)
    assert lateral - lateral0 == pytest.approx(0.5, abs=0.05)


# ------------------------------------------------------------------------------ bad input


def _sumocfg(folder: Path, net: str, routes: str = "") -> Path:
    cfg = folder / f"{Path(net).stem}-{routes or 'none'}.sumocfg"
    route = f'<route-files value="{routes}"/>' if routes else ""
    cfg.write_text(
        f'<configuration><input><net-file value="{net}"/>{route}</input></configuration>'
    )
    return cfg


def test_bad_inputs_raise_one_line_naming_the_file(tmp_path):
    highway = nets.builtin_net("highway")
    bad_net = tmp_path / "bad.net.xml"
    bad_net.write_text("<net><edge id='a'>")
    bad_routes = tmp_path / "bad.rou.xml"
    bad_routes.write_text("<routes><vehicle id='a' depart='0'>")
    bad_cfg = tmp_path / "bad.sumocfg"
    bad_cfg.write_text("<configuration><input>")
    cases = [
        ({"scenario.net_file": tmp_path / "missing.net.xml"}, "missing.net.xml"),
        ({"scenario.net_file": bad_net}, "bad.net.xml"),
        ({"scenario.sumocfg": bad_cfg}, "bad.sumocfg"),
        ({"scenario.sumocfg": _sumocfg(tmp_path, "bad.net.xml")}, "bad.net.xml"),
        ({"scenario.sumocfg": _sumocfg(tmp_path, str(highway), "none.rou.xml")}, "none.rou.xml"),
        ({"scenario.sumocfg": _sumocfg(tmp_path, str(highway), "bad.rou.xml")}, "bad.rou.xml"),
    ]
    for k, (change, named) in enumerate(cases):
        exp = config.replace(experiment(), **change)
        with pytest.raises(BadInput) as err:
            SumoSimulation(exp, tmp_path / f"w{k}")
        message = str(err.value)
        assert named in message and "\n" not in message, message
    exp = experiment("road.events=[{t_s=1.0, edge='nowhere', mu=0.2}]")
    with pytest.raises(BadInput, match=r"road\.events\[0\]\.edge: 'nowhere'"):
        SumoSimulation(exp, tmp_path / "w-event")
    with simulation(tmp_path) as sim:  # libsumo still starts after all of these
        assert len(advance(sim, 2)[-1].ids) > 0


def test_malformed_network_does_not_crash_the_process(tmp_path):
    """SUMO itself segfaults on a truncated .net.xml; coopest checks it first."""
    bad = tmp_path / "cut.net.xml.gz"
    data = nets.builtin_net("ring").read_bytes()
    bad.write_bytes(gzip.compress(data[: len(data) // 2]))
    code = (
        "from pathlib import Path\n"
        "from coopest import config\n"
        "from coopest.errors import BadInput\n"
        "from coopest.sim.sumo import SumoSimulation\n"
        f"exp = config.replace(config.load(None), **{{'scenario.net_file': Path({str(bad)!r})}})\n"
        "try:\n"
        f"    SumoSimulation(exp, Path({str(tmp_path / 'w')!r}))\n"
        "except BadInput as exc:\n"
        "    print(exc)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 0, done.stderr
    assert "cut.net.xml.gz: malformed XML" in done.stdout
