"""The SUMO adapter (model.md §2, §3): start SUMO, step it, read every vehicle in bulk, make
friction physical (friction-limited accel/decel) and apply timed friction events.

This module and its siblings in coopest/sim/ are the only code that imports libsumo / traci /
sumolib. One libsumo simulation per process (a libsumo limit): close() one before starting the
next. `gui=True` runs the same command in sumo-gui over TraCI instead.

Per SUMO step the loop does::

    obs = sim.step()                                # simulationStep, due friction events, bulk read
    ...                                             # physics, estimation, consensus on obs
    sim.apply_friction_caps(obs.ids, obs.mu_true)   # caps for the next step

Time: `Observation.t` and friction event times count from the start of the run (SUMO's begin
time, 0 for generated scenarios, whatever a .sumocfg says otherwise).
"""

from __future__ import annotations

import contextlib
import gzip
import math
import os
import subprocess
import xml.etree.ElementTree as ET
import xml.parsers.expat
from collections.abc import Sequence
from itertools import pairwise
from pathlib import Path

import libsumo
import numpy as np
import traci
import traci.constants as tc
from traci.exceptions import FatalTraCIError, TraCIException

from coopest.config import Experiment, ScenarioConfig, friction_of
from coopest.errors import BadInput
from coopest.physics.wheel import GRAVITY
from coopest.road import RoadTruth
from coopest.sim import nets
from coopest.sim.demand import RoadGraph, write_demand
from coopest.sim.routes import RouteTable
from coopest.sim.ssm import read_conflicts, ssm_options
from coopest.traffic import OBSTACLE_ID, Collision, Conflicts, EgoPose, Observation

_DEMAND_STREAM = 0x5D3A  # seeds the demand generator apart from the loop's streams
_FASTEST_MPS = 50.0  # no vehicle laps a ring faster (180 km/h)
_TRACI_VARS = (
    tc.VAR_POSITION,
    tc.VAR_SPEED,
    tc.VAR_ACCELERATION,
    tc.VAR_LANE_ID,
    tc.VAR_LANEPOSITION,
)
# What friction limits (model.md §3): accel, decel and emergency decel, and the apparent decel
# that other drivers assume of the vehicle (SUMO's default makes it equal to decel; left at the
# dry value, followers on ice would expect their leader to brake harder than ice allows and
# crawl at a fraction of the speed their own gap permits).
_CAPPED = ("Accel", "Decel", "EmergencyDecel", "ApparentDecel")


def _raw_getter(name: str):
    """libsumo's SWIG function vehicle_get<name>, else the public libsumo.vehicle.get<name>."""
    raw = getattr(getattr(libsumo, "_libsumo", None), f"vehicle_get{name}", None)
    return raw or getattr(libsumo.vehicle, f"get{name}")


_get_position, _get_speed, _get_acceleration, _get_lane_id, _get_lane_position = map(
    _raw_getter, ("Position", "Speed", "Acceleration", "LaneID", "LanePosition")
)
_get_route_index = _raw_getter("RouteIndex")
_SUMO_ERRORS = (libsumo.TraCIException, libsumo.FatalTraCIError, TraCIException, FatalTraCIError)


