"""Cost of the friction map (coopest/mapping, model.md §12) per SUMO step, on the geometry of
`coopest bench`: a 3-lane ring with 30 m per vehicle in each lane (1000 vehicles → a 10 km
ring, ≈ 60 neighbours delivered within 300 m by the Nakagami radio), cut into 1 km edges and
50 m cells by lane, a beacon round every 0.1 s step.

Synthetic on-board data: on the icy kilometre (θ = 9) every vehicle's samples are informative
at every step (friction-capped braking); on the dry road a vehicle is informative in a share
`--dry-informative` of its steps (braking and accelerating). Each informative step carries
the sums of 100 samples of f = θ·φ + noise, weighted and normalised as the estimator gives
them (model.md §11). After `--warmup-s` simulated seconds (the maps
fill, beacons are full), it measures `--measure-s` seconds and prints one JSON record:

- ``map_ms_p50`` / ``map_ms_p95``: the map's share of a step, in CPU time of the process
  (steadier than wall time on a shared machine) — adapt + beacon + round + knowledge (the
  radio's exchange excluded, reported as ``radio_ms_p50``), and its parts;
- ``entries_per_beacon_mean``, ``beacon_bytes_p95``; ``store_rows`` (distinct entry versions
  of all maps), ``entries_per_vehicle_mean/max``; ``bytes_per_vehicle``: the store's arrays
  (entries, bitsets, per-(vehicle, cell) sums) divided by the fleet size.

``--hour`` runs one simulated hour instead and prints the entries per vehicle and the store's
bytes per vehicle every 5 minutes: they level off once entries reach map.max_age_s.

Run: ``.venv/bin/python benchmarks/bench_map.py [--vehicles 1000]``.

Measured (quiet 2-core machine; 60 s warm-up, 20 s measured; full beacons of 24, ≈ 52 links
received per vehicle, beacon 976 B; docs/model.md §12): at 1000 vehicles map_ms_p50 ≈ 16.3 ms
with 1 % of dry steps informative (beacon ≈ 6, round ≈ 9.5, adapt ≈ 0.8; 24.2 ms before the
merge kernel's helpers worked by words and the beacon choice was compiled; the beacon part
≈ 0.75× again, median ratio of four alternating pairs on 25 December, once the waiting rows'
offers were gathered in one compiled pass, bits.missing), 1.8 ms at 100;
radio ≈ 5 ms at 1000. `--trim 2`: +7–14 % at 1000 (model.md §15). Memory over one simulated
hour at 200 vehicles (5 %): ≈ 18 000 entries and ≈ 330 kB per vehicle from 600 s to 3600 s
(max_entries = 20 000 binds; with the former 5 000: 4 600–4 700 entries, ≈ 75 kB). The
per-step figures above were measured with max_entries = 5 000; with 20 000 (25 December, one
run, another job on the second core) map_ms_p50 = 17.5 ms at 1000 vehicles (beacon 4.8, round
11.2, adapt 1.4), ≈ 1 000 entries per vehicle after the 80 s: the limit does not bind here.
With the receivers of each version, the pairs ahead and the delivered graph's components
compiled (25 December, busy machine, the default --dry-informative 0.05): the round ≈ 0.75×
of the code before them, map_ms_p50 ≈ 13–15 ms at 1000 vehicles in quiet moments (beacon ≈ 5,
round ≈ 7–8, adapt ≈ 1.6), radio ≈ 5 ms.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from coopest.consensus.inputs import OwnData, Places
from coopest.mapping.inputs import ENTRY_BYTES, HEADER_BYTES, MapConstants
from coopest.mapping.scheme import MapScheme
from coopest.network.radio import Radio, RadioConstants

LANES = 3
PER_VEHICLE_M = 10.0  # 30 m per vehicle in each of the 3 lanes
EDGE_M = 1000.0
STEP_S = 0.1
SAMPLES = 100  # informative samples per informative step
NOISE = 0.02  # standard deviation of f


class RingTraffic:
    """n vehicles on the ring at 25–33 m/s, with their regression data."""

    def __init__(self, n: int, dry_informative: float, seed: int):
        self.rng = np.random.default_rng(seed)
        self.length = max(EDGE_M, round(n * PER_VEHICLE_M / EDGE_M) * EDGE_M)
        self.edges = int(self.length // EDGE_M)
        self.x = np.sort(self.rng.uniform(0.0, self.length, n))
        self.lane = self.rng.integers(0, LANES, n)
        self.speed = self.rng.uniform(25.0, 33.0, n)
        self.dry_informative = dry_informative
        self.t = 0.0

    def advance(self) -> None:
        self.t = round(self.t + STEP_S, 6)
        self.x = np.mod(self.x + self.speed * STEP_S, self.length)

    def on_ice(self) -> np.ndarray:
        return (self.x >= EDGE_M) & (self.x < 2 * EDGE_M)  # the second kilometre

    def places(self, route_edges: int = 3) -> Places:
        n = len(self.x)
        edge = (self.x // EDGE_M).astype(np.int64)
        pos = self.x - edge * EDGE_M
        vehicle = np.repeat(np.arange(n), route_edges)
        j = np.tile(np.arange(route_edges), n)
        return Places(
            road_edge=edge,
            road_pos=pos,
            edge=edge, lane=self.lane, pos=pos, internal=np.zeros(n, dtype=bool),
            route_indptr=np.arange(n + 1) * route_edges,
            route_edge=(edge[vehicle] + j) % self.edges,
            route_start=j * EDGE_M - pos[vehicle],
        )  # fmt: skip

    def own(self) -> OwnData:
        n = len(self.x)
        ice = self.on_ice()
        on = ice | (self.rng.random(n) < self.dry_informative)
        theta = np.where(ice, 9.0, 1.0)
        # SAMPLES samples of one φ per step; sums weighted by w = 1/m² and normalised by the
        # noise variance, as the on-board estimator gives them (model.md §11)
        phi = self.rng.uniform(0.02, 0.3, n)
        w = SAMPLES / (1.0 + phi**2) / NOISE**2
        noise = self.rng.normal(0.0, NOISE, n) / np.sqrt(SAMPLES)  # mean noise of the samples
        f = theta * phi + noise
        a, b = (np.where(on, w * x, 0.0) for x in (phi**2, phi * f))
        # normalised by the noise: κ = 1; no change alarms
        return OwnData(a, b, np.where(on, SAMPLES, 0), np.ones(n), np.full(n, np.nan),
                       np.ones(n), np.zeros(n, dtype=bool))  # fmt: skip

    def positions(self) -> np.ndarray:
        angle = 2 * np.pi * self.x / self.length
        radius = self.length / (2 * np.pi) + 3.2 * self.lane
        return np.column_stack([radius * np.cos(angle), radius * np.sin(angle)])


def run(args: argparse.Namespace) -> None:
    traffic = RingTraffic(args.vehicles, args.dry_informative, args.seed)
    k = MapConstants(mu_s=0.9, message_max_age_s=0.3, trim_sources=args.trim)
    scheme = MapScheme(k)
    rows = scheme.new_rows(args.vehicles)
    radio = Radio(RadioConstants("range", 300.0, 2, (), False, 3, (0.0, 0.0), 0.3, STEP_S))
    rng = np.random.default_rng(args.seed)
    uids = np.arange(args.vehicles)
    parts = {"adapt": [], "beacon": [], "round": [], "knowledge": [], "radio": []}
    sent, bytes_sent = [], []
    total = args.warmup_s + args.measure_s if not args.hour else 3600.0
    steps = round(total / STEP_S)
    for step in range(steps):
        traffic.advance()
        t = traffic.t
        places = traffic.places()
        own = traffic.own()
        clock = [time.process_time()]
        scheme.adapt(t, rows, own, places)
        clock.append(time.process_time())
        payload = scheme.beacon(t, rows)
        clock.append(time.process_time())
        links = radio.exchange(t, uids, traffic.positions(), rng, payload=payload)
        clock.append(time.process_time())
        scheme.round(t, rows, links, places)
        clock.append(time.process_time())
        scheme.knowledge(rows)
        clock.append(time.process_time())
        if args.hour and (step + 1) % 3000 == 0:
            held = scheme.store.held[rows.slot]
            print(json.dumps({"t_s": t, "entries_per_vehicle_mean": float(held.mean()),
                              "entries_per_vehicle_max": int(held.max()),
                              "store_rows": len(scheme.store),
                              "bytes_per_vehicle": scheme.store.nbytes / args.vehicles}),
                  flush=True)  # fmt: skip
        if args.hour or t <= args.warmup_s:
            continue
        d = np.diff(clock)
        for name, dt in zip(("adapt", "beacon", "radio", "round", "knowledge"), d, strict=True):
            parts[name].append(dt * 1e3)
        sent.append((scheme.beacon_bytes - HEADER_BYTES) / ENTRY_BYTES)
        bytes_sent.append(scheme.beacon_bytes)
    if args.hour:
        return
    map_ms = np.sum([parts[p] for p in ("adapt", "beacon", "round", "knowledge")], axis=0)
    held = scheme.store.held[rows.slot]
    record = {
        "vehicles": args.vehicles,
        "dry_informative": args.dry_informative,
        "trim_sources": args.trim,
        "map_ms_p50": float(np.median(map_ms)),
        "map_ms_p95": float(np.percentile(map_ms, 95)),
        **{f"{p}_ms_p50": float(np.median(v)) for p, v in parts.items()},
        "entries_per_beacon_mean": float(np.mean(np.concatenate(sent))),
        "beacon_bytes_p95": float(np.percentile(np.concatenate(bytes_sent), 95)),
        "store_rows": len(scheme.store),
        "entries_per_vehicle_mean": float(held.mean()),
        "entries_per_vehicle_max": int(held.max()),
        "bytes_per_vehicle": scheme.store.nbytes / args.vehicles,
        "received_links_per_vehicle": len(links.received) / args.vehicles,
    }
    print(json.dumps(record))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vehicles", type=int, default=1000)
    parser.add_argument("--dry-informative", type=float, default=0.05)
    parser.add_argument("--warmup-s", type=float, default=60.0)
    parser.add_argument("--measure-s", type=float, default=20.0)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--hour", action="store_true")
    parser.add_argument("--trim", type=int, default=0, help="map.trim_sources (model.md §15)")
    run(parser.parse_args())


if __name__ == "__main__":
    main()