class SumoSimulation:
    """One SUMO run of an experiment.

    Parameters
    ----------
    exp : the experiment (scenario, road, fleet sections are used here).
    workdir : a folder this object owns: generated routes, the run-time ring, sumo.log.
    gui : run sumo-gui over TraCI instead of libsumo.
    backend : "libsumo" (default) or "traci" (implied by gui; without gui it runs the plain
        `sumo` binary over TraCI, which is what tests use to check the TraCI read path).
    """

    def __init__(self, exp: Experiment, workdir: Path, gui: bool = False, backend: str = "libsumo"):
        self.exp = exp
        self.workdir = Path(workdir)
        self.workdir.mkdir(parents=True, exist_ok=True)
        self.log_file = self.workdir / "sumo.log"
        self.ssm_log = self.workdir / "ssm.xml" if exp.record.ssm else None
        self.use_traci = gui or backend == "traci"
        self.main_file, self.net_file, routes = self._scenario_files()
        self.command = sumo_command(
            exp.scenario, self.net_file, routes, self.log_file, gui, _lane_change_duration(exp)
        )
        if self.ssm_log is not None:
            rec = exp.record
            self.command += ssm_options(
                rec.ssm_measures, rec.ssm_probability, rec.ssm_range_m, self.ssm_log
            )
        self._main_route: tuple[str, ...] | None = None
        self._sumo = self._start()
        try:
            self.sumo_version = self._sumo.getVersion()[1]
            self.begin_s = self._sumo.simulation.getTime()
            self.road = self._read_road()
            self._events = self._resolve_events()
            self._check_ego_lanes()
        except BaseException:
            self.close()  # one libsumo per process: never leave a half-started one behind
            raise
        self._next_event = 0
        self._vtype_of: dict[str, str] = {}
        self._limits_of_type: dict[str, tuple[float, ...]] = {}
        self._obs_ids: tuple[str, ...] = ()
        self._obs_vtypes: tuple[str, ...] = ()
        self._cap_ids: tuple[str, ...] = ()
        self._cap_base = np.empty((0, len(_CAPPED)))
        self._cap_applied = np.empty((0, len(_CAPPED)))
        self._colliding: set[tuple[str, str]] = set()
        self._drive_of_type: dict[str, tuple[float, float]] = {}  # vType → maxSpeed, tau
        self._advised: dict[str, tuple[float, float]] = {}  # vehicle → applied maxSpeed, tau
        self._lane_shape: dict[str, tuple[float, int, bool]] = {}  # by lane id: pose() parts
        self._size_of: dict[str, tuple[float, float]] = {}  # by vehicle id: length, width [m]
        self._lane_row_of: dict[tuple[str, int], int] = {}  # (edge, lane number) → road row
        self._vehicle_route: dict[str, int] = {}  # by vehicle id: its route in the table
        self._route_table = RouteTable(self.road.edge_length)
        self.apply_friction_events(0.0)

    # ------------------------------------------------------------------------ start-up

    def _scenario_files(self) -> tuple[Path, Path, Path | None]:
        """(file named in errors, network file, generated route file or None)."""
        s = self.exp.scenario
        if s.ring_length_m and (s.net != "ring" or s.net_file or s.sumocfg):
            raise BadInput("scenario.ring_length_m: only for net = ring (no net_file, no sumocfg)")
        if s.sumocfg is not None:
            if self.exp.ego.enabled and self.exp.ego.obstacle_edge:
                raise BadInput("ego.obstacle_edge: not available with scenario.sumocfg")
            return s.sumocfg, _net_of_sumocfg(s.sumocfg), None
        if s.net_file is not None:
            net = s.net_file
        elif s.ring_length_m:
            net = nets.build_ring(self.workdir / "ring", s.ring_length_m)
        else:
            net = nets.builtin_net(s.net)
        _check_well_formed(net)
        rng = np.random.default_rng([s.seed, _DEMAND_STREAM])
        demand = write_demand(
            net,
            self.exp.fleet,
            s.duration_s,
            rng,
            self.workdir / "demand.rou.xml",
            self.exp.road.brake_margin,
        )
        return net, net, self._with_obstacle(demand.route_file)

    def _with_obstacle(self, routes: Path) -> Path | str:
        """The route files: the generated demand, plus the experiment's obstacle (a vehicle
        stopped or slow in the ego's way) in a file of its own. It is inserted at t = 0 with
        SUMO's insertion checks off: on ice no follower could stop for a standing vehicle, so
        SUMO would otherwise refuse to insert it for ever."""
        ego = self.exp.ego
        if not (ego.enabled and ego.obstacle_edge):
            return routes
        obstacle = self.workdir / "obstacle.rou.xml"
        obstacle.write_text(
            "<routes>\n"
            f'  <vehicle id="{OBSTACLE_ID}" depart="0" departLane="{ego.obstacle_lane}" '
            f'departPos="{ego.obstacle_pos_m:g}" departSpeed="{ego.obstacle_speed_mps:g}" '
            'insertionChecks="none">\n'
            f'    <route edges="{ego.obstacle_edge}"/>\n'
            "  </vehicle>\n</routes>\n",
            encoding="utf-8",
        )
        return f"{routes},{obstacle}"

    def _start(self):
        os.environ["SUMO_HOME"] = str(nets.SUMO_HOME)  # SUMO finds its XML schemata there
        try:
            if self.use_traci:
                # a port of ours: a SUMO that dies at start-up (sumo-gui without a usable
                # display) is reported at once, not started again on port after port
                port = traci.getFreeSocketPort()
                traci.start(self.command, port=port, stdout=subprocess.DEVNULL)
                return traci
            libsumo.start(self.command)
            return libsumo
        except _SUMO_ERRORS as exc:
            raise BadInput(f"{self.main_file}: SUMO cannot load it: {self._why(exc)}") from None

    def _why(self, exc: Exception) -> str:
        """One line: SUMO's last error report in sumo.log (consecutive error lines and the
        indented lines after them), else the exception text."""
        text = self.log_file.read_text(errors="replace") if self.log_file.exists() else ""
        report: list[str] = []
        in_report = False
        for line in text.splitlines():
            is_error, continues = line.startswith("Error:"), line[:1].isspace()
            if is_error and not in_report:
                report = []
            if is_error or (in_report and continues):
                report.append(line.removeprefix("Error:").strip())
            in_report = is_error or (in_report and continues)
        report = [r for r in report if r] or [ln.strip() for ln in str(exc).splitlines()]
        return " ".join(r for r in report if r)[:300] or type(exc).__name__

    def _read_road(self) -> RoadTruth:
        """Lane friction read once from SUMO, overridden by the experiment's segments."""
        lane_api = self._sumo.lane
        lanes = lane_api.getIDList()
        edges = [lane_api.getEdgeID(k) for k in lanes]
        road_edges = [
            self._leads_to(k) if k.startswith(":") else e for k, e in zip(lanes, edges, strict=True)
        ]
        road = RoadTruth(
            lanes,
            edges,
            [lane_api.getLength(k) for k in lanes],
            [lane_api.getFriction(k) for k in lanes],
            self.exp.road.segments,
            road_edges,
        )
        # a segment over a whole lane is also SUMO's friction of that lane (sumo-gui shows it)
        for i, seg in enumerate(self.exp.road.segments):
            for row in road.lanes_of(seg.edge, seg.lane, f"road.segments[{i}]"):
                if seg.start_m <= 0 and seg.end_m >= road.lane_length[row]:
                    lane_api.setFriction(road.lane_ids[row], friction_of(seg))
        return road

    def _leads_to(self, lane: str) -> str:
        """The normal edge a junction lane leads to (itself when it leads nowhere)."""
        here = lane
        for _ in range(8):
            links = self._sumo.lane.getLinks(here)
            if not links:
                break
            here = links[0][0]
            if not here.startswith(":"):
                return self._sumo.lane.getEdgeID(here)
        return self._sumo.lane.getEdgeID(lane)

    def _resolve_events(self) -> list[tuple[float, np.ndarray, float]]:
        events = [
            (ev.t_s, self.road.lanes_of(ev.edge, ev.lane, f"road.events[{i}]"), friction_of(ev))
            for i, ev in enumerate(self.exp.road.events)
        ]
        return sorted(events, key=lambda e: e[0])

    def _check_ego_lanes(self) -> None:
        """The ego's lane exists on the first edge of its route, and the obstacle's on its edge
        (SUMO would refuse the insertion in the middle of the run)."""
        ego = self.exp.ego
        if not ego.enabled:
            return
        first = ego.route[0] if ego.route else self.main_route()[0]
        places = [("ego.lane", first, ego.lane)]
        if ego.obstacle_edge:
            places.append(("ego.obstacle_lane", ego.obstacle_edge, ego.obstacle_lane))
        for key, edge, lane in places:
            if edge not in self.road.edge_row:
                raise BadInput(f"{key}: its edge {edge!r} is not an edge of the network")
            lanes = self._sumo.edge.getLaneNumber(edge)
            if lane >= lanes:
                raise BadInput(f"{key}: {lane} is beyond the {lanes} lanes of edge {edge!r}")

    # ------------------------------------------------------------------------ per step

    def step(self) -> Observation:
        """One simulationStep, the friction events now due, then every vehicle in bulk."""
        sim = self._sumo.simulation
        try:
            self._sumo.simulationStep()
        except _SUMO_ERRORS as exc:
            raise BadInput(f"{self.main_file}: SUMO stopped: {self._why(exc)}") from None
        t = sim.getTime() - self.begin_s
        self.apply_friction_events(t)
        departed = sim.getDepartedIDList()
        self._note_departures(departed)
        ids = self._sumo.vehicle.getIDList()
        xy, speed, accel, lane_id, lane_pos = (
            self._read_traci(ids) if self.use_traci else self._read_libsumo(ids)
        )
        road = self.road
        lane = road.rows(lane_id)
        if ids != self._obs_ids:
            self._obs_ids = ids
            self._obs_vtypes = tuple(self._vtype(v) for v in ids)
        return Observation(
            t=t,
            ids=ids,
            x=xy[:, 0],
            y=xy[:, 1],
            speed=speed,
            accel=accel,
            lane_id=lane_id,
            lane=lane,
            lane_index=road.lane_number[lane],
            edge=road.lane_edge[lane],
            lane_pos=lane_pos,
            road_edge=road.lane_road_edge[lane],
            road_pos=np.where(road.lane_on_junction[lane], 0.0, lane_pos),
            vtype=self._obs_vtypes,
            mu_true=road.mu(lane, lane_pos),
            departed=departed,
            arrived=sim.getArrivedIDList(),
            teleport_start=sim.getStartingTeleportIDList(),
            teleport_end=sim.getEndingTeleportIDList(),
            collisions=self._new_collisions(sim.getCollisions()),
            edge_ids=road.edge_ids,
        )

    def bare_step(self) -> None:
        """One simulationStep and nothing else: the reference cost of `coopest bench`."""
        self._sumo.simulationStep()

    def _new_collisions(self, reported) -> tuple[Collision, ...]:
        """The collisions that began in this step (SUMO reports one every step it lasts)."""
        pairs = {(c.collider, c.victim) for c in reported}
        new = tuple(
            self._collision(c) for c in reported if (c.collider, c.victim) not in self._colliding
        )
        self._colliding = pairs
        return new

    def _collision(self, c) -> Collision:
        row = self.road.rows((c.lane,))
        mu = float(self.road.mu(row, np.array([c.pos]))[0])
        return Collision(
            c.collider,
            c.victim,
            c.colliderType,
            c.victimType,
            c.colliderSpeed,
            c.victimSpeed,
            c.type,
            c.lane,
            c.pos,
            mu,
        )

    def _read_libsumo(self, ids: tuple[str, ...]):
        """Plain getters mapped over the id list: the fastest bulk read with libsumo (measured:
        faster than subscriptions; the SWIG functions without their Python wrappers save a
        further third)."""
        n = len(ids)
        xy = np.array(list(map(_get_position, ids)), dtype=float).reshape(n, 2)
        speed = np.fromiter(map(_get_speed, ids), float, n)
        accel = np.fromiter(map(_get_acceleration, ids), float, n)
        lane_id = tuple(map(_get_lane_id, ids))
        lane_pos = np.fromiter(map(_get_lane_position, ids), float, n)
        return xy, speed, accel, lane_id, lane_pos

    def _read_traci(self, ids: tuple[str, ...]):
        """Variable subscriptions (one per vehicle, made at departure): the bulk read over TCP."""
        results = self._sumo.vehicle.getAllSubscriptionResults()
        rows = [results[v] for v in ids]
        n = len(ids)
        xy = np.array([r[tc.VAR_POSITION] for r in rows], dtype=float).reshape(n, 2)
        speed = np.fromiter((r[tc.VAR_SPEED] for r in rows), float, n)
        accel = np.fromiter((r[tc.VAR_ACCELERATION] for r in rows), float, n)
        lane_id = tuple(r[tc.VAR_LANE_ID] for r in rows)
        lane_pos = np.fromiter((r[tc.VAR_LANEPOSITION] for r in rows), float, n)
        return xy, speed, accel, lane_id, lane_pos

    def _note_departures(self, departed: Sequence[str]) -> None:
        vehicle = self._sumo.vehicle
        for v in departed:
            self._vtype_of[v] = vehicle.getTypeID(v)
            self._vehicle_route.pop(v, None)  # a new vehicle of a reused id
            if self.use_traci:
                vehicle.subscribe(v, _TRACI_VARS)

    def routes_ahead(
        self,
        vehicle_ids: Sequence[str],
        lane_pos: np.ndarray,
        internal: np.ndarray,
        preview_m: float,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Each vehicle's route ahead within `preview_m` as a CSR (indptr, edge indices, start
        distances [m]; coopest.consensus.inputs.Places): the edges from the current one (or,
        on a junction lane, the next one) with the distance from the vehicle to their start
        along the route. Junction lanes between the edges are not counted (a few metres). The
        whole fleet in one pass over the table of routes (coopest.sim.routes)."""
        get_index = self._sumo.vehicle.getRouteIndex if self.use_traci else _get_route_index
        n = len(vehicle_ids)
        try:  # every route already read (the common case): plain lookups, ≈ 3× faster
            route = np.fromiter(map(self._vehicle_route.__getitem__, vehicle_ids), np.int64, n)
        except KeyError:
            route = np.fromiter(map(self._route_of, vehicle_ids), np.int64, n)
        index = np.fromiter(map(get_index, vehicle_ids), np.int64, n)
        return self._route_table.ahead(route, index, lane_pos, internal, preview_m)

    def edge_lengths(self) -> np.ndarray:
        """The length [m] of every edge, by the observation's edge index."""
        return self.road.edge_length

    def mean_friction(
        self, edges: np.ndarray, lanes: np.ndarray, start_m: np.ndarray, end_m: np.ndarray
    ) -> np.ndarray:
        return self.road.mean_mu(edges, lanes, start_m, end_m)

    def _route_of(self, vehicle_id: str) -> int:
        """A vehicle's route id in the route table (read from SUMO once per vehicle)."""
        route = self._vehicle_route.get(vehicle_id)
        if route is None:
            edges = self._sumo.vehicle.getRoute(vehicle_id)
            route = self._route_table.id_of(tuple(self.road.edge_row[e] for e in edges))
            self._vehicle_route[vehicle_id] = route
        return route

    def _vtype(self, vehicle_id: str) -> str:
        if vehicle_id not in self._vtype_of:  # departed before a step we saw (never in a run)
            self._vtype_of[vehicle_id] = self._sumo.vehicle.getTypeID(vehicle_id)
        return self._vtype_of[vehicle_id]

    def _type_limits(self, type_id: str) -> tuple[float, ...]:
        """The vType's dry-road values [m/s²] of the capped quantities (_CAPPED order)."""
        if type_id not in self._limits_of_type:
            vt = self._sumo.vehicletype
            self._limits_of_type[type_id] = tuple(
                getattr(vt, f"get{name}")(type_id) for name in _CAPPED
            )
        return self._limits_of_type[type_id]

    # ------------------------------------------------------------------------ friction

    def apply_friction_caps(self, ids: Sequence[str], mu_true: np.ndarray) -> None:
        """Friction-limited traffic (model.md §3): each vehicle's accel, decel, emergency decel
        (and apparent decel) become min(vType value, η·μ_true·g) [m/s²]; vehicles back on
        better road get their vType values again. TraCI is called only for the values that
        change. A vehicle with NaN μ_true (on no lane) keeps its vType values."""
        ids = tuple(ids)
        if ids != self._cap_ids:
            self._realign_caps(ids)
        limit = self.exp.road.brake_margin * np.asarray(mu_true, dtype=float) * GRAVITY
        new = np.fmin(self._cap_base, limit[:, None])
        changed = new != self._cap_applied
        vehicle = self._sumo.vehicle
        for column, name in enumerate(_CAPPED):
            setter = getattr(vehicle, f"set{name}")
            for row in np.flatnonzero(changed[:, column]):
                setter(ids[row], float(new[row, column]))
        self._cap_applied = new

    def _realign_caps(self, ids: tuple[str, ...]) -> None:
        """Carry the applied caps over to a new id list; a new vehicle has its vType values."""
        old_row = {v: k for k, v in enumerate(self._cap_ids)}
        rows = np.fromiter((old_row.get(v, -1) for v in ids), np.int64, len(ids))
        base = np.array([self._type_limits(self._vtype(v)) for v in ids], dtype=float)
        base = base.reshape(len(ids), len(_CAPPED))
        known = rows >= 0
        applied = base.copy()
        applied[known] = self._cap_applied[rows[known]]
        self._cap_ids, self._cap_base, self._cap_applied = ids, base, applied

    def apply_advisories(
        self,
        ids: Sequence[str],
        max_speed: np.ndarray,
        headway_factor: np.ndarray,
        max_tau_s: float,
    ) -> None:
        """Advisories (model.md §13) as the vehicles' own maxSpeed and tau (TraCI setMaxSpeed,
        setTau: the driver model still follows its leader, within the friction caps); the cap
        is rounded to 0.1 m/s so that TraCI is called only when it changes. Vehicles no
        longer advised get their vType's values back."""
        wanted = {}
        for v, cap, factor in zip(ids, max_speed.tolist(), headway_factor.tolist(), strict=True):
            type_speed, type_tau = self._type_drive(self._vtype(v))
            speed = min(type_speed, round(cap, 1))
            wanted[v] = (speed, max(type_tau, min(type_tau * factor, max_tau_s)))
        present = set(self._obs_ids)
        released = {
            v: self._type_drive(self._vtype(v))
            for v in self._advised.keys() - wanted.keys()
            if v in present
        }
        vehicle = self._sumo.vehicle
        for v, (speed, tau) in (wanted | released).items():
            before = self._advised.get(v)
            if before is None or before[0] != speed:
                vehicle.setMaxSpeed(v, speed)
            if before is None or before[1] != tau:
                vehicle.setTau(v, tau)
        self._advised = wanted

    def _type_drive(self, type_id: str) -> tuple[float, float]:
        """The vType's maxSpeed [m/s] and tau [s]."""
        if type_id not in self._drive_of_type:
            vt = self._sumo.vehicletype
            self._drive_of_type[type_id] = (vt.getMaxSpeed(type_id), vt.getTau(type_id))
        return self._drive_of_type[type_id]

    def apply_friction_events(self, t: float) -> int:
        """Apply the timed friction events due at time `t` [s since the start] (SUMO's lane
        friction via lane.setFriction, and the road truth); returns how many were applied."""
        applied = 0
        while (
            self._next_event < len(self._events) and self._events[self._next_event][0] <= t + 1e-9
        ):
            _, rows, mu = self._events[self._next_event]
            for row in rows:
                self._sumo.lane.setFriction(self.road.lane_ids[row], mu)
            self.road.set_lane_mu(rows, mu)
            self._next_event += 1
            applied += 1
        return applied

    # ------------------------------------------------------------------------ the ego

    def main_route(self) -> tuple[str, ...]:
        """The network's main route (ego.route empty): a ring's cycle, repeated to outlast the
        run at any speed up to _FASTEST_MPS, else the through route between the entry and the
        exit farthest apart."""
        if self._main_route is None:
            graph = RoadGraph.read(self.net_file)
            route = tuple(graph.main_route())
            if graph.cycle_from(route[0]) is not None:
                lap = sum(graph.length(e) for e in route)
                route *= math.ceil(self.exp.scenario.duration_s * _FASTEST_MPS / lap) + 1
            self._main_route = route
        return self._main_route

    def insert_vehicle(
        self,
        vehicle_id: str,
        route: Sequence[str],
        type_id: str = "DEFAULT_VEHTYPE",
        depart_pos: float = 0.0,
        depart_speed: float = 0.0,
        lane: int = 0,
    ) -> None:
        """Insert a vehicle now on `route` (edge ids); it is in the next observation. SUMO
        would delay a vehicle added through TraCI until its insertion checks pass (on a dense
        ring: for ever), so it is moved onto its place at once, as the obstacle is inserted
        with the checks off."""
        route_id = f"{vehicle_id}:route"
        self._sumo.route.add(route_id, list(route))
        self._sumo.vehicle.add(
            vehicle_id,
            route_id,
            typeID=type_id,
            depart="now",
            departLane=str(lane),
            departPos=f"{depart_pos:g}",
            departSpeed=f"{depart_speed:g}",
        )
        x, y = self._sumo.simulation.convert2D(route[0], depart_pos, lane)
        self._sumo.vehicle.moveToXY(vehicle_id, route[0], lane, x, y, keepRoute=1)

    def copy_vtype(self, base: str, new: str, max_speed_lat_mps: float) -> None:
        """A vType `new` like `base` with its own lateral speed limit (the ego's)."""
        self._sumo.vehicletype.copy(base, new)
        self._sumo.vehicletype.setMaxSpeedLat(new, max_speed_lat_mps)

    def pose(self, vehicle_id: str) -> EgoPose:
        """Lateral place on the road of one vehicle (the ego's MPC frame)."""
        v = self._sumo.vehicle
        lane_id = v.getLaneID(vehicle_id)
        if lane_id not in self._lane_shape:
            edge = self._sumo.lane.getEdgeID(lane_id)
            on_junction = edge.startswith(":")
            lanes = 1 if on_junction else self._sumo.edge.getLaneNumber(edge)
            self._lane_shape[lane_id] = (self._sumo.lane.getWidth(lane_id), lanes, on_junction)
        width, lanes, on_junction = self._lane_shape[lane_id]
        if vehicle_id not in self._size_of:
            self._size_of[vehicle_id] = (v.getLength(vehicle_id), v.getWidth(vehicle_id))
        length, vehicle_width = self._size_of[vehicle_id]
        return EgoPose(
            lateral_offset_m=v.getLateralLanePosition(vehicle_id),
            lane_index=v.getLaneIndex(vehicle_id),
            lane_width_m=width,
            lanes=lanes,
            length_m=length,
            width_m=vehicle_width,
            on_junction=on_junction,
        )

    def lengths(self, type_ids: Sequence[str]) -> np.ndarray:
        """Vehicle length [m] per vType id."""
        length = {t: self._sumo.vehicletype.getLength(t) for t in set(type_ids)}
        return np.array([length[t] for t in type_ids], dtype=float)

    def lateral_offsets(self, vehicle_ids: Sequence[str]) -> np.ndarray:
        """Each vehicle's lateral offset from its lane centre [m], left positive."""
        get = self._sumo.vehicle.getLateralLanePosition
        return np.fromiter(map(get, vehicle_ids), float, len(vehicle_ids))

    def route_offsets(self, route: Sequence[str]) -> np.ndarray:
        """Where each edge of `route` starts along it [m]: SUMO's driving distance from the
        start of one edge to the start of the next (the junction lane between them included)."""
        distance = self._sumo.simulation.getDistanceRoad
        step = {pair: distance(pair[0], 0.0, pair[1], 0.0, True) for pair in set(pairwise(route))}
        gaps = [step[pair] for pair in pairwise(route)]
        return np.concatenate([[0.0], np.cumsum(gaps)])

    def road_mu(self, edges: Sequence[str], positions: np.ndarray, lanes: np.ndarray) -> np.ndarray:
        """The true peak friction [-] at `positions` [m] along `edges` on lane numbers `lanes`
        (clipped to the edge's lanes and length), from the road truth."""
        road = self.road
        rows = []
        for edge, lane in zip(edges, np.asarray(lanes, int).tolist(), strict=True):
            key = (edge, lane)
            if key not in self._lane_row_of:
                on_edge = road.lanes_of(edge)
                numbers = road.lane_number[on_edge]
                pick = on_edge[np.argmin(np.abs(numbers - min(max(lane, 0), numbers.max())))]
                self._lane_row_of[key] = int(pick)
            rows.append(self._lane_row_of[key])
        return road.mu(np.array(rows, dtype=np.int64), np.asarray(positions, float))

    def set_speed(self, vehicle_id: str, speed: float) -> None:
        """Command a speed [m/s] for the next step (negative = back to the driver model)."""
        self._sumo.vehicle.setSpeed(vehicle_id, speed)

    def set_speed_mode(self, vehicle_id: str, mode: int) -> None:
        """SUMO speed mode bit field (31 = all checks, 0 = none)."""
        self._sumo.vehicle.setSpeedMode(vehicle_id, mode)

    def set_lane_change_mode(self, vehicle_id: str, mode: int) -> None:
        """SUMO lane change mode bit field (0 = no autonomous lane changes)."""
        self._sumo.vehicle.setLaneChangeMode(vehicle_id, mode)

    def set_lateral_accel_limit(self, vehicle_id: str, accel: float) -> None:
        """SUMO's lane-change model carries out a commanded lateral move as it is up to this
        lateral acceleration [m/s²] (its lcAccelLat; beyond it, it spreads the move out)."""
        self._sumo.vehicle.setParameter(vehicle_id, "laneChangeModel.lcAccelLat", f"{accel:g}")

    def change_sublane(self, vehicle_id: str, lateral_m: float) -> None:
        """Move laterally by `lateral_m` [m] (left positive; needs the sublane model)."""
        self._sumo.vehicle.changeSublane(vehicle_id, lateral_m)

    def change_lane(self, vehicle_id: str, lane: int, duration_s: float) -> None:
        """Start SUMO's continuous change to lane index `lane` (--lanechange.duration), the
        request standing for `duration_s` [s]; a change under way is carried to its end."""
        self._sumo.vehicle.changeLane(vehicle_id, lane, duration_s)

    def set_lateral_speed(self, vehicle_id: str, speed: float) -> None:
        """The lateral speed [m/s] of the continuous lane change (the vehicle's maxSpeedLat,
        which overrides --lanechange.duration)."""
        self._sumo.vehicle.setMaxSpeedLat(vehicle_id, speed)

    # ------------------------------------------------------------------------ end

    def close(self) -> None:
        """End the SUMO run (idempotent)."""
        if self._sumo is not None:
            with contextlib.suppress(_SUMO_ERRORS):
                self._sumo.close()
            self._sumo = None

    def finish(self) -> Conflicts:
        """End the run; the ssm device's conflicts (it writes its log when the run ends)."""
        self.close()
        if self.ssm_log is None or not self.ssm_log.exists():
            return Conflicts.empty()
        return read_conflicts(self.ssm_log, self.net_file, self.begin_s)

    def __enter__(self) -> SumoSimulation:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def sumo_command(
    s: ScenarioConfig,
    net_file: Path,
    routes: Path | str | None,
    log_file: Path,
    gui: bool = False,
    lane_change_duration_s: float = 0.0,
) -> list[str]:
    """The SUMO command line of a run, built explicitly: the scenario (a .sumocfg, or the
    network and the generated routes), then what coopest owns (step length, seed, collision
    checking and action, logging, the sublane model or, `lane_change_duration_s` > 0, the
    continuous lane change), then `scenario.sumo_args` verbatim."""
    binary = nets.binary("sumo-gui" if gui else "sumo")
    if s.sumocfg is not None:
        command = [binary, "--configuration-file", str(s.sumocfg)]
    else:
        command = [binary, "--net-file", str(net_file), "--route-files", str(routes)]
    command += [
        "--step-length", f"{s.step_length_s:g}",
        "--seed", str(s.seed),
        "--collision.check-junctions", "true",
        "--collision.action", s.collision_action,
        "--collision.mingap-factor", "0",  # physical contact only, not minGap intrusions
        "--no-step-log", "true",
        "--error-log", str(log_file),
    ]  # fmt: skip
    if not s.sumo_warnings:
        command += ["--no-warnings", "true"]
    if s.lateral_resolution_m > 0:
        command += ["--lateral-resolution", f"{s.lateral_resolution_m:g}"]
    if lane_change_duration_s > 0:
        command += ["--lanechange.duration", f"{lane_change_duration_s:g}"]
    if gui:
        command += ["--start", "true", "--quit-on-end", "true"]
    return command + list(s.sumo_args)


def _lane_change_duration(exp: Experiment) -> float:
    """--lanechange.duration [s]: ego.lane_change_duration_s when the ego changes lanes
    through SUMO's continuous lane change, else 0 (SUMO's instant lane changes)."""
    ego = exp.ego
    return ego.lane_change_duration_s if ego.enabled and ego.lateral == "lane_change" else 0.0


def _net_of_sumocfg(cfg: Path) -> Path:
    """The net-file a .sumocfg names (relative to the .sumocfg), checked for well-formed XML."""
    try:
        root = ET.parse(cfg).getroot()
    except ET.ParseError as exc:
        raise BadInput(f"{cfg}: malformed XML ({exc})") from None
    node = root.find("./input/net-file")
    if node is None:
        node = root.find(".//net-file")
    if node is None or not node.get("value"):
        raise BadInput(f"{cfg}: names no <net-file>")
    net = (cfg.parent / node.get("value")).resolve()
    if not net.is_file():
        raise BadInput(f"{cfg}: its net-file {net} does not exist")
    _check_well_formed(net)
    return net


def _check_well_formed(path: Path) -> None:
    """Parse `path` (gzipped or not) with expat: SUMO crashes on a malformed network instead of
    reporting it, so it is checked before SUMO sees it."""
    parser = xml.parsers.expat.ParserCreate()
    opener = gzip.open if path.suffix == ".gz" else open
    try:
        with opener(path, "rb") as stream:
            while chunk := stream.read(1 << 20):
                parser.Parse(chunk, False)
            parser.Parse(b"", True)
    except xml.parsers.expat.ExpatError as exc:
        raise BadInput(f"{path}: malformed XML ({exc})") from None
    except (OSError, EOFError) as exc:
        raise BadInput(f"{path}: cannot read ({exc})") from None
